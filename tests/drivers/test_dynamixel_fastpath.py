"""The Dynamixel cycle's own packets: byte for byte the SDK's and the full codec's.

Oracles: dynamixel-sdk's GroupSyncWrite / GroupSyncRead / GroupBulkRead (their bytes on a
recording port, their parsed values from a replaying port), :func:`build_instruction` /
:class:`PacketParser` (the full codec), the e-Manual's example packets (checked by their
CRC), and, on virtual time, the simulated servos' true state.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import dynamixel_sdk as sdk
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.dynamixel._cycle import Block, begin_read, end_read, read_request
from drivers.dynamixel.models import MODELS
from drivers.dynamixel.protocol import (
    BROADCAST_ID,
    Instruction,
    SyncWriteTemplate,
    build_fast_frame,
    build_instruction,
    build_status,
    fast_frame_in_order,
)
from drivers.errors import BusTimeout, CorruptPacket, UnexpectedStatus
from sim.arm import SimulatedArm
from trajectory.config import parse_config

PH = sdk.PacketHandler(2.0)
POSITION = MODELS["XM430-W350"].items["present_position"]

ids_st = st.lists(st.integers(0, 252), min_size=1, max_size=12, unique=True)
#: Goal values, with the byte patterns that need stuffing drawn often.
goal_st = st.one_of(
    st.integers(-(2**31), 2**31 - 1),
    st.sampled_from([0xFDFFFF07, 0x07FDFFFF, -3, -(2**24) + 0xFDFF, 0xFFFD0000 - 2**32]),
)


class ReplayPort(sdk.PortHandler):  # type: ignore[misc]
    """Records what is written; answers each packet with ``reply(packet)``; no waiting."""

    def __init__(self, reply: Callable[[bytes], bytes] = lambda _p: b"") -> None:
        super().__init__("replay")
        self.is_open = True
        self.reply = reply
        self.written: list[bytes] = []
        self.rx = bytearray()
        self.baudrate = 1_000_000
        self.tx_time_per_byte = 0.01

    def clearPort(self) -> None:
        self.rx.clear()

    def writePort(self, packet: Sequence[int]) -> int:
        self.written.append(bytes(packet))
        self.rx += self.reply(bytes(packet))
        return len(packet)

    def readPort(self, length: int) -> bytes:
        out = bytes(self.rx[:length])
        del self.rx[:length]
        return out

    def getBytesAvailable(self) -> int:
        return len(self.rx)

    def setPacketTimeout(self, packet_length: int) -> None:
        pass

    def isPacketTimeout(self) -> bool:
        return not self.rx  # nothing more will come


class StubBus:
    """The attributes of a DynamixelBus that the cycle functions use."""

    def __init__(self, port: Any, ids: Sequence[int]) -> None:
        self._port = port
        self._all_ids = tuple(ids)
        self._read_names = tuple(f"j{sid}" for sid in ids)
        self._read_packets: dict[Any, bytes] = {}
        self._blocks: tuple[Block, ...] = ()

    def _sdk(self, fn: Callable[..., Any], *args: Any, op: str = "") -> Any:
        return fn(self._port, *args)


def block(length: int) -> Block:
    return Block(POSITION.address, length, None, POSITION, POSITION)


def _sdk_sync_write(ids: Sequence[int], goals: Sequence[int]) -> bytes:
    port = ReplayPort()
    gsw = sdk.GroupSyncWrite(port, PH, 116, 4)
    for sid, goal in zip(ids, goals, strict=True):
        assert gsw.addParam(sid, list((goal & 0xFFFFFFFF).to_bytes(4, "little")))
    assert gsw.txPacket() == sdk.COMM_SUCCESS
    (packet,) = port.written
    if b"\xff\xff\xfd" in packet[5:-2]:
        # dynamixel-sdk 4.1 txPacket drops addStuffing's result when the packet grows (it
        # rebinds a local), so it sends such a packet unstuffed; its addStuffing is the oracle
        stuffed = PH.addStuffing(list(packet))
        crc = PH.updateCRC(0, stuffed, len(stuffed) - 2)
        packet = bytes(stuffed[:-2]) + bytes((crc & 0xFF, crc >> 8))
    return packet


# ----------------------------------------------------------------------------- writes
@given(ids_st, st.data())
@settings(max_examples=200, deadline=None)
def test_goal_template_is_the_sdk_sync_write_and_the_codec(ids: list[int], data: Any) -> None:
    template = SyncWriteTemplate(116, 4, {sid: bytes(4) for sid in ids}, 0)
    for _ in range(3):  # the template is reused cycle after cycle
        goals = data.draw(st.lists(goal_st, min_size=len(ids), max_size=len(ids)))
        fields = [(g & 0xFFFFFFFF).to_bytes(4, "little") for g in goals]
        packet = template.packet(fields)
        params = bytes((116, 0, 4, 0)) + b"".join(
            bytes((s,)) + f for s, f in zip(ids, fields, strict=True)
        )
        assert packet == build_instruction(BROADCAST_ID, Instruction.SYNC_WRITE, params)
        assert packet == _sdk_sync_write(ids, goals)


def test_goal_template_matches_the_e_manual_sync_write_example() -> None:
    # e-Manual, Protocol 2.0 Sync Write example: Goal Position 150 to ID 1, 170 to ID 2
    golden = bytes.fromhex(
        "ff ff fd 00 fe 11 00 83 74 00 04 00 01 96 00 00 00 02 aa 00 00 00 82 87"
    )
    template = SyncWriteTemplate(116, 4, {1: bytes(4), 2: bytes(4)}, 0)
    assert template.packet([(150).to_bytes(4, "little"), (170).to_bytes(4, "little")]) == golden


def test_a_goal_that_needs_stuffing_is_stuffed_and_the_next_one_is_not() -> None:
    template = SyncWriteTemplate(116, 4, {1: bytes(4)}, 0)
    stuffed = template.packet([bytes.fromhex("07fffffd")])
    assert stuffed[7:].count(b"\xff\xff\xfd\xfd") == 1
    assert stuffed == _sdk_sync_write([1], [0xFDFFFF07])
    plain = template.packet([(2048).to_bytes(4, "little")])
    assert plain == _sdk_sync_write([1], [2048])


@given(ids_st, st.integers(0, 700), st.integers(1, 40), st.booleans())
@settings(max_examples=100, deadline=None)
def test_read_instructions_are_the_sdk_group_sync_read(
    ids: list[int], address: int, length: int, fast: bool
) -> None:
    port = ReplayPort()
    gsr = sdk.GroupSyncRead(port, PH, address, length)
    for sid in ids:
        gsr.addParam(sid)
    assert (gsr.fastSyncReadTxPacket() if fast else gsr.txPacket()) == sdk.COMM_SUCCESS
    item = Block(address, length, None, POSITION, POSITION)
    method = "fast sync read" if fast else "sync read"
    assert read_request(ids, [item] * len(ids), method) == port.written[0]


@given(ids_st, st.data())
@settings(max_examples=100, deadline=None)
def test_bulk_read_instruction_is_the_sdk_group_bulk_read(ids: list[int], data: Any) -> None:
    blocks = [
        Block(
            data.draw(st.integers(0, 700)), data.draw(st.integers(1, 20)), None, POSITION, POSITION
        )
        for _ in ids
    ]
    port = ReplayPort()
    gbr = sdk.GroupBulkRead(port, PH)
    for sid, b in zip(ids, blocks, strict=True):
        assert gbr.addParam(sid, b.address, b.length)
    assert gbr.txPacket() == sdk.COMM_SUCCESS
    assert read_request(ids, blocks, "bulk read") == port.written[0]


def test_read_instruction_matches_the_e_manual_sync_read_example() -> None:
    golden = bytes.fromhex("ff ff fd 00 fe 09 00 82 84 00 04 00 01 02 ce fa")
    assert read_request([1, 2], [block(4)] * 2, "sync read") == golden


# ----------------------------------------------------------------------------- reads
def _collect(reply: bytes, ids: Sequence[int], length: int, method: str) -> list[Any]:
    bus = StubBus(ReplayPort(lambda _p: reply), ids)
    begin_read(bus, [block(length)] * len(ids), method)  # type: ignore[arg-type]
    return end_read(bus, [block(length)] * len(ids), method)  # type: ignore[arg-type]


def test_statuses_of_the_e_manual_sync_read_example() -> None:
    reply = bytes.fromhex(
        "ff ff fd 00 01 08 00 55 00 a6 00 00 00 8c c0 ff ff fd 00 02 08 00 55 00 1f 08 00 00 ba be"
    )
    raw = _collect(reply, [1, 2], 4, "sync read")
    assert [int.from_bytes(d, "little") for d, _err in raw] == [166, 2079]
    assert [err for _d, err in raw] == [0, 0]


segments_st = ids_st.flatmap(
    lambda ids: st.tuples(
        st.just(ids),
        st.integers(1, 12).flatmap(
            lambda n: st.lists(
                st.tuples(st.sampled_from([0, 0x80, 0x81, 1]), st.binary(min_size=n, max_size=n)),
                min_size=len(ids),
                max_size=len(ids),
            )
        ),
    )
)


def _sdk_group_read(reply: bytes, ids: Sequence[int], length: int, *, fast: bool) -> list[bytes]:
    """The data the SDK's GroupSyncRead takes from ``reply``, per ID."""
    gsr = sdk.GroupSyncRead(ReplayPort(lambda _p: reply), PH, 0, length)
    for sid in ids:
        gsr.addParam(sid)
    assert (gsr.fastSyncRead() if fast else gsr.txRxPacket()) == sdk.COMM_SUCCESS
    return [bytes(gsr.data_dict[sid]) for sid in ids]


