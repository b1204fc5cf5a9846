"""The embodied grid-paint env: every step is a real, smoothed move of the arm.

    rig = open_rig(RigConfig(backend="sim"))          # connected, enabled, stepped clock
    env = EmbodiedGridEnv(rig.streamer)
    obs, info = env.reset()          # joint move to the ready posture, then onto the start cell
    obs, r, term, trunc, info = env.step(3)   # a straight TCP line one cell to the right

Same observation and action spaces as ``npst/GridPaint-v0``; the wrapped
:class:`GridPaintEnv` is ``env.unwrapped`` (so ``env.unwrapped.state``
works). The step's action picks the *commanded* cell (the grid's own rule: a
move into a wall stays put, and then the arm does not move); the streamer
moves the TCP there and the cell painted is the one the *measured*
end-effector reached (FK of the measured joints), through
``GridPaintEnv.paint_cell``.

Per step the info carries the recorder's keys (``commanded_cell``,
``reached_cell``, ``joint_position_rad``, ``ee_position_m``) and ``move``
(ticks, planned duration, per-tick compute p50 / max, missed deadlines).
Every tick of every move lands in :attr:`EmbodiedGridEnv.joint_log`.

A backend failure (lost link, drive fault, IK failure, a stop) mid-move
raises :class:`BackendFailure` with the cause; the steps so far stay in
:attr:`steps` and the partial move's ticks in :attr:`joint_log`. Any other
interruption of a move (Ctrl-C) stops the arm before it propagates.

The env does not own the arm's lifecycle (connect / enable / disconnect)
unless given ``close_arm=True``; then ``close()`` disconnects it. Each
painted cell goes to the arm's :meth:`~npst_robot.drivers.Arm.on_cell_painted`
hook (YARP shows it on the painting screen); once the hook answers ``False``
it is not called again.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np

from npst_robot.control.rig import RigConfig, open_rig
from npst_robot.control.streamer import CartesianStreamer, IKFailure, MoveAborted, MoveResult
from npst_robot.drivers import DriverError
from npst_robot.envs.grid_paint import GridPaintEnv, grid_step
from npst_robot.kinematics.moves import MovePlanningError

JOINT_LOG_FIELDS = ("step", "move", "tick", "t_s", "compute_s")
"""Scalar columns of a joint-log row; then q_sent_rad, q_measured_rad and point_m vectors."""


class BackendFailure(RuntimeError):
    """The arm failed during a step; ``cause`` is the driver's (or IK's) error."""

    def __init__(self, cause: BaseException, step: int, commanded_cell=None):
        self.cause = cause
        self.step = step
        self.commanded_cell = commanded_cell
        root = cause.cause if isinstance(cause, MoveAborted) else cause
        self.root_cause = root
        where = f" moving to cell {tuple(commanded_cell)}" if commanded_cell is not None else ""
        super().__init__(f"backend failure at step {step}{where}: {type(root).__name__}: {root}")


@dataclass
class StepRecord:
    """What one embodied step did."""

    step: int
    action: int
    commanded_cell: tuple[int, int]
    reached_cell: tuple[int, int]
    joint_position_rad: np.ndarray
    ee_position_m: np.ndarray
    ticks: int
    planned_duration_s: float
    compute_s_p50: float
    compute_s_max: float
    missed_deadlines: int
    on_canvas: bool
    tool_error_m: float = 0.0
    """The largest distance, over the move's ticks, between the tool point of the command sent and
    that of the joints measured right after it (0 where the arm follows exactly: the kinematic sim)."""
    joint_error_max_rad: float = 0.0
    """The largest |sent - measured| over the move's ticks and joints."""
    settle_ticks: int = 0
    """Ticks spent after the move holding its last command until the joints were within the settle tolerance."""

    def move_info(self) -> dict:
        return {"ticks": self.ticks, "planned_duration_s": self.planned_duration_s,
                "compute_s_p50": self.compute_s_p50, "compute_s_max": self.compute_s_max,
                "missed_deadlines": self.missed_deadlines, "on_canvas": self.on_canvas,
                "tool_error_m": self.tool_error_m, "joint_error_max_rad": self.joint_error_max_rad,
                "settle_ticks": self.settle_ticks}


