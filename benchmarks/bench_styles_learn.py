#!/usr/bin/env python3
"""How long ``npst-robot styles learn`` takes: a grid style and a catch style, one DQN each, fast preset.

    python benchmarks/bench_styles_learn.py                  # grid hesitant (~1-2 min on 2 cores)
    python benchmarks/bench_styles_learn.py --catch          # and catch calm (learns the catch content first)
    python benchmarks/bench_styles_learn.py --json

Each style is learned from its shipped demos in a fresh project folder of its own (the
shipped config, demos and models linked in, an empty ``runs/``), as a user's first
``styles learn`` would run, then learned a second time in the same folder: the resume
path, where the reward and the net are found current and kept. The two are side by side
because that is the choice a user meets (learn again, or keep). Catch has no shipped
content reward or nets, so its first learn also learns the catch content reward and
trains the content DQN (the score and NPST need both): its figure is a user's very first
catch style. Prints the CPU, wall seconds per run and the steps' own figures from
``--json``. The targets (issue "Your own style"): grid <= 3 min, catch <= 15 min on a
2-core machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHARED = ("config", "data", "models")


def cpu_name() -> str:
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown CPU"


def learn(home: Path, style: str, scenario: str) -> tuple[float, dict]:
    env = {**os.environ, "NPST_ROBOT_HOME": str(home), "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "npst_robot.app.cli.main", "styles", "learn", style,
                           "--scenario", scenario, "--arch", "dqn", "--json"],
                          cwd=home, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"styles learn {style} --scenario {scenario} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return wall, json.loads(proc.stdout)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--catch", action="store_true", help="also the catch style calm (minutes more)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    args = p.parse_args(argv)
    cases = [("hesitant", "grid")] + ([("calm", "catch")] if args.catch else [])
    rows = []
    for style, scenario in cases:
        with tempfile.TemporaryDirectory(prefix="npst-bench-styles-") as tmp:
            home = Path(tmp)
            for name in SHARED:
                (home / name).symlink_to(ROOT / name)
            first, report = learn(home, style, scenario)
            again, second = learn(home, style, scenario)
        net = report["nets"]["dqn"]
        rows.append({"style": style, "scenario": scenario, "first_s": round(first, 1), "again_s": round(again, 1),
                     "reward_learned": report["reward"]["learned_now"], "net_trained": net["trained_now"],
                     "content_trained": (net.get("content") or {}).get("origin") == "user",
                     "kept_on_resume": not second["reward"]["learned_now"] and not second["nets"]["dqn"]["trained_now"],
                     "separation": round(report["reward"]["score_reference"]["separation"], 2)})
        if not args.json:
            r = rows[-1]
            print(f"{scenario}/{style}: first learn {r['first_s']} s (reward learned {r['reward_learned']}, "
                  f"dqn trained {r['net_trained']}, content trained first {r['content_trained']}); "
                  f"again {r['again_s']} s (all kept {r['kept_on_resume']}); separation {r['separation']}",
                  flush=True)
    doc = {"cpu": cpu_name(), "cores": os.cpu_count(), "rows": rows}
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(f"CPU: {doc['cpu']}, {doc['cores']} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
