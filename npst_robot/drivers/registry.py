"""Backend names -> classes, imported only when asked for.

    arm = make_arm("can", config, interface="virtual", channel="vcan0", sync="per_command")

As with python-can's ``Bus(interface=..., **kwargs)``, the name picks the
backend and the keyword options go to it unchanged; each backend declares
and validates its own options. This module is the one place that checks a
backend name (:class:`UnknownBackendError`, listing the valid ones) and the
one place that turns a backend's failing import into
:class:`BackendUnavailableError` naming the backend.

``make_arm("sim")`` never imports YARP, python-can or canopen.
"""

from __future__ import annotations

import importlib

from npst_robot.drivers.base import Arm
from npst_robot.drivers.errors import BackendUnavailableError, DriverError
from npst_robot.drivers.types import ArmConfig

BACKENDS: dict[str, str] = {
    "sim": "npst_robot.drivers.sim.arm:SimArm",
    "yarp": "npst_robot.drivers.yarp.arm:YarpArm",
    "can": "npst_robot.drivers.can.arm:CanArm",
    "mujoco": "npst_robot.drivers.mujoco.arm:MujocoArm",
}


#: Each backend's options class (its typed settings; importing it imports no backend software). Fields
#: marked with :func:`npst_robot.drivers.settings.setting` are its command-line settings.
OPTIONS: dict[str, str] = {
    "sim": "npst_robot.drivers.sim.options:SimOptions",
    "yarp": "npst_robot.drivers.yarp.options:YarpOptions",
    "can": "npst_robot.drivers.can.config:CanConfig",
    "mujoco": "npst_robot.drivers.mujoco.options:MujocoOptions",
}


class UnknownBackendError(DriverError, ValueError):
    """No backend of that name; the message lists the valid ones."""


def check_backend(name: str) -> str:
    """``name`` if it is a backend, else :class:`UnknownBackendError`."""
    if name not in BACKENDS:
        raise UnknownBackendError(f"unknown arm backend {name!r}; valid backends: {', '.join(sorted(BACKENDS))}")
    return name


def backend_class(name: str) -> type[Arm]:
    """The backend's class, imported now; a missing dependency is a
    :class:`BackendUnavailableError` naming the backend and its install hint."""
    module_name, _, attr = BACKENDS[check_backend(name)].partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        package = importlib.import_module(module_name.rpartition(".")[0])
        hint = getattr(package, "INSTALL_HINT", "")
        raise BackendUnavailableError(
            f"the {name} arm backend is not available: {err}" + (f"; {hint}" if hint else "")
        ) from err
    return getattr(module, attr)


def make_arm(name: str, config: ArmConfig | None = None, *, realtime: bool | None = None, **options) -> Arm:
    """Build (not connect) the arm backend ``name`` with backend ``options``.

    ``realtime`` (optional) picks the wall clock or the backend's accelerated
    one through :meth:`Arm.realtime_options`; options given explicitly win.
    """
    cls = backend_class(name)
    if realtime is not None:
        options = {**cls.realtime_options(bool(realtime)), **options}
    return cls(config, **options)
