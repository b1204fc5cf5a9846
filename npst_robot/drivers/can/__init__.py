"""CANopen / CiA 402 backend for TEO's drives, and simulated drives for tests.

``npst_robot.drivers.can.arm.CanArm`` is the backend; ``simdrive`` holds the
simulated drives (the far side of the bus); ``convert`` the count <-> angle
conversion; ``monitor`` a frame counter and bus-load estimator.
Importing this package imports nothing from python-can or canopen.
"""
