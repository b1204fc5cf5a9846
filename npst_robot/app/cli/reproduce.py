"""``npst-robot reproduce``: IRL, training, NPST tables and figures for a scenario, as parallel jobs."""

from __future__ import annotations

import shlex
import time
from pathlib import Path

from npst_robot.app.cli.options import (MAX_JOBS, MAX_REPETITIONS, count, add_command, add_compute_options, add_executor_options,
                                        add_strength_options, check_strength_args, compute_from_args,
                                        executor_from_args, for_scenario, style_arg)
from npst_robot.app.output import EXIT_FAILED, EXIT_OK, EXIT_USAGE, emit_json, fail, info, progress_line, usage
from npst_robot.app.pipeline.train import config_name
from npst_robot.paths import runs_dir
from npst_robot.styles import LATENTS
from npst_robot.vocab import ARCHS, SCENARIOS, STYLES


def register(sub) -> None:
    p = add_command(sub, "reproduce", cmd_reproduce, help="the whole pipeline (IRL, 9 nets, NPST rows, tables, figures) as parallel jobs")
    p.add_argument("--scenario", choices=[*SCENARIOS, "all"], required=True)
    p.add_argument("--preset", default="fast", help="fast (default), paper, or a .toml path")
    p.add_argument("--jobs", type=count("--jobs", 1, MAX_JOBS), default=2, help="worker processes (default 2)")
    p.add_argument("--repetitions", type=count("--repetitions", 1, MAX_REPETITIONS), default=10, help="episodes and NPST runs per row (default 10)")
    p.add_argument("--arch", choices=ARCHS, action="append",
                   help="only these architectures (repeatable; default all three)")
    p.add_argument("--style", type=style_arg, metavar="STYLE", action="append",
                   help="only these styles' nets and rows (repeatable; default nervous and fall; any registered "
                   "style, `npst-robot styles list`, learned from its registered demos; the content nets are "
                   "always trained): a later run without it in the same --out skips the jobs this one finished")
    p.add_argument("--latent", choices=LATENTS,
                   help="the latent every style's reward is learned on: paper (the hand-made ones, nervous and "
                   "fall only) or generic (any style; docs/styles.md); default each style's own (paper for "
                   "nervous and fall, generic for the rest). Give the generic run its own --out")
    p.add_argument("--seed", type=int, help="seed of IRL and Q-learning (default 0)")
    p.add_argument("--seeds", help="several training seeds, e.g. 0-9, 3, 0,2,5 or 0-2,7: one run per seed in "
                   "<out>/seed-<N>/ and summary.md/.json over them (not with --seed)")
    p.add_argument("--out", type=Path, help="report folder (default runs/reproduce/<scenario>-<preset>/; "
                   "with --seeds runs/reproduce/<scenario>-<preset>-seeds/)")
    p.add_argument("--dry-run", action="store_true", help="print the job graph and what would run; run nothing")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    add_compute_options(p)
    add_strength_options(p)
    add_executor_options(p)


preset_label = config_name
"""A preset's name as the report shows it (the same as app/pipeline/train.config_name)."""


def _seeds(args) -> list[int] | None:
    """The --seeds list (None without it); ValueError naming the bad value."""
    from npst_robot.app.reproduce.summary import parse_seeds

    if args.seeds is not None and args.seed is not None:
        raise ValueError(f"--seed {args.seed} and --seeds {args.seeds} conflict: give one of them")
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed {args.seed} is negative; seeds are integers >= 0")
    return None if args.seeds is None else parse_seeds(args.seeds)


def _check_styles(styles, scenarios, latent: str | None) -> None:
    """Every style has demos for every scenario and a latent of the kind asked for; ValueError naming it."""
    from npst_robot.envs.latent import latent_spec

    for sc in scenarios:
        for style in styles:
            problem = for_scenario(style, sc)
            if problem:
                raise ValueError(f"--style {style}: {problem}")
            try:
                latent_spec(sc, style, latent)
            except ValueError as exc:
                raise ValueError(f"--style {style} --latent {latent}: {exc}") from None


