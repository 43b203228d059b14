"""Register access of a simulated STS servo at fixed offsets: compiled writes, int codecs.

A simulated servo answers hundreds of instructions a second, nearly all of them the same
few blocks (the goal block, present position and speed). What a WRITE of ``length`` bytes
at ``address`` touches depends only on the model's control table, so it is worked out once
per ``(address, length)`` (:func:`compile_write`) and then applied with plain integer
arithmetic on the memory (:func:`apply_write`): no per-register objects per instruction.

Rules (the device semantics of :mod:`sim.feetech.servo`, kept here in one place):

* The bytes of read-only and reserved addresses are dropped; every writable item the data
  overlaps is touched, in address order. An item the write covers only in part keeps its
  other bytes from the memory.
* Each touched item's value is decoded (little-endian; sign-magnitude with the item's sign
  bit, bits above it ignored), clipped into the item's range and encoded again, so what is
  stored is always a canonical encoding (``-0`` becomes ``0``).
* ID and Baud Rate apply only after the status reply (:data:`DEFERRED`); an EEPROM item is
  also saved when Lock (55) is 0 (the servo does that, given :attr:`Field.eeprom`).
* Items are 1 or 2 bytes (:class:`~drivers.feetech.control_table.ControlItem`).

Examples
--------
>>> from drivers.feetech.control_table import MODELS
>>> plan = compile_write(MODELS["STS3215"], 41, 7)   # the goal block
>>> [f.name for f in plan.fields], plan.plans, plan.torque
(['acceleration', 'goal_position', 'goal_time', 'goal_speed'], True, False)
>>> mem = bytearray(70)
>>> apply_write(plan, mem, bytes([255, 0x00, 0x88, 0, 0, 0x28, 0]))   # 255 clips to 254
[]
>>> mem[41], value_at(mem, 42, 2, 1 << 15), value_at(mem, 46, 2, 1 << 15)
(254, -2048, 40)
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from drivers.feetech.control_table import EEPROM_END, Access, ControlItem, ServoModel
from sim._servo_base import covered_items
from sim.errors import SimConfigError

__all__ = [
    "DEFERRED",
    "PLAN_ITEMS",
    "Field",
    "WritePlan",
    "apply_write",
    "codec",
    "compile_write",
    "encode",
    "overlapping",
    "store",
    "value_at",
]

#: Items a write changes only after its status reply.
DEFERRED = frozenset({"id", "baud_rate"})
#: Items whose write makes the servo plan a new move (position mode).
PLAN_ITEMS = frozenset({"acceleration", "goal_position", "goal_speed"})


@dataclass(frozen=True, slots=True)
class Field:
    """One item a compiled write touches.

    Attributes
    ----------
    name : str
    address, size : int
        The item's first byte and size (1 or 2).
    first, take : int
        The item's first byte the write covers (0 = its first) and how many it covers.
    offset : int
        Index in the write's data of the first covered byte.
    mask, sign : int
        ``value = raw & mask``, negated when ``raw & sign`` (``sign`` 0: unsigned).
    lo, hi : int
        The item's range (decoded).
    eeprom, deferred : bool
        In the EEPROM area; applied after the reply (:data:`DEFERRED`).
    """

    name: str
    address: int
    size: int
    first: int
    take: int
    offset: int
    mask: int
    sign: int
    lo: int
    hi: int
    eeprom: bool
    deferred: bool


@dataclass(frozen=True, slots=True)
class WritePlan:
    """What a write of ``length`` bytes at ``address`` touches (see :func:`compile_write`).

    Attributes
    ----------
    fields : tuple of Field
        In address order.
    rows : tuple of tuple
        The same, as plain tuples ``(address, size, first, take, offset, mask, sign, lo,
        hi, eeprom, deferred)`` for :func:`apply_write`.
    torque : bool
        Torque Enable is touched.
    plans : bool
        An item of :data:`PLAN_ITEMS` is touched.
    """

    fields: tuple[Field, ...]
    rows: tuple[tuple[int, int, int, int, int, int, int, int, int, bool, bool], ...]
    torque: bool
    plans: bool


def codec(item: ControlItem) -> tuple[int, int]:
    """``(mask, sign)`` of ``item``'s encoding: ``value = raw & mask``, negative when
    ``raw & sign`` (``sign`` is the sign bit's value, 0 for an unsigned item)."""
    if item.size not in (1, 2):
        raise SimConfigError(f"{item.name}: a {item.size}-byte item is not an STS register")
    if item.sign_bit is None:
        if item.min < 0:
            raise SimConfigError(f"{item.name}: an unsigned item cannot have min {item.min}")
        return (1 << 8 * item.size) - 1, 0
    return (1 << item.sign_bit) - 1, 1 << item.sign_bit


def compile_write(model: ServoModel, address: int, length: int) -> WritePlan:
    """The items a WRITE of ``length`` bytes at ``address`` touches on ``model``.

    Parameters
    ----------
    model : ServoModel
    address : int
        First byte written (0-255).
    length : int
        Bytes written (>= 0).

    Returns
    -------
    WritePlan
    """
    fields: list[Field] = []
    for k, item, first, take in covered_items(model, address, length):
        if item is None or item.access is not Access.RW:
            continue
        mask, sign = codec(item)
        fields.append(
            Field(
                item.name,
                item.address,
                item.size,
                first,
                take,
                k,
                mask,
                sign,
                item.min,
                item.max,
                item.address < EEPROM_END,
                item.name in DEFERRED,
            )
        )
    names = {f.name for f in fields}
    rows = tuple(
        (f.address, f.size, f.first, f.take, f.offset, f.mask, f.sign, f.lo, f.hi, *flags)
        for f in fields
        for flags in ((f.eeprom, f.deferred),)
    )
    return WritePlan(tuple(fields), rows, "torque_enable" in names, bool(names & PLAN_ITEMS))


def encode(value: int, sign: int) -> int:
    """The raw register value of ``value`` (sign-magnitude when ``sign`` is the sign bit)."""
    return -value | sign if value < 0 else value


def value_at(memory: bytearray, address: int, size: int, sign: int = 0) -> int:
    """The decoded value of the ``size``-byte item at ``address`` (``sign``: its sign bit's
    value, 0 when unsigned; bits above the sign bit are ignored)."""
    raw = memory[address] if size == 1 else memory[address] | memory[address + 1] << 8
    if not sign:
        return raw
    value = raw & (sign - 1)
    return -value if raw & sign else value


def store(memory: bytearray, address: int, size: int, raw: int) -> None:
    """Store the raw value ``raw`` little-endian in ``size`` bytes at ``address``."""
    memory[address] = raw & 0xFF
    if size == 2:
        memory[address + 1] = raw >> 8


def apply_write(
    plan: WritePlan, memory: bytearray, data: bytes | bytearray
) -> list[tuple[int, int, bool, int]]:
    """Store ``data`` as ``plan`` says; return the items left for the servo.

    Every non-deferred item is clipped, encoded and stored in ``memory``. Returned, in
    address order: ``(address, size, deferred, raw)`` of each deferred item (not stored)
    and of each EEPROM item (stored; the servo saves it when unlocked).
    """
    rest: list[tuple[int, int, bool, int]] = []
    for address, size, first, take, k, mask, sign, lo, hi, eeprom, deferred in plan.rows:
        if take == size:
            raw = data[k] if size == 1 else data[k] | data[k + 1] << 8
        else:
            buf = memory[address : address + size]
            buf[first : first + take] = data[k : k + take]
            raw = int.from_bytes(buf, "little")
        value = raw & mask
        if raw & sign:
            value = -value
        if value < lo:
            value = lo
        elif value > hi:
            value = hi
        raw = -value | sign if value < 0 else value
        if deferred:
            rest.append((address, size, True, raw))
            continue
        memory[address] = raw & 0xFF
        if size == 2:
            memory[address + 1] = raw >> 8
        if eeprom:
            rest.append((address, size, False, raw))
    return rest


def overlapping(items: Iterable[ControlItem], lo: int, hi: int) -> list[ControlItem]:
    """The ``items`` whose bytes overlap ``[lo, hi)``, in the given order."""
    return [item for item in items if item.address < hi and item.end > lo]
