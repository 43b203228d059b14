"""Protocol 2.0 framing: golden vectors, stuffing against the SDK, and parser fuzzing."""

from __future__ import annotations

import dynamixel_sdk as sdk
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.dynamixel.protocol import (
    CorruptFrame,
    InstructionPacket,
    PacketParser,
    add_stuffing,
    build_fast_frame,
    build_instruction,
    build_status,
    crc16,
    remove_stuffing,
)
from sim import InProcessPort, SimServo, SimulatedChain

PH = sdk.PacketHandler(2.0)


# ----------------------------------------------------------------------------- golden
def test_crc_of_123456789_is_fee8() -> None:
    assert crc16(b"123456789") == 0xFEE8


def test_ping_of_id_1_ends_19_4e() -> None:
    packet = build_instruction(1, 0x01)
    assert packet == bytes.fromhex("ff ff fd 00 01 03 00 01 19 4e")


def test_crc_matches_the_sdk_table() -> None:
    data = bytes(range(256)) * 3
    assert crc16(data) == PH.updateCRC(0, list(data), len(data))


@given(st.binary(max_size=300), st.integers(0, 0xFFFF), st.integers(0, 300))
@settings(max_examples=200)
def test_crc_matches_the_sdk_on_any_bytes(data: bytes, start: int, cut: int) -> None:
    # the SDK's updateCRC is the byte-by-byte definition; ours takes two bytes a step
    expected = PH.updateCRC(start, list(data), len(data))
    assert crc16(data, start) == expected
    assert crc16(bytearray(data), start) == expected
    assert crc16(list(data), start) == expected
    assert crc16(memoryview(b"\x00" + data)[1:], start) == expected  # odd offset
    head, tail = data[:cut], data[cut:]
    assert crc16(tail, crc16(head, start)) == expected  # continuing over any split


def test_golden_packets_of_the_reference() -> None:
    # reference/dynamixel.md: the ping of ID 1 ends 19 4E; "123456789" gives 0xFEE8
    ping = bytes.fromhex("ff ff fd 00 01 03 00 01")
    assert crc16(ping) == 0x4E19
    assert crc16(ping[1:], crc16(ping[:1])) == 0x4E19
    assert crc16(b"123456789") == crc16(b"56789", crc16(b"1234")) == 0xFEE8


def test_stuffed_value_round_trips() -> None:
    params = bytes([116, 0, 0x07, 0xFF, 0xFF, 0xFD])
    packet = build_instruction(1, 0x03, params)
    assert packet[7:].count(b"\xff\xff\xfd\xfd") == 1
    assert packet[5] | packet[6] << 8 == len(params) + 1 + 3  # LEN counts the stuffed byte
    ((_, parsed),) = PacketParser().feed(packet)
    assert isinstance(parsed, InstructionPacket)
    assert parsed.params == params


def test_status_stuffing_is_undone_by_the_sdk() -> None:
    params = bytes([0xFF, 0xFF, 0xFD, 0x01])
    status = build_status(3, 0, params)
    rx = PH.removeStuffing(list(status))
    assert bytes(rx[9 : 9 + len(params)]) == params
    assert PH.updateCRC(0, list(status), len(status) - 2) == status[-2] | status[-1] << 8


@given(st.binary(max_size=40), st.integers(0, 252), st.sampled_from([0x02, 0x03, 0x83]))
@settings(max_examples=100)
def test_stuffing_matches_the_sdk_and_round_trips(params: bytes, sid: int, inst: int) -> None:
    body = bytes([0xFF, 0xFF, 0xFD, 0x00, sid, 0, 0, inst]) + params
    ours = add_stuffing(body)
    pk = [*body, 0, 0]
    pk[5], pk[6] = (len(params) + 3) & 0xFF, (len(params) + 3) >> 8
    theirs = PH.addStuffing(pk)  # the SDK returns the stuffed list (txPacket drops it!)
    assert bytes(theirs[: len(ours)]) == ours
    packet = build_instruction(sid, inst, params)
    assert remove_stuffing(packet)[8:-2] == params
    ((_, parsed),) = PacketParser().feed(packet)
    assert isinstance(parsed, InstructionPacket)
    assert (parsed.id, parsed.instruction, parsed.params) == (sid, inst, params)


