"""Every HIL check on the simulator, through the functions and the CLI."""

import dataclasses
import json
import math

import numpy as np
import pytest

from npst_robot.app.cli import hil as cli_hil
from npst_robot.app.cli.main import main as cli_main
from npst_robot.app.pipeline.hil import (
    check_canvas,
    check_connection,
    check_latency,
    check_tracking,
)
from npst_robot.control.rig import RigConfig
from npst_robot.drivers import load_arm_config, make_arm
from npst_robot.kinematics.canvas import Canvas, default_canvas_config_path
from npst_robot.kinematics.ik import ready_posture
from npst_robot.kinematics.model import ArmModel

READY_Q = ready_posture(
    ArmModel.from_config(), Canvas.from_config().centre, np.array(Canvas.from_config().ready_seed_rad)
).q


def sim_factory(**options):
    """An arm factory for RigConfig: a stepped sim arm, then ``setup(arm)``."""
    setup = options.pop("setup", None)

    def factory(cfg):
        arm = make_arm("sim", load_arm_config(), clock=options.pop("clock", "stepped"), **options)
        if setup is not None:
            setup(arm)
        return arm

    return factory


def run_cli(capsys, *argv):
    code = cli_main(["hil", *argv])
    out = capsys.readouterr().out
    return code, out


# ------------------------------------------------------------------ check


def test_check_passes_on_sim_and_never_enables():
    enabled = []
    cfg = RigConfig(arm_factory=sim_factory(setup=lambda arm: enabled.append(arm)))
    report = check_connection(cfg)
    assert report.passed
    names = [r["name"] for r in report.results]
    assert names == ["connect", "joint_names", "position_inside_limits", "driver_limits", "control_period"]
    assert not enabled[0].is_enabled and enabled[0].commands_received == 0
    joints = report.results[2]["joints"]
    assert [j["joint"] for j in joints][0] == "FrontalRightShoulder"


def test_check_fails_for_a_joint_outside_the_limits():
    q = np.zeros(6)
    q[3] = math.radians(120.0)  # the elbow's soft limit is 98.4 deg
    report = check_connection(RigConfig(arm_factory=sim_factory(initial_position_rad=q)))
    assert not report.passed
    failed = [r for r in report.results if not r["passed"]]
    assert failed[0]["name"] == "position_inside_limits"
    assert "FrontalRightElbow" in failed[0]["summary"]


def test_check_fails_when_the_link_is_down():
    report = check_connection(RigConfig(arm_factory=sim_factory(setup=lambda arm: arm.inject_connection_loss())))
    assert not report.passed
    assert report.results[0]["name"] == "connect" and "error" in report.results[0]


def test_check_cli_json_and_exit_status(capsys):
    code, out = run_cli(capsys, "check", "--backend", "sim", "--json")
    doc = json.loads(out)
    assert code == 0
    assert doc["check"] == "check" and doc["backend"] == "sim" and doc["passed"] is True
    assert all("passed" in r for r in doc["results"])


def test_human_output_is_one_line_per_result(capsys):
    code, out = run_cli(capsys, "check")
    lines = out.strip().splitlines()
    assert code == 0
    assert all(line.startswith(("PASS", "FAIL")) for line in lines)
    assert lines[-1] == "PASS  hil check on sim"


# ------------------------------------------------------------------ track


def test_track_passes_on_sim_for_every_joint():
    report = check_tracking(RigConfig())
    assert report.passed
    assert len(report.results) == 6
    for r in report.results:
        assert r["max_tracking_error_rad"] <= math.radians(3.0)
        assert r["final_error_rad"] < 1e-6
        assert r["latency_s"] == 0.0  # the stepped sim follows within the tick
        assert abs(r["step_rad"]) == pytest.approx(math.radians(3.0))


def test_track_fails_for_a_stuck_joint():
    report = check_tracking(RigConfig(arm_factory=sim_factory(setup=lambda arm: arm.inject_stuck_joint(2))))
    assert not report.passed
    # Joints 0 and 1 were tracked before the stuck one raised a following-error fault.
    assert [r["passed"] for r in report.results[:2]] == [True, True]
    assert "DriveFaultError" in report.results[-1]["cause"]
    assert report.results[-1]["ticks_before_abort"] > 0


def test_track_refuses_to_start_outside_the_margin():
    q = np.zeros(6)
    q[1] = math.radians(22.0)  # 0.4 deg under the SRS soft limit, inside the 5 deg margin
    report = check_tracking(RigConfig(arm_factory=sim_factory(initial_position_rad=q)))
    assert not report.passed
    assert "margin" in report.results[-1]["error"]


# ----------------------------------------------------------------- canvas


def test_canvas_walk_every_cell_on_sim():
    report = check_canvas(RigConfig())
    assert report.passed
    cells = [r for r in report.results if r["name"].startswith("cell_")]
    assert len(cells) == 256
    assert all(r["reached_cell"] == r["commanded_cell"] for r in cells)
    assert max(r["distance_m"] for r in cells) < 0.002
    assert report.results[-1]["missed_deadlines"] == 0


