"""``npst-robot record``: a line-based keyboard recorder for one demonstration.

Type moves and press Enter; each character is one step:

    grid:   w up, s down, a left, d right
    catch:  a left, d right, . (or space) stay

``q`` ends early. An episode that ends early (``q``, end of input, Ctrl-C, a
backend failure) is kept, marked interrupted. The TUI's Record screen
(``npst-robot tui``) is the comfortable way to record.
"""

from __future__ import annotations

import sys
from pathlib import Path

from npst_robot.app.cli.options import add_command, NO_BACKEND, behaviour_arg, for_scenario, add_backend_options, backend_missing, check_config_files, \
    rig_config_from_args
from npst_robot.app.output import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, emit_json, fail, info, usage
from npst_robot.paths import display_path
from npst_robot.vocab import SCENARIOS

KEYMAPS = {"grid": {"w": 0, "s": 1, "a": 2, "d": 3}, "catch": {".": 0, " ": 0, "a": 1, "d": 2}}


def register(sub) -> None:
    p = add_command(sub, "record", cmd_record, help="record one demonstration from the keyboard (line-based; the TUI is the full UI)")
    p.add_argument("--scenario", choices=SCENARIOS, required=True)
    p.add_argument("--behaviour", type=behaviour_arg, metavar="BEHAVIOUR", required=True)
    p.add_argument("--seed", type=int, default=0, help="env seed (catch: the ball's column)")
    p.add_argument("--recorder", default="keyboard", help="who records (stored in the file)")
    p.add_argument("--out", type=Path, help="demo folder (default runs/demos/<scenario>/<behaviour>/, your recordings; "
                                            "the shipped data/demos/ only when you name it)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    add_backend_options(p, with_none=True)


def open_env(scenario: str, backend: str, args):
    """The env to record on: the bare env, or the embodied grid env on an arm."""
    if backend == NO_BACKEND:
        return None
    if scenario != "grid":
        raise ValueError("the robot backends drive the grid scenario only (catch records on the bare env)")
    from npst_robot.app.pipeline.embodied import open_embodied

    return open_embodied(rig_config_from_args(args))


def cmd_record(args, stdin=None) -> int:
    """Record one demonstration episode by typing moves, one character per step, Enter to apply a line
    (grid: w/s/a/d = up/down/left/right; catch: a/d = left/right, '.' = stay; q = stop). With
    --backend sim|mujoco|yarp|can (grid only) every step moves TEO's arm and the joint states are stored
    too. The episode goes to the next free episode_NNN.json of --out (default
    runs/demos/<scenario>/<behaviour>/: your recordings stay apart from the shipped data/demos/;
    `npst-robot irl` learns from them); nothing is overwritten. An episode cut
    short (q, end of input, Ctrl-C, a backend failure) is kept, marked interrupted (irl leaves such
    episodes out unless --include-interrupted). If --out cannot be written the episode is saved
    under runs/rescued/ and the error names the file.
    """
    from npst_robot.app.pipeline.embodied import BackendFailure
    from npst_robot.app.recorder import EpisodeRecorder, recover_journals

    from npst_robot.envs.demos import user_demo_set_dir
    from npst_robot.io import check_output_dir, defer_interrupts, write_or_rescue

    stdin = stdin or sys.stdin
    if stdin is None or getattr(stdin, "closed", False):
        return usage("record reads the moves from standard input, which is closed; run it in a terminal "
                     "or pipe the keys in (the TUI, `npst-robot tui`, records with the arrow keys)")
    problem = for_scenario(args.behaviour, args.scenario)
    if problem:
        return usage(problem)
    out = args.out or user_demo_set_dir(args.scenario, args.behaviour)
    missing = backend_missing(args)
    if missing is not None:
        return missing
    try:
        if args.backend != NO_BACKEND:
            check_config_files(args)
    except ValueError as exc:
        return usage(exc)
    try:  # before anyone types a move: the folder can take the episode
        check_output_dir(out)
    except OSError as exc:
        return fail(exc)
    try:  # an earlier recording that died mid-episode (its journal) is saved first, marked interrupted
        for journal, saved in recover_journals(out):
            info(f"recovered an episode cut off by a crash ({journal.name}): saved as {saved}, marked interrupted")
    except (OSError, ValueError) as exc:
        return fail(f"{out}: a journal of an earlier recording cannot be recovered: {exc}")
    existing = sorted(Path(out).glob("episode_*.json")) if Path(out).is_dir() else []
    if existing:  # a session resumed: the new episode goes after the last one, nothing renumbered
        from npst_robot.envs.demos import next_episode_path

        info(f"continuing {display_path(out)}: {len(existing)} episodes there (last {existing[-1].name}); this one will be "
             f"{next_episode_path(out).name}")
    try:
        env = open_env(args.scenario, args.backend, args)
    except ValueError as exc:
        return usage(exc)
    except Exception as exc:  # noqa: BLE001 - missing backend software, no robot
        return fail(f"cannot open the {args.backend} arm: {type(exc).__name__}: {exc}", kind=type(exc).__name__)
    rec = EpisodeRecorder(args.scenario, args.behaviour, args.seed, recorder=args.recorder, env=env,
                          extra={"backend": args.backend}, journal_dir=out)  # every step journaled as typed
    keys = KEYMAPS[args.scenario]
    status, cause = "complete", None
    try:
        rec.reset()
        info(f"recording {args.scenario}/{args.behaviour} (seed {args.seed}); keys: "
             + ", ".join(f"{k!r}" for k in keys) + ", q = stop")
        _show(rec)
        while not rec.done:
            line = stdin.readline()
            if not line:
                status = "interrupted"
                break
            if line.strip().lower() == "q":
                status = "interrupted"
                break
            for ch in line.rstrip("\n").lower():
                if ch not in keys:
                    continue
                rec.step(keys[ch])
                if rec.done:
                    break
            _show(rec)
    except KeyboardInterrupt:
        status, cause = "interrupted", "Ctrl-C"
    except BackendFailure as err:
        status, cause = "failed", str(err)
    finally:
        if env is not None:
            env.stop_arm()
            env.close()
    if rec.length == 0:
        rec.discard()  # its journal holds no step
        if cause == "Ctrl-C":
            return fail("interrupted before any move; no file written", EXIT_INTERRUPTED, kind="interrupted")
        return fail("nothing recorded; no file written")
    steps = rec.length
    try:  # an unwritable folder never loses the typed episode: it goes to runs/rescued/, the error says where
        with defer_interrupts(reraise=False):  # a Ctrl-C now cannot lose the episode
            path = write_or_rescue(lambda d: rec.save(directory=d, interrupted=status != "complete"), out,
                                   f"record-{args.scenario}-{args.behaviour}")
    except OSError as exc:
        return fail(exc)
    doc = {"scenario": args.scenario, "behaviour": args.behaviour, "backend": args.backend, "seed": args.seed,
           "steps": steps, "path": str(path), "status": status, "cause": cause}
    if args.json:
        emit_json(doc)
    else:
        info(f"wrote {display_path(path)} ({doc['steps']} steps, {status})")
    if cause == "Ctrl-C":
        return EXIT_INTERRUPTED
    return EXIT_FAILED if status == "failed" else EXIT_OK


def _show(rec) -> None:
    frame = rec.env.unwrapped.render() if rec.env.unwrapped.render_mode == "ansi" else None
    state = rec.env.unwrapped.state
    info(f"step {rec.length}: {state}" if frame is None else frame)
