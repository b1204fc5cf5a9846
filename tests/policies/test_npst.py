"""NPST (Algorithm 1) on freshly built grid nets: what each knob does, bad input."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from npst_robot.policies.agent import QPolicy, run_episode
from npst_robot.policies.npst import NPSTConfig, NPSTError, check_pair, log_csv, npst_transfer
from npst_robot.policies import npst_batch
from npst_robot.policies.presets import Preset
from npst_robot.policies.qnets import build_qnet
from npst_robot.policies.style_step import flat_weights, params_of


def nets(arch, seed=0, size=16, n_actions=4):
    torch.manual_seed(seed)
    frames = 1 if arch == "drqn" else 4
    return (build_qnet(arch, (frames, size, size), n_actions), build_qnet(arch, (frames, size, size), n_actions))


def literal(**kw):
    return NPSTConfig(**kw)


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_full_style_strength_keeps_g_equal_to_s(arch):
    """eta = 1 puts G back on S after every step: NPST then plays S's own episode."""
    c, s = nets(arch)
    res = npst_transfer(c, s, arch, "grid", literal(style_objective="interpolate", eta=1.0))
    ref = run_episode(QPolicy(s, arch, "grid"), seed=0)
    assert np.array_equal(res.states, ref["states"])
    assert np.allclose(flat_weights(params_of(res.net)), flat_weights(params_of(s)))
    assert np.all(res.log["l_style"] > 0) and np.allclose(res.log["l_style_after"], 0, atol=1e-6)


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_without_style_g_learns_the_content_net(arch):
    c, s = nets(arch)
    res = npst_transfer(c, s, arch, "grid", literal(lr=1e-3, style_objective="interpolate", eta=0.0))
    lc = res.log["l_content"]
    assert len(lc) == res.summary["steps"] == 60
    assert lc[-10:].mean() < 0.2 * lc[:3].mean()
    assert np.all(np.diff(res.log["l_style"]) > -1e-6)  # nothing pulls G back toward S


def test_literal_norm_step_lands_on_the_style_weights():
    c, s = nets("sqn")
    res = npst_transfer(c, s, "sqn", "grid", literal(), max_steps=5)
    assert np.all(res.log["l_style"] > 1.0)
    assert np.all(res.log["l_style_after"] < 0.05 * res.log["l_style"])


def test_inputs_are_not_modified_and_the_log_is_complete():
    c, s = nets("dqn")
    before_c, before_s = flat_weights(params_of(c)), flat_weights(params_of(s))
    res = npst_transfer(c, s, "dqn", "grid", NPSTConfig.from_preset("fast", "grid"), max_steps=4)
    assert np.array_equal(flat_weights(params_of(c)), before_c)
    assert np.array_equal(flat_weights(params_of(s)), before_s)
    assert res.log["q_g"].shape == (4, 4) and res.log["q_c"].shape == (4, 4)
    assert res.log["state"].shape == (4, 2) and len(res.states) == 5
    assert res.summary["l_content"] == pytest.approx(res.log["l_content"].mean())
    assert res.summary["l_style"] == pytest.approx(res.log["l_style"].mean())
    # the first acting Q-values are S's own (G starts as a copy of S)
    with torch.no_grad():
        p = QPolicy(s, "dqn", "grid")
        from npst_robot.envs import make_env

        obs, _ = make_env("grid").reset(seed=0)
        p.observe(obs)
        assert np.allclose(res.log["q_g"][0], p.q_values(), atol=1e-6)
    text = log_csv(res.log)
    assert text.splitlines()[0].split(",")[:4] == ["step", "state_0", "state_1", "action"]
    assert len(text.splitlines()) == 5


def test_drqn_window_shorter_than_the_episode():
    c, s = nets("drqn")
    res = npst_transfer(c, s, "drqn", "grid", literal(batch_size=3, style_objective="interpolate", eta=0.5),
                        max_steps=8)
    assert res.summary["steps"] == 8 and np.all(np.isfinite(res.log["l_content"]))


def test_fresh_and_persistent_optimizers_differ():
    c, s = nets("sqn")
    cfg = dict(style_objective="interpolate", eta=0.2)
    a = npst_transfer(c, s, "sqn", "grid", literal(persistent_optimizer=True, **cfg), max_steps=6)
    b = npst_transfer(c, s, "sqn", "grid", literal(persistent_optimizer=False, **cfg), max_steps=6)
    assert a.log["l_style"][0] == pytest.approx(b.log["l_style"][0])  # same first step
    assert not np.allclose(a.log["l_style"][1:], b.log["l_style"][1:])


