"""Backend names -> classes, imported only when asked for.

``make_arm("sim")`` never imports YARP, python-can or canopen.
"""

from __future__ import annotations

import importlib

from npst_robot.drivers.base import Arm, ArmConfig

BACKENDS: dict[str, str] = {
    "sim": "npst_robot.drivers.sim.arm:SimArm",
    "yarp": "npst_robot.drivers.yarp.arm:YarpArm",
    "can": "npst_robot.drivers.can.arm:CanArm",
}


def backend_class(name: str) -> type[Arm]:
    try:
        target = BACKENDS[name]
    except KeyError:
        raise ValueError(f"unknown arm backend {name!r}; valid backends: {', '.join(sorted(BACKENDS))}") from None
    module_name, _, attr = target.partition(":")
    module = importlib.import_module(module_name)
    return getattr(module, attr)


def make_arm(name: str, config: ArmConfig | None = None, **options) -> Arm:
    """Build (not connect) the arm backend ``name`` with backend ``options``."""
    cls = backend_class(name)
    return cls(config, **options)
