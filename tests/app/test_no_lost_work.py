"""Nothing computed or recorded is lost: output checks up front, rescue on a failed final write,
the behaviour bar in model.json, provenance on the console, the run folder on a second Ctrl-C."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from npst_robot.app.cli.main import main
from npst_robot.io import OutputError, check_output_dir, defer_interrupts, write_or_rescue
from npst_robot.paths import models_dir

REWARD = models_dir() / "grid" / "rewards"


@pytest.fixture
def rescue(tmp_path, monkeypatch):
    """Rescued results go to tmp_path/rescued (not the project's runs/rescued/)."""
    root = tmp_path / "rescued"
    root.mkdir()
    monkeypatch.setattr("npst_robot.io.rescue_root", lambda: root)
    return root


def test_check_output_dir(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        check_output_dir(blocker / "out")
    with pytest.raises(OutputError, match="is not a folder"):
        check_output_dir(blocker)
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "model.safetensors").write_bytes(b"")
    with pytest.raises(FileExistsError, match="--overwrite"):
        check_output_dir(tmp_path / "d", ["model.safetensors"])
    assert check_output_dir(tmp_path / "d", ["model.safetensors"], overwrite=True) == tmp_path / "d"
    assert check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking creates nothing
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d", "file"]


def test_write_or_rescue_keeps_the_result_and_names_where(tmp_path, rescue):
    def write(folder):
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "result.txt").write_text("42")
        return folder

    assert write_or_rescue(write, tmp_path / "ok", "x") == tmp_path / "ok"
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="saved in") as info:
        write_or_rescue(write, blocker / "out", "train-grid")
    saved = list(rescue.glob("train-grid-*/result.txt"))
    assert len(saved) == 1 and saved[0].read_text() == "42" and str(saved[0].parent) in str(info.value)


def test_defer_interrupts_holds_ctrl_c_until_the_block_ends():
    import os
    import signal

    with pytest.raises(KeyboardInterrupt):
        with defer_interrupts() as held:
            os.kill(os.getpid(), signal.SIGINT)
            done = True  # the block runs to its end
    assert held.interrupted and done
    with defer_interrupts(reraise=False) as held:
        os.kill(os.getpid(), signal.SIGINT)
    assert held.interrupted


def test_train_rescues_the_model_when_out_cannot_be_written(tmp_path, tiny_preset, rescue, monkeypatch, capsys):
    import npst_robot.io as nio

    monkeypatch.setattr(nio, "check_output_dir", lambda *a, **k: None)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = main(["train", "--scenario", "grid", "--behaviour", "nervous", "--arch", "dqn", "--preset", str(tiny_preset),
               "--reward", str(REWARD / "nervous"), "--out", str(blocker / "out"), "--json"])
    assert rc == 1
    out, err = capsys.readouterr()
    doc = json.loads(out)["error"]
    saved = list(rescue.glob("train-grid-nervous-dqn-*/model.safetensors"))
    assert len(saved) == 1 and str(saved[0].parent) in doc["message"] and "saved in" in err
    from npst_robot.policies.checkpoints import load_checkpoint

    assert load_checkpoint(saved[0], arch="dqn", behaviour="nervous").meta["behaviour"] == "nervous"


def test_record_rescues_the_typed_episode(tmp_path, rescue, monkeypatch, capsys):
    import npst_robot.io as nio

    monkeypatch.setattr(nio, "check_output_dir", lambda *a, **k: None)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setattr("sys.stdin", io.StringIO("sss\n"))
    rc = main(["record", "--scenario", "grid", "--behaviour", "fall", "--out", str(blocker / "out"), "--json"])
    assert rc == 1 and "saved in" in capsys.readouterr().err
    from npst_robot.envs.demos import load_episode

    (saved,) = rescue.glob("record-grid-fall-*/episode_000.json")
    assert load_episode(saved).length == 3


