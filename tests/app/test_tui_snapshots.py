"""Snapshots of every screen at 80x24 and 120x40 (pytest-textual-snapshot; update with --snapshot-update).

What a person sees: labels, the glyph canvas and its legend, the model lines, the
footer with Quit, nothing essential cut at 80x24.
"""

from pathlib import Path

import pytest

pytest.importorskip("pytest_textual_snapshot", reason="needs pytest-textual-snapshot (the test extra)")

from npst_robot.app.tui.app import NpstApp  # noqa: E402

SIZES = [(80, 24), (120, 40)]


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Relative folders (so the paths on screen do not depend on the machine)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("screen", ["record", "train", "run", "results"])
@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_screen_snapshot(screen, size, in_tmp, snap_compare):
    app = NpstApp(first_screen=screen, demo_root=Path("demos"), runs_root=Path("runs"),
                  run_defaults={"shipped": True})
    assert snap_compare(app, terminal_size=size)


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_episodes_screen_snapshot(size, in_tmp, snap_compare):
    """The episode browser over a set of five: the table, the env picture, the folder, E-STOP in the footer."""
    import shutil

    from npst_robot.envs.demos import demo_set_dir

    shutil.copytree(demo_set_dir("grid", "content"), in_tmp / "demos" / "grid" / "content")
    app = NpstApp(first_screen="episodes", demo_root=Path("demos"), runs_root=Path("runs"))
    assert snap_compare(app, terminal_size=size)
