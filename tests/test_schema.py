"""The validated config model (npst_robot/schema.py): robot, canvas and motion TOML, and preset tables."""

from __future__ import annotations

import tomllib

import pytest

from npst_robot.paths import config_dir
from npst_robot.schema import ConfigError, check_config_file

ROBOT = (config_dir() / "robot" / "teo_right_arm.toml").read_text()


@pytest.mark.parametrize("kind,name", [("robot", "robot/teo_right_arm.toml"), ("canvas", "canvas.toml"),
                                       ("motion", "motion.toml")])
def test_the_shipped_files_are_valid(kind, name):
    check_config_file(kind, config_dir() / name)


@pytest.mark.parametrize("old,new,needle", [
    ("max_deg = 22.4", 'max_deg = "lots"', "[[joints]] #1 (joint SagittalRightShoulder) max_deg must be a number, got 'lots'"),
    ("max_velocity_deg_s = 50.0", "max_velocity_deg_s = inf", "max_velocity_deg_s must be a finite number"),
    ("max_deg = 106.0", "max_deg = -100.0", "(joint FrontalRightShoulder) min_deg -98.1 is not below max_deg -100.0"),
    ("      [-90.0, 0.0, -0.09, 0.0]]", "]", "[kinematics] dh"),
    ("control_period_s = 0.02", "control_period_s = 0", "control_period_s must be > 0"),
    ("encoder_pulses = 4096\nreverse = true\n\n[[joints]]\nname = \"SagittalRightShoulder\"",
     "encoder_pulses = 4096.5\nreverse = true\n\n[[joints]]\nname = \"SagittalRightShoulder\"",
     "encoder_pulses must be an integer"),
    ('name = "teo-right-arm"', 'name = "teo-right-arm"\nlimits = 3', "unknown key 'limits'"),
    ("limit_margin_deg = 5.0", "limit_margin_deg = 5.0\nmargin = 1", "[kinematics] unknown key 'margin'"),
])
def test_robot_errors_name_the_file_the_table_and_the_key(tmp_path, old, new, needle):
    p = tmp_path / "robot.toml"
    text = ROBOT.replace(old, new, 1)
    if old.startswith("      [-90.0"):
        text = text.replace("[0.0, -0.215, 0.0, -90.0],", "[0.0, -0.215, 0.0, -90.0]")
    assert text != ROBOT
    p.write_text(text)
    with pytest.raises(ConfigError) as info:
        check_config_file("robot", p)
    assert str(p) in str(info.value) and needle in str(info.value), str(info.value)


def test_the_loaders_use_the_model(tmp_path):
    from npst_robot.drivers import load_arm_config
    from npst_robot.kinematics.canvas import Canvas
    from npst_robot.kinematics.moves import load_motion_config

    p = tmp_path / "robot.toml"
    p.write_text(ROBOT.replace("max_deg = 22.4", 'max_deg = "lots"'))
    with pytest.raises(ConfigError, match="robot.toml.*max_deg"):
        load_arm_config(p)
    c = tmp_path / "canvas.toml"
    c.write_text((config_dir() / "canvas.toml").read_text().replace("cell_size_m = 0.02", "cell_size_m = -1"))
    with pytest.raises(ConfigError, match=r"canvas.toml: cell_size_m must be > 0"):
        Canvas.from_config(c)
    m = tmp_path / "motion.toml"
    m.write_text((config_dir() / "motion.toml").read_text().replace("max_ticks = 25", "max_ticks = 2.5"))
    with pytest.raises(ConfigError, match=r"motion.toml: \[settle\] max_ticks must be an integer"):
        load_motion_config(m)


@pytest.mark.parametrize("text,needle", [
    ('[qlearning.grid]\nepsilon_end = 3.0\n', "qlearning.grid.epsilon_end must be <= 1"),
    ('[qlearning.grid]\nepsilon_start = -2.0\n', "qlearning.grid.epsilon_start must be >= 0"),
    ('[qlearning.grid]\ntraining_episodes = 2.5\n', "qlearning.grid.training_episodes must be an integer"),
    ('[qlearning]\nlr = "x"\n', "[qlearning] holds only the tables"),
    ('[qlearning.grid]\nlr = "x"\n', "qlearning.grid.lr must be a number, got 'x'"),
    ('[npst]\neta = 1.5\n', "npst.eta must be <= 1"),
    ('[npst.grid.fal]\neta = 0.1\n', "unknown keys in [npst.grid]: npst.grid.fal"),
    ('[irl.iterations]\ngrid_contnet = 3\n', "unknown keys in [irl.iterations]: irl.iterations.grid_contnet"),
    ('[irl]\ngamma = 1.0\n', "irl.gamma must be < 1"),
    ('[evaluation]\nepsilon = nan\n', "evaluation.epsilon must be a finite number"),
    ('[trainig]\nx = 1\n', "unknown key(s) trainig at the top level"),
])
def test_preset_errors_name_the_file_and_the_key(tmp_path, text, needle):
    from npst_robot.policies.preset_check import check_preset

    p = tmp_path / "mine.toml"
    p.write_text('extends = "fast"\n' + text)
    with pytest.raises(ValueError) as info:
        check_preset(str(p))
    assert str(p) in str(info.value) and needle in str(info.value), str(info.value)


def test_shipped_presets_pass_the_whole_file_check():
    from npst_robot.policies.preset_check import check_preset
    from npst_robot.policies.presets import PRESETS

    for name in PRESETS:
        check_preset(name)


def test_every_config_field_has_a_type_the_model_checks():
    """A new field of a config class is checked too (its type from the dataclass), with no schema edit."""
    import dataclasses

    from npst_robot.policies.eval.tables import EvaluationConfig
    from npst_robot.policies.irl import IRLConfig
    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.presets import RANGES
    from npst_robot.policies.qlearning import QLearningConfig
    from npst_robot.schema import table_model

    for section, cls in (("irl", IRLConfig), ("qlearning", QLearningConfig), ("npst", NPSTConfig),
                         ("evaluation", EvaluationConfig)):
        model = table_model(cls, RANGES[section])
        assert set(model.model_fields) == {f.name for f in dataclasses.fields(cls)}
        assert set(RANGES[section]) <= set(model.model_fields), section
    assert tomllib  # the files are TOML
