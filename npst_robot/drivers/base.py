"""The arm driver interface every backend implements.

SI units inside (rad, rad/s, s). Lifecycle (ros2_control style):
``connect()`` opens the link read-only; ``enable()`` allows motion;
``disable()`` stops motion but keeps reading; ``disconnect()`` closes.

Public methods live here once and call small private hooks that backends
implement (``_connect``, ``_read``, ``_write_position``, ``_stop``,
``_close``, optionally ``_enable``/``_disable``/``_board_limits``). Every
position command passes through :class:`SafetyGuard` in
:meth:`Arm.send_position_direct`; backends never see an unguarded command:

* subclasses may not override the public methods (``__init_subclass__``
  refuses the class), and
* every ``_write_position`` a subclass defines is wrapped so that it only
  accepts the exact array the guard approved during the current
  ``send_position_direct`` call; calling it any other way raises
  :class:`UnsafeCommandError`.

Backend extras are optional hooks with defaults, so callers never probe with
``getattr``: :meth:`Arm.realtime_options` (which constructor options pick the
wall clock), :attr:`Arm.is_stepped`, :meth:`Arm.on_cell_painted`,
:meth:`Arm.canvas_readout` and :meth:`Arm.render_picture`.
"""

from __future__ import annotations

import abc
import functools
import logging
import threading
import numpy as np

from npst_robot.drivers.config import load_arm_config
from npst_robot.drivers.errors import (
    ConnectionLostError,
    DriveFaultError,
    DriverError,
    NotConnectedError,
    NotEnabledError,
    UnsafeCommandError,
)
from npst_robot.drivers.guard import SafetyGuard
from npst_robot.drivers.types import ArmConfig, JointLimits, JointState

__all__ = ["Arm", "ArmConfig", "JointLimits", "JointState"]

logger = logging.getLogger(__name__)


# Public methods and properties a backend must not replace.
_FINAL = (
    "connect", "enable", "disable", "read", "send_position_direct", "stop",
    "disconnect", "__enter__", "__exit__", "joint_names", "limits",
    "is_connected", "is_enabled", "control_period_s", "guard", "n_joints",
    "last_fault", "config",
)


