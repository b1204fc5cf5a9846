"""Demonstration episodes: a versioned, lossless, one-file-per-episode format.

The layout follows the Minari episode schema (actions T, states T+1,
rewards/terminations/truncations T, infos) with the env *state* stored in
place of observations: observations are regenerated exactly by replaying the
actions from the stored seed (:func:`replay`). Files are JSON (ints and
floats round-trip exactly), written atomically (temp file + rename), and
protected by a SHA-256 checksum over their content. ``docs/demonstrations.md``
documents every field.

Default location: ``data/demos/<scenario>/<behaviour>/episode_NNN.json``.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from npst_robot.envs import BEHAVIOURS, ENV_IDS, SCENARIOS, make_env
from npst_robot.styles import NAME_TEXT, is_behaviour_name
from npst_robot.io import atomic_write_bytes, to_jsonable as _jsonable
from npst_robot.paths import demos_dir, user_demos_dir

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


def save_episode(episode: Episode, path, overwrite: bool = False) -> Path:
    """Validate and write one episode atomically; never overwrites unless asked."""
    doc = episode.to_document()
    _validate_document(doc, Path(path))
    data = (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode()
    out = atomic_write_bytes(Path(path), data, overwrite=overwrite)
    episode.path = out
    return out


def next_episode_path(directory) -> Path:
    """The number after the folder's highest ``episode_NNN.json``: a set grows at its end (a recording
    resumes where the last one stopped; a number freed by ``demos rm`` is not reused)."""
    directory = Path(directory)
    used = [int(p.stem.split("_")[1]) for p in directory.glob("episode_*.json")
            if p.stem.split("_")[1].isdigit()] if directory.exists() else []
    return directory / f"episode_{max(used, default=-1) + 1:03d}.json"


def load_episode(path, replay_check: bool = False) -> Episode:
    """Load and validate one episode file; raises :class:`DemoError` naming the field."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DemoError(path, "<file>", "no such file") from None
    except OSError as exc:
        raise DemoError(path, "<file>", f"cannot read: {exc.strerror}") from None
    if not raw.strip():
        raise DemoError(path, "<file>", "file is empty")
    try:
        doc = json.loads(raw)
    except UnicodeDecodeError:
        raise DemoError(path, "<file>", "not UTF-8 text (corrupted?)") from None
    except json.JSONDecodeError as exc:
        raise DemoError(path, "<file>",
                        f"not valid JSON at line {exc.lineno} column {exc.colno} "
                        f"({exc.msg}); the file is truncated or corrupted") from None
    episode = _validate_document(doc, path)
    if replay_check:
        verify_replay(episode)
    return episode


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


def _validate_document(doc, path: Path) -> Episode:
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


@dataclass
class Replay:
    """What replaying an episode's actions from its seed produced."""

    states: np.ndarray
    observations: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray


def replay(episode: Episode, frames: int | None = None) -> Replay:
    """Regenerate states and observations by replaying the actions from the seed."""
    env = make_env(episode.scenario, frames=frames, **episode.env_kwargs)
    try:
        obs, _ = env.reset(seed=int(episode.seed))
        states, observations = [env.unwrapped.state.to_array()], [obs]
        rewards, terms, truncs = [], [], []
        for a in episode.actions:
            obs, r, term, trunc, _ = env.step(int(a))
            states.append(env.unwrapped.state.to_array())
            observations.append(obs)
            rewards.append(r)
            terms.append(term)
            truncs.append(trunc)
            if term or trunc:
                break
    finally:
        env.close()
    return Replay(np.asarray(states), np.asarray(observations), np.asarray(rewards),
                  np.asarray(terms), np.asarray(truncs))


def verify_replay(episode: Episode) -> None:
    """Raise :class:`DemoError` unless replaying the actions reproduces the stored episode."""
    path = episode.path or "<episode>"
    r = replay(episode)
    if len(r.states) != len(episode.states):
        raise DemoError(path, "episode.actions",
                        f"replay ended after {len(r.states) - 1} steps, the file has {episode.length}")
    bad = np.nonzero(np.any(r.states != episode.states, axis=1))[0]
    if len(bad):
        t = int(bad[0])
        raise DemoError(path, f"episode.states[{t}]",
                        f"replay gives {r.states[t].tolist()}, the file has {episode.states[t].tolist()}")
    interrupted = bool(episode.extra.get("interrupted"))
    for key in ("terminations", "truncations"):
        stored, replayed = getattr(episode, key), getattr(r, key)
        if interrupted and key == "truncations":  # the recorder marks a cut-short episode's end
            stored, replayed = stored[:-1], replayed[:-1]
        if not np.array_equal(replayed, stored):
            raise DemoError(path, f"episode.{key}", "replay disagrees with the stored flags")


