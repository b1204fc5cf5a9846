"""The strength rule (policies/strength.py): settings, the validation set, the choice, the cache."""

from dataclasses import replace
from types import SimpleNamespace

import pytest
import torch

from npst_robot.envs import make_env
from npst_robot.policies.checkpoints import load_checkpoint
from npst_robot.policies.npst import NPSTConfig, npst_transfer
from npst_robot.policies.presets import Preset
from npst_robot.policies.qnets import build_qnet
from npst_robot.policies.strength import (StrengthChoice, StrengthConfig, cache_key, choose_strength, knob_of,
                                          load_cached, manual_choice, paper_task_rate, pick, repick, resolve_strength,
                                          save_cached, style_score, task_done, validation_set)
from npst_robot.schema import ConfigError


def grid_nets(seed=0):
    torch.manual_seed(seed)
    return build_qnet("dqn", (4, 16, 16), 4), build_qnet("dqn", (4, 16, 16), 4)


def test_preset_tables_load_and_bad_values_name_the_key():
    grid, catch = StrengthConfig.from_preset("fast", "grid"), StrengthConfig.from_preset("fast", "catch")
    assert grid.rule and grid.keep_task == 0.8 and grid.epsilon == 0.01
    assert catch.epsilon == 0.0 and catch.candidates != grid.candidates
    for table, message in (({"keep_task": 1.5}, "strength.keep_task"),
                           ({"candidates": []}, "strength.candidates"),
                           ({"candidates": [0.1, 0.0]}, "strength.candidates"),
                           ({"seed_base": 5}, "strength.seed_base"),
                           ({"episodes": 0}, "strength.episodes")):
        with pytest.raises(ValueError, match=message.split(".")[1]):
            StrengthConfig.from_preset(Preset("t", data={"strength": table}), "grid")
    with pytest.raises(ConfigError, match="strength.grid.bogus"):
        StrengthConfig.from_preset(Preset("t", data={"strength": {"grid": {"bogus": 1}}}), "grid")


def test_grid_validation_starts_are_never_the_evaluation_start():
    config = StrengthConfig(episodes=12)
    env = make_env("grid")
    episodes = validation_set("grid", config, env)
    assert len(episodes) == 12
    start = env.unwrapped.config.start
    assert all(tuple(e["start"]) != start for e in episodes)
    assert len({tuple(e["start"]) for e in episodes}) == 5  # rows +-1, +-2 and one cell in
    assert min(e["seed"] for e in episodes) >= config.seed_base


def test_catch_validation_columns_are_not_the_evaluation_columns():
    config = StrengthConfig(episodes=10, evaluation_seeds=10, epsilon=0.0)
    env = make_env("catch")
    used = {int(env.reset(seed=s)[1]["ball_col"]) for s in range(10)}
    episodes = validation_set("catch", config, env)
    cols = [int(env.reset(seed=e["seed"])[1]["ball_col"]) for e in episodes]
    assert len(episodes) == 10 and not used & set(cols)


def test_pick_takes_the_most_style_that_keeps_the_task_else_the_best_task_rate():
    f = lambda v, rate, score, ok: {"value": v, "task_rate": rate, "style_score": score, "meets_target": ok}  # noqa
    # not monotone: the strongest value fails, a middle one has the most style among the passing
    frontier = [f(0.05, 1.0, 1.0, True), f(0.1, 0.6, 9.0, False), f(0.2, 0.9, 5.0, True), f(0.3, 0.5, 12.0, False)]
    best, passing = pick(frontier)
    assert best["value"] == 0.2 and [p["value"] for p in passing] == [0.05, 0.2]
    # ties in style: the larger value
    assert pick([f(0.1, 1.0, 3.0, True), f(0.2, 1.0, 3.0, True)])[0]["value"] == 0.2
    # none passes: the highest task rate, then the more style
    best, passing = pick([f(0.1, 0.4, 1.0, False), f(0.2, 0.7, 2.0, False), f(0.3, 0.7, 4.0, False)])
    assert best["value"] == 0.3 and passing == []
    with pytest.raises(ValueError):
        pick([])


