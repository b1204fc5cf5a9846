"""A simulated arm's drives: one :class:`~npst_robot.drivers.can.simdrive.SimulatedDrive` per configured
joint on its own ``canopen.Network`` (a controller needs a separate Network on the same channel), with the
true joint positions in radians. ``CanArm(..., simulate_drives=True)`` and the tests start it on
python-can's ``virtual`` bus.
"""

from __future__ import annotations

import threading
import time

import canopen
import numpy as np

from npst_robot.drivers.base import ArmConfig
from npst_robot.drivers.can.cia402 import State
from npst_robot.drivers.can.convert import counts_per_deg, deg_to_counts
from npst_robot.drivers.can.simdrive import SimulatedDrive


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
        self._watch_stop = threading.Event()
        self._watch: threading.Thread | None = None

    #: How often the drives' heartbeat consumers are checked (s).
    CONSUMER_CHECK_S = 0.01

    def start(self) -> "SimulatedArmDrives":
        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = 0.05  # receive-thread poll: quick shutdown
        self.network.connect(interface=self.interface, channel=self.channel, bitrate=self.bitrate,
                             receive_own_messages=False)
        for drive in self.drives:
            drive.attach(self.network)
        for drive in self.drives:
            drive.boot()
        self._watch_stop.clear()
        self._watch = threading.Thread(target=self._watch_consumers, name="npst-simdrive-consumer", daemon=True)
        self._watch.start()
        return self

    def _watch_consumers(self) -> None:
        # A real drive checks its consumer on its own processor; these share
        # the controller's process. After this thread was itself starved
        # (the whole process paused), the master gets one consumer time
        # afresh instead of a false timeout.
        last = time.monotonic()
        while not self._watch_stop.wait(self.CONSUMER_CHECK_S):
            now = time.monotonic()
            stalled = now - last > 2 * self.CONSUMER_CHECK_S + 0.05
            last = now
            for drive in self.drives:
                if stalled:
                    with drive._lock:
                        if drive._master_seen_at is not None:
                            drive._master_seen_at = max(drive._master_seen_at, now)
                else:
                    drive.check_consumer(now)

    def stop(self) -> None:
        self._watch_stop.set()
        if self._watch is not None:
            self._watch.join(timeout=1.0)
            self._watch = None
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


__all__ = ["SimulatedArmDrives"]
