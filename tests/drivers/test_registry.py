"""The registry: the one place that checks a backend name and wraps a failing import."""

import sys
import types

import numpy as np
import pytest

from npst_robot.drivers import Arm, BACKENDS, BackendUnavailableError, UnknownBackendError, make_arm
from npst_robot.drivers import registry
from npst_robot.drivers.can.config import CanConfig
from npst_robot.drivers.yarp.options import YarpOptions


def test_an_unknown_backend_lists_the_valid_ones():
    with pytest.raises(UnknownBackendError) as exc:
        make_arm("ros")
    assert "'ros'" in str(exc.value)
    assert all(name in str(exc.value) for name in BACKENDS)
    assert isinstance(exc.value, ValueError)


def test_a_backend_whose_import_fails_is_unavailable_by_name(monkeypatch):
    package = types.ModuleType("npst_fake_backend")
    package.INSTALL_HINT = "pip install fake-bus"
    monkeypatch.setitem(sys.modules, "npst_fake_backend", package)
    monkeypatch.setitem(BACKENDS, "fake", "npst_fake_backend.no_such_module:FakeArm")
    with pytest.raises(BackendUnavailableError) as exc:
        make_arm("fake")
    msg = str(exc.value)
    assert "fake arm backend" in msg and "no_such_module" in msg and "pip install fake-bus" in msg


def test_realtime_picks_the_sim_clock_and_explicit_options_win():
    assert make_arm("sim", realtime=True).clock == "realtime"
    assert make_arm("sim", realtime=False).clock == "stepped"
    assert make_arm("sim", realtime=True, clock="stepped").clock == "stepped"
    assert make_arm("sim").clock == "realtime"  # the class's own default


def test_options_pass_through_to_the_backend():
    arm = make_arm("yarp", remote="/teoSim/rightArm")
    assert arm.remote == "/teoSim/rightArm" and isinstance(arm.options, YarpOptions)
    with pytest.raises(TypeError, match="unknown yarp backend option"):
        make_arm("yarp", channel="can0")
    with pytest.raises(TypeError):
        make_arm("sim", remote="/x")


class _Minimal(Arm):
    backend_name = "minimal"

    def _connect(self):
        pass

    def _read(self):
        raise NotImplementedError

    def _write_position(self, q_rad):
        pass

    def _stop(self):
        pass

    def _close(self):
        pass


def test_hook_defaults_on_the_base_class():
    arm = _Minimal()
    assert arm.is_stepped is False
    assert arm.on_cell_painted((3, 4)) is False
    assert _Minimal.realtime_options(True) == {} == _Minimal.realtime_options(False)


def test_backends_override_the_hooks():
    assert make_arm("sim", clock="stepped").is_stepped and not make_arm("sim", clock="realtime").is_stepped
    pytest.importorskip("canopen")
    assert make_arm("can", interface="virtual", channel="x", sync="per_command").is_stepped
    assert not make_arm("can", interface="virtual", channel="x").is_stepped


def test_can_settings_come_from_the_toml_with_clear_errors():
    s = CanConfig.resolve({"channel": "can0", "heartbeat_period_s": 0.05}, source="robot.toml", sync="per_command")
    assert (s.interface, s.channel, s.sync) == ("socketcan", "can0", "per_command")
    assert s.heartbeat_timeout_s == pytest.approx(0.15)
    with pytest.raises(ValueError, match=r"robot.toml: \[can\] bitrate must be a positive number"):
        CanConfig.resolve({"bitrate": -1}, source="robot.toml")
    with pytest.raises(ValueError, match=r"robot.toml: \[can\] has unknown field\(s\) bitrat"):
        CanConfig.resolve({"bitrat": 1}, source="robot.toml")
    with pytest.raises(ValueError, match="unknown sync mode"):
        CanConfig.resolve(sync="sometimes")
    assert registry.check_backend("can") == "can"
    assert np.isfinite(s.feedback_timeout_s)
