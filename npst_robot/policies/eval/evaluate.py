"""Greedy evaluation of trained networks: the behaviour bars of the vanilla nets."""

from __future__ import annotations

import numpy as np
import torch

from npst_robot.envs import make_env
from npst_robot.envs.metrics import episode_metrics
from npst_robot.policies.agent import QPolicy


def evaluate_net(net, arch: str, scenario: str, seeds, scorer=None) -> dict:
    """Play one greedy episode per seed; aggregate the metrics.

    Returns means over episodes (``nervous_moves`` is per episode; the sum over
    episodes is ``nervous_moves_total``) and the summed visit counts; with a
    ``scorer`` (a :class:`~npst_robot.policies.style_score.StyleScorer`) the
    episodes' mean learned ``style_score`` too.
    """
    env = make_env(scenario)
    episodes = play_lockstep(net, arch, scenario, seeds)
    per = [episode_metrics(scenario, states, env.unwrapped.config) for states in episodes]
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
        # the bottom-row cell of the target's column (partial_win: the episode ends in that column)
        out["target_corner_pct"] = 100.0 * float(np.mean([m["final_row"] == size - 1 and m["partial_win"]
                                                          for m in per]))
        out["mean_row"] = float(np.mean([m["mean_row"] for m in per]))
        out["visited_counts"] = np.sum([m["visited_counts"] for m in per], axis=0)
    else:
        out["mean_paddle"] = float(np.mean([m["mean_paddle"] for m in per]))
        out["paddle_counts"] = np.sum([m["paddle_counts"] for m in per], axis=0)
    if scorer is not None:
        out["style_score"] = float(np.mean([scorer.score(states) for states in episodes]))
    return out


@torch.no_grad()
def play_lockstep(net, arch: str, scenario: str, seeds, envs=None) -> list[np.ndarray]:
    """One greedy episode per seed, all played together: each step runs ``net`` once on the
    stacked inputs of the episodes still running. A DRQN carries one hidden state per
    episode (the rows of its LSTM's batch; an episode that ends leaves the batch with its
    row). The same episodes as :func:`~npst_robot.policies.agent.run_episode` one by one
    (the argmax of each row; tests check them), in a tenth of the forward passes for ten
    episodes. ``envs``: one env per seed (default: fresh ones). Returns the states
    (T+1, d) of each episode in the order of ``seeds``."""
    seeds = [int(s) for s in seeds]
    recurrent = arch == "drqn"
    hidden = None
    envs = list(envs) if envs is not None else [make_env(scenario) for _ in seeds]
    policies = [QPolicy(net, arch, scenario) for _ in seeds]
    states: list[list[np.ndarray]] = []
    for env, policy, seed in zip(envs, policies, seeds):
        obs, _ = env.reset(seed=seed)
        policy.observe(obs)
        states.append([env.unwrapped.state.to_array()])
    device = next(net.parameters()).device
    running = list(range(len(seeds)))
    while running:
        x = torch.cat([policies[i].input_tensor() for i in running]).to(device)
        if recurrent:
            q, hidden = net(x, hidden)
        else:
            q = net(x)
        actions = q.float().argmax(dim=1).cpu().numpy()
        still, rows = [], []
        for row, (i, a) in enumerate(zip(running, actions)):
            obs, _, term, trunc, _ = envs[i].step(int(a))
            policies[i].observe(obs)
            states[i].append(envs[i].unwrapped.state.to_array())
            if not (term or trunc):
                still.append(i)
                rows.append(row)
        if recurrent and still and len(still) < len(running):  # the ended episodes' rows leave the LSTM batch
            keep = torch.tensor(rows, device=device)
            hidden = tuple(h.index_select(1, keep) for h in hidden)
        running = still
    return [np.asarray(s) for s in states]


# The behaviour each vanilla net must show (issue "learning", docs/architecture.md, "The paper's parts"). Catch's
# nervous and fall nets have no bar: none is documented (docs/models.md, docs/learning.md).
BARS = {
    ("grid", "content"): ("wins_pct", ">=", 90.0),
    ("grid", "nervous"): ("nervous_moves", ">=", 20.0),
    ("grid", "fall"): ("bottom_row_pct", ">=", 80.0),
    ("catch", "content"): ("wins_pct", ">=", 80.0),
}

CORNER_METRIC = "target_corner_pct"


def fall_corner_rule(result: dict, content: dict | None = None) -> dict:
    """The grid fall net's second bar: it must not end in the target column's bottom corner more often
    than the content net does.

    The corner is the bottom row's cell in the target's column (row size-1, the target's
    column). A net that drops to the bottom row and then slides along it into the target's
    column is heading for the target along the floor, not falling: it ends in that corner
    every episode. ``result`` and ``content`` are :func:`evaluate_net` results (each needs
    ``target_corner_pct``); without a content net to compare against the limit is 0 %.
    Returns {metric, op, threshold, value, passed, against}.
    """
    limit = 0.0 if content is None else float(content[CORNER_METRIC])
    value = float(result[CORNER_METRIC])
    return {"metric": CORNER_METRIC, "op": "<=", "threshold": limit, "value": value, "passed": value <= limit,
            "against": "content" if content is not None else "none"}


def bar_check(scenario: str, behaviour: str, result: dict, content: dict | None = None) -> dict | None:
    """The net's behaviour bar, or None where ``(scenario, behaviour)`` has none.

    Returns {metric, op, threshold, value, passed, text}; the grid fall bar also holds
    ``corner`` (:func:`fall_corner_rule` against ``content``, the content net's
    :func:`evaluate_net` result, or 0 % without one) and passes only when both parts do.
    """
    spec = BARS.get((scenario, behaviour))
    if spec is None:
        return None
    key, op, threshold = spec
    value = float(result[key])
    out = {"metric": key, "op": op, "threshold": threshold, "value": value, "passed": value >= threshold}
    text = f"{key} {value:.3g} (bar {op} {threshold:g})"
    if (scenario, behaviour) == ("grid", "fall"):
        corner = fall_corner_rule(result, content)
        out["corner"] = corner
        out["passed"] = out["passed"] and corner["passed"]
        limit = "the content net's" if content is not None else "no content net to compare"
        text += f"; {CORNER_METRIC} {corner['value']:.3g} (bar <= {corner['threshold']:.3g}, {limit})"
    out["text"] = text
    return out
