"""Seconds per MaxEnt Deep IRL iteration on every latent space, split by phase.

    python benchmarks/bench_irl.py [--iterations 10] [--preset fast] [--json]

Runs ``iterations`` IRL iterations on the shipped demos of each (scenario,
behaviour) with the preset's config, one torch thread, and reports the mean
seconds per iteration (the first, cold-started value iteration is reported on
its own) split into: value iteration (reward net forward + soft VI),
propagation (policy + expected visitation frequencies), backward (the
gradient mu_D - E[D] through the net + optimiser step). Target: <= 1 s per
iteration on the largest space (catch styles, 36^3 states).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import torch

from npst_robot.policies.irl import learn_reward

PAIRS = [("catch", "content"), ("catch", "nervous"), ("catch", "fall"),
         ("grid", "content"), ("grid", "nervous"), ("grid", "fall")]


def bench(scenario: str, behaviour: str, iterations: int, preset: str) -> dict:
    t = time.perf_counter()
    res = learn_reward(scenario, behaviour, preset=preset, iterations=iterations, seed=0)
    wall = time.perf_counter() - t
    tim = res.timings
    warm = tim[1:-1] or tim  # iterations after the cold start, excluding the final evaluation
    mean = {k: float(np.mean([x[k] for x in warm])) for k in tim[0]}
    sweeps = [h["vi_sweeps"] for h in res.history]
    return {
        "scenario": scenario, "behaviour": behaviour, "n_states": res.n_states,
        "horizon": res.horizon,
        "first_iteration_s": float(sum(tim[0].values())),
        "iteration_s": float(sum(mean.values())),
        "value_iteration_s": mean["value_iteration_s"],
        "propagation_s": mean["propagation_s"],
        "backward_s": mean["update_s"],
        "vi_sweeps_first": sweeps[0], "vi_sweeps_mean": float(np.mean(sweeps[1:] or sweeps)),
        "wall_s": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = [bench(s, b, args.iterations, args.preset) for s, b in PAIRS]
    if args.json:
        print(json.dumps({"python": platform.python_version(), "torch": torch.__version__,
                          "iterations": args.iterations, "rows": rows}, indent=2))
        return
    print(f"MaxEnt Deep IRL, preset {args.preset}, {args.iterations} iterations, 1 torch thread, "
          f"torch {torch.__version__}")
    print("| latent | states | horizon | s/iteration | value iteration | propagation | backward "
          "| VI sweeps (first / mean) | first iteration s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']}/{r['behaviour']} | {r['n_states']:,} | {r['horizon']} "
              f"| {r['iteration_s']:.3f} | {r['value_iteration_s']:.3f} | {r['propagation_s']:.4f} "
              f"| {r['backward_s']:.4f} | {r['vi_sweeps_first']} / {r['vi_sweeps_mean']:.0f} "
              f"| {r['first_iteration_s']:.3f} |")


if __name__ == "__main__":
    main()
