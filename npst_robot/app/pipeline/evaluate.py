"""Evaluation and transfer without argument parsing: what ``npst-robot evaluate`` and ``transfer`` do.

- :func:`load_pair`: the content and style nets of one (scenario, style, arch), checked.
- :func:`transfer_and_save`: one NPST run, its generated net (model.json) and plots.
- :func:`evaluate_vanilla`: greedy episodes of each trained net against its behaviour bar.
- :func:`npst_configs`, :func:`load_pairs`, :func:`run_combos`, :func:`write_evaluation`:
  the paper's three rows per (style, arch), their tables, rows.json and figures
  (also used by ``npst-robot reproduce``).
"""

from __future__ import annotations

import json
from pathlib import Path

from npst_robot.app.pipeline.train import config_name
from npst_robot.paths import display_path
from npst_robot.vocab import ARCHS, BEHAVIOURS


def load_pair(scenario: str, style: str, arch: str, content_path=None, style_path=None, shipped=False):
    """(content checkpoint, style checkpoint), both checked.

    Raises FileNotFoundError (no model), CheckpointError or NPSTError (both ValueErrors).
    """
    from npst_robot.policies import artifacts
    from npst_robot.policies.checkpoints import load_checkpoint
    from npst_robot.policies.npst import check_pair

    paths = []
    for behaviour, given in (("content", content_path), (style, style_path)):
        path = given or artifacts.find_model(scenario, behaviour, arch, prefer_shipped=shipped)
        if path is None:
            raise FileNotFoundError(artifacts.missing_model_message(scenario, behaviour, arch, shipped))
        paths.append(path)
    c = load_checkpoint(paths[0], arch=arch, scenario=scenario, behaviour="content")
    s = load_checkpoint(paths[1], arch=arch, scenario=scenario, behaviour=style)
    check_pair(c.meta, s.meta)
    return c, s


def transfer_meta(scenario: str, style: str, arch: str, preset, seed: int, config, summary: dict, c, s,
                  strength=None):
    """The CheckpointMeta (model.json) of a net NPST generated from content ``c`` and style ``s``
    (``strength``: the StrengthChoice the config uses, kept with its reason)."""
    from npst_robot.policies.checkpoints import CheckpointMeta

    npst = {"config": config.to_dict(), "summary": summary,
            **({} if strength is None else {"strength": strength.summary()}),
            "content_model": {"path": display_path(c.path), "sha256": c.meta.get("weights_sha256")},
            "style_model": {"path": display_path(s.path), "sha256": s.meta.get("weights_sha256")}}
    return CheckpointMeta(arch=arch, scenario=scenario, behaviour=f"npst-{style}", obs_shape=c.meta["obs_shape"],
                          n_actions=c.meta["n_actions"], preset=config_name(preset), seed=seed, npst=npst)


def transfer_and_save(scenario: str, style: str, arch: str, config, c, s, out: Path, preset="fast", seed: int = 0,
                      overwrite: bool = False, progress=None, epsilon: float = 0.0, start=None, device="cpu",
                      strength=None):
    """One NPST run from checkpoints ``c`` and ``s``; writes model.safetensors/.json, log.csv, losses.png, qvalues.png.

    ``epsilon`` > 0 acts epsilon-greedily, ``start`` is a grid start cell (npst_transfer).
    Returns (model path, NPSTResult, CheckpointMeta); raises NPSTError (ValueError for a bad
    epsilon or start), and CheckpointError when the generated net cannot be saved (nothing
    else is written then).
    """
    from npst_robot.io import atomic_write_bytes
    from npst_robot.policies.checkpoints import save_checkpoint
    from npst_robot.policies.eval.figures import loss_figure, q_bars_figure
    from npst_robot.policies.npst import log_csv, npst_transfer

    from npst_robot.io import write_or_rescue

    res = npst_transfer(c.net, s.net, arch, scenario, config, seed=seed, progress=progress, epsilon=epsilon,
                        start=start, device=device)
    summary = {k: v for k, v in res.summary.items() if k != "config"}
    meta = transfer_meta(scenario, style, arch, preset, seed, config, summary, c, s, strength)

    def write(folder: Path) -> Path:
        path = save_checkpoint(res.net, folder / "model", meta, overwrite=overwrite)
        atomic_write_bytes(folder / "log.csv", log_csv(res.log).encode(), overwrite=True)
        title = f"{scenario}/{style}/{arch} ({meta.preset}, seed {seed})"
        loss_figure(res.log, folder / "losses.png", title=f"NPST losses, {title}")
        q_bars_figure(res.log, folder / "qvalues.png",
                      title=f"Q-values, content (red) vs generated (blue), {title}", scenario=scenario)
        return path

    # an unwritable --out never loses the generated net: it goes to runs/rescued/ and the error says so
    path = write_or_rescue(write, out, f"transfer-{scenario}-{style}-{arch}")
    return path, res, meta


