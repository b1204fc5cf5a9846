"""Search the strength of every shipped grid pair and store the choices beside the shipped models.

    python scripts/ship_strengths.py [--preset fast] [--style nervous] [--arch dqn]

Writes ``models/grid/strength/<key>.json`` (the key hashes both nets' weights and the NPST
and strength settings, policies/strength.cache_key), so ``npst-robot run`` and ``evaluate``
on the shipped nets start at once instead of searching. Rerun it after retraining the
shipped models or changing ``[strength]`` / ``[npst.grid]`` in the preset: a stale file is
never used (its key no longer matches), the search then runs on first use.
"""

from __future__ import annotations

import argparse
import sys
import time

import torch


def main(argv=None) -> int:
    from npst_robot.app.pipeline.evaluate import load_pair
    from npst_robot.paths import models_dir
    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.strength import cache_key, choose_strength, save_cached, StrengthConfig
    from npst_robot.vocab import ARCHS, STYLES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--style", action="append", choices=STYLES)
    ap.add_argument("--arch", action="append", choices=ARCHS)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    folder = models_dir() / "grid" / "strength"
    for style in args.style or STYLES:
        for arch in args.arch or ARCHS:
            c, s = load_pair("grid", style, arch, shipped=True)
            npst = NPSTConfig.from_preset(args.preset, "grid", style=style, arch=arch)
            config = StrengthConfig.from_preset(args.preset, "grid")
            key = cache_key(c.meta.get("weights_sha256"), s.meta.get("weights_sha256"), arch, "grid", style,
                            npst, config)
            t0 = time.perf_counter()
            choice = choose_strength(c.net, s.net, arch, "grid", style, npst, config, key=key)
            path = save_cached(choice, folder)
            rows = ", ".join(f"{f['value']:g}: {100 * f['task_rate']:.0f} % / {f['style_score']:.2f}"
                             for f in choice.frontier)
            print(f"{style}/{arch}: {choice.reason} [{time.perf_counter() - t0:.0f} s] -> {path}\n    {rows}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