def test_record_goes_to_the_user_folder_by_default(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("npst_robot.paths.runs_dir", lambda *parts: tmp_path.joinpath("runs", *parts))
    monkeypatch.setattr("sys.stdin", io.StringIO("ss\n"))
    assert main(["record", "--scenario", "grid", "--behaviour", "fall", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["path"] == str(tmp_path / "runs" / "demos" / "grid" / "fall" / "episode_000.json")
    assert main(["demos", "list", "--json"]) == 0
    sets = json.loads(capsys.readouterr().out)
    mine = [s for s in sets if s["origin"] == "user"]
    assert mine == [{"scenario": "grid", "behaviour": "fall", "episodes": 1, "interrupted": 1, "invalid": 0,
                     "path": str(tmp_path / "runs" / "demos" / "grid" / "fall"), "origin": "user"}]
    assert {(s["scenario"], s["behaviour"]) for s in sets if s["origin"] == "shipped"} >= {("grid", "fall")}


def test_train_records_the_bar_and_says_which_nets(tmp_path, tiny_preset, capsys):
    from npst_robot.policies.artifacts import model_status

    out = tmp_path / "m"
    rc = main(["train", "--scenario", "grid", "--behaviour", "content", "--arch", "dqn", "--preset", str(tiny_preset),
               "--reward", str(REWARD / "content"), "--out", str(out), "--json"])
    doc = json.loads(capsys.readouterr().out)
    sidecar = json.loads((out / "model.json").read_text())
    bar = sidecar["training"]["bar"]
    assert bar["passes"] is doc["bar"]["passed"] and "text" in bar
    assert rc == (0 if bar["passes"] else 1)
    assert model_status(out / "model.safetensors") == ("complete" if bar["passes"] else "failed bar")
    assert doc["reward"]["origin"] == "shipped" and doc["reward"]["path"].startswith("models/grid/rewards")
    # the rewritten checkpoint still verifies
    from npst_robot.policies.checkpoints import load_checkpoint

    load_checkpoint(out / "model.safetensors")


def test_train_job_records_the_bar(tmp_path, tiny_preset):
    from npst_robot.app.pipeline.train_tasks import train_task

    path = train_task("grid", "nervous", "dqn", preset=str(tiny_preset), out=tmp_path / "m",
                     reward_dir=REWARD / "nervous")
    from npst_robot.policies.artifacts import model_status

    bar = json.loads(path.with_suffix(".json").read_text())["training"]["bar"]
    assert isinstance(bar["passes"], bool) and "nervous_moves" in bar["text"]
    assert model_status(path) == ("complete" if bar["passes"] else "failed bar")


def test_a_flipped_bit_is_refused(grid_nets, tmp_path):
    from npst_robot.policies.checkpoints import CheckpointError, load_checkpoint

    src = grid_nets["content"]
    dst = tmp_path / "model.safetensors"
    data = bytearray(src.read_bytes())
    data[-100] ^= 0x01  # a weight's bit, past the header
    dst.write_bytes(bytes(data))
    dst.with_suffix(".json").write_text(src.with_suffix(".json").read_text())
    with pytest.raises(CheckpointError, match=r"model\.safetensors: its sha256 .* model\.json records"):
        load_checkpoint(dst)


def test_transfer_prints_which_nets_it_uses(grid_nets, tmp_path, capsys):
    rc = main(["transfer", "--scenario", "grid", "--style", "nervous", "--arch", "dqn", "--content",
               str(grid_nets["content"]), "--style-model", str(grid_nets["nervous"]), "--out", str(tmp_path / "t"),
               "--json", "--strength", "0.3"])
    assert rc == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["models"]["content"]["origin"] == "user" and doc["models"]["content"]["status"] == "unknown"
    assert "content net: user model" in err and "style net: user model" in err


def test_run_explains_win_and_keeps_a_consistent_folder_on_a_second_ctrl_c(grid_nets, tmp_path, monkeypatch, capsys):
    import npst_robot.app.pipeline.run_folder as rf

    rc = main(["run", "--style", "nervous", "--content-model", str(grid_nets["content"]), "--style-model",
               str(grid_nets["nervous"]), "--out", str(tmp_path / "run"), "--strength", "0.3"])
    err = capsys.readouterr().err
    assert rc == 0 and "partial win: it ended in the target's column" in err and "content net: user model" in err
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["models"]["style"]["origin"] == "user"

    calls = []

    def ctrl_c_while_drawing(*a, **k):  # the second Ctrl-C lands while the figures are drawn
        calls.append(1)
        raise KeyboardInterrupt

    monkeypatch.setattr(rf, "canvas_png", ctrl_c_while_drawing)
    rc = main(["run", "--style", "nervous", "--content-model", str(grid_nets["content"]), "--style-model",
               str(grid_nets["nervous"]), "--out", str(tmp_path / "run2"), "--strength", "0.3"])
    assert rc == 130 and calls
    folder = tmp_path / "run2"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "canvas.png" in summary["figures_skipped"]
    assert (folder / "trace.csv").stat().st_size > 0 and (folder / "joints.csv").stat().st_size > 0


_KILL_AT_THE_BAR = """
import os, signal, sys
import npst_robot.app.pipeline.train as train
def killed(*a, **k):
    os.kill(os.getpid(), signal.SIGKILL)  # the process dies between saving the net and recording its bar
train.check_and_record_bar = killed
from npst_robot.app.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_train_killed_before_its_bar_leaves_a_net_that_is_never_picked(tmp_path, tiny_preset, monkeypatch):
    """`train` SIGKILLed after writing the net, before the bar: the net says so and `run` keeps the shipped one."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    from npst_robot.policies import artifacts

    home = tmp_path / "home"
    for name in ("config", "data", "models"):
        (home / name).parent.mkdir(parents=True, exist_ok=True)
        (home / name).symlink_to(Path(__file__).resolve().parents[2] / name)
    env = {**os.environ, "NPST_ROBOT_HOME": str(home)}
    proc = subprocess.run([sys.executable, "-c", _KILL_AT_THE_BAR, "train", "--scenario", "grid", "--behaviour",
                           "content", "--arch", "sqn", "--preset", str(tiny_preset), "--reward",
                           str(REWARD / "content")], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    net = home / "runs" / "train" / "grid-content-sqn" / "model.safetensors"
    assert net.exists() and artifacts.model_status(net) == artifacts.UNCHECKED
    monkeypatch.setenv("NPST_ROBOT_HOME", str(home))
    assert artifacts.resolve_model("grid", "content", "sqn").origin == "shipped"
    assert [c.status for c in artifacts.model_candidates("grid", "content", "sqn")][0] == "bar not checked"


def test_two_recorders_on_one_folder_keep_every_episode(tmp_path):
    """Two recorders saving into one folder at the same moment: every episode is kept under its own
    number (a number the other took between the look and the write is skipped), none is clobbered."""
    import threading

    from npst_robot.app.recorder import EpisodeRecorder
    from npst_robot.envs.demos import load_episode

    rounds, barrier, saved, errors = 6, threading.Barrier(2), [], []

    def recorder(first_action):
        for _ in range(rounds):
            rec = EpisodeRecorder("grid", "content", 0)
            rec.reset()
            rec.step(first_action)
            barrier.wait()
            try:
                saved.append((first_action, rec.save(directory=tmp_path, interrupted=True)))
            except Exception as exc:  # noqa: BLE001 - collected and asserted below
                errors.append(exc)

    threads = [threading.Thread(target=recorder, args=(a,)) for a in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    files = sorted(tmp_path.glob("episode_*.json"))
    assert len(files) == len(saved) == 2 * rounds
    for action, path in saved:
        assert list(load_episode(path).actions) == [action]  # each file holds the episode that claimed it


def test_a_number_taken_between_the_look_and_the_write_is_skipped(tmp_path, monkeypatch):
    import npst_robot.app.recorder as recorder
    from npst_robot.envs.demos import load_episode

    first = recorder.EpisodeRecorder("grid", "content", 0)
    first.reset()
    first.step(3)
    taken = first.save(directory=tmp_path, interrupted=True)  # episode_000.json, the other recorder's
    looks = []
    real = recorder.next_episode_path

    def stale_look(directory):  # the first look predates the other recorder's write
        looks.append(1)
        return taken if len(looks) == 1 else real(directory)

    monkeypatch.setattr(recorder, "next_episode_path", stale_look)
    second = recorder.EpisodeRecorder("grid", "content", 0)
    second.reset()
    second.step(1)
    path = second.save(directory=tmp_path, interrupted=True)
    assert path.name == "episode_001.json" and len(looks) == 2
    assert list(load_episode(taken).actions) == [3] and list(load_episode(path).actions) == [1]


def test_run_on_a_full_disk_rescues_the_finished_run(grid_nets, tmp_path, rescue, monkeypatch, capsys):
    """No space left while the run folder is written: the whole run goes to runs/rescued/, the message
    names both folders, and the rescued folder is a complete run (its trace as long as its summary says)."""
    import csv
    import errno

    import npst_robot.app.pipeline.run_folder as rf

    out = tmp_path / "run"
    real = rf.atomic_write_bytes

    def full_disk(path, data, overwrite=False):
        if out in Path(path).parents and Path(path).name != "config.json":  # the disk fills during the run
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, data, overwrite=overwrite)

    monkeypatch.setattr(rf, "atomic_write_bytes", full_disk)
    rc = main(["run", "--style", "nervous", "--content-model", str(grid_nets["content"]), "--style-model",
               str(grid_nets["nervous"]), "--out", str(out), "--strength", "0.3"])
    err = capsys.readouterr().err
    (saved,) = list(rescue.glob("run-nervous-dqn-sim-*"))
    assert rc == 1 and str(out) in err and str(saved) in err and "No space left" in err
    summary = json.loads((saved / "summary.json").read_text())
    with (saved / "trace.csv").open() as f:
        assert len(list(csv.DictReader(f))) == summary["steps"] > 0
    assert summary["run_dir"] == str(saved) and (saved / "config.json").exists() and (saved / "canvas.png").exists()


_TYPE_THEN_DIE = """
import os, signal, sys, time
from npst_robot.app.recorder import EpisodeRecorder
rec = EpisodeRecorder("grid", "content", 4, recorder="keyboard", journal_dir=sys.argv[1])
rec.reset()
for a in (3, 3, 1, 3):
    rec.step(a)
print("typed", flush=True)
os.kill(os.getpid(), signal.SIGKILL)  # the terminal dies mid-episode: nothing saved
"""


def test_a_recorder_killed_mid_episode_leaves_a_journal_that_record_recovers(tmp_path, capsys, monkeypatch):
    """SIGKILL while typing: the steps typed so far are in the journal, and the next `record` into that
    folder saves them as an episode marked interrupted before it records anything new."""
    import signal
    import subprocess
    import sys

    from npst_robot.app.recorder import JOURNAL_PREFIX
    from npst_robot.envs.demos import is_interrupted, load_episode

    out = tmp_path / "demos"
    proc = subprocess.run([sys.executable, "-c", _TYPE_THEN_DIE, str(out)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == -signal.SIGKILL and "typed" in proc.stdout
    (journal,) = list(out.glob(f"{JOURNAL_PREFIX}*.jsonl"))
    with journal.open("a") as f:
        f.write('{"action": 3, "rew')  # a line cut off as the process died: the whole lines are kept
    assert list(out.glob("episode_*.json")) == []
    monkeypatch.setattr("sys.stdin", io.StringIO("dddd\nq\n"))
    rc = main(["record", "--scenario", "grid", "--behaviour", "content", "--out", str(out), "--seed", "5"])
    err = capsys.readouterr().err
    assert rc == 0 and "recovered an episode cut off by a crash" in err
    files = sorted(out.glob("episode_*.json"))
    assert [f.name for f in files] == ["episode_000.json", "episode_001.json"]
    recovered, new = (load_episode(f, replay_check=True) for f in files)
    assert list(recovered.actions) == [3, 3, 1, 3] and recovered.seed == 4 and is_interrupted(recovered)
    assert tuple(recovered.states[-1]) == (9, 3)
    assert list(new.actions) == [3, 3, 3, 3] and new.seed == 5
    assert list(out.glob(f"{JOURNAL_PREFIX}*")) == []  # saved episodes leave no journal


def test_a_journal_another_live_recorder_is_writing_is_left_alone(tmp_path):
    """Two recorders on one folder: the second one's start never 'recovers' the first one's journal while
    that recorder is still running; once its process has ended, the journal is recovered."""
    import subprocess
    import sys

    from npst_robot.app.recorder import JOURNAL_PREFIX, recover_journals

    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        journal = tmp_path / f"{JOURNAL_PREFIX}{live.pid}-1.jsonl"
        from npst_robot.app.recorder import EpisodeRecorder

        rec = EpisodeRecorder("grid", "content", 0, journal_dir=tmp_path)
        rec.reset()
        rec.step(3)
        rec._journal.rename(journal)  # as if the other, live process had written it
        rec._journal = None
        assert recover_journals(tmp_path) == [] and journal.exists()
    finally:
        live.kill()
        live.wait()
    (recovered,) = recover_journals(tmp_path)
    assert recovered[0] == journal and not journal.exists() and recovered[1].name == "episode_000.json"
