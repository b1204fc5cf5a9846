"""Fault injection on the writers of a user's artefacts: a demo, a net, a reward, a strength choice,
a run folder's files.

Each writer is (1) killed with a real SIGKILL in a subprocess at each of its writes, (2) starved
of disk (the sync of a write raises ENOSPC), and (3) raced by a second writer on the same name.
After each: every file written before is intact, a finished artefact is whole, and an artefact
cut off is never picked up as complete by the readers (artifacts.model_status, describe_reward,
the demo loader, the strength cache).
"""

from __future__ import annotations

import errno
import hashlib
import json
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from npst_robot.io import atomic_write_bytes

#: One call per writer, run in a subprocess by _KILLER or in-process by _write: (name, Python statement).
#: Each writes into the folder ``out`` (a pathlib.Path) and names its artefacts the same on every call.
WRITERS = {
    "episode": "from npst_robot.app.recorder import EpisodeRecorder\n"
               "rec = EpisodeRecorder('grid', 'content', 0)\nrec.reset()\nrec.step(3)\n"
               "from npst_robot.envs.demos import save_episode\n"
               "save_episode(rec.to_episode(interrupted=True), out / 'episode_000.json')",
    "checkpoint": "import torch\nfrom npst_robot.policies.qnets import build_qnet\n"
                  "from npst_robot.policies.checkpoints import save_checkpoint\ntorch.manual_seed(0)\n"
                  "save_checkpoint(build_qnet('sqn', (4, 16, 16), 4), out / 'model', {'arch': 'sqn', "
                  "'scenario': 'grid', 'behaviour': 'content', 'obs_shape': [4, 16, 16], 'n_actions': 4, "
                  "'training': {'episodes': 1}})",
    "reward": "from npst_robot.policies.irl import learn_reward\nfrom npst_robot.policies.reward_io import save_reward\n"
              "res = learn_reward('grid', 'fall', preset='fast', iterations=1)\nsave_reward(res, out)",
    "strength": "from npst_robot.policies.strength import StrengthChoice, save_cached\n"
                "save_cached(StrengthChoice(knob='content_ratio', value=0.2, source='rule', reason='r', key='k1'), out)",
}

#: What each writer leaves when it finishes: the files, and the reader that tells complete from cut off.
FILES = {"episode": ["episode_000.json"], "checkpoint": ["model.safetensors", "model.json"],
         "reward": ["reward.safetensors", "irl.json"], "strength": ["k1.json"]}


def complete(kind: str, out: Path) -> bool:
    """Whether the readers take the artefact in ``out`` as a complete one."""
    if kind == "episode":
        from npst_robot.envs.demos import load_episode

        try:
            load_episode(out / "episode_000.json")
            return True
        except (OSError, ValueError):
            return False
    if kind == "checkpoint":
        from npst_robot.policies.artifacts import COMPLETE, model_status

        return model_status(out / "model.safetensors") == COMPLETE
    if kind == "reward":
        from npst_robot.policies.artifacts import COMPLETE, describe_reward

        return describe_reward(out).status == COMPLETE
    from npst_robot.policies.strength import load_cached

    return load_cached("k1", [out]) is not None


_KILLER = """
import os, signal, sys
from pathlib import Path
import npst_robot.io as io
kill_at, seen = int(sys.argv[2]), [0]
real_replace, real_link = os.replace, os.link
def publish(real):
    def wrapped(src, dst, *a, **k):
        seen[0] += 1
        if seen[0] == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)  # dies with the temp file written, before it is published
        return real(src, dst, *a, **k)
    return wrapped
io.os.replace, io.os.link = publish(real_replace), publish(real_link)
out = Path(sys.argv[1])
exec(sys.argv[3])
print("finished", seen[0], flush=True)
"""


def _run_killed(kind: str, out: Path, kill_at: int) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _KILLER, str(out), str(kill_at), WRITERS[kind]],
                          capture_output=True, text=True, timeout=300)


