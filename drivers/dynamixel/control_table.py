"""Dynamixel X-series control tables, as plain data: items, register enums, table builders.

The models themselves (one row per model, naming its e-Manual source) are in
:mod:`drivers.dynamixel.models`, built from the rows defined here. One table serves both
sides of the wire: the driver (``drivers.dynamixel.bus``) uses it to
address registers and convert units, and the simulator (``sim``) uses it to lay out each
simulated servo's memory and enforce its access rules. Nothing here does I/O.

Sources: the ROBOTIS e-Manual control tables (github.com/ROBOTIS-GIT/emanual,
``docs/en/dxl/x/*.md``; each model names its page in :mod:`drivers.dynamixel.models`), and
``../shared/reference/dynamixel.md``. The wire format's constants and
enums (instructions, status errors) are in :mod:`drivers.dynamixel.protocol`. Items that only some
firmware revisions have and whose presence could not be pinned down (Acceleration Limit 40
on XM430/XL430, Startup Configuration and Backup Ready on XM430/XL430) are left out on
purpose: a register that is not here reads as 0 and rejects writes in the simulator.
Goal PWM and Goal Current default to their limits: the e-Manual resets Goal PWM to PWM
Limit on a mode change, and both cap the output in every mode.

Conventions
-----------
* ``ControlItem.unit`` is the SI value of one register unit (rad, rad/s, rad/s², A, V, s,
  °C, fraction), so ``si = raw * item.unit``; ``unit_name`` names that SI unit. Items with
  no physical unit (IDs, modes, flags) have ``unit = 1.0`` and ``unit_name = ""``.
* ``min``/``max`` are the fixed range of the raw register (a write outside it is a *Data
  Range Error*). ``limit`` names the items that bound it further at run time (a write
  outside those is a *Data Limit Error*), e.g. Goal Position between Min and Max Position
  Limit in position mode.
* Position tick 2048 is 0 rad (``POSITION_CENTER``); 4096 ticks per turn.

Examples
--------
>>> from drivers.dynamixel.models import MODELS, model_by_number
>>> xm = MODELS["XM430-W350"]
>>> item = xm.items["goal_position"]
>>> (item.address, item.size, item.access.value, item.area.value)
(116, 4, 'RW', 'RAM')
>>> model_by_number(1200).name
'XL330-M288'
>>> round(xm.items["present_velocity"].unit, 6)  # 0.229 rpm in rad/s
0.023981
>>> xm.item_at(132).name
'present_position'
>>> BAUD_RATES[3]
1000000
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

from drivers.dynamixel.protocol import MAX_ID
from drivers.dynamixel.units import (
    POSITION_CENTER,
    POSITION_UNIT,
    PROFILE_ACCEL_UNIT,
    VELOCITY_UNIT,
)
from drivers.registers import Access, Area, Register, RegisterTable, area_of

__all__ = [
    "BAUD_RATES",
    "EEPROM_END",
    "POSITION_CENTER",
    "WATCHDOG_TRIPPED",
    "Access",
    "Area",
    "ControlItem",
    "DriveMode",
    "HardwareError",
    "MovingStatus",
    "OperatingMode",
    "ServoModel",
]

#: First RAM address; addresses below it are EEPROM (writable only with torque off).
EEPROM_END = 64
#: Bus Watchdog (a signed item) once it expired: the servo stopped, goals are refused.
WATCHDOG_TRIPPED = -1


class HardwareError(enum.IntFlag):
    """Bits of Hardware Error Status (address 70) and of the Shutdown mask (address 63)."""

    INPUT_VOLTAGE = 0x01
    MOTOR_HALL_SENSOR = 0x02
    OVERHEATING = 0x04
    MOTOR_ENCODER = 0x08
    ELECTRICAL_SHOCK = 0x10
    OVERLOAD = 0x20

    @property
    def message(self) -> str:
        """The bit's name in words, e.g. ``"motor hall sensor"``."""
        return str(self.name).lower().replace("_", " ")


class OperatingMode(enum.IntEnum):
    """Operating Mode (address 11) values."""

    CURRENT = 0
    VELOCITY = 1
    POSITION = 3
    EXTENDED_POSITION = 4
    CURRENT_BASED_POSITION = 5
    PWM = 16


class DriveMode(enum.IntFlag):
    """Drive Mode (address 10) bits."""

    REVERSE = 0x01
    TIME_BASED_PROFILE = 0x04
    TORQUE_ON_BY_GOAL_UPDATE = 0x08


