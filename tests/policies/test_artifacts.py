"""Which model a command picks, and what it says about it (policies/artifacts.py)."""

import json

import pytest

from npst_robot.policies import artifacts


@pytest.fixture
def home(tmp_path, monkeypatch):
    monkeypatch.setenv("NPST_ROBOT_HOME", str(tmp_path))
    return tmp_path


def _model(directory, training=None, npst=None):
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "model.safetensors").write_bytes(b"weights")
    doc = {"arch": "dqn"}
    if training is not None:
        doc["training"] = training
    if npst is not None:
        doc["npst"] = npst
    (directory / "model.json").write_text(json.dumps(doc))
    return directory / "model.safetensors"


def test_a_complete_user_model_wins_over_the_shipped_one(home):
    shipped = _model(home / "models/grid/content-dqn", training={"episodes": 300})
    user = _model(home / "runs/train/grid-content-dqn", training={"episodes": 300, "cancelled": False})
    chosen = artifacts.resolve_model("grid", "content", "dqn")
    assert chosen.path == user and chosen.origin == "user" and chosen.status == "complete"
    assert chosen.describe() == "user model runs/train/grid-content-dqn/model.safetensors (complete)"
    assert artifacts.resolve_model("grid", "content", "dqn", prefer_shipped=True).path == shipped


@pytest.mark.parametrize("training, status", [({"cancelled": True}, "cancelled"),
                                              ({"bar": {"passes": False}}, "failed bar"),
                                              ({"bar": {"passes": None, "pending": True}}, "bar not checked")])
def test_an_unfinished_user_model_is_never_picked(home, training, status):
    shipped = _model(home / "models/grid/content-dqn", training={})
    _model(home / "runs/train/grid-content-dqn", training=training)
    assert [c.status for c in artifacts.model_candidates("grid", "content", "dqn")] == [status, "complete"]
    chosen = artifacts.resolve_model("grid", "content", "dqn")
    assert chosen.path == shipped and chosen.origin == "shipped"
    assert artifacts.find_model("grid", "content", "dqn") == shipped


def test_no_usable_model_is_none(home):
    _model(home / "runs/train/grid-content-dqn", training={"cancelled": True})
    assert artifacts.resolve_model("grid", "content", "dqn") is None
    assert artifacts.find_model("grid", "content", "dqn") is None


def test_status_of_unreadable_sidecar_and_of_generated_nets(home):
    path = _model(home / "elsewhere", npst={"config": {}})
    assert artifacts.describe_model(path).status == "complete"
    (home / "elsewhere" / "model.json").write_text("{not json")
    described = artifacts.describe_model(path)
    assert described.status == "unknown" and described.origin == "user" and not described.usable
