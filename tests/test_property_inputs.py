"""Property tests: malformed demo files, presets and robot TOMLs always end in a clean error naming the file.

Each test generates >= 1,000 inputs (hypothesis) from a valid one by replacing, deleting or
adding a value anywhere in it (and, for demo files, half the time recomputing the checksum, as
someone editing a file by hand might), and asserts that loading either succeeds or raises the
loader's own error (a ValueError: DemoError, ConfigError) whose message names the file. Any
other exception is a traceback a user would see. Only cheap validation paths run (no replay,
no training), so each test takes a few seconds.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from npst_robot.paths import config_dir

N = 1000
SETTINGS = settings(max_examples=N, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                           HealthCheck.data_too_large])

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
values = st.one_of(scalars, st.lists(scalars, max_size=3), st.dictionaries(st.text(max_size=4), scalars, max_size=2))


def _paths(node, prefix=()):
    """Every (container path, key) inside a JSON/TOML document."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((prefix, k))
            out.extend(_paths(v, prefix + (k,)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((prefix, i))
            out.extend(_paths(v, prefix + (i,)))
    return out


def _get(doc, path):
    for p in path:
        doc = doc[p]
    return doc


@st.composite
def mutated(draw, base: dict, extra_keys=("zz", "extra")):
    """``base`` with 1-3 edits: a value replaced, a key deleted, or an unknown key added."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        spots = _paths(doc)
        if not spots:
            break
        parent_path, key = draw(st.sampled_from(spots))
        parent = _get(doc, parent_path)
        action = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
        if action == "replace":
            parent[key] = draw(values)
        elif action == "delete":
            del parent[key]
        elif isinstance(parent, dict):
            parent[draw(st.sampled_from(extra_keys))] = draw(values)
        else:
            parent.append(draw(values))
    return doc


# --------------------------------------------------------------------------- demo files

def _small_demo() -> dict:
    """A valid 6-step grid episode (small, so each generated case is cheap)."""
    from npst_robot.app.recorder import EpisodeRecorder

    rec = EpisodeRecorder("grid", "content", seed=0, clock=iter(range(100)).__next__)
    rec.reset()
    for a in (3, 3, 1, 0, 3, 3):
        rec.step(a)
    return rec.to_episode(interrupted=True).to_document()


DEMO = _small_demo()


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    return tmp_path_factory.mktemp("demos") / "grid" / "content" / "episode_000.json"


@SETTINGS
@given(doc=mutated(DEMO), recompute=st.booleans(), cut=st.one_of(st.none(), st.integers(0, 4000)))
def test_malformed_demo_files_give_a_clean_error(demo_file, doc, recompute, cut):
    from npst_robot.envs.demos import DemoError, checksum, check_location, load_episode

    if recompute and isinstance(doc.get("metadata"), dict) and isinstance(doc.get("episode"), dict):
        try:
            doc["checksum"] = checksum({"metadata": doc["metadata"], "episode": doc["episode"]})
        except (ValueError, TypeError):
            pass  # NaN: no checksum can be computed
    text = json.dumps(doc)
    if cut is not None:
        text = text[:cut]
    demo_file.parent.mkdir(parents=True, exist_ok=True)
    demo_file.write_text(text)
    try:
        check_location(load_episode(demo_file))
    except DemoError as exc:
        assert str(demo_file) in str(exc)


# --------------------------------------------------------------------------- presets

PRESET_KEYS = {
    "irl": ["gamma", "lr", "optimizer", "hidden", "vi_tolerance", "vi_max_iterations", "weight_decay",
            "visitation", "iterations", "use_description", "zz"],
    "qlearning": ["grid", "catch", "zz"],
    "npst": ["optimizer", "lr", "persistent_optimizer", "batch_size", "style_objective", "eta", "style_solver",
             "grid", "catch", "zz"],
    "evaluation": ["epsilon", "random_start", "grid", "zz"],
}
QL_KEYS = ["gamma", "lr", "batch_size", "replay_size", "epsilon_start", "epsilon_end", "exploration_episodes",
           "training_episodes", "train_every", "target_update_every", "drqn_sequence", "drqn_burn_in",
           "drqn_train_every", "zz"]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v if x is not None and not isinstance(x, dict)) + "]"
    return '"?"'


toml_values = st.one_of(st.booleans(), st.integers(-5, 10**6), st.floats(), st.text(max_size=6),
                        st.lists(st.integers(-5, 99), max_size=3))


@st.composite
def preset_texts(draw):
    """A preset file's text: ``extends = "fast"`` and a few random tables, keys and values (sometimes garbage)."""
    if draw(st.integers(0, 9)) == 0:
        return draw(st.text(max_size=40))
    lines = ['extends = "fast"'] if draw(st.integers(0, 5)) else []
    for _ in range(draw(st.integers(1, 3))):
        table = draw(st.sampled_from(sorted(PRESET_KEYS) + ["irl.iterations", "qlearning.grid", "npst.grid.fall",
                                                            "npst.grid.fall.drqn", "bogus"]))
        lines.append(f"[{table}]")
        keys = QL_KEYS if table == "qlearning.grid" else (
            ["grid_content", "grid_nervous", "catch_fall", "zz"] if table == "irl.iterations" else
            PRESET_KEYS.get(table.split(".")[0], ["zz"]))
        for key in draw(st.lists(st.sampled_from(keys), min_size=1, max_size=3, unique=True)):
            value = draw(toml_values)
            lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def preset_file(tmp_path_factory):
    return tmp_path_factory.mktemp("presets") / "mine.toml"


@SETTINGS
@given(text=preset_texts())
def test_malformed_presets_give_a_clean_error(preset_file, text):
    from npst_robot.policies.preset_check import check_preset

    preset_file.write_text(text)
    try:
        check_preset(str(preset_file))
    except ValueError as exc:
        assert str(preset_file) in str(exc) or "mine.toml" in str(exc)


# --------------------------------------------------------------------------- robot TOMLs

ROBOT = tomllib.loads((config_dir() / "robot" / "teo_right_arm.toml").read_text())


@SETTINGS
@given(doc=mutated({k: v for k, v in ROBOT.items() if k not in ("yarp", "can")}, extra_keys=("zz", "limits")))
def test_malformed_robot_tomls_give_a_clean_error(doc):
    from npst_robot.drivers.config import arm_config_from_dict
    from npst_robot.kinematics.model import kinematics_config_from_dict

    source = "config/robot/mine.toml"
    for load in (lambda: arm_config_from_dict(doc, source=source), lambda: kinematics_config_from_dict(doc, source)):
        try:
            load()
        except ValueError as exc:
            assert source in str(exc) or "[kinematics]" in str(exc), str(exc)


def test_a_robot_toml_that_is_not_toml_names_the_file(tmp_path):
    from npst_robot.drivers import load_arm_config

    p = tmp_path / "robot.toml"
    for text in ("this = = not toml", "[[joints]]\nname = 'a'\n", "\xff\xfe", "joints = 3"):
        p.write_text(text, errors="surrogateescape") if False else p.write_bytes(text.encode("latin-1"))
        with pytest.raises(ValueError, match="robot.toml"):
            load_arm_config(p)
