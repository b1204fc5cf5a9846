"""The paper's two scenarios as Gymnasium environments, their latent spaces,
metrics and the demonstration format.

Ids: ``npst/CatchBall-v0`` and ``npst/GridPaint-v0`` (registered when
``npst_robot`` is imported). Scenario short names used across the project
are ``catch`` and ``grid``.
"""

from __future__ import annotations

import gymnasium

from npst_robot.styles import check_behaviour  # content or any registered style
from npst_robot.vocab import BEHAVIOURS, SCENARIOS, STYLES, check_scenario

ENV_IDS = {"catch": "npst/CatchBall-v0", "grid": "npst/GridPaint-v0"}

__all__ = ["ENV_IDS", "SCENARIOS", "BEHAVIOURS", "STYLES", "check_scenario", "check_behaviour",
           "register_envs", "make_env"]

_ENTRY_POINTS = {
    "npst/CatchBall-v0": "npst_robot.envs.catch_ball:CatchBallEnv",
    "npst/GridPaint-v0": "npst_robot.envs.grid_paint:GridPaintEnv",
}


def register_envs() -> None:
    """Register both environments with Gymnasium (idempotent)."""
    for env_id, entry in _ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry)


def make_env(scenario: str, frames: int | None = None, **env_kwargs) -> gymnasium.Env:
    """Build a scenario's env, optionally with the last ``frames`` frames stacked.

    The paper feeds 4 stacked frames to DQN/SQN and 1 frame to DRQN; stacked
    observations have shape ``(frames, H, W)`` (channels first).
    """
    register_envs()
    env = gymnasium.make(ENV_IDS[check_scenario(scenario)], **env_kwargs)
    if frames is not None:
        from npst_robot.envs.wrappers import stack_frames

        env = stack_frames(env, frames)
    return env
