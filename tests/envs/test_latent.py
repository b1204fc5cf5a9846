import numpy as np
import pytest

from npst_robot.envs import make_env
from npst_robot.envs.catch_ball import CatchBallState
from npst_robot.envs.latent import latent_space

PAIRS = [(s, b) for s in ("catch", "grid") for b in ("content", "nervous", "fall")]


@pytest.mark.parametrize("scenario,behaviour,n", [
    ("catch", "content", 40 * 36), ("catch", "nervous", 36 ** 3), ("catch", "fall", 36 ** 3),
    ("grid", "content", 256), ("grid", "nervous", 16 ** 3), ("grid", "fall", 256),
])
def test_sizes_and_shapes(scenario, behaviour, n):
    L = latent_space(scenario, behaviour)
    assert L.n_states == n
    assert L.features.shape == (n, 1) and L.features.dtype == np.float32
    assert L.next_state.shape == (n, L.n_actions)
    assert L.next_state.min() >= 0 and L.next_state.max() < n
    assert np.isclose(L.initial.sum(), 1.0)
    assert L.description.shape[0] == n and 0 <= L.description.min() and L.description.max() <= 1


@pytest.mark.parametrize("scenario,behaviour", PAIRS)
def test_table_agrees_with_stepping_the_real_env(scenario, behaviour):
    """From many random histories, next_state[s, a] equals the latent of the env after a."""
    L = latent_space(scenario, behaviour)
    rng = np.random.default_rng(1)
    checked = 0
    for episode in range(25):
        env = make_env(scenario)
        env.reset(seed=episode)
        history = [env.unwrapped.state.to_array()]
        done = False
        while not done:
            a = int(rng.integers(env.action_space.n))
            s = L.index(history)
            _, _, term, trunc, _ = env.step(a)
            history.append(env.unwrapped.state.to_array())
            assert L.next_state[s, a] == L.index(history), (history[-2:], a)
            checked += 1
            done = term or trunc
    assert checked > 500


@pytest.mark.parametrize("scenario,behaviour", PAIRS)
def test_initial_distribution_matches_env_resets(scenario, behaviour):
    L = latent_space(scenario, behaviour)
    support = set(np.nonzero(L.initial)[0])
    for seed in range(30):
        env = make_env(scenario)
        env.reset(seed=seed)
        assert L.index([env.unwrapped.state.to_array()]) in support


def test_features_mean_what_they_say():
    L = latent_space("grid", "nervous")
    h = np.array([[8, 0], [7, 0], [8, 0]])
    assert L.phi(L.index(h))[0] == 1.0
    assert L.phi(L.index(h[:2]))[0] == 0.0
    L = latent_space("grid", "fall")
    assert L.phi(L.index([[15, 3]]))[0] == 1.0 and L.phi(L.index([[14, 3]]))[0] == 0.0
    L = latent_space("grid", "content")
    assert L.phi(L.index([[8, 15]]))[0] == 1.0 and L.terminal[8 * 16 + 15]
    L = latent_space("catch", "fall")
    assert L.phi(L.index([[0, 5, 20], [1, 5, 19]]))[0] == 1.0
    assert L.phi(L.index([[0, 5, 20], [1, 5, 21]]))[0] == 0.0
    L = latent_space("catch", "content")
    assert L.phi(L.index([CatchBallState(3, 22, 20, 3).to_array()]))[0] == 1.0
    assert L.phi(L.index([CatchBallState(3, 23, 20, 3).to_array()]))[0] == 0.0


def test_indices_pads_short_histories():
    L = latent_space("catch", "nervous")
    idx = L.indices([[0, 0, 20], [1, 0, 21], [2, 0, 20]])
    p = 20 - 2
    assert idx[0] == (p * 36 + p) * 36 + p
    assert idx[2] == (p * 36 + (p + 1)) * 36 + p


def test_custom_grid_size():
    L = latent_space("grid", "content", size=8, start=(4, 0), target=(4, 7))
    assert L.n_states == 64 and L.features[4 * 8 + 7, 0] == 1.0
