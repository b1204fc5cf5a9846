"""Make the figures of docs/npst.md from the shipped grid models.

    python scripts/make_doc_figures.py                 # all figures -> docs/figures/
    python scripts/make_doc_figures.py --only trap     # one of: trap, sweep, evaluate

- ``npst-trap.png``: per-step L_style (||w_G - w_S|| after the content step and after
  the style step) and L_content of the grid nervous DQN transfer under the three style
  objectives (paper-literal norm, squared norm, interpolation at eta 0.07) with the
  paper's Q-value content loss.
- ``npst-sweep-fall.png``: the fall transfer's mean row minus the content net's, per
  (content lr, eta) and architecture, with the settings where the whole claim holds
  marked; each architecture's previous default (the interpolation tables the grid rule
  replaced) is circled. Every cell is the interpolation step with the Q-value content
  loss, as in docs/npst.md's "History" section; the figure there was drawn on the
  previously shipped models, so redrawing it on today's gives other values.
- ``grid-heatmap-{nervous,fall}.png``, ``grid-qvalues-fall-drqn.png``: copies of what
  ``npst-robot evaluate --scenario grid --shipped --repetitions 10`` writes.

The grid runs are deterministic, so the figures are the same on every machine that
has the shipped models.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from npst_robot.paths import project_root
from npst_robot.policies.checkpoints import load_checkpoint
from npst_robot.policies.eval.figures import pyplot, save_png
from npst_robot.policies.npst import NPSTConfig, npst_transfer
from npst_robot.policies.artifacts import shipped_model_dir
from npst_robot.policies.eval.tables import play_with_content_loss

from npst_robot.vocab import ARCHS
SWEEP_LR = (0.01, 0.0125, 0.015, 0.0175, 0.02)
SWEEP_ETA = (0.07, 0.08, 0.09, 0.1)
# The fall transfer's (lr, eta) per architecture before the grid rule (docs/npst.md, "History").
PREVIOUS_FALL_DEFAULT = {"dqn": (0.01, 0.09), "sqn": (0.01, 0.09), "drqn": (0.015, 0.09)}


def _q_loss_config(style_objective: str, **overrides) -> NPSTConfig:
    """The fast grid preset with ``style_objective`` on the paper's Q-value content loss (the
    preset's own grid rule is the ratio step on the advantage loss, docs/npst.md)."""
    return NPSTConfig.from_preset("fast", "grid", style_objective=style_objective, content_loss="q", **overrides)


def _save(fig, path: Path) -> Path:
    save_png(fig, path)
    print(f"wrote {path}", flush=True)
    return path


def _pair(style: str, arch: str):
    return tuple(load_checkpoint(shipped_model_dir("grid", b, arch) / "model.safetensors").net
                 for b in ("content", style))


def trap_figure(out: Path) -> Path:
    c, s = _pair("nervous", "dqn")
    variants = [("paper-literal: norm, one L-BFGS-B iteration", NPSTConfig.from_preset("paper-literal", "grid")),
                ("squared norm, one L-BFGS-B iteration",
                 _q_loss_config("squared")),
                # The grid's default is the ratio step with the advantage loss (docs/npst.md, "The
                # grid rule"); the figure compares the three style objectives on the paper's Q-value loss.
                ("interpolate, eta 0.07", _q_loss_config("interpolate", eta=0.07))]
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4))
    for (label, cfg), colour in zip(variants, ("tab:red", "tab:orange", "tab:blue")):
        log = npst_transfer(c, s, "dqn", "grid", cfg, seed=0).log
        steps = np.asarray(log["step"])
        axes[0].plot(steps, log["l_style"], color=colour, label=label)
        axes[1].plot(steps, log["l_style_after"], color=colour, label=label)
        axes[2].plot(steps, np.maximum(log["l_content"], 1e-6), color=colour, label=label)
    axes[0].set_title("||w_G - w_S|| after the content step")
    axes[1].set_title("||w_G - w_S|| after the style step")
    axes[2].set_title("L_content = MSE(q_G, q_C)")
    axes[2].set_yscale("log")
    for a in axes:
        a.set_xlabel("NPST step")
    axes[1].legend(fontsize=7)
    fig.suptitle("grid, nervous style, DQN (shipped models): what each style step does to the content step", y=1.04)
    return _save(fig, out / "npst-trap.png")


