#!/usr/bin/env python3
"""``run`` on a loaded machine: does every run complete beside CPU burners?

    python benchmarks/bench_load.py                          # sim, can, yarp; 10 runs each, 2 burners
    python benchmarks/bench_load.py --backends can --runs 3 --burners 1 --steps 10
    python benchmarks/bench_load.py --json

Each run is ``npst-robot run --style nervous`` (NPST, the shipped models) in a
fresh Python process, as a user starts it, with ``--burners`` busy-looping
Python processes beside it for the whole measurement:

* ``sim``: the simulator on the wall clock (``--sim-clock realtime``), so that
  deadlines can be missed;
* ``can``: the real python-can + canopen stack on a virtual bus, with the
  simulated CiA 402 drives in the same process (``--simulate-drives``) and
  canopen's SYNC producer at the control period;
* ``yarp``: a ``remote_controlboard`` against ``yarpserver`` + ``yarpdev``
  fakeMotionControl, started by this script in a loopback-only network
  namespace (needs YARP's Python bindings and root for ``unshare``; skipped
  with the reason otherwise).

Per backend: runs completed out of runs started, and over all runs the ticks
streamed, missed deadlines and the worst tick's compute time (trajectory
sample + IK + guard + driver). ``--steps`` cuts each episode short (default:
the whole episode, up to 60 steps). Processes this script starts are ended by
their PID.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BACKENDS = ("sim", "can", "yarp")
BOARD = "/teo/rightArm"


def one_run(backend: str, steps: int | None, out: Path) -> dict:
    """One ``run`` in this process; the figures of its episode."""
    import torch

    torch.set_num_threads(1)
    from npst_robot.app.pipeline.run import RunConfig, run

    env_box = {}
    cfg = RunConfig(style="nervous", backend=backend, realtime=backend == "sim", shipped=True, out=out,
                    max_steps=steps,
                    backend_flags={"can_interface": "virtual", "can_channel": f"npst-load-{os.getpid()}",
                                   "simulate_drives": True} if backend == "can" else {})
    t0 = time.perf_counter()
    try:
        report = run(cfg, on_start=lambda env: env_box.setdefault("env", env))
    except Exception as err:  # noqa: BLE001 - a failed start is a failed run
        return {"backend": backend, "status": "failed", "cause": f"{type(err).__name__}: {err}",
                "steps": 0, "ticks": 0, "missed_deadlines": 0, "worst_tick_s": None,
                "wall_s": round(time.perf_counter() - t0, 3)}
    steps_done = env_box["env"].steps if "env" in env_box else []
    ticks = sum(s.ticks for s in steps_done)
    return {"backend": backend, "status": report.status, "cause": report.cause, "steps": report.summary["steps"],
            "ticks": ticks, "missed_deadlines": sum(s.missed_deadlines for s in steps_done),
            "worst_tick_s": max((s.compute_s_max for s in steps_done), default=None),
            "clock": report.summary.get("clock"), "wall_s": round(time.perf_counter() - t0, 3)}


def child_run(backend: str, steps: int | None, out: Path, env: dict | None = None) -> dict:
    """One run in a fresh Python process (what a user starts)."""
    argv = [sys.executable, str(Path(__file__).resolve()), "--child", backend, "--out", str(out)]
    if steps is not None:
        argv += ["--steps", str(steps)]
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        return {"backend": backend, "status": "failed", "cause": f"exit {proc.returncode}: {proc.stderr[-500:]}",
                "steps": 0, "ticks": 0, "missed_deadlines": 0, "worst_tick_s": None, "wall_s": None}
    return json.loads(lines[-1])


def start_burners(n: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def stop(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def summarise(backend: str, runs: list[dict]) -> dict:
    worst = [r["worst_tick_s"] for r in runs if r.get("worst_tick_s") is not None]
    return {"backend": backend, "runs": len(runs),
            "completed": sum(r["status"] == "complete" for r in runs),
            "ticks": sum(r["ticks"] for r in runs),
            "missed_deadlines": sum(r["missed_deadlines"] for r in runs),
            "worst_tick_s": max(worst) if worst else None,
            "causes": sorted({r["cause"] for r in runs if r["status"] != "complete" and r.get("cause")}),
            "per_run": runs}


def measure(backends=BACKENDS, runs: int = 10, burners: int = 2, steps: int | None = None,
            in_process: bool = False, env: dict | None = None) -> list[dict]:
    """Per backend, ``runs`` runs beside ``burners`` CPU burners (``in_process``: no fresh process)."""
    work = Path(tempfile.mkdtemp(prefix="npst-load-"))
    procs = start_burners(burners)
    out = []
    try:
        for backend in backends:
            results = []
            for k in range(runs):
                folder = work / f"{backend}-{k}"
                results.append(one_run(backend, steps, folder) if in_process
                               else child_run(backend, steps, folder, env))
            out.append(summarise(backend, results))
    finally:
        stop(procs)
        shutil.rmtree(work, ignore_errors=True)
    return out


class YarpBoard:
    """yarpserver + yarpdev fakeMotionControl; this process must be in a loopback-only namespace."""

    def __init__(self):
        self.conf = Path(tempfile.mkdtemp(prefix="npst-load-yarp-"))
        self.env = dict(os.environ, YARP_CONF=str(self.conf), YARP_CONFIG_HOME=str(self.conf))
        os.environ.update(YARP_CONF=str(self.conf), YARP_CONFIG_HOME=str(self.conf))
        log = open(self.conf / "yarp.log", "ab")
        self.procs = [subprocess.Popen([_exe("yarpserver"), "--write"], env=self.env, stdout=log,
                                       stderr=subprocess.STDOUT)]
        _wait(lambda: any(self.conf.glob("*.conf")), "yarpserver")
        self.procs.append(subprocess.Popen([_exe("yarpdev"), "--device", "controlBoard_nws_yarp", "--subdevice",
                                            "fakeMotionControl", "--name", BOARD, "--GENERAL::Joints", "6"],
                                           env=self.env, stdout=log, stderr=subprocess.STDOUT))
        log.close()
        _wait(self._board_up, "yarpdev's ports")

    def _board_up(self) -> bool:
        return subprocess.run([_exe("yarp"), "exists", f"{BOARD}/state:o"], env=self.env,
                              capture_output=True).returncode == 0

    def close(self) -> None:
        stop(reversed(self.procs))
        shutil.rmtree(self.conf, ignore_errors=True)


def _exe(name: str) -> str:
    here = Path(sys.executable).with_name(name)
    return str(here) if here.exists() else (shutil.which(name) or name)


def _wait(cond, what: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out waiting for {what}")
        time.sleep(0.1)


def yarp_unavailable() -> str | None:
    try:
        import yarp  # noqa: F401
    except ImportError:
        return "YARP Python bindings not found (scripts/install_yarp.sh)"
    if shutil.which("unshare") is None or shutil.which("ip") is None or os.geteuid() != 0:
        return "a loopback-only network namespace needs root, unshare and ip"
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--backends", default=",".join(BACKENDS))
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--burners", type=int, default=2)
    ap.add_argument("--steps", type=int, default=None, help="cut each episode to this many steps")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--child", choices=BACKENDS, help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--in-netns", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(one_run(args.child, args.steps, args.out)))
        return 0
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    unknown = sorted(set(backends) - set(BACKENDS))
    if unknown:
        ap.error(f"unknown backend(s) {', '.join(unknown)}; valid: {', '.join(BACKENDS)}")
    results, skipped = [], {}
    if "yarp" in backends and not args.in_netns:
        reason = yarp_unavailable()
        if reason:
            skipped["yarp"] = reason
        else:
            cmd = [sys.executable, str(Path(__file__).resolve()), "--in-netns", "--backends", "yarp",
                   "--runs", str(args.runs), "--burners", str(args.burners), "--json"]
            if args.steps is not None:
                cmd += ["--steps", str(args.steps)]
            shell = "ip link set lo up && exec " + " ".join(f"'{c}'" for c in cmd)
            proc = subprocess.run(["unshare", "--net", "sh", "-c", shell], capture_output=True, text=True,
                                  cwd=ROOT)
            try:  # exit 1 with a document: a run failed, the figures are there
                results += json.loads(proc.stdout)["results"]
            except (json.JSONDecodeError, KeyError):
                skipped["yarp"] = f"exit {proc.returncode}: {proc.stderr[-500:]}"
        backends = [b for b in backends if b != "yarp"]
    board = YarpBoard() if args.in_netns else None
    try:
        results = measure(backends, args.runs, args.burners, args.steps,
                          env=board.env if board else None) + results
    finally:
        if board is not None:
            board.close()
    doc = {"runs": args.runs, "burners": args.burners, "steps": args.steps, "cpus": os.cpu_count(),
           "results": results, "skipped": skipped}
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        for r in results:
            worst = "-" if r["worst_tick_s"] is None else f"{r['worst_tick_s'] * 1e3:.2f} ms"
            print(f"{r['backend']:>5}: {r['completed']}/{r['runs']} complete beside {args.burners} burners; "
                  f"{r['ticks']} ticks, {r['missed_deadlines']} missed deadlines, worst tick {worst}")
            for cause in r["causes"]:
                print(f"       failed: {cause}")
        for name, reason in skipped.items():
            print(f"{name:>5}: skipped ({reason})")
    return 0 if all(r["completed"] == r["runs"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
