"""Simulated CiA 402 drives: the far side of a real CANopen stack.

Each :class:`SimulatedDrive` is a canopen ``LocalNode`` with the object
dictionary of :mod:`npst_robot.drivers.can.od`. It answers SDOs like an iPOS
drive and implements what the controller relies on:

* NMT (boot-up, pre-operational, operational) and the heartbeat producer
  (started when 0x1017 is written);
* the CiA 402 state machine: every controlword written (SDO or PDO) moves
  the drive's state, and the statusword reports it;
* cyclic synchronous position (mode 8): on each SYNC the drive latches the
  last RPDO target, clamps it to its software limits (0x607D) and moves
  toward it at no more than its maximum velocity over one interpolation
  period (0x60C2), then sends its TPDO (actual position 0x6063 + statusword
  0x6041, or whatever the controller mapped);
* the PDO configuration the controller wrote (0x1402/0x1602, 0x1802/0x1A02),
  read back from the drive's own data store, not from the EDS defaults;
* fault injection: :meth:`SimulatedDrive.inject_fault` (Fault state + EMCY)
  and :meth:`SimulatedDrive.stop_heartbeat`.

:class:`SimulatedArmDrives` puts one drive per configured joint on its own
``canopen.Network`` (a controller needs a separate Network on the same
channel) and reports the true joint positions in radians.

canopen's ``LocalNode`` has no SYNC consumer, no NMT gating of PDOs and runs
write callbacks before storing the value: the code below handles all three.
"""

from __future__ import annotations

import logging
import struct
import threading

import canopen
import numpy as np

from npst_robot.drivers.base import ArmConfig
from npst_robot.drivers.can import cia402
from npst_robot.drivers.can.cia402 import State
from npst_robot.drivers.can.convert import counts_per_deg, deg_to_counts
from npst_robot.drivers.can.od import build_drive_od

logger = logging.getLogger(__name__)

_POWERED = (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE)
_PDO_OBJECTS = (0x1402, 0x1602, 0x1802, 0x1A02)


