"""Maximum Entropy Deep IRL (Wulfmeier et al. 2015) on the latent spaces of envs/latent.py
(docs/architecture.md, "The paper's parts, where they are"; docs/irl.md).

A reward network R_theta maps phi(s) (optionally concatenated with the
normalised description of s) to a scalar. One IRL iteration:

1. evaluate R on every latent state;
2. soft value iteration in log space (discount ``gamma``) gives the MaxEnt
   policy pi(a|s) = exp(Q(s, a) - V(s));
3. forward propagation of the initial distribution through pi and the
   deterministic transition table, for the demos' horizon, gives the expected
   state-visitation frequencies E[D];
4. dL/dR = mu_D - E[D] (mu_D: the demos' mean visitation counts) is
   backpropagated into theta and the optimiser takes one step.

That undiscounted gap is the default (``visitation = "undiscounted"``). It is the
gradient of the demos' likelihood only at gamma 1; ``visitation = "discounted"``
uses the exact gradient of their discounted log-likelihood under the gamma-soft-VI
policy instead (steps 3-4 with discounted counts, :mod:`npst_robot.policies.mdp`).

Everything is vectorised over the ``next_state[s, a]`` table (never a dense
S x A x S matrix), in float64. ``docs/irl.md`` maps the paper's equations to
the functions below and lists the defaults where the paper is silent. The MDP
pieces (soft VI, policy, visitation) live in :mod:`npst_robot.policies.mdp`.

The reward network is :mod:`npst_robot.policies.reward_net`; the output files
(``reward.safetensors`` and ``irl.json``) are written and read back by
:mod:`npst_robot.policies.reward_io` (``save_reward``, ``load_reward``, also
importable from here).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from npst_robot.envs.demos import DemoError, demo_set_dir, is_interrupted, load_demo_set
from npst_robot.envs.latent import LatentSpace, latent_space
from npst_robot.paths import demos_dir, display_path
from npst_robot.policies.irl_demos import check_demo_indices, demo_file_record, episodes_to_indices, one_env, \
    transitions_outside_model
from npst_robot.policies.mdp import demo_discounted_counts, demo_svf, discounted_gradient, expected_svf, \
    soft_policy, soft_value_iteration
from npst_robot.policies.irl_config import VISITATIONS, IRLConfig
from npst_robot.policies.presets import Preset, as_preset
from npst_robot.policies.reward_io import META_FILE, REWARD_FILE, RewardTable, load_reward, save_reward
from npst_robot.policies.reward_net import RewardNet, net_inputs

# --------------------------------------------------------------------------- IRL loop


@dataclass
class IRLResult:
    """What a MaxEnt Deep IRL run produced."""

    scenario: str
    behaviour: str
    config: IRLConfig
    seed: int
    reward: np.ndarray
    """R(s) for every latent state with the final network: (S,) float32."""
    net: RewardNet
    history: list[dict]
    """One record per evaluation: entry i is measured after i updates (iterations + 1 entries):
    ``iteration, feature_expectation_demo, feature_expectation_policy, feature_gap_l2,
    reward_min, reward_max, vi_sweeps, vi_converged`` (and ``grad_norm`` for updated entries)."""
    n_states: int
    feature_names: tuple[str, ...]
    horizon: int
    """Time steps of the forward propagation: the longest demo, in states."""
    mu_demo: np.ndarray
    """mu_D: the demos' mean visitation counts (S,); discounted: mu_gamma at the final reward."""
    expected_svf: np.ndarray
    """E[D] under the final reward's MaxEnt policy (S,); discounted: D^gamma of the demos' starts."""
    transitions_outside_model: int = 0
    demos_terminate: bool | None = None
    """Every demo's last step is a termination (None when unknown: raw index input)."""
    preset: str | None = None
    """The preset's name (None when run from a bare config)."""
    demo_files: list[dict] = field(default_factory=list)
    """``{file, sha256, steps, terminated}`` per demo (files relative to ``demos_root``)."""
    demos_root: str | None = None
    excluded_demos: list[str] = field(default_factory=list)
    """Demo files left out (interrupted episodes, unless ``include_interrupted``)."""
    env_kwargs: dict = field(default_factory=dict)
    """The env arguments the demos were recorded with (the latent space is built from them)."""
    timings: list[dict] = field(default_factory=list)
    """Seconds per evaluation: ``value_iteration_s, propagation_s, update_s`` (not saved)."""
    latent_spec: dict = field(default_factory=lambda: {"kind": "paper"})
    """How the latent space was built (envs/latent.latent_spec): irl.json's ``latent``, so the reward
    loads without the style's registry entry."""
    score_reference: dict | None = None
    """The learned style score's references (policies/style_score.py): irl.json's ``score_reference``."""

    @property
    def feature_gap_l2(self) -> list[float]:
        """The L2 gap between demo and policy feature expectations after 0..iterations updates."""
        return [h["feature_gap_l2"] for h in self.history]


