"""The cycle I/O of :class:`~drivers.dynamixel.bus.DynamixelBus`: goal writes and state reads.

Functions of the bus (not methods: the bus stays one class with a short body). Rules:

- Goals go in one Sync Write of Goal Position, or of the Profile Acceleration, Profile
  Velocity and Goal Position block when the profile changes (one packet either way).
- Reads are all-or-nothing: a missing, short, corrupt or wrong-ID status raises
  (:class:`~drivers.errors.BusTimeout`, ``CorruptPacket``, ``UnexpectedStatus``) and no
  value of the transaction is returned.
- The packets are :mod:`drivers.dynamixel.protocol`'s, on the bus's port directly (not the
  SDK's group objects): the goal Sync Write is a template with only the goals and the CRC
  patched in (the full codec when a goal needs byte stuffing); a read is one instruction,
  then one read of the whole expected reply, parsed at fixed offsets, with the full decoder
  (header search, un-stuffing, per-status checks) for anything else.
- Before each instruction the bytes already received are dropped, so a late reply to an
  earlier one is never taken for this one's.
- A read is sent by :func:`begin_read` and collected by :func:`end_read`; its timeout runs
  from the send, so several buses can send first and be collected one after the other.
- Fast Sync Read parses the one-frame reply; Sync Read and Bulk Read one status per ID.
- Goals are written to the joints' own IDs once (shadow servos follow through Secondary
  ID); reads list the shadows after the joints (rules in :mod:`drivers.dynamixel._joints`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.bus import JointState
from drivers.dynamixel import protocol as p
from drivers.dynamixel._joints import holding, shadow_check
from drivers.dynamixel.control_table import ControlItem, ServoModel
from drivers.dynamixel.models import MODELS
from drivers.dynamixel.protocol import ALERT_BIT, ERROR_MASK
from drivers.errors import (
    BusError,
    BusTimeout,
    CorruptPacket,
    SetpointOutOfRange,
    StatusError,
    UnexpectedStatus,
)

if TYPE_CHECKING:
    from drivers.dynamixel.bus import DynamixelBus

__all__ = [
    "Block",
    "begin_read",
    "decode_state",
    "end_read",
    "field_value",
    "profile_raw",
    "read_block",
    "read_regular",
    "read_request",
    "send",
    "state_layout",
    "sync_write_goal",
    "sync_write_profile_goal",
]

#: Goal Position, and the block Profile Acceleration, Profile Velocity, Goal Position
#: (the same addresses on every X-series model).
GOAL = MODELS["XM430-W350"].items["goal_position"]
PROFILE_BLOCK = MODELS["XM430-W350"].items["profile_acceleration"].address
PROFILE_BLOCK_SIZE = GOAL.end - PROFILE_BLOCK


@dataclass(frozen=True)
class Block:
    """One contiguous read block of one servo: which items sit where."""

    address: int
    length: int
    current: ControlItem | None
    velocity: ControlItem
    position: ControlItem


def read_block(model: ServoModel) -> Block:
    items = model.items
    cur = items.get("present_current") or items.get("present_load")
    vel = items["present_velocity"]
    pos = items["present_position"]
    parts = [p for p in (cur, vel, pos) if p is not None]
    start = min(p.address for p in parts)
    end = max(p.end for p in parts)
    return Block(start, end - start, items.get("present_current"), vel, pos)


def field_value(data: bytes, block: Block, item: ControlItem) -> int:
    a = item.address - block.address
    return int.from_bytes(data[a : a + item.size], "little", signed=item.signed)


def sync_write_goal(bus: DynamixelBus, ticks: NDArray[np.int64]) -> None:
    """Sync write Goal Position: the bus's template with the goals and CRC patched in."""
    if bus._goal_template is None:
        blocks = {sid: bytes(GOAL.size) for sid in bus._ids}
        bus._goal_template = p.SyncWriteTemplate(GOAL.address, GOAL.size, blocks, 0)
    goals = [(t & 0xFFFFFFFF).to_bytes(4, "little") for t in ticks.tolist()]
    send(bus, bus._goal_template.packet(goals), "sync write", bus._ids)
    bus.last_goal_ticks = ticks
    bus.stats["writes"] += 1


