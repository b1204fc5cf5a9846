#!/usr/bin/env python3
"""Connection and joint-limit check (read-only).

Same as ``npst-robot hil check``; e.g. ``python scripts/hil/check.py --backend yarp --remote /teo/rightArm``.
"""

import sys

from npst_robot.app.cli.hil import main

if __name__ == "__main__":
    sys.exit(main("check"))