def _check_preset(preset, scenarios, strength: float | None = None, styles=STYLES) -> None:
    """Load every config of ``preset`` the graph needs (a bad preset fails before any work, and so does
    ``--strength`` where a style step has no strength); ValueError."""
    from npst_robot.policies.strength import StrengthConfig, manual_choice
    from npst_robot.app.pipeline.evaluate import evaluation_config
    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.presets import load_preset
    from npst_robot.policies.qlearning import QLearningConfig

    from npst_robot.policies.preset_check import check_preset

    check_preset(load_preset(preset))  # every table, named by file, table and key
    for sc in scenarios:
        QLearningConfig.from_preset(preset, sc)  # present; its [qlearning.<sc>.<arch>] tables: check_preset
        evaluation_config(preset, sc)
        StrengthConfig.from_preset(preset, sc)
        for style in styles:
            for arch in ARCHS:
                config = NPSTConfig.from_preset(preset, sc, style=style, arch=arch)
                if strength is not None:
                    manual_choice(config, strength)


def _command(args, seed_args: list, out) -> str:
    """The command as a report shows it: only what shapes the graph (not --jobs or --json), so re-running
    with other workers keeps the report job finished; a seed of a --seeds run shows its single-seed command."""
    return " ".join(["npst-robot reproduce", "--scenario", args.scenario, "--preset", shlex.quote(str(args.preset)),
                     *[f"--arch {a}" for a in args.arch or []], *[f"--style {s}" for s in args.style or []],
                     *([f"--latent {args.latent}"] if getattr(args, "latent", None) else []),
                     *([f"--keep-task {args.keep_task:g}"] if getattr(args, "keep_task", None) is not None else []),
                     *([f"--strength {args.strength:g}"] if getattr(args, "strength", None) is not None else []),
                     "--repetitions", str(args.repetitions),
                     *seed_args, *(["--out", shlex.quote(str(out))] if out else [])])


def cmd_reproduce(args) -> int:
    """Reproduce the paper's tables for a scenario from the demonstrations: MaxEnt Deep IRL for the
    three behaviours, Q-learning of the nine nets and their behaviour bars, the vanilla and NPST rows
    per (style, arch), then tables, figures and report.md (ours next to the paper's numbers; a claim
    whose content or style net fails its bar is not scored). Jobs run in --jobs worker processes (one
    torch thread each), each as soon as the jobs it depends on have finished, or as Ray tasks
    (--executor ray, docs/cluster.md). Ctrl-C or SIGTERM stops within 5 s: the finished jobs
    are recorded, the running ones cancelled (a second Ctrl-C forces); exit status 130.
    --seeds runs every seed as one graph, each in <out>/seed-<N>/, with summary.md/.json over
    them. Resumable: finished jobs (jobs/<id>.json present, its outputs intact) are skipped; a job
    whose output is gone runs again with everything downstream of it. --arch and --style keep part
    of the graph; a later run of the whole graph in the same --out skips what they finished. Exit
    status 1 if a job fails (the others still finish and the report lists the missing rows).
    """
    from npst_robot.app.reproduce.jobs import build_graph, build_seeds_graph, seed_dir

    if args.jobs < 1 or args.repetitions < 1:
        return usage("--jobs and --repetitions must be >= 1")
    scenarios = sorted(SCENARIOS, reverse=True) if args.scenario == "all" else [args.scenario]
    try:  # bad seeds and a bad preset fail before any work
        seeds = _seeds(args)
        check_strength_args(args)
        _check_styles(args.style or STYLES, scenarios, args.latent)
        _check_preset(args.preset, scenarios, args.strength, args.style or STYLES)
        for sc in scenarios:  # a device or precision this machine lacks fails before any work
            compute_from_args(args, args.preset, sc)
        executor = executor_from_args(args, info)
    except ValueError as exc:
        return usage(exc)
    archs, styles = args.arch or ARCHS, args.style or STYLES
    compute = {k: getattr(args, k) for k in ("device", "precision") if getattr(args, k, None) is not None}
    strength = ({"manual": args.strength} if args.strength is not None
                else {"keep_task": args.keep_task} if args.keep_task is not None else None)
    label = f"{args.scenario}-{preset_label(args.preset)}"
    if seeds is None:
        seed = args.seed or 0
        out = args.out or runs_dir("reproduce", label)
        graph = build_graph(scenarios, args.preset, out, repetitions=args.repetitions, seed=seed,
                            command=_command(args, ["--seed", str(seed)] if seed else [], args.out), archs=archs,
                            compute=compute, styles=styles, strength=strength, latent=args.latent)
        folders = {seed: Path(out)}
    else:
        out = args.out or runs_dir("reproduce", label + "-seeds")
        commands = {n: _command(args, ["--seed", str(n)] if n else [], seed_dir(out, n)) for n in seeds}
        graph = build_seeds_graph(scenarios, args.preset, out, seeds, repetitions=args.repetitions,
                                  commands=commands, archs=archs, compute=compute, styles=styles,
                                  strength=strength, latent=args.latent)
        folders = {n: seed_dir(out, n) for n in seeds}
    if args.dry_run:
        return _dry_run(args, graph, out)
    return _run(args, graph, out, folders, scenarios, archs, multi=seeds is not None, executor=executor,
                styles=styles)


