"""The physics-simulated arm (backend ``mujoco``).

The model is generated from the robot TOML (drivers/mujoco/mjcf.py): TEO's right arm on
its fixed trunk, gravity on, and the canvas in front of it. Each joint is driven by a
servo whose torque comes from the drives' position loop as we model it
(drivers/mujoco/physics.py; P and D at every physics step, ``[mujoco] timestep_s``, 1 ms:
20 steps per 20 ms control period; I and the feed-forward once per period):

    ref(t)  = the previous setpoint + (the new one - the previous) * t / period   (linear, as CSP interpolates)
    torque  = kp (ref - q) + ki * integral(ref - q) + kd (dref/dt - dq/dt)        (clipped at the torque limit)

so a joint lags, overshoots and sags under gravity as the gains and masses make it; the
state read back is the physics' own ``qpos`` / ``qvel``. Clocks as the kinematic sim:
``stepped`` advances one control period per command (:meth:`MujocoArm.tick` without one),
``realtime`` catches up with the wall clock on every read and command.

Drives disabled or in fault hold the arm still (the brakes), so nothing moves between
``connect`` and ``enable``. The drive checks of a real arm are made here too: a joint
further than ``following_error_limit_rad`` from its reference is a following-error fault;
a NaN or a MuJoCo bad-state warning in the physics is a fault naming the instability,
and the arm is held at its last finite state. Painting: the cell under the brush (the
``tcp`` site) is painted when the brush is within ``paint_distance_m`` of the canvas plane
over it; :meth:`MujocoArm.canvas_readout` lists every cell the brush entered, in order.

Fault injection (tests, rehearsals): :meth:`inject_connection_loss`,
:meth:`inject_drive_fault`, :meth:`inject_stuck_joint` (a friction the motor cannot
overcome), :meth:`inject_instability`; :meth:`clear_faults` undoes them.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import mujoco
import numpy as np

from npst_robot.drivers.base import Arm
from npst_robot.drivers.errors import ConnectionFailedError, ConnectionLostError, DriveFaultError
from npst_robot.drivers.mujoco.mjcf import TCP_SITE, CanvasSpec, ModelError, PhysicsSpec, build_mjcf
from npst_robot.drivers.mujoco.options import CLOCKS, MujocoOptions
from npst_robot.drivers.mujoco.physics import Brush, PositionLoop, bad_state, picture
from npst_robot.drivers.types import ArmConfig, JointState

__all__ = ["CLOCKS", "MujocoArm", "MujocoOptions"]

logger = logging.getLogger(__name__)

_last_warning: list[str] = [""]


def _warning(message: str) -> None:
    """MuJoCo's warnings go to our log (and are kept for the fault message), not to a
    MUJOCO_LOG.TXT in the working folder, which is MuJoCo's default."""
    _last_warning[0] = " ".join(str(message).split())
    logger.warning("mujoco: %s", _last_warning[0])


mujoco.set_mju_user_warning(_warning)

#: The realtime clock catches up at most this many control periods per call (a longer stall holds the arm).
_MAX_CATCH_UP = 50


