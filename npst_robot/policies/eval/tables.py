"""The paper's results tables (DESIGN section 8): vanilla content, vanilla style, NPST generated.

For one scenario, style and architecture, three rows over ``repetitions``
episodes with seeds 0..N-1:

- vanilla_content: the content net C played greedily; L_style = ||w_C - w_S||.
- vanilla_style: the style net S played greedily; L_content = mean MSE(q_S, q_C)
  over the states S visits (C sees the same frames).
- npst_generated: one NPST run per seed (npst.py); L_content and L_style are the
  run's episode means.

Nervous moves are summed over the repetitions (the paper's figures are
cumulative); every other column is the mean. Columns the paper prints as "---"
(L_content of C against itself, L_style of S against itself, both 0) are None.

What the seeds change: in catch-ball the ball's start column; in grid-world
nothing (the start is fixed, greedy acting is deterministic and NPST draws no
random numbers), so the 10 grid repetitions are identical runs and the table
reports that honestly (``distinct_episodes``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from npst_robot.envs import make_env
from npst_robot.envs.metrics import episode_metrics
from npst_robot.policies.agent import QPolicy
from npst_robot.policies.npst import NPSTConfig, NPSTResult, npst_transfer
from npst_robot.policies.style_step import frozen_copy, params_of, weight_distance
from npst_robot.vocab import ARCHS, STYLES

ROWS = ("vanilla_content", "vanilla_style", "npst_generated")
ROW_KEYS = ("scenario", "style", "arch", "row", "l_content", "l_style", "nervous_moves", "average_steps",
            "wins_pct", "partial_wins_pct")


@dataclass
class ComboResult:
    """The three rows of one (scenario, style, arch) and what the figures need."""

    rows: list[dict]
    visits: dict = field(default_factory=dict)
    """row -> summed visited-cell counts (grid, 16x16) or paddle-position counts (catch)."""
    logs: list[dict] = field(default_factory=list)
    """The NPST per-step logs, one per repetition."""
    generated: NPSTResult | None = None
    """The first repetition's NPST result (its net is the checkpoint to keep)."""


@torch.no_grad()
def play_with_content_loss(net, content, arch: str, scenario: str, seed: int, env=None) -> dict:
    """One greedy episode of ``net``; also MSE(q_net, q_C) at each state it visits."""
    env = env or make_env(scenario)
    pn, pc = QPolicy(net, arch, scenario), QPolicy(content, arch, scenario)
    obs, _ = env.reset(seed=int(seed))
    pn.observe(obs)
    pc.observe(obs)
    states, losses, done = [env.unwrapped.state.to_array()], [], False
    while not done:
        q = pn.q_values()
        losses.append(float(np.mean((q - pc.q_values()) ** 2)))
        obs, _, term, trunc, _ = env.step(int(np.argmax(q)))
        pn.observe(obs)
        pc.observe(obs)
        states.append(env.unwrapped.state.to_array())
        done = term or trunc
    states = np.asarray(states)
    return {"states": states, "l_content": float(np.mean(losses)),
            "metrics": episode_metrics(scenario, states, env.unwrapped.config)}


def _visits(scenario: str, metrics: dict) -> np.ndarray:
    return metrics["visited_counts"] if scenario == "grid" else metrics["paddle_counts"]


def _aggregate(scenario: str, style: str, arch: str, row: str, per: list[dict], l_content, l_style) -> dict:
    grid = scenario == "grid"
    out = {"scenario": scenario, "style": style, "arch": arch, "row": row,
           "l_content": None if l_content is None else float(np.mean(l_content)),
           "l_style": None if l_style is None else float(np.mean(l_style)),
           "nervous_moves": int(np.sum([m["nervous_moves"] for m in per])),
           "average_steps": float(np.mean([m["steps"] for m in per])) if grid else None,
           "wins_pct": 100.0 * float(np.mean([m["win"] for m in per])),
           "partial_wins_pct": 100.0 * float(np.mean([m["partial_win"] for m in per])) if grid else None,
           "repetitions": len(per)}
    if grid:
        out["mean_row"] = float(np.mean([m["mean_row"] for m in per]))
    else:
        out["mean_paddle"] = float(np.mean([m["mean_paddle"] for m in per]))
    return out


