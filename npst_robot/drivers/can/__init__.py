"""CANopen / CiA 402 backend for TEO's drives, and simulated drives for tests.

``arm`` holds the backend (:class:`~npst_robot.drivers.can.arm.CanArm`);
``config`` its settings (:class:`~npst_robot.drivers.can.config.CanConfig`,
from the robot TOML's ``[can]`` table); ``feedback`` the drives' reported
state and faults; ``cia402`` and ``od`` the CiA 402 objects and the object
dictionary; ``convert`` the count <-> angle conversion; ``monitor`` a frame
counter and bus-load estimator; ``simdrive`` the simulated drives (the far
side of the bus). Importing this package imports nothing from python-can or
canopen.
"""

#: What the registry adds when the backend's import fails.
INSTALL_HINT = "the can backend needs python-can and canopen: pip install python-can canopen"
