"""Q-learning of the three architectures on an IRL reward (DESIGN section 6).

The loop reads top to bottom: exploration episodes (random actions, buffer
filling), then training episodes with a linearly decaying epsilon; after each
env step (every ``train_every`` steps) one Adam step on the MSE between
Q(s, a) and r + gamma * max_a' Q_target(s', a'). DRQN trains on sampled
windows of stored episodes (burn-in when a window starts mid-episode) and
carries its hidden state while acting.

Reward: r_t = R(latent(history up to t+1)), the IRL table scaled to a unit
range. The shift follows the demonstrations: when every demo ends by
termination (grid content reaches the target) the reward lies in [-1, 0], so
ending the episode is attractive; otherwise in [0, 1], so staying alive is
(the styles never end early). In catch-ball every episode has the same
length, so the shift changes nothing there.
"""

from __future__ import annotations

import copy
import csv
import math
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from npst_robot.envs import make_env
from npst_robot.envs.latent import LatentSpace, latent_space
from npst_robot.envs.metrics import episode_metrics
from npst_robot.policies.agent import CODECS, QPolicy
from npst_robot.policies.presets import load_preset, section
from npst_robot.policies.qnets import build_qnet, check_arch, default_frames
from npst_robot.policies.replay import ReplayBuffer


class TrainingError(RuntimeError):
    """Training diverged (NaN/inf loss or weights) or was given inconsistent inputs."""


