"""The paper's results tables (docs/architecture.md, "The paper's parts"): vanilla content, vanilla style, NPST generated.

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

Variation (:class:`EvaluationConfig`, ``[evaluation]`` in a preset; off by
default): ``epsilon`` > 0 acts epsilon-greedily in all three rows (the paper's
final epsilon: grid 0.01, catch 1e-5), ``random_start`` starts each grid
repetition at a random cell of the left edge; both draw from generators seeded
by the repetition's seed, the same for the three rows, so runs are reproducible
and the rows are paired by seed. Every row also carries the per-repetition
values (``<col>_reps``) and 95 % intervals of its mean columns (``<col>_ci95``,
(lo, hi); nervous moves: of the sum).
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from npst_robot.envs import make_env
from npst_robot.envs.metrics import episode_metrics, mean_ci95
from npst_robot.policies.agent import QPolicy, acting_rng, check_epsilon
from npst_robot.policies.npst import NPSTConfig, NPSTResult, npst_transfer
from npst_robot.policies.presets import Preset, check, load_scenario_section
from npst_robot.policies.style_step import frozen_copy, params_of, weight_distance
from npst_robot.vocab import ARCHS, STYLES

ROWS = ("vanilla_content", "vanilla_style", "npst_generated")
ROW_KEYS = ("scenario", "style", "arch", "row", "l_content", "l_style", "nervous_moves", "average_steps",
            "wins_pct", "partial_wins_pct")


PAPER_FINAL_EPSILON = {"grid": 0.01, "catch": 1e-5}
"""The paper's final epsilon of Q-learning (its hyperparameter tables): the variation to try first."""


@dataclass(frozen=True)
class EvaluationConfig:
    """How the table rows act ([evaluation], [evaluation.<scenario>] in a preset; both optional).

    The defaults are deterministic (greedy acting, the env's own start): the rows and
    shipped tables of docs/npst.md.
    """

    epsilon: float = 0.0
    """Epsilon-greedy acting in all three rows (0: greedy). The paper's final epsilon: grid 0.01, catch 1e-5."""
    random_start: bool = False
    """Grid: start each repetition at a random row of the left edge (column 0), drawn from its seed."""

    def __post_init__(self) -> None:
        check(isinstance(self.epsilon, (int, float)) and not isinstance(self.epsilon, bool)
              and 0.0 <= self.epsilon <= 1.0, "evaluation.epsilon", f"must be in [0, 1], got {self.epsilon!r}")
        check(isinstance(self.random_start, bool), "evaluation.random_start",
              f"must be true or false, got {self.random_start!r}")

    @property
    def varied(self) -> bool:
        return self.epsilon > 0 or self.random_start

    @classmethod
    def from_preset(cls, preset: Preset | dict | str = "fast", scenario: str | None = None,
                    **overrides) -> "EvaluationConfig":
        """[evaluation], then [evaluation.<scenario>], then ``overrides`` (None ignored); absent tables: defaults."""
        return load_scenario_section(cls, preset, "evaluation", scenario, **overrides)

    def to_dict(self) -> dict:
        return asdict(self)


