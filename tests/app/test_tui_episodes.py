"""The Episodes screen (browse, replay step by step, trash, restore) and the Record screen's last-episode keys."""

import shutil

import pytest

from npst_robot.app.tui.app import KEYS_ONLY, PALETTE, NpstApp
from npst_robot.app.tui.widgets import ConfirmScreen
from npst_robot.envs.demo_tools import list_trash
from npst_robot.envs.demos import demo_set_dir, load_episode


async def wait_until(pilot, cond, limit=400):
    for _ in range(limit):
        if cond():
            return True
        await pilot.pause(0.05)
    return cond()


@pytest.fixture
def demos(tmp_path):
    root = tmp_path / "demos"
    shutil.copytree(demo_set_dir("grid", "content"), root / "grid" / "content")
    return root


def table_rows(screen):
    table = screen.query_one("#episodes-table")
    return [[str(c) for c in table.get_row_at(i)] for i in range(table.row_count)]


async def test_browse_replay_trash_and_restore_an_episode(demos):
    folder = demos / "grid" / "content"
    before = {p.name: p.read_bytes() for p in folder.glob("episode_*.json")}
    app = NpstApp(demo_root=demos, first_screen="record", replay_tick_s=0.01)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("5")
        assert await wait_until(pilot, lambda: type(app.screen).__name__ == "EpisodesScreen")
        screen = app.screen
        rows = table_rows(screen)
        assert [r[0] for r in rows] == ["000", "001", "002", "003", "004"]
        assert all(r[2] == "win" for r in rows)  # the content demos reach the target
        await pilot.press("down", "enter")  # the second episode, replayed step by step
        ep = load_episode(folder / "episode_001.json")
        assert await wait_until(pilot, lambda: screen.current is not None and screen.t == ep.length)
        assert "step 15 of 15" in str(screen.query_one("#episodes-status").render())
        assert tuple(screen.env.unwrapped.state.to_array()) == tuple(ep.states[-1])
        await pilot.press("comma", "comma")  # two steps back, paused
        assert screen.t == ep.length - 2 and screen._timer is None
        assert tuple(screen.env.unwrapped.state.to_array()) == tuple(ep.states[-3])
        await pilot.press("full_stop")
        assert screen.t == ep.length - 1

        await pilot.press("x")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("y")
        assert await wait_until(pilot, lambda: not (folder / "episode_001.json").exists())
        assert len(table_rows(screen)) == 4 and [e.file for e in list_trash()] == ["episode_001.json"]
        await pilot.press("u")
        assert await wait_until(pilot, lambda: (folder / "episode_001.json").exists())
        assert len(table_rows(screen)) == 5 and list_trash() == []
    assert {p.name: p.read_bytes() for p in folder.glob("episode_*.json")} == before


async def test_the_shipped_source_is_read_only_and_a_refused_trash_keeps_the_file(demos):
    app = NpstApp(demo_root=demos, first_screen="episodes", replay_tick_s=0.01)
    async with app.run_test(size=(120, 40)) as pilot:
        screen = app.screen
        screen.query_one("#ep-source").value = "shipped"
        screen.query_one("#ep-behaviour").value = "fall"
        assert await wait_until(pilot, lambda: "read-only" in str(screen.query_one("#episodes-folder").render()))
        assert len(table_rows(screen)) == 5
        await pilot.press("x")
        assert "read-only" in str(screen.query_one("#episodes-status").render())
        assert not isinstance(app.screen, ConfirmScreen)
        screen.query_one("#ep-source").value = "user"
        screen.query_one("#ep-behaviour").value = "content"
        assert await wait_until(pilot, lambda: len(table_rows(screen)) == 5)
        await pilot.press("x")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("n")  # kept
        assert await wait_until(pilot, lambda: app.screen is screen)
    assert len(list((demos / "grid" / "content").glob("episode_*.json"))) == 5 and list_trash() == []


async def test_record_trash_the_last_episode_and_record_it_again(tmp_path):
    app = NpstApp(demo_root=tmp_path / "demos")
    folder = tmp_path / "demos" / "grid" / "content"
    async with app.run_test() as pilot:
        screen = app.screen
        for _ in range(2):
            await pilot.press("n")
            assert await wait_until(pilot, lambda: screen.recorder is not None)
            await pilot.press(*["right"] * 15, "s")
        assert sorted(p.name for p in folder.glob("episode_*.json")) == ["episode_000.json", "episode_001.json"]
        first_take = (folder / "episode_001.json").read_bytes()
        last_seed = load_episode(folder / "episode_001.json").seed
        await pilot.press("x")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("n")  # asked first: kept
        assert await wait_until(pilot, lambda: app.screen is screen)
        assert (folder / "episode_001.json").exists()
        await pilot.press("a")
        assert await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("y")
        assert await wait_until(pilot, lambda: screen.recorder is not None)
        assert not (folder / "episode_001.json").exists() and screen.recorder.seed == last_seed
        await pilot.press(*["right"] * 15, "s")
        # the new take is the set's last episode again; the first take waits in the trash
        assert await wait_until(pilot, lambda: (folder / "episode_001.json").exists())
        assert sorted(p.name for p in folder.glob("episode_*.json")) == ["episode_000.json", "episode_001.json"]
        (entry,) = list_trash()
        assert (entry.folder / entry.file).read_bytes() == first_take


def test_every_palette_command_names_an_action_of_its_screen():
    for title, _, mode, action in PALETTE:
        if action is None:
            continue
        screen = NpstApp.MODES[mode]
        name = action.split("(")[0]
        assert hasattr(screen, f"action_{name}"), f"palette {title!r}: {screen.__name__} has no action {name}"


def test_the_palette_and_the_screens_bindings_agree():
    palette = {(mode, action.split("(")[0]): help_text for _, help_text, mode, action in PALETTE if action}
    for mode, screen in NpstApp.MODES.items():
        for b in screen.BINDINGS:
            name = b.action.split("(")[0]
            if name in KEYS_ONLY:
                continue
            assert (mode, name) in palette, f"{screen.__name__}'s key {b.key} ({name}) has no palette command"
            key = (b.key_display or b.key).lower()
            assert palette[(mode, name)].lower().endswith(f", {key})"), \
                f"the palette's {mode} {name} does not name its key {key}: {palette[(mode, name)]!r}"
