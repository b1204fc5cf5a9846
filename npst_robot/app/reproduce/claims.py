"""The paper's qualitative claim, checked per (style, arch) on a scenario's rows.

Two sets of parts (docs/npst.md, "Stricter claim checks and evaluation with variation"):

- The paper's four (``PAPER_PARTS``): behaviour, task, l_content, l_style.
- Stricter ones: ``l_content_after_style`` (the loss of the net G acts with, after
  the style step, below the vanilla style net's), ``behaviour_margin`` (the style
  behaviour beats the content net by a margin fixed up front: ``NERVOUS_MARGIN``
  nervous moves per episode, ``FALL_MARGIN_ROWS`` rows, ``FALL_MARGIN_PADDLE``
  paddle positions, ``SCORE_MARGIN`` of the learned score for a style without a paper
  counter) and, for fall, ``fall_drift`` (the drift paired by seed: more
  than half of the repetitions drift and the 95 % interval of the mean paired
  difference lies above 0).
- The task kept (``task_kept``): the generated row's task rate (grid: partial wins;
  catch: wins, i.e. catches) at least the paper's generated row for that (style, arch),
  or, where the paper has none, the stated target (``keep_task`` of the preset's
  [strength]: grid, that share of the episodes; catch, that share of the content net's
  wins). The paper's own ``task`` part only asks for more than the style net, which never
  wins: a generated policy that drops the task passed it.
- Informative only (``INFORMATIVE_PARTS``, not in ``holds``): grid ``reached_target``
  (wins, i.e. reaching the target cell, above the style net's); the paper's claim
  is the partial win (its own generated nervous SQN wins 0 %).

``holds`` = every counted part (``counted`` lists them); ``holds_paper`` = the paper's four.
Every counted part belongs to one side (``SIDES``): the style (more of the mood than the
content net), the task (the content's task kept) or the losses; ``sides`` says which hold
and ``failed_sides`` which do not, so a report says which half of the claim failed.
"""

from __future__ import annotations

import numpy as np

from npst_robot.envs.metrics import mean_ci95
from npst_robot.vocab import ARCHS, STYLES

PAPER_PARTS = ("behaviour", "task", "l_content", "l_style")
STRICT_PARTS = ("l_content_after_style", "behaviour_margin", "fall_drift", "task_kept")
SIDES = {"style": ("behaviour", "behaviour_margin", "fall_drift"), "task": ("task", "task_kept"),
         "losses": ("l_content", "l_style", "l_content_after_style")}
"""The claim's halves (and its losses), by part."""
DEFAULT_KEEP_TASK = 0.8
"""The target where the paper has no row and no preset says otherwise (StrengthConfig.keep_task's default)."""
INFORMATIVE_PARTS = ("reached_target",)

NERVOUS_MARGIN = 1.0
"""Nervous moves per episode the generated net must make above the content net's mean: one
nervous move is the behaviour's smallest unit, so less than one per episode is an effect
that some episodes do not show at all."""
FALL_MARGIN_ROWS = 1.0
"""Grid fall: rows the generated mean row must lie below the content net's: one cell is the
grid's resolution; a smaller shift is what one step's detour over part of an episode gives."""
FALL_MARGIN_PADDLE = 1.0
"""Catch fall: paddle positions the generated mean paddle must lie left of the content net's
(one position, the paddle's resolution)."""
SCORE_MARGIN = 0.1
"""A style measured by its learned score (policies/style_score.py): how far above the content
net's the generated score must be, on the scale where the content demos score 0 and the style's
1: a tenth of the way from the task's way of moving to the mood's, stated before any study."""


def _metric(scenario: str, style: str) -> str:
    """The style side's measure: nervous_moves, mean_row, neg_mean_paddle or style_score (the registry)."""
    from npst_robot.policies.strength_pick import style_metric
    from npst_robot.styles import SCORE, StyleError

    try:
        return style_metric(scenario, style)
    except StyleError:  # rows of a style no longer registered (removed since): judged by the score they carry
        return SCORE


def _per_episode(row: dict) -> float:
    return row["nervous_moves"] / max(1, int(row.get("repetitions") or 1))


def _share(g: float, c: float, s: float) -> str:
    """The generated net's effect as a share of the style net's own (informative; no threshold)."""
    return f"{100 * (g - c) / (s - c):.0f} % of the style net's effect" if s != c else "style net: no effect"


