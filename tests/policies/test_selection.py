"""Greedy checks against the behaviour bar during Q-learning (policies/selection.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from torch import nn

from npst_robot.policies.eval.evaluate import bar_check, evaluate_net
from npst_robot.policies.irl import load_reward
from npst_robot.policies.qlearning import QLearningConfig, TrainingError, train_qnet
from npst_robot.policies.selection import Selector

ROOT = Path(__file__).resolve().parents[2]
REWARDS = ROOT / "models" / "grid" / "rewards"


# These tests check which episodes, checks and nets a run keeps, not how well it learns:
# batches of 8 instead of the preset's 32 halve their time.
BATCH = 8


def _train(behaviour, arch="dqn", **overrides):
    torch.set_num_threads(1)
    reward = load_reward(REWARDS / behaviour)
    config = QLearningConfig.from_preset("fast", "grid", exploration_episodes=2, **{"batch_size": BATCH, **overrides})
    return train_qnet("grid", behaviour, arch, reward.reward, bool(reward.demos_terminate), config, seed=3)


def test_checks_leave_training_unchanged():
    """The checks use their own env and no random numbers: the same episodes with and without them."""
    off = _train("content", training_episodes=12, select_every=0)
    on = _train("content", training_episodes=12, select_every=4, extra_episodes=0, restarts=0)
    greedy = ("wall_s", "greedy_bar", "greedy_value")
    strip = lambda curve: [{k: v for k, v in r.items() if k not in greedy} for r in curve]  # noqa: E731
    assert strip(on.curve) == strip(off.curve)
    assert "selection" not in off.summary
    sel = on.summary["selection"]
    assert sel["checks"] == 3 and [r["episode"] for r in on.curve if "greedy_bar" in r] == [5, 9, 13]


def test_returned_net_is_the_checked_one_and_its_verdict_holds():
    res = _train("content", training_episodes=30, select_every=5, extra_episodes=0, restarts=0)
    sel = res.summary["selection"]
    bar = bar_check("grid", "content", evaluate_net(res.net, "dqn", "grid", range(10)))
    assert bar["passed"] == sel["passes"]
    assert bar["text"] == sel["bar"]
    passed_at = [r["episode"] for r in res.curve if r.get("greedy_bar") == 1]
    if passed_at:  # the latest passing check is the one kept
        assert sel["selected_episode"] == passed_at[-1]


def test_extra_episodes_run_until_a_pass_or_the_limit():
    """A fall net after 3 training episodes does not fall: training goes on for the extra episodes."""
    res = _train("fall", arch="sqn", training_episodes=3, select_every=3, extra_episodes=6, restarts=0)
    sel = res.summary["selection"]
    planned = 2 + 3
    if sel["passes"]:
        assert sel["selected_episode"] == res.curve[-1]["episode"] and sel["extra_episodes"] <= 6
    else:
        assert len(res.curve) == planned + 6 and sel["extra_episodes"] == 6
        assert sel["checks"] == 3  # after the planned episodes, after 3 and after 6 extra
    extra_rows = res.curve[planned:]
    assert all(r["epsilon"] == pytest.approx(0.05) for r in extra_rows)  # the extra episodes stay at epsilon_end


def test_the_tail_runs_whatever_the_checks_say(monkeypatch):
    """tail_episodes: every check passes, yet training goes on at epsilon_end to the tail's end; the curve up to
    there is the run without a tail, and the checks go on every select_every episodes."""
    _scripted_bars(monkeypatch, [90] * 10)
    short = _train("content", training_episodes=4, select_every=2, extra_episodes=5, restarts=0)
    _scripted_bars(monkeypatch, [90] * 10)
    res = _train("content", training_episodes=4, select_every=2, tail_episodes=4, extra_episodes=5, restarts=0)
    assert len(short.curve) == 6 and len(res.curve) == 10
    strip = lambda curve: [{k: v for k, v in r.items() if k != "wall_s"} for r in curve]  # noqa: E731
    assert strip(res.curve[:6]) == strip(short.curve)
    assert all(r["epsilon"] == pytest.approx(0.05) for r in res.curve[5:])
    assert [r["episode"] for r in res.curve if "greedy_bar" in r] == [3, 5, 7, 9]
    assert [r["greedy_value"] for r in res.curve if "greedy_bar" in r] == [90, 90, 90, 90]
    sel = res.summary["selection"]
    assert sel["selected_episode"] == 9 and sel["extra_episodes"] == 0 and sel["tail_episodes"] == 4


def test_a_tail_episode_is_the_extra_episode_of_the_same_index(monkeypatch):
    """4 tail episodes after passing checks, or 4 extra episodes after failing ones: the same episodes and checks."""
    _scripted_bars(monkeypatch, [90] * 10)
    tail = _train("content", training_episodes=4, select_every=2, tail_episodes=4, extra_episodes=0, restarts=0)
    _scripted_bars(monkeypatch, [10] * 10)
    extra = _train("content", training_episodes=4, select_every=2, extra_episodes=4, restarts=0)
    greedy = ("wall_s", "greedy_bar", "greedy_value")
    strip = lambda curve: [{k: v for k, v in r.items() if k not in greedy} for r in curve]  # noqa: E731
    assert len(tail.curve) == len(extra.curve) == 10 and strip(tail.curve) == strip(extra.curve)
    assert [r["episode"] for r in tail.curve if "greedy_bar" in r] == [r["episode"] for r in extra.curve
                                                                       if "greedy_bar" in r]
    assert extra.summary["selection"]["extra_episodes"] == 4


def test_a_behaviour_without_a_bar_gets_no_tail():
    import numpy as np

    from npst_robot.envs.latent import latent_space
    from npst_robot.policies.qlearning import planned_episodes

    config = QLearningConfig.from_preset("fast", "catch", training_episodes=5, exploration_episodes=1,
                                         tail_episodes=7)
    assert planned_episodes(config, "catch", "nervous") == 6
    assert planned_episodes(config, "catch", "content") == 13
    reward = np.random.default_rng(0).random(latent_space("catch", "nervous").n_states)
    res = train_qnet("catch", "nervous", "sqn", reward, False,
                     QLearningConfig.from_preset("fast", "catch", exploration_episodes=1, training_episodes=1,
                                                 select_every=1, tail_episodes=3), seed=0)
    assert len(res.curve) == 2 and "selection" not in res.summary


def test_keep_best_returns_the_highest_passing_check(monkeypatch):
    """select_keep = "best": the passing check with the highest value (ties: the later); "latest": the last pass."""
    _scripted_bars(monkeypatch, [85, 95, 82, 95, 90, 60])
    best = _train("content", training_episodes=12, select_every=2, extra_episodes=0, restarts=0, select_keep="best")
    _scripted_bars(monkeypatch, [85, 95, 82, 95, 90, 60])
    latest = _train("content", training_episodes=12, select_every=2, extra_episodes=0, restarts=0)
    checks = [r["episode"] for r in best.curve if "greedy_bar" in r]
    assert checks == [3, 5, 7, 9, 11, 13]
    assert best.summary["selection"]["selected_episode"] == 9 and best.summary["selection"]["passes"]
    assert latest.summary["selection"]["selected_episode"] == 11
    assert "highest bar value" in best.summary["selection"]["rule"]
    with pytest.raises(ValueError, match="select_keep"):
        QLearningConfig(select_keep="first")


def test_keep_best_keeps_that_checks_weights(monkeypatch):
    import npst_robot.policies.eval.evaluate as ev

    bars = iter([_bar(85, True), _bar(95, True), _bar(95, True), _bar(90, True), _bar(99, False, corner=False)])
    monkeypatch.setattr(ev, "evaluate_net", lambda *a, **k: {})
    monkeypatch.setattr(ev, "bar_check", lambda *a, **k: next(bars))
    net = nn.Linear(2, 2)
    s = Selector("grid", "fall", "dqn", 1, keep="best")
    for ep in (10, 20, 30, 40, 50):
        with torch.no_grad():
            net.weight.fill_(ep)
        s.check(net, ep)
    chosen = s.choose()  # 95 twice: the later; 99 failed its corner rule, so it is no pass
    assert chosen.episode == 30 and float(chosen.state["weight"][0, 0]) == 30.0


def test_catch_style_has_no_bar_so_no_selection():
    s = Selector("catch", "nervous", "dqn", 10)
    assert not s.active and s.choose() is None
    assert Selector("grid", "nervous", "dqn", 0).active is False


def _bar(value, passed, corner=True):
    bar = {"metric": "bottom_row_pct", "op": ">=", "threshold": 80.0, "value": value, "passed": passed,
           "text": f"bottom_row_pct {value}"}
    bar["corner"] = {"passed": corner}
    return bar


def test_rule_latest_passing_else_closest(monkeypatch):
    """The rule itself, with the checks' bars given: latest pass wins; without one, corner first, then value."""
    import npst_robot.policies.eval.evaluate as ev

    bars = iter([_bar(90, True), _bar(10, False), _bar(85, True), _bar(0, False)])
    monkeypatch.setattr(ev, "evaluate_net", lambda *a, **k: {})
    monkeypatch.setattr(ev, "bar_check", lambda *a, **k: next(bars))
    net = nn.Linear(2, 2)
    s = Selector("grid", "fall", "dqn", 1)
    for ep in (10, 20, 30, 40):
        with torch.no_grad():
            net.weight.fill_(ep)
        s.check(net, ep)
    chosen = s.choose()
    assert chosen.episode == 30 and chosen.passed and float(chosen.state["weight"][0, 0]) == 30.0

    bars = iter([_bar(70, False, corner=False), _bar(40, False), _bar(60, False), _bar(50, False)])
    s = Selector("grid", "fall", "dqn", 1)
    for ep in (10, 20, 30, 40):
        s.check(net, ep)
    assert s.choose().episode == 30 and not s.passed  # 70 breaks the corner rule; 60 is the closest of the rest


