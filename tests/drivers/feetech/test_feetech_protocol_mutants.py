"""The Feetech codec pinned where mutation testing found it loose (tools/mutation.py,
module ``feetech_protocol``).

Oracles: checksums and byte counts done by hand from the framing rules of
``shared/reference/feetech.md`` (``CHK = ~(ID + LEN + INST + ΣP) & 0xFF``, ``LEN = n + 2``),
and the receive rules of the unmodified ``scservo_sdk`` (``rxPacket``: ID at most 0xFD, ERR
at most 0x7F for a status; its 250-byte buffers).
"""

from __future__ import annotations

import pytest

from drivers.feetech import protocol as p


def _chk(*body: int) -> int:
    return ~sum(body) & 0xFF


# ------------------------------------------------------------------------ building
def test_ids_0_to_254_are_framed_and_others_refused() -> None:
    assert p.ping(0) == bytes((0xFF, 0xFF, 0x00, 0x02, 0x01, _chk(0, 2, 1)))
    assert p.ping(0xFE) == bytes.fromhex("ff ff fe 02 01 fe")
    for bad in (-1, 0xFF):
        with pytest.raises(ValueError, match="servo_id") as info:
            p.ping(bad)
        assert str(info.value) == f"servo_id must be in 0..254, got {bad!r}"


def test_the_longest_instruction_has_248_parameter_bytes() -> None:
    longest = p.build_instruction(1, p.Instruction.WRITE, bytes(248))
    assert (len(longest), longest[3]) == (2 + 1 + 1 + 1 + 248 + 1, 250)
    assert longest[-1] == _chk(1, 250, 3)
    with pytest.raises(ValueError, match="parameter bytes") as info:
        p.build_instruction(1, p.Instruction.WRITE, bytes(249))
    assert str(info.value) == "249 parameter bytes exceed LEN 250"


def test_status_error_bytes_0_to_0x7f_only() -> None:
    assert p.build_status(1, 0x7F) == bytes((0xFF, 0xFF, 1, 2, 0x7F, _chk(1, 2, 0x7F)))
    for bad in (-1, 0x80):
        with pytest.raises(ValueError, match="error") as info:
            p.build_status(1, bad)
        assert str(info.value) == f"error must be in 0..127, got {bad!r}"


def test_instruction_helpers_byte_for_byte() -> None:
    assert p.ofscal(1, 2048) == bytes((0xFF, 0xFF, 1, 4, 0x0B, 0x00, 0x08, _chk(1, 4, 0x0B, 8)))
    assert p.reg_write(2, 0x2A, b"\x00\x08") == bytes(
        (0xFF, 0xFF, 2, 5, 0x04, 0x2A, 0x00, 0x08, _chk(2, 5, 4, 0x2A, 8))
    )
    assert p.action(3) == bytes((0xFF, 0xFF, 3, 2, 0x05, _chk(3, 2, 5)))
    assert p.sync_read(0x38, 2, [1, 2]) == bytes(
        (0xFF, 0xFF, 0xFE, 6, 0x82, 0x38, 2, 1, 2, _chk(0xFE, 6, 0x82, 0x38, 2, 1, 2))
    )
    body = (0xFE, 10, 0x83, 0x2A, 2, 1, 1, 2, 7, 3, 4)
    assert p.sync_write(0x2A, 2, {1: b"\x01\x02", 7: [3, 4]}) == bytes(
        (0xFF, 0xFF, *body, _chk(*body))
    )
    with pytest.raises(ValueError, match="sync write") as info:
        p.sync_write(0x2A, 2, {1: b"\x01\x02", 2: b"\x01\x02\x03"})
    assert str(info.value) == "sync write to ID 2: 3 bytes, expected 2"


def test_sync_write_template_offsets() -> None:
    blocks = {1: b"\x00\x00\x00", 2: b"\x00\x00\x00"}
    last = p.SyncWriteTemplate(0x29, 3, blocks, offset=2)  # the last byte of each block
    assert last.packet([b"\x05", b"\x06"]) == p.sync_write(
        0x29, 3, {1: b"\x00\x00\x05", 2: b"\x00\x00\x06"}
    )
    for bad in (3, -1):
        with pytest.raises(ValueError, match="offset") as info:
            p.SyncWriteTemplate(0x29, 3, blocks, offset=bad)
        assert str(info.value) == f"offset must be in 0..2, got {bad!r}"


