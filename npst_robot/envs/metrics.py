"""Episode metrics shared by demonstrations and evaluation (docs/architecture.md, "The paper's parts").

All functions take a state history: an integer array (T+1, d) of the env's
compact states (catch ``(ball_row, ball_col, paddle)``, grid ``(row, col)``).

- Nervous moves, catch: reversals of the paddle's horizontal direction, stays
  skipped (left, stay, right counts one).
- Nervous moves, grid: steps t with y[t-2] == y[t] != y[t-1].
- Partial win (grid): the episode ends in the target's column (wins count).
"""

from __future__ import annotations

import numpy as np

from npst_robot.envs.catch_ball import CatchBallConfig, is_catch
from npst_robot.envs.grid_paint import GridPaintConfig


def _history(states) -> np.ndarray:
    h = np.asarray(states, dtype=np.int64)
    if h.ndim != 2 or len(h) == 0:
        raise ValueError(f"states must be a non-empty (T+1, d) array, got shape {h.shape}")
    return h


def catch_nervous_moves(paddle) -> int:
    moves = np.sign(np.diff(np.asarray(paddle, dtype=np.int64)))
    moves = moves[moves != 0]
    return int(np.count_nonzero(moves[1:] != moves[:-1]))


def grid_nervous_moves(rows) -> int:
    y = np.asarray(rows, dtype=np.int64)
    if len(y) < 3:
        return 0
    return int(np.count_nonzero((y[:-2] == y[2:]) & (y[1:-1] != y[2:])))


def catch_metrics(states, config: CatchBallConfig | None = None) -> dict:
    """wins, steps, nervous moves and paddle-position counts of one catch episode."""
    c = config or CatchBallConfig()
    h = _history(states)
    last = h[-1]
    finished = int(last[0]) >= c.paddle_row
    counts = np.bincount(h[:, 2] - c.paddle_min, minlength=c.n_paddle_positions)
    return {
        "steps": len(h) - 1,
        "win": bool(finished and is_catch(last[1], last[2], c)),
        "nervous_moves": catch_nervous_moves(h[:, 2]),
        "paddle_counts": counts,
        "mean_paddle": float(h[:, 2].mean()),
    }


def grid_metrics(states, config: GridPaintConfig | None = None) -> dict:
    """wins, partial wins, steps, nervous moves and visited-cell counts of one grid episode."""
    g = config or GridPaintConfig()
    h = _history(states)
    visited = np.zeros((g.size, g.size), dtype=np.int64)
    np.add.at(visited, (h[:, 0], h[:, 1]), 1)
    last = h[-1]
    return {
        "steps": len(h) - 1,
        "win": bool(tuple(int(v) for v in last) == g.target),
        "partial_win": bool(int(last[1]) == g.target[1]),
        "nervous_moves": grid_nervous_moves(h[:, 0]),
        "visited_counts": visited,
        "mean_row": float(h[:, 0].mean()),
        "final_row": int(last[0]),
    }


def episode_metrics(scenario: str, states, config=None) -> dict:
    if scenario == "catch":
        return catch_metrics(states, config)
    if scenario == "grid":
        return grid_metrics(states, config)
    raise ValueError(f"unknown scenario {scenario!r}; valid: catch, grid")


def mean_ci95(values) -> tuple[float, float] | None:
    """The 95 % Student-t interval (lo, hi) of the mean of ``values``; None for fewer than 2 values.

    Identical values give a zero-width interval (lo == hi == the mean): with no
    variation between repetitions the interval says nothing about other seeds.
    NaN values are refused (ValueError naming them).
    """
    v = np.asarray(list(values), dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"mean_ci95 needs a flat list of numbers, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"mean_ci95: values must be finite, got {v.tolist()!r}")
    if len(v) < 2:
        return None
    if np.all(v == v[0]):  # exactly zero width (a float std of equal values can be 1e-16, not 0)
        return (float(v[0]), float(v[0]))
    from scipy.stats import t

    mean, sem = float(v.mean()), float(v.std(ddof=1)) / np.sqrt(len(v))
    half = float(t.ppf(0.975, len(v) - 1)) * sem
    return (float(mean - half), float(mean + half))
