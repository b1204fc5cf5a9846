"""``npst-robot strength``: the style strength the rule chooses per (style, arch), and the frontier it searched."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from npst_robot.app.cli.options import add_command, add_compute_options, compute_from_args, for_scenario, style_arg
from npst_robot.app.output import EXIT_OK, emit_json, fail, info, progress, usage
from npst_robot.paths import runs_dir
from npst_robot.policies.preset_check import check_preset
from npst_robot.vocab import ARCHS, SCENARIOS, STYLES


def register(sub) -> None:
    p = add_command(sub, "strength", cmd_strength,
                    help="the style strength NPST uses per (style, arch): the rule's choice and its frontier")
    p.add_argument("--scenario", choices=SCENARIOS, default="grid", help="default grid")
    p.add_argument("--style", type=style_arg, metavar="STYLE", action="append",
                   help="a registered style (repeatable; default the paper's nervous and fall)")
    p.add_argument("--arch", choices=ARCHS, action="append", help="architectures (repeatable; default all three)")
    p.add_argument("--preset", default="fast", help="fast (default), paper, or a .toml path ([npst], [strength])")
    p.add_argument("--keep-task", type=float, default=None, metavar="RATE",
                   help="the task rate to keep on the validation episodes, in [0, 1] (default: the preset's "
                        "[strength] keep_task, raised to the paper's rate where it has one)")
    p.add_argument("--shipped", action="store_true", help="use models/ even where runs/train/ has a model")
    p.add_argument("--search", action="store_true",
                   help="search again even where a choice for the same nets and settings is stored")
    p.add_argument("--out", type=Path, help="folder for strength.json and strength_frontier.png "
                                            "(default runs/strength/<scenario>/)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    add_compute_options(p, precision=False)


def cmd_strength(args) -> int:
    """For each (style, arch): run NPST with every candidate strength of the preset's [strength]
    (grid: content_ratio of the ratio step; catch: eta) over validation episodes the evaluation never
    plays (grid: starts next to the fixed one; catch: ball columns the evaluation never drops) and pick
    the candidate with the most style among those that keep the task (grid: partial wins; catch:
    catches, as a share of the content net's) at the target. Prints each pair's frontier (task rate
    and style score per candidate, the chosen one marked), writes strength.json and
    strength_frontier.png to --out. A choice already stored for the same nets and settings (shipped
    beside models/, or under runs/strength/) is reused unless --search. `run`, `transfer`,
    `evaluate`, `sweep` and `reproduce` use the same rule.
    """
    import torch

    from npst_robot.app.pipeline.evaluate import load_pairs, npst_configs
    from npst_robot.io import atomic_write_bytes, check_output_dir, write_or_rescue
    from npst_robot.policies.eval.figures import frontier_figure
    from npst_robot.policies.npst import NPSTError
    from npst_robot.policies.strength import resolve_strength

    torch.set_num_threads(1)
    if args.keep_task is not None and not 0.0 <= args.keep_task <= 1.0:
        return usage(f"--keep-task must be in [0, 1], got {args.keep_task:g}")
    styles, archs = args.style or list(STYLES), args.arch or list(ARCHS)
    for style in styles:
        problem = for_scenario(style, args.scenario)
        if problem:
            return usage(problem)
    try:
        check_preset(args.preset)
        configs = npst_configs(args.preset, args.scenario, styles, archs)
        device = compute_from_args(args, args.preset, args.scenario).torch_device()  # a device it lacks: 2
    except ValueError as exc:
        return usage(exc)
    out = args.out or runs_dir("strength", args.scenario)
    try:
        check_output_dir(out)  # writable: checked before any search
        pairs = load_pairs(args.scenario, styles, archs, shipped=args.shipped)
    except (ValueError, OSError) as exc:
        return fail(exc)
    quiet = args.json and not sys.stderr.isatty()
    choices = {}
    for (style, arch), (c, s) in pairs.items():
        bar = []

        def tick(done, total, value, _pair=(style, arch)):
            if not bar:
                bar.append(progress(total=total, desc=f"strength {_pair[0]}/{_pair[1]}", disable=quiet))
            bar[0].update(1)
            bar[0].set_postfix(value=f"{value:g}")

        try:
            choice = resolve_strength(c, s, arch, args.scenario, style, configs[(style, arch)], args.preset,
                                      keep_task=args.keep_task, device=device, progress=tick,
                                      use_cache=not args.search)
        except NPSTError as exc:
            return fail(exc)
        finally:
            for b in bar:
                b.close()
        choices[(style, arch)] = choice
        if not args.json:
            print(frontier_text(args.scenario, style, arch, choice))
    docs = {f"{st}/{a}": ch.to_dict() for (st, a), ch in choices.items()}

    def write(folder: Path):
        atomic_write_bytes(folder / "strength.json", (json.dumps(docs, indent=2) + "\n").encode(), overwrite=True)
        searched = {k: ch.to_dict() for k, ch in choices.items() if ch.frontier}
        if searched:
            frontier_figure(args.scenario, searched, folder / "strength_frontier.png")

    try:
        write_or_rescue(write, out, f"strength-{args.scenario}")
    except OSError as exc:
        return fail(exc)
    if args.json:
        emit_json({"scenario": args.scenario, "out": str(out), "choices": docs})
    else:
        info(f"strength.json and strength_frontier.png in {out}")
    return EXIT_OK


def frontier_text(scenario: str, style: str, arch: str, choice) -> str:
    """One pair's choice and frontier as text: a line per candidate, the chosen one marked."""
    lines = [f"{scenario} {style}/{arch}: {choice.reason}"]
    if choice.frontier:
        v = choice.validation or {}
        lines.append(f"  {choice.knob:>13}  {v.get('task', 'task'):>12}  {v.get('style_score', 'style score')}")
        for f in choice.frontier:
            mark = "  <- chosen" if f["value"] == choice.value else ""
            lines.append(f"  {f['value']:>13g}  {100 * f['task_rate']:>10.0f} %  {f['style_score']:.2f}{mark}")
        if choice.content_style_score is not None:
            lines.append(f"  {'content net':>13}  {100 * choice.content_task_rate:>10.0f} %  "
                         f"{choice.content_style_score:.2f}")
    return "\n".join(lines)
