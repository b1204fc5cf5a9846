"""IRL reward folders: ``reward.safetensors`` and ``irl.json``, written and read back.

:func:`save_reward` writes an :class:`~npst_robot.policies.irl.IRLResult` (the
reward table, the network's weights, provenance and the learning curve);
:func:`load_reward` reads a folder back into a validated :class:`RewardTable`.
Where folders live, and which one a command uses, is
:mod:`npst_robot.policies.artifacts` (``run_reward_dir``, ``find_reward``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from npst_robot.envs.latent import LatentSpace, latent_space
from npst_robot.io import atomic_write_bytes
from npst_robot.policies.artifacts import run_reward_dir
from npst_robot.policies.reward_net import RewardNet

REWARD_FILE = "reward.safetensors"
META_FILE = "irl.json"
FORMAT_NAME = "npst-robot-irl-reward"
FORMAT_VERSION = 1


def _metadata(result, reward_sha: str) -> dict:
    """The ``irl.json`` document of an :class:`~npst_robot.policies.irl.IRLResult`."""
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "scenario": result.scenario,
        "behaviour": result.behaviour,
        "preset": result.preset,
        "config": result.config.to_dict(),
        "seed": result.seed,
        "n_states": result.n_states,
        "latent": dict(getattr(result, "latent_spec", None) or {"kind": "paper"}),
        "score_reference": getattr(result, "score_reference", None),
        "feature_names": list(result.feature_names),
        "net": {"n_inputs": result.net.n_inputs, "hidden": list(result.net.hidden),
                "inputs": "phi+description" if result.config.use_description else "phi"},
        "env_kwargs": result.env_kwargs,
        "horizon": result.horizon,
        "demos_terminate": result.demos_terminate,
        "demos_root": result.demos_root,
        "excluded_demos": list(getattr(result, "excluded_demos", [])),
        "demo_files": result.demo_files,
        "transitions_outside_model": result.transitions_outside_model,
        "reward_min": float(result.reward.min()),
        "reward_max": float(result.reward.max()),
        "history": result.history,
        "reward_file": REWARD_FILE,
        "reward_sha256": reward_sha,
    }


def save_reward(result, directory=None, overwrite: bool = False) -> Path:
    """Write ``reward.safetensors`` and ``irl.json`` atomically into ``directory``.

    Default directory: ``runs/irl/<scenario>-<behaviour>/``
    (:func:`npst_robot.policies.artifacts.run_reward_dir`). Refuses to replace existing
    files unless ``overwrite`` (FileExistsError). Returns the directory.
    """
    from safetensors.torch import save as st_save

    directory = Path(directory) if directory is not None else run_reward_dir(
        result.scenario, result.behaviour)
    reward = np.asarray(result.reward, dtype=np.float32)
    if reward.shape != (result.n_states,) or not np.all(np.isfinite(reward)):
        raise ValueError("save_reward: the reward must be a finite (n_states,) array")
    if not overwrite:
        for name in (REWARD_FILE, META_FILE):
            if (directory / name).exists():
                raise FileExistsError(f"{directory / name} already exists; pass overwrite=True "
                                      "(CLI: --overwrite) to replace it")
    tensors = {"reward": torch.from_numpy(reward.copy())}
    for k, t in result.net.state_dict().items():
        tensors[f"net.{k}"] = t.detach().to(torch.float32).contiguous().clone()
    data = st_save(tensors, metadata={"format": FORMAT_NAME, "format_version": str(FORMAT_VERSION),
                                      "scenario": result.scenario, "behaviour": result.behaviour})
    sha = "sha256:" + hashlib.sha256(data).hexdigest()
    meta = json.dumps(_metadata(result, sha), indent=1, allow_nan=False) + "\n"
    atomic_write_bytes(directory / REWARD_FILE, data, overwrite=overwrite)
    atomic_write_bytes(directory / META_FILE, meta.encode(), overwrite=overwrite)
    return directory


@dataclass
class RewardTable:
    """A saved IRL reward, validated."""

    reward: np.ndarray
    """R(s) per latent state: (n_states,) float32."""
    metadata: dict
    """The parsed ``irl.json``."""
    net_state: dict = field(default_factory=dict)
    """The reward network's weights (name -> tensor, without the 'net.' prefix)."""
    directory: Path | None = None

    @property
    def scenario(self) -> str:
        return self.metadata["scenario"]

    @property
    def behaviour(self) -> str:
        return self.metadata["behaviour"]

    @property
    def demos_terminate(self) -> bool | None:
        return self.metadata.get("demos_terminate")

    @property
    def gamma(self) -> float | None:
        """The discount IRL learned it with (irl.json ``config.gamma``; None where the file does not say)."""
        config = self.metadata.get("config")
        value = config.get("gamma") if isinstance(config, dict) else None
        return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None

    @property
    def latent_spec(self) -> dict | None:
        """How its latent space is built (irl.json ``latent``; None in files older than the field)."""
        return self.metadata.get("latent")

    def latent(self) -> LatentSpace:
        """The latent space the reward is defined on, rebuilt from irl.json alone."""
        return latent_space(self.scenario, self.behaviour, spec=self.latent_spec, **self.metadata.get("env_kwargs", {}))

    def net(self) -> RewardNet:
        """The reward network rebuilt from the metadata and loaded with the saved weights."""
        spec = self.metadata["net"]
        net = RewardNet(spec["n_inputs"], spec["hidden"])
        net.load_state_dict(self.net_state)
        return net