def _seeded_net(n_inputs: int, hidden, seed: int) -> RewardNet:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        net = RewardNet(n_inputs, hidden)
    return net.double()


class _Problem:
    """What every IRL iteration reads: the latent MDP, the demos' statistics and the net's input."""

    def __init__(self, latent: LatentSpace, demos: list[np.ndarray], config: IRLConfig):
        self.latent, self.config = latent, config
        self.horizon = max(len(d) for d in demos)
        self.mu_d = demo_svf(demos, latent.n_states)
        self.phi = np.asarray(latent.features, dtype=np.float64)
        self.fe_demo = self.mu_d @ self.phi
        self.discounted = config.visitation == "discounted"
        self.demo_gamma = demo_discounted_counts(demos, latent.terminal, config.gamma) if self.discounted else None
        self.x = torch.from_numpy(net_inputs(latent, config.use_description).astype(np.float64))


def _evaluate(pb: _Problem, it: int, r: np.ndarray, v):
    """Steps 2-3 for the reward ``r``: soft value iteration, then E[D] (and mu_D);
    returns (record, mu, svf, V, timing)."""
    cfg, latent = pb.config, pb.latent
    t0 = time.perf_counter()
    q, v, sweeps, converged = soft_value_iteration(
        r, latent.next_state, latent.terminal, cfg.gamma, cfg.vi_tolerance, cfg.vi_max_iterations, v0=v)
    t1 = time.perf_counter()
    pol = soft_policy(q, v)
    if pb.discounted:
        mu, svf, steps, svf_converged = discounted_gradient(pol, latent.next_state, latent.terminal, cfg.gamma,
                                                            pb.demo_gamma, tolerance=cfg.vi_tolerance)
        fe_demo = mu @ pb.phi
    else:
        mu, fe_demo = pb.mu_d, pb.fe_demo
        svf = expected_svf(pol, latent.next_state, latent.initial, latent.terminal, pb.horizon)
    t2 = time.perf_counter()
    fe_pol = svf @ pb.phi
    rec = {
        "iteration": it,
        "feature_expectation_demo": [float(f) for f in fe_demo],
        "feature_expectation_policy": [float(f) for f in fe_pol],
        "feature_gap_l2": float(np.linalg.norm(fe_demo - fe_pol)),
        "reward_min": float(r.min()),
        "reward_max": float(r.max()),
        "vi_sweeps": int(sweeps),
        "vi_converged": bool(converged),
    }
    if pb.discounted:
        rec["svf_steps"], rec["svf_converged"] = int(steps), bool(svf_converged)
    return rec, mu, svf, v, (t0, t1, t2)


