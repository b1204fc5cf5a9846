"""The demonstration file format: its constants, :class:`Episode` (one episode as arrays, with its document
form and checksum), :class:`DemoError` (naming the file and the field), and the validation of a document
(:func:`validate_document`: every field, type, shape, range and the checksum). Reading, writing, replaying
and finding demos is :mod:`npst_robot.envs.demos`; ``docs/demonstrations.md`` documents every field.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from npst_robot.envs import ENV_IDS, SCENARIOS, make_env
from npst_robot.io import to_jsonable as _jsonable
from npst_robot.styles import NAME_TEXT, is_behaviour_name

FORMAT_NAME = "npst-robot-episode"
FORMAT_VERSION = 1
SUPPORTED_VERSIONS = (1,)
STATE_FIELDS = {"catch": ["ball_row", "ball_col", "paddle"], "grid": ["row", "col"]}
N_ACTIONS = {"catch": 3, "grid": 4}
METADATA_FIELDS = {
    "scenario": str, "behaviour": str, "env_id": str, "env_kwargs": dict, "seed": int,
    "recorder": str, "created_utc": str, "state_fields": list,
}
EPISODE_ARRAYS = ("actions", "states", "rewards", "terminations", "truncations", "times_s")


class DemoError(ValueError):
    """A demonstration file is missing, unreadable or invalid."""

    def __init__(self, path, field: str, message: str):
        self.path = str(path)
        self.field = field
        self.message = message
        super().__init__(f"{path}: field '{field}': {message}")


@dataclass
class Episode:
    """One demonstration episode in memory."""

    scenario: str
    behaviour: str
    seed: int
    actions: np.ndarray
    """(T,) int64."""
    states: np.ndarray
    """(T+1, d) int64 compact env states."""
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    times_s: np.ndarray
    """(T+1,) seconds since the episode started (time of each state)."""
    recorder: str = "unknown"
    created_utc: str = ""
    env_kwargs: dict = field(default_factory=dict)
    infos: dict = field(default_factory=dict)
    """Optional per-step arrays (e.g. ``joint_position_rad`` (T+1, 6), ``ee_position_m``)."""
    extra: dict = field(default_factory=dict)
    """Free-form metadata (e.g. the demonstrator's parameters)."""
    path: Path | None = None

    @property
    def length(self) -> int:
        return int(len(self.actions))

    def to_document(self) -> dict:
        body = {
            "metadata": {
                "scenario": self.scenario,
                "behaviour": self.behaviour,
                "env_id": ENV_IDS[self.scenario],
                "env_kwargs": _jsonable(self.env_kwargs),
                "seed": int(self.seed),
                "recorder": self.recorder,
                "created_utc": self.created_utc,
                "state_fields": STATE_FIELDS[self.scenario],
                "extra": _jsonable(self.extra),
            },
            "episode": {
                "actions": [int(a) for a in self.actions],
                "states": [[int(v) for v in s] for s in self.states],
                "rewards": [float(r) for r in self.rewards],
                "terminations": [bool(v) for v in self.terminations],
                "truncations": [bool(v) for v in self.truncations],
                "times_s": [float(t) for t in self.times_s],
                "infos": {k: _jsonable(np.asarray(v).tolist()) for k, v in self.infos.items()},
            },
        }
        return {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, **body,
                "checksum": checksum(body)}


def checksum(body: dict) -> str:
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return "sha256:" + hashlib.sha256(canonical.encode()).hexdigest()


def _require(cond: bool, path, field_name: str, message: str) -> None:
    if not cond:
        raise DemoError(path, field_name, message)


MAX_ENV_INT = 1000
"""The largest integer an episode's env arguments may hold (sizes in cells or pixels)."""


def _plain_kwarg(value, depth: int = 0) -> bool:
    if isinstance(value, (list, tuple)):
        return depth == 0 and len(value) <= 16 and all(_plain_kwarg(v, 1) for v in value)
    if isinstance(value, int) and not isinstance(value, bool):
        return abs(value) <= MAX_ENV_INT
    return isinstance(value, (float, str, bool))


def _non_finite(value, where: str) -> str | None:
    """The dotted path of the first NaN or infinite number inside ``value``, or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else where
    if isinstance(value, dict):
        for k, v in value.items():
            found = _non_finite(v, f"{where}.{k}" if where else str(k))
            if found:
                return found
    elif isinstance(value, list):
        for i, v in enumerate(value):
            found = _non_finite(v, f"{where}[{i}]")
            if found:
                return found
    return None


def validate_document(doc, path: Path) -> Episode:
    _require(isinstance(doc, dict), path, "<root>", "expected a JSON object")
    _require(doc.get("format") == FORMAT_NAME, path, "format",
             f"expected {FORMAT_NAME!r}, got {doc.get('format')!r} (not an npst-robot episode file)")
    version = doc.get("format_version")
    _require(isinstance(version, int) and not isinstance(version, bool), path, "format_version",
             f"expected an integer, got {version!r}")
    _require(version in SUPPORTED_VERSIONS, path, "format_version",
             f"version {version} is not supported (supported: {', '.join(map(str, SUPPORTED_VERSIONS))})")
    for key in ("metadata", "episode", "checksum"):
        _require(key in doc, path, key, "missing")
    meta, ep = doc["metadata"], doc["episode"]
    _require(isinstance(meta, dict), path, "metadata", "expected an object")
    _require(isinstance(ep, dict), path, "episode", "expected an object")
    for part, body in (("metadata", meta), ("episode", ep)):
        bad = _non_finite(body, part)
        _require(bad is None, path, bad or part, "NaN or infinite number (only finite numbers are valid)")
    expected = checksum({"metadata": meta, "episode": ep})
    _require(doc["checksum"] == expected, path, "checksum",
             "content does not match its checksum (the file was edited or corrupted)")
    for key, typ in METADATA_FIELDS.items():
        _require(key in meta, path, f"metadata.{key}", "missing")
        value = meta[key]
        ok = isinstance(value, typ) and not (typ is int and isinstance(value, bool))
        _require(ok, path, f"metadata.{key}", f"expected {typ.__name__}, got {type(value).__name__}")
    scenario, behaviour = meta["scenario"], meta["behaviour"]
    _require(scenario in SCENARIOS, path, "metadata.scenario",
             f"unknown scenario {scenario!r}; valid: {', '.join(SCENARIOS)}")
    _require(is_behaviour_name(behaviour), path, "metadata.behaviour",
             f"{behaviour!r} is no behaviour: content, or a style name ({NAME_TEXT})")
    _require(meta["env_id"] == ENV_IDS[scenario], path, "metadata.env_id",
             f"expected {ENV_IDS[scenario]!r} for scenario {scenario!r}, got {meta['env_id']!r}")
    _require(meta["state_fields"] == STATE_FIELDS[scenario], path, "metadata.state_fields",
             f"expected {STATE_FIELDS[scenario]}, got {meta['state_fields']}")
    arrays = {}
    for key in EPISODE_ARRAYS:
        _require(key in ep, path, f"episode.{key}", "missing")
        _require(isinstance(ep[key], list), path, f"episode.{key}", "expected a list")
        arrays[key] = ep[key]
    T = len(arrays["actions"])
    _require(T >= 1, path, "episode.actions", "an episode needs at least one action")
    for key, n in (("states", T + 1), ("rewards", T), ("terminations", T), ("truncations", T),
                   ("times_s", T + 1)):
        _require(len(arrays[key]) == n, path, f"episode.{key}",
                 f"expected {n} entries for {T} actions, got {len(arrays[key])}")
    n_act = N_ACTIONS[scenario]
    for i, a in enumerate(arrays["actions"]):
        _require(isinstance(a, int) and not isinstance(a, bool) and 0 <= a < n_act, path,
                 f"episode.actions[{i}]", f"expected an action in 0..{n_act - 1}, got {a!r}")
    d = len(STATE_FIELDS[scenario])
    for i, s in enumerate(arrays["states"]):
        _require(isinstance(s, list) and len(s) == d and all(isinstance(v, int) and not isinstance(v, bool)
                                                               for v in s),
                 path, f"episode.states[{i}]", f"expected {d} integers {STATE_FIELDS[scenario]}, got {s!r}")
    for key in ("terminations", "truncations"):
        for i, v in enumerate(arrays[key]):
            _require(isinstance(v, bool), path, f"episode.{key}[{i}]", f"expected true/false, got {v!r}")
    for key in ("rewards", "times_s"):
        for i, v in enumerate(arrays[key]):
            _require(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v),
                     path, f"episode.{key}[{i}]", f"expected a finite number, got {v!r}")
    times = np.asarray(arrays["times_s"], dtype=float)
    _require(bool(np.all(np.diff(times) >= 0)), path, "episode.times_s", "times must not decrease")
    ends = [t or u for t, u in zip(arrays["terminations"], arrays["truncations"])]
    _require(ends[-1] and not any(ends[:-1]), path, "episode.terminations",
             "exactly the last step must end the episode (terminated or truncated)")
    infos = ep.get("infos", {})
    _require(isinstance(infos, dict), path, "episode.infos", "expected an object")
    for key, value in infos.items():
        _require(isinstance(value, list) and len(value) in (T, T + 1), path, f"episode.infos.{key}",
                 f"expected a list of {T} or {T + 1} entries")
    env_kwargs = meta["env_kwargs"]
    _require(all(_plain_kwarg(v) for v in env_kwargs.values()), path, "metadata.env_kwargs",
             f"expected numbers (integers up to {MAX_ENV_INT}), strings, booleans or lists of them, "
             f"got {env_kwargs!r}")
    try:
        env = make_env(scenario, **env_kwargs)
        env.close()
    except Exception as exc:  # noqa: BLE001 - any bad argument is the file's fault, named as such
        raise DemoError(path, "metadata.env_kwargs", f"invalid env arguments {env_kwargs!r}: {exc}") from None
    episode = Episode(
        scenario=scenario, behaviour=behaviour, seed=meta["seed"],
        actions=np.asarray(arrays["actions"], dtype=np.int64),
        states=np.asarray(arrays["states"], dtype=np.int64).reshape(T + 1, d),
        rewards=np.asarray(arrays["rewards"], dtype=np.float64),
        terminations=np.asarray(arrays["terminations"], dtype=bool),
        truncations=np.asarray(arrays["truncations"], dtype=bool),
        times_s=times, recorder=meta["recorder"], created_utc=meta["created_utc"],
        env_kwargs=env_kwargs, infos={k: np.asarray(v) for k, v in infos.items()},
        extra=meta.get("extra", {}), path=path,
    )
    return episode


__all__ = ["DemoError", "EPISODE_ARRAYS", "Episode", "FORMAT_NAME", "FORMAT_VERSION", "METADATA_FIELDS", "N_ACTIONS",
           "STATE_FIELDS", "SUPPORTED_VERSIONS", "checksum", "validate_document"]
