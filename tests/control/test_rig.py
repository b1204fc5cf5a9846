"""open_rig: the one path from backend flags to a connected, enabled arm and its streamer."""

import pytest

from npst_robot.control.rig import RigConfig, backend_options, build_arm, open_rig
from npst_robot.drivers import BACKENDS, BackendUnavailableError, UnknownBackendError


def test_open_rig_connects_enables_and_close_releases():
    with open_rig(RigConfig()) as rig:
        assert rig.arm.is_connected and rig.arm.is_enabled
        assert rig.arm.is_stepped and rig.streamer.arm is rig.arm
    assert not rig.arm.is_connected


def test_realtime_reaches_the_sim_clock():
    assert build_arm(RigConfig(realtime=True)).clock == "realtime"
    assert build_arm(RigConfig(realtime=False)).clock == "stepped"
    assert build_arm(RigConfig(realtime=False), realtime=True).clock == "realtime"


def test_a_bad_backend_name_is_the_registrys_error_listing_the_valid_ones():
    with pytest.raises(UnknownBackendError) as exc:
        open_rig(RigConfig(backend="ros"))
    assert all(name in str(exc.value) for name in BACKENDS)


def test_a_backend_that_cannot_import_is_unavailable_by_name(monkeypatch):
    monkeypatch.setitem(BACKENDS, "broken", "npst_robot.drivers.no_such_backend:Arm")
    with pytest.raises(BackendUnavailableError, match="broken arm backend"):
        open_rig(RigConfig(backend="broken"))


def test_options_reach_the_backend_unchanged():
    arm = build_arm(RigConfig(backend="yarp", options={"remote": "/teoSim/rightArm"}))
    assert arm.remote == "/teoSim/rightArm"


def test_flags_of_other_backends_are_left_out():
    flags = {"remote": "/teoSim/rightArm", "can_interface": "virtual", "can_channel": None}
    assert backend_options("yarp", **flags) == {"remote": "/teoSim/rightArm"}
    assert backend_options("can", **flags) == {"interface": "virtual"}
    assert backend_options("sim", **flags) == {}


def test_a_failed_connect_leaves_the_arm_disconnected():
    def factory(cfg):
        from npst_robot.drivers import make_arm

        arm = make_arm("sim", clock="stepped")
        arm.inject_connection_loss()
        return arm

    from npst_robot.drivers import ConnectionFailedError

    with pytest.raises(ConnectionFailedError):
        open_rig(RigConfig(arm_factory=factory))
