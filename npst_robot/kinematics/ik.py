"""Position-only inverse kinematics: damped least squares with full steps.

One iteration, with ``e = target - p(q)`` and ``J = dp/dq`` (3 x 6):

    dq = J^T (J J^T + lambda I)^-1 e          (full step, no dt factor)
    dq <- dq * min(1, max_step_rad / |dq|)      (step-norm clamp)
    q  <- clip(q + dq, lower + margin, upper - margin)

Joints that sit on a bound and whose step pushes further out are frozen for
that iteration (their Jacobian column is zeroed and the step recomputed), so
the remaining joints do the work instead of the solver stalling on the clamp.

The arm has three redundant degrees of freedom for a position target. The
minimum-norm step keeps a warm-started solution close to the previous one
(what a streamed trajectory needs); a small, step-bounded null-space term
pulls the redundant joints toward a preferred posture (mid-range by
default), which keeps the elbow off its limit at the top of the canvas
(worst margin on the default canvas: 15 deg instead of the 5 deg clamp).

Warm-started along a trajectory the solver converges in 1-3 iterations.
Targets out of reach end with ``success=False`` after at most
``max_iterations`` iterations: :func:`solve_position_ik` never raises for an
unreachable target (only for malformed input).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from npst_robot.kinematics.model import ArmModel


@dataclass(frozen=True)
class IKOptions:
    """Damped-least-squares settings."""

    tolerance_m: float = 1e-5
    """Success when the TCP is this close to the target."""
    max_iterations: int = 50
    """Iteration cap; reaching it without meeting the tolerance is a failure."""
    damping: float = 1e-6
    """lambda added to J J^T (m^2); small keeps steps full, non-zero keeps them finite."""
    max_step_rad: float = 0.3
    """Largest joint step norm per iteration."""
    posture_gain: float = 0.05
    """Null-space pull toward the preferred posture per iteration (0 turns it off)."""
    posture_max_step_rad: float = 0.005
    """Largest null-space step norm per iteration; bounds the self-motion a
    streamed solve adds to each tick (0.005 rad per 20 ms tick = 0.25 rad/s)."""

    def __post_init__(self):
        if (
            self.tolerance_m <= 0
            or self.max_iterations < 1
            or self.damping < 0
            or self.max_step_rad <= 0
            or self.posture_gain < 0
            or self.posture_max_step_rad < 0
        ):
            raise ValueError(f"invalid IK options: {self}")


@dataclass(frozen=True)
class IKResult:
    """Outcome of one solve. ``q`` is always inside the IK limits."""

    q: np.ndarray
    success: bool
    error_m: float
    iterations: int


def preferred_posture(model: ArmModel) -> np.ndarray:
    """Default null-space target: the middle of each joint's IK range."""
    return 0.5 * (model.ik_lower_rad + model.ik_upper_rad)


def solve_position_ik(
    model: ArmModel,
    target_m,
    q_init,
    options: IKOptions = IKOptions(),
    q_preferred=None,
) -> IKResult:
    """Joint positions that put the TCP at ``target_m`` (x, y, z in the base frame).

    ``q_init`` is the warm start (typically the previous solution); it is
    clamped into the IK limits first. ``q_preferred`` (default: mid-range)
    is the posture the redundant joints drift toward, in the null space of
    the position task, at most ``posture_max_step_rad`` per iteration.
    """
    target = np.asarray(target_m, dtype=float).reshape(3)
    if not math.isfinite(float(target[0] + target[1] + target[2])):
        raise ValueError(f"IK target must be finite, got {target}")
    lo, hi = model.ik_lower_rad, model.ik_upper_rad
    q = np.minimum(np.maximum(np.asarray(q_init, dtype=float).reshape(model.nq), lo), hi)
    lam = options.damping
    tol = options.tolerance_m
    max_step = options.max_step_rad
    k_post = options.posture_gain
    post_step = options.posture_max_step_rad
    q_pref = preferred_posture(model) if q_preferred is None else np.asarray(q_preferred, dtype=float)
    err_norm = math.inf
    # Plain floats and few numpy calls per iteration: at this size the
    # Python overhead, not the arithmetic, is the cost.
    for it in range(options.max_iterations + 1):
        p, jac = model.position_and_jacobian(q)
        err = target - p
        err_norm = math.sqrt(float(err @ err))
        if err_norm <= tol:
            return IKResult(q, True, err_norm, it)
        if it == options.max_iterations:
            break
        dq, pinv = _dls_step(jac, err, lam)
        # Freeze joints pinned on a bound that the step pushes further out
        # (checked in full only when some joint sits on a bound at all).
        at_lo, at_hi = q <= lo, q >= hi
        any_blocked = False
        if at_lo.any() or at_hi.any():
            blocked = (at_lo & (dq < 0)) | (at_hi & (dq > 0))
            any_blocked = bool(blocked.any())
        if any_blocked:
            jac = jac.copy()
            jac[:, blocked] = 0.0
            dq, pinv = _dls_step(jac, err, lam)
        norm = math.sqrt(float(dq @ dq))
        if norm > max_step:
            dq *= max_step / norm
        if k_post > 0.0:
            dn = k_post * (q_pref - q)
            dn -= pinv @ (jac @ dn)  # project onto the position task's null space
            if any_blocked:
                dn[blocked] = 0.0
            n_norm = math.sqrt(float(dn @ dn))
            if n_norm > post_step:
                dn *= post_step / n_norm
            dq += dn
        q = np.minimum(np.maximum(q + dq, lo), hi)
    return IKResult(q, False, err_norm, options.max_iterations)