def test_sign_magnitude_bounds_and_bits() -> None:
    assert p.to_sign_magnitude(32767, 15) == 32767
    assert p.to_sign_magnitude(-32767, 15) == 0xFFFF
    assert p.to_sign_magnitude(-1, 10) == 0x401
    for bad in (32768, -32768):
        with pytest.raises(ValueError, match="magnitude") as info:
            p.to_sign_magnitude(bad, 15)
        assert str(info.value) == f"|{bad}| does not fit in 15 magnitude bits"
    assert p.from_sign_magnitude(0x8000, 15) == 0
    assert p.from_sign_magnitude(0x1_0005, 15) == 5  # bit 16 is above the sign bit
    assert p.from_sign_magnitude(0x0C05, 10) == -5  # bit 11 is above it too
    assert p.from_sign_magnitude(0x0805, 10) == 5


# ------------------------------------------------------------------------ statuses_in_order
def _status(sid: int, err: int, params: bytes, length: int | None = None) -> bytes:
    n = len(params) + 2 if length is None else length
    return bytes((0xFF, 0xFF, sid, n, err, *params, _chk(sid, n, err, *params)))


def test_statuses_in_order_accept_the_edge_values() -> None:
    data = _status(0xFD, 0x7F, b"\x01\x02") + _status(3, 0, b"\xff\xff")
    assert p.statuses_in_order(data, [0xFD, 3], 2) == [
        p.Frame(0xFD, 0x7F, b"\x01\x02"),
        p.Frame(3, 0, b"\xff\xff"),
    ]


@pytest.mark.parametrize(
    "second",
    [
        b"\x00" + _status(3, 0, b"\x01\x02")[1:],  # first header byte
        b"\xff\x00" + _status(3, 0, b"\x01\x02")[2:],  # second header byte
        _status(3, 0, b"\x01\x02", length=5),  # LEN that is not length + 2
        _status(3, 0x80, b"\x01\x02"),  # ERR with bit 7
        _status(4, 0, b"\x01\x02"),  # a well-formed status of another servo
    ],
)
def test_statuses_in_order_check_every_byte_of_every_frame(second: bytes) -> None:
    data = _status(1, 0, b"\x01\x02") + second
    assert p.statuses_in_order(data, [1, 3], 2) is None


def test_statuses_in_order_read_the_err_byte_of_each_frame_only() -> None:
    # parameters with bit 7 set (0x90 four bytes before the end) are not an ERR byte
    one = _status(1, 0, b"\x90\x91\x92")
    assert p.statuses_in_order(one, [1], 3) == [p.Frame(1, 0, b"\x90\x91\x92")]


def test_statuses_in_order_refuse_an_id_a_status_cannot_have() -> None:
    assert p.statuses_in_order(_status(0xFE, 0, b"\x01\x02"), [0xFE], 2) is None


# ------------------------------------------------------------------------ FrameDecoder
def _run(status: bool, feeds: list[bytes]) -> tuple[list[object], int, int]:
    d = p.FrameDecoder(status=status)
    out: list[object] = []
    for chunk in feeds:
        out += d.feed(chunk)
    return out, d.discarded, d.pending


@pytest.mark.parametrize(
    ("status", "data", "discarded", "pending"),
    [
        (True, b"\x01\x02", 2, 0),
        (True, b"\x01\xff", 1, 1),  # a trailing FF could start a header
        (True, b"\xff\xff\x01\x01\x00", 5, 0),  # LEN 1: not a frame
        (True, b"\xff\xff\x01\x02", 0, 4),  # ERR not here yet: wait
        (False, b"\xff\xff\x01\x02", 0, 4),
        (True, b"\xff\xff\x01\xfb\x00", 5, 0),  # LEN 251: more than the SDK's buffer
        (False, b"\xff\xff\xff\x01\x01\x00", 6, 0),  # ID 0xFF, then FF FF 01 01: LEN 1
        (False, b"\xff\xff\xff\x02\x01", 1, 4),  # ID 0xFF: FF FF 02 01 may start one
        (True, b"\xff\xff\x01\x02\x80", 5, 0),  # ERR with bit 7: not a status
        (True, b"", 0, 0),
        (False, b"\xff\xff\xff\x02\x01\xfd", 6, 0),  # ID 0xFF, LEN and checksum fine
    ],
)
def test_short_inputs_are_waited_for_or_dropped(
    status: bool, data: bytes, discarded: int, pending: int
) -> None:
    assert _run(status, [data]) == ([], discarded, pending)


