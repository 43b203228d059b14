"""The Feetech STS bus, device side: instruction semantics over :class:`StsServo` objects.

:class:`FeetechFamily` is the :class:`~sim.chain.DeviceFamily` the chain talks to: it parses
with :mod:`drivers.feetech.protocol` and answers through the chain. :class:`StsDevices` runs
the same semantics without a chain (bytes in, status packets out), for tests and examples.

Instructions
    PING, READ, WRITE, REG WRITE, ACTION, SYNC READ, SYNC WRITE, RECOVERY (0x06), RESET
    (0x0A), OFSCAL (0x0B, 2-byte target position, firmware >= 3.10: the homing offset that
    makes Present Position read the target). Anything else is ignored without a reply.
    A packet with a bad checksum is ignored without a reply (STS has no checksum error bit).
Broadcast (0xFE)
    Every servo executes; only PING answers (each servo in an ID slot of ``slot_bytes``
    byte times, as LeRobot's broadcast scan expects). SYNC READ replies come in the order
    of the request's ID list, each after the previous one plus the servo's return delay
    (order: transcription only, unconfirmed); a silent servo is skipped.
Status return level (8)
    0: only PING and READ answer; 1: every instruction addressed to one ID answers. The
    level in force when the instruction arrives decides (the write that sets 0 answers).
Status ERR byte
    The protection bits (Status, 65) of the answering servo.

Examples
--------
>>> from drivers.feetech import protocol as p
>>> dev = StsDevices([StsServo(1), StsServo(2, initial_position=1024)])
>>> [(r.servo.id, r.data.hex(" ")) for r in dev.execute(p.read(2, 56, 2), 0.0)]
[(2, 'ff ff 02 04 00 00 04 f5')]
>>> dev.execute(p.write(1, 40, b"\\x01"), 0.0)[0].data.hex(" ")   # torque on: status
'ff ff 01 02 00 fc'
>>> dev.execute(p.write(p.BROADCAST_ID, 40, b"\\x01"), 0.0)       # broadcast: silence
[]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

from drivers.feetech import protocol as p
from drivers.feetech.control_table import MODELS
from sim.errors import SimConfigError
from sim.feetech.servo import StsServo

if TYPE_CHECKING:
    from sim.chain import SimulatedChain
    from trajectory.config import JointConfig, RobotConfig

__all__ = ["FeetechFamily", "Reply", "StsDevices", "run", "sts_chain"]


class Reply(NamedTuple):
    """A status packet a servo puts on the wire.

    Attributes
    ----------
    servo : StsServo
    data : bytes
        The whole status packet.
    after : float or None
        Earliest start (s, before the servo's return delay); None = right after the
        previous reply of the same instruction.
    then : callable or None
        Applied once the reply has gone out (an ID or baud-rate change), with that time.
    """

    servo: StsServo
    data: bytes
    after: float | None
    then: Callable[[float], None] | None = None


def run(
    frame: p.Frame | p.BadChecksum, t: float, servos: Sequence[StsServo], byte_time: float
) -> list[Reply]:
    """Execute one decoded frame at ``t`` on the listening ``servos``; return the replies.

    The servos must have heard the frame (:meth:`StsServo.heard`, or the chain integrated
    them up to ``t``). ``byte_time`` (s per byte at the bus rate) spaces the broadcast-PING
    slots.
    """
    if isinstance(frame, p.BadChecksum):
        return []
    inst, params = frame.instruction, frame.params
    if frame.id == p.BROADCAST_ID:
        return _broadcast(inst, params, t, servos, byte_time)
    targets = [s for s in servos if s.id == frame.id]
    if not targets:
        return []
    s = targets[0]
    answer = inst in (p.Instruction.PING, p.Instruction.READ) or s.status_return_level >= 1
    result = _unicast(s, inst, params, t)
    if result is None:
        return []
    payload, then = result
    if not answer:
        if then is not None:
            then(t)
        return []
    return [Reply(s, p.build_status(s.id, s.status, payload), t, then)]


_Result = tuple[bytes, "Callable[[float], None] | None"]


def _unicast(s: StsServo, inst: int, params: bytes, t: float) -> _Result | None:
    if inst == p.Instruction.PING:
        return b"", None
    if inst == p.Instruction.READ:
        return (s.read(params[0], params[1], t), None) if len(params) == 2 else None
    if inst in (p.Instruction.WRITE, p.Instruction.REG_WRITE):
        if len(params) < 2:
            return None
        if inst == p.Instruction.WRITE:
            return b"", s.write(params[0], params[1:], t)
        s.reg_write(params[0], params[1:], t)
        return b"", None
    if inst == p.Instruction.ACTION:
        return b"", s.action(t)
    if inst == p.Instruction.RESET:
        s.reset(t)
        return b"", None
    if inst == p.Instruction.RECOVERY:
        s.recovery(t)
        return b"", None
    if inst == p.Instruction.OFSCAL and s.firmware >= OFSCAL_FIRMWARE and len(params) == 2:
        s.ofscal(params[0] | params[1] << 8, t)
        return b"", None
    return None


#: First firmware with OFSCAL (P ``scservo_def.py``); older servos ignore it.
OFSCAL_FIRMWARE = (3, 10)


#: Byte times per ID slot of a broadcast PING reply (one 6-byte status packet).
PING_SLOT_BYTES = 6


def _broadcast(
    inst: int, params: bytes, t: float, servos: Sequence[StsServo], byte_time: float
) -> list[Reply]:
    if inst == p.Instruction.PING:
        slot = PING_SLOT_BYTES * byte_time
        return [
            Reply(s, p.build_status(s.id, s.status), t + s.id * (slot + s.return_delay))
            for s in sorted(servos, key=lambda s: s.id)
        ]
    if inst == p.Instruction.SYNC_READ:
        return _sync_read(params, t, servos)
    if inst == p.Instruction.SYNC_WRITE:
        _sync_write(params, t, servos)
        return []
    for s in servos:  # WRITE, REG WRITE, ACTION, RESET, RECOVERY to everyone, silently
        result = _unicast(s, inst, params, t)
        if result is not None and result[1] is not None:
            result[1](t)
    return []


def _sync_read(params: bytes, t: float, servos: Sequence[StsServo]) -> list[Reply]:
    if len(params) < 3:
        return []
    address, length = params[0], params[1]
    by_id = {s.id: s for s in servos}
    out: list[Reply] = []
    for sid in params[2:]:
        s = by_id.get(sid)
        if s is not None:
            data = s.read(address, length, t)
            out.append(Reply(s, p.build_status(sid, s.status, data), None if out else t))
    return out


def _sync_write(params: bytes, t: float, servos: Sequence[StsServo]) -> None:
    if len(params) < 2:
        return
    address, length = params[0], params[1]
    if length == 0 or (len(params) - 2) % (length + 1):
        return
    by_id = {s.id: s for s in servos}
    for k in range(2, len(params), length + 1):
        s = by_id.get(params[k])
        if s is not None:
            then = s.write(address, params[k + 1 : k + 1 + length], t)
            if then is not None:
                then(t)


class _Parser:
    """The chain's parser interface over :class:`drivers.feetech.protocol.FrameDecoder`."""

    def __init__(self) -> None:
        self._decoder = p.FrameDecoder(status=False)

    @property
    def pending(self) -> int:
        return self._decoder.pending

    def reset(self) -> None:
        self._decoder.reset()

    def feed(self, data: bytes) -> list[tuple[int, p.Frame | p.BadChecksum]]:
        frames = self._decoder.feed(data)
        return list(zip(self._decoder.end_indices, frames, strict=True))


class FeetechFamily:
    """The STS device model as a :class:`sim.chain.DeviceFamily` (``family = "feetech"``).

    Parameters
    ----------
    return_delay : float or None
        Reply delay of every servo it builds, s (None: Return Delay register × 2 µs).
    speed_unit : float, optional
        step/s per speed unit of the servos it builds (default the official SDK's 50).
    """

    name = "feetech"

    def __init__(self, *, return_delay: float | None = None, speed_unit: float | None = None):
        self.return_delay = return_delay
        self.speed_unit = speed_unit

    def new_parser(self) -> _Parser:
        """A receive state machine for instruction packets."""
        return _Parser()

    def execute(self, chain: SimulatedChain, packet: p.Frame | p.BadChecksum, t: float) -> None:
        """Execute ``packet`` at ``t`` and schedule the replies on ``chain``'s wire."""
        chain.advance(t)
        servos = [s for s in chain.listening(t) if isinstance(s, StsServo)]
        if isinstance(packet, p.BadChecksum):
            chain.stats.crc_errors += 1
            return
        chain.stats.instructions += 1
        cursor = t
        for reply in run(packet, t, servos, chain.byte_time):
            start = cursor if reply.after is None else reply.after
            cursor = chain.send(reply.servo, reply.data, start)
            if reply.then is not None:
                reply.then(cursor)

    def check_config(self, config: RobotConfig) -> None:
        """Refuse a config whose bus is not Feetech or whose models are not STS."""
        if config.bus.family != self.name:
            raise SimConfigError(
                f"config {config.name!r}: bus family {config.bus.family!r} is not 'feetech'"
            )
        for j in config.joints:
            if j.model not in MODELS:
                raise SimConfigError(
                    f"joint {j.name!r}: model {j.model!r} is not a simulated Feetech model; "
                    f"known: {', '.join(MODELS)}"
                )

    def device(
        self, joint: JointConfig, servo_angle: float, *, return_delay_time: int | None = None
    ) -> StsServo:
        """The simulated servo of ``joint`` with its shaft at ``servo_angle`` rad."""
        kwargs: dict[str, Any] = {}
        if self.speed_unit is not None:
            kwargs["speed_unit"] = self.speed_unit
        servo = StsServo(
            joint.id,
            joint.model,
            initial_position=2048.0 + servo_angle * 4096.0 / (2.0 * math.pi),
            return_delay=self.return_delay,
            **kwargs,
        )
        if return_delay_time is not None:
            servo.set("return_delay", return_delay_time)
        return servo


class StsDevices:
    """The instruction semantics without a chain: bytes in, status packets out.

    Parameters
    ----------
    servos : iterable of StsServo
        Distinct IDs.
    byte_time : float
        s per byte (default 10 µs, 1 Mbps), for the broadcast-PING slots.
    """

    def __init__(self, servos: Iterable[StsServo], *, byte_time: float = 10e-6) -> None:
        self.servos = tuple(servos)
        ids = [s.id for s in self.servos]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise SimConfigError(f"servo IDs must be distinct; duplicated: {dup}")
        self.byte_time = float(byte_time)
        self._decoder = p.FrameDecoder(status=False)

    def execute(self, data: bytes, t: float) -> list[Reply]:
        """Decode ``data`` (whole packets) and run each at ``t``; return the replies."""
        out: list[Reply] = []
        for frame in self._decoder.feed(data):
            servos = [s for s in self.servos if s.listening(t)]
            if not isinstance(frame, p.BadChecksum):
                for s in servos:
                    s.heard(t)
            out += run(frame, t, servos, self.byte_time)
        return out


def sts_chain(servos: Iterable[StsServo], **options: Any) -> SimulatedChain:
    """A :class:`sim.chain.SimulatedChain` of STS servos; ``options`` go to the chain.

    Examples
    --------
    >>> import scservo_sdk as sdk
    >>> from sim.inprocess import InProcessPort
    >>> port = InProcessPort(sts_chain([StsServo(1), StsServo(2)]))
    >>> port.openPort()
    True
    >>> sdk.PacketHandler(0).ping(port, 2)
    (777, 0, 0)
    """
    from sim.chain import SimulatedChain

    return SimulatedChain(servos, family=FeetechFamily(), **options)