@given(segments_st)
@settings(max_examples=150, deadline=None)
def test_fast_sync_read_parse_equals_the_sdk_and_the_frame(case: Any) -> None:
    ids, parts = case
    length = len(parts[0][1])
    frame = build_fast_frame([(err, sid, d) for sid, (err, d) in zip(ids, parts, strict=True)])
    assert fast_frame_in_order(frame, ids, length) == parts
    ours = _collect(frame, ids, length, "fast sync read")
    assert ours == [(d, err) for err, d in parts]
    assert _sdk_group_read(frame, ids, length, fast=True) == [d for d, _err in ours]


@given(segments_st)
@settings(max_examples=150, deadline=None)
def test_sync_read_parse_equals_the_sdk_including_stuffed_statuses(case: Any) -> None:
    ids, parts = case
    length = len(parts[0][1])
    parts = [(err & 0x7F if k % 2 else err, d) for k, (err, d) in enumerate(parts)]
    if length >= 3:  # a status whose data needs stuffing: the servo stuffs it
        parts[0] = (parts[0][0], b"\xff\xff\xfd" + parts[0][1][3:])
    reply = b"".join(build_status(sid, err, d) for sid, (err, d) in zip(ids, parts, strict=True))
    ours = _collect(reply, ids, length, "sync read")
    assert ours == [(d, err) for err, d in parts]
    assert _sdk_group_read(reply, ids, length, fast=False) == [d for d, _err in ours]


