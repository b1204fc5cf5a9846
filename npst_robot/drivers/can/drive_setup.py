"""The CiA 402 setup of one drive over SDO, as ``CanArm.connect()`` does it for each of TEO's drives:
producer heartbeat, the master-heartbeat watch (the drive stops by itself without it), every PDO but
RPDO3 and TPDO3 off, the interpolation period, CSP mode (checked in 0x6061), the software limits read
back, RPDO3 = target position and TPDO3 = position actual + statusword, both on every SYNC, and the
target set to the measured position.
"""

from __future__ import annotations

from functools import partial
from typing import Any, Callable

from canopen.sdo.exceptions import SdoError

from npst_robot.drivers.can import cia402
from npst_robot.drivers.errors import ConnectionFailedError, DriveFaultError


def configure_drive(node, name: str, *, heartbeat_ms: int, abort_code: int, consumer_heartbeat: int,
                    period_ms: int, on_tpdo: Callable[..., Any]) -> tuple[Any, int, int]:
    """Configure ``node`` (a canopen RemoteNode, pre-operational) for cyclic synchronous position.

    ``consumer_heartbeat`` is 0x1016's entry (the master's node id << 16 | its timeout in ms);
    ``on_tpdo(position_var, statusword_var, message)`` gets every TPDO3. Returns (the RPDO3 target
    variable, the lower and upper software limits in counts). An SDO that fails is a
    :class:`ConnectionFailedError` naming the drive; a drive that does not take CSP a
    :class:`DriveFaultError`.
    """
    sdo = node.sdo
    try:
        sdo[cia402.PRODUCER_HEARTBEAT].raw = heartbeat_ms
        sdo[cia402.ABORT_CONNECTION_OPTION].raw = abort_code
        sdo[cia402.CONSUMER_HEARTBEAT][1].raw = consumer_heartbeat
        # PDO hygiene: every PDO but RPDO3/TPDO3 off (a factory set may have them on).
        for n in range(1, 5):
            if n != cia402.RPDO_NUMBER:
                sdo[0x1400 + n - 1][1].raw = cia402.PDO_NOT_VALID | (cia402.RPDO_BASES[n - 1] + node.id)
            if n != cia402.TPDO_NUMBER:
                sdo[0x1800 + n - 1][1].raw = cia402.PDO_NOT_VALID | (cia402.TPDO_BASES[n - 1] + node.id)
        sdo[cia402.INTERPOLATION_TIME_PERIOD][1].raw = period_ms
        sdo[cia402.INTERPOLATION_TIME_PERIOD][2].raw = -3
        sdo[cia402.MODES_OF_OPERATION].raw = cia402.MODE_CSP
        mode = sdo[cia402.MODES_OF_OPERATION_DISPLAY].raw
        if mode != cia402.MODE_CSP:
            raise DriveFaultError(f"{name} reports mode {mode}, not CSP ({cia402.MODE_CSP})")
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
        tpdo.add_callback(partial(on_tpdo, pos_var, sw_var))
        var.raw = sdo[cia402.POSITION_ACTUAL_INTERNAL].raw
    except SdoError as err:
        raise ConnectionFailedError(f"{name}: SDO setup failed: {err}") from err
    return var, int(lo_c), int(hi_c)


__all__ = ["configure_drive"]
