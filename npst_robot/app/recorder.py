"""Headless episode recorder: what the TUI's Record screen and the scripted
demonstrators use to turn key presses into demonstration files.

    rec = EpisodeRecorder("grid", "content", seed=3, recorder="keyboard:alice")
    rec.reset()
    while not rec.done:
        rec.step(action_from_key())
    path = rec.save()            # runs/demos/grid/content/episode_NNN.json (the user's recordings)

``env`` may be any env with the scenario's interface (for example the
embodied grid env on a robot backend); per-step info keys listed in
``RECORDED_INFO_KEYS`` (joint positions, end-effector position) are stored too.

The journal: with ``journal_dir`` the recorder appends every step, as it is taken, to a
hidden ``.journal-*.jsonl`` file in that folder (one JSON line per step, flushed and
synced to disk), and removes it when the episode is saved or discarded. A process that
dies in between (SIGKILL, a power cut, a crashed terminal) leaves the journal;
:func:`recover_journals` turns each one into an episode file of the steps typed so far,
marked interrupted, the next time ``record`` or the TUI's Record screen opens that folder.
"""

from __future__ import annotations

import json
import os
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np

from npst_robot.envs import check_behaviour, check_scenario, make_env
from npst_robot.envs.demos import Episode, next_episode_path, save_episode, user_demo_set_dir

RECORDED_INFO_KEYS = ("joint_position_rad", "ee_position_m", "commanded_cell", "reached_cell")


class EpisodeRecorder:
    """Record one episode at a time on a scenario's env."""

    def __init__(self, scenario: str, behaviour: str, seed: int, recorder: str = "keyboard",
                 env=None, env_kwargs: dict | None = None, clock: Callable[[], float] = time.monotonic,
                 extra: dict | None = None, journal_dir=None):
        self.scenario = check_scenario(scenario)
        self.behaviour = check_behaviour(behaviour)
        self.seed = int(seed)
        self.recorder = recorder
        self.env_kwargs = dict(env_kwargs or {})
        self.env = env if env is not None else make_env(scenario, **self.env_kwargs)
        self.clock = clock
        self.extra = dict(extra or {})
        self.journal_dir = Path(journal_dir) if journal_dir is not None else None
        self._journal: Path | None = None
        self.journal_error: str | None = None
        """Why this episode has no journal (or it stopped), else None."""
        self._clear()

    def _clear(self) -> None:
        self._drop_journal()
        self._actions: list[int] = []
        self._states: list[np.ndarray] = []
        self._rewards: list[float] = []
        self._terms: list[bool] = []
        self._truncs: list[bool] = []
        self._times: list[float] = []
        self._infos: dict[str, list] = {}
        self._t0 = 0.0
        self._started = False
        self._created = ""

    @property
    def done(self) -> bool:
        return bool(self._terms and (self._terms[-1] or self._truncs[-1]))

    @property
    def length(self) -> int:
        return len(self._actions)

    def reset(self):
        """Start a new episode (any unsaved one is dropped)."""
        self._clear()
        obs, info = self.env.reset(seed=self.seed)
        self._t0 = self.clock()
        self._created = datetime.now(timezone.utc).isoformat(timespec="seconds")
        self._started = True
        self._record_state(info)
        self._open_journal()
        return obs, info

    def step(self, action: int):
        if not self._started:
            raise RuntimeError("EpisodeRecorder: call reset() before step()")
        if self.done:
            raise RuntimeError("EpisodeRecorder: the episode is over; save() or discard() it")
        obs, reward, term, trunc, info = self.env.step(int(action))
        self._actions.append(int(action))
        self._rewards.append(float(reward))
        self._terms.append(bool(term))
        self._truncs.append(bool(trunc))
        self._record_state(info)
        self._journal_step()
        return obs, reward, term, trunc, info

    def _record_state(self, info: dict) -> None:
        self._states.append(self.env.unwrapped.state.to_array())
        self._times.append(max(self.clock() - self._t0, self._times[-1] if self._times else 0.0))
        for key in RECORDED_INFO_KEYS:
            if key in info:
                self._infos.setdefault(key, []).append(np.asarray(info[key]).tolist())

    # ---------------------------------------------------------------- the journal

    def _open_journal(self) -> None:
        """Start this episode's journal; a folder that cannot take one leaves the recording without it
        (``journal_error`` says why): the journal guards the typed steps, it never stops the recording."""
        self.journal_error = None
        if self.journal_dir is None:
            return
        self._journal = self.journal_dir / f"{JOURNAL_PREFIX}{os.getpid()}-{time.time_ns()}.jsonl"
        head = {"scenario": self.scenario, "behaviour": self.behaviour, "seed": self.seed, "recorder": self.recorder,
                "env_kwargs": self.env_kwargs, "extra": self.extra, "created_utc": self._created}
        try:
            self.journal_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self._journal, self.journal_error = None, f"no journal in {self.journal_dir}: {exc}"
            return
        self._journal_append({"header": head, **self._last_state()})

    def _last_state(self) -> dict:
        return {"state": np.asarray(self._states[-1]).tolist(), "time": self._times[-1],
                "infos": {k: v[-1] for k, v in self._infos.items()}}

    def _journal_step(self) -> None:
        if self._journal is not None:
            self._journal_append({"action": self._actions[-1], "reward": self._rewards[-1],
                                  "term": self._terms[-1], "trunc": self._truncs[-1], **self._last_state()})

    def _journal_append(self, doc: dict) -> None:
        try:
            with open(self._journal, "a", encoding="utf-8") as f:
                f.write(json.dumps(doc) + "\n")
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:  # a full disk: the steps stay in memory, saved (or rescued) as usual
            self.journal_error = f"the journal {self._journal} stopped: {exc}"

    def _drop_journal(self) -> None:
        journal, self._journal = getattr(self, "_journal", None), None
        if journal is not None:
            journal.unlink(missing_ok=True)

    def to_episode(self, interrupted: bool = False) -> Episode:
        """The episode so far. An unfinished episode is only allowed with
        ``interrupted=True`` (Ctrl-C, e-stop): its last step is marked truncated
        and ``extra['interrupted']`` is set, so nothing recorded is lost."""
        if not self._actions:
            raise ValueError("EpisodeRecorder: nothing recorded yet")
        truncs = list(self._truncs)
        extra = dict(self.extra)
        if not self.done:
            if not interrupted:
                raise ValueError("EpisodeRecorder: the episode is not over "
                                 "(pass interrupted=True to keep a partial episode)")
            truncs[-1] = True
            extra["interrupted"] = True
        return Episode(
            scenario=self.scenario, behaviour=self.behaviour, seed=self.seed,
            actions=np.asarray(self._actions), states=np.asarray(self._states),
            rewards=np.asarray(self._rewards), terminations=np.asarray(self._terms),
            truncations=np.asarray(truncs), times_s=np.asarray(self._times),
            recorder=self.recorder, created_utc=self._created, env_kwargs=self.env_kwargs,
            infos={k: np.asarray(v) for k, v in self._infos.items()}, extra=extra,
        )

    def save(self, directory=None, path=None, overwrite: bool = False,
             interrupted: bool = False) -> Path:
        """Write the episode atomically to ``path`` or the next free
        ``episode_NNN.json`` of ``directory`` (default: ``runs/demos/<scenario>/<behaviour>/``, the
        user's recordings; the shipped ``data/demos/`` only when named)."""
        episode = self.to_episode(interrupted=interrupted)
        if path is not None:
            out = save_episode(episode, path, overwrite=overwrite)
        else:
            out = self._save_numbered(episode, Path(directory or user_demo_set_dir(self.scenario, self.behaviour)))
        self._clear()
        return out

    @staticmethod
    def _save_numbered(episode, directory: Path, tries: int = 1000) -> Path:
        """Save under the next free ``episode_NNN.json``; a number another recorder took between the
        look and the write (the atomic link refuses it) is skipped and the next one tried."""
        for _ in range(tries):
            path = next_episode_path(directory)
            try:
                return save_episode(episode, path, overwrite=False)
            except FileExistsError:
                continue  # taken by a recorder beside this one: look again
        raise FileExistsError(f"{directory}: no free episode number after {tries} tries")

    def discard(self) -> None:
        self._clear()


