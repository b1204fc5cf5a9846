"""The MuJoCo model of the arm and the canvas, generated from our own configuration.

    xml = build_mjcf(load_arm_config(), CanvasSpec.from_toml())

The robot TOML is the single source: the chain is its ``[kinematics]`` table (the one the
Pinocchio model uses), the joint limits its ``[[joints]]``, the physics figures its
``[mujoco]`` table (masses, damping, armature, torque limits, the position loop's gains;
their sources are in docs/robot.md). Frames follow the kinematic model: body ``link<i>``
carries hinge ``i`` about its own z axis and sits at ``H0`` (``i = 0``) or at
``C_{i-1} = RotZ(offset) TransZ(d) TransX(a) RotX(alpha)`` in the previous link; the brush
site ``tcp`` is at ``C_5 HN`` in the last link. The world frame is the arm's base (TEO's
root waist, fixed trunk), gravity along -z.

Actuators: one servo per joint (MuJoCo ``general``, affine bias): the torque
``kp (ctrl - q) - kd dq/dt``, clipped at the torque limit, evaluated by MuJoCo at every
physics step; drivers/mujoco/physics.py sets ``ctrl``.

Geometry: each link is a capsule from its joint to the next (a sphere where the DH link has
no length), with the link's mass spread uniformly over it (MuJoCo derives the inertia).
The canvas is a static body in front of the arm with one thin box per cell
(``cell_<row>_<col>``); nothing collides (contype 0): painting is judged by distance
(drivers/mujoco/arm.py), as the monitor is not a surface the arm pushes against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from npst_robot.drivers.types import ArmConfig
from npst_robot.paths import config_dir

TCP_SITE = "tcp"
#: The robot TOML's [mujoco] keys with one value per joint (or per DH link).
PER_JOINT = ("link_mass_kg", "damping_nms_rad", "armature_kgm2", "torque_limit_nm", "kp", "ki", "kd")
SCALARS = ("link_radius_m", "timestep_s", "following_error_limit_rad")


class ModelError(ValueError):
    """The configuration cannot make a model; the message names the file and field."""


@dataclass(frozen=True)
class PhysicsSpec:
    """The [mujoco] table of the robot TOML, checked (SI units)."""

    link_mass_kg: tuple[float, ...]
    damping_nms_rad: tuple[float, ...]
    armature_kgm2: tuple[float, ...]
    torque_limit_nm: tuple[float, ...]
    kp: tuple[float, ...]
    ki: tuple[float, ...]
    kd: tuple[float, ...]
    link_radius_m: float
    timestep_s: float
    following_error_limit_rad: float

    @classmethod
    def from_config(cls, config: ArmConfig) -> "PhysicsSpec":
        source = config.extra.get("source", "<robot config>")
        table = dict(config.extra.get("mujoco") or {})
        if not table:
            raise ModelError(f"{source}: no [mujoco] table (the physics model's masses, damping and gains)")
        n = len(config.joint_names)
        unknown = sorted(set(table) - set(PER_JOINT) - set(SCALARS))
        if unknown:
            raise ModelError(f"{source}: [mujoco] unknown key(s) {', '.join(unknown)} "
                             f"(valid: {', '.join(PER_JOINT + SCALARS)})")
        values = {}
        for key in PER_JOINT:
            raw = table.get(key)
            if not isinstance(raw, (list, tuple)) or len(raw) != n:
                raise ModelError(f"{source}: [mujoco] {key} must list {n} numbers (one per joint), got {raw!r}")
            vals = tuple(float(v) for v in raw)
            floor_ok = all(v > 0 for v in vals) if key in ("link_mass_kg", "torque_limit_nm", "kp") else \
                all(v >= 0 for v in vals)
            if not floor_ok or not all(math.isfinite(v) for v in vals):
                need = "positive" if key in ("link_mass_kg", "torque_limit_nm", "kp") else "non-negative"
                raise ModelError(f"{source}: [mujoco] {key} must be {need} finite numbers, got {list(raw)}")
            values[key] = vals
        for key in SCALARS:
            raw = table.get(key)
            if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not (math.isfinite(raw) and raw > 0):
                raise ModelError(f"{source}: [mujoco] {key} must be a positive number, got {raw!r}")
            values[key] = float(raw)
        period = config.control_period_s
        substeps = period / values["timestep_s"]
        if abs(substeps - round(substeps)) > 1e-6 or round(substeps) < 1:
            raise ModelError(f"{source}: [mujoco] timestep_s {values['timestep_s']} must divide control_period_s "
                             f"{period} into a whole number of physics steps")
        return cls(**values)

    def substeps(self, period_s: float) -> int:
        """Physics steps per control period."""
        return int(round(period_s / self.timestep_s))


@dataclass(frozen=True)
class CanvasSpec:
    """The canvas geometry (config/canvas.toml) as the model needs it."""

    rows: int
    cols: int
    cell_size_m: float
    centre_m: tuple[float, float, float]
    row_direction: tuple[float, float, float]
    col_direction: tuple[float, float, float]

    @classmethod
    def from_toml(cls, path: str | Path | None = None) -> "CanvasSpec":
        from npst_robot.schema import CanvasFile, load_toml, validate

        p = Path(path) if path is not None else config_dir() / "canvas.toml"
        raw = load_toml(p, "canvas config")
        validate(CanvasFile, raw, str(p))
        return cls(rows=int(raw.get("rows", 16)), cols=int(raw.get("cols", 16)),
                   cell_size_m=float(raw["cell_size_m"]), centre_m=tuple(map(float, raw["centre_m"])),
                   row_direction=tuple(map(float, raw["row_direction"])),
                   col_direction=tuple(map(float, raw["col_direction"])))

    @property
    def normal(self) -> np.ndarray:
        """The plane's unit normal (row x col direction)."""
        n = np.cross(self.row_direction, self.col_direction)
        return n / np.linalg.norm(n)

    def cell_centre(self, row: int, col: int) -> np.ndarray:
        c = np.asarray(self.centre_m, dtype=float)
        return (c + (col - (self.cols - 1) / 2) * self.cell_size_m * np.asarray(self.col_direction)
                + (row - (self.rows - 1) / 2) * self.cell_size_m * np.asarray(self.row_direction))


