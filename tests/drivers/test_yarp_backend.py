"""YARP backend specifics: missing bindings, missing board, painting port, modes."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from npst_robot.drivers import BackendUnavailableError, ConnectionFailedError, make_arm


def test_missing_bindings_give_install_hint(monkeypatch, arm_config):
    monkeypatch.setitem(sys.modules, "yarp", None)  # import yarp -> ImportError
    arm = make_arm("yarp", arm_config)
    with pytest.raises(BackendUnavailableError, match="install_yarp.sh"):
        arm.connect()
    assert not arm.is_connected


def test_unknown_board_named_in_error(yarp_world, arm_config):
    arm = yarp_world.ns.call(make_arm, "yarp", arm_config, remote="/no/such/board")
    with pytest.raises(ConnectionFailedError, match="/no/such/board"):
        yarp_world.ns.call(arm.connect)


def _reader(port_name):
    import yarp

    port = yarp.BufferedPortBottle()
    assert port.open(port_name)
    return port


def test_publish_cell_reaches_painting_port(yarp_world, arm_config):
    ns = yarp_world.ns
    if not yarp_world.board_alive():
        yarp_world.start_board()
    screen = "/paintSquaresOnScreen/voxelOccupancyDetection/state:i"
    reader = ns.call(_reader, screen)
    arm = ns.call(make_arm, "yarp", arm_config)
    try:
        ns.call(arm.connect)
        assert ns.call(arm.publish_cell, 7, 12)
        got = None
        deadline = time.monotonic() + 5
        while got is None and time.monotonic() < deadline:
            b = ns.call(reader.read, False)
            if b is not None:
                got = (b.get(0).asInt32(), b.get(1).asInt32())
            else:
                time.sleep(0.02)
        assert got == (7, 12)
    finally:
        ns.call(arm.disconnect)
        ns.call(reader.close)


def test_publish_cell_without_screen_returns_false(yarp_world, arm_config):
    ns = yarp_world.ns
    if not yarp_world.board_alive():
        yarp_world.start_board()
    arm = ns.call(make_arm, "yarp", arm_config, paint_port="/no/screen:i")
    try:
        ns.call(arm.connect)
        assert ns.call(arm.publish_cell, 1, 2) is False
    finally:
        ns.call(arm.disconnect)


def _modes(n=6):
    import yarp

    p = yarp.Property()
    p.put("device", "remote_controlboard")
    p.put("remote", "/teo/rightArm")
    p.put("local", "/npst/test/modes")
    d = yarp.PolyDriver(p)
    try:
        deadline = time.monotonic() + 3.0
        while True:  # a fresh client knows the modes once its state stream arrived
            modes = yarp.IVector(n)
            ok = d.viewIControlMode().getControlModes(modes)
            values = [modes[i] for i in range(n)]
            if (ok and all(values)) or time.monotonic() > deadline:
                return values, int(yarp.VOCAB_CM_POSITION_DIRECT), int(yarp.VOCAB_CM_POSITION)
            time.sleep(0.02)
    finally:
        d.close()


def test_enable_sets_position_direct_and_disable_position(yarp_world, arm_config):
    ns = yarp_world.ns
    if not yarp_world.board_alive():
        yarp_world.start_board()
    arm = ns.call(make_arm, "yarp", arm_config)
    try:
        ns.call(arm.connect)
        ns.call(arm.enable)
        modes, posd, pos = ns.call(_modes)
        assert modes == [posd] * 6
        q = ns.call(arm.read).position_rad
        sent = ns.call(arm.send_position_direct, q + np.radians(0.5))
        time.sleep(0.2)
        np.testing.assert_allclose(ns.call(arm.read).position_rad, sent, atol=1e-6)
        ns.call(arm.disable)
        modes, posd, pos = ns.call(_modes)
        assert modes == [pos] * 6
    finally:
        ns.call(arm.disconnect)


def _cli_on_yarp(yarp_world, *args):
    import os
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    env = dict(yarp_world.env)
    env.pop("YARP_QUIET", None)  # the backend itself must keep YARP's log off stdout
    env["PYTHONPATH"] = os.pathsep.join([str(root), env.get("PYTHONPATH", "")])
    argv = [sys.executable, "-m", "npst_robot.app.cli.main", *args]
    return yarp_world.ns.call(subprocess.run, argv, env=env, capture_output=True, text=True, timeout=300, cwd=root)


def test_json_stdout_is_one_document_on_yarp(yarp_world):
    """YARP's own [INFO] lines (port activity) must not reach stdout under --json."""
    import json

    proc = _cli_on_yarp(yarp_world, "hil", "check", "--backend", "yarp", "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(proc.stdout)  # the whole stdout, nothing around it
    assert doc["backend"] == "yarp" and doc["passed"] is True
    assert "[INFO]" not in proc.stdout


# Faster moves than config/motion.toml's (3x its Cartesian speed limit; still inside the
# drives' velocity limits, which every command is checked against), so that the episode
# takes less wall-clock time. The other settings are the shipped file's.
FASTER = {"max_velocity_m_s = 0.10": "max_velocity_m_s = 0.30",
          "max_acceleration_m_s2 = 0.50": "max_acceleration_m_s2 = 3.0",
          "max_jerk_m_s3 = 5.0": "max_jerk_m_s3 = 60.0",
          "velocity_fraction = 0.3": "velocity_fraction = 0.8",
          "max_acceleration_rad_s2 = 1.0": "max_acceleration_rad_s2 = 4.0",
          "max_jerk_rad_s3 = 5.0": "max_jerk_rad_s3 = 40.0"}


def _faster_motion(path):
    from npst_robot.kinematics.moves import default_motion_config_path

    text = default_motion_config_path().read_text()
    for old, new in FASTER.items():
        assert text.count(old) == 1, f"config/motion.toml no longer has {old!r}"
        text = text.replace(old, new)
    path.write_text(text)
    return path


def test_run_json_on_yarp_is_one_document_with_the_wall_clock(yarp_world, tmp_path):
    """A whole ``run`` episode on the board: stdout is the one JSON document."""
    import json

    motion = _faster_motion(tmp_path / "motion.toml")
    proc = _cli_on_yarp(yarp_world, "run", "--style", "nervous", "--backend", "yarp", "--shipped",
                        "--motion-config", str(motion), "--out", str(tmp_path / "run"), "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(proc.stdout)
    assert doc["backend"] == "yarp" and doc["clock"] == "wall" and doc["realtime"] is True
    assert doc["steps"] > 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["clock"] == "wall" and summary["steps"] == doc["steps"]


def test_run_json_error_on_a_missing_board_is_one_document(yarp_world, tmp_path):
    import json

    proc = _cli_on_yarp(yarp_world, "run", "--style", "nervous", "--backend", "yarp", "--shipped",
                        "--remote", "/npst-test/no-such-board", "--out", str(tmp_path / "run"), "--json")
    assert proc.returncode == 1
    doc = json.loads(proc.stdout)
    assert "/npst-test/no-such-board" in doc["error"]["message"]
