"""The Feetech cycle's own packets (drivers.feetech.cycle): byte for byte the SDK's.

Oracles: ``scservo_sdk``'s GroupSyncWrite / GroupSyncRead (the bytes they put on a
recording port, the values they parse from a scripted reply, decoded with the SDK's
``SCS_TOHOST``), and the full decoder (:class:`~drivers.feetech.protocol.FrameDecoder`)
for any reply the one-pass check refuses or accepts.
"""

from __future__ import annotations

import pytest
import scservo_sdk as sdk
from hypothesis import given
from hypothesis import strategies as st

from drivers.feetech import protocol as p
from drivers.feetech.control_table import MODELS
from drivers.feetech.cycle import GoalWrite, StateRead
from tests.drivers.feetech.test_feetech_protocol import RecordingPort

STS = MODELS["STS3215"]
PH = sdk.PacketHandler(0)
READS = (
    ["present_position", "present_speed"],
    ["present_position", "present_speed", "present_load"],
    ["present_position", "present_speed", "present_load", "present_current"],
)

ids_st = st.lists(st.integers(0, 253), min_size=1, max_size=10, unique=True)
signed = st.integers(-32767, 32767)


def _sdk_goal_block(acc: int, pos: int, speed: int) -> list[int]:
    """What the SDK's ``SyncWritePosEx`` puts in one servo's 7 bytes."""
    enc, spd = sdk.SCS_TOSCS(pos, 15), sdk.SCS_TOSCS(speed, 15)
    lo, hi = sdk.SCS_LOBYTE, sdk.SCS_HIBYTE
    return [acc, lo(enc), hi(enc), 0, 0, lo(spd), hi(spd)]


@given(
    st.lists(
        st.tuples(st.integers(0, 254), st.integers(-3000, 3000)),
        min_size=1,
        max_size=10,
    ),
    st.data(),
)
def test_goal_packets_are_the_sdk_group_sync_write(rows: list, data: st.DataObject) -> None:
    ids = [sid + 1 for sid in range(len(rows))]
    blocks = {
        sid: bytes(_sdk_goal_block(acc, 0, spd)) for sid, (acc, spd) in zip(ids, rows, strict=True)
    }
    goal = GoalWrite(STS["goal_position"], 41, blocks)
    for _ in range(3):  # the template is reused: every cycle's packet stands alone
        goals = data.draw(st.lists(signed, min_size=len(ids), max_size=len(ids)))
        group = sdk.GroupSyncWrite(RecordingPort(), PH, 41, 7)
        for sid, pos, (acc, spd) in zip(ids, goals, rows, strict=True):
            assert group.addParam(sid, _sdk_goal_block(acc, pos, spd))
        assert group.txPacket() == sdk.COMM_SUCCESS
        assert group.port.written == [goal.packet(goals)]


def _reply(ids: list[int], names: list[str], rows: list[tuple[int, list[int]]]) -> bytes:
    """One status per ID: ``(ERR, decoded values)`` encoded by the control table."""
    read = StateRead(STS, ids, names)
    items = [STS[n] for n in names]
    start = items[0].address
    out = b""
    for sid, (err, values) in zip(ids, rows, strict=True):
        params = bytearray(read.length)
        for item, v in zip(items, values, strict=True):
            params[item.address - start : item.end - start] = item.encode(v)
        out += p.build_status(sid, err, params)
    return out


def _values_st(names: list[str]) -> st.SearchStrategy[list[int]]:
    return st.tuples(*(st.integers(STS[n].min, STS[n].max) for n in names)).map(list)


