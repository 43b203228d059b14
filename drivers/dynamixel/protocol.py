"""Dynamixel Protocol 2.0, I/O-free: the one codec of the driver and the simulator.

Constants and enums of the wire format (header, IDs, instruction codes, status error
numbers and the ERR byte's alert bit), CRC, byte stuffing, instruction and status packet
building, and the device side's receive state machine. Nothing here does I/O; the
driver (``drivers.dynamixel.bus``) and the simulated servos (``sim.dynamixel``) both use it.

Instruction packet: ``FF FF FD 00 | ID | LEN_L LEN_H | INST | P1..Pn | CRC_L CRC_H`` with
``LEN = n + 3``; status packet: ``FF FF FD 00 | ID | LEN | 55 | ERR | P1..Pn | CRC`` with
``LEN = n + 4``. The CRC is CRC-16/BUYPASS (polynomial 0x8005, init 0, no reflection)
over every byte before it, computed *after* byte stuffing. Stuffing inserts an extra
``FD`` after every ``FF FF FD`` found from the instruction byte on (the two bytes before
may belong to the length field), and ``LEN`` counts the stuffed bytes.

Parsing (:class:`PacketParser`) behaves like a servo's receive state machine:

* Header search skips anything that is not ``FF FF FD 00`` (``FF FF FD FD`` is stuffed data).
* An ID byte of 0xFD or 0xFF (never used as IDs), or a length field below 3 or above
  :data:`MAX_PACKET_LENGTH`, cannot be a packet: the parser drops the first header byte
  and searches again (e-Manual reception order: header, then a valid ID, then LEN bytes).
* Once a plausible header and length are seen, the parser consumes exactly that many bytes.
  A CRC mismatch yields a :class:`CorruptFrame` (the chain decides whether to answer with
  a CRC Error status); the bytes are consumed either way.
* A partial packet waits for more bytes; the chain resets the parser after an idle gap on
  the wire (see ``sim.chain``), which is how a real servo recovers from a truncated packet.

Examples
--------
>>> f"{crc16(b'123456789'):04X}"
'FEE8'
>>> build_instruction(1, 0x01).hex(" ")
'ff ff fd 00 01 03 00 01 19 4e'
>>> p = PacketParser()
>>> [type(x).__name__ for _, x in p.feed(build_instruction(1, 0x01))]
['InstructionPacket']
>>> stuffed = build_instruction(1, 0x03, bytes([116, 0, 0x07, 0xFF, 0xFF, 0xFD]))
>>> b"\\xff\\xff\\xfd\\xfd" in stuffed
True
>>> p.feed(stuffed)[0][1].params.hex(" ")
'74 00 07 ff ff fd'
"""

from __future__ import annotations

import enum
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from drivers.sync_write import FieldTemplate, append_blocks

__all__ = [
    "ALERT_BIT",
    "BROADCAST_ID",
    "ERROR_MASK",
    "HEADER",
    "MAX_ID",
    "MAX_PACKET_LENGTH",
    "PKT_ERROR",
    "PKT_ID",
    "PKT_INSTRUCTION",
    "PKT_LENGTH",
    "PKT_PARAMETERS",
    "STATUS",
    "CorruptFrame",
    "Instruction",
    "InstructionPacket",
    "PacketParser",
    "StatusErrorCode",
    "SyncWriteTemplate",
    "add_stuffing",
    "build_fast_frame",
    "build_instruction",
    "build_status",
    "crc16",
    "fast_frame_in_order",
    "find_fast_frame",
    "remove_stuffing",
    "sync_write_params",
]

HEADER = b"\xff\xff\xfd\x00"
#: Highest unicast ID (0xFC).
MAX_ID = 252
#: Broadcast ID (0xFE): every servo executes, only pings, sync and bulk reads answer.
BROADCAST_ID = 0xFE
#: Instruction byte of a status packet.
STATUS = 0x55
#: Alert flag (bit 7) of a status packet's ERR byte: Hardware Error Status is non-zero.
ALERT_BIT = 0x80
#: Bits 0-6 of a status packet's ERR byte: the :class:`StatusErrorCode`.
ERROR_MASK = 0x7F
#: Byte offsets in a packet: ID, LEN (2 bytes, little-endian), instruction, status ERR
#: byte, first parameter of a status packet.
PKT_ID = 4
PKT_LENGTH = 5
PKT_INSTRUCTION = 7
PKT_ERROR = 8
PKT_PARAMETERS = 9
#: Largest LEN field a servo accepts (the SDK's own TX/RX buffers are 1024 bytes).
MAX_PACKET_LENGTH = 1024 - 7


