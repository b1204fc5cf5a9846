import json

import pytest
import torch

from npst_robot.policies.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from npst_robot.policies.qnets import build_qnet

META = {"arch": "dqn", "scenario": "grid", "behaviour": "content", "obs_shape": [4, 16, 16],
        "n_actions": 4, "preset": "fast", "seed": 3, "reward_source": {"directory": "x"}, "training": {}}


@pytest.fixture
def saved(tmp_path):
    torch.manual_seed(0)
    net = build_qnet("dqn", (4, 16, 16), 4)
    path = save_checkpoint(net, tmp_path / "model", META)
    return net, path


def test_round_trip(saved, tmp_path):
    net, path = saved
    ck = load_checkpoint(path, arch="dqn", scenario="grid", behaviour="content", obs_shape=(4, 16, 16), n_actions=4)
    x = torch.rand(2, 4, 16, 16)
    assert torch.equal(ck.net(x), net(x))
    side = json.loads((tmp_path / "model.json").read_text())
    assert side["weights_sha256"] == ck.meta["weights_sha256"] and side["seed"] == 3
    assert "git_commit" in side


@pytest.mark.parametrize("kwargs,needle", [
    (dict(arch="drqn"), "arch: checkpoint has 'dqn', expected 'drqn'"),
    (dict(scenario="catch"), "scenario: checkpoint has 'grid'"),
    (dict(behaviour="fall"), "behaviour"),
    (dict(obs_shape=(1, 16, 16)), "obs_shape"),
])
def test_mismatch_is_refused_naming_what_differs(saved, kwargs, needle):
    with pytest.raises(CheckpointError, match=needle):
        load_checkpoint(saved[1], **kwargs)


def test_never_overwrites_and_truncation_is_detected(saved, tmp_path):
    net, path = saved
    good = path.read_bytes()
    with pytest.raises(FileExistsError):
        save_checkpoint(net, tmp_path / "model", META)
    assert path.read_bytes() == good
    path.write_bytes(good[: len(good) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupted"):
        load_checkpoint(path)
    path.write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="not an npst-robot checkpoint"):
        load_checkpoint(path)


def test_nan_weights_are_not_saved(tmp_path):
    net = build_qnet("sqn", (4, 16, 16), 4)
    with torch.no_grad():
        net.head[1].weight[0, 0] = float("nan")
    with pytest.raises(CheckpointError, match="NaN"):
        save_checkpoint(net, tmp_path / "m", {**META, "arch": "sqn"})
    assert not (tmp_path / "m.safetensors").exists()


def test_tensor_shapes_checked(tmp_path):
    net = build_qnet("sqn", (4, 16, 16), 4)
    path = save_checkpoint(net, tmp_path / "m", {**META, "arch": "sqn"})
    meta = {**META, "arch": "dqn"}
    # a checkpoint whose metadata claims another architecture than its tensors
    from safetensors.torch import load as st_load, save as st_save

    tensors = st_load(path.read_bytes())
    meta_doc = {"format": "npst-robot-qnet", "format_version": 1, **meta}
    path.write_bytes(st_save(tensors, metadata={"npst_robot": json.dumps(meta_doc)}))
    with pytest.raises(CheckpointError, match="do not fit a dqn"):
        load_checkpoint(path)


def _rewrite_meta(path, change):
    """Rewrite a checkpoint's header metadata with ``change(doc)`` applied."""
    from safetensors.torch import load as st_load, save as st_save

    from npst_robot.policies.checkpoints import read_metadata

    tensors = st_load(path.read_bytes())
    doc = read_metadata(path)
    doc.pop("weights_sha256")
    change(doc)
    path.write_bytes(st_save(tensors, metadata={"npst_robot": json.dumps(doc)}))


@pytest.mark.parametrize("change,needle", [
    (lambda d: d.pop("n_actions"), "metadata field 'n_actions' is missing"),
    (lambda d: d.pop("arch"), "metadata field 'arch' is missing"),
    (lambda d: d.update(n_actions="4"), "metadata field 'n_actions' must be an integer"),
    (lambda d: d.update(obs_shape=[4, "16", 16]), "metadata field 'obs_shape' must be a list of integers"),
    (lambda d: d.update(seed=1.5), "metadata field 'seed' must be an integer"),
    (lambda d: d.update(training=[]), "metadata field 'training' must be a JSON object"),
    (lambda d: d.update(format_version=2), "field 'format_version' 2 is not supported"),
])
def test_checkpoint_meta_names_the_file_and_the_field(saved, change, needle):
    _, path = saved
    _rewrite_meta(path, change)
    with pytest.raises(CheckpointError, match=needle) as err:
        load_checkpoint(path)
    assert str(path) in str(err.value)


def test_checkpoint_meta_round_trip(saved, tmp_path):
    from npst_robot.policies.checkpoints import CheckpointMeta

    net, path = saved
    ck = load_checkpoint(path)
    side = json.loads((tmp_path / "model.json").read_text())
    assert isinstance(ck.meta, CheckpointMeta)
    assert ck.meta == side and ck.meta.to_dict() == side and dict(ck.meta) == side
    assert CheckpointMeta.from_dict(side) == ck.meta
    assert ck.meta.obs_shape == (4, 16, 16) and ck.meta["obs_shape"] == [4, 16, 16]
    assert ck.meta.get("npst") is None and ck.meta.reward_source == {"directory": "x"}
    # a CheckpointMeta saves the same document as its dict, keys the class does not name included
    extra = {**META, "git_commit": "abc", "notes": {"why": "test"}}
    a = save_checkpoint(net, tmp_path / "a", extra)
    b = save_checkpoint(net, tmp_path / "b", CheckpointMeta.from_dict({"format": "npst-robot-qnet",
                                                                       "format_version": 1, **extra}))
    assert a.read_bytes() == b.read_bytes()
    assert (tmp_path / "a.json").read_text() == (tmp_path / "b.json").read_text()
    assert load_checkpoint(b).meta["notes"] == {"why": "test"}


def test_checkpoint_meta_is_checked_on_save(tmp_path):
    from npst_robot.policies.checkpoints import CheckpointMeta

    net = build_qnet("dqn", (4, 16, 16), 4)
    with pytest.raises(CheckpointError, match="'scenario' is missing"):
        save_checkpoint(net, tmp_path / "m", {k: v for k, v in META.items() if k != "scenario"})
    bad = CheckpointMeta(arch="dqn", scenario="grid", behaviour="content", obs_shape=(4, 16, 16), n_actions="4")
    with pytest.raises(CheckpointError, match=r"m\.safetensors: metadata field 'n_actions' must be an integer"):
        save_checkpoint(net, tmp_path / "m", bad)
    assert not (tmp_path / "m.safetensors").exists()


def test_saved_json_is_unchanged_from_the_dict_format(tmp_path):
    """The sidecar of a model saved now has the keys and values the format always had."""
    net = build_qnet("dqn", (4, 16, 16), 4)
    meta = {**META, "obs_shape": (4, 16, 16), "git_commit": "abc"}
    save_checkpoint(net, tmp_path / "m", meta)
    side = json.loads((tmp_path / "m.json").read_text())
    expected = {"format": "npst-robot-qnet", "format_version": 1, **META, "git_commit": "abc"}
    assert {k: v for k, v in side.items() if k != "weights_sha256"} == expected
