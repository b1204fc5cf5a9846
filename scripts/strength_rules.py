"""Compare the strength rule's choice rules on nets whose every candidate was evaluated.

The strength rule searches each candidate strength on a validation set and then *picks* one
(``[strength] choice``, ``policies/strength.py``). Which pick keeps the two-sided claim best
is a question about data the search alone does not have: what each candidate does on the
evaluation's own episodes. A sweep over the candidates answers it:

    npst-robot reproduce --scenario grid --seeds 1-4 --out DEV                 # nets + searched frontiers
    npst-robot sweep --scenario grid --models DEV --seeds 1-4 \\
        --grid content_ratio=0.05,0.1,0.2,0.3,0.45 --out DEV-SWEEP              # every candidate, evaluated
    python scripts/strength_rules.py --sweep DEV-SWEEP --frontiers DEV --out REPORT

For every (seed, style, arch) of the sweep this takes the searched frontier (the validation
rates of every candidate: from the reproduce folder's generated rows, or for the shipped
nets from their stored choices beside the models), lets each choice rule pick a value from
it, and looks up whether the two-sided claim held at that value in the sweep. It prints and
writes (``REPORT/strength_rules.md`` and ``.json``) the claims each rule holds, next to
each fixed value and the best any rule could do (some candidate holds). Nothing is searched
or trained here; a pair without a stored frontier is listed as such.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def sweep_rows(folders: list[Path], knob: str) -> dict:
    """{(seed, style, arch): {value: row}} from each folder's sweep.csv."""
    out: dict = {}
    for folder in folders:
        path = folder / "sweep.csv"
        if not path.exists():
            raise SystemExit(f"{path}: no sweep.csv (run `npst-robot sweep ... --out {folder}` first)")
        with path.open() as fh:
            for row in csv.DictReader(fh):
                if row.get(knob) in (None, ""):
                    raise SystemExit(f"{path}: the sweep has no {knob} column (sweep --grid {knob}=...)")
                key = (int(row["seed"]), row["style"], row["arch"])
                out.setdefault(key, {})[round(float(row[knob]), 6)] = row
    return out


def reproduce_frontiers(folders: list[Path]) -> dict:
    """{(seed, style, arch): StrengthChoice dict} from the generated rows of reproduce folders."""
    out = {}
    for folder in folders:
        for path in sorted(folder.rglob("combo.json")):
            if "npst" not in path.parts or "jobs" in path.parts:
                continue
            m = re.search(r"seed-(\d+)", str(path.relative_to(folder)))
            seed = int(m.group(1)) if m else 0
            doc = json.loads(path.read_text())
            gen = next((r for r in doc.get("rows", []) if r.get("row") == "npst_generated"), None)
            strength = (gen or {}).get("strength") or {}
            if strength.get("source") == "rule" and strength.get("frontier"):
                out[(seed, doc["style"], doc["arch"])] = strength
    return out


def shipped_frontier(scenario: str, style: str, arch: str, preset: str):
    """The stored choice of a shipped pair (None where none is stored)."""
    from npst_robot.policies.artifacts import shipped_model_dir
    from npst_robot.policies.checkpoints import load_checkpoint
    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.strength import StrengthConfig, cache_folders, cache_key, load_cached

    metas = [load_checkpoint(shipped_model_dir(scenario, b, arch) / "model.safetensors", arch=arch,
                             scenario=scenario, behaviour=b).meta for b in ("content", style)]
    npst = NPSTConfig.from_preset(preset, scenario, style=style, arch=arch)
    key = cache_key(metas[0]["weights_sha256"], metas[1]["weights_sha256"], arch, scenario, style, npst,
                    StrengthConfig.from_preset(preset, scenario))
    stored = load_cached(key, cache_folders(scenario)[:1])
    return None if stored is None else stored.to_dict()


def holds(row: dict | None) -> bool | None:
    return None if row is None else row["holds"] == "True"