def _fail(path, fld, msg):
    raise ValueError(f"{path}: field '{fld}': {msg}")


def _read_metadata(meta_path: Path) -> dict:
    """``irl.json`` parsed and checked: format, version, required fields, n_states."""
    try:
        meta = json.loads(meta_path.read_bytes())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        _fail(meta_path, "<file>", f"not valid JSON ({exc}); truncated or corrupted")
    if not isinstance(meta, dict):
        _fail(meta_path, "<root>", "expected a JSON object")
    if meta.get("format") != FORMAT_NAME:
        _fail(meta_path, "format", f"expected {FORMAT_NAME!r}, got {meta.get('format')!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        _fail(meta_path, "format_version",
              f"version {meta.get('format_version')!r} is not supported (supported: {FORMAT_VERSION})")
    for key in ("scenario", "behaviour", "n_states", "net", "config"):
        if key not in meta:
            _fail(meta_path, key, "missing")
    n = meta["n_states"]
    if not (isinstance(n, int) and not isinstance(n, bool) and n > 0):
        _fail(meta_path, "n_states", f"expected a positive integer, got {n!r}")
    return meta


def _read_tensors(reward_path: Path, meta: dict) -> tuple[np.ndarray, dict]:
    """The reward table (checked against the metadata's checksum and size) and all tensors."""
    from safetensors.torch import load as st_load

    n = meta["n_states"]
    raw = reward_path.read_bytes()
    sha = meta.get("reward_sha256")
    if sha is not None and sha != "sha256:" + hashlib.sha256(raw).hexdigest():
        _fail(reward_path, "<file>", f"checksum does not match {META_FILE}'s reward_sha256 "
                                     "(the files are from different runs, or one is corrupted)")
    try:
        tensors = st_load(raw)
    except Exception as exc:  # noqa: BLE001 - any parse failure of the header or data
        _fail(reward_path, "<file>", f"not a readable safetensors file ({exc})")
    if "reward" not in tensors:
        _fail(reward_path, "reward", "missing")
    reward = tensors["reward"].to(torch.float32).numpy()
    if reward.ndim != 1 or len(reward) != n:
        _fail(reward_path, "reward", f"expected shape ({n},) from {META_FILE} n_states, "
                                     f"got {tuple(reward.shape)}")
    nonfinite = np.nonzero(~np.isfinite(reward))[0]
    if len(nonfinite):
        _fail(reward_path, "reward", f"{len(nonfinite)} non-finite values (first at state "
                                     f"{int(nonfinite[0])}: {reward[nonfinite[0]]})")
    return reward, tensors


def load_reward(directory, latent: LatentSpace | None = None) -> RewardTable:
    """Read and validate a reward directory; raises ValueError naming the file and field.

    The table's size is checked against ``latent`` (default: the latent space
    of the metadata's scenario, behaviour and env arguments).
    """
    directory = Path(directory)
    meta_path, reward_path = directory / META_FILE, directory / REWARD_FILE
    for p in (meta_path, reward_path):
        if not p.is_file():
            _fail(p, "<file>", "no such file (not an IRL reward directory?)")
    meta = _read_metadata(meta_path)
    reward, tensors = _read_tensors(reward_path, meta)
    if latent is None:
        try:
            latent = latent_space(meta["scenario"], meta["behaviour"], spec=meta.get("latent"),
                                  **meta.get("env_kwargs", {}))
        except (TypeError, ValueError) as exc:
            _fail(meta_path, "scenario", f"no latent space for it ({exc})")
    if (latent.scenario, latent.behaviour) != (meta["scenario"], meta["behaviour"]):
        _fail(meta_path, "behaviour", f"reward is for {meta['scenario']}/{meta['behaviour']}, "
                                      f"the latent space is {latent.scenario}/{latent.behaviour}")
    if latent.n_states != meta["n_states"]:
        _fail(reward_path, "reward", f"{meta['n_states']} states, but the {latent.scenario}/{latent.behaviour} "
                                     f"latent space has {latent.n_states}")
    net_state = {k[len("net."):]: v for k, v in tensors.items() if k.startswith("net.")}
    return RewardTable(reward=reward, metadata=meta, net_state=net_state, directory=directory)


__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "META_FILE", "REWARD_FILE", "RewardTable", "load_reward",
           "save_reward"]
