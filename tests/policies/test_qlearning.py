import numpy as np
import pytest
import torch

from npst_robot.envs.latent import latent_space
from npst_robot.policies.agent import CODECS, QPolicy, run_episode
from npst_robot.policies.qlearning import QLearningConfig, TrainingError, scale_reward, train_qnet


def test_grid_codec_is_exact():
    values = np.array([0.0, 0.3, 0.6, 1.0], dtype=np.float32)
    codes = CODECS["grid"].encode(values)
    assert codes.dtype == np.uint8 and list(codes) == [0, 3, 6, 10]
    assert torch.equal(CODECS["grid"].decode(codes), torch.as_tensor(values))


def test_reward_shift_follows_how_demos_end():
    r = np.array([2.0, -1.0, 0.5])
    assert np.allclose(scale_reward(r, True), [0.0, -1.0, -0.5])
    assert np.allclose(scale_reward(r, False), [1.0, 0.0, 0.5])
    with pytest.raises(TrainingError, match="constant"):
        scale_reward(np.ones(3), False)
    with pytest.raises(TrainingError, match="NaN"):
        scale_reward(np.array([1.0, np.nan]), False)


def test_a_generic_style_trains_on_its_reward_s_own_mdp_where_the_preset_asks():
    from npst_robot.envs.latent import generic_latent
    from npst_robot.policies.qlearning import training_mdp

    generic, paper = generic_latent("grid", "dip"), latent_space("grid", "nervous")
    r = np.linspace(-3.0, 1.0, generic.n_states)
    irl, shifted = QLearningConfig(gamma=0.99, style_mdp="irl"), QLearningConfig(gamma=0.99)
    table, gamma, kind = training_mdp("dip", generic, r, True, irl, 0.9)
    assert kind == "irl" and gamma == 0.9 and np.allclose(table, r / 4.0)  # its range, not shifted: signs kept
    table, gamma, kind = training_mdp("dip", generic, r, True, shifted, 0.9)
    assert kind == "shifted" and gamma == 0.99 and table.min() == 0.0 and table.max() == 1.0
    pr = np.linspace(0.0, 1.0, paper.n_states)
    assert training_mdp("nervous", paper, pr, False, irl, 0.9)[2] == "shifted"  # the paper's latents: as shipped
    assert training_mdp("content", generic, r, True, irl, 0.9)[2] == "shifted"
    assert training_mdp("dip", generic, r, True, irl, None)[2] == "shifted"  # a reward that does not say its gamma
    with pytest.raises(ValueError, match="style_mdp"):
        QLearningConfig(style_mdp="other")


@pytest.mark.parametrize("arch", ["dqn", "sqn", "drqn"])
def test_tiny_budget_training_runs_and_is_deterministic(arch):
    L = latent_space("grid", "fall")
    cfg = QLearningConfig(exploration_episodes=2, training_episodes=2, replay_size=500, batch_size=8,
                          target_update_every=20)
    a = train_qnet("grid", "fall", arch, L.features[:, 0], False, cfg, seed=1, latent=L)
    b = train_qnet("grid", "fall", arch, L.features[:, 0], False, cfg, seed=1, latent=L)
    assert len(a.curve) == 4 and a.summary["env_steps"] == 240
    assert not np.isnan(a.curve[-1]["loss"])
    for (ka, va), (kb, vb) in zip(a.net.state_dict().items(), b.net.state_dict().items()):
        assert torch.equal(va, vb), ka


def test_learns_fall_quickly():
    """A short run on the indicator reward of the bottom row must find the bottom row."""
    L = latent_space("grid", "fall")
    cfg = QLearningConfig(exploration_episodes=5, training_episodes=40, lr=1e-3, epsilon_start=0.5,
                          epsilon_end=0.05, replay_size=5000, target_update_every=200)
    res = train_qnet("grid", "fall", "dqn", L.features[:, 0], False, cfg, seed=0, latent=L)
    ep = run_episode(QPolicy(res.net, "dqn", "grid"), seed=0)
    assert ep["states"][-1][0] == 15


def test_nan_loss_stops_with_clear_error():
    L = latent_space("grid", "fall")
    cfg = QLearningConfig(exploration_episodes=1, training_episodes=3, lr=1e30, replay_size=500, batch_size=8)
    with pytest.raises(TrainingError, match="loss became|weights"):
        train_qnet("grid", "fall", "sqn", L.features[:, 0] * 1e30, False, cfg, seed=0, latent=L)


def test_wrong_reward_size_is_refused():
    with pytest.raises(TrainingError, match="reward table has 10 entries"):
        train_qnet("grid", "fall", "dqn", np.arange(10.0), False, QLearningConfig(), latent=latent_space("grid", "fall"))