def _scripted_bars(monkeypatch, values):
    """The checks' bars in order (value >= 80 passes), without playing any episode."""
    import npst_robot.policies.eval.evaluate as ev

    it = iter(values)

    def bar(*a, **k):
        v = next(it)
        return {"metric": "wins_pct", "op": ">=", "threshold": 80.0, "value": v, "passed": v >= 80,
                "text": f"wins_pct {v}"}
    monkeypatch.setattr(ev, "evaluate_net", lambda *a, **k: {})
    monkeypatch.setattr(ev, "bar_check", bar)


def test_restarts_follow_a_run_whose_checks_never_passed(monkeypatch):
    """No pass in training 1 or 2: each restart is a fresh training from restart_seed; the closest net is kept."""
    from npst_robot.policies.qlearning import restart_seed

    # 2 checks per training (episodes 3 and 5 of 2 + 4): training 2's second check is the closest
    _scripted_bars(monkeypatch, [10, 20, 30, 70, 40, 50])
    res = _train("content", training_episodes=4, select_every=2, extra_episodes=0, restarts=2)
    sel = res.summary["selection"]
    assert [r["attempt"] for r in res.curve] == [0] * 6 + [1] * 6 + [2] * 6
    assert [a["seed"] for a in sel["attempts"]] == [3, restart_seed(3, 1), restart_seed(3, 2)]
    assert sel["attempt"] == 1 and sel["selected_episode"] == 5 and sel["passes"] is False
    assert sel["restarts"] == 2 and res.summary["episodes"] == 18

    # training 2 alone (its own seed, no restarts) is the same episodes and the same returned net
    _scripted_bars(monkeypatch, [30, 70])
    alone = QLearningConfig.from_preset("fast", "grid", exploration_episodes=2, training_episodes=4,
                                        select_every=2, extra_episodes=0, restarts=0, batch_size=BATCH)
    reward = load_reward(REWARDS / "content")
    two = train_qnet("grid", "content", "dqn", reward.reward, True, alone, seed=restart_seed(3, 1))
    strip = lambda curve: [{k: v for k, v in r.items() if k not in ("wall_s", "attempt")} for r in curve]  # noqa: E731
    assert strip(two.curve) == strip(res.curve[6:12])
    for k, v in two.net.state_dict().items():
        assert torch.equal(v, res.net.state_dict()[k]), k


