"""``npst-robot run``: NPST on the embodied grid, on the simulated or the real arm."""

from __future__ import annotations

import sys
from pathlib import Path

from npst_robot.app.cli.options import add_command, for_scenario, style_arg, add_backend_options, backend_missing, check_config_files, \
    add_compute_options, \
    add_strength_options, backend_flags, check_strength_args, compute_from_args
from npst_robot.policies.preset_check import check_preset
from npst_robot.app.output import EXIT_INTERRUPTED, EXIT_OK, emit_json, fail, info, usage
from npst_robot.vocab import ARCHS


def register(sub) -> None:
    p = add_command(sub, "run", cmd_run, help="run NPST (a style on the content) on the embodied grid, on any arm backend")
    p.add_argument("--style", type=style_arg, metavar="STYLE", required=True, help="style to transfer: a registered style (`npst-robot styles list`: nervous, fall and your own)")
    p.add_argument("--arch", choices=ARCHS, default="dqn", help="Q-network architecture (default dqn)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--preset", default="fast", help="NPST settings: fast (default), paper, paper-literal or a .toml")
    p.add_argument("--content-model", type=Path, help="content net checkpoint (default: the trained one)")
    p.add_argument("--style-model", type=Path, help="style net checkpoint (default: the trained one)")
    p.add_argument("--shipped", action="store_true", help="use the shipped models/ even where runs/train/ has one")
    p.add_argument("--out", type=Path, help="run folder (default runs/run/<timestamp>-<style>-<arch>-<backend>/)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    add_compute_options(p, precision=False)
    add_strength_options(p)
    add_backend_options(p)


def cmd_run(args) -> int:
    """Load the trained content net and the style net (runs/train/ first, then the shipped models/),
    then run Neural Policy Style Transfer over one grid-paint episode in which every step is a
    smoothed Cartesian move of TEO's right arm on the chosen backend; the cell painted is the one
    the measured end-effector reached. Prints which nets it uses (shipped or yours, and how their
    training ended). Writes a run folder, default runs/run/<timestamp>-<style>-<arch>-<backend>/
    (trace.csv, joints.csv, canvas.png, heatmap.png, losses.png, config.json, summary.json). Ctrl-C
    or a backend failure stops the arm and keeps a partial folder (trace and summary always
    written). Exit status: 0 complete, 1 failed (backend, missing model), 2 bad usage (flags,
    preset, config files), 130 Ctrl-C.
    """
    problem = for_scenario(args.style, "grid")
    if problem:
        return usage(problem)
    import torch

    from npst_robot.app.pipeline.run import RunConfig, RunError, run

    torch.set_num_threads(1)
    problem = _check_inputs(args)
    if problem is not None:
        return problem
    cfg = RunConfig(device=args.device, style=args.style, arch=args.arch, backend=args.backend, realtime=args.realtime,
                    seed=args.seed, out=args.out, preset=args.preset, content_model=args.content_model,
                    style_model=args.style_model, shipped=args.shipped, backend_flags=backend_flags(args),
                    robot_config=args.robot_config, canvas_config=args.canvas_config,
                    motion_config=args.motion_config, keep_task=args.keep_task, strength=args.strength)
    quiet = args.json and not sys.stderr.isatty()
    search = {}

    def on_strength(done, total, value):
        from npst_robot.app.output import progress

        if "bar" not in search:
            info(f"choosing the style strength for {args.style}/{args.arch} (once per pair of nets; "
                 f"stored under runs/strength/)")
            search["bar"] = progress(total=total, desc=f"strength {args.style}/{args.arch}", disable=quiet)
        search["bar"].update(1)
        search["bar"].set_postfix(value=f"{value:g}")
        if done == total:
            search["bar"].close()

    steps = {}

    def on_step(event):
        if quiet:
            return
        if "bar" not in steps:  # made at the first step: after the strength search's own bar
            from npst_robot.app.output import progress

            steps["bar"] = progress(total=60, desc=f"npst {args.style}/{args.arch} on {args.backend}")
        steps["bar"].update(1)
        steps["bar"].set_postfix(cell=f"{event['row']},{event['col']}", l_c=f"{event['l_content']:.3g}")

    try:
        report = run(cfg, on_step=on_step, on_strength=on_strength)
    except (RunError, OSError) as exc:  # a missing model, an occupied or unwritable run folder
        return fail(exc)
    except Exception as exc:  # noqa: BLE001 - opening the backend (missing YARP, no CAN bus, ...)
        return fail(f"{type(exc).__name__}: {exc}", kind=type(exc).__name__)
    finally:
        for b in (*steps.values(), *search.values()):
            b.close()
    s = report.summary
    models = _models_used(report)
    if args.json:
        emit_json({**{k: s.get(k) for k in ("scenario", "style", "arch", "backend", "steps", "win", "partial_win",
                                            "nervous_moves", "style_score", "l_content_mean", "l_style_mean", "run_dir",
                                            "status", "cause", "clock", "realtime", "wall_s", "strength",
                                            "mean_row", "content_run", "tracking", "canvas_readout", "picture",
                                            "picture_skipped")},
                   "models": models})
    else:
        if s.get("strength"):
            info(f"strength: {s['strength']['reason']}")
        info(_summary_line(s))
        for line in (_content_line(s), _physics_line(s)):
            if line:
                info(line)
        info(MEANING)
        info(f"run folder: {s['run_dir']}")
    if s["status"] == "interrupted":
        info(f"interrupted: arm stopped, partial run kept in {s['run_dir']}")
        return EXIT_INTERRUPTED
    if s["status"] != "complete":
        return fail(f"run {s['status']}: {s['cause']} (partial run kept in {s['run_dir']})")
    return EXIT_OK


MEANING = ("win: the arm reached the target cell; partial win: it ended in the target's column "
           "(the styled policy kept the content's direction); a style may trade the full win for its mood.")
"""One line under the summary: what win and partial win mean (docs/usage.md, "Reading a run")."""


def _check_inputs(args) -> int | None:
    """Exit status of a bad preset or config file (2) or an unusable --out (1), before any work; None when fine.

    Also prints which content and style nets the run uses (shipped or yours, and how their training ended).
    """
    from npst_robot.io import check_output_dir
    from npst_robot.paths import runs_dir
    from npst_robot.policies.artifacts import describe_model, resolve_model
    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.strength import manual_choice

    missing = backend_missing(args)
    if missing is not None:
        return missing
    try:
        check_preset(args.preset)
        check_strength_args(args)
        npst = NPSTConfig.from_preset(args.preset, "grid", style=args.style, arch=args.arch)
        if args.strength is not None:
            manual_choice(npst, args.strength)  # a style step without a strength refuses it
        check_config_files(args)
    except ValueError as exc:
        return usage(exc)
    try:
        compute_from_args(args, args.preset, "grid")
    except ValueError as exc:  # a device this machine lacks: bad environment, exit 2
        return usage(exc)
    try:
        check_output_dir(args.out or runs_dir("run"))
    except OSError as exc:
        return fail(exc)
    for behaviour, given in (("content", args.content_model), (args.style, args.style_model)):
        chosen = describe_model(given) if given else resolve_model("grid", behaviour, args.arch, args.shipped)
        if chosen is not None:
            info(f"{'content' if behaviour == 'content' else 'style'} net: {chosen.describe()}")
    return None


def _models_used(report) -> dict | None:
    """The run's ``{content, style}`` provenance from its config.json (None if unreadable)."""
    import json

    try:
        return json.loads((report.run_dir / "config.json").read_text()).get("models")
    except (OSError, ValueError):
        return None


def _summary_line(s: dict) -> str:
    lc = "-" if s["l_content_mean"] is None else f"{s['l_content_mean']:.4g}"
    ls = "-" if s["l_style_mean"] is None else f"{s['l_style_mean']:.4g}"
    return (f"grid {s['style']} ({s['arch']}, {s['backend']}): {s['steps']} steps, win {s['win']}, "
            f"partial win {s['partial_win']}, nervous moves {s['nervous_moves']}, mean row {s['mean_row']:.2f}, "
            + _score_text(s) + f"L_content {lc}, L_style {ls} [{s['status']}, {s['wall_s']} s]")


def _score_text(s: dict) -> str:
    """"style score 0.83, " where the style has a learned reward (policies/style_score.py), else ""."""
    return "" if s.get("style_score") is None else f"style score {s['style_score']:.2f}, "


def _physics_line(s: dict) -> str | None:
    """Where the backend reads the canvas itself (mujoco: the physics' brush): what it saw."""
    r, t = s.get("canvas_readout"), s.get("tracking") or {}
    if not r:
        return None
    differ = len(r["not_reached"]) + len(r["not_painted"])
    picture = ("picture of the arm: arm.png" if s.get("picture") else
               f"no picture: {s['picture_skipped']}" if s.get("picture_skipped") else None)
    worst, mean = 1e3 * t.get("tool_error_m_max", 0.0), 1e3 * t.get("tool_error_m_mean", 0.0)
    return (f"canvas read by the {s['backend']} backend: {r['cells']} cells painted by the brush, {differ} differ "
            f"from the cells the measured joints reached; tool tracking error max {worst:.2f} mm (mean of the "
            f"moves' largest {mean:.2f} mm)" + (f"; {picture}" if picture else ""))


def _content_line(s: dict) -> str | None:
    """What the content net does alone from the same start: the run's style is measured against it."""
    c = s.get("content_run")
    if not c:
        return None
    return (f"content net alone from the same start: {c['steps']} steps, partial win {c['partial_win']}, "
            f"nervous moves {c['nervous_moves']}, mean row {c['mean_row']:.2f}"
            + ("" if c.get("style_score") is None else f", style score {c['style_score']:.2f}"))