def _dry_run(args, graph: dict, out) -> int:
    from npst_robot.app.reproduce.graph import plan, topological_waves

    todo, skipped = plan(graph, Path(out) / "jobs")
    for i, wave in enumerate(topological_waves(graph)):
        info(f"wave {i + 1}: " + ", ".join(f"{j}{'' if j in todo else ' (finished)'}" for j in wave))
    if args.json:
        emit_json({"graph": {j: {"fn": g["fn"], "deps": g["deps"]} for j, g in graph.items()},
                   "to_run": sorted(todo), "finished": sorted(skipped)})
    return EXIT_OK


def _run(args, graph: dict, out, folders: dict, scenarios, archs, multi: bool, executor=None,
         styles=STYLES) -> int:
    from npst_robot.app.reproduce.executors import ExecutorError
    from npst_robot.app.reproduce.jobs import run_graph
    from npst_robot.app.reproduce.summary import summarise, write_summary

    from npst_robot.io import check_output_dir

    try:  # before any job runs: the report folder can be written
        check_output_dir(out)
    except OSError as exc:
        return fail(exc)
    t0 = time.perf_counter()
    info(f"reproduce {args.scenario} ({preset_label(args.preset)}, seeds {', '.join(map(str, folders))}): "
         f"{len(graph)} jobs, executor {args.executor} -> {out}")
    try:
        summary = run_graph(graph, out, workers=args.jobs, log=progress_line, executor=executor, retries=args.retries)
    except ExecutorError as exc:  # before any job ran: nothing finished is touched
        return fail(exc)
    wall = round(time.perf_counter() - t0, 1)
    totals = summarise(folders, scenarios, list(archs), failed=summary["failed"], multi=multi, styles=list(styles))
    report = Path(out) / "report.md"
    doc = {"scenario": args.scenario, "preset": preset_label(args.preset), "jobs_total": summary["jobs_total"],
           "jobs_run": summary["jobs_run"], "jobs_skipped": summary["jobs_skipped"], "wall_s": wall,
           "report": str(report), "failed": summary["failed"], "blocked": summary["blocked"], **totals}
    if multi:
        command = _command(args, ["--seeds", shlex.quote(args.seeds)], args.out)
        md, js = write_summary(Path(out), totals, command=command)
        doc.update(report=str(md), summary=str(js), reports={n: str(f / "report.md") for n, f in folders.items()})
    for j, cause in summary["failed"].items():
        info(f"error: job {j} failed: {cause}")
    if summary["blocked"]:
        info(f"not run (a dependency failed): {', '.join(summary['blocked'])}")
    for b in totals["bars"]:
        if b["evaluated"] and b["has_bar"] and not b["passes"]:
            info(f"bar FAILED: {b['scenario']}/{b['behaviour']}/{b['arch']} seed {b['seed']}: {b['text']}")
    for m in totals["not_evaluated"]:
        info(f"not evaluated: {m['scenario']} {m['style']} {m['arch']} seed {m['seed']}: {m['reason']}")
    info(f"claims holding: {totals['holding']} / {totals['total']} ({totals['scored']} scored)")
    info(f"{summary['jobs_run']} jobs run, {summary['jobs_skipped']} skipped, {wall} s; report: {doc['report']}")
    if args.json:
        emit_json(doc)
    return EXIT_FAILED if summary["failed"] or summary["blocked"] else EXIT_OK
