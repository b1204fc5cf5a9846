"""``npst-robot train``: a Q-network on a behaviour's IRL reward (the work: app/pipeline/train.py)."""

from __future__ import annotations

import sys
from pathlib import Path

from npst_robot.app.cli.options import MAX_EPISODES, count, add_command, behaviour_arg, for_scenario, add_compute_options, compute_from_args
from npst_robot.policies.preset_check import check_preset
from npst_robot.app.output import EXIT_FAILED, EXIT_OK, emit_json, fail, info, progress, usage
from npst_robot.vocab import ARCHS, SCENARIOS


def register(sub) -> None:
    p = add_command(sub, "train", cmd_train, help="train a Q-network (DQN, SQN, DRQN) on a behaviour's IRL reward")
    p.add_argument("--scenario", choices=SCENARIOS, required=True)
    p.add_argument("--behaviour", type=behaviour_arg, metavar="BEHAVIOUR", required=True)
    p.add_argument("--arch", choices=ARCHS, required=True)
    p.add_argument("--preset", default="fast", help="fast (default), paper, or a .toml path")
    p.add_argument("--reward", type=Path, help="IRL output directory (reward.safetensors + irl.json)")
    p.add_argument("--episodes", type=count("--episodes", 1, MAX_EPISODES),
                   help="training episodes (overrides the preset; where the behaviour has a bar, the preset's "
                        "tail and extra episodes still follow)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, help="output directory")
    p.add_argument("--overwrite", action="store_true", help="replace an existing model in --out")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    add_compute_options(p)


def cmd_train(args) -> int:
    """Train one Q-network with Q-learning on the reward MaxEnt Deep IRL learned from a behaviour's
    demonstrations. The reward comes from --reward, else runs/irl/, else the shipped
    models/<scenario>/rewards/, else IRL runs first. Writes model.safetensors, model.json, curve.csv
    and curve.png to --out (default runs/train/<s>-<b>-<arch>/). Then the net plays 10 greedy episodes
    against its behaviour bar (the grid fall bar compares with the content net found in runs/ or
    models/, else with 0 %); the result goes into model.json as training.bar, and exit status is 1
    when it fails its bar (the model is kept, but no command picks it on its own). The reward and
    content net used are printed with their file and origin (shipped or yours). --out is checked
    before any work; if the final write fails the net is saved under runs/rescued/.
    """
    problem = for_scenario(args.behaviour, args.scenario)
    if problem:
        return usage(problem)
    from npst_robot.app.pipeline.train import find_or_learn_reward, train_and_save
    from npst_robot.io import check_output_dir
    from npst_robot.policies.artifacts import describe_reward, run_model_dir
    from npst_robot.policies.checkpoints import CheckpointError
    from npst_robot.policies.compute import set_job_threads
    from npst_robot.policies.qlearning import QLearningConfig, TrainingError, planned_episodes

    try:  # a bad preset or --episodes is bad usage, reported before anything else
        check_preset(args.preset)
        config = QLearningConfig.from_preset(args.preset, args.scenario, args.arch, training_episodes=args.episodes)
    except ValueError as exc:
        return usage(exc)
    try:  # a device or precision this machine lacks: bad environment, exit 2 (docs/usage.md, exit codes)
        compute = compute_from_args(args, args.preset, args.scenario)
    except ValueError as exc:
        return usage(exc)
    set_job_threads(compute)
    out = args.out or run_model_dir(args.scenario, args.behaviour, args.arch)
    try:  # the output folder is checked before any work: writable, and no model replaced without --overwrite
        check_output_dir(out, ["model.safetensors"], overwrite=args.overwrite)
    except OSError as exc:
        return fail(exc)
    try:
        reward, reward_dir = find_or_learn_reward(args.scenario, args.behaviour, args.preset, args.reward, log=info)
    except (ValueError, FileNotFoundError) as exc:
        return fail(exc)
    total = planned_episodes(config, args.scenario, args.behaviour)
    bar = progress(total=total, desc=f"train {args.scenario}/{args.behaviour}/{args.arch}",
                   disable=args.json and not sys.stderr.isatty())

    def on_episode(row):
        if bar.total is not None and bar.n >= bar.total:  # an extra episode while no greedy check has passed
            bar.total += 1
        bar.update(1)
        extra = {"restart": row["attempt"]} if row.get("attempt") else {}
        bar.set_postfix(ret=f"{row['return']:.1f}", win=row["win"], nerv=row["nervous_moves"], **extra)

    try:
        path, result = train_and_save(args.scenario, args.behaviour, args.arch, config, reward, reward_dir, out,
                                      preset=args.preset, seed=args.seed, overwrite=args.overwrite,
                                      progress=on_episode, compute=compute, bar_pending=True)
    except (TrainingError, OSError, ValueError) as exc:  # diverged; an unwritable --out (the net is rescued)
        bar.close()
        return fail(exc)
    bar.close()
    try:
        metrics, check, content = _bar(args, result.net, path)
    except CheckpointError as exc:
        return fail(f"the model is saved at {path}, but its behaviour bar could not be checked: {exc}")
    doc = {"scenario": args.scenario, "behaviour": args.behaviour, "arch": args.arch, "model": str(path),
           **{k: v for k, v in result.summary.items() if k != "config"}, "evaluation": metrics, "bar": check,
           "reward": describe_reward(reward_dir).to_dict(),
           "content_model": content.to_dict() if content is not None else None}
    if args.json:
        emit_json(doc)
    else:
        info(f"wrote {path} ({result.summary['env_steps']} env steps, {result.summary['wall_s']} s)")
        info(", ".join(f"{k}={v:.3g}" for k, v in result.summary.items() if isinstance(v, float)))
        if result.summary.get("selection"):
            info(f"kept: {selection_text(result.summary['selection'])}")
        if check is None:
            info(f"bar: none for {args.scenario}/{args.behaviour}")
        else:
            against = f" (content net: {content.describe()})" if content else ""
            info(f"bar: {check['text']}: {'PASS' if check['passed'] else 'FAIL'}{against}")
    if check is not None and not check["passed"]:
        info(f"error: the {args.scenario}/{args.behaviour}/{args.arch} net failed its behaviour bar "
             f"({check['text']}); the model is kept at {path}")
        return EXIT_FAILED
    return EXIT_OK


def selection_text(sel: dict) -> str:
    """One line on which net training kept (policies/selection.py)."""
    which = "the last net" if sel["selected_episode"] == sel["last_episode"] else f"the net of episode {sel['selected_episode']}"
    extra = f", after {sel['extra_episodes']} extra episodes" if sel["extra_episodes"] else ""
    verdict = "passed" if sel["passes"] else "no check passed; closest to the bar"
    text = (f"{which} ({sel['checks_passed']} of {sel['checks']} greedy checks on validation episodes "
            f"passed{extra}; {verdict})")
    runs = sel.get("attempts") or []
    if len(runs) > 1:  # restarts: the earlier trainings never passed a check
        text += (f", of training {sel['attempt'] + 1} of {len(runs)} (seed {sel['seed']}; "
                 f"{len(runs) - 1} restart{'s' if len(runs) > 2 else ''} after no check passed)")
    return text


def _bar(args, net, path):
    """(metrics, bar, content Artifact used or None) of a freshly trained net; the bar goes into its model.json."""
    from npst_robot.app.pipeline.train import check_and_record_bar, needs_content_net
    from npst_robot.policies.artifacts import resolve_model

    content = None
    if needs_content_net(args.scenario, args.behaviour):
        content = resolve_model(args.scenario, "content", args.arch)
        info(f"content net for the bar: {content.describe() if content else 'none (compares with 0 %)'}")
    metrics, check = check_and_record_bar(args.scenario, args.behaviour, args.arch, net, path,
                                          content_model=content.path if content else None)
    return metrics, check, content
