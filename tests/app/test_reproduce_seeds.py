"""Behaviour bars (the grid fall corner rule, ``train``'s exit status, unscored claims) and
``reproduce --seeds`` (seed lists, per-seed folders, summary.json, resume).

The end-to-end runs use the tiny preset of tests/app/test_reproduce.py (3 IRL
iterations, 2 + 2 Q-learning episodes, SQN only, 2 repetitions): nets that small
fail their bars, which is how a failing bar is forced here.
"""

from __future__ import annotations

import json
import warnings

import pytest

from npst_robot.app.cli.main import main
from npst_robot.app.reproduce.jobs import build_seeds_graph
from npst_robot.app.reproduce.graph import plan
from npst_robot.app.reproduce.scoring import bar_entry, scored_claims
from npst_robot.app.reproduce.summary import claims_figure, parse_seeds
from npst_robot.policies.artifacts import shipped_reward_dir
from npst_robot.policies.eval.evaluate import bar_check, fall_corner_rule

# ------------------------------------------------------------------ bars on hand-made metrics


def test_fall_corner_rule_on_hand_made_metrics():
    falls = {"bottom_row_pct": 100.0, "target_corner_pct": 0.0}
    slides = {"bottom_row_pct": 100.0, "target_corner_pct": 100.0}  # down, then along the floor to the target column
    content = {"wins_pct": 100.0, "target_corner_pct": 0.0}
    assert bar_check("grid", "fall", falls, content)["passed"]
    bar = bar_check("grid", "fall", slides, content)
    assert not bar["passed"] and bar["corner"]["value"] == 100.0 and bar["corner"]["threshold"] == 0.0
    assert bar["text"] == ("bottom_row_pct 100 (bar >= 80); target_corner_pct 100 (bar <= 0, the content net's)")
    # no content net to compare with: the limit is 0 %
    assert not bar_check("grid", "fall", slides)["passed"]
    assert fall_corner_rule(slides)["against"].startswith("none")
    # a content net that ends there as often: the fall net may too
    assert bar_check("grid", "fall", {"bottom_row_pct": 90.0, "target_corner_pct": 30.0},
                     {"target_corner_pct": 30.0})["passed"]
    assert not bar_check("grid", "fall", {"bottom_row_pct": 90.0, "target_corner_pct": 40.0},
                         {"target_corner_pct": 30.0})["passed"]
    # the bottom-row part still counts
    assert not bar_check("grid", "fall", {"bottom_row_pct": 50.0, "target_corner_pct": 0.0}, content)["passed"]
    # catch styles have no bar (none is documented); catch content has one
    assert bar_check("catch", "fall", {"mean_paddle": 3.0}) is None
    assert bar_check("catch", "content", {"wins_pct": 85.0})["passed"]


def _rows(style="fall"):
    base = {"scenario": "grid", "style": style, "arch": "sqn", "l_content": 1.0, "l_style": 1.0}
    return [{**base, "row": "npst_generated", "mean_row": 10.0, "partial_wins_pct": 100.0, "nervous_moves": 9},
            {**base, "row": "vanilla_content", "mean_row": 8.0, "partial_wins_pct": 100.0, "l_style": 5.0,
             "nervous_moves": 0},
            {**base, "row": "vanilla_style", "mean_row": 15.0, "partial_wins_pct": 0.0, "l_content": 5.0,
             "nervous_moves": 50}]


