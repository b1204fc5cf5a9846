"""``npst-robot reproduce``: the job graph, resumability, failures and a tiny end-to-end run.

The end-to-end run uses a preset that extends ``fast`` with 3 IRL iterations and
2 + 2 Q-learning episodes, one architecture (SQN, the quickest) and 2
repetitions, so every job takes seconds.
"""

from __future__ import annotations

import json

import pytest

from npst_robot.app.cli.main import main
from npst_robot.app.reproduce import jobs
from npst_robot.app.reproduce.graph import dependents, is_finished, marker_path, plan, topological_waves
from npst_robot.app.reproduce.jobs import build_graph
from npst_robot.app.reproduce.claims import claim_checks
from npst_robot.policies.eval.paper_results import PAPER_TABLES

def test_graph_shape_and_order(tmp_path):
    g = build_graph(["grid"], "fast", tmp_path)
    irl = {f"grid/irl/{b}" for b in ("content", "nervous", "fall")}
    train = {f"grid/train/{b}-{a}" for b in ("content", "nervous", "fall") for a in ("dqn", "sqn", "drqn")}
    npst = {f"grid/npst/{s}-{a}" for s in ("nervous", "fall") for a in ("dqn", "sqn", "drqn")}
    bars = {f"grid/bar/{b}-{a}" for b in ("content", "nervous", "fall") for a in ("dqn", "sqn", "drqn")}
    assert set(g) == irl | train | bars | npst | {"report"}
    assert g["grid/train/fall-drqn"]["deps"] == ["grid/irl/fall"]
    assert sorted(g["grid/npst/nervous-sqn"]["deps"]) == ["grid/train/content-sqn", "grid/train/nervous-sqn"]
    # the fall bar compares with the content net of its arch; the others need only their own net
    assert g["grid/bar/fall-dqn"]["deps"] == ["grid/train/fall-dqn", "grid/train/content-dqn"]
    assert g["grid/bar/nervous-dqn"]["deps"] == ["grid/train/nervous-dqn"]
    assert g["grid/bar/nervous-dqn"]["kwargs"]["content_model"] is None
    # every row is scored by the seed's own rewards; a default run's IRL jobs carry no latent or demos root
    kw = g["grid/npst/nervous-sqn"]["kwargs"]
    assert kw["style_reward_dir"] == str(tmp_path.resolve() / "irl" / "grid-nervous")
    assert kw["content_reward_dir"] == str(tmp_path.resolve() / "irl" / "grid-content")
    assert not {"latent", "demos_root"} & set(g["grid/irl/nervous"]["kwargs"])
    assert set(g["report"]["deps"]) == npst | bars and g["report"]["run_if_deps_fail"]
    waves = topological_waves(g)
    assert [set(w) for w in waves] == [irl, train, npst | bars, {"report"}]
    seen = set()
    for wave in waves:
        for j in wave:
            assert set(g[j]["deps"]) <= seen
        seen |= set(wave)
    # plain data: the graph survives a JSON round trip unchanged (another executor can take it)
    assert json.loads(json.dumps(g)) == g
    assert {j["fn"] for j in g.values()} == {"job_irl", "job_train", "job_bar", "job_npst", "job_report"}
    assert dependents(g, ["grid/irl/nervous"]) == {f"grid/{k}/nervous-{a}" for k in ("train", "bar", "npst")
                                                   for a in ("dqn", "sqn", "drqn")} | {"report"}
    both = build_graph(["grid", "catch"], "fast", tmp_path)
    assert len(both) == 2 * 27 + 1 and "catch/npst/fall-drqn" in both
    # catch fall's bar does not compare with the content net (no corner rule there)
    assert both["catch/bar/fall-dqn"]["deps"] == ["catch/train/fall-dqn"]
    # the NPST knobs are part of the npst jobs' inputs: a changed [npst] makes them stale
    assert g["grid/npst/fall-dqn"]["kwargs"]["npst"]["style_objective"] == "ratio"
    assert both["catch/npst/fall-dqn"]["kwargs"]["npst"]["style_objective"] == "interpolate"


