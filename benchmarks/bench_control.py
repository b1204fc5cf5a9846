#!/usr/bin/env python3
"""Robot control figures: IK cost, per-tick compute, CAN bus load.

    python benchmarks/bench_control.py                 # 10,000 real-time ticks (~3.5 min)
    python benchmarks/bench_control.py --ticks 1000    # shorter
    python benchmarks/bench_control.py --json

1. IK (microseconds, median / p99), warm-started, along a canvas walk:
   * per tick: every tick of straight cell-to-cell moves in raster order
     (what the streamer solves: 2 mm apart at most);
   * per cell: straight from one cell centre to the next (raster order).
2. Per-tick compute (trajectory sample + IK + guard + driver write + read)
   on the simulator in real-time mode at the configured period (20 ms), over
   ``--ticks`` ticks of cell-to-cell moves: median, p99, max, missed deadlines.
   Target: p99 <= 1 ms, no missed deadline.
3. If the CAN backend is installed: the same loop over the CANopen stack to
   simulated CiA 402 drives on a virtual bus (SYNC producer at the period),
   frames per SYNC cycle and bus load at 1 Mbit/s.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import numpy as np

from npst_robot.app.pipeline.hil import run_timed_moves
from npst_robot.drivers import load_arm_config, make_arm
from npst_robot.kinematics.canvas import Canvas
from npst_robot.kinematics.ik import IKOptions, ready_posture, solve_position_ik
from npst_robot.kinematics.model import ArmModel
from npst_robot.kinematics.moves import load_motion_config, plan_cartesian_move
from npst_robot.control.streamer import CartesianStreamer


def _us(samples) -> dict:
    a = np.asarray(samples) * 1e6
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99)), "n": int(a.size)}


def bench_ik(model: ArmModel, canvas: Canvas, motion, q_ready) -> dict:
    opts = IKOptions()
    per_tick, tick_iters, per_cell, cell_iters = [], [], [], []
    # Per tick: the streamed points of straight moves through the raster.
    q = q_ready
    prev = model.tcp_position(q)
    for cell in canvas.raster():
        goal = canvas.cell_centre(cell)
        move = plan_cartesian_move(prev, goal, motion.cartesian, motion.period_s)
        for k in range(1, move.n_ticks + 1):
            p = move.state_at_tick(k)[0]
            t0 = time.perf_counter()
            res = solve_position_ik(model, p, q, opts)
            per_tick.append(time.perf_counter() - t0)
            if not res.success:
                raise RuntimeError(f"IK failed on the walk at {cell}")
            tick_iters.append(res.iterations)
            q = res.q
        prev = goal
    # Per cell: jump from cell centre to cell centre.
    q = q_ready
    for cell in canvas.raster():
        t0 = time.perf_counter()
        res = solve_position_ik(model, canvas.cell_centre(cell), q, opts)
        per_cell.append(time.perf_counter() - t0)
        if not res.success:
            raise RuntimeError(f"IK failed at {cell}")
        cell_iters.append(res.iterations)
        q = res.q
    return {
        "per_tick": {**_us(per_tick), "iterations_mean": float(np.mean(tick_iters))},
        "per_cell": {**_us(per_cell), "iterations_mean": float(np.mean(cell_iters))},
    }


def bench_loop(arm, model, canvas, motion, ticks: int) -> dict:
    streamer = CartesianStreamer(arm, model, canvas, motion, realtime=True)
    streamer.go_ready()
    t, moves = run_timed_moves(streamer, ticks)
    return {
        "ticks": t.ticks,
        "moves": moves,
        "period_s": motion.period_s,
        "tick_compute_s_p50": t.compute_s_p50,
        "tick_compute_s_p99": t.compute_s_p99,
        "tick_compute_s_max": t.compute_s_max,
        "missed_deadlines": t.missed_deadlines,
    }


def bench_can(model, canvas, motion, q_ready, ticks: int) -> dict | None:
    try:
        from npst_robot.drivers.can.simarm import SimulatedArmDrives
        from npst_robot.drivers.registry import backend_class

        backend_class("can")
    except Exception as err:  # noqa: BLE001 - report why it was skipped
        return {"skipped": f"{type(err).__name__}: {err}"}
    cfg = load_arm_config()
    channel = f"bench-control-{time.monotonic_ns()}"
    with SimulatedArmDrives(cfg, channel=channel, initial_position_rad=q_ready):
        arm = make_arm("can", cfg, interface="virtual", channel=channel, monitor_bus=True)
        arm.connect()
        try:
            arm.enable()
            streamer = CartesianStreamer(arm, model, canvas, motion, realtime=True)
            streamer.go_ready()
            arm.bus_monitor.reset()
            t, moves = run_timed_moves(streamer, ticks)
            frames = arm.frames_per_cycle()
            load = arm.bus_load(1_000_000)
        finally:
            arm.disconnect()
    return {
        "ticks": t.ticks,
        "moves": moves,
        "tick_compute_s_p50": t.compute_s_p50,
        "tick_compute_s_p99": t.compute_s_p99,
        "missed_deadlines": t.missed_deadlines,
        "frames_per_cycle": frames,
        "bus_load_1mbit": load,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=10_000, help="real-time ticks on the simulator (default 10000)")
    ap.add_argument("--can-ticks", type=int, default=500, help="real-time ticks over CAN (0 skips; default 500)")
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)

    model = ArmModel.from_config()
    canvas = Canvas.from_config()
    motion = load_motion_config(realtime=True)
    q_ready = ready_posture(model, canvas.centre, np.asarray(canvas.ready_seed_rad)).q

    out = {"python": platform.python_version(), "machine": platform.machine()}
    out["ik"] = bench_ik(model, canvas, motion, q_ready)
    arm = make_arm("sim", load_arm_config(), clock="realtime", initial_position_rad=q_ready)
    with arm:
        arm.enable()
        out["loop_sim"] = bench_loop(arm, model, canvas, motion, args.ticks)
    if args.can_ticks > 0:
        out["loop_can"] = bench_can(model, canvas, motion, q_ready, args.can_ticks)

    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
        return 0
    ik = out["ik"]
    print(f"IK per tick (streamed): median {ik['per_tick']['median_us']:.1f} us, "
          f"p99 {ik['per_tick']['p99_us']:.1f} us, {ik['per_tick']['iterations_mean']:.2f} iterations "
          f"({ik['per_tick']['n']} solves)")
    print(f"IK per cell (jump):     median {ik['per_cell']['median_us']:.1f} us, "
          f"p99 {ik['per_cell']['p99_us']:.1f} us, {ik['per_cell']['iterations_mean']:.2f} iterations "
          f"({ik['per_cell']['n']} solves)")
    s = out["loop_sim"]
    print(f"tick compute, sim real time ({s['ticks']} ticks at {s['period_s'] * 1e3:.0f} ms): "
          f"median {s['tick_compute_s_p50'] * 1e3:.3f} ms, p99 {s['tick_compute_s_p99'] * 1e3:.3f} ms, "
          f"max {s['tick_compute_s_max'] * 1e3:.3f} ms, missed deadlines {s['missed_deadlines']}")
    c = out.get("loop_can")
    if c and "skipped" in c:
        print(f"CAN: skipped ({c['skipped']})")
    elif c:
        print(f"tick compute, CAN virtual bus ({c['ticks']} ticks): median {c['tick_compute_s_p50'] * 1e3:.3f} ms, "
              f"p99 {c['tick_compute_s_p99'] * 1e3:.3f} ms, missed deadlines {c['missed_deadlines']}")
        print(f"CAN: {c['frames_per_cycle']:.2f} frames per SYNC cycle, bus load at 1 Mbit/s "
              f"{c['bus_load_1mbit'] * 100:.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
