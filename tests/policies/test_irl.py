"""MaxEnt Deep IRL: its objective on the shipped demos, reward recovery on a known MDP,
soft value iteration and visitation frequencies against brute force, reward files, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from scipy.stats import spearmanr

from npst_robot.envs.demos import DemoError, load_demo_set
from npst_robot.envs.latent import LatentSpace, latent_space
from npst_robot.policies import irl
from npst_robot.policies.presets import load_preset

# --------------------------------------------------------------------------- (a) shipped demos

# The fast preset's config with 40 iterations (its 100 take longer than a unit test should;
# docs/irl.md gives the whole curve). By 40 every set is within a few % of the initial gap.
SHIPPED = [("grid", "content"), ("grid", "nervous"), ("grid", "fall"), ("catch", "content")]
TEST_ITERATIONS = 40


@pytest.fixture(scope="module")
def shipped_results():
    return {pair: irl.learn_reward(*pair, preset="fast", iterations=TEST_ITERATIONS, seed=0)
            for pair in SHIPPED}


@pytest.mark.parametrize("pair", SHIPPED, ids=lambda p: "-".join(p))
def test_feature_gap_falls_on_shipped_demos(shipped_results, pair):
    res = shipped_results[pair]
    gaps = res.feature_gap_l2
    assert len(gaps) == TEST_ITERATIONS + 1
    assert gaps[0] > 0.5  # the untrained reward's policy does not already match the demos
    assert gaps[-1] <= 0.2 * gaps[0], gaps
    assert all(math.isfinite(g) for g in gaps)


@pytest.mark.parametrize("pair", SHIPPED, ids=lambda p: "-".join(p))
def test_reward_prefers_the_feature_the_demos_show_more(shipped_results, pair):
    res = shipped_results[pair]
    latent = latent_space(*pair)
    on = latent.features[:, 0] > 0.5
    first = res.history[0]
    implied = np.sign(first["feature_expectation_demo"][0] - first["feature_expectation_policy"][0])
    learned = np.sign(res.reward[on].mean() - res.reward[~on].mean())
    assert implied != 0 and learned == implied
    if pair == ("grid", "content"):  # with the description input: the target is the best cell
        assert int(np.argmax(res.reward)) == int(np.nonzero(on)[0][0])


def test_demos_terminate_and_provenance(shipped_results):
    assert shipped_results[("grid", "content")].demos_terminate is True  # every demo reaches the target
    assert shipped_results[("grid", "fall")].demos_terminate is False  # truncated at 60 steps
    assert shipped_results[("catch", "content")].demos_terminate is True
    res = shipped_results[("grid", "nervous")]
    assert res.horizon == 61 and res.transitions_outside_model == 0
    assert len(res.demo_files) == 5 and all(d["sha256"].startswith("sha256:") for d in res.demo_files)
    # mu_D sums to the mean demo length in states
    assert res.mu_demo.sum() == pytest.approx(61.0)


# --------------------------------------------------------------------------- (b) known reward


def _grid_mdp(n: int = 5) -> LatentSpace:
    S = n * n
    r, c = np.divmod(np.arange(S), n)
    moves = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]
    nxt = np.stack([np.clip(r + dr, 0, n - 1) * n + np.clip(c + dc, 0, n - 1) for dr, dc in moves], 1)
    return LatentSpace("toy", "toy", S, len(moves), tuple(f"cell_{i}" for i in range(S)),
                       np.eye(S, dtype=np.float32), (np.stack([r, c], 1) / (n - 1)).astype(np.float32),
                       nxt.astype(np.int64), np.full(S, 1.0 / S), np.zeros(S, dtype=bool), "cell", None)


def _sample_demos(latent, reward, n_demos, horizon, gamma, rng):
    q, v, _, _ = irl.soft_value_iteration(reward, latent.next_state, latent.terminal, gamma)
    pol = irl.soft_policy(q, v)
    s = rng.choice(latent.n_states, size=n_demos, p=latent.initial)
    traj = [s]
    for _ in range(horizon - 1):
        u = rng.random(n_demos)[:, None]
        a = np.minimum((u > pol[s].cumsum(1)).sum(1), latent.n_actions - 1)
        s = latent.next_state[s, a]
        traj.append(s)
    return list(np.stack(traj, 1))


def test_recovers_a_known_reward_from_maxent_demos():
    latent = _grid_mdp(5)
    r, c = np.divmod(np.arange(latent.n_states), 5)
    true = -0.5 * (np.abs(r - 3) + np.abs(c - 1)).astype(np.float64)
    demos = _sample_demos(latent, true, 1000, 12, 0.9, np.random.default_rng(0))
    res = irl.run_irl(latent, demos, irl.IRLConfig(iterations=100), seed=0)
    assert res.feature_gap_l2[-1] < 0.05 * res.feature_gap_l2[0]
    assert int(np.argmax(res.reward)) == int(np.argmax(true))
    assert spearmanr(res.reward, true).statistic > 0.85


# --------------------------------------------------------------------------- (c) brute force


def _tiny_mdp(rng, n=5, n_actions=3, terminal=(3,)):
    nxt = rng.integers(0, n, size=(n, n_actions))
    term = np.zeros(n, dtype=bool)
    term[list(terminal)] = True
    init = rng.random(n)
    return nxt, term, init / init.sum()


def test_soft_value_iteration_matches_brute_force():
    rng = np.random.default_rng(3)
    nxt, term, _ = _tiny_mdp(rng)
    reward = rng.normal(size=len(term))
    gamma = 0.8
    v = [0.0] * len(term)
    for _ in range(3000):  # plain Python reference, to full convergence
        v = [reward[s] if term[s] else
             math.log(sum(math.exp(reward[s] + gamma * v[nxt[s, a]]) for a in range(nxt.shape[1])))
             for s in range(len(term))]
    q, v_fast, sweeps, converged = irl.soft_value_iteration(reward, nxt, term, gamma, tolerance=1e-12,
                                                            max_iterations=5000)
    assert converged and sweeps < 5000
    np.testing.assert_allclose(v_fast, v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(q[~term], reward[~term, None] + gamma * np.asarray(v)[nxt[~term]], atol=1e-9)
    pol = irl.soft_policy(q, v_fast)
    np.testing.assert_allclose(pol.sum(1), 1.0)
    # a warm start converges to the same values
    _, v_warm, _, _ = irl.soft_value_iteration(reward, nxt, term, gamma, 1e-12, 5000, v0=v_fast + 3.0)
    np.testing.assert_allclose(v_warm, v, atol=1e-9)


def test_visitation_frequencies_match_path_enumeration():
    rng = np.random.default_rng(5)
    nxt, term, init = _tiny_mdp(rng, n=4, n_actions=2, terminal=(2,))
    pol = rng.random(nxt.shape)
    pol /= pol.sum(1, keepdims=True)
    horizon = 5
    # reference: expand every action path; each path prefix carries its probability
    ref = np.zeros(len(term))
    frontier = [(init[s], s) for s in range(len(term))]
    for t in range(horizon):
        new = []
        for p, s in frontier:
            ref[s] += p
            if term[s] or t == horizon - 1:
                continue
            new.extend((p * pol[s, a], nxt[s, a]) for a in range(nxt.shape[1]))
        frontier = new
    got = irl.expected_svf(pol, nxt, init, term, horizon)
    np.testing.assert_allclose(got, ref, atol=1e-12)
    assert got.sum() < horizon  # mass that reached the terminal state left


@pytest.mark.parametrize("pair", [("grid", "nervous"), ("catch", "content"), ("catch", "fall")])
def test_visitation_conserves_mass_without_terminals(pair):
    latent = latent_space(*pair)
    assert not latent.terminal.any()
    rng = np.random.default_rng(0)
    pol = rng.random((latent.n_states, latent.n_actions))
    pol /= pol.sum(1, keepdims=True)
    svf = irl.expected_svf(pol, latent.next_state, latent.initial, latent.terminal, 40)
    assert svf.min() >= 0 and svf.sum() == pytest.approx(40.0, rel=1e-12)


def test_terminal_mass_is_counted_once():
    latent = latent_space("grid", "content")
    target = int(np.nonzero(latent.terminal)[0][0])
    pol = np.zeros((latent.n_states, 4))
    pol[:, 3] = 1.0  # always right: start (8, 0) reaches the target (8, 15) at step 15
    svf = irl.expected_svf(pol, latent.next_state, latent.initial, latent.terminal, 30)
    assert svf[target] == pytest.approx(1.0) and svf.sum() == pytest.approx(16.0)


def test_demo_svf_is_the_mean_count():
    mu = irl.demo_svf([np.array([0, 1, 1]), np.array([2, 1])], 4)
    np.testing.assert_allclose(mu, [0.5, 1.5, 0.5, 0.0])


# --------------------------------------------------------------------------- bad input


def test_bad_demos_are_refused():
    latent = latent_space("grid", "fall")
    cfg = irl.IRLConfig(iterations=1)
    with pytest.raises(ValueError, match="no demonstrations"):
        irl.run_irl(latent, [], cfg)
    with pytest.raises(ValueError, match="out of range"):
        irl.run_irl(latent, [np.array([0, 1, 256])], cfg)
    with pytest.raises(ValueError, match="integers"):
        irl.run_irl(latent, [np.array([0.0, 1.0])], cfg)
    catch_eps = load_demo_set("catch", "content")
    with pytest.raises(ValueError, match="scenario 'catch'"):
        irl.episodes_to_indices(latent, catch_eps)
    with pytest.raises(ValueError, match="behaviour 'content'"):
        irl.episodes_to_indices(latent, load_demo_set("grid", "content"))


def test_missing_demo_set(tmp_path):
    with pytest.raises(DemoError, match="no demonstrations"):
        irl.learn_reward("grid", "fall", iterations=1, demos_root=tmp_path)


def test_non_finite_rewards_are_refused():
    base = latent_space("grid", "fall")
    feats = base.features.copy()
    feats[3] = np.nan
    bad = LatentSpace(**{**base.__dict__, "features": feats})
    with pytest.raises(ValueError, match="non-finite"):
        irl.run_irl(bad, [np.array([0, 1, 2])], irl.IRLConfig(iterations=1))


def test_config_from_presets():
    fast = irl.IRLConfig.from_preset("fast", "grid", "content")
    paper = irl.IRLConfig.from_preset(load_preset("paper"), "catch", "nervous")
    assert fast.use_description and fast.iterations == load_preset("fast").data["irl"]["iterations"]["grid_content"]
    assert paper.iterations == 2 and paper.gamma == 0.9 and paper.lr == 0.01
    assert irl.IRLConfig.from_preset("paper", "grid", "fall", iterations=7, lr=None).iterations == 7
    with pytest.raises(ValueError, match="unknown field"):
        irl.IRLConfig.from_preset("fast", "grid", "fall", learning_rate=1.0)
    with pytest.raises(ValueError, match="gamma"):
        irl.IRLConfig(gamma=1.0)
    with pytest.raises(ValueError, match="optimizer"):
        irl.IRLConfig(optimizer="rmsprop")


# --------------------------------------------------------------------------- (d) files


@pytest.fixture(scope="module")
def small_result():
    return irl.learn_reward("grid", "fall", preset="fast", iterations=3, seed=1)


def test_save_load_round_trip(small_result, tmp_path):
    out = irl.save_reward(small_result, tmp_path / "r")
    table = irl.load_reward(out)
    np.testing.assert_array_equal(table.reward, small_result.reward)
    assert table.reward.dtype == np.float32 and table.reward.shape == (256,)
    meta = table.metadata
    assert (meta["scenario"], meta["behaviour"], meta["preset"], meta["seed"]) == ("grid", "fall", "fast", 1)
    assert meta["n_states"] == 256 and meta["feature_names"] == ["bottom_row"]
    assert table.demos_terminate is False and len(meta["demo_files"]) == 5
    assert [h["feature_gap_l2"] for h in meta["history"]] == small_result.feature_gap_l2
    assert meta["config"]["iterations"] == 3
    net = table.net()
    x = torch.from_numpy(irl.net_inputs(latent_space("grid", "fall"), False))
    with torch.no_grad():
        np.testing.assert_allclose(net(x).numpy(), small_result.reward, atol=1e-6)
    with pytest.raises(FileExistsError, match="overwrite"):
        irl.save_reward(small_result, out)
    irl.save_reward(small_result, out, overwrite=True)


def test_load_refuses_bad_files(small_result, tmp_path):
    from safetensors.torch import load as st_load
    from safetensors.torch import save as st_save

    with pytest.raises(ValueError, match="irl.json.*no such file"):
        irl.load_reward(tmp_path / "absent")
    out = irl.save_reward(small_result, tmp_path / "nan")
    tensors = st_load((out / "reward.safetensors").read_bytes())
    tensors["reward"][5] = float("nan")
    (out / "reward.safetensors").write_bytes(st_save(tensors))
    with pytest.raises(ValueError, match="checksum"):
        irl.load_reward(out)
    meta = json.loads((out / "irl.json").read_text())
    meta.pop("reward_sha256")
    (out / "irl.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"reward.safetensors: field 'reward': 1 non-finite"):
        irl.load_reward(out)
    # a table that does not fit the latent space
    wrong = irl.IRLResult(**{**small_result.__dict__, "reward": np.zeros(100, np.float32), "n_states": 100})
    out2 = irl.save_reward(wrong, tmp_path / "size")
    with pytest.raises(ValueError, match="100 states, but the grid/fall latent space has 256"):
        irl.load_reward(out2)
    out3 = irl.save_reward(small_result, tmp_path / "other")
    with pytest.raises(ValueError, match="field 'behaviour'"):
        irl.load_reward(out3, latent=latent_space("grid", "nervous"))
    (out3 / "irl.json").write_text('{"format": "npst-robot-irl-reward", "form')
    with pytest.raises(ValueError, match="irl.json: field '<file>': not valid JSON"):
        irl.load_reward(out3)


# --------------------------------------------------------------------------- (e) CLI


def test_cli_json_on_grid(tmp_path, capsys):
    from npst_robot.app.cli.main import main

    out = tmp_path / "grid-content"
    argv = ["irl", "--scenario", "grid", "--behaviour", "content", "--iterations", "2",
            "--out", str(out), "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"scenario", "behaviour", "preset", "iterations", "feature_gap_l2",
                        "reward_min", "reward_max", "out_dir", "demo_files", "excluded_demos"}
    assert (doc["scenario"], doc["behaviour"], doc["preset"], doc["iterations"]) == ("grid", "content", "fast", 2)
    assert len(doc["feature_gap_l2"]) == 3 and doc["reward_min"] <= doc["reward_max"]
    assert irl.load_reward(doc["out_dir"]).metadata["config"]["iterations"] == 2
    assert main(argv) == 1  # refuses to overwrite
    assert "already exists" in capsys.readouterr().err
    assert main(argv + ["--overwrite"]) == 0


def test_cli_exit_status_on_bad_usage_and_data(tmp_path, capsys):
    from npst_robot.app.cli.main import main

    base = ["irl", "--scenario", "grid", "--behaviour", "fall", "--out", str(tmp_path / "o")]
    assert main(base + ["--preset", "nope"]) == 2
    assert main(base + ["--demos", str(tmp_path / "none")]) == 1
    assert "no demonstrations" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_learn_reward_reports_each_evaluation_and_draws_no_bar(capsys):
    seen = []
    irl.learn_reward("grid", "fall", iterations=2, progress=seen.append)
    assert [rec["iteration"] for rec in seen] == [0, 1, 2]
    assert capsys.readouterr().err == ""


def test_reward_files_live_in_reward_io():
    from npst_robot.policies import reward_io, reward_net

    assert (irl.save_reward, irl.load_reward, irl.RewardTable) == (
        reward_io.save_reward, reward_io.load_reward, reward_io.RewardTable)
    assert irl.RewardNet is reward_net.RewardNet and not hasattr(irl, "default_reward_dir")
