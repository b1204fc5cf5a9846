"""TEO's right arm (fixed trunk) as a Pinocchio model built from its DH table.

The chain is the one TEO's own Cartesian controller uses (KDL):

    base --H0--> shoulder --link 0..5 (standard DH)--> wrist --HN--> TCP

Each link is standard (Spong) DH, ``theta = q + offset``:
``RotZ(theta) . TransZ(d) . TransX(a) . RotX(alpha)`` (KDL ``Frame::DH``).
Because ``RotZ(q + offset) = RotZ(q) . RotZ(offset)``, link ``i`` is a
revolute-Z joint followed by the fixed transform
``C_i = RotZ(offset) . TransZ(d) . TransX(a) . RotX(alpha)``; in Pinocchio,
joint 0 sits at ``H0`` in the base, joint ``i`` at ``C_{i-1}`` in joint
``i-1``, and the TCP frame at ``C_5 . HN`` in joint 5.

Frames: the base is TEO's root waist (x forward, y to TEO's left, z up).
Units: metres and radians everywhere in this module; the TOML file is the only
place with degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin

from npst_robot.paths import config_dir
from npst_robot.schema import ConfigError, RobotFile, load_toml, validate

TCP_FRAME = "tcp"


def default_robot_config_path() -> Path:
    return config_dir() / "robot" / "teo_right_arm.toml"


@dataclass(frozen=True)
class DHLink:
    """One standard-DH row: ``theta = q + offset_rad``."""

    offset_rad: float
    d_m: float
    a_m: float
    alpha_rad: float


@dataclass(frozen=True)
class KinematicsConfig:
    """Everything the arm model needs, in SI units."""

    joint_names: tuple[str, ...]
    h0: np.ndarray
    """Base -> first joint frame, 4x4 homogeneous (metres)."""
    hn: np.ndarray
    """Last link -> TCP, 4x4 homogeneous (metres)."""
    dh: tuple[DHLink, ...]
    lower_rad: np.ndarray
    """Soft joint limits (the drives' configured min)."""
    upper_rad: np.ndarray
    """Soft joint limits (the drives' configured max)."""
    max_velocity_rad_s: np.ndarray
    limit_margin_rad: float
    """IK keeps every joint this far inside the soft limits."""

    @property
    def n_joints(self) -> int:
        return len(self.dh)


def _matrix16(values: Sequence[float], name: str) -> np.ndarray:
    m = np.asarray(values, dtype=float)
    if m.shape != (16,):
        raise ValueError(f"{name} must have 16 row-major values, got {m.size}")
    m = m.reshape(4, 4)
    if not np.allclose(m[3], [0, 0, 0, 1]) or not np.allclose(
        m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-9
    ):
        raise ValueError(f"[kinematics] {name} is not a rigid transform")
    return m


def kinematics_config_from_dict(doc: dict, source: str = "<robot config>") -> KinematicsConfig:
    """Build the config from a parsed robot TOML document (degrees -> radians); ConfigError naming ``source``."""
    checked = validate(RobotFile, doc, source)
    if checked.kinematics is None:
        raise ConfigError(f"{source}: lacks the [kinematics] table (H0, HN, dh) the arm model needs")
    joints = doc["joints"]
    kin = doc["kinematics"]
    dh = tuple(
        DHLink(math.radians(row[0]), float(row[1]), float(row[2]), math.radians(row[3]))
        for row in kin["dh"]
    )
    if len(dh) != len(joints):
        raise ValueError(f"{len(dh)} DH rows for {len(joints)} joints")
    return KinematicsConfig(
        joint_names=tuple(j["name"] for j in joints),
        h0=_matrix16(kin["H0"], "H0"),
        hn=_matrix16(kin["HN"], "HN"),
        dh=dh,
        lower_rad=np.radians([float(j["min_deg"]) for j in joints]),
        upper_rad=np.radians([float(j["max_deg"]) for j in joints]),
        max_velocity_rad_s=np.radians([float(j["max_velocity_deg_s"]) for j in joints]),
        limit_margin_rad=math.radians(float(kin.get("limit_margin_deg", 0.0))),
    )


def load_kinematics_config(path: str | Path | None = None) -> KinematicsConfig:
    """Read the arm's kinematics and limits from its robot TOML file."""
    path = Path(path) if path is not None else default_robot_config_path()
    return kinematics_config_from_dict(load_toml(path, "robot config"), source=str(path))


# ----------------------------------------------------------------- plain numpy


def dh_matrix(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """KDL ``Frame::DH``: RotZ(theta) . TransZ(d) . TransX(a) . RotX(alpha)."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def fk_dh(config: KinematicsConfig, q: Sequence[float]) -> np.ndarray:
    """Base -> TCP as a 4x4 matrix, by multiplying the DH table out (reference)."""
    q = np.asarray(q, dtype=float)
    m = config.h0.copy()
    for qi, link in zip(q, config.dh):
        m = m @ dh_matrix(qi + link.offset_rad, link.d_m, link.a_m, link.alpha_rad)
    return m @ config.hn


# ------------------------------------------------------------------- pinocchio


def _se3(m: np.ndarray) -> pin.SE3:
    return pin.SE3(np.ascontiguousarray(m[:3, :3]), np.ascontiguousarray(m[:3, 3]))


class ArmModel:
    """Pinocchio model of the arm, its data, the TCP frame and the limits.

    ``model`` and ``data`` follow Pinocchio's split (the model is shared, the
    data is scratch space). Not thread-safe: give each thread its own
    ``ArmModel``.
    """

    def __init__(self, config: KinematicsConfig):
        self.config = config
        n = config.n_joints
        model = pin.Model()
        model.name = "teo_right_arm"
        parent = 0
        placement = _se3(config.h0)
        frame = 0
        for i, (name, link) in enumerate(zip(config.joint_names, config.dh)):
            jid = model.addJoint(
                parent,
                pin.JointModelRZ(),
                placement,
                name,
                np.array([1e3]),
                np.array([config.max_velocity_rad_s[i]]),
                np.array([config.lower_rad[i]]),
                np.array([config.upper_rad[i]]),
            )
            frame = model.addJointFrame(jid, frame)
            parent = jid
            c_i = dh_matrix(link.offset_rad, link.d_m, link.a_m, link.alpha_rad)
            placement = _se3(c_i)
        # After the loop ``placement`` is C_5; the TCP adds HN on top of it.
        tcp = pin.Frame(
            TCP_FRAME, parent, frame, _se3(placement.homogeneous @ config.hn), pin.FrameType.OP_FRAME
        )
        self.tcp_frame_id = model.addFrame(tcp)
        self.model = model
        self.data = model.createData()
        self.nq = n
        self.lower_rad = np.array(config.lower_rad, dtype=float)
        self.upper_rad = np.array(config.upper_rad, dtype=float)
        self.max_velocity_rad_s = np.array(config.max_velocity_rad_s, dtype=float)
        margin = config.limit_margin_rad
        self.ik_lower_rad = self.lower_rad + margin
        self.ik_upper_rad = self.upper_rad - margin
        if np.any(self.ik_lower_rad >= self.ik_upper_rad):
            raise ValueError("limit margin leaves no room inside the soft limits")

    @classmethod
    def from_config(cls, path: str | Path | None = None) -> "ArmModel":
        return cls(load_kinematics_config(path))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.config.joint_names

    def tcp_pose(self, q: Sequence[float]) -> pin.SE3:
        """Base -> TCP placement (``oMtcp``)."""
        q = np.asarray(q, dtype=float)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tcp_frame_id].copy()

    def tcp_position(self, q: Sequence[float]) -> np.ndarray:
        """TCP position in the base frame (m)."""
        q = np.asarray(q, dtype=float)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tcp_frame_id].translation.copy()

    def position_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (3,) and its Jacobian d p / d q (3, nq), base-aligned."""
        # computeFrameJacobian runs the joint FK and updates oMf[tcp] as well.
        jac = pin.computeFrameJacobian(
            self.model, self.data, q, self.tcp_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return self.data.oMf[self.tcp_frame_id].translation.copy(), jac[:3, :]

    def within_limits(self, q: Sequence[float], margin_rad: float = 0.0, atol: float = 1e-9) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(
            np.all(q >= self.lower_rad + margin_rad - atol)
            and np.all(q <= self.upper_rad - margin_rad + atol)
        )

    def clamp_ik(self, q: np.ndarray) -> np.ndarray:
        """Clamp into the soft limits minus the configured margin."""
        return np.clip(q, self.ik_lower_rad, self.ik_upper_rad)