def evaluate_combo(content, style_net, arch: str, scenario: str, style: str, config: NPSTConfig | None = None,
                   repetitions: int = 10, seeds=None, progress=None) -> ComboResult:
    """The three rows for one (scenario, style, arch) from the content and style nets."""
    seeds = list(range(repetitions)) if seeds is None else [int(s) for s in seeds]
    env = make_env(scenario)
    w_s = frozen_copy(style_net)
    result = ComboResult(rows=[])
    # vanilla content and vanilla style
    for row, net in (("vanilla_content", content), ("vanilla_style", style_net)):
        eps = [play_with_content_loss(net, content, arch, scenario, s, env) for s in seeds]
        per = [e["metrics"] for e in eps]
        if row == "vanilla_content":
            l_c, l_s = None, [weight_distance(params_of(content), w_s)]
        else:
            l_c, l_s = [e["l_content"] for e in eps], None
        result.rows.append(_aggregate(scenario, style, arch, row, per, l_c, l_s))
        result.visits[row] = np.sum([_visits(scenario, m) for m in per], axis=0)
        if progress:
            progress(row)
    # NPST generated
    runs = []
    for s in seeds:
        runs.append(npst_transfer(content, style_net, arch, scenario, config, seed=s, env=env))
        if progress:
            progress("npst_generated")
    per = [r.metrics for r in runs]
    row = _aggregate(scenario, style, arch, "npst_generated", per,
                     [r.summary["l_content"] for r in runs], [r.summary["l_style"] for r in runs])
    row["distinct_episodes"] = len({r.states.tobytes() for r in runs})
    row["npst_wall_s_mean"] = float(np.mean([r.summary["wall_s"] for r in runs]))
    result.rows.append(row)
    result.visits["npst_generated"] = np.sum([_visits(scenario, m) for m in per], axis=0)
    result.logs = [r.log for r in runs]
    result.generated = runs[0]
    return result


# ---------------------------------------------------------------- layout

LABELS = {"vanilla_content": "Vanilla Content", "vanilla_style": "Vanilla {Style} Style",
          "npst_generated": "NPST {Style} Generated"}
ARCH_ORDER = ARCHS
STYLE_ORDER = STYLES


def row_label(row: dict) -> str:
    return f"{LABELS[row['row']].format(Style=row['style'].capitalize())} {row['arch'].upper()}"


def table_columns(scenario: str) -> list[tuple[str, str]]:
    cols = [("l_content", "L_content"), ("l_style", "L_style"), ("nervous_moves", "Nervous Moves")]
    if scenario == "grid":
        cols.append(("average_steps", "Average Steps"))
    cols.append(("wins_pct", "Wins (%)"))
    if scenario == "grid":
        cols.append(("partial_wins_pct", "Partial Wins (%)"))
    return cols


def ordered(rows: list[dict]) -> list[dict]:
    """The paper's order: content rows, then style rows, then generated rows, each DQN/SQN/DRQN."""
    key = lambda r: (r["scenario"], STYLE_ORDER.index(r["style"]) if r["style"] in STYLE_ORDER else 9,
                     ROWS.index(r["row"]), ARCH_ORDER.index(r["arch"]) if r["arch"] in ARCH_ORDER else 9)
    return sorted(rows, key=key)


def _cell(v, key: str) -> str:
    if v is None:
        return "---"
    if key in ("nervous_moves",):
        return str(int(v))
    if key in ("wins_pct", "partial_wins_pct", "average_steps"):
        return f"{v:.0f}" if float(v).is_integer() else f"{v:.1f}"
    return f"{v:.2f}" if abs(v) >= 0.01 or v == 0 else f"{v:.2e}"


def markdown_table(rows: list[dict], scenario: str, paper: dict | None = None) -> str:
    """One scenario/style table laid out like the paper's; with ``paper``, each cell reads "ours (paper)"."""
    cols = table_columns(scenario)
    lines = ["| Actions | " + " | ".join(h for _, h in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for r in ordered(rows):
        ref = paper.get((r["row"], r["arch"])) if paper else None
        cells = []
        for key, _ in cols:
            c = _cell(r.get(key), key)
            if ref is not None:
                c += f" ({_cell(ref.get(key), key)})"
            cells.append(c)
        lines.append(f"| {row_label(r)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def csv_table(rows: list[dict]) -> str:
    lines = [",".join(ROW_KEYS + ("label",))]
    for r in ordered(rows):
        vals = ["" if r.get(k) is None else (f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k]))
                for k in ROW_KEYS]
        lines.append(",".join(vals + [row_label(r)]))
    return "\n".join(lines) + "\n"


def json_rows(rows: list[dict]) -> list[dict]:
    """The rows with exactly the DESIGN section 11 keys (plus extras after them)."""
    return [{**{k: r.get(k) for k in ROW_KEYS}, **{k: v for k, v in r.items() if k not in ROW_KEYS}}
            for r in ordered(rows)]
