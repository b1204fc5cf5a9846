#!/usr/bin/env python3
"""Control-loop timing in real time (--ticks N).

Same as ``npst-robot hil latency``; e.g. ``python scripts/hil/latency.py --backend yarp --remote /teo/rightArm``.
"""

import sys

from npst_robot.app.cli.hil import main

if __name__ == "__main__":
    sys.exit(main("latency"))
