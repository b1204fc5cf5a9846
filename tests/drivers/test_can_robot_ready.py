"""The CAN backend on a real lab PC: PDO hygiene, drives that stop by
themselves when the master dies, watchdogs that a starved process does not
fool, the CAN section's bad input, and ``--simulate-drives``."""

from __future__ import annotations

import itertools
import struct
import sys
import time

import can
import numpy as np
import pytest

from npst_robot.drivers import make_arm
from npst_robot.drivers.can import cia402
from npst_robot.drivers.can.cia402 import State
from npst_robot.drivers.can.config import LOST_SYNCS_SIMULATED, CanConfig, check_nodes
from npst_robot.drivers.can.simarm import SimulatedArmDrives

_ids = itertools.count()


@pytest.fixture
def channel():
    return f"npst-ready-{next(_ids)}"


def _u32(drive, index, sub=1):
    return struct.unpack("<I", drive.node.get_data(index, sub))[0]


def _valid(drive, base):
    return [n + 1 for n in range(4) if not _u32(drive, base + n) & cia402.PDO_NOT_VALID]


def test_factory_pdos_are_switched_off_and_the_bus_carries_13_frames_per_sync(arm_config, channel):
    with SimulatedArmDrives(arm_config, channel=channel) as drives:
        for d in drives.drives:  # a factory set: PDOs 1, 2 and 4 valid
            assert _valid(d, 0x1400) == [1, 2, 4] and _valid(d, 0x1800) == [1, 2, 4]
        arm = make_arm("can", arm_config, interface="virtual", channel=channel, sync="per_command",
                       monitor_bus=True)
        with arm:
            for d in drives.drives:
                assert _valid(d, 0x1400) == [3] and _valid(d, 0x1800) == [3]
                rx, tx = d.valid_pdos
                assert rx == [0x400 + d.node_id] and tx == [0x380 + d.node_id]
            arm.enable()
            q = arm.read().position_rad
            arm.bus_monitor.reset()
            for _ in range(50):
                arm.send_position_direct(q)
            time.sleep(0.05)
            clean = arm.frames_per_cycle()
            # Put the factory TPDO4 (synchronous) back, as a controller without
            # PDO hygiene leaves it: one more frame per drive per SYNC.
            for node in arm.nodes:
                node.sdo[0x1803][1].raw = cia402.TPDO_BASES[3] + node.id
            arm.bus_monitor.reset()
            for _ in range(50):
                arm.send_position_direct(q)
            time.sleep(0.05)
            dirty = arm.frames_per_cycle()
    print(f"\nframes per SYNC: {clean:.2f} with PDO hygiene, {dirty:.2f} with the factory TPDO4 left on")
    assert 13.0 <= clean < 14.0  # SYNC + 6 RPDO3 + 6 TPDO3 (+ heartbeats)
    assert dirty >= clean + 5.5


@pytest.mark.parametrize("reaction,stopped_state", [("quick_stop", State.QUICK_STOP_ACTIVE),
                                                    ("disable_voltage", State.SWITCH_ON_DISABLED)])
def test_drives_stop_by_themselves_when_the_master_dies_mid_move(arm_config, channel, reaction, stopped_state):
    consumer = 0.15
    # Slow drives: the targets run ahead of them, as in a move.
    with SimulatedArmDrives(arm_config, channel=channel, max_velocity_scale=0.1) as drives:
        arm = make_arm("can", arm_config, interface="virtual", channel=channel, sync="per_command",
                       heartbeat_period_s=0.03, consumer_timeout_s=consumer, abort_connection=reaction)
        for d in drives.drives:
            assert d.consumer is None
        arm.connect()
        try:
            for d in drives.drives:
                assert d.consumer == (127, consumer)
                assert struct.unpack("<h", d.node.get_data(0x6007, 0))[0] == {"quick_stop": 3,
                                                                               "disable_voltage": 2}[reaction]
            arm.enable()
            q = arm.read().position_rad
            direction = np.where(q + 0.3 < arm.limits.upper_rad, 1.0, -1.0)
            for _ in range(25):
                arm.send_position_direct(q + direction * 0.3)
            # One drive without a heartbeat consumer: the contrast.
            free = drives.drives[0]
            free.node.set_data(0x1016, 1, struct.pack("<I", 0))
            # The PC dies: every frame from the master stops at once (no orderly shutdown).
            arm.network.notifier.stop(0.2)
            arm.network.bus.shutdown()
            t_dead = time.monotonic()
            # Something else keeps the bus clocked, as if the drives kept interpolating.
            standin = can.Bus(interface="virtual", channel=channel)
            task = standin.send_periodic(can.Message(arbitration_id=0x080, data=b"", is_extended_id=False), 0.02)
            try:
                stopped_at = {}
                while len(stopped_at) < 5 and time.monotonic() - t_dead < consumer + 1.0:
                    for d in drives.drives[1:]:
                        if d.node_id not in stopped_at and d.state == stopped_state:
                            stopped_at[d.node_id] = time.monotonic() - t_dead
                    time.sleep(0.002)
                before = drives.positions_rad()
                time.sleep(0.15)
                after = drives.positions_rad()
            finally:
                task.stop()
                standin.shutdown()
        finally:
            arm.disconnect()
    assert len(stopped_at) == 5, f"drives that stopped: {stopped_at}"
    worst = max(stopped_at.values())
    print(f"\n{reaction}: every drive stopped {worst * 1e3:.0f} ms after the master died (consumer {consumer} s)")
    assert worst <= consumer + 0.1  # the consumer time, plus the simulated drives' 10 ms check and scheduling
    np.testing.assert_array_equal(after[1:], before[1:])  # stopped drives hold still
    assert free.state == State.OPERATION_ENABLED and abs(after[0] - before[0]) > 1e-4  # the unprotected one moves