def send(
    bus: DynamixelBus, packet: bytes, op: str, ids: Sequence[int], reply_bytes: int = 0
) -> None:
    """Drop the bytes that arrived so far (a late reply is never taken for a new one), then
    write ``packet``; with ``reply_bytes``, start the timeout of a reply that long."""
    written = bus._sdk(_drain_and_write, packet, reply_bytes, op=op)
    if written != len(packet):
        raise BusError(f"{op}: the port took only {written} of {len(packet)} bytes", ids)


def _drain_and_write(port: Any, packet: bytes, reply_bytes: int) -> int:
    """Drop the input, write ``packet``; start the timeout of a reply of ``reply_bytes``."""
    port.clearPort()  # drops the bytes received so far (the SDK calls it before each packet)
    written = int(port.writePort(packet))
    if reply_bytes:
        port.setPacketTimeout(reply_bytes)
    return written


def profile_raw(
    bus: DynamixelBus,
    values: ArrayLike,
    name: str,
    convert: Callable[[ArrayLike], NDArray[np.int64]],
) -> tuple[int, ...]:
    """Profile values (SI, one or ``(J,)``) as register values, checked against the range."""
    n = len(bus._ids)
    try:
        v = np.broadcast_to(np.asarray(values, dtype=float), (n,))
    except ValueError:
        raise SetpointOutOfRange(
            f"{name} must be one number or shape ({n},), got {np.shape(values)}"
        ) from None
    raw = convert(np.where(np.isfinite(v), v, 0.0))
    for k, item in enumerate(m.items[name] for m in bus._models):
        if not math.isfinite(v[k]) or raw[k] > item.max:
            top = item.max * item.unit
            raise SetpointOutOfRange(
                f"joint {bus._names[k]!r} (ID {bus._ids[k]}): {name} {float(v[k])!r} is "
                f"not a number in [0, {top:.4g}] {item.unit_name} (0 = no profile); nothing "
                "was sent"
            )
    return tuple(int(x) for x in raw)


#: The read instruction of each method.
_READ_INSTRUCTION = {
    "fast sync read": p.Instruction.FAST_SYNC_READ,
    "sync read": p.Instruction.SYNC_READ,
    "bulk read": p.Instruction.BULK_READ,
}


def read_request(ids: Sequence[int], blocks: Sequence[Block], method: str) -> bytes:
    """The instruction packet of a read of ``blocks`` (one per ID) by ``method``."""
    if method == "bulk read":
        params = bytearray()
        for sid, b in zip(ids, blocks, strict=True):
            params += bytes((sid, b.address & 0xFF, b.address >> 8, b.length & 0xFF, b.length >> 8))
    else:
        b0 = blocks[0]
        params = bytearray((b0.address & 0xFF, b0.address >> 8, b0.length & 0xFF, b0.length >> 8))
        params += bytes(ids)
    return p.build_instruction(p.BROADCAST_ID, _READ_INSTRUCTION[method], params)


def begin_read(
    bus: DynamixelBus, blocks: Sequence[Block], method: str, op: str | None = None
) -> None:
    """Send the read instruction and start its reply timeout; do not wait for the reply.

    The timeout counts ``11 + L`` bytes per servo (the SDK's figure) from now, so a reply
    collected later by :func:`end_read` keeps the deadline it had when it was asked for.
    ``op`` names the operation in errors (default ``method``).
    """
    op = op or method
    cache = bus._read_packets if blocks is bus._blocks else {}  # the cycle's own: built once
    if method not in cache:
        cache[method] = read_request(bus._all_ids, blocks, method)
    packet = cache[method]
    send(bus, packet, op, bus._all_ids, sum(11 + b.length for b in blocks))


def end_read(
    bus: DynamixelBus, blocks: Sequence[Block], method: str, op: str | None = None
) -> list[tuple[bytes, int]]:
    """Collect the reply of :func:`begin_read`: ``(data, ERR)`` per servo, in ID order.

    Fast Sync Read: one read of the whole expected reply, parsed at fixed offsets;
    anything else goes through the full decoder. Sync Read and Bulk Read: the full decoder,
    one status at a time (a wrong one ends the read as soon as it is there). All-or-nothing:
    a missing, short, corrupt or wrong-ID status raises (:class:`BusTimeout`,
    :class:`CorruptPacket`, :class:`UnexpectedStatus`).
    """
    op = op or method
    lengths = [b.length for b in blocks]
    if method != "fast sync read":
        return _statuses(bus, lengths, op)
    ids = bus._all_ids
    expected = 8 + len(ids) * (lengths[0] + 4)
    data = bus._sdk(lambda port: port.readPort(expected), op=op)
    segments = p.fast_frame_in_order(data, ids, lengths[0])
    if segments is None:
        return _fast_fallback(bus, data, lengths[0])
    return [(d, err) for err, d in segments]


