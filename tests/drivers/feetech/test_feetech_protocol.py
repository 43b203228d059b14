"""The Feetech codec against the reference's golden packets and the unmodified scservo_sdk.

Oracles: the golden packets of ``shared/reference/feetech.md`` (transcribed from the Feetech
manual), and the bytes the official ``feetech-servo-sdk`` (module ``scservo_sdk``) puts on
a recording port or accepts from it.
"""

from __future__ import annotations

from collections import deque

import pytest
import scservo_sdk as sdk
from hypothesis import given
from hypothesis import strategies as st

from drivers.feetech import protocol as p
from drivers.feetech.control_table import MODELS

STS = MODELS["STS3215"]


class RecordingPort:
    """The attributes and methods ``scservo_sdk``'s packet handler uses, over a script.

    Every ``writePort`` is recorded; ``readPort`` hands out scripted reply bytes. Time is a
    counter that jumps past any timeout once the script is exhausted (no real waiting).
    """

    def __init__(self, replies: list[bytes] | None = None) -> None:
        self.is_using = False
        self.is_open = True
        self.written: list[bytes] = []
        self._rx = deque(b"".join(replies or []))
        self.packet_start_time = 0.0
        self.packet_timeout = 0.0
        self.tx_time_per_byte = 0.01
        self._now = 0.0

    def clearPort(self) -> None:
        pass

    def writePort(self, packet: list[int]) -> int:
        self.written.append(bytes(packet))
        return len(packet)

    def readPort(self, length: int) -> bytes:
        out = bytes(self._rx.popleft() for _ in range(min(length, len(self._rx))))
        if not out:
            self._now += 1000.0  # nothing more will come: let the timeout fire
        return out

    def setPacketTimeout(self, packet_length: int) -> None:
        self.packet_start_time = self._now
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0

    def isPacketTimeout(self) -> bool:
        return self._now - self.packet_start_time > self.packet_timeout

    def getCurrentTime(self) -> float:
        return self._now


@pytest.fixture
def ph() -> object:
    return sdk.PacketHandler(0)  # 0 = little-endian (STS/SMS)


# ------------------------------------------------------------------ golden packets
def test_golden_ping() -> None:
    assert p.ping(1) == bytes.fromhex("FF FF 01 02 01 FB")


def test_golden_read_present_position_and_its_reply() -> None:
    assert p.read(1, STS["present_position"].address, 2) == bytes.fromhex("FF FF 01 04 02 38 02 BE")
    reply = p.decode_status(bytes.fromhex("FF FF 01 04 00 18 05 DD"))
    assert isinstance(reply, p.Frame)
    assert (reply.id, reply.error) == (1, 0)
    assert STS["present_position"].decode(reply.params) == 1304


def test_golden_write_goal_position_time_speed() -> None:
    data = (
        STS["goal_position"].encode(2048)
        + STS["goal_time"].encode(0)
        + STS["goal_speed"].encode(1000)
    )
    assert p.write(1, STS["goal_position"].address, data) == bytes.fromhex(
        "FF FF 01 09 03 2A 00 08 00 00 E8 03 D5"
    )


def test_golden_broadcast_action_and_recovery() -> None:
    assert p.action() == bytes.fromhex("FF FF FE 02 05 FA")
    assert p.build_instruction(1, p.Instruction.RECOVERY) == bytes.fromhex("FF FF 01 02 06 F6")


def test_golden_sync_read_replies() -> None:
    d = p.FrameDecoder(status=True)
    frames = d.feed(bytes.fromhex("FF FF 01 04 00 00 08 F2 FF FF 02 04 00 00 04 F5"))
    assert [(f.id, STS["present_position"].decode(f.params)) for f in frames] == [
        (1, 2048),
        (2, 1024),
    ]
    assert p.build_status(1, 0, (0x00, 0x08)) + p.build_status(2, 0, (0x00, 0x04)) == (
        bytes.fromhex("FF FF 01 04 00 00 08 F2 FF FF 02 04 00 00 04 F5")
    )


# ------------------------------------------------------------------ vs. the SDK's bytes
def test_ping_and_read_bytes_match_the_sdk(ph: object) -> None:
    model = p.build_status(3, 0, STS["model_number"].encode(777))
    port = RecordingPort([p.build_status(3, 0), model])
    number, result, error = ph.ping(port, 3)  # type: ignore[attr-defined]
    assert (number, result, error) == (777, sdk.COMM_SUCCESS, 0)
    assert port.written == [p.ping(3), p.read(3, 3, 2)]


