"""Jerk-limited state-to-state moves planned with ruckig (community build).

A move from rest to rest along a straight line, sampled once per control
tick. Cartesian moves run in (x, y, z); joint moves (to get onto the canvas)
in joint space. Both use ``Synchronization.Phase``, so every degree of
freedom follows the same normalised profile and the path is a straight line.

Limits. The community build silently ignores ``min_position`` /
``max_position`` and sends intermediate waypoints to a cloud service, so
moves here are single state-to-state segments and position limits are
checked by us: :func:`plan_cartesian_move` refuses a trajectory whose
position extrema leave the allowed workspace box. For a Cartesian move the
per-axis velocity / acceleration / jerk limits are the configured limits
scaled by the line's direction cosines, so the limits hold for the *norm*
of the Cartesian velocity, acceleration and jerk (not per axis, where a
diagonal move would go sqrt(3) times faster).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory

from npst_robot.paths import config_dir
from npst_robot.schema import MotionFile, load_toml, validate


class MovePlanningError(ValueError):
    """A move could not be planned (invalid input, or it leaves the workspace)."""


# ------------------------------------------------------------------ config


@dataclass(frozen=True)
class CartesianLimits:
    """Limits on the TCP's Cartesian motion (norms of the vectors)."""

    max_velocity_m_s: float = 0.10
    max_acceleration_m_s2: float = 0.50
    max_jerk_m_s3: float = 5.0

    def __post_init__(self):
        if min(self.max_velocity_m_s, self.max_acceleration_m_s2, self.max_jerk_m_s3) <= 0:
            raise ValueError(f"Cartesian limits must be positive: {self}")


@dataclass(frozen=True)
class JointMoveLimits:
    """Limits for joint-space moves (e.g. to the ready posture)."""

    velocity_fraction: float = 0.3
    """Fraction of each joint's drive velocity limit."""
    max_acceleration_rad_s2: float = 1.0
    max_jerk_rad_s3: float = 5.0

    def __post_init__(self):
        if not 0 < self.velocity_fraction <= 1 or self.max_acceleration_rad_s2 <= 0 or self.max_jerk_rad_s3 <= 0:
            raise ValueError(f"invalid joint move limits: {self}")


@dataclass(frozen=True)
class MotionConfig:
    """How the streamer moves: tick period, limits, settling."""

    period_s: float = 0.02
    """Control tick (TEO's SYNC / CSP period)."""
    cartesian: CartesianLimits = field(default_factory=CartesianLimits)
    joint: JointMoveLimits = field(default_factory=JointMoveLimits)
    workspace_margin_m: float = 0.05
    """Cartesian moves must stay inside the canvas box grown by this much."""
    settle_max_ticks: int = 25
    """After a move, wait at most this many ticks for the measured joints to settle."""
    settle_tolerance_rad: float = 0.002
    """Settled when every joint is this close to the last command."""
    realtime: bool = True
    """Sleep to each tick's deadline; False runs ticks back to back (stepped sim clock)."""

    def __post_init__(self):
        if self.period_s <= 0 or self.workspace_margin_m < 0 or self.settle_max_ticks < 0:
            raise ValueError(f"invalid motion config: {self}")


def default_motion_config_path() -> Path:
    return config_dir() / "motion.toml"


def motion_config_from_dict(doc: dict) -> MotionConfig:
    cart = doc.get("cartesian", {})
    joint = doc.get("joint", {})
    settle = doc.get("settle", {})
    base = MotionConfig()
    return MotionConfig(
        period_s=float(doc.get("period_s", base.period_s)),
        cartesian=CartesianLimits(**{k: float(v) for k, v in cart.items() if k != "workspace_margin_m"}),
        joint=JointMoveLimits(**{k: float(v) for k, v in joint.items()}),
        workspace_margin_m=float(cart.get("workspace_margin_m", base.workspace_margin_m)),
        settle_max_ticks=int(settle.get("max_ticks", base.settle_max_ticks)),
        settle_tolerance_rad=float(settle.get("tolerance_rad", base.settle_tolerance_rad)),
        realtime=bool(doc.get("realtime", base.realtime)),
    )


def load_motion_config(path: str | Path | None = None, **overrides) -> MotionConfig:
    """Read ``config/motion.toml`` (or ``path``); keyword overrides (e.g.
    ``period_s=0.01``, ``realtime=False``) replace top-level fields."""
    path = Path(path) if path is not None else default_motion_config_path()
    doc = load_toml(path, "motion config")
    validate(MotionFile, doc, path)  # ConfigError naming the file, the table and the key
    cfg = motion_config_from_dict(doc)
    overrides = {k: v for k, v in overrides.items() if v is not None}
    return replace(cfg, **overrides) if overrides else cfg


# ------------------------------------------------------------------- moves