@dataclass
class QLearningConfig:
    """Q-learning hyperparameters (one preset section, ``[qlearning.<scenario>]``)."""

    gamma: float = 0.99
    """Discount factor."""
    lr: float = 5e-4
    """Adam learning rate."""
    batch_size: int = 32
    """Transitions (or DRQN windows) per update."""
    replay_size: int = 50000
    """Replay buffer capacity in frames."""
    epsilon_start: float = 1.0
    """Epsilon at the first training episode."""
    epsilon_end: float = 0.05
    """Epsilon at the last training episode (linear in between)."""
    exploration_episodes: int = 20
    """Episodes of random actions before training starts."""
    training_episodes: int = 400
    """Episodes with updates."""
    train_every: int = 1
    """Env steps between updates."""
    target_update_every: int = 500
    """Env steps between target-network copies; 0 = no target network."""
    drqn_sequence: int = 8
    """DRQN: transitions per sampled window."""
    drqn_burn_in: int = 2
    """DRQN: leading steps of a mid-episode window used only to warm up the LSTM."""
    drqn_train_every: int = 0
    """DRQN: env steps between updates (0 = ``train_every``); a window update costs ~10 single ones."""

    @classmethod
    def from_preset(cls, preset: str | dict, scenario: str, **overrides) -> "QLearningConfig":
        p = load_preset(preset) if not isinstance(preset, dict) else preset
        values = dict(section(p, "qlearning", scenario))
        values.update({k: v for k, v in overrides.items() if v is not None})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"preset {p.get('_path')}: unknown keys in [qlearning.{scenario}]: {unknown}")
        cfg = cls(**values)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        if not 0 <= self.gamma <= 1:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        for name in ("lr",):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("batch_size", "replay_size", "train_every", "drqn_sequence"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("exploration_episodes", "training_episodes", "target_update_every", "drqn_burn_in",
                     "drqn_train_every"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


def scale_reward(reward: np.ndarray, demos_terminate: bool) -> np.ndarray:
    """The IRL table mapped to [-1, 0] (demos end by termination) or [0, 1]."""
    r = np.asarray(reward, dtype=np.float64)
    if not np.all(np.isfinite(r)):
        raise TrainingError("the reward table has NaN or inf entries")
    lo, hi = float(r.min()), float(r.max())
    if hi - lo < 1e-12:
        raise TrainingError("the reward table is constant: IRL learned nothing to train on")
    scaled = (r - (hi if demos_terminate else lo)) / (hi - lo)
    return scaled.astype(np.float32)


@dataclass
class TrainResult:
    net: nn.Module
    curve: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)


def _td_loss(net, target, batch, codec, gamma) -> torch.Tensor:
    obs = codec.decode(batch.obs)
    nxt = codec.decode(batch.next_obs)
    q = net(obs).gather(1, torch.as_tensor(batch.actions)[:, None])[:, 0]
    with torch.no_grad():
        q_next = target(nxt).max(1).values
        y = torch.as_tensor(batch.rewards) + gamma * (1 - torch.as_tensor(batch.terminal)) * q_next
    return nn.functional.mse_loss(q, y)


def _drqn_loss(net, target, seq, codec, gamma) -> torch.Tensor:
    frames = codec.decode(seq.frames)                       # (B, L+1, 1, H, W)
    q, _ = net(frames)                                      # (B, L+1, A)
    acts = torch.as_tensor(seq.actions)
    q_sa = q[:, :-1].gather(2, acts[..., None])[..., 0]
    with torch.no_grad():
        qt, _ = target(frames) if target is not net else (q.detach(), None)
        y = torch.as_tensor(seq.rewards) + gamma * (1 - torch.as_tensor(seq.terminal)) * qt[:, 1:].max(2).values
    mask = torch.as_tensor(seq.mask)
    return ((q_sa - y) ** 2 * mask).sum() / mask.sum().clamp(min=1.0)


def train_qnet(scenario: str, behaviour: str, arch: str, reward: np.ndarray, demos_terminate: bool,
               config: QLearningConfig, seed: int = 0, latent: LatentSpace | None = None,
               progress: Callable[[dict], None] | None = None, should_stop: Callable[[], bool] | None = None
               ) -> TrainResult:
    """Train one Q-network on a latent reward table; deterministic for a seed."""
    check_arch(arch)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    latent = latent or latent_space(scenario, behaviour)
    if len(reward) != latent.n_states:
        raise TrainingError(f"reward table has {len(reward)} entries, the {scenario}/{behaviour} "
                            f"latent space has {latent.n_states}")
    r_table = scale_reward(reward, demos_terminate)
    env = make_env(scenario)
    frames = default_frames(arch)
    size = env.observation_space.shape[-1]
    net = build_qnet(arch, (frames, size, size), env.action_space.n)
    target = copy.deepcopy(net) if config.target_update_every > 0 else net
    opt = torch.optim.Adam(net.parameters(), lr=config.lr)
    codec = CODECS[scenario]
    buffer = ReplayBuffer(config.replay_size, env.observation_space.shape, stack=frames)
    policy = QPolicy(net, arch, scenario)
    total = config.exploration_episodes + config.training_episodes
    train_every = config.drqn_train_every if arch == "drqn" and config.drqn_train_every else config.train_every
    curve, step_count, t0 = [], 0, time.perf_counter()
    for episode in range(total):
        exploring = episode < config.exploration_episodes
        k = episode - config.exploration_episodes
        n_train = max(config.training_episodes - 1, 1)
        epsilon = 1.0 if exploring else config.epsilon_start + (config.epsilon_end - config.epsilon_start) * k / n_train
        obs, _ = env.reset(seed=int(seed * 1_000_003 + episode))
        policy.reset()
        buffer.start_episode(codec.encode(obs))
        policy.observe(obs)
        history = [env.unwrapped.state.to_array()]
        ep_return, losses, done = 0.0, [], False
        while not done:
            if exploring:
                a = int(rng.integers(env.action_space.n))
            else:
                net.eval()
                a, _ = policy.act(epsilon, rng)
            obs, _, term, trunc, _ = env.step(a)
            policy.observe(obs)
            history.append(env.unwrapped.state.to_array())
            r = float(r_table[latent.index(history[-3:])])
            buffer.add(a, r, codec.encode(obs), bool(term))
            ep_return += r
            done = term or trunc
            step_count += 1
            if not exploring and step_count % train_every == 0 and buffer.size > config.batch_size * 2:
                net.train()
                if arch == "drqn":
                    batch = buffer.sample_sequences(config.batch_size, config.drqn_sequence,
                                                    config.drqn_burn_in, rng)
                    loss = _drqn_loss(net, target, batch, codec, config.gamma)
                else:
                    loss = _td_loss(net, target, buffer.sample(config.batch_size, rng), codec, config.gamma)
                if not torch.isfinite(loss):
                    raise TrainingError(f"{scenario}/{behaviour}/{arch}: loss became {loss.item()} at "
                                        f"episode {episode}, step {step_count} (lr {config.lr} too high?)")
                opt.zero_grad()
                loss.backward()
                opt.step()
                losses.append(loss.item())
                if config.target_update_every > 0 and step_count % config.target_update_every == 0:
                    target.load_state_dict(net.state_dict())
        m = episode_metrics(scenario, np.asarray(history), env.unwrapped.config)
        row = {"episode": episode, "phase": "explore" if exploring else "train", "steps": m["steps"],
               "return": ep_return, "epsilon": epsilon, "loss": float(np.mean(losses)) if losses else math.nan,
               "win": int(m["win"]), "nervous_moves": m["nervous_moves"],
               "env_steps_total": step_count, "wall_s": time.perf_counter() - t0}
        if scenario == "grid":
            row["final_row"] = m["final_row"]
        curve.append(row)
        if progress:
            progress(row)
        if should_stop and should_stop():
            break
    for name, p in net.named_parameters():
        if not torch.isfinite(p).all():
            raise TrainingError(f"{scenario}/{behaviour}/{arch}: weights '{name}' became NaN/inf")
    net.eval()
    last = [r for r in curve if r["phase"] == "train"][-50:] or curve[-50:]
    summary = {"episodes": len(curve), "env_steps": step_count, "wall_s": round(time.perf_counter() - t0, 2),
               "last50_return_mean": float(np.mean([r["return"] for r in last])),
               "last50_win_rate": float(np.mean([r["win"] for r in last])),
               "last50_nervous_moves_mean": float(np.mean([r["nervous_moves"] for r in last])),
               "config": asdict(config)}
    return TrainResult(net=net, curve=curve, summary=summary)


def write_curve(curve: list[dict], csv_path: Path, png_path: Path | None = None, title: str = "") -> None:
    """The training curve as CSV (atomic) and, optionally, a PNG plot."""
    from npst_robot.io import atomic_write_bytes
    import io

    keys = list(dict.fromkeys(k for row in curve for k in row))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(curve)
    atomic_write_bytes(Path(csv_path), buf.getvalue().encode(), overwrite=True)
    if png_path is None:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = np.array([r["episode"] for r in curve])
    ret = np.array([r["return"] for r in curve])
    loss = np.array([r["loss"] for r in curve], dtype=float)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a1.plot(ep, ret, lw=0.6, alpha=0.5, label="return")
    if len(ret) >= 20:
        a1.plot(ep[19:], np.convolve(ret, np.ones(20) / 20, mode="valid"), lw=1.5, label="mean of 20")
    a1.set_ylabel("return (scaled IRL reward)")
    a1.legend(loc="best")
    a2.plot(ep, loss, lw=0.8)
    a2.set_yscale("log")
    a2.set_ylabel("TD loss (MSE)")
    a2.set_xlabel("episode")
    fig.suptitle(title)
    fig.tight_layout()
    tmp = Path(png_path).with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(png_path)
