"""``npst-robot demos rm|restore|trim|mv|merge|export|import``: change and share demonstration folders.

Nothing is deleted outright (rm and mv move files to the trash, ``runs/trash/demos/``,
where ``demos restore`` finds them), every write is atomic and validated, and the
shipped ``data/demos/`` is read-only unless ``--allow-shipped``. A bad input is named
(file, episode or field) and nothing is written.
"""

from __future__ import annotations

from pathlib import Path

from npst_robot.app.output import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, emit_json, fail, info, table, usage
from npst_robot.envs.demos import DemoError, load_episode, verify_replay
from npst_robot.paths import display_path, user_demos_dir
from npst_robot.app.cli.options import behaviour_arg


def _common(p, trash: bool = True, shipped: bool = True) -> None:
    if trash:
        p.add_argument("--trash", type=Path, default=None, metavar="DIR",
                       help="trash folder (default runs/trash/demos/)")
    if shipped:
        p.add_argument("--allow-shipped", action="store_true",
                       help="allow changing the shipped demonstrations in data/demos/ (read-only otherwise)")
    p.add_argument("--json", action="store_true", help="print one JSON document")


def register(dsub) -> None:
    p = dsub.add_parser("rm", help="move episodes to the trash (restorable)",
                        description="Move episode files to the trash (runs/trash/demos/, or --trash): nothing "
                                    "is deleted, `npst-robot demos restore` brings them back. Every file is "
                                    "checked first (it must be an episode, not a shipped one unless "
                                    "--allow-shipped); if one fails, none is moved.")
    p.add_argument("episodes", nargs="+", type=Path, metavar="EPISODE", help="episode_NNN.json files")
    _common(p)
    p.set_defaults(func=cmd_rm)

    p = dsub.add_parser("restore", help="list the trash, or put trashed episodes back",
                        description="Without ENTRY: list the trash, newest first. With ENTRY ids (or a unique "
                                    "start of one) or --last: put each back in its folder under its old name, "
                                    "or the folder's next number when that name was taken since.")
    p.add_argument("entries", nargs="*", metavar="ENTRY", help="trash entry ids, as `demos restore` lists them")
    p.add_argument("--last", action="store_true", help="restore the newest entry")
    _common(p)
    p.set_defaults(func=cmd_restore)

    p = dsub.add_parser("trim", help="a new episode of a range of steps (the original kept)",
                        description="Write a new episode holding the steps FROM..TO-1 of EPISODE (states FROM..TO) "
                                    "into the same folder's next number, or --out. A grid episode that starts "
                                    "later starts from the cell it reached (stored as its env's start); a catch "
                                    "episode can only lose its end. One that stops before the episode's end is "
                                    "marked cut short (interrupted). The original is not changed.")
    p.add_argument("episode", type=Path, metavar="EPISODE")
    p.add_argument("--from", dest="start", type=int, default=0, metavar="A", help="first step kept (default 0)")
    p.add_argument("--to", dest="stop", type=int, default=None, metavar="B",
                   help="one past the last step kept (default: the end)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="the new file (default: the next episode_NNN.json of EPISODE's folder)")
    _common(p, trash=False)
    p.set_defaults(func=cmd_trim)

    p = dsub.add_parser("mv", help="re-label an episode with another behaviour",
                        description="Re-label EPISODE as a BEHAVIOUR episode: the new file goes to the sibling "
                                    "<scenario>/<BEHAVIOUR>/ folder when EPISODE lies in a set folder (else "
                                    "the same folder), and the original goes to the trash.")
    p.add_argument("episode", type=Path, metavar="EPISODE")
    p.add_argument("--behaviour", type=behaviour_arg, metavar="BEHAVIOUR", required=True)
    _common(p)
    p.set_defaults(func=cmd_mv)

    p = dsub.add_parser("merge", help="merge demo folders into a new one, renumbered",
                        description="Copy the episodes of every SET (a folder of episode files, or files) into "
                                    "the new folder --out as episode_000.json, episode_001.json, ... Every file "
                                    "is validated and replayed first: a corrupt one is named and nothing is "
                                    "written. Sets of different scenarios or behaviours are refused.")
    p.add_argument("sets", nargs="+", type=Path, metavar="SET")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="a new (or empty) folder")
    _common(p, trash=False)
    p.set_defaults(func=cmd_merge)

    p = dsub.add_parser("export", help="write demo folders as a Minari dataset",
                        description="Write the episodes under SET (folders are searched for episode_*.json; one "
                                    "scenario per dataset) as the Minari dataset --name, lossless: observations "
                                    "regenerated by replay, and our states, times and metadata kept, so `demos "
                                    "import` gives the same files back. The dataset goes to --datasets-root "
                                    "(default $MINARI_DATASETS_PATH or ~/.minari/datasets); "
                                    "`minari.load_dataset(NAME)` reads it. Needs the datasets extra.")
    p.add_argument("sets", nargs="+", type=Path, metavar="SET")
    p.add_argument("--format", choices=["minari"], default="minari", help="the dataset format (minari)")
    p.add_argument("--name", required=True, help="the dataset id, e.g. npst/grid-nervous-v0")
    p.add_argument("--datasets-root", type=Path, default=None, metavar="DIR", help="where Minari datasets live")
    p.add_argument("--force", action="store_true", help="replace a dataset of that name")
    p.add_argument("--description", default=None, help="the dataset's description")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=cmd_export)

    p = dsub.add_parser("import", help="read a Minari dataset back into episode files",
                        description="Read the Minari dataset NAME (an id under --datasets-root, or a dataset "
                                    "folder) into episode files under --out/<scenario>/<behaviour>/ (default "
                                    "runs/demos/), numbered after what is there. Every episode is replayed "
                                    "first; the first bad one is named and nothing is written, unless "
                                    "--skip-bad, which keeps the rest and lists the bad ones. Datasets of our "
                                    "envs made elsewhere need --behaviour.")
    p.add_argument("name", metavar="NAME")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="demo root (default runs/demos/)")
    p.add_argument("--datasets-root", type=Path, default=None, metavar="DIR", help="where Minari datasets live")
    p.add_argument("--behaviour", type=behaviour_arg, metavar="BEHAVIOUR", default=None,
                   help="the behaviour of episodes that do not say (datasets not written by npst-robot)")
    p.add_argument("--skip-bad", action="store_true", help="import the good episodes, report the bad ones")
    p.add_argument("--allow-shipped", action="store_true", help="allow --out inside data/demos/")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=cmd_import)


