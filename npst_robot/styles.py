"""The style registry: every style NPST can transfer is data, found at runtime.

A style is a folder holding a ``style.toml``:

- *shipped* styles (the paper's ``nervous`` and ``fall`` and the project's own) live in
  ``data/styles/<name>/`` beside the shipped demonstrations (``data/demos/<scenario>/<name>/``);
- *user* styles live in ``runs/styles/<name>/`` beside the user's recordings
  (``runs/demos/<scenario>/<name>/``), created by ``npst-robot styles new``.

``style.toml``::

    name = "sway"                    # [a-z][a-z0-9_]{0,31}, not "content"
    description = "drifts side to side on the way"
    scenarios = ["grid"]             # the scenarios it has (or will have) demos for
    latent = "generic"               # "generic" (no code) or "paper" (the paper's hand-made latents)
    created_utc = "2026-12-25T10:00:00Z"

    [metric]                         # optional: the paper's own counter per scenario
    grid = "nervous_moves"           # "nervous_moves", "mean_row" or "neg_mean_paddle"

A style without a ``[metric]`` entry for a scenario is measured by its learned score
(:mod:`npst_robot.policies.style_score`). Learned files are found where every behaviour's
are (:mod:`npst_robot.policies.artifacts`: ``runs/irl/<scenario>-<name>/``,
``runs/train/<scenario>-<name>-<arch>/``, then ``models/``). ``styles remove`` moves a
user style's folder (and its demos) to ``runs/trash/styles/``; ``styles restore`` brings it
back. Nothing here is deleted.
"""

from __future__ import annotations

import json
import re
import shutil
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from npst_robot.paths import demos_dir, display_path, project_root, runs_dir, user_demos_dir
from npst_robot.vocab import SCENARIOS, Behaviour

STYLE_FILE = "style.toml"
NAME_RULE = r"[a-z][a-z0-9_]{0,31}"
NAME_TEXT = ("a lower-case letter, then up to 31 lower-case letters, digits or underscores "
             f"(the pattern {NAME_RULE}), not '{Behaviour.CONTENT.value}'")
LATENTS = ("generic", "paper")
METRICS = ("nervous_moves", "mean_row", "neg_mean_paddle")
SCORE = "style_score"
"""The metric of a style with no paper counter: the learned score."""
SHIPPED, USER = "shipped", "user"


class StyleError(ValueError):
    """A style name, entry or operation is refused; the message says why and what to do."""


def shipped_styles_dir() -> Path:
    return project_root() / "data" / "styles"


def user_styles_dir() -> Path:
    return runs_dir("styles")


def styles_trash_dir() -> Path:
    return runs_dir("trash", "styles")


@dataclass(frozen=True)
class StyleEntry:
    """One registered style."""

    name: str
    description: str
    scenarios: tuple[str, ...]
    latent: str = "generic"
    metrics: dict = field(default_factory=dict)
    """scenario -> the paper's counter (``METRICS``); a scenario not here uses the learned score."""
    origin: str = USER
    folder: Path | None = None
    created_utc: str | None = None

    def metric(self, scenario: str) -> str:
        """The style side of its claims on ``scenario``: a paper counter, or :data:`SCORE`."""
        return self.metrics.get(scenario, SCORE)

    def demos_dir(self, scenario: str) -> Path:
        """Where its demos for ``scenario`` live: ``data/demos/`` for a shipped style, ``runs/demos/`` for a user's."""
        root = demos_dir() if self.origin == SHIPPED else user_demos_dir()
        return root / scenario / self.name

    def to_dict(self) -> dict:
        return {"name": self.name, "description": self.description, "scenarios": list(self.scenarios),
                "latent": self.latent, "metrics": dict(self.metrics), "origin": self.origin,
                "folder": None if self.folder is None else display_path(self.folder),
                "created_utc": self.created_utc}


def name_problem(name) -> str | None:
    """Why ``name`` cannot name a style (the rule), or None when its form is fine (taken or not)."""
    if not isinstance(name, str) or not re.fullmatch(NAME_RULE, name):
        return f"{name!r} is not a style name: use {NAME_TEXT}"
    if name == Behaviour.CONTENT:
        return f"{name!r} is the task's own behaviour, not a style: use {NAME_TEXT}"
    return None


def is_behaviour_name(name) -> bool:
    """Whether ``name`` has the form of a behaviour (content, or a valid style name)."""
    return name == Behaviour.CONTENT or name_problem(name) is None


def _fail(path: Path, fld: str, msg: str):
    raise StyleError(f"{path}: field '{fld}': {msg}")


