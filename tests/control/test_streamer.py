"""The Cartesian streamer on the simulated arm (stepped clock: deterministic)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from npst_robot.drivers import make_arm
from npst_robot.drivers.errors import ConnectionLostError, DriveFaultError
from npst_robot.kinematics.canvas import Canvas
from npst_robot.kinematics.model import ArmModel
from npst_robot.kinematics.moves import load_motion_config
from npst_robot.control.streamer import CartesianStreamer, IKFailure, MoveAborted, TickClock, TimingStats

MODEL = ArmModel.from_config()
CANVAS = Canvas.from_config()
MOTION = load_motion_config(realtime=False)


def make_streamer(**sim_options):
    arm = make_arm("sim", clock="stepped", **sim_options)
    arm.connect()
    arm.enable()
    streamer = CartesianStreamer(arm, MODEL, CANVAS, MOTION)
    streamer.go_ready()
    return arm, streamer


@pytest.fixture(scope="module")
def ready():
    arm, streamer = make_streamer()
    yield arm, streamer
    arm.disconnect()


def tcp_path(result):
    return np.array([MODEL.tcp_position(q) for q in result.arrays()["q_measured_rad"]])


def distance_to_line(points, a, b):
    u = (b - a) / np.linalg.norm(b - a)
    rel = points - a
    return np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)


def test_go_ready_reaches_the_canvas_centre_inside_the_margin(ready):
    arm, streamer = ready
    q = arm.read().position_rad
    assert MODEL.within_limits(q, np.radians(10.0))


def test_move_is_a_straight_line_within_a_few_mm(ready):
    arm, streamer = ready
    a = streamer.move_to_cell((2, 2)).reached_point_m
    result = streamer.move_to_cell((13, 11))
    b = CANVAS.cell_centre((13, 11))
    assert result.success
    measured = tcp_path(result)
    assert np.max(distance_to_line(measured, a, b)) < 0.002
    assert np.max(distance_to_line(np.asarray(result.points_m), a, b)) < 1e-9
    assert result.ik_failures == 0
    assert result.guard_clamped_ticks == 0


def test_velocities_never_exceed_the_limits(ready):
    arm, streamer = ready
    streamer.move_to_cell((0, 15))
    result = streamer.move_to_cell((15, 0))
    logs = result.arrays()
    # Cartesian speed of the commanded points.
    v = np.linalg.norm(np.diff(logs["points_m"], axis=0), axis=1) / MOTION.period_s
    assert v.max() <= MOTION.cartesian.max_velocity_m_s * (1 + 1e-6)
    # Joint speeds of the commands sent and of the measured joints.
    qdot = np.abs(np.diff(logs["q_sent_rad"], axis=0)) / MOTION.period_s
    assert np.all(qdot <= MODEL.max_velocity_rad_s + 1e-9)
    qdot_meas = np.abs(np.diff(logs["q_measured_rad"], axis=0)) / MOTION.period_s
    assert np.all(qdot_meas <= MODEL.max_velocity_rad_s + 1e-9)
    assert np.all([MODEL.within_limits(q, MODEL.config.limit_margin_rad) for q in logs["q_sent_rad"]])


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.tuples(st.integers(0, 15), st.integers(0, 15)))
def test_reached_cell_equals_commanded_cell(ready, cell):
    arm, streamer = ready
    result = streamer.move_to_cell(cell)
    assert result.reached_cell == cell
    assert result.reached.distance_m < 0.002
    assert result.ticks == len(result.compute_s) == len(result.q_sent_rad)
    assert all(MODEL.within_limits(q, MODEL.config.limit_margin_rad) for q in result.q_sent_rad)


def test_timing_stats_are_reported(ready):
    arm, streamer = ready
    result = streamer.move_to_cell((4, 4))
    t = result.timing
    assert t.ticks == result.ticks
    assert 0 < t.compute_s_p50 <= t.compute_s_p99 <= t.compute_s_max
    assert t.missed_deadlines == 0  # accelerated mode never misses
    assert TimingStats.from_samples([]).ticks == 0


def test_drive_fault_mid_move_stops_and_returns_the_partial_log():
    arm, streamer = make_streamer()
    streamer.move_to_cell((0, 0))
    original = arm.send_position_direct
    calls = {"n": 0}

    def failing_send(q):
        calls["n"] += 1
        if calls["n"] == 10:
            arm.inject_drive_fault(2)
        return original(q)

    arm.send_position_direct = failing_send
    with pytest.raises(MoveAborted) as info:
        streamer.move_to_cell((15, 15))
    err = info.value
    assert isinstance(err.cause, DriveFaultError)
    assert err.partial.ticks == 9  # ticks 1..9 completed, the 10th command raised
    assert len(err.partial.q_sent_rad) == 9 and len(err.partial.compute_s) == 9
    assert err.partial.commanded_cell == (15, 15)
    assert err.partial.q_final_rad is None and not err.partial.success
    assert not arm.is_enabled  # the driver's fault path disabled motion
    frozen = arm.true_position_rad
    arm.tick(5)
    np.testing.assert_array_equal(arm.true_position_rad, frozen)  # and the arm stays put
    arm.disconnect()


def test_connection_loss_mid_move_aborts_with_the_ticks_so_far():
    arm, streamer = make_streamer()
    original = arm.read

    def read():
        if len(result_ticks) == 5:
            arm.inject_connection_loss()
        return original()

    result_ticks = []
    original_send = arm.send_position_direct

    def send(q):
        out = original_send(q)
        result_ticks.append(out)
        return out

    arm.send_position_direct = send
    arm.read = read
    with pytest.raises(MoveAborted) as info:
        streamer.move_to_cell((0, 15))
    assert isinstance(info.value.cause, ConnectionLostError)
    assert info.value.partial.ticks == 4
    arm.disconnect()


def test_ik_failure_mid_move_stops_the_arm():
    arm = make_arm("sim", clock="stepped")
    arm.connect()
    arm.enable()
    model = ArmModel.from_config()  # our own copy: its IK limits get narrowed below
    streamer = CartesianStreamer(arm, model, CANVAS, MOTION)
    streamer.go_ready()
    stops = []
    original_stop = arm.stop
    arm.stop = lambda: (stops.append(True), original_stop())
    # Leave the IK 0.02 rad of room per joint: the far corner becomes unreachable.
    q_now = arm.read().position_rad
    model.ik_upper_rad = np.minimum(model.ik_upper_rad, q_now + 0.02)
    model.ik_lower_rad = np.maximum(model.ik_lower_rad, q_now - 0.02)
    with pytest.raises(MoveAborted) as info:
        streamer.move_to_cell((0, 0))
    assert isinstance(info.value.cause, IKFailure)
    assert info.value.partial.ik_failures == 1
    assert info.value.partial.ticks == info.value.cause.tick - 1
    assert stops == [True]
    arm.disconnect()


def test_realtime_clock_counts_missed_deadlines():
    clock = TickClock(0.001, realtime=True)
    clock.start()
    import time

    time.sleep(0.005)  # overrun one tick on purpose
    assert clock.wait() is True
    assert TickClock(0.02, realtime=False).wait() is False
