"""The safety guard every position command passes through.

For each command the guard

1. refuses anything that is not a finite float vector of the arm's length
   (:class:`UnsafeCommandError` naming the joint and value);
2. clamps each joint to its position limits (configured limits intersected
   with the board's, so the tighter wins);
3. clamps each joint's step to ``max_velocity_rad_s * period_s`` relative to
   the reference: the last command sent, or the measured position for the
   first command after ``enable()``/``stop()``.

Because the reference of every command but the first is a previous, already
clamped command, and the first reference is a measured position checked to
lie inside the limits (see :meth:`SafetyGuard.reset`), a command that leaves
the guard satisfies both limits at once.
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np

from npst_robot.drivers.types import JointLimits
from npst_robot.drivers.errors import UnsafeCommandError

logger = logging.getLogger(__name__)

#: How far outside its limits a measured position may be at enable() (rad).
#: Encoder quantisation and noise can put a joint parked at a limit a hair
#: beyond it; anything further is refused rather than silently jumped.
MEASURED_LIMIT_TOLERANCE_RAD = 1e-3


class SafetyGuard:
    """Clamps commands to position and per-period velocity limits; refuses NaN."""

    def __init__(self, limits: JointLimits, period_s: float, joint_names: Sequence[str]):
        self.period_s = float(period_s)
        self.joint_names = tuple(joint_names)
        n = len(self.joint_names)
        # Copies: changing the caller's arrays afterwards must not move the limits.
        lo = np.array(limits.lower_rad, dtype=float)
        hi = np.array(limits.upper_rad, dtype=float)
        vel = np.array(limits.max_velocity_rad_s, dtype=float)
        if lo.shape != (n,) or hi.shape != (n,) or vel.shape != (n,):
            raise ValueError(f"limits must have shape ({n},)")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
            raise ValueError("position limits must be finite with lower < upper")
        if not (np.all(vel > 0) and np.all(np.isfinite(vel))):
            raise ValueError("velocity limits must be finite and positive")
        if not self.period_s > 0:
            raise ValueError("period_s must be positive")
        self._lo, self._hi = lo, hi
        self._max_step = vel * self.period_s
        self._reference: np.ndarray | None = None
        self.commands = 0
        self.clamped_commands = 0
        self.position_clamps = np.zeros(n, dtype=int)
        self.velocity_clamps = np.zeros(n, dtype=int)

    @property
    def max_step_rad(self) -> np.ndarray:
        """Largest change per command for each joint (rad)."""
        return self._max_step.copy()

    @property
    def reference(self) -> np.ndarray | None:
        """What the next command's step is measured from (None: not set)."""
        return None if self._reference is None else self._reference.copy()

    @property
    def clamp_count(self) -> int:
        """Number of commands the guard changed."""
        return self.clamped_commands

    def reset(self, measured_rad=None, *, check_inside: bool = False) -> None:
        """Set the reference to a measured position (or clear it with None).

        With ``check_inside`` a joint more than
        :data:`MEASURED_LIMIT_TOLERANCE_RAD` outside its limits is refused.
        """
        if measured_rad is None:
            self._reference = None
            return
        q = self._validate(measured_rad, "measured position")
        if check_inside:
            below = q < self._lo - MEASURED_LIMIT_TOLERANCE_RAD
            above = q > self._hi + MEASURED_LIMIT_TOLERANCE_RAD
            bad = np.flatnonzero(below | above)
            if bad.size:
                j = int(bad[0])
                raise UnsafeCommandError(
                    f"joint {self.joint_names[j]} measured at {q[j]:.4f} rad, outside its limits "
                    f"[{self._lo[j]:.4f}, {self._hi[j]:.4f}] rad; move it inside before enabling"
                )
        self._reference = np.clip(q, self._lo, self._hi)

    def check(self, q) -> np.ndarray:
        """The clamped command for ``q`` (does not change the reference)."""
        target = self._validate(q, "command")
        cmd = np.clip(target, self._lo, self._hi)
        pos_clamped = cmd != target
        vel_clamped = np.zeros_like(pos_clamped)
        if self._reference is not None:
            stepped = np.clip(cmd, self._reference - self._max_step, self._reference + self._max_step)
            vel_clamped = stepped != cmd
            cmd = np.clip(stepped, self._lo, self._hi)
        self.commands += 1
        if pos_clamped.any() or vel_clamped.any():
            self.clamped_commands += 1
            self.position_clamps += pos_clamped
            self.velocity_clamps += vel_clamped
            j = int(np.flatnonzero(pos_clamped | vel_clamped)[0])
            logger.debug(
                "guard clamped joint %s: %.5f -> %.5f rad (%s)",
                self.joint_names[j], target[j], cmd[j],
                "position" if pos_clamped[j] else "velocity",
            )
        return cmd

    def commit(self, sent_rad: np.ndarray) -> None:
        """Record the command that was actually sent as the next reference."""
        self._reference = np.array(sent_rad, dtype=float)

    def _validate(self, q, what: str) -> np.ndarray:
        n = len(self.joint_names)
        try:
            arr = np.array(q, dtype=float)
        except (TypeError, ValueError) as err:
            raise UnsafeCommandError(f"{what} is not a numeric vector: {err}") from None
        if arr.shape != (n,):
            raise UnsafeCommandError(f"{what} has shape {arr.shape}, expected ({n},) for joints {self.joint_names}")
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            j = int(bad[0])
            raise UnsafeCommandError(f"{what} for joint {self.joint_names[j]} is {float(arr[j])!r}; refused")
        return arr
