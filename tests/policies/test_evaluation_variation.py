"""The table rows with and without variation (EvaluationConfig) on the shipped grid models."""

import numpy as np
import pytest

from npst_robot.policies.artifacts import shipped_model_dir
from npst_robot.policies.checkpoints import load_checkpoint
from npst_robot.policies.eval.tables import EvaluationConfig, evaluate_combo, markdown_table, start_cells, \
    varied_rows
from npst_robot.policies.npst import NPSTConfig


def pair(style, arch):
    paths = [shipped_model_dir("grid", b, arch) / "model.safetensors" for b in ("content", style)]
    if not all(p.exists() for p in paths):
        pytest.skip(f"shipped grid {style}/{arch} models not present")
    return [load_checkpoint(p).net for p in paths]


# The NPST setting the rows below were measured with (the fast preset's grid nervous setting then).
BEFORE_NPST = dict(style_objective="interpolate", content_loss="q", eta=0.07, lr=0.01)


def run(style, arch, **kw):
    c, s = pair(style, arch)
    config = NPSTConfig.from_preset("fast", "grid", style=style, arch=arch, **BEFORE_NPST)
    return evaluate_combo(c, s, arch, "grid", style, config, **kw)


# The deterministic rows (2 repetitions). First pinned on commit 09a0e54 as the rows of the code before
# variation existed (and equal to them); re-measured with the deterministic mode when the grid models
# were retrained (commit 3b6f49e's nets), so they now pin that mode on the shipped nets.
BEFORE = {
    ("nervous", "dqn"): {
        "vanilla_content": dict(l_content=None, l_style=37.20480838611819, nervous_moves=0, average_steps=15.0,
                                wins_pct=100.0, partial_wins_pct=100.0, repetitions=2, mean_row=8.0),
        "vanilla_style": dict(l_content=886.9121215820312, l_style=None, nervous_moves=118, average_steps=60.0,
                              wins_pct=0.0, partial_wins_pct=0.0, repetitions=2, mean_row=8.491803278688524),
        "npst_generated": dict(l_content=37.87424881060918, l_style=8.127038529700522, nervous_moves=14,
                               average_steps=60.0, wins_pct=0.0, partial_wins_pct=0.0, repetitions=2,
                               mean_row=13.081967213114755, distinct_episodes=1)},
}


# The float kernels of CPUs with and without AVX-512 round differently (the first pins were 1.4e-7
# relative off on a CPU without it), so floats are compared to 1e-5.
FLOAT_REL = 1e-5


def test_default_rows_are_the_deterministic_ones():
    res = run("nervous", "dqn", repetitions=2)
    for row in res.rows:
        for key, value in BEFORE[("nervous", "dqn")][row["row"]].items():
            assert row[key] == (value if value is None or isinstance(value, int)
                                else pytest.approx(value, rel=FLOAT_REL)), key
        assert row["evaluation"] == {"epsilon": 0.0, "random_start": False} and row["random_actions"] == 0
        assert row["distinct_episodes"] == 1
        assert row["mean_row_ci95"][0] == row["mean_row_ci95"][1]  # no variation: zero width
    assert not varied_rows(res.rows)
    assert "±" not in markdown_table(res.rows, "grid", ci=varied_rows(res.rows))
    gen = res.rows[2]
    assert gen["l_content_after_style"] > 0 and len(gen["l_content_after_style_reps"]) == 2


@pytest.mark.parametrize("evaluation", [EvaluationConfig(epsilon=0.01), EvaluationConfig(random_start=True)],
                         ids=["epsilon", "random_start"])
def test_variation_gives_distinct_reproducible_episodes(evaluation):
    res = run("nervous", "dqn", repetitions=10, evaluation=evaluation)
    for row in res.rows:
        assert row["distinct_episodes"] > 1, row["row"]
        assert row["evaluation"] == evaluation.to_dict()
    gen = res.rows[2]
    lo, hi = gen["nervous_moves_ci95"]
    assert lo < gen["nervous_moves"] < hi
    assert varied_rows(res.rows) and "±" in markdown_table(res.rows, "grid", ci=True)
    # a repetition depends on its seed only: seed 7 alone gives repetition 7 again, in all three rows
    again = run("nervous", "dqn", seeds=[7], evaluation=evaluation)
    for row, one in zip(res.rows, again.rows):
        for key in ("nervous_moves_reps", "mean_row_reps", "average_steps_reps", "partial_wins_pct_reps"):
            assert one[key] == [row[key][7]], (row["row"], key)


def test_evaluation_config_from_presets_and_flags(tmp_path):
    assert EvaluationConfig() == EvaluationConfig(epsilon=0.0, random_start=False)  # the deterministic mode
    assert EvaluationConfig.from_preset("fast", "grid") == EvaluationConfig(epsilon=0.01)  # the paper's final epsilon
    assert EvaluationConfig.from_preset("fast", "catch") == EvaluationConfig()
    toml = tmp_path / "p.toml"
    toml.write_text('extends = "fast"\n[evaluation]\nepsilon = 0.01\n[evaluation.grid]\nrandom_start = true\n')
    assert EvaluationConfig.from_preset(str(toml), "grid") == EvaluationConfig(epsilon=0.01, random_start=True)
    assert EvaluationConfig.from_preset(str(toml), "catch") == EvaluationConfig(epsilon=0.01)
    assert EvaluationConfig.from_preset(str(toml), "grid", epsilon=0.0).epsilon == 0.0
    toml.write_text('[evaluation]\nepsilon = 2\n')
    with pytest.raises(ValueError, match="evaluation.epsilon"):
        EvaluationConfig.from_preset(str(toml), "grid")
    toml.write_text('[evaluation]\neps = 0.1\n')
    with pytest.raises(ValueError, match="evaluation.eps"):
        EvaluationConfig.from_preset(str(toml), "grid")
    with pytest.raises(ValueError, match="grid only"):
        start_cells("catch", [0], EvaluationConfig(random_start=True))
    cells = start_cells("grid", range(10), EvaluationConfig(random_start=True))
    assert cells == start_cells("grid", range(10), EvaluationConfig(random_start=True))
    assert all(c == 0 and 0 <= r < 16 for r, c in cells) and len(set(cells)) > 1
    assert start_cells("grid", range(3), EvaluationConfig()) == [None, None, None]
