"""Config loading (degrees -> radians), the registry, and lazy backend imports."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from npst_robot.drivers import BACKENDS, load_arm_config, make_arm
from npst_robot.drivers.sim.arm import SimArm


def test_default_config_in_radians():
    cfg = load_arm_config()
    assert cfg.joint_names[0] == "FrontalRightShoulder" and cfg.n_joints == 6
    assert cfg.limits.lower_rad[0] == pytest.approx(math.radians(-98.1))
    assert cfg.limits.upper_rad[5] == pytest.approx(math.radians(44.7))
    np.testing.assert_allclose(cfg.limits.max_velocity_rad_s, math.radians(50.0))
    assert cfg.control_period_s == 0.02
    joints = cfg.extra["joints"]
    assert [j.can_id for j in joints] == [15, 16, 17, 18, 19, 20]
    assert [j.reverse for j in joints] == [True, False, True, True, True, True]
    assert [j.gear_ratio for j in joints] == [160, 160, 100, 160, 100, 100]
    assert cfg.extra["yarp"]["remote"] == "/teo/rightArm"
    assert cfg.extra["can"]["channel"] == "can2"


def test_bad_config_errors_name_the_problem(tmp_path):
    p = tmp_path / "arm.toml"
    p.write_text(textwrap.dedent("""
        [[joints]]
        name = "a"
        min_deg = 10.0
        max_deg = -10.0
        max_velocity_deg_s = 5.0
    """))
    with pytest.raises(ValueError, match="joint a"):
        load_arm_config(p)
    p.write_text("[[joints]]\nname = 'a'\n")
    with pytest.raises(ValueError, match="lacks key"):
        load_arm_config(p)
    p.write_text("this is = = not toml")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_arm_config(p)
    with pytest.raises(FileNotFoundError, match="missing.toml"):
        load_arm_config(tmp_path / "missing.toml")


def test_registry_names_and_unknown_backend():
    assert set(BACKENDS) == {"sim", "yarp", "can", "mujoco"}
    assert isinstance(make_arm("sim", clock="stepped"), SimArm)
    with pytest.raises(ValueError, match="can, mujoco, sim, yarp"):
        make_arm("ros")


def test_sim_backend_never_imports_yarp_or_can():
    code = textwrap.dedent("""
        import sys
        from npst_robot.drivers import make_arm
        import numpy as np
        with make_arm("sim", clock="stepped") as arm:
            arm.enable()
            arm.send_position_direct(np.zeros(6))
        bad = [m for m in ("yarp", "can", "canopen", "npst_robot.drivers.yarp.arm",
                           "npst_robot.drivers.can.arm") if m in sys.modules]
        print("IMPORTED", bad)
        sys.exit(1 if bad else 0)
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def test_drivers_import_no_upper_layer():
    code = textwrap.dedent("""
        import sys
        import npst_robot.drivers.sim.arm, npst_robot.drivers.can.arm, npst_robot.drivers.yarp.arm
        import npst_robot.drivers.can.simdrive
        bad = [m for m in sys.modules if m.startswith(("npst_robot.kinematics", "npst_robot.policies",
                                                        "textual"))]
        print(bad)
        sys.exit(1 if bad else 0)
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
