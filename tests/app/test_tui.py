"""The terminal UI, driven headless by the Pilot (real Textual, real sim arm, real NPST)."""

import asyncio

from textual.widgets import Select, Static

from npst_robot.app.tui.app import NpstApp
from npst_robot.envs.demos import load_episode
from npst_robot.paths import project_root

ROOT = project_root()


async def wait_until(pilot, cond, limit=400):
    for _ in range(limit):
        if cond():
            return True
        await pilot.pause(0.05)
    return cond()


async def test_record_a_grid_episode_by_keys_and_find_it_on_disk(tmp_path):
    app = NpstApp(demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        screen = app.screen
        assert "0 of 5" in str(screen.query_one("#record-count", Static).render())
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press(*["right"] * 15)
        assert screen.recorder.done
        await pilot.press("s")
        files = sorted((tmp_path / "demos" / "grid" / "content").glob("episode_*.json"))
        assert len(files) == 1 and screen.last_saved == files[0]
        assert "1 of 5" in str(screen.query_one("#record-count", Static).render())
    ep = load_episode(files[0], replay_check=True)
    assert list(ep.actions) == [3] * 15 and bool(ep.terminations[-1])
    assert tuple(ep.states[-1]) == (8, 15)


async def test_without_a_demo_root_recordings_go_to_the_user_folder_never_the_shipped_one(tmp_path, monkeypatch):
    """No --demo-root: the episode is saved where the counter counts (runs/demos/), seeded by that count,
    and the shipped data/demos/ is left alone."""
    import shutil

    home = tmp_path / "home"
    home.mkdir()
    for name in ("config", "models"):
        (home / name).symlink_to(ROOT / name)
    shutil.copytree(ROOT / "data", home / "data")  # a copy: a regression writes there, not into the repository
    monkeypatch.setenv("NPST_ROBOT_HOME", str(home))
    shipped_before = sorted(p.name for p in (home / "data" / "demos" / "grid" / "content").iterdir())
    app = NpstApp()
    async with app.run_test() as pilot:
        screen = app.screen
        for n in range(2):
            await pilot.press("n")
            assert await wait_until(pilot, lambda: screen.recorder is not None and screen.recorder.length == 0)
            assert screen.recorder.seed == n  # the next episode's number, counted in the folder it is saved in
            await pilot.press(*["right"] * 15)
            await pilot.press("s")
            assert await wait_until(pilot, lambda: screen.last_saved is not None and
                                    screen.last_saved.name == f"episode_{n:03d}.json")
        assert "2 of 5" in str(screen.query_one("#record-count", Static).render())
    saved = sorted((home / "runs" / "demos" / "grid" / "content").glob("episode_*.json"))
    assert [p.name for p in saved] == ["episode_000.json", "episode_001.json"]
    assert sorted(p.name for p in (home / "data" / "demos" / "grid" / "content").iterdir()) == shipped_before


async def test_record_on_the_sim_arm_keeps_joint_states_and_discard_writes_nothing(tmp_path):
    app = NpstApp(demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        screen = app.screen
        screen.query_one("#behaviour", Select).value = "fall"
        screen.query_one("#backend", Select).value = "sim"
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("down")
        assert await wait_until(pilot, lambda: not screen.busy and screen.recorder.length == 1)
        await pilot.press("d", "y")  # discard asks first
        assert await wait_until(pilot, lambda: screen.recorder is None)
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("down")
        assert await wait_until(pilot, lambda: not screen.busy and screen.recorder.length == 1)
        arm = screen.env.arm
        await pilot.press("s")
        assert not arm.is_connected
    files = list((tmp_path / "demos" / "grid" / "fall").glob("episode_*.json"))
    assert len(files) == 1
    ep = load_episode(files[0])
    assert ep.extra["interrupted"] and ep.infos["joint_position_rad"].shape == (2, 6)
    assert tuple(ep.infos["reached_cell"][-1]) == (9, 0)


async def test_run_a_style_to_the_end_on_sim(grid_nets, tmp_path):
    app = NpstApp(first_screen="run", run_defaults={
        "content_model": grid_nets["content"], "style_model": grid_nets["nervous"], "out": tmp_path / "run",
        "strength": 0.3})
    async with app.run_test() as pilot:
        screen = app.screen
        await pilot.press("g")
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert screen.error is None and screen.report is not None
        assert screen.report.status == "complete"
        assert screen.events_seen == screen.report.summary["steps"] > 0
        assert "complete" in str(screen.query_one("#run-status", Static).render())
        assert screen.query_one("#qvalues").row_count == 4
        assert str(screen.query_one("#joints", Static).render()).count(".") == 6
    assert (tmp_path / "run" / "trace.csv").exists()


def _realtime_run_app(grid_nets, tmp_path, **kwargs) -> NpstApp:
    """The TUI on its Run screen, set up for a nervous run of the sim arm on the real-time clock."""
    return NpstApp(first_screen="run", run_defaults={
        "content_model": grid_nets["content"], "style_model": grid_nets["nervous"], "out": tmp_path / "run",
        "realtime": True, "strength": 0.3}, **kwargs)


async def test_estop_stops_the_sim_arm_at_once(grid_nets, tmp_path):
    app = _realtime_run_app(grid_nets, tmp_path)
    async with app.run_test() as pilot:
        screen = app.screen
        await pilot.press("g")
        assert await wait_until(pilot, lambda: screen.events_seen >= 1)
        await pilot.press("e")
        arm = screen.control.arm
        assert not arm.is_enabled
        commands = arm.commands_received
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert arm.commands_received == commands  # not one command after the e-stop
        assert screen.report.status == "stopped"
        assert screen.report.summary["steps"] < 60
        status = str(screen.query_one("#run-status", Static).render())
        assert "stopped" in status and "(e-stop: the arm was stopped" in status and "not enabled" not in status
        # the key reached the arm within one control period of its arrival
        assert app.last_estop["arms"] == ["Run"]
        assert app.last_estop["halted_at"] - app.last_estop["key_time"] < arm.control_period_s
        # a second e-stop after the run never overwrites its summary
        await pilot.press("e")
        assert str(screen.query_one("#run-status", Static).render()) == status
    assert (tmp_path / "run" / "summary.json").exists()


async def test_estop_from_the_results_screen_stops_a_running_arm(grid_nets, tmp_path):
    app = _realtime_run_app(grid_nets, tmp_path, runs_root=tmp_path)
    async with app.run_test() as pilot:
        run_screen = app.screen
        await pilot.press("g")
        assert await wait_until(pilot, lambda: run_screen.events_seen >= 1)
        await pilot.press("4")
        assert await wait_until(pilot, lambda: type(app.screen).__name__ == "ResultsScreen")
        arm = run_screen.control.arm
        assert arm.is_enabled  # still moving while another screen is shown
        await pilot.press("e")
        assert not arm.is_enabled
        assert app.last_estop["arms"] == ["Run"]
        assert app.last_estop["halted_at"] - app.last_estop["key_time"] < arm.control_period_s
        commands = arm.commands_received
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert arm.commands_received == commands
        assert run_screen.report.status == "stopped" and run_screen.report.summary["steps"] < 60


async def test_screens_switch_by_number_keys(tmp_path):
    app = NpstApp(demo_root=tmp_path, runs_root=tmp_path)
    async with app.run_test() as pilot:
        for key, name in (("2", "TrainScreen"), ("4", "ResultsScreen"), ("3", "RunScreen"), ("1", "RecordScreen")):
            await pilot.press(key)
            assert type(app.screen).__name__ == name


async def test_record_catch_the_ball_falls_on_a_timer(tmp_path):
    # 39 ticks of 0.1 s: the first key press lands within the episode even when a
    # loaded machine delays it by a few hundred milliseconds (0.02 s ticks did not)
    app = NpstApp(demo_root=tmp_path / "demos", catch_tick_s=0.1)
    async with app.run_test() as pilot:
        screen = app.screen
        screen.query_one("#scenario", Select).value = "catch"
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("left")
        assert await wait_until(pilot, lambda: screen.recorder.done)
        await pilot.press("s")
    (path,) = (tmp_path / "demos" / "catch" / "content").glob("episode_*.json")
    ep = load_episode(path, replay_check=True)
    assert len(ep.actions) == 39  # one ball row per tick, with no key pressed after the first
    assert 1 in list(ep.actions) and set(ep.actions) <= {0, 1}


async def test_results_show_a_saved_report_and_the_runs(tmp_path):
    import json

    rows = [{"scenario": "grid", "style": "nervous", "arch": "dqn", "row": r, "l_content": 0.1, "l_style": 2.0,
             "nervous_moves": 12, "average_steps": 60.0, "wins_pct": 0.0, "partial_wins_pct": 10.0,
             "style_score": score}
            for r, score in (("vanilla_content", -0.1), ("vanilla_style", 0.9), ("npst_generated", 0.5))]
    (tmp_path / "evaluate" / "grid").mkdir(parents=True)
    (tmp_path / "evaluate" / "grid" / "rows.json").write_text(json.dumps(rows))
    (tmp_path / "run" / "r1").mkdir(parents=True)
    (tmp_path / "run" / "r1" / "summary.json").write_text(json.dumps({"style": "fall", "status": "complete",
                                                                      "style_score": 0.47}))
    app = NpstApp(first_screen="results", runs_root=tmp_path)
    async with app.run_test() as pilot:
        assert app.screen.query_one("#runs-table").row_count == 1
        await pilot.press("l")
        table = app.screen.query_one("#eval-table")
        assert table.row_count == 3
        assert table.get_row_at(2)[3] == "npst_generated"
        from npst_robot.app.tui.results_screen import HEADERS, RUN_HEADERS

        assert table.get_row_at(2)[HEADERS.index("score")] == "0.500"  # the learned style score
        runs = app.screen.query_one("#runs-table")
        assert runs.get_row_at(0)[RUN_HEADERS.index("score")] == "0.470"


async def test_train_shows_progress_and_cancels(tmp_path):
    import shutil

    from npst_robot.policies.artifacts import shipped_reward_dir

    shutil.copytree(shipped_reward_dir("grid", "fall"), tmp_path / "irl" / "grid-fall")
    app = NpstApp(first_screen="train", runs_root=tmp_path)
    async with app.run_test() as pilot:
        screen = app.screen
        screen.query_one("#t-behaviour", Select).value = "fall"
        screen.query_one("#t-arch", Select).value = "sqn"
        await pilot.press("t")
        assert await wait_until(pilot, lambda: len(screen.curve) >= 2)
        await pilot.press("c")
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert "cancelled" in str(screen.query_one("#train-status", Static).render())
        assert screen.query_one("#train-progress").progress >= 1
    assert (tmp_path / "train" / "grid-fall-sqn" / "model.safetensors").exists()


async def test_quitting_with_an_unsaved_episode_on_an_unwritable_root_rescues_it(tmp_path, monkeypatch):
    """The demo root cannot be written (a file is in the way): the episode in progress is not dropped on quit
    but saved to runs/rescued/, and the note printed after the UI closes says where."""
    rescued = tmp_path / "rescued"
    rescued.mkdir()
    monkeypatch.setattr("npst_robot.io.rescue_root", lambda: rescued)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    app = NpstApp(demo_root=blocker / "demos")
    async with app.run_test() as pilot:
        screen = app.screen
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        await pilot.press("right", "right", "down")
        assert screen.recorder.length == 3
        screen.keep_work()
    (saved,) = list(rescued.glob("record-grid-content-*/episode_*.json"))
    ep = load_episode(saved)
    assert list(ep.actions) == [3, 3, 1] and ep.extra.get("interrupted") is True
    assert len(app.exit_notes) == 1 and str(saved.parent) in app.exit_notes[0] and "3 steps" in app.exit_notes[0]


def test_the_tui_refuses_no_terminal_and_an_unusable_demo_root_before_it_starts(tmp_path, monkeypatch, capsys):
    from npst_robot.app.cli.main import main

    assert main(["tui"]) == 2  # the test's stdin is not a TTY
    assert "needs a terminal" in capsys.readouterr().err
    monkeypatch.setattr("sys.stdin.isatty", lambda: True)
    monkeypatch.setattr("sys.stdout.isatty", lambda: True)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["tui", "--demo-root", str(blocker)]) == 2
    err = capsys.readouterr().err
    assert "--demo-root" in err and str(blocker) in err


async def test_the_record_screen_recovers_a_journal_left_by_a_crash(tmp_path):
    from npst_robot.app.recorder import JOURNAL_PREFIX, EpisodeRecorder
    from npst_robot.envs.demos import is_interrupted

    folder = tmp_path / "demos" / "grid" / "content"
    crashed = EpisodeRecorder("grid", "content", 0, recorder="tui", journal_dir=folder)
    crashed.reset()
    crashed.step(3)
    crashed.step(1)  # ... and the process died here: the journal is all that is left
    del crashed
    assert len(list(folder.glob(f"{JOURNAL_PREFIX}*"))) == 1
    app = NpstApp(demo_root=tmp_path / "demos")
    async with app.run_test() as pilot:
        screen = app.screen
        await pilot.press("n")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        assert screen.recorder.seed == 1  # numbered after the recovered episode
        assert "1 of 5" in str(screen.query_one("#record-count", Static).render())
    (saved,) = sorted(folder.glob("episode_*.json"))
    ep = load_episode(saved)
    assert list(ep.actions) == [3, 1] and is_interrupted(ep)


async def test_a_registered_style_is_offered_to_record_and_train_and_to_run_once_learned(tmp_path, monkeypatch):
    """The selects read the style registry: a style made by `styles new` is a behaviour to record and
    train at once, and a style to run only when a net of it exists."""
    from npst_robot import styles

    home = tmp_path / "home"
    home.mkdir()
    for name in ("config", "data", "models"):
        (home / name).symlink_to(ROOT / name)
    monkeypatch.setenv("NPST_ROBOT_HOME", str(home))
    styles.create("dip", ["grid"], "dips low on its way")
    app = NpstApp(demo_root=tmp_path / "demos", runs_root=tmp_path / "runs")
    async with app.run_test() as pilot:
        options = lambda sel: [v for _, v in sel._options]  # noqa: E731
        assert "dip" in options(app.screen.query_one("#behaviour", Select))
        await pilot.press("2")
        assert "dip" in options(app.screen.query_one("#t-behaviour", Select))
        await pilot.press("3")
        run_styles = options(app.screen.query_one("#style", Select))
        assert "nervous" in run_styles and "dip" not in run_styles


async def test_a_new_style_from_the_record_screen_is_recorded_learned_on_train_and_offered_to_run(
        tmp_path, monkeypatch, tiny_preset):
    """Record's w registers a style (a refused name keeps the dialog open with the rule), its demos are
    recorded by keys, Train's l learns it with progress, and Run lists it when Run is shown again."""
    monkeypatch.setenv("NPST_ROBOT_DATA", str(tmp_path))
    app = NpstApp()
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.screen
        await pilot.press("w")
        assert await wait_until(pilot, lambda: app.screen is not screen)
        dialog = app.screen
        await pilot.press(*"Bad", "enter", "enter")
        assert "refused" in str(dialog.query_one("#new-style-error", Static).render())
        assert app.screen is dialog and not (tmp_path / "runs" / "styles").exists()
        dialog.query_one("#new-style-name").value = ""
        dialog.query_one("#new-style-name").focus()
        await pilot.press(*"sway", "enter", *"side to side", "enter")
        assert await wait_until(pilot, lambda: app.screen is screen)
        assert screen.behaviour == "sway" and (tmp_path / "runs" / "styles" / "sway" / "style.toml").is_file()
        keys = {"d": "right", "w": "up", "s": "down"}
        for _ in range(3):
            await pilot.press("n")
            assert await wait_until(pilot, lambda: screen.recorder is not None and not screen.recorder.length)
            await pilot.press(*(keys[k] for k in "dwddsdd" * 3))
            assert screen.recorder.done
            await pilot.press("s")
        assert len(list((tmp_path / "runs" / "demos" / "grid" / "sway").glob("episode_*.json"))) == 3

        await pilot.press("3")
        assert "sway" not in app.screen._styles  # not learned yet
        await pilot.press("2")
        train = app.screen
        assert "sway" in train._behaviours
        train.query_one("#t-behaviour", Select).value = "sway"
        preset = train.query_one("#t-preset", Select)
        preset.set_options([("tiny", str(tiny_preset))])
        preset.value = str(tiny_preset)
        await pilot.press("l")
        assert await wait_until(pilot, lambda: len(train.curve) >= 1)
        await app.workers.wait_for_complete()
        await pilot.pause()
        status = str(train.query_one("#train-status", Static).render())
        assert "learned sway on grid" in status, status
        assert train.query_one("#train-progress").progress >= 1
        assert (tmp_path / "runs" / "train" / "grid-sway-dqn" / "model.safetensors").is_file()
        await pilot.press("3")
        assert await wait_until(pilot, lambda: "sway" in app.screen._styles)
        app.screen.query_one("#style", Select).value = "sway"
        await pilot.pause()
        assert "sway" in str(app.screen.query_one("#run-models", Static).render())
