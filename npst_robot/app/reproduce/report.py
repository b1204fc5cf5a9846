"""The Markdown of ``npst-robot reproduce``'s report.md: our rows next to the paper's, the claims, the differences.

:func:`~npst_robot.app.reproduce.claims.claim_checks` reads the claim off our rows;
:func:`scenario_section` is one scenario's tables and claims; :func:`report_text`
the whole report (header, missing rows, sections, differences, job wall times).
"""

from __future__ import annotations

from pathlib import Path

from npst_robot.app.reproduce.claims import INFORMATIVE_PARTS, PAPER_PARTS, STRICT_PARTS, claim_checks
from npst_robot.app.reproduce.graph import job_times
from npst_robot.app.reproduce.scoring import bars_table
from npst_robot.vocab import paper_first


def scenario_section(scenario: str, rows: list[dict], out: Path, checks: list[dict] | None = None,
                     bars: list[dict] | None = None) -> str:
    """One scenario's Markdown: its tables, its nets' behaviour bars and the claims (``checks``: scored
    claims from app/reproduce/scoring.scored_claims; default claim_checks unscored)."""
    from npst_robot.policies.eval.paper_results import PAPER_TABLES
    from npst_robot.policies.eval.tables import markdown_table

    lines = [f"## {scenario}", ""]
    if bars:
        lines += [f"### {scenario}: behaviour bars of the trained nets", "",
                  "A claim whose content or style net fails its bar is not scored.", "", *bars_table(bars), ""]
    if not rows:
        return "\n".join(lines + ["No rows: every job of this scenario failed or was not run.", ""])
    for style in paper_first(r["style"] for r in rows):
        srows = [r for r in rows if r["style"] == style]
        if not srows:
            continue
        lines += [f"### {scenario}, {style} style: ours (paper)", "",
                  markdown_table(srows, scenario, PAPER_TABLES.get((scenario, style))), ""]
        fig = f"{scenario}/{'heatmap' if scenario == 'grid' else 'paddle'}_{style}.png"
        lines += [f"Figure: [{fig}]({fig}); tables: `{scenario}/table_{style}.csv`, "
                  f"`{scenario}/table_{style}_vs_paper.md`.", ""]
    checks = claim_checks(scenario, rows) if checks is None else checks
    if checks:
        lines += [f"### {scenario}: the paper's claim, per (style, arch)", "",
                  "The paper's four parts, its claim on them, the stricter checks "
                  "(app/reproduce/claims.py; informative ones marked, not counted) and the verdict on all "
                  "counted parts.", "",
                  "| style | arch | behaviour | task | L_content | L_style | paper's claim | stricter checks | "
                  "style side | task side | holds |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for ch in checks:
            cells = [_part_cell(ch["parts"], k) for k in PAPER_PARTS]
            strict = [f"{k}: {_part_cell(ch['parts'], k)}" for k in STRICT_PARTS if k in ch["parts"]]
            strict += [f"{k} (informative): {_part_cell(ch['parts'], k)}" for k in INFORMATIVE_PARTS
                       if k in ch["parts"]]
            paper = "yes" if ch.get("holds_paper", ch.get("claim_holds", ch["holds"])) else "no"
            verdict = "yes" if ch["holds"] else "no"
            if not ch.get("scored", True):
                verdict = f"not scored: {ch['reason']}"
            halves = [_side_cell(ch, side) for side in ("style", "task")]
            lines.append(f"| {ch['style']} | {ch['arch'].upper()} | " + " | ".join(cells)
                         + f" | {paper} | {'; '.join(strict) or '---'} | " + " | ".join(halves) + f" | {verdict} |")
        lines.append("")
    lines += strength_section(scenario, rows)
    return "\n".join(lines)


def _side_cell(check: dict, side: str) -> str:
    sides = check.get("sides")
    if not sides or side not in sides:
        return "---"
    return "holds" if sides[side] else "FAILS"


def strength_section(scenario: str, rows: list[dict]) -> list[str]:
    """The style strength of each generated row (which and why) and the frontier figure, where rows have one."""
    gen = [r for r in rows if r["row"] == "npst_generated" and r.get("strength")]
    if not gen:
        return []
    lines = [f"### {scenario}: style strength per (style, arch)", "",
             "The strength rule (docs/npst.md, \"The strength rule\"): the candidate with the most style among "
             "those that keep the task on validation episodes the evaluation never plays.", "",
             "| style | arch | knob | value | source | validation task rate | target | why |", "|---|---|---|---|---|---|---|---|"]
    for r in gen:
        st = r["strength"]
        rate = "---" if st.get("task_rate") is None else f"{100 * st['task_rate']:.0f} %"
        target = "---" if st.get("target") is None else f"{100 * st['target']:.0f} %"
        value = "---" if st.get("value") is None else f"{st['value']:g}"
        lines.append(f"| {r['style']} | {r['arch'].upper()} | {st.get('knob') or '---'} | {value} | {st['source']} | "
                     f"{rate} | {target} | {st.get('reason', '')} |")
    if any(r["strength"].get("frontier") for r in gen):
        fig = f"{scenario}/strength_frontier.png"
        lines += ["", f"Figure: [{fig}]({fig}) (style against task rate over the candidates, the chosen one marked)."]
    return lines + [""]


def _part_cell(parts: dict, name: str) -> str:
    if name not in parts:
        return "---"
    ok, text = parts[name]
    return f"{'ok' if ok else 'FAILS'}: {text}"


def differences(scenario: str, rows: list[dict]) -> list[str]:
    """Measured reasons our numbers differ from the paper's (one bullet each)."""
    from npst_robot.policies.eval.paper_results import paper_row

    out = []
    ls = [(r["l_style"], paper_row(scenario, r["style"], r["row"], r["arch"])) for r in rows
          if r["row"] == "vanilla_content"]
    ls = [(a, b["l_style"]) for a, b in ls if b and a is not None and b.get("l_style")]
    if ls:
        out.append(f"{scenario}: L_style of the vanilla content nets (their weight distance to the style net) is "
                   f"{min(a for a, _ in ls):.3g}-{max(a for a, _ in ls):.3g} here against the paper's "
                   f"{min(b for _, b in ls):.6g}-{max(b for _, b in ls):.6g}: our nets start from He-normal "
                   "initialisations and train for the preset's episodes, so they stay closer together; the "
                   "paper's initialisation scale is not given.")
    lc = [(r["l_content"], paper_row(scenario, r["style"], r["row"], r["arch"])) for r in rows
          if r["row"] == "vanilla_style"]
    lc = [(a, b["l_content"]) for a, b in lc if b and a is not None and b.get("l_content")]
    if lc:
        out.append(f"{scenario}: L_content of the vanilla style nets is {min(a for a, _ in lc):.3g}-"
                   f"{max(a for a, _ in lc):.3g} against {min(b for _, b in lc):.3g}-{max(b for _, b in lc):.3g}: "
                   "Q-value scales follow our reward scaling (docs/learning.md), not the paper's, so only the "
                   "ratios within a table compare.")
    gen = [r for r in rows if r["row"] == "npst_generated"]
    if scenario == "grid" and gen and all(r.get("distinct_episodes") == 1 for r in gen):
        out.append("grid: every NPST row's repetitions are one and the same episode (`distinct_episodes` = 1): "
                   "the start is fixed, acting is greedy and NPST draws no random numbers, so partial wins are "
                   "0 or 100 % and nervous moves are multiples of the repetition count; the paper's runs had "
                   "randomness we do not have (its 20 % / 80 % rows).")
    return out


def report_text(scenarios, preset, repetitions, command, sections, missing, all_rows, jobs_dir: Path,
                 configs: dict, claims: dict | None = None) -> str:
    from npst_robot.policies.checkpoints import git_commit

    lines = [f"# Reproduction of the paper's tables: {', '.join(scenarios)}, preset `{preset}`", "",
             f"- command: `{command}`" if command else "- command: (library call)",
             f"- repetitions per row: {repetitions} (seeds 0..{repetitions - 1})",
             f"- code: {git_commit()}"]
    for scenario, cfgs in configs.items():  # the configs the rows were made with (from combo.json)
        for cfg, keys in sorted(cfgs.items()):
            lines.append(f"- NPST config ({scenario}, {', '.join(sorted(keys))}): {cfg}")
    lines += ["", "Cells read \"ours (paper)\"; \"---\" where the paper prints none. Nervous moves are totals "
              "over the repetitions (the paper's figures are cumulative); the other columns are means.", ""]
    if missing:
        lines += ["## Missing rows", "", "These jobs did not produce their rows (re-run the same command to "
                  "retry them; finished jobs are kept):", ""]
        lines += [f"- `{job}`: {cause}" for job, cause in missing]
        lines.append("")
    lines += sections
    lines += ["## Where we differ from the paper, and why", ""]
    bullets = []
    for scenario in scenarios:
        bullets += differences(scenario, all_rows.get(scenario, []))
    bullets += [
        "The style step: one L-BFGS-B iteration of ||w_G - w_S|| (the paper's text) lands back on w_S and "
        "erases the content step (docs/npst.md, \"The trap\"); the presets interpolate toward w_S with a "
        "style strength eta instead (the NPST config above).",
        "Training budget: the `fast` preset trains each net for a few hundred episodes with a higher learning "
        "rate than the paper's 1e-6 (docs/learning.md); `paper` keeps the paper's numbers.",
    ]
    for scenario in scenarios:
        checks = (claims or {}).get(scenario)
        for ch in claim_checks(scenario, all_rows.get(scenario, [])) if checks is None else checks:
            if not ch.get("scored", True):
                bullets.append(f"{scenario} {ch['style']} {ch['arch'].upper()}: the claim is not scored: "
                               f"{ch['reason']}.")
            elif not ch["holds"]:
                bad = [f"{k}: {t}" for k, (ok, t) in ch["parts"].items() if not ok]
                halves = ch.get("failed_sides") or []
                bullets.append(f"{scenario} {ch['style']} {ch['arch'].upper()}: the claim fails here"
                               + (f" on its {' and '.join(halves)} side{'s' if len(halves) > 1 else ''}" if halves
                                  else "") + " (" + "; ".join(bad) + ").")
    lines += [f"- {b}" for b in bullets] + [""]
    times = job_times(jobs_dir)
    if times:
        lines += ["## Job wall times", "", "| job | wall s |", "|---|---|"]
        lines += [f"| `{j}` | {t:.1f} |" for j, t in times]
        lines.append("")
    return "\n".join(lines)
