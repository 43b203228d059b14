"""The simulated bus: a daisy chain of servos on one half-duplex Protocol 2.0 line.

The chain receives the host's bytes with their times, lets each servo's receive state
machine parse them, executes complete instructions at the instant their last byte
arrives, and schedules the status bytes on the wire with the times they reach the host.
Transports (:mod:`sim.inprocess`, :mod:`sim.pty`) only move bytes and read the clock.

Wire and timing model
    * Every byte takes 10 bit times at the host's baud rate (``10 / baudrate`` s). Host
      transmissions queue behind each other (a sync write followed at once by a sync read
      is serialised on the wire, as in a USB adapter's FIFO).
    * A servo answers ``Return Delay Time`` (register 9, 2 µs units) after the last byte
      of the instruction, plus ``processing_delay`` (default 0) and any fault latency.
      Sync Read / Bulk Read replies follow each other in list order, each after the
      previous reply and the servo's own return delay. Broadcast-ping replies go in ID
      slots: servo ``k`` answers ``k × (14 byte times + its return delay)`` after the
      ping (plus its return delay), so a lone high ID answers late. That is an assumption
      that fits the SDK's ``3 ms × 252`` allowance (a 14-byte status at 57 600 baud plus
      the default 500 µs delay is 2.9 ms) and Dynamixel2Arduino#106. Fast Sync /
      Fast Bulk Read send one frame after the first listed servo's return delay; the
      other servos append their parts with no gap.
    * A servo whose Baud Rate register differs from the host's rate, whose Protocol Type
      is not 2, that is rebooting, or that a ``silent`` fault silences, hears nothing and
      answers nothing. In a sync read it is skipped (the next servo answers after the
      last reply; the SDK still fails the whole group). In a fast read the frame is cut
      where its part should be.
    * A host transmission that starts while status bytes are on the wire cuts them off
      (a collision, ``stats.collisions``); a reply scheduled but not yet started (a servo
      still in its return delay or a fault latency) is abandoned, since the servo hears a
      new packet (``stats.abandoned``). The instruction itself is received intact.
    * A partial packet is dropped when the line stays idle for ``rx_idle_timeout``
      (default ``max(1.5 ms, 5 byte times)``), so a truncated packet cannot swallow the
      next good one sent after a host timeout.

Corrupted packets (CRC mismatch)
    The Protocol 2.0 e-Manual lists "CRC Error (3): CRC of the sent packet does not
    match" among the *status* errors, so a servo does report it. The simulator answers
    a bad-CRC packet with a CRC Error status when the (received) ID is the servo's own
    ID and its Status Return Level would answer that instruction (PING always, READ at
    level ≥ 1, others at level 2). A bad-CRC packet to the broadcast ID, or to an ID
    nobody has, gets no answer. Nothing else is executed.

Failed reads
    A READ (or a servo's part of a sync/bulk read) that fails still carries as many data
    bytes as were asked for, all zero, with the error number in ERR. The SDK's
    ``readNByteTxRx`` indexes the data without looking at the error, so a status without
    data would make it raise ``IndexError`` instead of reporting the error. (Whether the
    firmware sends the bytes is not documented; the fast-read frame layout needs them.)

Status Return Level (68)
    0: only PING answers; 1: PING and the reads (READ, SYNC/BULK/FAST READ); 2: all.
    Broadcast WRITE, REG_WRITE, ACTION, REBOOT, CLEAR, FACTORY_RESET, SYNC/BULK WRITE
    never answer. ID and baud-rate changes take effect after the status reply.

Secondary ID (12)
    A packet to a servo's Secondary ID is executed but never answered, and cannot write
    EEPROM; the primary ID wins when both match (e-Manual).

Examples
--------
>>> from sim.protocol import build_instruction
>>> chain = SimulatedChain([SimServo(1), SimServo(2)])
>>> chain.transmit(build_instruction(1, 0x01))   # ping ID 1 at t = 0
0.0001
>>> t = chain.arrival_time(chain.pending)         # the whole status packet is back
>>> round(t * 1e6, 1)                             # 10 + 14 bytes at 1 Mbps + 500 µs
740.0
>>> chain.receive(64, t).hex(" ")
'ff ff fd 00 01 07 00 55 00 fc 03 2e 1d 43'
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from drivers.control_table import EEPROM_END, Instruction, StatusError
from sim.clock import VirtualClock
from sim.errors import FaultSpecError, SimConfigError, UnknownServoError
from sim.faults import Faults, fault_rng
from sim.protocol import (
    BROADCAST_ID,
    CorruptPacket,
    InstructionPacket,
    PacketParser,
    build_fast_frame,
    build_status,
)
from sim.servo import SimServo

if TYPE_CHECKING:
    import random

    from drivers.clock import Clock
    from trajectory.config import RobotConfig

__all__ = ["ChainStats", "SimulatedChain"]

_MAX_READ = 1000  # longest data a status packet can carry (SDK buffers are 1024 bytes)
_READS = frozenset(
    {
        Instruction.READ,
        Instruction.SYNC_READ,
        Instruction.BULK_READ,
        Instruction.FAST_SYNC_READ,
        Instruction.FAST_BULK_READ,
    }
)


@dataclass
class ChainStats:
    """Counters of what crossed the simulated wire (mutable, for tests and benchmarks)."""

    instructions: int = 0
    crc_errors: int = 0
    status_packets: int = 0
    dropped: int = 0
    corrupted_bytes: int = 0
    collisions: int = 0
    abandoned: int = 0
    host_bytes: int = 0
    servo_bytes: int = 0


class _Segment:
    __slots__ = ("data", "pos", "start", "t_byte")

    def __init__(self, start: float, t_byte: float, data: bytes) -> None:
        self.start = start  # time the first bit goes out
        self.t_byte = t_byte
        self.data = data
        self.pos = 0  # bytes already delivered

    def arrival(self, i: int) -> float:
        return self.start + (i + 1) * self.t_byte

    def arrived(self, t: float) -> int:
        """How many bytes have fully arrived by ``t`` (consistent with :meth:`arrival`)."""
        n = len(self.data)
        k = min(n, max(0, math.floor((t - self.start) / self.t_byte)))
        while k < n and self.arrival(k) <= t:
            k += 1
        while k > 0 and self.arrival(k - 1) > t:
            k -= 1
        return k


def _srl_allows(servo: SimServo, instruction: int) -> bool:
    level = servo.status_return_level
    if instruction == Instruction.PING:
        return True
    if instruction in _READS:
        return level >= 1
    return level >= 2


def _check_fault_ids(faults: Faults, ids: Sequence[int]) -> None:
    """Refuse a fault naming a servo that is not on the chain (it would never happen)."""
    named = [(str(r), r.ids) for r in faults.rates] + [(str(e), e.ids) for e in faults.events]
    for item, fault_ids in named:
        missing = sorted(set(fault_ids or ()) - set(ids))
        if missing:
            raise FaultSpecError(
                f"fault {item!r}: servo ID {missing[0]} is not on the chain; "
                f"IDs on the chain: {', '.join(str(i) for i in sorted(ids))}"
            )


class SimulatedChain:
    """A chain of simulated servos on one bus, driven by a clock.

    Parameters
    ----------
    servos : iterable of SimServo
        The servos, in daisy-chain order; their IDs must be distinct.
    baudrate : int, optional
        Bus speed in bits per second (default 1 000 000): written into every servo's
        Baud Rate register and used as the host's rate until a transport changes it.
    clock : Clock, optional
        Time source (default a new :class:`~sim.clock.VirtualClock`).
    faults : Faults or str, optional
        Faults to inject (a ``Faults`` or a spec string for ``Faults.parse``); their
        times count from the moment the chain is built (``clock.now()`` then). A fault
        naming a servo ID that is not on the chain is a :class:`FaultSpecError`.
    seed : int, optional
        Seed of the fault random streams (default 0).
    processing_delay : float, optional
        Extra firmware turnaround before each reply, s (default 0).
    rx_idle_timeout : float, optional
        Idle time after which a partial packet is dropped, s.
    """

    def __init__(
        self,
        servos: Iterable[SimServo],
        *,
        baudrate: int = 1_000_000,
        clock: Clock | None = None,
        faults: Faults | str | None = None,
        seed: int = 0,
        processing_delay: float = 0.0,
        rx_idle_timeout: float | None = None,
    ) -> None:
        self._servos = tuple(servos)
        ids = [s.id for s in self._servos]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise SimConfigError(f"servo IDs must be distinct; duplicated: {dup}")
        if baudrate <= 0:
            raise SimConfigError(f"baudrate must be positive bits per second, got {baudrate!r}")
        if isinstance(faults, str):
            faults = Faults.parse(faults)
        if faults:
            _check_fault_ids(faults, [s.uid for s in self._servos])
        self.clock: Clock = clock if clock is not None else VirtualClock()
        self.faults = faults if faults is not None else Faults()
        self.seed = int(seed)
        self.processing_delay = float(processing_delay)
        self._idle_override = rx_idle_timeout
        self.stats = ChainStats()
        self._rngs: dict[int, random.Random] = {}
        for s in self._servos:
            s.set_baudrate(baudrate)
            s.faults = self.faults
            self._rngs[s.uid] = fault_rng(self.seed, f"servo:{s.uid}")
        self._wire_rng = fault_rng(self.seed, "wire")
        self._baudrate = int(baudrate)
        self._parser = PacketParser()
        self._outbox: deque[_Segment] = deque()
        self._host_free = -math.inf
        self._bus_free = -math.inf
        self._last_rx = -math.inf
        t0 = self.clock.now()
        self._epoch = t0
        for s in self._servos:
            s._t = t0
            s._boot_t = t0
            s._last_heard = t0
            s.fault_epoch = t0

    @classmethod
    def from_config(
        cls,
        config: RobotConfig,
        *,
        faults: Faults | str | None = None,
        seed: int = 0,
        clock: Clock | None = None,
        initial_positions: Sequence[float] | Mapping[str, float] | None = None,
        return_delay_time: int | None = None,
    ) -> SimulatedChain:
        """Build the chain a robot config describes (one servo per joint).

        Joint angles map to ticks by ``servo_angle = direction * joint + offset`` with tick
        2048 = 0 rad. Joints start at 0 rad unless ``initial_positions`` (rad, per joint in
        config order or by name) says otherwise. ``return_delay_time`` (raw, 2 µs units)
        overrides the factory 250 on every servo.
        """
        if config.bus.protocol != 2:
            raise SimConfigError(
                f"config {config.name!r}: bus protocol {config.bus.protocol} is not simulated; "
                "the simulated chain speaks Dynamixel Protocol 2.0 only"
            )
        names = [j.name for j in config.joints]
        if initial_positions is None:
            q = [0.0] * len(names)
        elif isinstance(initial_positions, Mapping):
            unknown = sorted(set(initial_positions) - set(names))
            if unknown:
                raise SimConfigError(
                    f"initial_positions names unknown joints {unknown}; joints: {names}"
                )
            q = [float(initial_positions.get(n, 0.0)) for n in names]
        else:
            q = [float(x) for x in initial_positions]
            if len(q) != len(names):
                raise SimConfigError(
                    f"initial_positions has {len(q)} values for {len(names)} joints {names}"
                )
        servos = []
        for joint, angle in zip(config.joints, q, strict=True):
            servo_angle = joint.direction * angle + joint.offset
            servos.append(
                SimServo(
                    joint.id,
                    joint.model,
                    initial_position=2048.0 + servo_angle / (2.0 * math.pi / 4096.0),
                    return_delay_time=return_delay_time,
                )
            )
        return cls(servos, baudrate=config.bus.baudrate, clock=clock, faults=faults, seed=seed)

    # ------------------------------------------------------------------ servos
    @property
    def servos(self) -> tuple[SimServo, ...]:
        """The servos in chain order."""
        return self._servos

    def servo(self, servo_id: int) -> SimServo:
        """The servo whose ID register is ``servo_id``, integrated up to the clock's now.

        Raises :class:`UnknownServoError` if no servo has that ID.
        """
        for s in self._servos:
            if s.id == servo_id:
                s.advance(self.clock.now())
                return s
        raise UnknownServoError(
            f"no simulated servo has ID {servo_id}; "
            f"IDs on the chain: {[s.id for s in self._servos]}"
        )

    def advance(self, t: float | None = None) -> None:
        """Integrate every servo up to ``t`` (default: the clock's now)."""
        t = self.clock.now() if t is None else t
        for s in self._servos:
            s.advance(t)

    # ------------------------------------------------------------------ wire
    @property
    def baudrate(self) -> int:
        """The host's current bit rate."""
        return self._baudrate

    def set_host_baudrate(self, baudrate: int) -> None:
        """The host adapter switched to ``baudrate`` bits per second."""
        if baudrate <= 0:
            raise SimConfigError(f"baudrate must be positive, got {baudrate!r}")
        self._baudrate = int(baudrate)
        self._parser.reset()

    @property
    def byte_time(self) -> float:
        """Seconds per byte on the wire (10 bit times)."""
        return 10.0 / self._baudrate

    @property
    def rx_idle_timeout(self) -> float:
        """Idle gap after which a partial instruction packet is dropped, s."""
        if self._idle_override is not None:
            return self._idle_override
        return max(1.5e-3, 5.0 * self.byte_time)

    @property
    def pending(self) -> int:
        """Status bytes scheduled but not yet taken by the host."""
        return sum(len(seg.data) - seg.pos for seg in self._outbox)

    def available(self, t: float) -> int:
        """Status bytes that have reached the host by time ``t``."""
        n = 0
        for seg in self._outbox:
            if seg.arrival(seg.pos) > t:
                break
            k = seg.arrived(t)
            n += k - seg.pos
            if k < len(seg.data):
                break
        return n

    def arrival_time(self, count: int = 1) -> float | None:
        """Time at which the ``count``-th pending status byte reaches the host."""
        left = count
        for seg in self._outbox:
            rest = len(seg.data) - seg.pos
            if left <= rest:
                return seg.arrival(seg.pos + left - 1)
            left -= rest
        return None

    def next_packet_arrival(self) -> float | None:
        """Time the last byte of the first pending status packet reaches the host."""
        if not self._outbox:
            return None
        seg = self._outbox[0]
        return seg.arrival(len(seg.data) - 1)

    def receive(self, n: int, t: float) -> bytes:
        """Take up to ``n`` status bytes that have arrived by time ``t``."""
        out = bytearray()
        while self._outbox and len(out) < n:
            seg = self._outbox[0]
            k = seg.arrived(t)
            k = min(k, seg.pos + n - len(out))
            if k <= seg.pos:
                break
            out += seg.data[seg.pos : k]
            seg.pos = k
            if seg.pos >= len(seg.data):
                self._outbox.popleft()
            else:
                break
        return bytes(out)

    def clear_input(self, t: float) -> None:
        """The host flushed its receive buffer at ``t``: bytes arrived by then are gone."""
        while self._outbox:
            seg = self._outbox[0]
            k = seg.arrived(t)
            if k <= seg.pos:
                return
            seg.pos = k
            if seg.pos >= len(seg.data):
                self._outbox.popleft()
            else:
                return

    def transmit(self, data: bytes | bytearray | Sequence[int], t: float | None = None) -> float:
        """The host sends ``data`` starting at ``t`` (default now); return when it ends.

        Instructions complete as their last byte arrives and are executed then; their
        replies are scheduled on the wire.
        """
        data = bytes(data)
        now = self.clock.now() if t is None else t
        t_byte = self.byte_time
        start = max(now, self._host_free)
        self._collide(start)
        if self._parser.pending and start - self._last_rx > self.rx_idle_timeout:
            self._parser.reset()
        p_wire = self.faults.wire_corruption(start - self._epoch) if self.faults else 0.0
        if p_wire > 0.0:
            data = self._corrupt(data, p_wire, self._wire_rng)
        self.stats.host_bytes += len(data)
        for index, packet in self._parser.feed(data):
            self._execute(packet, start + (index + 1) * t_byte)
        end = start + len(data) * t_byte
        self._host_free = end
        self._last_rx = end
        return end

    def _collide(self, start: float) -> None:
        kept: deque[_Segment] = deque()
        for seg in self._outbox:
            if seg.arrival(len(seg.data) - 1) <= start:
                kept.append(seg)
                continue
            if seg.start >= start:
                self.stats.abandoned += 1  # not started yet: the servo hears a new packet
                continue
            k = max(seg.pos, seg.arrived(start))
            self.stats.collisions += 1
            if k > seg.pos:
                seg.data = seg.data[:k]
                kept.append(seg)
        self._outbox = kept
        self._bus_free = min(self._bus_free, start)

    def _corrupt(self, data: bytes, p: float, rng: random.Random) -> bytes:
        out = bytearray(data)
        for i in range(len(out)):
            if rng.random() < p:
                out[i] ^= 1 << rng.randrange(8)
                self.stats.corrupted_bytes += 1
        return bytes(out)

    def _send(self, servo: SimServo, packet: bytes, after: float, *, delay: bool = True) -> float:
        """Schedule ``packet`` from ``servo`` no earlier than ``after`` (+ its return delay)."""
        uid = servo.uid
        rng = self._rngs[uid]
        start = after
        if delay:
            start += servo.return_delay + self.processing_delay
        if self.faults:
            start += self.faults.delay(uid, after - self._epoch, rng)
        start = max(start, self._bus_free)
        end = start + len(packet) * self.byte_time
        self._bus_free = end
        if self.faults:
            if rng.random() < self.faults.probability("drop", uid, after - self._epoch):
                self.stats.dropped += 1
                return end
            p = self.faults.probability("corrupt", uid, after - self._epoch)
            if p > 0.0:
                packet = self._corrupt(packet, p, rng)
        self._outbox.append(_Segment(start, self.byte_time, packet))
        self.stats.status_packets += 1
        self.stats.servo_bytes += len(packet)
        return end

    def _status(self, servo: SimServo, reply_id: int, error: int, params: bytes, t: float) -> float:
        return self._send(servo, build_status(reply_id, servo.error_byte(error), params), t)

    # ------------------------------------------------------------------ execution
    def _listening(self, t: float) -> list[SimServo]:
        baud = self._baudrate
        return [
            s
            for s in self._servos
            if s.baudrate == baud and s.protocol_type == 2 and s.listening(t)
        ]

    def _execute(self, packet: InstructionPacket | CorruptPacket, t: float) -> None:
        self.advance(t)
        servos = self._listening(t)
        if isinstance(packet, CorruptPacket):
            self.stats.crc_errors += 1
            if packet.id != BROADCAST_ID:
                for s in servos:
                    if s.id == packet.id and _srl_allows(s, packet.instruction):
                        self._status(s, s.id, int(StatusError.CRC), b"", t)
                        break
            return
        self.stats.instructions += 1
        for s in servos:
            s.heard(t)  # any instruction packet feeds every listening servo's watchdog
        inst = packet.instruction
        if inst == Instruction.STATUS:
            return
        handler = _HANDLERS.get(inst)
        group = _GROUP_HANDLERS.get(inst)
        if group is not None:
            if packet.id == BROADCAST_ID:  # group instructions are broadcast only
                group(self, servos, packet.params, t)
            return
        if packet.id == BROADCAST_ID:
            targets = servos
        else:
            targets = [s for s in servos if s.id == packet.id or s.secondary_id == packet.id]
        if packet.id == BROADCAST_ID and inst == Instruction.PING:
            slot = 14 * self.byte_time  # one ping status packet
            for s in sorted(targets, key=lambda s: s.id):
                self._status(s, s.id, 0, s.ping_data(), t + s.id * (slot + s.return_delay))
            return
        cursor = t
        for s in targets:
            answers = packet.id != BROADCAST_ID and s.id == packet.id and _srl_allows(s, inst)
            if handler is None:
                err, params, after = int(StatusError.INSTRUCTION), b"", None
            else:
                err, params, after = handler(self, s, packet, t)
            if answers:
                cursor = self._status(s, packet.id, err, params, cursor)
            if after is not None:
                after(cursor)

    # each handler returns (error, params, action-after-reply)
    def _h_ping(self, s: SimServo, p: InstructionPacket, t: float) -> _Result:
        return 0, s.ping_data(), None

    def _h_read(self, s: SimServo, p: InstructionPacket, t: float) -> _Result:
        if len(p.params) != 4:
            return int(StatusError.DATA_LENGTH), b"", None
        address = p.params[0] | p.params[1] << 8
        length = p.params[2] | p.params[3] << 8
        err, data = s.read(address, length, t)
        if err and 0 < length <= _MAX_READ:
            data = bytes(length)
        return err, data, None

    def _h_write(self, s: SimServo, p: InstructionPacket, t: float) -> _Result:
        if len(p.params) < 3:
            return int(StatusError.DATA_LENGTH), b"", None
        address = p.params[0] | p.params[1] << 8
        if s.id != p.id and address < EEPROM_END:
            return int(StatusError.ACCESS), b"", None  # EEPROM is not writable via Secondary ID
        return s.write(address, p.params[2:], t), b"", None

    def _h_reg_write(self, s: SimServo, p: InstructionPacket, t: float) -> _Result:
        if len(p.params) < 3:
            return int(StatusError.DATA_LENGTH), b"", None
        address = p.params[0] | p.params[1] << 8
        if s.id != p.id and address < EEPROM_END:
            return int(StatusError.ACCESS), b"", None
        return s.reg_write(address, p.params[2:], t), b"", None

    def _h_action(self, s: SimServo, p: InstructionPacket, t: float) -> _Result:
        return s.action(t), b"", None

    def _h_reboot(self, s: SimServo, p: InstructionPacket, t: float) -> _Result:
        return 0, b"", lambda at: s.reboot(max(at, t))

    def _h_factory_reset(self, s: SimServo, p: InstructionPacket, t: float) -> _Result:
        if len(p.params) != 1:
            return int(StatusError.DATA_LENGTH), b"", None
        option = p.params[0]
        if p.id == BROADCAST_ID and option == 0xFF:
            return 0, b"", None  # refused: would give every servo ID 1
        if option not in (0xFF, 0x01, 0x02):
            return int(StatusError.DATA_RANGE), b"", None

        def reset(at: float) -> None:
            s.factory_reset(option, max(at, t))

        return 0, b"", reset

    def _h_clear(self, s: SimServo, p: InstructionPacket, t: float) -> _Result:
        return s.clear_multi_turn(p.params, t), b"", None

    # group instructions -----------------------------------------------------------
    def _g_sync_write(self, servos: list[SimServo], params: bytes, t: float) -> None:
        if len(params) < 4:
            return
        address = params[0] | params[1] << 8
        length = params[2] | params[3] << 8
        if length == 0 or (len(params) - 4) % (length + 1):
            return
        by_id = {s.id: s for s in servos}
        for k in range(4, len(params), length + 1):
            s = by_id.get(params[k])
            if s is not None:
                s.write(address, params[k + 1 : k + 1 + length], t)

    def _g_bulk_write(self, servos: list[SimServo], params: bytes, t: float) -> None:
        by_id = {s.id: s for s in servos}
        k = 0
        while k + 5 <= len(params):
            sid = params[k]
            address = params[k + 1] | params[k + 2] << 8
            length = params[k + 3] | params[k + 4] << 8
            data = params[k + 5 : k + 5 + length]
            if len(data) < length:
                return
            s = by_id.get(sid)
            if s is not None:
                s.write(address, data, t)
            k += 5 + length

    def _read_list(self, params: bytes, bulk: bool) -> list[tuple[int, int, int]] | None:
        if bulk:
            if not params or len(params) % 5:
                return None
            return [
                (params[k], params[k + 1] | params[k + 2] << 8, params[k + 3] | params[k + 4] << 8)
                for k in range(0, len(params), 5)
            ]
        if len(params) < 5:
            return None
        address = params[0] | params[1] << 8
        length = params[2] | params[3] << 8
        return [(sid, address, length) for sid in params[4:]]

    def _g_read(self, servos: list[SimServo], params: bytes, t: float, *, bulk: bool) -> None:
        items = self._read_list(params, bulk)
        if items is None:
            return
        by_id = {s.id: s for s in servos}
        inst = Instruction.BULK_READ if bulk else Instruction.SYNC_READ
        cursor = t
        for sid, address, length in items:
            s = by_id.get(sid)
            if s is None or not _srl_allows(s, inst):
                continue
            err, data = s.read(address, length, t)
            if err and 0 < length <= _MAX_READ:
                data = bytes(length)
            cursor = self._status(s, sid, err, data, cursor)

    def _g_fast_read(self, servos: list[SimServo], params: bytes, t: float, *, bulk: bool) -> None:
        items = self._read_list(params, bulk)
        if items is None:
            return
        by_id = {s.id: s for s in servos}
        inst = Instruction.FAST_BULK_READ if bulk else Instruction.FAST_SYNC_READ
        segments: list[tuple[int, int, bytes]] = []
        owners: list[SimServo] = []
        for sid, address, length in items:
            s = by_id.get(sid)
            if s is None or not _srl_allows(s, inst):
                break
            err, data = s.read(address, length, t)
            if err:
                data = bytes(length)
            if self.faults and self._rngs[s.uid].random() < self.faults.probability(
                "drop", s.uid, t - self._epoch
            ):
                self.stats.dropped += 1
                break
            segments.append((s.error_byte(err), sid, data))
            owners.append(s)
        if not owners:
            return
        declared = 1 + sum(length + 4 for _, _, length in items)
        frame = build_fast_frame(segments, declared_length=declared)
        if self.faults:
            # each servo's bytes are corrupted by its own stream
            out = bytearray(frame[:8])
            pos = 8
            for (_, _, data), s in zip(segments, owners, strict=True):
                chunk = frame[pos : pos + len(data) + 4]
                pos += len(chunk)
                p = self.faults.probability("corrupt", s.uid, t - self._epoch)
                out += self._corrupt(chunk, p, self._rngs[s.uid]) if p > 0.0 else chunk
            frame = bytes(out)
            first = owners[0]
            start = t + first.return_delay + self.processing_delay
            start += self.faults.delay(first.uid, t - self._epoch, self._rngs[first.uid])
        else:
            start = t + owners[0].return_delay + self.processing_delay
        start = max(start, self._bus_free)
        self._bus_free = start + len(frame) * self.byte_time
        self._outbox.append(_Segment(start, self.byte_time, frame))
        self.stats.status_packets += 1
        self.stats.servo_bytes += len(frame)


_Result = tuple[int, bytes, "Callable[[float], None] | None"]

if TYPE_CHECKING:
    from collections.abc import Callable

_HANDLERS: dict[int, Callable[[SimulatedChain, SimServo, InstructionPacket, float], _Result]] = {
    Instruction.PING: SimulatedChain._h_ping,
    Instruction.READ: SimulatedChain._h_read,
    Instruction.WRITE: SimulatedChain._h_write,
    Instruction.REG_WRITE: SimulatedChain._h_reg_write,
    Instruction.ACTION: SimulatedChain._h_action,
    Instruction.REBOOT: SimulatedChain._h_reboot,
    Instruction.FACTORY_RESET: SimulatedChain._h_factory_reset,
    Instruction.CLEAR: SimulatedChain._h_clear,
}

_GROUP_HANDLERS: dict[int, Callable[[SimulatedChain, list[SimServo], bytes, float], None]] = {
    Instruction.SYNC_WRITE: SimulatedChain._g_sync_write,
    Instruction.BULK_WRITE: SimulatedChain._g_bulk_write,
    Instruction.SYNC_READ: lambda c, s, p, t: c._g_read(s, p, t, bulk=False),
    Instruction.BULK_READ: lambda c, s, p, t: c._g_read(s, p, t, bulk=True),
    Instruction.FAST_SYNC_READ: lambda c, s, p, t: c._g_fast_read(s, p, t, bulk=False),
    Instruction.FAST_BULK_READ: lambda c, s, p, t: c._g_fast_read(s, p, t, bulk=True),
}
