"""Seed lists and the summary over seeds of ``npst-robot reproduce``: summary.md and summary.json.

Each seed's report job writes ``claims.json`` (app/reproduce/jobs.CLAIMS_FILE: the scored
claims and the behaviour bars of that seed); :func:`summarise` gathers them per
(scenario, style, arch, seed), counts the claims that hold, and lists the instances
that could not be evaluated (a job failed or was blocked).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from npst_robot.app.reproduce.graph import marker_path
from npst_robot.app.reproduce.scoring import CLAIMS_FILE
from npst_robot.io import atomic_write_bytes
from npst_robot.vocab import BEHAVIOURS, STYLES, behaviours_with

_PART = re.compile(r"^(\d+)(?:-(\d+))?$")
MAX_SEEDS = 1000
"""The most training seeds one run may name (each is a full training of nine nets): checked before
any list is built, so a typo such as 0-99999999999 fails at once."""
MAX_SEED = 2 ** 32 - 1
"""The largest seed (numpy's and torch's seeds are 32-bit here)."""


def parse_seeds(spec: str) -> list[int]:
    """Seeds from ``"0-9"``, ``"3"``, ``"0,2,5"``, ``"0-2,7"`` (sorted, duplicates dropped).

    Raises ValueError naming the value: an item that is not a number or a range, a
    negative seed, a range with no seeds (``5-3``), an empty list, a seed above ``MAX_SEED``,
    more than ``MAX_SEEDS`` seeds (counted before any list is built).
    """
    seeds, count = set(), 0
    items = [p.strip() for p in str(spec).split(",")]
    if not any(items):
        raise ValueError(f"seed list {spec!r} is empty; give e.g. 0-9, 3, 0,2,5 or 0-2,7")
    for item in items:
        if item.startswith("-") and item[1:].isdigit():
            raise ValueError(f"seed {item!r} in {spec!r} is negative; seeds are integers >= 0")
        m = _PART.match(item)
        if not m:
            raise ValueError(f"{item!r} in seed list {spec!r} is not a seed or a range (e.g. 0-9, 3, 0,2,5, 0-2,7)")
        lo, hi = int(m.group(1)), int(m.group(2) if m.group(2) is not None else m.group(1))
        if hi < lo:
            raise ValueError(f"seed range {item!r} in {spec!r} holds no seeds (its end is below its start)")
        if hi > MAX_SEED:
            raise ValueError(f"seed {hi} in {spec!r} is above the largest seed, {MAX_SEED}")
        count += hi - lo + 1
        if count > MAX_SEEDS:
            raise ValueError(f"seed list {spec!r} names more than {MAX_SEEDS} seeds (each is a whole training "
                             f"run); give at most {MAX_SEEDS}")
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)


def read_claims(folder: Path) -> dict | None:
    """A run folder's claims.json, or None when its report job has not finished."""
    folder = Path(folder)
    path = folder / CLAIMS_FILE
    if not (path.exists() and marker_path(folder / "jobs", "report").exists()):
        return None
    return json.loads(path.read_text())


def _not_evaluated(scenarios, archs, seed: int, doc: dict | None, have: set, failed: dict, prefix: str,
                   styles=STYLES) -> list:
    out = []
    for sc in scenarios:
        for st in styles:
            for a in archs:
                if (sc, st, a, seed) in have:
                    continue
                if doc is None:
                    reason = f"the report of seed {seed} did not run ({failed.get(prefix + 'report', 'not run')})"
                else:
                    job = f"{sc}/npst/{st}-{a}"
                    reason = f"job {prefix}{job} " + (f"failed: {failed[prefix + job]}" if prefix + job in failed
                                                      else "did not finish (it or a job it depends on failed)")
                out.append({"scenario": sc, "style": st, "arch": a, "seed": seed, "reason": reason})
    return out


def _holds_paper(claim: dict) -> bool:
    """Scored and the paper's four parts hold (the stricter parts aside)."""
    return bool(claim["scored"]) and bool(claim.get("holds_paper", claim["holds"]))


