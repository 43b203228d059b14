"""Access rules of a simulated Dynamixel's control-table memory (which writes are refused).

The rules (error numbers as in Protocol 2.0, decided before any byte is stored; the first
failing item in address order decides the error and nothing is written) are listed in
:mod:`sim.dynamixel.servo`. Indirect Data reads and writes go to the addresses held in
Indirect Address.

What a WRITE of ``length`` bytes at ``address`` touches depends only on the model's table
unless it covers Indirect Data (whose targets are register values), so a direct write is
compiled once per ``(address, length)`` (:func:`compile_write`): the items in address order
with what can be decided without the memory (a gap, a read-only item, an item covered in
part) and what cannot (an EEPROM item while torque is on, the value checks), applied by
:func:`plan_write` with plain integer arithmetic. A write that covers Indirect Data takes
the general path, byte by byte. Both give the same result for the same write.

Examples
--------
>>> from drivers.dynamixel.models import MODELS
>>> plan = compile_write(MODELS["XM430-W350"], 108, 12)   # profile + goal block
>>> [row.item.name for row in plan.rows], plan.error
(['profile_acceleration', 'profile_velocity', 'goal_position'], 0)
>>> compile_write(MODELS["XM430-W350"], 14, 1).error       # a reserved byte
7
>>> compile_write(MODELS["XM430-W350"], 224, 2) is None   # Indirect Data: general path
True
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING

from drivers.dynamixel.control_table import (
    EEPROM_END,
    WATCHDOG_TRIPPED,
    Access,
    ControlItem,
    OperatingMode,
    ServoModel,
)
from drivers.dynamixel.protocol import StatusErrorCode
from sim._servo_base import covered_items

if TYPE_CHECKING:
    from sim.dynamixel.servo import SimServo

__all__ = [
    "ERR_ACCESS",
    "ERR_FAIL",
    "ERR_INSTRUCTION",
    "ERR_LENGTH",
    "ERR_LIMIT",
    "ERR_OK",
    "ERR_RANGE",
    "GOALS",
    "POSITION_MODES",
    "POSITION_MODE_VALUES",
    "WATCHDOG_TRIPPED_BYTE",
    "WritePlan",
    "WriteRow",
    "check_value",
    "compile_write",
    "decode",
    "plan_write",
    "reader",
    "resolve",
]

ERR_OK = int(StatusErrorCode.NONE)
ERR_ACCESS = int(StatusErrorCode.ACCESS)
ERR_LENGTH = int(StatusErrorCode.DATA_LENGTH)
ERR_RANGE = int(StatusErrorCode.DATA_RANGE)
ERR_LIMIT = int(StatusErrorCode.DATA_LIMIT)
ERR_FAIL = int(StatusErrorCode.RESULT_FAIL)
ERR_INSTRUCTION = int(StatusErrorCode.INSTRUCTION)
#: Items refused while the Bus Watchdog is tripped.
GOALS = frozenset({"goal_position", "goal_velocity", "goal_pwm", "goal_current"})
POSITION_MODES = (
    OperatingMode.POSITION,
    OperatingMode.EXTENDED_POSITION,
    OperatingMode.CURRENT_BASED_POSITION,
)
#: The same, as the Operating Mode register's plain values (a set, for the hot paths).
POSITION_MODE_VALUES = frozenset(int(m) for m in POSITION_MODES)
#: Bus Watchdog register byte once it expired.
WATCHDOG_TRIPPED_BYTE = WATCHDOG_TRIPPED & 0xFF
#: Items whose value has checks beyond the item's fixed range (:func:`check_value`).
_CHECKED = GOALS | {"operating_mode", "baud_rate", "bus_watchdog"}
_FORMATS = {(1, False): "<B", (1, True): "<b", (2, False): "<H", (2, True): "<h"}
_FORMATS.update({(4, False): "<I", (4, True): "<i"})


def reader(item: ControlItem) -> struct.Struct:
    """The little-endian :class:`struct.Struct` of ``item``'s 1-, 2- or 4-byte encoding
    (signed if the item is): ``reader(item).unpack_from(memory, item.address)[0]``."""
    return struct.Struct(_FORMATS[item.size, item.signed])


@dataclass(frozen=True, slots=True)
class WriteRow:
    """One item a compiled direct write touches, and what decides its part of the outcome.

    Attributes
    ----------
    item : ControlItem
    offset : int
        Index in the write's data of the item's first byte.
    refused : int
        Access Error when the item is not writable (read-only), else 0.
    eeprom : bool
        In the EEPROM area (refused while torque is on).
    partial : int
        Data Length Error when the write covers the item only in part, else 0.
    plain : bool
        The value needs only the item's fixed range (no check of :func:`check_value`'s).
    """

    item: ControlItem
    offset: int
    refused: int
    eeprom: bool
    partial: int
    plain: bool


@dataclass(frozen=True, slots=True)
class WritePlan:
    """What a direct WRITE of ``length`` bytes at ``address`` touches (:func:`compile_write`).

    Attributes
    ----------
    error : int
        The error every such write gets whatever the memory holds (no data, past the end
        of the table, a reserved byte), else 0.
    rows : tuple of WriteRow
        The items, in address order (empty when ``error``).
    """

    error: int
    rows: tuple[WriteRow, ...]


def decode(raw: bytes | bytearray, item: ControlItem) -> int:
    """The value of ``item`` in its bytes ``raw`` (little-endian, signed if the item is)."""
    return int.from_bytes(raw, "little", signed=item.signed)


def resolve(servo: SimServo, address: int) -> int:
    item = servo.model.item_at(address)
    if item is not None and item.name.startswith("indirect_data_"):
        n = int(item.name.rsplit("_", 1)[1])
        return servo._u(f"indirect_address_{n}")
    return address


def compile_write(model: ServoModel, address: int, length: int) -> WritePlan | None:
    """The items a WRITE of ``length`` bytes at ``address`` touches on ``model``, or None
    when it covers Indirect Data (the general path of :func:`plan_write` handles it)."""
    if length <= 0:
        return WritePlan(ERR_LENGTH, ())
    if address < 0 or address + length > model.table_size:
        return WritePlan(ERR_ACCESS, ())
    rows: list[WriteRow] = []
    for k, item, _, take in covered_items(model, address, length):
        if item is None:
            return WritePlan(ERR_ACCESS, ())
        if item.name.startswith("indirect_data_"):
            return None
        rows.append(
            WriteRow(
                item,
                k,
                ERR_ACCESS if item.access is not Access.RW else ERR_OK,
                item.address < EEPROM_END,
                ERR_LENGTH if take != item.size else ERR_OK,
                item.name not in _CHECKED,
            )
        )
    return WritePlan(ERR_OK, tuple(rows))


def plan_write(
    servo: SimServo, address: int, data: bytes
) -> tuple[int, list[tuple[ControlItem, int]]]:
    """``(error, [(item, value), ...])`` of a WRITE of ``data`` at ``address``: the items to
    store in order, or the error that refuses the whole write (and no items)."""
    key = (address, len(data))
    plans = servo._write_plans
    plan = plans[key] if key in plans else plans.setdefault(key, compile_write(servo.model, *key))
    if plan is None:
        return _plan_general(servo, address, data)
    if plan.error:
        return plan.error, []
    torque = servo.memory[64] == 1
    out: list[tuple[ControlItem, int]] = []
    for row in plan.rows:
        if row.refused:
            return row.refused, []
        if row.eeprom and torque:
            return ERR_ACCESS, []
        if row.partial:
            return row.partial, []
        item = row.item
        k = row.offset
        value = int.from_bytes(data[k : k + item.size], "little", signed=item.signed)
        if row.plain:
            if not item.min <= value <= item.max:
                return ERR_RANGE, []
        else:
            err = check_value(servo, item, value)
            if err:
                return err, []
        out.append((item, value))
    return ERR_OK, out


def _plan_general(
    servo: SimServo, address: int, data: bytes
) -> tuple[int, list[tuple[ControlItem, int]]]:
    """:func:`plan_write` byte by byte, following Indirect Address for Indirect Data."""
    if not data:
        return ERR_LENGTH, []
    if address < 0 or address + len(data) > len(servo.memory):
        return ERR_ACCESS, []
    # gather the bytes per target item (indirect data maps elsewhere)
    pieces: dict[str, tuple[ControlItem, bytearray, set[int], bool]] = {}
    order: list[str] = []
    for k, b in enumerate(data):
        a = address + k
        item = servo.model.item_at(a)
        if item is None:
            return ERR_ACCESS, []
        indirect = False
        if item.name.startswith("indirect_data_"):
            target = resolve(servo, a)
            titem = servo.model.item_at(target)
            if titem is None or titem.name.startswith("indirect_data_"):
                return ERR_ACCESS, []
            item, a, indirect = titem, target, True
        if item.name not in pieces:
            pieces[item.name] = (
                item,
                bytearray(servo.memory[item.address : item.end]),
                set(),
                indirect,
            )
            order.append(item.name)
        _, buf, covered, _ = pieces[item.name]
        buf[a - item.address] = b
        covered.add(a - item.address)
    plan: list[tuple[ControlItem, int]] = []
    for name in order:
        item, buf, covered, indirect = pieces[name]
        if item.access is not Access.RW:
            return ERR_ACCESS, []
        if item.address < EEPROM_END and servo.torque_enabled:
            return ERR_ACCESS, []
        full = len(covered) == item.size
        if not full and not indirect:
            return ERR_LENGTH, []
        value = decode(buf, item)
        if full:
            err = check_value(servo, item, value)
            if err:
                return err, []
        plan.append((item, value))
    return ERR_OK, plan


def check_value(servo: SimServo, item: ControlItem, value: int) -> int:
    name = item.name
    if not item.min <= value <= item.max:
        return ERR_RANGE
    if name == "operating_mode" and value not in [int(m) for m in servo.model.operating_modes]:
        return ERR_RANGE
    if name == "baud_rate" and value not in servo.model.baud_values:
        return ERR_RANGE
    if name == "bus_watchdog" and servo.memory[98] == WATCHDOG_TRIPPED_BYTE and value != 0:
        return ERR_RANGE
    if name in GOALS:
        if servo.memory[98] == WATCHDOG_TRIPPED_BYTE:
            return ERR_RANGE
        if name == "goal_position":
            if servo._mode == OperatingMode.POSITION and not (
                servo._u("min_position_limit") <= value <= servo._u("max_position_limit")
            ):
                return ERR_LIMIT
        elif item.limit is not None:
            bound = servo._u(item.limit[1])
            if abs(value) > bound:
                return ERR_LIMIT
    return ERR_OK
