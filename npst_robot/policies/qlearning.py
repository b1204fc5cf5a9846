"""Q-learning of the three architectures on an IRL reward (docs/architecture.md, "The paper's parts";
docs/learning.md).

The loop reads top to bottom: exploration episodes (random actions, buffer
filling), then training episodes with a linearly decaying epsilon; after each
env step (every ``train_every`` steps) one Adam step on the MSE between
Q(s, a) and r + gamma * max_a' Q_target(s', a'). DRQN trains on sampled
windows of stored episodes (burn-in when a window starts mid-episode) and
carries its hidden state while acting.

Reward: r_t = R(latent(history up to t+1)), the IRL table scaled to a unit
range. The shift follows the demonstrations: when every demo ends by
termination (grid content reaches the target) the reward lies in [-1, 0], so
ending the episode is attractive; otherwise in [0, 1], so staying alive is.
A style is always shifted to [0, 1]: reaching the target is the content's part of
NPST (the paper's styles never end early anyway). In catch-ball every episode has the same
length, so the shift changes nothing there.

A style on the generic latent (a user's) is trained, where the preset says
``style_mdp = "irl"``, on the MDP its reward was learned on instead: the IRL's discount
(its irl.json's ``config.gamma``) and the reward only scaled to a unit range, not shifted,
so ending the episode at the target is worth what IRL made it worth. A user's demos
usually reach the target, and IRL learned their mood together with that end; the shifted
reward made the style net stay alive instead (on a three-demo "dip" style: the style net
pushed against the canvas's edge for 60 steps, where on the IRL's own MDP it dips and
reaches the target in 21; docs/styles.md). :func:`training_mdp` decides.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
import torch
from torch import nn

from npst_robot.envs import make_env
from npst_robot.envs.latent import LatentSpace, latent_space
from npst_robot.envs.metrics import episode_metrics
from npst_robot.policies.agent import CODECS, QPolicy
from npst_robot.policies.compute import ComputeConfig
from npst_robot.policies.curves import episode_row, summarise, write_curve
from npst_robot.policies.presets import DEFAULT_PRESET
from npst_robot.policies.qlearning_config import (QLearningConfig, epsilon_at, learning_starts,
                                                  planned_episodes, update_every)
from npst_robot.policies.qnets import build_qnet, check_arch, default_frames
from npst_robot.policies.replay_buffer import ReplayBuffer
from npst_robot.policies.selection import Selector


class TrainingError(RuntimeError):
    """Training diverged (NaN/inf loss or weights) or was given inconsistent inputs."""


def scale_reward(reward: np.ndarray, demos_terminate: bool, shift: bool = True) -> np.ndarray:
    """The IRL table mapped to [-1, 0] (demos end by termination) or [0, 1]; ``shift=False``: only divided by
    its range (the IRL's own MDP, :func:`training_mdp`)."""
    r = np.asarray(reward, dtype=np.float64)
    if not np.all(np.isfinite(r)):
        raise TrainingError("the reward table has NaN or inf entries")
    lo, hi = float(r.min()), float(r.max())
    if hi - lo < 1e-12:
        raise TrainingError("the reward table is constant: IRL learned nothing to train on")
    scaled = (r - ((hi if demos_terminate else lo) if shift else 0.0)) / (hi - lo)
    return scaled.astype(np.float32)


def training_mdp(behaviour: str, latent: LatentSpace, reward: np.ndarray, demos_terminate: bool,
                 config: QLearningConfig, reward_gamma: float | None) -> tuple[np.ndarray, float, str]:
    """(reward table, discount, name) a net of ``behaviour`` is trained on (the module's doc): "irl" for a style
    on the generic latent where ``config.style_mdp`` asks for it and the reward's discount is known, else the
    shifted reward with ``config.gamma``."""
    generic = (getattr(latent, "spec", None) or {}).get("kind") == "generic"
    if behaviour != "content" and generic and config.style_mdp == "irl" and reward_gamma is not None:
        return scale_reward(reward, False, shift=False), float(reward_gamma), "irl"
    return scale_reward(reward, demos_terminate and behaviour == "content"), config.gamma, "shifted"


@dataclass
class TrainResult:
    net: nn.Module
    curve: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)


def _on(array, device, channels_last: bool = False) -> torch.Tensor:
    t = torch.as_tensor(array).to(device, non_blocking=True)
    return t.contiguous(memory_format=torch.channels_last) if channels_last and t.dim() == 4 else t


