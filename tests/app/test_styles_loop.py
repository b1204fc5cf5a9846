"""Your own style, the whole loop through the CLI: styles new -> record (piped keys) -> styles learn
(tiny preset) -> run on the sim arm -> styles remove; and every refusal on the way."""

import io
import json
import shutil
import time

import pytest

from npst_robot.app.cli.main import main as cli_main
from npst_robot.paths import demos_dir

SWAY = "dwddsddwddsddwddsddwddsddwddsddwddsd\n"  # right, with an up or down every third step


@pytest.fixture()
def home(tmp_path, monkeypatch):
    monkeypatch.setenv("NPST_ROBOT_DATA", str(tmp_path))
    return tmp_path


def cli(capsys, *argv, stdin=None, monkeypatch=None):
    if stdin is not None:
        monkeypatch.setattr("sys.stdin", io.StringIO(stdin))
    try:
        code = cli_main([*argv, "--json"])
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    out = capsys.readouterr()
    return code, (json.loads(out.out) if out.out.strip() else None), out.err


def record(capsys, monkeypatch, name, keys, n, scenario="grid"):
    for seed in range(n):
        code, doc, err = cli(capsys, "record", "--scenario", scenario, "--behaviour", name, "--seed", str(seed),
                             stdin=keys, monkeypatch=monkeypatch)
        assert code == 0 and doc["status"] == "complete", err


