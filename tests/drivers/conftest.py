"""Fixtures that build each backend against its real far side.

* ``sim``/``sim-rt``: the in-process simulator (stepped / real-time clock).
* ``can``/``can-rt``: the real python-can + canopen stack over a virtual
  bus, against simulated CiA 402 drives on their own Network
  (``per_command`` SYNC / canopen's SYNC producer at the control period).
* ``mujoco``/``mujoco-rt``: TEO's arm in MuJoCo (stepped / real-time clock),
  its physics the far side (skipped with the reason where mujoco is not installed).
* ``yarp``: a ``remote_controlboard`` against yarpserver + yarpdev
  fakeMotionControl in a loopback-only network namespace (see yarp_env.py).

A :class:`Harness` gives the conformance tests what differs per backend:
how to let one control period pass, the far side's true position, the
faults the backend can inject and the error each must produce.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pytest

from npst_robot.drivers import ConnectionLostError, DriveFaultError, load_arm_config, make_arm
from npst_robot.drivers.can.config import LOST_SYNCS_SIMULATED



def _load_helper(name: str):
    # The suite runs with --import-mode=importlib: sibling helper modules are
    # not on sys.path, so load this one by its file location.
    import importlib.util
    import sys
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(f"npst_driver_tests_{name}", Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


_yarp_env = _load_helper("yarp_env")
ThreadBoundArm, YarpWorld, yarp_unavailable_reason = (
    _yarp_env.ThreadBoundArm, _yarp_env.YarpWorld, _yarp_env.yarp_unavailable_reason)

_channels = itertools.count()


@dataclass
class Fault:
    inject: Callable[[], None]
    error: type
    words: tuple[str, ...]             # each must appear in the error message
    needs_motion: bool = False          # detected only while commanding motion
    truth_after: bool = True            # far side still observable after the fault
    restore: Callable[[], None] | None = None
    bound_s: float | None = None        # documented detection bound after the fault (s)


@dataclass
class Harness:
    backend: str
    arm: object
    advance: Callable[[], None]
    truth: Callable[[], np.ndarray]
    tracking_tol_rad: float
    realtime: bool
    faults: dict[str, Fault] = field(default_factory=dict)
    settle_tol_rad: float = 2e-4
    """How close the far side comes to the last command ten periods after it (physics settles)."""
    overshoot_tol_rad: float = 1e-3
    """How far past a velocity-limited step from rest the far side may go (physics overshoots)."""
    cleanup: list = field(default_factory=list)


BACKENDS = ["sim", "sim-rt", "can", "can-rt", "mujoco", "mujoco-rt", "yarp"]


@pytest.fixture(scope="session")
def arm_config():
    return load_arm_config()


@pytest.fixture(scope="session")
def yarp_world():
    reason = yarp_unavailable_reason()
    if reason:
        pytest.skip(reason)
    world = YarpWorld(joints=6)
    yield world
    world.close()


def _sleep_period(period: float) -> Callable[[], None]:
    return lambda: time.sleep(period)


def build_harness(backend: str, request, config, lost_syncs: int | None = None) -> Harness:
    """One backend's arm and its means; ``lost_syncs`` (``can-rt`` only): the arm's
    ``feedback_lost_syncs``, by default the tolerance for drives simulated in this
    process (their TPDOs wait for this process's threads and, on a loaded machine, can
    be late by several periods; the real drives' default of 2 calls that a lost drive).
    """
    period = config.control_period_s
    step = float(np.max(config.limits.max_velocity_rad_s)) * period
    if backend in ("sim", "sim-rt"):
        stepped = backend == "sim"
        arm = make_arm("sim", config, clock="stepped" if stepped else "realtime")
        h = Harness(backend, arm, arm.tick if stepped else _sleep_period(period),
                    lambda: arm.true_position_rad, 1e-9 if stepped else 3 * step, not stepped)
        h.faults = {
            "connection_loss": Fault(arm.inject_connection_loss, ConnectionLostError, ("connection",)),
            "drive_fault": Fault(lambda: arm.inject_drive_fault("FrontalRightElbow", 0x2310),
                                 DriveFaultError, ("FrontalRightElbow", "0x2310")),
            "stuck_joint": Fault(lambda: arm.inject_stuck_joint(1), DriveFaultError,
                                 ("SagittalRightShoulder", "following error"), needs_motion=True),
            "encoder_fault": Fault(lambda: arm.inject_encoder_noise(0.5, joint=4), DriveFaultError,
                                   ("AxialRightWrist", "encoder")),
        }
        return h
    if backend in ("can", "can-rt"):
        from npst_robot.drivers.can.simarm import SimulatedArmDrives

        channel = f"npst-test-{next(_channels)}"
        drives = SimulatedArmDrives(config, channel=channel).start()
        per_command = backend == "can"
        lost = LOST_SYNCS_SIMULATED if lost_syncs is None else lost_syncs
        arm = make_arm("can", config, interface="virtual", channel=channel,
                       sync="per_command" if per_command else "producer",
                       heartbeat_period_s=0.02, heartbeat_timeout_s=0.15, feedback_timeout_s=0.5,
                       feedback_lost_syncs=lost)

        def advance():
            if per_command:
                arm.network.sync.transmit()
                time.sleep(0.002)
            else:
                time.sleep(period)

        h = Harness(backend, arm, advance, drives.positions_rad, 2e-4 if per_command else 3 * step,
                    not per_command)
        h.cleanup.append(drives.stop)
        h.faults = {
            "drive_fault": Fault(lambda: drives.drive(3).inject_fault(0x2310), DriveFaultError,
                                 ("FrontalRightElbow", "node 18")),
            # heartbeat timeout + confirmation (a heartbeat period) + one own frame
            "heartbeat_lost": Fault(lambda: drives.drive(1).stop_heartbeat(), ConnectionLostError,
                                    ("SagittalRightShoulder", "node 16", "heartbeat"),
                                    bound_s=0.15 + 0.02 * 2 + period),
            # producer: n unanswered SYNCs = n + 1 periods; per command: the wait's timeout
            "feedback_lost": Fault(lambda: _silence_tpdo(drives.drive(2)), ConnectionLostError,
                                   ("AxialRightShoulder", "node 17", "feedback"),
                                   bound_s=(lost + 1) * period if not per_command else 0.5),
            # every drive gone at once (power off): our own frames still come back, so
            # the first drive's missing feedback names it within n + 1 periods
            "drives_gone": Fault(drives.stop, ConnectionLostError, ("FrontalRightShoulder", "node 15", "feedback"),
                                 bound_s=(lost + 1) * period),
        }
        return h
    if backend in ("mujoco", "mujoco-rt"):
        pytest.importorskip("mujoco", reason="mujoco is not installed (pip install -e \".[mujoco]\")")
        stepped = backend == "mujoco"
        arm = make_arm("mujoco", config, clock="stepped" if stepped else "realtime")
        # the physics lags a command by a few mrad, settles within a mrad in ten periods, and a
        # step at the velocity limit from rest (no trajectory before it) overshoots by about 2 mrad
        h = Harness(backend, arm, arm.tick if stepped else _sleep_period(period),
                    lambda: arm.true_position_rad, 0.01 if stepped else 3 * step, not stepped, settle_tol_rad=1e-3,
                    overshoot_tol_rad=4e-3)
        h.faults = {
            "connection_loss": Fault(arm.inject_connection_loss, ConnectionLostError, ("connection",)),
            "drive_fault": Fault(lambda: arm.inject_drive_fault("FrontalRightElbow", 0x2310),
                                 DriveFaultError, ("FrontalRightElbow", "0x2310")),
            "stuck_joint": Fault(lambda: arm.inject_stuck_joint(1), DriveFaultError,
                                 ("SagittalRightShoulder", "following error"), needs_motion=True),
            "instability": Fault(lambda: arm.inject_instability(2), DriveFaultError,
                                 ("physics instability", "NaN")),
        }
        return h
    if backend == "yarp":
        world = request.getfixturevalue("yarp_world")
        if not world.board_alive():
            world.start_board()
        real = world.ns.call(make_arm, "yarp", config, connect_timeout_s=5.0)  # stale: 3 periods
        arm = ThreadBoundArm(real, world.ns)

        def truth():
            return world.ns.call(lambda: real._read().position_rad)

        h = Harness(backend, arm, _sleep_period(period), truth, 3 * step, True)
        h.faults = {
            # the state stream's age (3 periods), then the port check: a killed board
            # refuses at once, a frozen one does not answer within 2 periods
            "board_killed": Fault(world.kill_board, ConnectionLostError, ("/teo/rightArm",),
                                  truth_after=False, restore=world.start_board, bound_s=3 * period),
            "board_frozen": Fault(world.freeze_board, ConnectionLostError, ("/teo/rightArm", "stale"),
                                  truth_after=False, restore=world.start_board, bound_s=3 * period),
        }
        return h
    raise ValueError(backend)


def _silence_tpdo(drive) -> None:
    """The drive keeps its heartbeat but stops sending position feedback."""
    with drive._lock:
        drive._tpdos = []
        drive._pdo_dirty = False
        drive._reload_pdos = lambda: None


@pytest.fixture
def harness_factory(request, arm_config):
    made: list[Harness] = []

    def factory(backend: str, lost_syncs: int | None = None) -> Harness:
        h = build_harness(backend, request, arm_config, lost_syncs)
        made.append(h)
        return h

    yield factory
    for h in made:
        try:
            h.arm.disconnect()
        finally:
            for fn in h.cleanup:
                fn()


@pytest.fixture(params=BACKENDS)
def harness(request, harness_factory) -> Harness:
    return harness_factory(request.param)
