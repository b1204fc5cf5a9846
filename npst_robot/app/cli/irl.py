"""``npst-robot irl``: learn a reward from demonstrations with MaxEnt Deep IRL."""

from __future__ import annotations

from pathlib import Path

from npst_robot.app.cli.options import add_command, for_scenario, add_compute_options, behaviour_arg, compute_from_args
from npst_robot.policies.preset_check import check_preset
from npst_robot.app.output import EXIT_OK, emit_json, fail, info, progress, table, usage
from npst_robot.envs import SCENARIOS
from npst_robot.envs.demos import DemoError, demo_set_dir, user_demo_set_dir
from npst_robot.io import check_output_dir, write_or_rescue
from npst_robot.paths import demos_dir, display_path
from npst_robot.policies.artifacts import run_reward_dir
from npst_robot.policies.irl import IRLConfig, learn_reward, save_reward
from npst_robot.policies.presets import DEFAULT_PRESET, load_preset



def register(sub) -> None:
    p = add_command(sub, "irl", cmd_irl, help="learn a reward from demonstrations (MaxEnt Deep IRL)")
    p.add_argument("--scenario", required=True, choices=SCENARIOS, help="which scenario")
    p.add_argument("--behaviour", required=True, type=behaviour_arg, metavar="BEHAVIOUR", help="which demo set")
    p.add_argument("--preset", default=DEFAULT_PRESET,
                   help="hyperparameter preset: fast (default), paper or a path to a .toml file")
    p.add_argument("--iterations", type=int, default=None,
                   help="IRL iterations (default: the preset's [irl.iterations] entry)")
    p.add_argument("--seed", type=int, default=0, help="seed of the reward network's initialisation (default: 0)")
    p.add_argument("--demos", type=Path, default=None, metavar="DIR",
                   help="demo root holding <scenario>/<behaviour>/episode_*.json, or a Minari dataset's folder "
                        "(read in place; default: your recordings in runs/demos when the set has any, else the "
                        "shipped data/demos)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: runs/irl/<scenario>-<behaviour>/)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing reward in --out")
    p.add_argument("--include-interrupted", action="store_true",
                   help="also learn from interrupted episodes (cut short by Ctrl-C, an e-stop or the end of input); "
                        "default: left out")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    add_compute_options(p, precision=False)


def default_demos_root(scenario: str, behaviour: str) -> tuple[Path, str]:
    """The demo root ``irl`` reads without --demos, and a note for the user: your recordings of the set
    (runs/demos/<scenario>/<behaviour>/) when there are any, else the shipped ones (data/demos/)."""
    mine = user_demo_set_dir(scenario, behaviour)
    if mine.is_dir() and any(mine.glob("episode_*.json")):
        shipped = demo_set_dir(scenario, behaviour)
        note = (f"; the shipped set {display_path(shipped)} is not mixed in: --demos data/demos learns from it"
                if shipped.is_dir() and any(shipped.glob("episode_*.json")) else "")
        return mine.parent.parent, note
    return demos_dir(), ""


