"""Neural Policy Style Transfer: Algorithm 1 of the paper (docs/architecture.md, "The paper's parts"; docs/npst.md).

```
G <- copy of S; w_S <- weights of S (frozen)
reset env; observe
for each step of one full episode:
    act greedily with G (DRQN: G carries its hidden state); step env; observe
    content step: optimizer step on MSE(G(batch), C(batch)), batch = the most
                  recent up to `batch_size` visited states (the current one last)
    style step:   w_G <- style update toward w_S (style_step.py)
```

The generated policy is the trajectory NPST plays (the paper evaluates the NPST
run itself); ``G`` at the end of the episode is kept as a checkpoint too.

Per step we log the env state before acting, the action, q_G (the values G acted
on) and q_C at that state, L_content = MSE(q_G, q_C) at the new state after the
content step, and L_style = ||w_G - w_S||_2 after the content step and before the
style step. The episode's L_content and L_style are the means of those. Also
L_content after the style step (``l_content_after_style``): the same MSE at the
same state with the weights after the style step, the net G acts with next
(for DQN/SQN exactly the loss of the values G acts on at the next step).

Acting is greedy by default; ``epsilon`` > 0 acts epsilon-greedily with a
generator seeded by ``seed`` (:func:`~npst_robot.policies.agent.acting_rng`), and
``start`` starts a grid episode at another cell (the evaluation's variation,
docs/npst.md).

DRQN. The content batch is a sequence: the recent window of frames is re-run
through G from the hidden state G reaches, without gradients, over the
episode's frames before the window (from the zero state at the episode start;
with batch 100 and episodes of 39 or 60 steps the window is always the whole
episode so far). The targets are C's outputs along the episode from its own
zero state (C is frozen, so they are computed once, as C walks alongside G).
Acting carries G's hidden state from step to step, although G's weights change
in between (as the paper's Keras loop would).

Order matters: at G == S the norm's gradient is 0/0, so the content step comes
first in every iteration (as in Algorithm 1).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np
import torch

from npst_robot.envs import make_env
from npst_robot.envs.metrics import episode_metrics
from npst_robot.policies.agent import QPolicy, acting_rng, check_epsilon
from npst_robot.policies.npst_batch import (Recent, batch_content_loss, batch_values, centred, content_loss_now,
                                            disagreement, mse, style_net_loss)
from npst_robot.policies.npst_config import NPSTConfig, NPSTError
from npst_robot.policies.presets import DEFAULT_PRESET
from npst_robot.policies.qnets import n_parameters
from npst_robot.policies.style_step import frozen_copy, params_of, ratio_step, style_step, weight_distance

@dataclass
class NPSTResult:
    net: torch.nn.Module
    """G at the end of the episode."""
    log: dict
    """Per-step arrays: step, state (T, d), action, q_g (T, A), q_c (T, A), l_content, l_style,
    l_style_after (distance after the style step), l_content_after_style, random_action (bool)."""
    states: np.ndarray
    """The env's compact states (T+1, d) of the NPST episode."""
    metrics: dict
    """episode_metrics of the NPST episode (wins, steps, nervous moves, visits)."""
    summary: dict
    """l_content, l_style and l_content_after_style (episode means), steps, random_actions,
    wall time, config."""


def check_pair(content_meta: dict, style_meta: dict) -> None:
    """Refuse content/style nets NPST cannot combine (different arch, scenario or shapes)."""
    diffs = [f"{k}: content {content_meta.get(k)!r}, style {style_meta.get(k)!r}"
             for k in ("arch", "scenario", "obs_shape", "n_actions") if content_meta.get(k) != style_meta.get(k)]
    if diffs:
        raise NPSTError("content and style nets must share architecture, scenario and shapes: " + "; ".join(diffs))


def _check_nets(content: torch.nn.Module, style: torch.nn.Module) -> None:
    if type(content) is not type(style):
        raise NPSTError(f"content net is a {type(content).__name__}, style net a {type(style).__name__}")
    cs = {k: tuple(v.shape) for k, v in content.state_dict().items()}
    ss = {k: tuple(v.shape) for k, v in style.state_dict().items()}
    if cs != ss:
        bad = sorted(k for k in set(cs) | set(ss) if cs.get(k) != ss.get(k))
        raise NPSTError(f"content and style nets differ in tensors {bad[:3]} (different observation "
                        f"shape or action count?)")