def evaluate_vanilla(scenario: str, behaviours=None, archs=None, seeds: int | None = None, shipped: bool = False,
                     device="cpu"):
    """Greedy episodes (seeds 0..N-1, default 10) of each trained net, checked against its behaviour bar.

    Returns (rows, any bar failed, ["<behaviour>-<arch>" without a model]); raises CheckpointError.
    The grid fall bar compares with the content net of the same arch when it is among
    those evaluated (content comes first), else with 0 % (policies/eval/evaluate.fall_corner_rule).
    """
    from npst_robot.policies import artifacts
    from npst_robot.policies.checkpoints import load_checkpoint
    from npst_robot.policies.eval.evaluate import bar_check, evaluate_net

    rows, failed, missing, content = [], False, [], {}
    for behaviour in behaviours or BEHAVIOURS:
        for arch in archs or ARCHS:
            chosen = artifacts.resolve_model(scenario, behaviour, arch, prefer_shipped=shipped)
            if chosen is None:
                missing.append(f"{behaviour}-{arch}")
                continue
            path = chosen.path
            ckpt = load_checkpoint(path, arch=arch, scenario=scenario, behaviour=behaviour)
            res = evaluate_net(ckpt.net.to(device), arch, scenario, range(10 if seeds is None else seeds))
            if behaviour == "content":
                content[arch] = res
            check = bar_check(scenario, behaviour, res, content=content.get(arch))
            row = {"scenario": scenario, "behaviour": behaviour, "arch": arch,
                   "row": f"vanilla_{behaviour}", "model": display_path(path), "origin": chosen.origin,
                   "status": chosen.status,
                   **{k: v for k, v in res.items() if not hasattr(v, "shape")}}
            if check is not None:
                row["bar"] = check
                failed |= not check["passed"]
            rows.append(row)
    return rows, failed, missing


def npst_configs(preset, scenario: str, styles, archs) -> dict:
    """{(style, arch): NPSTConfig}: per style and arch, [npst.<scenario>.<style>(.<arch>)] overrides; ValueError."""
    from npst_robot.policies.npst import NPSTConfig

    return {(style, arch): NPSTConfig.from_preset(preset, scenario, style=style, arch=arch)
            for style in styles for arch in archs}


def evaluation_config(preset, scenario: str, epsilon: float | None = None, random_start: bool | None = None):
    """The EvaluationConfig: [evaluation], [evaluation.<scenario>], then the flags (None: the preset's); ValueError."""
    from npst_robot.policies.eval.tables import EvaluationConfig, start_cells

    config = EvaluationConfig.from_preset(preset, scenario, epsilon=epsilon, random_start=random_start)
    start_cells(scenario, [0], config)  # random_start on catch: refused here, before any work
    return config


def choose_strengths(scenario: str, pairs: dict, configs: dict, preset, keep_task: float | None = None,
                     strength: float | None = None, device="cpu", progress=None) -> dict:
    """{(style, arch): StrengthChoice} for each pair of checkpoints (policies/strength.py), and ``configs``
    updated in place to use them. ``progress(pair, done, total, value)`` while a pair is searched
    (pairs whose choice is stored already report nothing). ValueError: --strength on an objective without one."""
    from npst_robot.policies.strength import resolve_strength

    choices = {}
    for (style, arch), (c, s) in pairs.items():
        tick = None if progress is None else (lambda d, t, v, _k=(style, arch): progress(_k, d, t, v))
        choice = resolve_strength(c, s, arch, scenario, style, configs[(style, arch)], preset, keep_task=keep_task,
                                  strength=strength, device=device, progress=tick)
        configs[(style, arch)] = choice.apply(configs[(style, arch)])
        choices[(style, arch)] = choice
    return choices


def load_pairs(scenario: str, styles, archs, shipped: bool = False) -> dict:
    """{(style, arch): (content, style) checkpoints}, every one loaded first (see :func:`load_pair`)."""
    return {(style, arch): load_pair(scenario, style, arch, shipped=shipped) for style in styles for arch in archs}


def combo_ticks(repetitions: int) -> dict:
    """Progress units per finished row of :func:`run_combos` (episodes for the vanilla rows, 1 for NPST)."""
    return {"vanilla_content": repetitions, "vanilla_style": repetitions, "npst_generated": 1}


