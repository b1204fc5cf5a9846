import json
import os
from pathlib import Path

import numpy as np
import pytest

from npst_robot.app.demonstrators import demonstrate
from npst_robot.app.recorder import EpisodeRecorder
from npst_robot.envs.demos import (
    DemoError, checksum, list_demo_sets, load_demo_set, load_episode, replay,
    save_episode, verify_replay,
)
from npst_robot.envs.metrics import episode_metrics
from npst_robot.io import atomic_write_bytes

from npst_robot import styles  # noqa: E402

SETS = [(s, b) for s in ("catch", "grid") for b in ("content", "nervous", "fall")]
SETS += [(s, e.name) for e in styles.registered() if e.origin == "shipped" for s in e.scenarios
         if (s, e.name) not in SETS]  # the project's own styles ship five demos each too


@pytest.fixture
def grid_file(tmp_path):
    rec = EpisodeRecorder("grid", "content", seed=4, recorder="test")
    rec.reset()
    for a in [3] * 15:
        rec.step(a)
    return rec.save(directory=tmp_path)


def _rewrite(path: Path, mutate, fix_checksum=True):
    doc = json.loads(path.read_text())
    mutate(doc)
    if fix_checksum:
        doc["checksum"] = checksum({"metadata": doc["metadata"], "episode": doc["episode"]})
    path.write_text(json.dumps(doc))


# ------------------------------------------------------------ shipped demos
def test_shipped_sets_exist_with_five_episodes():
    sets = {(d["scenario"], d["behaviour"]): d["episodes"] for d in list_demo_sets()}
    assert sets == {pair: 5 for pair in SETS}


@pytest.mark.parametrize("scenario,behaviour", SETS)
def test_shipped_demos_load_validate_and_replay(scenario, behaviour):
    episodes = load_demo_set(scenario, behaviour, replay_check=True)
    assert len(episodes) == 5
    for ep in episodes:
        r = replay(ep)
        assert np.array_equal(r.states, ep.states)
        assert len(r.observations) == ep.length + 1
        assert ep.times_s[-1] > 0 and ep.recorder.startswith("scripted:")


def _set_metrics(scenario, behaviour):
    return [episode_metrics(scenario, ep.states) for ep in load_demo_set(scenario, behaviour)]


def test_content_demos_win():
    assert all(m["win"] for m in _set_metrics("catch", "content"))
    assert all(m["win"] for m in _set_metrics("grid", "content"))


def test_nervous_demos_have_many_nervous_moves():
    catch_content = np.mean([m["nervous_moves"] for m in _set_metrics("catch", "content")])
    catch_nervous = np.mean([m["nervous_moves"] for m in _set_metrics("catch", "nervous")])
    assert catch_nervous >= 10 and catch_nervous > 4 * catch_content
    grid = [m for m in _set_metrics("grid", "nervous")]
    assert np.mean([m["nervous_moves"] for m in grid]) >= 30
    assert not any(m["win"] for m in grid)


def test_fall_demos_drift_left_and_down():
    catch = _set_metrics("catch", "fall")
    assert all(m["mean_paddle"] < 12 for m in catch)  # paddle starts at 20 of 2..37
    grid = _set_metrics("grid", "fall")
    assert all(m["final_row"] == 15 and m["mean_row"] > 12 for m in grid)
    assert not any(m["win"] for m in grid)


# ------------------------------------------------------------ format & recorder
def test_round_trip_is_lossless(grid_file):
    ep = load_episode(grid_file, replay_check=True)
    assert ep.length == 15 and ep.terminations[-1] and ep.seed == 4
    again = grid_file.with_name("copy.json")
    save_episode(ep, again)
    assert load_episode(again).to_document() == ep.to_document()


def test_save_never_overwrites_unless_asked(grid_file):
    before = grid_file.read_bytes()
    ep = load_episode(grid_file)
    with pytest.raises(FileExistsError, match="overwrite"):
        save_episode(ep, grid_file)
    assert grid_file.read_bytes() == before
    ep.recorder = "changed"
    save_episode(ep, grid_file, overwrite=True)
    assert load_episode(grid_file).recorder == "changed"


def test_atomic_write_leaves_no_partial_file(tmp_path, monkeypatch):
    target = tmp_path / "x.json"

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError):
        atomic_write_bytes(target, b"data")
    assert not target.exists() and list(tmp_path.iterdir()) == []


