"""The run folder of ``npst-robot run``: what one embodied NPST episode leaves.

    config.json     the run's configuration, model paths and NPST settings
    summary.json    the ``--json`` document plus status (complete / interrupted / failed) and cause
    trace.csv       one row per step: action, commanded and reached cells, q_G, q_C, losses, move timing
    joints.csv      one row per control tick: commanded and measured joints (rad), TCP point (m)
    canvas.png      the painted canvas with the path
    heatmap.png     visited-cell counts (capped at 50, as the paper's figures)
    losses.png      L_content and L_style per step

Every file is written atomically and none replaces an existing file of another run.
The folder is consistent whatever ends the run: config, trace, joints and summary are
written first with Ctrl-C held (a second Ctrl-C cannot cut them), the figures after;
a Ctrl-C while drawing them skips the rest and the summary says which were skipped.
"""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

import numpy as np

from npst_robot.io import to_jsonable
from npst_robot.io import atomic_write_bytes, defer_interrupts
from npst_robot.envs.grid_paint import ACTION_NAMES
from npst_robot.paths import runs_dir
from npst_robot.policies.eval.figures import png_bytes, pyplot

HEATMAP_CAP = 50


def default_run_dir(style: str, arch: str, backend: str, root: Path | None = None,
                    now: datetime | None = None) -> Path:
    """``runs/run/<YYYYmmdd-HHMMSS>-<style>-<arch>-<backend>/`` (a free name: ``-2``, ``-3`` appended)."""
    root = Path(root) if root is not None else runs_dir("run")
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    base = root / f"{stamp}-{style}-{arch}-{backend}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def claim_run_dir(path: Path) -> Path:
    """Create ``path``; refuse one that already holds files (never overwrite a run)."""
    path = Path(path)
    if path.exists() and any(path.iterdir()):
        raise FileExistsError(f"{path} already holds files; choose another --out")
    path.mkdir(parents=True, exist_ok=True)
    return path


def write_json(path: Path, doc, overwrite: bool = False) -> Path:
    return atomic_write_bytes(path, (json.dumps(to_jsonable(doc), indent=2) + "\n").encode(), overwrite=overwrite)


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(int(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{float(v):.9g}"


def trace_csv(rows: dict, steps: list) -> str:
    """Per step: the NPST log (``rows``) joined with the embodied steps (``StepRecord`` list)."""
    n = min(len(rows.get("l_content", [])), len(rows.get("action", [])))
    n_a = len(rows["q_g"][0]) if n else 4
    header = ["step", "action", "action_name", "row", "col", "commanded_row", "commanded_col",
              "reached_row", "reached_col"]
    header += [f"q_g_{i}" for i in range(n_a)] + [f"q_c_{i}" for i in range(n_a)]
    header += ["l_content", "l_style", "l_style_after", "move_ticks", "move_planned_duration_s",
               "tick_compute_s_p50", "tick_compute_s_max", "missed_deadlines", "on_canvas", "tool_error_m",
               "joint_error_max_rad"]
    lines = [",".join(header)]
    for i in range(n):
        state = np.asarray(rows["state"][i])
        action = int(rows["action"][i])
        rec = steps[i] if i < len(steps) else None
        vals = [i + 1, action, ACTION_NAMES[action], int(state[0]), int(state[1])]
        if rec is not None:
            vals += [*rec.commanded_cell, *rec.reached_cell]
        else:
            vals += [None] * 4
        vals += list(np.asarray(rows["q_g"][i])) + list(np.asarray(rows["q_c"][i]))
        after = rows.get("l_style_after", [])
        vals += [rows["l_content"][i], rows["l_style"][i], after[i] if i < len(after) else None]
        if rec is not None:
            vals += [rec.ticks, rec.planned_duration_s, rec.compute_s_p50, rec.compute_s_max,
                     rec.missed_deadlines, rec.on_canvas, rec.tool_error_m, rec.joint_error_max_rad]
        else:
            vals += [None] * 8
        lines.append(",".join(v if isinstance(v, str) else _fmt(v) for v in vals))
    return "\n".join(lines) + "\n"


def _png(fig) -> bytes:
    return png_bytes(fig, dpi=100, tight=False)


def canvas_png(cells: np.ndarray, size: int, target, title: str) -> bytes:
    """The painted canvas: painted cells, the path through their centres, start and target."""
    plt = pyplot()
    painted = np.zeros((size, size))
    painted[cells[:, 0], cells[:, 1]] = 1.0
    fig, ax = plt.subplots(figsize=(4.2, 4.2))
    ax.imshow(painted, cmap="Blues", vmin=0, vmax=1.4)
    ax.plot(cells[:, 1], cells[:, 0], color="black", lw=1.0)
    ax.scatter([cells[0, 1]], [cells[0, 0]], marker="o", color="green", zorder=3, label="start")
    ax.scatter([target[1]], [target[0]], marker="*", s=120, color="red", zorder=3, label="target")
    ax.scatter([cells[-1, 1]], [cells[-1, 0]], marker="s", color="orange", zorder=3, label="end")
    ax.set_xticks(range(0, size, 3))
    ax.set_yticks(range(0, size, 3))
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    return _png(fig)


def heatmap_png(visited: np.ndarray, title: str) -> bytes:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.6, 4.0))
    im = ax.imshow(np.minimum(visited, HEATMAP_CAP), cmap="hot", vmin=0)
    fig.colorbar(im, ax=ax, label=f"visits (capped at {HEATMAP_CAP})")
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return _png(fig)


