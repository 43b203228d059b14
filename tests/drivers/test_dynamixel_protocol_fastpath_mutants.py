"""The Dynamixel fast-path codec (SYNC WRITE template, one-frame Fast Sync Read replies),
pinned where mutation testing found it loose (tools/mutation.py, module ``protocol``).

Oracles: the full codec (:func:`build_instruction`, checked against the unmodified
dynamixel-sdk in ``test_dynamixel_protocol*.py``), byte values worked out by hand from the
Protocol 2.0 layout (little-endian ADDR and LEN), and the segments a frame was built from.
"""

from __future__ import annotations

import pytest

from drivers.dynamixel.protocol import (
    BROADCAST_ID,
    Instruction,
    SyncWriteTemplate,
    build_fast_frame,
    build_instruction,
    crc16,
    fast_frame_in_order,
    find_fast_frame,
    sync_write_params,
)


def test_sync_write_params_are_little_endian_and_refuse_a_wrong_block() -> None:
    # address 0x0123 (291), 2 bytes: 23 01 02 00, then ID and block per servo
    assert sync_write_params(0x0123, 2, {7: b"\x0a\x0b"}) == bytes.fromhex("23 01 02 00 07 0a 0b")
    with pytest.raises(ValueError, match="expected 4") as info:
        sync_write_params(116, 4, {1: bytes(4), 3: bytes(2)})
    assert str(info.value) == "sync write to ID 3: 2 bytes, expected 4"


def test_a_template_field_at_an_offset_is_the_codecs_packet() -> None:
    # blocks of 4 bytes, the changing field is the 2 bytes at offset 2 of each
    fixed = {1: bytes([1, 2, 0, 0]), 2: bytes([3, 4, 0, 0])}
    template = SyncWriteTemplate(0x0123, 4, fixed, 2)
    fields = [b"\x10\x20", b"\x30\x40"]
    want = build_instruction(
        BROADCAST_ID,
        Instruction.SYNC_WRITE,
        sync_write_params(0x0123, 4, {1: bytes([1, 2, 0x10, 0x20]), 2: bytes([3, 4, 0x30, 0x40])}),
    )
    assert template.packet(fields) == want
    with pytest.raises(ValueError, match="fields for") as info:
        template.packet([b"\x00\x00"] * 3)
    assert str(info.value) == "3 fields for 2 servos"


def _with_crc(frame: bytearray) -> bytes:
    crc = crc16(frame[:-2])
    frame[-2:] = bytes((crc & 0xFF, crc >> 8))
    return bytes(frame)


def test_a_fast_frame_with_a_wrong_header_byte_is_not_taken_even_with_a_good_crc() -> None:
    frame = bytearray(build_fast_frame([(0, 1, b"\x01\x02"), (0, 2, b"\x03\x04")]))
    assert fast_frame_in_order(bytes(frame), [1, 2], 2) is not None
    frame[4] = 0xFD  # not the broadcast ID; the CRC made good again
    assert fast_frame_in_order(_with_crc(frame), [1, 2], 2) is None


def test_a_fast_frame_longer_than_255_bytes_is_read() -> None:
    # 5 servos of 60 bytes: LEN = 1 + 5 × 64 = 321 = 0x0141, its high byte 1
    segments = [(0, sid, bytes(range(sid, sid + 60))) for sid in range(1, 6)]
    frame = build_fast_frame(segments)
    assert frame[5:7] == b"\x41\x01"
    assert fast_frame_in_order(frame, [1, 2, 3, 4, 5], 60) == [(0, d) for _, _, d in segments]
    assert find_fast_frame(b"\x00" + frame) == (1, frame)


def test_find_fast_frame_skips_a_header_it_cannot_take() -> None:
    frame = build_fast_frame([(0, 1, b"\x01\x02")])
    bad_length = bytes.fromhex("ff ff fd 00 fe 02 00 55")  # LEN 2 < 3
    not_status = bytes.fromhex("ff ff fd 00 fe 05 00 02")  # instruction 0x02, not 0x55
    assert find_fast_frame(bad_length + frame) == (1, frame)
    assert find_fast_frame(not_status + bad_length + frame) == (1, frame)


def test_find_fast_frame_waits_for_a_header_cut_short() -> None:
    frame = build_fast_frame([(0, 1, b"\x01\x02")])
    for cut in range(5, 8):
        assert find_fast_frame(frame[:cut]) is None


def test_a_template_whose_fixed_bytes_need_stuffing_is_the_codecs_packet() -> None:
    # the fixed bytes FF FF FD of each block need stuffing in every packet
    fixed = {1: bytes([0xFF, 0xFF, 0xFD, 0, 0, 0]), 2: bytes([0xFF, 0xFF, 0xFD, 0, 0, 0])}
    template = SyncWriteTemplate(116, 6, fixed, 4)
    want = build_instruction(
        BROADCAST_ID,
        Instruction.SYNC_WRITE,
        sync_write_params(
            116, 6, {1: bytes([0xFF, 0xFF, 0xFD, 0, 5, 6]), 2: bytes([0xFF, 0xFF, 0xFD, 0, 7, 8])}
        ),
    )
    assert template.packet([b"\x05\x06", b"\x07\x08"]) == want


def test_a_template_longer_than_255_bytes_is_the_codecs_packet() -> None:
    # 60 servos of 4 bytes: LEN = INST + 4 + 60 × 5 + CRC = 1 + 304 + 2 = 307 = 0x0133
    blocks = {sid: bytes(4) for sid in range(1, 61)}
    template = SyncWriteTemplate(116, 4, blocks, 0)
    fields = [(sid * 1000).to_bytes(4, "little") for sid in blocks]
    packet = template.packet(fields)
    assert packet[5:7] == b"\x33\x01"
    want = build_instruction(
        BROADCAST_ID,
        Instruction.SYNC_WRITE,
        sync_write_params(116, 4, dict(zip(blocks, fields, strict=True))),
    )
    assert packet == want