def test_style_keeps_part_of_the_graph_with_the_same_jobs(tmp_path):
    whole = build_graph(["catch"], "fast", tmp_path, archs=["drqn"])
    part = build_graph(["catch"], "fast", tmp_path, archs=["drqn"], styles=["nervous"])
    kept = {j for j in whole if "fall" not in j.rsplit("/", 1)[-1]}
    assert set(part) == kept and "catch/train/content-drqn" in part and "catch/irl/fall" not in part
    for j in kept - {"report"}:  # same ids, deps and inputs: a later whole run skips them
        assert part[j] == whole[j], j
    assert set(part["report"]["deps"]) == {"catch/npst/nervous-drqn", "catch/bar/content-drqn",
                                           "catch/bar/nervous-drqn"}
    assert list(part["report"]["kwargs"]["combos"]["catch"]) == ["catch/npst/nervous-drqn"]
    assert set(part["report"]["kwargs"]["bars"]["catch"]) == {"catch/bar/content-drqn", "catch/bar/nervous-drqn"}
    # the seeds graph passes it on; the order given does not matter
    seeds = jobs.build_seeds_graph(["catch"], "fast", tmp_path, [3], styles=["fall", "nervous"])
    assert len(seeds) == len(build_graph(["catch"], "fast", tmp_path)) and "seed-3/catch/npst/fall-sqn" in seeds
    only_fall = jobs.build_seeds_graph(["catch"], "fast", tmp_path, [3], styles=["fall"])
    assert not any("nervous" in j for j in only_fall) and "seed-3/catch/train/content-dqn" in only_fall


