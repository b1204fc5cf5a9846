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
