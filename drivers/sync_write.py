"""The SYNC WRITE layout both servo families share, I/O-free: per servo an ID and its block.

Dynamixel Protocol 2.0 and Feetech's SCS protocol both follow the address/length header of
a SYNC WRITE with ``ID + block`` per servo, every block ``length`` bytes. This module holds
that part and the in-place template a streaming write refills each cycle; each family's
``protocol`` module owns its header, framing and checksum (and nothing here names either).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

__all__ = ["FieldTemplate", "append_blocks"]


def append_blocks(
    params: bytearray, length: int, blocks: Mapping[int, bytes | Sequence[int]]
) -> bytes:
    """``params`` followed by each servo's ID and block (``blocks`` maps ID to its bytes).

    Raises
    ------
    ValueError
        A block is not ``length`` bytes long (names the servo ID).

    Examples
    --------
    >>> append_blocks(bytearray(b"\\x2a\\x02"), 2, {1: b"\\x00\\x08", 2: [0xFF, 0x07]}).hex(" ")
    '2a 02 01 00 08 02 ff 07'
    """
    for sid, chunk in blocks.items():
        block = bytes(chunk)
        if len(block) != length:
            raise ValueError(f"sync write to ID {sid}: {len(block)} bytes, expected {length}")
        params.append(sid)
        params += block
    return bytes(params)


class FieldTemplate:
    """A built SYNC WRITE packet whose servos' blocks change in one field, refilled in place.

    The family's template builds the packet once and passes it here with where the first
    block's data starts; :meth:`fill` writes each servo's field, and the family then sets
    the checksum (or rebuilds the packet where its framing needs to).

    Parameters
    ----------
    packet : bytes
        The whole packet, as the family's codec builds it for the initial blocks.
    first : int
        Byte index in ``packet`` of the first servo's block (after its ID).
    length : int
        Block length, bytes; the blocks follow each other with their IDs in between.
    count : int
        Number of servos (blocks).
    offset : int
        Byte offset of the changing field in each block.

    Raises
    ------
    ValueError
        ``offset`` is not inside a block.
    """

    __slots__ = ("_at", "_buf", "_room")

    def __init__(self, packet: bytes, first: int, length: int, count: int, offset: int) -> None:
        if not 0 <= offset < length:
            raise ValueError(f"offset must be in 0..{length - 1}, got {offset!r}")
        self._buf = bytearray(packet)
        self._at = [first + k * (length + 1) + offset for k in range(count)]
        self._room = length - offset  # a longer field would overwrite the next servo's ID

    def fill(self, fields: Sequence[bytes]) -> bytearray:
        """The packet (the template's own buffer) with each servo's field from ``fields``.

        Raises
        ------
        ValueError
            Not one field per servo, or a field longer than its block leaves after ``offset``.
        """
        buf = self._buf
        if len(fields) != len(self._at):
            raise ValueError(f"{len(fields)} fields for {len(self._at)} servos")
        room = self._room
        for at, field in zip(self._at, fields, strict=True):
            if len(field) > room:
                raise ValueError(f"a field of {len(field)} bytes does not fit {room} bytes")
            buf[at : at + len(field)] = field
        return buf