def test_sgd_content_step():
    c, s = nets("sqn")
    res = npst_transfer(c, s, "sqn", "grid", literal(optimizer="sgd", lr=0.1, style_objective="squared"),
                        max_steps=3)
    assert res.summary["steps"] == 3


def test_catch_runs_on_the_80x80_nets():
    c, s = nets("sqn", size=80, n_actions=3)
    res = npst_transfer(c, s, "sqn", "catch", NPSTConfig.from_preset("fast", "catch"), seed=3, max_steps=3)
    assert res.log["q_g"].shape == (3, 3) and res.summary["steps"] == 3


def test_mismatched_nets_are_refused():
    c, _ = nets("dqn")
    _, s = nets("sqn")
    with pytest.raises(NPSTError, match="ConvQNet|differ"):
        npst_transfer(c, s, "dqn", "grid", max_steps=1)
    c2, _ = nets("drqn")
    with pytest.raises(NPSTError, match="DRQN"):
        npst_transfer(c2, s, "drqn", "grid", max_steps=1)
    with pytest.raises(NPSTError, match="scenario"):
        check_pair({"arch": "dqn", "scenario": "grid", "obs_shape": [4, 16, 16], "n_actions": 4},
                   {"arch": "dqn", "scenario": "catch", "obs_shape": [4, 80, 80], "n_actions": 3})


def test_nan_during_the_transfer_is_an_error():
    c, s = nets("sqn")
    with torch.no_grad():
        next(c.parameters()).fill_(float("nan"))
    with pytest.raises(NPSTError, match="NaN"):
        npst_transfer(c, s, "sqn", "grid", max_steps=2)


@pytest.mark.parametrize("kw, match", [({"eta": 1.5}, "eta"), ({"lr": 0}, "lr"), ({"optimizer": "rmsprop"}, "optimizer"),
                                       ({"style_objective": "gram"}, "style_objective"), ({"batch_size": 0}, "batch")])
def test_config_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        NPSTConfig(**kw)


def _preset(data: dict) -> Preset:
    return Preset(name="x", path=Path("x.toml"), data=data)


def test_presets():
    assert NPSTConfig.from_preset("paper-literal").style_objective == "norm"
    fast = NPSTConfig.from_preset("fast", "grid")
    assert fast.optimizer == "adam" and fast.lr == 0.01 and fast.batch_size == 100
    with pytest.raises(ValueError, match="unknown"):
        NPSTConfig.from_preset(_preset({"npst": {"lr": 0.1, "learning_rate": 1}}))
    assert NPSTConfig.from_preset({"npst": {"lr": 0.1, "grid": {"lr": 0.5}}}, "grid").lr == 0.5


def test_per_style_overrides():
    preset = {"npst": {"lr": 0.1, "eta": 0.2, "grid": {"lr": 0.5, "fall": {"eta": 0.3}}}}
    assert NPSTConfig.from_preset(preset, "grid", style="fall").eta == 0.3
    assert NPSTConfig.from_preset(preset, "grid", style="fall").lr == 0.5
    assert NPSTConfig.from_preset(preset, "grid", style="nervous").eta == 0.2
    assert NPSTConfig.from_preset(preset, "grid").eta == 0.2
    assert NPSTConfig.from_preset(preset, "catch", style="fall").eta == 0.2
    with pytest.raises(ValueError, match=r"x\.toml: unknown keys in \[npst.grid.fall\]: npst.grid.fall.etaa"):
        NPSTConfig.from_preset(_preset({"npst": {"grid": {"fall": {"etaa": 0.3}}}}), "grid", style="fall")


def test_per_arch_overrides():
    preset = {"npst": {"lr": 0.1, "eta": 0.2, "grid": {"fall": {"eta": 0.3, "drqn": {"lr": 0.7}}}}}
    drqn = NPSTConfig.from_preset(preset, "grid", style="fall", arch="drqn")
    assert (drqn.lr, drqn.eta) == (0.7, 0.3)  # the arch table on top of the style table
    assert NPSTConfig.from_preset(preset, "grid", style="fall", arch="dqn").lr == 0.1
    assert NPSTConfig.from_preset(preset, "grid", style="nervous", arch="drqn").lr == 0.1
    assert NPSTConfig.from_preset(preset, "grid", style="fall").lr == 0.1  # no arch: the style table only
    with pytest.raises(ValueError, match=r"x\.toml: unknown keys in \[npst.grid.fall.drqn\]: npst.grid.fall.drqn.lrr"):
        NPSTConfig.from_preset(_preset({"npst": {"grid": {"fall": {"drqn": {"lrr": 1}}}}}),
                               "grid", style="fall", arch="drqn")