def check_location(episode: Episode) -> None:
    """Refuse an episode whose file lies in another set's folder (``<scenario>/<behaviour>/``).

    Files outside such a folder are not checked. Raises :class:`DemoError`.
    """
    if episode.path is None:
        return
    folder = Path(episode.path).parent
    scenario, behaviour = folder.parent.name, folder.name
    if scenario in SCENARIOS and is_behaviour_name(behaviour) and (scenario, behaviour) != (
            episode.scenario, episode.behaviour):
        raise DemoError(episode.path, misplaced_field(episode.scenario, scenario),
                        f"the file is a {episode.scenario}/{episode.behaviour} episode but lies in the "
                        f"{scenario}/{behaviour} folder; move it to its own set's folder")


def misplaced_field(file_scenario: str, folder_scenario: str) -> str:
    """The field that disagrees with the folder: the scenario where it differs, else the behaviour."""
    return "metadata.scenario" if file_scenario != folder_scenario else "metadata.behaviour"


def is_interrupted(episode: Episode) -> bool:
    """Whether the recorder marked the episode cut short (Ctrl-C, e-stop, end of input)."""
    return bool(episode.extra.get("interrupted")) if isinstance(episode.extra, dict) else False


def demo_set_dir(scenario: str, behaviour: str, root=None) -> Path:
    return Path(root or demos_dir()) / scenario / behaviour


def user_demo_set_dir(scenario: str, behaviour: str) -> Path:
    """Where a recording of (scenario, behaviour) goes by default: ``runs/demos/<scenario>/<behaviour>/``."""
    return demo_set_dir(scenario, behaviour, user_demos_dir())


def load_demo_set(scenario: str, behaviour: str, root=None, replay_check: bool = False) -> list[Episode]:
    """Every episode of one (scenario, behaviour), validated; raises if there are none.

    (A Minari dataset's folder is read by :func:`npst_robot.envs.datasets.load_minari_set`.)
    """
    directory = demo_set_dir(scenario, behaviour, root)
    files = sorted(directory.glob("episode_*.json"))
    if not files:
        raise DemoError(directory, "<directory>",
                        f"no demonstrations for {scenario}/{behaviour} (expected episode_*.json files)")
    episodes = [load_episode(f, replay_check=replay_check) for f in files]
    for ep in episodes:
        if (ep.scenario, ep.behaviour) != (scenario, behaviour):
            raise DemoError(ep.path, misplaced_field(ep.scenario, scenario),
                            f"file is {ep.scenario}/{ep.behaviour} but lies in {scenario}/{behaviour}")
    return episodes


def _behaviour_order(name: str) -> tuple:
    """content and the paper's styles first (in BEHAVIOURS' order), then the others by name."""
    return (BEHAVIOURS.index(name), "") if name in BEHAVIOURS else (len(BEHAVIOURS), name)


def list_demo_sets(root=None, origin: str | None = None) -> list[dict]:
    """``[{scenario, behaviour, episodes, interrupted, invalid, path, origin}]`` for every set folder under ``root``.

    ``episodes`` counts the files that load (schema and checksum; no replay), of which
    ``interrupted`` were cut short; ``invalid`` counts the ``episode_*.json`` files that do
    not load (an empty or truncated file is no episode). ``origin`` is "shipped" for
    ``data/demos/`` and "user" elsewhere unless given.
    """
    root = Path(root or demos_dir())
    if origin is None:
        origin = "shipped" if root.resolve() == demos_dir().resolve() else "user"
    out = []
    for scenario in SCENARIOS:
        folders = sorted((p.name for p in (root / scenario).iterdir() if p.is_dir() and is_behaviour_name(p.name)),
                         key=_behaviour_order) if (root / scenario).is_dir() else []
        for behaviour in folders:
            d = root / scenario / behaviour
            if d.is_dir():
                valid = interrupted = invalid = 0
                for f in sorted(d.glob("episode_*.json")):
                    try:
                        ep = load_episode(f)
                        check_location(ep)
                    except DemoError:
                        invalid += 1
                        continue
                    valid += 1
                    interrupted += is_interrupted(ep)
                out.append({"scenario": scenario, "behaviour": behaviour, "episodes": valid,
                            "interrupted": interrupted, "invalid": invalid, "path": str(d), "origin": origin})
    return out

