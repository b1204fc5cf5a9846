"""What the drives report, gathered from canopen's receive thread, and the
watchdogs that decide when a drive or the bus is gone.

:class:`DriveFeedback` holds each drive's last position (counts),
statusword, velocity, heartbeat and a per-drive sequence number, plus the
first fault seen. canopen calls :meth:`on_tpdo`, :meth:`on_emcy`,
:meth:`on_heartbeat` and, for the controller's own frames looped back by the
bus (``receive_own_messages``), :meth:`on_own_sync` / :meth:`on_own_frame`
from its receive thread; the arm's monitor thread calls
:meth:`check_timeouts`. A fault is recorded once and handed to ``on_fault``
(the arm then tells every drive to hold); the next read or command raises it.

Timed from the wire
-------------------
Every age is taken from the frames' own timestamps (python-can stamps each
frame when it is sent on a virtual bus, when the kernel receives it on
SocketCAN), converted to ``time.monotonic()``, never from when a callback
happens to run. The reference "now" of a watchdog is the newest of the
controller's own frames (SYNC, master heartbeat) that the receive thread has
processed: frames are processed in order, so a receive thread that is late
(a starved process) is late for the drives' frames and for its own alike,
and no late thread turns into a lost drive. A dead link is still caught:

* feedback (TPDO3 on every SYNC): a drive is lost once ``lost_syncs`` of our
  own SYNCs went unanswered, each after a full control period to answer it;
  with the default 2 that is at most 3 control periods after its last TPDO;
* heartbeat: a drive is lost when our own frames run more than
  ``heartbeat_timeout_s`` past its last heartbeat, confirmed on an own frame a
  heartbeat period later (a heartbeat burst that follows a stall clears it):
  at most ``heartbeat_timeout_s`` + about 2 heartbeat periods;
* the whole bus: when not even our own frames come back for
  ``heartbeat_timeout_s`` (bus unplugged, adapter gone), measured by the
  monitor thread, which skips one timeout after it was itself starved.

Where the interface does not loop our frames back, the ages fall back to the
monitor thread's clock (still from the frames' timestamps), with the same
starvation grace.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Callable

import numpy as np

from npst_robot.drivers.can import cia402
from npst_robot.drivers.can.cia402 import State, state_of
from npst_robot.drivers.errors import ConnectionFailedError, ConnectionLostError, DriveFaultError, DriverError

#: A frame timestamp this close to ``time.time()`` is wall-clock time (virtual
#: and SocketCAN buses); others (adapter clocks) fall back to the arrival time.
_WALL_CLOCK_WINDOW_S = 60.0


def wire_time(timestamp: float | None, now_mono: float | None = None) -> float:
    """A frame's timestamp on the ``time.monotonic()`` clock (arrival time if it has none usable)."""
    mono = time.monotonic() if now_mono is None else now_mono
    if timestamp:
        age = time.time() - float(timestamp)
        if -1.0 < age < _WALL_CLOCK_WINDOW_S:
            return mono - max(age, 0.0)
    return mono


