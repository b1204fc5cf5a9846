"""CANopen / CiA 402 backend (``can``): python-can + canopen, CSP on TEO's drives.

``connect()`` (read-only):
  open the bus; per drive (node ids from config, 15-20 on TEO): NMT
  pre-operational, SDO ping (0x1000), producer heartbeat 0x1017, interpolation
  period 0x60C2 = control period, modes of operation 0x6060 = 8 (CSP, checked
  in 0x6061), software limits 0x607D (the board's limits), RPDO3 = target
  0x607A and TPDO3 = 0x6063 + 0x6041, both synchronous on every SYNC; NMT
  start; then SYNC at the control period and a wait for every drive's
  first TPDO.
``enable()``: fault reset if needed, target = actual, then Shutdown ->
  Switch On -> Enable Operation, each checked in the statusword.
``send_position_direct()``: RPDO3 per drive; the drives latch it on SYNC.
``stop()``: every drive's target = its last measured position.
``disable()``: Shutdown (Ready to Switch On). ``disconnect()``: SYNC off,
  Disable Voltage, NMT pre-operational, bus closed.

Monitoring, in canopen's receive thread and a monitor thread: a statusword
with the fault bit or an EMCY is a :class:`DriveFaultError`; a heartbeat
older than ``heartbeat_timeout_s`` or feedback older than
``feedback_timeout_s`` is a :class:`ConnectionLostError`. On either, every
drive is told at once to hold its last measured position (PDO only, so it
takes effect on the next SYNC) and the next read/command raises the error.

``sync="producer"`` (default) runs canopen's SYNC producer at the control
period; ``sync="per_command"`` sends one SYNC after each command and waits
for the drives' TPDOs: an accelerated, deterministic clock over the same
stack (tests, benchmarks).
"""

from __future__ import annotations

import logging
import threading
import time
from functools import partial

import numpy as np

import can as _pycan
import canopen
from canopen.sdo.exceptions import SdoError

from npst_robot.drivers.base import Arm
from npst_robot.drivers.can import cia402
from npst_robot.drivers.can.cia402 import State, state_of
from npst_robot.drivers.can.config import ABORT_CONNECTION, SYNC_MODES, CanConfig, check_nodes
from npst_robot.drivers.can.convert import counts_per_rad, counts_to_rad, rad_to_counts
from npst_robot.drivers.can.drive_setup import configure_drive
from npst_robot.drivers.can.feedback import DriveFeedback
from npst_robot.drivers.can.monitor import BusMonitor
from npst_robot.drivers.can.od import build_drive_od
from npst_robot.drivers.errors import (
    ConnectionFailedError,
    ConnectionLostError,
    DriveFaultError,
    DriverError,
)
from npst_robot.drivers.types import ArmConfig, JointLimits, JointState

__all__ = ["CanArm", "CanConfig", "SYNC_MODES"]

logger = logging.getLogger(__name__)


