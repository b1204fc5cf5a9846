"""Jobs and a driver for the executor tests: sleeps, flaky and failing jobs, a graph of them.

Not a test module: the executor tests import it in their workers (local processes or
Ray tasks), which find it through PYTHONPATH (the tests put this folder on it).

    python graph_jobs.py OUT [--executor process|ray] [--address A] [--slow N] [--ignore-term]

runs :func:`sleep_graph` in OUT and exits 130 when interrupted (the summary on stdout).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path


def run(fn: str, kwargs: dict) -> dict:
    """The runner: ``sleep`` (for ``s`` seconds, or until the file ``until`` exists if that
    comes first, then write ``out``), ``flaky`` (fails until its ``counter`` file has
    ``fails`` lines), ``fail`` (always), each returning its outputs. Any job first creates
    the file ``started`` where it names one (so a test can tell that it runs in a worker)."""
    t0 = time.perf_counter()
    out = Path(kwargs["out"])
    if kwargs.get("started"):
        Path(kwargs["started"]).touch()
    if kwargs.get("ignore_term"):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if fn == "sleep":
        until, deadline = kwargs.get("until"), time.monotonic() + kwargs["s"]
        while time.monotonic() < deadline and not (until and Path(until).exists()):
            time.sleep(min(0.02, max(0.0, deadline - time.monotonic())))
    elif fn == "flaky":
        counter = Path(kwargs["counter"])
        n = len(counter.read_text().splitlines()) if counter.exists() else 0
        with counter.open("a") as f:
            f.write(f"{os.getpid()}\n")
        if n < kwargs["fails"]:
            raise RuntimeError(f"flaky failure {n + 1}")
    elif fn == "fail":
        raise ValueError(f"job {out.name} fails on purpose")
    else:
        raise ValueError(f"unknown job {fn!r}")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"pid": os.getpid(), "fn": fn}))
    return {"result": {"outputs": [str(out)], "pid": os.getpid()}, "wall_s": round(time.perf_counter() - t0, 3)}


def sleep_graph(out: Path, quick: int = 2, slow: int = 2, slow_s: float = 120.0, ignore_term: bool = False) -> dict:
    """``quick`` 0.1 s jobs (costlier: they start first), then ``slow`` long ones, and one that needs them all."""
    g = {}
    for i in range(quick):
        g[f"quick/{i}"] = {"fn": "sleep", "deps": [], "cost": 2, "kwargs": {"s": 0.1, "out": str(out / f"q{i}.json")}}
    for i in range(slow):
        g[f"slow/{i}"] = {"fn": "sleep", "deps": [], "cost": 1,
                          "kwargs": {"s": slow_s, "out": str(out / f"s{i}.json"), "ignore_term": ignore_term}}
    g["last"] = {"fn": "sleep", "deps": sorted(g), "kwargs": {"s": 0.0, "out": str(out / "last.json")}}
    return g


# ------------------------------------------------------------------ helpers of the interrupt tests


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, stack = set(), [pid]
    while stack:
        for c in children.get(stack.pop(), []):
            out.add(c)
            stack.append(c)
    return out


def alive(pids) -> set[int]:
    """The pids that still run (zombies count as gone)."""
    out = set()
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state != "Z":
            out.add(p)
    return out


def wait_for(proc, text: str, timeout: float = 90.0) -> list[str]:
    """stderr lines of ``proc`` up to the first one containing ``text``."""
    lines, t0 = [], time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = proc.stderr.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        if text in line:
            return lines
    raise AssertionError(f"no {text!r} within {timeout} s; stderr: {lines[-20:]}")


def interrupt(proc, signals, gap: float = 0.3) -> tuple[float, list[str]]:
    """Send ``signals`` (gap s apart); (seconds from the first to the exit, the rest of stderr)."""
    t0 = time.monotonic()
    for i, s in enumerate(signals):
        if i:
            time.sleep(gap)
        proc.send_signal(s)
    rest = proc.stderr.read().splitlines()
    proc.wait(30)
    return time.monotonic() - t0, rest


def main() -> int:
    from npst_robot.app.reproduce.graph import GraphInterrupted, run_graph

    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--executor", default="process")
    ap.add_argument("--address")
    ap.add_argument("--slow", type=int, default=2)
    ap.add_argument("--ignore-term", action="store_true")
    args = ap.parse_args()
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    if args.executor == "ray":
        from npst_robot.app.reproduce.ray_executor import RayExecutor

        executor = RayExecutor(address=args.address, workers=2, log=log)
    else:
        from npst_robot.app.reproduce.executors import ProcessExecutor

        executor = ProcessExecutor(2, log=log)
    graph = sleep_graph(args.out, slow=args.slow, ignore_term=args.ignore_term)
    try:
        summary = run_graph(graph, args.out, run, log=log, executor=executor)
    except GraphInterrupted as exc:
        print(json.dumps(exc.summary), flush=True)
        return 130
    print(json.dumps(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
