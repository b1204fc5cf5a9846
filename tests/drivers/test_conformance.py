"""One conformance suite, run against every backend (see conftest.py)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from npst_robot.drivers import NotConnectedError, NotEnabledError, UnsafeCommandError
from npst_robot.drivers.can.config import LOST_SYNCS


# Faults each backend can inject (built in conftest.build_harness).
FAULTS = {
    "sim": ["connection_loss", "drive_fault", "stuck_joint", "encoder_fault"],
    "can": ["drive_fault", "heartbeat_lost"],
    "can-rt": ["drive_fault", "heartbeat_lost", "feedback_lost", "drives_gone"],
    "mujoco": ["connection_loss", "drive_fault", "stuck_joint", "instability"],
    "mujoco-rt": ["connection_loss", "drive_fault", "stuck_joint", "instability"],
    "yarp": ["board_killed", "board_frozen"],
}


def _pace(h, t_next: float) -> float:
    """Keep a real-time loop at the control period; return the next deadline."""
    if h.realtime:
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        return max(t_next, time.monotonic()) + h.arm.control_period_s
    return t_next


def test_names_and_limits_before_connecting(harness, arm_config):
    arm = harness.arm
    assert not arm.is_connected and not arm.is_enabled
    assert tuple(arm.joint_names) == tuple(arm_config.joint_names)
    assert arm.limits.lower_rad.shape == (6,)
    np.testing.assert_allclose(arm.limits.lower_rad, arm_config.limits.lower_rad)
    np.testing.assert_allclose(arm.limits.upper_rad, arm_config.limits.upper_rad)
    assert arm.control_period_s == pytest.approx(0.02)
    with pytest.raises(NotConnectedError):
        arm.read()
    with pytest.raises(NotConnectedError):
        arm.send_position_direct(np.zeros(6))


def test_connect_read_and_limits(harness, arm_config):
    arm = harness.arm
    arm.connect()
    arm.connect()  # idempotent
    assert arm.is_connected and not arm.is_enabled
    state = arm.read()
    assert state.position_rad.shape == (6,) and state.velocity_rad_s.shape == (6,)
    assert np.all(np.isfinite(state.position_rad)) and np.isfinite(state.timestamp_s)
    np.testing.assert_allclose(state.position_rad, harness.truth(), atol=1e-4)
    # effective limits are the configured ones or tighter
    assert np.all(arm.limits.lower_rad >= arm_config.limits.lower_rad - 1e-12)
    assert np.all(arm.limits.upper_rad <= arm_config.limits.upper_rad + 1e-12)
    with pytest.raises(NotEnabledError):
        arm.send_position_direct(state.position_rad)


def test_stream_trajectory_tracks(harness):
    arm = harness.arm
    arm.connect()
    arm.enable()
    q0 = arm.read().position_rad
    amp = np.array([0.10, -0.08, 0.06, 0.10, -0.05, 0.07])
    n = 50
    t_next = time.monotonic()
    errors = []
    sent = None
    for k in range(1, n + 1):
        target = q0 + amp * np.sin(2 * np.pi * k / n)
        sent = arm.send_position_direct(target)
        np.testing.assert_allclose(sent, target, atol=1e-12)  # feasible: not clamped
        t_next = _pace(harness, t_next)
        errors.append(np.max(np.abs(arm.read().position_rad - sent)))
    assert arm.guard.clamp_count == 0
    assert max(errors) <= harness.tracking_tol_rad, f"tracking error {max(errors):.5f} rad"
    for _ in range(10):
        harness.advance()
    np.testing.assert_allclose(harness.truth(), sent, atol=harness.settle_tol_rad)
    np.testing.assert_allclose(arm.read().position_rad, sent, atol=harness.settle_tol_rad)


def test_far_target_is_velocity_limited_on_the_arm(harness):
    arm = harness.arm
    arm.connect()
    arm.enable()
    q0 = arm.read().position_rad
    step = arm.guard.max_step_rad
    far = arm.limits.upper_rad  # up to ~2 rad away
    sent = arm.send_position_direct(far)
    np.testing.assert_allclose(np.abs(sent - q0), np.minimum(step, np.abs(far - q0)), atol=1e-4)
    for _ in range(3):
        harness.advance()
    moved = np.abs(harness.truth() - q0)
    assert np.all(moved <= step + harness.overshoot_tol_rad)
    with pytest.raises(UnsafeCommandError):
        arm.send_position_direct([np.nan] * 6)


def test_stop_holds_position(harness):
    arm = harness.arm
    arm.connect()
    arm.enable()
    q0 = arm.read().position_rad
    t_next = time.monotonic()
    for k in range(5):
        arm.send_position_direct(q0 + 0.2)
        t_next = _pace(harness, t_next)
    arm.stop()
    assert arm.is_enabled
    # the stop command (hold at the measured position) may reach a networked
    # board a period late: let it land, then the arm must not move any more
    for _ in range(3):
        harness.advance()
    held = harness.truth()
    for _ in range(5):
        harness.advance()
    np.testing.assert_allclose(harness.truth(), held, atol=1e-3)
    # after stop the next command is limited relative to the measured position
    sent = arm.send_position_direct(q0 + 1.0)
    assert np.all(np.abs(sent - arm.read().position_rad) <= arm.guard.max_step_rad + 2e-3)


def test_context_manager_disconnects_on_error(harness):
    arm = harness.arm
    with pytest.raises(RuntimeError, match="boom"):
        with arm:
            assert arm.is_connected
            arm.enable()
            arm.send_position_direct(arm.read().position_rad + 0.01)
            raise RuntimeError("boom")
    assert not arm.is_connected and not arm.is_enabled
    with pytest.raises(NotConnectedError):
        arm.read()
    # and it can connect again
    with arm:
        assert arm.read().position_rad.shape == (6,)
    assert not arm.is_connected


def test_disable_keeps_reading(harness):
    arm = harness.arm
    arm.connect()
    arm.enable()
    arm.disable()
    assert arm.is_connected and not arm.is_enabled
    assert arm.read().position_rad.shape == (6,)
    with pytest.raises(NotEnabledError):
        arm.send_position_direct(arm.read().position_rad)
    arm.enable()
    arm.send_position_direct(arm.read().position_rad)
    arm.disconnect()
    arm.disconnect()  # idempotent
    assert not arm.is_connected


@pytest.mark.parametrize(
    "backend,fault", [(b, f) for b, fs in FAULTS.items() for f in fs], ids=lambda v: v)
def test_fault_stops_motion_and_names_cause(harness_factory, backend, fault, record_property):
    # Lost feedback is judged with the real drives' tolerance, so that its documented
    # bound is the one checked; elsewhere the harness tolerates late simulated drives.
    lost_feedback = backend == "can-rt" and fault in ("feedback_lost", "drives_gone")
    h = harness_factory(backend, LOST_SYNCS if lost_feedback else None)
    spec = h.faults[fault]
    arm = h.arm
    arm.connect()
    arm.enable()
    q0 = arm.read().position_rad
    direction = np.where(q0 + 0.5 < arm.limits.upper_rad, 1.0, -1.0)
    t_next = time.monotonic()
    for _ in range(3):
        arm.send_position_direct(q0 + direction * 0.5)
        t_next = _pace(h, t_next)
    spec.inject()
    t_fault = time.monotonic()
    err = None
    deadline = time.monotonic() + 5.0
    for _ in range(500):
        try:
            if spec.needs_motion:
                arm.send_position_direct(q0 + direction * 0.5)
                t_next = _pace(h, t_next)
            else:
                arm.read()
                h.advance()
        except spec.error as caught:
            err = caught
            break
        assert time.monotonic() < deadline, "fault never reported"
    assert err is not None, f"{fault} was never reported"
    detected_s = time.monotonic() - t_fault
    period = arm.control_period_s
    record_property("detected_s", detected_s)
    print(f"\n{backend}/{fault}: detected {detected_s * 1e3:.1f} ms after the fault "
          f"({detected_s / period:.2f} control periods)")
    if spec.bound_s is not None and h.realtime:
        # The loop above reads once a period: allow two more for it and for scheduling.
        assert detected_s <= spec.bound_s + 2 * period, (
            f"{fault} detected after {detected_s:.3f} s, documented bound {spec.bound_s:.3f} s")
    for word in spec.words:
        assert word in str(err), f"{word!r} not in {err}"
    assert not arm.is_enabled
    assert arm.last_fault is err
    with pytest.raises(NotEnabledError, match="last fault"):
        arm.send_position_direct(q0)
    if spec.truth_after:
        at_error = h.truth()
        for _ in range(5):
            h.advance()
        moved = np.abs(h.truth() - at_error)
        assert np.all(moved <= arm.guard.max_step_rad + 2e-4), f"kept moving: {moved}"
    arm.disconnect()
    assert not arm.is_connected
    if spec.restore is not None:
        spec.restore()