def compare(scenario: str, preset: str, rows: dict, frontiers: dict) -> dict:
    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.strength import CHOICES, StrengthChoice, StrengthConfig, knob_of, repick

    pairs, lacking = [], []
    for key in sorted(rows):
        seed, style, arch = key
        doc = frontiers.get(key)
        if doc is None and seed == 0:
            doc = shipped_frontier(scenario, style, arch, preset)
        if doc is None:
            lacking.append(key)
            continue
        npst = NPSTConfig.from_preset(preset, scenario, style=style, arch=arch)
        base = StrengthChoice.from_dict(doc)
        picks = {}
        for rule in CHOICES:
            cfg = StrengthConfig.from_preset(preset, scenario, choice=rule)
            picks[rule] = round(float(repick(base, cfg, scenario, style, npst).value), 6)
        by_value = rows[key]
        pairs.append({"seed": seed, "style": style, "arch": arch, "preset_value": float(getattr(npst, knob_of(npst))),
                      "frontier": base.frontier, "target": base.target, "picks": picks,
                      "holds_at": {str(v): holds(r) for v, r in sorted(by_value.items())},
                      "task_at": {str(v): r.get("generated_partial_wins_pct") or r.get("generated_wins_pct")
                                  for v, r in sorted(by_value.items())}})
    values = sorted({float(v) for p in pairs for v in p["holds_at"]})
    tally = {}
    for rule in CHOICES:
        got = [p["holds_at"].get(str(p["picks"][rule])) for p in pairs]
        tally[rule] = {"holds": sum(bool(g) for g in got), "scored": sum(g is not None for g in got)}
    for v in values:
        got = [p["holds_at"].get(str(v)) for p in pairs]
        tally[f"fixed {v:g}"] = {"holds": sum(bool(g) for g in got), "scored": sum(g is not None for g in got)}
    tally["any candidate"] = {"holds": sum(any(bool(x) for x in p["holds_at"].values()) for p in pairs),
                              "scored": len(pairs)}
    return {"pairs": pairs, "tally": tally, "lacking": [list(k) for k in lacking], "values": values}


def markdown(result: dict, command: str) -> str:
    lines = ["# Strength choice rules against the evaluation", "", f"`{command}`", "",
             "Two-sided claims held (stricter checks) when each rule picks from the searched frontier, "
             "next to each fixed value and the best any pick could do.", "",
             "| rule | claims held |", "|---|---|"]
    for name, t in result["tally"].items():
        lines.append(f"| {name} | {t['holds']} / {t['scored']} |")
    rules = list(result["pairs"][0]["picks"]) if result["pairs"] else []
    lines += ["", "## Per pair", "", "Validation task rate / style score per candidate; then each rule's pick, "
              "whether the claim held there (y / n) and the evaluation's task rate.", "",
              "| seed | pair | target | frontier | " + " | ".join(rules) + " |",
              "|---|---|---|---|" + "---|" * len(rules)]
    for p in result["pairs"]:
        front = ", ".join(f"{f['value']:g}: {100 * f['task_rate']:.0f} % / {f['style_score']:.1f}"
                          for f in p["frontier"])
        cells = []
        for rule, v in p["picks"].items():
            h = p["holds_at"].get(str(v))
            cells.append(f"{v:g} {'-' if h is None else ('y' if h else 'n')} ({p['task_at'].get(str(v), '-')} %)")
        lines.append(f"| {p['seed']} | {p['style']} {p['arch']} | {100 * p['target']:.0f} % | {front} | "
                     + " | ".join(cells) + " |")
    if result["lacking"]:
        lines += ["", "No stored frontier (not compared): " + ", ".join(f"seed {s} {st} {a}" for s, st, a in
                                                                        result["lacking"])]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--sweep", action="append", required=True, type=Path,
                    help="a sweep folder over the candidates (repeatable)")
    ap.add_argument("--frontiers", action="append", default=[], type=Path,
                    help="a reproduce folder whose generated rows hold the searched frontiers (repeatable; "
                         "seed 0 without one: the shipped nets' stored choices)")
    ap.add_argument("--scenario", default="grid", choices=("grid", "catch"))
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--out", type=Path, help="write strength_rules.md and .json here")
    args = ap.parse_args(argv)

    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.strength import knob_of

    knob = knob_of(NPSTConfig.from_preset(args.preset, args.scenario))
    result = compare(args.scenario, args.preset, sweep_rows(args.sweep, knob), reproduce_frontiers(args.frontiers))
    command = "python scripts/strength_rules.py " + " ".join(sys.argv[1:] if argv is None else argv)
    text = markdown(result, command)
    print(text)
    if args.out:
        from npst_robot.io import atomic_write_bytes

        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(args.out / "strength_rules.md", text.encode(), overwrite=True)
        atomic_write_bytes(args.out / "strength_rules.json", (json.dumps(result, indent=1) + "\n").encode(),
                           overwrite=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
