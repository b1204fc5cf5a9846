"""The stricter claim parts next to the paper's four (app/reproduce/claims.py), on hand-made rows."""

from npst_robot.app.reproduce.claims import FALL_MARGIN_ROWS, NERVOUS_MARGIN, PAPER_PARTS, claim_checks


def _rows(scenario, style, generated, content, vstyle, reps=10):
    base = {"scenario": scenario, "style": style, "arch": "dqn", "repetitions": reps, "nervous_moves": 0,
            "wins_pct": 0.0, "partial_wins_pct": 0.0, "l_content": None, "l_style": None}
    return [{**base, "row": "npst_generated", **generated}, {**base, "row": "vanilla_content", **content},
            {**base, "row": "vanilla_style", **vstyle}]


def grid_fall(g_reps, c_reps, **g):
    gen = {"mean_row": sum(g_reps) / len(g_reps), "mean_row_reps": g_reps, "partial_wins_pct": 100.0,
           "wins_pct": 100.0, "l_content": 11.5, "l_style": 21.0, "l_content_after_style": 11.7, **g}
    content = {"mean_row": sum(c_reps) / len(c_reps), "mean_row_reps": c_reps, "partial_wins_pct": 100.0,
               "wins_pct": 100.0, "l_style": 57.1}
    vstyle = {"mean_row": 14.5, "mean_row_reps": [14.5] * len(g_reps), "l_content": 1088.0}
    return _rows("grid", "fall", gen, content, vstyle, reps=len(g_reps))


def test_grid_fall_passes_every_part():
    rows = grid_fall([10.0, 9.5, 10.5, 10.0], [8.0] * 4)
    (ch,) = claim_checks("grid", rows)
    assert ch["holds"] and ch["holds_paper"]
    assert set(ch["parts"]) == set(PAPER_PARTS) | {"l_content_after_style", "behaviour_margin", "fall_drift",
                                                   "task_kept", "reached_target"}
    assert ch["sides"] == {"style": True, "task": True, "losses": True} and ch["failed_sides"] == []
    assert ch["informative"] == ["reached_target"] and "reached_target" not in ch["counted"]
    assert "drift 2.00 (margin 1" in ch["parts"]["behaviour_margin"][1]
    assert "4/4 repetitions" in ch["parts"]["fall_drift"][1]


def test_grid_fall_small_drift_fails_the_margin_only():
    rows = grid_fall([8.5] * 4, [8.0] * 4)
    (ch,) = claim_checks("grid", rows)
    assert ch["holds_paper"] and not ch["holds"]
    assert not ch["parts"]["behaviour_margin"][0] and ch["parts"]["fall_drift"][0]
    assert FALL_MARGIN_ROWS == 1.0


def test_grid_fall_drift_judged_per_repetition():
    # the mean is 1.5 rows lower, but only 1 of 4 repetitions drifts: fall_drift fails, the mean-based parts pass
    rows = grid_fall([14.0, 8.0, 8.0, 8.0], [8.0] * 4)
    (ch,) = claim_checks("grid", rows)
    assert ch["parts"]["behaviour"][0] and ch["parts"]["behaviour_margin"][0]
    ok, text = ch["parts"]["fall_drift"]
    assert not ok and "1/4 repetitions" in text and ch["holds_paper"] and not ch["holds"]
    # majority drifts but the interval reaches below 0
    rows = grid_fall([9.0, 9.0, 9.0, 2.0], [8.0] * 4)
    (ch,) = claim_checks("grid", rows)
    assert not ch["parts"]["fall_drift"][0] and "3/4" in ch["parts"]["fall_drift"][1]
    # rows without per-repetition values cannot show it
    rows = grid_fall([10.0] * 4, [8.0] * 4)
    del rows[0]["mean_row_reps"]
    (ch,) = claim_checks("grid", rows)
    assert not ch["parts"]["fall_drift"][0] and "mean_row_reps" in ch["parts"]["fall_drift"][1]


