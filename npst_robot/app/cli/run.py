"""``npst-robot run``: NPST on the embodied grid, on the simulated or the real arm."""

from __future__ import annotations

import sys
from pathlib import Path

from npst_robot.app.cli.options import add_command, add_backend_options
from npst_robot.app.output import EXIT_FAILED, EXIT_OK, emit_json, info
from npst_robot.vocab import ARCHS, STYLES


def register(sub) -> None:
    p = add_command(sub, "run", cmd_run, help="run NPST (a style on the content) on the embodied grid: sim, YARP or CAN arm")
    p.add_argument("--style", choices=STYLES, required=True, help="style to transfer: nervous or fall")
    p.add_argument("--arch", choices=ARCHS, default="dqn", help="Q-network architecture (default dqn)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--preset", default="fast", help="NPST settings: fast (default), paper, paper-literal or a .toml")
    p.add_argument("--content-model", type=Path, help="content net checkpoint (default: the trained one)")
    p.add_argument("--style-model", type=Path, help="style net checkpoint (default: the trained one)")
    p.add_argument("--shipped", action="store_true", help="use the shipped models/ even where runs/train/ has one")
    p.add_argument("--out", type=Path, help="run folder (default runs/run/<timestamp>-<style>-<arch>-<backend>/)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    add_backend_options(p)


def cmd_run(args) -> int:
    """Load the trained content net and the style net (runs/train/ first, then the shipped models/),
    then run Neural Policy Style Transfer over one grid-paint episode in which every step is a
    smoothed Cartesian move of TEO's right arm on the chosen backend; the cell painted is the one
    the measured end-effector reached. Writes a run folder (trace.csv, joints.csv, canvas.png,
    heatmap.png, losses.png, config.json, summary.json). Ctrl-C or a backend failure stops the arm
    and keeps a partial folder. Exit status: 0 complete, 1 failed (backend, missing model), 2 bad
    usage, 130 Ctrl-C.
    """
    import torch

    from npst_robot.app.pipeline.run import RunConfig, RunError, run

    torch.set_num_threads(1)
    cfg = RunConfig(style=args.style, arch=args.arch, backend=args.backend, realtime=args.realtime,
                    seed=args.seed, out=args.out, preset=args.preset, content_model=args.content_model,
                    style_model=args.style_model, shipped=args.shipped, remote=args.remote,
                    can_interface=args.can_interface, can_channel=args.can_channel,
                    simulate_drives=args.simulate_drives,
                    robot_config=args.robot_config, canvas_config=args.canvas_config,
                    motion_config=args.motion_config)
    bar = None
    if not args.json or sys.stderr.isatty():
        from npst_robot.app.output import progress

        bar = progress(total=60, desc=f"npst {args.style}/{args.arch} on {args.backend}")

    def on_step(event):
        if bar is not None:
            bar.update(1)
            bar.set_postfix(cell=f"{event['row']},{event['col']}", l_c=f"{event['l_content']:.3g}")

    try:
        report = run(cfg, on_step=on_step)
    except (RunError, FileExistsError) as exc:
        info(f"error: {exc}")
        return EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - opening the backend (missing YARP, no CAN bus, ...)
        info(f"error: {type(exc).__name__}: {exc}")
        return EXIT_FAILED
    finally:
        if bar is not None:
            bar.close()
    s = report.summary
    if args.json:
        emit_json({k: s[k] for k in ("scenario", "style", "arch", "backend", "steps", "win", "partial_win",
                                     "nervous_moves", "l_content_mean", "l_style_mean", "run_dir",
                                     "status", "cause", "clock", "realtime", "wall_s")})
    else:
        info(_summary_line(s))
        info(f"run folder: {s['run_dir']}")
    if s["status"] == "interrupted":
        info(f"interrupted: arm stopped, partial run kept in {s['run_dir']}")
        return 130
    if s["status"] != "complete":
        info(f"run {s['status']}: {s['cause']} (partial run kept in {s['run_dir']})")
        return EXIT_FAILED
    return EXIT_OK


def _summary_line(s: dict) -> str:
    lc = "-" if s["l_content_mean"] is None else f"{s['l_content_mean']:.4g}"
    ls = "-" if s["l_style_mean"] is None else f"{s['l_style_mean']:.4g}"
    return (f"grid {s['style']} ({s['arch']}, {s['backend']}): {s['steps']} steps, win {s['win']}, "
            f"partial win {s['partial_win']}, nervous moves {s['nervous_moves']}, "
            f"L_content {lc}, L_style {ls} [{s['status']}, {s['wall_s']} s]")
