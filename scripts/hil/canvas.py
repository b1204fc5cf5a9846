#!/usr/bin/env python3
"""Canvas walk: reached cell vs commanded (--corners for corners + centre).

Same as ``npst-robot hil canvas``; e.g. ``python scripts/hil/canvas.py --backend yarp --remote /teo/rightArm``.
"""

import sys

from npst_robot.app.cli.hil import main

if __name__ == "__main__":
    sys.exit(main("canvas"))
