"""Joint angle <-> drive count conversion at the CAN edge.

``counts = deg * gear_ratio * (-1 if reverse) * encoder_pulses / 360``,
the formula TEO's iPOS driver uses for position (0x607A target, 0x6063
actual internal value, 0x607D software limits). Pure numpy: no CAN imports.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def counts_per_deg(gear_ratio: float, encoder_pulses: int = 4096, reverse: bool = False) -> float:
    """Signed drive counts per output degree."""
    return (-1.0 if reverse else 1.0) * float(gear_ratio) * float(encoder_pulses) / 360.0


def counts_per_rad(gear_ratio: float, encoder_pulses: int = 4096, reverse: bool = False) -> float:
    """Signed drive counts per output radian."""
    return counts_per_deg(gear_ratio, encoder_pulses, reverse) * 180.0 / math.pi


def deg_to_counts(deg: float, gear_ratio: float, encoder_pulses: int = 4096, reverse: bool = False) -> int:
    """Output angle (deg) -> drive counts, rounded to the nearest count."""
    counts = int(round(float(deg) * counts_per_deg(gear_ratio, encoder_pulses, reverse)))
    _check_int32(counts, f"{deg} deg")
    return counts


def counts_to_deg(counts: int, gear_ratio: float, encoder_pulses: int = 4096, reverse: bool = False) -> float:
    """Drive counts -> output angle (deg)."""
    return float(counts) / counts_per_deg(gear_ratio, encoder_pulses, reverse)


def scales_rad(joints: Sequence) -> np.ndarray:
    """Counts per radian for each joint (objects with gear_ratio, encoder_pulses, reverse)."""
    return np.array([counts_per_rad(j.gear_ratio, j.encoder_pulses, j.reverse) for j in joints])


def rad_to_counts(q_rad, joints: Sequence) -> np.ndarray:
    """Joint angles (rad) -> int64 array of drive counts (int32 range checked)."""
    counts = np.rint(np.asarray(q_rad, dtype=float) * scales_rad(joints)).astype(np.int64)
    for j, c in zip(joints, counts):
        _check_int32(int(c), f"joint {getattr(j, 'name', '?')}")
    return counts


def counts_to_rad(counts, joints: Sequence) -> np.ndarray:
    """Drive counts -> joint angles (rad)."""
    return np.asarray(counts, dtype=float) / scales_rad(joints)


def _check_int32(counts: int, what: str) -> None:
    if not INT32_MIN <= counts <= INT32_MAX:
        raise ValueError(f"{what}: {counts} counts does not fit a 32-bit drive register")
