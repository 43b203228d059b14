"""PacketParser's byte accounting and byte stuffing, pinned where mutation testing found
them loose (tools/mutation.py). Oracles: byte counts done by hand from the bytes fed, the
e-Manual's examples and rules, and the unmodified dynamixel-sdk."""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

from drivers.dynamixel import protocol
from drivers.dynamixel.protocol import (
    STATUS,
    CorruptFrame,
    InstructionPacket,
    PacketParser,
    build_fast_frame,
    build_instruction,
    build_status,
    remove_stuffing,
)

PING = build_instruction(1, 0x01)


def test_garbage_before_a_packet_is_counted_as_discarded() -> None:
    parser = PacketParser()
    ((end, packet),) = parser.feed(b"\x00\x11\x22" + PING)
    assert isinstance(packet, InstructionPacket)
    assert end == 3 + len(PING) - 1
    assert (parser.discarded, parser.pending) == (3, 0)


def test_a_trailing_ff_is_kept_and_reset_discards_what_is_pending() -> None:
    parser = PacketParser()
    assert parser.feed(b"\x05\x06\xff") == []
    assert (parser.discarded, parser.pending) == (2, 1)  # FF could start a header
    assert parser.feed(b"\xff") == []
    assert (parser.discarded, parser.pending) == (2, 2)
    parser.reset()
    assert (parser.discarded, parser.pending) == (4, 0)


def test_a_header_split_across_feeds_completes_the_packet() -> None:
    parser = PacketParser()
    assert parser.feed(b"\x01\x02" + PING[:3]) == []
    assert (parser.discarded, parser.pending) == (2, 3)
    ((end, packet),) = parser.feed(PING[3:])
    assert end == len(PING) - 4
    assert isinstance(packet, InstructionPacket)
    assert parser.discarded == 2


def test_stuffed_data_is_not_a_header() -> None:
    # FF FF FD FD is stuffed data, and FF FF FD 00 FF cannot be a header (ID 0xFF)
    parser = PacketParser()
    ((_, packet),) = parser.feed(b"\xff\xff\xfd\xfd" + b"\xff\xff\xfd\x00\xff" + PING)
    assert isinstance(packet, InstructionPacket)
    assert parser.discarded == 9


def test_stuffing_is_removed_and_the_length_fixed() -> None:
    params = bytes([0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x01, 0xFF, 0xFF, 0xFD])
    packet = build_instruction(3, 0x03, params)
    assert len(packet) == 10 + len(params) + 2  # two FD inserted
    clean = remove_stuffing(packet)
    assert clean[8:-2] == params
    length = clean[5] | clean[6] << 8
    assert length == 1 + len(params) + 2  # instruction, params, CRC
    assert clean[-2:] == packet[-2:]  # the CRC is the stuffed packet's
    ((_, parsed),) = PacketParser().feed(packet)
    assert isinstance(parsed, InstructionPacket)
    assert (parsed.id, parsed.instruction, parsed.params) == (3, 0x03, params)


def test_the_e_manual_ping_packets_byte_for_byte() -> None:
    # ROBOTIS e-Manual, Protocol 2.0, Ping example: instruction to ID 1 and the status of
    # an XM430 (model 1030 = 0x0406, firmware 0x26)
    assert build_instruction(1, 0x01).hex(" ") == "ff ff fd 00 01 03 00 01 19 4e"
    assert build_status(1, 0, [0x06, 0x04, 0x26]).hex(" ") == (
        "ff ff fd 00 01 07 00 55 00 06 04 26 65 5d"
    )


# ---------------------------------------------------------------------------------------
# Oracles below: the unmodified dynamixel-sdk (its CRC table, addStuffing, removeStuffing,
# its 1024-byte packet buffers), the e-Manual's rules, and byte counts done by hand.

PH = sdk.PacketHandler(2.0)