def test_the_other_choice_rules_pick_from_the_same_frontier():
    f = lambda v, rate, score, ok: {"value": v, "task_rate": rate, "style_score": score, "meets_target": ok}  # noqa
    frontier = [f(0.05, 1.0, 1.0, True), f(0.1, 0.8, 9.0, True), f(0.2, 0.9, 5.0, True), f(0.3, 0.5, 12.0, False),
                f(0.45, 0.8, 14.0, True)]
    assert pick(frontier, "most_style")[0]["value"] == 0.45
    # preset_first: the preset's value fails here, so the passing value nearest it (0.2 and 0.45 are 0.1
    # and 0.15 away); where the preset's value passes it is kept
    assert pick(frontier, "preset_first", preset_value=0.3)[0]["value"] == 0.2
    assert pick(frontier, "preset_first", preset_value=0.45)[0]["value"] == 0.45
    # most_task: the highest rate, whatever its style
    assert pick(frontier, "most_task")[0]["value"] == 0.05
    # margin: of those at least 10 points above the target 0.8 (0.05 and 0.2), the more style
    assert pick(frontier, "margin", target=0.8)[0]["value"] == 0.2
    # a target of 100 %: the margin is capped, so the passing ones count
    top = [f(0.1, 1.0, 2.0, True), f(0.2, 1.0, 4.0, True), f(0.3, 0.9, 9.0, False)]
    assert pick(top, "margin", target=1.0)[0]["value"] == 0.2
    # none passes: every rule but most_task keeps the highest rate (ties: the more style)
    none = [f(0.1, 0.4, 1.0, False), f(0.2, 0.7, 2.0, False), f(0.3, 0.7, 4.0, False)]
    for rule in ("most_style", "preset_first", "margin"):
        assert pick(none, rule, preset_value=0.1, target=0.8)[0]["value"] == 0.3
    with pytest.raises(ValueError, match="strength.choice"):
        pick(frontier, "best")
    with pytest.raises(ValueError, match="strength.choice must be one of most_style"):
        StrengthConfig(choice="best")


def test_a_stored_search_is_picked_again_by_another_choice_rule_without_a_new_search():
    npst = NPSTConfig.from_preset("fast", "grid")  # content_ratio 0.3
    f = lambda v, rate, score: {"value": v, "task_rate": rate, "style_score": score,  # noqa: E731
                                "meets_target": rate >= 0.8}
    stored = StrengthChoice(knob="content_ratio", value=0.45, source="rule", target=0.8, task_rate=0.8,
                            style_score=14.0, target_met=True, content_style_score=0.5,
                            frontier=[f(0.2, 0.9, 5.0), f(0.3, 0.9, 8.0), f(0.45, 0.8, 14.0)],
                            validation={"episodes": 10}, reason="most style", key="k")
    assert repick(stored, StrengthConfig(), "grid", "nervous", npst) is stored
    again = repick(stored, StrengthConfig(choice="preset_first"), "grid", "nervous", npst)
    assert (again.value, again.choice, again.task_rate, again.key) == (0.3, "preset_first", 0.9, "k")
    assert "preset's value" in again.reason and again.frontier == stored.frontier
    # the same choice rule with another preset value picks again too
    moved = repick(again, StrengthConfig(choice="preset_first"), "grid", "nervous", replace(npst, content_ratio=0.2))
    assert moved.value == 0.2
    # the rule's key does not depend on the choice rule: one search serves them all
    assert cache_key("a", "b", "dqn", "grid", "nervous", npst, StrengthConfig()) == \
        cache_key("a", "b", "dqn", "grid", "nervous", npst, StrengthConfig(choice="most_task"))


def test_knobs_and_manual_strength():
    grid = NPSTConfig.from_preset("fast", "grid")
    catch = NPSTConfig.from_preset("fast", "catch")
    literal = NPSTConfig.from_preset("paper-literal", "grid")
    assert (knob_of(grid), knob_of(catch), knob_of(literal)) == ("content_ratio", "eta", None)
    choice = manual_choice(grid, 0.2)
    assert choice.source == "manual" and choice.apply(grid).content_ratio == 0.2
    with pytest.raises(ValueError, match="has no strength"):
        manual_choice(literal, 0.2)
    with pytest.raises(ValueError, match=r"\(0, 1\]"):
        manual_choice(grid, 0.0)


