"""How often catch nets win: on the bar's episodes, on every ball column, and on other episodes.

    python scripts/catch_wins.py runs/train/catch-content-sqn [more model dirs or .safetensors] [--json]

A catch episode is fixed by the ball's start column (40 columns; nothing else is
random), so a greedy net's exact win rate is its share of the 40 columns. For each
checkpoint this prints its wins on the bar's episodes (seeds 0-9, the ones `train`,
`evaluate` and the tables play), on all 40 columns, and on ``--episodes`` seeds from
``--first-seed`` (default 1000-1199: a sample with replacement of the columns, as an
outside check), with which training attempt and episode selection kept.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from npst_robot.envs import make_env
from npst_robot.policies.checkpoints import CheckpointError, load_checkpoint
from npst_robot.policies.eval.evaluate import evaluate_net


def wins_pct(net, arch: str, seeds) -> float:
    return float(evaluate_net(net, arch, "catch", list(seeds))["wins_pct"])


def measure(path: Path, first_seed: int, episodes: int) -> dict:
    weights = path / "model.safetensors" if path.is_dir() else path
    ck = load_checkpoint(weights, scenario="catch")
    arch = ck.meta["arch"]
    columns = make_env("catch").unwrapped.column_seeds(0)
    sel = (ck.meta.get("training") or {}).get("selection") or {}
    return {"model": str(weights), "arch": arch, "behaviour": ck.meta["behaviour"], "seed": ck.meta.get("seed"),
            "bar_episodes_wins_pct": wins_pct(ck.net, arch, range(10)),
            "all_columns_wins_pct": wins_pct(ck.net, arch, columns),
            "other_episodes": f"seeds {first_seed}-{first_seed + episodes - 1}",
            "other_episodes_wins_pct": wins_pct(ck.net, arch, range(first_seed, first_seed + episodes)),
            "kept_attempt": sel.get("attempt"), "kept_episode": sel.get("selected_episode")}


def main(argv=None) -> int:
    try:
        return _main(argv)
    except CheckpointError as exc:  # a missing file, or a net that is not a catch net
        print(f"catch_wins: {exc}", file=sys.stderr)
        return 2


def _main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("models", nargs="+", type=Path, help="model directories or .safetensors files (catch)")
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    if args.json:
        print(json.dumps({"rows": [measure(p, args.first_seed, args.episodes) for p in args.models]}, indent=1))
        return 0
    print(f"| model | arch | seed | bar episodes 0-9 | all 40 columns | seeds {args.first_seed}-"
          f"{args.first_seed + args.episodes - 1} | kept |")
    print("|---|---|---|---|---|---|---|")
    for p in args.models:  # one row as soon as it is measured
        r = measure(p, args.first_seed, args.episodes)
        kept = "" if r["kept_episode"] is None else f"attempt {r['kept_attempt'] or 0}, episode {r['kept_episode']}"
        print(f"| {r['model']} | {r['arch']} | {r['seed']} | {r['bar_episodes_wins_pct']:.0f} % "
              f"| {r['all_columns_wins_pct']:.1f} % | {r['other_episodes_wins_pct']:.1f} % | {kept} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
