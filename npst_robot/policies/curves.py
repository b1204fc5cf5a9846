"""Q-learning bookkeeping: one row per episode, the run's summary, and the curve files.

:func:`train_qnet <npst_robot.policies.qlearning.train_qnet>` calls
:func:`episode_row` after every episode and :func:`summarise` at the end;
:func:`write_curve` writes the rows as ``curve.csv`` (and ``curve.png``).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from npst_robot.io import atomic_write_bytes

SUMMARY_WINDOW = 50
"""The summary's means are over the last this-many training episodes."""


def episode_row(episode: int, exploring: bool, metrics: dict, ep_return: float, epsilon: float,
                losses: list[float], step_count: int, wall_s: float, scenario: str) -> dict:
    """The curve row of one episode (``final_row`` too in grid)."""
    row = {"episode": episode, "phase": "explore" if exploring else "train", "steps": metrics["steps"],
           "return": ep_return, "epsilon": epsilon, "loss": float(np.mean(losses)) if losses else math.nan,
           "win": int(metrics["win"]), "nervous_moves": metrics["nervous_moves"],
           "env_steps_total": step_count, "wall_s": wall_s}
    if scenario == "grid":
        row["final_row"] = metrics["final_row"]
    return row


def summarise(curve: list[dict], step_count: int, wall_s: float, config) -> dict:
    """Episodes, env steps, wall time, means over the last training episodes, and the config."""
    last = [r for r in curve if r["phase"] == "train"][-SUMMARY_WINDOW:] or curve[-SUMMARY_WINDOW:]
    return {"episodes": len(curve), "env_steps": step_count, "wall_s": round(wall_s, 2),
            "last50_return_mean": float(np.mean([r["return"] for r in last])),
            "last50_win_rate": float(np.mean([r["win"] for r in last])),
            "last50_nervous_moves_mean": float(np.mean([r["nervous_moves"] for r in last])),
            "config": asdict(config)}


def write_curve(curve: list[dict], csv_path: Path, png_path: Path | None = None, title: str = "") -> None:
    """The training curve as CSV (atomic) and, optionally, a PNG plot."""
    keys = list(dict.fromkeys(k for row in curve for k in row))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(curve)
    atomic_write_bytes(Path(csv_path), buf.getvalue().encode(), overwrite=True)
    if png_path is None:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    starts = [i for i, r in enumerate(curve) if i and r.get("attempt", 0) != curve[i - 1].get("attempt", 0)]
    # a run with restarts: the episodes of all its trainings one after another, each restart marked
    ep = np.arange(len(curve)) if starts else np.array([r["episode"] for r in curve])
    ret = np.array([r["return"] for r in curve])
    loss = np.array([r["loss"] for r in curve], dtype=float)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a1.plot(ep, ret, lw=0.6, alpha=0.5, label="return")
    if len(ret) >= 20:
        a1.plot(ep[19:], np.convolve(ret, np.ones(20) / 20, mode="valid"), lw=1.5, label="mean of 20")
    a1.set_ylabel("return (scaled IRL reward)")
    a1.legend(loc="best")
    a2.plot(ep, loss, lw=0.8)
    a2.set_yscale("log")
    a2.set_ylabel("TD loss (MSE)")
    for i in starts:
        for ax in (a1, a2):
            ax.axvline(i, color="grey", ls="--", lw=0.8)
    a2.set_xlabel("episode, all trainings (dashed: a restart)" if starts else "episode")
    fig.suptitle(title)
    fig.tight_layout()
    tmp = Path(png_path).with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(png_path)


__all__ = ["SUMMARY_WINDOW", "episode_row", "summarise", "write_curve"]
