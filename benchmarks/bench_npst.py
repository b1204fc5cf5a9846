#!/usr/bin/env python3
"""NPST speed: seconds per NPST episode, and the style step fast (torch) vs scipy.

    python benchmarks/bench_npst.py [--episodes 2] [--style-repeats 3] [--json]

For each scenario and architecture, freshly built content and style nets
(the weights do not change the cost; episodes are cut at the env's own
length: catch 39 steps, grid 60 unless the target is reached): seconds per
NPST episode with the fast preset. Then one style step on each net, the
torch path and scipy's L-BFGS-B on a float64 vector side by side, for the
norm and squared objectives, after one Adam content step (the state NPST is
in when the style step runs). One torch thread.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

torch.set_num_threads(1)

from npst_robot.policies.npst import NPSTConfig, npst_transfer  # noqa: E402
from npst_robot.policies.qnets import build_qnet, default_frames, n_parameters  # noqa: E402
from npst_robot.policies.style_step import flat_weights, frozen_copy, params_of, style_step  # noqa: E402

SHAPES = {"grid": (16, 4), "catch": (80, 3)}


def pair(scenario: str, arch: str, seed: int = 0):
    size, n_actions = SHAPES[scenario]
    torch.manual_seed(seed)
    shape = (default_frames(arch), size, size)
    return build_qnet(arch, shape, n_actions), build_qnet(arch, shape, n_actions)


def episode_seconds(scenario: str, arch: str, episodes: int) -> dict:
    c, s = pair(scenario, arch)
    cfg = NPSTConfig.from_preset("fast", scenario)
    times, steps = [], []
    for ep in range(episodes):
        t = time.perf_counter()
        r = npst_transfer(c, s, arch, scenario, cfg, seed=ep)
        times.append(time.perf_counter() - t)
        steps.append(r.summary["steps"])
    return {"s_per_episode": float(np.median(times)), "steps": int(np.median(steps)),
            "ms_per_step": 1e3 * float(np.median(times)) / max(1, int(np.median(steps)))}


def style_seconds(scenario: str, arch: str, repeats: int) -> dict:
    c, s = pair(scenario, arch)
    g = pair(scenario, arch)[1]
    g.load_state_dict(s.state_dict())
    size, _ = SHAPES[scenario]
    x = torch.rand(8, 1, 1, size, size) if arch == "drqn" else torch.rand(8, default_frames(arch), size, size)
    out = (lambda n: n(x)[0]) if arch == "drqn" else (lambda n: n(x))
    opt = torch.optim.Adam(g.parameters(), lr=0.01)
    torch.nn.functional.mse_loss(out(g), out(c).detach()).backward()
    opt.step()
    start = [p.detach().clone() for p in g.parameters()]
    w_s = frozen_copy(s)
    res = {"n_parameters": n_parameters(g)}
    for objective in ("norm", "squared"):
        for solver in ("torch", "scipy"):
            ts = []
            for _ in range(repeats if solver == "torch" else max(1, repeats // 2)):
                work = [p.clone() for p in start]
                t = time.perf_counter()
                style_step(work, w_s, objective, solver=solver)
                ts.append(time.perf_counter() - t)
            res[f"{objective}_{solver}_s"] = float(np.median(ts))
            res[f"{objective}_{solver}_x"] = flat_weights(work)
        a, b = res.pop(f"{objective}_torch_x"), res.pop(f"{objective}_scipy_x")
        res[f"{objective}_rel_diff"] = float(np.linalg.norm(a - b) / np.linalg.norm(b))
        res[f"{objective}_speedup"] = res[f"{objective}_scipy_s"] / res[f"{objective}_torch_s"]
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--style-repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for scenario in ("grid", "catch"):
        for arch in ("dqn", "sqn", "drqn"):
            row = {"scenario": scenario, "arch": arch, **episode_seconds(scenario, arch, args.episodes),
                   **style_seconds(scenario, arch, args.style_repeats)}
            rows.append(row)
            if not args.json:
                print(f"{scenario:5s} {arch:4s} {row['n_parameters']:>9,d} weights | NPST episode "
                      f"{row['s_per_episode']:6.2f} s ({row['steps']} steps, {row['ms_per_step']:.0f} ms/step) | "
                      f"style step norm: torch {1e3 * row['norm_torch_s']:7.2f} ms, scipy "
                      f"{1e3 * row['norm_scipy_s']:7.1f} ms ({row['norm_speedup']:.0f}x, rel diff "
                      f"{row['norm_rel_diff']:.1e}); squared: torch {1e3 * row['squared_torch_s']:.2f} ms, "
                      f"scipy {1e3 * row['squared_scipy_s']:.1f} ms ({row['squared_speedup']:.0f}x, "
                      f"rel diff {row['squared_rel_diff']:.1e})", flush=True)
    if args.json:
        print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
