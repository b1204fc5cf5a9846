"""The object dictionary of an iPOS-like CiA 402 drive, built in code.

Both sides use it: the controller's ``RemoteNode`` (to encode SDO/PDO
values) and the simulated drive's ``LocalNode``. Only the objects this
project touches are present; PDO 3 (RPDO 0x1402/0x1602, TPDO 0x1802/0x1A02)
is the only PDO pair, as on TEO for CSP.
"""

from __future__ import annotations

from canopen import objectdictionary as odlib

from npst_robot.drivers.can import cia402


def _var(name, index, subindex, data_type, access="rw", default=0):
    v = odlib.ODVariable(name, index, subindex)
    v.data_type = data_type
    v.access_type = access
    v.default = default
    return v


def _record(name, index, members):
    rec = odlib.ODRecord(name, index)
    count = _var("Highest sub-index supported", index, 0, odlib.UNSIGNED8, "ro", len(members))
    rec.add_member(count)
    for i, (mname, dtype, access, default) in enumerate(members, start=1):
        rec.add_member(_var(mname, index, i, dtype, access, default))
    return rec


def build_drive_od(node_id: int) -> odlib.ObjectDictionary:
    """A fresh object dictionary for drive ``node_id`` (defaults: PDOs disabled)."""
    od = odlib.ObjectDictionary()
    od.node_id = node_id
    U8, U16, U32, I8, I32 = (odlib.UNSIGNED8, odlib.UNSIGNED16, odlib.UNSIGNED32,
                             odlib.INTEGER8, odlib.INTEGER32)
    od.add_object(_var("Device type", cia402.DEVICE_TYPE, 0, U32, "ro", 0x00020192))
    od.add_object(_var("Error register", cia402.ERROR_REGISTER, 0, U8, "ro", 0))
    od.add_object(_var("Producer heartbeat time", cia402.PRODUCER_HEARTBEAT, 0, U16, "rw", 0))
    pdo_off = 0x8000_0000  # bit 31: PDO not valid
    n = cia402.RPDO_NUMBER - 1
    od.add_object(_record("Receive PDO 3 communication parameter", 0x1400 + n, [
        ("COB-ID used by RPDO", U32, "rw", pdo_off | (cia402.RPDO3_BASE + node_id)),
        ("Transmission type", U8, "rw", 255),
    ]))
    od.add_object(_record("Receive PDO 3 mapping parameter", 0x1600 + n,
                          [(f"Mapped object {i}", U32, "rw", 0) for i in range(1, 9)]))
    n = cia402.TPDO_NUMBER - 1
    od.add_object(_record("Transmit PDO 3 communication parameter", 0x1800 + n, [
        ("COB-ID used by TPDO", U32, "rw", pdo_off | (cia402.TPDO3_BASE + node_id)),
        ("Transmission type", U8, "rw", 255),
        ("Inhibit time", U16, "rw", 0),
        ("Reserved", U8, "rw", 0),
        ("Event timer", U16, "rw", 0),
    ]))
    od.add_object(_record("Transmit PDO 3 mapping parameter", 0x1A00 + n,
                          [(f"Mapped object {i}", U32, "rw", 0) for i in range(1, 9)]))
    od.add_object(_var("Error code", cia402.ERROR_CODE, 0, U16, "ro", 0))
    od.add_object(_var("Controlword", cia402.CONTROLWORD, 0, U16, "rw", 0))
    od.add_object(_var("Statusword", cia402.STATUSWORD, 0, U16, "ro", 0))
    od.add_object(_var("Modes of operation", cia402.MODES_OF_OPERATION, 0, I8, "rw", 0))
    od.add_object(_var("Modes of operation display", cia402.MODES_OF_OPERATION_DISPLAY, 0, I8, "ro", 0))
    od.add_object(_var("Position actual internal value", cia402.POSITION_ACTUAL_INTERNAL, 0, I32, "ro", 0))
    od.add_object(_var("Position actual value", cia402.POSITION_ACTUAL, 0, I32, "ro", 0))
    od.add_object(_var("Target position", cia402.TARGET_POSITION, 0, I32, "rw", 0))
    od.add_object(_record("Software position limit", cia402.SOFTWARE_POSITION_LIMIT, [
        ("Min position limit", I32, "rw", -(2**31)),
        ("Max position limit", I32, "rw", 2**31 - 1),
    ]))
    od.add_object(_record("Interpolation time period", cia402.INTERPOLATION_TIME_PERIOD, [
        ("Interpolation time period value", U8, "rw", 1),
        ("Interpolation time index", I8, "rw", -3),
    ]))
    return od
