"""The mujoco backend: the model generated from the robot TOML, its physics, painting and bad input.

The conformance suite (test_conformance.py) runs on it too (``mujoco`` / ``mujoco-rt``).
"""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason='mujoco is not installed (pip install -e ".[mujoco]")')

from npst_robot.control.rig import RigConfig, open_rig  # noqa: E402
from npst_robot.drivers import DriveFaultError, load_arm_config, make_arm  # noqa: E402
from npst_robot.drivers.config import arm_config_from_dict, default_config_path  # noqa: E402
from npst_robot.drivers.mujoco.mjcf import TCP_SITE, CanvasSpec, ModelError, build_mjcf  # noqa: E402
from npst_robot.kinematics.canvas import Canvas  # noqa: E402
from npst_robot.kinematics.model import ArmModel  # noqa: E402


def _raw() -> dict:
    return tomllib.loads(default_config_path().read_text())


def test_the_mjcf_forward_kinematics_equals_pinocchios_on_200_configurations():
    config = load_arm_config()
    model = mujoco.MjModel.from_xml_string(build_mjcf(config, CanvasSpec.from_toml()))
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TCP_SITE)
    arm = ArmModel.from_config()
    rng = np.random.default_rng(2026)
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(arm.lower_rad, arm.upper_rad)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        worst = max(worst, float(np.linalg.norm(data.site_xpos[site] - arm.tcp_position(q))))
    assert worst <= 1e-6, f"tool point differs by {worst:.3g} m"
    # the limits, gravity and the canvas cells are in the model
    np.testing.assert_allclose(model.jnt_range[:, 0], config.limits.lower_rad)
    np.testing.assert_allclose(model.jnt_range[:, 1], config.limits.upper_rad)
    np.testing.assert_allclose(model.opt.gravity, [0, 0, -9.81])
    cell = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "cell_3_12")
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.geom_xpos[cell], Canvas.from_config().cell_centre((3, 12)), atol=1e-9)


def test_gravity_pulls_the_arm_and_the_integral_of_the_position_loop_holds_it():
    config = load_arm_config()
    raw = _raw()
    no_integral = copy.deepcopy(raw)
    no_integral["mujoco"]["ki"] = [0.0] * 6
    for table, sags in ((raw, False), (no_integral, True)):
        arm = make_arm("mujoco", arm_config_from_dict(table), clock="stepped",
                       initial_position_rad=np.radians([0, -30, 0, -60, 0, 0]))
        arm.connect()
        arm.enable()
        q0 = arm.read().position_rad
        for _ in range(50):
            arm.send_position_direct(q0)
        error = float(np.max(np.abs(arm.true_position_rad - q0)))
        assert (error > 2e-4) if sags else (error < 1e-4), error
        arm.disconnect()
    assert config.limits.lower_rad.shape == (6,)


def test_the_brush_paints_the_cell_it_touches_and_not_one_it_passes_above():
    with open_rig(RigConfig(backend="mujoco")) as rig:
        arm, streamer = rig.arm, rig.streamer
        streamer.go_ready()
        streamer.move_to_cell((3, 4))
        seen = arm.canvas_readout()
        assert seen and seen[-1] == (3, 4)
        # 2 cm in front of the plane, over cell (3, 6): no new cell is painted
        canvas = streamer.canvas
        normal = np.cross(canvas.row_direction, canvas.col_direction)
        front = -normal if float(normal @ canvas.centre) > 0 else normal
        before = len(arm.canvas_readout())
        streamer.move_to_point(canvas.cell_centre((3, 4)) + 0.02 * front)
        streamer.move_to_point(canvas.cell_centre((3, 6)) + 0.02 * front)
        assert len(arm.canvas_readout()) == before
        # the brush read-out is the physics' own: the tool point of the measured joints is on it
        np.testing.assert_allclose(arm.brush_position_m, streamer.model.tcp_position(arm.read().position_rad),
                                   atol=1e-9)


def test_a_robot_toml_without_the_physics_figures_is_refused_naming_the_field():
    raw = _raw()
    missing = copy.deepcopy(raw)
    del missing["mujoco"]["kp"]
    with pytest.raises(ModelError, match=r"\[mujoco\] kp must list 6 numbers"):
        make_arm("mujoco", arm_config_from_dict(missing, source="arm.toml"))
    negative = copy.deepcopy(raw)
    negative["mujoco"]["link_mass_kg"][2] = -1.0
    with pytest.raises(ModelError, match=r"arm.toml: \[mujoco\] link_mass_kg must be positive"):
        make_arm("mujoco", arm_config_from_dict(negative, source="arm.toml"))
    step = copy.deepcopy(raw)
    step["mujoco"]["timestep_s"] = 0.003
    with pytest.raises(ModelError, match="timestep_s 0.003 must divide control_period_s"):
        make_arm("mujoco", arm_config_from_dict(step, source="arm.toml"))
    no_chain = copy.deepcopy(raw)
    del no_chain["kinematics"]
    with pytest.raises(ModelError, match=r"\[kinematics\] has no H0"):
        make_arm("mujoco", arm_config_from_dict(no_chain, source="arm.toml"))
    no_table = copy.deepcopy(raw)
    del no_table["mujoco"]
    with pytest.raises(ModelError, match=r"arm.toml: no \[mujoco\] table"):
        make_arm("mujoco", arm_config_from_dict(no_table, source="arm.toml"))


def test_a_model_file_mujoco_rejects_names_the_file_and_mujocos_message(tmp_path):
    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='hinge'/></body></worldbody><bogus/></mujoco>")
    rejected = r"broken.xml: MuJoCo rejected the model: XML Error: .*unrecognized element Element 'bogus'"
    with pytest.raises(ModelError, match=rejected):
        make_arm("mujoco", model_file=bad)
    other = tmp_path / "other.xml"
    other.write_text("<mujoco><worldbody><body><joint name='j' type='hinge'/><geom size='0.1'/></body>"
                     "</worldbody></mujoco>")
    with pytest.raises(ModelError, match=r"other.xml: the model's joints \['j'\]"):
        make_arm("mujoco", model_file=other)
    with pytest.raises(ModelError, match="missing.xml: cannot read"):
        make_arm("mujoco", model_file=tmp_path / "missing.xml")
    # the generated model, written out, loads back as the same arm
    from npst_robot.drivers.mujoco.mjcf import write_mjcf

    path = write_mjcf(tmp_path / "teo.xml", build_mjcf(load_arm_config(), CanvasSpec.from_toml()))
    arm = make_arm("mujoco", model_file=path)
    assert arm.model_source == str(path) and arm.model.nu == 6


def test_an_unstable_physics_holds_the_arm_and_names_the_cause():
    arm = make_arm("mujoco", clock="stepped")
    arm.connect()
    arm.enable()
    q0 = arm.read().position_rad
    arm.send_position_direct(q0 + 0.01)
    before = arm.true_position_rad
    arm.inject_instability(3)
    with pytest.raises(DriveFaultError, match=r"physics instability \(NaN or a diverging value in qvel"):
        arm.send_position_direct(q0 + 0.02)
    assert not arm.is_enabled
    after = arm.true_position_rad
    assert np.all(np.isfinite(after)) and np.max(np.abs(after - before)) < 0.02  # held, not reset to zeros
