"""``run(cfg)`` and ``npst-robot run`` on the stepped simulator with real NPST."""

import csv
import json

import pytest

from npst_robot.app.cli.main import main as cli_main
from npst_robot.app.pipeline.run import RunConfig, RunError, run
from npst_robot.drivers import BACKENDS, load_arm_config, make_arm
from npst_robot.envs import STYLES
from npst_robot.policies.qnets import ARCHITECTURES

JSON_KEYS = {"scenario", "style", "arch", "backend", "steps", "win", "partial_win", "nervous_moves",
             "l_content_mean", "l_style_mean", "run_dir"}
FILES = ("config.json", "summary.json", "trace.csv", "joints.csv", "canvas.png", "heatmap.png", "losses.png")


def cfg_for(grid_nets, tmp_path, **kw):
    style = kw.pop("style", "nervous")
    kw.setdefault("strength", 0.3)  # by hand: the rule's search on these random nets is tested on its own
    return RunConfig(style=style, content_model=grid_nets["content"], style_model=grid_nets.get(style),
                     out=tmp_path / "run", **kw)


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def spy_arm(holder, **options):
    def factory(cfg):
        holder["arm"] = make_arm("sim", load_arm_config(), clock="stepped", **options)
        return holder["arm"]
    return factory


def test_a_full_run_writes_the_run_folder(grid_nets, tmp_path):
    holder = {}
    report = run(cfg_for(grid_nets, tmp_path, arm_factory=spy_arm(holder)))
    s = report.summary
    assert report.status == "complete" and s["cause"] is None
    assert JSON_KEYS <= set(s)
    for name in FILES:
        assert (report.run_dir / name).stat().st_size > 0, name
    trace = rows(report.run_dir / "trace.csv")
    assert len(trace) == s["steps"] > 0
    # the reached cell of each step is where the next step starts
    for a, b in zip(trace, trace[1:]):
        assert (a["reached_row"], a["reached_col"]) == (b["row"], b["col"])
    joints = rows(report.run_dir / "joints.csv")
    assert len(joints) == sum(int(r["move_ticks"]) for r in trace) + sum(1 for j in joints if j["step"] == "0")
    config = json.loads((report.run_dir / "config.json").read_text())
    assert config["style"] == "nervous" and config["npst"]["lr"] > 0
    assert s["l_content_mean"] >= 0 and s["l_style_mean"] > 0
    assert not holder["arm"].is_connected


def test_a_backend_failure_ends_the_run_with_the_cause_and_a_partial_folder(grid_nets, tmp_path):
    holder = {}

    def on_step(event):
        if event["step"] == 4:
            holder["arm"].inject_connection_loss()

    report = run(cfg_for(grid_nets, tmp_path, arm_factory=spy_arm(holder)), on_step=on_step)
    assert report.status == "failed"
    assert "ConnectionLostError" in report.cause and "step 5" in report.cause
    assert len(rows(report.run_dir / "trace.csv")) == 4 == report.summary["steps"]
    assert json.loads((report.run_dir / "summary.json").read_text())["status"] == "failed"
    assert not holder["arm"].is_enabled


def test_ctrl_c_stops_the_arm_and_keeps_the_steps(grid_nets, tmp_path):
    holder = {}

    def on_step(event):
        if event["step"] == 3:
            raise KeyboardInterrupt

    report = run(cfg_for(grid_nets, tmp_path, arm_factory=spy_arm(holder)), on_step=on_step)
    assert report.status == "interrupted"
    assert len(rows(report.run_dir / "trace.csv")) == 3
    assert (report.run_dir / "canvas.png").exists()
    assert not holder["arm"].is_connected


def test_an_occupied_run_folder_is_refused(grid_nets, tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "trace.csv").write_text("keep me")
    with pytest.raises(FileExistsError):
        run(cfg_for(grid_nets, tmp_path))
    assert (tmp_path / "run" / "trace.csv").read_text() == "keep me"


@pytest.mark.parametrize("field,value,valid", [("style", "wobbly", STYLES), ("arch", "mlp", ARCHITECTURES),
                                               ("backend", "ros", tuple(BACKENDS))])
def test_unknown_choices_are_refused_with_the_valid_ones(grid_nets, tmp_path, field, value, valid):
    with pytest.raises(RunError) as exc:
        run(cfg_for(grid_nets, tmp_path, **{field: value}))
    assert all(v in str(exc.value) for v in valid)


