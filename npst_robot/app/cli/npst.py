"""``npst-robot transfer`` (one NPST run) and the NPST tables of ``npst-robot evaluate``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from npst_robot.app.output import emit_json, info, progress
from npst_robot.vocab import ARCHS, SCENARIOS, STYLES



def register(sub) -> None:
    p = sub.add_parser(
        "transfer", help="NPST: generate a policy doing the content in a style",
        description="Run Neural Policy Style Transfer (the paper's Algorithm 1) for one episode: G starts as "
                    "the style net S; each step G acts greedily, takes a content step toward the content net "
                    "C's Q-values and a style step toward S's weights. Writes the generated net "
                    "(model.safetensors + model.json), the per-step log (log.csv), the loss curves "
                    "(losses.png) and Q-value bars (qvalues.png) to --out "
                    "(default runs/transfer/<scenario>-<style>-<arch>-seed<N>/). The nets come from "
                    "--content/--style-model, else runs/train/, else the shipped models/.")
    p.add_argument("--scenario", choices=SCENARIOS, required=True)
    p.add_argument("--style", choices=STYLES, required=True)
    p.add_argument("--arch", choices=ARCHS, required=True)
    p.add_argument("--preset", default="fast", help="fast (default), paper, paper-literal, or a .toml path")
    p.add_argument("--seed", type=int, default=0, help="env seed (catch: the ball; grid: no effect)")
    p.add_argument("--content", type=Path, help="content model.safetensors")
    p.add_argument("--style-model", type=Path, help="style model.safetensors")
    p.add_argument("--shipped", action="store_true", help="use models/ even where runs/train/ has a model")
    p.add_argument("--out", type=Path, help="output directory")
    p.add_argument("--overwrite", action="store_true", help="replace an existing generated model in --out")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=cmd_transfer)


def add_evaluate_arguments(e) -> None:
    """The NPST options of ``npst-robot evaluate`` (cli_learn registers the command)."""
    e.add_argument("--style", choices=STYLES, action="append", help="styles (repeatable; default both)")
    e.add_argument("--repetitions", type=int, default=10, help="NPST runs and episodes per row, seeds 0..N-1")
    e.add_argument("--preset", default="fast", help="NPST preset: fast (default), paper, paper-literal, .toml")
    e.add_argument("--out", type=Path, help="directory for tables and figures (default runs/evaluate/<scenario>/)")


class UsageError(Exception):
    pass


def load_pair(scenario: str, style: str, arch: str, content_path=None, style_path=None, shipped=False):
    """(content checkpoint, style checkpoint), both checked; raises CheckpointError / UsageError."""
    from npst_robot.policies.checkpoints import load_checkpoint
    from npst_robot.policies.npst import check_pair
    from npst_robot.policies.artifacts import find_model

    paths = []
    for behaviour, given in (("content", content_path), (style, style_path)):
        path = given or find_model(scenario, behaviour, arch, prefer_shipped=shipped)
        if path is None:
            raise FileNotFoundError(f"no trained {scenario}/{behaviour}/{arch} model; train it with "
                                    f"`npst-robot train --scenario {scenario} --behaviour {behaviour} --arch {arch}`")
        paths.append(path)
    c = load_checkpoint(paths[0], arch=arch, scenario=scenario, behaviour="content")
    s = load_checkpoint(paths[1], arch=arch, scenario=scenario, behaviour=style)
    check_pair(c.meta, s.meta)
    return c, s


def _display(p) -> str:
    from npst_robot.app.cli.train import _display as d

    return d(Path(p))


def cmd_transfer(args) -> int:
    import torch

    from npst_robot.policies.checkpoints import CheckpointError, save_checkpoint
    from npst_robot.policies.eval.figures import loss_figure, q_bars_figure
    from npst_robot.policies.npst import NPSTConfig, NPSTError, log_csv, npst_transfer
    from npst_robot.io import atomic_write_bytes
    from npst_robot.paths import project_root

    torch.set_num_threads(1)
    out = args.out or project_root() / "runs" / "transfer" / f"{args.scenario}-{args.style}-{args.arch}-seed{args.seed}"
    if (out / "model.safetensors").exists() and not args.overwrite:
        info(f"error: {out / 'model.safetensors'} exists; pass --overwrite to replace it")
        return 1
    try:
        config = NPSTConfig.from_preset(args.preset, args.scenario, style=args.style, arch=args.arch)
        c, s = load_pair(args.scenario, args.style, args.arch, args.content, args.style_model, args.shipped)
    except (ValueError, FileNotFoundError) as exc:  # CheckpointError and NPSTError are ValueErrors
        info(f"error: {exc}")
        return 1
    bar = progress(desc=f"npst {args.scenario}/{args.style}/{args.arch}", disable=args.json and not sys.stderr.isatty())

    def on_step(step, rows):
        bar.update(1)
        bar.set_postfix(l_content=f"{rows['l_content'][-1]:.3g}", l_style=f"{rows['l_style'][-1]:.3g}")

    try:
        res = npst_transfer(c.net, s.net, args.arch, args.scenario, config, seed=args.seed, progress=on_step)
    except NPSTError as exc:
        bar.close()
        info(f"error: {exc}")
        return 1
    bar.close()
    m = res.metrics
    summary = {k: v for k, v in res.summary.items() if k != "config"}
    meta = {"arch": args.arch, "scenario": args.scenario, "behaviour": f"npst-{args.style}",
            "obs_shape": c.meta["obs_shape"], "n_actions": c.meta["n_actions"],
            "preset": Path(args.preset).stem if str(args.preset).endswith(".toml") else args.preset,
            "seed": args.seed,
            "npst": {"config": config.to_dict(), "summary": summary,
                     "content_model": {"path": _display(c.path), "sha256": c.meta.get("weights_sha256")},
                     "style_model": {"path": _display(s.path), "sha256": s.meta.get("weights_sha256")}}}
    try:
        path = save_checkpoint(res.net, out / "model", meta, overwrite=args.overwrite)
    except CheckpointError as exc:
        info(f"error: {exc}")
        return 1
    atomic_write_bytes(out / "log.csv", log_csv(res.log).encode(), overwrite=True)
    title = f"{args.scenario}/{args.style}/{args.arch} ({meta['preset']}, seed {args.seed})"
    loss_figure(res.log, out / "losses.png", title=f"NPST losses, {title}")
    q_bars_figure(res.log, out / "qvalues.png", title=f"Q-values, content (red) vs generated (blue), {title}",
                  scenario=args.scenario)
    doc = {"scenario": args.scenario, "style": args.style, "arch": args.arch, "seed": args.seed,
           "preset": meta["preset"], "steps": m["steps"], "win": m["win"],
           "partial_win": m.get("partial_win"), "nervous_moves": m["nervous_moves"],
           "l_content_mean": res.summary["l_content"], "l_style_mean": res.summary["l_style"],
           "final_style_distance": res.summary["final_style_distance"], "wall_s": res.summary["wall_s"],
           "model": str(path), "log_csv": str(out / "log.csv"), "loss_png": str(out / "losses.png"),
           "qvalues_png": str(out / "qvalues.png")}
    if args.json:
        emit_json(doc)
    else:
        info(f"wrote {path}, log.csv, losses.png, qvalues.png")
        info(f"steps {m['steps']}, win {m['win']}, nervous moves {m['nervous_moves']}, "
             f"L_content {res.summary['l_content']:.4g}, L_style {res.summary['l_style']:.4g}")
    return 0


def evaluate_npst(args) -> int:
    """``npst-robot evaluate`` without --vanilla: the paper's tables for a scenario."""
    import torch

    from npst_robot.paths import project_root
    from npst_robot.policies.npst import NPSTConfig, NPSTError
    from npst_robot.policies.eval.tables import evaluate_combo, json_rows

    torch.set_num_threads(1)
    if args.repetitions < 1:
        info("error: --repetitions must be >= 1")
        return 2
    styles, archs = args.style or list(STYLES), args.arch or list(ARCHS)
    try:  # per style and arch: [npst.<scenario>.<style>] and [npst.<scenario>.<style>.<arch>] overrides
        configs = {(style, arch): NPSTConfig.from_preset(args.preset, args.scenario, style=style, arch=arch)
                   for style in styles for arch in archs}
    except ValueError as exc:
        info(f"error: {exc}")
        return 2
    out = args.out or project_root() / "runs" / "evaluate" / args.scenario
    # load everything first: a missing or broken model fails before any work or output
    pairs = {}
    try:
        for style in styles:
            for arch in archs:
                pairs[(style, arch)] = load_pair(args.scenario, style, arch, shipped=args.shipped)
    except (ValueError, FileNotFoundError) as exc:
        info(f"error: {exc}")
        return 1
    total = len(pairs) * 3 * args.repetitions
    bar = progress(total=total, desc=f"evaluate {args.scenario}", disable=args.json and not sys.stderr.isatty())
    results = {}
    try:
        for (style, arch), (c, s) in pairs.items():
            ticks = {"vanilla_content": args.repetitions, "vanilla_style": args.repetitions, "npst_generated": 1}
            results[(style, arch)] = evaluate_combo(c.net, s.net, arch, args.scenario, style, configs[(style, arch)],
                                                    repetitions=args.repetitions,
                                                    progress=lambda row: bar.update(ticks[row]))
    except NPSTError as exc:
        bar.close()
        info(f"error: {exc}")
        return 1
    bar.close()
    rows = [r for res in results.values() for r in res.rows]
    texts = write_evaluation(args.scenario, rows, {k: r.visits for k, r in results.items()},
                             {k: r.logs[0] for k, r in results.items()}, out, styles, archs)
    doc = json_rows(rows)
    if args.json:
        emit_json(doc)
    else:
        print("\n".join(texts))
        info(f"tables and figures in {out}")
    return 0


