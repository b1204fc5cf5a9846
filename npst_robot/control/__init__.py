"""Driving an arm through Cartesian moves: the streamer and the rig.

* :mod:`.streamer`: one IK solve and one position-direct command per control tick.
* :mod:`.rig`: :class:`RigConfig` and :func:`open_rig`, the one path from the
  backend flags to a connected, enabled arm and its streamer.

This package sits above ``kinematics`` and ``drivers`` and may import both;
neither imports it.
"""
