"""Damped-least-squares position IK."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from npst_robot.kinematics.ik import IKOptions, PositionIK, ready_posture, solve_position_ik
from npst_robot.kinematics.model import ArmModel

MODEL = ArmModel.from_config()
ELBOW = np.radians([0, 0, 0, -90, 0, 0])


def reachable_q(draw_unit):
    """A joint vector strictly inside the IK limits, from values in [0, 1]."""
    u = np.asarray(draw_unit)
    return MODEL.ik_lower_rad + 0.05 + u * (MODEL.ik_upper_rad - MODEL.ik_lower_rad - 0.1)


units = st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6)


def test_solves_a_nearby_target_in_few_iterations():
    target = MODEL.tcp_position(ELBOW) + [0.01, -0.02, 0.015]
    res = solve_position_ik(MODEL, target, ELBOW)
    assert res.success
    assert res.error_m <= 1e-5
    assert res.iterations <= 5
    np.testing.assert_allclose(MODEL.tcp_position(res.q), target, atol=1e-5)


def test_already_there_takes_zero_iterations():
    res = solve_position_ik(MODEL, MODEL.tcp_position(ELBOW), ELBOW)
    assert res.success and res.iterations == 0
    np.testing.assert_array_equal(res.q, ELBOW)


def test_unreachable_target_reports_failure_inside_limits():
    opts = IKOptions(max_iterations=40)
    res = solve_position_ik(MODEL, [1.5, -0.35, 0.5], ELBOW, opts)
    assert not res.success
    assert res.iterations == 40
    assert res.error_m > 0.5
    assert MODEL.within_limits(res.q, MODEL.config.limit_margin_rad)


def test_target_behind_the_joint_limits_fails_without_raising():
    # Reachable for the bare chain but only with the shoulder past its limits.
    res = solve_position_ik(MODEL, [-0.3, -0.35, 0.6], ELBOW)
    assert not res.success
    assert MODEL.within_limits(res.q, MODEL.config.limit_margin_rad)


def test_nan_target_is_a_usage_error():
    with pytest.raises(ValueError):
        solve_position_ik(MODEL, [math.nan, 0, 0], ELBOW)


def test_seed_outside_limits_is_clamped_first():
    seed = np.radians([0, 0, 0, -110, 0, 0])  # elbow past its -99.6 deg soft limit
    res = solve_position_ik(MODEL, MODEL.tcp_position(ELBOW), seed)
    assert MODEL.within_limits(res.q, MODEL.config.limit_margin_rad)
    assert res.success


@settings(max_examples=40, deadline=None)
@given(units, units)
def test_reaches_targets_from_reachable_postures(u_goal, u_seed_jitter):
    """Targets produced by a posture inside the limits are reached from a seed near it."""
    q_goal = reachable_q(u_goal)
    target = MODEL.tcp_position(q_goal)
    seed = np.clip(q_goal + 0.3 * (np.asarray(u_seed_jitter) - 0.5), MODEL.ik_lower_rad, MODEL.ik_upper_rad)
    res = solve_position_ik(MODEL, target, seed, IKOptions(max_iterations=200))
    assert MODEL.within_limits(res.q, MODEL.config.limit_margin_rad)
    assert res.success, res
    np.testing.assert_allclose(MODEL.tcp_position(res.q), target, atol=1e-5)


@settings(max_examples=40, deadline=None)
@given(st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2)), units)
def test_any_target_gives_a_result_inside_the_limits(target, u_seed):
    res = solve_position_ik(MODEL, target, reachable_q(u_seed), IKOptions(max_iterations=30))
    assert MODEL.within_limits(res.q, MODEL.config.limit_margin_rad)
    assert res.iterations <= 30
    assert res.success == (res.error_m <= 1e-5)


def test_step_norm_is_clamped():
    opts = IKOptions(max_step_rad=0.01, max_iterations=1, posture_gain=0.0)
    res = solve_position_ik(MODEL, MODEL.tcp_position(ELBOW) + [0.2, 0, 0], ELBOW, opts)
    assert np.linalg.norm(res.q - ELBOW) <= 0.01 + 1e-12


def test_posture_term_stays_in_the_null_space():
    """With the posture pull on, the TCP still converges to the same point."""
    target = MODEL.tcp_position(ELBOW) + [0.0, 0.03, -0.03]
    plain = solve_position_ik(MODEL, target, ELBOW, IKOptions(posture_gain=0.0))
    pulled = solve_position_ik(MODEL, target, ELBOW, IKOptions(posture_gain=0.5, posture_max_step_rad=0.05))
    assert plain.success and pulled.success
    assert not np.allclose(plain.q, pulled.q)  # the pull did move the redundant joints


def test_position_ik_warm_starts_from_last_solution():
    ik = PositionIK(MODEL, q_seed=ELBOW)
    p0 = MODEL.tcp_position(ELBOW)
    first = ik.solve(p0 + [0, 0, 0.01])
    np.testing.assert_array_equal(ik.q_last, first.q)
    bad = ik.solve([3.0, 0, 0])
    assert not bad.success
    np.testing.assert_array_equal(ik.q_last, first.q)  # failures do not move the warm start


def test_ready_posture_is_away_from_the_limits():
    target = [0.40, -0.35, 0.20]
    res = ready_posture(MODEL, target, ELBOW)
    assert res.success
    np.testing.assert_allclose(MODEL.tcp_position(res.q), target, atol=1e-5)
    assert MODEL.within_limits(res.q, math.radians(15.0))
