"""The mujoco backend's options (``make_arm("mujoco", **options)``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

CLOCKS = ("realtime", "stepped")


@dataclass(frozen=True)
class MujocoOptions:
    """Options of :class:`~npst_robot.drivers.mujoco.arm.MujocoArm`.

    clock: ``"stepped"`` (every command advances the physics one control period; as
        fast as the CPU allows, deterministic) or ``"realtime"`` (the physics catches up
        with the wall clock on every read and command).
    initial_position_rad: start pose (default: zeros, clipped into the limits).
    canvas_config: the canvas TOML (default ``config/canvas.toml``); the canvas is part
        of the model and painting is judged on it.
    model_file: an MJCF file to load instead of the one generated from the robot TOML
        (it must have the robot's joints, in order, one motor each, and the ``tcp`` site).
    following_error_limit_rad: override of the robot TOML's ``[mujoco]`` figure.
    paint_distance_m: the brush paints the cell under it when it is this close to the
        canvas plane.
    """

    clock: str = "stepped"
    initial_position_rad: Any = None
    canvas_config: Any = None
    model_file: Any = None
    following_error_limit_rad: float | None = None
    paint_distance_m: float = 0.01

    def __post_init__(self):
        if self.clock not in CLOCKS:
            raise ValueError(f"unknown mujoco clock {self.clock!r}; valid clocks: {', '.join(CLOCKS)}")
        if self.following_error_limit_rad is not None and not self.following_error_limit_rad > 0:
            raise ValueError(f"following_error_limit_rad must be positive, got {self.following_error_limit_rad!r}")
        if not self.paint_distance_m > 0:
            raise ValueError(f"paint_distance_m must be positive, got {self.paint_distance_m!r}")

    @staticmethod
    def clock_for(realtime: bool) -> str:
        return "realtime" if realtime else "stepped"
