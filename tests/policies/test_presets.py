"""The preset section loader and the frozen configs built from it."""

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import pytest

from npst_robot.policies.irl import IRLConfig
from npst_robot.policies.npst import NPSTConfig
from npst_robot.policies.presets import PRESETS, Preset, as_preset, load_preset, load_section
from npst_robot.policies.qlearning import QLearningConfig, epsilon_at, learning_starts, update_every


@dataclass(frozen=True)
class Knobs:
    rate: float = 0.5
    count: int = 3
    flag: bool = False
    name: str = "a"
    widths: tuple[int, ...] = (4,)


def write(tmp_path, text: str) -> Path:
    path = tmp_path / "mine.toml"
    path.write_text(text)
    return path


def test_a_table_builds_the_dataclass_with_defaults_and_overrides(tmp_path):
    path = write(tmp_path, "[a.b]\nrate = 1\ncount = 7\nwidths = [8, 9]\n")
    k = load_section(Knobs, str(path), "a", "b", name="z", flag=None)
    assert k == Knobs(rate=1.0, count=7, flag=False, name="z", widths=(8, 9))
    assert isinstance(k.rate, float)  # integers become floats in float fields


@pytest.mark.parametrize("text, match", [
    ("[a.b]\nrat = 1\n", r"mine\.toml: unknown keys in \[a\.b\]: a\.b\.rat"),
    ("[a.b]\ncount = 1.5\n", r"mine\.toml: a\.b\.count must be an integer, got 1\.5"),
    ("[a.b]\nrate = 'x'\n", r"mine\.toml: a\.b\.rate must be a number"),
    ("[a.b]\nflag = 1\n", r"mine\.toml: a\.b\.flag must be true or false"),
    ("[a.b]\nwidths = [1, 'x']\n", r"mine\.toml: a\.b\.widths\[1\] must be an integer, got 'x'"),
    ("[a]\nc = 1\n", r"mine\.toml: missing \[a\.b\]"),
    ("[a]\nb = 1\n", r"mine\.toml: \[a\.b\] must be a table"),
])
def test_bad_tables_name_the_file_and_the_dotted_key(tmp_path, text, match):
    path = write(tmp_path, text)
    with pytest.raises(ValueError, match=match):
        load_section(Knobs, str(path), "a", "b")


def test_unknown_overrides_are_refused():
    with pytest.raises(ValueError, match="unknown field 'speed'"):
        load_section(Knobs, {"a": {}}, "a", speed=1)


def test_named_sub_tables_are_skipped_others_refused():
    data = {"a": {"count": 2, "grid": {"count": 5}}}
    assert load_section(Knobs, data, "a", subtables=("grid",)).count == 2
    with pytest.raises(ValueError, match=r"unknown keys in \[a\]: a\.grid"):
        load_section(Knobs, data, "a")


def test_load_preset_gives_name_path_and_merged_data():
    for name in PRESETS:
        p = load_preset(name)
        assert p.name == name and p.path.name == f"{name}.toml" and "extends" not in p.data
    literal = load_preset("paper-literal")
    assert literal.data["qlearning"] == load_preset("paper").data["qlearning"]  # extends = "paper"
    assert as_preset(literal) is literal
    assert as_preset({"name": "d", "irl": {}}).name == "d"


@pytest.mark.parametrize("make", [
    lambda: IRLConfig(), lambda: QLearningConfig(), lambda: NPSTConfig(),
    lambda: IRLConfig.from_preset("fast", "grid", "fall"), lambda: QLearningConfig.from_preset("fast", "grid"),
    lambda: NPSTConfig.from_preset("fast", "grid", style="fall", arch="drqn"),
])
def test_configs_are_frozen(make):
    cfg = make()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.lr = 1.0
    assert dataclasses.replace(cfg, lr=0.125).lr == 0.125


@pytest.mark.parametrize("make, field", [
    (lambda: IRLConfig(vi_max_iterations=0), "irl.vi_max_iterations"),
    (lambda: IRLConfig(hidden=(0,)), "irl.hidden"),
    (lambda: QLearningConfig(batch_size=0), "qlearning.batch_size"),
    (lambda: QLearningConfig(gamma=1.5), "qlearning.gamma"),
    (lambda: QLearningConfig(training_episodes=-1), "qlearning.training_episodes"),
    (lambda: NPSTConfig(eta=2.0), "npst.eta"),
])
def test_post_init_names_the_field(make, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make()


def test_irl_per_set_tables_are_checked(tmp_path):
    path = write(tmp_path, "[irl]\nlr = 0.1\n[irl.iterations]\ngrid_fall = 'many'\n")
    with pytest.raises(ValueError, match=r"mine\.toml: irl\.iterations\.grid_fall must be an integer"):
        IRLConfig.from_preset(str(path), "grid", "fall")
    with pytest.raises(ValueError, match=r"mine\.toml: missing \[irl.iterations\] grid_content"):
        IRLConfig.from_preset(str(path), "grid", "content")
    path = write(tmp_path, "[irl]\nsteps = 1\n[irl.iterations]\ngrid_fall = 2\n")
    with pytest.raises(ValueError, match=r"mine\.toml: unknown keys in \[irl\]: irl\.steps"):
        IRLConfig.from_preset(str(path), "grid", "fall")


def test_npst_nested_tables_must_be_vocabulary():
    data = Preset(name="x", path=Path("x.toml"), data={"npst": {"gird": {"lr": 0.5}}})
    with pytest.raises(ValueError, match=r"x\.toml: unknown keys in \[npst\]: npst\.gird"):
        NPSTConfig.from_preset(data, "grid")


def test_epsilon_schedule_and_update_knobs():
    cfg = QLearningConfig(exploration_episodes=2, training_episodes=5, epsilon_start=1.0, epsilon_end=0.2,
                          batch_size=8, train_every=3, drqn_train_every=4)
    assert [epsilon_at(cfg, e) for e in (0, 1)] == [1.0, 1.0]
    assert epsilon_at(cfg, 2) == 1.0 and epsilon_at(cfg, 6) == pytest.approx(0.2)
    assert epsilon_at(cfg, 4) == 1.0 + (0.2 - 1.0) * 2 / 4
    assert learning_starts(cfg) == 16
    assert (update_every(cfg, "dqn"), update_every(cfg, "drqn")) == (3, 4)
    assert update_every(dataclasses.replace(cfg, drqn_train_every=0), "drqn") == 3
