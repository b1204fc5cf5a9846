"""Editing demonstration folders without losing a file: trash and restore, trim, re-label, merge.

Every tool writes through :func:`npst_robot.io.atomic_write_bytes` (a crash leaves the
old file or the new one, never half of one), validates what it writes (schema,
checksum and replay), and never deletes a demonstration outright:

- :func:`trash_episode` moves a file into a trash entry (``runs/trash/demos/<entry>/``:
  the file and ``entry.json`` naming where it came from); :func:`restore_entry` brings it
  back, under its old name when that is free, else under the folder's next number.
- :func:`trim_episode` makes a *new* episode of a range of steps; the original stays.
- :func:`relabel_episode` writes the episode under another behaviour (into the sibling
  ``<scenario>/<behaviour>/`` folder when it lies in a set folder) and trashes the original.
- :func:`merge_sets` validates every source file first and writes nothing when one is bad;
  the merged folder appears whole (built beside it, then renamed into place).

The shipped ``data/demos/`` is read-only unless the caller passes ``allow_shipped``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from npst_robot.envs import SCENARIOS, check_behaviour
from npst_robot.styles import is_behaviour_name
from npst_robot.envs.demos import DemoError, Episode, is_interrupted, load_episode, next_episode_path, replay, \
    save_episode, verify_replay
from npst_robot.io import OutputError, atomic_write_bytes, check_output_dir
from npst_robot.paths import demos_dir, runs_dir

ENTRY_FILE = "entry.json"


def trash_root() -> Path:
    """Where trashed episodes go by default: ``runs/trash/demos/``."""
    return runs_dir("trash", "demos")


def is_shipped(path) -> bool:
    """Whether ``path`` lies inside the shipped ``data/demos/``."""
    try:
        Path(path).resolve().relative_to(demos_dir().resolve())
        return True
    except ValueError:
        return False


def check_editable(path, allow_shipped: bool = False) -> None:
    """Refuse to change a file or folder of the shipped demonstrations unless ``allow_shipped``."""
    if is_shipped(path) and not allow_shipped:
        raise DemoError(path, "<file>", "the shipped demonstrations (data/demos/) are read-only; copy them "
                                        "(`npst-robot demos merge`) or pass --allow-shipped to change them")


def load_for_edit(path, allow_shipped: bool = False) -> Episode:
    """Load an episode file that a tool is about to change: it must be an episode, and not shipped."""
    path = Path(path)
    if path.is_dir():
        raise DemoError(path, "<file>", "is a folder; name an episode file (episode_NNN.json)")
    episode = load_episode(path)
    check_editable(path, allow_shipped)
    return episode


# --------------------------------------------------------------------------- trash


@dataclass
class TrashEntry:
    """One trashed episode: ``folder/<file>`` and where it came from."""

    id: str
    folder: Path
    file: str
    original: Path
    trashed_utc: str
    scenario: str
    behaviour: str
    steps: int

    def to_dict(self) -> dict:
        return {"id": self.id, "file": self.file, "original": str(self.original), "trashed_utc": self.trashed_utc,
                "scenario": self.scenario, "behaviour": self.behaviour, "steps": self.steps,
                "folder": str(self.folder)}


def _utc_stamp() -> tuple[str, str]:
    now = datetime.now(timezone.utc)
    return now.strftime("%Y%m%dT%H%M%S%fZ"), now.isoformat(timespec="seconds")


def trash_episode(path, trash=None, allow_shipped: bool = False) -> TrashEntry:
    """Move one episode file into a new trash entry; returns it. Raises DemoError or OSError, file untouched.

    The entry is built under a hidden temp name and renamed into place; the original is
    removed only after that, so a crash leaves the file in its folder (and perhaps in the trash).
    """
    path = Path(path)
    episode = load_for_edit(path, allow_shipped)
    root = Path(trash) if trash is not None else trash_root()
    _trash_ready(root)
    stamp, iso = _utc_stamp()
    entry_id = f"{stamp}-{episode.scenario}-{episode.behaviour}-{path.stem}"
    staging = Path(tempfile.mkdtemp(prefix=f".{entry_id}.", dir=root))
    try:
        atomic_write_bytes(staging / path.name, path.read_bytes())
        record = {"file": path.name, "original": str(path.resolve()), "trashed_utc": iso,
                  "scenario": episode.scenario, "behaviour": episode.behaviour, "steps": episode.length}
        atomic_write_bytes(staging / ENTRY_FILE, (json.dumps(record, indent=1) + "\n").encode())
        final = root / entry_id
        n = 1
        while final.exists():
            n += 1
            final = root / f"{entry_id}-{n}"
        os.rename(staging, final)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    path.unlink()
    return _read_entry(final)


def _trash_ready(root: Path) -> Path:
    """Create the trash folder if needed and check a file can be written in it (OutputError otherwise)."""
    check_output_dir(root, what="the trash folder")
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"the trash folder {root} cannot be created ({exc.strerror or exc})") from None
    return root


def _read_entry(folder: Path) -> TrashEntry:
    try:
        rec = json.loads((folder / ENTRY_FILE).read_text(encoding="utf-8"))
        return TrashEntry(id=folder.name, folder=folder, file=str(rec["file"]), original=Path(rec["original"]),
                          trashed_utc=str(rec["trashed_utc"]), scenario=str(rec["scenario"]),
                          behaviour=str(rec["behaviour"]), steps=int(rec["steps"]))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DemoError(folder / ENTRY_FILE, "<file>", f"not a readable trash entry ({exc})") from None


def list_trash(trash=None) -> list[TrashEntry]:
    """The trash entries, newest first (hidden half-built entries are not listed)."""
    root = Path(trash) if trash is not None else trash_root()
    if not root.is_dir():
        return []
    entries = []
    for folder in root.iterdir():
        if folder.is_dir() and not folder.name.startswith(".") and (folder / ENTRY_FILE).exists():
            entries.append(_read_entry(folder))
    return sorted(entries, key=lambda e: e.id, reverse=True)


def find_entry(name: str, trash=None) -> TrashEntry:
    """The entry whose id is ``name`` (or that a unique id prefix names); DemoError otherwise."""
    entries = list_trash(trash)
    root = Path(trash) if trash is not None else trash_root()
    exact = [e for e in entries if e.id == name]
    found = exact or [e for e in entries if e.id.startswith(name)]
    if len(found) == 1:
        return found[0]
    if not found:
        raise DemoError(root, "<entry>", f"no trash entry {name!r} (`npst-robot demos restore` lists them)")
    raise DemoError(root, "<entry>", f"{name!r} names {len(found)} entries; give more of the id")


def restore_entry(entry: TrashEntry, allow_shipped: bool = False) -> Path:
    """Put a trashed episode back; returns where. Its old name when free, else the folder's next number.

    The restored file is written (never over another), validated, and only then is the
    entry removed from the trash.
    """
    data = (entry.folder / entry.file).read_bytes()
    target = entry.original
    check_editable(target, allow_shipped)
    for _ in range(1000):
        if target.exists():
            target = next_episode_path(target.parent)
        try:
            atomic_write_bytes(target, data)
            break
        except FileExistsError:
            continue  # a recorder took the number meanwhile
    else:
        raise FileExistsError(f"{entry.original.parent}: no free episode number")
    load_episode(target)
    shutil.rmtree(entry.folder)
    return target


# --------------------------------------------------------------------------- trim and relabel


def _slice_infos(infos: dict, start: int, stop: int, steps: int) -> dict:
    out = {}
    for key, value in infos.items():
        v = np.asarray(value)
        out[key] = v[start:stop + 1] if len(v) == steps + 1 else v[start:stop]
    return out


def trim_episode(episode: Episode, start: int, stop: int | None = None) -> Episode:
    """A new episode of the steps ``start .. stop-1`` (states ``start .. stop``) of ``episode``.

    A grid episode that starts later gets the state it starts from as its env's ``start``
    (the cells painted before it are not part of it); a catch episode always starts with the
    ball at the top, so only its end can be cut. Rewards and end flags come from replaying
    the new episode; one that stops before a natural end is marked cut short (interrupted).
    Raises DemoError naming the range.
    """
    T = episode.length
    stop = T if stop is None else int(stop)
    where = episode.path or "<episode>"
    if not (0 <= start < stop <= T):
        raise DemoError(where, "--from/--to", f"the range {start}..{stop} is outside the episode's steps "
                                              f"0..{T} (keep steps FROM..TO-1, 0 <= FROM < TO <= {T})")
    env_kwargs = dict(episode.env_kwargs)
    if start > 0:
        if episode.scenario != "grid":
            raise DemoError(where, "--from", "a catch episode always starts with the ball at the top: only its "
                                             "end can be cut (--from 0)")
        env_kwargs["start"] = [int(v) for v in episode.states[start]]
    extra = dict(episode.extra) if isinstance(episode.extra, dict) else {}
    extra["trimmed"] = {"source": Path(episode.path).name if episode.path else None, "from": int(start),
                        "to": int(stop), "source_steps": T}
    draft = replace(episode, actions=episode.actions[start:stop].copy(), states=episode.states[start:stop + 1].copy(),
                    env_kwargs=env_kwargs, extra=extra, path=None,
                    times_s=episode.times_s[start:stop + 1] - episode.times_s[start],
                    infos=_slice_infos(episode.infos, start, stop, T))
    r = replay(draft)
    n = stop - start
    if len(r.states) != n + 1 or not np.array_equal(r.states, draft.states):
        raise DemoError(where, "--from/--to", f"the steps {start}..{stop - 1} do not replay from their first state")
    terms, truncs = r.terminations.astype(bool).copy(), r.truncations.astype(bool).copy()
    natural_end = bool(terms[-1] or truncs[-1])
    extra.pop("interrupted", None)
    if not natural_end or (stop == T and is_interrupted(episode)):
        truncs[-1] = True
        extra["interrupted"] = True
    return replace(draft, rewards=r.rewards.astype(np.float64), terminations=terms, truncations=truncs, extra=extra)


def set_folder(path) -> tuple[str, str] | None:
    """``(scenario, behaviour)`` when ``path`` (a file) lies in a ``<scenario>/<behaviour>/`` folder, else None."""
    folder = Path(path).parent
    if folder.parent.name in SCENARIOS and is_behaviour_name(folder.name):
        return folder.parent.name, folder.name
    return None


def relabel_episode(path, behaviour: str, trash=None, allow_shipped: bool = False) -> tuple[Path, TrashEntry]:
    """Write the episode at ``path`` as a ``behaviour`` episode and move the original to the trash.

    In a ``<scenario>/<old>/`` folder the new file goes to the sibling ``<scenario>/<behaviour>/``
    (next number); elsewhere into the same folder. Returns (new file, trash entry).
    """
    path = Path(path)
    behaviour = check_behaviour(behaviour)
    episode = load_for_edit(path, allow_shipped)
    if episode.behaviour == behaviour:
        raise DemoError(path, "metadata.behaviour", f"the episode is already a {behaviour} episode")
    folder = path.parent.parent / behaviour if set_folder(path) else path.parent
    check_editable(folder, allow_shipped)
    _trash_ready(Path(trash) if trash is not None else trash_root())
    extra = dict(episode.extra) if isinstance(episode.extra, dict) else {}
    extra["relabelled_from"] = episode.behaviour
    new = replace(episode, behaviour=behaviour, extra=extra, path=None)
    verify_replay(new)
    out = save_numbered(new, folder)
    try:
        entry = trash_episode(path, trash, allow_shipped)
    except BaseException:
        out.unlink()  # the copy just written: the original stays where it was, unchanged
        raise
    return out, entry


def save_numbered(episode: Episode, folder: Path) -> Path:
    """Save under ``folder``'s next ``episode_NNN.json``, skipping a number taken meanwhile."""
    for _ in range(1000):
        try:
            return save_episode(episode, next_episode_path(folder))
        except FileExistsError:
            continue
    raise FileExistsError(f"{folder}: no free episode number")