def _sdk_packet(sid: int, inst: int, params: bytes, *, status_error: int | None = None) -> bytes:
    """The packet the SDK itself would put on the wire: its addStuffing, then its CRC."""
    body = [] if status_error is None else [status_error]
    body += list(params)
    length = len(body) + 3
    pk = [0xFF, 0xFF, 0xFD, 0x00, sid, length & 0xFF, length >> 8, inst, *body, 0, 0]
    pk = PH.addStuffing(pk)
    n = 7 + (pk[5] | pk[6] << 8)
    crc = PH.updateCRC(0, pk, n - 2)
    pk[n - 2], pk[n - 1] = crc & 0xFF, crc >> 8
    return bytes(pk[:n])


def _raw(sid: int, inst: int, data: bytes, crc: bytes | None = None) -> bytes:
    """A packet exactly as given (no stuffing), LEN = len(data) + 3, CRC from the SDK."""
    length = len(data) + 3
    head = bytes((0xFF, 0xFF, 0xFD, 0x00, sid, length & 0xFF, length >> 8, inst)) + data
    if crc is None:
        value = PH.updateCRC(0, list(head), len(head))
        crc = bytes((value & 0xFF, value >> 8))
    return head + crc


def _sdk_unstuffed(packet: bytes) -> bytes:
    out = PH.removeStuffing(list(packet))
    return bytes(out[: 7 + (out[5] | out[6] << 8)])


def test_the_crc_table_is_the_sdks() -> None:
    # the table is built at import; calling the builder lets a mutant of it run at all
    assert protocol._make_table() == tuple(PH.updateCRC(0, [i], 1) for i in range(256))


@pytest.mark.parametrize(
    "params",
    [
        bytes([0xFF, 0x00, 0xFD, 0x01]),  # only the byte two before is FF: no stuffing
        bytes([0x00, 0xFF, 0xFD, 0x01]),  # only the byte before is FF: no stuffing
        bytes([0xFF, 0xFF, 0xFD, 0x01]),
        bytes([0x10, 0xFD, 0xFD, 0xFF, 0xFF, 0xFD, 0xFD]),
    ],
)
def test_instruction_and_status_stuffing_is_the_sdks(params: bytes) -> None:
    assert build_instruction(7, 0x03, params) == _sdk_packet(7, 0x03, params)
    assert build_status(7, 0x00, params) == _sdk_packet(7, STATUS, params, status_error=0)
    assert build_status(7, 0x84, params) == _sdk_packet(7, STATUS, params, status_error=0x84)


def test_a_status_without_parameters_is_the_e_manual_one() -> None:
    # e-Manual, Protocol 2.0, Write example: the status of ID 1 with no parameters
    assert build_status(1, 0).hex(" ") == "ff ff fd 00 01 04 00 55 00 a1 0c"


def test_an_instruction_byte_ff_starts_a_stuffed_pattern() -> None:
    # the SDK stuffs from the instruction byte on: INST FF + FF FD gets an FD inserted
    packet = build_instruction(1, 0xFF, bytes([0xFF, 0xFD, 0x01]))
    assert packet == _sdk_packet(1, 0xFF, bytes([0xFF, 0xFD, 0x01]))
    assert packet[7:11] == b"\xff\xff\xfd\xfd"
    ((_, parsed),) = PacketParser().feed(packet)
    assert parsed == InstructionPacket(1, 0xFF, bytes([0xFF, 0xFD, 0x01]))


def test_packets_longer_than_255_bytes_carry_the_high_length_byte() -> None:
    # 2 + 6 * 50 = 302 parameter bytes with one FF FF FD in each servo's data
    params = bytes([0x74, 0x00, 0x04, 0x00]) + bytes(
        b for sid in range(1, 51) for b in (sid, 0xFF, 0xFF, 0xFD, 0x00)
    )
    packet = build_instruction(0xFE, 0x83, params)
    assert packet == _sdk_packet(0xFE, 0x83, params)
    assert packet[5] | packet[6] << 8 == len(params) + 3 + 50  # 50 stuffed FD
    assert packet[6] == 0x01
    clean = remove_stuffing(packet)
    assert clean == _sdk_unstuffed(packet)
    assert (clean[5], clean[6], clean[7]) == ((len(params) + 3) & 0xFF, 0x01, 0x83)
    ((end, parsed),) = PacketParser().feed(packet)
    assert end == len(packet) - 1
    assert parsed == InstructionPacket(0xFE, 0x83, params)