def sweep_figure(out: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    image = None
    for ax, arch in zip(axes, ARCHS):
        c, s = _pair("fall", arch)
        content_row = play_with_content_loss(c, c, arch, "grid", 0)["metrics"]["mean_row"]
        style_pw = bool(play_with_content_loss(s, c, arch, "grid", 0)["metrics"]["partial_win"])
        default_lr, default_eta = PREVIOUS_FALL_DEFAULT[arch]
        delta = np.zeros((len(SWEEP_LR), len(SWEEP_ETA)))
        for i, lr in enumerate(SWEEP_LR):
            for j, eta in enumerate(SWEEP_ETA):
                cfg = _q_loss_config("interpolate", lr=lr, eta=eta)
                r = npst_transfer(c, s, arch, "grid", cfg, seed=0)
                delta[i, j] = r.metrics["mean_row"] - content_row
                # the loss parts of the claim hold in every run of the sweeps (docs/npst.md)
                ok = delta[i, j] > 0 and bool(r.metrics["partial_win"]) > style_pw
                ax.text(j, i, ("pass\n" if ok else "") + f"{delta[i, j]:+.1f}", ha="center", va="center",
                        fontsize=7, fontweight="bold" if ok else "normal")
                print(f"fall {arch} lr {lr} eta {eta}: row {r.metrics['mean_row']:.2f} "
                      f"(content {content_row:.2f}), partial win {bool(r.metrics['partial_win'])}", flush=True)
        image = ax.imshow(delta, cmap="RdBu", vmin=-6, vmax=6, aspect="auto")
        if default_lr in SWEEP_LR and default_eta in SWEEP_ETA:
            ax.add_patch(plt.Circle((SWEEP_ETA.index(default_eta), SWEEP_LR.index(default_lr)), 0.45,
                                    fill=False, color="black", linewidth=1.5))
        ax.set_xticks(range(len(SWEEP_ETA)), [str(e) for e in SWEEP_ETA])
        ax.set_yticks(range(len(SWEEP_LR)), [str(v) for v in SWEEP_LR])
        ax.set_xlabel("style strength eta")
        if ax is axes[0]:
            ax.set_ylabel("content lr (Adam)")
        ax.set_title(f"fall {arch.upper()} (content row {content_row:.2f})")
    fig.colorbar(image, ax=list(axes), label="mean row - content's (> 0: lower on the canvas)")
    fig.suptitle("grid fall transfer: drift down per setting; 'pass' = lower and a partial win "
                 "(circle: the previous default)", y=1.04)
    return _save(fig, out / "npst-sweep-fall.png")


def evaluate_figures(out: Path) -> list[Path]:
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "npst_robot.app.cli.main", "evaluate", "--scenario", "grid", "--shipped",
                        "--repetitions", "10", "--out", tmp, "--json"], check=True, stdout=subprocess.DEVNULL)
        paths = []
        for src, dst in (("heatmap_nervous.png", "grid-heatmap-nervous.png"),
                         ("heatmap_fall.png", "grid-heatmap-fall.png"),
                         ("qvalues_fall_drqn.png", "grid-qvalues-fall-drqn.png")):
            shutil.copyfile(Path(tmp) / src, out / dst)
            print(f"wrote {out / dst}", flush=True)
            paths.append(out / dst)
    return paths


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("trap", "sweep", "evaluate"), action="append",
                    help="make only these figures (repeatable; default all)")
    ap.add_argument("--out", type=Path, default=project_root() / "docs" / "figures")
    args = ap.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    only = set(args.only or ("trap", "sweep", "evaluate"))
    if "trap" in only:
        trap_figure(args.out)
    if "sweep" in only:
        sweep_figure(args.out)
    if "evaluate" in only:
        evaluate_figures(args.out)


if __name__ == "__main__":
    main()
