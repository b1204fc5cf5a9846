"""scripts/catch_wins.py: a catch net's wins on the bar's episodes, on every ball column and on other seeds."""

import json
import subprocess
import sys
from pathlib import Path

import torch

from npst_robot.envs import make_env
from npst_robot.policies.checkpoints import save_checkpoint
from npst_robot.policies.eval.evaluate import evaluate_net
from npst_robot.policies.qnets import build_qnet

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "catch_wins.py"


def test_catch_wins_reports_the_bar_episodes_and_the_forty_columns(tmp_path):
    torch.manual_seed(3)
    net = build_qnet("dqn", (4, 80, 80), 3).eval()
    meta = {"arch": "dqn", "scenario": "catch", "behaviour": "content", "obs_shape": [4, 80, 80],
            "n_actions": 3, "git_commit": "test"}
    save_checkpoint(net, tmp_path / "m" / "model", meta)
    out = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "m"), "--episodes", "5", "--json"],
                         capture_output=True, text=True, check=True)
    (row,) = json.loads(out.stdout)["rows"]
    columns = make_env("catch").unwrapped.column_seeds(0)
    assert row["bar_episodes_wins_pct"] == evaluate_net(net, "dqn", "catch", range(10))["wins_pct"]
    assert row["all_columns_wins_pct"] == evaluate_net(net, "dqn", "catch", columns)["wins_pct"]
    assert row["other_episodes"] == "seeds 1000-1004"
    assert row["other_episodes_wins_pct"] == evaluate_net(net, "dqn", "catch", range(1000, 1005))["wins_pct"]
    assert row["arch"] == "dqn" and row["kept_episode"] is None


def test_catch_wins_names_a_net_that_is_not_a_catch_net(tmp_path):
    meta = {"arch": "dqn", "scenario": "grid", "behaviour": "content", "obs_shape": [4, 16, 16],
            "n_actions": 4, "git_commit": "test"}
    save_checkpoint(build_qnet("dqn", (4, 16, 16), 4), tmp_path / "g" / "model", meta)
    out = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "g"), "--json"], capture_output=True, text=True)
    assert out.returncode == 2 and "expected 'catch'" in out.stderr and "model.safetensors" in out.stderr
