"""The plain data every driver module shares: joint limits, joint state, arm config.

A leaf module: it imports nothing else of the package, so the interface
(``base``), the TOML loader (``config``) and the guard (``guard``) can all
import it without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits in SI units (arrays of length n_joints)."""

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    max_velocity_rad_s: np.ndarray

    def tightened(self, lower_rad, upper_rad, max_velocity_rad_s=None) -> "JointLimits":
        """The intersection of these limits and another set (the tighter wins)."""
        lo = np.maximum(self.lower_rad, np.asarray(lower_rad, dtype=float))
        hi = np.minimum(self.upper_rad, np.asarray(upper_rad, dtype=float))
        vel = self.max_velocity_rad_s
        if max_velocity_rad_s is not None:
            vel = np.minimum(vel, np.asarray(max_velocity_rad_s, dtype=float))
        return JointLimits(lo, hi, vel)


@dataclass(frozen=True)
class JointState:
    """One reading of the arm: positions (rad), velocities (rad/s), time (s)."""

    position_rad: np.ndarray
    velocity_rad_s: np.ndarray
    timestamp_s: float


@dataclass
class ArmConfig:
    """What a driver knows before connecting: joint names and limits."""

    joint_names: Sequence[str]
    limits: JointLimits
    control_period_s: float = 0.02
    extra: dict = field(default_factory=dict)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)
