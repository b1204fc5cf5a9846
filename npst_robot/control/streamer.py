"""Stream a Cartesian move to an arm, one position-direct command per tick.

Each control tick (``period_s``, default 20 ms = TEO's SYNC period):

1. the next state of the planned ruckig trajectory (a TCP point);
2. warm-started position IK from the previous tick's solution;
3. ``arm.send_position_direct(q)`` (the driver's safety guard clamps it);
4. ``arm.read()`` for the joint log;
5. wait for the next tick: real-time mode sleeps to the deadline and counts
   missed deadlines; accelerated mode does not sleep (the simulator's stepped
   clock advances one period per command).

After the move the streamer holds the last command until the measured joints
settle, reads them, and maps the FK of the measured joints to the nearest
canvas cell: that is the cell a move *reached* (and the one to paint).

An IK failure or a driver error mid-move stops the arm (``arm.stop()``) and
raises :class:`MoveAborted` carrying the cause and every tick recorded so far.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from npst_robot.drivers.base import Arm
from npst_robot.drivers.errors import DriverError
from npst_robot.kinematics.canvas import Canvas, CanvasHit, Cell
from npst_robot.kinematics.ik import IKOptions, IKResult, PositionIK, ready_posture
from npst_robot.kinematics.model import ArmModel
from npst_robot.kinematics.moves import Move, MotionConfig, plan_cartesian_move, plan_joint_move


class IKFailure(RuntimeError):
    """The IK found no solution for a point on the planned trajectory."""

    def __init__(self, tick: int, target_m: np.ndarray, result: IKResult):
        self.tick = tick
        self.target_m = np.asarray(target_m)
        self.result = result
        super().__init__(
            f"IK failed at tick {tick} for point {np.round(self.target_m, 4).tolist()} m "
            f"(error {result.error_m * 1e3:.2f} mm after {result.iterations} iterations)"
        )


class MoveAborted(RuntimeError):
    """A move stopped before its end; ``partial`` holds every recorded tick."""

    def __init__(self, cause: BaseException, partial: "MoveResult"):
        self.cause = cause
        self.partial = partial
        super().__init__(f"move aborted after {partial.ticks} ticks: {cause}")


@dataclass(frozen=True)
class TimingStats:
    """Per-tick compute time (planner + IK + guard + driver) and deadlines."""

    ticks: int
    compute_s_p50: float
    compute_s_p99: float
    compute_s_max: float
    missed_deadlines: int

    @classmethod
    def from_samples(cls, compute_s, missed_deadlines: int = 0) -> "TimingStats":
        c = np.asarray(compute_s, dtype=float)
        if c.size == 0:
            return cls(0, 0.0, 0.0, 0.0, int(missed_deadlines))
        return cls(
            ticks=int(c.size),
            compute_s_p50=float(np.median(c)),
            compute_s_p99=float(np.percentile(c, 99)),
            compute_s_max=float(c.max()),
            missed_deadlines=int(missed_deadlines),
        )


@dataclass
class MoveResult:
    """What one streamed move did, tick by tick."""

    kind: str
    """``"cartesian"`` or ``"joint"``."""
    commanded_cell: Cell | None
    target: np.ndarray
    """Cartesian goal (m) for Cartesian moves, joint goal (rad) for joint moves."""
    planned_duration_s: float
    period_s: float
    ticks: int = 0
    compute_s: list = field(default_factory=list)
    """Per-tick compute time (s): trajectory sample + IK + send + read."""
    points_m: list = field(default_factory=list)
    """Per-tick commanded TCP point (m, planned trajectory)."""
    q_ik_rad: list = field(default_factory=list)
    """Per-tick IK solution (rad) before the driver's guard."""
    q_sent_rad: list = field(default_factory=list)
    """Per-tick command actually sent (rad), after the guard."""
    q_measured_rad: list = field(default_factory=list)
    """Per-tick measured joints (rad) read right after the command."""
    ik_iterations: list = field(default_factory=list)
    ik_failures: int = 0
    guard_clamped_ticks: int = 0
    """Ticks where the guard changed the IK solution (should stay 0)."""
    missed_deadlines: int = 0
    settle_ticks: int = 0
    reached_point_m: np.ndarray | None = None
    """FK of the measured joints after the move (m)."""
    reached: CanvasHit | None = None
    q_final_rad: np.ndarray | None = None
    """Measured joints after the move."""

    @property
    def reached_cell(self) -> Cell | None:
        return None if self.reached is None else self.reached.cell

    @property
    def success(self) -> bool:
        """Completed and, for a cell move, reached the commanded cell."""
        return self.q_final_rad is not None and (
            self.commanded_cell is None or self.reached_cell == self.commanded_cell
        )

    @property
    def timing(self) -> TimingStats:
        return TimingStats.from_samples(self.compute_s, self.missed_deadlines)

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-tick logs as arrays (ticks x dims)."""
        return {
            "compute_s": np.asarray(self.compute_s, dtype=float),
            "points_m": np.asarray(self.points_m, dtype=float).reshape(-1, 3),
            "q_ik_rad": np.asarray(self.q_ik_rad, dtype=float),
            "q_sent_rad": np.asarray(self.q_sent_rad, dtype=float),
            "q_measured_rad": np.asarray(self.q_measured_rad, dtype=float),
        }


class TickClock:
    """Tick deadlines every ``period_s``; real-time sleeps, accelerated does not."""

    def __init__(self, period_s: float, realtime: bool):
        self.period_s = float(period_s)
        self.realtime = bool(realtime)
        self._deadline: float | None = None

    def start(self) -> float:
        now = time.perf_counter()
        self._deadline = now + self.period_s
        return now

    def wait(self) -> bool:
        """Sleep until the next deadline; True when the deadline was already past."""
        if not self.realtime:
            return False
        if self._deadline is None:
            self.start()
            return False
        now = time.perf_counter()
        missed = now > self._deadline
        if missed:
            # Re-anchor: the next tick is one period from now, not a burst of catch-ups.
            self._deadline = now + self.period_s
            return True
        time.sleep(self._deadline - now)
        self._deadline += self.period_s
        return False


class CartesianStreamer:
    """Moves an (enabled) arm's TCP from cell to cell in straight lines.

    The streamer does not connect or enable the arm; the caller owns its
    lifecycle. ``realtime`` (default: ``motion.realtime``) picks the tick
    clock; use ``False`` with the simulator's stepped clock.
    """

    def __init__(
        self,
        arm: Arm,
        model: ArmModel,
        canvas: Canvas,
        motion: MotionConfig | None = None,
        ik_options: IKOptions | None = None,
        realtime: bool | None = None,
        log_measured: bool = True,
    ):
        self.arm = arm
        self.model = model
        self.canvas = canvas
        self.motion = motion if motion is not None else MotionConfig()
        self.period_s = self.motion.period_s
        self.realtime = self.motion.realtime if realtime is None else bool(realtime)
        self.ik = PositionIK(model, ik_options or IKOptions(), q_seed=canvas.ready_seed_rad)
        self.log_measured = log_measured
        self.workspace_m = canvas.bounds_m(self.motion.workspace_margin_m)
        self._q_cmd: np.ndarray | None = None
        self.clock = TickClock(self.period_s, self.realtime)

    # ------------------------------------------------------------- public API

    def ready_posture_rad(self) -> np.ndarray:
        """A well-conditioned posture with the TCP at the canvas centre."""
        res = ready_posture(self.model, self.canvas.centre, np.asarray(self.canvas.ready_seed_rad))
        if not res.success:
            raise IKFailure(0, self.canvas.centre, res)
        return res.q

    def go_ready(self) -> MoveResult:
        """Joint-space move from wherever the arm is to :meth:`ready_posture_rad`."""
        return self.move_joints(self.ready_posture_rad())

    def move_joints(self, q_goal_rad) -> MoveResult:
        """A straight joint-space move to ``q_goal_rad`` (inside the IK limits)."""
        q_goal = np.asarray(q_goal_rad, dtype=float)
        if not self.model.within_limits(q_goal, self.model.config.limit_margin_rad):
            raise ValueError("joint goal is outside the soft limits minus the margin")
        q_start = self._start_q()
        move = plan_joint_move(
            q_start, q_goal, self.model.max_velocity_rad_s, self.motion.joint, self.period_s,
            self.model.lower_rad, self.model.upper_rad,
        )
        result = MoveResult("joint", None, q_goal, move.duration_s, self.period_s)
        self._stream(move, result, joint_space=True)
        self.ik.q_last = self._q_cmd.copy()
        return result

    def move_to_cell(self, cell) -> MoveResult:
        """Straight TCP line to the centre of ``cell``; reports the cell reached."""
        cell = self.canvas.check_cell(cell)
        return self.move_to_point(self.canvas.cell_centre(cell), commanded_cell=cell)

    def move_to_point(self, point_m, commanded_cell: Cell | None = None) -> MoveResult:
        """Straight TCP line to ``point_m`` (inside the canvas workspace box)."""
        q_start = self._start_q()
        start = self.model.tcp_position(q_start)
        move = plan_cartesian_move(start, point_m, self.motion.cartesian, self.period_s, self.workspace_m)
        result = MoveResult("cartesian", commanded_cell, move.goal.copy(), move.duration_s, self.period_s)
        self.ik.q_last = q_start
        self._stream(move, result, joint_space=False)
        return result

    def reached(self) -> tuple[np.ndarray, np.ndarray, CanvasHit]:
        """Measured joints, their TCP point and the nearest cell, now."""
        q = np.asarray(self.arm.read().position_rad, dtype=float)
        p = self.model.tcp_position(q)
        return q, p, self.canvas.nearest_cell(p)

    def forget_command(self) -> None:
        """Start the next move from the measured joints (after a stop or a manual move)."""
        self._q_cmd = None

    # -------------------------------------------------------------- internals

    def _start_q(self) -> np.ndarray:
        if self._q_cmd is None:
            self._q_cmd = np.asarray(self.arm.read().position_rad, dtype=float).copy()
        return self._q_cmd.copy()

    def _abort(self, cause: BaseException, result: MoveResult) -> MoveAborted:
        try:
            self.arm.stop()
        except Exception:  # noqa: BLE001 - the link may be gone; the cause is what matters
            pass
        self._q_cmd = None
        return MoveAborted(cause, result)

    def _stream(self, move: Move, result: MoveResult, joint_space: bool) -> None:
        arm, ik, clock = self.arm, self.ik, self.clock
        clock.start()
        q_prev = self._q_cmd
        for k in range(1, move.n_ticks + 1):
            t0 = time.perf_counter()
            pos, _, _ = move.state_at_tick(k)
            if joint_space:
                q_target = pos
                point = self.model.tcp_position(pos)
                iterations = 0
            else:
                sol = ik.solve(pos, q_prev)
                point = pos
                iterations = sol.iterations
                if not sol.success:
                    result.ik_failures += 1
                    raise self._abort(IKFailure(k, pos, sol), result)
                q_target = sol.q
            try:
                q_sent = arm.send_position_direct(q_target)
                q_meas = arm.read().position_rad if self.log_measured else None
            except DriverError as err:
                raise self._abort(err, result) from err
            compute = time.perf_counter() - t0
            q_prev = q_sent
            self._q_cmd = q_sent
            result.ticks = k
            result.compute_s.append(compute)
            result.points_m.append(point)
            result.q_ik_rad.append(q_target)
            result.q_sent_rad.append(q_sent)
            if q_meas is not None:
                result.q_measured_rad.append(np.asarray(q_meas, dtype=float).copy())
            result.ik_iterations.append(iterations)
            if not np.array_equal(q_sent, q_target):
                result.guard_clamped_ticks += 1
            if clock.wait():
                result.missed_deadlines += 1
        self._settle(result)

    def _settle(self, result: MoveResult) -> None:
        arm = self.arm
        q_hold = self._q_cmd
        tol = self.motion.settle_tolerance_rad
        try:
            q_meas = np.asarray(arm.read().position_rad, dtype=float)
            while result.settle_ticks < self.motion.settle_max_ticks and np.max(np.abs(q_meas - q_hold)) > tol:
                arm.send_position_direct(q_hold)
                result.settle_ticks += 1
                self.clock.wait()
                q_meas = np.asarray(arm.read().position_rad, dtype=float)
        except DriverError as err:
            raise self._abort(err, result) from err
        p = self.model.tcp_position(q_meas)
        result.q_final_rad = q_meas
        result.reached_point_m = p
        result.reached = self.canvas.nearest_cell(p)
