"""``evaluate --epsilon/--random-start`` and ``transfer --epsilon/--start`` on small fresh grid nets."""

import json

import pytest
import torch

from npst_robot.app.cli.main import main
from npst_robot.policies.checkpoints import save_checkpoint
from npst_robot.policies.qnets import build_qnet


@pytest.fixture
def models(tmp_path, monkeypatch):
    paths = {}
    for seed, behaviour in enumerate(("content", "nervous", "fall")):
        torch.manual_seed(seed)
        meta = {"arch": "sqn", "scenario": "grid", "behaviour": behaviour, "obs_shape": [4, 16, 16], "n_actions": 4}
        paths[(behaviour, "sqn")] = save_checkpoint(build_qnet("sqn", (4, 16, 16), 4),
                                                    tmp_path / behaviour / "model", meta)
    import npst_robot.policies.artifacts as registry

    monkeypatch.setattr(registry, "find_model", lambda s, b, a, prefer_shipped=False: paths.get((b, a)))
    return paths


def test_evaluate_with_epsilon_and_random_starts(tmp_path, models, capsys):
    out = tmp_path / "eval"
    rc = main(["evaluate", "--scenario", "grid", "--style", "nervous", "--arch", "sqn", "--repetitions", "3",
               "--epsilon", "0.3", "--random-start", "--out", str(out), "--json", "--strength", "0.3"])
    assert rc == 0
    rows = json.loads(capsys.readouterr().out)
    assert all(r["evaluation"] == {"epsilon": 0.3, "random_start": True} for r in rows)
    assert all(r["random_actions"] > 0 and r["distinct_episodes"] > 1 for r in rows)
    gen = rows[2]
    assert len(gen["mean_row_ci95"]) == 2 and "l_content_after_style" in gen
    assert json.loads((out / "rows.json").read_text())[2]["evaluation"]["epsilon"] == 0.3
    assert "±" in (out / "table_nervous.md").read_text()


def test_variation_flags_refuse_bad_values(tmp_path, models, capsys):
    rc = main(["evaluate", "--scenario", "catch", "--random-start", "--out", str(tmp_path / "x")])
    assert rc == 2 and "grid only" in capsys.readouterr().err
    rc = main(["evaluate", "--scenario", "grid", "--epsilon", "1.5", "--out", str(tmp_path / "x")])
    assert rc == 2 and "evaluation.epsilon" in capsys.readouterr().err
    args = ["transfer", "--scenario", "grid", "--style", "nervous", "--arch", "sqn", "--out", str(tmp_path / "t")]
    assert main(args + ["--epsilon", "-0.1"]) == 2 and "--epsilon" in capsys.readouterr().err
    assert main(args + ["--start", "20", "0"]) == 1 and "start" in capsys.readouterr().err
    assert not (tmp_path / "t").exists() and not (tmp_path / "x").exists()


def test_transfer_with_epsilon_and_start(tmp_path, models, capsys):
    out = tmp_path / "run"
    rc = main(["transfer", "--scenario", "grid", "--style", "nervous", "--arch", "sqn", "--out", str(out),
               "--epsilon", "0.5", "--start", "3", "0", "--json", "--strength", "0.3"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["epsilon"] == 0.5 and doc["random_actions"] > 0 and doc["l_content_after_style_mean"] > 0
    header = (out / "log.csv").read_text().splitlines()[0]
    assert "l_content_after_style" in header and "random_action" in header
