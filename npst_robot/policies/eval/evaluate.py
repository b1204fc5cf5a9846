"""Greedy evaluation of trained networks: the behaviour bars of the vanilla nets."""

from __future__ import annotations

import numpy as np

from npst_robot.envs import make_env
from npst_robot.envs.metrics import episode_metrics
from npst_robot.policies.agent import QPolicy, run_episode


def evaluate_net(net, arch: str, scenario: str, seeds) -> dict:
    """Play one greedy episode per seed; aggregate the metrics.

    Returns means over episodes (``nervous_moves`` is per episode; the sum over
    episodes is ``nervous_moves_total``) and the summed visit counts.
    """
    policy = QPolicy(net, arch, scenario)
    env = make_env(scenario)
    per = []
    for seed in seeds:
        ep = run_episode(policy, int(seed), env=env)
        per.append(episode_metrics(scenario, ep["states"], env.unwrapped.config))
    out = {
        "episodes": len(per),
        "wins_pct": 100.0 * float(np.mean([m["win"] for m in per])),
        "nervous_moves": float(np.mean([m["nervous_moves"] for m in per])),
        "nervous_moves_total": int(np.sum([m["nervous_moves"] for m in per])),
        "average_steps": float(np.mean([m["steps"] for m in per])),
    }
    if scenario == "grid":
        size = env.unwrapped.config.size
        out["partial_wins_pct"] = 100.0 * float(np.mean([m["partial_win"] for m in per]))
        out["bottom_row_pct"] = 100.0 * float(np.mean([m["final_row"] == size - 1 for m in per]))
        out["mean_row"] = float(np.mean([m["mean_row"] for m in per]))
        out["visited_counts"] = np.sum([m["visited_counts"] for m in per], axis=0)
    else:
        out["mean_paddle"] = float(np.mean([m["mean_paddle"] for m in per]))
        out["paddle_counts"] = np.sum([m["paddle_counts"] for m in per], axis=0)
    return out


# The behaviour each vanilla net must show (issue "learning", DESIGN section 8).
BARS = {
    ("grid", "content"): ("wins_pct", ">=", 90.0),
    ("grid", "nervous"): ("nervous_moves", ">=", 20.0),
    ("grid", "fall"): ("bottom_row_pct", ">=", 80.0),
    ("catch", "content"): ("wins_pct", ">=", 80.0),
}


def bar_check(scenario: str, behaviour: str, result: dict) -> dict | None:
    spec = BARS.get((scenario, behaviour))
    if spec is None:
        return None
    key, op, threshold = spec
    return {"metric": key, "threshold": threshold, "value": result[key], "passed": result[key] >= threshold}