def test_shipped_presets_give_every_grid_pair_one_rule():
    """One NPST setting per scenario: no (style, arch) pair of the grid has its own numbers."""
    for name in ("fast", "paper"):
        grid = {NPSTConfig.from_preset(name, "grid", style=st, arch=a) for st in ("nervous", "fall")
                for a in ("dqn", "sqn", "drqn")}
        assert len(grid) == 1
        (rule,) = grid
        assert (rule.style_objective, rule.content_loss, rule.lr) == ("ratio", "advantage", 0.01)
        assert (rule.content_ratio, rule.ratio_schedule, rule.content_recency) == (0.3, "linear", 0.0)
        for style in ("nervous", "fall"):  # catch: the lr scaled to the catch nets' size
            assert NPSTConfig.from_preset(name, "catch", style=style, arch="dqn").lr == 0.0025
    for scenario in ("grid", "catch"):
        literal = NPSTConfig.from_preset("paper-literal", scenario, style="fall", arch="drqn")
        assert (literal.lr, literal.style_objective, literal.content_loss) == (0.01, "norm", "q")


def test_fast_catch_nervous_pairs_have_their_own_style_steps():
    """The fast preset's per-(style, arch) tables: catch nervous SQN eta 0.1, nervous DQN 0.2, the rest the catch rule."""
    catch = {(st, a): NPSTConfig.from_preset("fast", "catch", style=st, arch=a)
             for st in ("nervous", "fall") for a in ("dqn", "sqn", "drqn")}
    assert catch[("nervous", "sqn")].eta == 0.1
    assert catch[("nervous", "dqn")].eta == 0.2
    own = {("nervous", "sqn"), ("nervous", "dqn")}
    assert {c.eta for k, c in catch.items() if k not in own} == {0.07}
    assert dataclasses.replace(catch[("nervous", "sqn")], eta=0.07) == catch[("fall", "sqn")]
    assert dataclasses.replace(catch[("nervous", "dqn")], eta=0.07) == catch[("fall", "dqn")]
    assert NPSTConfig.from_preset("fast", "catch", style="nervous").eta == 0.07  # no arch: no pair table
    assert NPSTConfig.from_preset("paper", "catch", style="nervous", arch="sqn").eta == 0.07


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_content_loss_after_the_style_step_is_logged(arch):
    """l_content_after_style: the loss of the weights G acts with next (after the style step)."""
    c, s = nets(arch)
    res = npst_transfer(c, s, arch, "grid", literal(style_objective="interpolate", eta=1.0), max_steps=4)
    after = res.log["l_content_after_style"]
    assert after.shape == (4,) and np.all(after > 0)
    # eta = 1 puts G back on S: the loss after the style step is S's own at the new state (S's episode)
    ref = run_episode(QPolicy(s, arch, "grid"), seed=0)
    mse_s = np.mean((ref["q"][1:4] - res.log["q_c"][1:4]) ** 2, axis=1)
    assert np.allclose(after[:3], mse_s, rtol=1e-4, atol=1e-6)
    assert res.summary["l_content_after_style"] == pytest.approx(float(np.mean(after)))
    assert "l_content_after_style" in log_csv(res.log).splitlines()[0]
    # without a style step the two losses are the same number
    res0 = npst_transfer(c, s, arch, "grid", literal(style_objective="interpolate", eta=0.0), max_steps=4)
    assert np.allclose(res0.log["l_content_after_style"], res0.log["l_content"])
    assert res.summary["random_actions"] == 0 and res.summary["epsilon"] == 0.0