class SimulatedDrive:
    """One simulated iPOS-like drive on a canopen Network."""

    def __init__(
        self,
        node_id: int,
        *,
        counts_per_s_max: float,
        min_counts: int = -(2**31),
        max_counts: int = 2**31 - 1,
        initial_counts: int = 0,
        name: str = "",
    ):
        self.node_id = int(node_id)
        self.name = name or f"node{node_id}"
        self.node = canopen.LocalNode(self.node_id, build_drive_od(self.node_id))
        self.counts_per_s_max = float(counts_per_s_max)
        self._lock = threading.RLock()
        self.state = State.NOT_READY_TO_SWITCH_ON
        self._actual = float(initial_counts)
        self._target = int(initial_counts)
        self._pending_target = int(initial_counts)
        self._last_cw = 0
        self._mode = 0
        self._pdo_dirty = True
        self._rpdo: tuple[int, list] | None = None  # (cob_id, [(index, sub, bytes)])
        self._tpdo: tuple[int, int, list] | None = None  # (cob_id, trans_type, entries)
        self._sync_count = 0
        self._heartbeat_blocked = False
        self.network: canopen.Network | None = None
        self.syncs_seen = 0
        self.rpdos_seen = 0
        self.node.add_write_callback(self._on_write)
        self._put(cia402.SOFTWARE_POSITION_LIMIT, 1, "<i", int(min_counts))
        self._put(cia402.SOFTWARE_POSITION_LIMIT, 2, "<i", int(max_counts))
        self._publish()

    # -------------------------------------------------------------- network
    def attach(self, network: canopen.Network) -> None:
        """Join ``network`` (LocalNode SDO/NMT, plus our SYNC and NMT hooks)."""
        network.add_node(self.node)
        network.subscribe(cia402.SYNC_COB_ID, self._on_sync)
        network.subscribe(0, self._on_nmt)
        self.network = network

    def boot(self) -> None:
        """Power on: boot-up message, then pre-operational, CiA 402 Switch On Disabled."""
        self.node.nmt.send_command(129)
        self.node.nmt.send_command(128)
        with self._lock:
            self.state = State.SWITCH_ON_DISABLED
            self._publish()

    # ------------------------------------------------------ fault injection
    def inject_fault(self, code: int = 0x2310, register: int = 0x01) -> None:
        """Go to Fault (motion stops) and send an EMCY with ``code``."""
        with self._lock:
            self.state = State.FAULT
            self._target = int(round(self._actual))
            self._put(cia402.ERROR_CODE, 0, "<H", int(code))
            self._put(cia402.ERROR_REGISTER, 0, "<B", int(register))
            self._publish()
        self.node.emcy.send(int(code), int(register))
        logger.info("simulated drive %s: fault 0x%04X injected", self.name, code)

    def stop_heartbeat(self) -> None:
        """Stop producing heartbeats (the drive otherwise keeps working)."""
        self._heartbeat_blocked = True
        self.node.nmt.stop_heartbeat()

    # ------------------------------------------------------------ far side
    @property
    def position_counts(self) -> int:
        with self._lock:
            return int(round(self._actual))

    @property
    def target_counts(self) -> int:
        with self._lock:
            return self._target

    @property
    def nmt_state(self) -> str:
        return self.node.nmt.state

    # ------------------------------------------------------------ internals
    def _put(self, index: int, subindex: int, fmt: str, value) -> None:
        self.node.data_store.setdefault(index, {})[subindex] = struct.pack(fmt, value)

    def _get(self, index: int, subindex: int, fmt: str):
        return struct.unpack(fmt, self.node.get_data(index, subindex))[0]

    def _statusword(self) -> int:
        sw = self.state.value | cia402.SW_REMOTE
        if self.state in _POWERED:
            sw |= cia402.SW_VOLTAGE_ENABLED
        if abs(self._target - self._actual) < 1.0:
            sw |= cia402.SW_TARGET_REACHED
        return sw

    def _publish(self) -> None:
        pos = int(round(self._actual))
        self._put(cia402.POSITION_ACTUAL_INTERNAL, 0, "<i", pos)
        self._put(cia402.POSITION_ACTUAL, 0, "<i", pos)
        self._put(cia402.STATUSWORD, 0, "<H", self._statusword())
        self._put(cia402.MODES_OF_OPERATION_DISPLAY, 0, "<b", self._mode)

    def _on_write(self, index, subindex, od, data, **_):
        # Runs before canopen stores ``data``: use ``data``, not the store.
        with self._lock:
            if index == cia402.CONTROLWORD:
                self._controlword(struct.unpack("<H", data)[0])
            elif index == cia402.MODES_OF_OPERATION:
                self._mode = struct.unpack("<b", data)[0]
            elif index == cia402.TARGET_POSITION:
                self._pending_target = struct.unpack("<i", data)[0]
            elif index in _PDO_OBJECTS:
                self._pdo_dirty = True
            elif index == cia402.PRODUCER_HEARTBEAT and self._heartbeat_blocked:
                # canopen's NMT slave callback (registered first) has just
                # restarted the producer; a drive whose heartbeat was stopped
                # stays silent.
                self.node.nmt.stop_heartbeat()
            self._publish()

    def _controlword(self, cw: int) -> None:
        s = self.state
        rising_reset = bool(cw & 0x80) and not (self._last_cw & 0x80)
        self._last_cw = cw
        if s == State.FAULT:
            if rising_reset:
                self.state = State.SWITCH_ON_DISABLED
                self._put(cia402.ERROR_CODE, 0, "<H", 0)
                self._put(cia402.ERROR_REGISTER, 0, "<B", 0)
                self.node.emcy.reset()
            return
        if cw & 0x80:
            return
        if cw & 0x02 == 0:  # disable voltage
            self.state = State.SWITCH_ON_DISABLED
        elif cw & 0x04 == 0:  # quick stop
            if s == State.OPERATION_ENABLED:
                self.state = State.QUICK_STOP_ACTIVE
            elif s in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON):
                self.state = State.SWITCH_ON_DISABLED
        elif cw & 0x0F == 0x06:  # shutdown
            if s in (State.SWITCH_ON_DISABLED, State.SWITCHED_ON, State.OPERATION_ENABLED):
                self.state = State.READY_TO_SWITCH_ON
        elif cw & 0x0F == 0x07:  # switch on / disable operation
            if s in (State.READY_TO_SWITCH_ON, State.OPERATION_ENABLED):
                self.state = State.SWITCHED_ON
        elif cw & 0x0F == 0x0F:  # enable operation
            if s in (State.SWITCHED_ON, State.QUICK_STOP_ACTIVE):
                if s == State.SWITCHED_ON:
                    # Enter CSP holding the current position.
                    self._target = self._pending_target = int(round(self._actual))
                self.state = State.OPERATION_ENABLED
        if self.state != s:
            logger.debug("simulated drive %s: %s -> %s (cw 0x%04X)", self.name, s.name, self.state.name, cw)

    def _on_nmt(self, can_id, data, timestamp):
        # Subscribed after the LocalNode's own NMT handler: the state is new.
        if self.node.nmt.state == "OPERATIONAL":
            with self._lock:
                self._pdo_dirty = True
                self._reload_pdos()

    def _read_map(self, index: int) -> list:
        entries = []
        for sub in range(1, self._get(index, 0, "<B") + 1):
            value = self._get(index, sub, "<I")
            obj, osub, bits = value >> 16, (value >> 8) & 0xFF, value & 0xFF
            if obj and bits:
                entries.append((obj, osub, bits // 8))
        return entries

    def _reload_pdos(self) -> None:
        if not self._pdo_dirty or self.network is None:
            return
        self._pdo_dirty = False
        old = self._rpdo
        cob = self._get(0x1402, 1, "<I")
        new_rpdo = None if cob & 0x8000_0000 else (cob & 0x7FF, self._read_map(0x1602))
        if old is not None and (new_rpdo is None or new_rpdo[0] != old[0]):
            self.network.unsubscribe(old[0], self._on_rpdo)
        if new_rpdo is not None and (old is None or new_rpdo[0] != old[0]):
            self.network.subscribe(new_rpdo[0], self._on_rpdo)
        self._rpdo = new_rpdo
        cob = self._get(0x1802, 1, "<I")
        ttype = self._get(0x1802, 2, "<B")
        self._tpdo = None if cob & 0x8000_0000 else (cob & 0x7FF, ttype, self._read_map(0x1A02))

    def _on_rpdo(self, can_id, data, timestamp):
        if self.node.nmt.state != "OPERATIONAL":
            return
        with self._lock:
            if self._rpdo is None or can_id != self._rpdo[0]:
                return
            self.rpdos_seen += 1
            offset = 0
            for index, sub, size in self._rpdo[1]:
                chunk = bytes(data[offset:offset + size])
                offset += size
                if len(chunk) == size:
                    self.node.set_data(index, sub, chunk)

    def _period_s(self) -> float:
        value = self._get(cia402.INTERPOLATION_TIME_PERIOD, 1, "<B")
        index = self._get(cia402.INTERPOLATION_TIME_PERIOD, 2, "<b")
        return value * 10.0 ** index

    def _on_sync(self, can_id, data, timestamp):
        if self.node.nmt.state != "OPERATIONAL":
            return
        with self._lock:
            self.syncs_seen += 1
            self._reload_pdos()
            if self.state == State.OPERATION_ENABLED and self._mode == cia402.MODE_CSP:
                lo = self._get(cia402.SOFTWARE_POSITION_LIMIT, 1, "<i")
                hi = self._get(cia402.SOFTWARE_POSITION_LIMIT, 2, "<i")
                self._target = min(max(self._pending_target, lo), hi)
                step = self.counts_per_s_max * self._period_s()
                self._actual += float(np.clip(self._target - self._actual, -step, step))
            self._publish()
            frame = None
            if self._tpdo is not None:
                cob, ttype, entries = self._tpdo
                self._sync_count += 1
                if 1 <= ttype <= 240 and self._sync_count % ttype == 0:
                    frame = (cob, b"".join(self.node.get_data(i, s) for i, s, _ in entries))
        if frame is not None:
            self.network.send_message(frame[0], frame[1])


class SimulatedArmDrives:
    """One simulated drive per configured joint, on its own canopen Network.

    Options: ``channel``/``interface``/``bitrate`` of the bus (virtual by
    default), ``initial_position_rad``, ``max_velocity_scale`` (drive speed
    relative to the configured limit) and ``limit_margin_deg`` (the drives'
    software limits relative to the configured ones: positive is wider).
    """

    def __init__(
        self,
        config: ArmConfig | None = None,
        *,
        channel: str,
        interface: str = "virtual",
        bitrate: int = 1_000_000,
        initial_position_rad=None,
        max_velocity_scale: float = 1.0,
        limit_margin_deg: float = 0.0,
    ):
        if config is None:
            from npst_robot.drivers.config import load_arm_config

            config = load_arm_config()
        self.config = config
        self.joints = config.extra["joints"]
        self.channel, self.interface, self.bitrate = channel, interface, bitrate
        q0 = np.zeros(len(self.joints)) if initial_position_rad is None else np.asarray(initial_position_rad, float)
        lim = config.limits
        self.drives: list[SimulatedDrive] = []
        for j, hw in enumerate(self.joints):
            cpd = counts_per_deg(hw.gear_ratio, hw.encoder_pulses, hw.reverse)
            ends = [
                deg_to_counts(np.degrees(lim.lower_rad[j]) - limit_margin_deg, hw.gear_ratio, hw.encoder_pulses, hw.reverse),
                deg_to_counts(np.degrees(lim.upper_rad[j]) + limit_margin_deg, hw.gear_ratio, hw.encoder_pulses, hw.reverse),
            ]
            self.drives.append(SimulatedDrive(
                hw.can_id,
                counts_per_s_max=abs(cpd) * np.degrees(lim.max_velocity_rad_s[j]) * max_velocity_scale,
                min_counts=min(ends),
                max_counts=max(ends),
                initial_counts=deg_to_counts(np.degrees(q0[j]), hw.gear_ratio, hw.encoder_pulses, hw.reverse),
                name=hw.name,
            ))
        self.network: canopen.Network | None = None

    def start(self) -> "SimulatedArmDrives":
        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = 0.05  # receive-thread poll: quick shutdown
        self.network.connect(interface=self.interface, channel=self.channel, bitrate=self.bitrate,
                             receive_own_messages=False)
        for drive in self.drives:
            drive.attach(self.network)
        for drive in self.drives:
            drive.boot()
        return self

    def stop(self) -> None:
        if self.network is not None:
            for drive in self.drives:
                drive.node.nmt.stop_heartbeat()
            self.network.disconnect()
            self.network = None

    def __enter__(self) -> "SimulatedArmDrives":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def drive(self, joint: int | str) -> SimulatedDrive:
        """The drive of a joint (index, name or CAN node id)."""
        if isinstance(joint, str):
            names = [hw.name for hw in self.joints]
            return self.drives[names.index(joint)]
        for d in self.drives:
            if d.node_id == joint and joint >= len(self.drives):
                return d
        return self.drives[int(joint)]

    def positions_rad(self) -> np.ndarray:
        """True joint positions (rad) of all drives."""
        from npst_robot.drivers.can.convert import counts_to_rad

        return counts_to_rad([d.position_counts for d in self.drives], self.joints)

    def states(self) -> list[State]:
        return [d.state for d in self.drives]
