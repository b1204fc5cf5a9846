"""The object dictionary of an iPOS-like CiA 402 drive, built in code.

Both sides use it: the controller's ``RemoteNode`` (to encode SDO/PDO
values) and the simulated drive's ``LocalNode``. Only the objects this
project touches are present. The controller uses PDO 3 only (RPDO3 target
0x607A, TPDO3 0x6063 + 0x6041, as on TEO for CSP) and switches PDOs 1, 2 and
4 off at start-up; the simulated drives start with them on (a factory set).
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


def _record(name, index, members, count=None):
    rec = odlib.ODRecord(name, index)
    count = _var("Highest sub-index supported", index, 0, odlib.UNSIGNED8, "rw",
                 len(members) if count is None else count)
    rec.add_member(count)
    for i, (mname, dtype, access, default) in enumerate(members, start=1):
        rec.add_member(_var(mname, index, i, dtype, access, default))
    return rec


#: Factory PDO set of the simulated drives (like an iPOS out of the box): PDOs
#: 1, 2 and 4 valid; TPDO4 synchronous (one extra frame per drive per SYNC).
_VALID, _OFF = 0, 0x8000_0000


def _map(index: int, sub: int, bits: int) -> int:
    return index << 16 | sub << 8 | bits


def _pdo_defaults(number: int, node_id: int, factory: bool):
    """(rx cob, rx type, rx map, tx cob, tx type, tx map) of PDO ``number``."""
    rx_cob = cia402.RPDO_BASES[number - 1] + node_id
    tx_cob = cia402.TPDO_BASES[number - 1] + node_id
    if number == cia402.RPDO_NUMBER or not factory:
        return _OFF | rx_cob, 255, [], _OFF | tx_cob, 255, []
    cw, sw = _map(cia402.CONTROLWORD, 0, 16), _map(cia402.STATUSWORD, 0, 16)
    mode, mode_d = _map(cia402.MODES_OF_OPERATION, 0, 8), _map(cia402.MODES_OF_OPERATION_DISPLAY, 0, 8)
    if number == 1:
        return rx_cob, 255, [cw], tx_cob, 255, [sw]
    if number == 2:
        return rx_cob, 255, [cw, mode], tx_cob, 255, [sw, mode_d]
    return (rx_cob, 255, [_map(cia402.TARGET_POSITION, 0, 32)],
            tx_cob, 1, [_map(cia402.POSITION_ACTUAL, 0, 32)])


def build_drive_od(node_id: int, factory_pdos: bool = False) -> odlib.ObjectDictionary:
    """A fresh object dictionary for drive ``node_id``.

    ``factory_pdos`` (the simulated drives): PDOs 1, 2 and 4 come valid, as a
    drive's factory set does, so the controller must switch off what it does
    not use; otherwise (the controller's copy) every PDO starts invalid.
    """
    od = odlib.ObjectDictionary()
    od.node_id = node_id
    U8, U16, U32, I8, I16, I32 = (odlib.UNSIGNED8, odlib.UNSIGNED16, odlib.UNSIGNED32,
                                  odlib.INTEGER8, odlib.INTEGER16, odlib.INTEGER32)
    od.add_object(_var("Device type", cia402.DEVICE_TYPE, 0, U32, "ro", 0x00020192))
    od.add_object(_var("Error register", cia402.ERROR_REGISTER, 0, U8, "ro", 0))
    od.add_object(_var("Producer heartbeat time", cia402.PRODUCER_HEARTBEAT, 0, U16, "rw", 0))
    for number in range(1, 5):
        rx_cob, rx_type, rx_map, tx_cob, tx_type, tx_map = _pdo_defaults(number, node_id, factory_pdos)
        od.add_object(_record(f"Receive PDO {number} communication parameter", 0x1400 + number - 1, [
            ("COB-ID used by RPDO", U32, "rw", rx_cob),
            ("Transmission type", U8, "rw", rx_type),
        ]))
        od.add_object(_record(f"Receive PDO {number} mapping parameter", 0x1600 + number - 1,
                              [(f"Mapped object {i}", U32, "rw", rx_map[i - 1] if i <= len(rx_map) else 0)
                               for i in range(1, 9)], count=len(rx_map)))
        od.add_object(_record(f"Transmit PDO {number} communication parameter", 0x1800 + number - 1, [
            ("COB-ID used by TPDO", U32, "rw", tx_cob),
            ("Transmission type", U8, "rw", tx_type),
            ("Inhibit time", U16, "rw", 0),
            ("Reserved", U8, "rw", 0),
            ("Event timer", U16, "rw", 0),
        ]))
        od.add_object(_record(f"Transmit PDO {number} mapping parameter", 0x1A00 + number - 1,
                              [(f"Mapped object {i}", U32, "rw", tx_map[i - 1] if i <= len(tx_map) else 0)
                               for i in range(1, 9)], count=len(tx_map)))
    consumer = odlib.ODArray("Consumer heartbeat time", cia402.CONSUMER_HEARTBEAT)
    consumer.add_member(_var("Number of entries", cia402.CONSUMER_HEARTBEAT, 0, U8, "ro", 1))
    consumer.add_member(_var("Consumer heartbeat time 1", cia402.CONSUMER_HEARTBEAT, 1, U32, "rw", 0))
    od.add_object(consumer)
    od.add_object(_var("Abort connection option code", cia402.ABORT_CONNECTION_OPTION, 0, I16, "rw",
                       cia402.ABORT_QUICK_STOP))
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
