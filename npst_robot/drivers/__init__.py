"""Arm drivers: one interface (:class:`Arm`), a safety guard, and backends.

Backends (``sim``, ``can``, ``yarp``) are imported lazily through
:func:`make_arm`, so using the simulator never imports YARP or CAN libraries.
Shared data types live in ``types`` (a leaf module); each backend has its
folder (``sim/``, ``yarp/``, ``can/``) with its typed options.
"""

from npst_robot.drivers.base import Arm
from npst_robot.drivers.types import ArmConfig, JointLimits, JointState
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
from npst_robot.drivers.registry import BACKENDS, UnknownBackendError, make_arm

__all__ = [
    "Arm", "ArmConfig", "JointLimits", "JointState", "SafetyGuard", "load_arm_config",
    "BACKENDS", "make_arm", "UnknownBackendError",
    "DriverError", "NotConnectedError", "NotEnabledError", "ConnectionLostError",
    "ConnectionFailedError", "DriveFaultError", "UnsafeCommandError", "BackendUnavailableError",
]
