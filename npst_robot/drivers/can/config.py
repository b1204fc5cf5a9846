"""The CAN backend's settings: defaults here, then the robot TOML's ``[can]``
table, then keyword overrides (``make_arm("can", config, channel="vcan0")``).

    settings = CanConfig.resolve(arm_config.extra["can"], source="teo_right_arm.toml", sync="per_command")

Every value is checked; an error names the file and the field. Importing
this module imports nothing from python-can or canopen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

SYNC_MODES = ("producer", "per_command")

#: Fields the robot TOML's ``[can]`` table may set (the others are per-call options).
TABLE_FIELDS = ("interface", "channel", "bitrate", "heartbeat_period_s", "heartbeat_timeout_s",
                "sdo_timeout_s", "feedback_timeout_s")


@dataclass(frozen=True)
class CanConfig:
    """How :class:`~npst_robot.drivers.can.arm.CanArm` talks to the drives.

    interface, channel, bitrate: the python-can bus (``socketcan``, ``can2``,
        1 Mbit/s on TEO; ``interface="virtual"`` for tests).
    sync: ``"producer"`` (canopen's SYNC producer at the control period) or
        ``"per_command"`` (one SYNC after each command: an accelerated clock).
    heartbeat_period_s, heartbeat_timeout_s: drive heartbeat produced /
        tolerated (default timeout: three periods).
    sdo_timeout_s: SDO response timeout.
    feedback_timeout_s: longest silence of a drive's TPDO.
    state_timeout_s: how long a CiA 402 transition may take.
    monitor_bus: open a bus monitor on the same bus to count frames and load.
    bus_options: extra keyword arguments for ``can.Bus``.
    """

    interface: str = "socketcan"
    channel: str = "can2"
    bitrate: int = 1_000_000
    sync: str = "producer"
    heartbeat_period_s: float = 0.1
    heartbeat_timeout_s: float | None = None
    sdo_timeout_s: float = 0.5
    feedback_timeout_s: float = 0.25
    state_timeout_s: float = 1.0
    monitor_bus: bool = False
    bus_options: dict = field(default_factory=dict)
    source: str = field(default="<options>", compare=False)

    def __post_init__(self):
        where = f"{self.source}: [can]"
        for name in ("interface", "channel"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValueError(f"{where} {name} must be a non-empty string, got {getattr(self, name)!r}")
        if self.sync not in SYNC_MODES:
            raise ValueError(f"unknown sync mode {self.sync!r}; valid: {', '.join(SYNC_MODES)}")
        self._set("bitrate", _positive(where, "bitrate", self.bitrate, int))
        for name in ("heartbeat_period_s", "sdo_timeout_s", "feedback_timeout_s", "state_timeout_s"):
            self._set(name, _positive(where, name, getattr(self, name), float))
        timeout = 3 * self.heartbeat_period_s if self.heartbeat_timeout_s is None else self.heartbeat_timeout_s
        self._set("heartbeat_timeout_s", _positive(where, "heartbeat_timeout_s", timeout, float))
        self._set("bus_options", dict(self.bus_options or {}))

    def _set(self, name: str, value) -> None:
        object.__setattr__(self, name, value)

    @classmethod
    def resolve(cls, table: dict | None = None, source: str = "<config>", **overrides) -> "CanConfig":
        """Defaults, then ``table`` (the ``[can]`` table of ``source``), then
        the ``overrides`` that are set (``None`` leaves the table's value)."""
        known = {f.name for f in fields(cls)} - {"source"}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise TypeError(f"unknown can backend option(s) {', '.join(unknown)}; valid: {', '.join(sorted(known))}")
        table = dict(table or {})
        stray = sorted(set(table) - set(TABLE_FIELDS))
        if stray:
            raise ValueError(f"{source}: [can] has unknown field(s) {', '.join(stray)}; "
                             f"valid: {', '.join(TABLE_FIELDS)}")
        values = {**table, **{k: v for k, v in overrides.items() if v is not None}}
        return cls(**values, source=source)


def _positive(where: str, name: str, value, kind):
    try:
        number = kind(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where} {name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not (number > 0 and math.isfinite(number)):
        raise ValueError(f"{where} {name} must be a positive number, got {value!r}")
    return number
