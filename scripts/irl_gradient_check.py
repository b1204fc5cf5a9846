"""Which IRL gradient follows the demos' likelihood? Measured on the shipped grid demos.

For grid content, nervous and fall, at the shipped reward (models/grid/rewards/<b>) and at the
untrained net's reward (seed 0), compares with the exact gradient of the demos' discounted
log-likelihood L = 1/m sum_i sum_{t<T_i} gamma^t log pi(s_{t+1}|s_t) (torch autograd through
soft value iteration, float64):

- the undiscounted gap mu_D - E[D] (visitation = "undiscounted", the default),
- the discounted gradient mu_gamma - D^gamma (visitation = "discounted"),

as cosines and as projections on phi. Then the fast preset's feature-gap curves
(history's feature_gap_l2, each setting's own gap) with each setting, and at the end of each run
the other setting's gap. Usage (about 1 minute):

    PYTHONPATH=. python scripts/irl_gradient_check.py
"""

from __future__ import annotations

import numpy as np
import torch

from npst_robot.envs.demos import load_demo_set
from npst_robot.envs.latent import latent_space
from npst_robot.policies import mdp
from npst_robot.policies.irl import IRLConfig, episodes_to_indices, learn_reward, load_reward
from npst_robot.policies.irl_demos import one_env

BEHAVIOURS = ("content", "nervous", "fall")
CURVE_AT = (0, 5, 10, 20, 50, 100)


def exact_gradient(reward, latent, demos, gamma, sweeps=1000):
    r = torch.tensor(np.asarray(reward, dtype=np.float64), requires_grad=True)
    nxt, term = torch.from_numpy(latent.next_state), torch.from_numpy(latent.terminal)
    v = r.detach().clone()
    with torch.no_grad():  # converge first, then differentiate through the last sweeps
        for _ in range(sweeps):
            v = torch.where(term, r, r + torch.logsumexp(gamma * v[nxt], dim=1))
    for _ in range(300):  # gamma^300 ~ 2e-14: the gradient through these is exact to that
        v = torch.where(term, r, r + torch.logsumexp(gamma * v[nxt], dim=1))
    q = r[:, None] + gamma * v[nxt]
    log_pi = q - torch.logsumexp(q, dim=1, keepdim=True)
    total = r.new_zeros(())
    for d in demos:
        s, s1 = torch.from_numpy(d[:-1]), torch.from_numpy(d[1:])
        step = torch.logsumexp(log_pi[s].masked_fill(nxt[s] != s1[:, None], -torch.inf), dim=1)
        total = total + (gamma ** torch.arange(len(s), dtype=torch.float64) * step).sum()
    (total / len(demos)).backward()
    return r.grad.numpy()


def gradients(reward, latent, demos, gamma):
    q, v, _, _ = mdp.soft_value_iteration(reward, latent.next_state, latent.terminal, gamma, 1e-13, 10_000)
    pol = mdp.soft_policy(q, v)
    gap = mdp.demo_svf(demos, latent.n_states) - mdp.expected_svf(
        pol, latent.next_state, latent.initial, latent.terminal, max(len(d) for d in demos))
    mu, svf, _, _ = mdp.discounted_gradient(pol, latent.next_state, latent.terminal, gamma,
                                            mdp.demo_discounted_counts(demos, latent.terminal, gamma), 1e-13)
    return gap, mu - svf


def cos(a, b):
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


def main():
    gamma = IRLConfig().gamma
    print(f"gamma {gamma}; g_exact: autograd dL/dR of the demos' discounted log-likelihood")
    print("| set | reward | cos(undiscounted gap, exact) | cos(discounted, exact) | rel err discounted "
          "| exact . phi | undiscounted gap . phi | discounted . phi |")
    print("|---|---|---|---|---|---|---|---|")
    for b in BEHAVIOURS:
        episodes = load_demo_set("grid", b)
        latent = latent_space("grid", b, **one_env(episodes))
        demos = episodes_to_indices(latent, episodes)
        phi = np.asarray(latent.features, dtype=np.float64)[:, 0]
        rewards = {"shipped": load_reward(f"models/grid/rewards/{b}").reward,
                   "initial": learn_reward("grid", b, preset="fast", seed=0, iterations=0).reward}
        for name, reward in rewards.items():
            exact = exact_gradient(reward, latent, demos, gamma)
            gap, disc = gradients(reward, latent, demos, gamma)
            rel = np.linalg.norm(disc - exact) / np.linalg.norm(exact)
            print(f"| grid {b} | {name} | {cos(gap, exact):.4f} | {cos(disc, exact):.6f} | {rel:.1e} "
                  f"| {exact @ phi:+.4f} | {gap @ phi:+.4f} | {disc @ phi:+.4f} |")
    print("\nfast preset, seed 0: feature_gap_l2 (each setting's own gap) after i updates; "
          "at 100 also the other setting's gap")
    print("| set | visitation | " + " | ".join(str(i) for i in CURVE_AT) + " | other gap at 100 |")
    print("|---|---|" + "---|" * (len(CURVE_AT) + 1))
    for b in BEHAVIOURS:
        episodes = load_demo_set("grid", b)
        latent = latent_space("grid", b, **one_env(episodes))
        demos = episodes_to_indices(latent, episodes)
        phi = np.asarray(latent.features, dtype=np.float64)
        for vis in ("undiscounted", "discounted"):
            res = learn_reward("grid", b, preset="fast", seed=0, visitation=vis)
            gap, disc = gradients(res.reward.astype(np.float64), latent, demos, gamma)
            other = np.linalg.norm((disc if vis == "undiscounted" else gap) @ phi)
            curve = " | ".join(f"{res.feature_gap_l2[i]:.4g}" for i in CURVE_AT)
            print(f"| grid {b} | {vis} | {curve} | {other:.4g} |")


if __name__ == "__main__":
    main()