def test_epsilon_greedy_npst_is_reproducible_per_seed():
    c, s = nets("sqn")
    cfg = NPSTConfig.from_preset("fast", "grid")
    a = npst_transfer(c, s, "sqn", "grid", cfg, seed=3, epsilon=0.5, max_steps=12)
    b = npst_transfer(c, s, "sqn", "grid", cfg, seed=3, epsilon=0.5, max_steps=12)
    assert np.array_equal(a.states, b.states) and a.summary["random_actions"] == b.summary["random_actions"] > 0
    assert np.array_equal(a.log["random_action"], b.log["random_action"])
    with pytest.raises(ValueError, match="epsilon"):
        npst_transfer(c, s, "sqn", "grid", cfg, epsilon=1.5, max_steps=1)
    started = npst_transfer(c, s, "sqn", "grid", cfg, start=(2, 0), max_steps=1)
    assert tuple(started.states[0]) == (2, 0) and started.summary["start"] == [2, 0]


def _watch_style_steps(monkeypatch, measure):
    """Record (step info, measure(gen, recent, config, recurrent)) after every style step of NPST runs."""
    import npst_robot.policies.npst as npst_mod

    seen, original = [], npst_mod._style_update

    def spy(gen, g_params, w_s, recent, config, recurrent, *rest):
        info = original(gen, g_params, w_s, recent, config, recurrent, *rest)
        seen.append((info, measure(gen, recent, config, recurrent)))
        return info

    monkeypatch.setattr(npst_mod, "_style_update", spy)
    return seen


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_ratio_style_step_holds_the_content_loss_at_its_share_of_the_style_nets(arch, monkeypatch):
    """ratio: after every style step the batch content loss is at most content_ratio x S's own there,
    and the step goes as far toward w_S as that allows (a ratio of 1 lets G return to S)."""
    import npst_robot.policies.npst as npst_mod

    c, s = nets(arch)
    seen = _watch_style_steps(monkeypatch, lambda gen, recent, config, recurrent: npst_batch.batch_content_loss(
        gen, recent, config.batch_size, recurrent))
    res = npst_transfer(c, s, arch, "grid", literal(lr=1e-3, style_objective="ratio", content_ratio=0.2),
                        max_steps=8)
    for info, loss in seen:
        assert loss <= 0.2 * info["style_net_loss"] + 1e-9 or info["factor"] == 1.0
        assert loss == pytest.approx(info["loss_after"], rel=1e-5, abs=1e-9)
    assert any(info["factor"] < 1.0 for info, _ in seen)  # it moved toward w_S
    assert res.summary["steps"] == 8
    whole = npst_transfer(c, s, arch, "grid", literal(lr=1e-3, style_objective="ratio", content_ratio=1.0),
                          max_steps=8)
    assert whole.summary["final_style_distance"] < 0.01 * res.summary["final_style_distance"]
    with pytest.raises(ValueError, match="content_ratio"):
        NPSTConfig(style_objective="ratio", content_ratio=0.0)


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_ratio_content_path_goal_is_the_style_nets_loss_on_the_content_nets_own_episode(arch, monkeypatch):
    """ratio_reference content_path: the goal is one number for the run, content_ratio x S's advantage
    loss over C's own greedy episode (computed here independently), and every step keeps the batch
    loss within it; the batch reference's goal instead follows the visited states."""
    import npst_robot.policies.npst as npst_mod

    c, s = nets(arch, seed=3)
    ref_c = run_episode(QPolicy(c, arch, "grid"), seed=0)
    # S's values along C's episode: feed S the observations C saw (C's episode is C's greedy walk)
    env = npst_mod.make_env("grid")
    obs, _ = env.reset(seed=0)
    ps, pc, q_c, q_s = QPolicy(s, arch, "grid"), QPolicy(c, arch, "grid"), [], []
    while True:
        pc.observe(obs), ps.observe(obs)
        q_c.append(pc.q_values()), q_s.append(ps.q_values())
        obs, _, term, trunc, _ = env.step(int(np.argmax(q_c[-1])))
        if term or trunc:
            pc.observe(obs), ps.observe(obs)
            q_c.append(pc.q_values()), q_s.append(ps.q_values())
            break
    assert len(q_c) == len(ref_c["states"])
    a_c, a_s = (np.asarray(q) - np.asarray(q).mean(axis=1, keepdims=True) for q in (q_c, q_s))
    expected = float(np.mean((a_s - a_c) ** 2))
    seen = _watch_style_steps(monkeypatch, lambda gen, recent, config, recurrent: npst_batch.batch_content_loss(
        gen, recent, config.batch_size, recurrent, config.content_loss))
    cfg = dict(lr=1e-3, style_objective="ratio", content_ratio=0.3, content_loss="advantage")
    npst_transfer(c, s, arch, "grid", literal(**cfg, ratio_reference="content_path"), max_steps=8)
    goals = {info["style_net_loss"] for info, _ in seen}
    assert len(goals) == 1 and goals.pop() == pytest.approx(expected, rel=1e-4)
    for info, loss in seen:
        assert loss <= 0.3 * expected * (1 + 1e-6) or info["factor"] == 1.0
    seen.clear()
    npst_transfer(c, s, arch, "grid", literal(**cfg), max_steps=8)
    assert len({info["style_net_loss"] for info, _ in seen}) > 1  # the batch goal moves with G's states
    with pytest.raises(ValueError, match="npst.ratio_reference"):
        NPSTConfig(ratio_reference="everywhere")


