import json
import subprocess
import sys

from npst_robot.app.cli.main import main


def test_demos_list_json(capsys):
    assert main(["demos", "list", "--json"]) == 0
    sets = [s for s in json.loads(capsys.readouterr().out) if s["origin"] == "shipped"]
    from npst_robot.paths import demos_dir

    assert len(sets) == len([d for d in demos_dir().glob("*/*") if d.is_dir()]) >= 6
    assert set(sets[0]) == {"scenario", "behaviour", "episodes", "interrupted", "invalid", "path", "origin"}
    assert all(s["episodes"] == 5 for s in sets)


def test_demos_validate_json_ok(capsys):
    assert main(["demos", "validate", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    from npst_robot.paths import demos_dir

    assert doc == {"ok": True, "episodes": len(list(demos_dir().rglob("episode_*.json"))), "errors": []}


def test_demos_validate_reports_bad_file(tmp_path, capsys):
    bad = tmp_path / "episode_000.json"
    bad.write_text('{"format": "npst-robot-episode", "format_version": 1, "metad')
    assert main(["demos", "validate", str(tmp_path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert not doc["ok"] and doc["episodes"] == 1
    assert doc["errors"][0]["path"] == str(bad) and "truncated" in doc["errors"][0]["message"]


def test_demos_show_and_env_play(capsys):
    from npst_robot.envs.demos import demo_set_dir

    path = demo_set_dir("grid", "content") / "episode_001.json"
    assert main(["demos", "show", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["metrics"]["win"] is True and doc["behaviour"] == "content"
    assert main(["env", "play", "--scenario", "grid", "--policy", "keys", "--keys", "3" * 15,
                 "--quiet", "--json"]) == 0
    out = capsys.readouterr().out
    assert json.loads(out)["win"] is True


def test_console_script_help():
    out = subprocess.run([sys.executable, "-m", "npst_robot.app.cli.main", "--help"], capture_output=True,
                         text=True, check=True).stdout
    assert "demos" in out and "env" in out
    r = subprocess.run([sys.executable, "-m", "npst_robot.app.cli.main", "demos", "frobnicate"],
                       capture_output=True, text=True)
    assert r.returncode == 2