def _dls_step(jac, err, lam):
    """Damped pseudo-inverse ``J^T (J J^T + lam I)^-1`` and the step it gives."""
    a = (jac @ jac.T).tolist()
    a[0][0] += lam
    a[1][1] += lam
    a[2][2] += lam
    pinv = jac.T @ _inv3(a)
    return pinv @ err, pinv


def _inv3(a) -> np.ndarray:
    """Inverse of a 3x3 matrix given as nested lists (cofactors; 2-3x faster than
    ``np.linalg.inv`` at this size, which matters at ~20 solves per tick budget)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    c00 = a11 * a22 - a12 * a21
    c01 = a02 * a21 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c10 = a12 * a20 - a10 * a22
    c11 = a00 * a22 - a02 * a20
    c12 = a02 * a10 - a00 * a12
    c20 = a10 * a21 - a11 * a20
    c21 = a01 * a20 - a00 * a21
    c22 = a00 * a11 - a01 * a10
    det = a00 * c00 + a01 * c10 + a02 * c20
    return np.array(((c00, c01, c02), (c10, c11, c12), (c20, c21, c22))) / det


def ready_posture(
    model: ArmModel,
    target_m,
    q_seed,
    q_preferred=None,
    iterations: int = 400,
    tolerance_m: float = 1e-5,
) -> IKResult:
    """A well-conditioned start posture for ``target_m``: IK from ``q_seed`` with
    a strong null-space pull, run for ``iterations`` iterations so the
    redundant joints settle near ``q_preferred`` (mid-range by default).

    Used once before a canvas session (not per tick): on the default canvas it
    leaves every joint at least 15 deg inside the soft limits over a full walk,
    where the plain elbow-flexed seed pins the elbow on the 5 deg margin.
    """
    opts = IKOptions(tolerance_m=1e-15, max_iterations=iterations, posture_max_step_rad=0.05)
    res = solve_position_ik(model, target_m, q_seed, opts, q_preferred)
    # Finish with the normal solver so the result meets the usual tolerance.
    fin = solve_position_ik(model, target_m, res.q, IKOptions(tolerance_m=tolerance_m, posture_gain=0.0))
    return IKResult(fin.q, fin.success, fin.error_m, res.iterations + fin.iterations)


class PositionIK:
    """A solver bound to one model and option set, remembering its last solution."""

    def __init__(self, model: ArmModel, options: IKOptions = IKOptions(), q_seed=None, q_preferred=None):
        self.model = model
        self.options = options
        self.q_preferred = preferred_posture(model) if q_preferred is None else np.asarray(q_preferred, float)
        self.q_last = model.clamp_ik(
            np.zeros(model.nq) if q_seed is None else np.asarray(q_seed, dtype=float)
        )

    def solve(self, target_m, q_init=None) -> IKResult:
        """Solve from ``q_init`` (default: the last successful solution)."""
        res = solve_position_ik(
            self.model, target_m, self.q_last if q_init is None else q_init, self.options,
            self.q_preferred,
        )
        if res.success:
            self.q_last = res.q
        return res
