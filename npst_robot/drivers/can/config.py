"""The CAN backend's settings: defaults here, then the robot TOML's ``[can]``
table, then keyword overrides (``make_arm("can", config, channel="vcan0")``).

    settings = CanConfig.resolve(arm_config.extra["can"], source="teo_right_arm.toml", sync="per_command")

Every value is checked; an error names the file and the field. Importing
this module imports nothing from python-can or canopen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from npst_robot.drivers.settings import setting

SYNC_MODES = ("producer", "per_command")

#: What a drive does when the master's heartbeat stops (CiA 402 object 0x6007,
#: abort connection option code): name -> code.
ABORT_CONNECTION = {"fault": 1, "disable_voltage": 2, "quick_stop": 3}

#: The only python-can interface whose drives can be simulated in this process.
SIMULATED_INTERFACE = "virtual"

#: ``feedback_lost_syncs`` with the SYNC producer: real drives (a TPDO within
#: about a millisecond of each SYNC, on their own processors) / drives simulated
#: in this process, whose answers wait for this process's threads and, on a
#: loaded machine, can be late by several periods.
LOST_SYNCS = 2
LOST_SYNCS_SIMULATED = 10

#: Fields the robot TOML's ``[can]`` table may set (the others are per-call options).
TABLE_FIELDS = ("interface", "channel", "bitrate", "heartbeat_period_s", "heartbeat_timeout_s",
                "sdo_timeout_s", "feedback_timeout_s", "feedback_lost_syncs", "master_node_id",
                "consumer_timeout_s", "abort_connection")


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
    feedback_timeout_s: longest wait for a drive's TPDO after a SYNC we sent
        and waited on (connect, ``per_command``), and the silence tolerated
        where the bus does not loop our own frames back.
    feedback_lost_syncs: with the SYNC producer, a drive that left this many
        of our SYNCs unanswered (each after a full period) is lost: with the
        default 2, at most 3 control periods after its last TPDO (10 with
        ``simulate_drives``, see :data:`LOST_SYNCS_SIMULATED`).
    master_node_id: the node id of the controller's own heartbeat (0x700 + id,
        produced every ``heartbeat_period_s``), which each drive consumes.
    consumer_timeout_s: each drive's heartbeat consumer time (0x1016) for the
        master's heartbeat (default: three heartbeat periods).
    abort_connection: what a drive does when that heartbeat stops (0x6007):
        ``quick_stop`` (default), ``disable_voltage`` or ``fault``.
    state_timeout_s: how long a CiA 402 transition may take.
    monitor_bus: open a bus monitor on the same bus to count frames and load.
    simulate_drives: start simulated CiA 402 drives for every joint on the
        same channel in this process (``interface="virtual"`` only): the real
        stack end to end without hardware.
    bus_options: extra keyword arguments for ``can.Bus``.
    """

    interface: str = field(default="socketcan", metadata=setting(
        "--can-interface", "python-can interface, e.g. socketcan (default from the robot config)"))
    channel: str = field(default="can2", metadata=setting(
        "--can-channel", "channel, e.g. can2 (default from the robot config)"))
    bitrate: int = 1_000_000
    sync: str = "producer"
    heartbeat_period_s: float = 0.1
    heartbeat_timeout_s: float | None = None
    sdo_timeout_s: float = 0.5
    feedback_timeout_s: float = 0.25
    feedback_lost_syncs: int | None = None
    master_node_id: int = 127
    consumer_timeout_s: float | None = None
    abort_connection: str = "quick_stop"
    state_timeout_s: float = 1.0
    monitor_bus: bool = False
    simulate_drives: bool = field(default=False, metadata=setting(
        "--simulate-drives", "start simulated CiA 402 drives on the virtual bus in this process, to rehearse "
        "the real CAN stack without hardware (needs --can-interface virtual)", exclusive=True))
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
        consumer = 3 * self.heartbeat_period_s if self.consumer_timeout_s is None else self.consumer_timeout_s
        self._set("consumer_timeout_s", _positive(where, "consumer_timeout_s", consumer, float))
        if self.consumer_timeout_s <= self.heartbeat_period_s:
            raise ValueError(f"{where} consumer_timeout_s {self.consumer_timeout_s} must be longer than "
                             f"heartbeat_period_s {self.heartbeat_period_s} (the drives would stop at once)")
        if round(self.consumer_timeout_s * 1000) > 0xFFFF or round(self.heartbeat_period_s * 1000) > 0xFFFF:
            raise ValueError(f"{where} heartbeat times must fit 0x1016/0x1017 (at most 65.535 s)")
        lost = self.feedback_lost_syncs
        if lost is None:
            lost = LOST_SYNCS_SIMULATED if self.simulate_drives else LOST_SYNCS
        self._set("feedback_lost_syncs", _whole(where, "feedback_lost_syncs", lost, 1, 100))
        self._set("master_node_id", _whole(where, "master_node_id", self.master_node_id, 1, 127))
        if self.abort_connection not in ABORT_CONNECTION:
            raise ValueError(f"{where} abort_connection must be one of {', '.join(ABORT_CONNECTION)}, "
                             f"got {self.abort_connection!r}")
        if self.simulate_drives and self.interface != SIMULATED_INTERFACE:
            raise ValueError(f"simulated drives run only on the {SIMULATED_INTERFACE!r} CAN interface, not "
                             f"{self.interface!r} (use --can-interface {SIMULATED_INTERFACE} with --simulate-drives)")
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


def check_nodes(node_ids, joint_names, master_node_id: int, source: str = "<config>") -> None:
    """Every joint on its own CANopen node 1..127, none on the master's heartbeat id."""
    seen: dict[int, str] = {}
    for nid, name in zip(node_ids, joint_names):
        if isinstance(nid, bool) or not isinstance(nid, int) or not 1 <= nid <= 127:
            raise ValueError(f"{source}: joint {name}: can_id must be a CANopen node id 1..127, got {nid!r}")
        if nid in seen:
            raise ValueError(f"{source}: joints {seen[nid]} and {name} are both on can_id {nid}")
        if nid == master_node_id:
            raise ValueError(f"{source}: joint {name}: can_id {nid} is the master's heartbeat node id "
                             f"([can] master_node_id); pick another")
        seen[nid] = name


def _whole(where: str, name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{where} {name} must be a whole number {lo}..{hi}, got {value!r}")
    return value


def _positive(where: str, name: str, value, kind):
    try:
        number = kind(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where} {name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not (number > 0 and math.isfinite(number)):
        raise ValueError(f"{where} {name} must be a positive number, got {value!r}")
    return number