def test_canvas_corners_cli(capsys):
    code, out = run_cli(capsys, "canvas", "--corners", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["passed"]
    commanded = [tuple(r["commanded_cell"]) for r in doc["results"] if r["name"].startswith("cell_")]
    assert commanded == [(0, 0), (0, 15), (15, 15), (15, 0), (8, 8)]


def test_canvas_walk_reports_a_fault_with_the_ticks_done():
    def setup(arm):
        original = arm.send_position_direct
        count = {"n": 0}

        def send(q):
            count["n"] += 1
            if count["n"] == 300:  # after the ready move, inside the first cell move
                arm.inject_drive_fault(1)
            return original(q)

        arm.send_position_direct = send

    report = check_canvas(RigConfig(arm_factory=sim_factory(setup=setup)), corners=True)
    assert not report.passed
    last = report.results[-1]
    assert "DriveFaultError" in last["cause"]
    assert last["ticks_before_abort"] > 0


def test_canvas_fails_when_the_canvas_is_out_of_reach(tmp_path):
    src = tmp_path / "canvas.toml"
    src.write_text(default_canvas_config_path().read_text().replace("[0.40, -0.35, 0.20]", "[0.95, -0.35, 0.20]"))
    report = check_canvas(RigConfig(canvas_config=src), corners=True)
    assert not report.passed
    assert "IKFailure" in report.results[-1]["error"]


# ---------------------------------------------------------------- latency


def test_latency_runs_in_real_time_and_reports_the_design_keys(capsys, monkeypatch):
    # Start the sim arm on the canvas so the real-time run is only the timed ticks.
    from npst_robot.control import rig

    real_build = rig.build_arm

    def build_ready(cfg, realtime=None):
        return real_build(dataclasses.replace(cfg, options={"initial_position_rad": READY_Q}), realtime)

    monkeypatch.setattr("npst_robot.app.pipeline.hil.build_arm", build_ready)
    code, out = run_cli(capsys, "latency", "--ticks", "20", "--json")
    doc = json.loads(out)
    assert code == (0 if doc["passed"] else 1)
    for key in ("tick_compute_s_p50", "tick_compute_s_p99", "missed_deadlines", "ticks"):
        assert key in doc and key in doc["results"][0]
    assert doc["ticks"] >= 20
    assert 0 < doc["tick_compute_s_p50"] <= doc["tick_compute_s_p99"]
    assert doc["results"][0]["period_s"] == pytest.approx(0.02)


def test_latency_uses_the_realtime_sim_clock(monkeypatch):
    seen = []

    def fake_make_arm(name, config=None, *, realtime=None, **options):
        seen.append((name, realtime, options))
        raise RuntimeError("no arm today")

    monkeypatch.setattr("npst_robot.control.rig.make_arm", fake_make_arm)
    report = check_latency(RigConfig(realtime=False), ticks=1)
    assert seen == [("sim", True, {})]
    assert not report.passed and "no arm today" in report.results[0]["error"]
    assert make_arm("sim", realtime=True).clock == "realtime"


# ------------------------------------------------------------------ usage


def test_usage_errors_exit_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as info:  # a count out of range: the parser refuses it, with the bound
        cli_main(["hil", "latency", "--ticks", "0"])
    assert info.value.code == 2
    assert cli_main(["hil", "check", "--robot-config", str(tmp_path / "missing.toml")]) == 2
    assert cli_main(["hil", "track", "--step-deg", "90"]) == 2
    with pytest.raises(SystemExit) as info:
        cli_main(["hil", "check", "--backend", "nope"])
    assert info.value.code == 2


def _rig_from_argv(*argv) -> RigConfig:
    import argparse

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    cli_hil.register(sub)
    return cli_hil.config_from_args(parser.parse_args(["hil", "check", *argv]))


def test_backend_options_reach_the_driver():
    rig = _rig_from_argv("--backend", "yarp", "--remote", "/teoSim/rightArm", "--can-channel", "ignored")
    assert rig.backend == "yarp" and dict(rig.options) == {"remote": "/teoSim/rightArm"}
    rig = _rig_from_argv("--backend", "can", "--can-interface", "virtual", "--can-channel", "x")
    assert dict(rig.options) == {"interface": "virtual", "channel": "x"}
    assert _rig_from_argv("--sim-clock", "realtime").realtime is True
    assert _rig_from_argv("--realtime").realtime is True
    assert _rig_from_argv().realtime is False and dict(_rig_from_argv("--remote", "/x").options) == {}


def test_scripts_call_the_same_functions(capsys):
    assert cli_hil.main("check", ["--json"]) == 0
    assert json.loads(capsys.readouterr().out)["check"] == "check"


# -------------------------------------------------- other backends, same checks


def test_yarp_without_a_board_fails_cleanly(capsys):
    """No YARP bindings: exit 2 (a package this machine lacks) with the install hint; bindings but
    no such board: a FAIL line, exit 1. No traceback either way."""
    from npst_robot.drivers.errors import BackendUnavailableError
    from npst_robot.drivers.yarp.arm import import_yarp

    code, out = run_cli(capsys, "check", "--backend", "yarp", "--remote", "/npst-test/no-such-board", "--json")
    doc = json.loads(out)
    try:
        import_yarp()
    except BackendUnavailableError:
        assert code == 2 and doc["error"]["kind"] == "environment"
        assert "install_yarp.sh" in doc["error"]["message"]
        return
    assert code == 1 and doc["passed"] is False and doc["backend"] == "yarp"
    first = doc["results"][0]
    assert first["name"] in ("open", "connect") and "traceback" not in first
    assert "YARP" in first["error"] or "/npst-test/no-such-board" in first["error"]


def test_checks_over_the_can_stack_with_simulated_drives():
    simarm = pytest.importorskip("npst_robot.drivers.can.simarm")
    channel = "hil-test-can"
    cfg = RigConfig(backend="can", options={"interface": "virtual", "channel": channel, "sync": "per_command"})
    with simarm.SimulatedArmDrives(load_arm_config(), channel=channel, initial_position_rad=READY_Q):
        report = check_connection(cfg)
        assert report.passed, report.results
        report = check_canvas(cfg, corners=True)
        assert report.passed, report.results
        cells = [r for r in report.results if r["name"].startswith("cell_")]
        assert [tuple(r["reached_cell"]) for r in cells] == [(0, 0), (0, 15), (15, 15), (15, 0), (8, 8)]
