"""``npst-robot replay``: play a recorded demonstration or a finished run's trace on the arm."""

from __future__ import annotations

from pathlib import Path

from npst_robot.app.cli.options import add_backend_options, add_command, backend_missing, rig_config_from_args
from npst_robot.app.output import EXIT_FAILED, EXIT_OK, emit_json, fail, info, usage


def register(sub) -> None:
    p = add_command(sub, "replay", cmd_replay,
                    help="play a recorded grid demonstration or a run's trace on the arm (any backend)")
    p.add_argument("file", type=Path, help="episode_NNN.json of a grid demo set, or a run folder / its trace.csv")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document: the cells reached against the recorded ones")
    add_backend_options(p)


def cmd_replay(args) -> int:
    """Play the actions of FILE again on the arm: a grid demonstration (episode_NNN.json) or a finished
    run (its folder or trace.csv). Every step is a move of the embodied grid env through the same
    guarded Cartesian streamer as `run` and `record`. Reports how many steps reached the cell they
    reached when recorded (--json lists both). The arm is stopped, disabled and disconnected at the
    end; Ctrl-C stops it at once. Exit status: 0 every step reached its recorded cell, 1 a mismatch,
    a backend failure or an unreadable file, 130 Ctrl-C.
    """
    from npst_robot.app.pipeline.replay import ReplayError, load_source, replay

    missing = backend_missing(args)
    if missing is not None:
        return missing
    try:
        source = load_source(args.file)
    except ReplayError as exc:
        return fail(exc)
    try:
        report = replay(source, rig_config_from_args(args))
    except Exception as exc:  # noqa: BLE001 - opening the backend (missing YARP, no CAN bus, ...)
        return fail(f"cannot open the {args.backend} arm: {type(exc).__name__}: {exc}", kind=type(exc).__name__)
    doc = report.to_dict()
    if args.json:
        emit_json(doc)
    else:
        info(f"replayed {doc['steps']} of {doc['recorded_steps']} steps of {source.path} on {args.backend}: "
             f"{doc['matches']} reached their recorded cell [{doc['status']}"
             + (f": {doc['cause']}" if doc["cause"] else "") + "]")
        for m in doc["mismatches"][:10]:
            info(f"  step {m['step']}: reached {tuple(m['reached'])}, recorded {tuple(m['recorded'])}")
    if report.status == "interrupted":
        return 130
    return EXIT_OK if doc["all_match"] and report.status == "complete" else EXIT_FAILED