def _td_loss(net, target, batch, codec, gamma, compute: ComputeConfig | None = None) -> torch.Tensor:
    """MSE between Q(s, a) and r + gamma max_a' Q_target(s', a'), in fp32 (the passes under ``compute``'s autocast)."""
    device = next(net.parameters()).device
    nhwc = bool(compute and compute.channels_last)
    obs = _on(codec.decode(batch.obs), device, nhwc)
    nxt = _on(codec.decode(batch.next_obs), device, nhwc)
    with compute.autocast() if compute else torch.autocast(device.type, enabled=False):
        q = net(obs).float().gather(1, _on(batch.actions, device)[:, None])[:, 0]
        with torch.no_grad():
            q_next = target(nxt).float().max(1).values
    y = _on(batch.rewards, device) + gamma * (1 - _on(batch.terminal, device)) * q_next
    return nn.functional.mse_loss(q, y)


def _drqn_loss(net, target, seq, codec, gamma, compute: ComputeConfig | None = None) -> torch.Tensor:
    """The masked TD loss of DRQN windows (frames 0..L; the online net needs only 0..L-1).

    A window with n < L transitions is padded after its frame n; the nets skip the
    padding (``seq.lengths``), whose steps the mask leaves out of the loss anyway.
    """
    device = next(net.parameters()).device
    frames = _on(codec.decode(seq.frames), device)                   # (B, L+1, 1, H, W)
    lengths = seq.lengths                                            # (B,) NumPy: the kept frames are indexed on the CPU
    with compute.autocast() if compute else torch.autocast(device.type, enabled=False):
        if target is net:
            q = net.unroll(frames, lengths).float()                  # (B, L+1, A)
            qt = q.detach()
        else:
            q = net.unroll(frames[:, :-1], lengths).float()          # (B, L, A)
            with torch.no_grad():
                qt = target.unroll(frames, lengths).float()
    acts = _on(seq.actions, device)
    q_sa = q[:, : acts.shape[1]].gather(2, acts[..., None])[..., 0]
    y = _on(seq.rewards, device) + gamma * (1 - _on(seq.terminal, device)) * qt[:, 1:].max(2).values
    mask = _on(seq.mask, device)
    return ((q_sa - y) ** 2 * mask).sum() / mask.sum().clamp(min=1.0)


@dataclass
class _Run:
    """One training run's state: the env, the nets, the optimiser, the buffer and the counters."""

    scenario: str
    behaviour: str
    arch: str
    config: QLearningConfig
    latent: LatentSpace
    r_table: np.ndarray
    rng: np.random.Generator
    env: object
    net: nn.Module
    target: nn.Module
    opt: torch.optim.Optimizer
    buffer: ReplayBuffer
    policy: QPolicy
    compute: ComputeConfig
    step_count: int = 0


def _start(scenario, behaviour, arch, reward, demos_terminate, config, seed, latent,
           compute: ComputeConfig, reward_gamma: float | None = None) -> _Run:
    """Seed torch and numpy, then build the env, the nets, the optimiser and the buffer (in this order).

    The nets live on ``compute``'s device (NHWC when channels_last); a separate target
    net is held in bf16 when the update runs under bf16 autocast (autocast would cast
    its weights on every pass; the copy from the online net rounds them once).
    """
    check_arch(arch)
    device, bf16 = compute.torch_device(), compute.use_bf16()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    latent = latent or latent_space(scenario, behaviour)
    if len(reward) != latent.n_states:
        raise TrainingError(f"reward table has {len(reward)} entries, the {scenario}/{behaviour} "
                            f"latent space has {latent.n_states}")
    r_table, gamma, _ = training_mdp(behaviour, latent, reward, demos_terminate, config, reward_gamma)
    if gamma != config.gamma:
        config = replace(config, gamma=gamma)
    env = make_env(scenario)
    frames = default_frames(arch)
    size = env.observation_space.shape[-1]
    net = build_qnet(arch, (frames, size, size), env.action_space.n).to(device)
    if compute.channels_last:
        net = net.to(memory_format=torch.channels_last)
    target = copy.deepcopy(net) if config.target_update_every > 0 else net
    if bf16 and target is not net:
        target = target.to(torch.bfloat16)
    target.requires_grad_(target is net)
    opt = compute.adam(net.parameters(), config.lr)
    buffer = ReplayBuffer(config.replay_size, env.observation_space.shape, stack=frames)
    return _Run(scenario, behaviour, arch, config, latent, r_table, rng, env, net, target, opt, buffer,
                QPolicy(net, arch, scenario), compute)