class MovingStatus(enum.IntFlag):
    """Moving Status (address 123) bits; bits 4-5 hold the profile type (0-3)."""

    IN_POSITION = 0x01
    PROFILE_ONGOING = 0x02
    FOLLOWING_ERROR = 0x08


#: Baud Rate register value (address 8) -> bits per second (values 0-7 in order).
BAUD_RATES: Mapping[int, int] = MappingProxyType(
    dict(enumerate((9_600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000)))
)


@dataclass(frozen=True)
class ControlItem(Register):
    """One register of an X-series control table: a ``Register`` plus sign and limits.

    Values are raw; ``area`` is EEPROM below address 64 (:data:`EEPROM_END`); a write
    outside ``min``..``max`` is a Data Range Error.

    Parameters
    ----------
    signed : bool
        Two's-complement register.
    limit : tuple of str, optional
        ``(lower_item, upper_item)`` bounding the value at run time; a leading ``"-"``
        on ``lower_item`` means the negated upper item (``("-velocity_limit",
        "velocity_limit")``). Violations are Data Limit Errors.
    """

    signed: bool = False
    limit: tuple[str, str] | None = None


@dataclass(frozen=True)
class ServoModel(RegisterTable[ControlItem]):
    """Static description of one servo model.

    Parameters
    ----------
    name : str
        e.g. ``"XM430-W350"``.
    model_number : int
        Value of Model Number (address 0).
    items : Mapping[str, ControlItem]
        Control table keyed by item name (read-only mapping).
    no_load_speed : float
        Output speed with no load at the nominal voltage, rad/s.
    ticks_per_rev : int
        Position ticks per output revolution.
    current_unit : float or None
        Amperes per Present Current unit; ``None`` when the model reports Present Load
        (0.1 % of maximum torque) instead of current.
    operating_modes : tuple of OperatingMode
        Modes the model accepts in Operating Mode (address 11).
    stall_torque : float
        Stall torque at the nominal voltage, N·m.
    stall_current : float
        Stall current at the nominal voltage, A.
    nominal_voltage : float
        Supply voltage the speed and torque figures refer to, V.
    firmware_version : int
        Firmware Version (address 6) the table describes.
    baud_values : tuple of int
        Baud Rate register values the model accepts (keys of ``BAUD_RATES``).
    """

    name: str
    model_number: int
    items: Mapping[str, ControlItem]
    no_load_speed: float
    ticks_per_rev: int
    current_unit: float | None
    operating_modes: tuple[OperatingMode, ...]
    stall_torque: float
    stall_current: float
    nominal_voltage: float
    firmware_version: int = 46
    baud_values: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7)

    @property
    def position_unit(self) -> float:
        """Radians per position tick."""
        return 2.0 * math.pi / self.ticks_per_rev


_R, _RW = Access.R, Access.RW


def _item(
    name: str,
    address: int,
    size: int,
    access: Access,
    *,
    default: int,
    min: int,
    max: int,
    unit: float = 1.0,
    unit_name: str = "",
    signed: bool = False,
    limit: tuple[str, str] | None = None,
) -> ControlItem:
    """One row of a table: a :class:`ControlItem` whose area follows from its address."""
    raw = (default, min, max)
    return _ranged(name, address, size, raw, unit, unit_name, access, signed=signed, limit=limit)


def _ranged(
    name: str,
    address: int,
    size: int,
    raw: tuple[int, int, int],
    unit: float = 1.0,
    unit_name: str = "",
    access: Access = _RW,
    *,
    signed: bool = False,
    limit: tuple[str, str] | None = None,
) -> ControlItem:
    """:func:`_item` with ``(default, min, max)`` as one tuple ``raw`` (read-write by default)."""
    return ControlItem(
        name=name,
        address=address,
        size=size,
        access=access,
        area=area_of(address, eeprom_end=EEPROM_END),
        default=raw[0],
        min=raw[1],
        max=raw[2],
        unit=unit,
        unit_name=unit_name,
        signed=signed,
        limit=limit,
    )


