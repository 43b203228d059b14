"""The packets of a Feetech bus's streaming cycle, built once, filled or parsed per cycle.

Rules:

- :class:`GoalWrite` is the SYNC WRITE of the goal block (acceleration, position, time,
  speed, the SDK's 7 bytes from address 41) with only the goal positions and the checksum
  patched in per cycle: byte for byte :func:`drivers.feetech.protocol.sync_write` of the
  same blocks (and ``scservo_sdk``'s ``GroupSyncWrite``).
- :class:`StateRead` is the SYNC READ of the state items and the layout of its reply. A
  reply is checked and unpacked in one pass at fixed offsets
  (:class:`drivers.feetech.protocol.StatusRun`: header, ID, LEN, ERR, checksum of every
  status, every field in one ``struct`` unpack); anything else is the full
  decoder's (:func:`drivers.feetech.link.collect`), whose frames :meth:`StateRead.of_frames`
  decodes the same way. Nothing here does I/O.
- Every servo of the bus lays the read items out as the first one does (one SYNC READ
  asks all of them for the same address and length).
- :func:`cycle_state` is the cycle's :class:`~drivers.bus.JointState`, built without the
  frozen dataclass's per-field ``object.__setattr__`` (equal to the constructor's).
- Sign-magnitude fields are decoded as :func:`~drivers.feetech.protocol.from_sign_magnitude`
  does (bits above the sign bit ignored); a column with no sign bit set is taken as it is.

Examples
--------
>>> from drivers.feetech.control_table import MODELS
>>> read = StateRead(MODELS["STS3215"], [1, 2], ["present_position", "present_speed"])
>>> read.packet.hex(" ")
'ff ff fe 06 82 38 04 01 02 3a'
>>> from drivers.feetech.protocol import build_status
>>> reply = build_status(1, 0, bytes.fromhex("0008 3280")) + build_status(2, 32, bytes(4))
>>> errors, values = read.decode(reply)
>>> list(errors), values["present_position"], values["present_speed"]
([0, 32], [2048, 0], [-50, 0])
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from drivers.bus import JointState
from drivers.feetech import protocol as p
from drivers.feetech.control_table import ControlItem, ServoModel

__all__ = ["GoalWrite", "StateRead", "cycle_state"]


def cycle_state(
    time: float,
    position: NDArray[np.float64],
    velocity: NDArray[np.float64],
    current: NDArray[np.float64],
    hardware_error: tuple[int, ...],
) -> JointState:
    """``JointState(time, position, velocity, current, hardware_error)`` (``holding``
    empty), its attributes set at once rather than one ``object.__setattr__`` each."""
    state: JointState = object.__new__(JointState)
    state.__dict__.update(
        time=time,
        position=position,
        velocity=velocity,
        current=current,
        hardware_error=hardware_error,
        holding=(),
    )
    return state


class GoalWrite:
    """The cycle's goal SYNC WRITE: fixed blocks, goal positions patched in.

    Parameters
    ----------
    item : ControlItem
        The Goal Position register (its sign bit encodes negative goals).
    address : int
        First address of the block.
    blocks : Mapping[int, bytes]
        ID to its block (acceleration, position, time, speed), in the bus's order.
    """

    __slots__ = ("_sign", "_template")

    def __init__(self, item: ControlItem, address: int, blocks: Mapping[int, bytes]) -> None:
        length = len(next(iter(blocks.values())))
        self._template = p.SyncWriteTemplate(
            address, length, blocks, item.address - address, size=item.size
        )
        self._sign = 0 if item.sign_bit is None else 1 << item.sign_bit

    def packet(self, ticks: Sequence[int]) -> bytes:
        """The packet with goal position ``ticks[k]`` for the ``k``-th servo.

        The ticks must lie in the register's range (the bus clips them to the joints' tick
        ranges); a value that does not fit its bytes raises ``ValueError``.
        """
        sign = self._sign
        if sign and ticks:
            low = min(ticks)
            if low <= -sign or max(ticks) >= sign:
                bad = next(v for v in ticks if not -sign < v < sign)
                raise ValueError(f"goal {bad!r} does not fit the sign-magnitude register")
            if low < 0:
                ticks = [v if v >= 0 else -v | sign for v in ticks]
        return self._template.fill_values(ticks)


class StateRead:
    """The cycle's SYNC READ of ``names`` from ``ids``, and its reply decoded.

    Parameters
    ----------
    model : ServoModel
        The model whose layout every servo of the bus has.
    ids : sequence of int
        Servo IDs, in the order they answer.
    names : sequence of str
        The items read, in address order (the block runs from the first to the last).
    """

    __slots__ = ("_fields", "_frames", "_run", "ids", "length", "packet", "reply_length")

    def __init__(self, model: ServoModel, ids: Sequence[int], names: Sequence[str]) -> None:
        items = sorted((model[name] for name in names), key=lambda i: i.address)
        start = items[0].address
        #: Parameter bytes of each status.
        self.length = max(i.end for i in items) - start
        self.ids = bytes(ids)
        #: The SYNC READ instruction packet.
        self.packet = p.sync_read(start, self.length, ids)
        #: Bytes of the whole reply (one status per ID).
        self.reply_length = len(ids) * (self.length + 6)
        body, at = "", start
        for item in items:
            body += f"{item.address - at}x" + ("B" if item.size == 1 else "H")
            at = item.end
        body += f"{self.length - (at - start)}x"
        valid = max(ids, default=0) <= p.MAX_ID  # else the full decoder refuses every reply
        self._run = p.StatusRun(self.ids, self.length, body) if valid else None
        self._frames = struct.Struct("<" + body * len(ids))  # the parameters only, joined
        #: (place among a servo's fields, name, sign bit's value or 0, whether the sign bit
        #: is the field's top bit) per item.
        self._fields = [
            (
                k,
                i.name,
                0 if i.sign_bit is None else 1 << i.sign_bit,
                i.sign_bit == 8 * i.size - 1,
            )
            for k, i in enumerate(items)
        ]

    def decode(self, data: bytes) -> tuple[bytes, dict[str, list[int]]] | None:
        """ERR byte per servo and the decoded values of each item (one per servo), when
        ``data`` is exactly the reply of every servo in order; otherwise None (the full
        decoder's)."""
        run = self._run
        values = None if run is None else run.unpack(data)
        if run is None or values is None:
            return None
        return bytes(values[1 :: run.step]), self._values(values, 2, run.step)

    def of_frames(self, frames: Sequence[p.Frame]) -> tuple[bytes, dict[str, list[int]]]:
        """As :meth:`decode`, from the full decoder's frames (one per ID, checked)."""
        errors = bytes(f.error for f in frames)
        raw = self._frames.unpack(b"".join(f.params for f in frames))
        return errors, self._values(raw, 0, len(self._fields))

    def _values(self, raw: tuple[int, ...], first: int, step: int) -> dict[str, list[int]]:
        """Item ``k``'s value of each servo is ``raw[first + k :: step]``; decoded."""
        out: dict[str, list[int]] = {}
        for k, name, sign, top in self._fields:
            column = raw[first + k :: step]
            if not sign or max(column) < sign:  # unsigned, or no sign bit (nor any above) set
                out[name] = list(column)
            elif top:  # no bits above the sign bit
                out[name] = [v if v < sign else sign - v for v in column]
            else:
                mask = sign - 1
                out[name] = [-(v & mask) if v & sign else v & mask for v in column]
        return out