def start_cells(scenario: str, seeds, evaluation: EvaluationConfig, size: int = 16) -> list:
    """Per seed, the grid start cell (row, 0) under ``random_start``, else None (the env's own start)."""
    if not evaluation.random_start:
        return [None for _ in seeds]
    if scenario != "grid":
        raise ValueError(f"evaluation.random_start applies to grid only (catch's ball column already "
                         f"comes from the seed), got scenario {scenario!r}")
    return [(int(np.random.default_rng([int(s), 0x57A]).integers(size)), 0) for s in seeds]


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
def play_with_content_loss(net, content, arch: str, scenario: str, seed: int, env=None, epsilon: float = 0.0,
                           start=None) -> dict:
    """One greedy (``epsilon`` > 0: epsilon-greedy, ``acting_rng(seed)``) episode of ``net``;
    also MSE(q_net, q_C) at each state it visits. ``start``: a grid start cell."""
    check_epsilon(epsilon)
    env = env or make_env(scenario)
    rng = acting_rng(seed) if epsilon > 0 else None
    pn, pc = QPolicy(net, arch, scenario), QPolicy(content, arch, scenario)
    obs, _ = env.reset(seed=int(seed), options=None if start is None else {"start": tuple(start)})
    pn.observe(obs)
    pc.observe(obs)
    states, losses, done, explored = [env.unwrapped.state.to_array()], [], False, 0
    while not done:
        q = pn.q_values()
        losses.append(float(np.mean((q - pc.q_values()) ** 2)))
        action = int(np.argmax(q))
        if rng is not None and rng.random() < epsilon:
            action, explored = int(rng.integers(len(q))), explored + 1
        obs, _, term, trunc, _ = env.step(action)
        pn.observe(obs)
        pc.observe(obs)
        states.append(env.unwrapped.state.to_array())
        done = term or trunc
    states = np.asarray(states)
    return {"states": states, "l_content": float(np.mean(losses)), "random_actions": explored,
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


def _spread(row: dict, per: list[dict], episodes: list, l_content, l_style, l_after=None) -> dict:
    """The per-repetition values (``<col>_reps``) and 95 % intervals (``<col>_ci95``) of one row.

    Nervous moves are the table's sum over repetitions, so their interval is n times the
    per-episode mean's; percentages are intervals of the mean of 0/100 values.
    """
    grid = row["scenario"] == "grid"
    reps = {"nervous_moves": [int(m["nervous_moves"]) for m in per],
            "wins_pct": [100.0 * bool(m["win"]) for m in per]}
    if grid:
        reps.update(average_steps=[float(m["steps"]) for m in per], mean_row=[float(m["mean_row"]) for m in per],
                    partial_wins_pct=[100.0 * bool(m["partial_win"]) for m in per])
    else:
        reps["mean_paddle"] = [float(m["mean_paddle"]) for m in per]
    for key, values in (("l_content", l_content), ("l_style", l_style), ("l_content_after_style", l_after)):
        if values is not None and len(values) == len(per):
            reps[key] = [float(v) for v in values]
    out = {f"{k}_reps": v for k, v in reps.items()}
    for key, values in reps.items():
        ci = mean_ci95(values)
        if ci is not None and key == "nervous_moves":
            ci = (ci[0] * len(values), ci[1] * len(values))
        out[f"{key}_ci95"] = ci
    out["distinct_episodes"] = len({np.asarray(e).tobytes() for e in episodes})
    return out


def _add_score(row: dict, scorer, episodes: list) -> None:
    """The row's learned style score (policies/style_score.py): its mean over the episodes and each one's."""
    if scorer is None:
        return
    reps = [float(scorer.score(e)) for e in episodes]
    row["style_score"] = float(np.mean(reps))
    row["style_score_reps"] = reps
    row["style_score_ci95"] = mean_ci95(reps)


def _vanilla_rows(content, style_net, arch: str, scenario: str, style: str, seeds: list, starts: list,
                  evaluation: "EvaluationConfig", env, result: "ComboResult", progress, scorer=None) -> None:
    w_s = frozen_copy(style_net)
    for row, net in (("vanilla_content", content), ("vanilla_style", style_net)):
        eps = [play_with_content_loss(net, content, arch, scenario, s, env, evaluation.epsilon, st)
               for s, st in zip(seeds, starts)]
        per = [e["metrics"] for e in eps]
        if row == "vanilla_content":
            l_c, l_s = None, [weight_distance(params_of(content), w_s)]
        else:
            l_c, l_s = [e["l_content"] for e in eps], None
        out = _aggregate(scenario, style, arch, row, per, l_c, l_s)
        out.update(_spread(out, per, [e["states"] for e in eps], l_c, l_s))
        _add_score(out, scorer, [e["states"] for e in eps])
        out.update(random_actions=int(sum(e["random_actions"] for e in eps)), evaluation=evaluation.to_dict())
        result.rows.append(out)
        result.visits[row] = np.sum([_visits(scenario, m) for m in per], axis=0)
        if progress:
            progress(row)


def evaluate_combo(content, style_net, arch: str, scenario: str, style: str, config: NPSTConfig | None = None,
                   repetitions: int = 10, seeds=None, progress=None,
                   evaluation: EvaluationConfig | None = None, device: torch.device | str = "cpu",
                   scorer=None) -> ComboResult:
    """The three rows for one (scenario, style, arch) from the content and style nets.

    ``evaluation`` (default: deterministic) sets the variation of all three rows;
    ``device``: where the nets compute (copies are moved there; the inputs stay put);
    ``scorer``: the style's learned score (a StyleScorer), kept in every row as ``style_score``.
    """
    evaluation = evaluation or EvaluationConfig()
    device = torch.device(device)
    if device.type != "cpu":
        content, style_net = copy.deepcopy(content).to(device), copy.deepcopy(style_net).to(device)
    seeds = list(range(repetitions)) if seeds is None else [int(s) for s in seeds]
    env = make_env(scenario)
    starts = start_cells(scenario, seeds, evaluation, env.unwrapped.config.size if scenario == "grid" else 16)
    result = ComboResult(rows=[])
    _vanilla_rows(content, style_net, arch, scenario, style, seeds, starts, evaluation, env, result, progress,
                  scorer)
    runs = []
    for s, st in zip(seeds, starts):
        runs.append(npst_transfer(content, style_net, arch, scenario, config, seed=s, env=env,
                                  epsilon=evaluation.epsilon, start=st, device=device))
        if progress:
            progress("npst_generated")
    per = [r.metrics for r in runs]
    l_c, l_s = [r.summary["l_content"] for r in runs], [r.summary["l_style"] for r in runs]
    l_after = [r.summary["l_content_after_style"] for r in runs]
    row = _aggregate(scenario, style, arch, "npst_generated", per, l_c, l_s)
    row["distinct_episodes"] = len({r.states.tobytes() for r in runs})
    row["npst_wall_s_mean"] = float(np.mean([r.summary["wall_s"] for r in runs]))
    row["l_content_after_style"] = float(np.mean(l_after))
    row.update(_spread(row, per, [r.states for r in runs], l_c, l_s, l_after))
    _add_score(row, scorer, [r.states for r in runs])
    row.update(random_actions=int(sum(r.summary["random_actions"] for r in runs)), evaluation=evaluation.to_dict())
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


def table_columns(scenario: str, rows: list[dict] | None = None) -> list[tuple[str, str]]:
    """The paper's columns, and the learned style score where ``rows`` have it."""
    cols = [("l_content", "L_content"), ("l_style", "L_style"), ("nervous_moves", "Nervous Moves")]
    if scenario == "grid":
        cols.append(("average_steps", "Average Steps"))
    cols.append(("wins_pct", "Wins (%)"))
    if scenario == "grid":
        cols.append(("partial_wins_pct", "Partial Wins (%)"))
    if rows and any(r.get("style_score") is not None for r in rows):
        cols.append(("style_score", "Style Score"))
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


def varied_rows(rows: list[dict]) -> bool:
    """Whether any row was measured with variation (its ``evaluation`` has epsilon > 0 or random starts)."""
    return any((r.get("evaluation") or {}).get("epsilon", 0) > 0 or (r.get("evaluation") or {}).get("random_start")
               for r in rows)


def _with_ci(text: str, row: dict, key: str) -> str:
    """``text`` followed by "± half-width" of the row's ``<key>_ci95`` where it has a width."""
    ci = row.get(f"{key}_ci95")
    if not ci or ci[1] - ci[0] <= 0:
        return text
    half = (ci[1] - ci[0]) / 2
    return f"{text} ± {half:.1f}" if key in ("nervous_moves", "wins_pct", "partial_wins_pct") else f"{text} ± {half:.2f}"


def markdown_table(rows: list[dict], scenario: str, paper: dict | None = None, ci: bool = False) -> str:
    """One scenario/style table laid out like the paper's; with ``paper``, each cell reads "ours (paper)";
    with ``ci``, our cells read "mean ± half-width of the 95 % interval" where the repetitions differ."""
    cols = table_columns(scenario, rows)
    lines = ["| Actions | " + " | ".join(h for _, h in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for r in ordered(rows):
        ref = paper.get((r["row"], r["arch"])) if paper else None
        cells = []
        for key, _ in cols:
            c = _cell(r.get(key), key)
            if ci:
                c = _with_ci(c, r, key)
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
    """The rows with exactly the keys of docs/architecture.md, "Machine-readable output" (plus extras after them)."""
    return [{**{k: r.get(k) for k in ROW_KEYS}, **{k: v for k, v in r.items() if k not in ROW_KEYS}}
            for r in ordered(rows)]
