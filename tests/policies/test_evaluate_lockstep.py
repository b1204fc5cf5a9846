"""The greedy evaluation plays its episodes in lockstep: the same episodes as one by one."""

import numpy as np
import pytest
import torch

from npst_robot.envs import make_env
from npst_robot.policies.agent import QPolicy, run_episode
from npst_robot.policies.eval.evaluate import evaluate_net, play_lockstep
from npst_robot.policies.qnets import build_qnet, default_frames


def _net(arch, scenario, seed):
    torch.manual_seed(seed)
    shape = make_env(scenario).observation_space.shape
    env = make_env(scenario)
    return build_qnet(arch, (default_frames(arch), *shape[-2:]), int(env.action_space.n)).eval()


@pytest.mark.parametrize("scenario,arch,seed", [("grid", "dqn", 0), ("grid", "sqn", 1), ("catch", "dqn", 2),
                                                ("catch", "sqn", 3)])
def test_lockstep_episodes_equal_one_by_one(scenario, arch, seed):
    torch.set_num_threads(1)
    net = _net(arch, scenario, seed)
    seeds = range(6)
    together = play_lockstep(net, arch, scenario, seeds)
    alone = [run_episode(QPolicy(net, arch, scenario), s)["states"] for s in seeds]
    assert len(together) == len(alone)
    for a, b in zip(together, alone):
        assert np.array_equal(a, b)
    if scenario == "catch":  # different balls: episodes of different lengths or paths
        assert len({t.tobytes() for t in together}) > 1


def test_lockstep_refuses_a_recurrent_net_and_evaluate_still_plays_drqn():
    net = _net("drqn", "grid", 0)
    with pytest.raises(ValueError, match="hidden state"):
        play_lockstep(net, "drqn", "grid", range(2))
    res = evaluate_net(net, "drqn", "grid", range(2))
    assert res["episodes"] == 2
