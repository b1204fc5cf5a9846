"""The demonstrations as MaxEnt Deep IRL reads them: latent index sequences, checked, and provenance."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from npst_robot.envs.demos import Episode
from npst_robot.envs.latent import LatentSpace


def check_demo_indices(latent: LatentSpace, demo_indices) -> list[np.ndarray]:
    """Validated copies of the demos' latent index sequences (raises ValueError)."""
    if demo_indices is None or len(demo_indices) == 0:
        raise ValueError(f"no demonstrations for {latent.scenario}/{latent.behaviour}: "
                         "IRL needs at least one")
    out = []
    for i, idx in enumerate(demo_indices):
        a = np.asarray(idx)
        if a.ndim != 1 or len(a) == 0:
            raise ValueError(f"demo {i}: expected a non-empty 1-D array of latent states, "
                             f"got shape {a.shape}")
        if not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"demo {i}: latent states must be integers, got dtype {a.dtype}")
        bad = np.nonzero((a < 0) | (a >= latent.n_states))[0]
        if len(bad):
            t = int(bad[0])
            raise ValueError(f"demo {i}: latent state {int(a[t])} at step {t} is out of range "
                             f"0..{latent.n_states - 1} for {latent.scenario}/{latent.behaviour} "
                             "(demos of another scenario or env size?)")
        out.append(a.astype(np.int64))
    return out


def transitions_outside_model(latent: LatentSpace, demo_indices: list[np.ndarray]) -> int:
    """How many demo steps s -> s' no action of the latent model produces (0 for env-recorded demos)."""
    n = 0
    for idx in demo_indices:
        if len(idx) > 1:
            ok = (latent.next_state[idx[:-1]] == idx[1:, None]).any(axis=1)
            n += int((~ok).sum())
    return n


def demo_file_record(ep: Episode, root: Path) -> dict:
    """``{file, sha256, steps, terminated}`` of one demo (``file`` relative to ``root``)."""
    path = Path(ep.path) if ep.path is not None else None
    rec = {"file": None, "sha256": None, "steps": ep.length,
           "terminated": bool(ep.terminations[-1])}
    if path is None and isinstance(ep.extra, dict) and "minari_episode" in ep.extra:
        rec["file"] = f"minari episode {ep.extra['minari_episode']}"  # read in place from a Minari dataset
    if path is not None:
        try:
            rec["file"] = str(path.resolve().relative_to(root.resolve()))
        except ValueError:
            rec["file"] = str(path)
        rec["sha256"] = "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()
    return rec


def episodes_to_indices(latent: LatentSpace, episodes: list[Episode]) -> list[np.ndarray]:
    """The latent index sequence of each episode, checking scenario and behaviour."""
    if not episodes:
        raise ValueError(f"no demonstrations for {latent.scenario}/{latent.behaviour}")
    out = []
    for ep in episodes:
        where = ep.path or "<episode>"
        if ep.scenario != latent.scenario:
            raise ValueError(f"{where}: demo is for scenario {ep.scenario!r}, "
                             f"the latent space is {latent.scenario!r}")
        if ep.behaviour != latent.behaviour:
            raise ValueError(f"{where}: demo is behaviour {ep.behaviour!r}, "
                             f"the latent space is {latent.behaviour!r}")
        out.append(latent.indices(ep.states))
    return out


def one_env(episodes: list[Episode]) -> dict:
    """The env arguments every demo of a set was recorded with (ValueError when they differ)."""
    env_kwargs = episodes[0].env_kwargs
    for ep in episodes[1:]:
        if ep.env_kwargs != env_kwargs:
            raise ValueError(f"{ep.path}: env arguments {ep.env_kwargs} differ from "
                             f"{episodes[0].path}'s {env_kwargs}; one demo set needs one env")
    return env_kwargs


__all__ = ["check_demo_indices", "demo_file_record", "episodes_to_indices", "one_env",
           "transitions_outside_model"]
