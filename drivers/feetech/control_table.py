"""Feetech STS control tables and protocol constants, as plain data.

One table serves both sides of the wire: the driver (:mod:`drivers.feetech.bus`) addresses
registers and converts units with it, the simulated servo (``sim.feetech``) lays out its
memory and access rules with it. Nothing here does I/O.

Sources: ``../shared/reference/feetech.md`` (LeRobot ``motors/feetech/tables.py``, the
official ``scservo_sdk``, FTServo ``SMS_STS.h``, rustypot ``sts3215.rs``, the aifitlab and
juxitech memory-table analyses). Where they disagree the choice is noted on the row.

Conventions
-----------
* ``ControlItem.unit`` is the SI value of one register unit (rad, rad/s, rad/s², A, V, s,
  °C, fraction of full torque), so ``si = value * item.unit``; ``unit_name`` names it.
* ``sign_bit`` is the bit that holds the sign of a sign-magnitude register (``None`` for an
  unsigned one); ``min``/``max`` bound the decoded value.
* Addresses below :data:`EEPROM_END` are EEPROM: a write takes effect at once and is kept
  over a power cycle only while Lock (55) is 0 (juxitech: "1 = writes to EEPROM are not
  saved at power-off"). Lock reads 1 after power-up (unconfirmed; LeRobot always writes 0
  before and 1 after an EEPROM write, which works either way).
* Position step 2048 is 0 rad; 4096 steps per turn.
* Speed unit ⚠: the official SDK (2024) times moves with 1 unit = 50 step/s (0.732 rpm);
  an older fork reads the factory unit as 1 step/s. :data:`SPEED_UNIT_STEPS` takes the
  official reading: if the servo's unit is the smaller one, goal speeds written from the
  joint limits are 50 times *slower* than meant — the safe side.

Examples
--------
>>> sts = MODELS["STS3215"]
>>> item = sts["goal_position"]
>>> (item.address, item.size, item.sign_bit, item.area.value)
(42, 2, 15, 'RAM')
>>> model_by_number(777).name
'STS3215'
>>> sts.item_at(57).name
'present_position'
>>> BAUD_RATES[0], ERROR_BITS[5]
(1000000, 'overload')
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from drivers.feetech.protocol import from_sign_magnitude, to_sign_magnitude
from drivers.registers import Access, Area, Register, RegisterTable, area_of
from drivers.registers import model_by_number as _find_model

__all__ = [
    "ACCEL_UNIT_STEPS",
    "BAUD_RATES",
    "EEPROM_END",
    "ERROR_BITS",
    "LEROBOT_BAUD_RATES",
    "MODELS",
    "POSITION_CENTER",
    "SPEED_UNIT_STEPS",
    "STEPS_PER_REV",
    "Access",
    "Area",
    "ControlItem",
    "ErrorBit",
    "OperatingMode",
    "Phase",
    "ServoModel",
    "model_by_number",
]

#: Steps per output revolution.
STEPS_PER_REV = 4096
#: Step that maps to 0 rad (before the config's offset and direction).
POSITION_CENTER = 2048
#: First RAM address (torque enable); lower addresses are EEPROM.
EEPROM_END = 40
#: step/s per Goal/Present Speed unit (official SDK; see the module notes).
SPEED_UNIT_STEPS = 50.0
#: step/s² per Acceleration unit.
ACCEL_UNIT_STEPS = 100.0

_STEP = 2.0 * math.pi / STEPS_PER_REV


class ErrorBit(enum.IntFlag):
    """Bits of the status ERR byte, of Status (65) and of the protection masks (19, 20)."""

    VOLTAGE = 0x01
    ANGLE_SENSOR = 0x02
    OVERHEAT = 0x04
    OVERCURRENT = 0x08
    OVERLOAD = 0x20


#: ERR / Status bit number -> name (``scservo_sdk`` ``ERRBIT_*``, juxitech).
ERROR_BITS: Mapping[int, str] = MappingProxyType(
    {0: "voltage", 1: "angle sensor", 2: "overheat", 3: "over-current", 5: "overload"}
)


class OperatingMode(enum.IntEnum):
    """Operating mode (33)."""

    POSITION = 0
    SPEED = 1
    PWM = 2
    STEP = 3


class Phase(enum.IntFlag):
    """Phase (18) bits (juxitech; only MULTI_TURN_FEEDBACK is acted on by the driver)."""

    DRIVE_DIRECTION = 0x01
    SPEED_UNIT = 0x04
    SPEED_ZERO = 0x08
    MULTI_TURN_FEEDBACK = 0x10
    FEEDBACK_DIRECTION = 0x80


#: Baud rate code (6) -> bit/s, codes 0-7 in order (FTServo ``INST.h``, official SDK;
#: LeRobot differs on 5-7).
BAUD_RATES: Mapping[int, int] = MappingProxyType(
    dict(enumerate((1_000_000, 500_000, 250_000, 128_000, 115_200, 76_800, 57_600, 38_400)))
)


#: LeRobot's reading of the same register (``motors/feetech/tables.py``): codes 5-7 are
#: 57 600, 38 400 and 19 200 there. Unconfirmed which one the firmware follows; the
#: simulated servo takes either (``StsServo(baud_rates=...)``).
LEROBOT_BAUD_RATES: Mapping[int, int] = MappingProxyType(
    {**BAUD_RATES, 5: 57_600, 6: 38_400, 7: 19_200}
)


@dataclass(frozen=True)
class ControlItem(Register):
    """One register of a Feetech control table: a ``Register`` plus its codec.

    ``size`` is 1 or 2 bytes; ``default``, ``min`` and ``max`` are decoded values.

    Parameters
    ----------
    sign_bit : int or None
        Sign bit of a sign-magnitude register.
    """

    sign_bit: int | None = None

    def encode(self, value: int) -> bytes:
        """The register bytes of a decoded value (sign-magnitude where the item is signed).

        Raises
        ------
        ValueError
            If ``value`` is outside ``[min, max]``.
        """
        v = int(value)
        if not self.min <= v <= self.max:
            raise ValueError(f"{self.name}: {v} is outside {self.min}..{self.max}")
        if self.sign_bit is not None:
            v = to_sign_magnitude(v, self.sign_bit)
        return v.to_bytes(self.size, "little")

    def decode(self, data: bytes | bytearray | memoryview) -> int:
        """The decoded value of the register bytes ``data`` (``size`` bytes)."""
        raw = int.from_bytes(bytes(data), "little")
        return raw if self.sign_bit is None else from_sign_magnitude(raw, self.sign_bit)


@dataclass(frozen=True)
class ServoModel(RegisterTable[ControlItem]):
    """Static description of one Feetech servo model.

    Parameters
    ----------
    name : str
    model_number : int
        Value of Model Number (3).
    items : Mapping[str, ControlItem]
    firmware : tuple of int
        (major, minor) firmware the table describes.
    no_load_speed : float
        Output speed without load at the nominal voltage, rad/s.
    stall_torque : float
        N·m at the nominal voltage.
    stall_current : float
        A at the nominal voltage.
    nominal_voltage : float
        V.
    """

    name: str
    model_number: int
    items: Mapping[str, ControlItem]
    firmware: tuple[int, int]
    no_load_speed: float
    stall_torque: float
    stall_current: float
    nominal_voltage: float

    @property
    def position_unit(self) -> float:
        """Radians per position step."""
        return _STEP


_R, _RW = Access.R, Access.RW
_SPEED = SPEED_UNIT_STEPS * _STEP
_ACCEL = ACCEL_UNIT_STEPS * _STEP
_MA = 6.5e-3  # A per current unit

# name, address, size, access, default, min, max, unit, unit_name, sign_bit
_Row = tuple[str, int, int, Access, int, int, int, float, str, int | None]
_STS3215_ROWS: tuple[_Row, ...] = (
    ("firmware_major", 0, 1, _R, 3, 0, 255, 1.0, "", None),
    ("firmware_minor", 1, 1, _R, 10, 0, 255, 1.0, "", None),
    ("byte_order", 2, 1, _R, 0, 0, 1, 1.0, "", None),
    ("model_number", 3, 2, _R, 777, 0, 65535, 1.0, "", None),
    ("id", 5, 1, _RW, 1, 0, 253, 1.0, "", None),
    ("baud_rate", 6, 1, _RW, 0, 0, 7, 1.0, "", None),
    # ⚠ 2 µs units per LeRobot; "not functional" per aifitlab: sim.feetech makes it a parameter
    ("return_delay", 7, 1, _RW, 0, 0, 254, 2e-6, "s", None),
    ("status_return_level", 8, 1, _RW, 1, 0, 1, 1.0, "", None),
    ("min_angle_limit", 9, 2, _RW, 0, 0, 4094, _STEP, "rad", None),
    ("max_angle_limit", 11, 2, _RW, 4095, 0, 4095, _STEP, "rad", None),
    ("max_temperature", 13, 1, _RW, 70, 0, 100, 1.0, "degC", None),
    ("max_voltage", 14, 1, _RW, 80, 0, 254, 0.1, "V", None),
    ("min_voltage", 15, 1, _RW, 40, 0, 254, 0.1, "V", None),
    ("max_torque", 16, 2, _RW, 1000, 0, 1000, 1e-3, "fraction", None),
    ("phase", 18, 1, _RW, 0, 0, 255, 1.0, "", None),
    ("unload_condition", 19, 1, _RW, 44, 0, 255, 1.0, "", None),
    ("led_alarm_condition", 20, 1, _RW, 47, 0, 255, 1.0, "", None),
    ("position_p", 21, 1, _RW, 32, 0, 255, 1.0, "", None),
    ("position_d", 22, 1, _RW, 32, 0, 255, 1.0, "", None),
    ("position_i", 23, 1, _RW, 0, 0, 255, 1.0, "", None),
    # ⚠ one source gives size 1; LeRobot's table and rustypot give 2
    ("min_startup_force", 24, 2, _RW, 16, 0, 1000, 1e-3, "fraction", None),
    ("cw_dead_zone", 26, 1, _RW, 1, 0, 32, _STEP, "rad", None),
    ("ccw_dead_zone", 27, 1, _RW, 1, 0, 32, _STEP, "rad", None),
    ("protection_current", 28, 2, _RW, 500, 0, 511, _MA, "A", None),
    ("angular_resolution", 30, 1, _RW, 1, 1, 3, 1.0, "", None),
    ("homing_offset", 31, 2, _RW, 0, -2047, 2047, _STEP, "rad", 11),
    ("operating_mode", 33, 1, _RW, 0, 0, 3, 1.0, "", None),
    ("protective_torque", 34, 1, _RW, 20, 0, 100, 0.01, "fraction", None),
    ("protection_time", 35, 1, _RW, 200, 0, 254, 0.01, "s", None),
    ("overload_torque", 36, 1, _RW, 80, 0, 100, 0.01, "fraction", None),
    ("speed_p", 37, 1, _RW, 10, 0, 100, 1.0, "", None),
    ("overcurrent_time", 38, 1, _RW, 200, 0, 254, 0.01, "s", None),
    ("speed_i", 39, 1, _RW, 10, 0, 100, 1.0, "", None),
    ("torque_enable", 40, 1, _RW, 0, 0, 128, 1.0, "", None),
    ("acceleration", 41, 1, _RW, 0, 0, 254, _ACCEL, "rad/s^2", None),
    ("goal_position", 42, 2, _RW, 0, -32767, 32767, _STEP, "rad", 15),
    ("goal_time", 44, 2, _RW, 0, 0, 65535, 1e-3, "s", None),
    ("goal_speed", 46, 2, _RW, 0, -32767, 32767, _SPEED, "rad/s", 15),
    ("torque_limit", 48, 2, _RW, 1000, 0, 1000, 1e-3, "fraction", None),
    ("lock", 55, 1, _RW, 1, 0, 1, 1.0, "", None),
    ("present_position", 56, 2, _R, 0, -32767, 32767, _STEP, "rad", 15),
    ("present_speed", 58, 2, _R, 0, -32767, 32767, _SPEED, "rad/s", 15),
    ("present_load", 60, 2, _R, 0, -1000, 1000, 1e-3, "fraction", 10),
    ("present_voltage", 62, 1, _R, 0, 0, 255, 0.1, "V", None),
    ("present_temperature", 63, 1, _R, 0, 0, 255, 1.0, "degC", None),
    ("registered", 64, 1, _R, 0, 0, 1, 1.0, "", None),
    ("status", 65, 1, _R, 0, 0, 255, 1.0, "", None),
    ("moving", 66, 1, _R, 0, 0, 1, 1.0, "", None),
    ("present_current", 69, 2, _R, 0, -32767, 32767, _MA, "A", 15),
)


def _items(rows: tuple[_Row, ...]) -> Mapping[str, ControlItem]:
    out = {}
    for name, address, size, access, default, lo, hi, unit, unit_name, sign_bit in rows:
        area = area_of(address, eeprom_end=EEPROM_END)
        out[name] = ControlItem(
            name, address, size, access, area, default, lo, hi, unit, unit_name, sign_bit
        )
    return MappingProxyType(out)


#: Servo models keyed by name. STS3215 figures: the 7.4 V version (C001, as on SO-101),
#: 19.5 kg·cm stall torque, 2.7 A stall current, 0.222 s/60° without load (Feetech
#: datasheet as quoted by the SO-ARM100 bill of materials).
MODELS: Mapping[str, ServoModel] = MappingProxyType(
    {
        "STS3215": ServoModel(
            name="STS3215",
            model_number=777,
            items=_items(_STS3215_ROWS),
            firmware=(3, 10),
            no_load_speed=(math.pi / 3.0) / 0.222,
            stall_torque=19.5 * 0.0980665,
            stall_current=2.7,
            nominal_voltage=7.4,
        )
    }
)


def model_by_number(model_number: int) -> ServoModel:
    """The model whose Model Number (3) is ``model_number``.

    Raises
    ------
    KeyError
        No known model has that number; the message lists the known ones.
    """
    return _find_model(MODELS.values(), model_number, family="Feetech")
