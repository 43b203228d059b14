"""More edges of the simulated servo's instruction handling found by mutation testing
(``tools/mutation.py sim_instructions``), after those of
``test_dynamixel_instructions_mutants.py`` (whose SDK helpers this file uses; the same
three-servo chain).

Oracles as there: the unmodified dynamixel-sdk builds every packet and parses every status;
the rules are those of ``/work/shared/reference/dynamixel.md``. Virtual time only.
"""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

from drivers.dynamixel.protocol import StatusErrorCode as StatusError
from sim import SimServo, SimulatedChain
from tests.sim.test_dynamixel_instructions_mutants import (
    INDIRECT_ADDRESS_29,
    LED,
    OK,
    TIMEOUT,
    exchange,
    send_only,
    status_params,
)


@pytest.fixture
def chain() -> SimulatedChain:
    servos = [SimServo(1, "XM430-W350"), SimServo(2, "XM430-W350"), SimServo(3, "XL430-W250")]
    return SimulatedChain(servos, baudrate=1_000_000)


# ----------------------------------------------------------------------------- more edges
def test_a_servo_switched_to_protocol_1_no_longer_hears_protocol_2(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 3, 13, 1) == (OK, 0)  # Protocol Type (13) = 1.0
    assert ph.ping(port, 3)[1] == TIMEOUT
    found, result = ph.broadcastPing(port)
    assert result == OK
    assert sorted(found) == [1, 2]


def test_every_corrupted_packet_is_counted(port, chain) -> None:
    # a PING to ID 1 whose CRC bytes are zero: each gets a CRC Error status (11 bytes)
    corrupt = bytes([0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x00, 0x00])
    port.clearPort()
    for _ in range(3):
        port.writePort(corrupt)
        chain.clock.advance(0.01)
    assert chain.stats.crc_errors == 3
    assert port.getBytesAvailable() == 3 * 11


def test_reg_write_above_address_255(port, ph) -> None:
    assert ph.regWriteTxRx(port, 1, INDIRECT_ADDRESS_29, 2, [600 & 0xFF, 600 >> 8]) == (OK, 0)
    assert exchange(port, ph, 1, 0x05, [])[1:] == (OK, 0)  # ACTION
    assert ph.read2ByteTxRx(port, 1, INDIRECT_ADDRESS_29) == (600, OK, 0)
    assert ph.read1ByteTxRx(port, 1, INDIRECT_ADDRESS_29 - 256) == (0, OK, 0)


def test_a_sync_write_of_257_bytes_is_not_read_as_1_byte_parts(port) -> None:
    # one part for the absent ID 9; read with a length of 257 & 0xFF = 1, its data would
    # hold a part [1, 1] for servo 1 (LED = 1)
    send_only(port, sdk.BROADCAST_ID, 0x83, [LED, 0, 1, 1, 9, *([1] * 257)])
    ph = sdk.PacketHandler(2.0)
    assert ph.read1ByteTxRx(port, 1, LED) == (0, OK, 0)


def test_a_bulk_read_part_of_300_bytes_is_read_whole(port, ph) -> None:
    br = sdk.GroupBulkRead(port, ph)
    assert br.addParam(2, 168, 300)
    assert br.txRxPacket() == OK
    assert br.getData(2, 168, 2) == 224
    assert br.getData(2, 466, 2) == 0  # the last two of the 300 bytes


@pytest.mark.parametrize(("address", "length"), [(662, 1), (661, 2), (0, 1000)])
def test_a_failed_sync_read_part_carries_the_asked_number_of_zero_bytes(
    port, ph, address, length
) -> None:
    port.clearPort()
    assert ph.syncReadTx(port, address, length, [1, 2], 2, False) == OK
    for sid in (1, 2):
        status, result = ph.rxPacket(port, False)
        assert result == OK
        assert (status[sdk.PKT_ID], status[sdk.PKT_ERROR]) == (sid, StatusError.ACCESS)
        assert status_params(status) == [0] * length