def test_a_claim_is_not_scored_when_a_net_fails_its_bar():
    ok = {"bar": {"metric": "wins_pct", "op": ">=", "threshold": 90.0, "value": 100.0, "passed": True, "text": "w"}}
    bad = {"bar": {"metric": "bottom_row_pct", "op": ">=", "threshold": 80.0, "value": 0.0, "passed": False,
                   "text": "bottom_row_pct 0 >= 80"}}
    bars = {("content", "sqn"): bar_entry("grid", "content", "sqn", 0, ok),
            ("fall", "sqn"): bar_entry("grid", "fall", "sqn", 0, ok)}
    # the hand-made rows satisfy the paper's four parts (not the stricter ones, which need more fields)
    (claim,) = scored_claims("grid", _rows(), bars)
    assert claim["holds_paper"] and claim["scored"] and claim["reason"] == ""
    bars[("fall", "sqn")] = bar_entry("grid", "fall", "sqn", 0, bad)
    (claim,) = scored_claims("grid", _rows(), bars)
    assert claim["holds_paper"] and not claim["holds"] and not claim["scored"]
    assert "style net (grid/fall/sqn) fails its bar: bottom_row_pct 0 >= 80" in claim["reason"]
    # a bar that could not be evaluated: not scored either, with the cause
    bars[("fall", "sqn")] = bar_entry("grid", "fall", "sqn", 0, None, "RuntimeError: boom")
    (claim,) = scored_claims("grid", _rows(), bars)
    assert not claim["scored"] and "could not be evaluated (RuntimeError: boom)" in claim["reason"]


# ------------------------------------------------------------------ seed lists


@pytest.mark.parametrize("spec, seeds", [("0-9", list(range(10))), ("3", [3]), ("0,2,5", [0, 2, 5]),
                                         ("0-2,7", [0, 1, 2, 7]), (" 2 , 0-1 ", [0, 1, 2]), ("4-4", [4])])
def test_seed_lists(spec, seeds):
    assert parse_seeds(spec) == seeds


