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

from npst_robot.drivers.base import Arm, ArmConfig, JointLimits, JointState
from npst_robot.drivers.errors import (
    BackendUnavailableError,
    ConnectionFailedError,
    ConnectionLostError,
    DriveFaultError,
    DriverError,
)

try:
    import can as _pycan
    import canopen
    from canopen.sdo.exceptions import SdoError
except ImportError as _err:  # pragma: no cover - exercised only without the deps
    raise BackendUnavailableError(
        f"the can backend needs python-can and canopen ({_err}); pip install python-can canopen"
    ) from _err

from npst_robot.drivers.can import cia402
from npst_robot.drivers.can.cia402 import State, state_of
from npst_robot.drivers.can.convert import counts_to_rad, rad_to_counts
from npst_robot.drivers.can.monitor import BusMonitor
from npst_robot.drivers.can.od import build_drive_od

logger = logging.getLogger(__name__)

SYNC_MODES = ("producer", "per_command")


class CanArm(Arm):
    """TEO's arm over CANopen (CiA 402 cyclic synchronous position).

    Options (defaults from the config's ``[can]`` table):
        interface, channel, bitrate: the python-can bus (``socketcan``,
            ``can2``, 1 Mbit/s on TEO; ``interface="virtual"`` for tests).
        sync: ``"producer"`` or ``"per_command"`` (see module docs).
        heartbeat_period_s, heartbeat_timeout_s: drive heartbeat produced /
            tolerated.
        sdo_timeout_s: SDO response timeout.
        feedback_timeout_s: longest silence of a drive's TPDO.
        state_timeout_s: how long a CiA 402 transition may take.
        monitor_bus: open a :class:`BusMonitor` on the same bus
            (``arm.bus_monitor``) to count frames and bus load.
        bus_options: extra keyword arguments for ``can.Bus``.
    """

    backend_name = "can"

    def __init__(
        self,
        config: ArmConfig | None = None,
        *,
        interface: str | None = None,
        channel: str | None = None,
        bitrate: int | None = None,
        sync: str = "producer",
        heartbeat_period_s: float | None = None,
        heartbeat_timeout_s: float | None = None,
        sdo_timeout_s: float | None = None,
        feedback_timeout_s: float | None = None,
        state_timeout_s: float = 1.0,
        monitor_bus: bool = False,
        bus_options: dict | None = None,
    ):
        super().__init__(config)
        c = self.config.extra.get("can", {})
        self.interface = interface or c.get("interface", "socketcan")
        self.channel = channel or c.get("channel", "can2")
        self.bitrate = int(bitrate or c.get("bitrate", 1_000_000))
        if sync not in SYNC_MODES:
            raise ValueError(f"unknown sync mode {sync!r}; valid: {', '.join(SYNC_MODES)}")
        self.sync_mode = sync
        self.heartbeat_period_s = float(heartbeat_period_s or c.get("heartbeat_period_s", 0.1))
        self.heartbeat_timeout_s = float(heartbeat_timeout_s or c.get("heartbeat_timeout_s", 3 * self.heartbeat_period_s))
        self.sdo_timeout_s = float(sdo_timeout_s or c.get("sdo_timeout_s", 0.5))
        self.feedback_timeout_s = float(feedback_timeout_s or c.get("feedback_timeout_s", 0.25))
        self.state_timeout_s = float(state_timeout_s)
        self._monitor_bus = monitor_bus
        self.bus_options = dict(bus_options or {})
        joints = self.config.extra.get("joints")
        if not joints or len(joints) != self.n_joints:
            raise ValueError("the can backend needs per-joint can_id/gear_ratio/reverse in the config")
        self.joints = joints
        self.node_ids = [j.can_id for j in joints]
        period_ms = self.control_period_s * 1000.0
        if abs(period_ms - round(period_ms)) > 1e-9 or not 1 <= round(period_ms) <= 255:
            raise ValueError(f"control period {self.control_period_s} s must be a whole 1..255 ms for 0x60C2")
        self._period_ms = int(round(period_ms))
        self.network = None
        self.nodes: list = []
        self.bus_monitor: BusMonitor | None = None
        self._rvars: list = []
        self._state_lock = threading.Condition()
        self._tx_lock = threading.Lock()
        self._reset_feedback()
        self._monitor_thread: threading.Thread | None = None
        self._monitor_stop = threading.Event()
        self._board: JointLimits | None = None

    # ---------------------------------------------------------- feedback state
    def _reset_feedback(self) -> None:
        n = self.n_joints
        self._fb_counts = np.zeros(n, dtype=np.int64)
        self._fb_sw = np.zeros(n, dtype=np.int64)
        self._fb_time = np.zeros(n)
        self._fb_vel = np.zeros(n)
        self._fb_seq = np.zeros(n, dtype=np.int64)
        self._hb_time = np.zeros(n)
        self._hb_state = np.zeros(n, dtype=np.int64)
        self._fault: DriverError | None = None
        self._watching = False

    def _name(self, j: int) -> str:
        return f"drive {self.joint_names[j]} (node {self.node_ids[j]})"

    # ------------------------------------------------------------------ hooks
    def _connect(self) -> None:
        self._reset_feedback()
        net = canopen.Network()
        net.NOTIFIER_CYCLE = 0.05  # receive-thread poll: quick shutdown
        try:
            net.connect(interface=self.interface, channel=self.channel, bitrate=self.bitrate,
                        **self.bus_options)
        except (OSError, ValueError, ImportError, _pycan.CanError) as err:
            raise ConnectionFailedError(
                f"cannot open CAN bus interface={self.interface!r} channel={self.channel!r}: {err}"
            ) from err
        self.network = net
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
            node.nmt.add_heartbeat_callback(partial(self._on_heartbeat, j))
            node.emcy.add_callback(partial(self._on_emcy, j))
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
        now = time.monotonic()
        self._hb_time[:] = now
        for node in self.nodes:
            node.nmt.state = "OPERATIONAL"
        self._watching = True
        if self.sync_mode == "producer":
            net.sync.start(self.control_period_s)
            self._wait_feedback(self._fb_seq.copy(), ConnectionFailedError, "after NMT start")
        else:
            self._sync_and_wait(ConnectionFailedError)
        self._monitor_stop.clear()
        self._monitor_thread = threading.Thread(target=self._monitor, name="npst-can-monitor", daemon=True)
        self._monitor_thread.start()
        if self.bus_monitor is not None:
            self.bus_monitor.reset()  # count steady-state traffic, not the SDO setup

    def _configure_node(self, j: int, node) -> tuple[float, float]:
        sdo = node.sdo
        try:
            sdo[cia402.PRODUCER_HEARTBEAT].raw = int(round(self.heartbeat_period_s * 1000))
            sdo[cia402.INTERPOLATION_TIME_PERIOD][1].raw = self._period_ms
            sdo[cia402.INTERPOLATION_TIME_PERIOD][2].raw = -3
            sdo[cia402.MODES_OF_OPERATION].raw = cia402.MODE_CSP
            mode = sdo[cia402.MODES_OF_OPERATION_DISPLAY].raw
            if mode != cia402.MODE_CSP:
                raise DriveFaultError(f"{self._name(j)} reports mode {mode}, not CSP ({cia402.MODE_CSP})")
            lo_c = sdo[cia402.SOFTWARE_POSITION_LIMIT][1].raw
            hi_c = sdo[cia402.SOFTWARE_POSITION_LIMIT][2].raw
            # RPDO3: target position, applied on SYNC.
            rpdo = node.rpdo[cia402.RPDO_NUMBER]
            rpdo.clear()
            var = rpdo.add_variable(cia402.TARGET_POSITION)
            rpdo.cob_id = cia402.RPDO3_BASE + node.id
            rpdo.trans_type = 1
            rpdo.enabled = True
            rpdo.save()
            # TPDO3: position actual internal value + statusword, every SYNC.
            tpdo = node.tpdo[cia402.TPDO_NUMBER]
            tpdo.clear()
            pos_var = tpdo.add_variable(cia402.POSITION_ACTUAL_INTERNAL)
            sw_var = tpdo.add_variable(cia402.STATUSWORD)
            tpdo.cob_id = cia402.TPDO3_BASE + node.id
            tpdo.trans_type = 1
            tpdo.enabled = True
            tpdo.save()
            tpdo.add_callback(partial(self._on_tpdo, j, pos_var, sw_var))
            var.raw = sdo[cia402.POSITION_ACTUAL_INTERNAL].raw
        except SdoError as err:
            raise ConnectionFailedError(f"{self._name(j)}: SDO setup failed: {err}") from err
        self._rvars.append(var)
        ends = counts_to_rad([lo_c, hi_c], [self.joints[j]] * 2)
        return float(ends.min()), float(ends.max())

    def _board_limits(self) -> JointLimits | None:
        return self._board

    def _enable(self) -> None:
        self._raise_if_lost()
        self._clear_drive_fault()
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
        self._clear_drive_fault()
        if self.sync_mode == "per_command":
            self._sync_and_wait()
        self._raise_if_faulted()

    def _clear_drive_fault(self) -> None:
        with self._state_lock:
            if isinstance(self._fault, DriveFaultError):
                self._fault = None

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
        with self._state_lock:
            q = counts_to_rad(self._fb_counts, self.joints)
            v = self._fb_vel.copy()
            t = float(self._fb_time.max())
        return JointState(q, v, t)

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
        if self.sync_mode == "per_command" and self._fault is None:
            self._sync_and_wait()

    def _close(self) -> None:
        self._watching = False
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
            except Exception as err:  # noqa: BLE001 - a dead drive must not block closing
                logger.debug("%s: disable voltage on close failed: %s", self._name(j), err)
            try:
                node.nmt.state = "PRE-OPERATIONAL"
            except Exception as err:  # noqa: BLE001
                logger.debug("%s: NMT pre-operational on close failed: %s", self._name(j), err)
        try:
            net.disconnect()
        finally:
            if self.bus_monitor is not None:
                self.bus_monitor.stop()
        self.nodes, self._rvars = [], []

    # ---------------------------------------------------- receive callbacks
    def _on_tpdo(self, j: int, pos_var, sw_var, pdo_map) -> None:
        now = time.monotonic()
        counts, sw = int(pos_var.raw), int(sw_var.raw)
        with self._state_lock:
            if self._fb_time[j] > 0 and self._fb_seq[j] > 0:
                dt = self.control_period_s if self.sync_mode == "per_command" else now - self._fb_time[j]
                if dt > 0:
                    self._fb_vel[j] = (counts - self._fb_counts[j]) / dt / self._scale(j)
            self._fb_counts[j] = counts
            self._fb_sw[j] = sw
            self._fb_time[j] = now
            self._fb_seq[j] += 1
            self._state_lock.notify_all()
        if self._watching and cia402.is_fault(sw):
            self._set_fault(DriveFaultError(
                f"{self._name(j)} in fault: statusword 0x{sw:04X} ({(state_of(sw) or State.FAULT).name})"
            ))

    def _on_emcy(self, j: int, emcy) -> None:
        if emcy.code == 0:
            return  # error reset / no error
        self._set_fault(DriveFaultError(
            f"{self._name(j)} sent EMCY 0x{emcy.code:04X} ({emcy.get_desc() or 'no description'}), "
            f"error register 0x{emcy.register:02X}"
        ))

    def _on_heartbeat(self, j: int, state: int) -> None:
        self._hb_time[j] = time.monotonic()
        self._hb_state[j] = state

    def _monitor(self) -> None:
        period = max(0.005, min(self.control_period_s, self.heartbeat_timeout_s / 4))
        while not self._monitor_stop.wait(period):
            if not self._watching:
                continue
            now = time.monotonic()
            for j in range(self.n_joints):
                age = now - self._hb_time[j]
                if age > self.heartbeat_timeout_s:
                    self._set_fault(ConnectionLostError(
                        f"{self._name(j)}: heartbeat lost (none for {age:.3f} s, timeout "
                        f"{self.heartbeat_timeout_s:.3f} s) on {self.interface}:{self.channel}"
                    ))
                    break
                if self.sync_mode == "producer":
                    fb_age = now - self._fb_time[j]
                    if fb_age > self.feedback_timeout_s:
                        self._set_fault(ConnectionLostError(
                            f"{self._name(j)}: no position feedback (TPDO3) for {fb_age:.3f} s "
                            f"(timeout {self.feedback_timeout_s:.3f} s)"
                        ))
                        break

    # ------------------------------------------------------------- helpers
    def _scale(self, j: int) -> float:
        from npst_robot.drivers.can.convert import counts_per_rad

        hw = self.joints[j]
        return counts_per_rad(hw.gear_ratio, hw.encoder_pulses, hw.reverse)

    def _set_fault(self, err: DriverError) -> None:
        with self._state_lock:
            first = self._fault is None or (
                isinstance(err, ConnectionLostError) and not isinstance(self._fault, ConnectionLostError))
            if first:
                self._fault = err
        if first:
            logger.error("can arm: %s; holding every drive", err)
            self._hold_all()

    def _hold_all(self) -> None:
        """Every drive's target = its last measured position (PDO, safe from any thread)."""
        with self._state_lock:
            counts = self._fb_counts.copy()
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
        with self._state_lock:
            fault = self._fault
        if fault is not None:
            raise type(fault)(str(fault))

    def _raise_if_lost(self) -> None:
        with self._state_lock:
            fault = self._fault
        if isinstance(fault, ConnectionLostError):
            raise ConnectionLostError(f"{fault} (reconnect to recover)")

    def _sync_and_wait(self, error=ConnectionLostError) -> None:
        before = self._fb_seq.copy()
        self.network.sync.transmit()
        self._wait_feedback(before, error, "after SYNC")

    def _wait_feedback(self, before: np.ndarray, error, when: str) -> None:
        deadline = time.monotonic() + self.feedback_timeout_s
        with self._state_lock:
            while True:
                missing = np.flatnonzero(self._fb_seq <= before)
                if missing.size == 0:
                    return
                left = deadline - time.monotonic()
                if left <= 0:
                    names = ", ".join(self._name(int(j)) for j in missing)
                    err = error(f"no TPDO3 feedback {when} within {self.feedback_timeout_s:.3f} s from {names}")
                    break
                self._state_lock.wait(left)
        if self._watching and issubclass(error, ConnectionLostError) and error is not ConnectionFailedError:
            self._set_fault(err)
        raise err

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