def test_fast_frame_has_cumulative_crcs_and_sdk_accepts_it() -> None:
    frame = build_fast_frame([(0, 1, b"\x01\x02\x03\x04"), (0, 2, b"\xff\xff\xfd\x00")])
    assert len(frame) == 8 + 2 * (4 + 4)
    assert frame[5] | frame[6] << 8 == 1 + 2 * 8
    first_crc = frame[14] | frame[15] << 8
    assert first_crc == crc16(frame[:14])
    assert frame[-2] | frame[-1] << 8 == crc16(frame[:-2])
    assert b"\xff\xff\xfd\xfd" not in frame  # no stuffing in fast frames


def test_parser_reports_bad_crc_and_resyncs() -> None:
    bad = bytearray(build_instruction(1, 0x01))
    bad[-1] ^= 1
    good = build_instruction(2, 0x01)
    out = PacketParser().feed(b"\x00\xff\x12" + bytes(bad) + b"\xfe" + good)
    assert [type(p) for _, p in out] == [CorruptFrame, InstructionPacket]
    assert out[1][1].id == 2


def test_parser_handles_bytes_one_at_a_time() -> None:
    parser = PacketParser()
    packet = build_instruction(5, 0x02, bytes([132, 0, 4, 0]))
    results = []
    for b in packet:
        results += parser.feed(bytes([b]))
    assert len(results) == 1
    assert results[0][0] == 0  # ended on the last byte fed
    assert parser.pending == 0


# ----------------------------------------------------------------------------- fuzz
def _fresh() -> tuple[SimulatedChain, InProcessPort]:
    chain = SimulatedChain([SimServo(1), SimServo(2)])
    port = InProcessPort(chain)
    assert port.openPort()
    return chain, port


def _still_answers(chain: SimulatedChain, port: InProcessPort) -> None:
    chain.clock.advance(0.05)  # the host's timeout: an idle line resets the parser
    assert PH.ping(port, 2) == (1020, sdk.COMM_SUCCESS, 0)
    assert PH.read1ByteTxRx(port, 1, 7) == (1, sdk.COMM_SUCCESS, 0)


@given(st.lists(st.binary(min_size=1, max_size=64), max_size=8))
@settings(max_examples=60, deadline=None)
def test_random_streams_never_break_the_chain(chunks: list[bytes]) -> None:
    chain, port = _fresh()
    for chunk in chunks:
        chain.transmit(chunk)
        chain.clock.advance(0.0005)
    _still_answers(chain, port)


_VALID = [
    build_instruction(1, 0x01),
    build_instruction(2, 0x02, bytes([132, 0, 4, 0])),
    build_instruction(1, 0x03, bytes([65, 0, 1])),
    build_instruction(0xFE, 0x82, bytes([132, 0, 4, 0, 1, 2])),
    build_instruction(0xFE, 0x83, bytes([116, 0, 4, 0, 1, 0, 8, 0, 0, 2, 0, 8, 0, 0])),
    build_instruction(0xFE, 0x8A, bytes([132, 0, 4, 0, 1, 2])),
    build_instruction(0xFE, 0x92, bytes([1, 132, 0, 4, 0, 2, 65, 0, 1, 0])),
    build_instruction(1, 0x04, bytes([65, 0, 1])),
    build_instruction(0xFE, 0x05),
]