def losses_png(l_content, l_style, title: str) -> bytes:
    plt = pyplot()
    fig, (a, b) = plt.subplots(2, 1, figsize=(5.0, 4.0), sharex=True)
    steps = np.arange(1, len(l_content) + 1)
    a.plot(steps, l_content, color="tab:blue")
    a.set_ylabel("L_content")
    b.plot(steps, l_style, color="tab:red")
    b.set_ylabel("L_style")
    b.set_xlabel("step")
    a.set_title(title, fontsize=9)
    fig.tight_layout()
    return _png(fig)


def image_png(image: np.ndarray) -> bytes:
    """An RGB image array as PNG bytes."""
    import io

    from matplotlib import image as mpimg

    buf = io.BytesIO()
    mpimg.imsave(buf, image, format="png")
    return buf.getvalue()


def write_run_folder(run_dir: Path, config: dict, summary: dict, rows: dict, steps: list,
                     joint_log_text: str, cells: np.ndarray, visited: np.ndarray, size: int, target,
                     picture: np.ndarray | None = None) -> dict:
    """Write every file of the run folder (``config.json`` may already be there); returns name -> path.
    ``picture``: the backend's drawing of the arm at the end (``arm.png``), where it made one."""
    run_dir = Path(run_dir)
    files = {}
    with defer_interrupts(reraise=False) as held:  # the data files: never cut by a (second) Ctrl-C
        if not (run_dir / "config.json").exists():
            files["config"] = write_json(run_dir / "config.json", config)
        else:
            files["config"] = run_dir / "config.json"
        files["trace"] = atomic_write_bytes(run_dir / "trace.csv", trace_csv(rows, steps).encode())
        files["joints"] = atomic_write_bytes(run_dir / "joints.csv", joint_log_text.encode())
        files["summary"] = write_json(run_dir / "summary.json", summary)
    title = f"grid {summary['style']} {summary['arch']} on {summary['backend']} ({summary['status']})"
    n = min(len(rows.get("l_content", [])), len(rows.get("l_style", [])))
    figures = [("canvas", lambda: canvas_png(cells, size, target, title)),
               ("heatmap", lambda: heatmap_png(visited, title))]
    if n:
        figures.append(("losses", lambda: losses_png(rows["l_content"][:n], rows["l_style"][:n], title)))
    if picture is not None:
        figures.append(("arm", lambda: image_png(picture)))
    done = []
    try:
        if held.interrupted:
            raise KeyboardInterrupt
        for name, draw in figures:
            files[name] = atomic_write_bytes(run_dir / f"{name}.png", draw())
            done.append(name)
    except KeyboardInterrupt:  # a Ctrl-C while drawing: skip the rest, say so in the summary
        summary["figures_skipped"] = [f"{name}.png" for name, _ in figures if name not in done]
        if summary.get("status") == "complete":
            summary["status"], summary["cause"] = "interrupted", "interrupted (Ctrl-C) while writing the figures"
        with defer_interrupts(reraise=False):
            write_json(run_dir / "summary.json", summary, overwrite=True)
    return {k: str(v) for k, v in files.items()}