class Arm(abc.ABC):
    """A position-controlled arm: one interface over every backend.

    ``joint_names``, ``limits`` and ``control_period_s`` are available before
    connecting (``limits`` are then the configured ones; after ``connect()``
    they are intersected with the limits the board reports). ``read()`` works
    once connected; ``send_position_direct()`` needs ``enable()`` too.

    A lost link or a drive fault raised by a backend hook marks the arm
    disabled, stops it (best effort) and is re-raised; ``last_fault`` keeps it.
    Re-enabling after a fault is allowed once the backend reports healthy.
    """

    #: Registry name of the backend ("sim", "can", "yarp").
    backend_name: str = "abstract"

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        overridden = [name for name in _FINAL if name in cls.__dict__]
        if overridden:
            raise TypeError(
                f"{cls.__name__} overrides {', '.join(overridden)}: backends implement "
                "the private hooks (_connect, _read, _write_position, ...) only"
            )
        if "_write_position" in cls.__dict__:
            cls._write_position = _guarded_hook(cls.__dict__["_write_position"])

    def __init__(self, config: ArmConfig | None = None):
        if config is None:
            config = load_arm_config()
        self._config = config
        self._connected = False
        self._enabled = False
        self._effective_limits = config.limits
        self._guard = SafetyGuard(config.limits, config.control_period_s, config.joint_names)
        self._approved: np.ndarray | None = None
        self._lock = threading.RLock()
        self._last_fault: DriverError | None = None

    # ------------------------------------------------------------ properties
    @property
    def config(self) -> ArmConfig:
        return self._config

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self._config.joint_names)

    @property
    def n_joints(self) -> int:
        return len(self._config.joint_names)

    @property
    def limits(self) -> JointLimits:
        """Configured limits, tightened by the board's own once connected."""
        return self._effective_limits

    @property
    def control_period_s(self) -> float:
        return float(self._config.control_period_s)

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_enabled(self) -> bool:
        return self._enabled

    @property
    def guard(self) -> SafetyGuard:
        return self._guard

    @property
    def last_fault(self) -> DriverError | None:
        """The last lost-link or drive-fault error a hook raised (or None)."""
        return self._last_fault

    # ------------------------------------------------------------- lifecycle
    def connect(self) -> None:
        """Open the link, read-only. Idempotent."""
        with self._lock:
            if self._connected:
                return
            self._connect()
            try:
                board = self._board_limits()
                limits = self._config.limits
                if board is not None:
                    limits = limits.tightened(board.lower_rad, board.upper_rad,
                                              board.max_velocity_rad_s)
                    bad = np.flatnonzero(limits.lower_rad >= limits.upper_rad)
                    if bad.size:
                        j = int(bad[0])
                        raise DriverError(
                            f"joint {self.joint_names[j]}: configured and board limits do "
                            f"not overlap ({limits.lower_rad[j]:.4f} >= {limits.upper_rad[j]:.4f} rad)"
                        )
            except BaseException:
                self._safe(self._close, "close after failed connect")
                raise
            self._effective_limits = limits
            self._guard = SafetyGuard(limits, self.control_period_s, self.joint_names)
            self._last_fault = None
            self._connected = True
            logger.info("%s arm connected (%d joints)", self.backend_name, self.n_joints)

    def enable(self) -> None:
        """Allow motion. The first command is velocity-limited from the measured position."""
        with self._lock:
            self._require_connected("enable")
            if self._enabled:
                return
            self._call(self._enable)
            state = self._call(self._read)
            try:
                self._guard.reset(state.position_rad, check_inside=True)
            except UnsafeCommandError:
                self._safe(self._disable, "disable after refused enable")
                raise
            self._last_fault = None
            self._enabled = True

    def disable(self) -> None:
        """Stop motion and keep the link open (reads still work)."""
        with self._lock:
            if not self._connected:
                return
            was_enabled = self._enabled
            self._enabled = False
            self._guard.reset(None)
            if isinstance(self._last_fault, ConnectionLostError):
                # The link is gone: talking to the hardware could block.
                logger.info("%s arm: link lost, disable skips the hardware", self.backend_name)
                return
            if was_enabled:
                self._safe(self._stop, "stop on disable")
            self._disable()

    def read(self) -> JointState:
        """The current joint state (rad, rad/s, s)."""
        with self._lock:
            self._require_connected("read")
            return self._call(self._read)

    def send_position_direct(self, q) -> np.ndarray:
        """Guard ``q`` (rad) and send it; returns the command actually sent."""
        with self._lock:
            self._require_connected("send_position_direct")
            if not self._enabled:
                cause = f" (last fault: {self._last_fault})" if self._last_fault else ""
                raise NotEnabledError(f"{self.backend_name} arm is not enabled; call enable() first{cause}")
            if self._guard.reference is None:
                self._guard.reset(self._call(self._read).position_rad)
            cmd = self._guard.check(q)
            cmd.flags.writeable = False
            self._approved = cmd
            try:
                self._call(self._write_position, cmd)
            finally:
                self._approved = None
            self._guard.commit(cmd)
            return cmd.copy()

    def stop(self) -> None:
        """Hold the current position now (stays enabled)."""
        with self._lock:
            self._require_connected("stop")
            self._guard.reset(None)
            self._call(self._stop)

    def disconnect(self) -> None:
        """Stop, disable and close. Idempotent; never raises for a dead link."""
        with self._lock:
            if not self._connected:
                return
            try:
                self._safe(self.disable, "disable on disconnect")
            finally:
                self._connected = False
                self._enabled = False
                self._safe(self._close, "close")
            logger.info("%s arm disconnected", self.backend_name)

    def __enter__(self) -> "Arm":
        self.connect()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._connected:
            self._safe(self.stop, "stop on exit")
        self.disconnect()

    # --------------------------------------------------------------- helpers
    def _joint_index(self, joint: int | str) -> int:
        """A joint given by name or index, as its index (ValueError naming the valid ones);
        for the simulators' fault injection."""
        if isinstance(joint, str):
            try:
                return self.joint_names.index(joint)
            except ValueError:
                raise ValueError(f"unknown joint {joint!r}; joints: {self.joint_names}") from None
        j = int(joint)
        if not 0 <= j < self.n_joints:
            raise ValueError(f"joint index {j} out of range 0..{self.n_joints - 1}")
        return j

    def _require_connected(self, what: str) -> None:
        if not self._connected:
            raise NotConnectedError(f"{what}() on a {self.backend_name} arm that is not connected; call connect() first")

    def _call(self, hook, *args):
        """Run a hook; on a lost link or drive fault, stop and disable, then re-raise."""
        try:
            return hook(*args)
        except (ConnectionLostError, DriveFaultError) as err:
            self._on_fault(err)
            raise

    def _on_fault(self, err: DriverError) -> None:
        self._last_fault = err
        was_enabled = self._enabled
        self._enabled = False
        self._guard.reset(None)
        logger.error("arm fault (%s backend): %s; motion stopped", self.backend_name, err)
        if was_enabled:
            self._safe(self._stop, "stop after fault")

    def _safe(self, fn, what: str) -> None:
        try:
            fn()
        except Exception as err:  # noqa: BLE001 - best effort during shutdown/fault
            logger.warning("%s arm: %s failed: %s", self.backend_name, what, err)

    # ----------------------------------------------------------------- hooks
    @abc.abstractmethod
    def _connect(self) -> None:
        """Open the link (read-only)."""

    @abc.abstractmethod
    def _read(self) -> JointState:
        """Read the joint state in SI units."""

    @abc.abstractmethod
    def _write_position(self, q_rad: np.ndarray) -> None:
        """Send one guarded position-direct command (rad)."""

    @abc.abstractmethod
    def _stop(self) -> None:
        """Hold the current position."""

    @abc.abstractmethod
    def _close(self) -> None:
        """Close the link."""

    def _enable(self) -> None:
        """Switch the hardware to position-direct motion (optional)."""

    def _disable(self) -> None:
        """Switch motion off, keep reading (optional)."""

    def _board_limits(self) -> JointLimits | None:
        """Limits the board itself reports (rad), or None. Velocity may be inf."""
        return None

    # ------------------------------------------------- optional extras (hooks)
    @classmethod
    def realtime_options(cls, realtime: bool) -> dict:
        """Constructor options that put this backend on the wall clock (``True``)
        or on its accelerated clock (``False``). Default: ``{}``, one clock only."""
        return {}

    @classmethod
    def check_installed(cls) -> None:
        """Raise :class:`BackendUnavailableError` (with the install hint) when the software this
        backend needs is missing (YARP's bindings); default: nothing beyond the module's imports."""

    @property
    def is_stepped(self) -> bool:
        """True when time advances per command rather than with the wall clock
        (the sim's stepped clock, CAN with one SYNC per command). Default False."""
        return False

    def canvas_readout(self) -> list[tuple[int, int]] | None:
        """The cells the backend itself saw the brush enter, in order (repeats kept), where
        it can tell (the physics on mujoco); default ``None``: the caller's read-out is the
        forward kinematics of the measured joints."""
        return None

    def render_picture(self, width: int = 640, height: int = 480):
        """``(an RGB image array, "")`` of the arm now where the backend can draw one, else
        ``(None, why not)``. Default: ``(None, "...")``, nothing to draw."""
        return None, f"the {self.backend_name} backend draws no picture"

    def on_cell_painted(self, cell: tuple[int, int]) -> bool:
        """Show the painted ``(row, col)`` cell where the backend can (YARP's
        painting screen). Returns whether it was shown; the caller may stop
        calling after ``False``. Default: nowhere to show it, ``False``."""
        return False


def _guarded_hook(fn):
    """Wrap a backend's ``_write_position`` so only guard-approved arrays pass."""
    if getattr(fn, "_npst_guarded", False):
        return fn

    @functools.wraps(fn)
    def _write_position(self, q_rad):
        if self._approved is None or q_rad is not self._approved:
            raise UnsafeCommandError(
                f"{type(self).__name__}._write_position called outside send_position_direct(); "
                "every command must pass the safety guard"
            )
        return fn(self, q_rad)

    _write_position._npst_guarded = True
    return _write_position
