"""The paper's two scenarios as Gymnasium environments, their latent spaces,
metrics and the demonstration format.

Ids: ``npst/CatchBall-v0`` and ``npst/GridPaint-v0`` (registered when
``npst_robot`` is imported). Scenario short names used across the project
are ``catch`` and ``grid``.
"""

from __future__ import annotations

import gymnasium

ENV_IDS = {"catch": "npst/CatchBall-v0", "grid": "npst/GridPaint-v0"}
SCENARIOS = tuple(ENV_IDS)
BEHAVIOURS = ("content", "nervous", "fall")
STYLES = ("nervous", "fall")

_ENTRY_POINTS = {
    "npst/CatchBall-v0": "npst_robot.envs.catch_ball:CatchBallEnv",
    "npst/GridPaint-v0": "npst_robot.envs.grid_paint:GridPaintEnv",
}


def register_envs() -> None:
    """Register both environments with Gymnasium (idempotent)."""
    for env_id, entry in _ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry)


def check_scenario(scenario: str) -> str:
    if scenario not in ENV_IDS:
        raise ValueError(f"unknown scenario {scenario!r}; valid: {', '.join(SCENARIOS)}")
    return scenario


def check_behaviour(behaviour: str) -> str:
    if behaviour not in BEHAVIOURS:
        raise ValueError(f"unknown behaviour {behaviour!r}; valid: {', '.join(BEHAVIOURS)}")
    return behaviour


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
