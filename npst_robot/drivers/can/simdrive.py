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

:class:`~npst_robot.drivers.can.simarm.SimulatedArmDrives` (``simarm.py``) puts one drive
per configured joint on its own ``canopen.Network``.

canopen's ``LocalNode`` has no SYNC consumer, no NMT gating of PDOs and runs
write callbacks before storing the value: the code below handles all three.
"""

from __future__ import annotations

import logging
import struct
import threading
import time

import canopen
import numpy as np

from npst_robot.drivers.can import cia402
from npst_robot.drivers.can.cia402 import State
from npst_robot.drivers.can.od import build_drive_od

logger = logging.getLogger(__name__)

_POWERED = (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE)
_PDO_OBJECTS = tuple(base + n for base in (0x1400, 0x1600, 0x1800, 0x1A00) for n in range(4))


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
        self.node = canopen.LocalNode(self.node_id, build_drive_od(self.node_id, factory_pdos=True))
        self.counts_per_s_max = float(counts_per_s_max)
        self._lock = threading.RLock()
        self.state = State.NOT_READY_TO_SWITCH_ON
        self._actual = float(initial_counts)
        self._target = int(initial_counts)
        self._pending_target = int(initial_counts)
        self._last_cw = 0
        self._mode = 0
        self._pdo_dirty = True
        self._rpdos: dict[int, list] = {}  # cob_id -> [(index, sub, bytes)]
        self._tpdos: list[tuple[int, int, list]] = []  # (cob_id, trans_type, entries) of the valid TPDOs
        self._tpdo_last: dict[int, bytes] = {}  # last data sent per event-driven TPDO
        self._sync_count = 0
        # Heartbeat consumer (0x1016) of the master's heartbeat: when it stops,
        # the abort connection option (0x6007) acts.
        self._consumer: tuple[int, float] | None = None  # (producer node id, time s)
        self._master_seen_at: float | None = None
        self.master_timeouts = 0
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
        """Join ``network`` (LocalNode SDO/NMT, plus our SYNC, NMT and heartbeat hooks)."""
        network.add_node(self.node)
        network.subscribe(cia402.SYNC_COB_ID, self._on_sync)
        network.subscribe(0, self._on_nmt)
        for nid in range(1, 128):
            if nid != self.node_id:
                network.subscribe(cia402.HEARTBEAT_BASE + nid, self._on_heartbeat)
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

    # ------------------------------------------------- heartbeat consumer
    @property
    def consumer(self) -> tuple[int, float] | None:
        """(master node id, consumer time s) from 0x1016, or None when off."""
        with self._lock:
            return self._consumer

    def _on_heartbeat(self, can_id, data, timestamp):
        with self._lock:
            if self._consumer is not None and can_id - cia402.HEARTBEAT_BASE == self._consumer[0]:
                self._master_seen_at = time.monotonic()

    def check_consumer(self, now: float | None = None) -> bool:
        """Act on a master heartbeat older than the consumer time (CiA 301: the
        watch starts with the first heartbeat received). True if it acted."""
        now = time.monotonic() if now is None else now
        with self._lock:
            if self._consumer is None or self._master_seen_at is None:
                return False
            if now - self._master_seen_at <= self._consumer[1]:
                return False
            self._master_seen_at = None  # once per loss; a new heartbeat re-arms it
            self.master_timeouts += 1
            code = self._get(cia402.ABORT_CONNECTION_OPTION, 0, "<h")
            acted = self._abort_connection(code)
        if acted:
            self.node.emcy.send(cia402.EMCY_HEARTBEAT_ERROR, 0x11)
        logger.info("simulated drive %s: master heartbeat lost, abort connection option %d", self.name, code)
        return acted

    def _abort_connection(self, code: int) -> bool:
        motion = self.state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE)
        self._target = self._pending_target = int(round(self._actual))
        if code == cia402.ABORT_FAULT:
            self.state = State.FAULT
            self._put(cia402.ERROR_CODE, 0, "<H", cia402.EMCY_HEARTBEAT_ERROR)
        elif code == cia402.ABORT_DISABLE_VOLTAGE:
            self.state = State.SWITCH_ON_DISABLED
        elif code == cia402.ABORT_QUICK_STOP:
            if self.state == State.OPERATION_ENABLED:
                self.state = State.QUICK_STOP_ACTIVE
        else:
            return False  # no action: a drive that keeps going (what the project never configures)
        self._publish()
        return motion or code == cia402.ABORT_FAULT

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
            elif index == cia402.CONSUMER_HEARTBEAT and subindex == 1:
                value = struct.unpack("<I", data)[0]
                producer, ms = (value >> 16) & 0x7F, value & 0xFFFF
                self._consumer = (producer, ms / 1000.0) if producer and ms else None
                self._master_seen_at = None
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
        rpdos = {}
        for n in range(4):
            cob = self._get(0x1400 + n, 1, "<I")
            if not cob & cia402.PDO_NOT_VALID:
                rpdos[cob & 0x7FF] = self._read_map(0x1600 + n)
        for cob in set(self._rpdos) - set(rpdos):
            self.network.unsubscribe(cob, self._on_rpdo)
        for cob in set(rpdos) - set(self._rpdos):
            self.network.subscribe(cob, self._on_rpdo)
        self._rpdos = rpdos
        tpdos = []
        for n in range(4):
            cob = self._get(0x1800 + n, 1, "<I")
            if not cob & cia402.PDO_NOT_VALID:
                tpdos.append((cob & 0x7FF, self._get(0x1800 + n, 2, "<B"), self._read_map(0x1A00 + n)))
        self._tpdos = tpdos

    @property
    def valid_pdos(self) -> tuple[list[int], list[int]]:
        """COB-IDs of the valid (RPDOs, TPDOs) as the drive runs them."""
        with self._lock:
            return sorted(self._rpdos), [t[0] for t in self._tpdos]

    def _on_rpdo(self, can_id, data, timestamp):
        if self.node.nmt.state != "OPERATIONAL":
            return
        with self._lock:
            entries = self._rpdos.get(can_id)
            if entries is None:
                return
            self.rpdos_seen += 1
            offset = 0
            for index, sub, size in entries:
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
            frames = []
            self._sync_count += 1
            for cob, ttype, entries in self._tpdos:
                data = b"".join(self.node.get_data(i, s) for i, s, _ in entries)
                if 1 <= ttype <= 240:
                    if self._sync_count % ttype == 0:
                        frames.append((cob, data))
                elif ttype >= 254 and self._tpdo_last.get(cob) != data:
                    # Event-driven (change of state), checked once per SYNC here.
                    self._tpdo_last[cob] = data
                    frames.append((cob, data))
        for cob, data in frames:
            self.network.send_message(cob, data)