@pytest.mark.parametrize("flag,value", [("--style", "wobbly"), ("--arch", "mlp"), ("--backend", "ros")])
def test_cli_refuses_unknown_choices_with_exit_2(flag, value, capsys):
    argv = ["run", "--style", "nervous", flag, value]
    with pytest.raises(SystemExit) as exc:
        cli_main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert ("invalid choice" in err) if flag != "--style" else ("unknown style 'wobbly'" in err and "styles new" in err)


def test_cli_run_json(grid_nets, tmp_path, capsys):
    out = tmp_path / "cli-run"
    code = cli_main(["run", "--style", "fall", "--content-model", str(grid_nets["content"]),
                     "--style-model", str(grid_nets["fall"]), "--out", str(out), "--seed", "1", "--json",
                     "--strength", "0.3"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert JSON_KEYS <= set(doc) and doc["style"] == "fall" and doc["backend"] == "sim"
    assert doc["run_dir"] == str(out) and (out / "trace.csv").exists()


def test_missing_model_names_the_training_command(tmp_path, grid_nets):
    cfg = RunConfig(style="nervous", content_model=grid_nets["content"], style_model=tmp_path / "none.safetensors",
                    out=tmp_path / "run")
    with pytest.raises(RunError, match="no such checkpoint"):
        run(cfg)


def test_the_strength_rule_chooses_once_and_the_run_says_which_and_why(grid_nets, tmp_path, tiny_preset,
                                                                      monkeypatch):
    """Without --strength the rule searches the pair (progress reported), stores the choice, and the
    summary, config.json and --json say which strength and why; a second run reuses it."""
    import npst_robot.policies.strength as strength

    monkeypatch.setattr(strength, "cache_folders", lambda scenario: [tmp_path / "shipped", tmp_path / "cache"])
    ticks = []
    cfg = RunConfig(style="nervous", content_model=grid_nets["content"], style_model=grid_nets["nervous"],
                    out=tmp_path / "run", preset=str(tiny_preset), max_steps=3)
    report = run(cfg, on_strength=lambda d, t, v: ticks.append((d, t, v)))
    s = report.summary["strength"]
    assert [t[:2] for t in ticks] == [(1, 2), (2, 2)] and s["source"] == "rule" and s["knob"] == "content_ratio"
    assert s["value"] in (0.2, 0.3) and s["reason"] and s["target"] == 0.8
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["strength"]["frontier"] and config["npst"]["content_ratio"] == s["value"]
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["strength"] == s
    assert set(report.summary["content_run"]) >= {"nervous_moves", "mean_row", "partial_win"}
    ticks.clear()
    again = run(RunConfig(style="nervous", content_model=grid_nets["content"], style_model=grid_nets["nervous"],
                          out=tmp_path / "run2", preset=str(tiny_preset), max_steps=3),
                on_strength=lambda d, t, v: ticks.append(d))
    assert ticks == [] and again.summary["strength"] == s
    manual = run(RunConfig(style="nervous", content_model=grid_nets["content"], style_model=grid_nets["nervous"],
                           out=tmp_path / "run3", preset=str(tiny_preset), max_steps=3, strength=0.15))
    assert manual.summary["strength"]["source"] == "manual" and manual.summary["strength"]["value"] == 0.15


@pytest.mark.parametrize("flags, message", [
    (["--strength", "0"], "--strength must be in (0, 1]"),
    (["--keep-task", "1.5"], "--keep-task must be in [0, 1]"),
    (["--strength", "0.2", "--keep-task", "0.5"], "exclude each other"),
    (["--strength", "0.2", "--preset", "paper-literal"], "has no strength"),
])
def test_bad_strength_flags_are_bad_usage(grid_nets, tmp_path, capsys, flags, message):
    code = cli_main(["run", "--style", "nervous", "--content-model", str(grid_nets["content"]),
                     "--style-model", str(grid_nets["nervous"]), "--out", str(tmp_path / "r"), *flags])
    err = capsys.readouterr().err
    assert code == 2 and message in err and not (tmp_path / "r").exists()


def test_a_backend_that_cannot_connect_leaves_no_run_folder(grid_nets, tmp_path):
    """The rig fails to connect: the error propagates and no orphan folder (config.json only) stays behind."""
    class Unreachable(type(make_arm("sim", load_arm_config(), clock="stepped"))):
        def _connect(self):
            raise ConnectionError("no robot at this address")

    cfg = cfg_for(grid_nets, tmp_path, arm_factory=lambda rig: Unreachable(load_arm_config(), clock="stepped"))
    with pytest.raises(Exception, match="no robot"):
        run(cfg)
    assert not (tmp_path / "run").exists()
    # a folder that held files before is never touched (claim_run_dir refuses it anyway)
