"""The YARP backend's options: the robot TOML's ``[yarp]`` table, then keyword overrides.

Importing this module does not import YARP.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

from npst_robot.drivers.settings import setting


@dataclass(frozen=True)
class YarpOptions:
    """Options of :class:`~npst_robot.drivers.yarp.arm.YarpArm`.

    remote: the board's port prefix (``/teo/rightArm``; ``/teoSim/rightArm`` in simulation).
    local: this client's port prefix (``/npst/rightArm``).
    paint_port: input port of the painting screen (:meth:`YarpArm.publish_cell`).
    stale_encoder_timeout_s: the bound on detecting a lost board. A state
        stream (``<remote>/state:o``) older than half of it, by its arrival or
        its envelope timestamps, is stale; a port check of at most the other
        half then tells a lost board (ports gone or silent) from a late one;
        default (``None``): three control periods.
    connect_timeout_s: how long ``connect()`` waits for the name server and first data.
    check_joint_names: compare the board's axis names with the config.
    """

    remote: str = field(default="/teo/rightArm", metadata=setting(
        "--remote", "remote control board port (default from the robot config: /teo/rightArm)"))
    local: str = "/npst/rightArm"
    paint_port: str = "/paintSquaresOnScreen/voxelOccupancyDetection/state:i"
    stale_encoder_timeout_s: float | None = None
    connect_timeout_s: float = 3.0
    check_joint_names: bool = False

    #: Fields the robot TOML's ``[yarp]`` table may set.
    FROM_TABLE = ("remote", "local", "paint_port", "stale_encoder_timeout_s")

    @classmethod
    def resolve(cls, table: dict | None = None, **overrides) -> "YarpOptions":
        """Defaults, then the ``[yarp]`` table, then ``overrides`` that are set
        (``None`` or empty leaves the table's value)."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise TypeError(f"unknown yarp backend option(s) {', '.join(unknown)}; valid: {', '.join(sorted(known))}")
        values = {k: v for k, v in (table or {}).items() if k in cls.FROM_TABLE}
        values.update({k: v for k, v in overrides.items() if v is not None and v != ""})
        opts = cls(**values)
        stale = opts.stale_encoder_timeout_s
        if stale is not None:
            stale = float(stale)
            if not stale > 0:
                raise ValueError(f"[yarp] stale_encoder_timeout_s must be a positive number of seconds, got {stale!r}")
        return replace(opts, stale_encoder_timeout_s=stale, connect_timeout_s=float(opts.connect_timeout_s))
