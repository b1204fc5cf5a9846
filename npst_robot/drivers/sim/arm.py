"""An in-process simulated arm (backend ``sim``).

Each joint moves toward the last position-direct setpoint at no more than its
velocity limit (``max_velocity_scale`` times the configured one), integrated
on a clock:

* ``clock="realtime"``: time-based integration on ``time.monotonic()``; the
  state is brought up to date on every read and command (no thread).
* ``clock="stepped"``: every command advances simulated time by one control
  period; :meth:`SimArm.tick` advances it without a command. Deterministic,
  as fast as the CPU allows (tests, benchmarks, accelerated runs).

Fault injection (for tests and HIL rehearsals): :meth:`inject_connection_loss`,
:meth:`inject_drive_fault`, :meth:`inject_stuck_joint`,
:meth:`inject_encoder_noise`; :meth:`clear_faults` undoes them (a fault
reset). A fault freezes the simulated joints at once and the next read or
command raises the typed error naming the cause.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from npst_robot.drivers.base import Arm
from npst_robot.drivers.types import ArmConfig, JointLimits, JointState
from npst_robot.drivers.errors import (
    ConnectionFailedError,
    ConnectionLostError,
    DriveFaultError,
)
from npst_robot.drivers.sim.options import CLOCKS, SimOptions

__all__ = ["CLOCKS", "SimArm", "SimOptions"]

logger = logging.getLogger(__name__)


class SimArm(Arm):
    """Simulated arm tracking position-direct commands under velocity limits.

    Options: see :class:`~npst_robot.drivers.sim.options.SimOptions`.
    """

    backend_name = "sim"

    def __init__(self, config: ArmConfig | None = None, **options):
        super().__init__(config)
        opts = self.options = SimOptions(**options)
        self.clock = opts.clock
        n = self.n_joints
        lim = self.config.limits
        q0 = np.zeros(n) if opts.initial_position_rad is None else np.array(opts.initial_position_rad, dtype=float)
        if q0.shape != (n,):
            raise ValueError(f"initial_position_rad must have shape ({n},)")
        self._q = np.clip(q0, lim.lower_rad, lim.upper_rad) if opts.initial_position_rad is None else q0
        self._v = np.zeros(n)
        self._target = self._q.copy()
        self._vmax = np.asarray(lim.max_velocity_rad_s, dtype=float) * opts.max_velocity_scale
        self._board = opts.board_limits
        step = float(np.max(self._vmax)) * self.control_period_s
        self.following_error_limit_rad = (
            2.5 * step if opts.following_error_limit_rad is None else float(opts.following_error_limit_rad)
        )
        self.encoder_mismatch_limit_rad = float(opts.encoder_mismatch_limit_rad)
        self._rng = np.random.default_rng(opts.seed)
        self._t = 0.0
        self._wall_last: float | None = None
        self._sim_lock = threading.Lock()
        # injected faults
        self._link_lost = False
        self._drive_fault: tuple[int, int, str] | None = None
        self._stuck = np.zeros(n, dtype=bool)
        self._noise_std = np.zeros(n)
        self._motion_enabled = False
        self.commands_received = 0

    # ---------------------------------------------------------- extra hooks
    @classmethod
    def realtime_options(cls, realtime: bool) -> dict:
        return {"clock": SimOptions.clock_for(realtime)}

    @property
    def is_stepped(self) -> bool:
        return self.clock == "stepped"

    # ------------------------------------------------------- far side (tests)
    @property
    def true_position_rad(self) -> np.ndarray:
        """The simulated joints' true position (no encoder noise)."""
        with self._sim_lock:
            self._integrate()
            return self._q.copy()

    @property
    def target_rad(self) -> np.ndarray:
        """The setpoint the simulated joints are moving to."""
        return self._target.copy()

    @property
    def sim_time_s(self) -> float:
        return self._t

    def tick(self, n: int = 1) -> None:
        """Advance a stepped clock by ``n`` control periods (no-op for realtime)."""
        if self.clock != "stepped":
            return
        with self._sim_lock:
            for _ in range(int(n)):
                self._advance(self.control_period_s)

    def inject_connection_loss(self) -> None:
        """The link drops: motion stops, reads and commands raise ConnectionLostError."""
        with self._sim_lock:
            self._integrate()
            self._link_lost = True
            self._freeze()

    def inject_drive_fault(self, joint: int | str, code: int = 0x2310, description: str = "overcurrent") -> None:
        """A drive faults: motion stops, the next read or command raises DriveFaultError."""
        j = self._joint_index(joint)
        with self._sim_lock:
            self._integrate()
            self._drive_fault = (j, int(code), description)
            self._freeze()

    def inject_stuck_joint(self, joint: int | str) -> None:
        """A joint stops moving; commanding it away raises a following-error fault."""
        j = self._joint_index(joint)
        with self._sim_lock:
            self._integrate()
            self._stuck[j] = True

    def inject_encoder_noise(self, std_rad: float, joint: int | str | None = None) -> None:
        """Gaussian noise on encoder readings (all joints or one).

        Readings off the true position by more than ``encoder_mismatch_limit_rad``
        are reported as an encoder fault (DriveFaultError).
        """
        with self._sim_lock:
            if joint is None:
                self._noise_std[:] = float(std_rad)
            else:
                self._noise_std[self._joint_index(joint)] = float(std_rad)

    def clear_faults(self) -> None:
        """Undo every injected fault (link back, fault reset, joints free, no noise)."""
        with self._sim_lock:
            self._link_lost = False
            self._drive_fault = None
            self._stuck[:] = False
            self._noise_std[:] = 0.0

    # ----------------------------------------------------------------- hooks
    def _connect(self) -> None:
        if self._link_lost:
            raise ConnectionFailedError("sim arm: link is down (injected connection loss)")
        with self._sim_lock:
            self._wall_last = time.monotonic()
            self._target = self._q.copy()
            self._motion_enabled = False

    def _board_limits(self) -> JointLimits | None:
        return self._board

    def _enable(self) -> None:
        with self._sim_lock:
            self._check_faults()
            self._integrate()
            self._target = self._q.copy()
            self._motion_enabled = True

    def _disable(self) -> None:
        with self._sim_lock:
            self._integrate()
            self._freeze()

    def _read(self) -> JointState:
        with self._sim_lock:
            self._integrate()
            self._check_faults()
            noise = self._rng.normal(0.0, 1.0, self.n_joints) * self._noise_std
            off = np.flatnonzero(np.abs(noise) > self.encoder_mismatch_limit_rad)
            if off.size:
                j = int(off[0])
                self._freeze()
                raise DriveFaultError(
                    f"sim arm: joint {self.joint_names[j]} encoder fault: reading off the "
                    f"absolute encoder by {noise[j]:+.4f} rad (limit {self.encoder_mismatch_limit_rad} rad; "
                    "injected encoder noise)"
                )
            return JointState(self._q + noise, self._v.copy(), self._t)

    def _write_position(self, q_rad: np.ndarray) -> None:
        with self._sim_lock:
            self._integrate()
            self._check_faults()
            if not self._motion_enabled:
                raise DriveFaultError("sim arm: command while the simulated drives are disabled")
            self._target = np.array(q_rad, dtype=float)
            self.commands_received += 1
            if self.clock == "stepped":
                self._advance(self.control_period_s)
            self._check_following_error()

    def _stop(self) -> None:
        with self._sim_lock:
            self._integrate()
            self._freeze()

    def _close(self) -> None:
        with self._sim_lock:
            self._integrate()
            self._freeze()
            self._motion_enabled = False

    # ------------------------------------------------------------- internals
    def _freeze(self) -> None:
        self._target = self._q.copy()
        self._v[:] = 0.0

    def _integrate(self) -> None:
        if self.clock != "realtime" or self._wall_last is None:
            return
        now = time.monotonic()
        dt = now - self._wall_last
        self._wall_last = now
        if dt > 0:
            self._advance(dt)

    def _advance(self, dt: float) -> None:
        if self._link_lost or self._drive_fault is not None:
            self._freeze()
        step = np.clip(self._target - self._q, -self._vmax * dt, self._vmax * dt)
        step[self._stuck] = 0.0
        self._q = self._q + step
        self._v = step / dt
        self._t += dt

    def _check_faults(self) -> None:
        if self._link_lost:
            raise ConnectionLostError("sim arm: connection to the arm lost (injected connection loss)")
        if self._drive_fault is not None:
            j, code, desc = self._drive_fault
            raise DriveFaultError(
                f"sim arm: drive of joint {self.joint_names[j]} in fault: code 0x{code:04X} ({desc}; injected)"
            )

    def _check_following_error(self) -> None:
        err = np.abs(self._target - self._q)
        bad = np.flatnonzero(self._stuck & (err > self.following_error_limit_rad))
        if bad.size:
            j = int(bad[0])
            self._drive_fault = (j, 0x8611, "following error")
            self._freeze()
            raise DriveFaultError(
                f"sim arm: joint {self.joint_names[j]} following error {err[j]:.4f} rad exceeds "
                f"{self.following_error_limit_rad:.4f} rad (joint stuck)"
            )
