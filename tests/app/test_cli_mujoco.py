"""``npst-robot mujoco export|view`` and ``run --backend mujoco`` (the physics' own canvas read-out)."""

import json

import pytest

pytest.importorskip("mujoco", reason='mujoco is not installed (pip install -e ".[mujoco]")')

from npst_robot.app.cli.main import main as cli_main  # noqa: E402
from npst_robot.app.pipeline.run import RunConfig, run  # noqa: E402
from npst_robot.drivers import load_arm_config, make_arm  # noqa: E402
from npst_robot.paths import config_dir  # noqa: E402


def test_export_writes_a_model_mujoco_loads_and_never_overwrites(tmp_path, capsys):
    import mujoco

    out = tmp_path / "teo.xml"
    assert cli_main(["mujoco", "export", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["cells_checked"] == 256 and out.stat().st_size == doc["bytes"]
    model = mujoco.MjModel.from_xml_path(str(out))
    assert (model.nq, model.nu) == (6, 6)
    before = out.read_bytes()
    assert cli_main(["mujoco", "export", str(out)]) == 2
    assert "already exists; pass --overwrite" in capsys.readouterr().err and out.read_bytes() == before
    assert cli_main(["mujoco", "export", str(out), "--overwrite"]) == 0


def test_a_canvas_out_of_reach_names_its_cells_and_writes_nothing(tmp_path, capsys):
    text = (config_dir() / "canvas.toml").read_text().replace("centre_m = [0.40, -0.35, 0.20]",
                                                               "centre_m = [0.90, -0.35, 0.20]")
    assert "0.90" in text
    canvas = tmp_path / "high.toml"
    canvas.write_text(text)
    out = tmp_path / "teo.xml"
    assert cli_main(["mujoco", "export", str(out), "--canvas-config", str(canvas)]) == 1
    err = capsys.readouterr().err
    assert "high.toml" in err and "canvas cells are out of the arm's reach: (0, " in err
    assert not out.exists()


def test_view_without_a_display_says_what_to_do(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert cli_main(["mujoco", "view"]) == 2
    assert "needs a display" in capsys.readouterr().err


def test_a_run_on_the_physics_reads_the_canvas_from_the_brush(grid_nets, tmp_path):
    report = run(RunConfig(style="nervous", content_model=grid_nets["content"], style_model=grid_nets["nervous"],
                           backend="mujoco", strength=0.3, out=tmp_path / "run"))
    s = report.summary
    assert report.status == "complete" and s["backend"] == "mujoco"
    readout = s["canvas_readout"]
    assert readout["cells"] >= 1 and readout["not_reached"] == [] and readout["not_painted"] == []
    assert 0 < s["tracking"]["tool_error_m_max"] < 0.005
    trace = (report.run_dir / "trace.csv").read_text().splitlines()
    assert trace[0].endswith("tool_error_m,joint_error_max_rad")


def test_an_instability_mid_run_ends_it_as_failed_with_the_cause(grid_nets, tmp_path):
    holder = {}

    def factory(cfg):
        holder["arm"] = make_arm("mujoco", load_arm_config(), clock="stepped")
        return holder["arm"]

    def on_step(event):
        if event["step"] == 2:
            holder["arm"].inject_instability(1)

    report = run(RunConfig(style="nervous", content_model=grid_nets["content"], style_model=grid_nets["nervous"],
                           strength=0.3, out=tmp_path / "run", arm_factory=factory), on_step=on_step)
    assert report.status == "failed" and "physics instability" in report.cause
    assert report.summary["steps"] == 2 and not holder["arm"].is_enabled


def test_a_picture_of_the_arm_needs_an_offscreen_gl_and_says_so_without_one(grid_nets, tmp_path, monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    report = run(RunConfig(style="nervous", content_model=grid_nets["content"], style_model=grid_nets["nervous"],
                           backend="mujoco", strength=0.3, out=tmp_path / "run", max_steps=3))
    assert report.summary["picture"] is None and "MUJOCO_GL=egl" in report.summary["picture_skipped"]
    assert not (report.run_dir / "arm.png").exists()


def test_with_egl_the_run_folder_has_a_picture_of_the_arm(grid_nets, tmp_path):
    import os
    import subprocess
    import sys

    out = tmp_path / "run"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run([sys.executable, "-m", "npst_robot.app.cli.main", "run", "--style", "nervous",
                           "--backend", "mujoco", "--content-model", str(grid_nets["content"]),
                           "--style-model", str(grid_nets["nervous"]), "--strength", "0.3",
                           "--out", str(out), "--json"], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    if summary["picture"] is None:
        pytest.skip(f"no offscreen GL here: {summary.get('picture_skipped')}")
    png = (out / "arm.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


def test_record_then_replay_on_the_physics(tmp_path, monkeypatch, capsys):
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO("ssd\nq\n"))
    assert cli_main(["record", "--scenario", "grid", "--behaviour", "fall", "--backend", "mujoco",
                     "--out", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["steps"] == 3
    assert cli_main(["replay", doc["path"], "--backend", "mujoco", "--json"]) == 0
    replayed = json.loads(capsys.readouterr().out)
    assert replayed["all_match"] and replayed["reached_cells"] == [[9, 0], [10, 0], [10, 1]]


def test_run_json_carries_the_physics_readout_and_tracking(grid_nets, tmp_path, capsys):
    assert cli_main(["run", "--style", "nervous", "--backend", "mujoco", "--content-model", str(grid_nets["content"]),
                     "--style-model", str(grid_nets["nervous"]), "--strength", "0.3", "--out", str(tmp_path / "r"),
                     "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["backend"] == "mujoco" and doc["canvas_readout"]["cells"] >= 1
    assert doc["tracking"]["tool_error_m_max"] > 0 and "picture" in doc
