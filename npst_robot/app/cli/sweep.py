"""``npst-robot sweep``: NPST settings x (style, arch) pairs x training seeds, on either executor."""

from __future__ import annotations

import shlex
import time
from pathlib import Path

from npst_robot.app.cli.options import MAX_JOBS, MAX_REPETITIONS, count, add_command, add_executor_options, executor_from_args
from npst_robot.app.output import EXIT_FAILED, EXIT_OK, EXIT_USAGE, emit_json, fail, info, progress_line, usage
from npst_robot.app.pipeline.train import config_name
from npst_robot.paths import runs_dir
from npst_robot.vocab import ARCHS, SCENARIOS, STYLES


def register(sub) -> None:
    p = add_command(sub, "sweep", cmd_sweep, help="NPST settings x pairs x seeds: the claim rate per setting")
    p.add_argument("--scenario", choices=SCENARIOS, default="grid", help="default grid")
    p.add_argument("--preset", default="fast", help="the base NPST settings: fast (default), paper, or a .toml path")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2",
                   help="an NPST setting and its values, e.g. eta=0.07,0.09 or lr=0.01,0.015 (repeatable; the "
                        "sweep is their product)")
    p.add_argument("--spec", type=Path, help="a TOML sweep spec: a [grid] table, e.g. eta = [0.07, 0.09]")
    p.add_argument("--style", choices=STYLES, action="append", help="only these styles (repeatable; default both)")
    p.add_argument("--arch", choices=ARCHS, action="append", help="only these architectures (default all three)")
    p.add_argument("--models", type=Path, help="a reproduce output folder whose trained nets to use "
                   "(default: the shipped models)")
    p.add_argument("--seeds", help="training seeds of a `reproduce --seeds` folder given with --models "
                   "(e.g. 0-4); default: the shipped models' seed 0")
    p.add_argument("--repetitions", type=count("--repetitions", 1, MAX_REPETITIONS), default=None,
                   help="episodes and NPST runs per row (default: 10 where the preset's [evaluation] varies the "
                        "episodes, as the grid's epsilon 0.01 does; 1 where every repetition is the same episode)")
    p.add_argument("--jobs", type=count("--jobs", 1, MAX_JOBS), default=2, help="worker processes (default 2)")
    p.add_argument("--out", type=Path, help="sweep folder (default runs/sweep/<scenario>-<preset>/)")
    p.add_argument("--dry-run", action="store_true", help="list the runs and what would run; run nothing")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--keep-task", type=float, default=None, metavar="RATE",
                   help="the strength rule's task target for settings that do not set the strength's knob "
                        "(content_ratio, eta) themselves (default: the preset's [strength] keep_task)")
    add_executor_options(p)


def _command(args, out) -> str:
    parts = ["npst-robot sweep", "--scenario", args.scenario, "--preset", shlex.quote(str(args.preset))]
    parts += [f"--grid {shlex.quote(g)}" for g in args.grid]
    parts += [f"--spec {shlex.quote(str(args.spec))}"] if args.spec else []
    parts += [f"--style {s}" for s in args.style or []] + [f"--arch {a}" for a in args.arch or []]
    parts += [f"--models {shlex.quote(str(args.models))}"] if args.models else []
    parts += [f"--seeds {shlex.quote(args.seeds)}"] if args.seeds else []
    parts += [f"--keep-task {args.keep_task:g}"] if getattr(args, "keep_task", None) is not None else []
    return " ".join(parts + ["--repetitions", str(args.repetitions), "--out", shlex.quote(str(out))])


