"""``npst-robot hil check|track|canvas|latency``: hardware-in-loop checks.

Each prints one PASS/FAIL line per result and an overall line, or
with ``--json`` one document ``{check, backend, passed, results: [...]}`` on
stdout. Exit status: 0 passed, 1 failed, 2 bad usage.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from npst_robot.app.cli.options import (MAX_TICKS, add_backend_options, backend_missing, check_config_files, count,
                                        rig_config_from_args)
from npst_robot.app.output import EXIT_FAILED, EXIT_OK, emit_json, usage
from npst_robot.app.pipeline.hil import CheckReport, latency_figures, run_check
from npst_robot.control.rig import RigConfig


def add_backend_arguments(p: argparse.ArgumentParser) -> None:
    """The options every HIL command shares (also used by ``scripts/hil``)."""
    add_backend_options(p, title="arm")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")


def register(sub) -> None:
    p = sub.add_parser(
        "hil", help="hardware-in-loop checks (connection, tracking, canvas walk, latency)",
        description="Checks that run on the real arm (yarp, can) and on the simulator (sim). "
                    "Exit status 0 when every check passes, 1 when one fails, 2 on bad usage.")
    hsub = p.add_subparsers(dest="hil_command", metavar="CHECK")
    hsub.required = True

    c = hsub.add_parser("check", help="connect read-only: joint names, position inside the limits, driver limits",
                        description="Connect without enabling motion; compare joint names, the measured "
                                    "position and the driver's limits with the robot config.")
    add_backend_arguments(c)
    c.set_defaults(func=cmd_hil, check_name="check")

    t = hsub.add_parser("track", help="small out-and-back move per joint: tracking error and lag",
                        description="Moves each joint by --step-deg and back (joint-space, jerk-limited); "
                                    "reports the tracking error, the final error and the command-to-"
                                    "measurement lag. The arm must start inside the soft limits minus the margin.")
    add_backend_arguments(t)
    t.add_argument("--step-deg", type=float, default=3.0, help="size of each joint's move (default 3 deg)")
    t.set_defaults(func=cmd_hil, check_name="track")

    w = hsub.add_parser("canvas", help="walk the canvas: reached cell vs commanded",
                        description="Joint move onto the canvas, then straight Cartesian moves to every "
                                    "cell centre (raster order) or, with --corners, the four corners and "
                                    "the centre. The reached cell is the FK of the measured joints.")
    add_backend_arguments(w)
    w.add_argument("--corners", action="store_true", help="corners and centre only (5 cells)")
    w.set_defaults(func=cmd_hil, check_name="canvas")

    lt = hsub.add_parser("latency", help="real-time control-loop timing over N ticks",
                         description="Cell-to-cell moves in real time for at least --ticks ticks; reports "
                                     "per-tick compute (ruckig + IK + guard + driver) median and p99 and "
                                     "missed deadlines. Passes when p99 <= half the period and no deadline "
                                     "was missed.")
    add_backend_arguments(lt)
    lt.add_argument("--ticks", type=count("--ticks", 1, MAX_TICKS), default=500, help="number of ticks to time (default 500)")
    lt.set_defaults(func=cmd_hil, check_name="latency")


def config_from_args(args) -> RigConfig:
    return rig_config_from_args(args)


def _usage_error(args) -> str | None:
    for name in ("robot_config", "canvas_config", "motion_config"):
        path = getattr(args, name, None)
        if path is not None and not Path(path).is_file():
            return f"--{name.replace('_', '-')}: no such file: {path}"
    try:  # a config file that is not TOML, or has a wrong value, is named with its table and key
        check_config_files(args)
    except ValueError as exc:
        return str(exc)
    if args.check_name == "latency" and args.ticks < 1:
        return "--ticks must be at least 1"
    if args.check_name == "track" and not 0 < args.step_deg <= 20:
        return "--step-deg must be in (0, 20]"
    return None


def check_kwargs(args) -> dict:
    if args.check_name == "track":
        return {"step_rad": math.radians(args.step_deg)}
    if args.check_name == "canvas":
        return {"corners": args.corners}
    if args.check_name == "latency":
        return {"ticks": args.ticks}
    return {}


def report_document(report: CheckReport) -> dict:
    doc = report.to_json()
    if report.check == "latency":
        doc.update(latency_figures(report))
    return doc


def cmd_hil(args) -> int:
    problem = _usage_error(args)
    if problem:
        return usage(problem, kind="usage")
    missing = backend_missing(args)
    if missing is not None:
        return missing
    try:
        rig = config_from_args(args)
    except ValueError as exc:  # a flag for another backend (--simulate-drives)
        return usage(exc)
    report = run_check(args.check_name, rig, **check_kwargs(args))
    if args.json:
        emit_json(report_document(report))
    else:
        for line in report.lines():
            print(line)
    return EXIT_OK if report.passed else EXIT_FAILED


def main(check_name: str, argv: list[str] | None = None) -> int:
    """Entry point of the ``scripts/hil`` wrappers: ``npst-robot hil <check_name> ...``."""
    parser = argparse.ArgumentParser(prog="npst-robot")
    sub = parser.add_subparsers(dest="command")
    register(sub)
    args = parser.parse_args(["hil", check_name, *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args))