def read_entry(path: Path, origin: str) -> StyleEntry:
    """One ``style.toml``, checked; StyleError naming the file and field."""
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise StyleError(f"{path}: cannot be read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise StyleError(f"{path}: not valid TOML ({exc})") from None
    name = doc.get("name")
    problem = name_problem(name)
    if problem:
        _fail(path, "name", problem)
    if name != path.parent.name:
        _fail(path, "name", f"{name!r} differs from its folder's name {path.parent.name!r}")
    scenarios = doc.get("scenarios")
    if not isinstance(scenarios, list) or not scenarios or any(s not in SCENARIOS for s in scenarios):
        _fail(path, "scenarios", f"expected a non-empty list of {', '.join(SCENARIOS)}, got {scenarios!r}")
    latent = doc.get("latent", "generic")
    if latent not in LATENTS:
        _fail(path, "latent", f"expected one of {', '.join(LATENTS)}, got {latent!r}")
    metrics = doc.get("metric", {})
    if not isinstance(metrics, dict) or any(k not in SCENARIOS or v not in METRICS for k, v in metrics.items()):
        _fail(path, "metric", f"expected scenario = one of {', '.join(METRICS)}, got {metrics!r}")
    description = doc.get("description", "")
    if not isinstance(description, str):
        _fail(path, "description", f"expected a string, got {description!r}")
    return StyleEntry(name=name, description=description, scenarios=tuple(scenarios), latent=latent,
                      metrics=dict(metrics), origin=origin, folder=path.parent,
                      created_utc=doc.get("created_utc"))


def _entries(root: Path, origin: str) -> list[StyleEntry]:
    if not root.is_dir():
        return []
    return [read_entry(p, origin) for p in sorted(root.glob(f"*/{STYLE_FILE}"))]


def registered() -> list[StyleEntry]:
    """Every style: the shipped ones (in their files' order: ``order`` of data/styles/ORDER), then the user's by name.

    A user folder that repeats a shipped name is refused (StyleError) rather than shadowing it.
    """
    shipped = _entries(shipped_styles_dir(), SHIPPED)
    order_file = shipped_styles_dir() / "ORDER"
    if order_file.is_file():
        order = order_file.read_text().split()
        shipped.sort(key=lambda e: (order.index(e.name) if e.name in order else len(order), e.name))
    user = _entries(user_styles_dir(), USER)
    taken = {e.name for e in shipped}
    for e in user:
        if e.name in taken:
            raise StyleError(f"{e.folder / STYLE_FILE}: field 'name': {e.name!r} is a shipped style; "
                             "rename the folder and its name")
    return shipped + user


def names(scenario: str | None = None) -> tuple[str, ...]:
    """The registered styles' names (for ``scenario`` only, when given)."""
    return tuple(e.name for e in registered() if scenario is None or scenario in e.scenarios)


def behaviour_names(scenario: str | None = None) -> tuple[str, ...]:
    """content, then every registered style (for ``scenario`` only, when given)."""
    return (str(Behaviour.CONTENT),) + names(scenario)


def _unknown(name: str, scenario: str | None) -> StyleError:
    known = names()
    where = "" if scenario is None else f" --scenario {scenario}"
    return StyleError(f"unknown style {name!r}; registered: {', '.join(known) or 'none'}. Register a new one "
                      f"with `npst-robot styles new {name}{where or ' --scenario grid'}`"
                      + ("" if name_problem(name) is None else f" ({name_problem(name)})"))


def get(name: str, scenario: str | None = None) -> StyleEntry:
    """The registered style ``name``; StyleError naming the registered ones and the ``styles new`` hint.

    With ``scenario``: also refused when the style is not for that scenario.
    """
    for e in registered():
        if e.name == name:
            if scenario is not None and scenario not in e.scenarios:
                raise StyleError(f"style {name!r} is for {', '.join(e.scenarios)}, not {scenario}"
                                 + ("" if e.origin == SHIPPED else
                                    f"; add the scenario to {e.folder / STYLE_FILE} (scenarios = [...])"))
            return e
    raise _unknown(name, scenario)


def check_style(name: str, scenario: str | None = None) -> str:
    get(name, scenario)
    return str(name)


def check_behaviour(name: str, scenario: str | None = None) -> str:
    if name == Behaviour.CONTENT:
        return str(name)
    return check_style(name, scenario)


def _toml_string(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)  # a JSON string is a TOML basic string


def entry_document(entry: StyleEntry) -> str:
    lines = [f"name = {_toml_string(entry.name)}", f"description = {_toml_string(entry.description)}",
             "scenarios = [" + ", ".join(_toml_string(s) for s in entry.scenarios) + "]",
             f"latent = {_toml_string(entry.latent)}"]
    if entry.created_utc:
        lines.append(f"created_utc = {_toml_string(entry.created_utc)}")
    if entry.metrics:
        lines += ["", "[metric]"] + [f"{k} = {_toml_string(v)}" for k, v in entry.metrics.items()]
    return "\n".join(lines) + "\n"


def create(name: str, scenarios, description: str = "") -> StyleEntry:
    """Register a user style (``runs/styles/<name>/style.toml``, written atomically); StyleError when refused."""
    from npst_robot.io import atomic_write_bytes

    problem = name_problem(name)
    if problem:
        raise StyleError(problem)
    scenarios = tuple(dict.fromkeys(scenarios))
    bad = [s for s in scenarios if s not in SCENARIOS]
    if not scenarios or bad:
        raise StyleError(f"scenario {bad[0] if bad else None!r} is not one of {', '.join(SCENARIOS)}")
    if "\n" in description or len(description) > 200:
        raise StyleError("--description: one line of at most 200 characters")
    existing = {e.name: e for e in registered()}
    if name in existing:
        e = existing[name]
        raise StyleError(f"style {name!r} already exists ({e.origin}, {display_path(e.folder)}); choose another name"
                         + ("" if e.origin == SHIPPED else f" or `npst-robot styles remove {name}` first"))
    entry = StyleEntry(name=name, description=description, scenarios=scenarios, latent="generic",
                       origin=USER, folder=user_styles_dir() / name,
                       created_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    atomic_write_bytes(entry.folder / STYLE_FILE, entry_document(entry).encode())
    return entry


def _stamp() -> str:
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())


def remove(name: str) -> Path:
    """Move a user style's folder and its demos into ``runs/trash/styles/<stamp>-<name>/`` (``style/<name>/``,
    ``demos/<scenario>/<name>/`` and a ``manifest.json``); returns that folder.

    Learned files (runs/irl/, runs/train/) stay where they are, so runs that used them keep
    working; a restored style finds them again. Shipped styles are refused.
    """
    entry = get(name)
    if entry.origin == SHIPPED:
        raise StyleError(f"{name!r} is a shipped style ({entry.folder}); only your own styles can be removed")
    trash = styles_trash_dir() / f"{_stamp()}-{name}"
    n = 1
    while trash.exists():
        n += 1
        trash = styles_trash_dir() / f"{_stamp()}-{name}-{n}"
    (trash / "style").mkdir(parents=True)
    moved = []
    for scenario in SCENARIOS:
        demos = entry.demos_dir(scenario)
        if demos.is_dir():
            dest = trash / "demos" / scenario / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(demos), str(dest))
            moved.append(f"demos/{scenario}/{name}")
    shutil.move(str(entry.folder), str(trash / "style" / name))  # the registration last: a crash before leaves it
    (trash / "manifest.json").write_text(json.dumps({"name": name, "removed_utc": _stamp(), "moved": moved},
                                                    indent=1) + "\n")
    return trash


