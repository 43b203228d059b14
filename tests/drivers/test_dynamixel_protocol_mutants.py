"""PacketParser's byte accounting and byte stuffing, pinned where mutation testing found
them loose (tools/mutation.py). Oracles are counted by hand from the bytes fed."""

from __future__ import annotations

from drivers.dynamixel.protocol import (
    InstructionPacket,
    PacketParser,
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