def _pairs(claims: list[dict]) -> list[dict]:
    pairs = {}
    for c in claims:
        p = pairs.setdefault((c["scenario"], c["style"], c["arch"]), {
            "scenario": c["scenario"], "style": c["style"], "arch": c["arch"], "holding": 0, "holding_paper": 0,
            "scored": 0, "total": 0, "seeds_holding": []})
        p["total"] += 1
        p["scored"] += bool(c["scored"])
        p["holding_paper"] += _holds_paper(c)
        if c["holds"]:
            p["holding"] += 1
            p["seeds_holding"].append(c["seed"])
    return list(pairs.values())


def summarise(folders: dict, scenarios, archs, failed: dict | None = None, multi: bool = True,
              styles=STYLES) -> dict:
    """The claims and bars of every seed: ``folders`` is {seed: run folder}; ``failed`` {job id: cause};
    ``archs`` and ``styles``: the claims and bars counted (a run's other ones are left out).

    Returns {seeds, claims, bars, holding, holding_paper, scored, total, pairs, not_evaluated}:
    ``total`` counts the evaluated claim instances, ``scored`` those whose nets passed their
    bars, ``holding`` those that hold (scored and every counted part true, the stricter
    checks included), ``holding_paper`` those scored whose paper's four parts hold. ``multi``: job ids carry
    the ``seed-<N>/`` prefix.
    """
    failed = failed or {}
    claims, bars, missing = [], [], []
    behaviours = behaviours_with(styles)
    for seed, folder in sorted(folders.items()):
        doc = read_claims(folder)
        prefix = f"seed-{seed}/" if multi else ""
        if doc is not None:
            claims += [c for c in doc["claims"] if c["arch"] in archs and c["style"] in styles]
            bars += [b for b in doc["bars"] if b["arch"] in archs and b["behaviour"] in behaviours]
        have = {(c["scenario"], c["style"], c["arch"], c["seed"]) for c in claims}
        missing += _not_evaluated(scenarios, archs, seed, doc, have, failed, prefix, styles)
    order = {b: i for i, b in enumerate(BEHAVIOURS)}
    bars.sort(key=lambda b: (b["seed"], b["scenario"], order.get(b["behaviour"], 9), b["arch"]))
    return {"seeds": sorted(folders), "claims": claims, "bars": bars,
            "holding": sum(bool(c["holds"]) for c in claims),
            "holding_paper": sum(_holds_paper(c) for c in claims), "scored": sum(bool(c["scored"]) for c in claims),
            "total": len(claims), "pairs": _pairs(claims), "not_evaluated": missing}


def summary_markdown(doc: dict, command: str = "") -> str:
    """summary.md: totals per (scenario, style, arch), every claim instance, the bars, what was not evaluated."""
    seeds = doc["seeds"]
    lines = [f"# Reproduction over seeds {', '.join(map(str, seeds))}", "",
             f"- command: `{command}`" if command else "- command: (library call)",
             f"- claims holding: **{doc['holding']} / {doc['total']}** with the stricter checks, "
             f"{doc['holding_paper']} / {doc['total']} on the paper's four parts ({doc['scored']} scored; a claim "
             "is not scored when its content or style net fails its behaviour bar)",
             "- per seed: `seed-<N>/report.md`", "", "## Claims per (scenario, style, arch)", "",
             "| scenario | style | arch | holding / total | paper's four parts | scored | seeds holding |",
             "|---|---|---|---|---|---|---|"]
    for p in doc["pairs"]:
        lines.append(f"| {p['scenario']} | {p['style']} | {p['arch'].upper()} | {p['holding']} / {p['total']} | "
                     f"{p['holding_paper']} / {p['total']} | {p['scored']} | "
                     f"{', '.join(map(str, p['seeds_holding'])) or '---'} |")
    lines += ["", "## Every claim", "", "| scenario | style | arch | seed | holds | failing half | parts |",
              "|---|---|---|---|---|---|---|"]
    for c in doc["claims"]:
        verdict = ("yes" if c["holds"] else "no") if c["scored"] else f"not scored: {c['reason']}"
        halves = ", ".join(c.get("failed_sides") or []) or "---"
        parts = "; ".join(f"{k} {'ok' if v['ok'] else 'FAILS'} ({v['text']})" for k, v in c["parts"].items())
        lines.append(f"| {c['scenario']} | {c['style']} | {c['arch'].upper()} | {c['seed']} | {verdict} | {halves} "
                     f"| {parts} |")
    lines += ["", "## Behaviour bars", "", "| scenario | behaviour | arch | seed | bar | result |",
              "|---|---|---|---|---|---|"]
    for b in doc["bars"]:
        result = ("NOT EVALUATED" if not b["evaluated"] else "---" if not b["has_bar"]
                  else "PASS" if b["passes"] else "FAIL")
        lines.append(f"| {b['scenario']} | {b['behaviour']} | {b['arch'].upper()} | {b['seed']} | "
                     f"{b.get('text') or b.get('reason', '')} | {result} |")
    if doc["not_evaluated"]:
        lines += ["", "## Not evaluated", "", "Re-run the same command to retry them (finished jobs are kept):", ""]
        lines += [f"- {m['scenario']} {m['style']} {m['arch'].upper()} seed {m['seed']}: {m['reason']}"
                  for m in doc["not_evaluated"]]
    return "\n".join(lines) + "\n"