@torch.no_grad()
def _anchor(content, style, arch: str, scenario: str, seed: int, start, device, with_style: bool):
    """C's own greedy episode from the NPST episode's start: its inputs, C's values and (ratio) S's."""
    env = make_env(scenario)
    pc = QPolicy(content, arch, scenario)
    ps = QPolicy(style, arch, scenario) if with_style else None
    obs, _ = env.reset(seed=int(seed), options=None if start is None else {"start": tuple(start)})
    inputs, q_c, q_s, done = [], [], [], False
    while True:
        pc.observe(obs)
        inputs.append(pc.input_tensor()[0].to(device))
        q = pc.q_values()
        q_c.append(torch.as_tensor(q, dtype=torch.float32, device=device))
        if ps is not None:
            q_s.append(torch.as_tensor(_observe(ps, obs), dtype=torch.float32, device=device))
        if done:
            break
        obs, _, term, trunc, _ = env.step(int(np.argmax(q)))
        done = bool(term or trunc)
    return torch.stack(inputs), torch.stack(q_c), torch.stack(q_s) if q_s else None


def _path_loss(content, style, arch: str, scenario: str, seed: int, start, device, content_loss: str) -> float:
    """S's content loss over C's own greedy episode from the run's start (both nets frozen: one number)."""
    _, q_c, q_s = _anchor(content, style, arch, scenario, seed, start, device, True)
    return float(mse(centred(q_s, content_loss), centred(q_c, content_loss)))


def _make_optimizer(name: str, params, lr: float) -> torch.optim.Optimizer:
    return torch.optim.Adam(params, lr=lr) if name == "adam" else torch.optim.SGD(params, lr=lr)


def _finite(net) -> bool:
    return all(bool(torch.isfinite(p).all()) for p in net.parameters())


def _frozen(net: torch.nn.Module, device: torch.device) -> torch.nn.Module:
    """A copy of ``net`` on ``device`` in eval mode without gradients (C, and S where a step compares with it)."""
    frozen = copy.deepcopy(net).to(device).eval()
    for p in frozen.parameters():
        p.requires_grad_(False)
    return frozen


def _prepared_nets(content_net: torch.nn.Module, style_net: torch.nn.Module, device: torch.device):
    """C (a frozen copy of the content net) and G (a trainable copy of the style net), on ``device``."""
    content = _frozen(content_net, device)
    gen = copy.deepcopy(style_net).to(device).train()
    for p in gen.parameters():
        p.requires_grad_(True)
    return content, gen


def _content_step(gen, opt, recent: Recent, config: NPSTConfig, recurrent: bool, step: int) -> float:
    """One optimizer step on MSE(G(batch), C(batch)); returns L_content at the newest state after it."""
    opt.zero_grad(set_to_none=True)
    loss = mse(*batch_values(gen, recent, config.batch_size, recurrent, config.content_loss), config.content_recency)
    if not torch.isfinite(loss):
        raise NPSTError(f"content loss is {float(loss.detach())} at step {step} (NaN/inf: diverged)")
    loss.backward()
    opt.step()
    if not _finite(gen):
        raise NPSTError(f"NaN/inf weights after the content step at step {step} (lr {config.lr} too high?)")
    return content_loss_now(gen, recent, config.batch_size, recurrent)


def ratio_share(config: NPSTConfig, step: int, horizon: int | None) -> float:
    """The ratio goal's share at ``step`` (0-based) of an episode of at most ``horizon`` steps."""
    if config.ratio_schedule == "constant":
        return float(config.content_ratio)
    if not horizon:
        raise NPSTError(f"ratio_schedule {config.ratio_schedule} needs the episode's horizon "
                        "(the env has no `horizon`)")
    elapsed = min(1.0, step / horizon)  # 0 at the first step, 1 from the horizon on
    if config.ratio_schedule == "linear":
        return float(config.content_ratio) * (1.0 - elapsed)
    return float(config.content_ratio) * (1.0 - elapsed ** 2)