def test_recorder_picks_next_free_name_and_discards(tmp_path):
    names = []
    for _ in range(2):
        rec = EpisodeRecorder("catch", "fall", seed=1)
        rec.reset()
        while not rec.done:
            rec.step(1)
        names.append(rec.save(directory=tmp_path).name)
    assert names == ["episode_000.json", "episode_001.json"]
    rec = EpisodeRecorder("catch", "fall", seed=1)
    rec.reset()
    rec.step(1)
    with pytest.raises(ValueError, match="not over"):
        rec.save(directory=tmp_path)
    rec.discard()
    assert len(list(tmp_path.glob("*.json"))) == 2


def test_interrupted_episode_keeps_what_was_recorded(tmp_path):
    rec = EpisodeRecorder("grid", "nervous", seed=2)
    rec.reset()
    for a in [0, 1, 0, 1, 0]:
        rec.step(a)
    path = rec.save(directory=tmp_path, interrupted=True)
    ep = load_episode(path, replay_check=True)
    assert ep.length == 5 and ep.truncations[-1] and ep.extra["interrupted"]


def test_scripted_demonstrator_is_deterministic():
    a = demonstrate("grid", "content", seed=7)
    b = demonstrate("grid", "content", seed=7)
    assert np.array_equal(a.actions, b.actions) and np.array_equal(a.times_s, b.times_s)


# ------------------------------------------------------------ bad input
def test_truncated_file(grid_file):
    data = grid_file.read_bytes()
    grid_file.write_bytes(data[: len(data) // 2])
    with pytest.raises(DemoError, match=r"episode_000.json: field '<file>': not valid JSON .*truncated"):
        load_episode(grid_file)


def test_corrupted_bytes_fail_the_checksum(grid_file):
    text = grid_file.read_text()
    i = text.index('"actions": [') + len('"actions": [')
    j = text.index("3", i)
    grid_file.write_text(text[:j] + "2" + text[j + 1:])
    with pytest.raises(DemoError, match="field 'checksum'"):
        load_episode(grid_file)


def test_binary_garbage(grid_file):
    grid_file.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(DemoError, match="field '<file>'"):
        load_episode(grid_file)


def test_wrong_version(grid_file):
    _rewrite(grid_file, lambda d: d.__setitem__("format_version", 99))
    with pytest.raises(DemoError, match="field 'format_version': version 99 is not supported"):
        load_episode(grid_file)


def test_wrong_format_name(grid_file):
    _rewrite(grid_file, lambda d: d.__setitem__("format", "minari"))
    with pytest.raises(DemoError, match="field 'format'"):
        load_episode(grid_file)


@pytest.mark.parametrize("mutate,field", [
    (lambda d: d["episode"].pop("actions"), "episode.actions"),
    (lambda d: d["episode"]["states"].pop(), "episode.states"),
    (lambda d: d["episode"]["actions"].__setitem__(3, 9), r"episode.actions\[3\]"),
    (lambda d: d["episode"]["states"].__setitem__(2, [1]), r"episode.states\[2\]"),
    (lambda d: d["metadata"].__setitem__("seed", "four"), "metadata.seed"),
    (lambda d: d["metadata"].__setitem__("scenario", "pong"), "metadata.scenario"),
    (lambda d: d["metadata"].pop("behaviour"), "metadata.behaviour"),
    (lambda d: d["metadata"].__setitem__("env_kwargs", {"size": -1}), "metadata.env_kwargs"),
    (lambda d: d["episode"]["times_s"].__setitem__(1, -5.0), "episode.times_s"),
    (lambda d: d["episode"]["terminations"].__setitem__(0, True), "episode.terminations"),
])
def test_wrong_schema_names_the_field(grid_file, mutate, field):
    _rewrite(grid_file, mutate)
    with pytest.raises(DemoError, match=f"field '{field}"):
        load_episode(grid_file)


def test_replay_mismatch_is_reported(grid_file):
    def shift(d):
        d["episode"]["states"][5] = [9, 4]

    _rewrite(grid_file, shift)
    ep = load_episode(grid_file)  # schema-valid
    with pytest.raises(DemoError, match=r"episode.states\[5\]"):
        verify_replay(ep)


def test_missing_set(tmp_path):
    with pytest.raises(DemoError, match="no demonstrations for grid/fall"):
        load_demo_set("grid", "fall", root=tmp_path)
