"""``npst-robot reproduce``: IRL, training, NPST tables and figures for a scenario, as parallel jobs."""

from __future__ import annotations

import shlex
import time
from pathlib import Path

from npst_robot.app.cli.options import add_command
from npst_robot.app.output import EXIT_FAILED, EXIT_OK, EXIT_USAGE, emit_json, info
from npst_robot.app.pipeline.train import config_name
from npst_robot.paths import runs_dir
from npst_robot.vocab import ARCHS, SCENARIOS, STYLES


def register(sub) -> None:
    p = add_command(sub, "reproduce", cmd_reproduce, help="the whole pipeline (IRL, 9 nets, NPST rows, tables, figures) as parallel jobs")
    p.add_argument("--scenario", choices=[*SCENARIOS, "all"], required=True)
    p.add_argument("--preset", default="fast", help="fast (default), paper, or a .toml path")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--repetitions", type=int, default=10, help="episodes and NPST runs per row (default 10)")
    p.add_argument("--arch", choices=ARCHS, action="append",
                   help="only these architectures (repeatable; default all three)")
    p.add_argument("--seed", type=int, default=0, help="seed of IRL and Q-learning (default 0)")
    p.add_argument("--out", type=Path, help="report folder (default runs/reproduce/<scenario>-<preset>/)")
    p.add_argument("--dry-run", action="store_true", help="print the job graph and what would run; run nothing")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")


preset_label = config_name
"""A preset's name as the report shows it (the same as app/pipeline/train.config_name)."""


def cmd_reproduce(args) -> int:
    """Reproduce the paper's tables for a scenario from the demonstrations: MaxEnt Deep IRL for the
    three behaviours, Q-learning of the nine nets, the vanilla and NPST rows per (style, arch), then
    tables, figures and report.md (ours next to the paper's numbers). Jobs run in --jobs worker
    processes (one torch thread each) in dependency order. Resumable: finished jobs (jobs/<id>.json
    present, its outputs intact) are skipped; a job whose output is gone runs again with everything
    downstream of it. Exit status 1 if a job fails (the others still finish and the report lists the
    missing rows).
    """
    from npst_robot.app.reproduce.graph import plan, topological_waves
    from npst_robot.app.reproduce.jobs import build_graph, run_graph
    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.presets import load_preset
    from npst_robot.policies.qlearning import QLearningConfig

    if args.jobs < 1 or args.repetitions < 1:
        info("error: --jobs and --repetitions must be >= 1")
        return EXIT_USAGE
    scenarios = sorted(SCENARIOS, reverse=True) if args.scenario == "all" else [args.scenario]
    try:  # a bad preset fails before any work
        load_preset(args.preset)
        for sc in scenarios:
            QLearningConfig.from_preset(args.preset, sc)
            for style in STYLES:
                for arch in ARCHS:
                    NPSTConfig.from_preset(args.preset, sc, style=style, arch=arch)
    except ValueError as exc:
        info(f"error: {exc}")
        return EXIT_USAGE
    out = args.out or runs_dir("reproduce", f"{args.scenario}-{preset_label(args.preset)}")
    # the command as the report shows it: only what shapes the graph (not --jobs or --json), so
    # re-running with other workers keeps the report job finished
    command = " ".join(["npst-robot reproduce", "--scenario", args.scenario, "--preset", shlex.quote(str(args.preset)),
                        *[f"--arch {a}" for a in args.arch or []], "--repetitions", str(args.repetitions),
                        *(["--seed", str(args.seed)] if args.seed else []),
                        *(["--out", shlex.quote(str(args.out))] if args.out else [])])
    graph = build_graph(scenarios, args.preset, out, repetitions=args.repetitions, seed=args.seed, command=command,
                        archs=args.arch or ARCHS)
    if args.dry_run:
        todo, skipped = plan(graph, Path(out) / "jobs")
        for i, wave in enumerate(topological_waves(graph)):
            info(f"wave {i + 1}: " + ", ".join(f"{j}{'' if j in todo else ' (finished)'}" for j in wave))
        if args.json:
            emit_json({"graph": {j: {"fn": g["fn"], "deps": g["deps"]} for j, g in graph.items()},
                       "to_run": sorted(todo), "finished": sorted(skipped)})
        return EXIT_OK
    t0 = time.perf_counter()
    info(f"reproduce {args.scenario} ({preset_label(args.preset)}): {len(graph)} jobs, {args.jobs} workers -> {out}")
    summary = run_graph(graph, out, workers=args.jobs, log=info)
    wall = round(time.perf_counter() - t0, 1)
    report = Path(out) / "report.md"
    doc = {"scenario": args.scenario, "preset": preset_label(args.preset), "jobs_total": summary["jobs_total"],
           "jobs_run": summary["jobs_run"], "jobs_skipped": summary["jobs_skipped"], "wall_s": wall,
           "report": str(report), "failed": summary["failed"], "blocked": summary["blocked"]}
    bad = summary["failed"] or summary["blocked"]
    for j, cause in summary["failed"].items():
        info(f"error: job {j} failed: {cause}")
    if summary["blocked"]:
        info(f"not run (a dependency failed): {', '.join(summary['blocked'])}")
    info(f"{summary['jobs_run']} jobs run, {summary['jobs_skipped']} skipped, {wall} s; report: {report}")
    if args.json:
        emit_json(doc)
    return EXIT_FAILED if bad else EXIT_OK
