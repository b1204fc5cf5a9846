"""Fixtures for the app tests: small random grid nets saved as real checkpoints."""

from __future__ import annotations

import pytest
import torch

from npst_robot.policies.checkpoints import save_checkpoint
from npst_robot.policies.qnets import build_qnet


@pytest.fixture(scope="session")
def grid_nets(tmp_path_factory):
    """{behaviour: model.safetensors} for content, nervous and fall (DQN, random weights)."""
    root = tmp_path_factory.mktemp("nets")
    out = {}
    for seed, behaviour in enumerate(("content", "nervous", "fall")):
        torch.manual_seed(seed)
        net = build_qnet("dqn", (4, 16, 16), 4)
        out[behaviour] = save_checkpoint(net, root / behaviour / "model", {
            "arch": "dqn", "scenario": "grid", "behaviour": behaviour, "obs_shape": [4, 16, 16], "n_actions": 4})
    return out


#: A preset small enough for an end-to-end reproduce graph in seconds.
TINY_PRESET = """extends = "fast"
name = "tiny"
[irl.iterations]
grid_content = 3
grid_nervous = 3
grid_fall = 3
grid_style = 30        # every style without its own entry (a user style's): 30 separate the demos
[qlearning.grid]
exploration_episodes = 2
training_episodes = 2
extra_episodes = 0     # no training on past the 2 episodes while no greedy check passes
[strength]
episodes = 1           # the strength rule's search: 2 candidates x 1 validation episode per NPST job
[strength.grid]
candidates = [0.2, 0.3]
"""


@pytest.fixture(scope="session")
def tiny_preset(tmp_path_factory):
    """tiny.toml: 3 IRL iterations, 2 + 2 training episodes per grid net, a 2-episode strength search."""
    p = tmp_path_factory.mktemp("presets") / "tiny.toml"
    p.write_text(TINY_PRESET)
    return p
