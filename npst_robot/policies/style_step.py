"""The NPST style step: move the generated net's weights w_G toward the style net's w_S.

Three objectives (``NPSTConfig.style_objective``):

- ``norm``: the paper's step, one L-BFGS-B iteration (scipy, ``maxiter=1``) of
  f(w) = ||w - w_S||_2 started at w_G.
- ``squared``: the same iteration on f(w) = ||w - w_S||_2^2.
- ``interpolate``: w_G <- w_G + eta (w_S - w_G), eta in [0, 1] (closed form).
- ``ratio``: w_G <- w_G + c (w_S - w_G) with the largest c in [0, 1] that keeps the
  content loss on the content batch at or below ``content_ratio`` times the style
  net's own (:func:`ratio_step`; a rule computed from the pair, docs/npst.md).
- ``agreement``: the same search, with the share of the batch's states where G's
  greedy action is not C's as the loss, at most 1 - ``content_agreement``.

Why the L-BFGS-B steps have a cheap exact equivalent. Both objectives are
h(||w - w_S||) with h increasing, so the gradient at w_G is parallel to
r = w_G - w_S. scipy's first iteration has no curvature pairs yet (B = I), so
its generalised Cauchy point without bounds is x - g and the search direction
is d = -g; the line search (Moré-Thuente ``dcsrch``, ftol 1e-3, gtol 0.9,
xtol 0.1, at most ``maxls`` = 20 trials) starts at step 1/||d|| and only ever
evaluates f along x + t d, i.e. on points w_S + c r. Along that ray f and its
directional derivative depend on the distance D = ||r|| alone, so the whole
iteration is the same as L-BFGS-B's first iteration on the one-dimensional
problem min_y h(|y|) from y0 = D, and its result is w_S + (y1 / D) r. We run
that 1-D problem through scipy itself (same code, same line search, 0.3-0.7
ms) and apply the factor to the torch tensors in place: one pass to
measure D (float32 partial sums over rows, added in float64), one ``lerp``
per tensor. The only n-dimensional part of scipy's
iteration that the 1-D problem does not see is the initial convergence test
on the projected gradient's infinity norm (``gtol``, default 1e-5); it is
reproduced from max_i |r_i|.

What the line search does, in closed form where one exists:
- squared: the first trial is a unit move toward w_S (t = 1/||g|| = 1/(2D)); it
  satisfies both Wolfe conditions for 1/1.9 <= D <= 10, so there the step is
  exactly "move 1.0 toward w_S". Outside that range dcsrch extrapolates or
  interpolates (still reproduced exactly by the 1-D problem).
- norm: the first trial is also a unit move, but |d/dt f| stays 1 until the kink
  at w_S, so the strong-Wolfe curvature test fails and dcsrch extrapolates and
  then brackets the kink: it ends within a few hundredths of w_S for any D we
  see in NPST (measured: D = 13.7 -> 0.078, D = 3 -> 0, D = 50 -> 0.118). No
  simpler closed form than "run the 1-D line search" exists for this one.
The test ``tests/policies/test_style_step.py`` checks both paths against each
other on real networks to 1e-6 relative.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import minimize

STYLE_OBJECTIVES = ("norm", "squared", "interpolate", "ratio", "agreement")
RATIO_ITERATIONS = 12
"""Bisection halvings of c in :func:`ratio_step` (c to 2.4e-4)."""
STYLE_SOLVERS = ("torch", "scipy")
SCIPY_GTOL = 1e-5  # scipy's default L-BFGS-B gtol (pgtol)


def params_of(net: torch.nn.Module) -> list[torch.Tensor]:
    return [p for p in net.parameters()]


@torch.no_grad()
def frozen_copy(net: torch.nn.Module) -> list[torch.Tensor]:
    """The weights of ``net`` as detached tensors (w_S)."""
    return [p.detach().clone() for p in net.parameters()]


@torch.no_grad()
def weight_distance(params, target) -> float:
    """||w - w_target||_2, accumulated in float64."""
    total = 0.0
    for p, t in zip(params, target):
        total += float(torch.sum((p.detach().double() - t.double()) ** 2))
    return float(np.sqrt(total))


def flat_weights(params) -> np.ndarray:
    """The weights as one float64 vector (the paper's ``get_weights`` flattened)."""
    return np.concatenate([p.detach().double().reshape(-1).cpu().numpy() for p in params])


@torch.no_grad()
def set_flat_weights(params, vector: np.ndarray) -> None:
    i = 0
    for p in params:
        n = p.numel()
        p.copy_(torch.from_numpy(np.asarray(vector[i:i + n])).reshape(p.shape).to(p.device, p.dtype))
        i += n
    if i != len(vector):
        raise ValueError(f"weight vector has {len(vector)} values, the net has {i}")


def _objective(objective: str):
    if objective == "norm":
        def fg(x, target):
            r = x - target
            d = float(np.linalg.norm(r))
            return d, (r / d if d > 0 else np.zeros_like(r))
    elif objective == "squared":
        def fg(x, target):
            r = x - target
            return float(r @ r), 2.0 * r
    else:
        raise ValueError(f"L-BFGS-B style objective must be 'norm' or 'squared', got {objective!r}")
    return fg


def lbfgsb_one_iteration(x0: np.ndarray, target: np.ndarray, objective: str) -> np.ndarray:
    """scipy L-BFGS-B, ``maxiter=1``, of the objective from x0 (the reference path)."""
    fg = _objective(objective)
    res = minimize(fg, np.asarray(x0, dtype=np.float64), args=(np.asarray(target, dtype=np.float64),),
                   jac=True, method="L-BFGS-B", options={"maxiter": 1})
    return res.x


def lbfgsb_factor(distance: float, max_abs_diff: float, objective: str) -> float:
    """c such that one L-BFGS-B iteration from w maps it to w_S + c (w - w_S).

    ``distance`` is ||w - w_S||, ``max_abs_diff`` is max_i |w_i - w_S,i| (for
    scipy's initial projected-gradient test; ``inf`` where that test is known
    not to stop it, see :func:`_needs_gtol_test`).
    """
    if distance <= 0.0:
        return 1.0
    grad_inf = max_abs_diff / distance if objective == "norm" else 2.0 * max_abs_diff
    if grad_inf <= SCIPY_GTOL:
        return 1.0  # scipy stops before iterating: x unchanged
    y1 = lbfgsb_one_iteration(np.array([distance]), np.zeros(1), objective)[0]
    return float(y1) / distance


_ROW = 4096  # elements per float32 partial sum in :func:`_distance`


@torch.no_grad()
def _distance(params, target) -> tuple[float, list[torch.Tensor]]:
    """||w - w_target||_2 and the differences w - w_target.

    Float32 norms over rows of ``_ROW`` elements (and one fused call for the
    remainders and small tensors), squared and summed in float64. Measured on the
    catch nets (3.4-6.9 M weights): within 1e-8 relative of a float64 pass, at a
    quarter of its cost; one float32 norm over a whole tensor is off by up to 2e-4.
    """
    diffs = torch._foreach_sub(list(params), list(target))
    rows, rest = [], []
    for d in diffs:
        flat = d.reshape(-1)
        k = flat.numel() - flat.numel() % _ROW
        if k:
            rows.append(torch.linalg.vector_norm(flat[:k].view(-1, _ROW), dim=1))
        if flat.numel() > k:
            rest.append(flat[k:])
    if rest:
        rows.append(torch.stack(torch._foreach_norm(rest, 2)))
    if not rows:
        return 0.0, diffs
    return float(torch.cat(rows).double().square().sum().sqrt()), diffs


def _needs_gtol_test(objective: str, distance: float, n: int) -> bool:
    """Whether scipy's initial test (max_i |grad_i| <= gtol) could stop it, given D and n weights.

    max_i |r_i| >= D / sqrt(n), so the norm's gradient (r / D) always has an entry of at
    least 1/sqrt(n) (> gtol below 1e10 weights), the squared one (2 r) at least
    2 D / sqrt(n): the exact maximum is only worth a pass when that bound is below gtol.
    """
    bound = 1.0 / np.sqrt(n) if objective == "norm" else 2.0 * distance / np.sqrt(n)
    return bound <= SCIPY_GTOL


@torch.no_grad()
def style_step(params, target, objective: str, eta: float = 1.0, solver: str = "torch") -> dict:
    """Apply one style step to ``params`` in place; returns distances before and after."""
    if objective not in STYLE_OBJECTIVES:
        raise ValueError(f"unknown style objective {objective!r}; valid: {', '.join(STYLE_OBJECTIVES)}")
    if solver not in STYLE_SOLVERS:
        raise ValueError(f"unknown style solver {solver!r}; valid: {', '.join(STYLE_SOLVERS)}")
    if objective in ("ratio", "agreement"):
        raise ValueError(f"the {objective} objective needs the content batch: use ratio_step")
    params, target = list(params), list(target)
    if objective == "interpolate" or solver == "torch":
        before, diffs = _distance(params, target)
        if objective == "interpolate":
            factor = 1.0 - float(eta)
        else:
            n = sum(d.numel() for d in diffs)
            max_abs = (float(torch.stack([d.abs().max() for d in diffs if d.numel()]).max())
                       if _needs_gtol_test(objective, before, n) else float("inf"))
            factor = lbfgsb_factor(before, max_abs, objective)
        if factor != 1.0:
            # p <- p + (1 - c) (t - p) = t + c (p - t): one fused pass per tensor
            torch._foreach_lerp_(params, target, 1.0 - factor)
        return {"distance_before": before, "distance_after": abs(factor) * before, "factor": factor}
    before = weight_distance(params, target)
    x1 = lbfgsb_one_iteration(flat_weights(params), flat_weights(target), objective)
    set_flat_weights(params, x1)
    return {"distance_before": before, "distance_after": weight_distance(params, target), "factor": float("nan")}


@torch.no_grad()
def ratio_step(params, target, loss_at, goal: float, iterations: int = RATIO_ITERATIONS) -> dict:
    """Move ``params`` toward ``target`` as far as the content loss allows; in place.

    ``loss_at()`` is the content loss with the current values of ``params``. The step is
    w <- w + c (w_S - w) with the largest c in [0, 1] (bisection, ``iterations``
    halvings) for which ``loss_at() <= goal``; c = 0 when the loss is already above
    ``goal`` (the content step has not caught up yet). Returns distances before and
    after, ``factor`` 1 - c (as :func:`style_step`) and the loss at the chosen point.
    """
    params, target = list(params), list(target)
    before, _ = _distance(params, target)
    start = [p.clone() for p in params]

    def place(c: float) -> float:
        for p, w0, t in zip(params, start, target):
            torch.lerp(w0, t, c, out=p)
        return float(loss_at())

    loss0 = float(loss_at())
    lo, hi, loss_lo = 0.0, 1.0, loss0
    if loss0 <= goal:
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            loss_mid = place(mid)
            if loss_mid <= goal:
                lo, loss_lo = mid, loss_mid
            else:
                hi = mid
    place(lo)
    return {"distance_before": before, "distance_after": (1.0 - lo) * before, "factor": 1.0 - lo,
            "loss_after": loss_lo}
