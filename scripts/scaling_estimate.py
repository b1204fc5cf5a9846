"""Estimate: the critical path and wall time of a multi-seed study on 1, 2, 8, 32 and 128 workers.

    python scripts/scaling_estimate.py                 # 10 seeds x grid + catch, the fast preset
    python scripts/scaling_estimate.py --seeds 5 --scenario grid

Builds the real job graph (app/reproduce/jobs.build_seeds_graph) and gives each job a
duration from the per-job times measured in docs/benchmarks.md (the middle of each
measured range; "slowest" uses the top of the range). It is an estimate: those times
were measured with 2 workers on a shared 2-core machine, catch DRQN training was never
run (its time is catch DQN's scaled by the grid DRQN / DQN ratio) and the catch bar
jobs were not timed (the grid ones are used). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import tempfile

from npst_robot.app.reproduce.estimate import critical_path, simulate
from npst_robot.app.reproduce.jobs import build_seeds_graph
from npst_robot.vocab import SCENARIOS

# (low, high) seconds per job, docs/benchmarks.md "The whole grid pipeline: reproduce"
MEASURED = {
    ("grid", "irl"): (6, 7),
    ("grid", "train", "drqn"): (171, 249), ("grid", "train", "dqn"): (139, 190), ("grid", "train", "sqn"): (84, 151),
    ("grid", "npst"): (6, 44), ("grid", "bar"): (0.1, 3.5), ("grid", "report"): (7, 7),
    ("catch", "irl"): (3, 32),
    ("catch", "train", "dqn"): (1043, 1322), ("catch", "train", "sqn"): (896, 1083),
    ("catch", "npst"): (58, 78), ("catch", "report"): (3, 8),
}
DRQN_RATIO = (210.0 / 164.5)  # grid DRQN / DQN training, middles of the measured ranges
MEASURED[("catch", "train", "drqn")] = tuple(DRQN_RATIO * t for t in MEASURED[("catch", "train", "dqn")])
MEASURED[("catch", "bar")] = MEASURED[("grid", "bar")]
ESTIMATED = {("catch", "train", "drqn"): "catch DQN x grid DRQN/DQN (never run)",
             ("catch", "bar"): "the grid bar jobs' (not timed)"}
WORKERS = (1, 2, 8, 32, 128)


def job_kind(job_id: str, job: dict) -> tuple:
    name = job.get("name", job_id)
    if name == "report":
        return (job["kwargs"]["scenarios"][0], "report")
    scenario, kind, rest = name.split("/", 2)
    return (scenario, kind, rest.split("-")[1]) if kind == "train" else (scenario, kind)


def durations(graph: dict, pick) -> dict:
    return {j: pick(MEASURED[job_kind(j, job)]) for j, job in graph.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--scenario", choices=("all", *SCENARIOS), default="all")
    args = ap.parse_args()
    scenarios = sorted(SCENARIOS, reverse=True) if args.scenario == "all" else [args.scenario]
    with tempfile.TemporaryDirectory() as tmp:
        # one report per scenario and seed: the graph per scenario, merged (ids are distinct)
        graph = {}
        for sc in scenarios:
            g = build_seeds_graph([sc], "fast", f"{tmp}/{sc}", range(args.seeds), repetitions=10)
            graph.update({f"{sc}:{j}": {**job, "deps": [f"{sc}:{d}" for d in job["deps"]]} for j, job in g.items()})
    mid = durations(graph, lambda r: (r[0] + r[1]) / 2)
    top = durations(graph, lambda r: r[1])
    total = sum(mid.values())
    cp, path = critical_path(graph, mid)
    cp_top, _ = critical_path(graph, top)
    print(f"ESTIMATE for {args.seeds} seeds x {' + '.join(scenarios)} ({len(graph)} jobs), from measured per-job "
          f"times (docs/benchmarks.md); not a measurement of this run.\n")
    print(f"- total work: {total / 3600:.1f} CPU-hours (slowest: {sum(top.values()) / 3600:.1f})")
    print(f"- critical path: {cp / 60:.0f} min (slowest: {cp_top / 60:.0f} min): " + " -> ".join(
        p.split(":", 1)[1] for p in path))
    for k, why in ESTIMATED.items():
        print(f"- {'/'.join(k)}: {why}")
    print("\n| workers | wall time (middle of the ranges) | slowest | speed-up |\n|---|---|---|---|")
    one = simulate(graph, mid, 1)
    for w in WORKERS:
        t, t_top = simulate(graph, mid, w), simulate(graph, top, w)
        print(f"| {w} | {t / 3600:.2f} h | {t_top / 3600:.2f} h | {one / t:.1f}x |")
    print("\nPer-job times used (seconds, low-high; the middle is used):\n")
    print("| job | seconds |\n|---|---|")
    for k, (lo, hi) in sorted(MEASURED.items()):
        print(f"| {'/'.join(k)} | {lo:.0f}-{hi:.0f}{' (estimated)' if k in ESTIMATED else ''} |")


if __name__ == "__main__":
    main()
