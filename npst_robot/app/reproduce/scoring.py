"""Behaviour bars and scored claims of one reproduce run (one seed).

A claim (app/reproduce/claims.claim_checks, per (style, arch)) is **scored** only when
both nets it compares with showed their behaviour: the content net and the style net of
that arch passed their bars (policies/eval/evaluate.bar_check) or have none. A claim
whose net failed its bar, or whose bar could not be evaluated (its job failed), is not
scored: ``holds`` is false, ``scored`` false and ``reason`` names the net.
"""

from __future__ import annotations

from npst_robot.app.reproduce.claims import claim_checks
from npst_robot.vocab import BEHAVIOURS

CLAIMS_FILE = "claims.json"
"""The report job's machine-readable result in its run folder: {seed, scenarios, claims, bars, missing}."""


def bar_entry(scenario: str, behaviour: str, arch: str, seed: int, doc: dict | None, cause: str = "") -> dict:
    """One net's bar as reports list it.

    ``doc`` is the bar job's result ({"bar": bar or None, "metrics": {...}}), None when
    the job did not finish (``cause`` says why). Keys: scenario, behaviour, arch, seed,
    evaluated, has_bar, passes (None without a bar or an evaluation), and the bar's
    metric, op, threshold, value, text (and corner for grid fall) or reason.
    """
    out = {"scenario": scenario, "behaviour": behaviour, "arch": arch, "seed": seed}
    if doc is None:
        return {**out, "evaluated": False, "has_bar": None, "passes": None,
                "reason": cause or "not evaluated"}
    bar = doc.get("bar")
    if bar is None:
        return {**out, "evaluated": True, "has_bar": False, "passes": None,
                "text": f"no bar for {scenario}/{behaviour}"}
    return {**out, "evaluated": True, "has_bar": True, "passes": bool(bar["passed"]),
            **{k: v for k, v in bar.items() if k != "passed"}}


def _net_problem(scenario: str, role: str, behaviour: str, arch: str, bars: dict) -> str | None:
    entry = bars.get((behaviour, arch))
    name = f"the {role} net ({scenario}/{behaviour}/{arch})"
    if entry is None or not entry["evaluated"]:
        why = entry["reason"] if entry else "no bar job"
        return f"the bar of {name} could not be evaluated ({why})"
    if entry["has_bar"] and not entry["passes"]:
        return f"{name} fails its bar: {entry['text']}"
    return None


def scored_claims(scenario: str, rows: list[dict], bars: dict) -> list[dict]:
    """claim_checks(scenario, rows), each with ``scored``, ``reason`` and ``claim_holds``.

    ``bars`` is {(behaviour, arch): :func:`bar_entry`}. ``claim_holds`` is what the claim's
    parts say; ``holds`` is true only for a scored claim whose parts all hold.
    """
    out = []
    for ch in claim_checks(scenario, rows):
        problems = [p for p in (_net_problem(scenario, "content", "content", ch["arch"], bars),
                                _net_problem(scenario, "style", ch["style"], ch["arch"], bars)) if p]
        scored = not problems
        out.append({**ch, "claim_holds": bool(ch["holds"]), "holds": bool(ch["holds"]) and scored,
                    "scored": scored, "reason": "; ".join(problems)})
    return out


def claim_json(scenario: str, seed: int, claim: dict) -> dict:
    """A scored claim as JSON: parts {name: {"ok", "text"}}, the scenario and the seed added."""
    parts = {k: {"ok": bool(v[0]), "text": str(v[1])} for k, v in claim["parts"].items()}
    extra = {k: v for k, v in claim.items() if k not in ("parts", "style", "arch", "holds", "scored", "reason")}
    return {"scenario": scenario, "style": claim["style"], "arch": claim["arch"], "seed": seed,
            "holds": claim["holds"], "scored": claim["scored"], "reason": claim["reason"], "parts": parts, **extra}


def bars_table(entries: list[dict]) -> list[str]:
    """Markdown lines: the behaviour bars of one scenario's nets."""
    lines = ["| behaviour | arch | bar | result |", "|---|---|---|---|"]
    order = {b: i for i, b in enumerate(BEHAVIOURS)}
    for e in sorted(entries, key=lambda e: (order.get(e["behaviour"], 9), e["arch"])):
        if not e["evaluated"]:
            cell, result = e["reason"], "NOT EVALUATED"
        elif not e["has_bar"]:
            cell, result = e["text"], "---"
        else:
            cell, result = e["text"], "PASS" if e["passes"] else "FAIL"
        lines.append(f"| {e['behaviour']} | {e['arch'].upper()} | {cell} | {result} |")
    return lines
