"""CiA 402 constants checked against the profile's own tables (not against the
constants themselves: the simulated drives import the same module)."""

from __future__ import annotations

import itertools

import pytest

from npst_robot.drivers.can import cia402
from npst_robot.drivers.can.cia402 import State, is_fault, state_of

# CiA 402 (IEC 61800-7-201) statusword state table: bits 6, 5, 3, 2, 1, 0
# (switch on disabled, quick stop, fault, operation enabled, switched on,
# ready to switch on); None = "don't care".
STATE_TABLE = {
    State.NOT_READY_TO_SWITCH_ON: (0, None, 0, 0, 0, 0),
    State.SWITCH_ON_DISABLED: (1, None, 0, 0, 0, 0),
    State.READY_TO_SWITCH_ON: (0, 1, 0, 0, 0, 1),
    State.SWITCHED_ON: (0, 1, 0, 0, 1, 1),
    State.OPERATION_ENABLED: (0, 1, 0, 1, 1, 1),
    State.QUICK_STOP_ACTIVE: (0, 0, 0, 1, 1, 1),
    State.FAULT_REACTION_ACTIVE: (0, None, 1, 1, 1, 1),
    State.FAULT: (0, None, 1, 0, 0, 0),
}
BITS = (6, 5, 3, 2, 1, 0)
OTHER_BITS = (4, 7, 8, 9, 10, 11, 12, 13, 14, 15)  # voltage enabled, warning, ..., never part of the state


def _words(pattern):
    """Every statusword that matches ``pattern`` in its state bits (don't-cares both ways)."""
    choices = [(0, 1) if v is None else (v,) for v in pattern]
    for combo in itertools.product(*choices):
        yield sum(bit << pos for bit, pos in zip(combo, BITS))


@pytest.mark.parametrize("state", list(State))
def test_statusword_decoding_follows_the_state_table(state):
    noise = sum(1 << b for b in OTHER_BITS)
    for word in _words(STATE_TABLE[state]):
        assert state_of(word) == state, hex(word)
        assert state_of(word | noise) == state, hex(word | noise)
    # The state's own value (what the simulated drives report) is in the table too.
    assert state_of(state.value) == state


def test_every_state_bit_pattern_decodes_to_at_most_one_state():
    for combo in itertools.product((0, 1), repeat=len(BITS)):
        word = sum(bit << pos for bit, pos in zip(combo, BITS))
        matching = [s for s, pat in STATE_TABLE.items()
                    if all(p is None or p == b for p, b in zip(pat, combo))]
        assert len(matching) <= 1
        assert state_of(word) == (matching[0] if matching else None), hex(word)


def test_statusword_bits():
    assert cia402.SW_FAULT == 0x0008          # bit 3
    assert cia402.SW_VOLTAGE_ENABLED == 0x0010  # bit 4
    assert cia402.SW_WARNING == 0x0080        # bit 7
    assert cia402.SW_REMOTE == 0x0200         # bit 9
    assert cia402.SW_TARGET_REACHED == 0x0400  # bit 10
    assert is_fault(0x0008) and is_fault(0x0218) and not is_fault(0x0637) and not is_fault(0x0040)


# CiA 402 controlword commands: bits 7, 3, 2, 1, 0 (fault reset, enable
# operation, quick stop, enable voltage, switch on); x = don't care.
@pytest.mark.parametrize("name,bits", [
    ("CW_SHUTDOWN", "0x110"),
    ("CW_SWITCH_ON", "00111"),
    ("CW_DISABLE_VOLTAGE", "0xx0x"),
    ("CW_QUICK_STOP", "0x01x"),
    ("CW_DISABLE_OPERATION", "00111"),
    ("CW_ENABLE_OPERATION", "01111"),
])
def test_controlword_commands_follow_the_command_table(name, bits):
    word = getattr(cia402, name)
    for bit, want in zip((7, 3, 2, 1, 0), bits):
        if want != "x":
            assert (word >> bit) & 1 == int(want), f"{name} = 0x{word:04X}: bit {bit} should be {want}"
    assert word & 0xFF70 == 0  # nothing beyond the command bits


def test_fault_reset_is_bit_7_alone():
    assert cia402.CW_FAULT_RESET == 0x0080


def test_objects_and_codes():
    assert (cia402.CONTROLWORD, cia402.STATUSWORD) == (0x6040, 0x6041)
    assert (cia402.MODES_OF_OPERATION, cia402.MODES_OF_OPERATION_DISPLAY) == (0x6060, 0x6061)
    assert (cia402.POSITION_ACTUAL_INTERNAL, cia402.POSITION_ACTUAL, cia402.TARGET_POSITION) == (0x6063, 0x6064, 0x607A)
    assert (cia402.SOFTWARE_POSITION_LIMIT, cia402.INTERPOLATION_TIME_PERIOD) == (0x607D, 0x60C2)
    assert (cia402.ERROR_CODE, cia402.ABORT_CONNECTION_OPTION) == (0x603F, 0x6007)
    assert (cia402.DEVICE_TYPE, cia402.ERROR_REGISTER) == (0x1000, 0x1001)
    assert (cia402.CONSUMER_HEARTBEAT, cia402.PRODUCER_HEARTBEAT) == (0x1016, 0x1017)
    assert cia402.MODE_CSP == 8
    # 0x6007: 1 fault signal, 2 disable voltage, 3 quick stop
    assert (cia402.ABORT_NO_ACTION, cia402.ABORT_FAULT, cia402.ABORT_DISABLE_VOLTAGE,
            cia402.ABORT_QUICK_STOP) == (0, 1, 2, 3)
    # CiA 301 predefined connection set
    assert cia402.RPDO_BASES == (0x200, 0x300, 0x400, 0x500)
    assert cia402.TPDO_BASES == (0x180, 0x280, 0x380, 0x480)
    assert (cia402.RPDO_NUMBER, cia402.TPDO_NUMBER) == (3, 3)
    assert (cia402.RPDO3_BASE, cia402.TPDO3_BASE) == (0x400, 0x380)
    assert (cia402.SYNC_COB_ID, cia402.EMCY_BASE, cia402.HEARTBEAT_BASE) == (0x080, 0x080, 0x700)
    assert cia402.PDO_NOT_VALID == 1 << 31
    assert cia402.NMT_OPERATIONAL == 0x05 and cia402.EMCY_HEARTBEAT_ERROR == 0x8130