@pytest.mark.parametrize(("size", "value"), [(1, 0x7E), (2, 0xBEEF)])
def test_write_bytes_match_the_sdk(ph: object, size: int, value: int) -> None:
    port = RecordingPort([p.build_status(7, 0)])
    fn = ph.write1ByteTxRx if size == 1 else ph.write2ByteTxRx  # type: ignore[attr-defined]
    assert fn(port, 7, 40, value) == (sdk.COMM_SUCCESS, 0)
    assert port.written == [p.write(7, 40, value.to_bytes(size, "little"))]


def test_reg_write_and_action_bytes_match_the_sdk(ph: object) -> None:
    port = RecordingPort()
    ph.regWriteTxOnly(port, 2, 42, 2, [0x00, 0x08])  # type: ignore[attr-defined]
    ph.action(port, p.BROADCAST_ID)  # type: ignore[attr-defined]
    assert port.written == [p.reg_write(2, 42, b"\x00\x08"), p.action()]


def _goal_block(acc: int, pos: int, speed: int) -> bytes:
    return (
        STS["acceleration"].encode(acc)
        + STS["goal_position"].encode(pos)
        + STS["goal_time"].encode(0)
        + STS["goal_speed"].encode(speed)
    )


def test_sync_write_of_the_goal_block_matches_the_sdk(ph: object) -> None:
    goals = {sid: (10 * sid, 2048 - 700 * sid, 40 * sid) for sid in range(1, 7)}
    group = sdk.GroupSyncWrite(RecordingPort(), ph, 41, 7)
    for sid, (acc, pos, speed) in goals.items():
        # what the SDK's SyncWritePosEx puts in each servo's 7 bytes
        enc = sdk.SCS_TOSCS(pos, 15)
        spd = sdk.SCS_TOSCS(speed, 15)
        data = [acc, sdk.SCS_LOBYTE(enc), sdk.SCS_HIBYTE(enc), 0, 0]
        data += [sdk.SCS_LOBYTE(spd), sdk.SCS_HIBYTE(spd)]
        assert group.addParam(sid, data)
    assert group.txPacket() == sdk.COMM_SUCCESS
    ours = p.sync_write(41, 7, {sid: _goal_block(*g) for sid, g in goals.items()})
    assert group.port.written == [ours]


def test_sync_read_of_six_servos_matches_the_sdk(ph: object) -> None:
    ids = list(range(1, 7))
    present = {sid: (-300 * sid, -25 * sid, -(1 << 10) - sid) for sid in ids}
    replies = []
    for sid, (pos, speed, _) in present.items():
        data = STS["present_position"].encode(pos) + STS["present_speed"].encode(speed)
        replies.append(p.build_status(sid, 0, data))
    port = RecordingPort(replies)
    group = sdk.GroupSyncRead(port, ph, 56, 4)
    for sid in ids:
        group.addParam(sid)
    assert group.txRxPacket() == sdk.COMM_SUCCESS
    assert port.written == [p.sync_read(56, 4, ids)]
    for sid, (pos, speed, _) in present.items():
        assert sdk.SCS_TOHOST(group.getData(sid, 56, 2), 15) == pos
        assert sdk.SCS_TOHOST(group.getData(sid, 58, 2), 15) == speed


def test_a_status_with_a_bad_checksum_is_corrupt_for_both(ph: object) -> None:
    good = p.build_status(1, 0, STS["present_position"].encode(1304))
    bad = good[:-1] + bytes(((good[-1] + 1) & 0xFF,))
    frame = p.decode_status(bad)
    assert isinstance(frame, p.BadChecksum)
    assert (frame.id, frame.length) == (1, 4)
    _, result, _ = ph.read2ByteTxRx(RecordingPort([bad]), 1, 56)  # type: ignore[attr-defined]
    assert result == sdk.COMM_RX_CORRUPT


def test_decoder_skips_noise_and_splits_across_feeds() -> None:
    good = p.build_status(4, 0x20, b"\x01\x02")
    stream = b"\x00\xff\x13" + b"\xff\xff\xff" + good  # noise, then FF FF FF before a frame
    d = p.FrameDecoder(status=True)
    assert d.feed(stream[:9]) == []
    (frame,) = d.feed(stream[9:])
    assert (frame.id, frame.error, frame.params) == (4, 0x20, b"\x01\x02")
    assert d.pending == 0


def test_status_rules_reject_what_the_sdk_rejects() -> None:
    # ERR above 0x7F and ID 0xFE are not status packets (SDK rxPacket rules)
    body = bytes((0xFE, 2, 0))
    fake = b"\xff\xff" + body + bytes((p.checksum(body),))
    assert p.FrameDecoder(status=True).feed(fake) == []
    assert p.FrameDecoder(status=False).feed(fake) == [p.Frame(0xFE, 0, b"")]
    with pytest.raises(ValueError, match="error"):
        p.build_status(1, 0x80)


