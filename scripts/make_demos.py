#!/usr/bin/env python3
"""Produce the default demonstration set with the scripted demonstrators.

    python scripts/make_demos.py                 # 5 episodes per set into data/demos
    python scripts/make_demos.py --out /tmp/demos --episodes 3 --overwrite
    python scripts/make_demos.py --only grid/playful   # one set

Each set has its own block of seeds (SEED_BLOCK), so adding a demonstrator never changes
the episodes of the others.

Existing files are never replaced unless --overwrite is given.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from npst_robot.app.demonstrators import DEMONSTRATORS, demonstrate
from npst_robot.envs.demos import demo_set_dir, save_episode
from npst_robot.envs.metrics import episode_metrics
from npst_robot.paths import demos_dir


# The block of seeds of each set: the paper's six in their sorted order (as they were first
# made), then the project's own styles in the order they were added.
SEED_BLOCK = {key: k for k, key in enumerate([
    ("catch", "content"), ("catch", "fall"), ("catch", "nervous"), ("grid", "content"), ("grid", "fall"),
    ("grid", "nervous"), ("catch", "calm"), ("grid", "hesitant"), ("grid", "playful")])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=demos_dir(), help="demo root (default: data/demos)")
    parser.add_argument("--episodes", type=int, default=5, help="episodes per (scenario, behaviour)")
    parser.add_argument("--seed", type=int, default=0, help="base seed")
    parser.add_argument("--overwrite", action="store_true", help="replace existing episode files")
    parser.add_argument("--only", action="append", metavar="SCENARIO/BEHAVIOUR",
                        help="only these sets (repeatable), e.g. grid/playful")
    args = parser.parse_args(argv)
    missing = sorted(set(DEMONSTRATORS) - set(SEED_BLOCK))
    if missing:
        print(f"error: no seed block for {missing}; add them to SEED_BLOCK", file=sys.stderr)
        return 2
    only = {tuple(o.split("/", 1)) for o in args.only or []}
    unknown = sorted(only - set(DEMONSTRATORS))
    if unknown:
        print(f"error: no scripted demonstrator for {', '.join('/'.join(u) for u in unknown)}", file=sys.stderr)
        return 2
    for (scenario, behaviour) in sorted(DEMONSTRATORS, key=SEED_BLOCK.get):
        if only and (scenario, behaviour) not in only:
            continue
        k = SEED_BLOCK[(scenario, behaviour)]
        for i in range(args.episodes):
            ep = demonstrate(scenario, behaviour, seed=args.seed + 1000 * k + i)
            path = demo_set_dir(scenario, behaviour, args.out) / f"episode_{i:03d}.json"
            try:
                save_episode(ep, path, overwrite=args.overwrite)
            except FileExistsError as exc:
                print(f"error: {exc}", file=sys.stderr)
                return 1
            m = episode_metrics(scenario, ep.states)
            summary = {k2: v for k2, v in m.items() if not hasattr(v, "shape")}
            print(f"{path}: {summary}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
