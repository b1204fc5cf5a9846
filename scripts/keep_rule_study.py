"""Which checked net a catch content run should keep: record every greedy check, then compare rules offline.

    python scripts/keep_rule_study.py train --seed S --reward IRL_DIR --out RUN.json [--arch sqn] [--tail 400]
    python scripts/keep_rule_study.py rules RUN.json [RUN.json ...] [--json]

``train`` runs one catch content training with the preset's settings, then ``--tail``
episodes at epsilon_end (``tail_episodes``; no extra episodes, no restarts), so it never
stops early, and writes each greedy check's episode and the columns it won (a catch check
plays all 40 ball columns once). The checks draw no random numbers, so a rule that keeps a
different check or stops earlier sees the same episodes: every rule below can be applied
to one recorded run. An extra episode (``extra_episodes``) is the same episode as a tail
episode at that index (tests/policies/test_selection.py). ``rules`` applies them and reads
the bar on episodes 0-9 off the bar's ten columns (a greedy catch episode is fixed by its
column):

- R0 the default rule: the last net if it passes, else the latest passing check, else up
  to 200 extra episodes until a pass, else the closest check;
- R1 as R0, but the best (highest-scoring) passing check of the training;
- R2 200 more episodes always, the best check of the run;
- R3 as R1, but while the best check is under 90 % up to 200 more episodes, stopping at
  the first check >= 90 %; the best check seen;
- R4 all the recorded tail (400) always, the best check (the fast preset's catch SQN; for
  the catch DQN R2 and R4 tied, and the preset has the cheaper R2);
- R5 as R3 with up to 400 more episodes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

PASS, MARGIN, COLUMNS = 80.0, 90.0, 40


def _train(args) -> int:
    import torch

    from npst_robot.envs import make_env
    from npst_robot.io import atomic_write_bytes
    from npst_robot.policies import selection
    from npst_robot.policies.compute import ComputeConfig
    from npst_robot.policies.eval import evaluate
    from npst_robot.policies.qlearning import QLearningConfig, train_qnet
    from npst_robot.policies.reward_io import load_reward

    torch.set_num_threads(1)
    if args.out.exists():
        print(f"keep_rule_study: {args.out} exists; not replaced", file=sys.stderr)
        return 2
    config = QLearningConfig.from_preset(args.preset, "catch", args.arch, tail_episodes=args.tail, extra_episodes=0,
                                         restarts=0)
    env = make_env("catch").unwrapped
    column_of = {int(s): c for c, s in enumerate(env.column_seeds(selection.VALIDATION_SEED))}
    bar_columns = [int(env.reset(seed=s)[1]["ball_col"]) for s in range(10)]
    checks, play = [], evaluate.play_lockstep

    def recording(net, arch, scenario, seeds, envs=None):  # what each check played, column by column
        episodes = play(net, arch, scenario, seeds, envs)
        won = [0] * COLUMNS
        for s, states in zip(seeds, episodes):
            won[column_of[int(s)]] = int(evaluate.episode_metrics("catch", states, env.config)["win"])
        checks.append(won)
        return episodes

    evaluate.play_lockstep = recording
    reward = load_reward(args.reward)
    t0 = time.perf_counter()
    res = train_qnet("catch", "content", args.arch, reward.reward, bool(reward.demos_terminate), config,
                     seed=args.seed, compute=ComputeConfig.from_preset(args.preset, "catch"))
    rows = [r for r in res.curve if "greedy_bar" in r]
    if len(rows) != len(checks):
        raise RuntimeError(f"{len(rows)} checks in the curve but {len(checks)} recorded")
    doc = {"seed": args.seed, "arch": args.arch, "preset": args.preset, "reward": str(args.reward),
           "training_end": config.exploration_episodes + config.training_episodes - 1, "tail": args.tail,
           "bar_columns": bar_columns, "seconds": round(time.perf_counter() - t0, 1),
           "checks": [{"episode": r["episode"], "wins": w} for r, w in zip(rows, checks)]}
    atomic_write_bytes(args.out, json.dumps(doc).encode())  # refuses to replace a file that appeared meanwhile
    print(f"{args.out}: {len(rows)} checks, {doc['seconds']:.0f} s")
    return 0


def value(c: dict) -> float:
    return 100.0 * sum(c["wins"]) / COLUMNS


def bar(c: dict, columns) -> float:
    return 100.0 * sum(c["wins"][k] for k in columns) / len(columns)


def _best(cs):
    return max(cs, key=lambda c: (value(c), c["episode"]))


def _until(main, more, limit, mark, keep_best):
    """More episodes (checks every 20) up to ``limit`` until a check reaches ``mark``."""
    for i, c in enumerate(more[: limit // 20]):
        if value(c) >= mark:
            return (_best(main + more[: i + 1]) if keep_best else c), 20 * (i + 1)
    return _best(main + more[: limit // 20]), limit


def r0(main, more):
    passing = [c for c in main if value(c) >= PASS]
    return (passing[-1], 0) if passing else _until(main, more, 200, PASS, False)


def r1(main, more):
    b = _best(main)
    return (b, 0) if value(b) >= PASS else _until(main, more, 200, PASS, False)


def r2(main, more):
    return _best(main + more[:10]), 200


def r3(main, more):
    b = _best(main)
    return (b, 0) if value(b) >= MARGIN else _until(main, more, 200, MARGIN, True)


def r4(main, more):
    return _best(main + more), 20 * len(more)


def r5(main, more):
    b = _best(main)
    return (b, 0) if value(b) >= MARGIN else _until(main, more, 400, MARGIN, True)


RULES = {"R0": r0, "R1": r1, "R2": r2, "R3": r3, "R4": r4, "R5": r5}


def _rules(args) -> int:
    runs = [json.loads(Path(p).read_text()) for p in args.runs]
    table = {name: [] for name in RULES}
    for d in runs:
        main = [c for c in d["checks"] if c["episode"] <= d["training_end"]]
        more = [c for c in d["checks"] if c["episode"] > d["training_end"]]
        for name, rule in RULES.items():
            c, extra = rule(main, more)
            table[name].append({"seed": d["seed"], "columns_pct": value(c), "bar_pct": bar(c, d["bar_columns"]),
                                "episode": c["episode"], "more_episodes": extra})
    if args.json:
        print(json.dumps({"rules": table}, indent=1))
        return 0
    for d in runs:
        print(f"seed {d['seed']} ({d['arch']}, {d['seconds']:.0f} s), checks:",
              " ".join(f"{value(c):.0f}" for c in d["checks"] if c["episode"] <= d["training_end"]), "| then:",
              " ".join(f"{value(c):.0f}" for c in d["checks"] if c["episode"] > d["training_end"]))
    print("| rule | mean share of the 40 columns | bar passes (episodes 0-9) | per seed: columns % / bar % "
          "(more episodes) |")
    print("|---|---|---|---|")
    for name, rows in table.items():
        mean = sum(r["columns_pct"] for r in rows) / len(rows)
        passes = sum(r["bar_pct"] >= PASS for r in rows)
        per = ", ".join(f"{r['seed']}: {r['columns_pct']:.1f} / {r['bar_pct']:.0f} (+{r['more_episodes']})"
                        for r in rows)
        print(f"| {name} | {mean:.1f} | {passes} of {len(rows)} | {per} |")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="one training with every check recorded")
    t.add_argument("--seed", type=int, required=True)
    t.add_argument("--reward", type=Path, required=True, help="IRL output directory of catch/content")
    t.add_argument("--out", type=Path, required=True, help="JSON file to write (never replaced)")
    t.add_argument("--arch", default="sqn", choices=("dqn", "sqn", "drqn"))
    t.add_argument("--preset", default="fast")
    t.add_argument("--tail", type=int, default=400, help="episodes at epsilon_end after training (default 400)")
    r = sub.add_parser("rules", help="apply the rules to recorded runs")
    r.add_argument("runs", nargs="+", type=Path)
    r.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    return _train(args) if args.command == "train" else _rules(args)


if __name__ == "__main__":
    raise SystemExit(main())
