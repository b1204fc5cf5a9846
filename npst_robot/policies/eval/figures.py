"""The paper's figures as PNG files (matplotlib, Agg backend).

- grid: visited-cell heatmaps, one row per architecture and one column per
  action (content, style, generated), summed over the repetitions and capped at 50.
- catch: paddle-position histograms, same grid of panels, y axis [0, 250].
- Q-value bars of C (red) vs G (blue) at sampled states of an NPST run.
- NPST loss curves: L_content and L_style per step.

Every writer renders to bytes and writes atomically.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from npst_robot.envs import catch_ball, grid_paint
from npst_robot.io import atomic_write_bytes
from npst_robot.vocab import ARCHS

HEATMAP_CAP = 50
HIST_YMAX = 250
ACTION_NAMES = {"catch": catch_ball.ACTION_NAMES, "grid": grid_paint.ACTION_NAMES}
COLUMNS = (("vanilla_content", "Content"), ("vanilla_style", "{Style} style"), ("npst_generated", "NPST generated"))


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def png_bytes(fig, dpi: int = 110, tight: bool = True) -> bytes:
    """``fig`` rendered as PNG bytes; the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight" if tight else None)
    pyplot().close(fig)
    return buf.getvalue()


def save_png(fig, path) -> Path:
    """Render ``fig`` and write it to ``path`` atomically (replacing an older figure)."""
    return atomic_write_bytes(Path(path), png_bytes(fig), overwrite=True)


def behaviour_figure(scenario: str, style: str, visits: dict, path, archs=ARCHS) -> Path:
    """visits: {arch: {row: counts}}; heatmaps (grid) or paddle histograms (catch)."""
    plt = pyplot()
    archs = [a for a in archs if a in visits]
    fig, axes = plt.subplots(len(archs), 3, figsize=(9, 2.8 * len(archs)), squeeze=False)
    image = None
    for i, arch in enumerate(archs):
        for j, (row, title) in enumerate(COLUMNS):
            ax = axes[i][j]
            counts = np.asarray(visits[arch].get(row, []))
            if scenario == "grid":
                image = ax.imshow(np.minimum(counts, HEATMAP_CAP), vmin=0, vmax=HEATMAP_CAP, cmap="jet")
                ax.set_xticks([])
                ax.set_yticks([])
            else:
                ax.bar(np.arange(len(counts)), counts, width=1.0, color="tab:blue")
                ax.set_ylim(0, HIST_YMAX)
                if i == len(archs) - 1:  # the bottom row only: keeps the next row's titles clear
                    ax.set_xlabel("paddle position")
            ax.set_title(f"{title.format(Style=style.capitalize())} {arch.upper()}", fontsize=9)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.6, label=f"visits (capped at {HEATMAP_CAP})")
    kind = "visited cells" if scenario == "grid" else "paddle positions"
    fig.suptitle(f"{scenario}: {kind}, {style} style (summed over repetitions)", y=1.02 if scenario == "catch" else 0.98)
    return save_png(fig, path)


def sample_steps(n_steps: int, k: int = 4) -> list[int]:
    if n_steps <= 0:
        return []
    return sorted({int(round(v)) for v in np.linspace(0, n_steps - 1, min(k, n_steps))})


def q_bars_figure(log: dict, path, title: str = "", k: int = 4, action_names=None, scenario: str | None = None) -> Path:
    """Q-values of C (red) and G (blue) at ``k`` evenly spaced steps of an NPST run.

    The bars are labelled with ``action_names``, else the scenario's action names, else indices.
    """
    action_names = action_names or ACTION_NAMES.get(scenario)
    plt = pyplot()
    steps = sample_steps(len(log["step"]), k)
    fig, axes = plt.subplots(1, max(1, len(steps)), figsize=(3 * max(1, len(steps)), 2.8), squeeze=False)
    for ax, t in zip(axes[0], steps):
        q_c, q_g = np.asarray(log["q_c"][t]), np.asarray(log["q_g"][t])
        x = np.arange(len(q_c))
        ax.bar(x - 0.2, q_c, width=0.4, color="tab:red", label="content C")
        ax.bar(x + 0.2, q_g, width=0.4, color="tab:blue", label="generated G")
        ax.set_xticks(x, list(action_names) if action_names and len(action_names) == len(x) else [str(i) for i in x])
        ax.set_title(f"step {t}, state {tuple(int(v) for v in log['state'][t])}", fontsize=8)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(title or "Q-values: content vs generated", y=1.03)
    return save_png(fig, path)


def loss_figure(log: dict, path, title: str = "") -> Path:
    """L_content and L_style per NPST step (L_style before and after the style step)."""
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3))
    steps = np.asarray(log["step"])
    a.plot(steps, log["l_content"], color="tab:red")
    if len(steps) and np.min(log["l_content"]) > 0:
        a.set_yscale("log")
    a.set_xlabel("step")
    a.set_title("L_content = MSE(q_G, q_C)")
    b.plot(steps, log["l_style"], color="tab:blue", label="after content step")
    b.plot(steps, log["l_style_after"], color="tab:cyan", linestyle="--", label="after style step")
    b.set_xlabel("step")
    b.set_title("L_style = ||w_G - w_S||")
    b.legend(fontsize=7)
    fig.suptitle(title or "NPST losses")
    return save_png(fig, path)


def frontier_figure(scenario: str, choices: dict, path) -> Path:
    """The trade-off the strength rule searched: per style, the style score against the task rate of
    every candidate strength on the validation episodes, one line per arch, the chosen point starred
    and each pair's target dashed. ``choices``: {(style, arch): StrengthChoice as a dict}."""
    plt = pyplot()
    styles = list(dict.fromkeys(st for st, _ in choices))
    fig, axes = plt.subplots(1, max(1, len(styles)), figsize=(4.4 * max(1, len(styles)), 3.6), squeeze=False)
    colours = {"dqn": "tab:blue", "sqn": "tab:orange", "drqn": "tab:green"}
    for ax, style in zip(axes[0], styles):
        for (st, arch), ch in choices.items():
            if st != style or not ch.get("frontier"):
                continue
            pts = ch["frontier"]
            colour = colours.get(arch, "tab:gray")
            ax.plot([100 * f["task_rate"] for f in pts], [f["style_score"] for f in pts], "o-", color=colour,
                    label=arch.upper(), alpha=0.8)
            for f in pts:
                ax.annotate(f"{f['value']:g}", (100 * f["task_rate"], f["style_score"]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points")
            chosen = next((f for f in pts if f["value"] == ch.get("value")), None)
            if chosen is not None:
                ax.plot([100 * chosen["task_rate"]], [chosen["style_score"]], "*", color=colour, markersize=14,
                        markeredgecolor="black")
            if ch.get("target") is not None:
                ax.axvline(100 * ch["target"], color=colour, linestyle="--", linewidth=0.8)
            if ch.get("content_style_score") is not None:
                ax.axhline(ch["content_style_score"], color=colour, linestyle=":", linewidth=0.8)
        score = (choices[next(k for k in choices if k[0] == style)].get("validation") or {}).get("style_score", "")
        task = (choices[next(k for k in choices if k[0] == style)].get("validation") or {}).get("task", "task")
        ax.set_xlabel(f"validation {task} (%)")
        ax.set_ylabel(score or "style score")
        ax.set_xlim(-5, 105)
        ax.set_title(f"{scenario} {style}: strength frontier", fontsize=9)
        ax.legend(fontsize=7)
    fig.text(0.01, -0.02, "star: chosen strength; dashed: task target; dotted: the content net's style score; "
             "labels: knob values", fontsize=6)
    return save_png(fig, path)
