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
