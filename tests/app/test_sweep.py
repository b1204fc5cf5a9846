"""``npst-robot sweep``: grid and spec parsing, bad input, and one small sweep on the shipped nets with resume."""

from __future__ import annotations

import csv
import json

import pytest

from npst_robot.app.cli.main import main
from npst_robot.app.reproduce.sweep import claim_rates, load_spec, parse_grid, settings


def test_grid_parsing_and_product():
    grid = parse_grid(["eta=0.07,0.09", "lr=0.01", "style_objective=interpolate,squared", "batch_size=32",
                       "persistent_optimizer=false", "eta=0.09"])
    assert grid == {"eta": [0.07, 0.09], "lr": [0.01], "style_objective": ["interpolate", "squared"],
                    "batch_size": [32], "persistent_optimizer": [False]}
    s = settings(grid)
    assert len(s) == 4 and s[0] == {"batch_size": 32, "eta": 0.07, "lr": 0.01, "persistent_optimizer": False,
                                    "style_objective": "interpolate"}


@pytest.mark.parametrize("item, words", [("learning_rate=0.1", "unknown NPST setting 'learning_rate'"),
                                         ("eta=abc", "eta value 'abc' is not a number"),
                                         ("batch_size=1.5", "batch_size value '1.5' is not an integer"),
                                         ("eta", "is not KEY=VALUE"), ("eta=0.1,,0.2", "eta has an empty value")])
def test_bad_grid_items(item, words):
    with pytest.raises(ValueError, match=words):
        parse_grid([item])


def test_spec_files(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text('[grid]\neta = [0.07, 0.09]\nlr = 0.01\n')
    assert load_spec(good) == {"eta": [0.07, 0.09], "lr": [0.01]}
    cases = {"broken.toml": ("[grid\neta = 1", "does not parse"),
             "extra.toml": ("[grid]\neta = [0.1]\n[other]\nx = 1\n", "unknown keys other"),
             "empty.toml": ("", "no [grid] table"),
             "badkey.toml": ("[grid]\nspeed = [1]\n", "unknown NPST setting 'speed'")}
    for name, (text, words) in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(ValueError) as err:
            load_spec(tmp_path / name)
        assert words in str(err.value) and name in str(err.value)


@pytest.mark.parametrize("extra, words", [([], "nothing to sweep"), (["--grid", "eta=x"], "'x' is not a number"),
                                          (["--grid", "eta=0.1", "--seeds", "0-2"], "--seeds 0-2 needs --models"),
                                          (["--grid", "eta=2"], "npst.eta must be in [0, 1]"),
                                          (["--grid", "eta=0.1", "--models", "nowhere"], "no net at nowhere"),
                                          (["--spec", "missing.toml"], "cannot read it")])
def test_bad_sweeps_are_usage_errors_before_any_work(tmp_path, capsys, extra, words):
    out = tmp_path / "o"
    assert main(["sweep", "--out", str(out), *extra]) == 2
    assert words in capsys.readouterr().err
    assert not out.exists()


def test_claim_rates():
    rows = [{"setting": "eta=0.07", "holds": True, "holds_paper": True},
            {"setting": "eta=0.07", "holds": False, "holds_paper": True},
            {"setting": "eta=0.5", "holds": False, "holds_paper": False}]
    assert claim_rates(rows) == [
        {"setting": "eta=0.07", "runs": 2, "holding": 1, "holding_paper": 2, "rate": 0.5, "rate_paper": 1.0},
        {"setting": "eta=0.5", "runs": 1, "holding": 0, "holding_paper": 0, "rate": 0.0, "rate_paper": 0.0}]


def test_a_small_sweep_writes_its_table_and_figure_and_resumes(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "--style", "nervous", "--arch", "sqn", "--grid", "content_ratio=0.3", "--jobs", "1",
            "--repetitions", "1", "--out", str(out), "--json"]
    assert main(args) == 0, capsys.readouterr().err
    doc = json.loads(capsys.readouterr().out)
    assert doc["jobs_run"] == 2 and doc["failed"] == {}
    # nervous SQN with the grid rule on the shipped nets shows the claim (nervous moves, a partial win)
    assert [(r["setting"], r["runs"], r["holding_paper"]) for r in doc["rates"]] == [("content_ratio=0.3", 1, 1)]
    with (out / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["content_ratio"], r["style"], r["arch"], r["seed"], r["holds_paper"]) for r in rows] == [
        ("0.3", "nervous", "sqn", "0", "True")]
    assert int(rows[0]["generated_nervous_moves"]) > 0 and float(rows[0]["generated_partial_wins_pct"]) == 100.0
    md = (out / "sweep.md").read_text()
    assert "| content_ratio=0.3 | 1 | " in md and "| content_ratio=0.3 | nervous | SQN | 0 | 0.3 (manual) |" in md
    assert rows[0]["strength_source"] == "manual" and rows[0]["task_side"] == "True"  # swept: set by hand
    assert "| style side | task side |" in md
    assert (out / "claim_rate.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # resume: nothing runs again; a new value runs only its own job and the report
    assert main(args) == 0
    assert json.loads(capsys.readouterr().out)["jobs_run"] == 0
    assert main([*args[:-3], "--grid", "content_ratio=0.2", "--out", str(out), "--dry-run", "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["to_run"] == ["npst/content_ratio=0.2/grid-nervous-sqn-seed0", "sweep_report"]


def test_sweep_graph_over_the_seeds_of_a_reproduce_folder(tmp_path):
    from npst_robot.app.reproduce.sweep import build_sweep_graph

    models = tmp_path / "study"
    for seed in (0, 1):
        for b in ("content", "fall"):
            p = models / f"seed-{seed}" / "train" / f"grid-{b}-dqn" / "model.safetensors"
            p.parent.mkdir(parents=True)
            p.write_bytes(b"")
    g = build_sweep_graph("grid", "fast", {"eta": [0.07, 0.09]}, ["fall"], ["dqn"], [0, 1], tmp_path / "out",
                          models=models, multi=True)
    runs = sorted(j for j in g if j != "sweep_report")
    assert runs == [f"npst/eta={e}/grid-fall-dqn-seed{s}" for e in (0.07, 0.09) for s in (0, 1)]
    job = g["npst/eta=0.09/grid-fall-dqn-seed1"]
    assert job["kwargs"]["content_model"] == str(models / "seed-1" / "train" / "grid-content-dqn" / "model.safetensors")
    assert job["kwargs"]["npst"]["eta"] == 0.09 and job["fn"] == "job_npst"
    # eta is not the grid ratio step's strength: the rule still sets content_ratio in each job
    assert set(job["kwargs"]["strength"]) == {"rule"} and job["kwargs"]["strength"]["rule"]["keep_task"] == 0.8
    g2 = build_sweep_graph("grid", "fast", {"content_ratio": [0.2]}, ["fall"], ["dqn"], [0], tmp_path / "out2",
                           models=models, multi=True, keep_task=0.5)
    assert g2["npst/content_ratio=0.2/grid-fall-dqn-seed0"]["kwargs"]["strength"] == {"manual": 0.2}
    assert set(g["sweep_report"]["deps"]) == set(runs) and g["sweep_report"]["run_if_deps_fail"]
    # a seed without its nets is refused, naming the file
    with pytest.raises(ValueError, match="seed-2/train/grid-content-dqn/model.safetensors"):
        build_sweep_graph("grid", "fast", {"eta": [0.07]}, ["fall"], ["dqn"], [2], tmp_path / "out", models=models,
                          multi=True)