def test_fast_reply_after_stale_bytes_is_found_by_the_full_decoder() -> None:
    frame = build_fast_frame([(0, 1, b"\x01\x02"), (0, 2, b"\x03\x04")])
    stale = build_status(2, 0, b"\x09\x09")[3:]  # the tail of an earlier reply
    raw = _collect(stale + frame, [1, 2], 2, "fast sync read")
    assert raw == [(b"\x01\x02", 0), (b"\x03\x04", 0)]


def test_a_reply_that_arrived_before_the_request_is_dropped_not_taken() -> None:
    old = build_fast_frame([(0, 1, b"\x01\x01"), (0, 2, b"\x01\x01")])  # a late reply
    new = build_fast_frame([(0, 1, b"\x02\x02"), (0, 2, b"\x02\x02")])
    port = ReplayPort(lambda _p: new)
    port.rx += old
    bus = StubBus(port, [1, 2])
    blocks = [block(2)] * 2
    begin_read(bus, blocks, "fast sync read")  # type: ignore[arg-type]
    raw = end_read(bus, blocks, "fast sync read")  # type: ignore[arg-type]
    assert raw == [(b"\x02\x02", 0), (b"\x02\x02", 0)]


@pytest.mark.parametrize(
    ("reply", "error"),
    [
        (b"", BusTimeout),
        (build_fast_frame([(0, 1, b"\x01\x02"), (0, 2, b"\x03\x04")])[:-5], CorruptPacket),
        (
            build_fast_frame([(0, 1, b"\x01\x02"), (0, 2, b"\x03\x04")])[:-1] + b"\x00",
            CorruptPacket,
        ),
        (build_fast_frame([(0, 1, b"\x01\x02")]), CorruptPacket),  # one servo short
        (build_fast_frame([(0, 1, b"\x01\x02"), (0, 3, b"\x03\x04")]), UnexpectedStatus),
    ],
)
def test_a_bad_fast_reply_raises_and_returns_nothing(reply: bytes, error: type) -> None:
    with pytest.raises(error):
        _collect(reply, [1, 2], 2, "fast sync read")


