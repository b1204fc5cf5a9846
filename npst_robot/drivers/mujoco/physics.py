"""The parts of the mujoco backend that work on the physics: the drives' position loop, the
brush on the canvas, MuJoCo's bad-state flags, and a picture of the scene.

    loop = PositionLoop(PhysicsSpec.from_config(config), period_s=0.02)
    loop.period(model, data, start, goal, on_substep=brush.touch)   # one control period

:class:`PositionLoop`: a PID per joint on a reference that moves linearly from ``start``
to ``goal`` over the period (as CSP interpolates between setpoints): P and D at every
physics step (MuJoCo's servo actuator), the integral once per control period, clamped so
it alone reaches the torque limit at most (anti-windup), the reference velocity and the
joint's own viscous torque fed forward, the torque clipped at the limit. :class:`Brush`: the cell under the ``tcp`` site when it is within a
distance of the canvas plane. :func:`bad_state`: what MuJoCo flagged in the last steps.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from npst_robot.drivers.mujoco.mjcf import CanvasSpec, PhysicsSpec

#: MuJoCo's warnings that mean the physics state went bad, and what each is about.
BAD_STATE = {mujoco.mjtWarning.mjWARN_BADQPOS: "qpos (mjWARN_BADQPOS)",
             mujoco.mjtWarning.mjWARN_BADQVEL: "qvel (mjWARN_BADQVEL)",
             mujoco.mjtWarning.mjWARN_BADQACC: "qacc (mjWARN_BADQACC)"}
_FLAGS = tuple(BAD_STATE)


class PositionLoop:
    """The drives' position loop as modelled here (see the module docstring)."""

    def __init__(self, physics: PhysicsSpec, period_s: float):
        self.substeps = physics.substeps(period_s)
        self.period_s = float(period_s)
        self.kp, self.ki, self.kd = (np.asarray(v, dtype=float) for v in (physics.kp, physics.ki, physics.kd))
        self.torque_limit = np.asarray(physics.torque_limit_nm, dtype=float)
        self.integral_limit = self.torque_limit / np.maximum(self.ki, 1e-12)
        self.damping = np.asarray(physics.damping_nms_rad, dtype=float)
        self.fractions = np.arange(1, self.substeps + 1) / self.substeps
        self.integral = np.zeros(len(self.kp))

    def reset(self) -> None:
        """Forget the integral (the drives were re-enabled, or hold)."""
        self.integral[:] = 0.0

    def set_servos(self, model) -> None:
        """Make every actuator of ``model`` this loop's servo: torque ``kp (ctrl - q) - kd dq/dt``,
        clipped at the torque limit (a model file's own actuators are overwritten)."""
        n = len(self.kp)
        model.actuator_gaintype[:n] = mujoco.mjtGain.mjGAIN_FIXED
        model.actuator_biastype[:n] = mujoco.mjtBias.mjBIAS_AFFINE
        model.actuator_gainprm[:n, :] = 0.0
        model.actuator_biasprm[:n, :] = 0.0
        model.actuator_gainprm[:n, 0] = self.kp
        model.actuator_biasprm[:n, 1] = -self.kp
        model.actuator_biasprm[:n, 2] = -self.kd
        model.actuator_forcelimited[:n] = 1
        model.actuator_forcerange[:n, 0] = -self.torque_limit
        model.actuator_forcerange[:n, 1] = self.torque_limit
        model.actuator_ctrllimited[:n] = 0
        model.actuator_gear[:n, :] = 0.0
        model.actuator_gear[:n, 0] = 1.0

    def period(self, model, data, start: np.ndarray, goal: np.ndarray, on_substep=None) -> None:
        """Step the physics through one control period toward ``goal``; ``on_substep(data)`` after each step.

        MuJoCo's servo does P and D at every step on the interpolated reference; the integral
        (of the error at the period's start, clamped) and the feed-forward of the reference
        velocity (D and the joint's viscous torque) change once per period, as ``ctrl``'s offset."""
        vref = (goal - start) / self.period_s
        self.integral += (start - data.qpos) * self.period_s
        np.clip(self.integral, -self.integral_limit, self.integral_limit, out=self.integral)
        offset = (self.ki * self.integral + self.kd * vref + self.damping * vref) / self.kp
        refs = start + offset + np.outer(self.fractions, goal - start)
        ctrl = data.ctrl
        for k in range(self.substeps):
            ctrl[:] = refs[k]
            mujoco.mj_step(model, data)
            if on_substep is not None:
                on_substep(data)