# ------------------------------------------------------------------ sign-magnitude
@given(st.integers(min_value=-32767, max_value=32767))
def test_position_sign_magnitude_round_trip_matches_the_sdk(value: int) -> None:
    item = STS["goal_position"]
    wire = item.encode(value)
    assert int.from_bytes(wire, "little") == sdk.SCS_TOSCS(value, 15)
    assert item.decode(wire) == sdk.SCS_TOHOST(int.from_bytes(wire, "little"), 15) == value


@given(st.integers(min_value=-1000, max_value=1000))
def test_load_uses_bit_10(value: int) -> None:
    item = STS["present_load"]
    raw = int.from_bytes(item.encode(value), "little")
    assert raw == sdk.SCS_TOSCS(value, 10)
    assert raw < 1 << 11
    assert item.decode(raw.to_bytes(2, "little")) == value


@given(st.integers(min_value=-2047, max_value=2047))
def test_homing_offset_uses_bit_11(value: int) -> None:
    item = STS["homing_offset"]
    raw = int.from_bytes(item.encode(value), "little")
    assert raw == sdk.SCS_TOSCS(value, 11)
    assert item.decode(raw.to_bytes(2, "little")) == value


def test_negative_position_is_not_twos_complement() -> None:
    # PR #2223: decoding as two's complement turns −1 into 32767 away from it
    wire = STS["present_position"].encode(-1)
    assert wire == b"\x01\x80"
    assert int.from_bytes(wire, "little", signed=True) == -32767
    assert STS["present_position"].decode(wire) == -1


def test_out_of_range_values_are_refused() -> None:
    with pytest.raises(ValueError, match="homing_offset"):
        STS["homing_offset"].encode(2048)
    with pytest.raises(ValueError, match="magnitude"):
        p.to_sign_magnitude(1 << 15, 15)


# ------------------------------------------------------------------ per-cycle fast paths
@given(
    st.lists(
        st.tuples(st.integers(0, 254), st.integers(-4095, 4095), st.integers(-3000, 3000)),
        min_size=1,
        max_size=12,
    )
)
def test_sync_write_template_equals_the_codec_byte_for_byte(rows: list) -> None:
    fixed = {sid + 1: (acc, 0, speed) for sid, (acc, _, speed) in enumerate(rows)}
    template = p.SyncWriteTemplate(
        41, 7, {sid: _goal_block(*g) for sid, g in fixed.items()}, offset=1
    )
    goals = [pos for _, pos, _ in rows]
    fields = [STS["goal_position"].encode(pos) for pos in goals]
    expected = p.sync_write(
        41,
        7,
        {
            sid: _goal_block(acc, pos, speed)
            for (sid, (acc, _, speed)), pos in zip(fixed.items(), goals, strict=True)
        },
    )
    assert template.packet(fields) == expected
    assert template.packet(fields) == expected  # filling twice changes nothing else


def test_sync_write_template_refuses_a_wrong_field_count() -> None:
    template = p.SyncWriteTemplate(42, 2, {1: b"\x00\x00", 2: b"\x00\x00"}, 0)
    with pytest.raises(ValueError, match="3 fields for 2 servos"):
        template.packet([b"\x00\x00"] * 3)


def _six_statuses(length: int = 4) -> tuple[list[int], bytes]:
    ids = [1, 2, 3, 4, 5, 6]
    return ids, b"".join(p.build_status(i, i % 3, bytes(range(i, i + length))) for i in ids)


def test_statuses_in_order_decode_what_the_decoder_decodes() -> None:
    ids, data = _six_statuses()
    fast = p.statuses_in_order(data, ids, 4)
    assert fast == p.FrameDecoder(status=True).feed(data)
    assert [f.id for f in fast or []] == ids


@pytest.mark.parametrize(
    "mangle",
    [
        lambda d: d[:-1],  # short
        lambda d: d[:-1] + bytes(((d[-1] + 1) & 0xFF,)),  # last checksum wrong
        lambda d: d[:2] + b"\x07" + d[3:],  # a foreign ID first
        lambda d: d[:4] + b"\x80" + d[5:],  # ERR above 0x7F
        lambda d: b"\x00" + d[:-1],  # shifted by noise
    ],
)
def test_statuses_in_order_leave_anything_else_to_the_decoder(mangle) -> None:
    ids, data = _six_statuses()
    assert p.statuses_in_order(mangle(data), ids, 4) is None
    assert p.statuses_in_order(data, ids, 2) is None  # another length than asked
