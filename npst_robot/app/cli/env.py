"""``npst-robot env play``: a quick look at a scenario in the terminal; ``env paths``: where files live."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from npst_robot.app.output import EXIT_OK, emit_json, fail, usage
from npst_robot.envs import SCENARIOS, make_env
from npst_robot.envs.metrics import episode_metrics


def register(sub) -> None:
    p = sub.add_parser("env", help="look at the scenarios' environments; where the files live",
                       description="Play a scenario in the terminal (ANSI rendering), or print where the "
                                   "shipped files and your data live.")
    esub = p.add_subparsers(dest="env_command", metavar="ACTION")
    esub.required = True
    pp = esub.add_parser(
        "play", help="play one episode and print its frames",
        description="Play one episode with random actions, a fixed key string, or a demo's actions, "
                    "printing each frame as text, then the episode's metrics.")
    pp.add_argument("--scenario", choices=SCENARIOS, default=None,
                    help="grid (default) or catch; with --demo, the demo's own (a different one is an error)")
    pp.add_argument("--policy", choices=["random", "keys", "demo"], default="random",
                    help="random actions, --keys, or the actions of --demo")
    pp.add_argument("--keys", default="",
                    help="actions as digits (grid: 0 up 1 down 2 left 3 right; catch: 0 stay 1 left 2 right)")
    pp.add_argument("--demo", type=Path, help="episode file whose actions to replay")
    pp.add_argument("--seed", type=int, default=0)
    pp.add_argument("--delay", type=float, default=0.0, help="seconds between frames")
    pp.add_argument("--quiet", action="store_true", help="print only the last frame")
    pp.add_argument("--json", action="store_true", help="print the metrics as one JSON document")
    pp.set_defaults(func=cmd_play)
    pa = esub.add_parser(
        "paths", help="where the shipped files and your data live, and why",
        description="Print the folders npst-robot reads (the shipped config, demonstrations and models) "
                    "and writes (runs/: trained nets, run folders, your recordings, the trash), and what "
                    "chose each: NPST_ROBOT_HOME, the source checkout, or the installed package for the "
                    "shipped files; NPST_ROBOT_DATA, beside them, or the platform data folder for yours.")
    pa.add_argument("--json", action="store_true", help="print one JSON document")
    pa.set_defaults(func=cmd_paths)


def cmd_play(args) -> int:
    scenario, seed = args.scenario or "grid", args.seed
    actions = None
    if args.demo is not None and args.policy != "demo":
        if args.policy != "random":
            return usage(f"--demo replays a demo's actions; it does not go with --policy {args.policy}")
        args.policy = "demo"  # --demo alone means: replay it
    if args.policy == "demo":
        if args.demo is None:
            return usage("--policy demo needs --demo PATH")
        from npst_robot.envs.demos import DemoError, load_episode

        try:
            ep = load_episode(args.demo)
        except DemoError as exc:
            return fail(exc)
        if args.scenario is not None and args.scenario != ep.scenario:
            return usage(f"--scenario {args.scenario}, but {args.demo} is a {ep.scenario} episode "
                         f"(leave --scenario out to play it)")
        scenario, seed, actions = ep.scenario, ep.seed, list(ep.actions)
    elif args.policy == "keys":
        try:
            actions = [int(ch) for ch in args.keys if not ch.isspace()]
        except ValueError:
            return usage(f"--keys must be digits, got {args.keys!r}")
    env = make_env(scenario, render_mode="ansi")
    n_actions = env.action_space.n
    if actions is not None and any(not 0 <= a < n_actions for a in actions):
        return usage(f"actions for {scenario} must be in 0..{n_actions - 1}")
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    states = [env.unwrapped.state.to_array()]
    out = sys.stderr if args.json else sys.stdout
    done, t = False, 0
    while not done:
        if actions is not None:
            if t >= len(actions):
                break
            a = actions[t]
        else:
            a = int(rng.integers(n_actions))
        _, _, term, trunc, _ = env.step(a)
        states.append(env.unwrapped.state.to_array())
        done, t = term or trunc, t + 1
        if not args.quiet:
            print(f"step {t}\n{env.render()}", file=out)
            if args.delay:
                time.sleep(args.delay)
    if args.quiet:
        print(env.render(), file=out)
    metrics = {k: v for k, v in episode_metrics(scenario, states).items() if not hasattr(v, "shape")}
    metrics["scenario"] = scenario
    if args.json:
        emit_json(metrics)
    else:
        print(", ".join(f"{k}={v}" for k, v in metrics.items()), file=out)
    return EXIT_OK


def cmd_paths(args) -> int:
    from npst_robot import paths

    doc = {
        "shipped": {"root": str(paths.project_root()), "chosen_by": paths.root_origin(),
                    "config": str(paths.config_dir()), "demos": str(paths.demos_dir()),
                    "models": str(paths.models_dir())},
        "user": {"home": str(paths.user_data_home()), "chosen_by": paths.user_data_origin(),
                 "runs": str(paths.runs_dir()), "demos": str(paths.user_demos_dir()),
                 "trash": str(paths.runs_dir("trash"))},
    }
    if args.json:
        emit_json(doc)
        return EXIT_OK
    for part, title in (("shipped", "shipped (read)"), ("user", "your data (written)")):
        print(f"{title}: chosen by {doc[part]['chosen_by']}")
        for key, value in doc[part].items():
            if key != "chosen_by":
                print(f"  {key:7s} {value}")
    return EXIT_OK