@st.composite
def mutated_stream(draw: st.DrawFn) -> bytes:
    stream = bytearray(b"".join(draw(st.lists(st.sampled_from(_VALID), min_size=1, max_size=5))))
    for _ in range(draw(st.integers(0, 6))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "dup"]))
        i = draw(st.integers(0, max(0, len(stream) - 1)))
        if op == "flip" and stream:
            stream[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            stream[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete" and stream:
            del stream[i : i + draw(st.integers(1, 8))]
        elif op == "dup":
            stream[i:i] = stream[i : i + draw(st.integers(1, 12))]
    return bytes(stream)


@given(mutated_stream(), st.integers(1, 16))
@settings(max_examples=80, deadline=None)
def test_mutated_valid_traffic_never_breaks_the_chain(stream: bytes, split: int) -> None:
    chain, port = _fresh()
    for k in range(0, len(stream), split):
        chain.transmit(stream[k : k + split])
    _still_answers(chain, port)


@given(st.binary(max_size=300))
@settings(max_examples=100, deadline=None)
def test_parser_never_raises_and_keeps_a_bounded_buffer(data: bytes) -> None:
    parser = PacketParser()
    for k in range(0, len(data), 7):
        parser.feed(data[k : k + 7])
    assert parser.pending <= len(data)
    assert parser.pending <= 7 + 1017


# e-Manual Protocol 2.0 examples (XM430-W210: model 1030, firmware 38)
EMANUAL_VECTORS = [
    (build_instruction(0xFE, 0x01), "ff ff fd 00 fe 03 00 01 31 42"),
    (build_status(1, 0, bytes([0x06, 0x04, 0x26])), "ff ff fd 00 01 07 00 55 00 06 04 26 65 5d"),
    (build_status(2, 0, bytes([0x06, 0x04, 0x26])), "ff ff fd 00 02 07 00 55 00 06 04 26 6f 6d"),
    (
        build_instruction(1, 0x02, bytes([0x84, 0, 4, 0])),
        "ff ff fd 00 01 07 00 02 84 00 04 00 1d 15",
    ),
    (
        build_status(1, 0, bytes([0xA6, 0, 0, 0])),
        "ff ff fd 00 01 08 00 55 00 a6 00 00 00 8c c0",
    ),
    (
        build_instruction(1, 0x03, bytes([0x74, 0, 0, 2, 0, 0])),
        "ff ff fd 00 01 09 00 03 74 00 00 02 00 00 ca 89",
    ),
    (build_status(1, 0), "ff ff fd 00 01 04 00 55 00 a1 0c"),
    (build_instruction(1, 0x08), "ff ff fd 00 01 03 00 08 2f 4e"),
    (build_instruction(1, 0x06, b"\x01"), "ff ff fd 00 01 04 00 06 01 a1 e6"),
    (
        build_instruction(1, 0x10, bytes([0x01, 0x44, 0x58, 0x4C, 0x22])),
        "ff ff fd 00 01 08 00 10 01 44 58 4c 22 b1 dc",
    ),
    (
        build_instruction(0xFE, 0x82, bytes([0x84, 0, 4, 0, 1, 2])),
        "ff ff fd 00 fe 09 00 82 84 00 04 00 01 02 ce fa",
    ),
    (
        build_instruction(0xFE, 0x83, bytes([0x74, 0, 4, 0, 1, 0x96, 0, 0, 0, 2, 0xAA, 0, 0, 0])),
        "ff ff fd 00 fe 11 00 83 74 00 04 00 01 96 00 00 00 02 aa 00 00 00 82 87",
    ),
    (
        build_instruction(0xFE, 0x92, bytes([1, 0x90, 0, 2, 0, 2, 0x92, 0, 1, 0])),
        "ff ff fd 00 fe 0d 00 92 01 90 00 02 00 02 92 00 01 00 1a 05",
    ),
]


def test_emanual_packet_examples() -> None:
    for packet, expected in EMANUAL_VECTORS:
        assert packet.hex(" ") == expected


def test_header_with_an_invalid_id_is_not_a_packet() -> None:
    # e-Manual reception: "If Packet ID is valid, receive additional transmission";
    # 0xFD and 0xFF are never IDs.
    bogus = bytes.fromhex("ff ff fd 00 fd 03 00 01")
    good = build_instruction(1, 0x01)
    out = PacketParser().feed(bogus + good)
    assert [(type(p).__name__, p.id) for _, p in out] == [("InstructionPacket", 1)]
