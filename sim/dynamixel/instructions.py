"""How a simulated Dynamixel chain executes Protocol 2.0 packets: the device model's bus side.

:class:`DynamixelFamily` is what :class:`~sim.chain.SimulatedChain` talks to (see
:class:`~sim.chain.DeviceFamily`): it builds the receive parser (the one codec,
:mod:`drivers.dynamixel.protocol`), executes each instruction on the servos it concerns
(:class:`~sim.dynamixel.servo.SimServo`) and hands the status packets to the chain, which
puts them on the wire with their timing. The rules (Status Return Level, Secondary ID,
broadcast pings in ID slots, failed reads carrying zero bytes, CRC error statuses):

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
    EEPROM; the primary ID wins when both match (e-Manual). That holds for a Sync Write's
    or Bulk Write's part addressed to the Secondary ID too (a "shadow" servo follows the
    goals written to its primary), while a Sync, Bulk or Fast Read is answered only by
    the servo whose own ID is listed: a shadow answers for itself, never for its primary.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from drivers.dynamixel.control_table import EEPROM_END
from drivers.dynamixel.protocol import (
    BROADCAST_ID,
    CorruptFrame,
    Instruction,
    InstructionPacket,
    PacketParser,
    StatusErrorCode,
    build_fast_frame,
    build_status,
)
from drivers.dynamixel.units import POSITION_CENTER, POSITION_UNIT
from sim.dynamixel.servo import SimServo
from sim.errors import SimConfigError

if TYPE_CHECKING:
    from sim.chain import SimulatedChain
    from trajectory.config import JointConfig, RobotConfig

__all__ = ["DynamixelFamily"]

#: Bytes of a fast-read frame before the first servo's part (header, ID, LEN, 0x55).
_FAST_HEAD = 8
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


def _srl_allows(servo: SimServo, instruction: int) -> bool:
    level = servo.status_return_level
    if instruction == Instruction.PING:
        return True
    if instruction in _READS:
        return level >= 1
    return level >= 2


class DynamixelFamily:
    """The Dynamixel Protocol 2.0 device model, as the chain sees it (stateless)."""

    name = "dynamixel"

    def new_parser(self) -> PacketParser:
        """A servo's receive state machine for instruction packets."""
        return PacketParser()

    def execute(
        self, chain: SimulatedChain, packet: InstructionPacket | CorruptFrame, t: float
    ) -> None:
        """Execute ``packet``, whose last byte arrived at ``t``, on the chain's servos."""
        _execute(chain, packet, t)

    def check_config(self, config: RobotConfig) -> None:
        """Refuse a config this model cannot simulate (Protocol 1.0)."""
        if config.bus.protocol != 2:
            raise SimConfigError(
                f"config {config.name!r}: bus protocol {config.bus.protocol} is not simulated; "
                "the simulated chain speaks Dynamixel Protocol 2.0 only"
            )

    def device(
        self, joint: JointConfig, servo_angle: float, *, return_delay_time: int | None
    ) -> SimServo:
        """The simulated servo of ``joint``, its shaft at ``servo_angle`` rad."""
        return SimServo(
            joint.id,
            joint.model,
            initial_position=POSITION_CENTER + servo_angle / POSITION_UNIT,
            return_delay_time=return_delay_time,
        )


def _status(
    chain: SimulatedChain, servo: SimServo, reply_id: int, error: int, params: bytes, t: float
) -> float:
    return chain.send(servo, build_status(reply_id, servo.error_byte(error), params), t)


def _listening(chain: SimulatedChain, t: float) -> list[SimServo]:
    """The servos that hear the host at ``t``: the chain's, if they speak Protocol 2.0."""
    return [s for s in chain.listening(t) if isinstance(s, SimServo) and s.memory[13] == 2]


def _execute(chain: SimulatedChain, packet: InstructionPacket | CorruptFrame, t: float) -> None:
    chain.advance(t)  # every servo integrated up to t: what follows executes at t
    servos = _listening(chain, t)
    if isinstance(packet, CorruptFrame):
        chain.stats.crc_errors += 1
        if packet.id != BROADCAST_ID:
            for s in servos:
                if s.id == packet.id and _srl_allows(s, packet.instruction):
                    _status(chain, s, s.id, int(StatusErrorCode.CRC), b"", t)
                    break
        return
    chain.stats.instructions += 1
    for s in servos:  # any instruction packet feeds every listening servo's watchdog
        s._last_heard = t  # what heard(t) does for a servo already integrated up to t
    inst = packet.instruction
    if inst == Instruction.STATUS:
        return
    handler = _HANDLERS.get(inst)
    group = _GROUP_HANDLERS.get(inst)
    if group is not None:
        if packet.id == BROADCAST_ID:  # group instructions are broadcast only
            group(chain, servos, packet.params, t)
        return
    if packet.id == BROADCAST_ID:
        targets = servos
    else:
        targets = [s for s in servos if s.id == packet.id or s.secondary_id == packet.id]
    if packet.id == BROADCAST_ID and inst == Instruction.PING:
        slot = 14 * chain.byte_time  # one ping status packet
        for s in sorted(targets, key=lambda s: s.id):
            _status(chain, s, s.id, 0, s.ping_data(), t + s.id * (slot + s.return_delay))
        return
    cursor = t
    for s in targets:
        answers = packet.id != BROADCAST_ID and s.id == packet.id and _srl_allows(s, inst)
        if handler is None:
            err, params, after = int(StatusErrorCode.INSTRUCTION), b"", None
        else:
            err, params, after = handler(chain, s, packet, t)
        if answers:
            cursor = _status(chain, s, packet.id, err, params, cursor)
        if after is not None:
            after(cursor)


