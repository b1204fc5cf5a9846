#!/usr/bin/env python3
"""Q-learning throughput: our trainer vs Stable-Baselines3's DQN, same env, net and settings.

    python benchmarks/bench_qlearning.py [--grid-steps 3000] [--catch-steps 800]

For each scenario and architecture: env steps/s including one update per step
(batch 32, Adam, MSE, replay, target network), our loop alone; for DQN and SQN
also SB3's DQN with the same network (our conv stack + fc512 as a custom
features extractor, net_arch=[] so its head is the same fc|A|), the same
reward (the IRL table through a wrapper), the same hyperparameters, one torch
thread. Then the pure forward+backward+Adam time per batch and our loop's
overhead above it. DRQN has no SB3 counterpart.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np
import torch

torch.set_num_threads(1)

from npst_robot.envs import make_env  # noqa: E402
from npst_robot.envs.latent import latent_space  # noqa: E402
from npst_robot.policies.agent import CODECS  # noqa: E402
from npst_robot.policies.qlearning import QLearningConfig, _drqn_loss, _td_loss, train_qnet  # noqa: E402
from npst_robot.policies.qnets import build_qnet, default_frames  # noqa: E402
from npst_robot.policies.replay import ReplayBuffer  # noqa: E402


class LatentReward(gymnasium.Wrapper):
    """The IRL-style reward r = R(latent(history)) on a frame-stacked env, for SB3."""

    def __init__(self, env, latent, table):
        super().__init__(env)
        self.latent, self.table = latent, table

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self.history = [self.env.unwrapped.state.to_array()]
        return obs, info

    def step(self, a):
        obs, _, term, trunc, info = self.env.step(a)
        self.history.append(self.env.unwrapped.state.to_array())
        return obs, float(self.table[self.latent.index(self.history[-3:])]), term, trunc, info


def config_for(scenario: str, steps: int) -> QLearningConfig:
    return QLearningConfig(gamma=0.99, lr=1e-4, batch_size=32, replay_size=10000, epsilon_start=0.5,
                           epsilon_end=0.05, exploration_episodes=1, training_episodes=10_000,
                           train_every=1, target_update_every=500, drqn_sequence=8, drqn_burn_in=2)


def ours(scenario: str, arch: str, steps: int) -> float:
    latent = latent_space(scenario, "fall")
    cfg = config_for(scenario, steps)
    seen = {}

    def stop():
        return seen.get("steps", 0) >= steps

    def track(row):
        seen["steps"] = row["env_steps_total"]
        seen["wall"] = row["wall_s"]
        seen.setdefault("t_start_steps", row["env_steps_total"])
        seen.setdefault("t_start_wall", row["wall_s"])

    train_qnet(scenario, "fall", arch, latent.features[:, 0], False, cfg, seed=0, latent=latent,
               progress=track, should_stop=stop)
    # exclude the exploration episode (no updates)
    return (seen["steps"] - seen["t_start_steps"]) / (seen["wall"] - seen["t_start_wall"])


def sb3(scenario: str, arch: str, steps: int) -> float | None:
    try:
        from stable_baselines3 import DQN
        from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    except ImportError:
        return None
    latent = latent_space(scenario, "fall")
    env = LatentReward(make_env(scenario, frames=4), latent, latent.features[:, 0])
    size = env.observation_space.shape[-1]
    ref = build_qnet(arch, (4, size, size), env.action_space.n)

    class Extractor(BaseFeaturesExtractor):
        def __init__(self, observation_space):
            super().__init__(observation_space, features_dim=512)
            self.convs = build_qnet(arch, (4, size, size), env.action_space.n).convs
            self.fc = torch.nn.Sequential(*list(ref.head.children())[:3])  # Flatten, Linear, ReLU

        def forward(self, x):
            return self.fc(self.convs(x))

    cfg = config_for(scenario, steps)
    model = DQN("CnnPolicy" if scenario == "catch" else "MlpPolicy", env, learning_rate=cfg.lr,
                buffer_size=cfg.replay_size, learning_starts=200, batch_size=cfg.batch_size, gamma=cfg.gamma,
                train_freq=1, gradient_steps=1, target_update_interval=cfg.target_update_every,
                exploration_fraction=0.5, exploration_initial_eps=0.5, exploration_final_eps=0.05,
                optimize_memory_usage=False, replay_buffer_kwargs={"handle_timeout_termination": False},
                policy_kwargs={"features_extractor_class": Extractor, "net_arch": [],
                               "normalize_images": scenario == "catch"},
                device="cpu", seed=0, verbose=0)
    model.learn(total_timesteps=200)  # warm-up: fill learning_starts, no timing
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def update_ms(scenario: str, arch: str, reps: int = 30) -> float:
    env = make_env(scenario)
    size = env.observation_space.shape[-1]
    frames = default_frames(arch)
    net = build_qnet(arch, (frames, size, size), env.action_space.n)
    target = build_qnet(arch, (frames, size, size), env.action_space.n)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    codec = CODECS[scenario]
    rb = ReplayBuffer(5000, env.observation_space.shape, stack=frames)
    rng = np.random.default_rng(0)
    for e in range(20):
        obs, _ = env.reset(seed=e)
        rb.start_episode(codec.encode(obs))
        done = False
        while not done:
            obs, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
            rb.add(0, 0.0, codec.encode(obs), term)
            done = term or trunc
    batches = [rb.sample_sequences(32, 8, 2, rng) if arch == "drqn" else rb.sample(32, rng) for _ in range(reps)]
    loss_fn = _drqn_loss if arch == "drqn" else _td_loss
    t0 = time.perf_counter()
    for b in batches:
        loss = loss_fn(net, target, b, codec, 0.99)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return 1e3 * (time.perf_counter() - t0) / reps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grid-steps", type=int, default=3000)
    parser.add_argument("--catch-steps", type=int, default=800)
    parser.add_argument("--archs", default="dqn,sqn,drqn")
    args = parser.parse_args()
    print(f"{'scenario':8s} {'arch':5s} {'ours steps/s':>13s} {'SB3 steps/s':>12s} {'ratio':>6s} "
          f"{'fwd+bwd ms':>11s} {'loop overhead':>14s}")
    for scenario, steps in (("grid", args.grid_steps), ("catch", args.catch_steps)):
        for arch in args.archs.split(","):
            o = ours(scenario, arch, steps)
            s = sb3(scenario, arch, steps) if arch != "drqn" else None
            ms = update_ms(scenario, arch)
            overhead = 1 - (ms / 1e3) / (1 / o)
            ratio = f"{o / s:6.2f}" if s else "     -"
            sb = f"{s:12.1f}" if s else "           -"
            print(f"{scenario:8s} {arch:5s} {o:13.1f} {sb} {ratio} {ms:11.2f} {100 * overhead:13.1f}%", flush=True)


if __name__ == "__main__":
    main()
