"""Frame stacking for the Q-networks' inputs."""

from __future__ import annotations

import gymnasium
from gymnasium.wrappers import FrameStackObservation


def stack_frames(env: gymnasium.Env, frames: int) -> gymnasium.Env:
    """Stack the last ``frames`` observations along a new leading axis.

    At reset the stack is filled with copies of the first observation, so the
    first stacked observation of an episode is well defined.
    """
    if not isinstance(frames, int) or frames < 1:
        raise ValueError(f"frames must be a positive integer, got {frames!r}")
    return FrameStackObservation(env, stack_size=frames, padding_type="reset")
