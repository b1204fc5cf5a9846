"""``npst-robot mujoco export FILE`` and ``mujoco view``: the physics model of the arm and the canvas."""

from __future__ import annotations

import os
from pathlib import Path

from npst_robot.app.output import EXIT_OK, emit_json, fail, info, usage


def register(sub) -> None:
    p = sub.add_parser("mujoco", help="the MuJoCo model of the arm and the canvas (--backend mujoco)",
                       description="The physics model `--backend mujoco` runs, generated from the robot TOML "
                                   "(its [kinematics] chain, joint limits and [mujoco] figures) and the canvas "
                                   "TOML. Needs the mujoco extra: pip install -e \".[mujoco]\".")
    msub = p.add_subparsers(dest="mujoco_command", metavar="ACTION")
    msub.required = True
    pe = msub.add_parser("export", help="write the model as an MJCF file",
                         description="Write the MJCF of the arm and the canvas to FILE, after checking that "
                                     "every canvas cell is reachable (the unreachable ones are named). Open it "
                                     "with MuJoCo's own viewer: python -m mujoco.viewer --mjcf FILE.")
    pe.add_argument("file", type=Path, metavar="FILE")
    pe.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    _config_flags(pe)
    pe.add_argument("--json", action="store_true", help="print one JSON document")
    pe.set_defaults(func=cmd_export)
    pv = msub.add_parser("view", help="open the model in MuJoCo's viewer (needs a display)",
                         description="Open the arm and the canvas in MuJoCo's interactive viewer. Needs a "
                                     "display; without one, `npst-robot mujoco export FILE` and open FILE "
                                     "where there is one.")
    _config_flags(pv)
    pv.set_defaults(func=cmd_view)


def _config_flags(p) -> None:
    p.add_argument("--robot-config", type=Path, help="robot TOML (default config/robot/teo_right_arm.toml)")
    p.add_argument("--canvas-config", type=Path, help="canvas TOML (default config/canvas.toml)")


def _model(args):
    """(the MJCF text, the number of cells checked); ValueError naming the file or the unreachable cells."""
    from npst_robot.drivers import load_arm_config
    from npst_robot.drivers.registry import backend_class

    backend_class("mujoco")  # BackendUnavailableError with the install hint when the extra is missing
    from npst_robot.drivers.mujoco.mjcf import CanvasSpec, build_mjcf

    config = load_arm_config(args.robot_config)
    canvas = CanvasSpec.from_toml(args.canvas_config)
    unreachable = unreachable_cells(args.robot_config, args.canvas_config)
    if unreachable:
        shown = ", ".join(f"({r}, {c})" for r, c in unreachable[:12])
        more = f" and {len(unreachable) - 12} more" if len(unreachable) > 12 else ""
        raise ValueError(f"{args.canvas_config or 'config/canvas.toml'}: {len(unreachable)} of "
                         f"{canvas.rows * canvas.cols} canvas cells are out of the arm's reach: {shown}{more}")
    return build_mjcf(config, canvas), canvas.rows * canvas.cols


def _model_or_exit(args):
    """:func:`_model`, or the exit status of its error (2: the extra is missing; 1: the config cannot make one)."""
    from npst_robot.drivers.errors import BackendUnavailableError

    try:
        return _model(args)
    except BackendUnavailableError as exc:
        return usage(exc, kind="environment")
    except (ValueError, OSError) as exc:
        return fail(exc)


def unreachable_cells(robot_config=None, canvas_config=None) -> list[tuple[int, int]]:
    """The canvas cells the arm cannot reach with its joints inside the IK limits (position IK from
    the canvas's ready seed, each cell from its neighbour's solution)."""
    import numpy as np

    from npst_robot.kinematics.canvas import Canvas
    from npst_robot.kinematics.ik import PositionIK
    from npst_robot.kinematics.model import ArmModel

    model = ArmModel.from_config(robot_config)
    canvas = Canvas.from_config(canvas_config)
    ik = PositionIK(model, q_seed=canvas.ready_seed_rad)
    bad, q = [], np.asarray(canvas.ready_seed_rad, dtype=float)
    for r in range(canvas.rows):
        cols = range(canvas.cols) if r % 2 == 0 else range(canvas.cols - 1, -1, -1)  # a snake: neighbours seed
        for c in cols:
            res = ik.solve(canvas.cell_centre((r, c)), q_init=q)
            if res.success:
                q = res.q
            else:
                bad.append((r, c))
    return sorted(bad)


def cmd_export(args) -> int:
    from npst_robot.io import atomic_write_bytes

    if args.file.exists() and not args.overwrite:
        return usage(f"{args.file} already exists; pass --overwrite to replace it")
    model = _model_or_exit(args)
    if isinstance(model, int):
        return model
    xml, cells = model
    try:
        atomic_write_bytes(args.file, xml.encode(), overwrite=True)
    except OSError as exc:
        return fail(f"{args.file}: cannot write the model: {exc.strerror or exc}")
    if args.json:
        emit_json({"file": str(args.file), "bytes": len(xml.encode()), "cells_checked": cells})
    else:
        info(f"wrote the MuJoCo model to {args.file} ({len(xml.encode())} bytes; all {cells} canvas cells "
             f"reachable); open it with: python -m mujoco.viewer --mjcf {args.file}")
    return EXIT_OK


def cmd_view(args) -> int:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return usage("mujoco view needs a display (DISPLAY or WAYLAND_DISPLAY is not set); write the model with "
                     "`npst-robot mujoco export FILE` and open it where there is one", kind="environment")
    model = _model_or_exit(args)
    if isinstance(model, int):
        return model
    xml, _ = model
    import mujoco
    import mujoco.viewer

    mujoco.viewer.launch(mujoco.MjModel.from_xml_string(xml))
    return EXIT_OK