def run_combos(scenario: str, pairs: dict, configs: dict, repetitions: int, on_row=None, evaluation=None,
               device="cpu", strengths: dict | None = None) -> dict:
    """{(style, arch): ComboResult}: the three rows of each pair; ``on_row(row name)`` after each row;
    ``evaluation``: an EvaluationConfig (None: deterministic); ``device``: where the nets compute;
    ``strengths``: {(style, arch): StrengthChoice} the configs use, kept in the generated rows."""
    from npst_robot.policies.eval.tables import evaluate_combo
    from npst_robot.policies.style_score import scorer_if_learned

    results, scorers = {}, {}
    for (style, arch), (c, s) in pairs.items():
        if style not in scorers:  # the learned score in every row, where the style has a learned reward
            scorers[style] = scorer_if_learned(scenario, style)
        res = evaluate_combo(c.net, s.net, arch, scenario, style, configs[(style, arch)],
                             repetitions=repetitions, progress=on_row, evaluation=evaluation, device=device,
                             scorer=scorers[style])
        if strengths and (style, arch) in strengths:
            mark_strength(res.rows, strengths[(style, arch)])
        results[(style, arch)] = res
    return results


def mark_strength(rows: list[dict], choice) -> None:
    """Keep the strength ``choice`` (a StrengthChoice) in the generated row of ``rows``: what it was and why."""
    for row in rows:
        if row["row"] == "npst_generated":
            row["strength"] = choice.to_dict()


def write_results(scenario: str, results: dict, out: Path, styles, archs) -> tuple[list[dict], list[str]]:
    """(rows, Markdown sections): :func:`write_evaluation` of :func:`run_combos`' results."""
    rows = [r for res in results.values() for r in res.rows]
    texts = write_evaluation(scenario, rows, {k: r.visits for k, r in results.items()},
                             {k: r.logs[0] for k, r in results.items()}, out, styles, archs)
    return rows, texts


def write_evaluation(scenario: str, rows: list[dict], visits: dict, logs: dict, out: Path, styles, archs) -> list[str]:
    """Write the evaluation's tables (Markdown, vs the paper, CSV), rows.json and figures to ``out``.

    ``visits`` and ``logs`` are keyed by (style, arch): the summed visit counts per row
    and one NPST run's per-step log; combinations without an entry are left out (their
    rows are missing). Returns the Markdown sections of "our" tables. Used by
    ``npst-robot evaluate`` and ``npst-robot reproduce``.
    """
    from npst_robot.io import atomic_write_bytes
    from npst_robot.policies.eval.tables import json_rows

    out = Path(out)
    texts = []
    for style in styles:
        srows = [r for r in rows if r["style"] == style]
        if srows:
            texts.append(_write_style(scenario, style, srows, visits, logs, out, archs))
    atomic_write_bytes(out / "rows.json", (json.dumps(json_rows(rows), indent=2) + "\n").encode(), overwrite=True)
    choices = {(r["style"], r["arch"]): r["strength"] for r in rows
               if r["row"] == "npst_generated" and (r.get("strength") or {}).get("frontier")}
    if choices:
        from npst_robot.policies.eval.figures import frontier_figure

        frontier_figure(scenario, choices, out / "strength_frontier.png")
    return texts


def _write_style(scenario: str, style: str, srows: list[dict], visits: dict, logs: dict, out: Path, archs) -> str:
    """One style's tables and figures; returns its Markdown section."""
    from npst_robot.io import atomic_write_bytes
    from npst_robot.policies.eval.figures import behaviour_figure, loss_figure, q_bars_figure
    from npst_robot.policies.eval.paper_results import PAPER_TABLES
    from npst_robot.policies.eval.tables import csv_table, markdown_table, varied_rows

    paper = PAPER_TABLES.get((scenario, style))
    md = markdown_table(srows, scenario, ci=varied_rows(srows))  # "± half-width" only where rows vary
    atomic_write_bytes(out / f"table_{style}.md", (md + "\n").encode(), overwrite=True)
    atomic_write_bytes(out / f"table_{style}_vs_paper.md",
                       (markdown_table(srows, scenario, paper) + "\n").encode(), overwrite=True)
    atomic_write_bytes(out / f"table_{style}.csv", csv_table(srows).encode(), overwrite=True)
    present = [a for a in archs if (style, a) in visits]
    behaviour_figure(scenario, style, {a: visits[(style, a)] for a in present},
                     out / f"{'heatmap' if scenario == 'grid' else 'paddle'}_{style}.png", archs=present)
    for arch in present:
        log = logs[(style, arch)]
        tag = f"{scenario}/{style}/{arch}"
        q_bars_figure(log, out / f"qvalues_{style}_{arch}.png", title=f"Q-values C (red) vs G (blue), {tag}",
                      scenario=scenario)
        loss_figure(log, out / f"losses_{style}_{arch}.png", title=f"NPST losses, {tag}")
    return f"### {scenario}, {style} style (ours)\n\n{md}\n"
