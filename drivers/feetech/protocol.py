"""Feetech STS/SMS packet codec, both sides of the wire, with no I/O.

Framing (Feetech manual, ``scservo_sdk`` and FTServo ``SCS.cpp``)::

    instruction  FF FF | ID | LEN | INST | P1..Pn | CHK      LEN = n + 2
    status       FF FF | ID | LEN | ERR  | D1..Dn | CHK      LEN = n + 2
    CHK = ~(ID + LEN + INST/ERR + ΣP) & 0xFF

One-byte addresses, no byte stuffing, multi-byte fields little-endian (STS/SMS; the SCS
series is big-endian and is not handled here). Broadcast ID 0xFE.

Rules of :class:`FrameDecoder` (a receive state machine for either side):

* Header search skips everything up to ``FF FF``. A header followed by an impossible ID
  (0xFF anywhere; above 0xFD for a status, as the SDK's ``rxPacket`` rejects), a LEN below
  2 or above :data:`MAX_LENGTH` (250, the SDK's buffer) or, for a status, an ERR byte above
  0x7F is not a frame: its first byte is dropped and the search goes on.
* A plausible frame consumes exactly ``LEN + 4`` bytes. A checksum mismatch yields a
  :class:`BadChecksum` (the bytes are consumed either way); the caller decides what that
  means (the host retries, a servo stays silent).
* A partial frame waits for more bytes; :meth:`FrameDecoder.reset` drops it (a servo does
  so after an idle gap, a host after a timeout).

Negative values are sign-magnitude, with the sign bit a property of the register (bit 15
for goal/present position and speed and present current, bit 10 for present load, bit 11
for the homing offset): :func:`to_sign_magnitude` and :func:`from_sign_magnitude`. The bit
a register uses lives in :mod:`drivers.feetech.control_table`.

Examples
--------
>>> ping(1).hex(" ")
'ff ff 01 02 01 fb'
>>> read(1, 0x38, 2).hex(" ")
'ff ff 01 04 02 38 02 be'
>>> d = FrameDecoder(status=True)
>>> [(f.id, f.error, f.params.hex()) for f in d.feed(bytes.fromhex("ffff0104001805dd"))]
[(1, 0, '1805')]
>>> to_sign_magnitude(-20, 15), from_sign_magnitude(0x8014, 15)
(32788, -20)
"""

from __future__ import annotations

import enum
import functools
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from drivers.sync_write import FieldTemplate, append_blocks

__all__ = [
    "BROADCAST_ID",
    "HEADER",
    "MAX_ID",
    "MAX_LENGTH",
    "BadChecksum",
    "Frame",
    "FrameDecoder",
    "Instruction",
    "StatusRun",
    "SyncWriteTemplate",
    "action",
    "build_instruction",
    "build_status",
    "checksum",
    "decode_status",
    "from_sign_magnitude",
    "ofscal",
    "ping",
    "read",
    "reg_write",
    "status_errors",
    "statuses_in_order",
    "sync_read",
    "sync_write",
    "to_sign_magnitude",
    "write",
]

HEADER = b"\xff\xff"
#: Broadcast ID: every servo executes; only PING answers.
BROADCAST_ID = 0xFE
#: Highest ID a status packet may carry (the SDK drops a status with ID > 0xFD).
MAX_ID = 0xFD
#: Largest LEN field (the SDK's 250-byte receive and transmit buffers).
MAX_LENGTH = 250
#: Largest value an ERR byte may take (bit 7 set: not a status, SDK ``rxPacket``).
_MAX_ERROR = 0x7F