def cmd_sweep(args) -> int:
    """Sweep NPST's settings: every setting of the --grid / --spec product runs on every (style, arch)
    pair and training seed as one job (the vanilla content, vanilla style and NPST generated rows),
    on local worker processes or Ray (--executor ray, docs/cluster.md). The report checks the paper's
    claim on each run and writes sweep.csv, sweep.md and claim_rate.png (the claim rate per setting)
    in --out. Resumable: finished runs are skipped; a changed setting or preset runs again. Exit
    status 1 if a run fails (the report lists it), 130 when interrupted.
    """
    from npst_robot.app.reproduce.executors import ExecutorError
    from npst_robot.app.reproduce.graph import plan, run_graph
    from npst_robot.app.reproduce.summary import parse_seeds
    from npst_robot.app.reproduce.sweep import (build_sweep_graph, claim_rates, load_spec, parse_grid, run_sweep_job,
                                                sweep_rows)
    from npst_robot.policies.presets import load_preset

    if args.jobs < 1 or (args.repetitions is not None and args.repetitions < 1):
        return usage("--jobs and --repetitions must be >= 1")
    out = args.out or runs_dir("sweep", f"{args.scenario}-{config_name(args.preset)}")
    try:
        load_preset(args.preset)
        if args.repetitions is None:
            from npst_robot.app.pipeline.evaluate import evaluation_config

            args.repetitions = 10 if evaluation_config(args.preset, args.scenario).varied else 1
        if args.keep_task is not None and not 0.0 <= args.keep_task <= 1.0:
            raise ValueError(f"--keep-task must be in [0, 1], got {args.keep_task:g}")
        grid = parse_grid(args.grid)
        if args.spec:
            for k, v in load_spec(args.spec).items():
                grid.setdefault(k, []).extend(x for x in v if x not in grid.get(k, []))
        if not grid:
            raise ValueError("nothing to sweep: give --grid KEY=V1,V2 (e.g. eta=0.07,0.09) or --spec FILE.toml")
        if args.seeds and not args.models:
            raise ValueError(f"--seeds {args.seeds} needs --models (a `reproduce --seeds` folder); the shipped "
                             "models are seed 0")
        seeds = parse_seeds(args.seeds) if args.seeds else [0]
        executor = executor_from_args(args, info)
        graph = build_sweep_graph(args.scenario, args.preset, grid, args.style or list(STYLES), args.arch or list(ARCHS),
                                  seeds, out, models=args.models, multi=bool(args.seeds),
                                  repetitions=args.repetitions, command=_command(args, out),
                                  keep_task=args.keep_task)
    except ValueError as exc:
        return usage(exc)
    if args.dry_run:
        todo, done = plan(graph, Path(out) / "jobs")
        for j in sorted(graph):
            info(f"{j}{'' if j in todo else ' (finished)'}")
        if args.json:
            emit_json({"jobs": sorted(graph), "to_run": sorted(todo), "finished": sorted(done)})
        return EXIT_OK
    t0 = time.perf_counter()
    info(f"sweep {args.scenario}: {len(graph) - 1} runs ({', '.join(f'{k} x{len(v)}' for k, v in grid.items())}), "
         f"executor {args.executor} -> {out}")
    try:
        summary = run_graph(graph, out, run_sweep_job, workers=args.jobs, log=progress_line, executor=executor,
                            retries=args.retries)
    except ExecutorError as exc:  # before any job ran: nothing finished is touched
        return fail(exc)
    report = Path(out) / "sweep.md"
    runs = graph["sweep_report"]["kwargs"]["runs"]
    rows, missing = sweep_rows(args.scenario, runs, Path(out) / "jobs")
    rates = claim_rates(rows)
    for s in rates:
        info(f"{s['setting']}: claim holds in {s['holding']} / {s['runs']} runs "
             f"(paper's four parts: {s['holding_paper']})")
    for j, cause in summary["failed"].items():
        info(f"error: job {j} failed: {cause}")
    wall = round(time.perf_counter() - t0, 1)
    info(f"{summary['jobs_run']} jobs run, {summary['jobs_skipped']} skipped, {wall} s; report: {report}")
    if args.json:
        emit_json({"scenario": args.scenario, "preset": config_name(args.preset), "grid": grid,
                   "jobs_total": summary["jobs_total"], "jobs_run": summary["jobs_run"],
                   "jobs_skipped": summary["jobs_skipped"], "failed": summary["failed"], "wall_s": wall,
                   "report": str(report), "csv": str(Path(out) / "sweep.csv"), "rates": rates, "runs": rows,
                   "missing": missing})
    return EXIT_FAILED if summary["failed"] or summary["blocked"] else EXIT_OK
