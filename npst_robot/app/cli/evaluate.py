"""``npst-robot evaluate``: the paper's tables, or the vanilla nets' behaviour bars (the work: app/pipeline/evaluate.py)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from npst_robot.app.cli.options import MAX_REPETITIONS, count, add_command, add_compute_options, add_strength_options, check_strength_args, \
    compute_from_args, for_scenario, style_arg
from npst_robot.policies.preset_check import check_preset
from npst_robot.app.output import EXIT_FAILED, EXIT_OK, emit_json, fail, info, progress, table, usage
from npst_robot.paths import runs_dir
from npst_robot.vocab import ARCHS, BEHAVIOURS, SCENARIOS, STYLES


def register(sub) -> None:
    e = add_command(sub, "evaluate", cmd_evaluate, help="the paper's tables: vanilla content, vanilla style and NPST generated rows")
    e.add_argument("--scenario", choices=SCENARIOS, required=True)
    e.add_argument("--vanilla", action="store_true",
                   help="the vanilla nets' behaviour report and bars (the command's former default)")
    e.add_argument("--behaviour", choices=BEHAVIOURS, action="append",
                   help="--vanilla: behaviours to evaluate (repeatable; default all)")
    e.add_argument("--arch", choices=ARCHS, action="append",
                   help="architectures (repeatable; default all)")
    e.add_argument("--seeds", type=count("--seeds", 1, MAX_REPETITIONS), help="--vanilla: episodes, seeds 0..N-1 (default 10)")
    e.add_argument("--shipped", action="store_true", help="use models/ even where runs/train/ has a model")
    e.add_argument("--json", action="store_true", help="print one JSON document")
    add_compute_options(e, precision=False)
    e.add_argument("--style", type=style_arg, metavar="STYLE", action="append",
                   help="a registered style (repeatable; default the paper's nervous and fall); a style with a "
                        "learned reward gets its learned style score in every row")
    e.add_argument("--repetitions", type=count("--repetitions", 1, MAX_REPETITIONS), default=10, help="NPST runs and episodes per row, seeds 0..N-1")
    e.add_argument("--preset", default="fast", help="NPST preset: fast (default), paper, paper-literal, .toml")
    e.add_argument("--out", type=Path, help="directory for tables and figures (default runs/evaluate/<scenario>/)")
    e.add_argument("--overwrite", action="store_true", help="replace the tables and figures of an earlier evaluation in --out")
    e.add_argument("--epsilon", type=float,
                   help="act epsilon-greedily in all three rows (default: the preset's [evaluation], else 0 = greedy; "
                        "the paper's final epsilon: grid 0.01, catch 1e-5)")
    e.add_argument("--random-start", action=argparse.BooleanOptionalAction, default=None,
                   help="grid: start each repetition at a random left-edge row drawn from its seed "
                        "(default: the preset's [evaluation], else off)")
    add_strength_options(e)


def cmd_evaluate(args) -> int:
    """Without --vanilla: for each style and architecture, the paper's three rows (vanilla content,
    vanilla style, NPST generated) with L_content, L_style, nervous moves, average steps and partial
    wins (grid) and wins, over --repetitions episodes and NPST runs (seeds 0..N-1); writes Markdown
    and CSV tables (also next to the paper's numbers), rows.json and the figures to --out (an earlier
    evaluation there is replaced only with --overwrite). Each net used is printed with its file, whether
    it is shipped or yours, and how its training ended. With
    --vanilla (implied by --behaviour or --seeds): play greedy episodes with each trained network
    and check it against its behaviour bar; exit status 1 if a bar fails.
    """
    import torch

    torch.set_num_threads(1)
    if args.vanilla or args.behaviour or args.seeds is not None:
        return evaluate_vanilla(args)
    return evaluate_npst(args)


def evaluate_vanilla(args) -> int:
    """``npst-robot evaluate --vanilla``: each trained net against its behaviour bar."""
    from npst_robot.app.pipeline import evaluate
    from npst_robot.policies.checkpoints import CheckpointError

    try:  # a device this machine lacks: bad environment, exit 2
        device = compute_from_args(args, args.preset, args.scenario).torch_device()
    except ValueError as exc:
        return usage(exc)
    try:
        rows, failed, missing = evaluate.evaluate_vanilla(args.scenario, args.behaviour, args.arch, args.seeds,
                                                          shipped=args.shipped, device=device)
    except (CheckpointError, ValueError) as exc:
        return fail(exc)
    for r in rows:
        info(f"{r['behaviour']}/{r['arch']}: {r['origin']} model {r['model']} ({r['status']})")
    if missing:
        info(f"no trained model for: {', '.join(missing)} (train them with `npst-robot train`)")
    if args.json:
        emit_json(rows)
    else:
        cols = ["behaviour", "arch", "wins_pct", "nervous_moves", "average_steps"]
        cols += ["partial_wins_pct", "bottom_row_pct", "mean_row"] if args.scenario == "grid" else ["mean_paddle"]
        shown = [{**r, "bar": ("PASS" if r["bar"]["passed"] else "FAIL") if "bar" in r else "-"} for r in rows]
        print(table(shown, cols + ["bar"]))
    return EXIT_FAILED if failed or not rows else EXIT_OK


def evaluate_npst(args) -> int:
    """``npst-robot evaluate`` without --vanilla: the paper's tables for a scenario."""
    from npst_robot.app.pipeline import evaluate
    from npst_robot.io import check_output_dir, write_or_rescue
    from npst_robot.policies.artifacts import describe_model
    from npst_robot.policies.eval.tables import json_rows
    from npst_robot.policies.npst import NPSTError

    if args.repetitions < 1:
        return usage("--repetitions must be >= 1")
    styles, archs = args.style or list(STYLES), args.arch or list(ARCHS)
    for style in styles:
        problem = for_scenario(style, args.scenario)
        if problem:
            return usage(problem)
    try:
        check_preset(args.preset)
        check_strength_args(args)
        configs = evaluate.npst_configs(args.preset, args.scenario, styles, archs)
        evaluation = evaluate.evaluation_config(args.preset, args.scenario, args.epsilon, args.random_start)
        device = compute_from_args(args, args.preset, args.scenario).torch_device()  # a device it lacks: 2
    except ValueError as exc:
        return usage(exc)
    out = args.out or runs_dir("evaluate", args.scenario)
    try:  # load everything first: a missing or broken model, or an unusable --out, fails before any work or output
        check_output_dir(out, ["rows.json", *(f"table_{style}.md" for style in styles)], overwrite=args.overwrite)
        pairs = evaluate.load_pairs(args.scenario, styles, archs, shipped=args.shipped)
    except (ValueError, OSError) as exc:
        return fail(exc)
    models = {}
    for (style, arch), (c, s) in pairs.items():
        for behaviour, ckpt in (("content", c), (style, s)):
            if (behaviour, arch) not in models:
                models[(behaviour, arch)] = describe_model(ckpt.path)
                info(f"{behaviour}/{arch}: {models[(behaviour, arch)].describe()}")
    quiet = args.json and not sys.stderr.isatty()
    try:
        strengths = choose_strengths_with_progress(args, pairs, configs, device, quiet)
    except NPSTError as exc:
        return fail(exc)
    except ValueError as exc:  # --strength where the preset's style step has no strength
        return usage(exc)
    total = len(pairs) * 3 * args.repetitions
    bar = progress(total=total, desc=f"evaluate {args.scenario}", disable=quiet)
    ticks = evaluate.combo_ticks(args.repetitions)
    try:
        results = evaluate.run_combos(args.scenario, pairs, configs, args.repetitions,
                                      on_row=lambda row: bar.update(ticks[row]), evaluation=evaluation,
                                      device=device, strengths=strengths)
    except NPSTError as exc:
        bar.close()
        return fail(exc)
    bar.close()
    try:  # an unwritable --out never loses the evaluation: it goes to runs/rescued/ and the error says so
        rows, texts = write_or_rescue(lambda d: evaluate.write_results(args.scenario, results, d, styles, archs),
                                      out, f"evaluate-{args.scenario}")
    except OSError as exc:
        return fail(exc)
    if args.json:
        emit_json(json_rows(rows))
    else:
        print("\n".join(texts))
        print(claims_text(args.scenario, rows))
        info(f"tables and figures in {out}")
    return EXIT_OK