def test_content_loss_after_the_style_step():
    rows = grid_fall([10.0] * 4, [8.0] * 4, l_content_after_style=1500.0)
    (ch,) = claim_checks("grid", rows)
    assert ch["parts"]["l_content"][0] and not ch["parts"]["l_content_after_style"][0]
    assert ch["holds_paper"] and not ch["holds"]
    del rows[0]["l_content_after_style"]
    (ch,) = claim_checks("grid", rows)
    assert ch["parts"]["l_content_after_style"] == (False, "not recorded in the generated row")


def test_reached_target_is_informative():
    rows = grid_fall([10.0] * 4, [8.0] * 4, wins_pct=0.0)
    (ch,) = claim_checks("grid", rows)
    assert not ch["parts"]["reached_target"][0] and ch["holds"]
    assert "(informative)" in ch["parts"]["reached_target"][1]


def test_nervous_margin_is_per_episode():
    gen = {"nervous_moves": 10, "partial_wins_pct": 100.0, "l_content": 30.0, "l_style": 8.0,
           "l_content_after_style": 28.0}
    content = {"nervous_moves": 0, "partial_wins_pct": 100.0, "l_style": 37.0}
    vstyle = {"nervous_moves": 590, "l_content": 828.0}
    (ch,) = claim_checks("grid", _rows("grid", "nervous", gen, content, vstyle))
    ok, text = ch["parts"]["behaviour_margin"]
    assert ok and "1.0 vs content 0.0 nervous moves per episode" in text and "2 % of the style net's effect" in text
    assert "fall_drift" not in ch["parts"] and ch["holds"]
    gen["nervous_moves"] = 9  # more than the content net, but 0.9 per episode: below the margin of 1
    (ch,) = claim_checks("grid", _rows("grid", "nervous", gen, content, vstyle))
    assert ch["parts"]["behaviour"][0] and not ch["parts"]["behaviour_margin"][0] and not ch["holds"]
    assert NERVOUS_MARGIN == 1.0


def test_catch_fall_drifts_left_by_repetition():
    gen = {"mean_paddle": 17.5, "mean_paddle_reps": [17.0, 18.0, 17.5], "wins_pct": 60.0, "l_content": 17.0,
           "l_style": 6.2, "l_content_after_style": 18.0}
    content = {"mean_paddle": 25.6, "mean_paddle_reps": [25.0, 26.0, 25.8], "wins_pct": 100.0, "l_style": 37.3}
    vstyle = {"mean_paddle": 6.8, "wins_pct": 0.0, "l_content": 34.8}
    (ch,) = claim_checks("catch", _rows("catch", "fall", gen, content, vstyle, reps=3))
    assert ch["holds"] and "reached_target" not in ch["parts"]  # catch's task part is already the win
    assert ch["parts"]["fall_drift"][0] and "3/3" in ch["parts"]["fall_drift"][1]
    (ch,) = claim_checks("catch", _rows("catch", "fall", {**gen, "wins_pct": 40.0}, content, vstyle, reps=3))
    assert ch["failed_sides"] == ["task"] and "40 % vs 50 %" in ch["parts"]["task_kept"][1]  # the paper's 50 %
    gen["mean_paddle_reps"] = [30.0, 18.0, 4.5]  # same mean, one repetition drifts right
    (ch,) = claim_checks("catch", _rows("catch", "fall", gen, content, vstyle, reps=3))
    assert not ch["parts"]["fall_drift"][0] and ch["parts"]["behaviour_margin"][0]


def test_task_kept_asks_for_the_papers_rate_not_just_more_than_the_style_net():
    # the paper's generated fall DQN row ends in the target column 40 % of the time: 30 % beats the style
    # net's 0 % (the paper's own task part) but drops the task
    rows = grid_fall([10.0] * 4, [8.0] * 4, partial_wins_pct=30.0)
    (ch,) = claim_checks("grid", rows)
    assert ch["parts"]["task"][0] and not ch["parts"]["task_kept"][0]
    assert "30 % vs 40 % (the paper's generated row)" in ch["parts"]["task_kept"][1]
    assert not ch["holds"] and ch["holds_paper"] and ch["failed_sides"] == ["task"]
    rows = grid_fall([10.0] * 4, [8.0] * 4, partial_wins_pct=40.0)
    assert claim_checks("grid", rows)[0]["parts"]["task_kept"][0]


