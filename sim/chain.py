"""The simulated bus: a daisy chain of servos on one half-duplex line, on a clock.

The chain receives the host's bytes with their times, lets each servo's receive state
machine parse them, executes complete instructions at the instant their last byte
arrives, and schedules the status bytes on the wire with the times they reach the host.
Transports (:mod:`sim.inprocess`, :mod:`sim.pty`) only move bytes and read the clock.
The chain is family-independent: what the bytes mean is the servos' family's
(:class:`DeviceFamily`; Dynamixel Protocol 2.0 in :mod:`sim.dynamixel`), which parses them,
executes instructions and answers through :meth:`SimulatedChain.send`.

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

Examples
--------
>>> from drivers.dynamixel.protocol import build_instruction
>>> from sim.dynamixel import SimServo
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
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Protocol

from sim.clock import VirtualClock
from sim.errors import FaultSpecError, SimConfigError, UnknownServoError
from sim.faults import Faults, fault_rng

if TYPE_CHECKING:
    import random

    from drivers.clock import Clock
    from sim.hand import Hand
    from trajectory.config import JointConfig, RobotConfig

__all__ = [
    "ChainStats",
    "DeviceFamily",
    "DeviceParser",
    "SimDevice",
    "SimulatedChain",
    "family_for",
]


class SimDevice(Protocol):
    """One simulated servo, as the chain sees it (any family).

    The chain reads its identity and timing, integrates it up to each packet's time, and
    asks whether it hears the bus; everything else (memory, instructions) is the family's.
    """

    @property
    def uid(self) -> int:
        """Identity for faults and random streams (the ID it was built with)."""
        ...

    @property
    def id(self) -> int:
        """The ID it answers to now."""
        ...

    @property
    def baudrate(self) -> int:
        """Its bit rate, bit/s; it hears the host only at the same rate."""
        ...

    @property
    def return_delay(self) -> float:
        """Seconds between the end of an instruction and its reply."""
        ...

    def set_baudrate(self, baudrate: int) -> None: ...

    def start(self, t0: float, faults: Faults) -> None:
        """Join a chain at time ``t0`` (s) subject to ``faults``."""
        ...

    def advance(self, t: float) -> None:
        """Integrate up to time ``t`` (s)."""
        ...

    def listening(self, t: float) -> bool:
        """Whether it hears the bus at ``t`` (not rebooting, not silenced)."""
        ...


class DeviceParser(Protocol):
    """A device's receive state machine: bytes in, complete packets out."""

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a packet."""
        ...

    def feed(self, data: bytes) -> Sequence[tuple[int, object]]:
        """Consume ``data``; return ``(index of the packet's last byte in data, packet)``."""
        ...

    def reset(self) -> None:
        """Forget a partial packet (an idle gap on the wire)."""
        ...


class DeviceFamily(Protocol):
    """A servo family's device model: the one thing a new family adds to ``sim/``.

    The chain owns the wire (bytes, times, collisions, faults); the family parses
    (:meth:`new_parser`, with the family's codec from ``drivers/<family>/protocol.py``) and
    executes each complete packet (:meth:`execute`), answering through
    :meth:`SimulatedChain.send` / :meth:`SimulatedChain.send_frame`.
    """

    name: str

    def new_parser(self) -> DeviceParser: ...

    def execute(self, chain: SimulatedChain, packet: Any, t: float) -> None:
        """Execute ``packet`` whose last byte arrived at ``t`` (s)."""
        ...

    def check_config(self, config: RobotConfig) -> None:
        """Raise :class:`SimConfigError` if the family cannot simulate ``config``'s bus."""
        ...

    def device(
        self, joint: JointConfig, servo_angle: float, *, return_delay_time: int | None
    ) -> SimDevice:
        """The simulated servo of ``joint`` with its shaft at ``servo_angle`` rad."""
        ...


def family_for(name: str) -> DeviceFamily:
    """The device model of the config family ``name`` (``[bus] family``).

    Rule: family ``name`` is the folder ``sim/<name>/``, whose package names its
    :class:`DeviceFamily` class ``DEVICE_FAMILY``.
    """
    import importlib

    family: DeviceFamily = importlib.import_module(f"sim.{name}").DEVICE_FAMILY()
    return family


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
        n, start, t_byte = len(self.data), self.start, self.t_byte
        k = min(n, max(0, math.floor((t - start) / t_byte)))
        while k < n and start + (k + 1) * t_byte <= t:  # arrival(k) <= t
            k += 1
        while k > 0 and start + k * t_byte > t:  # arrival(k - 1) > t
            k -= 1
        return k


def _check_fault_ids(faults: Faults, ids: Sequence[int]) -> None:
    """Refuse a fault naming a servo that is not on the chain (it would never happen)."""
    if faults.buses:  # a chain is one bus: sim.multi.faults_by_bus splits a robot's faults
        raise FaultSpecError(
            f"faults {str(faults)!r} are addressed to bus {faults.buses[0]!r}; one chain is "
            "one bus: give them to a robot with [[buses]], or drop the 'BUS:' prefix"
        )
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
    servos : iterable of SimDevice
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
    family : DeviceFamily, optional
        The servos' device model (default Dynamixel Protocol 2.0,
        :class:`sim.dynamixel.DynamixelFamily`; :meth:`from_config` takes the config's
        ``[bus] family``, e.g. :class:`sim.feetech.FeetechFamily`).
    """

    def __init__(
        self,
        servos: Iterable[SimDevice],
        *,
        baudrate: int = 1_000_000,
        clock: Clock | None = None,
        faults: Faults | str | None = None,
        seed: int = 0,
        processing_delay: float = 0.0,
        rx_idle_timeout: float | None = None,
        family: DeviceFamily | None = None,
    ) -> None:
        if family is None:
            from sim.dynamixel.instructions import DynamixelFamily

            family = DynamixelFamily()
        self.family: DeviceFamily = family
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
            self._rngs[s.uid] = fault_rng(self.seed, f"servo:{s.uid}")
        self._wire_rng = fault_rng(self.seed, "wire")
        self._baudrate = int(baudrate)
        self._t_byte = 10.0 / self._baudrate
        self._parser = family.new_parser()
        self._outbox: deque[_Segment] = deque()
        self._host_free = -math.inf
        self._bus_free = -math.inf
        self._last_rx = -math.inf
        t0 = self.clock.now()
        self._epoch = t0
        #: Scripted shaft moves (:class:`sim.hand.Hand`), e.g. for calibration; None: none.
        self.hand: Hand | None = None
        for s in self._servos:
            s.start(t0, self.faults)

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
        family: DeviceFamily | None = None,
    ) -> SimulatedChain:
        """Build the chain a robot config describes (one servo per joint, plus its shadows).

        Joint angles map to ticks by ``servo_angle = direction * joint + offset`` with tick
        2048 = 0 rad. Joints start at 0 rad unless ``initial_positions`` (rad, per joint in
        config order or by name) says otherwise. ``return_delay_time`` (raw, 2 µs units)
        overrides the factory 250 on every servo.
        """
        if family is None:
            family = family_for(config.bus.family)
        family.check_config(config)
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
            servos.append(family.device(joint, servo_angle, return_delay_time=return_delay_time))
            # a shadow servo drives the same joint: its shaft turns the other way when the
            # config says it is mounted reversed
            mirrored = -servo_angle if getattr(joint, "shadow_reverse", False) else servo_angle
            for sid in getattr(joint, "shadow_ids", ()):
                shadow = replace(joint, id=sid, shadow_ids=(), shadow_reverse=False)
                servos.append(family.device(shadow, mirrored, return_delay_time=return_delay_time))
        return cls(
            servos,
            baudrate=config.bus.baudrate,
            clock=clock,
            faults=faults,
            seed=seed,
            family=family,
        )

    # ------------------------------------------------------------------ servos
    @property
    def servos(self) -> tuple[Any, ...]:
        """The servos in chain order."""
        return self._servos

    def servo(self, servo_id: int) -> Any:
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
        if self.hand:  # a scripted hand holds some shafts (sim.hand)
            self.hand.apply(self._servos, t - self._epoch)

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
        self._t_byte = 10.0 / self._baudrate
        self._parser.reset()

    @property
    def byte_time(self) -> float:
        """Seconds per byte on the wire (10 bit times)."""
        return self._t_byte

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

    def next_packet_arrival(self, within: float = 0.0) -> float | None:
        """Time the last byte of the first pending status packet reaches the host.

        With ``within`` > 0 (s): of the last pending packet that is complete no later than
        ``within`` after the first one (a transport handing a burst over in one piece).
        """
        if not self._outbox:
            return None
        first = self._outbox[0]
        end = first.arrival(len(first.data) - 1)
        limit = end + within
        for seg in self._outbox:
            seg_end = seg.arrival(len(seg.data) - 1)
            if seg_end > limit:
                break
            end = max(end, seg_end)
        return end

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
            self.family.execute(self, packet, start + (index + 1) * t_byte)
        end = start + len(data) * t_byte
        self._host_free = end
        self._last_rx = end
        return end

    def _collide(self, start: float) -> None:
        self._bus_free = min(self._bus_free, start)
        outbox = self._outbox
        if not outbox or outbox[-1].arrival(len(outbox[-1].data) - 1) <= start:
            return  # every reply is on the host's side of the wire already (the usual case)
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

    def _corrupt(self, data: bytes, p: float, rng: random.Random) -> bytes:
        out = bytearray(data)
        for i in range(len(out)):
            if rng.random() < p:
                out[i] ^= 1 << rng.randrange(8)
                self.stats.corrupted_bytes += 1
        return bytes(out)

    # ------------------------------------------------------------------ for the families
    def listening(self, t: float) -> list[Any]:
        """The servos that hear the host at ``t``: at its baud rate, listening, chain order."""
        baud = self._baudrate
        return [s for s in self._servos if s.baudrate == baud and s.listening(t)]

    def dropped(self, servo: SimDevice, t: float) -> bool:
        """Whether a ``drop`` fault swallows ``servo``'s reply at ``t`` (counted)."""
        if self.faults and self._rngs[servo.uid].random() < self.faults.probability(
            "drop", servo.uid, t - self._epoch
        ):
            self.stats.dropped += 1
            return True
        return False

    def send(self, servo: SimDevice, packet: bytes, after: float, *, delay: bool = True) -> float:
        """Schedule ``packet`` from ``servo`` no earlier than ``after`` (+ its return delay).

        Faults apply (latency, drop, corruption); replies queue behind each other on the
        wire. Returns when the packet's last byte is on the wire, s.
        """
        uid = servo.uid
        rng = self._rngs[uid]
        start = after
        if delay:
            start += servo.return_delay + self.processing_delay
        if self.faults:
            start += self.faults.delay(uid, after - self._epoch, rng)
        start = max(start, self._bus_free)
        t_byte = self._t_byte
        end = start + len(packet) * t_byte
        self._bus_free = end
        if self.faults:
            if rng.random() < self.faults.probability("drop", uid, after - self._epoch):
                self.stats.dropped += 1
                return end
            p = self.faults.probability("corrupt", uid, after - self._epoch)
            if p > 0.0:
                packet = self._corrupt(packet, p, rng)
        self._outbox.append(_Segment(start, t_byte, packet))
        stats = self.stats
        stats.status_packets += 1
        stats.servo_bytes += len(packet)
        return end

    def send_frame(self, head: bytes, parts: Sequence[tuple[SimDevice, bytes]], t: float) -> None:
        """Schedule one frame that several servos fill: ``head``, then each one's part.

        It starts after the first servo's return delay (and fault latency); each part is
        corrupted by its own servo's fault stream (Fast Sync/Bulk Read).
        """
        frame = head + b"".join(chunk for _, chunk in parts)
        first = parts[0][0]
        start = t + first.return_delay + self.processing_delay
        if self.faults:
            out = bytearray(head)
            for s, chunk in parts:
                p = self.faults.probability("corrupt", s.uid, t - self._epoch)
                out += self._corrupt(chunk, p, self._rngs[s.uid]) if p > 0.0 else chunk
            frame = bytes(out)
            start += self.faults.delay(first.uid, t - self._epoch, self._rngs[first.uid])
        start = max(start, self._bus_free)
        self._bus_free = start + len(frame) * self.byte_time
        self._outbox.append(_Segment(start, self.byte_time, frame))
        self.stats.status_packets += 1
        self.stats.servo_bytes += len(frame)
