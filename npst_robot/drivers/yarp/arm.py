"""YARP backend (``yarp``): a ``remote_controlboard`` to TEO's ``/teo/rightArm``.

Uses whatever ``import yarp`` finds (a robot's own YARP install, or the
build from ``scripts/install_yarp.sh``). Degrees at the edge, SI inside.

* ``connect()``: checks the name server and the board's ``/rpc:i`` port,
  opens the ``remote_controlboard`` (``remote`` / ``local`` options), views
  IEncodersTimed (or IEncoders), IPositionDirect, IControlMode and
  IControlLimits, checks the axis count, reads the board's limits (a board
  reporting none leaves the configured ones), and waits for the first
  encoder reading.
* ``enable()``: position-direct control mode on every joint (vector forms;
  read back and checked). ``disable()``: position mode (the board holds).
* ``send_position_direct()``: ``IPositionDirect.setPositions``.
* ``stop()``: position-direct setpoint = measured position.
* A lost board: a failing call, or a state stream that stops (no fresh
  encoder data, or timestamps that stop advancing) while the board's ports
  are gone or do not answer -> :class:`ConnectionLostError` naming the port.
  The stream counts as stale half of ``stale_encoder_timeout_s`` after the
  last state message, and the port check then takes at most the other half,
  so the first read after that half raises by the full timeout's end.
* :meth:`YarpArm.publish_cell` (and the :meth:`Arm.on_cell_painted` hook):
  a (col, row) int bottle to the painting screen's input port.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time

import numpy as np

from npst_robot.drivers.base import Arm
from npst_robot.drivers.types import ArmConfig, JointLimits, JointState
from npst_robot.drivers.errors import (
    BackendUnavailableError,
    ConnectionFailedError,
    ConnectionLostError,
    DriveFaultError,
)
from npst_robot.drivers.yarp.options import YarpOptions

logger = logging.getLogger(__name__)

INSTALL_HINT = (
    "YARP Python bindings not found (import yarp failed); on a TEO machine install YARP with its "
    "Python bindings, or run scripts/install_yarp.sh inside the project's virtual environment"
)


def import_yarp():
    """The ``yarp`` module, or :class:`BackendUnavailableError` with an install hint.

    YARP prints its ``[INFO]`` lines (port activity, devices created) on
    stdout, where a command's ``--json`` document goes. Unless the
    environment sets ``YARP_QUIET`` itself, the backend keeps YARP to
    warnings and errors, which YARP prints on stderr: ``YARP_QUIET=1`` before
    the first import (the port messages read it) and
    ``yarp.Log.setMinimumPrintLevel(WarningType)`` (the level every log
    component created afterwards starts with, e.g. ``yarp.dev.PolyDriver``).
    """
    quiet = os.environ.setdefault("YARP_QUIET", "1") not in ("", "0")
    try:
        import yarp  # noqa: PLC0415 - optional dependency, imported on use
    except ImportError as err:
        raise BackendUnavailableError(f"{INSTALL_HINT} ({err})") from err
    if not hasattr(yarp, "PolyDriver"):
        raise BackendUnavailableError(
            f"the module named yarp at {getattr(yarp, '__file__', '?')} is not YARP (PyPI's 'yarp' "
            f"package is an unrelated library); {INSTALL_HINT}"
        )
    log = getattr(yarp, "Log", None)
    if quiet and hasattr(log, "setMinimumPrintLevel"):  # YARP >= 3.4
        log.setMinimumPrintLevel(log.WarningType)
    return yarp


class YarpArm(Arm):
    """TEO's arm through a YARP control board (position-direct streaming).

    Options: see :class:`~npst_robot.drivers.yarp.options.YarpOptions`
    (defaults from the config's ``[yarp]`` table).
    """

    backend_name = "yarp"

    def __init__(self, config: ArmConfig | None = None, **options):
        super().__init__(config)
        opts = self.options = YarpOptions.resolve(self.config.extra.get("yarp", {}), **options)
        self.remote, self.local, self.paint_port = opts.remote, opts.local, opts.paint_port
        # Link loss within three control periods unless configured otherwise:
        # the state stream is stale after half of it, and the port check that
        # then tells a lost board from a late one may take the other half.
        self.stale_encoder_timeout_s = (opts.stale_encoder_timeout_s if opts.stale_encoder_timeout_s is not None
                                        else 3 * self.control_period_s)
        self.stale_after_s = 0.5 * self.stale_encoder_timeout_s
        self.connect_timeout_s = opts.connect_timeout_s
        self.check_joint_names = opts.check_joint_names
        # Asked once the stream is stale: a board whose ports are gone or do
        # not answer within this is lost; one that answers is only late.
        self.port_check_timeout_s = self.stale_encoder_timeout_s - self.stale_after_s
        #: How long a late state stream from a board that still answers is
        #: tolerated (the last reading is returned meanwhile).
        self.late_stream_limit_s = 0.5
        self._late_since: float | None = None
        self._alive_at = -math.inf
        self._last_state: JointState | None = None
        self.close_timeout_s = 2.0
        self._yarp = None
        self._driver = None
        self._enc = self._timed = self._posd = self._mode = self._lim = None
        self._board: JointLimits | None = None
        self._paint = None
        self._last_stamp = -math.inf
        self._last_change = 0.0
        self._net_up = False

    # ------------------------------------------------------------------ hooks
    @classmethod
    def check_installed(cls) -> None:
        import_yarp()

    def _connect(self) -> None:
        yarp = self._yarp = import_yarp()
        yarp.Network.init()
        self._net_up = True
        if not yarp.Network.checkNetwork(self.connect_timeout_s):
            raise ConnectionFailedError(
                f"no YARP name server reachable (needed for {self.remote}); start yarpserver "
                "or check YARP_CONF / yarp conf"
            )
        rpc = f"{self.remote}/rpc:i"
        if not yarp.Network.exists(rpc, True):
            raise ConnectionFailedError(f"YARP control board {self.remote} not found (no port {rpc})")
        prop = yarp.Property()
        prop.put("device", "remote_controlboard")
        prop.put("remote", self.remote)
        prop.put("local", self.local)
        # remote_controlboard reports encoders unavailable once its state
        # stream is older than this (fakeMotionControl stamps joints with 0,
        # so this is the staleness signal that works on every board).
        prop.put("timeout", self.stale_after_s)
        driver = yarp.PolyDriver(prop)
        if not driver.isValid():
            raise ConnectionFailedError(f"remote_controlboard to {self.remote} (local {self.local}) did not open")
        self._driver = driver
        self._timed = driver.viewIEncodersTimed()
        self._enc = self._timed or driver.viewIEncoders()
        self._posd = driver.viewIPositionDirect()
        self._mode = driver.viewIControlMode()
        self._lim = driver.viewIControlLimits()
        missing = [name for name, view in (("IEncoders", self._enc), ("IPositionDirect", self._posd),
                                           ("IControlMode", self._mode)) if view is None]
        if missing:
            raise ConnectionFailedError(f"{self.remote} does not offer {', '.join(missing)}")
        axes = self._enc.getAxes()
        if axes != self.n_joints:
            raise ConnectionFailedError(f"{self.remote} has {axes} axes, the config has {self.n_joints} joints")
        if self.check_joint_names:
            self._check_names(driver)
        self._board = self._read_board_limits()
        deadline = time.monotonic() + self.connect_timeout_s
        while True:
            ok, *_ = self._raw_encoders()
            if ok:
                break
            if time.monotonic() > deadline:
                raise ConnectionFailedError(f"no encoder data from {self.remote}/state:o within {self.connect_timeout_s} s")
            time.sleep(0.01)
        self._last_stamp, self._last_change = -math.inf, time.monotonic()

    def _board_limits(self) -> JointLimits | None:
        return self._board

    def _enable(self) -> None:
        yarp = self._yarp
        n = self.n_joints
        if not self._mode.setControlModes(yarp.IVector(n, yarp.VOCAB_CM_POSITION_DIRECT)):
            self._check_alive("control mode change refused")
            raise DriveFaultError(f"{self.remote} refused position-direct control mode")
        self._wait_modes(yarp.VOCAB_CM_POSITION_DIRECT, "position-direct")

    def _disable(self) -> None:
        yarp = self._yarp
        if not self._mode.setControlModes(yarp.IVector(self.n_joints, yarp.VOCAB_CM_POSITION)):
            self._check_alive("control mode change refused")
            raise DriveFaultError(f"{self.remote} refused position control mode")

    def _read(self) -> JointState:
        ok, pos_deg, vel_deg, stamp = self._raw_encoders()
        now = time.monotonic()
        if not ok:
            return self._late(now, f"no encoder data from {self.remote}/state:o for over "
                                   f"{self.stale_after_s:.3f} s (stale)")
        if stamp > 0:  # a board that stamps its encoders: they must advance
            if stamp != self._last_stamp:
                self._last_stamp, self._last_change = stamp, now
            elif now - self._last_change > self.stale_after_s:
                return self._late(now, f"encoder timestamps stale for {now - self._last_change:.3f} s")
        else:
            stamp = self._yarp.now()
        self._late_since = None
        self._last_state = JointState(np.radians(pos_deg), np.radians(vel_deg), float(stamp))
        return self._last_state

    def _late(self, now: float, symptom: str) -> JointState:
        """A stale state stream: lost if the board's ports are gone or silent,
        else late (the last reading) until :attr:`late_stream_limit_s`."""
        if self._late_since is None:
            self._late_since = now
        if now - self._alive_at > self.stale_after_s:  # ask at most once per stale period
            self._check_alive(symptom)
            self._alive_at = now
        late_s = now - self._late_since + self.stale_after_s
        if self._last_state is None or late_s > self.late_stream_limit_s:
            raise ConnectionLostError(
                f"encoders of {self.remote} stale: {symptom}; no fresh data for {late_s:.3f} s although its "
                f"ports answer (limit {self.late_stream_limit_s} s)")
        return self._last_state

    def _write_position(self, q_rad: np.ndarray) -> None:
        yarp = self._yarp
        cmd = yarp.DVector([float(x) for x in np.degrees(q_rad)])
        if not self._posd.setPositions(cmd):
            self._check_alive("position-direct command refused")
            raise ConnectionLostError(f"{self.remote} did not accept the position-direct command")

    def _stop(self) -> None:
        ok, pos_deg, _, _ = self._raw_encoders()
        if not ok:
            raise ConnectionLostError(f"cannot stop {self.remote}: no encoder data")
        self._posd.setPositions(self._yarp.DVector([float(x) for x in pos_deg]))

    def _close(self) -> None:
        if self._paint is not None:
            self._paint.close()
            self._paint = None
        finished = True
        if self._driver is not None:
            # PolyDriver.close() blocks while the board's process is alive but
            # not answering (a frozen yarpdev): close in a thread, wait a bit.
            closer = threading.Thread(target=self._driver.close, name="npst-yarp-close", daemon=True)
            closer.start()
            closer.join(self.close_timeout_s)
            finished = not closer.is_alive()
            if not finished:
                logger.warning("closing the remote_controlboard to %s did not finish within %.1f s "
                               "(board not answering); it finishes in the background",
                               self.remote, self.close_timeout_s)
            self._driver = None
        self._enc = self._timed = self._posd = self._mode = self._lim = None
        if self._net_up and finished:
            self._yarp.Network.fini()
        self._net_up = False

    # --------------------------------------------------------------- extras
    def on_cell_painted(self, cell: tuple[int, int]) -> bool:
        """The painting screen shows the painted ``(row, col)`` cell."""
        row, col = cell
        return self.publish_cell(int(col), int(row))

    def publish_cell(self, col: int, row: int) -> bool:
        """Send the painted cell as a (col, row) int bottle to ``paint_port``.

        Opens ``<local>/paint:o`` on first use and connects it to the screen's
        port. Returns False (and logs) when the screen's port does not exist.
        """
        self._require_connected("publish_cell")
        yarp = self._yarp
        if self._paint is None:
            port = yarp.BufferedPortBottle()
            if not port.open(f"{self.local}/paint:o"):
                raise ConnectionFailedError(f"cannot open YARP port {self.local}/paint:o")
            self._paint = port
        src = self._paint.getName()
        if not yarp.Network.isConnected(src, self.paint_port):
            if not yarp.Network.exists(self.paint_port, True) or not yarp.Network.connect(src, self.paint_port):
                logger.warning("painting screen port %s not available; cell (%d, %d) not sent",
                               self.paint_port, col, row)
                return False
        bottle = self._paint.prepare()
        bottle.clear()
        bottle.addInt32(int(col))
        bottle.addInt32(int(row))
        self._paint.write()
        return True

    # -------------------------------------------------------------- helpers
    def _raw_encoders(self):
        yarp = self._yarp
        n = self.n_joints
        pos, vel = yarp.DVector(n), yarp.DVector(n)
        if self._timed is not None:
            stamps = yarp.DVector(n)
            ok = self._timed.getEncodersTimed(pos, stamps)
            stamp = max(stamps[i] for i in range(n)) if ok else 0.0
        else:
            ok = self._enc.getEncoders(pos)
            stamp = time.time()
        if not ok:
            return False, None, None, 0.0
        if not self._enc.getEncoderSpeeds(vel):
            vel = yarp.DVector(n, 0.0)
        return True, np.array([pos[i] for i in range(n)]), np.array([vel[i] for i in range(n)]), stamp

    def _check_alive(self, symptom: str) -> None:
        """Raise ConnectionLostError if the board's ports are gone or do not answer."""
        yarp = self._yarp
        style = yarp.ContactStyle()
        style.quiet = True
        style.timeout = self.port_check_timeout_s
        for suffix in ("/rpc:i", "/state:o"):
            port = self.remote + suffix
            if not yarp.Network.queryName(port).isValid():
                raise ConnectionLostError(f"YARP control board {self.remote} lost ({symptom}): port {port} is gone")
            if not yarp.Network.exists(port, style):
                raise ConnectionLostError(
                    f"YARP control board {self.remote} lost ({symptom}): port {port} not answering "
                    f"within {self.port_check_timeout_s} s"
                )

    def _wait_modes(self, wanted: int, label: str) -> None:
        yarp = self._yarp
        n = self.n_joints
        deadline = time.monotonic() + self.connect_timeout_s
        while True:
            modes = yarp.IVector(n)
            if self._mode.getControlModes(modes):
                wrong = [j for j in range(n) if modes[j] != wanted]
                if not wrong:
                    return
            else:
                wrong = list(range(n))
            if time.monotonic() > deadline:
                j = wrong[0]
                raise DriveFaultError(
                    f"{self.remote}: joint {self.joint_names[j]} did not switch to {label} mode "
                    f"(mode vocab {modes[j] if wrong else '?'})"
                )
            time.sleep(0.01)

    def _read_board_limits(self) -> JointLimits | None:
        if self._lim is None:
            return None
        yarp = self._yarp
        n = self.n_joints
        lo, hi, vel = np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf)
        any_limit = False
        for j in range(n):
            mn, mx = yarp.DVector(1), yarp.DVector(1)
            if self._lim.getLimits(j, mn, mx) and mn[0] < mx[0]:
                lo[j], hi[j] = math.radians(mn[0]), math.radians(mx[0])
                any_limit = True
            vmn, vmx = yarp.DVector(1), yarp.DVector(1)
            if self._lim.getVelLimits(j, vmn, vmx) and vmx[0] > 0:
                vel[j] = math.radians(vmx[0])
                any_limit = True
        return JointLimits(lo, hi, vel) if any_limit else None

    def _check_names(self, driver) -> None:
        axis = driver.viewIAxisInfo()
        if axis is None:
            return
        for j, name in enumerate(self.joint_names):
            got = axis.getAxisName(j)
            if isinstance(got, (list, tuple)):
                got = got[-1]
            if isinstance(got, str) and got and got != name:
                raise ConnectionFailedError(f"{self.remote} axis {j} is {got!r}, the config says {name!r}")