def _fast_fallback(bus: DynamixelBus, data: bytes, length: int) -> list[tuple[bytes, int]]:
    """The full decoder of a Fast Sync Read reply: what :func:`end_read`'s fast path left."""
    ids = bus._all_ids
    op = "fast sync read"

    def rest(port: Any) -> tuple[bytes, tuple[int, bytes] | None]:
        got = data
        while (found := p.find_fast_frame(got)) is None:
            chunk = port.readPort(max(1, 8 + len(ids) * (length + 4) - len(got)))
            if chunk:
                got += chunk
            elif port.isPacketTimeout():
                break
        return got, found

    got, found = bus._sdk(rest, op=op)
    if not got:
        raise BusTimeout(ids, joints=bus._read_names, operation=op)
    per = length + 4
    expected = 8 + len(ids) * per
    if found is None or not found[0]:
        raise CorruptPacket(
            f"{op}: corrupt or incomplete reply (one servo may be silent); "
            "the next read uses sync read to find which",
            ids,
        )
    frame = found[1]
    if len(frame) != expected:
        raise CorruptPacket(
            f"{op}: reply of {len(frame)} bytes, expected {expected} for {len(ids)} servos", ids
        )
    out: list[tuple[bytes, int]] = []
    for k, sid in enumerate(ids):
        idx = 8 + k * per
        if frame[idx + 1] != sid:
            raise UnexpectedStatus(sid, frame[idx + 1], operation=op)
        out.append((frame[idx + 2 : idx + 2 + length], frame[idx]))
    return out


def _statuses(bus: DynamixelBus, lengths: Sequence[int], op: str) -> list[tuple[bytes, int]]:
    """The statuses of a Sync or Bulk Read, one per ID in ID order, through the full
    decoder (:class:`~drivers.dynamixel.protocol.PacketParser`)."""
    ids = bus._all_ids
    n = len(ids)

    def as_due(frames: list[p.InstructionPacket | p.CorruptFrame]) -> bool:
        """Whether every status so far is the one due (else the read has failed already)."""
        return all(
            isinstance(f, p.InstructionPacket) and f.id == sid
            for f, sid in zip(frames, ids, strict=False)
        )

    def rest(port: Any) -> list[p.InstructionPacket | p.CorruptFrame]:
        parser = p.PacketParser()
        frames: list[p.InstructionPacket | p.CorruptFrame] = []
        while len(frames) < n and as_due(frames):
            # one status at a time, as the SDK: a wrong one ends the read when it arrives
            chunk = port.readPort(max(1, 11 + lengths[len(frames)] - parser.pending))
            if chunk:
                frames += [f for _, f in parser.feed(chunk)]
            elif port.isPacketTimeout():
                break
        return frames

    frames = bus._sdk(rest, op=op)
    out: list[tuple[bytes, int]] = []
    for k, (sid, length) in enumerate(zip(ids, lengths, strict=True)):
        if k >= len(frames):
            raise BusTimeout(ids[k:], joints=bus._read_names[k:], operation=op)
        frame = frames[k]
        if isinstance(frame, p.CorruptFrame) or frame.instruction != p.STATUS:
            raise CorruptPacket(
                f"{op}: corrupt status where ID {sid} ({bus._read_names[k]}) was due; "
                "check cabling, termination and baud rate",
                [sid],
            )
        if frame.id != sid:
            later = ids[k + 1 :]
            if frame.id in later:  # the servos before it stayed silent
                j = k + 1 + later.index(frame.id)
                raise BusTimeout(ids[k:j], joints=bus._read_names[k:j], operation=op)
            raise UnexpectedStatus(sid, frame.id, operation=op)
        if len(frame.params) != length + 1:
            raise CorruptPacket(
                f"{op}: status from ID {sid} carries {len(frame.params) - 1} bytes, "
                f"expected {length}",
                [sid],
            )
        out.append((frame.params[1:], frame.params[0]))
    return out