def test_recency_weights_halve_every_half_life_and_the_weighted_loss_reduces_to_the_mse():
    import npst_robot.policies.npst as npst_mod

    w = npst_batch.recency_weights(7, 2.0)
    assert float(w.sum()) == pytest.approx(1.0, rel=1e-6)
    assert float(w[-1] / w[-3]) == pytest.approx(2.0, rel=1e-6)  # two steps older: half the weight
    assert bool(torch.all(w[1:] > w[:-1]))  # newest last, heaviest
    assert npst_batch.recency_weights(7, 0.0) is None
    g = torch.Generator().manual_seed(0)
    q, t = torch.randn(7, 4, generator=g), torch.randn(7, 4, generator=g)
    per_state = ((q - t) ** 2).mean(dim=1).numpy()
    expected = float(np.sum(per_state * 0.5 ** (np.arange(6, -1, -1) / 2.0)) / np.sum(0.5 ** (np.arange(6, -1, -1) / 2.0)))
    assert float(npst_batch.mse(q, t, 2.0)) == pytest.approx(expected, rel=1e-5)
    assert float(npst_batch.mse(q, t, 0.0)) == pytest.approx(float(np.mean((q - t).numpy() ** 2)), rel=1e-6)
    with pytest.raises(ValueError, match="npst.content_recency"):
        NPSTConfig(content_recency=-1.0)
    with pytest.raises(ValueError, match="npst.content_recency"):
        NPSTConfig(content_recency=3.0, content_anchor=True)