def behaviour_margin(scenario: str, style: str, g: dict, c: dict, s: dict) -> tuple[bool, str] | None:
    """The style behaviour beats the content net's by the stated margin (None: not measurable)."""
    metric = _metric(scenario, style)
    if metric == "style_score":
        if g.get("style_score") is None or c.get("style_score") is None:
            return None
        gv, cv = g["style_score"], c["style_score"]
        text = f"style score {gv:.2f} vs content {cv:.2f} (margin {SCORE_MARGIN:g}"
        if s.get("style_score") is not None:
            text += f"; {_share(gv, cv, s['style_score'])}"
        return gv >= cv + SCORE_MARGIN, text + ")"
    if metric == "nervous_moves":
        gv, cv, sv = _per_episode(g), _per_episode(c), _per_episode(s)
        return (gv >= cv + NERVOUS_MARGIN, f"{gv:.1f} vs content {cv:.1f} nervous moves per episode "
                f"(margin {NERVOUS_MARGIN:g}; {_share(gv, cv, sv)})")
    key, margin, sign = (("mean_row", FALL_MARGIN_ROWS, 1.0) if scenario == "grid"
                         else ("mean_paddle", FALL_MARGIN_PADDLE, -1.0))
    if key not in g or key not in c:
        return None
    drift = sign * (g[key] - c[key])
    text = f"{key.replace('_', ' ')} {g[key]:.2f} vs content {c[key]:.2f}: drift {drift:.2f} (margin {margin:g}"
    if key in s:
        text += f"; {_share(g[key], c[key], s[key])}"
    return drift >= margin, text + ")"


def fall_drift(scenario: str, g: dict, c: dict) -> tuple[bool, str]:
    """Fall: the drift per repetition, paired by seed (majority and 95 % interval above 0)."""
    key, sign = ("mean_row", 1.0) if scenario == "grid" else ("mean_paddle", -1.0)
    gr, cr = g.get(f"{key}_reps"), c.get(f"{key}_reps")
    if not gr or not cr or len(gr) != len(cr):
        return False, f"no per-repetition {key} values ({key}_reps) in the rows"
    d = sign * (np.asarray(gr, dtype=float) - np.asarray(cr, dtype=float))
    ahead = int(np.sum(d > 0))
    ci = mean_ci95(d)
    ok = ahead > len(d) / 2 and ci is not None and ci[0] > 0
    ci_text = "no interval (1 repetition)" if ci is None else f"95 % interval of the mean [{ci[0]:.2f}, {ci[1]:.2f}]"
    distinct = g.get("distinct_episodes")
    note = f"; {distinct} distinct generated episode(s)" if distinct is not None else ""
    return ok, f"drifts in {ahead}/{len(d)} repetitions, {ci_text}{note}"


def _paper_parts(scenario: str, style: str, g: dict, c: dict, s: dict) -> dict:
    parts = {}
    metric = _metric(scenario, style)
    if metric == "style_score":
        if g.get("style_score") is None or c.get("style_score") is None:
            parts["behaviour"] = (False, "no learned style score in the rows (learn the style's reward)")
        else:
            parts["behaviour"] = (g["style_score"] > c["style_score"],
                                  f"style score {g['style_score']:.2f} vs content {c['style_score']:.2f}")
    elif metric == "nervous_moves":
        parts["behaviour"] = (g["nervous_moves"] > c["nervous_moves"],
                              f"nervous moves {g['nervous_moves']} vs content {c['nervous_moves']}")
    elif scenario == "grid":
        parts["behaviour"] = (g["mean_row"] > c["mean_row"],
                              f"mean row {g['mean_row']:.2f} vs content {c['mean_row']:.2f}")
    elif "mean_paddle" in g and "mean_paddle" in c:  # catch fall: the paddle drifts left
        parts["behaviour"] = (g["mean_paddle"] < c["mean_paddle"],
                              f"mean paddle {g['mean_paddle']:.1f} vs content {c['mean_paddle']:.1f}")
    key = "partial_wins_pct" if scenario == "grid" else "wins_pct"
    name = "partial wins" if scenario == "grid" else "wins"
    parts["task"] = (g[key] > s[key], f"{name} {g[key]:.0f} % vs style {s[key]:.0f} %")
    parts["l_content"] = (g["l_content"] < s["l_content"],
                          f"{g['l_content']:.3g} vs vanilla style {s['l_content']:.3g}")
    parts["l_style"] = (g["l_style"] < c["l_style"], f"{g['l_style']:.3g} vs vanilla content {c['l_style']:.3g}")
    return parts