# --------------------------------------------------------------------------- rm / restore


def cmd_rm(args) -> int:
    from npst_robot.envs.demo_tools import load_for_edit, trash_episode

    try:  # every file checked before any is moved
        for f in args.episodes:
            load_for_edit(f, args.allow_shipped)
    except DemoError as exc:
        return fail(f"{exc}; nothing was moved")
    entries = []
    try:
        for f in args.episodes:
            entries.append(trash_episode(f, args.trash, args.allow_shipped))
            info(f"trashed {f} -> entry {entries[-1].id}")
    except (DemoError, OSError) as exc:
        return fail(f"{exc}; {len(entries)} of {len(args.episodes)} moved to the trash before this")
    if args.json:
        emit_json({"trashed": [e.to_dict() for e in entries]})
    else:
        info("`npst-robot demos restore ENTRY` (or --last) puts an episode back")
    return EXIT_OK


def cmd_restore(args) -> int:
    from npst_robot.envs.demo_tools import find_entry, list_trash, restore_entry

    try:
        entries = list_trash(args.trash)
        if not args.entries and not args.last:
            if args.json:
                emit_json({"trash": [e.to_dict() for e in entries]})
            elif not entries:
                info("the trash is empty")
            else:
                print(table([{"entry": e.id, "steps": e.steps, "from": display_path(e.original)} for e in entries],
                            ["entry", "steps", "from"]))
            return EXIT_OK
        chosen = [find_entry(n, args.trash) for n in args.entries]
        if args.last:
            if not entries:
                return fail("the trash is empty: nothing to restore")
            chosen.append(entries[0])
        restored = []
        for e in chosen:
            path = restore_entry(e, args.allow_shipped)
            restored.append({"entry": e.id, "path": str(path), "renumbered": path != e.original})
            info(f"restored {e.id} -> {display_path(path)}" + ("  (its old name was taken: renumbered)"
                                                  if path != e.original else ""))
    except (DemoError, OSError) as exc:
        return fail(exc)
    if args.json:
        emit_json({"restored": restored})
    return EXIT_OK


# --------------------------------------------------------------------------- trim / mv / merge


def cmd_trim(args) -> int:
    from npst_robot.envs.demo_tools import check_editable, save_numbered, trim_episode
    from npst_robot.envs.demos import save_episode

    try:
        ep = load_episode(args.episode, replay_check=True)
        new = trim_episode(ep, args.start, args.stop)
        verify_replay(new)
        if args.out is not None:
            check_editable(args.out, args.allow_shipped)
            out = save_episode(new, args.out)
        else:
            check_editable(args.episode.parent, args.allow_shipped)
            out = save_numbered(new, args.episode.parent)
    except (DemoError, OSError) as exc:
        return fail(exc)
    doc = {"source": str(args.episode), "path": str(out), "from": args.start, "to": new.length + args.start,
           "steps": new.length, "interrupted": bool(new.extra.get("interrupted")),
           "start": new.env_kwargs.get("start")}
    if args.json:
        emit_json(doc)
    else:
        info(f"wrote {out} ({new.length} steps, {doc['from']}..{doc['to'] - 1} of {args.episode.name}"
             + (", marked cut short" if doc["interrupted"] else "") + "); the original is unchanged")
    return EXIT_OK


