"""Arm drivers: one interface (:class:`Arm`), a safety guard, and backends.

Backends (``sim``, ``can``, ``yarp``) are imported lazily through
:func:`make_arm`, so using the simulator never imports YARP or CAN libraries.
"""

from npst_robot.drivers.base import Arm, ArmConfig, JointLimits, JointState
from npst_robot.drivers.config import load_arm_config
from npst_robot.drivers.errors import (
    BackendUnavailableError,
    ConnectionFailedError,
    ConnectionLostError,
    DriveFaultError,
    DriverError,
    NotConnectedError,
    NotEnabledError,
    UnsafeCommandError,
)
from npst_robot.drivers.guard import SafetyGuard
from npst_robot.drivers.registry import BACKENDS, make_arm

__all__ = [
    "Arm", "ArmConfig", "JointLimits", "JointState", "SafetyGuard", "load_arm_config",
    "BACKENDS", "make_arm",
    "DriverError", "NotConnectedError", "NotEnabledError", "ConnectionLostError",
    "ConnectionFailedError", "DriveFaultError", "UnsafeCommandError", "BackendUnavailableError",
]