def dh_transform(offset: float, d: float, a: float, alpha: float) -> np.ndarray:
    """``RotZ(offset) TransZ(d) TransX(a) RotX(alpha)`` as a 4x4 matrix."""
    ct, st, ca, sa = math.cos(offset), math.sin(offset), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def chain(config: ArmConfig) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """(H0, [C_0 .. C_{n-1}], HN) from the robot TOML's [kinematics] (radians, metres)."""
    source = config.extra.get("source", "<robot config>")
    kin = dict(config.extra.get("kinematics") or {})
    n = len(config.joint_names)
    for key in ("H0", "HN", "dh"):
        if key not in kin:
            raise ModelError(f"{source}: [kinematics] has no {key} (the chain the model is built from)")
    mats = []
    for key in ("H0", "HN"):
        m = np.asarray(kin[key], dtype=float)
        if m.shape != (16,):
            raise ModelError(f"{source}: [kinematics] {key} must have 16 row-major values, got {m.size}")
        m = m.reshape(4, 4)
        if not (np.allclose(m[3], [0, 0, 0, 1]) and np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-9)):
            raise ModelError(f"{source}: [kinematics] {key} is not a rigid transform")
        mats.append(m)
    rows = kin["dh"]
    if len(rows) != n or any(len(r) != 4 for r in rows):
        raise ModelError(f"{source}: [kinematics] dh must have {n} rows of offset_deg, d_m, a_m, alpha_deg")
    links = [dh_transform(math.radians(r[0]), float(r[1]), float(r[2]), math.radians(r[3])) for r in rows]
    return mats[0], links, mats[1]


def _quat(rot: np.ndarray) -> np.ndarray:
    """A unit quaternion (w, x, y, z) of a rotation matrix."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def _vec(v) -> str:
    return " ".join(f"{float(x):.10g}" for x in v)


def _frame(m: np.ndarray) -> str:
    return f'pos="{_vec(m[:3, 3])}" quat="{_vec(_quat(m[:3, :3]))}"'


def _segment(name: str, tip: np.ndarray, radius: float, mass: float, rgba: str) -> str:
    """A capsule from the body's origin to ``tip`` (a sphere when the link has no length)."""
    if np.linalg.norm(tip) < 1e-6:
        return (f'<geom name="{name}" type="sphere" size="{radius:.6g}" mass="{mass:.10g}" rgba="{rgba}" '
                f'contype="0" conaffinity="0"/>')
    return (f'<geom name="{name}" type="capsule" fromto="0 0 0 {_vec(tip)}" size="{radius:.6g}" '
            f'mass="{mass:.10g}" rgba="{rgba}" contype="0" conaffinity="0"/>')