JOURNAL_PREFIX = ".journal-"
"""Journals are hidden files in the demo folder (``episode_*.json`` globs never see them)."""


def recover_journals(directory) -> list[tuple[Path, Path]]:
    """Save every journal left in ``directory`` (a recorder that died mid-episode) as an episode file of
    its steps, marked interrupted, and remove the journal; ``[(journal, episode file), ...]``.

    A journal cut mid-line (the process died while writing it) keeps its whole lines; one with no
    step is removed. A journal that cannot be read or saved stays where it is and is reported by
    the OSError or ValueError raised.
    """
    directory = Path(directory)
    out = []
    for journal in sorted(directory.glob(f"{JOURNAL_PREFIX}*.jsonl")) if directory.is_dir() else []:
        if _writer_alive(journal):
            continue  # another recorder on this folder is still typing into it
        lines = journal.read_text(encoding="utf-8").splitlines()
        docs = []
        for line in lines:
            try:
                docs.append(json.loads(line))
            except ValueError:
                break  # the line being written when the process died
        if len(docs) < 2 or "header" not in docs[0]:
            journal.unlink()
            continue
        head, steps = docs[0]["header"], docs[1:]
        rec = EpisodeRecorder(head["scenario"], head["behaviour"], head["seed"], recorder=head["recorder"],
                              env=_NoEnv(), env_kwargs=head.get("env_kwargs"), extra=head.get("extra"))
        rec._created, rec._started = head.get("created_utc", ""), True
        for doc in docs:
            rec._states.append(np.asarray(doc["state"]))
            rec._times.append(float(doc["time"]))
            for key, value in (doc.get("infos") or {}).items():
                rec._infos.setdefault(key, []).append(value)
        for doc in steps:
            rec._actions.append(int(doc["action"]))
            rec._rewards.append(float(doc["reward"]))
            rec._terms.append(bool(doc["term"]))
            rec._truncs.append(bool(doc["trunc"]))
        episode = rec.to_episode(interrupted=True)
        episode.extra["recovered_from_journal"] = journal.name
        path = EpisodeRecorder._save_numbered(episode, directory)
        journal.unlink()
        out.append((journal, path))
    return out


def _writer_alive(journal: Path) -> bool:
    """Whether the process that writes ``journal`` (its pid is in the name) is another one still running."""
    try:
        pid = int(journal.name[len(JOURNAL_PREFIX):].split("-")[0])
    except ValueError:
        return False
    if pid == os.getpid():
        return False  # this process's own recorders drop their journal when they end
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # alive, someone else's
    return True


class _NoEnv:
    """The env of a recorder rebuilt from a journal: never stepped (the journal holds every state)."""

    unwrapped = None
