"""The YARP backend (``yarp``): TEO's arm through a remote_controlboard.

``arm`` holds :class:`~npst_robot.drivers.yarp.arm.YarpArm` (YARP itself is
imported on ``connect()``); ``options`` its :class:`YarpOptions`.
"""
