"""Bad demonstration files: NaN/inf refused naming file and field, wrong folders, empty files,
edited actions and interrupted episodes kept out of IRL."""

from __future__ import annotations

import json
import shutil

import pytest

from npst_robot.envs.demos import DemoError, checksum, check_location, list_demo_sets, load_episode
from npst_robot.paths import demos_dir


def _copy_set(tmp_path, scenario="grid", behaviour="content", into=None):
    dst = tmp_path / scenario / (into or behaviour)
    shutil.copytree(demos_dir() / scenario / behaviour, dst)
    return dst


def _rewrite(path, change, recompute=True):
    doc = json.loads(path.read_text())
    change(doc)
    if recompute:
        doc["checksum"] = checksum({"metadata": doc["metadata"], "episode": doc["episode"]})
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_numbers_are_refused_with_file_and_field(tmp_path, value):
    d = _copy_set(tmp_path)
    f = d / "episode_002.json"
    _rewrite(f, lambda doc: doc["episode"]["times_s"].__setitem__(3, value), recompute=False)
    with pytest.raises(DemoError, match=r"episode_002\.json: field 'episode\.times_s\[3\]': NaN or infinite"):
        load_episode(f)


def test_an_episode_in_another_sets_folder_is_refused(tmp_path):
    d = _copy_set(tmp_path, "grid", "nervous", into="fall")
    with pytest.raises(DemoError, match="field 'metadata.behaviour'.*grid/nervous episode but lies in the grid/fall"):
        check_location(load_episode(d / "episode_000.json"))


def test_an_episode_of_the_other_scenario_is_blamed_on_its_scenario(tmp_path):
    """A catch file in a grid folder: the scenario disagrees, not the behaviour."""
    import shutil

    from npst_robot.paths import demos_dir

    d = tmp_path / "grid" / "content"
    d.mkdir(parents=True)
    shutil.copy(demos_dir() / "catch" / "content" / "episode_000.json", d / "episode_000.json")
    with pytest.raises(DemoError, match="field 'metadata.scenario'.*catch/content episode but lies in the grid"):
        check_location(load_episode(d / "episode_000.json"))


def test_empty_files_are_not_counted_as_episodes(tmp_path):
    d = _copy_set(tmp_path)
    (d / "episode_009.json").write_bytes(b"")
    (sets,) = [s for s in list_demo_sets(tmp_path) if s["behaviour"] == "content"]
    assert sets["episodes"] == 5 and sets["invalid"] == 1 and sets["origin"] == "user"


def test_irl_replays_every_demo_an_edited_action_is_refused(tmp_path):
    from npst_robot.policies.irl import learn_reward

    d = _copy_set(tmp_path)
    _rewrite(d / "episode_001.json", lambda doc: doc["episode"]["actions"].__setitem__(0, 1))  # checksum recomputed
    with pytest.raises(DemoError, match=r"episode_001\.json: field 'episode\.states\[1\]': replay gives"):
        learn_reward("grid", "content", iterations=1, demos_root=tmp_path)


def test_irl_leaves_interrupted_episodes_out_unless_asked(tmp_path):
    from npst_robot.app.recorder import EpisodeRecorder
    from npst_robot.policies.irl import learn_reward

    d = _copy_set(tmp_path, "grid", "fall")
    rec = EpisodeRecorder("grid", "fall", seed=0)
    rec.reset()
    for _ in range(3):
        rec.step(1)
    cut = rec.save(directory=d, interrupted=True)  # a 3-step Ctrl-C'd recording
    result = learn_reward("grid", "fall", iterations=1, demos_root=tmp_path)
    assert len(result.demo_files) == 5 and result.excluded_demos and cut.name in result.excluded_demos[0]
    result = learn_reward("grid", "fall", iterations=1, demos_root=tmp_path, include_interrupted=True)
    assert len(result.demo_files) == 6 and not result.excluded_demos


def test_demos_validate_goes_on_after_a_bad_file(tmp_path, capsys):
    from npst_robot.app.cli.main import main

    d = _copy_set(tmp_path)
    _rewrite(d / "episode_000.json", lambda doc: doc["episode"]["rewards"].__setitem__(0, float("nan")), False)
    (d / "episode_004.json").write_bytes(b"")
    assert main(["demos", "validate", str(tmp_path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["episodes"] == 5 and len(doc["errors"]) == 2
    assert {e["field"] for e in doc["errors"]} == {"episode.rewards[0]", "<file>"}
