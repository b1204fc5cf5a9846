"""CiA 402 drive profile: objects, controlword commands, statusword states."""

from __future__ import annotations

import enum

# Objects
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
CONSUMER_HEARTBEAT = 0x1016
PRODUCER_HEARTBEAT = 0x1017
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
POSITION_ACTUAL_INTERNAL = 0x6063
POSITION_ACTUAL = 0x6064
TARGET_POSITION = 0x607A
SOFTWARE_POSITION_LIMIT = 0x607D
INTERPOLATION_TIME_PERIOD = 0x60C2
ABORT_CONNECTION_OPTION = 0x6007

# Abort connection option codes (0x6007)
ABORT_NO_ACTION = 0
ABORT_FAULT = 1
ABORT_DISABLE_VOLTAGE = 2
ABORT_QUICK_STOP = 3

MODE_CSP = 8

# PDO numbers and COB-ID bases used on TEO (RPDO3 targets, TPDO3 feedback)
RPDO_NUMBER = 3
TPDO_NUMBER = 3
RPDO_BASES = (0x200, 0x300, 0x400, 0x500)
TPDO_BASES = (0x180, 0x280, 0x380, 0x480)
RPDO3_BASE = RPDO_BASES[2]
TPDO3_BASE = TPDO_BASES[2]
PDO_NOT_VALID = 0x8000_0000
SYNC_COB_ID = 0x080
EMCY_BASE = 0x080
HEARTBEAT_BASE = 0x700
NMT_OPERATIONAL = 0x05
EMCY_HEARTBEAT_ERROR = 0x8130  # life guard error or heartbeat error (CiA 301)

# Controlword commands
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_DISABLE_VOLTAGE = 0x0000
CW_QUICK_STOP = 0x0002
CW_DISABLE_OPERATION = 0x0007
CW_ENABLE_OPERATION = 0x000F
CW_FAULT_RESET = 0x0080

# Statusword bits
SW_FAULT = 1 << 3
SW_VOLTAGE_ENABLED = 1 << 4
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10


class State(enum.Enum):
    NOT_READY_TO_SWITCH_ON = 0x0000
    SWITCH_ON_DISABLED = 0x0040
    READY_TO_SWITCH_ON = 0x0021
    SWITCHED_ON = 0x0023
    OPERATION_ENABLED = 0x0027
    QUICK_STOP_ACTIVE = 0x0007
    FAULT_REACTION_ACTIVE = 0x000F
    FAULT = 0x0008


# (mask, value) pairs that decode a statusword, per CiA 402.
_DECODE = (
    (0x4F, 0x00, State.NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, State.SWITCH_ON_DISABLED),
    (0x6F, 0x21, State.READY_TO_SWITCH_ON),
    (0x6F, 0x23, State.SWITCHED_ON),
    (0x6F, 0x27, State.OPERATION_ENABLED),
    (0x6F, 0x07, State.QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, State.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, State.FAULT),
)


def state_of(statusword: int) -> State | None:
    """The CiA 402 state a statusword reports (None if it matches none)."""
    for mask, value, state in _DECODE:
        if statusword & mask == value:
            return state
    return None


def is_fault(statusword: int) -> bool:
    return bool(statusword & SW_FAULT)
