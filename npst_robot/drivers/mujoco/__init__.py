"""The physics-simulated arm (backend ``mujoco``): TEO's right arm and the canvas in MuJoCo."""

INSTALL_HINT = 'install the mujoco extra: pip install -e ".[mujoco]" (or pip install "npst-robot[mujoco]")'