def _update(run: _Run, episode: int) -> float:
    """One Adam step on the TD loss of a sampled batch (DRQN: windows); returns the loss."""
    cfg, net, codec = run.config, run.net, CODECS[run.scenario]
    net.train()
    if run.arch == "drqn":
        batch = run.buffer.sample_sequences(cfg.batch_size, cfg.drqn_sequence, cfg.drqn_burn_in, run.rng)
        loss = _drqn_loss(net, run.target, batch, codec, cfg.gamma, run.compute)
    else:
        loss = _td_loss(net, run.target, run.buffer.sample(cfg.batch_size, run.rng), codec, cfg.gamma, run.compute)
    if not torch.isfinite(loss):
        raise TrainingError(f"{run.scenario}/{run.behaviour}/{run.arch}: loss became {loss.item()} at "
                            f"episode {episode}, step {run.step_count} (lr {cfg.lr} too high?)")
    run.opt.zero_grad(set_to_none=True)
    loss.backward()
    run.opt.step()
    if cfg.target_update_every > 0 and run.step_count % cfg.target_update_every == 0:
        run.target.load_state_dict(net.state_dict())
    return loss.item()


def _episode(run: _Run, episode: int, seed: int, epsilon: float, exploring: bool):
    """Play one episode, storing transitions and updating; returns (states, return, losses)."""
    env, policy, buffer, codec = run.env, run.policy, run.buffer, CODECS[run.scenario]
    every, starts = update_every(run.config, run.arch), learning_starts(run.config)
    obs, _ = env.reset(seed=int(seed * 1_000_003 + episode))
    policy.reset()
    buffer.start_episode(codec.encode(obs))
    policy.observe(obs)
    history = [env.unwrapped.state.to_array()]
    ep_return, losses, done = 0.0, [], False
    while not done:
        if exploring:
            a = int(run.rng.integers(env.action_space.n))
        else:
            run.net.eval()
            a = policy.action(epsilon, run.rng, env.action_space.n)
        obs, _, term, trunc, _ = env.step(a)
        policy.observe(obs)
        history.append(env.unwrapped.state.to_array())
        r = float(run.r_table[run.latent.index(history[-run.latent.window:])])
        buffer.add(a, r, codec.encode(obs), bool(term))
        ep_return += r
        done = term or trunc
        run.step_count += 1
        if not exploring and run.step_count % every == 0 and buffer.size > starts:
            losses.append(_update(run, episode))
    return history, ep_return, losses


def _check_due(config: QLearningConfig, episode: int, n_main: int, extra: int) -> bool:
    """Whether a greedy check follows this episode: every select_every training (or extra) episodes and the last."""
    if episode < n_main:
        done = episode - config.exploration_episodes + 1
        return done % config.select_every == 0 or episode == n_main - 1
    return extra % config.select_every == 0 or extra == config.extra_episodes


def restart_seed(seed: int, attempt: int) -> int:
    """The seed of a run's ``attempt`` (0: ``seed`` itself; restarts: a 32-bit seed from ``(seed, attempt)``).

    Seeds of restarts come from numpy's SeedSequence, so they are far from the small
    seeds a user passes: a restart of seed 1 is not seed 2's training.
    """
    if attempt == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), int(attempt)]).generate_state(1, np.uint32)[0])


@dataclass
class _Attempt:
    """One training from scratch: its curve, its net (the chosen check's weights loaded), its checks."""

    attempt: int
    seed: int
    curve: list[dict]
    net: nn.Module
    selector: Selector
    extra: int
    step_count: int
    stopped: bool

    @property
    def final(self) -> bool:
        """No restart follows this training: it was stopped, has no bar, or passed it."""
        return self.stopped or not self.selector.active or self.selector.passed

    def closeness(self) -> tuple:
        chosen = self.selector.choose()
        return (-1,) if chosen is None else chosen.closeness()

    def selection(self) -> dict:
        return self.selector.summary(self.curve[-1]["episode"], self.extra)

    def record(self) -> dict:
        sel = self.selection()
        return {"attempt": self.attempt, "seed": self.seed, "episodes": len(self.curve),
                **{k: sel[k] for k in ("checks", "checks_passed", "extra_episodes", "selected_episode", "passes")}}


