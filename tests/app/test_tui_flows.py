"""The terminal UI's safety and discoverability: every exit keeps the work, confirmations,
labels, glyphs, the palette and help, provenance, input checks, queued arm keys, replay."""

import json
import shutil

import numpy as np
import pytest
from textual.widgets import Input, Select, Static

from npst_robot.app.tui.app import NpstApp
from npst_robot.app.tui.widgets import ConfirmScreen, HelpScreen, grid_text
from npst_robot.envs.demos import load_episode


async def wait_until(pilot, cond, limit_s=30.0):
    """Poll ``cond`` while the app runs (no fixed sleeps: the machine may be loaded)."""
    import time

    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        if cond():
            return True
        await pilot.pause(0.05)
    return cond()


def text_of(screen, wid):
    return str(screen.query_one(wid, Static).render())


async def test_quit_mid_episode_saves_it_marked_interrupted_and_exits_cleanly(tmp_path):
    app = NpstApp(demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        screen = app.screen
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("right", "right", "right")
        assert screen.recorder.length == 3
        await pilot.press("q")
        assert await wait_until(pilot, lambda: app.return_code is not None)
    assert app.return_code == 0
    (path,) = (tmp_path / "demos" / "grid" / "content").glob("episode_*.json")
    ep = load_episode(path, replay_check=True)
    assert list(ep.actions) == [3, 3, 3] and ep.extra["interrupted"] and bool(ep.truncations[-1])


async def test_new_episode_and_discard_ask_before_throwing_steps_away(tmp_path):
    app = NpstApp(demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        screen = app.screen
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("right", "right")
        await pilot.press("n")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("n")  # no: keep it
        assert app.screen is screen and screen.recorder.length == 2
        await pilot.press("d")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("escape")
        assert screen.recorder.length == 2
        await pilot.press("s")
        assert "marked interrupted" in text_of(screen, "#record-status")
        assert "1 of 5" in text_of(screen, "#record-count")
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("down")
        await pilot.press("d")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("y")
        assert await wait_until(pilot, lambda: screen.recorder is None) and "discarded" in text_of(screen, "#record-status")
    assert len(list((tmp_path / "demos" / "grid" / "content").glob("episode_*.json"))) == 1


async def test_controls_are_labelled_and_the_canvas_is_cleared_on_a_scenario_switch(tmp_path):
    app = NpstApp(demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        screen = app.screen
        labels = [str(lab.render()) for lab in screen.query(".opt-label")]
        assert labels == ["scenario", "behaviour", "arm"]
        backend = screen.query_one("#backend", Select)
        assert str(backend.value) == "none" and str(backend.query_one("#label").render()) == "no arm"
        grid_frame = str(screen.query_one("#record-canvas", Static).render())
        assert "@@" in grid_frame and "T" in grid_frame
        screen.query_one("#scenario", Select).value = "catch"
        await pilot.pause()
        catch_frame = str(screen.query_one("#record-canvas", Static).render())
        assert catch_frame != grid_frame and "@@" not in catch_frame and "o" in catch_frame and "=" in catch_frame


def test_the_grid_canvas_has_a_glyph_for_each_kind_of_cell():
    painted = np.zeros((4, 4), dtype=bool)
    painted[1, 0] = painted[1, 1] = True
    text = grid_text(painted, 1, 1, (1, 3), start=(1, 0)).plain.splitlines()
    assert text[1] == "S @@ .T "
    assert text[0] == " ." * 4
    painted[2, 2] = True
    assert grid_text(painted, 1, 1, (1, 3)).plain.splitlines()[2] == " . .## ."


async def test_the_palette_holds_the_apps_commands_and_help_lists_the_screen_keys(tmp_path):
    app = NpstApp(demo_root=tmp_path / "demos", runs_root=tmp_path)
    async with app.run_test() as pilot:
        titles = [c.title for c in app.get_system_commands(app.screen)]
        assert any("run" in t.lower() for t in titles)
        for wanted in ("Record: new episode", "Train IRL", "Train net", "Run style on the arm", "E-stop",
                       "Open results", "Switch backend"):
            assert wanted in titles
        (cmd,) = [c for c in app.get_system_commands(app.screen) if c.title == "Open results"]
        await cmd.callback()
        assert type(app.screen).__name__ == "ResultsScreen"
        await pilot.press("question_mark")
        assert await wait_until(pilot, lambda: isinstance(app.screen, HelpScreen))
        keys = text_of(app.screen, "#help-keys")
        for k in ("Replay", "Evaluate", "Quit", "E-STOP", "ctrl+p"):
            assert k in keys
        await pilot.press("escape")
        assert await wait_until(pilot, lambda: type(app.screen).__name__ == "ResultsScreen")
        app.action_show_help_panel()
        assert await wait_until(pilot, lambda: bool(app.screen.query("HelpPanel")))
        await pilot.press("escape")  # Esc closes Textual's keys panel too
        assert await wait_until(pilot, lambda: not app.screen.query("HelpPanel"))
        await pilot.press("ctrl+p")  # the palette, as a person types in it
        assert await wait_until(pilot, lambda: type(app.screen).__name__ == "CommandPalette")
        await pilot.press(*"run")

        def first_hit():
            hits = app.screen.query("CommandList")
            return str(hits.first().get_option_at_index(0).prompt) if hits and hits.first().option_count else ""

        assert await wait_until(pilot, lambda: first_hit().startswith("Run style on the arm"))


async def test_train_says_a_cancelled_net_is_not_used_and_checks_input_first(tmp_path):
    from npst_robot.policies.artifacts import shipped_model_dir

    user = tmp_path / "train" / "grid-content-dqn"
    user.mkdir(parents=True)
    shutil.copy(shipped_model_dir("grid", "content", "dqn") / "model.safetensors", user / "model.safetensors")
    (user / "model.json").write_text(json.dumps({"training": {"cancelled": True}}))
    app = NpstApp(first_screen="train", runs_root=tmp_path)
    async with app.run_test() as pilot:
        screen = app.screen
        models = text_of(screen, "#train-models")
        assert "uses: shipped model" in models and "not used: user model" in models and "(cancelled)" in models
        screen.query_one("#t-episodes", Input).value = "0"
        screen.query_one("#t-episodes", Input).focus()
        await pilot.press("t")  # t works with the episodes box focused
        assert not screen.busy and "episodes: 0 is not allowed" in text_of(screen, "#train-status")
        screen.query_one("#t-episodes", Input).value = "-5"
        await pilot.press("t")
        assert not screen.busy and "-5 is not allowed" in text_of(screen, "#train-status")
        screen.query_one("#t-episodes", Input).value = "1"
        await pilot.press("t")  # the user's (cancelled) model is there and overwrite is off
        assert not screen.busy and "exists; tick overwrite" in text_of(screen, "#train-status")


async def test_train_refuses_a_second_job_and_quitting_mid_training_asks(tmp_path):
    from npst_robot.policies.artifacts import shipped_reward_dir

    shutil.copytree(shipped_reward_dir("grid", "fall"), tmp_path / "irl" / "grid-fall")
    app = NpstApp(first_screen="train", runs_root=tmp_path)
    async with app.run_test() as pilot:
        screen = app.screen
        screen.query_one("#t-behaviour", Select).value = "fall"
        screen.query_one("#t-arch", Select).value = "sqn"
        await pilot.press("t")
        assert screen.busy
        await pilot.press("i")
        assert "refused: a job is running" in text_of(screen, "#train-status")
        await pilot.press("q")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("n")
        assert await wait_until(pilot, lambda: app.screen is screen)
        assert app.return_code is None and screen.busy
        await pilot.press("q")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("y")
        assert await wait_until(pilot, lambda: app.return_code is not None, 120)
    assert app.return_code == 0
    meta = json.loads((tmp_path / "train" / "grid-fall-sqn" / "model.json").read_text())
    assert meta["training"]["cancelled"] is True


@pytest.mark.parametrize("backend", ["sim", "mujoco"])
async def test_record_on_the_sim_arm_queues_keys_during_a_move_and_shows_the_arm(tmp_path, backend):
    if backend == "mujoco":
        pytest.importorskip("mujoco", reason='mujoco is not installed (pip install -e ".[mujoco]")')
    app = NpstApp(demo_root=tmp_path / "demos", sim_clock="realtime")
    async with app.run_test() as pilot:
        screen = app.screen
        screen.query_one("#backend", Select).value = backend
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("right", "right", "right", "right")
        assert await wait_until(pilot, lambda: not screen.busy and screen.recorder.length == 4)
        arm_panel = text_of(screen, "#record-arm")
        assert "reached cell (8, 4)" in arm_panel and "joints (deg)" in arm_panel
        await pilot.press("s")
    (path,) = (tmp_path / "demos" / "grid" / "content").glob("episode_*.json")
    ep = load_episode(path)
    assert list(ep.actions) == [3, 3, 3, 3]
    assert [tuple(c) for c in ep.infos["reached_cell"][1:]] == [(8, 1), (8, 2), (8, 3), (8, 4)]


async def test_quit_mid_run_asks_then_writes_a_consistent_partial_run_folder(grid_nets, tmp_path):
    app = NpstApp(first_screen="run", runs_root=tmp_path, run_defaults={
        "content_model": grid_nets["content"], "style_model": grid_nets["nervous"],
        "out": tmp_path / "run" / "quit-run", "realtime": True, "strength": 0.3})
    async with app.run_test() as pilot:
        screen = app.screen
        models = text_of(screen, "#run-models")
        assert "content net: user model" in models and "style net: user model" in models
        await pilot.press("g")
        assert await wait_until(pilot, lambda: screen.events_seen >= 1)
        await pilot.press("q")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("y")
        assert await wait_until(pilot, lambda: app.return_code is not None, 120)
    summary = json.loads((tmp_path / "run" / "quit-run" / "summary.json").read_text())
    assert summary["status"] == "stopped" and summary["cause"].startswith("e-stop") and summary["steps"] >= 1
    assert (tmp_path / "run" / "quit-run" / "trace.csv").exists()
    from npst_robot.app.tui.results_screen import run_summaries

    assert [s["run"] for s in run_summaries(tmp_path)] == ["quit-run"]


async def test_results_load_the_newest_report_on_entry_and_save_an_evaluation(tmp_path):
    rows = [{"scenario": "grid", "style": "nervous", "arch": "dqn", "row": "npst_generated", "wins_pct": 50.0}]
    (tmp_path / "evaluate" / "a").mkdir(parents=True)
    (tmp_path / "evaluate" / "a" / "rows.json").write_text(json.dumps(rows))
    app = NpstApp(first_screen="results", runs_root=tmp_path)
    async with app.run_test() as pilot:
        screen = app.screen
        table = screen.query_one("#eval-table")
        assert table.row_count == 1  # no key pressed
        new = [{**rows[0], "row": "vanilla_nervous", "model": "shipped (complete)"}]
        screen._vanilla_done(new)
        await pilot.pause()
        assert screen.saved_report is not None and json.loads(screen.saved_report.read_text()) == new
        assert table.get_row_at(0)[-1] == "shipped (complete)"
        screen.action_load()
        assert table.get_row_at(0)[3] == "vanilla_nervous"  # the saved one is the newest now


async def test_replay_on_the_record_screen_reproduces_the_recorded_cells(tmp_path):
    app = NpstApp(demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        screen = app.screen
        screen.query_one("#backend", Select).value = "sim"
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("down", "right", "right")
        assert await wait_until(pilot, lambda: not screen.busy and screen.recorder.length == 3)
        await pilot.press("s")
        await pilot.press("r")
        assert await wait_until(pilot, lambda: screen.replay_report is not None, 60)
        report = screen.replay_report
        assert report.status == "complete" and report.steps == 3 and report.matches == 3
        assert "3 of 3 steps reached" in text_of(screen, "#record-status")


async def test_results_replay_plays_the_selected_run_with_the_record_live_view(tmp_path):
    run = tmp_path / "runs" / "run" / "r1"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"style": "fall", "status": "complete", "backend": "sim"}))
    (run / "trace.csv").write_text("step,action,reached_row,reached_col\n1,3,8,1\n2,1,9,1\n")
    app = NpstApp(first_screen="results", runs_root=tmp_path / "runs", demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        await pilot.press("r")
        assert await wait_until(pilot, lambda: type(app.screen).__name__ == "RecordScreen")
        record = app.screen
        assert await wait_until(pilot, lambda: record.replay_report is not None, 60)
        assert record.replay_report.matches == 2 and record.replay_report.status == "complete"
        assert "@@" in str(record.query_one("#record-canvas", Static).render())


async def test_the_counter_never_reads_more_than_the_set(tmp_path):
    d = tmp_path / "demos" / "grid" / "content"
    d.mkdir(parents=True)
    for k in range(6):
        (d / f"episode_{k:03d}.json").write_text("{}")
    app = NpstApp(demo_root=tmp_path / "demos")
    async with app.run_test():
        count = text_of(app.screen, "#record-count")
        assert "6 episodes (a set needs 5)" in count and "of 5" not in count


async def test_irl_over_an_existing_reward_is_refused_before_it_runs_and_a_failure_stops_the_bar(tmp_path):
    from npst_robot.policies.artifacts import shipped_reward_dir

    shutil.copytree(shipped_reward_dir("grid", "fall"), tmp_path / "runs" / "irl" / "grid-fall")
    (tmp_path / "demos").mkdir()
    app = NpstApp(first_screen="train", runs_root=tmp_path / "runs", demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        screen = app.screen
        screen.query_one("#t-behaviour", Select).value = "fall"
        await pilot.press("i")
        assert not screen.busy and "exists; tick overwrite" in text_of(screen, "#train-status")
        screen.query_one("#t-behaviour", Select).value = "nervous"  # no demos under demo_root: IRL fails
        await pilot.press("i")
        assert await wait_until(pilot, lambda: not screen.busy, 60)
        assert "IRL failed" in text_of(screen, "#train-status")
        assert screen.query_one("#train-progress").total is not None  # not left animating


async def test_a_new_run_clears_the_previous_runs_panels(grid_nets, tmp_path):
    app = NpstApp(first_screen="run", run_defaults={
        "content_model": grid_nets["content"], "style_model": grid_nets["nervous"], "out": tmp_path / "run",
        "max_steps": 3, "strength": 0.3})
    async with app.run_test() as pilot:
        screen = app.screen
        await pilot.press("g")
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert screen.query_one("#qvalues").row_count == 4
        app.run_defaults["out"] = tmp_path / "run2"
        screen.action_start()  # the panels are cleared before the worker's first step can land
        assert screen.query_one("#qvalues").row_count == 0
        assert str(screen.query_one("#joints", Static).render()) == "-"
        await app.workers.wait_for_complete()


async def test_estop_while_recording_on_the_sim_arm_disables_it_and_keeps_the_steps(tmp_path):
    app = NpstApp(demo_root=tmp_path / "demos", sim_clock="realtime")
    async with app.run_test() as pilot:
        screen = app.screen
        screen.query_one("#backend", Select).value = "sim"
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("right")
        assert await wait_until(pilot, lambda: not screen.busy and screen.recorder.length == 1)
        arm = screen.env.arm
        await pilot.press("right", "e")  # the e-stop lands during (or right after) the second move
        assert app.last_estop["arms"] == ["Record"] and not arm.is_enabled
        assert app.last_estop["halted_at"] - app.last_estop["key_time"] < arm.control_period_s
        assert await wait_until(pilot, lambda: not screen.busy)
        assert "E-STOP" in text_of(screen, "#record-status") and "E-STOPPED" in text_of(screen, "#record-arm")
        await pilot.press("right")
        assert "e-stopped" in text_of(screen, "#record-status")
        await pilot.press("s")
        assert not arm.is_connected and "Record" not in app.enabled_arms
    (path,) = (tmp_path / "demos" / "grid" / "content").glob("episode_*.json")
    assert load_episode(path).extra["interrupted"]


async def test_the_estop_halts_in_the_input_path_even_without_its_binding(tmp_path):
    """The e-stop's hook into Textual's key delivery (a private API) works on the Textual installed: the arm is
    halted with the binding's action switched off. A Textual release that moves the hook fails here."""
    calls = []
    app = NpstApp(demo_root=tmp_path / "demos")
    app.action_estop = lambda: calls.append("binding")  # the binding now only records that it ran
    async with app.run_test() as pilot:
        assert app.estop_at_input
        app.arm_enabled("Fake", lambda: calls.append("halt"))
        await pilot.press("e")
        assert await wait_until(pilot, lambda: "binding" in calls)
    assert calls == ["halt", "binding"] and app.last_estop["arms"] == ["Fake"]


async def test_estop_halts_where_the_key_arrives_but_not_when_typed_into_the_palette(tmp_path):
    calls = []
    app = NpstApp(demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        app.arm_enabled("Fake", lambda: calls.append("halt"), lambda: calls.append("report"))
        await pilot.press("ctrl+p")
        assert await wait_until(pilot, lambda: type(app.screen).__name__ == "CommandPalette")
        await pilot.press("e")  # a search for "e-stop", "record", ...
        assert calls == []
        await pilot.press("escape")
        assert await wait_until(pilot, lambda: type(app.screen).__name__ == "RecordScreen")
        await pilot.press("e")
        assert await wait_until(pilot, lambda: calls == ["halt", "report"])
        app.arm_released("Fake")
        await pilot.press("e")  # nothing enabled: nothing halted
        assert calls == ["halt", "report"] and app.last_estop["arms"] == []