def test_style_on_the_command_line(tmp_path, capsys):
    rc = main(["reproduce", "--scenario", "grid", "--style", "fall", "--arch", "sqn", "--out", str(tmp_path / "o"),
               "--dry-run", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert set(doc["graph"]) == {"grid/irl/content", "grid/irl/fall", "grid/train/content-sqn",
                                 "grid/train/fall-sqn", "grid/bar/content-sqn", "grid/bar/fall-sqn",
                                 "grid/npst/fall-sqn", "report"}
    # the grid fall bar still compares with the content net
    assert doc["graph"]["grid/bar/fall-sqn"]["deps"] == ["grid/train/fall-sqn", "grid/train/content-sqn"]
    with pytest.raises(SystemExit):
        main(["reproduce", "--scenario", "grid", "--style", "content", "--dry-run"])
    assert "not 'content'" in capsys.readouterr().err


def test_registered_styles_and_the_generic_latent_in_the_graph(tmp_path):
    g = build_graph(["grid"], "fast", tmp_path, archs=["sqn"], styles=["hesitant", "nervous"])
    # the paper's style first, then the registered one; its IRL job learns on its own (generic) latent
    assert list(g["report"]["kwargs"]["combos"]["grid"]) == ["grid/npst/nervous-sqn", "grid/npst/hesitant-sqn"]
    assert g["grid/train/hesitant-sqn"]["deps"] == ["grid/irl/hesitant"]
    assert not {"latent", "demos_root"} & set(g["grid/irl/hesitant"]["kwargs"])
    assert g["grid/npst/hesitant-sqn"]["kwargs"]["style_reward_dir"].endswith("grid-hesitant")
    generic = build_graph(["grid"], "fast", tmp_path, archs=["sqn"], styles=["hesitant", "nervous"],
                          latent="generic")
    # --latent generic changes only the paper style's IRL job (hesitant's latent is generic already)
    assert generic["grid/irl/nervous"]["kwargs"]["latent"] == "generic"
    assert generic["grid/irl/hesitant"] == g["grid/irl/hesitant"]
    assert generic["grid/irl/content"] == g["grid/irl/content"]


def test_styles_and_latents_the_run_cannot_learn_are_refused(tmp_path, capsys):
    base = ["reproduce", "--scenario", "grid", "--arch", "sqn", "--out", str(tmp_path / "o"), "--dry-run"]
    with pytest.raises(SystemExit):
        main([*base, "--style", "sleepy"])
    assert "sleepy" in capsys.readouterr().err
    # hesitant has grid demos only; the paper latent exists for nervous and fall only
    assert main([*base[:2], "catch", *base[3:], "--style", "hesitant"]) != 0
    assert "--style hesitant" in capsys.readouterr().err
    assert main([*base, "--style", "hesitant", "--latent", "paper"]) != 0
    assert "--style hesitant --latent paper" in capsys.readouterr().err
    assert main([*base, "--style", "hesitant", "--latent", "generic", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"grid/irl/hesitant", "grid/npst/hesitant-sqn"} <= set(doc["graph"])


def test_cycles_and_unknown_deps_are_refused():
    with pytest.raises(ValueError, match="cycle"):
        topological_waves({"a": {"deps": ["b"]}, "b": {"deps": ["a"]}})
    with pytest.raises(ValueError, match="unknown job"):
        topological_waves({"a": {"deps": ["x"]}})


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, tiny_preset):
    return tiny_preset, tmp_path_factory.mktemp("reproduce") / "out"


def _cli(capsys, preset, out, *extra):
    rc = main(["reproduce", "--scenario", "grid", "--preset", str(preset), "--jobs", "2", "--repetitions", "2",
               "--arch", "sqn", "--out", str(out), "--json", *extra])
    cap = capsys.readouterr()
    return rc, json.loads(cap.out), cap.err


def test_end_to_end_resume_and_failure(tiny_run, capsys):
    preset, out = tiny_run
    rc, doc, err = _cli(capsys, preset, out)
    assert rc == 0, err
    assert doc["scenario"] == "grid" and doc["preset"] == "tiny"
    assert doc["jobs_total"] == 12 and doc["jobs_run"] == 12 and doc["jobs_skipped"] == 0
    # the new keys of --json with one --seed: claims per (scenario, style, arch, seed), bars, totals
    assert {c["seed"] for c in doc["claims"]} == {0} and len(doc["claims"]) == 2
    assert {(b["behaviour"], b["arch"]) for b in doc["bars"]} == {(b, "sqn") for b in ("content", "nervous", "fall")}
    assert doc["total"] == 2 and 0 <= doc["holding"] <= doc["scored"] <= 2
    marker = json.loads((out / "jobs" / "grid_bar_fall-sqn.json").read_text())
    assert marker["result"]["bar"]["metric"] == "bottom_row_pct" and "corner" in marker["result"]["bar"]
    report = (out / "report.md").read_text()
    # our rows next to the paper's numbers: "ours (paper)" cells of the SQN rows
    paper = PAPER_TABLES[("grid", "nervous")]
    assert f"({paper[('vanilla_content', 'sqn')]['l_style']:.2f})" in report  # 1370.71
    assert f"({PAPER_TABLES[('grid', 'fall')][('npst_generated', 'sqn')]['l_content']:.2f})" in report  # 10.14
    for label in ("Vanilla Content SQN", "Vanilla Nervous Style SQN", "NPST Nervous Generated SQN",
                  "Vanilla Fall Style SQN", "NPST Fall Generated SQN"):
        assert f"| {label} |" in report
    assert "## Where we differ from the paper, and why" in report
    assert "Missing rows" not in report
    assert "### grid: behaviour bars of the trained nets" in report
    assert (out / "claims.json").exists() and not (out / "seed-0").exists()  # --seed keeps today's layout
    rows = json.loads((out / "grid" / "rows.json").read_text())
    assert len(rows) == 6 and all(r["repetitions"] == 2 for r in rows)
    for name in ("table_nervous.csv", "table_fall_vs_paper.md", "heatmap_fall.png", "losses_nervous_sqn.png"):
        assert (out / "grid" / name).stat().st_size > 0
    assert (out / "train" / "grid-content-sqn" / "model.safetensors").exists()
    # the strength rule ran inside each NPST job (the tiny preset's 2 candidates x 1 validation episode):
    # each generated row keeps the choice and its frontier, the report shows it and both halves of the claim
    for r in (r for r in rows if r["row"] == "npst_generated"):
        st = r["strength"]
        assert st["source"] == "rule" and st["knob"] == "content_ratio" and len(st["frontier"]) == 2
        assert st["value"] in (0.2, 0.3) and st["validation"]["episodes"] == 1
    assert "### grid: style strength per (style, arch)" in report and "| style side | task side |" in report
    assert (out / "grid" / "strength_frontier.png").read_bytes()[:4] == b"\x89PNG"
    assert all("task_kept" in c["parts"] for c in doc["claims"])

    # a second run skips every job
    rc, doc, err = _cli(capsys, preset, out)
    assert rc == 0 and doc["jobs_run"] == 0 and doc["jobs_skipped"] == 12
    assert "skipped 12 finished jobs" in err

    # deleting one output reruns that job and only its dependents
    (out / "train" / "grid-fall-sqn" / "curve.csv").unlink()
    graph = build_graph(["grid"], str(preset), out, repetitions=2, archs=["sqn"])
    todo, _ = plan(graph, out / "jobs")
    assert todo == {"grid/train/fall-sqn", "grid/bar/fall-sqn", "grid/npst/fall-sqn", "report"}
    # ... and a job that fails (its style model is corrupt) does not stop the others: the
    # report names its missing rows and the exit status is 1
    (out / "train" / "grid-nervous-sqn" / "model.safetensors").write_bytes(b"not a checkpoint")
    marker_path(out / "jobs", "grid/npst/nervous-sqn").unlink()
    assert not is_finished(graph, "grid/npst/nervous-sqn", out / "jobs")
    before = (out / "train" / "grid-content-sqn" / "model.safetensors").stat().st_mtime_ns
    rc, doc, err = _cli(capsys, preset, out)
    assert rc == 1
    assert doc["jobs_run"] == 5 and doc["jobs_skipped"] == 7
    assert list(doc["failed"]) == ["grid/npst/nervous-sqn"]
    assert "FAILED grid/npst/nervous-sqn" in err and "error: job grid/npst/nervous-sqn failed" in err
    assert (out / "train" / "grid-fall-sqn" / "curve.csv").exists()
    assert (out / "train" / "grid-content-sqn" / "model.safetensors").stat().st_mtime_ns == before
    report = (out / "report.md").read_text()
    assert "## Missing rows" in report and "`grid/npst/nervous-sqn`" in report
    assert "| NPST Fall Generated SQN |" in report and "| NPST Nervous Generated SQN |" not in report
    assert not marker_path(out / "jobs", "grid/npst/nervous-sqn").exists()
    assert [(m["style"], m["arch"]) for m in doc["not_evaluated"]] == [("nervous", "sqn")]
    assert "grid/npst/nervous-sqn failed" in doc["not_evaluated"][0]["reason"]
    assert (out / "jobs" / "grid_npst_nervous-sqn.failed.json").exists()
    # the failed job is not finished: the next run retries it (and only what depends on it)
    todo, _ = plan(graph, out / "jobs")
    assert todo == {"grid/npst/nervous-sqn", "report"}


def test_style_run_then_the_whole_graph_adds_only_the_rest(tiny_preset, tmp_path, capsys):
    out = tmp_path / "out"
    rc, doc, err = _cli(capsys, tiny_preset, out, "--style", "nervous")
    assert rc == 0, err
    assert doc["jobs_total"] == 8 and doc["jobs_run"] == 8
    assert [(c["style"], c["arch"]) for c in doc["claims"]] == [("nervous", "sqn")]
    assert doc["total"] == 1 and doc["not_evaluated"] == []
    assert {b["behaviour"] for b in doc["bars"]} == {"content", "nervous"}
    report = (out / "report.md").read_text()
    assert "--style nervous" in report and "Missing rows" not in report
    assert "| NPST Nervous Generated SQN |" in report and "| NPST Fall Generated SQN |" not in report
    content = (out / "train" / "grid-content-sqn" / "model.safetensors").stat().st_mtime_ns
    rc, doc, err = _cli(capsys, tiny_preset, out)
    assert rc == 0, err
    # the fall jobs and the report run; the content and nervous jobs are kept
    assert doc["jobs_total"] == 12 and doc["jobs_skipped"] == 7 and doc["jobs_run"] == 5
    assert (out / "train" / "grid-content-sqn" / "model.safetensors").stat().st_mtime_ns == content
    assert sorted(c["style"] for c in doc["claims"]) == ["fall", "nervous"] and doc["total"] == 2


def test_bad_preset_is_a_usage_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "fast"\n[npst]\nlearning_rate = 1\n')
    assert main(["reproduce", "--scenario", "grid", "--preset", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unknown keys in [npst]" in err and "npst.learning_rate" in err
    assert not (tmp_path / "o").exists()


def _rows(scenario, style, generated, content, vstyle):
    base = {"scenario": scenario, "style": style, "arch": "dqn", "l_content": None, "l_style": None}
    return [{**base, "row": "npst_generated", **generated}, {**base, "row": "vanilla_content", **content},
            {**base, "row": "vanilla_style", **vstyle}]


def test_claim_checks_per_scenario_and_style():
    # catch fall: the generated paddle drifts left and wins more than the style net, but its L_content is
    # above the style net's (the catch DQN result at lr 0.01)
    rows = _rows("catch", "fall", {"mean_paddle": 13.6, "wins_pct": 30.0, "l_content": 66.4, "l_style": 17.6},
                 {"mean_paddle": 25.6, "wins_pct": 100.0, "l_style": 37.3},
                 {"mean_paddle": 6.8, "wins_pct": 0.0, "l_content": 34.8})
    (check,) = claim_checks("catch", rows)
    assert check["parts"]["behaviour"][0] and check["parts"]["task"][0] and check["parts"]["l_style"][0]
    assert not check["parts"]["l_content"][0] and not check["holds"]
    assert "mean paddle 13.6 vs content 25.6" in check["parts"]["behaviour"][1]
    # a paddle that drifts right is not the fall style
    rows[0]["mean_paddle"], rows[0]["l_content"] = 30.0, 20.0
    (check,) = claim_checks("catch", rows)
    assert not check["parts"]["behaviour"][0] and not check["holds"]
    # grid fall: lower (larger mean row) and a partial win where the style net has none
    rows = _rows("grid", "fall", {"mean_row": 9.97, "partial_wins_pct": 100.0, "l_content": 11.5, "l_style": 21.0},
                 {"mean_row": 8.0, "partial_wins_pct": 100.0, "l_style": 57.1},
                 {"mean_row": 14.5, "partial_wins_pct": 0.0, "l_content": 1088.0})
    (check,) = claim_checks("grid", rows)
    # the paper's four parts hold; the stricter ones fail on rows that lack what they need
    assert check["holds_paper"] and {"behaviour", "task", "l_content", "l_style"} <= set(check["parts"])
    assert not check["holds"] and not check["parts"]["l_content_after_style"][0]


def test_old_names_stay_importable_from_jobs():
    from npst_robot.app.reproduce import graph, report

    assert jobs.plan is graph.plan and jobs.topological_waves is graph.topological_waves
    assert jobs.marker_path is graph.marker_path and jobs.claim_checks is report.claim_checks
