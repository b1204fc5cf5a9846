"""ruckig state-to-state moves: straight lines, limits on the norms, workspace."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from npst_robot.kinematics.canvas import Canvas
from npst_robot.kinematics.moves import (
    CartesianLimits,
    JointMoveLimits,
    MotionConfig,
    MovePlanningError,
    load_motion_config,
    plan_cartesian_move,
    plan_joint_move,
)

CANVAS = Canvas.from_config()
LIMITS = CartesianLimits(max_velocity_m_s=0.1, max_acceleration_m_s2=0.5, max_jerk_m_s3=5.0)
cells = st.tuples(st.integers(0, 15), st.integers(0, 15))


def sample(move, n=400):
    ts = np.linspace(0.0, move.duration_s, n)
    pva = [move.trajectory.at_time(t) for t in ts]
    return ts, np.array([x[0] for x in pva]), np.array([x[1] for x in pva]), np.array([x[2] for x in pva])


def distance_to_line(points, a, b):
    u = (b - a) / np.linalg.norm(b - a)
    rel = points - a
    return np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)


def test_config_file_loads_and_overrides():
    cfg = load_motion_config()
    assert cfg.period_s == pytest.approx(0.02)
    assert cfg.cartesian.max_velocity_m_s == pytest.approx(0.10)
    assert load_motion_config(realtime=False, period_s=0.01).period_s == 0.01
    assert MotionConfig().realtime is True
    with pytest.raises(ValueError):
        CartesianLimits(max_velocity_m_s=0.0)
    with pytest.raises(ValueError):
        JointMoveLimits(velocity_fraction=1.5)


@settings(max_examples=60, deadline=None)
@given(cells, cells)
def test_cell_to_cell_is_a_straight_line_within_the_norm_limits(a, b):
    start, goal = CANVAS.cell_centre(a), CANVAS.cell_centre(b)
    move = plan_cartesian_move(start, goal, LIMITS, 0.02, CANVAS.bounds_m(0.05))
    _, p, v, acc = sample(move)
    np.testing.assert_allclose(p[0], start, atol=1e-12)
    np.testing.assert_allclose(p[-1], goal, atol=1e-9)
    if a != b:
        assert np.max(distance_to_line(p, start, goal)) < 1e-9
    assert np.max(np.linalg.norm(v, axis=1)) <= LIMITS.max_velocity_m_s * (1 + 1e-9)
    assert np.max(np.linalg.norm(acc, axis=1)) <= LIMITS.max_acceleration_m_s2 * (1 + 1e-9)


def test_diagonal_move_is_not_faster_than_an_axis_move():
    a, b = CANVAS.cell_centre((0, 0)), CANVAS.cell_centre((15, 15))
    diag = plan_cartesian_move(a, b, LIMITS, 0.02)
    _, _, v, _ = sample(diag)
    peak = np.max(np.linalg.norm(v, axis=1))
    assert peak == pytest.approx(LIMITS.max_velocity_m_s, rel=1e-6)  # long move: cruises at the limit


def test_tick_sampling_ends_exactly_on_the_goal():
    a, b = CANVAS.cell_centre((3, 3)), CANVAS.cell_centre((3, 4))
    move = plan_cartesian_move(a, b, LIMITS, 0.02)
    assert move.n_ticks == int(np.ceil(move.duration_s / 0.02 - 1e-9))
    p, v, acc = move.state_at_tick(move.n_ticks)
    np.testing.assert_array_equal(p, b)
    assert not v.any() and not acc.any()
    p1, _, _ = move.state_at_tick(1)
    assert 0 < np.linalg.norm(p1 - a) < LIMITS.max_velocity_m_s * 0.02


def test_zero_length_move_is_one_tick():
    p = CANVAS.cell_centre((5, 5))
    move = plan_cartesian_move(p, p, LIMITS, 0.02)
    assert move.n_ticks == 1
    np.testing.assert_array_equal(move.state_at_tick(1)[0], p)


def test_workspace_box_is_enforced_by_us():
    box = CANVAS.bounds_m(0.05)
    with pytest.raises(MovePlanningError, match="outside the workspace"):
        plan_cartesian_move(CANVAS.cell_centre((0, 0)), [0.40, -0.35, 0.9], LIMITS, 0.02, box)
    with pytest.raises(MovePlanningError, match="outside the workspace"):
        plan_cartesian_move([0.0, -0.35, -0.23], CANVAS.cell_centre((0, 0)), LIMITS, 0.02, box)
    with pytest.raises(MovePlanningError):
        plan_cartesian_move([np.nan, 0, 0], [0, 0, 0], LIMITS, 0.02)


def test_joint_move_respects_velocity_fraction_and_limits():
    vmax = np.radians([50.0] * 6)
    jl = JointMoveLimits(velocity_fraction=0.3)
    q0, q1 = np.zeros(6), np.radians([-10, -5, 0, -60, 10, -40])
    move = plan_joint_move(q0, q1, vmax, jl, 0.02, np.full(6, -2.0), np.full(6, 2.0))
    _, p, v, _ = sample(move)
    assert np.all(np.abs(v) <= 0.3 * vmax + 1e-9)
    # Phase synchronisation: a straight line in joint space.
    assert np.max(distance_to_line(p, q0, q1)) < 1e-9
    with pytest.raises(MovePlanningError, match="joint limits"):
        plan_joint_move(q0, q1, vmax, jl, 0.02, np.full(6, -0.5), np.full(6, 0.5))
