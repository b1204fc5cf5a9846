#!/usr/bin/env python3
"""Greedy evaluation speed: the behaviour bar's episodes in lockstep vs one by one.

    python benchmarks/bench_evaluate.py [--episodes 10] [--repeats 3] [--json]

The greedy checks during training (policies/selection.py) and the bar jobs play
``--episodes`` greedy episodes with a net. For each (scenario, arch), a
freshly built net (the weights do not change the cost much; a random net's episodes
run to the env's own length): seconds per check played one episode at a time
(``run_episode``, one forward pass per step and episode) and in lockstep
(``play_lockstep``, one forward pass per step over the episodes still running; a
DRQN with one hidden state per episode),
best of ``--repeats``, and whether the two gave the same episodes. One torch thread.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

torch.set_num_threads(1)

from npst_robot.envs import make_env  # noqa: E402
from npst_robot.policies.agent import QPolicy, run_episode  # noqa: E402
from npst_robot.policies.eval.evaluate import play_lockstep  # noqa: E402
from npst_robot.policies.qnets import build_qnet, default_frames  # noqa: E402


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args()
    rows = []
    for scenario in ("grid", "catch"):
        env = make_env(scenario)
        shape = (env.observation_space.shape[-2], env.observation_space.shape[-1])
        for arch in ("dqn", "sqn", "drqn"):
            torch.manual_seed(0)
            net = build_qnet(arch, (default_frames(arch), *shape), int(env.action_space.n)).eval()
            seeds = range(args.episodes)
            t_one, alone = _best(lambda: [run_episode(QPolicy(net, arch, scenario), s)["states"] for s in seeds],
                                 args.repeats)
            t_lock, together = _best(lambda: play_lockstep(net, arch, scenario, seeds), args.repeats)
            same = all(np.array_equal(a, b) for a, b in zip(alone, together))
            rows.append({"scenario": scenario, "arch": arch, "episodes": args.episodes,
                         "steps": int(sum(len(s) - 1 for s in alone)), "one_by_one_s": round(t_one, 4),
                         "lockstep_s": round(t_lock, 4), "speedup": round(t_one / t_lock, 2), "same_episodes": same})
    if args.json:
        print(json.dumps({"rows": rows}, indent=2))
    else:
        print(f"{'scenario':8} {'arch':5} {'steps':>6} {'one by one s':>13} {'lockstep s':>11} {'speedup':>8} same")
        for r in rows:
            print(f"{r['scenario']:8} {r['arch']:5} {r['steps']:6d} {r['one_by_one_s']:13.4f} {r['lockstep_s']:11.4f} "
                  f"{r['speedup']:8.2f} {r['same_episodes']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
