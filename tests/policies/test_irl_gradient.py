"""The IRL update's dL/dR against autograd through a differentiable soft value iteration.

On a small random latent MDP (deterministic table, terminal states, demos that end in a
terminal state and demos that are truncated), the demos' discounted log-likelihood
L = 1/m sum_i sum_{t < T_i} gamma^t log pi(s_{t+1} | s_t) is differentiated with torch
(float64, soft VI run to convergence). ``visitation = "discounted"`` must give that gradient;
the default undiscounted gap must not (it is the likelihood's gradient only at gamma 1, with a
finite-horizon time-dependent policy, which the last test checks). The default path must stay
bit-identical to the code before the option existed.
"""

from __future__ import annotations


import numpy as np
import pytest
import torch

from npst_robot.envs.latent import LatentSpace
from npst_robot.policies import irl, mdp

GAMMA = 0.9


def _random_mdp(seed=0, n=36, n_actions=4, n_terminal=3) -> LatentSpace:
    rng = np.random.default_rng(seed)
    nxt = rng.integers(0, n, size=(n, n_actions))
    nxt[:, 0] = np.arange(n)  # a stay action: several actions may lead to the same state
    term = np.zeros(n, dtype=bool)
    term[rng.choice(np.arange(1, n), n_terminal, replace=False)] = True
    init = np.zeros(n)
    init[0] = 1.0
    phi = (rng.random((n, 2)) < 0.4).astype(np.float32)
    return LatentSpace("toy", "toy", n, n_actions, ("f0", "f1"), phi, rng.random((n, 2)).astype(np.float32),
                       nxt.astype(np.int64), init, term, "cell", None)


def _demos(latent: LatentSpace, seed=1, n_demos=8, max_len=14):
    """Random walks from states 0..2; each stops at a terminal state or after max_len states."""
    rng = np.random.default_rng(seed)
    demos = []
    for i in range(n_demos):
        s, path = i % 3, [i % 3]
        while len(path) < max_len - (i % 4) and not latent.terminal[s]:
            s = int(latent.next_state[s, rng.integers(1, latent.n_actions)])
            path.append(s)
        demos.append(np.array(path, dtype=np.int64))
    ends = [bool(latent.terminal[d[-1]]) for d in demos]
    assert any(ends) and not all(ends)  # both kinds of demo
    return demos


def _torch_soft_vi(r, nxt, term, gamma, sweeps=800):
    v = r.clone()
    for _ in range(sweeps):
        v = torch.where(term, r, r + torch.logsumexp(gamma * v[nxt], dim=1))
    return r[:, None] + gamma * v[nxt]  # Q


def _autograd_gradient(reward, latent, demos, gamma):
    """dL/dR of the demos' discounted log-likelihood, written without the telescoping."""
    r = torch.tensor(reward, dtype=torch.float64, requires_grad=True)
    nxt, term = torch.from_numpy(latent.next_state), torch.from_numpy(latent.terminal)
    q = _torch_soft_vi(r, nxt, term, gamma)
    log_pi = q - torch.logsumexp(q, dim=1, keepdim=True)
    loglik = r.new_zeros(())
    for d in demos:
        s, s_next = torch.from_numpy(d[:-1]), torch.from_numpy(d[1:])
        hit = nxt[s] == s_next[:, None]  # actions that produce the observed step
        step = torch.logsumexp(log_pi[s].masked_fill(~hit, -torch.inf), dim=1)
        loglik = loglik + (gamma ** torch.arange(len(s), dtype=torch.float64) * step).sum()
    (loglik / len(demos)).backward()
    return r.grad.numpy()


def _policy(reward, latent, gamma):
    q, v, _, converged = mdp.soft_value_iteration(reward, latent.next_state, latent.terminal, gamma,
                                                  tolerance=1e-13, max_iterations=5000)
    assert converged
    return mdp.soft_policy(q, v)


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _cos(a, b):
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_discounted_gradient_is_the_likelihood_gradient(seed):
    latent = _random_mdp(seed)
    demos = _demos(latent, seed + 10)
    reward = np.random.default_rng(seed + 20).normal(size=latent.n_states)
    exact = _autograd_gradient(reward, latent, demos, GAMMA)
    pol = _policy(reward, latent, GAMMA)
    counts = mdp.demo_discounted_counts(demos, latent.terminal, GAMMA)
    mu, svf, _, converged = mdp.discounted_gradient(pol, latent.next_state, latent.terminal, GAMMA, counts,
                                                    tolerance=1e-13)
    assert converged
    assert _rel(mu - svf, exact) < 1e-6
    # the undiscounted gap over the demos' horizon is a different vector here
    starts = np.bincount([d[0] for d in demos], minlength=latent.n_states) / len(demos)
    gap = mdp.demo_svf(demos, latent.n_states) - mdp.expected_svf(
        pol, latent.next_state, starts, latent.terminal, max(len(d) for d in demos))
    assert _rel(gap, exact) > 0.05 and _cos(gap, exact) < 0.999


