"""How a candidate strength is judged and picked (policies/strength.py searches; this decides).

Per episode: :func:`style_score` (how much of the style it shows) and :func:`task_done`
(whether it kept the task); per pair: :func:`paper_task_rate` (the paper's task rate for
the generated row). From a searched frontier (every candidate's validation task rate and
mean style score): :func:`pick` by one of :data:`CHOICES`, and :func:`decide`, the pick
with its reason in one sentence.
"""

from __future__ import annotations

#: How a value is picked from the candidates (see :func:`pick`).
CHOICES = ("most_style", "preset_first", "most_task", "margin")

#: margin: how far above the target a candidate's validation rate must be (capped at 100 %).
MARGIN = 0.1


def style_metric(scenario: str, style: str) -> str:
    """The style side of ``style``'s claims on ``scenario``: its registry entry's paper counter
    (nervous_moves, mean_row, neg_mean_paddle) or the learned score (``style_score``)."""
    from npst_robot.styles import get

    return get(style).metric(scenario)


def style_score(scenario: str, style: str, metrics: dict) -> float:
    """How much of the style one episode shows (larger: more), by :func:`style_metric`: nervous
    moves; the mean row (lower on the canvas); minus the mean paddle (further left); or the
    learned score, which ``metrics`` must then hold as ``style_score`` (policies/style_score.py)."""
    metric = style_metric(scenario, style)
    if metric == "neg_mean_paddle":
        return -float(metrics["mean_paddle"])
    if metric not in metrics:
        raise KeyError(f"{scenario}/{style}: the episode's metrics have no {metric!r}")
    return float(metrics[metric])


def task_done(scenario: str, metrics: dict) -> bool:
    """The task of one episode: grid, ending in the target's column (a partial win); catch, the catch."""
    return bool(metrics["partial_win"] if scenario == "grid" else metrics["win"])


def task_name(scenario: str) -> str:
    return "partial wins" if scenario == "grid" else "catches"


def paper_task_rate(scenario: str, style: str, arch: str) -> float | None:
    """The paper's task rate (0-1) of the generated row of (style, arch), or None where it has none."""
    from npst_robot.policies.eval.paper_results import PAPER_TABLES

    row = PAPER_TABLES.get((scenario, style), {}).get(("npst_generated", arch))
    if not row:
        return None
    value = row.get("partial_wins_pct" if scenario == "grid" else "wins_pct")
    return None if value is None else float(value) / 100.0


METRIC_TEXT = {"nervous_moves": "nervous moves per episode", "mean_row": "mean row",
               "neg_mean_paddle": "minus the mean paddle position",
               "style_score": "learned style score (demos 1, content demos 0)"}


def style_text(scenario: str, style: str) -> str:
    return METRIC_TEXT[style_metric(scenario, style)]


def pick(frontier: list[dict], choice: str = "most_style", preset_value: float | None = None,
         target: float | None = None) -> tuple[dict, list[dict]]:
    """(the chosen candidate, those that meet the target) by the rule ``choice``:

    - ``most_style``: the most style among those that meet the target (ties: the larger value);
    - ``preset_first``: the preset's own value where it meets the target, else the one that
      meets it nearest the preset's value (ties: the larger);
    - ``most_task``: the highest task rate, whether or not it meets the target (ties: the
      more style, then the larger value);
    - ``margin``: as most_style among those at least :data:`MARGIN` above ``target`` (capped at
      100 %), else as most_style.

    When none meets the target: the highest task rate (ties: the more style, then the smaller value).
    """
    if not frontier:
        raise ValueError("no candidate strengths to choose from")
    if choice not in CHOICES:
        raise ValueError(f"strength.choice must be one of {', '.join(CHOICES)}, got {choice!r}")
    passing = [f for f in frontier if f["meets_target"]]
    if choice == "most_task":
        return max(frontier, key=lambda f: (f["task_rate"], f["style_score"], f["value"])), passing
    if not passing:
        return max(frontier, key=lambda f: (f["task_rate"], f["style_score"], -f["value"])), passing
    if choice == "preset_first" and preset_value is not None:
        return min(passing, key=lambda f: (abs(f["value"] - preset_value), -f["value"])), passing
    if choice == "margin" and target is not None:
        strict = [f for f in passing if f["task_rate"] >= min(1.0, target + MARGIN) - 1e-9]
        if strict:
            return max(strict, key=lambda f: (f["style_score"], f["value"])), passing
    return max(passing, key=lambda f: (f["style_score"], f["value"])), passing


def decide(frontier: list[dict], config, knob: str, scenario: str, style: str, target: float,
           paper: float | None, content_score: float, episodes: int,
           preset_value: float | None) -> tuple[dict, list[dict], str]:
    """(the chosen candidate, those that meet the target, the reason in one sentence)."""
    best, passing = pick(frontier, config.choice, preset_value, target)
    what = task_name(scenario)
    target_text = (f"target {100 * target:.0f} %" + (f" (the paper's generated row: {100 * paper:.0f} %)"
                                                      if paper is not None and target == paper else ""))
    on = f"on {episodes} validation episodes ({100 * best['task_rate']:.0f} %)"
    if config.choice == "most_task":
        reason = (f"{knob} {best['value']:g}: the highest {what} of the {len(frontier)} candidates {on}, "
                  f"{target_text} {'met' if best['meets_target'] else 'not met'}")
    elif not passing:
        reason = (f"{knob} {best['value']:g}: no candidate reached {what} {target_text} on {episodes} "
                  f"validation episodes; the highest ({100 * best['task_rate']:.0f} %) was kept")
    elif config.choice == "preset_first" and preset_value is not None:
        how = ("the preset's value, which keeps" if best["value"] == preset_value else
               f"the nearest to the preset's {preset_value:g} of the {len(passing)} of {len(frontier)} "
               f"candidates that keep")
        reason = f"{knob} {best['value']:g}: {how} {what} >= {target_text} {on}"
    else:
        among = f"{len(passing)} of {len(frontier)} candidates that keep {what} >= {target_text}"
        if config.choice == "margin":
            strict = [f for f in passing if f["task_rate"] >= min(1.0, target + MARGIN) - 1e-9]
            if strict:
                among = (f"{len(strict)} of {len(frontier)} candidates {100 * MARGIN:.0f} points or more above "
                         f"{target_text} (capped at 100 %)")
        reason = (f"{knob} {best['value']:g}: the most style ({best['style_score']:.2f} {style_text(scenario, style)}, "
                  f"content net {content_score:.2f}) of the {among} {on}")
    return best, passing, reason
