"""Checkpoints: safetensors weights plus a JSON sidecar.

``<name>.safetensors`` holds the tensors and, in its header metadata, the
sidecar's JSON (the authoritative copy); ``<name>.json`` is the same document
for people and tools. Loading rebuilds the architecture from the metadata,
checks every field the caller expects (architecture, scenario, observation
shape, action count) and every tensor's shape, and refuses a mismatch with a
message naming what differs. Writing is atomic (temp file + fsync + rename)
and never replaces an existing checkpoint unless asked. No pickle, no
``torch.load``.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load as st_load, save as st_save

from npst_robot.io import atomic_write_bytes
from npst_robot.policies.qnets import build_qnet, check_arch
from npst_robot.paths import project_root

CHECKPOINT_FORMAT = "npst-robot-qnet"
CHECKPOINT_VERSION = 1
REQUIRED = ("format", "format_version", "arch", "scenario", "behaviour", "obs_shape", "n_actions")


class CheckpointError(ValueError):
    """A checkpoint is missing, corrupted, or not what the caller asked for."""


@dataclass
class Checkpoint:
    net: torch.nn.Module
    meta: dict
    path: Path


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=project_root(),
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _paths(path) -> tuple[Path, Path]:
    p = Path(path)
    if p.suffix in (".safetensors", ".json"):
        p = p.with_suffix("")
    return p.with_suffix(".safetensors"), p.with_suffix(".json")


def save_checkpoint(net: torch.nn.Module, path, meta: dict, overwrite: bool = False) -> Path:
    """Write ``net`` and ``meta`` atomically; returns the .safetensors path."""
    weights_path, sidecar_path = _paths(path)
    for key in ("arch", "scenario", "behaviour", "obs_shape", "n_actions"):
        if key not in meta:
            raise CheckpointError(f"checkpoint metadata for {weights_path} lacks '{key}'")
    tensors = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    for k, v in tensors.items():
        if not torch.isfinite(v).all():
            raise CheckpointError(f"refusing to save {weights_path}: tensor '{k}' has NaN or inf values")
    doc = {"format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_VERSION, **meta}
    doc["obs_shape"] = [int(v) for v in doc["obs_shape"]]
    doc.setdefault("git_commit", git_commit())
    data = st_save(tensors, metadata={"npst_robot": json.dumps(doc, sort_keys=True)})
    doc["weights_sha256"] = hashlib.sha256(data).hexdigest()
    if not overwrite and weights_path.exists():
        raise FileExistsError(f"{weights_path} already exists; pass overwrite=True (CLI: --overwrite)")
    atomic_write_bytes(weights_path, data, overwrite=overwrite)
    atomic_write_bytes(sidecar_path, (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode(),
                       overwrite=True)
    return weights_path


def read_metadata(path) -> dict:
    weights_path, _ = _paths(path)
    try:
        raw = weights_path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"{weights_path}: no such checkpoint") from None
    try:
        n = int.from_bytes(raw[:8], "little")
        header = json.loads(raw[8 : 8 + n])
        meta = json.loads(header["__metadata__"]["npst_robot"])
    except (ValueError, KeyError, TypeError):
        raise CheckpointError(f"{weights_path}: not an npst-robot checkpoint (header unreadable or "
                              f"missing its metadata; truncated or corrupted?)") from None
    meta["weights_sha256"] = hashlib.sha256(raw).hexdigest()
    return meta


def load_checkpoint(path, arch: str | None = None, scenario: str | None = None,
                    behaviour: str | None = None, obs_shape=None, n_actions: int | None = None) -> Checkpoint:
    """Load and verify a checkpoint; every given expectation must match."""
    weights_path, _ = _paths(path)
    meta = read_metadata(weights_path)
    for key in REQUIRED:
        if key not in meta:
            raise CheckpointError(f"{weights_path}: metadata field '{key}' is missing")
    if meta["format"] != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{weights_path}: field 'format' is {meta['format']!r}, expected {CHECKPOINT_FORMAT!r}")
    if meta["format_version"] != CHECKPOINT_VERSION:
        raise CheckpointError(f"{weights_path}: field 'format_version' {meta['format_version']} is not "
                              f"supported (supported: {CHECKPOINT_VERSION})")
    expected = {"arch": arch, "scenario": scenario, "behaviour": behaviour,
                "obs_shape": list(obs_shape) if obs_shape is not None else None, "n_actions": n_actions}
    diffs = [f"{k}: checkpoint has {meta[k]!r}, expected {v!r}" for k, v in expected.items()
             if v is not None and meta[k] != v]
    if diffs:
        raise CheckpointError(f"{weights_path} does not match: " + "; ".join(diffs))
    check_arch(meta["arch"])
    net = build_qnet(meta["arch"], tuple(meta["obs_shape"]), int(meta["n_actions"]))
    try:
        tensors = st_load(weights_path.read_bytes())
    except (SafetensorError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"{weights_path}: cannot read tensors ({exc}); truncated or corrupted?") from None
    own = net.state_dict()
    missing = sorted(set(own) - set(tensors))
    extra = sorted(set(tensors) - set(own))
    if missing or extra:
        raise CheckpointError(f"{weights_path}: tensors do not fit a {meta['arch']} "
                              f"(missing {missing[:3]}, unexpected {extra[:3]})")
    for k, v in own.items():
        if tuple(tensors[k].shape) != tuple(v.shape):
            raise CheckpointError(f"{weights_path}: tensor '{k}' has shape {tuple(tensors[k].shape)}, "
                                  f"a {meta['arch']} for {meta['obs_shape']} needs {tuple(v.shape)}")
        if not torch.isfinite(tensors[k]).all():
            raise CheckpointError(f"{weights_path}: tensor '{k}' has NaN or inf values")
    net.load_state_dict(tensors)
    net.eval()
    return Checkpoint(net=net, meta=meta, path=weights_path)