def test_the_edge_values_the_sdk_accepts_are_frames() -> None:
    longest = _status(0xFD, 0x7F, bytes(248))  # LEN 250, ID 0xFD, ERR 0x7F
    assert _run(True, [longest]) == ([p.Frame(0xFD, 0x7F, bytes(248))], 0, 0)
    empty = bytes((0xFF, 0xFF, 1, 2, 0x83, _chk(1, 2, 0x83)))  # LEN 2, code with bit 7
    assert _run(False, [empty]) == ([p.Frame(1, 0x83, b"")], 0, 0)


def test_a_status_after_bytes_with_bit_7_is_a_status() -> None:
    frame = p.build_status(2, 0x01, b"\x05")
    assert _run(True, [b"\x80\x81\x00\x00" + frame]) == ([p.Frame(2, 1, b"\x05")], 4, 0)


def test_nothing_is_kept_after_a_frame_whose_checksum_is_ff() -> None:
    frame = p.build_status(1, 0, b"\xfc")
    assert frame[-1] == 0xFF  # 1 + 3 + 0 + 0xFC = 0x100
    assert _run(True, [frame]) == ([p.Frame(1, 0, b"\xfc")], 0, 0)


PING = p.ping(1)  # 6 bytes

# after b"\x11" + PING an instruction decoder has discarded one byte and consumed seven
_TAILS = [
    (b"\x22\xff\xff\x01", 2, 3),  # a header without its code yet
    (b"\x22\xff\xff\x01\x01\x00", 7, 0),  # LEN 1
    (b"\x22\xff\xff\xff\x01\x01\x00", 8, 0),  # ID 0xFF, then LEN 1
    (b"\x22" + PING[:-1], 2, 5),  # a frame not complete yet
    (b"\x22\x33", 3, 0),
]


@pytest.mark.parametrize(("tail", "discarded", "pending"), _TAILS)
def test_every_byte_outside_a_frame_is_counted_once(
    tail: bytes, discarded: int, pending: int
) -> None:
    out, disc, pend = _run(False, [b"\x11" + PING + tail])
    assert out == [p.Frame(1, 1, b"")]
    assert (disc, pend) == (discarded, pending)
    out, disc, pend = _run(False, [bytes([b]) for b in b"\x11" + PING + tail])
    assert out == [p.Frame(1, 1, b"")]
    assert (disc, pend) == (discarded, pending)


def test_frames_after_discarded_bytes_are_counted_from_where_the_last_ended() -> None:
    out, disc, pend = _run(False, [b"\x11" + PING + b"\x22\x33" + PING + b"\x44" + PING])
    assert out == [p.Frame(1, 1, b"")] * 3
    assert (disc, pend) == (4, 0)


def test_end_indices_are_per_feed_and_a_bad_checksum_keeps_id_code_and_length() -> None:
    bad = bytearray(p.build_status(4, 0x20, b"\x01\x02"))
    bad[-1] ^= 0x01
    d = p.FrameDecoder(status=True)
    assert (d.end_indices, d.discarded, d.pending) == ([], 0, 0)  # no feed yet
    assert d.feed(b"\x00" + bytes(bad[:3])) == []
    assert d.end_indices == []
    (frame,) = d.feed(bytes(bad[3:]) + b"\x05")
    assert frame == p.BadChecksum(4, 0x20, 4)
    assert d.end_indices == [len(bad) - 3 - 1]  # the last byte, counted in this feed
    assert d.feed(bytes(bad[:-1])) == []
    assert d.feed(b"") == []
    (frame,) = d.feed(bytes(bad[-1:]))  # completed by a one-byte feed
    assert d.end_indices == [0]
    d.feed(b"\xff\xff\x01")
    d.reset()
    assert (d.pending, d.discarded) == (0, 1 + 1 + 3)


def test_decode_status_returns_the_first_complete_status() -> None:
    a, b = p.build_status(1, 0, b"\x01"), p.build_status(2, 0, b"\x02")
    assert p.decode_status(b"\x00" + a + b) == p.Frame(1, 0, b"\x01")
    assert p.decode_status(a[:-1]) is None
    broadcast = bytes((0xFF, 0xFF, 0xFE, 2, 0, _chk(0xFE, 2, 0)))
    assert p.decode_status(broadcast) is None  # no status has ID 0xFE (it is an instruction)
