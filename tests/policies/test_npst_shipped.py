"""The paper's qualitative claim on the shipped grid models (fast preset).

The fast preset's grid rule and its evaluation: epsilon-greedy at 0.01, so the
repetitions are distinct episodes. Three repetitions (seeds 0-2) keep the test short;
the documented tables use ten. Combinations whose models are not shipped are skipped.
"""

import pytest

from npst_robot.policies.checkpoints import load_checkpoint
from npst_robot.policies.npst import NPSTConfig
from npst_robot.policies.artifacts import shipped_model_dir
from npst_robot.policies.eval.tables import EvaluationConfig, evaluate_combo

REPETITIONS = 3


def combo(style, arch):
    paths = [shipped_model_dir("grid", b, arch) / "model.safetensors" for b in ("content", style)]
    if not all(p.exists() for p in paths):
        pytest.skip(f"shipped grid {style}/{arch} models not present")
    c, s = (load_checkpoint(p).net for p in paths)
    config = NPSTConfig.from_preset("fast", "grid", style=style, arch=arch)
    evaluation = EvaluationConfig.from_preset("fast", "grid")
    assert evaluation.epsilon > 0  # the preset's grid evaluation varies the episodes
    res = evaluate_combo(c, s, arch, "grid", style, config, repetitions=REPETITIONS, evaluation=evaluation)
    rows = {r["row"]: r for r in res.rows}
    return rows


@pytest.mark.parametrize("arch", ["dqn", "sqn", "drqn"])
def test_nervous_generated_mixes_content_and_style(arch):
    rows = combo("nervous", arch)
    gen, vc, vs = rows["npst_generated"], rows["vanilla_content"], rows["vanilla_style"]
    assert gen["nervous_moves"] > vc["nervous_moves"]
    assert gen["partial_wins_pct"] > vs["partial_wins_pct"]
    assert gen["l_content"] < vs["l_content"] and gen["l_style"] < vc["l_style"]


@pytest.mark.parametrize("arch", ["dqn", "sqn", "drqn"])
def test_fall_generated_drifts_down_and_still_reaches_the_column(arch):
    rows = combo("fall", arch)
    gen, vc, vs = rows["npst_generated"], rows["vanilla_content"], rows["vanilla_style"]
    assert gen["mean_row"] > vc["mean_row"]  # rows count from the top: larger = lower
    assert gen["partial_wins_pct"] > vs["partial_wins_pct"]
    assert gen["l_content"] < vs["l_content"] and gen["l_style"] < vc["l_style"]
