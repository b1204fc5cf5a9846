#!/usr/bin/env python3
"""Q-learning throughput: our trainer (fast path and reference path) vs Stable-Baselines3's DQN.

    python benchmarks/bench_qlearning.py [--grid-steps 3000] [--catch-steps 800] [--archs dqn,sqn,drqn]
                                         [--scenarios grid,catch] [--json]

For each scenario and architecture, in one run: env steps/s including one
update per step (batch 32, Adam, MSE, replay, target network) of our loop
with the preset's compute path (``[device]`` of the fast preset: fused Adam,
channels_last, bf16 autocast where the CPU has native bf16 and the preset
allows it) and with the reference path (fp32, the plain Adam loop, NCHW: what
training did before); for DQN and SQN also SB3's DQN as it ships (default
Adam, fp32) with the same network (our conv stack + fc512 as a custom
features extractor, net_arch=[] so its head is the same fc|A|), the same
reward (the IRL table through a wrapper), the same hyperparameters, one torch
thread. Then one update's time (forward + backward + Adam, online and target
nets) on both paths, its FLOPs (torch.utils.flop_counter) and the achieved
GFLOP/s. DRQN has no SB3 counterpart. ``--compile`` adds, per row, the
update with its loss under ``torch.compile`` (default backend): the first
call's seconds (compiling) and the update's ms after it, beside eager's.
``--json`` prints one document
``{"rows": [{"scenario", "arch", "ours_steps_per_s", "sb3_steps_per_s", "ratio", ...}]}``.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium
import numpy as np
import torch

torch.set_num_threads(1)

from npst_robot.envs import make_env  # noqa: E402
from npst_robot.envs.latent import latent_space  # noqa: E402
from npst_robot.policies.agent import CODECS  # noqa: E402
from npst_robot.policies.compute import CPU_ONLY, ComputeConfig  # noqa: E402
from npst_robot.policies.qlearning import QLearningConfig, _drqn_loss, _td_loss, train_qnet  # noqa: E402
from npst_robot.policies.qnets import build_qnet, default_frames  # noqa: E402
from npst_robot.policies.replay_buffer import ReplayBuffer  # noqa: E402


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


def ours(scenario: str, arch: str, steps: int, compute: ComputeConfig) -> float:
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
               progress=track, should_stop=stop, compute=compute)
    # exclude the exploration episode (no updates)
    if seen["steps"] == seen["t_start_steps"]:
        raise SystemExit(f"{scenario} {arch}: {steps} env steps end within the first episode, so there is "
                         f"nothing to time; ask for more with --{scenario}-steps")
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


def _update_setup(scenario: str, arch: str, compute: ComputeConfig, reps: int, compiled: bool = False):
    import copy

    env = make_env(scenario)
    size = env.observation_space.shape[-1]
    frames = default_frames(arch)
    torch.manual_seed(0)
    net = build_qnet(arch, (frames, size, size), env.action_space.n)
    if compute.channels_last:
        net = net.to(memory_format=torch.channels_last)
    target = copy.deepcopy(net)
    if compute.use_bf16():
        target = target.to(torch.bfloat16)
    opt = compute.adam(net.parameters(), 1e-4)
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
    if compiled:
        loss_fn = torch.compile(loss_fn)

    def step(b):
        loss = loss_fn(net, target, b, codec, 0.99, compute)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    return step, batches


def _ms_per_update(step, batches) -> float:
    """ms per update over ``batches``, after three warm-up updates."""
    for b in batches[:3]:
        step(b)
    t0 = time.perf_counter()
    for b in batches:
        step(b)
    return 1e3 * (time.perf_counter() - t0) / len(batches)


def update_ms(scenario: str, arch: str, compute: ComputeConfig, reps: int = 30) -> float:
    """One update (online + target forward, backward, Adam step) in ms, batch 32 (DRQN: 32 windows of 8)."""
    return _ms_per_update(*_update_setup(scenario, arch, compute, reps))


def compiled_update(scenario: str, arch: str, compute: ComputeConfig, reps: int = 30) -> tuple[float, float]:
    """(seconds of the first, compiling, update; ms per update after it) with the loss under torch.compile."""
    step, batches = _update_setup(scenario, arch, compute, reps, compiled=True)
    t0 = time.perf_counter()
    step(batches[0])
    return time.perf_counter() - t0, _ms_per_update(step, batches)


def update_gflop(scenario: str, arch: str) -> float:
    """FLOPs of one update as torch's flop counter counts them (fp32 reference path), in GFLOP."""
    from torch.utils.flop_counter import FlopCounterMode

    step, batches = _update_setup(scenario, arch, CPU_ONLY, 1)
    with FlopCounterMode(display=False) as counter:
        step(batches[0])
    return counter.get_total_flops() / 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grid-steps", type=int, default=3000)
    parser.add_argument("--catch-steps", type=int, default=800)
    parser.add_argument("--archs", default="dqn,sqn,drqn")
    parser.add_argument("--scenarios", default="grid,catch")
    parser.add_argument("--no-sb3", action="store_true", help="skip Stable-Baselines3 (its columns stay empty)")
    parser.add_argument("--compile", action="store_true", help="also time the update under torch.compile")
    parser.add_argument("--json", action="store_true", help="print one JSON document instead of the table")
    args = parser.parse_args()
    steps_of = {"grid": args.grid_steps, "catch": args.catch_steps}
    rows = []
    if not args.json:
        print(f"{'scenario':8s} {'arch':5s} {'path':>11s} {'ours st/s':>10s} {'ref st/s':>9s} {'SB3 st/s':>9s} "
              f"{'ours/SB3':>8s} {'upd ms':>7s} {'ref ms':>7s} {'GFLOP':>6s} {'GFLOP/s':>8s}", flush=True)
    for scenario in args.scenarios.split(","):
        fast = ComputeConfig.from_preset("fast", scenario)
        for arch in args.archs.split(","):
            steps = steps_of[scenario]
            o, r = ours(scenario, arch, steps, fast), ours(scenario, arch, steps, CPU_ONLY)
            s = sb3(scenario, arch, steps) if arch != "drqn" and not args.no_sb3 else None
            ms, ref_ms, gflop = update_ms(scenario, arch, fast), update_ms(scenario, arch, CPU_ONLY), \
                update_gflop(scenario, arch)
            path = f"{'bf16' if fast.use_bf16() else 'fp32'}/{fast.optimizer}"
            row = {"scenario": scenario, "arch": arch, "compute": fast.resolved(), "ours_steps_per_s": round(o, 1),
                   "reference_steps_per_s": round(r, 1), "sb3_steps_per_s": None if s is None else round(s, 1),
                   "ratio": None if s is None else round(o / s, 2), "update_ms": round(ms, 2),
                   "reference_update_ms": round(ref_ms, 2), "update_gflop": round(gflop, 3),
                   "achieved_gflop_per_s": round(gflop / (ms / 1e3), 1)}
            if args.compile:
                first_s, c_ms = compiled_update(scenario, arch, fast)
                row.update(compile_first_update_s=round(first_s, 1), compiled_update_ms=round(c_ms, 2))
            rows.append(row)
            if not args.json:
                sb = f"{s:9.1f}" if s else "        -"
                ratio = f"{o / s:8.2f}" if s else "       -"
                print(f"{scenario:8s} {arch:5s} {path:>11s} {o:10.1f} {r:9.1f} {sb} {ratio} {ms:7.2f} {ref_ms:7.2f} "
                      f"{gflop:6.2f} {row['achieved_gflop_per_s']:8.1f}", flush=True)
                if args.compile:
                    print(f"{'':14s} torch.compile: first update {row['compile_first_update_s']:.1f} s, then "
                          f"{row['compiled_update_ms']:.2f} ms per update (eager {ms:.2f})", flush=True)
    if args.json:
        print(json.dumps({"threads": torch.get_num_threads(), "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
