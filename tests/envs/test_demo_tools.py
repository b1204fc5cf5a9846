"""Episode tools on temporary folders: each one is interrupted mid-write and must leave every file whole."""

import json
import shutil

import numpy as np
import pytest

import npst_robot.envs.demo_tools as tools
from npst_robot.envs.demos import DemoError, demo_set_dir, load_episode, verify_replay


@pytest.fixture
def demos(tmp_path):
    """A copy of the shipped grid and catch sets: tmp/demos/<scenario>/<behaviour>/episode_*.json."""
    root = tmp_path / "demos"
    for scenario in ("grid", "catch"):
        shutil.copytree(demo_set_dir(scenario, "content").parent, root / scenario)
    return root


def snapshot(folder):
    """Every file under ``folder`` (hidden ones included) with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


class Boom(Exception):
    pass


def test_rm_moves_to_the_trash_and_restore_brings_it_back_byte_for_byte(demos, tmp_path):
    f = demos / "grid" / "nervous" / "episode_002.json"
    before = f.read_bytes()
    entry = tools.trash_episode(f, tmp_path / "trash")
    assert not f.exists() and (entry.folder / f.name).read_bytes() == before
    assert [e.id for e in tools.list_trash(tmp_path / "trash")] == [entry.id]
    back = tools.restore_entry(entry)
    assert back == f.resolve() and f.read_bytes() == before
    assert tools.list_trash(tmp_path / "trash") == [] and not entry.folder.exists()


def test_restore_never_overwrites_a_file_that_took_the_old_name(demos, tmp_path):
    f = demos / "grid" / "nervous" / "episode_004.json"
    original = f.read_bytes()
    entry = tools.trash_episode(f, tmp_path / "trash")
    shutil.copyfile(demos / "grid" / "nervous" / "episode_000.json", f)  # a new recording took the number
    taken = f.read_bytes()
    back = tools.restore_entry(entry)
    assert back.name == "episode_005.json" and back.read_bytes() == original and f.read_bytes() == taken


def test_rm_interrupted_before_the_entry_is_in_place_keeps_the_file_and_leaves_no_half_entry(demos, tmp_path,
                                                                                              monkeypatch):
    f = demos / "grid" / "content" / "episode_001.json"
    before = snapshot(demos)

    def rename(src, dst):
        raise Boom("power cut")

    monkeypatch.setattr(tools.os, "rename", rename)
    with pytest.raises(Boom):
        tools.trash_episode(f, tmp_path / "trash")
    assert snapshot(demos) == before
    assert list((tmp_path / "trash").iterdir()) == [] and tools.list_trash(tmp_path / "trash") == []


def test_rm_refuses_a_file_that_is_not_an_episode_and_the_shipped_set(demos, tmp_path):
    notes = demos / "notes.json"
    notes.write_text(json.dumps({"hello": 1}))
    with pytest.raises(DemoError, match="format"):
        tools.trash_episode(notes, tmp_path / "trash")
    assert notes.exists()
    shipped = demo_set_dir("grid", "content") / "episode_000.json"
    with pytest.raises(DemoError, match="read-only"):
        tools.trash_episode(shipped, tmp_path / "trash")
    assert shipped.exists()


def test_rm_into_a_trash_that_cannot_be_written_moves_nothing(demos, tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the trash should be")
    f = demos / "grid" / "content" / "episode_001.json"
    with pytest.raises(OSError, match="trash"):
        tools.trash_episode(f, blocker / "trash")
    assert f.exists()


def test_trim_makes_a_new_replayable_episode_and_keeps_the_original(demos):
    f = demos / "grid" / "content" / "episode_000.json"
    before = f.read_bytes()
    ep = load_episode(f)
    tail = tools.trim_episode(ep, 5)
    assert tail.env_kwargs["start"] == ep.states[5].tolist()
    assert np.array_equal(tail.actions, ep.actions[5:]) and np.array_equal(tail.states, ep.states[5:])
    assert tail.terminations[-1] and not tail.extra.get("interrupted")  # still reaches the target
    assert tail.times_s[0] == 0.0
    middle = tools.trim_episode(ep, 2, 7)
    assert middle.length == 5 and middle.extra["interrupted"] and middle.truncations[-1]
    for new in (tail, middle):
        verify_replay(new)
        out = tools.save_numbered(new, f.parent)
        assert load_episode(out, replay_check=True).length == new.length
    assert f.read_bytes() == before
    assert sorted(p.name for p in f.parent.glob("episode_*.json"))[-2:] == ["episode_005.json", "episode_006.json"]


def test_trim_refuses_ranges_outside_the_episode_and_a_late_start_on_catch(demos):
    ep = load_episode(demos / "grid" / "content" / "episode_000.json")
    for a, b in ((-1, 3), (4, 4), (0, ep.length + 1), (9, 3)):
        with pytest.raises(DemoError, match="outside the episode"):
            tools.trim_episode(ep, a, b)
    catch = load_episode(demos / "catch" / "content" / "episode_000.json")
    with pytest.raises(DemoError, match="ball at the top"):
        tools.trim_episode(catch, 3)
    short = tools.trim_episode(catch, 0, 10)
    assert short.length == 10 and short.extra["interrupted"]
    verify_replay(short)


def test_trim_interrupted_mid_write_leaves_the_folder_as_it_was(demos, monkeypatch):
    import npst_robot.io as io

    f = demos / "grid" / "content" / "episode_000.json"
    new = tools.trim_episode(load_episode(f), 3)
    before = snapshot(demos)
    real_fdopen = io.os.fdopen

    class HalfFile:
        def __init__(self, fd, mode):
            self.f = real_fdopen(fd, mode)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, data):
            self.f.write(data[: len(data) // 2])
            raise Boom("killed mid-write")

    monkeypatch.setattr(io.os, "fdopen", HalfFile)
    with pytest.raises(Boom):
        tools.save_numbered(new, f.parent)
    assert snapshot(demos) == before  # no half file, no temp file left


def test_relabel_writes_the_sibling_set_and_trashes_the_original(demos, tmp_path):
    f = demos / "grid" / "content" / "episode_003.json"
    ep = load_episode(f)
    out, entry = tools.relabel_episode(f, "fall", tmp_path / "trash")
    assert out == demos / "grid" / "fall" / "episode_005.json" and not f.exists()
    new = load_episode(out, replay_check=True)
    assert new.behaviour == "fall" and np.array_equal(new.actions, ep.actions)
    assert new.extra["relabelled_from"] == "content"
    assert entry.original == f.resolve()


def test_relabel_interrupted_while_trashing_removes_the_copy_and_keeps_the_original(demos, tmp_path, monkeypatch):
    f = demos / "grid" / "content" / "episode_003.json"
    before = snapshot(demos)

    def trash(*a, **k):
        raise Boom("interrupted")

    monkeypatch.setattr(tools, "trash_episode", trash)
    with pytest.raises(Boom):
        tools.relabel_episode(f, "nervous", tmp_path / "trash")
    assert snapshot(demos) == before


def test_merge_renumbers_and_appears_whole(demos, tmp_path):
    a, b = demos / "grid" / "nervous", tmp_path / "more"
    shutil.copytree(a, b)
    written = tools.merge_sets([a, b], tmp_path / "merged")
    assert [p.name for p in written] == [f"episode_{i:03d}.json" for i in range(10)]
    got = [load_episode(p, replay_check=True) for p in written]
    assert [g.extra["merged_from"] for g in got[:2]] == ["nervous/episode_000.json", "nervous/episode_001.json"]
    assert all(np.array_equal(g.actions, load_episode(a / f"episode_{i % 5:03d}.json").actions)
               for i, g in enumerate(got))


def test_merge_names_a_corrupt_file_and_writes_nothing(demos, tmp_path):
    b = tmp_path / "more"
    shutil.copytree(demos / "grid" / "nervous", b)
    (b / "episode_003.json").write_text((b / "episode_003.json").read_text()[:200])
    with pytest.raises(DemoError, match="episode_003.json"):
        tools.merge_sets([demos / "grid" / "nervous", b], tmp_path / "merged")
    assert not (tmp_path / "merged").exists() and not list(tmp_path.glob(".merged*"))


def test_merge_refuses_mixed_scenarios_and_an_out_that_holds_files(demos, tmp_path):
    with pytest.raises(DemoError, match="mix scenarios"):
        tools.merge_sets([demos / "grid" / "nervous", demos / "catch" / "nervous"], tmp_path / "merged")
    with pytest.raises(FileExistsError):
        tools.merge_sets([demos / "grid" / "nervous"], demos / "grid" / "fall")
    assert not (tmp_path / "merged").exists()


def test_merge_interrupted_mid_way_leaves_no_out_folder(demos, tmp_path, monkeypatch):
    real = tools.save_episode
    calls = []

    def save(ep, path, **kw):
        calls.append(path)
        if len(calls) == 3:
            raise Boom("Ctrl-C")
        return real(ep, path, **kw)

    monkeypatch.setattr(tools, "save_episode", save)
    with pytest.raises(Boom):
        tools.merge_sets([demos / "grid" / "nervous"], tmp_path / "merged")
    assert not (tmp_path / "merged").exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_restore_interrupted_mid_write_keeps_the_entry_and_writes_no_half_file(demos, tmp_path, monkeypatch):
    f = demos / "grid" / "fall" / "episode_002.json"
    before = f.read_bytes()
    entry = tools.trash_episode(f, tmp_path / "trash")
    folder_before = snapshot(demos)

    def write(path, data, overwrite=False):
        raise Boom("disk pulled")

    monkeypatch.setattr(tools, "atomic_write_bytes", write)
    with pytest.raises(Boom):
        tools.restore_entry(entry)
    assert snapshot(demos) == folder_before  # nothing half-restored
    (kept,) = tools.list_trash(tmp_path / "trash")
    assert (kept.folder / kept.file).read_bytes() == before
    monkeypatch.undo()
    assert tools.restore_entry(kept).read_bytes() == before
