"""``npst-robot transfer``: one NPST run (the work: app/pipeline/evaluate.py)."""

from __future__ import annotations

import sys
from pathlib import Path

from npst_robot.app.cli.options import add_command, for_scenario, style_arg, add_compute_options, add_strength_options, check_strength_args, \
    compute_from_args
from npst_robot.policies.preset_check import check_preset
from npst_robot.app.output import EXIT_OK, emit_json, fail, info, progress, usage
from npst_robot.paths import runs_dir
from npst_robot.vocab import ARCHS, SCENARIOS


def register(sub) -> None:
    p = add_command(sub, "transfer", cmd_transfer, help="NPST: generate a policy doing the content in a style")
    p.add_argument("--scenario", choices=SCENARIOS, required=True)
    p.add_argument("--style", type=style_arg, metavar="STYLE", required=True)
    p.add_argument("--arch", choices=ARCHS, required=True)
    p.add_argument("--preset", default="fast", help="fast (default), paper, paper-literal, or a .toml path")
    p.add_argument("--seed", type=int, default=0, help="env seed (catch: the ball; grid: no effect)")
    p.add_argument("--content", type=Path, help="content model.safetensors")
    p.add_argument("--style-model", type=Path, help="style model.safetensors")
    p.add_argument("--shipped", action="store_true", help="use models/ even where runs/train/ has a model")
    p.add_argument("--out", type=Path, help="output directory")
    p.add_argument("--overwrite", action="store_true", help="replace an existing generated model in --out")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    add_compute_options(p, precision=False)
    p.add_argument("--epsilon", type=float, default=0.0,
                   help="act epsilon-greedily, generator seeded by --seed (default 0 = greedy, the paper's loop)")
    p.add_argument("--start", type=int, nargs=2, metavar=("ROW", "COL"), help="grid: start cell (default: row 8, col 0)")
    add_strength_options(p)


def cmd_transfer(args) -> int:
    """Run Neural Policy Style Transfer (the paper's Algorithm 1) for one episode: G starts as the
    style net S; each step G acts greedily, takes a content step toward the content net C's Q-values
    and a style step toward S's weights. Writes the generated net (model.safetensors + model.json),
    the per-step log (log.csv), the loss curves (losses.png) and Q-value bars (qvalues.png) to --out
    (default runs/transfer/<scenario>-<style>-<arch>-seed<N>/). The nets come from
    --content/--style-model, else runs/train/, else the shipped models/.
    """
    problem = for_scenario(args.style, args.scenario)
    if problem:
        return usage(problem)
    import torch

    from npst_robot.app.pipeline.evaluate import load_pair, transfer_and_save
    from npst_robot.io import check_output_dir
    from npst_robot.policies.artifacts import describe_model
    from npst_robot.policies.checkpoints import CheckpointError
    from npst_robot.policies.npst import NPSTConfig, NPSTError

    torch.set_num_threads(1)
    if not 0.0 <= args.epsilon <= 1.0:
        return usage(f"--epsilon must be in [0, 1], got {args.epsilon}")
    if args.start is not None and args.scenario != "grid":
        return usage(f"--start applies to grid only, got --scenario {args.scenario}")
    try:  # a bad preset is bad usage, reported before anything else
        check_preset(args.preset)
        check_strength_args(args)
        config = NPSTConfig.from_preset(args.preset, args.scenario, style=args.style, arch=args.arch)
    except ValueError as exc:
        return usage(exc)
    out = args.out or runs_dir("transfer", f"{args.scenario}-{args.style}-{args.arch}-seed{args.seed}")
    try:  # a device this machine lacks: bad environment, exit 2
        device = compute_from_args(args, args.preset, args.scenario).torch_device()
    except ValueError as exc:
        return usage(exc)
    try:  # writable, and no generated net replaced without --overwrite: checked before any work
        check_output_dir(out, ["model.safetensors"], overwrite=args.overwrite)
        c, s = load_pair(args.scenario, args.style, args.arch, args.content, args.style_model, args.shipped)
    except (ValueError, OSError) as exc:  # CheckpointError and NPSTError are ValueErrors
        return fail(exc)
    if args.start is not None:  # a start outside the grid fails now, not after the strength search
        from npst_robot.envs import make_env

        try:
            make_env("grid").reset(options={"start": tuple(args.start)})
        except ValueError as exc:
            return fail(exc)
    models = {"content": describe_model(c.path), "style": describe_model(s.path)}
    for role, artifact in models.items():
        info(f"{role} net: {artifact.describe()}")
    quiet = args.json and not sys.stderr.isatty()
    try:
        choice = _strength(args, c, s, config, device, quiet)
    except ValueError as exc:  # --strength where the preset's style step has no strength
        return usage(exc)
    info(f"strength: {choice.reason}")
    config = choice.apply(config)
    bar = progress(desc=f"npst {args.scenario}/{args.style}/{args.arch}", disable=quiet)

    def on_step(step, rows):
        bar.update(1)
        bar.set_postfix(l_content=f"{rows['l_content'][-1]:.3g}", l_style=f"{rows['l_style'][-1]:.3g}")

    try:
        path, res, meta = transfer_and_save(args.scenario, args.style, args.arch, config, c, s, out,
                                            preset=args.preset, seed=args.seed, overwrite=args.overwrite,
                                            progress=on_step, epsilon=args.epsilon,
                                            start=None if args.start is None else tuple(args.start),
                                            device=device, strength=choice)
    except (ValueError, CheckpointError, OSError) as exc:  # NPSTError; a start outside the grid; unwritable --out
        bar.close()
        return fail(exc)
    bar.close()
    m = res.metrics
    if args.json:
        emit_json({**_document(args, path, res, meta, out), "models": {k: a.to_dict() for k, a in models.items()},
                   "strength": choice.summary()})
    else:
        info(f"wrote {path}, log.csv, losses.png, qvalues.png")
        info(f"steps {m['steps']}, win {m['win']}, nervous moves {m['nervous_moves']}, "
             f"L_content {res.summary['l_content']:.4g}, L_style {res.summary['l_style']:.4g}")
    return EXIT_OK


def _strength(args, c, s, config, device, quiet: bool):
    """The pair's StrengthChoice (policies/strength.py), with a progress bar while it is searched."""
    from npst_robot.policies.strength import resolve_strength

    bars = []

    def tick(done, total, value):
        if not bars:
            bars.append(progress(total=total, desc=f"strength {args.style}/{args.arch}", disable=quiet))
        bars[0].update(1)
        bars[0].set_postfix(value=f"{value:g}")

    try:
        return resolve_strength(c, s, args.arch, args.scenario, args.style, config, args.preset,
                                keep_task=args.keep_task, strength=args.strength, device=device, progress=tick)
    finally:
        for b in bars:
            b.close()


def _document(args, path: Path, res, meta, out: Path) -> dict:
    """The --json document of one transfer."""
    m = res.metrics
    return {"scenario": args.scenario, "style": args.style, "arch": args.arch, "seed": args.seed,
            "preset": meta.preset, "steps": m["steps"], "win": m["win"],
            "partial_win": m.get("partial_win"), "nervous_moves": m["nervous_moves"],
            "l_content_mean": res.summary["l_content"], "l_style_mean": res.summary["l_style"],
            "final_style_distance": res.summary["final_style_distance"], "wall_s": res.summary["wall_s"],
            "l_content_after_style_mean": res.summary["l_content_after_style"], "epsilon": args.epsilon,
            "random_actions": res.summary["random_actions"],
            "model": str(path), "log_csv": str(out / "log.csv"), "loss_png": str(out / "losses.png"),
            "qvalues_png": str(out / "qvalues.png")}
