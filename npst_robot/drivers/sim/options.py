"""The simulator backend's options (``make_arm("sim", **options)``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from npst_robot.drivers.types import JointLimits

CLOCKS = ("realtime", "stepped")


@dataclass(frozen=True)
class SimOptions:
    """Options of :class:`~npst_robot.drivers.sim.arm.SimArm`.

    clock: ``"realtime"`` (default) or ``"stepped"``.
    initial_position_rad: start pose (default: zeros, clipped into limits).
    max_velocity_scale: joint speed as a fraction of the configured limit.
    board_limits: limits the simulated board reports (tightened with config).
    following_error_limit_rad: a setpoint this far from a joint that does not
        move is a drive fault (what a stuck joint produces); default 2.5
        control-period steps of the fastest joint.
    encoder_mismatch_limit_rad: encoder readings deviating more than this from
        the true position are a drive fault (the drive's check of its relative
        against its absolute encoder).
    seed: seed of the encoder-noise generator.
    """

    clock: str = "realtime"
    initial_position_rad: Any = None
    max_velocity_scale: float = 1.0
    board_limits: JointLimits | None = None
    following_error_limit_rad: float | None = None
    encoder_mismatch_limit_rad: float = 0.02
    seed: int | None = 0

    def __post_init__(self):
        if self.clock not in CLOCKS:
            raise ValueError(f"unknown sim clock {self.clock!r}; valid clocks: {', '.join(CLOCKS)}")
        if not self.max_velocity_scale > 0:
            raise ValueError("max_velocity_scale must be positive")

    @staticmethod
    def clock_for(realtime: bool) -> str:
        return "realtime" if realtime else "stepped"
