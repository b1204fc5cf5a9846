"""What the commands share: :func:`add_command`, and the arm flags of ``run``, ``hil`` and ``record``.

    add_command(sub, "run", cmd_run, help="...")   # --help's description: cmd_run's docstring
    add_backend_options(parser)            # --backend, --realtime / --sim-clock, --remote, ...
    rig = rig_config_from_args(args)       # -> control.rig.RigConfig
    backend_missing(args)                  # exit 2 with the install hint when --backend's software is missing
    add_compute_options(parser)            # --device, --precision
    compute = compute_from_args(args, preset, scenario)   # -> policies.compute.ComputeConfig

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

from npst_robot.control.rig import RigConfig, backend_options, flag_options
from npst_robot.drivers.registry import BACKENDS
from npst_robot.drivers.settings import backend_settings

#: ``--backend none`` (``record``): the bare env, no arm.
NO_BACKEND = "none"

SIM_CLOCKS = ("stepped", "realtime")


def style_arg(value: str) -> str:
    """argparse ``type`` of ``--style``: a registered style (npst_robot.styles), else the registry's message."""
    from npst_robot.styles import StyleError, check_style

    try:
        return check_style(value)
    except StyleError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def behaviour_arg(value: str) -> str:
    """argparse ``type`` of ``--behaviour``: content or a registered style."""
    from npst_robot.styles import StyleError, check_behaviour

    try:
        return check_behaviour(value)
    except StyleError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def for_scenario(name: str, scenario: str) -> str | None:
    """Why the registered behaviour ``name`` cannot be used on ``scenario`` (None: it can)."""
    from npst_robot.styles import StyleError, check_behaviour

    try:
        check_behaviour(name, scenario)
    except StyleError as exc:
        return str(exc)
    return None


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
                   help="arm backend: in-process kinematic simulator (sim), physics simulation (mujoco), "
                        "YARP control board, or CAN bus"
                        + ("; none: the bare env" if with_none else "") + f" (default {default})")
    g.add_argument("--realtime", action="store_true", default=False,
                   help="sim, mujoco: run on the real-time clock (default: accelerated, the stepped clock)")
    g.add_argument("--sim-clock", dest="realtime", action=_SimClock, choices=SIM_CLOCKS,
                   help="sim, mujoco: stepped = accelerated and deterministic (default); realtime = wall clock "
                        "(same as --realtime)")
    for setting in backend_settings():  # declared on the backends' options classes (drivers/settings.py)
        if setting.kind is bool:
            g.add_argument(setting.flag, action="store_true", default=False, help=f"{setting.backend}: {setting.help}")
        else:
            g.add_argument(setting.flag, type=setting.kind, metavar=setting.option.upper(),
                           help=f"{setting.backend}: {setting.help}")
    g.add_argument("--robot-config", type=Path, help="robot TOML (default config/robot/teo_right_arm.toml)")
    g.add_argument("--canvas-config", type=Path, help="canvas TOML (default config/canvas.toml)")
    g.add_argument("--motion-config", type=Path, help="motion TOML (default config/motion.toml)")


def backend_missing(args: argparse.Namespace) -> int | None:
    """Exit status 2 (a package this machine lacks) with the backend's install hint when the
    software of ``--backend`` is not installed (YARP's bindings, the mujoco extra), else None."""
    name = getattr(args, "backend", NO_BACKEND)
    if name in (None, NO_BACKEND):
        return None
    from npst_robot.app.output import usage
    from npst_robot.drivers.errors import BackendUnavailableError
    from npst_robot.drivers.registry import backend_class

    try:
        backend_class(name).check_installed()
    except BackendUnavailableError as exc:
        return usage(exc, kind="environment")
    return None


def backend_flags(args: argparse.Namespace) -> dict:
    """The parsed values of every backend's settings flags, by argparse name (``remote``, ``can_channel``)."""
    return {name: getattr(args, name, None) for name in flag_options()}


def rig_config_from_args(args: argparse.Namespace) -> RigConfig:
    """The :class:`RigConfig` the parsed arm flags describe."""
    flags = backend_flags(args)
    return RigConfig(backend=args.backend, robot_config=args.robot_config, canvas_config=args.canvas_config,
                     motion_config=args.motion_config, realtime=bool(args.realtime),
                     options=backend_options(args.backend, **flags))


def add_compute_options(p: argparse.ArgumentParser, precision: bool = True) -> None:
    """``--device`` and (for commands that train Q-networks) ``--precision``; default: the preset's ``[device]``."""
    from npst_robot.policies.compute import DEVICES, PRECISIONS

    g = p.add_argument_group("compute options")
    g.add_argument("--device", choices=DEVICES, default=None,
                   help="where the networks compute: auto (default: CUDA when PyTorch sees a GPU, else CPU), "
                        "cpu, or cuda (refused when there is no GPU)")
    if not precision:
        return
    g.add_argument("--precision", choices=PRECISIONS, default=None,
                   help="Q-learning updates: auto (default: bf16 where the CPU or GPU has native bf16, else fp32), "
                        "fp32, or bf16 (master weights and checkpoints stay fp32)")


#: The largest counts a command accepts, checked by argparse before anything is built from them.
MAX_REPETITIONS = 10_000
MAX_JOBS = 256
MAX_EPISODES = 1_000_000
MAX_TICKS = 10_000_000


