"""Checkpoints: safetensors weights plus a JSON sidecar.

``<name>.safetensors`` holds the tensors and, in its header metadata, the
sidecar's JSON (the authoritative copy); ``<name>.json`` is the same document
for people and tools. The document is a :class:`CheckpointMeta`: building one
checks every field's type, and loading checks the file's document the same way
(a clear error naming the file and the field). Loading rebuilds the
architecture from the metadata, checks every field the caller expects
(architecture, scenario, observation shape, action count) and every tensor's
shape, and refuses a mismatch with a message naming what differs. Writing is
atomic (temp file + fsync + rename) and never replaces an existing checkpoint
unless asked. No pickle, no ``torch.load``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load as st_load, save as st_save

from npst_robot.io import atomic_write_bytes
from npst_robot.policies.qnets import build_qnet, check_arch
from npst_robot.paths import source_checkout

CHECKPOINT_FORMAT = "npst-robot-qnet"
CHECKPOINT_VERSION = 1
REQUIRED = ("format", "format_version", "arch", "scenario", "behaviour", "obs_shape", "n_actions")


class CheckpointError(ValueError):
    """A checkpoint is missing, corrupted, or not what the caller asked for."""


# field -> (type its value must have, words for the error message)
_KINDS = {"format": (str, "a string"), "format_version": (int, "an integer"), "arch": (str, "a string"),
          "scenario": (str, "a string"), "behaviour": (str, "a string"),
          "obs_shape": (tuple, "a list of integers"), "n_actions": (int, "an integer"),
          "preset": (str, "a string"), "seed": (int, "an integer"), "git_commit": (str, "a string"),
          "reward_source": (dict, "a JSON object"), "training": (dict, "a JSON object"),
          "npst": (dict, "a JSON object"), "weights_sha256": (str, "a string")}


def _is(value, kind) -> bool:
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is tuple:
        return isinstance(value, (list, tuple)) and all(_is(v, int) for v in value)
    return isinstance(value, kind)


def _check_field(source, key: str, value) -> None:
    kind, words = _KINDS[key]
    if not _is(value, kind):
        raise CheckpointError(f"{source}: metadata field '{key}' must be {words}, got {value!r}")


@dataclass(frozen=True, eq=False)
class CheckpointMeta(Mapping):
    """The metadata of a checkpoint (model.json), one field per key.

    Optional fields left at None are absent from the document; keys this class
    does not name are kept in ``extra`` as they are. It reads like the JSON
    document it stands for (``meta["obs_shape"]`` is a list, ``meta.get(...)``),
    and compares equal to it.
    """

    arch: str
    scenario: str
    behaviour: str
    obs_shape: tuple[int, ...]
    n_actions: int
    preset: str | None = None
    seed: int | None = None
    git_commit: str | None = None
    reward_source: dict | None = None
    training: dict | None = None
    npst: dict | None = None
    extra: dict = field(default_factory=dict)
    format: str = CHECKPOINT_FORMAT
    format_version: int = CHECKPOINT_VERSION
    weights_sha256: str | None = None

    def __post_init__(self):
        if isinstance(self.obs_shape, list):
            object.__setattr__(self, "obs_shape", tuple(self.obs_shape))

    @classmethod
    def from_dict(cls, doc: Mapping, source="checkpoint metadata") -> "CheckpointMeta":
        """The metadata of a JSON document; CheckpointError naming ``source`` and the field if it is invalid."""
        if not isinstance(doc, Mapping):
            raise CheckpointError(f"{source}: metadata is not a JSON object")
        for key in REQUIRED:
            if key not in doc:
                raise CheckpointError(f"{source}: metadata field '{key}' is missing")
            _check_field(source, key, doc[key])
        known = {k: v for k, v in doc.items() if k in _KINDS and v is not None}
        extra = {k: v for k, v in doc.items() if k not in known}
        meta = cls(**known, extra=extra)
        meta.validate(source)
        return meta

    def validate(self, source="checkpoint metadata") -> None:
        """Every field has its type and the format is this one; CheckpointError naming ``source`` and the field."""
        for key in _KINDS:
            value = getattr(self, key)
            if value is not None or key in REQUIRED:
                _check_field(source, key, value)
        if self.format != CHECKPOINT_FORMAT:
            raise CheckpointError(f"{source}: field 'format' is {self.format!r}, expected {CHECKPOINT_FORMAT!r}")
        if self.format_version != CHECKPOINT_VERSION:
            raise CheckpointError(f"{source}: field 'format_version' {self.format_version} is not "
                                  f"supported (supported: {CHECKPOINT_VERSION})")

    def to_dict(self) -> dict:
        """The JSON document (the sidecar's keys and values)."""
        doc = dict(self.extra)
        for key in _KINDS:
            value = getattr(self, key)
            if value is not None:
                doc[key] = list(value) if key == "obs_shape" else value
        return doc

    def replace(self, **changes) -> "CheckpointMeta":
        return dataclasses.replace(self, **changes)

    def __getitem__(self, key):
        return self.to_dict()[key]

    def __iter__(self):
        return iter(self.to_dict())

    def __len__(self) -> int:
        return len(self.to_dict())


@dataclass
class Checkpoint:
    net: torch.nn.Module
    meta: CheckpointMeta
    path: Path


def git_commit() -> str:
    """The source checkout's commit; "unknown" for an installed wheel or without git."""
    checkout = source_checkout()
    if checkout is None:
        return "unknown"
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=checkout,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _paths(path) -> tuple[Path, Path]:
    p = Path(path)
    if p.suffix in (".safetensors", ".json"):
        p = p.with_suffix("")
    return p.with_suffix(".safetensors"), p.with_suffix(".json")


def save_checkpoint(net: torch.nn.Module, path, meta: CheckpointMeta | Mapping, overwrite: bool = False) -> Path:
    """Write ``net`` and ``meta`` (a CheckpointMeta, or its JSON document) atomically; returns the .safetensors path."""
    weights_path, sidecar_path = _paths(path)
    meta = _meta_to_save(meta, weights_path)
    tensors = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    for k, v in tensors.items():
        if not torch.isfinite(v).all():
            raise CheckpointError(f"refusing to save {weights_path}: tensor '{k}' has NaN or inf values")
    doc = meta.to_dict()
    data = st_save(tensors, metadata={"npst_robot": json.dumps(doc, sort_keys=True)})
    doc["weights_sha256"] = hashlib.sha256(data).hexdigest()
    if not overwrite and weights_path.exists():
        raise FileExistsError(f"{weights_path} already exists; pass overwrite=True (CLI: --overwrite)")
    atomic_write_bytes(weights_path, data, overwrite=overwrite)
    atomic_write_bytes(sidecar_path, (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode(),
                       overwrite=True)
    return weights_path


def _meta_to_save(meta, weights_path: Path) -> CheckpointMeta:
    if not isinstance(meta, CheckpointMeta):
        doc = {"format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_VERSION, **meta}
        if "obs_shape" in doc:
            doc["obs_shape"] = _int_shape(doc["obs_shape"])
        meta = CheckpointMeta.from_dict(doc, source=f"checkpoint metadata for {weights_path}")
    else:
        meta = meta.replace(obs_shape=_int_shape(meta.obs_shape))
        meta.validate(f"checkpoint metadata for {weights_path}")
    if meta.git_commit is None and "git_commit" not in meta.extra:
        meta = meta.replace(git_commit=git_commit())
    return meta


def _int_shape(shape):
    """``shape`` as plain ints (numpy or torch sizes included); left as it is when it is not one."""
    try:
        return [int(v) for v in shape]
    except (TypeError, ValueError):
        return shape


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


def verify_sha256(weights_path: Path, sidecar_path: Path, actual: str | None) -> None:
    """CheckpointError unless ``actual`` (the file's sha256) is the one the sidecar records."""
    try:
        doc = json.loads(sidecar_path.read_text())
    except FileNotFoundError:
        return  # no sidecar: nothing recorded to compare with
    except (OSError, ValueError):
        raise CheckpointError(f"{sidecar_path}: unreadable or not JSON, so {weights_path.name} cannot be "
                              f"verified; restore the file or train again") from None
    recorded = doc.get("weights_sha256") if isinstance(doc, dict) else None
    if recorded is not None and recorded != actual:
        raise CheckpointError(f"{weights_path}: its sha256 ({str(actual)[:12]}...) is not the one "
                              f"{sidecar_path.name} records ({str(recorded)[:12]}...): the file was modified, "
                              f"or it is truncated or corrupted; restore it or train again")


def load_checkpoint(path, arch: str | None = None, scenario: str | None = None,
                    behaviour: str | None = None, obs_shape=None, n_actions: int | None = None) -> Checkpoint:
    """Load and verify a checkpoint; every given expectation must match.

    The file's sha256 must equal the ``weights_sha256`` its ``model.json`` sidecar
    records (when there is a sidecar): a modified or corrupted file is refused, naming it.
    """
    weights_path, sidecar_path = _paths(path)
    meta = CheckpointMeta.from_dict(read_metadata(weights_path), source=weights_path)
    expected = {"arch": arch, "scenario": scenario, "behaviour": behaviour,
                "obs_shape": list(obs_shape) if obs_shape is not None else None, "n_actions": n_actions}
    diffs = [f"{k}: checkpoint has {meta[k]!r}, expected {v!r}" for k, v in expected.items()
             if v is not None and meta[k] != v]
    if diffs:
        raise CheckpointError(f"{weights_path} does not match: " + "; ".join(diffs))
    check_arch(meta.arch)
    net = build_qnet(meta.arch, meta.obs_shape, meta.n_actions)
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
    verify_sha256(weights_path, sidecar_path, meta.weights_sha256)
    net.load_state_dict(tensors)
    net.eval()
    return Checkpoint(net=net, meta=meta, path=weights_path)