def _style_update(gen, g_params, w_s, recent: Recent, config: NPSTConfig, recurrent: bool,
                  share: float) -> dict:
    """The style step of ``config``; for ``ratio`` the goal is share (``ratio_share``) x the
    content loss of S itself on the batch."""
    b = config.batch_size
    if config.style_objective == "agreement":
        return ratio_step(g_params, w_s, lambda: disagreement(gen, recent, b, recurrent),
                          1.0 - config.content_agreement)
    if config.style_objective != "ratio":
        return style_step(g_params, w_s, config.style_objective, config.eta, config.style_solver)
    h = config.content_recency
    style_loss = style_net_loss(recent, b, config.content_loss, h)
    info = ratio_step(g_params, w_s, lambda: batch_content_loss(gen, recent, b, recurrent, config.content_loss, h),
                      share * style_loss)
    return {**info, "style_net_loss": style_loss, "share": share}


def _choose(q: np.ndarray, rng, epsilon: float) -> tuple[int, bool]:
    """(action, whether it is the random one): greedy, or with probability epsilon a uniform action."""
    if rng is not None and rng.random() < epsilon:
        return int(rng.integers(len(q))), True
    return int(np.argmax(q)), False


def npst_transfer(content_net: torch.nn.Module, style_net: torch.nn.Module, arch: str, scenario: str,
                  config: NPSTConfig | None = None, seed: int = 0, env=None, max_steps: int | None = None,
                  progress=None, epsilon: float = 0.0, start=None,
                  device: torch.device | str = "cpu") -> NPSTResult:
    """Run NPST over one episode; returns the generated net, the per-step log and the metrics.

    ``seed`` seeds the env (catch: the ball's column; grid: nothing, its start is
    fixed) and torch (NPST itself draws no random numbers). ``max_steps`` cuts the
    episode short (tests). ``epsilon`` > 0: G acts epsilon-greedily (generator
    ``acting_rng(seed)``; 0 draws nothing); ``start``: a grid start cell (row, col).
    Neither input net is modified. ``device``: where C and G compute; the generated net
    comes back on the CPU. ``config`` None: the default preset's ``[npst]`` and
    ``[npst.<scenario>]`` only; a per-(style, arch) table such as ``[npst.catch.nervous.sqn]``
    applies through ``NPSTConfig.from_preset(preset, scenario, style=..., arch=...)``, as
    the CLI builds it.
    """
    config = config or NPSTConfig.from_preset(DEFAULT_PRESET, scenario)
    check_epsilon(epsilon)
    _check_nets(content_net, style_net)
    torch.manual_seed(int(seed))
    env = env or make_env(scenario)
    recurrent = arch == "drqn"
    device = torch.device(device)
    content, gen = _prepared_nets(content_net, style_net, device)
    w_s = frozen_copy(gen)
    g_params = params_of(gen)
    opt = _make_optimizer(config.optimizer, g_params, config.lr)
    pg, pc = QPolicy(gen, arch, scenario), QPolicy(content, arch, scenario)
    # the ratio objective compares with the style net's own values along the episode (S is frozen)
    ps = QPolicy(_frozen(style_net, device), arch, scenario) if config.style_objective == "ratio" else None
    rng, t0 = acting_rng(seed) if epsilon > 0 else None, time.perf_counter()

    obs, _ = env.reset(seed=int(seed), options=None if start is None else {"start": tuple(start)})
    pg.observe(obs)
    pc.observe(obs)
    recent = Recent(device)
    horizon = getattr(env.unwrapped, "horizon", None)
    if config.content_anchor:
        recent.anchor = _anchor(content, ps.net if ps else None, arch, scenario, seed, start, device, ps is not None)
    if ps is not None and config.ratio_reference == "content_path":
        recent.reference_loss = _path_loss(content, ps.net, arch, scenario, seed, start, device, config.content_loss)
    recent.add(pc.input_tensor(), pc.q_values(), _observe(ps, obs))
    states = [env.unwrapped.state.to_array()]
    rows = {k: [] for k in LOG_COLUMNS[1:]}
    done, step = False, 0
    while not done and (max_steps is None or step < max_steps):
        # Update environment: act greedily with G.
        q_g = pg.q_values()
        action, explored = _choose(q_g, rng, epsilon)
        for key, value in (("state", states[-1]), ("action", action), ("q_g", q_g), ("q_c", recent.q_c[-1].cpu().numpy()),
                           ("random_action", explored)):
            rows[key].append(value)
        obs, _, term, trunc, _ = env.step(action)
        done = bool(term or trunc)
        pg.observe(obs)
        pc.observe(obs)
        recent.add(pc.input_tensor(), pc.q_values(), _observe(ps, obs))
        states.append(env.unwrapped.state.to_array())

        # Content transfer: one optimizer step on MSE(G(batch), C(batch)).
        if not config.persistent_optimizer:
            opt = _make_optimizer(config.optimizer, g_params, config.lr)
        l_content = _content_step(gen, opt, recent, config, recurrent, step)

        # Style transfer: move w_G toward w_S.
        info = _style_update(gen, g_params, w_s, recent, config, recurrent, ratio_share(config, step, horizon))
        if not (np.isfinite(info["distance_after"]) and np.isfinite(l_content)):
            raise NPSTError(f"NaN/inf after the style step at step {step}")
        rows["l_content"].append(l_content)
        rows["l_style"].append(info["distance_before"])
        rows["l_style_after"].append(info["distance_after"])
        rows["l_content_after_style"].append(content_loss_now(gen, recent, config.batch_size, recurrent))
        step += 1
        if progress is not None:
            progress(step, rows)
    res = _result(gen, rows, states, env, arch, scenario, seed, config, g_params, w_s, t0)
    res.summary.update(epsilon=float(epsilon), start=None if start is None else [int(v) for v in start])
    return res