def test_a_pass_stops_the_restarts(monkeypatch):
    """Training 2 passes at its first check: no third training, its net is returned as passing."""
    _scripted_bars(monkeypatch, [10, 20, 90, 30])
    res = _train("content", training_episodes=4, select_every=2, extra_episodes=0, restarts=2)
    sel = res.summary["selection"]
    assert {r["attempt"] for r in res.curve} == {0, 1}
    assert sel["attempt"] == 1 and sel["passes"] is True and sel["selected_episode"] == 3
    assert [a["passes"] for a in sel["attempts"]] == [False, True]


def test_restart_seeds_are_fixed_and_apart_from_user_seeds():
    from npst_robot.policies.qlearning import restart_seed

    assert restart_seed(7, 0) == 7
    seeds = {restart_seed(s, k) for s in range(50) for k in (1, 2)}
    assert len(seeds) == 100 and not seeds & set(range(1000))
    assert restart_seed(1, 1) == restart_seed(1, 1) != restart_seed(1, 2)


def test_config_refuses_a_negative_extra():
    with pytest.raises(ValueError, match="extra_episodes"):
        QLearningConfig(extra_episodes=-1)
    with pytest.raises(ValueError, match="select_episodes"):
        QLearningConfig(select_episodes=0)
    with pytest.raises(ValueError, match="restarts"):
        QLearningConfig(restarts=-1)