def read_regular(
    bus: DynamixelBus, blocks: Sequence[Block], *, op: str, bulk: bool = False
) -> list[tuple[bytes, int]]:
    """Sync read (uniform blocks) or bulk read, one status per ID, in ID order."""
    uniform = len({(b.address, b.length) for b in blocks}) == 1
    method = "sync read" if uniform and not bulk else "bulk read"
    begin_read(bus, blocks, method, op)
    return end_read(bus, blocks, method, op)


def sync_write_profile_goal(
    bus: DynamixelBus,
    velocity: tuple[int, ...],
    acceleration: tuple[int, ...],
    ticks: NDArray[np.int64],
) -> None:
    """Sync write Profile Acceleration, Profile Velocity and Goal Position in one packet."""
    size = PROFILE_BLOCK_SIZE
    blocks = {
        sid: b"".join((int(value) & 0xFFFFFFFF).to_bytes(4, "little") for value in (a, v, t))
        for sid, a, v, t in zip(bus.ids, acceleration, velocity, ticks.tolist(), strict=True)
    }
    params = p.sync_write_params(PROFILE_BLOCK, size, blocks)
    packet = p.build_instruction(p.BROADCAST_ID, p.Instruction.SYNC_WRITE, params)
    send(bus, packet, "sync write profile+goal", bus.ids)
    bus._profile = (velocity, acceleration)
    bus.last_goal_ticks = ticks
    bus.stats["writes"] += 1


def state_layout(blocks: Sequence[Block]) -> np.dtype[np.void] | None:
    """The numpy record of one servo's block when every servo's block is the same (then a
    read's data parse in one :func:`numpy.frombuffer`), else None."""
    if len(set(blocks)) != 1:
        return None
    b = blocks[0]
    items = {"position": b.position, "velocity": b.velocity}
    if b.current is not None:
        items["current"] = b.current
    return np.dtype(
        {
            "names": list(items),
            "formats": [f"<{'i' if it.signed else 'u'}{it.size}" for it in items.values()],
            "offsets": [it.address - b.address for it in items.values()],
            "itemsize": b.length,
        }
    )


def _columns(
    bus: DynamixelBus, raw: Sequence[tuple[bytes, int]]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Raw position, velocity and current (NaN where the model has none) of every read row."""
    layout = bus._layout
    if layout is not None:
        rec = np.frombuffer(b"".join(d for d, _err in raw), dtype=layout)
        cur = rec["current"].astype(float) if "current" in (layout.names or ()) else None
        pos, vel = rec["position"].astype(float), rec["velocity"].astype(float)
        return pos, vel, np.full(len(raw), np.nan) if cur is None else cur
    pos, vel, cur = np.zeros(len(raw)), np.zeros(len(raw)), np.zeros(len(raw))
    for k, ((data, _err), block) in enumerate(zip(raw, bus._blocks, strict=True)):
        pos[k] = field_value(data, block, block.position)
        vel[k] = field_value(data, block, block.velocity)
        cur[k] = field_value(data, block, block.current) if block.current is not None else np.nan
    return pos, vel, cur


def decode_state(bus: DynamixelBus, raw: Sequence[tuple[bytes, int]]) -> JointState:
    """The :class:`~drivers.bus.JointState` of one read's statuses (reads alerted servos'
    Hardware Error Status); a status error number raises :class:`StatusError`."""
    rows = len(bus._all_ids)
    n = len(bus._ids)
    alerts: list[int] = []
    for k, (_data, err) in enumerate(raw):
        if err & ERROR_MASK:
            raise StatusError(
                bus._all_ids[k], err & ERROR_MASK, joint=bus._read_names[k], operation="read state"
            )
        if err & ALERT_BIT:
            alerts.append(k)
    pos, vel, cur = _columns(bus, raw)
    hw = [0] * rows
    for k in alerts:
        try:
            hw[k] = bus._read_item(k, "hardware_error_status") or ALERT_BIT
        except BusError:
            hw[k] = ALERT_BIT
    shadow_check(bus, pos, hw)
    velocity = bus.units.velocity(vel[:n])
    current = bus.units.current(cur[:n])
    return JointState(
        time=bus.clock.now(),
        position=bus.units.radians(pos[:n]),
        velocity=velocity,
        current=current,
        hardware_error=tuple(hw[:n]),
        holding=holding(bus, velocity, current),
    )