class Instruction(enum.IntEnum):
    """Protocol 2.0 instruction codes."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    BACKUP = 0x20
    STATUS = STATUS
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class StatusErrorCode(enum.IntEnum):
    """Error number in bits 0-6 of a status packet's ERR byte (bit 7 is the alert flag).

    Examples
    --------
    >>> StatusErrorCode(7).message, StatusErrorCode((ALERT_BIT | 3) & ERROR_MASK).message
    ('access error', 'CRC error')
    """

    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7

    @property
    def message(self) -> str:
        """The e-Manual's name of the error, e.g. ``"data range error"``."""
        if self is StatusErrorCode.RESULT_FAIL:
            return "result fail"
        if self is StatusErrorCode.CRC:
            return "CRC error"
        return f"{self.name.lower().replace('_', ' ')} error"


def _make_table() -> tuple[int, ...]:
    """The CRC's definition: per byte value, the register after shifting it in bit by bit
    (polynomial 0x8005, MSB first) from a zero register."""
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


#: Whether a 16-bit word in memory holds its first byte low (then :data:`_WORD_TABLE` and
#: the register in :func:`crc16` are byte-swapped).
_SWAPPED = sys.byteorder == "little"


def _make_word_table(table: Sequence[int]) -> tuple[int, ...]:
    """Per 16-bit word as it lies in memory (native order), the step of :func:`crc16` over
    its two bytes from a register holding 0: two steps of ``table``, in the register form
    of :func:`crc16` (byte-swapped where :data:`_SWAPPED`).

    Feeding bytes ``b0 b1`` to register ``c`` equals feeding them to a zero register after
    XOR-ing ``c`` into them (the register shifts one byte out per step), so one lookup of
    ``c ^ (b0 << 8 | b1)`` does both steps.
    """
    out = [0] * 65536
    for b0 in range(256):  # the word's first byte on the wire
        first = table[b0]
        high = (first << 8) & 0xFFFF
        for b1 in range(256):
            step = high ^ table[(first >> 8) ^ b1]
            if _SWAPPED:  # in memory b0 is the low byte; the register form is swapped too
                out[b0 | (b1 << 8)] = ((step & 0xFF) << 8) | (step >> 8)
            else:
                out[(b0 << 8) | b1] = step
    return tuple(out)


_CRC_TABLE = _make_table()
_WORD_TABLE = _make_word_table(_CRC_TABLE)


def crc16(data: bytes | bytearray | memoryview | Sequence[int], crc: int = 0) -> int:
    """CRC-16/BUYPASS of ``data``, continuing from ``crc`` (0 to start).

    Byte by byte it is ``crc = ((crc << 8) ^ T[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF`` with the
    table of :func:`_make_table`; this takes two bytes a step (one lookup in the word table
    derived from it, :func:`_make_word_table`), the first byte alone when the length is odd.

    Parameters
    ----------
    data : bytes-like or sequence of int
        Bytes to cover.
    crc : int, optional
        Running CRC to continue from.

    Returns
    -------
    int
        The 16-bit CRC; it goes on the wire low byte first.
    """
    view = memoryview(data if isinstance(data, (bytes, bytearray, memoryview)) else bytes(data))
    if len(view) & 1:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ view[0]) & 0xFF]) & 0xFFFF
        view = view[1:]
    words = _WORD_TABLE
    if _SWAPPED:
        crc = ((crc & 0xFF) << 8) | (crc >> 8)
    for w in view.cast("H"):
        crc = words[crc ^ w]
    if _SWAPPED:
        crc = ((crc & 0xFF) << 8) | (crc >> 8)
    return crc


