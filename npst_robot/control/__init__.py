"""Driving an arm through Cartesian moves: the streamer and the rig.

* :mod:`.streamer`: one IK solve and one position-direct command per control tick.

This package sits above ``kinematics`` and ``drivers`` and may import both;
neither imports it.
"""