def train_qnet(scenario: str, behaviour: str, arch: str, reward: np.ndarray, demos_terminate: bool,
               config: QLearningConfig, seed: int = 0, latent: LatentSpace | None = None,
               progress: Callable[[dict], None] | None = None, should_stop: Callable[[], bool] | None = None,
               compute: ComputeConfig | None = None, reward_gamma: float | None = None) -> TrainResult:
    """Train one Q-network on a latent reward table; deterministic for a seed on one machine.

    ``reward_gamma``: the discount the reward was learned with (its irl.json), for :func:`training_mdp`.

    ``progress(row)`` is called after each episode with its curve row; ``should_stop()``
    is asked after each episode and ends training early when true. ``compute`` says
    where and how the update runs (default: the default preset's ``[device]`` for the
    scenario); the returned net is always an fp32 CPU module. With ``config.select_every``
    the net returned is the one policies/selection.py's rule picks from greedy checks
    against the behaviour bar (training may go on for ``extra_episodes``); when no
    check of a run passed, up to ``config.restarts`` fresh runs follow (seeds from
    :func:`restart_seed`), stopping at the first that passes; if none does, the run
    closest to its bar is returned. Every run's episodes are in the curve (column
    ``attempt``). A stopped run returns its last net.
    """
    if config.exploration_episodes + config.training_episodes == 0:
        raise TrainingError(f"{scenario}/{behaviour}/{arch}: nothing to train: exploration_episodes and "
                            "training_episodes are both 0")
    compute = compute or ComputeConfig.from_preset(DEFAULT_PRESET, scenario)
    t0, attempts = time.perf_counter(), []
    for k in range(config.restarts + 1):
        a = _train_attempt(scenario, behaviour, arch, reward, demos_terminate, config, k, restart_seed(seed, k),
                           latent, progress, should_stop, compute, t0, reward_gamma)
        attempts.append(a)
        if a.final:
            break
    best = attempts[-1] if attempts[-1].final else max(attempts, key=_Attempt.closeness)
    net = best.net.to("cpu").to(memory_format=torch.contiguous_format).eval()
    curve = [row for a in attempts for row in a.curve]
    summary = summarise(best.curve, sum(a.step_count for a in attempts), time.perf_counter() - t0, config)
    summary["episodes"] = len(curve)
    summary["compute"] = compute.resolved()
    _, gamma, mdp = training_mdp(behaviour, latent or latent_space(scenario, behaviour), reward, demos_terminate,
                                 config, reward_gamma)
    summary["mdp"] = {"kind": mdp, "gamma": gamma}
    if best.selector.active:
        summary["selection"] = {**best.selection(), "tail_episodes": config.tail_episodes,
                                "attempt": best.attempt, "seed": best.seed, "restarts": len(attempts) - 1,
                                "attempts": [a.record() for a in attempts]}
    return TrainResult(net=net, curve=curve, summary=summary)


def _train_attempt(scenario, behaviour, arch, reward, demos_terminate, config: QLearningConfig, attempt: int,
                   seed: int, latent, progress, should_stop, compute: ComputeConfig, t0: float,
                   reward_gamma: float | None = None) -> _Attempt:
    """One training from scratch with ``seed``: episodes, greedy checks, extra episodes, the rule's net."""
    run = _start(scenario, behaviour, arch, reward, demos_terminate, config, seed, latent, compute, reward_gamma)
    selector = Selector(scenario, behaviour, arch, config.select_episodes if config.select_every else 0,
                        keep=config.select_keep)
    n_schedule = config.exploration_episodes + config.training_episodes
    n_main = planned_episodes(config, scenario, behaviour)   # with the tail where the selector is active
    curve, episode, extra, stopped = [], 0, 0, False
    while True:
        exploring = episode < config.exploration_episodes
        epsilon = epsilon_at(config, min(episode, n_schedule - 1))   # the tail and extra episodes: epsilon_end
        history, ep_return, losses = _episode(run, episode, seed, epsilon, exploring)
        m = episode_metrics(scenario, np.asarray(history), run.env.unwrapped.config)
        row = episode_row(episode, exploring, m, ep_return, epsilon, losses, run.step_count,
                          time.perf_counter() - t0, scenario)
        row["attempt"] = attempt
        if selector.active and not exploring and _check_due(config, episode, n_main, extra):
            c = selector.check(run.net, episode)
            row["greedy_bar"], row["greedy_value"] = int(c.passed), c.bar["value"]
        curve.append(row)
        if progress:
            progress(row)
        if should_stop and should_stop():
            stopped = True
            break
        episode += 1
        if episode >= n_main:
            if not selector.active or selector.passed or extra >= config.extra_episodes:
                break
            extra += 1
    chosen = None if stopped else selector.choose()
    if chosen is not None and chosen.episode != curve[-1]["episode"]:
        run.net.load_state_dict(chosen.state)
    for name, p in run.net.named_parameters():
        if not torch.isfinite(p).all():
            raise TrainingError(f"{scenario}/{behaviour}/{arch}: weights '{name}' became NaN/inf")
    return _Attempt(attempt, seed, curve, run.net, selector, extra, run.step_count, stopped)


__all__ = ["QLearningConfig", "TrainResult", "TrainingError", "epsilon_at", "learning_starts", "planned_episodes",
           "restart_seed", "scale_reward", "train_qnet", "update_every", "write_curve"]
