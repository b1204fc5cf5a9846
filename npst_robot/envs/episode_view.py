"""Pictures of one episode: a plain-text one for the terminal and a PNG.

Grid: the path on the canvas (``S`` start, ``T`` target, ``#`` a cell the arm went
through, ``@`` where it ended, ``.`` untouched). Catch: one line per step, the ball
``o`` and the paddle ``=`` over the screen's columns (``*`` where the ball is inside
the paddle).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from npst_robot.envs.catch_ball import CatchBallConfig
from npst_robot.envs.demos import Episode
from npst_robot.envs.grid_paint import GridPaintConfig
from npst_robot.io import atomic_write_bytes


def _grid_config(ep: Episode) -> GridPaintConfig:
    kw = {k: (tuple(v) if k in ("start", "target") else v) for k, v in ep.env_kwargs.items()
          if k in ("size", "start", "target", "max_steps")}
    return GridPaintConfig(**kw)


def _catch_config(ep: Episode) -> CatchBallConfig:
    return CatchBallConfig(**{k: v for k, v in ep.env_kwargs.items() if k in ("grid_size", "cell_px", "paddle_width")})


def grid_picture(ep: Episode) -> str:
    cfg = _grid_config(ep)
    cells = np.full((cfg.size, cfg.size), ".", dtype="<U1")
    for r, c in ep.states:
        cells[r, c] = "#"
    cells[cfg.target] = "T"
    r0, c0 = (int(v) for v in ep.states[0])
    cells[r0, c0] = "S"
    r1, c1 = (int(v) for v in ep.states[-1])
    cells[r1, c1] = "@"
    head = "    " + " ".join(f"{c % 10}" for c in range(cfg.size))
    rows = [f"{r:3d} " + " ".join(cells[r]) for r in range(cfg.size)]
    return "\n".join([head, *rows, "S start  T target  # path  @ end"])


def catch_picture(ep: Episode) -> str:
    cfg = _catch_config(ep)
    lines = []
    for t, (ball_row, ball_col, paddle) in enumerate(ep.states):
        row = [" "] * cfg.grid_size
        for c in range(max(0, paddle - cfg.half), min(cfg.grid_size, paddle + cfg.half + 1)):
            row[c] = "="
        row[ball_col] = "*" if row[ball_col] == "=" else "o"
        lines.append(f"{t:3d} |{''.join(row)}|")
    return "\n".join([*lines, "o ball  = paddle  * ball over the paddle; one line per step"])


def episode_picture(ep: Episode) -> str:
    return grid_picture(ep) if ep.scenario == "grid" else catch_picture(ep)


def save_episode_png(ep: Episode, path, overwrite: bool = False) -> Path:
    """Draw the episode (grid: the path on the canvas; catch: ball and paddle columns over time) to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 5), dpi=100)
    try:
        if ep.scenario == "grid":
            cfg = _grid_config(ep)
            visits = np.zeros((cfg.size, cfg.size))
            np.add.at(visits, (ep.states[:, 0], ep.states[:, 1]), 1)
            ax.imshow(visits, cmap="Blues", vmin=0, vmax=max(2.0, visits.max()))
            ax.plot(ep.states[:, 1], ep.states[:, 0], "-", color="#ff8c00", lw=1.5, label="path")
            ax.plot(*ep.states[0][::-1], "s", color="#2a6a2a", ms=9, label="start")
            ax.plot(cfg.target[1], cfg.target[0], "*", color="#e63c3c", ms=14, label="target")
            ax.plot(*ep.states[-1][::-1], "o", color="black", ms=7, label="end")
            ax.set_xlabel("column")
            ax.set_ylabel("row")
        else:
            cfg = _catch_config(ep)
            t = np.arange(len(ep.states))
            ax.fill_betweenx(t, ep.states[:, 2] - cfg.half, ep.states[:, 2] + cfg.half, color="#50c8ff",
                             alpha=0.5, label="paddle")
            ax.plot(ep.states[:, 1], t, "o", color="#ffa500", ms=3, label="ball")
            ax.set_xlim(-0.5, cfg.grid_size - 0.5)
            ax.invert_yaxis()
            ax.set_xlabel("column")
            ax.set_ylabel("step")
        name = Path(ep.path).name if ep.path else "episode"
        ax.set_title(f"{ep.scenario}/{ep.behaviour} {name}: {ep.length} steps")
        ax.legend(loc="upper right", fontsize=7)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return atomic_write_bytes(Path(path), buf.getvalue(), overwrite=overwrite)