# --------------------------------------------------------------------------- merge


def episode_files(sources) -> list[Path]:
    """The episode files of each source: a folder's ``episode_*.json`` (sorted), or the file itself."""
    files = []
    for src in sources:
        src = Path(src)
        if src.is_dir():
            found = sorted(src.glob("episode_*.json"))
            if not found:
                raise DemoError(src, "<directory>", "no episode files (episode_*.json) in this folder")
            files.extend(found)
        elif src.exists():
            files.append(src)
        else:
            raise DemoError(src, "<file>", "no such file or folder")
    return files


def merge_sets(sources, out, allow_shipped: bool = False) -> list[Path]:
    """Copy every episode of ``sources`` into the new folder ``out`` as ``episode_000.json`` ...

    Every file is loaded and replayed first; a bad one (named) stops the merge before anything
    is written. Mixed scenarios or behaviours are refused. ``out`` must not hold episodes yet;
    it is built as a hidden sibling and renamed into place, so it appears whole or not at all.
    """
    out = Path(out)
    files = episode_files(sources)
    episodes = [load_episode(f, replay_check=True) for f in files]
    for kind in ("scenario", "behaviour"):
        values = sorted({getattr(e, kind) for e in episodes})
        if len(values) > 1:
            first = {v: next(e.path for e in episodes if getattr(e, kind) == v) for v in values}
            raise DemoError(out, kind, f"the sources mix {kind}s ({', '.join(f'{v} in {first[v]}' for v in values)}); "
                                       f"merge one {kind} at a time")
    check_editable(out, allow_shipped)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(f"{out} already exists and is not an empty folder; choose a new --out")
    check_output_dir(out.parent, what="--out")
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.merge-", dir=out.parent))
    written = []
    try:
        for i, ep in enumerate(episodes):
            extra = dict(ep.extra) if isinstance(ep.extra, dict) else {}
            extra["merged_from"] = f"{Path(ep.path).parent.name}/{Path(ep.path).name}"
            save_episode(replace(ep, extra=extra, path=None), staging / f"episode_{i:03d}.json")
            written.append(out / f"episode_{i:03d}.json")
        if out.exists():
            out.rmdir()  # empty: checked above
        os.rename(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return written