def add_stuffing(packet: bytes | bytearray) -> bytes:
    """Stuff a packet given *without* its CRC and fix its LEN field.

    ``packet`` is header, ID, LEN (two bytes, value ignored: recomputed), instruction and
    parameters. Returns the stuffed bytes with LEN = stuffed body + 2 (the CRC to come).
    """
    out = bytearray(packet[:7])
    for i in range(7, len(packet)):
        b = packet[i]
        out.append(b)
        if b == 0xFD and packet[i - 1] == 0xFF and packet[i - 2] == 0xFF:
            out.append(0xFD)
    length = len(out) - 7 + 2
    out[5] = length & 0xFF
    out[6] = length >> 8
    return bytes(out)


def remove_stuffing(packet: bytes | bytearray) -> bytes:
    """Undo byte stuffing of a whole packet (CRC included) and fix its LEN field."""
    out = bytearray(packet[:7])
    end = len(packet) - 2
    i = 7
    while i < end:
        b = packet[i]
        out.append(b)
        if (
            b == 0xFD
            and i + 1 < end
            and packet[i + 1] == 0xFD
            and packet[i - 1] == 0xFF
            and packet[i - 2] == 0xFF
        ):
            i += 1  # skip the inserted FD
        i += 1
    out += packet[end:]
    length = len(out) - 7
    out[5] = length & 0xFF
    out[6] = length >> 8
    return bytes(out)


def _finish(unstuffed_without_crc: bytes | bytearray, stuff: bool) -> bytes:
    body = add_stuffing(unstuffed_without_crc) if stuff else bytes(unstuffed_without_crc)
    if not stuff:
        length = len(body) - 7 + 2
        body = body[:5] + bytes((length & 0xFF, length >> 8)) + body[7:]
    crc = crc16(body)
    return body + bytes((crc & 0xFF, crc >> 8))


def build_instruction(
    servo_id: int, instruction: int, params: bytes | Sequence[int] = b""
) -> bytes:
    """Encode an instruction packet (stuffed, with CRC) as a host would send it."""
    return _finish(HEADER + bytes((servo_id, 0, 0, instruction)) + bytes(params), stuff=True)


def build_status(servo_id: int, error: int, params: bytes | Sequence[int] = b"") -> bytes:
    """Encode a status packet (stuffed, with CRC) as a servo sends it."""
    return _finish(HEADER + bytes((servo_id, 0, 0, STATUS, error)) + bytes(params), stuff=True)


def build_fast_frame(
    segments: Iterable[tuple[int, int, bytes]], *, declared_length: int | None = None
) -> bytes:
    """Encode the one-frame reply of Fast Sync Read / Fast Bulk Read.

    ``FF FF FD 00 FE LEN 55`` then ``[ERR ID DATA CRC2]`` per servo, no byte stuffing; each
    CRC covers the frame from the header to the end of that servo's data, so the last one
    is the packet CRC. LEN counts every segment that *should* be there.

    Parameters
    ----------
    segments : iterable of (error, id, data)
        The servos' contributions in order.
    declared_length : int, optional
        LEN field to send instead of the one ``segments`` imply: a chain whose servo stays
        silent still announces the full frame, which then arrives truncated.
    """
    segs = list(segments)
    length = 1 + sum(len(d) + 4 for _, _, d in segs)
    if declared_length is not None:
        length = declared_length
    out = bytearray(HEADER + bytes((BROADCAST_ID, length & 0xFF, length >> 8, STATUS)))
    crc = crc16(out)
    for err, sid, data in segs:
        chunk = bytes((err, sid)) + bytes(data)
        out += chunk
        crc = crc16(chunk, crc)
        out += bytes((crc & 0xFF, crc >> 8))
        crc = crc16(out[-2:], crc)
    return bytes(out)


@dataclass(frozen=True)
class InstructionPacket:
    """A received instruction with a valid CRC; ``params`` are un-stuffed."""

    id: int
    instruction: int
    params: bytes


@dataclass(frozen=True)
class CorruptFrame:
    """A received packet whose CRC did not match (ID and instruction as received)."""

    id: int
    instruction: int


