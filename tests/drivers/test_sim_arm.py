"""Sim backend specifics: clocks, faults recovery, noise."""

from __future__ import annotations

import numpy as np
import pytest

from npst_robot.drivers import ConnectionFailedError, DriveFaultError, make_arm


def test_stepped_clock_is_deterministic():
    runs = []
    for _ in range(2):
        arm = make_arm("sim", clock="stepped", seed=3)
        with arm:
            arm.enable()
            arm.inject_encoder_noise(1e-3)
            out = [arm.send_position_direct(np.full(6, 0.5)) for _ in range(10)]
            runs.append((np.array(out), arm.read().position_rad, arm.sim_time_s))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == pytest.approx(10 * 0.02)


def test_sim_speed_below_guard_limit_lags():
    arm = make_arm("sim", clock="stepped", max_velocity_scale=0.5)
    with arm:
        arm.enable()
        sent = arm.send_position_direct(np.full(6, 1.0))
        moved = arm.true_position_rad
        np.testing.assert_allclose(moved, sent / 2)


def test_small_noise_is_only_noise():
    arm = make_arm("sim", clock="stepped", seed=1)
    with arm:
        arm.enable()
        arm.inject_encoder_noise(1e-3)
        reads = np.array([arm.read().position_rad for _ in range(50)])
        assert 2e-4 < reads.std() < 3e-3
        assert arm.is_enabled


def test_drive_fault_recovers_after_clear_and_enable():
    arm = make_arm("sim", clock="stepped")
    with arm:
        arm.enable()
        arm.inject_drive_fault("AxialRightWrist", 0x7300, "resolver")
        with pytest.raises(DriveFaultError, match="AxialRightWrist.*0x7300"):
            arm.send_position_direct(np.zeros(6))
        with pytest.raises(DriveFaultError):
            arm.enable()
        arm.clear_faults()
        arm.enable()
        arm.send_position_direct(np.full(6, 0.01))
        assert arm.is_enabled


def test_connection_loss_blocks_reconnect_until_cleared():
    arm = make_arm("sim", clock="stepped")
    arm.connect()
    arm.inject_connection_loss()
    arm.disconnect()
    with pytest.raises(ConnectionFailedError):
        arm.connect()
    arm.clear_faults()
    arm.connect()
    assert arm.is_connected
    arm.disconnect()


def test_unknown_clock_and_joint():
    with pytest.raises(ValueError, match="stepped"):
        make_arm("sim", clock="fast")
    arm = make_arm("sim")
    with pytest.raises(ValueError, match="unknown joint"):
        arm.inject_stuck_joint("Elbow")