def _common_eeprom(
    *,
    temperature_limit: int,
    max_voltage: tuple[int, int, int],
    min_voltage: tuple[int, int, int],
    velocity_limit: tuple[int, int, int],
    drive_mode_max: int,
    shutdown: int = 52,
    extra: tuple[ControlItem, ...] = (),
) -> list[ControlItem]:
    rows: list[ControlItem] = [
        *_eeprom_identity(drive_mode_max),
        _ranged("homing_offset", 20, 4, (0, -1044479, 1044479), POSITION_UNIT, "rad", signed=True),
        _ranged("moving_threshold", 24, 4, (10, 0, 1023), VELOCITY_UNIT, "rad/s"),
        _ranged("temperature_limit", 31, 1, (temperature_limit, 0, 100), 1.0, "degC"),
        _ranged("max_voltage_limit", 32, 2, max_voltage, 0.1, "V"),
        _ranged("min_voltage_limit", 34, 2, min_voltage, 0.1, "V"),
        _item("pwm_limit", 36, 2, _RW, default=885, min=0, max=885, unit=1.0 / 885.0),
        _ranged("velocity_limit", 44, 4, velocity_limit, VELOCITY_UNIT, "rad/s"),
        _ranged("max_position_limit", 48, 4, (4095, 0, 4095), POSITION_UNIT, "rad"),
        _ranged("min_position_limit", 52, 4, (0, 0, 4095), POSITION_UNIT, "rad"),
        *extra,
        _item("shutdown", 63, 1, _RW, default=shutdown, min=0, max=255),
    ]
    return rows


def _eeprom_identity(drive_mode_max: int) -> list[ControlItem]:
    """Model Number .. Protocol Type: the same on every X-series model."""
    return [
        _item("model_number", 0, 2, _R, default=0, min=0, max=65535),
        _item("model_information", 2, 4, _R, default=0, min=0, max=2**32 - 1),
        _item("firmware_version", 6, 1, _R, default=0, min=0, max=255),
        _item("id", 7, 1, _RW, default=1, min=0, max=MAX_ID),
        _item("baud_rate", 8, 1, _RW, default=1, min=0, max=7),
        _item(
            "return_delay_time", 9, 1, _RW, default=250, min=0, max=254, unit=2e-06, unit_name="s"
        ),
        _item("drive_mode", 10, 1, _RW, default=0, min=0, max=drive_mode_max),
        _item("operating_mode", 11, 1, _RW, default=3, min=0, max=16),
        _item("secondary_id", 12, 1, _RW, default=255, min=0, max=255),
        _item("protocol_type", 13, 1, _RW, default=2, min=1, max=2),
    ]


def _common_ram(
    *,
    gains: tuple[int, int, int, int, int],
    current_item: tuple[str, float, str],
    goal_current: tuple[int, int] | None,
    indirect: tuple[tuple[int, int, int], ...],
    indirect_max: int,
    extra: tuple[ControlItem, ...] = (),
) -> list[ControlItem]:
    cur_name, cur_unit, cur_unit_name = current_item
    rows = _ram_control(gains)
    rows += _ram_goals(cur_unit, goal_current)
    rows += _ram_present(cur_name, cur_unit, cur_unit_name)
    rows += [*extra, *_indirect(indirect, indirect_max)]
    return rows


def _ram_control(gains: tuple[int, int, int, int, int]) -> list[ControlItem]:
    """Torque Enable .. Goal PWM: switches, gains and the watchdog."""
    vel_i, vel_p, pos_d, pos_i, pos_p = gains
    return [
        _item("torque_enable", 64, 1, _RW, default=0, min=0, max=1),
        _item("led", 65, 1, _RW, default=0, min=0, max=1),
        _item("status_return_level", 68, 1, _RW, default=2, min=0, max=2),
        _item("registered_instruction", 69, 1, _R, default=0, min=0, max=1),
        _item("hardware_error_status", 70, 1, _R, default=0, min=0, max=255),
        _item("velocity_i_gain", 76, 2, _RW, default=vel_i, min=0, max=16383),
        _item("velocity_p_gain", 78, 2, _RW, default=vel_p, min=0, max=16383),
        _item("position_d_gain", 80, 2, _RW, default=pos_d, min=0, max=16383),
        _item("position_i_gain", 82, 2, _RW, default=pos_i, min=0, max=16383),
        _item("position_p_gain", 84, 2, _RW, default=pos_p, min=0, max=16383),
        _item("feedforward_2nd_gain", 88, 2, _RW, default=0, min=0, max=16383),
        _item("feedforward_1st_gain", 90, 2, _RW, default=0, min=0, max=16383),
        _item(
            "bus_watchdog",
            98,
            1,
            _RW,
            default=0,
            min=0,
            max=127,
            unit=0.02,
            unit_name="s",
            signed=True,
        ),
        _item(
            "goal_pwm",
            100,
            2,
            _RW,
            default=885,
            min=-885,
            max=885,
            unit=1.0 / 885.0,
            signed=True,
            limit=("-pwm_limit", "pwm_limit"),
        ),
    ]