class CanArm(Arm):
    """TEO's arm over CANopen (CiA 402 cyclic synchronous position).

    Options: see :class:`~npst_robot.drivers.can.config.CanConfig` (defaults
    there, then the config's ``[can]`` table, then the keyword options).
    The drives' feedback and faults live in :class:`DriveFeedback`.
    """

    backend_name = "can"

    def __init__(self, config: ArmConfig | None = None, **options):
        super().__init__(config)
        extra = self.config.extra
        s = self.settings = CanConfig.resolve(extra.get("can", {}), source=extra.get("source", "<config>"),
                                              **options)
        self.interface, self.channel, self.bitrate = s.interface, s.channel, s.bitrate
        self.sync_mode = s.sync
        self.heartbeat_period_s, self.heartbeat_timeout_s = s.heartbeat_period_s, s.heartbeat_timeout_s
        self.sdo_timeout_s, self.feedback_timeout_s = s.sdo_timeout_s, s.feedback_timeout_s
        self.state_timeout_s = s.state_timeout_s
        self._monitor_bus = s.monitor_bus
        self.bus_options = dict(s.bus_options)
        joints = self.config.extra.get("joints")
        if not joints or len(joints) != self.n_joints:
            raise ValueError("the can backend needs per-joint can_id/gear_ratio/reverse in the config")
        self.joints = joints
        self.node_ids = [j.can_id for j in joints]
        check_nodes(self.node_ids, self.joint_names, s.master_node_id, extra.get("source", "<config>"))
        self.master_node_id, self.consumer_timeout_s = s.master_node_id, s.consumer_timeout_s
        self.abort_connection = s.abort_connection
        self._master_heartbeat = None
        self.sim_drives = None
        period_ms = self.control_period_s * 1000.0
        if abs(period_ms - round(period_ms)) > 1e-9 or not 1 <= round(period_ms) <= 255:
            raise ValueError(f"control period {self.control_period_s} s must be a whole 1..255 ms for 0x60C2")
        self._period_ms = int(round(period_ms))
        self.network = None
        self.nodes: list = []
        self.bus_monitor: BusMonitor | None = None
        self._rvars: list = []
        self._tx_lock = threading.Lock()
        self.feedback = DriveFeedback(self.n_joints, self._name, self._scale, self.control_period_s,
                                      self.sync_mode == "per_command", self._on_fault_seen,
                                      heartbeat_period_s=self.heartbeat_period_s,
                                      heartbeat_timeout_s=self.heartbeat_timeout_s,
                                      lost_syncs=s.feedback_lost_syncs)
        self._monitor_thread: threading.Thread | None = None
        self._monitor_stop = threading.Event()
        self._board: JointLimits | None = None

    # ---------------------------------------------------------- extra hooks
    @property
    def is_stepped(self) -> bool:
        return self.sync_mode == "per_command"

    def _name(self, j: int) -> str:
        return f"drive {self.joint_names[j]} (node {self.node_ids[j]})"

    # ------------------------------------------------------------------ hooks
    def _connect(self) -> None:
        self.feedback.reset()
        if self.settings.simulate_drives:
            from npst_robot.drivers.can.simarm import SimulatedArmDrives  # noqa: PLC0415 - only when asked

            self.sim_drives = SimulatedArmDrives(self.config, channel=self.channel, interface=self.interface,
                                                 bitrate=self.bitrate).start()
        net = canopen.Network()
        net.NOTIFIER_CYCLE = 0.05  # receive-thread poll: quick shutdown
        # Our own frames come back (SYNC, master heartbeat): the watchdogs'
        # reference time, in order with the drives' frames (feedback.py).
        options = {"receive_own_messages": True, **self.bus_options}
        try:
            net.connect(interface=self.interface, channel=self.channel, bitrate=self.bitrate, **options)
        except (OSError, ValueError, ImportError, _pycan.CanError) as err:
            self._stop_sim_drives()
            raise ConnectionFailedError(
                f"cannot open CAN bus interface={self.interface!r} channel={self.channel!r}: {err}"
            ) from err
        self.network = net
        net.subscribe(cia402.SYNC_COB_ID, self.feedback.on_own_sync)
        net.subscribe(cia402.HEARTBEAT_BASE + self.master_node_id, self.feedback.on_own_frame)
        # The master heartbeat (NMT operational), consumed by every drive (0x1016).
        self._master_heartbeat = net.send_periodic(cia402.HEARTBEAT_BASE + self.master_node_id,
                                                   bytes([cia402.NMT_OPERATIONAL]), self.heartbeat_period_s)
        try:
            self._setup(net)
        except BaseException:
            self._close()
            raise

    def _setup(self, net) -> None:
        self.nodes, self._rvars = [], []
        if self._monitor_bus:
            self.bus_monitor = BusMonitor(interface=self.interface, channel=self.channel,
                                          bitrate=self.bitrate, **self.bus_options).start()
        for j, nid in enumerate(self.node_ids):
            node = canopen.RemoteNode(nid, build_drive_od(nid))
            node.sdo.RESPONSE_TIMEOUT = self.sdo_timeout_s
            net.add_node(node)
            node.nmt.add_heartbeat_callback(partial(self._on_heartbeat, j, node))
            node.emcy.add_callback(partial(self.feedback.on_emcy, j))
            self.nodes.append(node)
        for node in self.nodes:
            node.nmt.state = "PRE-OPERATIONAL"
        lower, upper = np.zeros(self.n_joints), np.zeros(self.n_joints)
        for j, node in enumerate(self.nodes):
            try:
                node.sdo[cia402.DEVICE_TYPE].raw  # SDO ping
            except SdoError as err:
                raise ConnectionFailedError(
                    f"{self._name(j)} does not answer SDO on {self.interface}:{self.channel}: {err}"
                ) from err
            lower[j], upper[j] = self._configure_node(j, node)
        self._board = JointLimits(lower, upper, np.full(self.n_joints, np.inf))
        for node in self.nodes:
            node.nmt.state = "OPERATIONAL"
        self.feedback.start_watching()
        if self.sync_mode == "producer":
            net.sync.start(self.control_period_s)
            self._wait_feedback(self.feedback.seq.copy(), ConnectionFailedError, "after NMT start")
        else:
            self._sync_and_wait(ConnectionFailedError)
        self._monitor_stop.clear()
        self._monitor_thread = threading.Thread(target=self._monitor, name="npst-can-monitor", daemon=True)
        self._monitor_thread.start()
        if self.bus_monitor is not None:
            self.bus_monitor.reset()  # count steady-state traffic, not the SDO setup

    def _configure_node(self, j: int, node) -> tuple[float, float]:
        """Set the drive up for CSP (drive_setup.py); its software limits in rad."""
        var, lo_c, hi_c = configure_drive(
            node, self._name(j), heartbeat_ms=int(round(self.heartbeat_period_s * 1000)),
            abort_code=ABORT_CONNECTION[self.abort_connection],
            consumer_heartbeat=self.master_node_id << 16 | int(round(self.consumer_timeout_s * 1000)),
            period_ms=self._period_ms, on_tpdo=partial(self.feedback.on_tpdo, j))
        self._rvars.append(var)
        ends = counts_to_rad([lo_c, hi_c], [self.joints[j]] * 2)
        return float(ends.min()), float(ends.max())

    def _board_limits(self) -> JointLimits | None:
        return self._board

    def _enable(self) -> None:
        self.feedback.raise_if_lost()
        self.feedback.clear_drive_fault()
        for j, node in enumerate(self.nodes):
            sw = self._sdo_read(j, cia402.STATUSWORD)
            if cia402.is_fault(sw):
                logger.info("%s in fault (statusword 0x%04X): fault reset", self._name(j), sw)
                self._controlword(j, 0x0000)
                self._controlword(j, cia402.CW_FAULT_RESET)
                self._wait_state(j, (State.SWITCH_ON_DISABLED,))
        self._hold_all()
        for j in range(len(self.nodes)):
            self._controlword(j, cia402.CW_SHUTDOWN)
            self._wait_state(j, (State.READY_TO_SWITCH_ON,))
            self._controlword(j, cia402.CW_SWITCH_ON)
            self._wait_state(j, (State.SWITCHED_ON,))
            self._controlword(j, cia402.CW_ENABLE_OPERATION)
            self._wait_state(j, (State.OPERATION_ENABLED,))
        self.feedback.clear_drive_fault()
        if self.sync_mode == "per_command":
            self._sync_and_wait()
        self._raise_if_faulted()

    def _disable(self) -> None:
        errors = []
        for j in range(len(self.nodes)):
            try:
                self._controlword(j, cia402.CW_SHUTDOWN)
            except DriverError as err:
                errors.append(str(err))
        if errors:
            raise DriveFaultError("disable failed: " + "; ".join(errors))

    def _read(self) -> JointState:
        self._raise_if_faulted()
        counts, v, t = self.feedback.snapshot()
        return JointState(counts_to_rad(counts, self.joints), v, t)

    def _write_position(self, q_rad: np.ndarray) -> None:
        self._raise_if_faulted()
        counts = rad_to_counts(q_rad, self.joints)
        with self._tx_lock:
            for var, c in zip(self._rvars, counts):
                var.raw = int(c)
                var.pdo_parent.transmit()
        if self.sync_mode == "per_command":
            self._sync_and_wait()
        self._raise_if_faulted()

    def _stop(self) -> None:
        self._hold_all()
        if self.sync_mode == "per_command" and self.feedback.fault is None:
            self._sync_and_wait()

    def _close(self) -> None:
        self.feedback.watching = False
        if self.network is None:
            self._stop_sim_drives()
        self._monitor_stop.set()
        if self._monitor_thread is not None:
            self._monitor_thread.join(timeout=1.0)
            self._monitor_thread = None
        net, self.network = self.network, None
        if net is None:
            return
        try:
            net.sync.stop()
        except Exception as err:  # noqa: BLE001
            logger.debug("sync stop: %s", err)
        for j, node in enumerate(self.nodes):
            try:
                node.sdo.RESPONSE_TIMEOUT = min(self.sdo_timeout_s, 0.1)
                node.sdo[cia402.CONTROLWORD].raw = cia402.CW_DISABLE_VOLTAGE
                # An orderly end: the drive stops watching our heartbeat first.
                node.sdo[cia402.CONSUMER_HEARTBEAT][1].raw = 0
            except Exception as err:  # noqa: BLE001 - a dead drive must not block closing
                logger.debug("%s: disable voltage on close failed: %s", self._name(j), err)
            try:
                node.nmt.state = "PRE-OPERATIONAL"
            except Exception as err:  # noqa: BLE001
                logger.debug("%s: NMT pre-operational on close failed: %s", self._name(j), err)
        self._stop_master_heartbeat()
        try:
            net.disconnect()
        finally:
            if self.bus_monitor is not None:
                self.bus_monitor.stop()
            self._stop_sim_drives()
        self.nodes, self._rvars = [], []

    def _stop_master_heartbeat(self) -> None:
        task, self._master_heartbeat = self._master_heartbeat, None
        if task is not None:
            try:
                task.stop()
            except Exception as err:  # noqa: BLE001
                logger.debug("master heartbeat stop: %s", err)

    def _stop_sim_drives(self) -> None:
        drives, self.sim_drives = self.sim_drives, None
        if drives is not None:
            drives.stop()

    def _on_heartbeat(self, j: int, node, state: int) -> None:
        # canopen hands the callback the state only; the frame's timestamp is on the NMT object.
        self.feedback.on_heartbeat(j, state, node.nmt.timestamp)

    # ------------------------------------------------------------- monitoring
    def _monitor(self) -> None:
        period = max(0.005, min(self.control_period_s, self.heartbeat_timeout_s / 4))
        feedback_timeout = self.feedback_timeout_s if self.sync_mode == "producer" else None
        while not self._monitor_stop.wait(period):
            if self.feedback.watching:
                self.feedback.check_timeouts(self.heartbeat_timeout_s, feedback_timeout,
                                             f"{self.interface}:{self.channel}", period)

    def _on_fault_seen(self, err: DriverError) -> None:
        logger.error("can arm: %s; holding every drive", err)
        self._hold_all()

    # ------------------------------------------------------------- helpers
    def _scale(self, j: int) -> float:
        hw = self.joints[j]
        return counts_per_rad(hw.gear_ratio, hw.encoder_pulses, hw.reverse)

    def _hold_all(self) -> None:
        """Every drive's target = its last measured position (PDO, safe from any thread)."""
        counts = self.feedback.held_counts()
        with self._tx_lock:
            for var, c in zip(self._rvars, counts):
                try:
                    var.raw = int(c)
                    var.pdo_parent.transmit()
                except Exception as err:  # noqa: BLE001 - bus may be gone
                    logger.warning("hold: transmit failed: %s", err)

    def _raise_if_faulted(self) -> None:
        if self.network is None:
            raise ConnectionLostError(f"CAN bus {self.interface}:{self.channel} is closed")
        self.feedback.raise_if_faulted()

    def _sync_and_wait(self, error=ConnectionLostError) -> None:
        before = self.feedback.seq.copy()
        self.network.sync.transmit()
        self._wait_feedback(before, error, "after SYNC")

    def _wait_feedback(self, before: np.ndarray, error, when: str) -> None:
        self.feedback.wait(before, self.feedback_timeout_s, error, when)

    def _sdo_read(self, j: int, index: int, sub: int | None = None) -> int:
        try:
            obj = self.nodes[j].sdo[index]
            return int((obj[sub] if sub is not None else obj).raw)
        except SdoError as err:
            raise ConnectionLostError(f"{self._name(j)}: SDO read 0x{index:04X} failed: {err}") from err

    def _controlword(self, j: int, cw: int) -> None:
        try:
            self.nodes[j].sdo[cia402.CONTROLWORD].raw = cw
        except SdoError as err:
            raise ConnectionLostError(f"{self._name(j)}: controlword 0x{cw:04X} not accepted: {err}") from err

    def _wait_state(self, j: int, wanted: tuple[State, ...]) -> None:
        deadline = time.monotonic() + self.state_timeout_s
        while True:
            sw = self._sdo_read(j, cia402.STATUSWORD)
            st = state_of(sw)
            if st in wanted:
                return
            if st == State.FAULT and State.FAULT not in wanted:
                raise DriveFaultError(f"{self._name(j)} went to Fault (statusword 0x{sw:04X}) while enabling")
            if time.monotonic() > deadline:
                raise DriveFaultError(
                    f"{self._name(j)} did not reach {'/'.join(w.name for w in wanted)} within "
                    f"{self.state_timeout_s} s (statusword 0x{sw:04X}, {st.name if st else 'unknown'})"
                )
            time.sleep(0.001)

    # -------------------------------------------------------- bus statistics
    def frames_per_cycle(self) -> float:
        """CAN frames per SYNC cycle seen on the bus (needs ``monitor_bus=True``)."""
        return self._need_monitor().frames_per_cycle()

    def bus_load(self, bitrate: int | None = None) -> float:
        """Fraction of the bus bitrate used (needs ``monitor_bus=True``)."""
        return self._need_monitor().bus_load(bitrate or self.bitrate, cycle_s=self.control_period_s)

    def _need_monitor(self) -> BusMonitor:
        if self.bus_monitor is None:
            raise DriverError("bus statistics need CanArm(..., monitor_bus=True) and a connection")
        return self.bus_monitor