def test_style_score_and_task_of_an_episode():
    m = {"nervous_moves": 7, "mean_row": 9.5, "partial_win": True, "win": False, "mean_paddle": 3.0}
    assert style_score("grid", "nervous", m) == 7 and style_score("grid", "fall", m) == 9.5
    assert style_score("catch", "fall", m) == -3.0  # further left is more fall
    assert task_done("grid", m) and not task_done("catch", m)
    assert paper_task_rate("grid", "nervous", "drqn") == 1.0 and paper_task_rate("grid", "calm", "dqn") is None


def test_choose_strength_runs_every_candidate_on_the_validation_set():
    content, style = grid_nets()
    npst = NPSTConfig.from_preset("fast", "grid")
    config = StrengthConfig(candidates=[0.1, 0.45], episodes=2, keep_task=0.5, match_paper=False)
    seen = []
    choice = choose_strength(content, style, "dqn", "grid", "nervous", npst, config,
                             progress=lambda d, t, v: seen.append((d, t, v)))
    assert [d for d, _, _ in seen] == [1, 2, 3, 4] and all(t == 4 for _, t, _ in seen)
    assert choice.source == "rule" and choice.knob == "content_ratio" and choice.value in (0.1, 0.45)
    assert [f["value"] for f in choice.frontier] == [0.1, 0.45] and choice.target == 0.5
    # each candidate's rate is what NPST does with that value on those episodes
    episodes = validation_set("grid", config)
    for f in choice.frontier:
        cfg = replace(npst, content_ratio=f["value"])
        runs = [npst_transfer(content, style, "dqn", "grid", cfg, seed=e["seed"], epsilon=config.epsilon,
                              start=e["start"]).metrics for e in episodes]
        assert f["task_rate"] == sum(m["partial_win"] for m in runs) / len(runs)
        assert f["style_score"] == pytest.approx(sum(m["nervous_moves"] for m in runs) / len(runs))
    assert choice.apply(npst).content_ratio == choice.value
    assert choice.validation["starts"] == [list(e["start"]) for e in episodes]
    # match_paper raises the target to the paper's generated row (nervous DRQN: 100 %)
    assert choose_strength(content, style, "dqn", "grid", "nervous", npst,
                           replace(config, match_paper=True, candidates=[0.1], episodes=1)).target == 0.8


def test_rule_off_or_no_knob_uses_the_preset_value():
    content, style = grid_nets()
    literal = NPSTConfig.from_preset("paper-literal", "grid")
    choice = choose_strength(content, style, "dqn", "grid", "nervous", literal, StrengthConfig())
    assert choice.source == "preset" and choice.knob is None and choice.apply(literal) == literal
    grid = NPSTConfig.from_preset("fast", "grid")
    choice = choose_strength(content, style, "dqn", "grid", "nervous", grid, StrengthConfig(rule=False))
    assert choice.source == "preset" and choice.value == grid.content_ratio and not choice.frontier


def test_cache_round_trip_and_a_changed_setting_misses(tmp_path):
    npst = NPSTConfig.from_preset("fast", "grid")
    config = StrengthConfig()
    key = cache_key("a" * 64, "b" * 64, "dqn", "grid", "nervous", npst, config)
    assert key == cache_key("a" * 64, "b" * 64, "dqn", "grid", "nervous", replace(npst, content_ratio=0.1), config)
    for other in (cache_key("c" * 64, "b" * 64, "dqn", "grid", "nervous", npst, config),
                  cache_key("a" * 64, "b" * 64, "dqn", "grid", "fall", npst, config),
                  cache_key("a" * 64, "b" * 64, "dqn", "grid", "nervous", replace(npst, lr=0.02), config),
                  cache_key("a" * 64, "b" * 64, "dqn", "grid", "nervous", npst, replace(config, keep_task=0.9))):
        assert other != key
    choice = StrengthChoice(knob="content_ratio", value=0.2, source="rule", target=0.8, task_rate=0.9,
                            frontier=[{"value": 0.2, "task_rate": 0.9, "style_score": 3.0, "meets_target": True}],
                            reason="why", key=key)
    save_cached(choice, tmp_path)
    assert load_cached(key, [tmp_path / "none", tmp_path]).to_dict() == choice.to_dict()
    (tmp_path / "broken.json").write_text("{")
    assert load_cached("broken", [tmp_path]) is None
    with pytest.raises(ValueError):
        save_cached(replace(choice, key=None), tmp_path)


