"""A backend's command-line setting is one field of its options class: the flags, the rig's routing,
RunConfig and the docs' table all follow from it."""

from __future__ import annotations

import argparse
import sys
import types
from dataclasses import dataclass, field

import pytest

from npst_robot.app.cli.options import add_backend_options, backend_flags
from npst_robot.app.pipeline.run import RunConfig
from npst_robot.control.rig import backend_options, flag_options
from npst_robot.drivers import registry
from npst_robot.drivers.settings import backend_settings, setting, settings_markdown


@pytest.fixture
def fake_backend(monkeypatch):
    """A backend whose options class declares one new setting, and nothing else anywhere."""

    @dataclass(frozen=True)
    class FakeOptions:
        speed_scale: float = field(default=1.0, metadata=setting("--fake-speed-scale", "joint speed scale"))
        hidden: int = 3  # not a setting: no flag

    module = types.ModuleType("fake_backend_options")
    module.FakeOptions = FakeOptions
    monkeypatch.setitem(sys.modules, "fake_backend_options", module)
    monkeypatch.setitem(registry.OPTIONS, "fake", "fake_backend_options:FakeOptions")
    return FakeOptions


def test_a_new_setting_in_one_field_reaches_the_flags_the_rig_the_run_and_the_docs(fake_backend):
    (new,) = [s for s in backend_settings() if s.backend == "fake"]
    assert (new.flag, new.option, new.kind, new.dest) == ("--fake-speed-scale", "speed_scale", float,
                                                          "fake_speed_scale")
    parser = argparse.ArgumentParser()
    add_backend_options(parser)
    args = parser.parse_args(["--fake-speed-scale", "0.5", "--remote", "/teoSim/rightArm"])
    flags = backend_flags(args)
    assert flags["fake_speed_scale"] == 0.5 and flag_options()["fake_speed_scale"] == ("fake", "speed_scale", False)
    assert backend_options("fake", **flags) == {"speed_scale": 0.5}
    assert backend_options("yarp", **flags) == {"remote": "/teoSim/rightArm"}
    assert RunConfig(backend="fake", backend_flags=flags).rig_config().options == {"speed_scale": 0.5}
    assert "| `--fake-speed-scale SPEED_SCALE` | fake | `speed_scale` | joint speed scale |" in settings_markdown()
    assert "hidden" not in settings_markdown()


def test_an_exclusive_setting_with_another_backend_is_refused_and_a_flag_declared_twice_too(fake_backend,
                                                                                           monkeypatch):
    with pytest.raises(ValueError, match="--simulate-drives needs --backend can, not --backend sim"):
        backend_options("sim", simulate_drives=True)
    with pytest.raises(TypeError, match="unknown backend flag"):
        backend_options("sim", no_such_flag=1)

    @dataclass(frozen=True)
    class Clash:
        x: str = field(default="", metadata=setting("--remote", "again"))

    fake_backend_module = sys.modules["fake_backend_options"]
    fake_backend_module.Clash = Clash
    monkeypatch.setitem(registry.OPTIONS, "clash", "fake_backend_options:Clash")
    with pytest.raises(ValueError, match="--remote is declared by yarp.remote and clash"):
        backend_settings()
    with pytest.raises(ValueError, match="lower-case"):
        setting("--Bad Flag", "x")
