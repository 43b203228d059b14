"""How the simulated chain dispatches packets, edges found by mutation testing
(``tools/mutation.py sim_instructions``): CRC-error replies, the instruction count,
broadcast-ping slots, unknown instructions.

Oracles: the unmodified dynamixel-sdk parses every status; the broadcast-ping slot model of
``/work/shared/reference/dynamixel.md`` (every ID replies in turn) worked out by hand for
1 Mbaud (10 µs a byte) and the factory Return Delay Time (250 × 2 µs). Virtual time only.
"""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

from drivers.dynamixel.protocol import StatusErrorCode as StatusError
from sim import SimServo, SimulatedChain
from tests.sim.test_dynamixel_instructions_mutants import OK, exchange, send_only

BYTE_S = 10e-6  # 1 Mbaud, 10 bits a byte
RDT_S = 500e-6  # factory Return Delay Time


@pytest.fixture
def chain() -> SimulatedChain:
    servos = [SimServo(1, "XM430-W350"), SimServo(2, "XM430-W350"), SimServo(3, "XL430-W250")]
    return SimulatedChain(servos, baudrate=1_000_000)


def _corrupt_ping(sid: int) -> bytes:
    """A PING to ``sid`` whose CRC bytes are zero (a CRC mismatch)."""
    return bytes([0xFF, 0xFF, 0xFD, 0x00, sid, 0x03, 0x00, 0x01, 0x00, 0x00])


@pytest.mark.parametrize("sid", [2, 3])
def test_a_corrupted_packet_is_answered_by_the_servo_it_names_only(port, ph, chain, sid) -> None:
    port.clearPort()
    port.writePort(_corrupt_ping(sid))
    port.setPacketTimeout(11)
    status, result = ph.rxPacket(port, False)
    assert result == OK
    assert (status[sdk.PKT_ID], status[sdk.PKT_ERROR]) == (sid, StatusError.CRC)
    chain.clock.advance(0.01)
    assert port.getBytesAvailable() == 0  # nobody else answered


def test_a_corrupted_ping_is_answered_at_status_return_level_0(port, ph) -> None:
    # level 0 answers PING only, and a corrupted PING is still a PING
    assert ph.write1ByteTxRx(port, 2, 68, 0) == (OK, 0)
    port.clearPort()
    port.writePort(_corrupt_ping(2))
    port.setPacketTimeout(11)
    status, result = ph.rxPacket(port, False)
    assert result == OK
    assert (status[sdk.PKT_ID], status[sdk.PKT_ERROR]) == (2, StatusError.CRC)


def test_a_corrupted_packet_to_an_absent_id_gets_no_answer(port, chain) -> None:
    port.clearPort()
    port.writePort(_corrupt_ping(9))
    chain.clock.advance(0.01)
    assert port.getBytesAvailable() == 0
    assert chain.stats.crc_errors == 1


def test_every_instruction_packet_is_counted(port, ph, chain) -> None:
    for sid in (1, 2, 3, 9):
        ph.ping(port, sid)
    assert chain.stats.instructions == 4


def test_broadcast_ping_replies_come_in_id_slots(port, ph, chain) -> None:
    # the PING (10 bytes) ends at 100 µs; ID k's status (14 bytes) is due k slots of
    # 14 bytes + RDT later, then waits its own RDT: its first byte is on the host at
    # 100 µs + k (140 + 500) µs + 500 µs + 10 µs
    t0 = chain.clock.now()
    send_only(port, sdk.BROADCAST_ID, 0x01, [])
    chain.clock.advance(0.0002)  # past the PING's end: the replies are scheduled
    assert chain.pending == 3 * 14
    for k in (1, 2, 3):
        first = chain.arrival_time(14 * (k - 1) + 1)
        expected = 10 * BYTE_S + k * (14 * BYTE_S + RDT_S) + RDT_S + BYTE_S
        assert first - t0 == pytest.approx(expected, abs=1e-9), k
    for k in (1, 2, 3):
        status, result = ph.rxPacket(port, False)
        assert result == OK
        assert (status[sdk.PKT_ID], status[sdk.PKT_ERROR]) == (k, 0)


def test_an_unknown_instruction_is_an_instruction_error_without_data(port, ph) -> None:
    status, result, error = exchange(port, ph, 1, 0x07, [])  # 0x07 is no instruction
    assert (result, error) == (OK, StatusError.INSTRUCTION)
    length = status[sdk.PKT_LENGTH_L] | status[sdk.PKT_LENGTH_H] << 8
    assert length == 4  # instruction, error, CRC: no parameters
