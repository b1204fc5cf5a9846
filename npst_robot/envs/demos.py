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

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from npst_robot.envs import BEHAVIOURS, SCENARIOS, make_env
from npst_robot.envs.demo_format import (EPISODE_ARRAYS, FORMAT_NAME, FORMAT_VERSION,
                                         METADATA_FIELDS, N_ACTIONS, STATE_FIELDS, SUPPORTED_VERSIONS, DemoError,
                                         Episode, checksum, validate_document)
from npst_robot.io import atomic_write_bytes
from npst_robot.paths import demos_dir, user_demos_dir
from npst_robot.styles import is_behaviour_name

def save_episode(episode: Episode, path, overwrite: bool = False) -> Path:
    """Validate and write one episode atomically; never overwrites unless asked."""
    doc = episode.to_document()
    validate_document(doc, Path(path))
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
    episode = validate_document(doc, path)
    if replay_check:
        verify_replay(episode)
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


# the format's names are importable from here as before (envs/demo_format.py defines them)
__all__ = ["DemoError", "EPISODE_ARRAYS", "Episode", "FORMAT_NAME", "FORMAT_VERSION", "METADATA_FIELDS", "N_ACTIONS",
           "Replay", "STATE_FIELDS", "SUPPORTED_VERSIONS", "check_location", "checksum", "demo_set_dir", "demos_dir",
           "is_interrupted", "list_demo_sets", "load_demo_set", "load_episode", "misplaced_field", "next_episode_path",
           "replay", "save_episode", "user_demo_set_dir", "validate_document", "verify_replay"]