@pytest.mark.parametrize(
    "data",
    [
        bytes([0xFF, 0xFF, 0x01, 0xFF, 0xFF, 0xFD, 0xFD]),  # FF FF then not FD: kept
        bytes([0x00, 0xFD, 0xFD, 0x02]),  # FD FD without FF FF before: both kept
        bytes([0xFF, 0xFF, 0x01, 0xFD, 0x02]),  # an FD after FF FF x: kept
        bytes([0xFF, 0x00, 0xFD, 0xFD, 0x03]),  # FD FD after FF 00: both kept
        bytes([0xFF, 0xFF, 0xFD, 0xFD, 0xFF, 0xFF, 0xFD, 0xFD]),  # two stuffed FD: dropped
    ],
)
def test_remove_stuffing_is_the_sdks(data: bytes) -> None:
    packet = _raw(4, 0x03, data)
    assert remove_stuffing(packet) == _sdk_unstuffed(packet)


def test_remove_stuffing_never_takes_a_crc_byte_for_a_stuffed_fd() -> None:
    # Stuffing covers the instruction and the parameters only (e-Manual): data ending in an
    # unstuffed FF FF FD keeps its FD even when the CRC's low byte is FD too. (The SDK's
    # removeStuffing reads one byte past the data here and would drop it.)
    packet = _raw(4, 0x03, bytes([0x10, 0xFF, 0xFF, 0xFD]), crc=b"\xfd\x00")
    assert remove_stuffing(packet) == packet


def test_fast_frame_length_above_255() -> None:
    frame = build_fast_frame([(0, 1, bytes(300))])
    assert frame[5:7] == (1 + 300 + 4).to_bytes(2, "little") == b"\x31\x01"
    assert build_fast_frame([(0, 1, b"\x00")], declared_length=0x0123)[5:7] == b"\x23\x01"


# ----------------------------------------------------------------------- parser corners
def _account(feeds: list[bytes]) -> tuple[list[tuple[int, object]], int, int]:
    parser = PacketParser()
    out: list[tuple[int, object]] = []
    for chunk in feeds:
        out += parser.feed(chunk)
    return out, parser.discarded, parser.pending


@pytest.mark.parametrize(
    ("data", "discarded", "pending"),
    [
        (b"\x05", 1, 0),
        (b"\x01\x02", 2, 0),
        (b"\xff\x01\x02", 3, 0),  # an FF three from the end cannot start a header any more
        (b"\xff\xff\xfd\xfd", 4, 0),  # stuffed data, not a header, nothing to wait for
        (b"\xff\xff\xfd\x00\x01\x00\x00", 7, 0),  # LEN 0: not a packet
        (b"\xff\xff\xfd\x00\xff\x03\x00", 7, 0),  # ID 0xFF: not a packet
        (b"\xff\xff\xfd\x00\x01\x03", 0, 6),  # LEN not complete yet: wait
    ],
)
def test_short_inputs_are_waited_for_or_dropped(data: bytes, discarded: int, pending: int) -> None:
    assert _account([data]) == ([], discarded, pending)


