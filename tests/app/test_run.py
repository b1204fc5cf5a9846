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
    assert "invalid choice" in capsys.readouterr().err


def test_cli_run_json(grid_nets, tmp_path, capsys):
    out = tmp_path / "cli-run"
    code = cli_main(["run", "--style", "fall", "--content-model", str(grid_nets["content"]),
                     "--style-model", str(grid_nets["fall"]), "--out", str(out), "--seed", "1", "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert JSON_KEYS <= set(doc) and doc["style"] == "fall" and doc["backend"] == "sim"
    assert doc["run_dir"] == str(out) and (out / "trace.csv").exists()


def test_missing_model_names_the_training_command(tmp_path, grid_nets):
    cfg = RunConfig(style="nervous", content_model=grid_nets["content"], style_model=tmp_path / "none.safetensors",
                    out=tmp_path / "run")
    with pytest.raises(RunError, match="no such checkpoint"):
        run(cfg)