# each handler returns (error, params, action-after-reply)
def _h_ping(chain: SimulatedChain, s: SimServo, p: InstructionPacket, t: float) -> _Result:
    return 0, s.ping_data(), None


def _h_read(chain: SimulatedChain, s: SimServo, p: InstructionPacket, t: float) -> _Result:
    if len(p.params) != 4:
        return int(StatusErrorCode.DATA_LENGTH), b"", None
    address = p.params[0] | p.params[1] << 8
    length = p.params[2] | p.params[3] << 8
    err, data = s.read(address, length, t)
    if err and 0 < length <= _MAX_READ:
        data = bytes(length)
    return err, data, None


def _h_write(chain: SimulatedChain, s: SimServo, p: InstructionPacket, t: float) -> _Result:
    if len(p.params) < 3:
        return int(StatusErrorCode.DATA_LENGTH), b"", None
    address = p.params[0] | p.params[1] << 8
    if s.id != p.id and address < EEPROM_END:
        return int(StatusErrorCode.ACCESS), b"", None  # EEPROM is not writable via Secondary ID
    return s.write(address, p.params[2:], t), b"", None


def _h_reg_write(chain: SimulatedChain, s: SimServo, p: InstructionPacket, t: float) -> _Result:
    if len(p.params) < 3:
        return int(StatusErrorCode.DATA_LENGTH), b"", None
    address = p.params[0] | p.params[1] << 8
    if s.id != p.id and address < EEPROM_END:
        return int(StatusErrorCode.ACCESS), b"", None
    return s.reg_write(address, p.params[2:], t), b"", None


def _h_action(chain: SimulatedChain, s: SimServo, p: InstructionPacket, t: float) -> _Result:
    return s.action(t), b"", None


def _h_reboot(chain: SimulatedChain, s: SimServo, p: InstructionPacket, t: float) -> _Result:
    return 0, b"", lambda at: s.reboot(max(at, t))


def _h_factory_reset(chain: SimulatedChain, s: SimServo, p: InstructionPacket, t: float) -> _Result:
    if len(p.params) != 1:
        return int(StatusErrorCode.DATA_LENGTH), b"", None
    option = p.params[0]
    if p.id == BROADCAST_ID and option == 0xFF:
        return 0, b"", None  # refused: would give every servo ID 1
    if option not in (0xFF, 0x01, 0x02):
        return int(StatusErrorCode.DATA_RANGE), b"", None

    def reset(at: float) -> None:
        s.factory_reset(option, max(at, t))

    return 0, b"", reset


def _h_clear(chain: SimulatedChain, s: SimServo, p: InstructionPacket, t: float) -> _Result:
    return s.clear_multi_turn(p.params, t), b"", None


# group instructions -----------------------------------------------------------
def _g_sync_write(chain: SimulatedChain, servos: list[SimServo], params: bytes, t: float) -> None:
    if len(params) < 4:
        return
    address = params[0] | params[1] << 8
    length = params[2] | params[3] << 8
    if length == 0 or (len(params) - 4) % (length + 1):
        return
    # a RAM write cannot change an ID (EEPROM), so who executes each part is known up front
    by_id = _ram_targets(servos) if address >= EEPROM_END else None
    for k in range(4, len(params), length + 1):
        data = params[k + 1 : k + 1 + length]
        targets = by_id.get(params[k], ()) if by_id is not None else servos
        for s in targets:
            if by_id is not None or s.id == params[k]:
                s.write(address, data, t)


def _ram_targets(servos: list[SimServo]) -> dict[int, list[SimServo]]:
    """Per ID, who executes a sync/bulk write's RAM part for it, in chain order: the servo
    with that ID and every servo whose Secondary ID it is. (An EEPROM part is executed by
    the ID only: a Secondary ID cannot write EEPROM.)"""
    by_id: dict[int, list[SimServo]] = {}
    for s in servos:
        mem = s.memory
        by_id.setdefault(mem[7], []).append(s)
        if mem[12] != mem[7]:
            by_id.setdefault(mem[12], []).append(s)
    return by_id


