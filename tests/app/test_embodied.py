"""The embodied grid env on the real simulator and the real kinematics."""

import numpy as np
import pytest

from npst_robot.app.pipeline.embodied import BackendFailure, EmbodiedGridEnv, joint_log_csv, open_embodied
from npst_robot.control.rig import RigConfig, make_streamer
from npst_robot.app.recorder import EpisodeRecorder
from npst_robot.drivers import load_arm_config, make_arm
from npst_robot.drivers.errors import DriveFaultError
from npst_robot.envs import make_env
from npst_robot.envs.grid_paint import DOWN, LEFT, RIGHT, UP


def embodied(**sim_options):
    arm = make_arm("sim", load_arm_config(), clock="stepped", **sim_options)
    arm.connect()
    arm.enable()
    return EmbodiedGridEnv(make_streamer(RigConfig(), arm), close_arm=True)


@pytest.fixture
def env():
    e = open_embodied()
    yield e
    e.close()


def test_spaces_and_state_match_the_grid_env(env):
    plain = make_env("grid")
    assert env.observation_space == plain.observation_space
    assert env.action_space == plain.action_space
    obs, info = env.reset(seed=0)
    plain_obs, _ = plain.reset(seed=0)
    np.testing.assert_array_equal(obs, plain_obs)
    assert (env.unwrapped.state.row, env.unwrapped.state.col) == (8, 0)
    assert info["reached_cell"] == (8, 0)


def test_steps_move_the_arm_and_record_cells_joints_and_timing(env):
    env.reset(seed=0)
    q_before = env.arm.read().position_rad.copy()
    obs, reward, term, trunc, info = env.step(RIGHT)
    assert info["commanded_cell"] == (8, 1) and info["reached_cell"] == (8, 1)
    assert (env.unwrapped.state.row, env.unwrapped.state.col) == (8, 1)
    assert not np.allclose(info["joint_position_rad"], q_before)
    np.testing.assert_allclose(info["joint_position_rad"], env.arm.read().position_rad, atol=1e-9)
    assert info["move"]["ticks"] > 10 and info["move"]["compute_s_max"] > 0
    # the TCP moved one cell (2 cm) along the canvas's column direction
    centre = env.streamer.canvas.cell_centre((8, 1))
    assert np.linalg.norm(info["ee_position_m"] - centre) < 0.003
    ticks_before = len(env.joint_log)
    _, _, _, _, info = env.step(UP)
    assert len(env.joint_log) - ticks_before == info["move"]["ticks"]
    assert {r["step"] for r in env.joint_log[ticks_before:]} == {2}


def test_a_move_into_a_wall_does_not_move_the_arm(env):
    env.reset(seed=0)
    q = env.arm.read().position_rad.copy()
    _, _, _, _, info = env.step(LEFT)  # column 0: the wall
    assert info["move"]["ticks"] == 0 and info["reached_cell"] == (8, 0)
    np.testing.assert_allclose(env.arm.read().position_rad, q, atol=1e-9)
    assert env.unwrapped.state.step == 1


def test_the_painted_cell_is_the_measured_one_not_the_commanded_one():
    env = embodied(max_velocity_scale=0.03)  # the arm lags far behind its commands
    try:
        env.reset(seed=0)
        differ = 0
        for action in (RIGHT, RIGHT, DOWN):
            _, _, _, _, info = env.step(action)
            state = env.unwrapped.state
            assert (state.row, state.col) == info["reached_cell"]
            assert state.painted[info["reached_cell"]]
            differ += info["reached_cell"] != info["commanded_cell"]
        assert differ >= 1
    finally:
        env.close()


def test_a_drive_fault_mid_episode_raises_with_the_cause_and_keeps_the_steps():
    env = embodied(following_error_limit_rad=0.002)
    env.reset(seed=0)
    for _ in range(3):
        env.step(RIGHT)
    ticks = len(env.joint_log)
    for joint in range(6):
        env.arm.inject_stuck_joint(joint)
    with pytest.raises(BackendFailure) as exc:
        for _ in range(5):
            env.step(DOWN)
    env.close()
    assert isinstance(exc.value.root_cause, DriveFaultError)
    assert "step 4" in str(exc.value)
    assert len(env.steps) == 3 and [s.reached_cell for s in env.steps] == [(8, 1), (8, 2), (8, 3)]
    assert len(env.joint_log) > ticks  # the aborted move's ticks are kept
    assert not env.arm.is_enabled


def test_recorder_stores_joint_states_from_the_embodied_env(env, tmp_path):
    rec = EpisodeRecorder("grid", "fall", seed=0, env=env)
    rec.reset()
    for a in (DOWN, DOWN, RIGHT):
        rec.step(a)
    path = rec.save(directory=tmp_path, interrupted=True)
    from npst_robot.envs.demos import load_episode

    ep = load_episode(path)
    assert ep.infos["joint_position_rad"].shape == (4, 6)
    assert [tuple(c) for c in ep.infos["reached_cell"]] == [(8, 0), (9, 0), (10, 0), (10, 1)]


def test_joint_log_csv_has_one_row_per_tick(env):
    env.reset(seed=0)
    env.step(RIGHT)
    text = joint_log_csv(env.joint_log, env.arm.joint_names)
    lines = text.strip().splitlines()
    assert len(lines) == len(env.joint_log) + 1
    assert len(lines[0].split(",")) == len(lines[1].split(",")) == 5 + 12 + 3


def test_painted_cells_go_to_the_arms_hook_as_row_col(env):
    sent = []
    env.arm.on_cell_painted = lambda cell: sent.append(cell) or True
    env.reset(seed=0)
    env.step(RIGHT)
    env.step(DOWN)
    assert sent == [(8, 1), (9, 1)]


def test_yarp_sends_painted_cells_to_the_painting_screen_as_col_row():
    arm = make_arm("yarp")  # built, not connected: YARP itself is not imported
    sent = []
    arm.publish_cell = lambda col, row: sent.append((col, row)) or True
    assert arm.on_cell_painted((8, 1)) is True
    assert sent == [(1, 8)]


def test_a_missing_painting_screen_is_asked_for_once(env):
    calls = []
    env.arm.on_cell_painted = lambda cell: calls.append(cell) and False
    env.reset(seed=0)
    env.step(RIGHT)
    env.step(RIGHT)
    assert calls == [(8, 1)]
