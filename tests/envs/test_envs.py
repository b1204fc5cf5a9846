import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import npst_robot  # noqa: F401  (registers the envs)
from npst_robot.envs import make_env
from npst_robot.envs.catch_ball import CatchBallEnv
from npst_robot.envs.grid_paint import DOWN, RIGHT, UP, GridPaintEnv


@pytest.mark.parametrize("env_id", ["npst/CatchBall-v0", "npst/GridPaint-v0"])
@pytest.mark.parametrize("render_mode", [None, "rgb_array", "ansi"])
def test_check_env_passes(env_id, render_mode):
    env = gymnasium.make(env_id, render_mode=render_mode)
    check_env(env.unwrapped, skip_render_check=render_mode is None)


@pytest.mark.parametrize("scenario,frames,shape", [
    ("catch", 4, (4, 80, 80)), ("catch", 1, (1, 80, 80)),
    ("grid", 4, (4, 16, 16)), ("grid", 1, (1, 16, 16)),
])
def test_frame_stacking_shapes_and_order(scenario, frames, shape):
    env = make_env(scenario, frames=frames)
    obs, _ = env.reset(seed=3)
    assert obs.shape == shape
    # at reset every slot holds the first frame
    assert all(np.array_equal(obs[0], obs[i]) for i in range(frames))
    raw = [env.unwrapped._observation()]
    for _ in range(5):
        obs, *_ = env.step(1)
        raw.append(env.unwrapped._observation())
    assert np.array_equal(obs[-1], raw[-1])  # newest frame last
    if frames == 4:
        assert np.array_equal(obs[0], raw[-4])


@pytest.mark.parametrize("scenario", ["catch", "grid"])
def test_reset_seed_is_deterministic(scenario):
    def run(seed):
        env = make_env(scenario)
        env.reset(seed=seed)
        rng = np.random.default_rng(0)
        states = [env.unwrapped.state.to_array()]
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
            states.append(env.unwrapped.state.to_array())
            done = term or trunc
        return np.array(states)

    assert np.array_equal(run(11), run(11))
    if scenario == "catch":  # the ball's column is random
        cols = {int(run(s)[0, 1]) for s in range(12)}
        assert len(cols) > 3


def test_catch_ball_rules():
    env = CatchBallEnv()
    env.reset(seed=0)
    s0 = env.state
    assert s0.ball_row == 0 and s0.paddle == 20
    steps = 0
    term = False
    while not term:
        _, reward, term, trunc, info = env.step(0)
        steps += 1
        assert not trunc
    assert steps == 39
    assert info["win"] == (abs(s0.ball_col - 20) <= 2)
    assert reward == (1.0 if info["win"] else -1.0)
    # paddle clips at the left border: centre never below 2
    env.reset(seed=0)
    for _ in range(30):
        env.step(1)
    assert env.state.paddle == 2


def test_catch_ball_observation_pixels():
    env = CatchBallEnv()
    obs, _ = env.reset(seed=5)
    s = env.state
    assert obs.dtype == np.uint8 and obs.shape == (80, 80)
    assert obs[0:2, 2 * s.ball_col: 2 * s.ball_col + 2].min() == 255
    assert obs[78:80, 2 * 18: 2 * 23].min() == 255  # paddle cells 18..22
    assert obs.sum() == 255 * 4 * (1 + 5)


def test_grid_paint_rules_and_observation():
    env = GridPaintEnv()
    obs, _ = env.reset(seed=0)
    assert (env.state.row, env.state.col) == (8, 0)
    assert obs[8, 0] == 1.0 and np.isclose(obs[8, 15], 0.3)
    obs, _, term, trunc, info = env.step(UP)
    assert (info["row"], info["col"]) == (7, 0)
    assert np.isclose(obs[8, 0], 0.6) and obs[7, 0] == 1.0
    env.step(2)  # left into the wall: no move
    assert (env.state.row, env.state.col) == (7, 0)
    env.step(DOWN)
    for _ in range(14):
        _, _, term, trunc, info = env.step(RIGHT)
    assert not term
    _, reward, term, trunc, info = env.step(RIGHT)
    assert term and not trunc and reward == 1.0 and info["win"] and info["partial_win"]


def test_grid_paint_truncates_after_60_steps():
    env = GridPaintEnv()
    env.reset(seed=0)
    for i in range(60):
        _, _, term, trunc, _ = env.step(UP)
        assert not term
        assert trunc == (i == 59)
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(UP)


@pytest.mark.parametrize("kwargs,match", [
    (dict(size=-3), "size"),
    (dict(target=(8, 16)), "target .* outside"),
    (dict(start=(-1, 0)), "start .* outside"),
    (dict(max_steps=0), "max_steps"),
    (dict(start=(8, 15)), "differ"),
])
def test_grid_paint_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GridPaintEnv(**kwargs)


@pytest.mark.parametrize("kwargs,match", [
    (dict(grid_size=-40), "grid_size"),
    (dict(paddle_width=4), "odd"),
    (dict(paddle_width=41), "smaller"),
    (dict(cell_px=0), "cell_px"),
])
def test_catch_ball_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CatchBallEnv(**kwargs)


def test_invalid_action_and_render_mode():
    env = GridPaintEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action"):
        env.step(7)
    with pytest.raises(ValueError, match="render_mode"):
        GridPaintEnv(render_mode="human")


def test_renderings():
    env = GridPaintEnv(render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    lines = text.splitlines()
    assert len(lines) == 16 and lines[8][0] == "@" and lines[8][15] == "T"
    env = GridPaintEnv(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    assert tuple(img[8 * 16 + 3, 3]) == (255, 255, 255)


def test_grid_paint_start_option():
    env = GridPaintEnv()
    env.reset(seed=0, options={"start": (3, 0)})
    assert tuple(env.state.to_array()) == (3, 0) and env.state.painted[3, 0]
    env.step(RIGHT)
    assert tuple(env.state.to_array()) == (3, 1)
    env.reset(seed=0)  # without the option: the config's start again
    assert tuple(env.state.to_array()) == (8, 0) and not env.state.painted[3, 0]
    for bad, match in (((16, 0), "inside"), ((1,), "inside"), ((True, 0), "inside"), ((8, 15), "target")):
        with pytest.raises(ValueError, match=match):
            env.reset(options={"start": bad})


def test_catch_column_seeds_start_the_ball_in_each_column():
    from npst_robot.envs.catch_ball import CatchBallEnv

    env = CatchBallEnv(grid_size=12)
    seeds = env.column_seeds(500)
    assert len(seeds) == 12 and min(seeds) >= 500
    assert [env.reset(seed=s)[1]["ball_col"] for s in seeds] == list(range(12))
    for col, s in enumerate(seeds):  # each is the first seed from 500 on with its column
        assert all(env.reset(seed=t)[1]["ball_col"] != col for t in range(500, s))
