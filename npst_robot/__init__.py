"""npst-robot: Neural Policy Style Transfer on TEO's right arm.

Importing the package registers the Gymnasium environments
``npst/CatchBall-v0`` and ``npst/GridPaint-v0``.
"""

__version__ = "0.1.0"

from npst_robot.envs import register_envs as _register_envs

_register_envs()