def test_linear_ratio_schedule_shrinks_the_share_to_zero_at_the_horizon():
    import npst_robot.policies.npst as npst_mod

    cfg = NPSTConfig(style_objective="ratio", content_ratio=0.4, ratio_schedule="linear")
    assert [npst_mod.ratio_share(cfg, t, 60) for t in (0, 30, 45, 60, 70)] == pytest.approx([0.4, 0.2, 0.1, 0.0, 0.0])
    assert npst_mod.ratio_share(NPSTConfig(content_ratio=0.4), 45, 60) == pytest.approx(0.4)
    quad = NPSTConfig(style_objective="ratio", content_ratio=0.4, ratio_schedule="quadratic")
    assert [npst_mod.ratio_share(quad, t, 60) for t in (0, 30, 45, 60, 70)] == pytest.approx(
        [0.4, 0.3, 0.175, 0.0, 0.0])
    with pytest.raises(NPSTError, match="horizon"):
        npst_mod.ratio_share(cfg, 3, None)
    with pytest.raises(NPSTError, match="quadratic needs the episode's horizon"):
        npst_mod.ratio_share(quad, 3, None)
    with pytest.raises(ValueError, match="npst.ratio_schedule"):
        NPSTConfig(ratio_schedule="cosine")


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_scheduled_recency_weighted_ratio_step_keeps_the_weighted_loss_within_its_shrinking_goal(arch, monkeypatch):
    """ratio_schedule linear with content_recency: every style step keeps the recency-weighted batch
    loss (recomputed here from G's and C's values) within share(t) x S's weighted loss, and the
    share the step used is content_ratio x (1 - t / 60)."""
    import npst_robot.policies.npst as npst_mod

    c, s = nets(arch, seed=2)

    @torch.no_grad()
    def weighted(gen, recent, config, recurrent):
        q, target = npst_mod.batch_values(gen, recent, config.batch_size, recurrent, config.content_loss)
        per_state = torch.mean((q - target) ** 2, dim=1)
        age = torch.arange(len(per_state) - 1, -1, -1, dtype=torch.float32)
        w = 0.5 ** (age / config.content_recency)
        return float(torch.sum(w * per_state) / torch.sum(w))

    seen = _watch_style_steps(monkeypatch, weighted)
    cfg = literal(lr=1e-3, style_objective="ratio", content_ratio=0.5, content_loss="advantage",
                  ratio_schedule="linear", content_recency=3.0)
    npst_transfer(c, s, arch, "grid", cfg, max_steps=10)
    assert [info["share"] for info, _ in seen] == pytest.approx([0.5 * (1 - t / 60) for t in range(10)])
    for info, loss in seen:
        assert loss <= info["share"] * info["style_net_loss"] * (1 + 1e-5) or info["factor"] == 1.0
        assert loss == pytest.approx(info["loss_after"], rel=1e-5, abs=1e-9)
    assert any(info["factor"] < 1.0 for info, _ in seen)


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_content_anchor_adds_the_content_nets_own_episode_to_every_batch(arch):
    import npst_robot.policies.npst as npst_mod

    c, s = nets(arch)
    ref = run_episode(QPolicy(c, arch, "grid"), seed=0)
    sizes, original = [], npst_mod.batch_values

    def spy(net, recent, batch_size, recurrent, *rest):
        q, target = original(net, recent, batch_size, recurrent, *rest)
        sizes.append((q.shape[0], len(recent.inputs)))
        if recent.anchor is not None:  # the anchor's targets are C's values along its own greedy episode
            assert np.allclose(recent.anchor[1].numpy(), np.vstack([ref["q"], recent.anchor[1][-1:].numpy()]),
                               atol=1e-5)
        return q, target

    npst_mod.batch_values = spy
    try:
        npst_transfer(c, s, arch, "grid", literal(lr=1e-3, style_objective="ratio", content_ratio=0.5,
                                                  content_anchor=True), max_steps=3)
        anchored = list(sizes)
        sizes.clear()
        npst_transfer(c, s, arch, "grid", literal(lr=1e-3, style_objective="ratio", content_ratio=0.5), max_steps=3)
    finally:
        npst_mod.batch_values = original
    n_anchor = len(ref["states"])
    assert anchored and all(b == n_anchor + n for b, n in anchored)
    assert sizes and all(b == n for b, n in sizes)


def _last_linear(net):
    return [m for m in net.modules() if isinstance(m, torch.nn.Linear)][-1]


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_advantage_content_loss_ignores_the_content_nets_value_offset(arch):
    """advantage matches the action preferences only: a constant added to all of C's values changes
    nothing, while the paper's Q-value loss follows it."""
    import copy

    c, s = nets(arch)
    shifted = copy.deepcopy(c)
    with torch.no_grad():
        _last_linear(shifted).bias += 50.0
    cfg = dict(lr=1e-3, style_objective="ratio", content_ratio=0.3, content_loss="advantage")
    a = npst_transfer(c, s, arch, "grid", literal(**cfg), max_steps=6)
    b = npst_transfer(shifted, s, arch, "grid", literal(**cfg), max_steps=6)
    assert np.array_equal(a.states, b.states)
    q = npst_transfer(shifted, s, arch, "grid", literal(**{**cfg, "content_loss": "q"}), max_steps=6)
    wa, wb, wq = (flat_weights(params_of(r.net)) for r in (a, b, q))
    # equal up to rounding (Adam magnifies the last bits of near-zero gradients), far from the q loss's
    assert np.abs(wa - wb).max() < 0.05 * np.abs(wa - wq).max()
    with pytest.raises(ValueError, match="content_loss"):
        NPSTConfig(content_loss="huber")


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_agreement_style_step_keeps_the_content_nets_choice_on_its_share_of_states(arch, monkeypatch):
    import npst_robot.policies.npst as npst_mod

    c, s = nets(arch)
    seen = _watch_style_steps(monkeypatch, lambda gen, recent, config, recurrent: npst_batch.disagreement(
        gen, recent, config.batch_size, recurrent))
    npst_transfer(c, s, arch, "grid", literal(lr=1e-3, style_objective="agreement", content_agreement=0.75),
                  max_steps=10)
    assert len(seen) == 10
    for info, disagree in seen:
        assert disagree <= 0.25 + 1e-9 or info["factor"] == 1.0