def count(name: str, low: int, high: int):
    """An argparse ``type``: an integer in [low, high]; a bad value is bad usage (exit 2) naming the bound."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{name} must be between {low} and {high:,}, got {value:,}")
        return value

    parse.__name__ = name.lstrip("-")
    return parse


def add_strength_options(p: argparse.ArgumentParser) -> None:
    """``--keep-task`` and ``--strength``: how NPST's style strength is set (policies/strength.py)."""
    g = p.add_argument_group("style strength (docs/npst.md, \"The strength rule\")")
    g.add_argument("--keep-task", type=float, default=None, metavar="RATE",
                   help="the task rate the strength rule keeps on its validation episodes, in [0, 1] (grid: "
                        "partial wins; catch: a share of the content net's catches; default: the preset's "
                        "[strength] keep_task, 0.8, raised to the paper's rate where it has one)")
    g.add_argument("--strength", type=float, default=None, metavar="VALUE",
                   help="set the strength by hand instead of the rule, in (0, 1] (grid: content_ratio of the "
                        "ratio step; catch: eta)")


def check_strength_args(args: argparse.Namespace) -> None:
    """ValueError naming the flag when --keep-task or --strength is out of range (or both are given)."""
    keep, strength = getattr(args, "keep_task", None), getattr(args, "strength", None)
    if keep is not None and not 0.0 <= keep <= 1.0:
        raise ValueError(f"--keep-task must be in [0, 1], got {keep:g}")
    if strength is not None and not 0.0 < strength <= 1.0:
        raise ValueError(f"--strength must be in (0, 1], got {strength:g}")
    if keep is not None and strength is not None:
        raise ValueError("--keep-task and --strength exclude each other: --strength sets the strength by hand, "
                         "--keep-task the target of the rule that chooses it")


def compute_from_args(args: argparse.Namespace, preset, scenario: str | None):
    """The ComputeConfig of the command line: the preset's [device] tables, then --device/--precision.

    ValueError (DeviceError) naming the option when this machine cannot do what was asked.
    """
    from npst_robot.policies.compute import ComputeConfig

    config = ComputeConfig.from_preset(preset, scenario, device=getattr(args, "device", None),
                                       precision=getattr(args, "precision", None))
    config.torch_device()
    config.use_bf16()
    return config


CONFIG_FLAGS = (("robot", "robot_config"), ("canvas", "canvas_config"), ("motion", "motion_config"))


def check_config_files(args: argparse.Namespace) -> None:
    """Validate the robot, canvas and motion TOML files the flags name (or the defaults) before any work.

    Raises :class:`npst_robot.schema.ConfigError` (a ValueError; exit status 2 in the commands)
    naming the flag or file, the table and the key.
    """
    from npst_robot.drivers.config import default_config_path
    from npst_robot.kinematics.canvas import default_canvas_config_path
    from npst_robot.kinematics.moves import default_motion_config_path
    from npst_robot.schema import ConfigError, check_config_file

    defaults = {"robot": default_config_path, "canvas": default_canvas_config_path,
                "motion": default_motion_config_path}
    for kind, name in CONFIG_FLAGS:
        given = getattr(args, name, None)
        path = Path(given) if given is not None else defaults[kind]()
        if given is not None and not path.is_file():
            raise ConfigError(f"--{name.replace('_', '-')}: no such file: {path}")
        try:
            check_config_file(kind, path)
        except FileNotFoundError as exc:
            raise ConfigError(str(exc)) from None


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """``--executor process|ray``, ``--ray-address``, ``--retries``: where a job graph runs (docs/cluster.md)."""
    from npst_robot.app.reproduce.executors import EXECUTORS

    g = p.add_argument_group("executor options")
    g.add_argument("--executor", choices=EXECUTORS, default="process",
                   help="process: --jobs local worker processes (default); ray: one Ray task per job")
    g.add_argument("--ray-address", metavar="ADDR",
                   help="ray: the cluster's head, host:port or auto (default: start a local Ray instance "
                        "of --jobs CPUs, stopped at the end)")
    g.add_argument("--retries", type=int, default=0, help="run a failed job again up to this many times (default 0)")


def executor_from_args(args: argparse.Namespace, log):
    """The executor the flags name (not started); ValueError (a one-line message) for a bad combination."""
    from npst_robot.app.reproduce.executors import ProcessExecutor

    if args.retries < 0:
        raise ValueError(f"--retries {args.retries} is negative; give 0 or more")
    if args.executor == "process":
        if args.ray_address:
            raise ValueError(f"--ray-address {args.ray_address} needs --executor ray")
        return ProcessExecutor(args.jobs, log=log)
    import importlib.util

    from npst_robot.app.reproduce.ray_executor import INSTALL_HINT, RayExecutor

    try:
        found = importlib.util.find_spec("ray") is not None
    except (ImportError, ValueError):  # a broken or blocked ray (sys.modules["ray"] = None)
        found = False
    if not found:  # checked with the flags: a --dry-run says so too
        raise ValueError(f"--executor ray needs the ray package, which is not importable; {INSTALL_HINT}")
    return RayExecutor(address=args.ray_address, workers=args.jobs, log=log)