# after b"\x11" + PING the parser has discarded one byte and consumed eleven
_TAILS = [
    (b"\x22\xff\xff\xfd", 2, 3),  # a header cut after FF FF FD
    (b"\x22\xff\xff\xfd\xfd\x33", 7, 0),  # FF FF FD FD and no header after it
    (b"\x22\xff\xff\xfd\x00\x01", 2, 5),  # ID but no LEN yet
    (b"\x22\xff\xff\xfd\x00\x01\x00\x00", 9, 0),  # LEN 0
    (b"\x22\xff\xff\xfd\x00\xfd\x03\x00", 9, 0),  # ID 0xFD
    (b"\x22" + PING[:-1], 2, len(PING) - 1),  # a packet not complete yet
]


@pytest.mark.parametrize(("tail", "discarded", "pending"), _TAILS)
def test_every_byte_outside_a_packet_is_counted_once(
    tail: bytes, discarded: int, pending: int
) -> None:
    out, disc, pend = _account([b"\x11" + PING + tail])
    assert [p for _, p in out] == [InstructionPacket(1, 0x01, b"")]
    assert (disc, pend) == (discarded, pending)
    # and the same bytes fed one at a time are counted the same
    out, disc, pend = _account([bytes([b]) for b in b"\x11" + PING + tail])
    assert len(out) == 1
    assert (disc, pend) == (discarded, pending)


def test_a_rejected_header_does_not_hide_the_packet_after_it() -> None:
    bogus = b"\xff\xff\xfd\x00\x01\x00\x00"  # LEN 0
    out, disc, pend = _account([b"\x11" + bogus + PING + b"\x22"])
    assert [(end, p) for end, p in out] == [(1 + 7 + 10 - 1, InstructionPacket(1, 0x01, b""))]
    assert (disc, pend) == (1 + 7 + 1, 0)


def test_nothing_is_kept_after_a_packet_whose_crc_holds_an_ff() -> None:
    packet = build_instruction(1, 0x03, b"\x64")
    assert packet == _sdk_packet(1, 0x03, b"\x64")
    assert packet[-2:] == b"\xff\xf9"  # the SDK's CRC 0xF9FF, low byte first
    assert _account([packet]) == ([(len(packet) - 1, InstructionPacket(1, 3, b"\x64"))], 0, 0)
    out, disc, pend = _account([packet + b"\x07"])
    assert (len(out), disc, pend) == (1, 1, 0)


def test_a_well_formed_packet_to_id_ff_is_not_a_packet() -> None:
    # e-Manual reception: the ID byte must be a valid ID; 0xFF never is
    assert _account([_raw(0xFF, 0x01, b"")]) == ([], 10, 0)


def test_the_longest_packet_the_sdk_can_hold_is_accepted_and_one_more_is_not() -> None:
    longest = sdk.RXPACKET_MAX_LEN - 7  # LEN of a 1024-byte packet
    data = bytes(range(0x10, 0x80)) * 10  # no FF: nothing to stuff
    ok = _raw(1, 0x03, data[: longest - 3])
    assert len(ok) == sdk.RXPACKET_MAX_LEN
    ((end, parsed),) = PacketParser().feed(ok)
    assert (end, parsed) == (len(ok) - 1, InstructionPacket(1, 0x03, data[: longest - 3]))
    too_long = _raw(1, 0x03, data[: longest - 2])
    assert _account([too_long]) == ([], len(too_long), 0)


def test_a_corrupt_frame_reports_its_id_instruction_and_last_byte() -> None:
    bad = bytearray(build_instruction(3, 0x02, bytes([132, 0, 4, 0])))
    bad[-1] ^= 0x40
    assert _account([bytes(bad)]) == ([(len(bad) - 1, CorruptFrame(3, 0x02))], 0, 0)
    # completed by a one-byte feed: its last byte is index 0 of that feed
    assert _account([bytes(bad[:-1]), bytes(bad[-1:])]) == ([(0, CorruptFrame(3, 0x02))], 0, 0)
    # completed by a later feed, after bytes already pending
    out, _, _ = _account([b"\x00" + bytes(bad[:5]), bytes(bad[5:]) + b"\x01"])
    assert out == [(len(bad) - 6, CorruptFrame(3, 0x02))]