def _digest(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_killed_at_each_write_nothing_cut_off_counts_as_complete(kind, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    earlier = out / "earlier.json"
    earlier.write_text('{"kept": true}')  # a file written before: never touched
    n_writes = len(FILES[kind])
    for kill_at in range(1, n_writes + 1):
        for name in FILES[kind]:
            (out / name).unlink(missing_ok=True)
        proc = _run_killed(kind, out, kill_at)
        assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
        assert not complete(kind, out), f"{kind} killed at write {kill_at} of {n_writes} counts as complete"
        assert earlier.read_text() == '{"kept": true}'
        for name in FILES[kind]:  # no file is half-written: each one there is whole (its temp file never renamed)
            p = out / name
            assert not p.exists() or p.stat().st_size > 0
    for name in FILES[kind]:
        (out / name).unlink(missing_ok=True)
    for leftover in out.glob(".*.tmp"):  # temp files of the killed writes (never read by anyone)
        leftover.unlink()
    proc = _run_killed(kind, out, 10 ** 6)  # not killed: the artefact is whole and counts
    assert proc.returncode == 0 and "finished" in proc.stdout, proc.stderr[-2000:]
    assert complete(kind, out) and sorted(p.name for p in out.iterdir()) == sorted(FILES[kind] + ["earlier.json"])


def _write(kind: str, out: Path) -> None:
    exec(WRITERS[kind], {"out": out})


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_a_full_disk_leaves_earlier_files_intact_and_no_partial_artefact(kind, tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    earlier = out / "earlier.json"
    earlier.write_text('{"kept": true}')
    before = _digest(out)

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("npst_robot.io.os.fsync", full)
    with pytest.raises(OSError, match="No space left"):
        _write(kind, out)
    monkeypatch.undo()
    assert not complete(kind, out)
    assert _digest(out) == before  # nothing half-written, no temp file left, the earlier file unchanged


def test_a_full_disk_on_the_second_file_keeps_the_first_and_the_artefact_is_not_complete(tmp_path, monkeypatch):
    """A checkpoint whose sidecar cannot be written: the weights alone never count as a finished net."""
    import npst_robot.io as io

    out = tmp_path / "out"
    calls = []
    real = io.os.fsync

    def second_fails(fd):
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr("npst_robot.io.os.fsync", second_fails)
    with pytest.raises(OSError, match="No space left"):
        _write("checkpoint", out)
    monkeypatch.undo()
    assert (out / "model.safetensors").exists() and not (out / "model.json").exists()
    assert not complete("checkpoint", out)


def test_two_writers_racing_on_one_name_one_wins_whole_the_other_is_refused(tmp_path):
    """The atomic link: of two writers of the same new file, exactly one publishes, whole; the other
    gets FileExistsError and nothing of it is left."""
    target = tmp_path / "episode_000.json"
    barrier, results = threading.Barrier(8), []
    payloads = [json.dumps({"writer": i, "data": "x" * 200_000}).encode() for i in range(8)]

    def writer(i):
        barrier.wait()
        try:
            atomic_write_bytes(target, payloads[i])
            results.append(("won", i))
        except FileExistsError:
            results.append(("refused", i))

    threads = [threading.Thread(target=writer, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    won = [i for what, i in results if what == "won"]
    assert len(won) == 1 and len(results) == 8
    assert target.read_bytes() == payloads[won[0]]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_000.json"]


def test_the_same_writers_race_across_processes(tmp_path):
    """Two processes saving the same checkpoint name: one net is published with its sidecar, the other
    process is refused; the published pair verifies."""
    script = ("import sys\nfrom pathlib import Path\nout = Path(sys.argv[1])\n"
              "try:\n" + "\n".join("    " + line for line in WRITERS["checkpoint"].splitlines())
              + "\n    print('won')\nexcept FileExistsError:\n    print('refused')\n")
    procs = [subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], stdout=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = sorted(p.communicate(timeout=300)[0].strip() for p in procs)
    assert all(p.returncode == 0 for p in procs)
    assert outs == ["refused", "won"]
    from npst_robot.policies.checkpoints import load_checkpoint

    load_checkpoint(tmp_path / "model.safetensors")  # checks the recorded weights hash
    assert complete("checkpoint", tmp_path)