def test_preset_loading_and_validation(tmp_path):
    cfg = QLearningConfig.from_preset("paper", "grid")
    assert cfg.lr == 1e-6 and cfg.training_episodes == 5000 and cfg.replay_size == 50000
    assert QLearningConfig.from_preset("paper", "catch").epsilon_start == 0.1
    bad = tmp_path / "bad.toml"
    bad.write_text("[qlearning.grid]\nlr = 1e-3\nwarp = 9\n")
    with pytest.raises(ValueError, match=r"bad\.toml: unknown keys in \[qlearning.grid\]: qlearning.grid.warp"):
        QLearningConfig.from_preset(str(bad), "grid")
    with pytest.raises(ValueError, match="unknown preset"):
        QLearningConfig.from_preset("slow", "grid")


def test_a_per_architecture_table_sets_that_architecture_only(tmp_path):
    from npst_robot.policies.preset_check import check_preset

    path = tmp_path / "arch.toml"
    path.write_text('extends = "fast"\n[qlearning.catch]\nlr = 1e-3\ntarget_update_every = 700\n'
                    "[qlearning.catch.sqn]\ntarget_update_every = 100\n")
    sqn = QLearningConfig.from_preset(str(path), "catch", "sqn")
    assert (sqn.lr, sqn.target_update_every) == (1e-3, 100)
    for arch in ("dqn", "drqn", None):
        assert QLearningConfig.from_preset(str(path), "catch", arch).target_update_every == 700
    check_preset(str(path))
    path.write_text('extends = "fast"\n[qlearning.catch.sqn]\ntarget_update_evry = 100\n')
    with pytest.raises(ValueError, match=r"unknown keys in \[qlearning.catch.sqn\]: qlearning.catch.sqn.target_update_evry"):
        QLearningConfig.from_preset(str(path), "catch", "sqn")
    with pytest.raises(ValueError, match=r"qlearning.catch.sqn.target_update_evry"):
        check_preset(str(path))  # found up front, whatever the command
    path.write_text("[qlearning.catch.sqm]\nlr = 1e-3\n")
    with pytest.raises(ValueError, match=r"unknown keys in \[qlearning.catch\]: qlearning.catch.sqm"):
        QLearningConfig.from_preset(str(path), "catch", "dqn")
    path.write_text("[qlearning.catch.sqn]\ntarget_update_every = -1\n")
    with pytest.raises(ValueError, match="target_update_every"):
        QLearningConfig.from_preset(str(path), "catch", "sqn")


def test_write_curve_writes_every_column(tmp_path):
    from npst_robot.policies import curves, qlearning

    assert qlearning.write_curve is curves.write_curve
    rows = [{"episode": 0, "return": 1.0, "loss": float("nan")}, {"episode": 1, "return": 2.0, "loss": 0.5, "win": 1}]
    curves.write_curve(rows, tmp_path / "c.csv")
    assert (tmp_path / "c.csv").read_text().splitlines() == ["episode,return,loss,win", "0,1.0,nan,", "1,2.0,0.5,1"]


@pytest.mark.parametrize("arch", ["dqn", "sqn", "drqn"])
def test_training_action_is_acts_choice_with_the_same_draws_and_fewer_forward_passes(arch):
    from npst_robot.envs import make_env
    from npst_robot.policies.qnets import build_qnet, default_frames

    env = make_env("grid")
    torch.manual_seed(0)
    net = build_qnet(arch, (default_frames(arch), *env.observation_space.shape[-2:]), env.action_space.n).eval()
    calls = []
    net.register_forward_hook(lambda *_: calls.append(1))
    picked = {}
    for how in ("act", "action"):
        policy, rng = QPolicy(net, arch, "grid"), np.random.default_rng(7)
        obs, _ = env.reset(seed=0)
        policy.observe(obs)
        calls.clear()
        actions = []
        for t in range(40):
            eps = 1.0 - t / 40
            a = policy.act(eps, rng)[0] if how == "act" else policy.action(eps, rng, env.action_space.n)
            actions.append(a)
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                obs, _ = env.reset(seed=t)
                policy.reset()
            policy.observe(obs)
        picked[how] = (actions, rng.random(), len(calls))
    assert picked["action"][:2] == picked["act"][:2]       # same actions, generator left in the same state
    assert picked["act"][2] == 40
    if arch == "drqn":
        assert picked["action"][2] == 40                   # the hidden state follows every step
    else:
        assert 5 < picked["action"][2] < 35                # the random steps ran no forward pass