class DriveFeedback:
    """Per-drive feedback and the fault state of one CAN arm."""

    def __init__(self, n: int, name: Callable[[int], str], counts_per_rad: Callable[[int], float],
                 period_s: float, per_command: bool, on_fault: Callable[[DriverError], None],
                 heartbeat_period_s: float = 0.1, heartbeat_timeout_s: float | None = None,
                 lost_syncs: int = 2):
        self.n = n
        self._name = name
        self._counts_per_rad = counts_per_rad
        self._period_s = period_s
        self._per_command = per_command
        self._on_fault = on_fault
        self.heartbeat_period_s = float(heartbeat_period_s)
        self.lost_syncs = int(lost_syncs)
        self.heartbeat_timeout_s = (3 * self.heartbeat_period_s if heartbeat_timeout_s is None
                                    else float(heartbeat_timeout_s))
        self.lock = threading.Condition()
        self.reset()

    def reset(self) -> None:
        n = self.n
        self.counts = np.zeros(n, dtype=np.int64)
        self.statusword = np.zeros(n, dtype=np.int64)
        self.time = np.zeros(n)          # wire time of each drive's last TPDO
        self.velocity = np.zeros(n)
        self.seq = np.zeros(n, dtype=np.int64)
        self.hb_time = np.zeros(n)       # wire time of each drive's last heartbeat
        self.hb_state = np.zeros(n, dtype=np.int64)
        self.fault: DriverError | None = None
        self.watching = False
        self.own_time = 0.0              # wire time of the newest own frame processed
        self.own_rx_at = 0.0             # monotonic time it was processed
        self.syncs_seen = 0
        self._syncs: collections.deque = collections.deque(maxlen=32)
        self._hb_suspect = np.full(n, np.nan)
        self._last_check = 0.0
        self._grace_until = 0.0

    def start_watching(self) -> None:
        """Watch from now on: heartbeat ages start at the current time."""
        with self.lock:
            now = time.monotonic()
            self.hb_time[:] = np.maximum(self.hb_time, now)
            self._hb_suspect[:] = np.nan
            self._syncs.clear()
            self._last_check = now
            self.watching = True

    @property
    def own_frames_seen(self) -> bool:
        return self.own_time > 0.0

    def snapshot(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(counts, velocity rad/s, newest timestamp) under the lock."""
        with self.lock:
            return self.counts.copy(), self.velocity.copy(), float(self.time.max())

    def held_counts(self) -> np.ndarray:
        with self.lock:
            return self.counts.copy()

    # ---------------------------------------------------- receive callbacks
    def on_tpdo(self, j: int, pos_var, sw_var, pdo_map) -> None:
        t = wire_time(getattr(pdo_map, "timestamp", None))
        counts, sw = int(pos_var.raw), int(sw_var.raw)
        with self.lock:
            if self.time[j] > 0 and self.seq[j] > 0:
                dt = self._period_s if self._per_command else t - self.time[j]
                if dt > 0:
                    self.velocity[j] = (counts - self.counts[j]) / dt / self._counts_per_rad(j)
            self.counts[j] = counts
            self.statusword[j] = sw
            self.time[j] = max(t, self.time[j])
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

    def on_heartbeat(self, j: int, state: int, timestamp: float | None = None) -> None:
        t = wire_time(timestamp)
        with self.lock:
            self.hb_time[j] = max(t, self.hb_time[j])
            self.hb_state[j] = state

    def on_own_sync(self, can_id: int, data, timestamp: float) -> None:
        """Our own SYNC, looped back: a reference time and a due date for every drive's TPDO."""
        t = self._own(timestamp)
        with self.lock:
            self.syncs_seen += 1
            self._syncs.append(t)
        self._judge(t, syncs=True)

    def on_own_frame(self, can_id: int, data, timestamp: float) -> None:
        """Another of our own frames (the master heartbeat), looped back: a reference time."""
        self._judge(self._own(timestamp), syncs=False)

    def _own(self, timestamp) -> float:
        now = time.monotonic()
        t = wire_time(timestamp, now)
        with self.lock:
            self.own_time = max(self.own_time, t)
            self.own_rx_at = now
        return t

    def _judge(self, ref: float, syncs: bool) -> None:
        """Decide lost drives against the own frame stamped ``ref`` (receive thread)."""
        if not self.watching:
            return
        err = None
        with self.lock:
            due = ref - self._period_s * 0.9  # a SYNC this old had (about) a period to be answered
            for j in range(self.n):
                if syncs and not self._per_command and self.lost_syncs > 0:
                    unanswered = sum(1 for s in self._syncs if self.time[j] < s <= due)
                    if unanswered >= self.lost_syncs:
                        err = ConnectionLostError(
                            f"{self._name(j)}: no position feedback (TPDO3) for {unanswered} SYNCs "
                            f"({ref - self.time[j]:.3f} s since its last one, control period "
                            f"{self._period_s:.3f} s)")
                        break
                age = ref - self.hb_time[j]
                if age > self.heartbeat_timeout_s:
                    first = self._hb_suspect[j]
                    if np.isnan(first):
                        self._hb_suspect[j] = ref
                    elif ref - first >= self.heartbeat_period_s:
                        err = ConnectionLostError(
                            f"{self._name(j)}: heartbeat lost (none for {age:.3f} s, timeout "
                            f"{self.heartbeat_timeout_s:.3f} s)")
                        break
                else:
                    self._hb_suspect[j] = np.nan
        if err is not None:
            self.set_fault(err)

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
                       where: str, monitor_period_s: float = 0.02) -> None:
        """The monitor thread's round: a silent bus, or (without own frames) late drives."""
        now = time.monotonic()
        with self.lock:
            gap = now - self._last_check if self._last_check else 0.0
            self._last_check = now
            if gap > 2 * monitor_period_s + 0.05:
                # This thread was itself starved: the receive thread may be
                # behind as well; give it one timeout to catch up.
                self._grace_until = now + heartbeat_timeout_s
            in_grace = now < self._grace_until
            own_seen, own_rx_at = self.own_frames_seen, self.own_rx_at
            hb, fb = self.hb_time.copy(), self.time.copy()
        if in_grace:
            return
        if own_seen:
            silent = now - own_rx_at
            if silent > heartbeat_timeout_s:
                self.set_fault(ConnectionLostError(
                    f"CAN bus {where} silent: not even the controller's own frames came back for "
                    f"{silent:.3f} s (timeout {heartbeat_timeout_s:.3f} s); bus unplugged or adapter gone?"))
            return
        for j in range(self.n):
            age = now - hb[j]
            if age > heartbeat_timeout_s:
                self.set_fault(ConnectionLostError(
                    f"{self._name(j)}: heartbeat lost (none for {age:.3f} s, timeout "
                    f"{heartbeat_timeout_s:.3f} s) on {where}"
                ))
                return
            if feedback_timeout_s is not None:
                fb_age = now - fb[j]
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