def test_a_starved_process_is_not_a_lost_heartbeat(arm_config, channel):
    """All Python threads stop for twice the heartbeat timeout (the GIL held,
    as a long import does on a loaded machine); no drive is declared lost."""
    with SimulatedArmDrives(arm_config, channel=channel) as drives:
        # SYNC producer; heartbeat 0.2 s, timeout 0.4 s: the simulated drives' own
        # heartbeat threads share this process and need a moment after the stall too
        # (as do their TPDOs: the feedback window for drives simulated in this process)
        arm = make_arm("can", arm_config, interface="virtual", channel=channel,
                       heartbeat_period_s=0.2, heartbeat_timeout_s=0.4,
                       feedback_lost_syncs=LOST_SYNCS_SIMULATED)
        with arm:
            arm.enable()
            q = arm.read().position_rad
            old = sys.getswitchinterval()
            sys.setswitchinterval(5.0)
            try:
                t0 = time.perf_counter()
                while time.perf_counter() - t0 < 0.8:  # no thread but this one runs (2x the timeout)
                    pass
            finally:
                sys.setswitchinterval(old)
            time.sleep(0.6)
            assert arm.last_fault is None and arm.feedback.fault is None, arm.feedback.fault
            arm.send_position_direct(q)
            assert arm.is_enabled
            assert arm.feedback._grace_until > 0  # the monitor saw its own stall
        assert all(s == State.SWITCH_ON_DISABLED for s in drives.states())


@pytest.mark.parametrize("change,words", [
    ({"heartbeat_period_s": 0}, ("heartbeat_period_s", "positive")),
    ({"master_node_id": 0}, ("master_node_id", "1..127")),
    ({"master_node_id": 128}, ("master_node_id", "1..127")),
    ({"consumer_timeout_s": 0.05}, ("consumer_timeout_s", "longer than")),
    ({"abort_connection": "keep_going"}, ("abort_connection", "quick_stop")),
    ({"feedback_lost_syncs": 0}, ("feedback_lost_syncs",)),
])
def test_bad_can_section_values_are_named(change, words):
    with pytest.raises(ValueError) as exc:
        CanConfig.resolve(change, source="robot.toml")
    msg = str(exc.value)
    assert "robot.toml" in msg and all(w in msg for w in words), msg


@pytest.mark.parametrize("ids,words", [
    ([15, 16, 0], ("J3", "can_id", "1..127")),
    ([15, 16, 128], ("J3", "1..127")),
    ([15, 16, 15], ("J1", "J3", "can_id 15")),
    ([15, 16, 127], ("J3", "master")),
])
def test_bad_node_ids_are_named(ids, words):
    with pytest.raises(ValueError) as exc:
        check_nodes(ids, ["J1", "J2", "J3"], 127, "robot.toml")
    assert all(w in str(exc.value) for w in words), str(exc.value)


def test_a_robot_toml_with_two_joints_on_one_node_is_refused(tmp_path, arm_config):
    from npst_robot.drivers import load_arm_config
    from npst_robot.drivers.config import default_config_path

    text = default_config_path().read_text().replace("can_id = 16", "can_id = 15", 1)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(ValueError, match=r"bad.toml.*can_id 15"):
        make_arm("can", load_arm_config(bad), interface="virtual", channel="x")


def test_simulate_drives_runs_the_stack_end_to_end_and_only_on_virtual(arm_config, channel):
    arm = make_arm("can", arm_config, interface="virtual", channel=channel, sync="per_command",
                   simulate_drives=True)
    with arm:
        assert arm.sim_drives is not None
        arm.enable()
        q = arm.read().position_rad
        sent = arm.send_position_direct(q + 0.01)
        np.testing.assert_allclose(arm.sim_drives.positions_rad(), sent, atol=1e-4)
    assert arm.sim_drives is None  # stopped with the arm
    with pytest.raises(ValueError, match="virtual"):
        make_arm("can", arm_config, interface="socketcan", channel="can2", simulate_drives=True)
    # Drives answering from this process's threads get a wider feedback window.
    assert arm.settings.feedback_lost_syncs == 10
    assert make_arm("can", arm_config, interface="virtual", channel="x").settings.feedback_lost_syncs == 2


def test_cli_simulate_drives(capsys):
    import json

    from npst_robot.app.cli.main import main as cli_main

    code = cli_main(["hil", "check", "--backend", "can", "--can-interface", "virtual",
                     "--can-channel", f"npst-cli-{next(_ids)}", "--simulate-drives", "--json"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert json.loads(out)["passed"] is True
    assert cli_main(["hil", "check", "--backend", "sim", "--simulate-drives"]) == 2
    assert "--simulate-drives needs --backend can" in capsys.readouterr().err
    assert cli_main(["hil", "check", "--backend", "can", "--simulate-drives", "--json"]) == 1
    assert "virtual" in capsys.readouterr().out
