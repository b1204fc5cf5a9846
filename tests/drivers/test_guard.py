"""The safety guard, against a spy backend that records what reaches it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from npst_robot.drivers import Arm, JointLimits, JointState, UnsafeCommandError
from npst_robot.drivers.base import ArmConfig

N = 6
LIMITS = JointLimits(
    lower_rad=np.array([-1.7, -1.3, -1.4, -1.7, -1.4, -2.0]),
    upper_rad=np.array([1.8, 0.4, 1.0, 1.7, 1.7, 0.8]),
    max_velocity_rad_s=np.array([0.87, 0.87, 0.5, 0.87, 1.2, 0.3]),
)
CONFIG = ArmConfig(joint_names=tuple(f"j{i}" for i in range(N)), limits=LIMITS, control_period_s=0.02)
STEP = LIMITS.max_velocity_rad_s * 0.02
EPS = 1e-12


class SpyArm(Arm):
    """Records every command that reaches the backend; follows it exactly."""

    backend_name = "spy"

    def __init__(self, config=CONFIG, *, start=None, board=None):
        super().__init__(config)
        self.q = np.zeros(N) if start is None else np.array(start, float)
        self.board = board
        self.sent: list[np.ndarray] = []

    def _connect(self):
        pass

    def _read(self):
        return JointState(self.q.copy(), np.zeros(N), 0.0)

    def _write_position(self, q_rad):
        self.sent.append(np.array(q_rad))
        self.q = np.array(q_rad)

    def _stop(self):
        pass

    def _close(self):
        pass

    def _board_limits(self):
        return self.board


def _check_sent(arm: SpyArm, start: np.ndarray, limits: JointLimits) -> None:
    prev = start
    for cmd in arm.sent:
        assert np.all(cmd >= limits.lower_rad - EPS) and np.all(cmd <= limits.upper_rad + EPS)
        assert np.all(np.abs(cmd - prev) <= STEP + EPS)
        prev = cmd


finite = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False)
target = st.lists(finite, min_size=N, max_size=N).map(np.array)
start = st.tuples(*[st.floats(float(lo), float(hi)) for lo, hi in zip(LIMITS.lower_rad, LIMITS.upper_rad)]).map(np.array)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=start, targets=st.lists(target, min_size=1, max_size=40))
def test_no_command_outside_position_or_velocity_limits(start, targets):
    arm = SpyArm(start=start)
    arm.connect()
    arm.enable()
    for t in targets:
        returned = arm.send_position_direct(t)
        np.testing.assert_array_equal(returned, arm.sent[-1])
    assert len(arm.sent) == len(targets)
    _check_sent(arm, start, LIMITS)


@settings(max_examples=80, deadline=None)
@given(start=start, targets=st.lists(target, min_size=1, max_size=20),
       shrink=st.lists(st.floats(0.0, 0.4), min_size=N, max_size=N).map(np.array))
def test_board_limits_tighten_config_limits(start, targets, shrink):
    span = LIMITS.upper_rad - LIMITS.lower_rad
    board = JointLimits(LIMITS.lower_rad + shrink * span, LIMITS.upper_rad - shrink * span,
                        np.full(N, np.inf))
    arm = SpyArm(start=np.clip(start, board.lower_rad, board.upper_rad), board=board)
    arm.connect()
    np.testing.assert_allclose(arm.limits.lower_rad, board.lower_rad)
    np.testing.assert_allclose(arm.limits.upper_rad, board.upper_rad)
    arm.enable()
    for t in targets:
        arm.send_position_direct(t)
    _check_sent(arm, arm.q if not arm.sent else np.clip(start, board.lower_rad, board.upper_rad), board)


@settings(max_examples=60, deadline=None)
@given(bad_index=st.integers(0, N - 1), bad=st.sampled_from([np.nan, np.inf, -np.inf]))
def test_nan_and_inf_refused_nothing_sent(bad_index, bad):
    arm = SpyArm()
    arm.connect()
    arm.enable()
    q = np.zeros(N)
    q[bad_index] = bad
    with pytest.raises(UnsafeCommandError, match=f"^command for joint j{bad_index} is "):
        arm.send_position_direct(q)
    assert arm.sent == []


@pytest.mark.parametrize("q,message", [
    (np.zeros(5), r"^command has shape \(5,\), expected \(6,\) for joints "),
    (np.zeros(7), r"^command has shape \(7,\), expected \(6,\) for joints "),
    (np.zeros((2, 6)), r"^command has shape \(2, 6\), expected \(6,\) for joints "),
    ("abc", r"^command is not a numeric vector: "),
    ([None] * 6, r"^command for joint j0 is nan; refused$"),   # None converts to nan
    (1.0, r"^command has shape \(\), expected "),
])
def test_wrong_shape_or_type_refused(q, message):
    arm = SpyArm()
    arm.connect()
    arm.enable()
    with pytest.raises(UnsafeCommandError, match=message):
        arm.send_position_direct(q)
    assert arm.sent == []


def test_first_command_after_enable_is_limited_from_measured_position():
    arm = SpyArm(start=np.full(N, 0.3))
    arm.connect()
    arm.enable()
    cmd = arm.send_position_direct(np.full(N, -1.0))
    np.testing.assert_allclose(cmd, 0.3 - STEP)
    assert arm.guard.clamp_count == 1
    assert np.all(arm.guard.velocity_clamps == 1) and np.all(arm.guard.position_clamps == 0)


def test_after_stop_reference_is_measured_again():
    arm = SpyArm()
    arm.connect()
    arm.enable()
    arm.send_position_direct(np.full(N, 0.01))
    arm.q = np.full(N, 0.2)  # the arm moved on its own (e.g. pushed)
    arm.stop()
    cmd = arm.send_position_direct(np.zeros(N))
    np.testing.assert_allclose(cmd, 0.2 - STEP)


def test_position_clamp_counted():
    arm = SpyArm(start=LIMITS.upper_rad - 1e-3)
    arm.connect()
    arm.enable()
    cmd = arm.send_position_direct(LIMITS.upper_rad + 1.0)
    np.testing.assert_allclose(cmd, LIMITS.upper_rad)
    assert arm.guard.clamp_count == 1 and np.all(arm.guard.position_clamps == 1)


def test_enable_refused_outside_limits():
    arm = SpyArm(start=LIMITS.upper_rad + np.array([0, 0, 0.5, 0, 0, 0]))
    arm.connect()
    with pytest.raises(UnsafeCommandError, match="j2"):
        arm.enable()
    assert not arm.is_enabled


def test_backend_cannot_override_public_methods():
    for name in ("send_position_direct", "connect", "read", "enable", "limits"):
        with pytest.raises(TypeError, match=name):
            type("Sneaky", (SpyArm,), {name: lambda self, *a: None})


def test_direct_write_hook_call_is_refused():
    arm = SpyArm()
    arm.connect()
    arm.enable()
    with pytest.raises(UnsafeCommandError, match="outside send_position_direct"):
        arm._write_position(np.full(N, 5.0))
    assert arm.sent == []


def test_subclass_hook_override_is_guarded_too():
    class Sub(SpyArm):
        def _write_position(self, q_rad):
            super()._write_position(q_rad)

    arm = Sub()
    arm.connect()
    arm.enable()
    with pytest.raises(UnsafeCommandError):
        arm._write_position(np.zeros(N))
    arm.send_position_direct(np.full(N, 9.0))
    _check_sent(arm, np.zeros(N), LIMITS)
    assert len(arm.sent) == 1


def test_returned_command_cannot_alter_guard_state():
    arm = SpyArm()
    arm.connect()
    arm.enable()
    cmd = arm.send_position_direct(np.full(N, 0.01))
    cmd[:] = 100.0
    nxt = arm.send_position_direct(np.full(N, 0.01))
    np.testing.assert_allclose(nxt, 0.01)


# ----------------------------------------------------- a guard from bad limits
from npst_robot.drivers.guard import MEASURED_LIMIT_TOLERANCE_RAD, SafetyGuard  # noqa: E402

NAMES = CONFIG.joint_names


def _limits(lo=None, hi=None, vel=None):
    return JointLimits(LIMITS.lower_rad if lo is None else np.asarray(lo, float),
                       LIMITS.upper_rad if hi is None else np.asarray(hi, float),
                       LIMITS.max_velocity_rad_s if vel is None else np.asarray(vel, float))


def _with(base, j, value):
    out = np.array(base, float)
    out[j] = value
    return out


SHAPE = r"^limits must have shape \(6,\)$"
POSITION = r"^position limits must be finite with lower < upper$"
VELOCITY = r"^velocity limits must be finite and positive$"
PERIOD = r"^period_s must be positive$"


@pytest.mark.parametrize("limits,period,words", [
    (_limits(lo=LIMITS.lower_rad[:5]), 0.02, SHAPE),
    (_limits(hi=LIMITS.upper_rad[:5]), 0.02, SHAPE),
    (_limits(vel=LIMITS.max_velocity_rad_s[:5]), 0.02, SHAPE),
    (_limits(lo=_with(LIMITS.lower_rad, 2, -np.inf)), 0.02, POSITION),
    (_limits(hi=_with(LIMITS.upper_rad, 4, np.inf)), 0.02, POSITION),
    (_limits(lo=_with(LIMITS.lower_rad, 1, 0.5)), 0.02, POSITION),   # inverted on one joint
    (_limits(lo=_with(LIMITS.lower_rad, 1, 0.4)), 0.02, POSITION),   # equal
    (_limits(vel=_with(LIMITS.max_velocity_rad_s, 3, np.inf)), 0.02, VELOCITY),  # no velocity clamping
    (_limits(vel=_with(LIMITS.max_velocity_rad_s, 3, 0.0)), 0.02, VELOCITY),
    (_limits(vel=_with(LIMITS.max_velocity_rad_s, 3, -0.5)), 0.02, VELOCITY),
    (_limits(vel=_with(LIMITS.max_velocity_rad_s, 3, np.nan)), 0.02, VELOCITY),
    (LIMITS, 0.0, PERIOD),
    (LIMITS, -0.02, PERIOD),
    (LIMITS, float("nan"), PERIOD),
])
def test_a_guard_from_bad_limits_is_refused(limits, period, words):
    with pytest.raises(ValueError, match=words):
        SafetyGuard(limits, period, NAMES)


def test_changing_the_callers_limit_arrays_does_not_move_the_guards_limits():
    lo, hi, vel = LIMITS.lower_rad.copy(), LIMITS.upper_rad.copy(), LIMITS.max_velocity_rad_s.copy()
    g = SafetyGuard(JointLimits(lo, hi, vel), 0.02, NAMES)
    lo[:] = -10.0
    hi[:] = 10.0
    vel[:] = 100.0
    np.testing.assert_array_equal(g.check(np.full(N, 5.0)), LIMITS.upper_rad)
    np.testing.assert_allclose(g.max_step_rad, LIMITS.max_velocity_rad_s * 0.02)


def test_clamp_counters_are_integer_counts():
    g = SafetyGuard(LIMITS, 0.02, NAMES)
    g.check(np.full(N, 5.0))
    assert g.position_clamps.dtype.kind == "i" and g.velocity_clamps.dtype.kind == "i"


@pytest.mark.parametrize("q,message", [
    (np.zeros(5), r"^measured position has shape \(5,\), expected \(6,\) for joints \('j0', "),
    ("abc", r"^measured position is not a numeric vector: "),
    (_with(np.zeros(N), 4, np.nan), r"^measured position for joint j4 is nan; refused$"),
])
def test_a_bad_measured_position_is_refused_by_name(q, message):
    g = SafetyGuard(LIMITS, 0.02, NAMES)
    with pytest.raises(UnsafeCommandError, match=message):
        g.reset(q)
    assert g.reference is None


def test_good_limits_build_a_guard_with_the_per_period_step():
    g = SafetyGuard(LIMITS, 0.02, NAMES)
    np.testing.assert_allclose(g.max_step_rad, LIMITS.max_velocity_rad_s * 0.02)
    assert g.reference is None and g.commands == 0 and g.clamp_count == 0
    assert g.position_clamps.tolist() == [0] * N and g.velocity_clamps.tolist() == [0] * N


def test_counters_over_many_commands():
    g = SafetyGuard(LIMITS, 0.02, NAMES)
    g.reset(np.zeros(N))
    below = LIMITS.lower_rad - 1.0
    g.check(np.zeros(N))                       # inside, no step: not clamped
    g.check(_with(np.zeros(N), 0, below[0]))   # joint 0 below its lower limit and too far
    g.commit(g.check(np.zeros(N)))             # not clamped
    g.check(np.full(N, 1e-4))                  # small step, inside: not clamped
    g.check(_with(np.zeros(N), 5, 0.5))        # joint 5 too fast only
    assert g.commands == 5
    assert g.clamped_commands == g.clamp_count == 2
    assert g.position_clamps.tolist() == [1, 0, 0, 0, 0, 0]
    assert g.velocity_clamps.tolist() == [1, 0, 0, 0, 0, 1]


def test_lower_limit_clamp_without_reference():
    g = SafetyGuard(LIMITS, 0.02, NAMES)
    cmd = g.check(LIMITS.lower_rad - 0.3)
    np.testing.assert_array_equal(cmd, LIMITS.lower_rad)
    assert g.position_clamps.tolist() == [1] * N and g.velocity_clamps.tolist() == [0] * N
    assert g.commands == 1 and g.clamp_count == 1


def test_a_reference_outside_the_limits_is_clipped_into_them():
    # After stop() the measured position (the arm pushed past a limit) is the
    # new reference; the next step is measured from the limit, not from beyond it.
    arm = SpyArm()
    arm.connect()
    arm.enable()
    arm.send_position_direct(np.zeros(N))
    arm.q = LIMITS.upper_rad + 0.1
    arm.stop()
    assert arm.guard.reference is None  # measured again at the next command
    cmd = arm.send_position_direct(LIMITS.upper_rad - 1.0)
    np.testing.assert_allclose(cmd, LIMITS.upper_rad - STEP)
    np.testing.assert_array_equal(arm.guard.reference, cmd)


def test_reset_without_a_position_clears_the_reference():
    g = SafetyGuard(LIMITS, 0.02, NAMES)
    g.reset(np.zeros(N))
    g.reset()
    assert g.reference is None
    np.testing.assert_array_equal(g.check(np.full(N, 0.3)), np.full(N, 0.3))  # no step limit without one


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_joint_exactly_at_the_tolerance_is_accepted_and_beyond_it_refused(side):
    j = 2
    edge = (LIMITS.lower_rad[j] - MEASURED_LIMIT_TOLERANCE_RAD if side == "lower"
            else LIMITS.upper_rad[j] + MEASURED_LIMIT_TOLERANCE_RAD)
    g = SafetyGuard(LIMITS, 0.02, NAMES)
    q = _with(np.zeros(N), j, edge)
    g.reset(q, check_inside=True)
    clipped = LIMITS.lower_rad[j] if side == "lower" else LIMITS.upper_rad[j]
    assert g.reference[j] == clipped
    beyond = np.nextafter(edge, -np.inf if side == "lower" else np.inf)
    with pytest.raises(UnsafeCommandError, match="j2"):
        g.reset(_with(np.zeros(N), j, beyond), check_inside=True)
    g.reset(_with(np.zeros(N), j, beyond))  # without the check it is clipped, not refused
    assert g.reference[j] == clipped


def test_a_clamp_is_logged_with_joint_values_and_kind(caplog):
    import logging

    g = SafetyGuard(LIMITS, 0.02, NAMES)
    with caplog.at_level(logging.DEBUG, logger="npst_robot.drivers.guard"):
        g.check(_with(np.zeros(N), 1, 5.0))
        g.reset(np.zeros(N))
        g.check(_with(np.zeros(N), 3, 0.1))
    messages = [r.getMessage() for r in caplog.records]
    assert messages == [f"guard clamped joint j1: 5.00000 -> {LIMITS.upper_rad[1]:.5f} rad (position)",
                        f"guard clamped joint j3: 0.10000 -> {STEP[3]:.5f} rad (velocity)"]
