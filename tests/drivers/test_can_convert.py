"""Angle <-> drive count conversion, both ways (pure, no bus)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from npst_robot.drivers import load_arm_config
from npst_robot.drivers.can.convert import (
    counts_per_deg,
    counts_to_deg,
    counts_to_rad,
    deg_to_counts,
    rad_to_counts,
)

JOINTS = load_arm_config().extra["joints"]


def test_known_values_from_teo():
    # 4096 pulses, tr 160: 1820.444 counts/deg; tr 100: 1137.778 counts/deg
    assert counts_per_deg(160) == pytest.approx(1820.4444, abs=1e-4)
    assert counts_per_deg(100) == pytest.approx(1137.7778, abs=1e-4)
    assert deg_to_counts(90.0, 160) == 163840
    assert deg_to_counts(90.0, 160, reverse=True) == -163840
    assert deg_to_counts(-10.0, 100) == -11378
    assert counts_to_deg(163840, 160) == pytest.approx(90.0)
    assert counts_to_deg(-163840, 160, reverse=True) == pytest.approx(90.0)


def test_config_joints_use_their_gear_and_sign():
    # FrontalRightShoulder: tr 160 reversed; SagittalRightShoulder: tr 160 not reversed
    counts = rad_to_counts(np.full(6, math.radians(1.0)), JOINTS)
    np.testing.assert_array_equal(counts, [-1820, 1820, -1138, -1820, -1138, -1138])
    assert counts.dtype == np.int64


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-3.2, 3.2, allow_nan=False), min_size=6, max_size=6))
def test_round_trip_rad_counts_rad(q):
    q = np.array(q)
    back = counts_to_rad(rad_to_counts(q, JOINTS), JOINTS)
    # within half a count of each joint
    half_count = np.array([0.5 / abs(counts_per_deg(j.gear_ratio, j.encoder_pulses, j.reverse)) for j in JOINTS])
    assert np.all(np.abs(back - q) <= np.radians(half_count) + 1e-12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(-400_000, 400_000), min_size=6, max_size=6))
def test_round_trip_counts_rad_counts(c):
    np.testing.assert_array_equal(rad_to_counts(counts_to_rad(c, JOINTS), JOINTS), c)


def test_out_of_int32_range_refused():
    with pytest.raises(ValueError, match="32-bit"):
        deg_to_counts(1e7, 160)
    with pytest.raises(ValueError, match="FrontalRightShoulder"):
        rad_to_counts([1e5, 0, 0, 0, 0, 0], JOINTS)