def build_mjcf(config: ArmConfig, canvas: CanvasSpec | None = None, name: str | None = None) -> str:
    """The MJCF document of the arm (and ``canvas`` when given). ModelError naming the field
    when the robot TOML cannot make one."""
    phys = PhysicsSpec.from_config(config)
    h0, links, hn = chain(config)
    n = len(config.joint_names)
    lim = config.limits
    r = phys.link_radius_m
    lines = [f'<mujoco model={quoteattr(name or str(config.extra.get("name", "arm")))}>',
             '  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>',
             f'  <option timestep="{phys.timestep_s:.10g}" gravity="0 0 -9.81" integrator="implicitfast"/>',
             '  <visual><global offwidth="960" offheight="720"/></visual>',
             '  <worldbody>',
             '    <light pos="1.5 -0.5 2" dir="-0.6 0.2 -0.8"/>',
             '    <geom name="floor" type="plane" pos="0 0 -1.0" size="2 2 0.05" rgba="0.8 0.8 0.8 1" '
             'contype="0" conaffinity="0"/>',
             # TEO's fixed trunk: a box from the waist up to the shoulders, behind the arm
             '    <geom name="trunk" type="box" pos="-0.05 0 0.3" size="0.1 0.2 0.3" rgba="0.6 0.6 0.65 1" '
             'contype="0" conaffinity="0"/>']
    indent = "    "
    frames = [h0] + links[:-1]
    for i in range(n):
        tip = (links[i] if i < n - 1 else links[i] @ hn)[:3, 3]
        lines.append(f'{indent}<body name="link{i}" {_frame(frames[i])}>')
        lines.append(f'{indent}  <joint name={quoteattr(config.joint_names[i])} type="hinge" axis="0 0 1" '
                     f'range="{lim.lower_rad[i]:.10g} {lim.upper_rad[i]:.10g}" '
                     f'damping="{phys.damping_nms_rad[i]:.10g}" armature="{phys.armature_kgm2[i]:.10g}"/>')
        lines.append(f'{indent}  ' + _segment(f"link{i}_geom", tip, r if i < n - 1 else 0.6 * r,
                                               phys.link_mass_kg[i], "0.85 0.85 0.9 1"))
        if i == n - 1:
            tcp = links[i] @ hn
            lines.append(f'{indent}  <site name="{TCP_SITE}" {_frame(tcp)} size="0.008" rgba="0.9 0.1 0.1 1"/>')
        indent += "  "
    for i in range(n - 1, -1, -1):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    if canvas is not None:
        lines.extend(_canvas_body(canvas))
    lines.append("  </worldbody>")
    lines.append("  <actuator>")
    for i, joint in enumerate(config.joint_names):
        # the drive's servo: torque = kp (ctrl - q) - kd dq/dt, clipped at the torque limit (the
        # backend sets ctrl to the reference plus its integral and feed-forward terms over kp)
        t, kp, kd = phys.torque_limit_nm[i], phys.kp[i], phys.kd[i]
        lines.append(f'    <general name={quoteattr(joint + "_servo")} joint={quoteattr(joint)} gear="1" '
                     f'gaintype="fixed" gainprm="{kp:.10g}" biastype="affine" biasprm="0 {-kp:.10g} {-kd:.10g}" '
                     f'forcelimited="true" forcerange="{-t:.10g} {t:.10g}"/>')
    lines.append("  </actuator>")
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"


def _canvas_body(canvas: CanvasSpec) -> list[str]:
    """The monitor: a static body whose z axis is the plane's normal, one thin box per cell."""
    col = np.asarray(canvas.col_direction, dtype=float)
    row = np.asarray(canvas.row_direction, dtype=float)
    rot = np.column_stack([col, row, np.cross(col, row)])  # body x: columns, y: rows, z: their normal
    centre = np.asarray(canvas.centre_m, dtype=float)
    half = canvas.cell_size_m / 2
    out = [f'    <body name="canvas" pos="{_vec(centre)}" quat="{_vec(_quat(rot))}">',
           f'      <geom name="screen" type="box" pos="0 0 {0.004 * _behind(centre, np.cross(col, row)):.6g}" '
           f'size="{half * canvas.cols + 0.02:.6g} {half * canvas.rows + 0.02:.6g} 0.002" '
           'rgba="0.1 0.1 0.12 1" contype="0" conaffinity="0"/>']
    for r in range(canvas.rows):
        for c in range(canvas.cols):
            x = (c - (canvas.cols - 1) / 2) * canvas.cell_size_m
            y = (r - (canvas.rows - 1) / 2) * canvas.cell_size_m
            shade = "0.2 0.3 0.8 1" if (r + c) % 2 else "0.25 0.35 0.85 1"
            out.append(f'      <geom name="cell_{r}_{c}" type="box" pos="{x:.6g} {y:.6g} 0" '
                       f'size="{half * 0.95:.6g} {half * 0.95:.6g} 0.0005" rgba="{shade}" '
                       'contype="0" conaffinity="0" group="1"/>')
    out.append("    </body>")
    return out


def _behind(centre: np.ndarray, z: np.ndarray) -> float:
    """+1 when the body's z points away from the base: the screen sits behind the cells."""
    return 1.0 if float(z @ centre) > 0 else -1.0


def write_mjcf(path: str | Path, xml: str) -> Path:
    """Write ``xml`` to ``path`` atomically (an existing file is replaced: it is generated)."""
    from npst_robot.io import atomic_write_bytes

    p = Path(path)
    atomic_write_bytes(p, xml.encode(), overwrite=True)
    return p