def _g_bulk_write(chain: SimulatedChain, servos: list[SimServo], params: bytes, t: float) -> None:
    k = 0
    while k + 5 <= len(params):
        sid = params[k]
        address = params[k + 1] | params[k + 2] << 8
        length = params[k + 3] | params[k + 4] << 8
        data = params[k + 5 : k + 5 + length]
        if len(data) < length:
            return
        if address >= EEPROM_END:
            for s in _ram_targets(servos).get(sid, ()):
                s.write(address, data, t)
        else:
            for s in servos:
                if s.id == sid:
                    s.write(address, data, t)
        k += 5 + length


def _read_list(params: bytes, bulk: bool) -> list[tuple[int, int, int]] | None:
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


def _read_targets(
    servos: list[SimServo], params: bytes, bulk: bool, bulk_inst: int, sync_inst: int
) -> list[tuple[SimServo | None, int, int, int]] | None:
    """``(servo, id, address, length)`` per ID a group read asks, or None for bad params.

    ``servo`` is None where no servo has the ID or its Status Return Level keeps it silent
    for this instruction (``bulk_inst`` when ``bulk``, else ``sync_inst``).
    """
    items = _read_list(params, bulk)
    if items is None:
        return None
    by_id = {s.id: s for s in servos}
    inst = bulk_inst if bulk else sync_inst
    out: list[tuple[SimServo | None, int, int, int]] = []
    for sid, address, length in items:
        s = by_id.get(sid)
        out.append((s if s is not None and _srl_allows(s, inst) else None, sid, address, length))
    return out


def _g_read(
    chain: SimulatedChain, servos: list[SimServo], params: bytes, t: float, *, bulk: bool
) -> None:
    items = _read_targets(servos, params, bulk, Instruction.BULK_READ, Instruction.SYNC_READ)
    if items is None:
        return
    cursor = t
    for s, sid, address, length in items:
        if s is None:
            continue
        err, data = s.read(address, length, t)
        if err and 0 < length <= _MAX_READ:
            data = bytes(length)
        cursor = _status(chain, s, sid, err, data, cursor)


def _g_fast_read(
    chain: SimulatedChain, servos: list[SimServo], params: bytes, t: float, *, bulk: bool
) -> None:
    items = _read_targets(
        servos, params, bulk, Instruction.FAST_BULK_READ, Instruction.FAST_SYNC_READ
    )
    if items is None:
        return
    segments: list[tuple[int, int, bytes]] = []
    owners: list[SimServo] = []
    for s, sid, address, length in items:
        if s is None:
            break
        err, data = s.read(address, length, t)
        if err:
            data = bytes(length)
        if chain.dropped(s, t):
            break
        segments.append((s.error_byte(err), sid, data))
        owners.append(s)
    if not owners:
        return
    declared = 1 + sum(length + 4 for _, _, _, length in items)
    frame = build_fast_frame(segments, declared_length=declared)
    parts: list[tuple[SimServo, bytes]] = []
    pos = _FAST_HEAD
    for (_, _, data), s in zip(segments, owners, strict=True):
        parts.append((s, frame[pos : pos + len(data) + 4]))
        pos += len(data) + 4
    chain.send_frame(frame[:_FAST_HEAD], parts, t)


_Result = tuple[int, bytes, Callable[[float], None] | None]

_HANDLERS: dict[int, Callable[[SimulatedChain, SimServo, InstructionPacket, float], _Result]] = {
    Instruction.PING: _h_ping,
    Instruction.READ: _h_read,
    Instruction.WRITE: _h_write,
    Instruction.REG_WRITE: _h_reg_write,
    Instruction.ACTION: _h_action,
    Instruction.REBOOT: _h_reboot,
    Instruction.FACTORY_RESET: _h_factory_reset,
    Instruction.CLEAR: _h_clear,
}

_GROUP_HANDLERS: dict[int, Callable[[SimulatedChain, list[SimServo], bytes, float], None]] = {
    Instruction.SYNC_WRITE: _g_sync_write,
    Instruction.BULK_WRITE: _g_bulk_write,
    Instruction.SYNC_READ: lambda c, s, p, t: _g_read(c, s, p, t, bulk=False),
    Instruction.BULK_READ: lambda c, s, p, t: _g_read(c, s, p, t, bulk=True),
    Instruction.FAST_SYNC_READ: lambda c, s, p, t: _g_fast_read(c, s, p, t, bulk=False),
    Instruction.FAST_BULK_READ: lambda c, s, p, t: _g_fast_read(c, s, p, t, bulk=True),
}
