"""``npst-robot demos list|show|validate``: inspect demonstration files (the tools that change
them, and Minari export and import, are in :mod:`npst_robot.app.cli.demo_edit`)."""

from __future__ import annotations

from pathlib import Path

from npst_robot.app.output import EXIT_FAILED, EXIT_OK, emit_json, fail, info, table
from npst_robot.envs.demos import DemoError, check_location, is_interrupted, list_demo_sets, load_episode
from npst_robot.envs.metrics import episode_metrics
from npst_robot.paths import demos_dir, display_path, user_demos_dir


def register(sub) -> None:
    p = sub.add_parser("demos", help="list, show, validate, edit, export and import demonstrations",
                       description="Inspect, edit and share the demonstrations (shipped: data/demos, read-only; "
                                   "yours: runs/demos). Nothing is deleted outright: rm and mv use the trash, "
                                   "runs/trash/demos/.")
    dsub = p.add_subparsers(dest="demos_command", metavar="ACTION")
    dsub.required = True

    pl = dsub.add_parser("list", help="list demonstration sets",
                         description="List every (scenario, behaviour) set, shipped (data/demos) and yours "
                                     "(runs/demos, where recordings go), with its valid, interrupted and "
                                     "invalid episode counts.")
    pl.add_argument("--root", type=Path, default=None,
                    help="only this demo root (default: both data/demos and runs/demos)")
    pl.add_argument("--json", action="store_true", help="print one JSON document")
    pl.set_defaults(func=cmd_list)

    ps = dsub.add_parser("show", help="show one episode: metadata, metrics and a picture of it",
                         description="Show an episode file's metadata, its metrics and a picture: grid, the "
                                     "path on the canvas; catch, the ball and paddle columns step by step.")
    ps.add_argument("path", type=Path, help="an episode_NNN.json file")
    ps.add_argument("--png", type=Path, default=None, metavar="FILE", help="also draw the picture to a PNG file")
    ps.add_argument("--overwrite", action="store_true", help="replace an existing --png file")
    ps.add_argument("--json", action="store_true", help="print one JSON document")
    ps.set_defaults(func=cmd_show)

    pv = dsub.add_parser("validate", help="validate episode files (schema, checksum, replay)",
                         description="Validate files or folders of episodes: format version, schema, "
                                     "checksum, finite numbers, that each file lies in its own set's "
                                     "folder, and that replaying the actions from the seed reproduces "
                                     "the stored states. Exit status 1 if any is invalid.")
    pv.add_argument("paths", nargs="*", type=Path, help="files or folders (default: data/demos)")
    pv.add_argument("--no-replay", action="store_true", help="skip the replay check")
    pv.add_argument("--json", action="store_true", help="print one JSON document")
    pv.set_defaults(func=cmd_validate)

    from npst_robot.app.cli import demo_edit

    demo_edit.register(dsub)


def cmd_list(args) -> int:
    roots = [args.root] if args.root else [demos_dir(), user_demos_dir()]
    sets = [s for root in roots for s in list_demo_sets(root)]
    if args.json:
        emit_json(sets)
    elif not sets:
        info(f"no demonstration sets under {', '.join(map(str, roots))}")
    else:
        shown = [{**s, "path": display_path(s["path"])} for s in sets]
        print(table(shown, ["origin", "scenario", "behaviour", "episodes", "interrupted", "invalid", "path"]))
        if any(s["invalid"] for s in sets):
            info("invalid files are not counted as episodes: `npst-robot demos validate PATH` says why")
    return EXIT_OK


def _summary(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if not hasattr(v, "shape")}


def cmd_show(args) -> int:
    from npst_robot.envs.episode_view import episode_picture, save_episode_png

    try:
        ep = load_episode(args.path)
    except DemoError as exc:
        return fail(exc)
    metrics = episode_metrics(ep.scenario, ep.states)
    doc = {"path": str(args.path), "scenario": ep.scenario, "behaviour": ep.behaviour, "seed": ep.seed,
           "recorder": ep.recorder, "created_utc": ep.created_utc, "steps": ep.length,
           "duration_s": float(ep.times_s[-1]), "interrupted": is_interrupted(ep), "metrics": _summary(metrics),
           "actions": ep.actions.tolist(), "png": None}
    if args.png is not None:
        try:
            doc["png"] = str(save_episode_png(ep, args.png, overwrite=args.overwrite))
        except OSError as exc:
            return fail(exc)
    if args.json:
        emit_json(doc)
        return EXIT_OK
    for key in ("path", "scenario", "behaviour", "seed", "recorder", "created_utc", "steps", "duration_s",
                "interrupted"):
        print(f"{key:12s} {doc[key]}")
    print("metrics      " + ", ".join(f"{k}={v}" for k, v in doc["metrics"].items()))
    print(episode_picture(ep))
    if doc["png"]:
        info(f"wrote {doc['png']}")
    return EXIT_OK


def _collect(paths: list[Path]) -> list[Path]:
    files = []
    for p in paths or [demos_dir()]:
        if p.is_dir():
            files.extend(sorted(f for f in p.rglob("episode_*.json")  # hidden folders (a merge being built) skipped
                                if not any(part.startswith(".") for part in f.relative_to(p).parts)))
        else:
            files.append(p)
    return files


def cmd_validate(args) -> int:
    files = _collect(args.paths)
    errors = []
    for f in files:
        try:
            check_location(load_episode(f, replay_check=not args.no_replay))
        except DemoError as exc:
            errors.append({"path": str(f), "field": exc.field, "message": str(exc)})
        except Exception as exc:  # noqa: BLE001 - one bad file never aborts the whole set
            errors.append({"path": str(f), "field": "<file>", "message": f"{f}: {type(exc).__name__}: {exc}"})
    ok = not errors and bool(files)
    if not files:
        errors.append({"path": str(args.paths or demos_dir()), "field": "<directory>",
                       "message": "no episode files found"})
    for e in errors:
        info(f"error: INVALID {e['message']}")
    if args.json:
        emit_json({"ok": ok, "episodes": len(files), "errors": errors})
    else:
        info(f"{len(files) - len(errors) if files else 0}/{len(files)} episode files valid")
    return EXIT_OK if ok else EXIT_FAILED