class PacketParser:
    """Incremental receive state machine for instruction packets.

    Feed it bytes as they cross the wire; it returns every packet completed by them,
    with the index (in the fed chunk) of the packet's last byte.
    """

    __slots__ = ("_buf", "_stats_discarded")

    def __init__(self) -> None:
        self._buf = bytearray()
        self._stats_discarded = 0

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a packet (or a header)."""
        return len(self._buf)

    @property
    def discarded(self) -> int:
        """Bytes dropped so far while searching for a header."""
        return self._stats_discarded

    def reset(self) -> None:
        """Forget any partial packet (an idle gap on the wire)."""
        self._stats_discarded += len(self._buf)
        self._buf.clear()

    def feed(self, data: bytes | bytearray) -> list[tuple[int, InstructionPacket | CorruptFrame]]:
        """Consume ``data``; return ``(end_index, packet)`` for each packet it completes.

        ``end_index`` is the index in ``data`` of the packet's last byte.
        """
        buf = self._buf
        base = len(buf)  # index in buf of data[0]
        buf += data
        out: list[tuple[int, InstructionPacket | CorruptFrame]] = []
        pos = 0
        n = len(buf)
        while True:
            i = buf.find(b"\xff\xff\xfd", pos)
            if i < 0:
                keep = min(2, n - pos)
                # keep a trailing FF or FF FF that could start a header
                while keep > 0 and buf[n - keep] != 0xFF:
                    keep -= 1
                self._stats_discarded += n - keep - pos
                pos = n - keep
                break
            if i + 3 >= n:
                self._stats_discarded += i - pos
                pos = i
                break
            if buf[i + 3] != 0x00:
                # FF FF FD FD is stuffed data; any other reserved byte is not a header
                self._stats_discarded += i + 1 - pos
                pos = i + 1
                continue
            if i + 7 > n:
                self._stats_discarded += i - pos
                pos = i
                break
            if buf[i + 4] in (0xFD, 0xFF):  # never an ID: not a header
                self._stats_discarded += i + 1 - pos
                pos = i + 1
                continue
            length = buf[i + 5] | (buf[i + 6] << 8)
            if length < 3 or length > MAX_PACKET_LENGTH:
                self._stats_discarded += i + 1 - pos
                pos = i + 1
                continue
            end = i + 7 + length
            if end > n:
                self._stats_discarded += i - pos
                pos = i
                break
            self._stats_discarded += i - pos
            packet = bytes(buf[i:end])
            pos = end
            received = packet[-2] | (packet[-1] << 8)
            sid, inst = packet[4], packet[7]
            if crc16(memoryview(packet)[:-2]) != received:
                out.append((max(0, end - 1 - base), CorruptFrame(sid, inst)))
                continue
            clean = remove_stuffing(packet) if b"\xff\xff\xfd\xfd" in packet[7:] else packet
            out.append((max(0, end - 1 - base), InstructionPacket(sid, inst, clean[8:-2])))
        del buf[:pos]
        return out


def sync_write_params(
    address: int, length: int, blocks: Mapping[int, bytes | Sequence[int]]
) -> bytes:
    """The parameters of a SYNC WRITE: address and length (little-endian), then per servo
    its ID and its block of ``length`` bytes.

    Examples
    --------
    >>> sync_write_params(116, 4, {1: (150).to_bytes(4, "little")}).hex(" ")
    '74 00 04 00 01 96 00 00 00'
    """
    header = bytearray((address & 0xFF, address >> 8, length & 0xFF, length >> 8))
    return append_blocks(header, length, blocks)


class SyncWriteTemplate(FieldTemplate):
    """A SYNC WRITE whose blocks change in one field per servo: built once, filled per cycle.

    ``template.packet(fields)`` is byte for byte ``build_instruction(BROADCAST_ID,
    SYNC_WRITE, params)`` for the blocks with the ``len(field)`` bytes at ``offset`` of each
    servo's block replaced by that servo's entry of ``fields`` (in the order of ``blocks``).
    Only those bytes and the CRC are written; a packet whose bytes need stuffing (``FF FF
    FD`` in the parameters) is built by :func:`build_instruction` instead.

    Parameters
    ----------
    address, length : int
        Control-table address and block length, bytes.
    blocks : Mapping[int, bytes]
        ID to its block of ``length`` bytes (the fixed bytes; the field's are replaced).
    offset : int
        Byte offset of the changing field in each block.

    Examples
    --------
    >>> t = SyncWriteTemplate(116, 4, {1: bytes(4), 2: bytes(4)}, 0)
    >>> t.packet([(150).to_bytes(4, "little"), (170).to_bytes(4, "little")]).hex(" ")
    'ff ff fd 00 fe 11 00 83 74 00 04 00 01 96 00 00 00 02 aa 00 00 00 82 87'
    >>> stuffed = t.packet([bytes.fromhex("07fffffd"), bytes(4)])
    >>> len(stuffed), b"\\xff\\xff\\xfd\\xfd" in stuffed
    (25, True)
    """

    __slots__ = ()

    def __init__(
        self, address: int, length: int, blocks: Mapping[int, bytes | Sequence[int]], offset: int
    ) -> None:
        params = sync_write_params(address, length, blocks)
        body = HEADER + bytes((BROADCAST_ID, 0, 0, Instruction.SYNC_WRITE)) + params
        # header ID LEN INST | address length | per servo: ID + block | CRC
        super().__init__(_finish(body, stuff=False), 13, length, len(blocks), offset)

    def packet(self, fields: Sequence[bytes]) -> bytes:
        """The packet with each servo's field set to its entry of ``fields``."""
        buf = self.fill(fields)
        if buf.find(b"\xff\xff\xfd", 5, len(buf) - 2) >= 0:  # needs stuffing: the codec
            return build_instruction(BROADCAST_ID, Instruction.SYNC_WRITE, buf[8:-2])
        crc = crc16(memoryview(buf)[:-2])
        buf[-2] = crc & 0xFF
        buf[-1] = crc >> 8
        return bytes(buf)


def fast_frame_in_order(
    data: bytes | bytearray, ids: Sequence[int], length: int
) -> list[tuple[int, bytes]] | None:
    """``(ERR, data)`` per ID when ``data`` is exactly the Fast Sync Read reply of ``ids``
    (see :func:`build_fast_frame`), ``length`` bytes each, in order, with a good packet
    CRC; else None. Like the SDK, only the packet CRC (the last) is checked, and the frame
    is not un-stuffed.

    Examples
    --------
    >>> frame = build_fast_frame([(0, 1, b"\\x01\\x02"), (0x80, 2, b"\\x03\\x04")])
    >>> fast_frame_in_order(frame, [1, 2], 2)
    [(0, b'\\x01\\x02'), (128, b'\\x03\\x04')]
    >>> fast_frame_in_order(frame, [2, 1], 2) is None
    True
    """
    per = length + 4
    total = 8 + per * len(ids)
    if (
        len(data) != total
        or data[:5] != HEADER + bytes((BROADCAST_ID,))
        or data[5] | (data[6] << 8) != total - 7
        or data[7] != STATUS
        or crc16(memoryview(data)[:-2]) != data[-2] | (data[-1] << 8)
    ):
        return None
    out: list[tuple[int, bytes]] = []
    i = 8
    for sid in ids:
        if data[i + 1] != sid:
            return None
        out.append((data[i], bytes(data[i + 2 : i + 2 + length])))
        i += per
    return out


def find_fast_frame(data: bytes | bytearray) -> tuple[int, bytes] | None:
    """The first complete one-frame reply in ``data`` as ``(crc_ok, frame)``, or None.

    The full decoder behind :func:`fast_frame_in_order`: skips bytes before a header
    ``FF FF FD 00`` with ID 0xFE and instruction 0x55, takes LEN + 7 bytes (not un-stuffed,
    as the SDK), and checks the packet CRC (``crc_ok`` 1 or 0).
    """
    start = 0
    while True:
        i = data.find(HEADER + bytes((BROADCAST_ID,)), start)
        if i < 0 or i + 8 > len(data):
            return None
        length = data[i + 5] | (data[i + 6] << 8)
        if data[i + 7] != STATUS or not 3 <= length <= MAX_PACKET_LENGTH:
            start = i + 1
            continue
        end = i + 7 + length
        if end > len(data):
            return None
        frame = bytes(data[i:end])
        ok = crc16(memoryview(frame)[:-2]) == frame[-2] | (frame[-1] << 8)
        return int(ok), frame