class MujocoArm(Arm):
    """TEO's right arm in MuJoCo behind the common Arm interface. Options: :class:`MujocoOptions`."""

    backend_name = "mujoco"

    def __init__(self, config: ArmConfig | None = None, **options):
        super().__init__(config)
        opts = self.options = MujocoOptions(**options)
        self.clock = opts.clock
        self.physics = PhysicsSpec.from_config(self.config)
        self.canvas = CanvasSpec.from_toml(opts.canvas_config)
        self.model, self.model_source = self._load_model(opts.model_file)
        self.data = mujoco.MjData(self.model)
        n = self.n_joints
        lim = self.config.limits
        q0 = np.zeros(n) if opts.initial_position_rad is None else np.array(opts.initial_position_rad, dtype=float)
        if q0.shape != (n,):
            raise ValueError(f"initial_position_rad must have shape ({n},)")
        if opts.initial_position_rad is None:
            q0 = np.clip(q0, lim.lower_rad, lim.upper_rad)
        self.data.qpos[:] = q0
        mujoco.mj_forward(self.model, self.data)
        self._tcp = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, TCP_SITE)
        self._loop = PositionLoop(self.physics, self.control_period_s)
        self._loop.set_servos(self.model)
        self._tau_max = self._loop.torque_limit
        self.following_error_limit_rad = (self.physics.following_error_limit_rad
                                          if opts.following_error_limit_rad is None
                                          else float(opts.following_error_limit_rad))
        self._ref = q0.copy()
        self._ref_prev = q0.copy()
        self._good_qpos = q0.copy()
        self._t = 0.0
        self._wall_last: float | None = None
        self._sim_lock = threading.Lock()
        self._motion_enabled = False
        self._link_lost = False
        self._drive_fault: tuple[int | None, int, str] | None = None
        self._friction0 = self.model.dof_frictionloss.copy()
        self._brush = Brush(self.canvas, self._tcp, opts.paint_distance_m)
        self.painted_cells = self._brush.entered
        """Every cell the brush entered on the canvas (within paint_distance_m of the plane), in order."""
        self.commands_received = 0
        self.last_tracking_error_rad = np.zeros(n)
        """|reference - position| per joint at the end of the last control period."""

    # ---------------------------------------------------------- the model
    def _load_model(self, model_file) -> tuple["mujoco.MjModel", str]:
        source = str(self.config.extra.get("source", "<robot config>"))
        if model_file is None:
            xml, where = build_mjcf(self.config, self.canvas), f"the model generated from {source}"
        else:
            where = str(model_file)
            try:
                xml = Path(model_file).read_text()
            except OSError as err:
                raise ModelError(f"{where}: cannot read the MuJoCo model: {err.strerror or err}") from None
        try:
            model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as err:
            raise ModelError(f"{where}: MuJoCo rejected the model: {' '.join(str(err).split())}") from None
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(model.njnt)]
        driven = [int(model.actuator_trnid[i, 0]) for i in range(model.nu)
                  if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT]
        if (tuple(names) != tuple(self.joint_names) or model.nq != self.n_joints
                or driven != list(range(self.n_joints))):
            raise ModelError(f"{where}: the model's joints {names} (with {model.nu} actuators) are not the robot's "
                             f"{list(self.joint_names)}, one actuator each, in order (its gains are the robot TOML's)")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TCP_SITE) < 0:
            raise ModelError(f"{where}: the model has no {TCP_SITE!r} site (the brush)")
        return model, where

    # ---------------------------------------------------------- extra hooks
    @classmethod
    def realtime_options(cls, realtime: bool) -> dict:
        return {"clock": MujocoOptions.clock_for(realtime)}

    @property
    def is_stepped(self) -> bool:
        return self.clock == "stepped"

    # ------------------------------------------------------- far side (tests)
    @property
    def true_position_rad(self) -> np.ndarray:
        with self._sim_lock:
            self._integrate()
            return self.data.qpos.copy()

    @property
    def brush_position_m(self) -> np.ndarray:
        """The brush (``tcp`` site) in the base frame, from the physics."""
        with self._sim_lock:
            # the positions of the current qpos (a step leaves them one behind)
            mujoco.mj_kinematics(self.model, self.data)
            return self.data.site_xpos[self._tcp].copy()

    @property
    def sim_time_s(self) -> float:
        return self._t

    def tick(self, n: int = 1) -> None:
        """Advance a stepped clock by ``n`` control periods (no-op for realtime)."""
        if self.clock != "stepped":
            return
        with self._sim_lock:
            for _ in range(int(n)):
                self._advance_period()

    def clear_painted(self) -> None:
        """Forget the painted cells (a new canvas)."""
        with self._sim_lock:
            self._brush.clear()

    def inject_connection_loss(self) -> None:
        with self._sim_lock:
            self._integrate()
            self._link_lost = True
            self._hold()

    def inject_drive_fault(self, joint: int | str, code: int = 0x2310, description: str = "overcurrent") -> None:
        j = self._joint_index(joint)
        with self._sim_lock:
            self._integrate()
            self._drive_fault = (j, int(code), description)
            self._hold()

    def inject_stuck_joint(self, joint: int | str) -> None:
        """A joint the motor cannot move: dry friction above its torque limit."""
        j = self._joint_index(joint)
        with self._sim_lock:
            self._integrate()
            self.model.dof_frictionloss[j] = 10.0 * self._tau_max[j]

    def inject_instability(self, joint: int | str = 0) -> None:
        """The physics state goes bad (a NaN velocity on ``joint``), as a diverging model does."""
        j = self._joint_index(joint)
        with self._sim_lock:
            self._integrate()
            self.data.qvel[j] = np.nan

    def clear_faults(self) -> None:
        with self._sim_lock:
            self._link_lost = False
            self._drive_fault = None
            self.model.dof_frictionloss[:] = self._friction0

    # ----------------------------------------------------------------- hooks
    def _connect(self) -> None:
        if self._link_lost:
            raise ConnectionFailedError("mujoco arm: link is down (injected connection loss)")
        with self._sim_lock:
            self._wall_last = time.monotonic()
            self._hold()
            self._motion_enabled = False

    def _enable(self) -> None:
        with self._sim_lock:
            self._check_faults()
            self._integrate()
            self._hold()
            self._motion_enabled = True

    def _disable(self) -> None:
        with self._sim_lock:
            self._integrate()
            self._hold()
            self._motion_enabled = False

    def _read(self) -> JointState:
        with self._sim_lock:
            self._integrate()
            self._check_faults()
            return JointState(self.data.qpos.copy(), self.data.qvel.copy(), self._t)

    def _write_position(self, q_rad: np.ndarray) -> None:
        with self._sim_lock:
            self._integrate()
            self._check_faults()
            if not self._motion_enabled:
                raise DriveFaultError("mujoco arm: command while the simulated drives are disabled")
            self._ref_prev = self._ref.copy()
            self._ref = np.array(q_rad, dtype=float)
            self.commands_received += 1
            if self.clock == "stepped":
                self._advance_period()
            self._check_faults()

    def _stop(self) -> None:
        with self._sim_lock:
            self._integrate()
            self._hold()

    def _close(self) -> None:
        with self._sim_lock:
            self._integrate()
            self._hold()
            self._motion_enabled = False

    # ------------------------------------------------------------- internals
    def _hold(self) -> None:
        """The reference becomes where the arm is; the brakes hold it there while motion is off."""
        q = self.data.qpos.copy() if np.all(np.isfinite(self.data.qpos)) else self._good_qpos.copy()
        self.data.qpos[:] = q
        self.data.qvel[:] = 0.0
        self._ref = q.copy()
        self._ref_prev = q.copy()
        self._loop.reset()
        mujoco.mj_forward(self.model, self.data)

    def _integrate(self) -> None:
        if self.clock != "realtime" or self._wall_last is None:
            return
        now = time.monotonic()
        periods = int((now - self._wall_last) / self.control_period_s)
        if periods <= 0:
            return
        self._wall_last += periods * self.control_period_s
        if periods > _MAX_CATCH_UP:
            # a stall longer than a second: the drives hold (as a missed-SYNC watchdog would)
            self._t += (periods - _MAX_CATCH_UP) * self.control_period_s
            self._ref_prev = self._ref.copy()
            periods = _MAX_CATCH_UP
        for _ in range(periods):
            self._advance_period()

    def _moving(self) -> bool:
        return self._motion_enabled and not self._link_lost and self._drive_fault is None

    def _advance_period(self) -> None:
        """One control period: the position loop and the physics at every substep, then the checks."""
        if not self._moving():
            self._t += self.control_period_s
            return
        d, goal = self.data, self._ref
        self._loop.period(self.model, d, self._ref_prev, goal, on_substep=self._brush.touch)
        what = bad_state(d)  # once per period: MuJoCo flags (and resets) a bad state inside mj_step
        if what is not None:
            self._instability(what)
            return
        self._t += self.control_period_s
        self._ref_prev = goal.copy()
        self._good_qpos = d.qpos.copy()
        self.last_tracking_error_rad = np.abs(goal - d.qpos)
        bad = np.flatnonzero(self.last_tracking_error_rad > self.following_error_limit_rad)
        if bad.size:
            j = int(bad[0])
            self._drive_fault = (j, 0x8611, f"following error {self.last_tracking_error_rad[j]:.4f} rad exceeds "
                                            f"{self.following_error_limit_rad:.4f} rad")
            self._hold()

    def _instability(self, what: str) -> None:
        self.data.qpos[:] = self._good_qpos  # MuJoCo resets a bad state to the rest pose: the arm did not jump
        said = f"; MuJoCo: {_last_warning[0]}" if _last_warning[0] else ""
        _last_warning[0] = ""
        self._drive_fault = (None, 0x5000, f"physics instability ({what}) at t = {self._t:.3f} s{said}; "
                                           "the arm is held at its last finite state")
        self._hold()

    def render_picture(self, width: int = 640, height: int = 480):
        """The arm and the canvas (the painted cells red) from behind TEO's right shoulder, drawn
        offscreen; needs MUJOCO_GL=egl or osmesa (set before mujoco is imported)."""
        with self._sim_lock:
            return picture(self.model, self.data, self.painted_cells, width, height)

    def canvas_readout(self) -> list[tuple[int, int]]:
        with self._sim_lock:
            return list(self.painted_cells)

    def _check_faults(self) -> None:
        if self._link_lost:
            raise ConnectionLostError("mujoco arm: connection to the arm lost (injected connection loss)")
        if self._drive_fault is not None:
            j, code, desc = self._drive_fault
            who = f"drive of joint {self.joint_names[j]}" if j is not None else "physics"
            raise DriveFaultError(f"mujoco arm: {who} in fault: code 0x{code:04X} ({desc})")