def test_claims_figure_of_one_claim_lays_out(tmp_path):
    """One seed and one pair (a --style --seeds N run): the labels and title fit, no layout warning."""
    doc = {"holding": 1, "total": 1, "claims": [{"scenario": "catch", "style": "nervous", "arch": "drqn",
                                                 "seed": 8, "holds": True, "scored": True}]}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        path = claims_figure(doc, tmp_path / "claims.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert claims_figure({"claims": []}, tmp_path / "none.png") is None and not (tmp_path / "none.png").exists()


@pytest.mark.parametrize("spec, words", [("5-3", "holds no seeds"), ("-1", "negative"), ("a", "'a'"),
                                         ("0-", "'0-'"), ("", "empty"), ("1,,2", "''"), ("1.5", "'1.5'"),
                                         ("0-99999999999", "above the largest seed"),
                                         ("0-1000", "more than 1000 seeds"), ("0-600,1000-1500", "more than 1000")])
def test_bad_seed_lists(spec, words):
    with pytest.raises(ValueError, match=words):
        parse_seeds(spec)


@pytest.mark.parametrize("extra, words", [(["--seeds", "5-3"], "'5-3'"), (["--seeds", "x"], "'x'"),
                                          (["--seeds", "-2"], "'-2'"), (["--seed", "-1"], "--seed -1"),
                                          (["--seed", "1", "--seeds", "0-2"], "--seed 1 and --seeds 0-2 conflict")])
def test_bad_seeds_are_usage_errors_before_any_work(tmp_path, capsys, extra, words):
    out = tmp_path / "o"
    assert main(["reproduce", "--scenario", "grid", "--out", str(out), *extra]) == 2
    assert words in capsys.readouterr().err
    assert not out.exists()


# ------------------------------------------------------------------ end to end


@pytest.fixture(scope="module")
def preset(tiny_preset):
    return tiny_preset


def _cli(capsys, preset, out, seeds):
    rc = main(["reproduce", "--scenario", "grid", "--preset", str(preset), "--jobs", "2", "--repetitions", "2",
               "--arch", "sqn", "--seeds", seeds, "--out", str(out), "--json"])
    cap = capsys.readouterr()
    return rc, json.loads(cap.out), cap.err


def test_two_seeds_folders_summary_and_resume(preset, tmp_path, capsys):
    out = tmp_path / "out"
    rc, doc, err = _cli(capsys, preset, out, "0-1")
    assert rc == 0, err
    assert doc["jobs_total"] == 24 and doc["jobs_run"] == 24
    for seed in (0, 1):
        d = out / f"seed-{seed}"
        for f in ("report.md", "claims.json", "grid/rows.json", "train/grid-fall-sqn/model.safetensors",
                  "jobs/grid_train_fall-sqn.json", "bars/grid-fall-sqn.json"):
            assert (d / f).exists(), f
        assert f"--seed {seed}" in (d / "report.md").read_text() or seed == 0
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "summary.md").read_text().startswith("# Reproduction over seeds 0, 1")
    assert (out / "claims.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # the claim per (pair, seed) figure
    for key in ("claims", "bars", "holding", "total"):
        assert summary[key] == doc[key]
    assert {(c["scenario"], c["style"], c["arch"], c["seed"]) for c in doc["claims"]} == {
        ("grid", st, "sqn", s) for st in ("nervous", "fall") for s in (0, 1)}
    for c in doc["claims"]:
        assert set(c) >= {"scenario", "style", "arch", "seed", "holds", "scored", "parts"}
        assert set(c["parts"]) >= {"behaviour", "task", "l_content", "l_style"}
    assert {(b["behaviour"], b["seed"]) for b in doc["bars"]} == {(b, s) for b in ("content", "nervous", "fall")
                                                                  for s in (0, 1)}
    assert all({"scenario", "behaviour", "arch", "seed", "passes"} <= set(b) for b in doc["bars"])
    assert doc["total"] == 4 and doc["not_evaluated"] == []
    # the tiny nets fail their bars (2 + 2 training episodes): the claims over them are not scored
    by = {(b["behaviour"], b["seed"]): b for b in doc["bars"]}
    assert not by[("content", 0)]["passes"]
    for c in doc["claims"]:
        failing = not (by[("content", c["seed"])]["passes"] and by[(c["style"], c["seed"])]["passes"])
        assert c["scored"] == (not failing)
        if failing:
            assert not c["holds"] and "fails its bar" in c["reason"]
    report = (out / "seed-0" / "report.md").read_text()
    assert "not scored: the content net (grid/content/sqn) fails its bar" in report
    assert "| content | SQN | wins_pct" in report and "FAIL |" in report

    # resume: nothing runs again; a third seed runs only its own jobs
    rc, doc, err = _cli(capsys, preset, out, "0,1")
    assert rc == 0 and doc["jobs_run"] == 0 and doc["jobs_skipped"] == 24
    graph = build_seeds_graph(["grid"], str(preset), out, [0, 1, 2], repetitions=2, archs=["sqn"],
                              commands={n: f"npst-robot reproduce --scenario grid --preset {preset} --arch sqn "
                                           f"--repetitions 2{f' --seed {n}' if n else ''} --out {out}/seed-{n}"
                                        for n in (0, 1, 2)})
    todo, _ = plan(graph, out / "jobs")
    assert todo == {j for j in graph if j.startswith("seed-2/")}


def test_train_exits_1_on_a_failed_bar_and_keeps_the_model(preset, tmp_path, capsys):
    out = tmp_path / "content"
    rc = main(["train", "--scenario", "grid", "--behaviour", "content", "--arch", "sqn", "--preset", str(preset),
               "--reward", str(shipped_reward_dir("grid", "content")), "--out", str(out), "--json"])
    cap = capsys.readouterr()
    assert rc == 1
    doc = json.loads(cap.out)
    assert doc["bar"]["metric"] == "wins_pct" and doc["bar"]["threshold"] == 90.0 and not doc["bar"]["passed"]
    assert (out / "model.safetensors").exists() and (out / "model.json").exists()
    assert "failed its behaviour bar" in cap.err and str(out / "model.safetensors") in cap.err


def test_a_huge_seed_range_is_refused_at_once_without_building_it(tmp_path, capsys):
    """`reproduce --seeds 0-99999999999 --dry-run` used to build the list until memory ran out."""
    from npst_robot.app.cli.main import main

    rc = main(["reproduce", "--scenario", "grid", "--seeds", "0-4294967295", "--dry-run", "--out", str(tmp_path)])
    assert rc == 2 and "more than 1000 seeds" in capsys.readouterr().err
    assert not (tmp_path / "jobs").exists()