def _ram_goals(cur_unit: float, goal_current: tuple[int, int] | None) -> list[ControlItem]:
    """Goal Current (on models that have it) .. Goal Position."""
    rows: list[ControlItem] = []
    if goal_current is not None:
        rows.append(
            _item(
                "goal_current",
                102,
                2,
                _RW,
                default=goal_current[0],
                min=-goal_current[1],
                max=goal_current[1],
                unit=cur_unit,
                unit_name="A",
                signed=True,
                limit=("-current_limit", "current_limit"),
            )
        )
    rows += [
        _item(
            "goal_velocity",
            104,
            4,
            _RW,
            default=0,
            min=-(2**31),
            max=2**31 - 1,
            unit=VELOCITY_UNIT,
            unit_name="rad/s",
            signed=True,
            limit=("-velocity_limit", "velocity_limit"),
        ),
        _item(
            "profile_acceleration",
            108,
            4,
            _RW,
            default=0,
            min=0,
            max=32767,
            unit=PROFILE_ACCEL_UNIT,
            unit_name="rad/s^2",
        ),
        _item(
            "profile_velocity",
            112,
            4,
            _RW,
            default=0,
            min=0,
            max=32767,
            unit=VELOCITY_UNIT,
            unit_name="rad/s",
        ),
        _ranged(
            "goal_position",
            116,
            4,
            (0, -1048575, 1048575),
            POSITION_UNIT,
            "rad",
            signed=True,
            limit=("min_position_limit", "max_position_limit"),
        ),
    ]
    return rows


def _ram_present(cur_name: str, cur_unit: float, cur_unit_name: str) -> list[ControlItem]:
    """Realtime Tick .. Present Temperature: what the servo reports."""
    return [
        _item("realtime_tick", 120, 2, _R, default=0, min=0, max=32767, unit=0.001, unit_name="s"),
        _item("moving", 122, 1, _R, default=0, min=0, max=1),
        _item("moving_status", 123, 1, _R, default=0, min=0, max=255),
        _item(
            "present_pwm", 124, 2, _R, default=0, min=-885, max=885, unit=1.0 / 885.0, signed=True
        ),
        _item(
            cur_name,
            126,
            2,
            _R,
            default=0,
            min=-32768,
            max=32767,
            unit=cur_unit,
            unit_name=cur_unit_name,
            signed=True,
        ),
        _reported_i32("present_velocity", 128, VELOCITY_UNIT, "rad/s"),
        _reported_i32("present_position", 132, POSITION_UNIT, "rad"),
        _reported_i32("velocity_trajectory", 136, VELOCITY_UNIT, "rad/s"),
        _reported_i32("position_trajectory", 140, POSITION_UNIT, "rad"),
        _item(
            "present_input_voltage",
            144,
            2,
            _R,
            default=0,
            min=0,
            max=65535,
            unit=0.1,
            unit_name="V",
        ),
        _item("present_temperature", 146, 1, _R, default=0, min=0, max=255, unit_name="degC"),
    ]


def _reported_i32(name: str, address: int, unit: float, unit_name: str) -> ControlItem:
    """A read-only signed 4-byte item over the full int32 range (what the servo reports)."""
    return _item(
        name,
        address,
        4,
        _R,
        default=0,
        min=-(2**31),
        max=2**31 - 1,
        unit=unit,
        unit_name=unit_name,
        signed=True,
    )


def _indirect(indirect: tuple[tuple[int, int, int], ...], indirect_max: int) -> list[ControlItem]:
    """Indirect Address and Data items: ``(address start, data start, count)`` per bank."""
    rows: list[ControlItem] = []
    n = 0
    for addr_start, data_start, count in indirect:
        for k in range(count):
            rows.append(
                _item(
                    f"indirect_address_{n + k + 1}",
                    addr_start + 2 * k,
                    2,
                    _RW,
                    default=data_start + k,
                    min=64,
                    max=indirect_max,
                )
            )
        for k in range(count):
            name = f"indirect_data_{n + k + 1}"
            rows.append(_item(name, data_start + k, 1, _RW, default=0, min=0, max=255))
        n += count
    return rows


def _items(
    rows: list[ControlItem], *, model_number: int, firmware: int
) -> Mapping[str, ControlItem]:
    items: dict[str, ControlItem] = {}
    for row in rows:
        if row.name == "model_number":
            row = replace(row, default=model_number)
        elif row.name == "firmware_version":
            row = replace(row, default=firmware)
        items[row.name] = row
    return MappingProxyType(items)


def __getattr__(name: str) -> object:
    """``MODELS`` and ``model_by_number`` moved to :mod:`drivers.dynamixel.models`."""
    if name in ("MODELS", "model_by_number"):
        from drivers.dynamixel import models

        return getattr(models, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
