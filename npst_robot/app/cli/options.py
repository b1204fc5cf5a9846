"""What the commands share: :func:`add_command`, and the arm flags of ``run``, ``hil`` and ``record``.

    add_command(sub, "run", cmd_run, help="...")   # --help's description: cmd_run's docstring
    add_backend_options(parser)            # --backend, --realtime / --sim-clock, --remote, ...
    rig = rig_config_from_args(args)       # -> control.rig.RigConfig

``--backend`` picks a name of :data:`npst_robot.drivers.registry.BACKENDS`;
the per-backend flags (``--remote`` for yarp, ``--can-interface`` and
``--can-channel`` for can) become that backend's options and are ignored for
the others. ``--realtime`` and ``--sim-clock realtime`` are the same switch:
the wall clock instead of the simulator's accelerated, stepped clock.
"""

from __future__ import annotations

import argparse
import inspect
from pathlib import Path

from npst_robot.control.rig import FLAG_OPTIONS, RigConfig, backend_options
from npst_robot.drivers.registry import BACKENDS

#: ``--backend none`` (``record``): the bare env, no arm.
NO_BACKEND = "none"

SIM_CLOCKS = ("stepped", "realtime")


def add_command(sub, name: str, handler, help: str) -> argparse.ArgumentParser:
    """Add the sub-command ``name`` handled by ``handler(args) -> exit status``.

    ``--help`` shows ``help`` in the command list and ``handler``'s docstring as
    the description (argparse reflows it), so each command's text lives once,
    beside the code it describes.
    """
    p = sub.add_parser(name, help=help, description=inspect.getdoc(handler))
    p.set_defaults(func=handler)
    return p


class _SimClock(argparse.Action):
    """``--sim-clock stepped|realtime``: sets ``realtime`` like ``--realtime``."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values == "realtime")


def add_backend_options(p: argparse.ArgumentParser, *, title: str = "backend options",
                        with_none: bool = False) -> None:
    """The arm flags; ``with_none`` adds ``--backend none`` (and makes it the default)."""
    g = p.add_argument_group(title)
    choices = (NO_BACKEND, *BACKENDS) if with_none else tuple(BACKENDS)
    default = NO_BACKEND if with_none else "sim"
    g.add_argument("--backend", choices=choices, default=default,
                   help="arm backend: in-process simulator, YARP control board, or CAN bus"
                        + ("; none: the bare env" if with_none else "") + f" (default {default})")
    g.add_argument("--realtime", action="store_true", default=False,
                   help="sim: run on the real-time clock (default: accelerated, the stepped clock)")
    g.add_argument("--sim-clock", dest="realtime", action=_SimClock, choices=SIM_CLOCKS,
                   help="sim: stepped = accelerated and deterministic (default); realtime = wall clock "
                        "(same as --realtime)")
    g.add_argument("--remote", help="yarp: remote control board port (default from the robot config: /teo/rightArm)")
    g.add_argument("--can-interface", help="can: python-can interface, e.g. socketcan (default from the robot config)")
    g.add_argument("--can-channel", help="can: channel, e.g. can2 (default from the robot config)")
    g.add_argument("--simulate-drives", action="store_true", default=False,
                   help="can: start simulated CiA 402 drives on the virtual bus in this process, to rehearse "
                        "the real CAN stack without hardware (needs --can-interface virtual)")
    g.add_argument("--robot-config", type=Path, help="robot TOML (default config/robot/teo_right_arm.toml)")
    g.add_argument("--canvas-config", type=Path, help="canvas TOML (default config/canvas.toml)")
    g.add_argument("--motion-config", type=Path, help="motion TOML (default config/motion.toml)")


def rig_config_from_args(args: argparse.Namespace) -> RigConfig:
    """The :class:`RigConfig` the parsed arm flags describe."""
    flags = {name: getattr(args, name, None) for name in FLAG_OPTIONS}
    return RigConfig(backend=args.backend, robot_config=args.robot_config, canvas_config=args.canvas_config,
                     motion_config=args.motion_config, realtime=bool(args.realtime),
                     options=backend_options(args.backend, **flags))