def claims_text(scenario: str, rows: list[dict]) -> str:
    """The claim per (style, arch) with both halves (app/reproduce/claims.py): holds, or which half fails and why."""
    from npst_robot.app.reproduce.claims import claim_checks

    lines = [f"### {scenario}: the claim per (style, arch): more style than the content net, and the task kept", ""]
    for ch in claim_checks(scenario, rows):
        sides = ", ".join(f"{k} {'ok' if ok else 'FAILS'}" for k, ok in ch["sides"].items())
        if ch["holds"]:
            lines.append(f"- {ch['style']} {ch['arch'].upper()}: holds ({sides})")
            continue
        bad = "; ".join(f"{k}: {t}" for k, (ok, t) in ch["parts"].items() if not ok and k in ch["counted"])
        lines.append(f"- {ch['style']} {ch['arch'].upper()}: fails on the {' and '.join(ch['failed_sides'])} "
                     f"side ({sides}): {bad}")
    return "\n".join(lines) + "\n"


def choose_strengths_with_progress(args, pairs: dict, configs: dict, device, quiet: bool) -> dict:
    """The strength of each pair (app/pipeline/evaluate.choose_strengths), one progress bar per searched pair
    and one line per pair saying which strength and why; ``configs`` updated in place."""
    from npst_robot.app.pipeline import evaluate

    bars = {}

    def tick(pair, done, total, value):
        if pair not in bars:
            bars[pair] = progress(total=total, desc=f"strength {pair[0]}/{pair[1]}", disable=quiet)
        bars[pair].update(1)
        bars[pair].set_postfix(value=f"{value:g}")

    try:
        choices = evaluate.choose_strengths(args.scenario, pairs, configs, args.preset, keep_task=args.keep_task,
                                            strength=args.strength, device=device, progress=tick)
    finally:
        for b in bars.values():
            b.close()
    for (style, arch), choice in choices.items():
        info(f"strength {style}/{arch}: {choice.reason}")
    return choices