class Instruction(enum.IntEnum):
    """Instruction codes (``scservo_def.py``, FTServo ``INST.h``)."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    RECOVERY = 0x06
    RESET = 0x0A
    OFSCAL = 0x0B
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83


def checksum(body: bytes | bytearray | memoryview | Sequence[int]) -> int:
    """Checksum of the bytes from ID to the last parameter: ``~sum & 0xFF``.

    Examples
    --------
    >>> checksum(bytes([0x01, 0x02, 0x01]))
    251
    """
    return ~sum(body) & 0xFF


def _frame(servo_id: int, code: int, params: bytes | Sequence[int]) -> bytes:
    data = bytes(params)
    if not 0 <= servo_id <= 0xFE:
        raise ValueError(f"servo_id must be in 0..254, got {servo_id!r}")
    if len(data) + 2 > MAX_LENGTH:
        raise ValueError(f"{len(data)} parameter bytes exceed LEN {MAX_LENGTH}")
    body = bytes((servo_id, len(data) + 2, code & 0xFF)) + data
    return HEADER + body + bytes((checksum(body),))


def build_instruction(
    servo_id: int, instruction: int, params: bytes | Sequence[int] = b""
) -> bytes:
    """Encode an instruction packet as a host sends it.

    Parameters
    ----------
    servo_id : int
        Target ID, 0-253, or :data:`BROADCAST_ID`.
    instruction : int
        An :class:`Instruction` code.
    params : bytes-like
        Parameter bytes (at most 248).
    """
    return _frame(servo_id, instruction, params)


def build_status(servo_id: int, error: int, params: bytes | Sequence[int] = b"") -> bytes:
    """Encode a status packet as a servo sends it (``error``: the status bits, 0-0x7F)."""
    if not 0 <= error <= _MAX_ERROR:
        raise ValueError(f"error must be in 0..127, got {error!r}")
    return _frame(servo_id, error, params)


def ping(servo_id: int) -> bytes:
    """PING instruction."""
    return build_instruction(servo_id, Instruction.PING)


def read(servo_id: int, address: int, length: int) -> bytes:
    """READ ``length`` bytes from ``address``."""
    return build_instruction(servo_id, Instruction.READ, (address, length))


def write(servo_id: int, address: int, data: bytes | Sequence[int]) -> bytes:
    """WRITE ``data`` at ``address``."""
    return build_instruction(servo_id, Instruction.WRITE, bytes((address,)) + bytes(data))


def reg_write(servo_id: int, address: int, data: bytes | Sequence[int]) -> bytes:
    """REG WRITE: store ``data`` for ``address`` until ACTION."""
    return build_instruction(servo_id, Instruction.REG_WRITE, bytes((address,)) + bytes(data))


def action(servo_id: int = BROADCAST_ID) -> bytes:
    """ACTION: perform the registered writes (usually broadcast)."""
    return build_instruction(servo_id, Instruction.ACTION)


def ofscal(servo_id: int, position: int) -> bytes:
    """OFSCAL: make the present position read ``position`` steps (firmware >= 3.10)."""
    return build_instruction(servo_id, Instruction.OFSCAL, int(position).to_bytes(2, "little"))


def sync_read(address: int, length: int, ids: Iterable[int]) -> bytes:
    """SYNC READ of ``length`` bytes at ``address`` from ``ids`` (they answer in order)."""
    return build_instruction(BROADCAST_ID, Instruction.SYNC_READ, (address, length, *ids))


def sync_write(address: int, length: int, data: Mapping[int, bytes | Sequence[int]]) -> bytes:
    """SYNC WRITE of ``length`` bytes at ``address``: ``data`` maps ID to its bytes."""
    params = append_blocks(bytearray((address, length)), length, data)
    return build_instruction(BROADCAST_ID, Instruction.SYNC_WRITE, params)


class SyncWriteTemplate(FieldTemplate):
    """A SYNC WRITE whose blocks change in one field per servo: built once, filled per cycle.

    ``template.packet(fields)`` is byte for byte ``sync_write(address, length, blocks)``
    with the ``len(field)`` bytes at ``offset`` of each servo's block replaced by that
    servo's entry of ``fields`` (in the order of ``blocks``); ``template.fill_values(raw)``
    the same with each field given as its register value (``size`` bytes, little-endian,
    sign-magnitude already applied). Only those bytes and the checksum are written.

    Parameters
    ----------
    address, length, blocks
        As for :func:`sync_write` (``blocks``: the initial bytes of each servo's block).
    offset : int
        Where the field starts in each block, bytes.
    size : int
        Bytes of the field that :meth:`fill_values` writes (1 or 2; where it does not fit
        the block after ``offset``, only :meth:`packet` fills the template).

    Examples
    --------
    >>> t = SyncWriteTemplate(42, 2, {1: b"\\x00\\x00", 2: b"\\x00\\x00"}, 0)
    >>> t.packet([b"\\x00\\x08", b"\\xff\\x07"]).hex(" ")
    'ff ff fe 0a 83 2a 02 01 00 08 02 ff 07 37'
    >>> _ == sync_write(42, 2, {1: b"\\x00\\x08", 2: b"\\xff\\x07"}).hex(" ")
    True
    >>> t.fill_values([0x0800, 0x07FF]) == t.packet([b"\\x00\\x08", b"\\xff\\x07"])
    True
    """

    __slots__ = ("_fields", "_fixed", "_size", "_slices")

    def __init__(
        self,
        address: int,
        length: int,
        blocks: Mapping[int, bytes | Sequence[int]],
        offset: int,
        *,
        size: int = 2,
    ) -> None:
        if size not in (1, 2):
            raise ValueError(f"size must be 1 or 2 bytes, got {size!r}")
        # FF FF ID LEN INST | address length | per servo: ID + block | CHK
        super().__init__(sync_write(address, length, blocks), 8, length, len(blocks), offset)
        self._size = size if offset + size <= length else 0  # 0: packet() only
        field = [at + i for at in self._at for i in range(self._size)]
        #: Sum of the bytes under the checksum outside the fields (they never change).
        self._fixed = sum(self._buf[2:-1]) - sum(self._buf[i] for i in field)
        # fill_values packs the fields at once and puts their low / high bytes in place
        # with one slice assignment each
        count = len(self._at)
        stride = length + 1
        first = self._at[0] if self._at else 0
        self._slices = [
            slice(first + i, first + i + count * stride, stride) for i in range(self._size)
        ]
        self._fields = struct.Struct(f"<{count}{'H' if self._size == 2 else 'B'}")

    def packet(self, fields: Sequence[bytes]) -> bytes:
        """The packet with each servo's field set to its entry of ``fields``."""
        buf = self.fill(fields)
        buf[-1] = checksum(memoryview(buf)[2:-1])
        return bytes(buf)

    def fill_values(self, raw: Sequence[int]) -> bytes:
        """The packet with each servo's field set to the register value ``raw[k]``.

        Raises
        ------
        ValueError
            A wrong count, a value that does not fit ``size`` unsigned bytes, or a field
            that does not fit its block.
        """
        if len(raw) != len(self._at):
            raise ValueError(f"{len(raw)} fields for {len(self._at)} servos")
        if not self._size:
            raise ValueError("the field does not fit its block at this offset; give size=1")
        try:  # the struct refuses anything outside 0 .. 2**(8 * size) - 1
            packed = self._fields.pack(*raw)
        except struct.error:
            bad = next(v for v in raw if not 0 <= v < 1 << (8 * self._size))
            raise ValueError(f"register value {bad!r} does not fit {self._size} bytes") from None
        buf = self._buf
        if self._size == 2:
            low, high = self._slices
            buf[low] = packed[0::2]
            buf[high] = packed[1::2]
        else:
            buf[self._slices[0]] = packed
        buf[-1] = ~(self._fixed + sum(packed)) & 0xFF
        return bytes(buf)


class StatusRun:
    """The layout of one status per ID of ``ids``, in order, each with ``length`` parameter
    bytes: a reply checked and unpacked in one pass.

    :meth:`unpack` returns, per status, ``(header, ERR, *fields)`` (``header``: the bytes
    FF FF ID LEN as one little-endian int) when the reply is exactly that, well formed
    (header, ID, LEN, ERR <= 0x7F, every checksum); otherwise None. Where it returns values,
    :class:`FrameDecoder` decodes the same frames.

    Parameters
    ----------
    ids : bytes
        The IDs, in the order they answer (each <= :data:`MAX_ID`).
    length : int
        Parameter bytes of each status.
    fields : str
        :mod:`struct` codes of the parameters (little-endian, ``length`` bytes); default
        none (skipped).
    """

    __slots__ = ("_ffs", "_headers", "_spans", "_step", "_struct", "length", "step")

    def __init__(self, ids: bytes, length: int, fields: str = "") -> None:
        per = length + 6
        n = len(ids)
        body = fields or f"{length}x"
        self._struct = struct.Struct("<" + ("IB" + body + "x") * n)
        #: Values per status in what :meth:`unpack` returns.
        self.step = 2 + len(struct.unpack("<" + body, bytes(length)))
        self.length = per * n
        self._headers = tuple(0xFFFF | sid << 16 | (length + 2) << 24 for sid in ids)
        self._spans = [slice(k * per + 2, (k + 1) * per) for k in range(n)]  # ID .. CHK
        self._ffs = b"\xff" * n

    def unpack(self, data: bytes) -> tuple[int, ...] | None:
        """The values of ``data`` (see the class), or None where it is not that reply."""
        if len(data) != self.length:
            return None
        values = self._struct.unpack(data)
        step = self.step
        if values[0::step] != self._headers or (values and max(values[1::step]) > _MAX_ERROR):
            return None
        # each status's bytes from ID to CHK sum to 0xFF (mod 256): one C loop for all
        if bytes(map(_LOW_BYTE, map(sum, map(data.__getitem__, self._spans)))) != self._ffs:
            return None
        return values


_LOW_BYTE = (0xFF).__and__


@functools.lru_cache(maxsize=64)
def _status_run(ids: bytes, length: int) -> StatusRun:
    return StatusRun(ids, length)


def status_errors(data: bytes, ids: bytes, length: int) -> bytes | None:
    """The ERR bytes of ``data`` when it is exactly one well-formed status per ID of
    ``ids`` (in order), each with ``length`` parameter bytes; otherwise None.

    One pass at fixed offsets (header, ID, LEN, ERR <= 0x7F, checksum of each status,
    :class:`StatusRun`): the fast path of a host collecting a sync read. Where it returns
    ERR bytes, :class:`FrameDecoder` decodes the same frames; anything else (a corrupt,
    short, foreign or missing status, noise) is left to the decoder. Status ``k``'s
    parameters are ``data[k * (length + 6) + 5 :][:length]``.

    Examples
    --------
    >>> status_errors(bytes.fromhex("ffff0104011805dc"), bytes([1]), 2)   # ERR 1: voltage
    b'\\x01'
    >>> status_errors(bytes.fromhex("ffff0104001805de"), bytes([1]), 2) is None   # checksum
    True
    """
    if ids and max(ids) > MAX_ID:
        return None
    values = _status_run(bytes(ids), length).unpack(data)
    return None if values is None else bytes(values[1::2])


def statuses_in_order(data: bytes, ids: Sequence[int], length: int) -> list[Frame] | None:
    """The frames of ``data`` when it is exactly one well-formed status per ID of ``ids``,
    in order, each with ``length`` parameter bytes; otherwise None.

    The fast path of a host collecting a sync read: where it returns frames,
    :class:`FrameDecoder` decodes the same ones; anything else (a corrupt, short, foreign
    or missing status) is left to the decoder.

    Examples
    --------
    >>> statuses_in_order(bytes.fromhex("ffff0104001805dd"), [1], 2)
    [Frame(id=1, code=0, params=b'\\x18\\x05')]
    >>> statuses_in_order(bytes.fromhex("ffff0104001805de"), [1], 2) is None   # checksum
    True
    """
    if not all(0 <= sid <= MAX_ID for sid in ids):
        return None
    errors = status_errors(data, bytes(ids), length)
    if errors is None:
        return None
    per = length + 6
    return [
        Frame(sid, errors[k], data[k * per + 5 : k * per + 5 + length]) for k, sid in enumerate(ids)
    ]


def to_sign_magnitude(value: int, sign_bit: int) -> int:
    """Encode ``value`` as sign-magnitude with the sign in bit ``sign_bit``.

    Raises
    ------
    ValueError
        If ``|value|`` does not fit below the sign bit.
    """
    value = int(value)
    if abs(value) >= 1 << sign_bit:
        raise ValueError(f"|{value}| does not fit in {sign_bit} magnitude bits")
    return (-value) | (1 << sign_bit) if value < 0 else value


def from_sign_magnitude(raw: int, sign_bit: int) -> int:
    """Decode a sign-magnitude register value (bits above the sign bit are ignored)."""
    raw = int(raw)
    magnitude = raw & ((1 << sign_bit) - 1)
    return -magnitude if raw >> sign_bit & 1 else magnitude


@dataclass(frozen=True)
class Frame:
    """A decoded packet with a valid checksum.

    Attributes
    ----------
    id : int
    code : int
        Instruction code (instruction packets) or ERR byte (status packets).
    params : bytes
    """

    id: int
    code: int
    params: bytes

    @property
    def instruction(self) -> int:
        """The instruction code (instruction packets)."""
        return self.code

    @property
    def error(self) -> int:
        """The ERR byte (status packets)."""
        return self.code


@dataclass(frozen=True)
class BadChecksum:
    """A frame whose checksum did not match (ID and code as received)."""

    id: int
    code: int
    length: int


class FrameDecoder:
    """Incremental receive state machine for instruction or status frames.

    Parameters
    ----------
    status : bool
        Decode status packets (host side: stricter ID and ERR checks) instead of
        instruction packets (servo side).
    """

    __slots__ = ("_buf", "_status", "discarded", "end_indices")

    def __init__(self, *, status: bool) -> None:
        self._buf = bytearray()
        self._status = bool(status)
        #: Bytes dropped while searching for a header.
        self.discarded = 0
        #: For the last :meth:`feed`: index in the fed data of each frame's last byte.
        self.end_indices: list[int] = []

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a frame."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget a partial frame."""
        self.discarded += len(self._buf)
        self._buf.clear()

    def _plausible(self, buf: bytearray, i: int) -> bool:
        sid, length = buf[i + 2], buf[i + 3]
        if sid == 0xFF or (self._status and sid > MAX_ID):
            return False
        if not 2 <= length <= MAX_LENGTH:
            return False
        return not (self._status and buf[i + 4] > _MAX_ERROR)

    def feed(self, data: bytes | bytearray) -> list[Frame | BadChecksum]:
        """Consume ``data``; return every frame it completes, in order."""
        buf = self._buf
        base = len(buf)
        buf += data
        out: list[Frame | BadChecksum] = []
        self.end_indices = []
        pos = 0
        n = len(buf)
        while True:
            i = buf.find(HEADER, pos)
            if i < 0:
                keep = 1 if n > pos and buf[n - 1] == 0xFF else 0
                self.discarded += n - keep - pos
                pos = n - keep
                break
            if i + 5 > n:  # need ID, LEN and the code to judge the header
                self.discarded += i - pos
                pos = i
                break
            if not self._plausible(buf, i):
                self.discarded += i + 1 - pos
                pos = i + 1
                continue
            end = i + 4 + buf[i + 3]
            if end > n:
                self.discarded += i - pos
                pos = i
                break
            self.discarded += i - pos
            body = bytes(buf[i + 2 : end - 1])
            pos = end
            self.end_indices.append(max(0, end - 1 - base))
            if checksum(body) != buf[end - 1]:
                out.append(BadChecksum(body[0], body[2], body[1]))
            else:
                out.append(Frame(body[0], body[2], body[3:]))
        del buf[:pos]
        return out


def decode_status(data: bytes | bytearray) -> Frame | BadChecksum | None:
    """Decode the first status packet in ``data`` (None when there is none complete).

    Examples
    --------
    >>> decode_status(bytes.fromhex("ffff0104001805dd"))
    Frame(id=1, code=0, params=b'\\x18\\x05')
    >>> decode_status(bytes.fromhex("ffff0104001805de"))
    BadChecksum(id=1, code=0, length=4)
    """
    frames = FrameDecoder(status=True).feed(data)
    return frames[0] if frames else None
