#!/usr/bin/env python3
"""Environment speed: steps/s raw and frame-stacked, and latent-index cost per step.

    python benchmarks/bench_envs.py [--steps 20000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from npst_robot.envs import make_env
from npst_robot.envs.latent import latent_space


def steps_per_s(scenario: str, frames, steps: int) -> float:
    env = make_env(scenario, frames=frames)
    rng = np.random.default_rng(0)
    actions = rng.integers(env.action_space.n, size=steps)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(int(a))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def latent_us_per_step(scenario: str, behaviour: str, steps: int) -> tuple[float, float]:
    """(incremental: index of the last 3 states each step, whole episode at once) in us/step."""
    L = latent_space(scenario, behaviour)
    env = make_env(scenario)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    history = [env.unwrapped.state.to_array()]
    episodes = []
    t_inc = 0.0
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        history.append(env.unwrapped.state.to_array())
        t0 = time.perf_counter()
        L.index(history[-3:])
        t_inc += time.perf_counter() - t0
        if term or trunc:
            episodes.append(np.array(history))
            env.reset()
            history = [env.unwrapped.state.to_array()]
    t0 = time.perf_counter()
    n = 0
    for h in episodes:
        L.indices(h)
        n += len(h)
    t_batch = time.perf_counter() - t0
    return 1e6 * t_inc / steps, 1e6 * t_batch / max(n, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args()
    print(f"{'env':8s} {'raw steps/s':>12s} {'4-stack steps/s':>16s} {'1-stack steps/s':>16s}")
    for scenario in ("catch", "grid"):
        raw = steps_per_s(scenario, None, args.steps)
        s4 = steps_per_s(scenario, 4, args.steps)
        s1 = steps_per_s(scenario, 1, args.steps)
        print(f"{scenario:8s} {raw:12.0f} {s4:16.0f} {s1:16.0f}")
    print()
    print(f"{'latent':16s} {'us/step (last 3 states)':>24s} {'us/step (whole episode)':>24s}")
    for scenario in ("catch", "grid"):
        for behaviour in ("content", "nervous", "fall"):
            inc, batch = latent_us_per_step(scenario, behaviour, args.steps // 4)
            print(f"{scenario + '/' + behaviour:16s} {inc:24.2f} {batch:24.3f}")


if __name__ == "__main__":
    main()
