"""IRL and Q-learning jobs (the Train screen's work): callbacks, outputs, cancellation."""

import pytest

from npst_robot.app.pipeline.train_tasks import Cancelled, irl_task, train_task
from npst_robot.policies.checkpoints import load_checkpoint
from npst_robot.policies.artifacts import shipped_reward_dir


def test_irl_cancelled_at_the_first_evaluation_writes_nothing(tmp_path):
    seen = []
    with pytest.raises(Cancelled):
        irl_task("grid", "fall", out=tmp_path / "irl", on_iteration=lambda k, n, rec: seen.append((k, n)),
                should_stop=lambda: True)
    assert seen[0][0] == 1 and seen[0][1] > 1
    assert not (tmp_path / "irl").exists()


def test_training_cancelled_after_three_episodes_saves_the_net_so_far(tmp_path):
    seen = []
    path = train_task("grid", "fall", "sqn", out=tmp_path / "train", reward_dir=shipped_reward_dir("grid", "fall"),
                     on_episode=lambda k, n, row: seen.append(k), should_stop=lambda: len(seen) >= 3)
    assert seen == [1, 2, 3]
    ckpt = load_checkpoint(path, arch="sqn", scenario="grid", behaviour="fall")
    assert ckpt.meta["training"]["cancelled"] is True
    assert (tmp_path / "train" / "curve.csv").exists()
    with pytest.raises(FileExistsError):
        train_task("grid", "fall", "sqn", out=tmp_path / "train", reward_dir=shipped_reward_dir("grid", "fall"))
