"""The MDP pieces of MaxEnt Deep IRL on a deterministic ``next_state[s, a]`` table, in float64.

Soft value iteration and its policy; the expected state-visitation of a policy,
undiscounted over a horizon (:func:`expected_svf`) or discounted to convergence
(:func:`discounted_svf`); and the demos' counts (:func:`demo_svf`, undiscounted;
:func:`demo_discounted_counts`, the discounted counts of the demos' likelihood
gradient). Vectorised over the table, never a dense S x A x S matrix.

The discounted pieces give the exact gradient of the demos' discounted
log-likelihood L = 1/m sum_i sum_{t < T_i} gamma^t log pi(s_{t+1} | s_t) under the
soft-VI policy (docs/irl.md, "Which gradient"):

    dL/dR = counts + D^gamma(tail) - D^gamma(starts)

where D^gamma(d) = sum_t gamma^t D_t with D_0 = d (terminal states absorb).
"""

from __future__ import annotations

import math

import numpy as np

SVF_MAX_STEPS = 10_000
"""Cap on the steps of :func:`discounted_svf` (gamma 0.9 needs about 150 for a 1e-6 tail)."""


def soft_value_iteration(reward: np.ndarray, next_state: np.ndarray, terminal: np.ndarray,
                         gamma: float, tolerance: float = 1e-6, max_iterations: int = 500,
                         v0: np.ndarray | None = None):
    """Soft (MaxEnt) value iteration in log space on a deterministic table.

    Q(s, a) = R(s) + gamma * V(next_state[s, a]);  V(s) = logsumexp_a Q(s, a);
    terminal states: V(s) = R(s) (no continuation, no log|A| bonus).
    Returns ``(Q (S, A), V (S,), sweeps, converged)``, float64.
    """
    r = np.asarray(reward, dtype=np.float64)
    nxt_t = np.ascontiguousarray(np.asarray(next_state).T)  # (A, S): contiguous per-action rows
    term = np.asarray(terminal, dtype=bool)
    any_term = bool(term.any())
    v = r.copy() if v0 is None else np.array(v0, dtype=np.float64)
    if any_term:
        v[term] = r[term]
    q = np.empty(nxt_t.shape, dtype=np.float64)
    n_actions = q.shape[0]
    converged, sweeps = False, 0
    for sweeps in range(1, int(max_iterations) + 1):
        # V(s) = R(s) + logsumexp_a gamma V(next[s, a]), computed in place (max trick)
        np.take(v, nxt_t, out=q)
        q *= gamma
        m = q[0].copy()
        for a in range(1, n_actions):
            np.maximum(m, q[a], out=m)
        q -= m
        np.exp(q, out=q)
        v_new = q.sum(axis=0)
        np.log(v_new, out=v_new)
        v_new += m
        v_new += r
        if any_term:
            v_new[term] = r[term]
        delta = float(np.max(np.abs(v_new - v)))
        v = v_new
        if not math.isfinite(delta):
            raise ValueError("soft value iteration diverged (non-finite values); "
                             "the reward is too large or not finite")
        if delta < tolerance:
            converged = True
            break
    np.take(v, nxt_t, out=q)
    q *= gamma
    q += r
    return q.T, v, sweeps, converged