def bad_state(data) -> str | None:
    """What went bad in the physics since the flags were last cleared (None: nothing); clears them.

    MuJoCo checks the state inside ``mj_step``, resets a bad one to the rest pose and counts
    the warning; a NaN it has not reached yet is caught here too."""
    if np.isfinite(data.qpos.sum() + data.qvel.sum()):
        w = data.warning
        if not (w[_FLAGS[0]].number or w[_FLAGS[1]].number or w[_FLAGS[2]].number):
            return None
    what = ("NaN in qpos" if not np.all(np.isfinite(data.qpos)) else
            "NaN in qvel" if not np.all(np.isfinite(data.qvel)) else
            "NaN or a diverging value in " + ", ".join(t for f, t in BAD_STATE.items() if data.warning[f].number))
    for f in _FLAGS:
        data.warning[f].number = 0
    return what


class Brush:
    """The brush (a site) on the canvas: every cell it enters within ``distance_m`` of the plane."""

    def __init__(self, canvas: CanvasSpec, site: int, distance_m: float):
        self.canvas, self.site, self.distance_m = canvas, int(site), float(distance_m)
        self.centre = np.asarray(canvas.centre_m, dtype=float)
        size = canvas.cell_size_m
        # one product gives (distance from the plane, column, row) of the brush, in cells for the last two
        self.axes = np.stack([canvas.normal, np.asarray(canvas.col_direction) / size,
                              np.asarray(canvas.row_direction) / size])
        self.half_cols, self.half_rows = (canvas.cols - 1) / 2, (canvas.rows - 1) / 2
        self.entered: list[tuple[int, int]] = []
        self._under: tuple[int, int] | None = None

    def touch(self, data) -> None:
        """Called after every physics step: note the cell the brush entered, if any."""
        off, u, v = (self.axes @ (data.site_xpos[self.site] - self.centre)).tolist()
        cell = None
        if abs(off) <= self.distance_m:
            c, r = round(u + self.half_cols), round(v + self.half_rows)
            if 0 <= r < self.canvas.rows and 0 <= c < self.canvas.cols:
                cell = (r, c)
        if cell is not None and cell != self._under:
            self.entered.append(cell)
        self._under = cell

    def clear(self) -> None:
        self.entered.clear()
        self._under = None


def picture(model, data, painted, width: int, height: int):
    """``(image, "")`` of the arm and the canvas, the ``painted`` cells red, from behind TEO's right
    shoulder, drawn offscreen; ``(None, why)`` without MUJOCO_GL=egl or osmesa or when drawing fails."""
    gl = os.environ.get("MUJOCO_GL", "")
    if gl not in ("egl", "osmesa"):
        return None, "no offscreen GL for a picture of the arm (set MUJOCO_GL=egl or osmesa)"
    rgba = model.geom_rgba.copy()
    try:
        for r, c in set(painted):
            g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"cell_{r}_{c}")
            if g >= 0:
                model.geom_rgba[g] = (0.9, 0.15, 0.1, 1.0)
        mujoco.mj_forward(model, data)
        renderer = mujoco.Renderer(model, height, width)
        camera = mujoco.MjvCamera()
        camera.lookat[:] = (0.25, -0.3, 0.25)
        camera.distance, camera.azimuth, camera.elevation = 1.5, 35.0, -25.0
        renderer.update_scene(data, camera=camera)
        image = renderer.render().copy()
        renderer.close()
    except Exception as err:  # noqa: BLE001 - a picture is optional: say why and go on
        return None, f"MuJoCo could not draw the arm with MUJOCO_GL={gl}: {err}"
    finally:
        model.geom_rgba[:] = rgba
    return image, ""
