"""CAN backend specifics: framing on the wire, SDO setup, board limits, bus load."""

from __future__ import annotations

import itertools
import struct
import time

import can
import numpy as np
import pytest

from npst_robot.drivers import ConnectionFailedError, make_arm
from npst_robot.drivers.can import cia402
from npst_robot.drivers.can.cia402 import State, state_of
from npst_robot.drivers.can.convert import rad_to_counts
from npst_robot.drivers.can.config import LOST_SYNCS_SIMULATED
from npst_robot.drivers.can.monitor import BusMonitor, frame_bits
from npst_robot.drivers.can.simarm import SimulatedArmDrives

_ids = itertools.count()


@pytest.fixture
def channel():
    return f"npst-can-{next(_ids)}"


class Sniffer(can.Listener):
    def __init__(self):
        self.frames: list[can.Message] = []

    def on_message_received(self, msg):
        self.frames.append(msg)


def test_setup_writes_csp_objects_and_pdo_maps(arm_config, channel):
    with SimulatedArmDrives(arm_config, channel=channel) as drives:
        arm = make_arm("can", arm_config, interface="virtual", channel=channel, sync="per_command")
        with arm:
            for d in drives.drives:
                store = d.node.data_store
                assert struct.unpack("<b", store[0x6060][0])[0] == 8
                assert struct.unpack("<B", store[0x60C2][1])[0] == 20
                assert struct.unpack("<b", store[0x60C2][2])[0] == -3
                assert struct.unpack("<H", store[0x1017][0])[0] == 100
                assert struct.unpack("<I", store[0x1602][1])[0] == 0x607A0020
                assert struct.unpack("<I", store[0x1A02][1])[0] == 0x60630020
                assert struct.unpack("<I", store[0x1A02][2])[0] == 0x60410010
                assert struct.unpack("<I", store[0x1402][1])[0] == 0x400 + d.node_id
                assert struct.unpack("<B", store[0x1802][2])[0] == 1
                assert d.nmt_state == "OPERATIONAL"
                assert d.state == State.SWITCH_ON_DISABLED  # connect is read-only
            arm.enable()
            assert all(s == State.OPERATION_ENABLED for s in drives.states())
            arm.disable()
            assert all(s == State.READY_TO_SWITCH_ON for s in drives.states())
        assert all(s == State.SWITCH_ON_DISABLED for s in drives.states())
        deadline = time.monotonic() + 1.0  # NMT commands are unconfirmed: the drives act on them soon
        while not all(d.nmt_state == "PRE-OPERATIONAL" for d in drives.drives):
            assert time.monotonic() < deadline, [d.nmt_state for d in drives.drives]
            time.sleep(0.005)


def test_rpdo_frames_carry_counts_with_gear_and_sign(arm_config, channel):
    with SimulatedArmDrives(arm_config, channel=channel) as drives:
        sniffer_bus = can.Bus(interface="virtual", channel=channel)
        sniffer = Sniffer()
        notifier = can.Notifier(sniffer_bus, [sniffer], timeout=0.05)
        try:
            arm = make_arm("can", arm_config, interface="virtual", channel=channel, sync="per_command")
            with arm:
                arm.enable()
                q = np.array([0.01, 0.015, 0.005, 0.0, -0.002, 0.012])
                sent = arm.send_position_direct(q)
                time.sleep(0.05)
                expected = rad_to_counts(sent, arm.joints)
                by_id = {}
                for m in sniffer.frames:
                    by_id[m.arbitration_id] = m
                for j, nid in enumerate(arm.node_ids):
                    frame = by_id[0x400 + nid]
                    assert frame.dlc == 4
                    assert struct.unpack("<i", frame.data)[0] == expected[j]
                    tpdo = by_id[0x380 + nid]
                    pos, sw = struct.unpack("<iH", tpdo.data)
                    assert pos == drives.drives[j].position_counts
                    assert state_of(sw) == State.OPERATION_ENABLED
                assert expected[0] < 0 < expected[1]  # joint 15 reversed, 16 not
                np.testing.assert_allclose(arm.read().position_rad, sent, atol=1e-4)
        finally:
            notifier.stop()
            sniffer_bus.shutdown()


def test_board_limits_from_drives_tighten_config(arm_config, channel):
    with SimulatedArmDrives(arm_config, channel=channel, limit_margin_deg=-5.0) as drives:
        arm = make_arm("can", arm_config, interface="virtual", channel=channel, sync="per_command")
        with arm:
            np.testing.assert_allclose(arm.limits.lower_rad, arm_config.limits.lower_rad + np.radians(5.0), atol=1e-4)
            np.testing.assert_allclose(arm.limits.upper_rad, arm_config.limits.upper_rad - np.radians(5.0), atol=1e-4)
            arm.enable()
            for _ in range(200):
                sent = arm.send_position_direct(arm_config.limits.upper_rad)
            assert np.all(sent <= arm.limits.upper_rad + 1e-12)
            assert np.all(drives.positions_rad() <= arm.limits.upper_rad + 1e-4)


