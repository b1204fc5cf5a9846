#!/usr/bin/env python3
"""Tracking check: a small out-and-back move per joint.

Same as ``npst-robot hil track``; e.g. ``python scripts/hil/track.py --backend yarp --remote /teo/rightArm``.
"""

import sys

from npst_robot.app.cli.hil import main

if __name__ == "__main__":
    sys.exit(main("track"))
