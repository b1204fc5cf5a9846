"""Where trained networks and rewards live, and how commands find them.

Shipped (committed):   models/<scenario>/<behaviour>-<arch>/model.safetensors (+ .json, curve)
                       models/<scenario>/rewards/<behaviour>/reward.safetensors (+ irl.json)
Produced on demand:    runs/train/<scenario>-<behaviour>-<arch>/...
                       runs/irl/<scenario>-<behaviour>/...
A command looks in runs/ first (your own training wins), then in models/.
"""

from __future__ import annotations

from pathlib import Path

from npst_robot.paths import models_dir, runs_dir


def shipped_model_dir(scenario: str, behaviour: str, arch: str) -> Path:
    return models_dir() / scenario / f"{behaviour}-{arch}"


def run_model_dir(scenario: str, behaviour: str, arch: str) -> Path:
    return runs_dir("train", f"{scenario}-{behaviour}-{arch}")


def shipped_reward_dir(scenario: str, behaviour: str) -> Path:
    return models_dir() / scenario / "rewards" / behaviour


def run_reward_dir(scenario: str, behaviour: str) -> Path:
    return runs_dir("irl", f"{scenario}-{behaviour}")


def find_model(scenario: str, behaviour: str, arch: str, prefer_shipped: bool = False) -> Path | None:
    """The model.safetensors to use for (scenario, behaviour, arch), or None."""
    dirs = [run_model_dir(scenario, behaviour, arch), shipped_model_dir(scenario, behaviour, arch)]
    if prefer_shipped:
        dirs.reverse()
    for d in dirs:
        if (d / "model.safetensors").exists():
            return d / "model.safetensors"
    return None


def find_reward(scenario: str, behaviour: str) -> Path | None:
    for d in (run_reward_dir(scenario, behaviour), shipped_reward_dir(scenario, behaviour)):
        if (d / "reward.safetensors").exists():
            return d
    return None
