"""The arm model against TEO's reference poses and a plain DH product."""

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from npst_robot.kinematics.model import ArmModel, dh_matrix, fk_dh, load_kinematics_config

CONFIG = load_kinematics_config()
MODEL = ArmModel(CONFIG)

joint_vectors = st.lists(
    st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False), min_size=6, max_size=6
).map(np.array)


def test_config_is_in_si_units():
    assert CONFIG.n_joints == 6
    assert CONFIG.joint_names[0] == "FrontalRightShoulder"
    assert CONFIG.lower_rad[0] == pytest.approx(math.radians(-98.1))
    assert CONFIG.upper_rad[5] == pytest.approx(math.radians(44.7))
    assert CONFIG.dh[2].d_m == pytest.approx(-0.32901)
    assert CONFIG.dh[1].offset_rad == pytest.approx(-math.pi / 2)
    assert CONFIG.limit_margin_rad == pytest.approx(math.radians(5.0))
    assert CONFIG.h0[1, 3] == pytest.approx(-0.3469)


def test_pinocchio_model_carries_the_soft_limits():
    assert MODEL.model.nq == 6
    np.testing.assert_allclose(MODEL.model.lowerPositionLimit, CONFIG.lower_rad)
    np.testing.assert_allclose(MODEL.model.upperPositionLimit, CONFIG.upper_rad)
    np.testing.assert_allclose(MODEL.model.velocityLimit, np.radians(50.0))
    assert MODEL.model.frames[MODEL.tcp_frame_id].name == "tcp"


def test_dh_matrix_is_kdl_standard_dh():
    # RotZ(theta) . TransZ(d) . TransX(a) . RotX(alpha), composed by hand.
    theta, d, a, alpha = 0.3, 0.1, -0.2, -1.1
    rz = np.eye(4)
    rz[:2, :2] = [[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]]
    tz = np.eye(4)
    tz[2, 3] = d
    tx = np.eye(4)
    tx[0, 3] = a
    rx = np.eye(4)
    rx[1:3, 1:3] = [[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]]
    np.testing.assert_allclose(dh_matrix(theta, d, a, alpha), rz @ tz @ tx @ rx, atol=1e-15)


def test_reference_pose_arm_hanging():
    q = np.zeros(6)
    np.testing.assert_allclose(MODEL.tcp_position(q), [0.0, -0.3469, -0.2333], atol=5e-5)
    np.testing.assert_allclose(fk_dh(CONFIG, q)[:3, 3], [0.0, -0.3469, -0.2333], atol=5e-5)
    # Rotation vector (0, pi, 0): tool pointing down, rotated half a turn about y.
    np.testing.assert_allclose(MODEL.tcp_pose(q).rotation, pin.exp3(np.array([0, math.pi, 0])), atol=1e-12)


def test_reference_pose_elbow_flexed():
    q = np.radians([0, 0, 0, -90, 0, 0])
    np.testing.assert_allclose(MODEL.tcp_position(q), [0.4025, -0.3469, 0.1692], atol=5e-5)
    np.testing.assert_allclose(fk_dh(CONFIG, q)[:3, 3], [0.4025, -0.3469, 0.1692], atol=5e-5)
    np.testing.assert_allclose(
        MODEL.tcp_pose(q).rotation, pin.exp3(np.array([0, math.pi / 2, 0])), atol=1e-12
    )


def test_joint_directions_match_teo_notes():
    base = MODEL.tcp_position(np.zeros(6))
    # FRS negative swings the arm forward (+x); SRS negative abducts it (-y).
    assert MODEL.tcp_position(np.radians([-20, 0, 0, 0, 0, 0]))[0] > base[0] + 0.1
    assert MODEL.tcp_position(np.radians([0, -20, 0, 0, 0, 0]))[1] < base[1] - 0.1
    # ARW spins about the forearm axis: with FRW = 0 it leaves the TCP in place.
    elbow = np.radians([0, 0, 0, -90, 0, 0])
    spun = np.radians([0, 0, 0, -90, 60, 0])
    np.testing.assert_allclose(MODEL.tcp_position(spun), MODEL.tcp_position(elbow), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(joint_vectors)
def test_pinocchio_equals_dh_product(q):
    np.testing.assert_allclose(MODEL.tcp_pose(q).homogeneous, fk_dh(CONFIG, q), atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(joint_vectors)
def test_position_jacobian_matches_finite_differences(q):
    p, jac = MODEL.position_and_jacobian(q)
    np.testing.assert_allclose(p, MODEL.tcp_position(q), atol=1e-14)
    eps = 1e-7
    num = np.stack(
        [(MODEL.tcp_position(q + eps * e) - MODEL.tcp_position(q - eps * e)) / (2 * eps) for e in np.eye(6)],
        axis=1,
    )
    np.testing.assert_allclose(jac, num, atol=1e-7)


def test_bad_transform_is_refused(tmp_path):
    import tomllib

    from npst_robot.kinematics.model import default_robot_config_path, kinematics_config_from_dict

    doc = tomllib.loads(default_robot_config_path().read_text())
    doc["kinematics"]["H0"][0] = 2.0  # not a rotation any more
    with pytest.raises(ValueError, match="H0"):
        kinematics_config_from_dict(doc)
    doc = tomllib.loads(default_robot_config_path().read_text())
    doc["kinematics"]["dh"].pop()
    with pytest.raises(ValueError, match="DH rows"):
        kinematics_config_from_dict(doc)