def test_shipped_grid_pairs_have_their_choice_stored():
    """Every shipped grid pair's strength for the default preset is stored beside the models, so
    `npst-robot run` starts at once; a retrained model or a changed [npst.grid] / [strength] makes
    this fail until `python scripts/ship_strengths.py` is run again."""
    from npst_robot.policies.artifacts import shipped_model_dir
    from npst_robot.policies.strength import cache_folders
    from npst_robot.vocab import ARCHS, STYLES

    for style in STYLES:
        for arch in ARCHS:
            metas = [load_checkpoint(shipped_model_dir("grid", b, arch) / "model.safetensors", arch=arch,
                                     scenario="grid", behaviour=b).meta for b in ("content", style)]
            npst = NPSTConfig.from_preset("fast", "grid", style=style, arch=arch)
            key = cache_key(metas[0]["weights_sha256"], metas[1]["weights_sha256"], arch, "grid", style, npst,
                            StrengthConfig.from_preset("fast", "grid"))
            stored = load_cached(key, cache_folders("grid")[:1])
            assert stored is not None, f"{style}/{arch}: no stored strength; run scripts/ship_strengths.py"
            assert stored.source == "rule" and stored.value in StrengthConfig.from_preset("fast", "grid").candidates


def test_resolve_strength_stores_and_reuses_its_choice(tmp_path, monkeypatch):
    import npst_robot.policies.strength as strength

    monkeypatch.setattr(strength, "cache_folders", lambda scenario: [tmp_path / "shipped", tmp_path / "runs"])
    content, style = grid_nets(1)
    ck = lambda net, sha: SimpleNamespace(net=net, meta={"weights_sha256": sha})  # noqa: E731
    preset = Preset("t", data={"strength": {"grid": {"candidates": [0.2], "episodes": 1}}})
    npst = NPSTConfig.from_preset("fast", "grid")
    ticks = []
    first = resolve_strength(ck(content, "1" * 64), ck(style, "2" * 64), "dqn", "grid", "nervous", npst, preset,
                             progress=lambda *a: ticks.append(a))
    assert ticks and first.key and (tmp_path / "runs" / f"{first.key}.json").exists()
    ticks.clear()
    again = resolve_strength(ck(content, "1" * 64), ck(style, "2" * 64), "dqn", "grid", "nervous", npst, preset,
                             progress=lambda *a: ticks.append(a))
    assert not ticks and again.to_dict() == first.to_dict()
    manual = resolve_strength(ck(content, "1" * 64), ck(style, "2" * 64), "dqn", "grid", "nervous", npst, preset,
                              strength=0.3)
    assert manual.source == "manual" and manual.value == 0.3


def test_catch_target_is_a_share_of_the_content_nets_catches():
    """Catch: eta is the knob and the target is keep_task times the content net's own catch rate on the
    same validation episodes (greedy, ball columns the evaluation never drops)."""
    torch.manual_seed(0)
    content, style = build_qnet("sqn", (4, 80, 80), 3), build_qnet("sqn", (4, 80, 80), 3)
    npst = NPSTConfig.from_preset("fast", "catch")
    config = replace(StrengthConfig.from_preset("fast", "catch"), candidates=[0.07], episodes=1, match_paper=False,
                     keep_task=0.5)
    choice = choose_strength(content, style, "sqn", "catch", "fall", npst, config)
    assert choice.knob == "eta" and choice.value == 0.07 and choice.apply(npst).eta == 0.07
    assert choice.target == pytest.approx(0.5 * choice.content_task_rate)
    assert choice.validation["starts"] == [None] and choice.validation["epsilon"] == 0.0
    assert choice.frontier[0]["style_score"] <= 0  # minus the mean paddle position
