"""What a run folder's summary says beyond the episode's metrics: how closely the arm tracked its
commands, what the backend itself saw painted, the clock it ran on, and the content net's own episode
from the same start with the style's learned score (what the style is measured against)."""

from __future__ import annotations

import numpy as np

SCENARIO = "grid"


def tracking_summary(steps) -> dict:
    """Commanded against measured over the episode's moves (0 on the kinematic sim): the largest
    tool error of any move, the mean of the moves' largest, the largest joint error."""
    tool = [s.tool_error_m for s in steps if s.ticks]
    joint = [s.joint_error_max_rad for s in steps if s.ticks]
    return {"tool_error_m_max": float(max(tool)) if tool else 0.0,
            "tool_error_m_mean": float(np.mean(tool)) if tool else 0.0,
            "joint_error_max_rad": float(max(joint)) if joint else 0.0}


def readout_summary(env, cells) -> dict | None:
    """What the backend itself saw painted (mujoco: the physics' brush) against the cells the
    measured joints reached; None where the backend cannot tell."""
    seen = env.canvas_readout()
    if seen is None:
        return None
    reached = {tuple(int(v) for v in c) for c in cells}
    painted = set(seen)
    return {"source": "backend", "cells": len(painted), "entries": len(seen),
            "not_reached": sorted(painted - reached), "not_painted": sorted(reached - painted)}


def learned_scorer(style: str):
    """The style's learned score (policies/style_score.py) for the grid, or None where it has no learned reward."""
    from npst_robot.policies.style_score import scorer_if_learned

    return scorer_if_learned(SCENARIO, style)


def content_reference(content_net, arch: str, seed: int, scorer=None) -> dict:
    """The content net's own greedy episode from the run's start on the bare grid env: what the style
    is measured against (its nervous moves, mean row, partial win, and the learned ``style_score``
    when ``scorer`` is given)."""
    from npst_robot.policies.eval.tables import play_with_content_loss

    played = play_with_content_loss(content_net, content_net, arch, SCENARIO, seed)
    m = played["metrics"]
    return {"style_score": None if scorer is None else round(scorer.score(played["states"]), 4),
            "nervous_moves": int(m["nervous_moves"]), "mean_row": float(m["mean_row"]),
            "win": bool(m["win"]), "partial_win": bool(m["partial_win"]), "steps": int(m["steps"])}


def run_clock(arm) -> dict:
    """The clock ``arm`` really ran on: ``{"clock": "stepped"|"wall", "realtime": bool}``
    (stepped: the sim's stepped clock, CAN with one SYNC per command)."""
    stepped = bool(arm.is_stepped)
    return {"clock": "stepped" if stepped else "wall", "realtime": not stepped}


__all__ = ["content_reference", "learned_scorer", "readout_summary", "run_clock", "tracking_summary"]
