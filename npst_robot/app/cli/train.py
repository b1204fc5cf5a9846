"""``npst-robot train`` and ``npst-robot evaluate``: Q-networks on IRL rewards."""

from __future__ import annotations

import sys
from pathlib import Path

from npst_robot.app.output import emit_json, info, progress, table
from npst_robot.vocab import ARCHS, BEHAVIOURS, SCENARIOS


def register(sub) -> None:
    p = sub.add_parser(
        "train", help="train a Q-network (DQN, SQN, DRQN) on a behaviour's IRL reward",
        description="Train one Q-network with Q-learning on the reward MaxEnt Deep IRL learned from a "
                    "behaviour's demonstrations. The reward comes from --reward, else runs/irl/, else the "
                    "shipped models/<scenario>/rewards/, else IRL runs first. Writes model.safetensors, "
                    "model.json, curve.csv and curve.png to --out (default runs/train/<s>-<b>-<arch>/).")
    p.add_argument("--scenario", choices=SCENARIOS, required=True)
    p.add_argument("--behaviour", choices=BEHAVIOURS, required=True)
    p.add_argument("--arch", choices=ARCHS, required=True)
    p.add_argument("--preset", default="fast", help="fast (default), paper, or a .toml path")
    p.add_argument("--reward", type=Path, help="IRL output directory (reward.safetensors + irl.json)")
    p.add_argument("--episodes", type=int, help="training episodes (overrides the preset)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, help="output directory")
    p.add_argument("--overwrite", action="store_true", help="replace an existing model in --out")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=cmd_train)

    e = sub.add_parser(
        "evaluate", help="the paper's tables: vanilla content, vanilla style and NPST generated rows",
        description="Without --vanilla: for each style and architecture, the paper's three rows (vanilla "
                    "content, vanilla style, NPST generated) with L_content, L_style, nervous moves, average "
                    "steps and partial wins (grid) and wins, over --repetitions episodes and NPST runs "
                    "(seeds 0..N-1); writes Markdown and CSV tables (also next to the paper's numbers), "
                    "rows.json and the figures to --out. With --vanilla (implied by --behaviour or --seeds): "
                    "play greedy episodes with each trained network and check it against its behaviour bar; "
                    "exit status 1 if a bar fails.")
    e.add_argument("--scenario", choices=SCENARIOS, required=True)
    e.add_argument("--vanilla", action="store_true",
                   help="the vanilla nets' behaviour report and bars (the command's former default)")
    e.add_argument("--behaviour", choices=BEHAVIOURS, action="append",
                   help="--vanilla: behaviours to evaluate (repeatable; default all)")
    e.add_argument("--arch", choices=ARCHS, action="append",
                   help="architectures (repeatable; default all)")
    e.add_argument("--seeds", type=int, help="--vanilla: episodes, seeds 0..N-1 (default 10)")
    e.add_argument("--shipped", action="store_true", help="use models/ even where runs/train/ has a model")
    e.add_argument("--json", action="store_true", help="print one JSON document")
    from npst_robot.app.cli.npst import add_evaluate_arguments

    add_evaluate_arguments(e)
    e.set_defaults(func=cmd_evaluate)


def _reward(args):
    from npst_robot.policies.irl import learn_reward, load_reward, save_reward
    from npst_robot.policies.artifacts import find_reward, run_reward_dir

    directory = args.reward or find_reward(args.scenario, args.behaviour)
    if directory is None:
        info(f"no IRL reward for {args.scenario}/{args.behaviour} yet: running IRL ({args.preset})")
        result = learn_reward(args.scenario, args.behaviour, preset=args.preset, progress=True)
        directory = save_reward(result, run_reward_dir(args.scenario, args.behaviour))
    return load_reward(directory), Path(directory)


def cmd_train(args) -> int:
    import torch

    from npst_robot.policies.qlearning import QLearningConfig, TrainingError
    from npst_robot.policies.artifacts import run_model_dir

    torch.set_num_threads(1)
    out = args.out or run_model_dir(args.scenario, args.behaviour, args.arch)
    if (out / "model.safetensors").exists() and not args.overwrite:
        info(f"error: {out / 'model.safetensors'} exists; pass --overwrite to replace it")
        return 1
    try:
        config = QLearningConfig.from_preset(args.preset, args.scenario, training_episodes=args.episodes)
        reward, reward_dir = _reward(args)
    except (ValueError, FileNotFoundError) as exc:
        info(f"error: {exc}")
        return 1
    if (reward.scenario, reward.behaviour) != (args.scenario, args.behaviour):
        info(f"error: {reward_dir} is the reward of {reward.scenario}/{reward.behaviour}, "
             f"not {args.scenario}/{args.behaviour}")
        return 1
    total = config.exploration_episodes + config.training_episodes
    bar = progress(total=total, desc=f"train {args.scenario}/{args.behaviour}/{args.arch}",
                   disable=args.json and not sys.stderr.isatty())

    def on_episode(row):
        bar.update(1)
        bar.set_postfix(ret=f"{row['return']:.1f}", win=row["win"], nerv=row["nervous_moves"])

    try:
        path, result = train_and_save(args.scenario, args.behaviour, args.arch, config, reward, reward_dir, out,
                                      preset=args.preset, seed=args.seed, overwrite=args.overwrite,
                                      progress=on_episode)
    except TrainingError as exc:
        bar.close()
        info(f"error: {exc}")
        return 1
    bar.close()
    doc = {"scenario": args.scenario, "behaviour": args.behaviour, "arch": args.arch, "model": str(path),
           **{k: v for k, v in result.summary.items() if k != "config"}}
    if args.json:
        emit_json(doc)
    else:
        info(f"wrote {path} ({result.summary['env_steps']} env steps, {result.summary['wall_s']} s)")
        info(", ".join(f"{k}={v:.3g}" for k, v in result.summary.items() if isinstance(v, float)))
    return 0