def claims_figure(doc: dict, path: Path) -> Path | None:
    """One row per (scenario, style, arch), one column per seed: holds (stricter), the paper's four
    parts only, fails, not scored; the claim rate at the right. None when there is no claim."""
    claims = doc.get("claims") or []
    if not claims:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    pairs = list(dict.fromkeys((c["scenario"], c["style"], c["arch"]) for c in claims))
    seeds = sorted({int(c["seed"]) for c in claims})
    grid = [[0] * len(seeds) for _ in pairs]
    for c in claims:
        value = 3 if c["holds"] else 2 if _holds_paper(c) else 1 if c.get("scored", True) else 0
        grid[pairs.index((c["scenario"], c["style"], c["arch"]))][seeds.index(int(c["seed"]))] = value
    # at least 5.5 x 2 in: the pair labels and the three-line title fit beside one seed and one pair
    fig, ax = plt.subplots(figsize=(max(5.5, 1.2 + 0.45 * len(seeds)), max(2.0, 0.9 + 0.42 * len(pairs))))
    colours = ListedColormap(["#bbbbbb", "#d9534f", "#f0ad4e", "#5cb85c"])
    ax.imshow(grid, cmap=colours, vmin=0, vmax=3, aspect="auto")
    ax.set_xticks(range(len(seeds)), [str(s) for s in seeds])
    ax.set_yticks(range(len(pairs)), [f"{sc} {st} {a.upper()}" for sc, st, a in pairs])
    ax.set_xlabel("training seed")
    for i, row in enumerate(grid):
        ax.text(len(seeds) - 0.3, i, f"{sum(v == 3 for v in row)} / {len(row)}", va="center", fontsize=9)
    ax.set_xlim(-0.5, len(seeds) + 0.6)
    ax.set_title(f"claim holds: {doc.get('holding')} / {doc.get('total')}\ngreen: stricter checks; "
                 "orange: the paper's four parts only;\nred: fails; grey: not scored", fontsize=8)
    fig.tight_layout()
    tmp = Path(path).with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)
    return Path(path)


def write_summary(out: Path, doc: dict, command: str = "") -> tuple[Path, Path]:
    """Write ``<out>/summary.md``, ``<out>/summary.json`` (atomically) and ``claims.png``; returns md and json."""
    out = Path(out)
    md, js = out / "summary.md", out / "summary.json"
    atomic_write_bytes(js, (json.dumps(doc, indent=1) + "\n").encode(), overwrite=True)
    atomic_write_bytes(md, summary_markdown(doc, command).encode(), overwrite=True)
    claims_figure(doc, out / "claims.png")
    return md, js