def write_evaluation(scenario: str, rows: list[dict], visits: dict, logs: dict, out: Path, styles, archs) -> list[str]:
    """Write the evaluation's tables (Markdown, vs the paper, CSV), rows.json and figures to ``out``.

    ``visits`` and ``logs`` are keyed by (style, arch): the summed visit counts per row
    and one NPST run's per-step log; combinations without an entry are left out (their
    rows are missing). Returns the Markdown sections of "our" tables. Used by
    ``npst-robot evaluate`` and ``npst-robot reproduce``.
    """
    from npst_robot.io import atomic_write_bytes
    from npst_robot.policies.eval.figures import behaviour_figure, loss_figure, q_bars_figure
    from npst_robot.policies.eval.paper_results import PAPER_TABLES
    from npst_robot.policies.eval.tables import csv_table, json_rows, markdown_table

    out = Path(out)
    texts = []
    for style in styles:
        srows = [r for r in rows if r["style"] == style]
        if not srows:
            continue
        paper = PAPER_TABLES.get((scenario, style))
        md = markdown_table(srows, scenario)
        texts.append(f"### {scenario}, {style} style (ours)\n\n{md}\n")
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
    atomic_write_bytes(out / "rows.json", (json.dumps(json_rows(rows), indent=2) + "\n").encode(), overwrite=True)
    return texts
