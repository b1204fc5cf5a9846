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


@pytest.mark.parametrize("scenario,seed", [("grid", 0), ("catch", 4)])
def test_a_drqn_plays_in_lockstep_with_one_hidden_state_per_episode(scenario, seed):
    torch.set_num_threads(1)
    net = _net("drqn", scenario, seed)
    seeds = range(5)
    together = play_lockstep(net, "drqn", scenario, seeds)
    alone = [run_episode(QPolicy(net, "drqn", scenario), s)["states"] for s in seeds]
    assert all(np.array_equal(a, b) for a, b in zip(together, alone))
    assert evaluate_net(net, "drqn", scenario, seeds)["episodes"] == 5


def test_episodes_that_end_early_leave_the_drqn_batch_with_their_hidden_state():
    """Catch episodes cut at 7, 39, 15 and 39 steps (TimeLimit): the others go on as if played alone."""
    from gymnasium.wrappers import TimeLimit

    torch.set_num_threads(1)
    net = _net("drqn", "catch", 5)
    limits = [7, 100, 15, 100]
    seeds = [3, 8, 11, 20]
    together = play_lockstep(net, "drqn", "catch", seeds,
                             envs=[TimeLimit(make_env("catch"), n) for n in limits])
    assert [len(t) - 1 for t in together] == [7, 39, 15, 39]
    for s, n, t in zip(seeds, limits, together):
        alone = run_episode(QPolicy(net, "drqn", "catch"), s, env=TimeLimit(make_env("catch"), n))["states"]
        assert np.array_equal(t, alone)
    assert len({t[-1].tobytes() for t in together}) > 1