def soft_policy(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """pi(a|s) = exp(Q(s, a) - logsumexp_a Q(s, a)), rows summing to 1: (S, A)."""
    m = q.max(axis=1, keepdims=True)
    z = np.exp(q - m)
    return z / z.sum(axis=1, keepdims=True)


def expected_svf(policy: np.ndarray, next_state: np.ndarray, initial: np.ndarray,
                 terminal: np.ndarray, horizon: int) -> np.ndarray:
    """Expected state-visitation counts E[D] over ``horizon`` time steps (states 0..horizon-1).

    D_0 = initial; D_{t+1}(s') = sum_{s non-terminal, a} D_t(s) pi(a|s) [next_state[s, a] = s'].
    Mass reaching a terminal state is counted at that step and then leaves.
    Without terminal states the result sums to ``horizon``.
    """
    n = len(initial)
    d = np.asarray(initial, dtype=np.float64).copy()
    total = np.zeros(n, dtype=np.float64)
    flat_next = np.asarray(next_state).ravel()
    pol = np.asarray(policy, dtype=np.float64)
    alive = ~np.asarray(terminal, dtype=bool)
    any_term = not bool(alive.all())
    for t in range(int(horizon)):
        total += d
        if t == horizon - 1:
            break
        if any_term:
            d = d * alive
        d = np.bincount(flat_next, weights=(pol * d[:, None]).ravel(), minlength=n)
    return total


def demo_svf(demo_indices: list[np.ndarray], n_states: int) -> np.ndarray:
    """mu_D: the mean over demos of each latent state's visitation count: (S,) float64."""
    counts = np.zeros(n_states, dtype=np.float64)
    for idx in demo_indices:
        counts += np.bincount(np.asarray(idx, dtype=np.int64), minlength=n_states)
    return counts / len(demo_indices)


def discounted_svf(policy: np.ndarray, next_state: np.ndarray, start: np.ndarray, terminal: np.ndarray,
                   gamma: float, tolerance: float = 1e-8, max_steps: int = SVF_MAX_STEPS):
    """Discounted state visitation D^gamma(start) = sum_t gamma^t D_t, D_0 = ``start``.

    D_{t+1}(s') = sum_{s non-terminal, a} D_t(s) pi(a|s) [next_state[s, a] = s'] (terminal
    states count once, then their mass leaves). dV(s)/dR, for the soft VI's V, is the row
    D^gamma(e_s). ``start`` is (S,) or a batch (K, S) of (signed) distributions, propagated
    together. Stops once the bound on what is left, gamma^t ||D_t||_1 / (1 - gamma), is below
    ``tolerance``, or after ``max_steps`` steps. Returns ``(svf like start, steps, converged)``.
    """
    d = np.array(start, dtype=np.float64, ndmin=2)
    k, n = d.shape
    flat_next = np.asarray(next_state).ravel()
    idx = (flat_next[None, :] + n * np.arange(k)[:, None]).ravel()  # one bincount for the batch
    n_actions = np.asarray(next_state).shape[1]
    pol = np.asarray(policy, dtype=np.float64)
    alive = ~np.asarray(terminal, dtype=bool)
    total = np.zeros_like(d)
    weight, steps, converged = 1.0, 0, False
    for steps in range(1, int(max_steps) + 1):
        total += weight * d
        d = d * alive
        left = weight * gamma * float(np.abs(d).sum()) / (1.0 - gamma)
        if left < tolerance:
            converged = True
            break
        w = (pol[None, :, :] * d[:, :, None]).reshape(k, n * n_actions).ravel()
        d = np.bincount(idx, weights=w, minlength=k * n).reshape(k, n)
        weight *= gamma
    out = total if np.ndim(start) == 2 else total[0]
    return out, steps, converged


def demo_discounted_counts(demo_indices: list[np.ndarray], terminal: np.ndarray, gamma: float):
    """The demos' side of the discounted gradient: ``(counts, tail, starts)``, each (S,), means over demos.

    For a demo s_0..s_T: counts += sum_{t < T} gamma^t e_{s_t}, plus gamma^T e_{s_T} when s_T is
    terminal (V = R there); otherwise tail += gamma^T e_{s_T} (the truncated demo's
    gamma^T V(s_T), whose gradient is gamma^T D^gamma(e_{s_T})). starts += e_{s_0}.
    """
    term = np.asarray(terminal, dtype=bool)
    n = len(term)
    counts, tail, starts = np.zeros(n), np.zeros(n), np.zeros(n)
    for idx in demo_indices:
        idx = np.asarray(idx, dtype=np.int64)
        big_t = len(idx) - 1
        counts += np.bincount(idx[:-1], weights=gamma ** np.arange(big_t, dtype=np.float64), minlength=n)
        end = counts if term[idx[-1]] else tail
        end[idx[-1]] += gamma ** big_t
        starts[idx[0]] += 1.0
    m = len(demo_indices)
    return counts / m, tail / m, starts / m


def discounted_gradient(policy: np.ndarray, next_state: np.ndarray, terminal: np.ndarray, gamma: float,
                        demo: tuple[np.ndarray, np.ndarray, np.ndarray], tolerance: float = 1e-8,
                        max_steps: int = SVF_MAX_STEPS):
    """dL/dR of the demos' discounted log-likelihood, split as ``(mu_gamma, svf_gamma, steps, converged)``.

    ``demo`` is :func:`demo_discounted_counts`'s ``(counts, tail, starts)``;
    mu_gamma = counts + D^gamma(tail) (depends on R when demos are truncated),
    svf_gamma = D^gamma(starts); dL/dR = mu_gamma - svf_gamma.
    """
    counts, tail, starts = demo
    both, steps, converged = discounted_svf(policy, next_state, np.stack([starts, tail]), terminal, gamma,
                                            tolerance, max_steps)
    return counts + both[1], both[0], steps, converged
