"""Load an arm's configuration from TOML (degrees in the file, radians here)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from npst_robot.drivers.types import ArmConfig, JointLimits
from npst_robot.paths import config_dir
from npst_robot.schema import RobotFile, load_toml, validate

DEFAULT_CONFIG_NAME = "teo_right_arm.toml"


@dataclass(frozen=True)
class JointHardware:
    """Per-joint drive data a backend needs at its edge."""

    name: str
    can_id: int
    gear_ratio: float
    encoder_pulses: int
    reverse: bool


def default_config_path() -> Path:
    return config_dir() / "robot" / DEFAULT_CONFIG_NAME


def load_arm_config(path: str | Path | None = None) -> ArmConfig:
    """Read ``config/robot/teo_right_arm.toml`` (or ``path``) into an :class:`ArmConfig`.

    ``extra`` holds ``name``, ``joints`` (a tuple of :class:`JointHardware`),
    and the ``yarp``, ``can`` and ``kinematics`` tables as dicts.
    """
    p = Path(path) if path is not None else default_config_path()
    return arm_config_from_dict(load_toml(p, "arm config"), source=str(p))


def arm_config_from_dict(raw: dict, source: str = "<dict>") -> ArmConfig:
    validate(RobotFile, raw, source)  # types, ranges, unknown keys: ConfigError naming the file, table and key
    joints = raw.get("joints")
    if not joints:
        raise ValueError(f"{source}: no [[joints]] entries")
    names, lo, hi, vel, hw = [], [], [], [], []
    for i, j in enumerate(joints):
        try:
            name = str(j["name"])
            mn, mx = float(j["min_deg"]), float(j["max_deg"])
            v = float(j["max_velocity_deg_s"])
        except KeyError as err:
            raise ValueError(f"{source}: joint #{i} lacks key {err}") from None
        if not mn < mx:
            raise ValueError(f"{source}: joint {name}: min_deg {mn} is not below max_deg {mx}")
        if not v > 0:
            raise ValueError(f"{source}: joint {name}: max_velocity_deg_s must be positive, got {v}")
        names.append(name)
        lo.append(math.radians(mn))
        hi.append(math.radians(mx))
        vel.append(math.radians(v))
        hw.append(JointHardware(
            name=name,
            can_id=int(j.get("can_id", 0)),
            gear_ratio=float(j.get("gear_ratio", 1.0)),
            encoder_pulses=int(j.get("encoder_pulses", 4096)),
            reverse=bool(j.get("reverse", False)),
        ))
    if len(set(names)) != len(names):
        raise ValueError(f"{source}: duplicate joint names")
    period = float(raw.get("control_period_s", 0.02))
    if not period > 0:
        raise ValueError(f"{source}: control_period_s must be positive")
    limits = JointLimits(np.array(lo), np.array(hi), np.array(vel))
    extra = {
        "name": raw.get("name", "arm"),
        "source": source,
        "joints": tuple(hw),
        "yarp": dict(raw.get("yarp") or {}),
        "can": dict(raw.get("can") or {}),
        "mujoco": dict(raw.get("mujoco") or {}),
        "kinematics": dict(raw.get("kinematics") or {}),  # the schema allows an absent (None) table
    }
    return ArmConfig(joint_names=tuple(names), limits=limits, control_period_s=period, extra=extra)
