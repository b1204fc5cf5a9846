"""What the drives report, gathered from canopen's receive thread.

:class:`DriveFeedback` holds each drive's last position (counts),
statusword, velocity, heartbeat and a per-drive sequence number, plus the
first fault seen. canopen calls :meth:`on_tpdo`, :meth:`on_emcy` and
:meth:`on_heartbeat` from its receive thread; the arm's monitor thread calls
:meth:`check_timeouts`. A fault is recorded once and handed to ``on_fault``
(the arm then tells every drive to hold); the next read or command raises it.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

import numpy as np

from npst_robot.drivers.can import cia402
from npst_robot.drivers.can.cia402 import State, state_of
from npst_robot.drivers.errors import ConnectionFailedError, ConnectionLostError, DriveFaultError, DriverError


class DriveFeedback:
    """Per-drive feedback and the fault state of one CAN arm."""

    def __init__(self, n: int, name: Callable[[int], str], counts_per_rad: Callable[[int], float],
                 period_s: float, per_command: bool, on_fault: Callable[[DriverError], None]):
        self.n = n
        self._name = name
        self._counts_per_rad = counts_per_rad
        self._period_s = period_s
        self._per_command = per_command
        self._on_fault = on_fault
        self.lock = threading.Condition()
        self.reset()

    def reset(self) -> None:
        n = self.n
        self.counts = np.zeros(n, dtype=np.int64)
        self.statusword = np.zeros(n, dtype=np.int64)
        self.time = np.zeros(n)
        self.velocity = np.zeros(n)
        self.seq = np.zeros(n, dtype=np.int64)
        self.hb_time = np.zeros(n)
        self.hb_state = np.zeros(n, dtype=np.int64)
        self.fault: DriverError | None = None
        self.watching = False

    def snapshot(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(counts, velocity rad/s, newest timestamp) under the lock."""
        with self.lock:
            return self.counts.copy(), self.velocity.copy(), float(self.time.max())

    def held_counts(self) -> np.ndarray:
        with self.lock:
            return self.counts.copy()

    # ---------------------------------------------------- receive callbacks
    def on_tpdo(self, j: int, pos_var, sw_var, pdo_map) -> None:
        now = time.monotonic()
        counts, sw = int(pos_var.raw), int(sw_var.raw)
        with self.lock:
            if self.time[j] > 0 and self.seq[j] > 0:
                dt = self._period_s if self._per_command else now - self.time[j]
                if dt > 0:
                    self.velocity[j] = (counts - self.counts[j]) / dt / self._counts_per_rad(j)
            self.counts[j] = counts
            self.statusword[j] = sw
            self.time[j] = now
            self.seq[j] += 1
            self.lock.notify_all()
        if self.watching and cia402.is_fault(sw):
            self.set_fault(DriveFaultError(
                f"{self._name(j)} in fault: statusword 0x{sw:04X} ({(state_of(sw) or State.FAULT).name})"
            ))

    def on_emcy(self, j: int, emcy) -> None:
        if emcy.code == 0:
            return  # error reset / no error
        self.set_fault(DriveFaultError(
            f"{self._name(j)} sent EMCY 0x{emcy.code:04X} ({emcy.get_desc() or 'no description'}), "
            f"error register 0x{emcy.register:02X}"
        ))

    def on_heartbeat(self, j: int, state: int) -> None:
        self.hb_time[j] = time.monotonic()
        self.hb_state[j] = state

    # ------------------------------------------------------------- faults
    def set_fault(self, err: DriverError) -> None:
        """Keep the first fault (a lost link replaces a drive fault) and report it once."""
        with self.lock:
            first = self.fault is None or (
                isinstance(err, ConnectionLostError) and not isinstance(self.fault, ConnectionLostError))
            if first:
                self.fault = err
        if first:
            self._on_fault(err)

    def clear_drive_fault(self) -> None:
        with self.lock:
            if isinstance(self.fault, DriveFaultError):
                self.fault = None

    def raise_if_faulted(self) -> None:
        with self.lock:
            fault = self.fault
        if fault is not None:
            raise type(fault)(str(fault))

    def raise_if_lost(self) -> None:
        with self.lock:
            fault = self.fault
        if isinstance(fault, ConnectionLostError):
            raise ConnectionLostError(f"{fault} (reconnect to recover)")

    def check_timeouts(self, heartbeat_timeout_s: float, feedback_timeout_s: float | None,
                       where: str) -> None:
        """Record a lost heartbeat (or, with ``feedback_timeout_s``, lost TPDOs) as a fault."""
        now = time.monotonic()
        for j in range(self.n):
            age = now - self.hb_time[j]
            if age > heartbeat_timeout_s:
                self.set_fault(ConnectionLostError(
                    f"{self._name(j)}: heartbeat lost (none for {age:.3f} s, timeout "
                    f"{heartbeat_timeout_s:.3f} s) on {where}"
                ))
                return
            if feedback_timeout_s is not None:
                fb_age = now - self.time[j]
                if fb_age > feedback_timeout_s:
                    self.set_fault(ConnectionLostError(
                        f"{self._name(j)}: no position feedback (TPDO3) for {fb_age:.3f} s "
                        f"(timeout {feedback_timeout_s:.3f} s)"
                    ))
                    return

    def wait(self, before: np.ndarray, timeout_s: float, error, when: str) -> None:
        """Until every drive sent a TPDO after ``before`` (sequence numbers), else ``error``."""
        deadline = time.monotonic() + timeout_s
        with self.lock:
            while True:
                missing = np.flatnonzero(self.seq <= before)
                if missing.size == 0:
                    return
                left = deadline - time.monotonic()
                if left <= 0:
                    names = ", ".join(self._name(int(j)) for j in missing)
                    err = error(f"no TPDO3 feedback {when} within {timeout_s:.3f} s from {names}")
                    break
                self.lock.wait(left)
        if self.watching and issubclass(error, ConnectionLostError) and error is not ConnectionFailedError:
            self.set_fault(err)
        raise err