def test_run_irl_steps_along_the_discounted_gradient():
    latent = _random_mdp(3)
    demos = _demos(latent, 13)
    cfg = irl.IRLConfig(iterations=0, visitation="discounted", vi_tolerance=1e-12, vi_max_iterations=5000)
    res = irl.run_irl(latent, demos, cfg, seed=0)
    exact = _autograd_gradient(res.reward.astype(np.float64), latent, demos, GAMMA)
    assert _rel(res.mu_demo - res.expected_svf, exact) < 1e-5  # R saved as float32
    rec = res.history[0]
    assert rec["svf_converged"] and rec["svf_steps"] > 1
    gap = np.array(rec["feature_expectation_demo"]) - np.array(rec["feature_expectation_policy"])
    np.testing.assert_allclose(gap, (res.mu_demo - res.expected_svf) @ latent.features, atol=1e-6)


def test_discounted_svf_sums_and_terminal_mass():
    latent = _random_mdp(4)
    pol = _policy(np.zeros(latent.n_states), latent, GAMMA)
    no_term = np.zeros(latent.n_states, dtype=bool)
    d, steps, ok = mdp.discounted_svf(pol, latent.next_state, latent.initial, no_term, GAMMA, tolerance=1e-12)
    assert ok and d.sum() == pytest.approx(1.0 / (1.0 - GAMMA), rel=1e-10)
    assert steps == pytest.approx(np.log(1e-12 * (1 - GAMMA)) / np.log(GAMMA), abs=2)
    t = int(np.nonzero(latent.terminal)[0][0])
    d, steps, _ = mdp.discounted_svf(pol, latent.next_state, np.eye(latent.n_states)[t], latent.terminal, GAMMA)
    assert steps == 1 and np.array_equal(d, np.eye(latent.n_states)[t])  # V = R at a terminal state
    _, _, ok = mdp.discounted_svf(pol, latent.next_state, latent.initial, no_term, GAMMA, max_steps=10)
    assert not ok


def test_undiscounted_gap_is_the_gradient_at_gamma_1_with_a_finite_horizon():
    """The claim docs/irl.md makes for the default: exact for the finite-horizon, gamma = 1 MaxEnt
    model (time-dependent policy), when every demo lasts H states or ends in a terminal state."""
    latent = _random_mdp(5)
    horizon = 14
    demos = [d for d in _demos(latent, 15, n_demos=16, max_len=horizon)
             if len(d) == horizon or latent.terminal[d[-1]]]
    assert len(demos) >= 3
    reward = np.random.default_rng(25).normal(size=latent.n_states)
    r = torch.tensor(reward, dtype=torch.float64, requires_grad=True)
    nxt, term = torch.from_numpy(latent.next_state), torch.from_numpy(latent.terminal)
    values = [r]  # V_{H-1} = R; V_t = R + logsumexp_a V_{t+1}(next), V_t = R at terminal states
    for _ in range(horizon - 1):
        values.insert(0, torch.where(term, r, r + torch.logsumexp(values[0][nxt], dim=1)))
    log_pis = [r[:, None] + values[t + 1][nxt] - values[t][:, None] for t in range(horizon - 1)]
    loglik = sum(torch.logsumexp(log_pis[t][d[t]].masked_fill(nxt[d[t]] != int(d[t + 1]), -torch.inf), 0)
                 for d in demos for t in range(len(d) - 1)) / len(demos)
    loglik.backward()
    # E[D] with the time-dependent policy, from the demos' start states
    d_t = np.bincount([d[0] for d in demos], minlength=latent.n_states) / len(demos)
    svf = np.zeros(latent.n_states)
    for t in range(horizon):
        svf += d_t
        if t < horizon - 1:
            pi = np.exp(log_pis[t].detach().numpy()) * (~latent.terminal)[:, None]
            d_t = np.bincount(latent.next_state.ravel(), (pi * d_t[:, None]).ravel(), latent.n_states)
    assert _rel(mdp.demo_svf(demos, latent.n_states) - svf, r.grad.numpy()) < 1e-10


@pytest.mark.parametrize("behaviour", ["content", "fall"])
def test_default_visitation_is_the_undiscounted_gap(behaviour):
    res = irl.learn_reward("grid", behaviour, preset="fast", seed=0, iterations=10)
    assert res.config.visitation == "undiscounted"
    explicit = irl.learn_reward("grid", behaviour, preset="fast", seed=0, iterations=10, visitation="undiscounted")
    assert np.array_equal(explicit.reward, res.reward) and explicit.history == res.history
    discounted = irl.learn_reward("grid", behaviour, preset="fast", seed=0, iterations=10, visitation="discounted")
    assert not np.array_equal(discounted.reward, res.reward)


def test_visitation_is_validated_and_read_from_the_preset():
    with pytest.raises(ValueError, match="irl.visitation must be one of undiscounted, discounted"):
        irl.IRLConfig(visitation="gamma")
    from npst_robot.policies.presets import load_preset
    data = load_preset("fast").data
    data = {**data, "irl": {**data["irl"], "visitation": "discounted"}}
    assert irl.IRLConfig.from_preset(data, "grid", "fall").visitation == "discounted"
    data["irl"]["visitation"] = 1
    with pytest.raises(ValueError, match="irl.visitation must be a string"):
        irl.IRLConfig.from_preset(data, "grid", "fall")
