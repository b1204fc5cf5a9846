#!/usr/bin/env python3
"""Per-job overhead of the executors: the process pool against Ray, on jobs that do nothing.

    python benchmarks/bench_executors.py                      # 20 jobs, a local Ray instance
    python benchmarks/bench_executors.py --ray-address 127.0.0.1:6379 --jobs 40

For each executor with 2 workers: the start (workers up, or Ray connected) and two
graphs of ``--jobs`` empty jobs, each writing one small file: a chain (every job waits
for the previous one: the round trip of one job, driver to worker and back, marker
written) and a fan (independent jobs: the throughput of 2 workers). Seconds per job =
the graph's wall time over the number of jobs, after the workers have been started and
warmed up by two jobs (that start is reported apart). A real job costs this on top of
its own work.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from npst_robot.app.reproduce.executors import ProcessExecutor
from npst_robot.app.reproduce.graph import run_graph


def noop(fn: str, kwargs: dict) -> dict:
    Path(kwargs["out"]).write_text("1")
    return {"result": {"outputs": [kwargs["out"]]}, "wall_s": 0.0}


def graph(out: Path, n: int, chain: bool) -> dict:
    return {f"j{i:03d}": {"fn": "noop", "deps": [f"j{i - 1:03d}"] if chain and i else [],
                          "kwargs": {"out": str(out / f"{i}.txt")}} for i in range(n)}


def measure(make, n: int) -> dict:
    """Start one executor, warm its workers up (2 jobs: the process workers import torch), then time the graphs."""
    ex = make()
    t0 = time.perf_counter()
    ex.start()
    close, ex.start, ex.close = ex.close, (lambda: None), (lambda: None)  # one executor for every graph
    with tempfile.TemporaryDirectory() as tmp:
        run_graph(graph(Path(tmp), 2, False), tmp, noop, log=lambda m: None, executor=ex)
    out = {"start_s": round(time.perf_counter() - t0, 2)}
    try:
        for shape in ("chain", "fan"):
            with tempfile.TemporaryDirectory() as tmp:
                t1 = time.perf_counter()
                s = run_graph(graph(Path(tmp), n, shape == "chain"), tmp, noop, log=lambda m: None, executor=ex)
                wall = time.perf_counter() - t1
                assert s["jobs_run"] == n and not s["failed"], s
            out[shape] = {"wall_s": round(wall, 3), "s_per_job": round(wall / n, 4)}
    finally:
        close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=20)
    ap.add_argument("--ray-address", help="a running cluster (default: a local Ray instance of 2 CPUs)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = {"process": measure(lambda: ProcessExecutor(2), args.jobs)}
    try:
        from npst_robot.app.reproduce.ray_executor import RayExecutor

        res["ray"] = measure(lambda: RayExecutor(address=args.ray_address, workers=2), args.jobs)
    except ImportError:
        print("ray is not importable: the Ray executor is not measured", file=sys.stderr)
    if args.json:
        print(json.dumps(res, indent=1))
        return
    print(f"| executor | start s | chain: s per job | fan of {args.jobs}, 2 workers: s per job |\n|---|---|---|---|")
    for name, r in res.items():
        print(f"| {name} | {r['start_s']} | {r['chain']['s_per_job']} | {r['fan']['s_per_job']} |")


if __name__ == "__main__":
    main()
