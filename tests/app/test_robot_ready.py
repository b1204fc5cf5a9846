"""A robot-ready run: nothing heavy once the arm is enabled, plain e-stop and
Ctrl-C causes, the clock each backend really ran on."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from npst_robot.app.pipeline.run import ESTOP_CAUSE, RunConfig, RunControl, run
from npst_robot.drivers import load_arm_config, make_arm

ROOT = Path(__file__).resolve().parents[2]

# A fresh interpreter (the test process has imported everything already): a
# sim arm that records ``sys.modules`` when it is enabled and again when it is
# disabled; the run in between is the control path.
_PROBE = textwrap.dedent("""
    import json, sys
    import torch
    torch.set_num_threads(1)
    from npst_robot.app.pipeline.run import RunConfig, run
    from npst_robot.drivers import load_arm_config
    from npst_robot.drivers.sim.arm import SimArm

    seen = {}

    class ProbeArm(SimArm):
        def _enable(self):
            super()._enable()
            seen["at_enable"] = set(sys.modules)

        def _disable(self):
            if "at_enable" in seen and "at_disable" not in seen:
                seen["at_disable"] = set(sys.modules)
            super()._disable()

    cfg = RunConfig(style="nervous", content_model=sys.argv[1], style_model=sys.argv[2], out=sys.argv[3],
                    max_steps=3, strength=0.3, arm_factory=lambda rig: ProbeArm(load_arm_config(), clock="stepped"))
    report = run(cfg)
    print(json.dumps({"status": report.status,
                      "imported": sorted(seen["at_disable"] - seen["at_enable"])}))
""")


def test_nothing_is_imported_while_the_arm_is_enabled(grid_nets, tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", _PROBE, str(grid_nets["content"]), str(grid_nets["nervous"]),
                           str(tmp_path / "run")], capture_output=True, text=True, env=env, timeout=240, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    assert doc["status"] == "complete"
    assert doc["imported"] == [], f"imported while the arm was enabled: {doc['imported'][:20]}"


def _cfg(grid_nets, tmp_path, holder, **kw):
    def factory(rig):
        holder["arm"] = make_arm("sim", load_arm_config(), clock="stepped")
        return holder["arm"]
    kw.setdefault("strength", 0.3)
    return RunConfig(style="nervous", content_model=grid_nets["content"], style_model=grid_nets["nervous"],
                     out=tmp_path / "run", arm_factory=factory, **kw)


def test_an_estop_mid_move_reports_the_estop_not_the_refused_command(grid_nets, tmp_path):
    holder, control = {}, RunControl()

    def on_start(env):
        # e-stop from "another thread" while the next move streams: the arm is
        # disabled under the streamer, whose next command is then refused.
        arm = env.arm
        original = arm._write_position
        calls = {"n": 0}

        def write(q):
            calls["n"] += 1
            if calls["n"] == 40:
                control.estop()
            return original(q)
        arm._write_position = write

    report = run(_cfg(grid_nets, tmp_path, holder, max_steps=30), control=control, on_start=on_start)
    assert report.status == "stopped"
    assert report.cause == ESTOP_CAUSE
    assert "not enabled" not in report.cause
    assert not holder["arm"].is_enabled


def test_ctrl_c_disables_the_arm_before_the_run_folder_is_written(grid_nets, tmp_path, monkeypatch):
    holder, order = {}, []
    import npst_robot.app.pipeline.run as run_mod

    real_write = run_mod.write_run_folder

    def write(*a, **kw):
        order.append(("write", holder["arm"].is_enabled))
        return real_write(*a, **kw)
    monkeypatch.setattr(run_mod, "write_run_folder", write)

    def on_step(event):
        if event["step"] == 2:
            assert holder["arm"].is_enabled
            raise KeyboardInterrupt

    report = run(_cfg(grid_nets, tmp_path, holder), on_step=on_step)
    assert report.status == "interrupted"
    assert order == [("write", False)]


def test_summary_reports_the_clock_the_arm_ran_on(grid_nets, tmp_path):
    holder = {}
    report = run(_cfg(grid_nets, tmp_path, holder, max_steps=2))
    assert report.summary["clock"] == "stepped" and report.summary["realtime"] is False
    saved = json.loads((report.run_dir / "summary.json").read_text())
    assert saved["clock"] == "stepped"

    def wall(rig):
        holder["arm"] = make_arm("sim", load_arm_config(), clock="realtime")
        return holder["arm"]
    cfg = RunConfig(style="nervous", content_model=grid_nets["content"], style_model=grid_nets["nervous"],
                    out=tmp_path / "run-wall", arm_factory=wall, max_steps=1, strength=0.3)
    report = run(cfg)
    assert report.summary["clock"] == "wall" and report.summary["realtime"] is True