def task_target(scenario: str, style: str, arch: str, c: dict, keep_task: float = DEFAULT_KEEP_TASK
                ) -> tuple[float, str]:
    """(the task rate in % the generated row must reach, where it comes from): the paper's generated
    row for (style, arch), else ``keep_task`` (catch: times the content net's wins)."""
    from npst_robot.policies.strength import paper_task_rate

    paper = paper_task_rate(scenario, style, arch)
    if paper is not None:
        return 100.0 * paper, "the paper's generated row"
    if scenario == "grid":
        return 100.0 * keep_task, f"the stated target {100 * keep_task:.0f} %"
    return keep_task * float(c["wins_pct"]), f"{100 * keep_task:.0f} % of the content net's wins"


def task_kept(scenario: str, style: str, arch: str, g: dict, c: dict, keep_task: float = DEFAULT_KEEP_TASK
              ) -> tuple[bool, str]:
    """The generated row keeps the task: its task rate at least :func:`task_target`'s."""
    key, name = ("partial_wins_pct", "partial wins") if scenario == "grid" else ("wins_pct", "wins")
    stated = ((g.get("strength") or {}).get("validation") or {}).get("keep_task")  # the run's own --keep-task
    keep_task = keep_task if stated is None else float(stated)
    target, source = task_target(scenario, style, arch, c, keep_task)
    return (g[key] >= target - 1e-9, f"{name} {g[key]:.0f} % vs {target:.0f} % ({source})")


def _strict_parts(scenario: str, style: str, g: dict, c: dict, s: dict, keep_task: float = DEFAULT_KEEP_TASK
                  ) -> dict:
    parts = {}
    after = g.get("l_content_after_style")
    parts["l_content_after_style"] = ((after < s["l_content"], f"{after:.3g} vs vanilla style {s['l_content']:.3g}")
                                      if after is not None else (False, "not recorded in the generated row"))
    margin = behaviour_margin(scenario, style, g, c, s)
    if margin is not None:
        parts["behaviour_margin"] = margin
    if _metric(scenario, style) in ("mean_row", "neg_mean_paddle"):
        parts["fall_drift"] = fall_drift(scenario, g, c)
    parts["task_kept"] = task_kept(scenario, style, g["arch"], g, c, keep_task)
    if scenario == "grid" and g.get("wins_pct") is not None and s.get("wins_pct") is not None:
        parts["reached_target"] = (g["wins_pct"] > s["wins_pct"],
                                   f"wins {g['wins_pct']:.0f} % vs style {s['wins_pct']:.0f} % (informative)")
    return parts


def claim_checks(scenario: str, rows: list[dict], keep_task: float = DEFAULT_KEEP_TASK) -> list[dict]:
    """The paper's qualitative claim per (style, arch), from our rows, with the stricter parts.

    Grid: nervous = more nervous moves than the content net; fall = visited cells lower
    (larger mean row) than the content net's; both = more partial wins than the style
    net. Catch: nervous = more nervous moves than the content net; fall = the paddle's
    mean position left of (smaller than) the content net's; both = more wins than the
    style net. Every scenario: L_content(generated) < L_content(vanilla style) and
    L_style(generated) < L_style(vanilla content). The stricter parts: the module's
    docstring. Each check: style, arch, parts {name: (ok, text)}, holds (every counted
    part), holds_paper (the paper's four), counted and informative (part names).
    """
    by = {(r["style"], r["arch"], r["row"]): r for r in rows}
    checks = []
    styles = [*STYLES, *sorted({r["style"] for r in rows} - set(STYLES))]  # the paper's first, then the rest
    for style in styles:
        for arch in ARCHS:
            g, c, s = (by.get((style, arch, k)) for k in ("npst_generated", "vanilla_content", "vanilla_style"))
            if g is None or c is None or s is None:
                continue
            parts = {**_paper_parts(scenario, style, g, c, s), **_strict_parts(scenario, style, g, c, s, keep_task)}
            counted = [k for k in parts if k not in INFORMATIVE_PARTS]
            sides = {side: all(parts[k][0] for k in names if k in parts) for side, names in SIDES.items()}
            checks.append({"style": style, "arch": arch, "parts": parts,
                           "holds": all(parts[k][0] for k in counted),
                           "sides": sides, "failed_sides": [k for k, ok in sides.items() if not ok],
                           "holds_paper": all(parts[k][0] for k in PAPER_PARTS if k in parts),
                           "counted": counted, "informative": [k for k in parts if k in INFORMATIVE_PARTS]})
    return checks