@pytest.mark.parametrize(
    ("reply", "error", "ids"),
    [
        (build_status(1, 0, b"\x01\x02"), BusTimeout, (2,)),  # ID 2 silent
        (build_status(2, 0, b"\x01\x02"), BusTimeout, (1,)),  # ID 1 silent, 2 answered
        (build_status(1, 0, b"\x01\x02")[:-1] + b"\x00", CorruptPacket, (1,)),
        (build_status(1, 0, b"\x01") + build_status(2, 0, b"\x01\x02"), CorruptPacket, (1,)),
        (build_status(7, 0, b"\x01\x02"), UnexpectedStatus, ()),
    ],
)
def test_a_bad_sync_read_reply_names_the_servo(reply: bytes, error: type, ids: tuple) -> None:
    with pytest.raises(error) as info:
        _collect(reply, [1, 2], 2, "sync read")
    if ids:
        assert tuple(info.value.ids) == ids


# ----------------------------------------------------------------------------- virtual time
def _arm(faults: str, seed: int) -> SimulatedArm:
    joints = [
        {
            "name": f"j{k}",
            "id": k + 1,
            "model": "XM430-W350",
            "min": -3.0,
            "max": 3.0,
            "max_velocity": 4.0,
            "max_acceleration": 20.0,
        }
        for k in range(4)
    ]
    config = parse_config({"robot": {"name": "fast"}, "joints": joints})
    return SimulatedArm(config, faults=faults, seed=seed)


def _read_with_retries(bus: Any, attempts: int = 3) -> tuple[Any, int]:
    """As the streamer does within one cycle: retry at once after a failed read."""
    for k in range(attempts):
        try:
            return bus.read_state(), k
        except (BusTimeout, CorruptPacket, UnexpectedStatus):
            continue
    return None, attempts


@pytest.mark.parametrize("faults", ["drop=0.1", "corrupt=0.004"])
def test_faulty_replies_are_retried_and_every_returned_state_is_fresh(faults: str) -> None:
    arm = _arm(faults, seed=2)
    failures = stale_bound_checked = recovered = 0
    with arm.bus(watchdog=None) as bus:
        goal = np.array([2.5, -2.5, 2.0, -2.0])
        for k in range(120):
            bus.write_positions(goal if (k // 30) % 2 == 0 else -goal)
            arm.clock.advance(0.01)
            state, failed = _read_with_retries(bus)
            failures += failed
            if state is None:
                continue
            recovered += int(failed > 0)
            truth = arm.positions()
            speed = np.abs(np.asarray(state.velocity))
            # the status was built at most ~2 ms before the read returned; a stale one is
            # 10 ms or more old: with the servos moving at > 1 rad/s that tells them apart
            assert np.all(np.abs(state.position - truth) <= 0.003 * speed + 0.004)
            stale_bound_checked += int(np.all(speed > 1.0))
    assert failures > 0
    assert recovered > 0  # a retry within the same cycle succeeded
    assert stale_bound_checked > 10
