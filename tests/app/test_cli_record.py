"""``npst-robot record``: the line-based keyboard recorder."""

import io
import json

from npst_robot.app.cli.main import main as cli_main
from npst_robot.envs.demos import load_episode


def record(monkeypatch, capsys, text, *args):
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    code = cli_main(["record", *args, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_a_full_grid_episode_from_typed_keys(tmp_path, monkeypatch, capsys):
    code, doc = record(monkeypatch, capsys, "ddddd\nddddd\nddddd\n", "--scenario", "grid", "--behaviour", "content",
                       "--out", str(tmp_path))
    assert code == 0 and doc["status"] == "complete" and doc["steps"] == 15
    ep = load_episode(doc["path"], replay_check=True)
    assert tuple(ep.states[-1]) == (8, 15) and "interrupted" not in ep.extra


def test_end_of_input_keeps_a_partial_episode_on_the_sim_arm(tmp_path, monkeypatch, capsys):
    code, doc = record(monkeypatch, capsys, "ss\n", "--scenario", "grid", "--behaviour", "fall", "--backend", "sim",
                       "--out", str(tmp_path))
    assert code == 0 and doc["status"] == "interrupted" and doc["steps"] == 2
    ep = load_episode(doc["path"])
    assert ep.extra["interrupted"] and ep.infos["joint_position_rad"].shape == (3, 6)


def test_never_overwrites_an_existing_episode(tmp_path, monkeypatch, capsys):
    _, first = record(monkeypatch, capsys, "s\nq\n", "--scenario", "grid", "--behaviour", "fall", "--out", str(tmp_path))
    _, second = record(monkeypatch, capsys, "s\nq\n", "--scenario", "grid", "--behaviour", "fall", "--out", str(tmp_path))
    assert first["path"] != second["path"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_000.json", "episode_001.json"]


def test_catch_on_a_robot_backend_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    assert cli_main(["record", "--scenario", "catch", "--behaviour", "fall", "--backend", "sim",
                     "--out", str(tmp_path)]) == 2


def test_a_resumed_session_continues_after_the_last_episode_even_past_a_gap(tmp_path, monkeypatch, capsys):
    """A set of 000, 001 and 003 (002 was moved to the trash): the next recording is 004, never 002, so
    restoring 002 later finds its name free."""
    for _ in range(4):
        record(monkeypatch, capsys, "s\nq\n", "--scenario", "grid", "--behaviour", "fall", "--out", str(tmp_path))
    assert cli_main(["demos", "rm", str(tmp_path / "episode_002.json"), "--trash", str(tmp_path.parent / "t")]) == 0
    capsys.readouterr()
    monkeypatch.setattr("sys.stdin", io.StringIO("s\nq\n"))
    assert cli_main(["record", "--scenario", "grid", "--behaviour", "fall", "--out", str(tmp_path), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["path"].endswith("episode_004.json")
    assert "3 episodes there (last episode_003.json); this one will be episode_004.json" in captured.err
    assert cli_main(["demos", "restore", "--last", "--trash", str(tmp_path.parent / "t")]) == 0
    assert sorted(p.name for p in tmp_path.glob("episode_*.json")) == [f"episode_00{i}.json" for i in range(5)]
