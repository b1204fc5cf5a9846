"""Count CAN frames and estimate bus load from a listener on the same bus.

:class:`BusMonitor` opens its own python-can bus on the arm's channel (a
virtual bus, or a second socket on a SocketCAN interface), so it sees the
controller's and the drives' frames alike. Frame lengths follow CAN 2.0A
(11-bit ids): 47 bits of overhead + 8 per data byte, plus worst-case bit
stuffing ``floor((34 + 8 n - 1) / 4)`` unless ``stuffing="none"``.
"""

from __future__ import annotations

import threading
import time
from collections import Counter

import can

SYNC_COB_ID = 0x080


def frame_bits(dlc: int, stuffing: str = "worst", extended: bool = False) -> int:
    """Bits on the wire for one data frame with ``dlc`` bytes."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"CAN 2.0 frames carry 0..8 bytes, not {dlc}")
    overhead, stuffed_region = (67, 54) if extended else (47, 34)
    bits = overhead + 8 * dlc
    if stuffing == "worst":
        bits += (stuffed_region + 8 * dlc - 1) // 4
    elif stuffing != "none":
        raise ValueError("stuffing must be 'worst' or 'none'")
    return bits


class _Counter(can.Listener):
    def __init__(self, monitor: "BusMonitor"):
        self._monitor = monitor

    def on_message_received(self, msg: can.Message) -> None:
        self._monitor._count(msg)


_WALL_CLOCK_WINDOW_S = 60.0  # a timestamp this close to time.time() is taken as wall-clock


class BusMonitor:
    """Counts frames per COB-ID, per SYNC cycle, and bits per second."""

    def __init__(self, *, interface: str, channel: str, bitrate: int = 1_000_000,
                 stuffing: str = "worst", **bus_options):
        self.interface, self.channel, self.bitrate = interface, channel, int(bitrate)
        self.stuffing = stuffing
        self._bus_options = bus_options
        self._lock = threading.Lock()
        self._bus = None
        self._notifier = None
        self.reset()

    def start(self) -> "BusMonitor":
        self._bus = can.Bus(interface=self.interface, channel=self.channel, bitrate=self.bitrate,
                            **self._bus_options)
        self._notifier = can.Notifier(self._bus, [_Counter(self)], timeout=0.05)
        self.reset()
        return self

    def stop(self) -> None:
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None

    def __enter__(self) -> "BusMonitor":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def reset(self) -> None:
        """Start counting afresh.

        Frames stamped before the reset are not counted even when the receive
        thread sees them later (a SYNC sent just before can still be queued).
        This uses the frame's timestamp, and only where it is wall-clock time
        (virtual and SocketCAN buses); hardware clocks of other adapters are
        left alone.
        """
        with self._lock:
            self._since = time.time()
            self.frames = 0
            self.bits = 0
            self.syncs = 0
            self.by_cob_id: Counter = Counter()
            self._t0 = time.monotonic()
            self._t_last = self._t0

    def _count(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            return
        with self._lock:
            ts = msg.timestamp
            if ts and ts < self._since and self._since - ts < _WALL_CLOCK_WINDOW_S:
                return
            self.frames += 1
            self.bits += frame_bits(0 if msg.is_remote_frame else msg.dlc, self.stuffing, msg.is_extended_id)
            self.by_cob_id[msg.arbitration_id] += 1
            if msg.arbitration_id == SYNC_COB_ID:
                self.syncs += 1
            self._t_last = time.monotonic()

    def frames_per_cycle(self) -> float:
        """Frames seen per SYNC (heartbeats and EMCYs included)."""
        with self._lock:
            return self.frames / self.syncs if self.syncs else float("nan")

    def bits_per_cycle(self) -> float:
        with self._lock:
            return self.bits / self.syncs if self.syncs else float("nan")

    def bus_load(self, bitrate: int | None = None, cycle_s: float | None = None) -> float:
        """Fraction of ``bitrate`` used.

        With ``cycle_s`` (the SYNC period) the load is bits per cycle divided
        by the bits one cycle can carry, which is right for accelerated runs;
        without it, bits over the wall-clock time since :meth:`reset`.
        """
        rate = float(bitrate or self.bitrate)
        with self._lock:
            if cycle_s is not None:
                return (self.bits / self.syncs) / (rate * cycle_s) if self.syncs else float("nan")
            elapsed = max(time.monotonic() - self._t0, 1e-9)
            return self.bits / elapsed / rate