class EmbodiedGridEnv(gymnasium.Wrapper):
    """A :class:`GridPaintEnv` whose steps are streamed to an arm."""

    def __init__(self, streamer: CartesianStreamer, env: GridPaintEnv | None = None,
                 close_arm: bool = False, **env_kwargs):
        base = env if env is not None else GridPaintEnv(**env_kwargs)
        super().__init__(base)
        self.streamer = streamer
        self.arm = streamer.arm
        self.close_arm = close_arm
        canvas, grid = streamer.canvas, base.unwrapped.config
        if (canvas.rows, canvas.cols) != (grid.size, grid.size):
            raise ValueError(f"canvas is {canvas.rows}x{canvas.cols} cells, the grid {grid.size}x{grid.size}")
        self.steps: list[StepRecord] = []
        self.joint_log: list[dict] = []
        self._readout_from: int | None = None
        self._move_no = 0
        self._t_s = 0.0
        self._at_ready = False
        self._screen_ok = True

    # ------------------------------------------------------------------ gym API

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset the grid; move the arm (ready posture first, once) onto the start cell."""
        obs, info = self.env.reset(seed=seed, options=options)
        self.steps, self.joint_log = [], []
        self._move_no, self._t_s = 0, 0.0
        start = tuple(self.env.unwrapped.config.start)
        if not self._at_ready:
            self._move(lambda: self.streamer.go_ready(), step=0, commanded=None)
            self._at_ready = True
        result = self._move(lambda: self.streamer.move_to_cell(start), step=0, commanded=start)
        readout = self.arm.canvas_readout()
        self._readout_from = None if readout is None else max(0, len(readout) - 1)  # from the start cell on
        info = dict(info)
        info.update(commanded_cell=start, reached_cell=tuple(result.reached_cell),
                    joint_position_rad=np.asarray(result.q_final_rad),
                    ee_position_m=np.asarray(result.reached_point_m))
        return obs, info

    def step(self, action):
        base = self.env.unwrapped
        if not base.action_space.contains(action):
            raise ValueError(f"EmbodiedGridEnv: invalid action {action!r}; valid: 0 up, 1 down, 2 left, 3 right")
        state = base.state
        if (state.row, state.col) == base.config.target or state.step >= base.config.max_steps:
            raise RuntimeError("EmbodiedGridEnv: episode is over; call reset()")
        step_no = state.step + 1
        commanded = grid_step(state.row, state.col, int(action), base.config.size)
        if commanded == (state.row, state.col):
            record = self._stay(step_no, int(action), commanded)
        else:
            result = self._move(lambda: self.streamer.move_to_cell(commanded), step=step_no, commanded=commanded)
            record = self._record(step_no, int(action), commanded, result)
        self.steps.append(record)
        self._publish(record.reached_cell)
        obs, reward, term, trunc, info = base.paint_cell(*record.reached_cell)
        info = dict(info)
        info.update(commanded_cell=record.commanded_cell, reached_cell=record.reached_cell,
                    joint_position_rad=record.joint_position_rad, ee_position_m=record.ee_position_m,
                    move=record.move_info())
        return obs, reward, term, trunc, info

    def canvas_readout(self) -> list[tuple[int, int]] | None:
        """The cells the arm's backend saw painted since the episode's start cell (the physics'
        brush on mujoco), in order; None where the backend cannot tell."""
        readout = self.arm.canvas_readout()
        if readout is None or self._readout_from is None:
            return None
        return [tuple(c) for c in readout[self._readout_from:]]

    def close(self):
        try:
            super().close()
        finally:
            if self.close_arm:
                self.arm.disconnect()

    # ---------------------------------------------------------------- internals

    def stop_arm(self) -> None:
        """Hold the arm where it is now (best effort; the link may be gone)."""
        try:
            self.arm.stop()
        except Exception:  # noqa: BLE001 - stopping must never raise over the real cause
            pass
        self.streamer.forget_command()

    def _publish(self, cell) -> None:
        """Tell the arm which cell was painted (YARP: the painting screen)."""
        if not self._screen_ok:
            return
        try:
            # A missing screen is reported once (by the driver), then no longer asked for.
            self._screen_ok = bool(self.arm.on_cell_painted((int(cell[0]), int(cell[1]))))
        except Exception:  # noqa: BLE001 - the screen is optional; painting goes on without it
            self._screen_ok = False

    def _move(self, do, step: int, commanded) -> MoveResult:
        self._move_no += 1
        try:
            result = do()
        except MoveAborted as err:
            self._log_ticks(err.partial, step)
            raise BackendFailure(err, step, commanded) from err
        except (DriverError, IKFailure, MovePlanningError) as err:
            self.stop_arm()
            raise BackendFailure(err, step, commanded) from err
        except BaseException:
            # Ctrl-C (or anything else) mid-move: hold the arm before unwinding.
            self.stop_arm()
            raise
        self._log_ticks(result, step)
        return result

    def _log_ticks(self, result: MoveResult, step: int) -> None:
        a = result.arrays()
        n = result.ticks
        meas = a["q_measured_rad"]
        for k in range(n):
            self._t_s += result.period_s
            self.joint_log.append({
                "step": step, "move": self._move_no, "tick": k + 1, "t_s": round(self._t_s, 6),
                "compute_s": float(a["compute_s"][k]),
                "q_sent_rad": a["q_sent_rad"][k], "q_measured_rad": meas[k] if k < len(meas) else None,
                "point_m": a["points_m"][k],
            })

    def _tracking(self, result: MoveResult) -> tuple[float, float]:
        """(tool_error_m, joint_error_max_rad) of a move: commanded against measured, tick by tick."""
        a = result.arrays()
        sent, meas = a["q_sent_rad"], a["q_measured_rad"]
        n = min(len(sent), len(meas))
        if n == 0:
            return 0.0, 0.0
        joint = float(np.max(np.abs(sent[:n] - meas[:n])))
        if joint == 0.0:
            return 0.0, 0.0
        model = self.streamer.model
        tool = max(float(np.linalg.norm(model.tcp_position(sent[k]) - model.tcp_position(meas[k]))) for k in range(n))
        return tool, joint

    def _record(self, step: int, action: int, commanded, result: MoveResult) -> StepRecord:
        timing = result.timing
        tool_error, joint_error = self._tracking(result)
        return StepRecord(
            step=step, action=action, commanded_cell=tuple(commanded), reached_cell=tuple(result.reached_cell),
            joint_position_rad=np.asarray(result.q_final_rad, dtype=float),
            ee_position_m=np.asarray(result.reached_point_m, dtype=float), ticks=result.ticks,
            planned_duration_s=float(result.planned_duration_s), compute_s_p50=timing.compute_s_p50,
            compute_s_max=timing.compute_s_max, missed_deadlines=timing.missed_deadlines,
            on_canvas=bool(result.reached.on_canvas), tool_error_m=tool_error, joint_error_max_rad=joint_error,
            settle_ticks=int(result.settle_ticks),
        )

    def _stay(self, step: int, action: int, commanded) -> StepRecord:
        """A move into a wall: the arm holds; the reached cell is measured now."""
        try:
            q, p, hit = self.streamer.reached()
        except DriverError as err:
            self.stop_arm()
            raise BackendFailure(err, step, commanded) from err
        return StepRecord(step=step, action=action, commanded_cell=tuple(commanded), reached_cell=tuple(hit.cell),
                          joint_position_rad=np.asarray(q, dtype=float), ee_position_m=np.asarray(p, dtype=float),
                          ticks=0, planned_duration_s=0.0, compute_s_p50=0.0, compute_s_max=0.0,
                          missed_deadlines=0, on_canvas=bool(hit.on_canvas))


def joint_log_csv(rows: list[dict], joint_names) -> str:
    """The per-tick joint log as CSV text (one row per control tick)."""
    names = list(joint_names)
    header = list(JOINT_LOG_FIELDS) + [f"q_sent_{n}_rad" for n in names] + \
        [f"q_measured_{n}_rad" for n in names] + ["tcp_x_m", "tcp_y_m", "tcp_z_m"]
    lines = [",".join(header)]
    nan = [float("nan")] * len(names)
    for r in rows:
        meas = r["q_measured_rad"] if r["q_measured_rad"] is not None else nan
        vals = [str(r["step"]), str(r["move"]), str(r["tick"]), f"{r['t_s']:.6g}", f"{r['compute_s']:.6g}"]
        vals += [f"{v:.9g}" for v in r["q_sent_rad"]] + [f"{v:.9g}" for v in meas]
        vals += [f"{v:.9g}" for v in r["point_m"]]
        lines.append(",".join(vals))
    return "\n".join(lines) + "\n"


def open_embodied(rig_cfg: RigConfig | None = None, realtime: bool | None = None,
                  **env_kwargs) -> EmbodiedGridEnv:
    """Open the rig of ``rig_cfg`` (default: the stepped sim) and wrap its
    streamer; ``env.close()`` disconnects the arm.

    ``realtime`` overrides the config's clock (None: ``rig_cfg.realtime``).
    """
    rig = open_rig(rig_cfg or RigConfig(), realtime)
    return EmbodiedGridEnv(rig.streamer, close_arm=True, **env_kwargs)