def _observe(policy: QPolicy | None, obs) -> np.ndarray | None:
    """The style net's values at ``obs`` (it walks alongside G, as C does); None without one."""
    if policy is None:
        return None
    policy.observe(obs)
    return policy.q_values()


def _result(gen, rows: dict, states: list, env, arch: str, scenario: str, seed: int, config: NPSTConfig,
            g_params, w_s, t0: float) -> NPSTResult:
    """Freeze G and gather the per-step log, the episode's metrics and the summary."""
    gen.eval()
    for p in gen.parameters():
        p.requires_grad_(False)
    step = len(rows["l_content"])
    log = {"step": np.arange(step), **{k: np.asarray(v) for k, v in rows.items()}}
    states_arr = np.asarray(states)
    metrics = episode_metrics(scenario, states_arr, env.unwrapped.config)
    summary = {
        "arch": arch, "scenario": scenario, "seed": int(seed), "steps": step,
        "l_content": float(np.mean(log["l_content"])) if step else float("nan"),
        "l_style": float(np.mean(log["l_style"])) if step else float("nan"),
        "l_content_after_style": float(np.mean(log["l_content_after_style"])) if step else float("nan"),
        "random_actions": int(np.sum(log["random_action"])) if step else 0,
        "final_style_distance": weight_distance(g_params, w_s),
        "n_parameters": n_parameters(gen), "wall_s": round(time.perf_counter() - t0, 3),
        "config": config.to_dict(),
    }
    return NPSTResult(net=gen.cpu(), log=log, states=states_arr, metrics=metrics, summary=summary)


LOG_COLUMNS = ("step", "state", "action", "q_g", "q_c", "l_content", "l_style", "l_style_after",
               "l_content_after_style", "random_action")


def log_csv(log: dict) -> str:
    """The per-step log as CSV text (vectors expand into numbered columns)."""
    t = len(log["step"])
    header, cols = [], []
    for key in LOG_COLUMNS:
        arr = np.asarray(log[key])
        if arr.ndim == 2:
            header += [f"{key}_{i}" for i in range(arr.shape[1])]
            cols += [arr[:, i] for i in range(arr.shape[1])]
        else:
            header.append(key)
            cols.append(arr)
    lines = [",".join(header)]
    for i in range(t):
        lines.append(",".join(_fmt(c[i]) for c in cols))
    return "\n".join(lines) + "\n"


def _fmt(v) -> str:
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    return f"{float(v):.9g}"


__all__ = ["LOG_COLUMNS", "NPSTConfig", "NPSTError", "NPSTResult", "check_pair", "log_csv", "npst_transfer",
           "ratio_share"]
