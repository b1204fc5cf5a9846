"""The generic latent (envs/latent.py, kind "moves"): position plus the last k moves, for any style."""

import numpy as np
import pytest

from npst_robot.envs import make_env
from npst_robot.envs.latent import generic_latent, latent_space, latent_spec


def _random_episode(scenario, seed, steps=40):
    env = make_env(scenario)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    states, actions = [env.unwrapped.state.to_array()], []
    for _ in range(steps):
        a = int(rng.integers(env.action_space.n))
        _, _, term, trunc, _ = env.step(a)
        actions.append(a)
        states.append(env.unwrapped.state.to_array())
        if term or trunc:
            break
    return np.asarray(states), actions


@pytest.mark.parametrize("scenario,moves,n", [("grid", 2, 256 * 25), ("grid", 1, 256 * 5), ("catch", 2, 36 * 9),
                                               ("catch", 3, 36 * 27)])
def test_the_table_follows_every_step_of_a_real_episode(scenario, moves, n):
    latent = generic_latent(scenario, "anything", moves=moves)
    assert latent.n_states == n and latent.features.shape[0] == n
    for seed in range(5):
        states, actions = _random_episode(scenario, seed)
        idx = latent.indices(states)
        assert latent.initial[idx[0]] == 1.0
        for t, a in enumerate(actions):
            assert latent.next_state[idx[t], a] == idx[t + 1], (seed, t)


def test_the_features_are_one_hot_moves_and_position():
    states = np.array([[8, 0], [7, 0], [8, 0], [8, 1]])  # up, down, right
    with_columns = generic_latent("grid", "x", moves=2, columns=True)
    assert np.all(with_columns.features.sum(1) == 3)  # one move pattern, one row, one column
    idx = with_columns.indices(states)
    names = with_columns.feature_names
    assert [names[j] for j in np.nonzero(with_columns.features[idx[2]])[0]] == ["moves_01", "row_8", "col_0"]
    latent = generic_latent("grid", "x", moves=2)  # the default ([irl] generic_columns = false): no column
    assert np.all(latent.features.sum(1) == 2)  # one move pattern, one row
    idx = latent.indices(states)
    names = latent.feature_names
    on = [names[j] for j in np.nonzero(latent.features[idx[2]])[0]]
    assert on == ["moves_01", "row_8"]  # up then down, in row 8
    blocked = latent.indices(np.array([[0, 0], [0, 0]]))  # up against the wall: no move
    assert [names[j] for j in np.nonzero(latent.features[blocked[1]])[0]][0] == "moves_44"


def test_the_spec_picks_the_latent_and_refuses_a_paper_latent_a_style_does_not_have():
    assert latent_space("grid", "nervous").kind == "row3"  # the registry: nervous keeps the paper's
    assert latent_space("grid", "nervous", spec={"kind": "generic", "moves": 2}).kind == "moves"
    assert latent_spec("grid", "content", "generic") == {"kind": "paper"}  # the task's latent, always
    with pytest.raises(ValueError, match="no hand-made"):
        latent_space("grid", "sway", spec={"kind": "paper"})
    with pytest.raises(ValueError, match="moves must be"):
        latent_spec("grid", "nervous", "generic", moves=7)


@pytest.mark.parametrize("moves", [1, 2, 3])
def test_the_latest_window_of_states_gives_the_same_latent_as_the_whole_history(moves):
    """Q-learning looks up the reward from the last ``window`` states only."""
    latent = generic_latent("grid", "x", moves=moves)
    states, _ = _random_episode("grid", 7)
    full = latent.indices(states)
    for t in range(len(states)):
        assert latent.index(states[max(0, t + 1 - latent.window): t + 1]) == full[t]
