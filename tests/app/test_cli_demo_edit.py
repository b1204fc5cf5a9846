"""``demos rm|restore|trim|mv|merge|show --png`` from the command line: exit codes, messages, nothing lost."""

import json
import re
import shutil

import pytest

from npst_robot.app.cli.main import main
from npst_robot.envs.demos import demo_set_dir, load_episode


@pytest.fixture
def grid(tmp_path):
    root = tmp_path / "demos"
    shutil.copytree(demo_set_dir("grid", "content").parent, root / "grid")
    return root / "grid"


def files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.glob("episode_*.json"))}


def test_rm_then_restore_last_from_the_command_line(grid, tmp_path, capsys):
    trash = tmp_path / "trash"
    before = files(grid / "fall")
    assert main(["demos", "rm", str(grid / "fall" / "episode_001.json"), str(grid / "fall" / "episode_003.json"),
                 "--trash", str(trash), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["trashed"]) == 2 and sorted(files(grid / "fall")) == ["episode_000.json", "episode_002.json",
                                                                          "episode_004.json"]
    assert main(["demos", "restore", "--trash", str(trash), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["trash"]
    assert [e["file"] for e in listed] == ["episode_003.json", "episode_001.json"]  # newest first
    assert main(["demos", "restore", "--last", "--trash", str(trash)]) == 0
    assert main(["demos", "restore", listed[1]["id"][:24], "--trash", str(trash)]) == 0
    assert files(grid / "fall") == before
    assert main(["demos", "restore", "nope", "--trash", str(trash)]) == 1
    assert "no trash entry 'nope'" in capsys.readouterr().err


def test_rm_with_one_bad_file_moves_none(grid, tmp_path, capsys):
    (grid / "fall" / "readme.txt").write_text("not an episode")
    before = files(grid / "fall")
    assert main(["demos", "rm", str(grid / "fall" / "episode_000.json"), str(grid / "fall" / "readme.txt"),
                 "--trash", str(tmp_path / "trash")]) == 1
    err = capsys.readouterr().err
    assert "readme.txt" in err and "nothing was moved" in err
    assert files(grid / "fall") == before
    shipped = demo_set_dir("grid", "fall") / "episode_000.json"
    assert main(["demos", "rm", str(shipped), "--trash", str(tmp_path / "trash")]) == 1
    assert "--allow-shipped" in capsys.readouterr().err and shipped.exists()


def test_trim_mv_and_merge_from_the_command_line(grid, tmp_path, capsys):
    src = grid / "content" / "episode_002.json"
    original = src.read_bytes()
    assert main(["demos", "trim", str(src), "--from", "4", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    new = load_episode(doc["path"], replay_check=True)
    assert doc["path"].endswith("episode_005.json") and new.length == load_episode(src).length - 4
    assert src.read_bytes() == original
    assert main(["demos", "trim", str(src), "--from", "3", "--to", "99"]) == 1
    assert "outside the episode" in capsys.readouterr().err
    assert main(["demos", "mv", str(grid / "content" / "episode_005.json"), "--behaviour", "nervous",
                 "--trash", str(tmp_path / "trash"), "--json"]) == 0
    moved = json.loads(capsys.readouterr().out)
    assert load_episode(moved["path"]).behaviour == "nervous" and not (grid / "content" / "episode_005.json").exists()
    assert main(["demos", "merge", str(grid / "nervous"), str(demo_set_dir("grid", "nervous")),
                 "--out", str(tmp_path / "all"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 11
    assert main(["demos", "validate", str(tmp_path / "all")]) == 0
    assert main(["demos", "merge", str(grid / "nervous"), str(grid / "fall"), "--out", str(tmp_path / "x")]) == 1
    assert "mix behaviours" in capsys.readouterr().err and not (tmp_path / "x").exists()


def test_show_draws_the_path_and_a_png(grid, tmp_path, capsys):
    ep = grid / "nervous" / "episode_000.json"
    png = tmp_path / "ep.png"
    assert main(["demos", "show", str(ep), "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "S start  T target  # path  @ end" in out and out.count("\n") > 16
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["demos", "show", str(ep), "--png", str(png)]) == 1  # never overwritten silently
    assert "--overwrite" in capsys.readouterr().err
    catch = demo_set_dir("catch", "content") / "episode_000.json"
    assert main(["demos", "show", str(catch)]) == 0
    lines = capsys.readouterr().out.splitlines()
    steps = [line for line in lines if re.match(r"^ *\d+ \|.{40}\|$", line)]
    assert len(steps) == load_episode(catch).length + 1  # one line per state, the ball on each
    assert all(("o" in line) != ("*" in line) for line in steps)