def _shown(n: int) -> list[int]:
    """Which iterations the human summary lists: about ten, always the first and last."""
    step = max(1, n // 10)
    return sorted(set(range(0, n + 1, step)) | {n})


def cmd_irl(args) -> int:
    """Learn the reward R(s) of one (scenario, behaviour) from its demonstrations with Maximum Entropy
    Deep IRL on the behaviour's latent space, and save the reward table and network
    (reward.safetensors + irl.json). Prints the L2 gap between the demos' and the policy's feature
    expectations per iteration (it should fall). Default output: runs/irl/<scenario>-<behaviour>/.
    Every demo is validated and replayed first, and must lie in its own set's folder;
    interrupted episodes are left out unless --include-interrupted. Exit status 1 on invalid
    demos, an unwritable --out, or an existing output without --overwrite; 2 on bad usage
    (unknown or invalid preset).
    """
    problem = for_scenario(args.behaviour, args.scenario)
    if problem:
        return usage(problem)
    if args.iterations is not None and args.iterations < 0:
        return usage("--iterations must be >= 0")
    try:  # a bad preset is bad usage, reported before anything else
        preset = check_preset(load_preset(args.preset))
        config = IRLConfig.from_preset(preset, args.scenario, args.behaviour,
                                       iterations=args.iterations)
        device = compute_from_args(args, preset, args.scenario).torch_device()
    except ValueError as exc:
        return usage(exc)
    out_dir = args.out or run_reward_dir(args.scenario, args.behaviour)
    try:  # writable, and nothing replaced without --overwrite: checked before any work
        check_output_dir(out_dir, ["reward.safetensors", "irl.json"], overwrite=args.overwrite)
    except OSError as exc:
        return fail(exc)
    root, note = default_demos_root(args.scenario, args.behaviour) if args.demos is None else (args.demos, "")
    from npst_robot.envs.datasets import is_minari_dataset

    where = (f"the Minari dataset {display_path(root)}" if is_minari_dataset(root)
             else display_path(demo_set_dir(args.scenario, args.behaviour, root)))
    info(f"demonstrations: {where} "
         f"({'shipped' if Path(root).resolve() == demos_dir().resolve() else 'yours'}; each one validated and "
         f"replayed){note}")
    bar = None

    def on_iteration(rec):
        if bar is not None:
            bar.update(1)
            bar.set_postfix(gap=f"{rec['feature_gap_l2']:.3g}")

    try:
        bar = progress(total=config.iterations + 1, desc=f"irl {args.scenario}/{args.behaviour}",
                       leave=False)
        result = learn_reward(args.scenario, args.behaviour, preset=preset,
                              iterations=args.iterations, demos_root=root, seed=args.seed,
                              progress=on_iteration, include_interrupted=args.include_interrupted,
                              device=device)
    except (DemoError, ValueError) as exc:
        return fail(exc)
    finally:
        if bar is not None:
            bar.close()
    for f in result.excluded_demos:
        info(f"left out (interrupted episode; --include-interrupted uses it): {f}")
    try:  # an unwritable folder never loses the reward: it goes to runs/rescued/ and the error says so
        out_dir = write_or_rescue(lambda d: save_reward(result, d, overwrite=args.overwrite), out_dir,
                                  f"irl-{args.scenario}-{args.behaviour}")
    except OSError as exc:
        return fail(exc)
    gaps = result.feature_gap_l2
    n = result.config.iterations
    if args.json:
        emit_json({
            "scenario": result.scenario, "behaviour": result.behaviour, "preset": result.preset,
            "iterations": n, "feature_gap_l2": gaps,
            "reward_min": float(result.reward.min()), "reward_max": float(result.reward.max()),
            "out_dir": str(out_dir), "demo_files": [d["file"] for d in result.demo_files],
            "excluded_demos": result.excluded_demos,
        })
        return EXIT_OK
    _print_summary(result, out_dir)
    return EXIT_OK


def _print_summary(result, out_dir: Path) -> None:
    """The human summary: about ten iterations as a table, the gap's fall, the files written."""
    gaps = result.feature_gap_l2
    n = result.config.iterations
    rows = []
    for i in _shown(n):
        h = result.history[i]
        rows.append({"iteration": i, "feature_gap_l2": h["feature_gap_l2"],
                     "demo_features": " ".join(f"{v:.3f}" for v in h["feature_expectation_demo"]),
                     "policy_features": " ".join(f"{v:.3f}" for v in h["feature_expectation_policy"]),
                     "reward_range": f"[{h['reward_min']:.3f}, {h['reward_max']:.3f}]"})
    info(f"MaxEnt Deep IRL {result.scenario}/{result.behaviour}: preset {result.preset}, "
         f"{n} iterations, {result.n_states} latent states, horizon {result.horizon}, "
         f"features {', '.join(result.feature_names)}")
    info(table(rows, ["iteration", "feature_gap_l2", "demo_features", "policy_features",
                      "reward_range"]))
    ratio = gaps[-1] / gaps[0] if gaps[0] > 0 else float("nan")
    info(f"feature gap {gaps[0]:.4g} -> {gaps[-1]:.4g} ({100 * ratio:.2g} % of the start)")
    info(f"wrote {out_dir / 'reward.safetensors'} and {out_dir / 'irl.json'}")