def test_no_drives_on_the_bus_fails_clearly(arm_config, channel):
    arm = make_arm("can", arm_config, interface="virtual", channel=channel, sdo_timeout_s=0.05)
    with pytest.raises(ConnectionFailedError, match="node 15"):
        arm.connect()
    assert not arm.is_connected


def test_bad_interface_fails_clearly(arm_config):
    arm = make_arm("can", arm_config, interface="no-such-interface", channel="x")
    with pytest.raises(ConnectionFailedError, match="no-such-interface"):
        arm.connect()


def test_frames_per_cycle_and_bus_load(arm_config, channel):
    with SimulatedArmDrives(arm_config, channel=channel):
        arm = make_arm("can", arm_config, interface="virtual", channel=channel, sync="per_command",
                       monitor_bus=True)
        with arm:
            arm.enable()
            q = arm.read().position_rad
            arm.bus_monitor.reset()
            for _ in range(100):
                arm.send_position_direct(q)
            time.sleep(0.05)
            fpc = arm.frames_per_cycle()
            # one SYNC + 6 RPDO + 6 TPDO per cycle; heartbeats (100 ms) add < 1 in this
            # accelerated run
            assert 13.0 <= fpc < 14.0
            mon = arm.bus_monitor
            assert mon.by_cob_id[0x080] == 100
            assert all(mon.by_cob_id[0x400 + n] == 100 for n in arm.node_ids)
            load = arm.bus_load()
            per_cycle = frame_bits(0) + 6 * frame_bits(4) + 6 * frame_bits(6)
            assert load == pytest.approx(mon.bits_per_cycle() / (1e6 * 0.02))
            assert per_cycle / 20_000 <= load < 0.15


def test_frame_bits():
    assert frame_bits(0, "none") == 47
    assert frame_bits(8, "none") == 111
    assert frame_bits(8) == 111 + 24
    with pytest.raises(ValueError):
        frame_bits(9)


def test_simulated_drive_state_machine(arm_config, channel):
    with SimulatedArmDrives(arm_config, channel=channel) as drives:
        d = drives.drives[0]
        seq = [
            (cia402.CW_SHUTDOWN, State.READY_TO_SWITCH_ON),
            (cia402.CW_SWITCH_ON, State.SWITCHED_ON),
            (cia402.CW_ENABLE_OPERATION, State.OPERATION_ENABLED),
            (cia402.CW_QUICK_STOP, State.QUICK_STOP_ACTIVE),
            (cia402.CW_ENABLE_OPERATION, State.OPERATION_ENABLED),
            (cia402.CW_DISABLE_OPERATION, State.SWITCHED_ON),
            (cia402.CW_DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED),
        ]
        for cw, want in seq:
            d.node.set_data(0x6040, 0, struct.pack("<H", cw))
            assert d.state == want
            sw = struct.unpack("<H", d.node.get_data(0x6041, 0))[0]
            assert state_of(sw) == want
        d.inject_fault(0x7300)
        assert state_of(struct.unpack("<H", d.node.get_data(0x6041, 0))[0]) == State.FAULT
        d.node.set_data(0x6040, 0, struct.pack("<H", cia402.CW_ENABLE_OPERATION))
        assert d.state == State.FAULT  # only a fault reset leaves Fault
        d.node.set_data(0x6040, 0, struct.pack("<H", cia402.CW_FAULT_RESET))
        assert d.state == State.SWITCH_ON_DISABLED


def test_enable_resets_a_faulted_drive(arm_config, channel):
    with SimulatedArmDrives(arm_config, channel=channel) as drives:
        arm = make_arm("can", arm_config, interface="virtual", channel=channel, sync="per_command")
        with arm:
            drives.drives[5].inject_fault(0x2310)
            arm.enable()
            assert arm.is_enabled
            assert all(s == State.OPERATION_ENABLED for s in drives.states())
            q = arm.read().position_rad
            arm.send_position_direct(q + 0.01)


def test_producer_mode_sync_runs_on_its_own(arm_config, channel):
    with SimulatedArmDrives(arm_config, channel=channel) as drives:
        arm = make_arm("can", arm_config, interface="virtual", channel=channel,
                       feedback_lost_syncs=LOST_SYNCS_SIMULATED)
        with arm:
            before = drives.drives[0].syncs_seen
            t0 = arm.read().timestamp_s
            deadline = time.monotonic() + 2.0
            while drives.drives[0].syncs_seen < before + 5:
                assert time.monotonic() < deadline
                time.sleep(0.01)
            assert arm.read().timestamp_s > t0