@given(ids_st, st.sampled_from(READS), st.data())
def test_state_reads_parse_what_the_sdk_group_sync_read_parses(
    ids: list[int], names: list[str], data: st.DataObject
) -> None:
    rows = [(data.draw(st.integers(0, 0x7F)), data.draw(_values_st(names))) for _ in ids]
    reply = _reply(ids, names, rows)
    read = StateRead(STS, ids, names)
    port = RecordingPort([reply])
    group = sdk.GroupSyncRead(port, PH, read.packet[5], read.length)
    for sid in ids:
        group.addParam(sid)
    assert group.txRxPacket() == sdk.COMM_SUCCESS
    assert port.written == [read.packet]
    got = read.decode(reply)
    assert got is not None
    errors, values = got
    assert list(errors) == [err for err, _ in rows]
    for name in names:
        item = STS[name]
        sdk_values = [
            sdk.SCS_TOHOST(group.getData(sid, item.address, item.size), item.sign_bit)
            for sid in ids
        ]
        assert values[name] == sdk_values == [v[names.index(name)] for _, v in rows]
    assert read.of_frames(p.FrameDecoder(status=True).feed(reply)) == got  # type: ignore[arg-type]


@given(ids_st, st.sampled_from(["flip", "cut", "insert"]), st.data())
def test_one_wrong_byte_more_or_less_is_always_refused(
    ids: list[int], kind: str, data: st.DataObject
) -> None:
    names = READS[0]
    reply = bytearray(_reply(ids, names, [(0, data.draw(_values_st(names))) for _ in ids]))
    at = data.draw(st.integers(0, len(reply) - 1))
    if kind == "flip":  # every single-bit error breaks a header, a length or a checksum
        reply[at] ^= 1 << data.draw(st.integers(0, 7))
    elif kind == "cut":
        del reply[at]
    else:
        reply.insert(at, data.draw(st.integers(0, 255)))
    assert StateRead(STS, ids, names).decode(bytes(reply)) is None


@given(ids_st, st.data())
def test_what_the_one_pass_check_accepts_the_full_decoder_decodes_the_same(
    ids: list[int], data: st.DataObject
) -> None:
    names = READS[0]
    reply = bytearray(_reply(ids, names, [(0, data.draw(_values_st(names))) for _ in ids]))
    for _ in range(data.draw(st.integers(1, 3))):  # some replacements cancel in a checksum
        reply[data.draw(st.integers(0, len(reply) - 1))] = data.draw(st.integers(0, 255))
    read = StateRead(STS, ids, names)
    got = read.decode(bytes(reply))
    frames = p.FrameDecoder(status=True).feed(bytes(reply))
    whole = len(frames) == len(ids) and all(
        isinstance(f, p.Frame) and f.id == sid and len(f.params) == read.length
        for f, sid in zip(frames, ids, strict=True)
    )
    if got is not None:
        assert whole
        assert read.of_frames(frames) == got  # type: ignore[arg-type]


@given(st.lists(st.integers(0, 255), min_size=1, max_size=8), st.integers(0, 2))
def test_one_byte_fields_fill_as_the_codec_builds(values: list[int], offset: int) -> None:
    blocks = {sid: bytes((7, 8, 9)) for sid in range(1, len(values) + 1)}
    template = p.SyncWriteTemplate(0x29, 3, blocks, offset, size=1)
    expected = {
        sid: bytes(v if i == offset else b for i, b in enumerate(block))
        for (sid, block), v in zip(blocks.items(), values, strict=True)
    }
    assert template.fill_values(values) == p.sync_write(0x29, 3, expected)


def test_fill_refuses_what_its_bytes_cannot_hold() -> None:
    two = p.SyncWriteTemplate(42, 2, {1: b"\x00\x00", 2: b"\x00\x00"}, 0)
    for bad in (-1, 1 << 16):
        with pytest.raises(ValueError, match=f"register value {bad} does not fit 2 bytes"):
            two.fill_values([5, bad])
    with pytest.raises(ValueError, match="3 fields for 2 servos"):
        two.fill_values([1, 2, 3])
    one = p.SyncWriteTemplate(42, 2, {1: b"\x00\x00"}, 1, size=1)
    with pytest.raises(ValueError, match="register value 256 does not fit 1 bytes"):
        one.fill_values([256])
    last = p.SyncWriteTemplate(42, 2, {1: b"\x00\x00"}, 1)  # 2 bytes do not fit at offset 1
    with pytest.raises(ValueError, match="give size=1"):
        last.fill_values([1])
    assert two.fill_values([0x0102, 0xFFFF]) == p.sync_write(
        42, 2, {1: b"\x02\x01", 2: b"\xff\xff"}
    )