def test_no_episodes_at_all_is_a_clear_error():
    with pytest.raises(TrainingError, match="nothing to train"):
        train_qnet("grid", "content", "dqn", load_reward(REWARDS / "content").reward, True,
                   QLearningConfig(exploration_episodes=0, training_episodes=0))



def test_curve_of_a_run_with_a_restart_keeps_both_trainings(tmp_path):
    """curve.csv has every training's rows with their attempt; the plot draws them one after another."""
    import csv

    from npst_robot.policies.curves import write_curve

    rows = [{"episode": e, "phase": "train", "return": -float(e), "loss": 0.1 + e, "attempt": a}
            for a in (0, 1) for e in range(3)]
    write_curve(rows, tmp_path / "curve.csv", tmp_path / "curve.png", title="restart")
    back = list(csv.DictReader((tmp_path / "curve.csv").open()))
    assert [(r["attempt"], r["episode"]) for r in back] == [(str(a), str(e)) for a in (0, 1) for e in range(3)]
    assert (tmp_path / "curve.png").stat().st_size > 0


def test_catch_checks_play_every_ball_column_and_none_of_the_bars_episodes():
    """40 catch validation episodes: one per start column, all seeds apart from the bar's 0..9."""
    from npst_robot.envs import make_env
    from npst_robot.policies.selection import VALIDATION_SEED, validation_seeds

    env = make_env("catch").unwrapped
    seeds = validation_seeds("catch", 40)
    assert sorted(env.reset(seed=s)[1]["ball_col"] for s in seeds) == list(range(40))
    assert min(seeds) >= VALIDATION_SEED > 1000
    few = [env.reset(seed=s)[1]["ball_col"] for s in validation_seeds("catch", 8)]
    assert len(set(few)) == 8 and min(few) < 10 and max(few) >= 30  # spread over the screen
    assert validation_seeds("grid", 3) == [VALIDATION_SEED, VALIDATION_SEED + 1, VALIDATION_SEED + 2]


def test_a_check_plays_the_validation_seeds(monkeypatch):
    import npst_robot.policies.eval.evaluate as ev
    from npst_robot.policies.selection import validation_seeds

    played = []
    real = ev.evaluate_net

    def spy(net, arch, scenario, seeds):
        played.append(list(seeds))
        return real(net, arch, scenario, seeds)

    monkeypatch.setattr(ev, "evaluate_net", spy)
    from npst_robot.policies.qnets import build_qnet

    torch.manual_seed(0)
    net = build_qnet("sqn", (4, 80, 80), 3)
    check = Selector("catch", "content", "sqn", 12).check(net, episode=7)
    assert played == [validation_seeds("catch", 12)] and not set(played[0]) & set(range(10))
    assert check.bar["value"] == pytest.approx(real(net, "sqn", "catch", played[0])["wins_pct"])


def test_grid_checks_equal_the_bars_episodes():
    """A grid episode does not depend on its seed: the validation check scores what the bar scores."""
    from npst_robot.policies.qnets import build_qnet
    from npst_robot.policies.selection import validation_seeds

    torch.manual_seed(1)
    net = build_qnet("dqn", (4, 16, 16), 4)
    a = evaluate_net(net, "dqn", "grid", range(10))
    b = evaluate_net(net, "dqn", "grid", validation_seeds("grid", 10))
    assert {k: v for k, v in a.items() if k != "visited_counts"} == {k: v for k, v in b.items() if k != "visited_counts"}
    assert (a["visited_counts"] == b["visited_counts"]).all()