def test_the_whole_loop_from_a_name_to_the_arm_painting_in_the_mood(home, capsys, monkeypatch, tiny_preset):
    t0 = time.perf_counter()
    code, entry, _ = cli(capsys, "styles", "new", "sway", "--scenario", "grid", "--description", "side to side")
    assert code == 0 and entry["name"] == "sway" and entry["latent"] == "generic"
    record(capsys, monkeypatch, "sway", SWAY, 3)
    code, report, err = cli(capsys, "styles", "learn", "sway", "--scenario", "grid", "--preset", str(tiny_preset))
    assert code == 0, err
    assert report["reward"]["learned_now"] and report["reward"]["distinguishable"]
    assert report["nets"]["dqn"]["trained_now"] and report["nets"]["dqn"]["content"]["origin"] == "shipped"
    code, again, err = cli(capsys, "styles", "learn", "sway", "--scenario", "grid", "--preset", str(tiny_preset))
    assert code == 0 and not again["reward"]["learned_now"] and not again["nets"]["dqn"]["trained_now"], err

    code, run, err = cli(capsys, "run", "--style", "sway", "--backend", "sim", "--preset", str(tiny_preset))
    assert code == 0, err
    assert run["style"] == "sway" and run["status"] == "complete"
    assert isinstance(run["style_score"], float) and isinstance(run["content_run"]["style_score"], float)
    header = (home / run["run_dir"] / "trace.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["step", "action", "action_name", "row", "col"]

    code, shown, _ = cli(capsys, "styles", "show", "sway")
    score = shown["per_scenario"]["grid"]["score"]
    assert code == 0 and score["demos_mean"] == pytest.approx(1.0, abs=1e-3) and len(score["demos"]) == 3
    assert shown["per_scenario"]["grid"]["nets"]["dqn"]["status"] == "complete"

    code, removed, _ = cli(capsys, "styles", "remove", "sway")
    assert code == 0 and (home / removed["trash"] / "demos" / "grid" / "sway" / "episode_002.json").is_file()
    code, _, err = cli(capsys, "run", "--style", "sway", "--backend", "sim")
    assert code == 2 and "unknown style 'sway'" in err
    assert (home / "runs" / "train" / "grid-sway-dqn" / "model.safetensors").is_file()  # runs keep their nets
    assert time.perf_counter() - t0 < 60


def test_recording_into_an_unregistered_name_is_refused_with_the_hint(home, capsys, monkeypatch):
    code, _, err = cli(capsys, "record", "--scenario", "grid", "--behaviour", "wobbly", stdin="d\n",
                       monkeypatch=monkeypatch)
    assert code == 2 and "styles new wobbly" in err
    assert not (home / "runs" / "demos").exists()


def test_learning_refuses_missing_few_and_foreign_demos_naming_what_is_wrong(home, capsys, monkeypatch, tiny_preset):
    cli(capsys, "styles", "new", "sway", "--scenario", "grid")
    code, _, err = cli(capsys, "styles", "learn", "sway", "--scenario", "grid", "--preset", str(tiny_preset))
    assert code == 1 and "no grid demonstrations" in err and "record --scenario grid --behaviour sway" in err
    record(capsys, monkeypatch, "sway", SWAY, 2)
    code, _, err = cli(capsys, "styles", "learn", "sway", "--scenario", "grid", "--preset", str(tiny_preset))
    assert code == 1 and "has 2 complete grid demonstrations" in err and "at least 3" in err
    folder = home / "runs" / "demos" / "grid" / "sway"
    shutil.copy(next((demos_dir() / "catch" / "content").glob("episode_*.json")), folder / "episode_002.json")
    code, _, err = cli(capsys, "styles", "learn", "sway", "--scenario", "grid", "--preset", str(tiny_preset))
    assert code == 1 and "episode_002.json" in err and "metadata.scenario" in err
    (folder / "episode_002.json").write_text("{not json")
    code, _, err = cli(capsys, "styles", "learn", "sway", "--scenario", "grid", "--preset", str(tiny_preset))
    assert code == 1 and "episode_002.json" in err
    assert not (home / "runs" / "irl").exists()  # nothing learned, nothing half-written
    code, _, err = cli(capsys, "styles", "learn", "sway", "--scenario", "catch", "--preset", str(tiny_preset))
    assert code == 2 and "is for grid, not catch" in err


def test_running_a_style_never_learned_names_the_learn_command(home, capsys):
    cli(capsys, "styles", "new", "sway", "--scenario", "grid")
    code, _, err = cli(capsys, "run", "--style", "sway", "--backend", "sim")
    assert code != 0 and "styles learn sway --scenario grid --arch dqn" in err


def test_demos_like_the_content_s_are_learned_with_a_warning_showing_the_score(home, capsys, monkeypatch,
                                                                              tiny_preset):
    cli(capsys, "styles", "new", "plain", "--scenario", "grid")
    record(capsys, monkeypatch, "plain", "ddddddddddddddd\n", 3)  # what the content demos do
    code, report, err = cli(capsys, "styles", "learn", "plain", "--scenario", "grid", "--preset", str(tiny_preset))
    assert code == 0 and not report["reward"]["distinguishable"]
    assert "warning: the plain demos are hard to tell from the content demos" in err and "separation" in err


def test_removing_an_unknown_or_shipped_style_is_refused(home, capsys):
    code, _, err = cli(capsys, "styles", "remove", "ghost")
    assert code == 2 and "unknown style 'ghost'" in err
    code, _, err = cli(capsys, "styles", "remove", "nervous")
    assert code == 2 and "shipped style" in err


def test_demos_of_different_lengths_all_reach_the_learner(home, capsys, monkeypatch):
    from npst_robot.app.pipeline.style_learn import style_demos
    from npst_robot.styles import get

    cli(capsys, "styles", "new", "dip", "--scenario", "grid")
    for n, keys in enumerate(("ss" + "d" * 15 + "ww", "sss" + "d" * 15 + "www", "ssss" + "d" * 15 + "wwww")):
        code, doc, err = cli(capsys, "record", "--scenario", "grid", "--behaviour", "dip", "--seed", "0",
                             stdin=keys + "\n", monkeypatch=monkeypatch)
        assert code == 0 and doc["steps"] == 19 + 2 * n, err
    episodes, excluded, _ = style_demos(get("dip"), "grid")
    assert [len(ep.states) for ep in episodes] == [20, 22, 24] and excluded == []


def test_irl_without_demos_reads_your_recordings_and_says_which_folder(home, capsys, monkeypatch, tiny_preset):
    """`irl` with no --demos learns a set you recorded (runs/demos/), and names the folder it read; a set
    you never recorded comes from the shipped data/demos/."""
    assert cli(capsys, "styles", "new", "sway", "--scenario", "grid")[0] == 0
    record(capsys, monkeypatch, "sway", SWAY, 3)
    code, doc, err = cli(capsys, "irl", "--scenario", "grid", "--behaviour", "sway", "--preset", str(tiny_preset))
    assert code == 0, err
    assert "demonstrations: runs/demos/grid/sway (yours" in err
    assert len(doc["demo_files"]) == 3
    code, doc, err = cli(capsys, "irl", "--scenario", "grid", "--behaviour", "nervous", "--preset", str(tiny_preset))
    assert code == 0, err
    assert "demonstrations: data/demos/grid/nervous (shipped" in err
    assert len(doc["demo_files"]) == len(list((demos_dir() / "grid" / "nervous").glob("episode_*.json")))


def test_a_learn_stopped_by_its_progress_callback_keeps_the_finished_steps_and_resumes(home, capsys, monkeypatch,
                                                                                      tiny_preset):
    """The TUI cancels by raising from ``on_progress``: the reward (finished) stays, the net being trained is
    not written, and the next learn keeps the reward and trains only the net."""
    from npst_robot.app.pipeline.style_learn import learn_style

    assert cli(capsys, "styles", "new", "sway", "--scenario", "grid")[0] == 0
    record(capsys, monkeypatch, "sway", SWAY, 3)
    stages = []

    class Stop(Exception):
        pass

    def stop_in_training(stage, done, total, value, text):
        stages.append((stage, done, total))
        assert 1 <= done <= total and isinstance(value, float) and text
        if stage.startswith("train"):
            raise Stop

    with pytest.raises(Stop):
        learn_style("sway", "grid", preset=str(tiny_preset), log=lambda m: None, on_progress=stop_in_training)
    assert stages[0][0] == "irl grid/sway" and stages[-1] == ("train grid/sway/dqn", 1, stages[-1][2])
    assert (home / "runs" / "irl" / "grid-sway" / "reward.safetensors").is_file()
    assert not (home / "runs" / "train" / "grid-sway-dqn").exists()
    report = learn_style("sway", "grid", preset=str(tiny_preset), log=lambda m: None)
    assert not report["reward"]["learned_now"] and report["nets"]["dqn"]["trained_now"]
