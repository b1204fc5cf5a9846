#!/usr/bin/env python3
"""The mujoco backend's speed, beside the kinematic sim in the same run.

    python benchmarks/bench_mujoco.py                  # 2000 stepped ticks, 10,000 real-time ticks each (~7 min)
    python benchmarks/bench_mujoco.py --rt-ticks 1000  # shorter
    python benchmarks/bench_mujoco.py --json

1. Real-time factor of the stepped clock: control periods of simulated time per second of
   wall time, streaming cell-to-cell moves (trajectory + IK + guard + physics), mujoco and
   sim side by side; and the physics alone (commands straight to the arm, no streamer).
   Goal (mujoco): >= 20x real time on one core.
2. Per-tick compute in real-time mode at the control period (20 ms) over ``--rt-ticks``
   ticks of cell-to-cell moves, mujoco and sim: median, p99, max, missed deadlines.
   Goal (mujoco): p99 <= 2 ms, 0 missed deadlines in 10,000 ticks on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import time

import numpy as np

from npst_robot.app.pipeline.hil import run_timed_moves
from npst_robot.control.streamer import CartesianStreamer
from npst_robot.drivers import load_arm_config, make_arm
from npst_robot.kinematics.canvas import Canvas
from npst_robot.kinematics.model import ArmModel
from npst_robot.kinematics.moves import load_motion_config


def cpu_name() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        return next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        return platform.processor() or "unknown CPU"


def stepped_factor(backend: str, ticks: int) -> dict:
    """Streamed moves on the stepped clock: simulated seconds per wall second."""
    config = load_arm_config()
    arm = make_arm(backend, config, clock="stepped")
    model, canvas = ArmModel.from_config(), Canvas.from_config()
    motion = load_motion_config(period_s=arm.control_period_s)
    streamer = CartesianStreamer(arm, model, canvas, motion, realtime=False)
    arm.connect()
    arm.enable()
    try:
        streamer.go_ready()
        t0 = time.perf_counter()
        t, moves = run_timed_moves(streamer, ticks)
        wall = time.perf_counter() - t0
    finally:
        arm.disconnect()
    return {"backend": backend, "ticks": t.ticks, "moves": moves, "wall_s": wall,
            "realtime_factor": t.ticks * arm.control_period_s / wall}


def physics_alone(ticks: int) -> dict:
    """Commands straight to the mujoco arm (a slow sine on every joint): the physics' own cost."""
    arm = make_arm("mujoco", clock="stepped")
    arm.connect()
    arm.enable()
    q0 = arm.read().position_rad
    t0 = time.perf_counter()
    for k in range(ticks):
        arm.send_position_direct(q0 + 0.05 * np.sin(2 * np.pi * k / 100))
    wall = time.perf_counter() - t0
    arm.disconnect()
    return {"ticks": ticks, "wall_s": wall, "per_tick_ms": 1e3 * wall / ticks,
            "realtime_factor": ticks * arm.control_period_s / wall}


def realtime_ticks(backend: str, ticks: int) -> dict:
    arm = make_arm(backend, clock="realtime")
    model, canvas = ArmModel.from_config(), Canvas.from_config()
    motion = load_motion_config(period_s=arm.control_period_s)
    streamer = CartesianStreamer(arm, model, canvas, motion, realtime=True)
    arm.connect()
    arm.enable()
    try:
        streamer.go_ready()
        t, moves = run_timed_moves(streamer, ticks)
    finally:
        arm.disconnect()
    return {"backend": backend, "ticks": t.ticks, "moves": moves, "tick_compute_s_p50": t.compute_s_p50,
            "tick_compute_s_p99": t.compute_s_p99, "tick_compute_s_max": t.compute_s_max,
            "missed_deadlines": t.missed_deadlines}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=2000, help="stepped ticks per backend (default 2000)")
    ap.add_argument("--rt-ticks", type=int, default=10_000, help="real-time ticks per backend (default 10000; 0 skips)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    out = {"cpu": cpu_name(), "stepped": [stepped_factor(b, args.ticks) for b in ("mujoco", "sim")],
           "physics_alone": physics_alone(args.ticks)}
    if args.rt_ticks:
        out["realtime"] = [realtime_ticks(b, args.rt_ticks) for b in ("mujoco", "sim")]
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"CPU: {out['cpu']}")
    for s in out["stepped"]:
        print(f"stepped, streamed moves, {s['backend']:>6}: {s['ticks']} ticks in {s['wall_s']:.2f} s, "
              f"{s['realtime_factor']:.1f}x real time")
    p = out["physics_alone"]
    print(f"stepped, physics alone (mujoco): {p['per_tick_ms']:.3f} ms per 20 ms tick, "
          f"{p['realtime_factor']:.1f}x real time")
    for r in out.get("realtime", []):
        print(f"real time, {r['backend']:>6}, {r['ticks']} ticks at 20 ms: compute p50 "
              f"{r['tick_compute_s_p50'] * 1e3:.3f} ms, p99 {r['tick_compute_s_p99'] * 1e3:.3f} ms, "
              f"max {r['tick_compute_s_max'] * 1e3:.3f} ms, {r['missed_deadlines']} missed deadlines")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