def trashed(name: str | None = None) -> list[Path]:
    """Trashed style folders (newest first), of ``name`` only when given."""
    root = styles_trash_dir()
    if not root.is_dir():
        return []
    found = [p for p in root.iterdir() if p.is_dir() and any((p / "style").glob(f"*/{STYLE_FILE}"))]
    if name is not None:
        found = [p for p in found if (p / "style" / name / STYLE_FILE).is_file()]
    return sorted(found, key=lambda p: p.name, reverse=True)


def restore(name: str) -> StyleEntry:
    """Bring the newest trashed copy of ``name`` back (its demos too); StyleError when none or the name is taken."""
    found = trashed(name)
    if not found:
        raise StyleError(f"no removed style {name!r} in {styles_trash_dir()}")
    if name in names():
        raise StyleError(f"style {name!r} is registered again; remove or rename it before restoring the old one")
    src = found[0]
    for scenario in SCENARIOS:
        demos = src / "demos" / scenario / name
        dest = user_demos_dir() / scenario / name
        if demos.is_dir():
            if dest.exists():
                raise StyleError(f"{dest} exists; move it away before restoring {name!r}'s demos")
    for scenario in SCENARIOS:
        demos = src / "demos" / scenario / name
        if demos.is_dir():
            dest = user_demos_dir() / scenario / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(demos), str(dest))
    user_styles_dir().mkdir(parents=True, exist_ok=True)
    shutil.move(str(src / "style" / name), str(user_styles_dir() / name))
    (src / "manifest.json").unlink(missing_ok=True)
    for d in sorted((p for p in src.rglob("*") if p.is_dir()), key=lambda p: len(p.parts), reverse=True):
        d.rmdir()  # only the emptied folders: anything else left in them stays (rmdir fails on it)
    src.rmdir()
    return get(name)


__all__ = ["LATENTS", "METRICS", "NAME_RULE", "SCORE", "STYLE_FILE", "StyleEntry", "StyleError",
           "behaviour_names", "check_behaviour", "check_style", "create", "get", "is_behaviour_name",
           "name_problem", "names", "read_entry", "registered", "remove", "restore", "shipped_styles_dir",
           "trashed", "user_styles_dir"]
