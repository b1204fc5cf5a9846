"""The rig: from a backend name and its options to a connected, enabled arm
and the Cartesian streamer over it.

    cfg = RigConfig(backend="can", options={"interface": "virtual", "channel": "vcan0"})
    with open_rig(cfg) as rig:          # built, connected, enabled
        rig.streamer.go_ready()
    # stopped, disabled, disconnected

The backend name and ``options`` go to :func:`npst_robot.drivers.make_arm`
unchanged: the registry is the one place that checks the name, and the
backend checks its options. ``realtime`` is the one switch between the wall
clock and a backend's accelerated clock (the sim's stepped clock); the
streamer then paces itself to match (:attr:`Arm.is_stepped`).

:func:`build_arm` and :func:`make_streamer` are the two halves for callers
that manage the lifecycle themselves (the HIL checks connect without
enabling).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from npst_robot.control.streamer import CartesianStreamer
from npst_robot.drivers import Arm, load_arm_config, make_arm
from npst_robot.kinematics.canvas import Canvas
from npst_robot.kinematics.model import ArmModel
from npst_robot.kinematics.moves import load_motion_config

def flag_options() -> dict[str, tuple[str, str, bool]]:
    """``{flag name: (backend, option, exclusive)}`` of every backend's command-line settings
    (:func:`npst_robot.drivers.settings.backend_settings`: declared on the backends' options classes)."""
    from npst_robot.drivers.settings import backend_settings

    return {s.dest: (s.backend, s.option, s.exclusive) for s in backend_settings()}


def backend_options(backend: str, **flags) -> dict[str, Any]:
    """The options of ``backend`` among ``flags`` (by their argparse names, :func:`flag_options`); flags
    that are unset or belong to another backend are left out, except an exclusive one (it changes what
    runs), which is refused naming the backend it needs. An unknown flag name is a TypeError."""
    known = flag_options()
    unknown = sorted(set(flags) - set(known))
    if unknown:
        raise TypeError(f"unknown backend flag(s) {', '.join(unknown)}; valid: {', '.join(sorted(known))}")
    out = {}
    for name, value in flags.items():
        owner, option, exclusive = known[name]
        if owner == backend and value:
            out[option] = value
        elif value and exclusive:
            flag = "--" + name.replace("_", "-")
            raise ValueError(f"{flag} needs --backend {owner}, not --backend {backend}")
    return out


@dataclass(frozen=True)
class RigConfig:
    """Which arm to open and how; the CLI's backend flags map onto these fields."""

    backend: str = "sim"
    robot_config: Path | None = None
    """Robot TOML (default ``config/robot/teo_right_arm.toml``)."""
    canvas_config: Path | None = None
    """Canvas TOML (default ``config/canvas.toml``)."""
    motion_config: Path | None = None
    """Motion TOML (default ``config/motion.toml``)."""
    realtime: bool = False
    """Wall clock (True) or the backend's accelerated clock where it has one (sim: stepped)."""
    options: Mapping[str, Any] = field(default_factory=dict)
    """Keyword options for the backend (``make_arm(backend, config, **options)``)."""
    arm_factory: Callable[["RigConfig"], Arm] | None = field(default=None, repr=False, compare=False)
    """Tests: build the arm yourself (e.g. a sim arm with injected faults)."""


def build_arm(cfg: RigConfig, realtime: bool | None = None) -> Arm:
    """Build (not connect) the arm of ``cfg``; ``realtime`` overrides ``cfg.realtime``."""
    if cfg.arm_factory is not None:
        return cfg.arm_factory(cfg)
    clock = cfg.realtime if realtime is None else realtime
    return make_arm(cfg.backend, load_arm_config(cfg.robot_config), realtime=clock, **dict(cfg.options))


def make_streamer(cfg: RigConfig, arm: Arm, realtime: bool | None = None) -> CartesianStreamer:
    """The Cartesian streamer over ``arm`` with the canvas and motion of ``cfg``.

    It paces itself in real time unless the arm is stepped (``realtime=None``).
    """
    model = ArmModel.from_config(cfg.robot_config)
    canvas = Canvas.from_config(cfg.canvas_config)
    motion = load_motion_config(cfg.motion_config, period_s=arm.control_period_s)
    paced = (not arm.is_stepped) if realtime is None else realtime
    return CartesianStreamer(arm, model, canvas, motion, realtime=paced)


def halt(arm: Arm) -> None:
    """Stop and disable ``arm``, best effort (the link may be gone already)."""
    for action in (arm.stop, arm.disable):
        try:
            action()
        except Exception:  # noqa: BLE001 - stopping must never raise over the real cause
            pass


@dataclass
class Rig:
    """A connected, enabled arm and its streamer; :meth:`close` releases both."""

    config: RigConfig
    arm: Arm
    streamer: CartesianStreamer

    def close(self) -> None:
        """Stop, disable and disconnect the arm (best effort, never raises)."""
        halt(self.arm)
        try:
            self.arm.disconnect()
        except Exception:  # noqa: BLE001
            pass

    def __enter__(self) -> "Rig":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()


def open_rig(cfg: RigConfig | None = None, realtime: bool | None = None, arm: Arm | None = None) -> Rig:
    """Build (or take ``arm``) the arm of ``cfg`` and its streamer, then connect and enable it.

    The streamer (model, canvas, motion) is built before the arm is enabled.
    On any failure the arm is disconnected before the error propagates.
    """
    cfg = cfg or RigConfig()
    arm = arm if arm is not None else build_arm(cfg, realtime)
    try:
        # Everything heavy (the kinematic model, canvas and motion files, the
        # planner) is built before the arm is enabled: once it is, the control
        # path only computes (an enabled arm's watchdogs must not starve).
        streamer = make_streamer(cfg, arm)
        arm.connect()
        arm.enable()
    except BaseException:
        arm.disconnect()
        raise
    return Rig(cfg, arm, streamer)