def test_the_failing_half_is_named():
    (ch,) = claim_checks("grid", grid_fall([8.0] * 4, [8.0] * 4))  # no drift at all, the task kept
    assert ch["failed_sides"] == ["style"] and ch["sides"]["task"]
    (ch,) = claim_checks("grid", grid_fall([8.0] * 4, [8.0] * 4, partial_wins_pct=0.0))
    assert ch["failed_sides"] == ["style", "task"]


def test_task_kept_where_the_paper_has_no_row_uses_the_stated_target():
    from npst_robot.app.reproduce.claims import task_target

    assert task_target("grid", "calm", "dqn", {"wins_pct": 100.0}) == (80.0, "the stated target 80 %")
    assert task_target("grid", "calm", "dqn", {"wins_pct": 100.0}, keep_task=0.5)[0] == 50.0
    assert task_target("catch", "calm", "dqn", {"wins_pct": 90.0})[0] == 72.0  # 80 % of the content's wins
    assert task_target("grid", "nervous", "drqn", {"wins_pct": 0.0}) == (100.0, "the paper's generated row")
    # a row made with --keep-task carries its own target (where the paper has no row)
    from npst_robot.app.reproduce.claims import task_kept

    g = {"partial_wins_pct": 60.0, "strength": {"validation": {"keep_task": 0.5}}}
    assert task_kept("grid", "calm", "dqn", g, {"wins_pct": 100.0}) == (True, "partial wins 60 % vs 50 % "
                                                                          "(the stated target 50 %)")
    assert not task_kept("grid", "calm", "dqn", {"partial_wins_pct": 60.0}, {"wins_pct": 100.0})[0]


def test_evaluate_prints_both_halves_of_each_claim():
    from npst_robot.app.cli.evaluate import claims_text

    text = claims_text("grid", grid_fall([10.0] * 4, [8.0] * 4, partial_wins_pct=30.0))
    assert "- fall DQN: fails on the task side (style ok, task FAILS, losses ok): task_kept: partial wins 30 %" in text
    assert "- fall DQN: holds (style ok, task ok, losses ok)" in claims_text("grid", grid_fall([10.0] * 4, [8.0] * 4))


def grid_scored(style, g_score, c_score, s_score=0.9, partial_wins=100.0):
    gen = {"style_score": g_score, "partial_wins_pct": partial_wins, "wins_pct": 100.0, "l_content": 11.5,
           "l_style": 21.0, "l_content_after_style": 11.7}
    content = {"style_score": c_score, "partial_wins_pct": 100.0, "wins_pct": 100.0, "l_style": 57.1}
    vstyle = {"style_score": s_score, "l_content": 1088.0}
    return _rows("grid", style, gen, content, vstyle)


def test_a_style_without_a_paper_counter_is_judged_by_its_learned_score_on_both_sides():
    """hesitant (a registered style with no [metric]) and a style no longer registered: the style side is the
    learned score above the content net's by SCORE_MARGIN, the task side the stated target."""
    from npst_robot.app.reproduce.claims import SCORE_MARGIN

    for style in ("hesitant", "gone_since"):
        (ch,) = claim_checks("grid", grid_scored(style, 0.5, 0.1))
        assert ch["style"] == style and ch["holds"], ch["parts"]
        assert "fall_drift" not in ch["parts"] and "style score 0.50 vs content 0.10" in ch["parts"]["behaviour"][1]
        (ch,) = claim_checks("grid", grid_scored(style, 0.1 + SCORE_MARGIN / 2, 0.1))
        assert ch["parts"]["behaviour"][0] and not ch["parts"]["behaviour_margin"][0]
        assert ch["failed_sides"] == ["style"]
        (ch,) = claim_checks("grid", grid_scored(style, 0.5, 0.1, partial_wins=70.0))
        assert ch["failed_sides"] == ["task"] and "vs 80 % (the stated target" in ch["parts"]["task_kept"][1]