def train_and_save(scenario: str, behaviour: str, arch: str, config, reward, reward_dir: Path, out: Path,
                   preset="fast", seed: int = 0, overwrite: bool = False, progress=None):
    """Train one Q-network on a loaded reward and write model.safetensors/.json, curve.csv/.png to ``out``.

    ``config`` is a QLearningConfig, ``reward`` a RewardTable (irl.load_reward). Returns
    (model path, TrainResult); raises TrainingError, and CheckpointError on an existing
    model without ``overwrite``. Shared by ``npst-robot train`` and ``npst-robot reproduce``.
    """
    from npst_robot.envs import make_env
    from npst_robot.policies.checkpoints import save_checkpoint
    from npst_robot.policies.qlearning import train_qnet, write_curve
    from npst_robot.policies.qnets import default_frames

    result = train_qnet(scenario, behaviour, arch, reward.reward, bool(reward.demos_terminate), config,
                        seed=seed, progress=progress)
    env = make_env(scenario)
    size = env.observation_space.shape[-1]
    meta = {"arch": arch, "scenario": scenario, "behaviour": behaviour,
            "obs_shape": [default_frames(arch), size, size], "n_actions": int(env.action_space.n),
            "preset": config_name(preset), "seed": seed,
            "reward_source": {"directory": _display(reward_dir),
                              "reward_sha256": reward.metadata.get("reward_sha256"),
                              "demos_terminate": reward.demos_terminate},
            "training": result.summary}
    path = save_checkpoint(result.net, Path(out) / "model", meta, overwrite=overwrite)
    write_curve(result.curve, Path(out) / "curve.csv", Path(out) / "curve.png",
                title=f"{scenario}/{behaviour}/{arch} ({meta['preset']})")
    return path, result


def config_name(preset) -> str:
    return Path(preset).stem if str(preset).endswith(".toml") else str(preset)


def _display(p: Path) -> str:
    from npst_robot.paths import project_root

    try:
        return str(Path(p).resolve().relative_to(project_root()))
    except ValueError:
        return str(p)


def cmd_evaluate(args) -> int:
    if not (args.vanilla or args.behaviour or args.seeds is not None):
        from npst_robot.app.cli.npst import evaluate_npst

        return evaluate_npst(args)
    import torch

    from npst_robot.policies.checkpoints import CheckpointError, load_checkpoint
    from npst_robot.policies.eval.evaluate import bar_check, evaluate_net
    from npst_robot.policies.artifacts import find_model

    torch.set_num_threads(1)
    rows, failed, missing = [], False, []
    for behaviour in args.behaviour or BEHAVIOURS:
        for arch in args.arch or ARCHS:
            path = find_model(args.scenario, behaviour, arch, prefer_shipped=args.shipped)
            if path is None:
                missing.append(f"{behaviour}-{arch}")
                continue
            try:
                ckpt = load_checkpoint(path, arch=arch, scenario=args.scenario, behaviour=behaviour)
            except CheckpointError as exc:
                info(f"error: {exc}")
                return 1
            res = evaluate_net(ckpt.net, arch, args.scenario, range(10 if args.seeds is None else args.seeds))
            check = bar_check(args.scenario, behaviour, res)
            row = {"scenario": args.scenario, "behaviour": behaviour, "arch": arch,
                   "row": f"vanilla_{behaviour}", "model": _display(path),
                   **{k: v for k, v in res.items() if not hasattr(v, "shape")}}
            if check is not None:
                row["bar"] = check
                failed |= not check["passed"]
            rows.append(row)
    if missing:
        info(f"no trained model for: {', '.join(missing)} (train them with `npst-robot train`)")
    if args.json:
        emit_json(rows)
    else:
        cols = ["behaviour", "arch", "wins_pct", "nervous_moves", "average_steps"]
        cols += ["partial_wins_pct", "bottom_row_pct", "mean_row"] if args.scenario == "grid" else ["mean_paddle"]
        shown = [{**r, "bar": ("PASS" if r["bar"]["passed"] else "FAIL") if "bar" in r else "-"} for r in rows]
        print(table(shown, cols + ["bar"]))
    return 1 if failed or not rows else 0