class Move:
    """A planned rest-to-rest trajectory, sampled on the tick grid.

    Tick ``k`` (1-based) is the state at ``min(k * period_s, duration_s)``;
    the last tick, :attr:`n_ticks`, lands exactly on the goal.
    """

    def __init__(self, trajectory: Trajectory, start, goal, period_s: float):
        self.trajectory = trajectory
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self.period_s = float(period_s)
        self.duration_s = float(trajectory.duration)
        self.n_ticks = max(1, math.ceil(self.duration_s / self.period_s - 1e-9))

    def state_at_tick(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) at tick ``k``."""
        t = min(k * self.period_s, self.duration_s)
        if k >= self.n_ticks:
            return self.goal.copy(), np.zeros_like(self.goal), np.zeros_like(self.goal)
        p, v, a = self.trajectory.at_time(t)
        return np.asarray(p), np.asarray(v), np.asarray(a)

    def position_extrema(self) -> tuple[np.ndarray, np.ndarray]:
        ext = self.trajectory.position_extrema
        return np.array([b.min for b in ext]), np.array([b.max for b in ext])


def _plan(start, goal, max_v, max_a, max_j, period_s) -> Move:
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    if start.shape != goal.shape or start.ndim != 1:
        raise MovePlanningError(f"start {start.shape} and goal {goal.shape} must be equal 1-D shapes")
    if not (np.all(np.isfinite(start)) and np.all(np.isfinite(goal))):
        raise MovePlanningError("move start and goal must be finite")
    n = start.size
    inp = InputParameter(n)
    inp.current_position = start.tolist()
    inp.current_velocity = [0.0] * n
    inp.current_acceleration = [0.0] * n
    inp.target_position = goal.tolist()
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = np.broadcast_to(max_v, n).tolist()
    inp.max_acceleration = np.broadcast_to(max_a, n).tolist()
    inp.max_jerk = np.broadcast_to(max_j, n).tolist()
    inp.synchronization = Synchronization.Phase
    traj = Trajectory(n)
    try:
        result = Ruckig(n).calculate(inp, traj)
    except (RuckigError, ValueError) as exc:
        raise MovePlanningError(f"ruckig refused the move: {exc}") from exc
    if result not in (Result.Working, Result.Finished):
        raise MovePlanningError(f"ruckig could not plan the move: {result}")
    return Move(traj, start, goal, period_s)


def plan_cartesian_move(
    start_m,
    goal_m,
    limits: CartesianLimits,
    period_s: float,
    workspace_m: tuple[np.ndarray, np.ndarray] | None = None,
) -> Move:
    """A straight TCP line from ``start_m`` to ``goal_m`` (both at rest).

    ``workspace_m`` = (lower, upper) box: the whole trajectory must stay
    inside it, else :class:`MovePlanningError`.
    """
    start = np.asarray(start_m, dtype=float).reshape(3)
    goal = np.asarray(goal_m, dtype=float).reshape(3)
    delta = goal - start
    length = float(np.linalg.norm(delta))
    if length > 0:
        cosines = np.abs(delta) / length
        # Axes that (almost) do not move keep the full limit; phase sync holds them still.
        scale = np.where(cosines > 1e-9, cosines, 1.0)
    else:
        scale = np.ones(3)
    if workspace_m is not None:
        lo, hi = (np.asarray(b, dtype=float) for b in workspace_m)
        for name, p in (("start", start), ("goal", goal)):
            if np.any(p < lo) or np.any(p > hi):
                raise MovePlanningError(f"move {name} {np.round(p, 4)} is outside the workspace box")
    move = _plan(
        start,
        goal,
        limits.max_velocity_m_s * scale,
        limits.max_acceleration_m_s2 * scale,
        limits.max_jerk_m_s3 * scale,
        period_s,
    )
    if workspace_m is not None:
        pmin, pmax = move.position_extrema()
        if np.any(pmin < lo - 1e-9) or np.any(pmax > hi + 1e-9):
            raise MovePlanningError("the planned trajectory leaves the workspace box")
    return move


def plan_joint_move(
    q_start,
    q_goal,
    max_velocity_rad_s,
    limits: JointMoveLimits,
    period_s: float,
    lower_rad=None,
    upper_rad=None,
) -> Move:
    """A straight joint-space move; refuses goals (or extrema) outside the limits given."""
    vel = np.asarray(max_velocity_rad_s, dtype=float) * limits.velocity_fraction
    move = _plan(q_start, q_goal, vel, limits.max_acceleration_rad_s2, limits.max_jerk_rad_s3, period_s)
    if lower_rad is not None and upper_rad is not None:
        pmin, pmax = move.position_extrema()
        if np.any(pmin < np.asarray(lower_rad) - 1e-9) or np.any(pmax > np.asarray(upper_rad) + 1e-9):
            raise MovePlanningError("the joint move leaves the joint limits")
    return move
