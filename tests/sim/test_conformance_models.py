"""The newer X-series models and Secondary ID, through the real dynamixel-sdk against the sim.

Oracles are the e-Manual pages (model numbers, initial values, ranges) written out here as
literals, not read from :mod:`drivers.dynamixel.models`.
"""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

from sim import InProcessPort, SimServo, SimulatedChain

OK = sdk.COMM_SUCCESS
TIMEOUT = sdk.COMM_RX_TIMEOUT
DATA_RANGE, ACCESS = 4, 7

# model: (model number, Current Limit initial value or None, Velocity Limit initial value,
#         Position P Gain initial value), from docs/en/dxl/x/<model>.md
E_MANUAL = {
    "XM540-W270": (1120, 2047, 128, 800),
    "XC430-W150": (1070, None, 460, 460),
    "XC330-M288": (1240, 2352, 350, 1100),
    "XH430-W350": (1000, 648, 130, 900),
    "XW540-T260": (1170, 2047, 167, 800),
}


def _port(servos: list[SimServo]) -> InProcessPort:
    port = InProcessPort(SimulatedChain(servos, baudrate=1_000_000))
    assert port.openPort()
    return port


@pytest.mark.parametrize("model", sorted(E_MANUAL))
def test_new_model_pings_and_reads_its_e_manual_defaults(model, ph) -> None:
    number, current_limit, velocity_limit, p_gain = E_MANUAL[model]
    port = _port([SimServo(7, model)])
    assert ph.ping(port, 7) == (number, OK, 0)
    assert ph.read4ByteTxRx(port, 7, 44) == (velocity_limit, OK, 0)
    assert ph.read2ByteTxRx(port, 7, 84) == (p_gain, OK, 0)
    if current_limit is None:  # no current sensing: Goal Current (102) is no item
        assert ph.write2ByteTxRx(port, 7, 102, 10) == (OK, ACCESS)
        assert ph.write1ByteTxRx(port, 7, 11, 5) == (OK, DATA_RANGE)  # no mode 5
    else:
        assert ph.read2ByteTxRx(port, 7, 38) == (current_limit, OK, 0)
        assert ph.write2ByteTxRx(port, 7, 38, current_limit + 1) == (OK, DATA_RANGE)
        assert ph.write1ByteTxRx(port, 7, 11, 5) == (OK, 0)


@pytest.mark.parametrize("model", sorted(E_MANUAL))
def test_new_model_moves_to_a_goal_written_by_sync_write(model, ph) -> None:
    port = _port([SimServo(3, model)])
    assert ph.write1ByteTxRx(port, 3, 64, 1) == (OK, 0)
    group = sdk.GroupSyncWrite(port, ph, 116, 4)
    group.addParam(3, list((2448).to_bytes(4, "little")))
    assert group.txPacket() == OK
    port.chain.clock.advance(3.0)
    position, result, _ = ph.read4ByteTxRx(port, 3, 132)
    assert result == OK
    assert abs(position - 2448) <= 3


def test_xw540_has_no_led_and_xm540_has_external_ports(ph) -> None:
    port = _port([SimServo(1, "XW540-T260"), SimServo(2, "XM540-W270")])
    assert ph.write1ByteTxRx(port, 1, 65, 1) == (OK, ACCESS)
    assert ph.read1ByteTxRx(port, 2, 56) == (3, OK, 0)  # External Port Mode 1 initial 3


# ----------------------------------------------------------------------- Secondary ID
@pytest.fixture
def pair(ph):
    """ID 2 primary, ID 3 its shadow (Secondary ID 2, reverse drive mode), as on a WX250s."""
    port = _port([SimServo(2, "XM430-W350"), SimServo(3, "XM430-W350", initial_position=2048)])
    assert ph.write1ByteTxRx(port, 3, 12, 2) == (OK, 0)
    assert ph.write1ByteTxRx(port, 3, 10, 1) == (OK, 0)
    return port


def test_shadow_executes_torque_and_sync_write_addressed_to_the_primary(pair, ph) -> None:
    assert ph.write1ByteTxRx(pair, 2, 64, 1) == (OK, 0)  # one status: the primary's
    assert ph.read1ByteTxRx(pair, 3, 64) == (1, OK, 0)
    group = sdk.GroupSyncWrite(pair, ph, 116, 4)
    group.addParam(2, list((2548).to_bytes(4, "little")))
    assert group.txPacket() == OK
    pair.chain.clock.advance(2.0)
    primary = pair.chain.servo(2)
    shadow = pair.chain.servo(3)
    # both report the goal in their register frame; the reversed shadow's shaft mirrors it
    assert abs(ph.read4ByteTxRx(pair, 2, 132)[0] - 2548) <= 3
    assert abs(ph.read4ByteTxRx(pair, 3, 132)[0] - 2548) <= 3
    assert primary.motor.position == pytest.approx(-shadow.motor.position, abs=0.01)


def test_shadow_answers_only_for_itself_in_a_sync_read(pair, ph) -> None:
    group = sdk.GroupSyncRead(pair, ph, 7, 1)  # the ID register
    for sid in (2, 3):
        group.addParam(sid)
    assert group.txRxPacket() == OK
    assert (group.getData(2, 7, 1), group.getData(3, 7, 1)) == (2, 3)
    only_primary = sdk.GroupSyncRead(pair, ph, 7, 1)
    only_primary.addParam(2)
    assert only_primary.txRxPacket() == OK  # no second status collides with the first
    assert pair.chain.stats.collisions == 0


def test_shadow_ignores_eeprom_writes_addressed_to_the_primary(pair, ph) -> None:
    group = sdk.GroupSyncWrite(pair, ph, 9, 1)  # Return Delay Time (EEPROM)
    group.addParam(2, [0])
    assert group.txPacket() == OK
    assert ph.read1ByteTxRx(pair, 2, 9) == (0, OK, 0)
    assert ph.read1ByteTxRx(pair, 3, 9) == (250, OK, 0)
