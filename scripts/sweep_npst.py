"""Sweep NPST's knobs on the shipped grid models and test the paper's claim per (style, arch).

    python scripts/sweep_npst.py --eta 0.05 0.07 0.1 --lr 0.01 --out runs/sweep/npst.jsonl

Grid-world is deterministic (fixed start, greedy acting; NPST draws no random
numbers), so one run per setting is the evidence. The vanilla rows do not depend
on the NPST knobs and are computed once per (style, arch). One JSON line per run:
the knobs, the generated row's numbers and which parts of the claim hold.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import torch

from npst_robot.io import atomic_write_bytes
from npst_robot.policies.checkpoints import load_checkpoint
from npst_robot.policies.npst import NPSTConfig, npst_transfer
from npst_robot.policies.artifacts import shipped_model_dir
from npst_robot.policies.style_step import frozen_copy, params_of, weight_distance
from npst_robot.policies.eval.tables import play_with_content_loss


def claim(style: str, gen: dict, content: dict, vstyle: dict) -> dict:
    """Which parts of the paper's claim hold for one generated run."""
    parts = {"nervous_more" if style == "nervous" else "fall_lower":
             gen["nervous_moves"] > content["nervous_moves"] if style == "nervous"
             else gen["mean_row"] > content["mean_row"],
             "partial_win_more": gen["partial_win"] > vstyle["partial_win"],
             "l_content_lower": gen["l_content"] < vstyle["l_content"],
             "l_style_lower": gen["l_style"] < content["l_style"]}
    parts["all"] = all(parts.values())
    return parts


def _episode(m: dict) -> dict:
    return {"nervous_moves": int(m["nervous_moves"]), "mean_row": float(m["mean_row"]), "steps": int(m["steps"]),
            "win": bool(m["win"]), "partial_win": bool(m["partial_win"])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--style", nargs="+", default=["nervous", "fall"])
    ap.add_argument("--arch", nargs="+", default=["dqn", "sqn", "drqn"])
    ap.add_argument("--eta", nargs="+", type=float, default=[0.07])
    ap.add_argument("--lr", nargs="+", type=float, default=[0.01])
    ap.add_argument("--batch", nargs="+", type=int, default=[100])
    ap.add_argument("--optimizer", nargs="+", default=["adam"])
    ap.add_argument("--out", type=Path, required=True, help="JSON-lines file (appended)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    for style, arch in itertools.product(args.style, args.arch):
        c, s = (load_checkpoint(shipped_model_dir("grid", b, arch) / "model.safetensors").net
                for b in ("content", style))
        vc = play_with_content_loss(c, c, arch, "grid", 0)
        vs = play_with_content_loss(s, c, arch, "grid", 0)
        content = {**_episode(vc["metrics"]), "l_style": weight_distance(params_of(c), frozen_copy(s))}
        vstyle = {**_episode(vs["metrics"]), "l_content": vs["l_content"]}
        for opt, lr, batch, eta in itertools.product(args.optimizer, args.lr, args.batch, args.eta):
            cfg = NPSTConfig.from_preset("fast", "grid", optimizer=opt, lr=lr, batch_size=batch, eta=eta)
            r = npst_transfer(c, s, arch, "grid", cfg, seed=0)
            gen = {**_episode(r.metrics), "l_content": r.summary["l_content"], "l_style": r.summary["l_style"]}
            line = {"style": style, "arch": arch, "optimizer": opt, "lr": lr, "batch_size": batch, "eta": eta,
                    "generated": gen, "content": content, "vanilla_style": vstyle,
                    "claim": claim(style, gen, content, vstyle)}
            old = args.out.read_bytes() if args.out.exists() else b""
            atomic_write_bytes(args.out, old + (json.dumps(line) + "\n").encode(), overwrite=True)
            ok = "PASS" if line["claim"]["all"] else "fail " + ",".join(k for k, v in line["claim"].items() if not v)
            print(f"{style} {arch} {opt} lr={lr} b={batch} eta={eta}: nerv {gen['nervous_moves']} "
                  f"row {gen['mean_row']:.2f} pw {gen['partial_win']} win {gen['win']} steps {gen['steps']} "
                  f"Lc {gen['l_content']:.3g} Ls {gen['l_style']:.3g} -> {ok}", flush=True)


if __name__ == "__main__":
    main()
