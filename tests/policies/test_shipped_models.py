"""The behaviour bars on the shipped grid models (greedy, 10 seeds)."""

import pytest

from npst_robot.policies.checkpoints import load_checkpoint
from npst_robot.policies.eval.evaluate import BARS, evaluate_net
from npst_robot.policies.artifacts import shipped_model_dir

MODELS = [(b, a) for b in ("content", "nervous", "fall") for a in ("dqn", "sqn", "drqn")]


@pytest.fixture(scope="module")
def results():
    out = {}
    for behaviour, arch in MODELS:
        path = shipped_model_dir("grid", behaviour, arch) / "model.safetensors"
        ck = load_checkpoint(path, arch=arch, scenario="grid", behaviour=behaviour)
        out[(behaviour, arch)] = evaluate_net(ck.net, arch, "grid", range(10))
    return out


@pytest.mark.parametrize("arch", ["dqn", "sqn", "drqn"])
def test_content_nets_reach_the_target(results, arch):
    assert results[("content", arch)]["wins_pct"] >= 90.0


@pytest.mark.parametrize("arch", ["dqn", "sqn", "drqn"])
def test_nervous_nets_make_nervous_moves(results, arch):
    assert results[("nervous", arch)]["nervous_moves"] >= 20.0
    assert results[("nervous", arch)]["wins_pct"] == 0.0


@pytest.mark.parametrize("arch", ["dqn", "sqn", "drqn"])
def test_fall_nets_end_in_the_bottom_row(results, arch):
    assert results[("fall", arch)]["bottom_row_pct"] >= 80.0
    assert results[("fall", arch)]["wins_pct"] == 0.0


def test_shipped_metadata_points_at_shipped_rewards():
    for behaviour, arch in MODELS:
        ck = load_checkpoint(shipped_model_dir("grid", behaviour, arch) / "model.safetensors")
        src = ck.meta["reward_source"]
        assert src["directory"] == f"models/grid/rewards/{behaviour}"
        assert ck.meta["preset"] == "fast" and ck.meta["obs_shape"][0] == (1 if arch == "drqn" else 4)


def test_bars_table_covers_grid():
    assert {("grid", b) for b in ("content", "nervous", "fall")} <= set(BARS)