def cmd_mv(args) -> int:
    from npst_robot.envs.demo_tools import relabel_episode

    try:
        out, entry = relabel_episode(args.episode, args.behaviour, args.trash, args.allow_shipped)
    except (DemoError, OSError) as exc:
        return fail(exc)
    if args.json:
        emit_json({"source": str(args.episode), "path": str(out), "behaviour": args.behaviour,
                   "trash_entry": entry.id})
    else:
        info(f"wrote {out} (now {args.behaviour}); the original is in the trash as {entry.id}")
    return EXIT_OK


def cmd_merge(args) -> int:
    from npst_robot.envs.demo_tools import merge_sets

    try:
        written = merge_sets(args.sets, args.out, args.allow_shipped)
    except (DemoError, OSError) as exc:
        return fail(f"{exc}; nothing was written")
    if args.json:
        emit_json({"out": str(args.out), "episodes": len(written), "files": [str(p) for p in written]})
    else:
        info(f"wrote {len(written)} episodes to {args.out}")
    return EXIT_OK


# --------------------------------------------------------------------------- Minari


def export_files(sets) -> list[Path]:
    """Episode files under each SET (folders searched recursively; hidden folders such as a trash skipped)."""
    files = []
    for s in sets:
        if s.is_dir():
            files.extend(sorted(f for f in s.rglob("episode_*.json")
                                if not any(part.startswith(".") for part in f.relative_to(s).parts)))
        elif s.exists():
            files.append(s)
        else:
            raise DemoError(s, "<file>", "no such file or folder")
    return files


def cmd_export(args) -> int:
    from npst_robot.envs.datasets import DatasetError, MinariMissing, export_minari, require_minari

    try:
        require_minari()
    except MinariMissing as exc:
        return usage(exc)
    try:
        files = export_files(args.sets)
        if not files:
            return fail(f"no episode files under {', '.join(map(str, args.sets))}; nothing was written")
        episodes = [load_episode(f, replay_check=True) for f in files]
        path = export_minari(episodes, args.name, args.datasets_root, force=args.force, description=args.description)
    except (DemoError, DatasetError, OSError) as exc:
        return fail(f"{exc}" + ("" if isinstance(exc, FileExistsError) else "; nothing was written"))
    by = {}
    for e in episodes:
        by[f"{e.scenario}/{e.behaviour}"] = by.get(f"{e.scenario}/{e.behaviour}", 0) + 1
    doc = {"name": args.name, "path": str(path), "episodes": len(episodes), "sets": by}
    if args.json:
        emit_json(doc)
    else:
        info(f"wrote the Minari dataset {args.name} ({len(episodes)} episodes: "
             + ", ".join(f"{k} {v}" for k, v in by.items()) + f") to {display_path(path)}")
    return EXIT_OK


def cmd_import(args) -> int:
    from npst_robot.envs.datasets import DatasetError, MinariMissing, read_minari, require_minari, resolve_dataset
    from npst_robot.envs.demo_tools import check_editable, save_numbered
    from npst_robot.envs.demos import demo_set_dir

    try:
        require_minari()
    except MinariMissing as exc:
        return usage(exc)
    root = args.out or user_demos_dir()
    try:
        check_editable(root, args.allow_shipped)
        found = read_minari(resolve_dataset(args.name, args.datasets_root), behaviour=args.behaviour)
    except (DemoError, DatasetError) as exc:
        return fail(exc)
    good, bad = [], []
    for i, ep in enumerate(found.episodes):
        if not isinstance(ep, DemoError):
            try:
                ep.to_document()
                verify_replay(ep)
            except DemoError as exc:
                ep = DemoError(f"{found.path} episode {i}", exc.field, exc.message)
        (bad if isinstance(ep, DemoError) else good).append(ep)
    if bad and not args.skip_bad:
        return fail(f"{bad[0]} ({len(bad)} of {len(found.episodes)} episodes bad; --skip-bad imports the rest); "
                    "nothing was written")
    written = []
    try:
        for ep in good:
            written.append(save_numbered(ep, demo_set_dir(ep.scenario, ep.behaviour, root)))
    except (DemoError, OSError) as exc:
        return fail(f"{exc}; {len(written)} episodes were written before this: {', '.join(map(str, written))}")
    except KeyboardInterrupt:  # each file is whole; say which are there
        return fail(f"interrupted after {len(written)} of {len(good)} episodes (each written one is complete: "
                    f"{', '.join(map(str, written)) or 'none'})", EXIT_INTERRUPTED, kind="interrupted")
    for e in bad:
        info(f"skipped: {e}")
    doc = {"name": found.dataset_id, "dataset": str(found.path), "episodes": len(written),
           "skipped": [str(e) for e in bad], "files": [str(p) for p in written]}
    if args.json:
        emit_json(doc)
    else:
        info(f"imported {len(written)} of {len(found.episodes)} episodes of {found.dataset_id} into {root}")
    return EXIT_OK if written or not found.episodes else EXIT_FAILED
