"""TEO right-arm kinematics: model, IK, canvas geometry, moves.

* :mod:`.model`: the arm from its DH table as a Pinocchio model (FK, Jacobian).
* :mod:`.ik`: damped-least-squares position IK with joint-limit margins.
* :mod:`.canvas`: the 16x16 painting grid on a plane, cell <-> point.
* :mod:`.moves`: ruckig state-to-state straight-line moves.

Streaming moves to an arm lives in :mod:`npst_robot.control`.

SI units throughout (m, rad, s). This package may import ``drivers``;
``drivers`` never imports it.
"""

from npst_robot.kinematics.canvas import Canvas, CanvasHit, Cell
from npst_robot.kinematics.ik import IKOptions, IKResult, PositionIK, ready_posture, solve_position_ik
from npst_robot.kinematics.model import ArmModel, KinematicsConfig, fk_dh, load_kinematics_config
from npst_robot.kinematics.moves import (
    CartesianLimits,
    JointMoveLimits,
    MotionConfig,
    MovePlanningError,
    load_motion_config,
    plan_cartesian_move,
    plan_joint_move,
)

__all__ = [
    "ArmModel", "KinematicsConfig", "load_kinematics_config", "fk_dh",
    "IKOptions", "IKResult", "PositionIK", "solve_position_ik", "ready_posture",
    "Canvas", "CanvasHit", "Cell",
    "CartesianLimits", "JointMoveLimits", "MotionConfig", "MovePlanningError", "load_motion_config",
    "plan_cartesian_move", "plan_joint_move",
]
