"""Where trained networks and rewards live, and how commands find them.

Shipped (committed):   models/<scenario>/<behaviour>-<arch>/model.safetensors (+ .json, curve)
                       models/<scenario>/rewards/<behaviour>/reward.safetensors (+ irl.json)
Produced on demand:    runs/train/<scenario>-<behaviour>-<arch>/...
                       runs/irl/<scenario>-<behaviour>/...
A command looks in runs/ first (your own training wins), then in models/, but it
never picks a user's model whose training is not complete (cancelled, or it failed
its behaviour bar): :func:`resolve_model` says which file it chose and why, and
every command that loads a net prints that (:meth:`Artifact.describe`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from npst_robot.paths import models_dir, runs_dir


def shipped_model_dir(scenario: str, behaviour: str, arch: str) -> Path:
    return models_dir() / scenario / f"{behaviour}-{arch}"


def run_model_dir(scenario: str, behaviour: str, arch: str) -> Path:
    return runs_dir("train", f"{scenario}-{behaviour}-{arch}")


def shipped_reward_dir(scenario: str, behaviour: str) -> Path:
    return models_dir() / scenario / "rewards" / behaviour


def run_reward_dir(scenario: str, behaviour: str) -> Path:
    return runs_dir("irl", f"{scenario}-{behaviour}")


SHIPPED, USER = "shipped", "user"
COMPLETE, CANCELLED, FAILED_BAR, UNKNOWN = "complete", "cancelled", "failed bar", "unknown"
UNCHECKED = "bar not checked"
"""A net saved by ``train`` whose behaviour bar was never recorded: the training was cut off
(killed, Ctrl-C) between writing the net and checking it, so it is not picked automatically."""


@dataclass(frozen=True)
class Artifact:
    """A model file a command would use: where it is, whose it is, and how its training ended.

    ``origin`` is "shipped" (under models/) or "user" (anything else); ``status`` is
    "complete", "cancelled", "failed bar", "bar not checked" (cut off before its bar was
    recorded) or "unknown" (no readable sidecar).
    """

    path: Path
    origin: str
    status: str
    kind: str = "model"
    """"model" (a Q-network's model.safetensors) or "reward" (an IRL reward folder)."""

    @property
    def usable(self) -> bool:
        """Whether commands may pick it without being told to (a complete training, or a shipped file)."""
        return self.origin == SHIPPED or self.status == COMPLETE

    def describe(self) -> str:
        """One line for the console: "shipped model models/grid/content-dqn/model.safetensors (complete)"."""
        from npst_robot.paths import display_path

        return f"{self.origin} {self.kind} {display_path(self.path)} ({self.status})"

    def to_dict(self) -> dict:
        """``{path, origin, status}`` for --json documents and run folders."""
        from npst_robot.paths import display_path

        return {"path": display_path(self.path), "origin": self.origin, "status": self.status}


def model_status(path: Path) -> str:
    """How the training of the model at ``path`` ended, read from its model.json sidecar."""
    sidecar = Path(path).with_suffix(".json")
    try:
        doc = json.loads(sidecar.read_text())
    except (OSError, ValueError):
        return UNKNOWN
    training = doc.get("training") if isinstance(doc, dict) else None
    if not isinstance(training, dict):
        return COMPLETE if isinstance(doc, dict) and isinstance(doc.get("npst"), dict) else UNKNOWN
    if training.get("cancelled"):
        return CANCELLED
    bar = training.get("bar")
    if isinstance(bar, dict) and bar.get("pending"):
        return UNCHECKED  # the marker `train` writes with the net; the bar's record replaces it last
    if isinstance(bar, dict) and bar.get("passes") is False:
        return FAILED_BAR
    return COMPLETE


def _origin(path: Path) -> str:
    try:
        Path(path).resolve().relative_to(models_dir().resolve())
        return SHIPPED
    except ValueError:
        return USER


def describe_model(path: Path) -> Artifact:
    """The Artifact of a given model file (a user's --content-model/--style-model, or a found one)."""
    path = Path(path)
    return Artifact(path=path, origin=_origin(path), status=model_status(path))


def describe_reward(directory: Path) -> Artifact:
    """The Artifact of an IRL reward folder (IRL saves only finished rewards: "complete" when irl.json is there)."""
    directory = Path(directory)
    status = COMPLETE if (directory / "irl.json").is_file() else UNKNOWN
    return Artifact(path=directory, origin=_origin(directory), status=status, kind="reward")


def resolve_reward(scenario: str, behaviour: str) -> Artifact | None:
    """The reward folder commands use for (scenario, behaviour): runs/irl/ first, then models/; or None."""
    found = find_reward(scenario, behaviour)
    return None if found is None else describe_reward(found)


def missing_model_message(scenario: str, behaviour: str, arch: str, prefer_shipped: bool = False) -> str:
    """Why no model was picked for (scenario, behaviour, arch), and what to do about it."""
    how = (f"train it with `npst-robot train --scenario {scenario} --behaviour content --arch {arch}`"
           if behaviour == "content" else
           f"learn the style with `npst-robot styles learn {behaviour} --scenario {scenario} --arch {arch}`")
    msg = f"no trained {scenario}/{behaviour}/{arch} model; {how}"
    passed = [c for c in model_candidates(scenario, behaviour, arch, prefer_shipped) if not c.usable]
    if passed:
        msg += "; passed over: " + ", ".join(c.describe() for c in passed) + " (name it to use it anyway)"
    return msg


def model_candidates(scenario: str, behaviour: str, arch: str, prefer_shipped: bool = False) -> list[Artifact]:
    """Every existing model file for (scenario, behaviour, arch), in the order commands consider them."""
    dirs = [run_model_dir(scenario, behaviour, arch), shipped_model_dir(scenario, behaviour, arch)]
    if prefer_shipped:
        dirs.reverse()
    return [describe_model(d / "model.safetensors") for d in dirs if (d / "model.safetensors").exists()]


def resolve_model(scenario: str, behaviour: str, arch: str, prefer_shipped: bool = False) -> Artifact | None:
    """The model commands use for (scenario, behaviour, arch): the first usable candidate, or None.

    A user's model whose training was cancelled or failed its behaviour bar is passed
    over (name it explicitly to use it anyway).
    """
    for candidate in model_candidates(scenario, behaviour, arch, prefer_shipped):
        if candidate.usable:
            return candidate
    return None


def find_model(scenario: str, behaviour: str, arch: str, prefer_shipped: bool = False) -> Path | None:
    """The model.safetensors to use for (scenario, behaviour, arch), or None (see :func:`resolve_model`)."""
    chosen = resolve_model(scenario, behaviour, arch, prefer_shipped)
    return None if chosen is None else chosen.path


def find_reward(scenario: str, behaviour: str) -> Path | None:
    for d in (run_reward_dir(scenario, behaviour), shipped_reward_dir(scenario, behaviour)):
        if (d / "reward.safetensors").exists():
            return d
    return None