def _update(net: RewardNet, opt, r_t: torch.Tensor, mu_t: torch.Tensor, svf: np.ndarray, it: int) -> float:
    """Step 4: backpropagate dL/dR = mu_D - E[D] into theta, one optimiser step; returns the grad norm.

    ``mu_t`` is mu_D (or, discounted, mu_gamma) and ``svf`` E[D] (or D^gamma(starts))."""
    grad_r = mu_t - torch.from_numpy(svf).to(mu_t.device)  # dL/dR (Wulfmeier et al., Eq. DMEF1)
    opt.zero_grad()
    loss = -(grad_r * r_t).sum()  # ascend L: descend -L
    loss.backward()
    norms = [p.grad.norm() for p in net.parameters() if p.grad is not None]
    grad_norm = float(torch.linalg.vector_norm(torch.stack(norms))) if norms else 0.0
    if not math.isfinite(grad_norm):
        raise ValueError(f"IRL iteration {it}: non-finite gradient")
    opt.step()
    return grad_norm


def run_irl(latent: LatentSpace, demo_indices: list[np.ndarray], config: IRLConfig, seed: int = 0,
            callback: Callable[[dict], None] | None = None, device: torch.device | str = "cpu") -> IRLResult:
    """MaxEnt Deep IRL on a latent space from the demos' latent index sequences.

    ``callback(record)`` is called after each evaluation (``config.iterations + 1`` times).
    ``device``: where the reward net runs (value iteration and the visitation counts
    are numpy on the CPU either way); the returned net is on the CPU.
    """
    demos = check_demo_indices(latent, demo_indices)
    pb = _Problem(latent, demos, config)
    device = torch.device(device)
    net = _seeded_net(pb.x.shape[1], config.hidden, seed).to(device)
    x = pb.x.to(device)
    opt_cls = torch.optim.Adam if config.optimizer == "adam" else torch.optim.SGD
    opt = opt_cls(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    v = r_prev = svf = None
    history: list[dict] = []
    timings: list[dict] = []
    for it in range(config.iterations + 1):
        t_start = time.perf_counter()
        r_t = net(x)
        r = r_t.detach().cpu().numpy()
        if not np.all(np.isfinite(r)):
            raise ValueError(f"IRL iteration {it}: the reward network produced non-finite "
                             "rewards (diverged; lower the learning rate)")
        if v is not None:  # warm start, corrected exactly for a uniform shift of R
            v = v + (r.mean() - r_prev.mean()) / (1.0 - config.gamma)
            v[latent.terminal] = r[latent.terminal]
        rec, mu, svf, v, (_, t1, t2) = _evaluate(pb, it, r, v)
        r_prev = r
        if it < config.iterations:
            rec["grad_norm"] = _update(net, opt, r_t, torch.from_numpy(mu).to(device), svf, it)
        t3 = time.perf_counter()
        timings.append({"value_iteration_s": t1 - t_start, "propagation_s": t2 - t1, "update_s": t3 - t2})
        history.append(rec)
        if callback is not None:
            callback(rec)
    with torch.no_grad():
        reward = net(x).cpu().numpy().astype(np.float32)
    if not np.all(np.isfinite(reward)):
        raise ValueError("IRL: the final reward is not finite")
    return IRLResult(
        scenario=latent.scenario, behaviour=latent.behaviour, config=config, seed=int(seed),
        reward=reward, net=net.cpu().float(), history=history, n_states=latent.n_states,
        feature_names=tuple(latent.feature_names), horizon=int(pb.horizon), mu_demo=mu,
        expected_svf=svf, transitions_outside_model=transitions_outside_model(latent, demos),
        timings=timings, latent_spec=dict(latent.spec or {"kind": "paper"}),
    )


def load_irl_demos(scenario: str, behaviour: str, demos_root=None, include_interrupted: bool = False):
    """(episodes, excluded files): the demo set IRL learns from, each episode validated and replayed.

    Every file must load, lie in its own set's folder and replay to its stored states
    (DemoError naming the file otherwise); interrupted episodes (cut short by Ctrl-C,
    an e-stop or the end of input) are left out unless ``include_interrupted``.
    """
    from npst_robot.envs.datasets import is_minari_dataset, load_minari_set

    if is_minari_dataset(demos_root):  # a Minari dataset's folder, read in place
        episodes = load_minari_set(scenario, behaviour, demos_root, replay_check=True)
    else:
        episodes = load_demo_set(scenario, behaviour, root=demos_root, replay_check=True)
    used = [ep for ep in episodes if include_interrupted or not is_interrupted(ep)]
    excluded = [str(ep.path) for ep in episodes if not any(ep is u for u in used)]  # not ==: arrays inside
    if not used:
        raise DemoError(demo_set_dir(scenario, behaviour, demos_root), "<directory>",
                        f"every demonstration of {scenario}/{behaviour} is an interrupted episode "
                        f"({len(excluded)}); record a complete one, or include them (--include-interrupted)")
    return used, excluded


def learn_reward(scenario: str, behaviour: str, preset: Preset | dict | str = "fast",
                 iterations: int | None = None, demos_root=None, seed: int = 0,
                 progress: Callable[[dict], None] | None = None, include_interrupted: bool = False,
                 device: torch.device | str = "cpu", latent: str | None = None, **overrides) -> IRLResult:
    """Load the demo set (:func:`load_irl_demos`), build the latent space and config, and run :func:`run_irl`
    (its reward net on ``device``).

    ``progress(record)`` is called after each evaluation (as
    :func:`npst_robot.policies.qlearning.train_qnet`'s ``progress``); this layer
    draws no bar (the CLI draws one from the callback). ``overrides`` are
    IRLConfig fields. ``latent``: "paper" or "generic" (None: the style's registered latent;
    content always learns on the task's).
    """
    from npst_robot.envs.latent import latent_spec

    p = as_preset(preset)
    config = IRLConfig.from_preset(p, scenario, behaviour, iterations=iterations, **overrides)
    episodes, excluded = load_irl_demos(scenario, behaviour, demos_root, include_interrupted)
    env_kwargs = one_env(episodes)
    spec = latent_spec(scenario, behaviour, latent, config.generic_moves, config.generic_columns)
    latent = latent_space(scenario, behaviour, spec=spec, **env_kwargs)
    indices = episodes_to_indices(latent, episodes)
    result = run_irl(latent, indices, config, seed=seed, callback=progress, device=device)
    root = Path(demos_root) if demos_root is not None else demos_dir()
    result.preset = p.name
    result.demos_terminate = all(bool(ep.terminations[-1]) for ep in episodes)
    result.demo_files = [demo_file_record(ep, root) for ep in episodes]
    result.demos_root = display_path(root)
    result.excluded_demos = [display_path(f) for f in excluded]
    result.env_kwargs = dict(env_kwargs)
    if behaviour != "content":
        result.score_reference = content_score_reference(latent, result.reward, episodes, demos_root,
                                                         gamma=result.config.gamma)
    return result


def content_score_reference(latent: LatentSpace, reward: np.ndarray, episodes, demos_root=None,
                            gamma: float = 0.9) -> dict | None:
    """The learned score's references (policies/style_score.py) of a style reward: its demos against the
    scenario's content demos (those beside ``demos_root`` when it has them, else the shipped ones), both
    scored against the scenario's learned content reward; None when no content demos load or no content
    reward is learned (the reference is then made when the reward is first scored)."""
    from npst_robot.policies.style_score import MaxEntModel, content_model, maxent_policy, score_reference

    try:
        content = content_model(latent.scenario)
    except ValueError:
        return None
    style = MaxEntModel(latent, maxent_policy(latent, reward, gamma))
    roots = [r for r in (demos_root, None) if r is None or demo_set_dir(latent.scenario, "content", r).is_dir()]
    for root in roots:
        try:
            theirs = load_demo_set(latent.scenario, "content", root=root)
        except DemoError:
            continue
        return score_reference(style, content, [ep.states for ep in episodes], [ep.states for ep in theirs],
                               gamma=gamma)
    return None


__all__ = [
    "IRLConfig", "IRLResult", "META_FILE", "REWARD_FILE", "RewardNet", "RewardTable", "VISITATIONS",
    "demo_discounted_counts", "demo_svf", "discounted_gradient", "episodes_to_indices", "expected_svf", "learn_reward", "load_reward", "net_inputs", "run_irl",
    "save_reward", "soft_policy", "soft_value_iteration",
]
