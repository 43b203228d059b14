"""The Dynamixel X-series models the library knows, as data: one row per model.

Each model is its control table (rows built by :mod:`drivers.dynamixel.control_table`
from what its page gives, by one recipe) plus the datasheet figures the simulator's motor
model needs. Sources, per model: the
ROBOTIS e-Manual page ``github.com/ROBOTIS-GIT/emanual``, ``docs/en/dxl/x/<model>.md``
(control table: addresses, initial values, ranges, units) and its specifications table
(stall torque, stall current and no-load speed at the recommended voltage). Where a page
range differs between e-Manual revisions (Drive Mode 0-5 on current pages, 0-13 on older
ones), the page read is the one named. Items only some firmware has (Acceleration Limit
40) are left out, as in the control tables' module.

==========  ======  ==============  =============  ==============================  =============
model       number  current unit    Current Limit  stall torque, current, voltage  no-load speed
==========  ======  ==============  =============  ==============================  =============
XM430-W350  1020    2.69 mA         1193           4.1 N·m, 2.3 A, 12 V            46 rpm
XL430-W250  1060    (Present Load)  -              1.5 N·m, 1.4 A, 12 V            61 rpm
XL330-M288  1200    1 mA            1750           0.52 N·m, 1.47 A, 5 V           103 rpm
XM540-W270  1120    2.69 mA         2047           10.6 N·m, 4.4 A, 12 V           30 rpm
XC430-W150  1070    (Present Load)  -              1.6 N·m, 1.4 A, 12 V            106 rpm
XC330-M288  1240    1 mA            2352           0.93 N·m, 1.80 A, 5 V           81 rpm
XH430-W350  1000    2.69 mA         648            3.4 N·m, 1.3 A, 12 V            30 rpm
XW540-T260  1170    2.69 mA         2047           9.5 N·m, 4.9 A, 12 V            40 rpm
==========  ======  ==============  =============  ==============================  =============

The XH430-W350 specification figures (3.4 N·m, 1.3 A, 30 rpm at 12 V) were not found in
the stored e-Manual text and are taken from the ROBOTIS product listing as remembered:
verify them before relying on the simulator's XH430 dynamics. XC430-W150 and XL430-W250
have no current sensing (Present Load instead, no Current Limit, no current-based
position mode).

Examples
--------
>>> MODELS["XM540-W270"].model_number, model_by_number(1240).name
(1120, 'XC330-M288')
>>> MODELS["XC430-W150"].current_unit is None
True
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

from drivers.dynamixel.control_table import (
    Access,
    ControlItem,
    OperatingMode,
    ServoModel,
    _common_eeprom,
    _common_ram,
    _item,
    _items,
)
from drivers.dynamixel.units import TICKS_PER_REV
from drivers.registers import model_by_number as _find_model

__all__ = ["MODELS", "model_by_number"]

_RPM = 2.0 * math.pi / 60.0  # rad/s per rpm (for the no-load speeds)
_R, _RW = Access.R, Access.RW
_ALL_MODES = (
    OperatingMode.CURRENT,
    OperatingMode.VELOCITY,
    OperatingMode.POSITION,
    OperatingMode.EXTENDED_POSITION,
    OperatingMode.CURRENT_BASED_POSITION,
    OperatingMode.PWM,
)
_NO_CURRENT_MODES = (
    OperatingMode.VELOCITY,
    OperatingMode.POSITION,
    OperatingMode.EXTENDED_POSITION,
    OperatingMode.PWM,
)
_X430_INDIRECT = ((168, 224, 28), (578, 634, 28))
_X330_INDIRECT = ((168, 208, 20),)
_MA = 2.69e-3  # A per Present Current unit of the X430/X540 models
_STARTUP = _item("startup_configuration", 60, 1, _RW, default=0, min=0, max=3)
_BACKUP_READY = _item("backup_ready", 147, 1, _R, default=0, min=0, max=1)
_PWM_SLOPE = _item(
    "pwm_slope", 62, 1, _RW, default=140, min=1, max=255, unit=0.001977 / 0.001, unit_name="V/s"
)


@dataclass(frozen=True)
class _Spec:
    """What one model's e-Manual page and specifications give (the rest is the X-series').

    ``voltage`` is Max and Min Voltage Limit as ``(default, min, max)`` each (0.1 V);
    ``velocity`` is Velocity Limit ``(default, max)``; ``gains`` are Velocity I, P and
    Position D, I, P; ``current`` is ``(Current Limit default, A per unit)``, None for a
    model that reports Present Load; ``x330`` selects the X330 layout (20 indirect items,
    baud values 0-6); ``eeprom``/``ram`` are the extra items, ``without`` names items the
    page lacks, ``defaults`` overrides initial values.
    """

    name: str
    number: int
    no_load_rpm: float
    stall: tuple[float, float, float]  # N·m, A, V
    velocity: tuple[int, int]
    gains: tuple[int, int, int, int, int]
    current: tuple[int, float] | None
    voltage: tuple[tuple[int, int, int], tuple[int, int, int]] = ((160, 95, 160), (95, 95, 160))
    temperature_limit: int = 80
    drive_mode_max: int = 5
    shutdown: int = 52
    x330: bool = False
    eeprom: tuple[ControlItem, ...] = (_STARTUP,)
    ram: tuple[ControlItem, ...] = (_BACKUP_READY,)
    without: tuple[str, ...] = ()
    defaults: tuple[tuple[str, int], ...] = ()


def _model(spec: _Spec) -> ServoModel:
    """The control table and motor figures of ``spec`` (the one X-series recipe)."""
    max_voltage, min_voltage = spec.voltage
    rows = _common_eeprom(
        temperature_limit=spec.temperature_limit,
        max_voltage=max_voltage,
        min_voltage=min_voltage,
        velocity_limit=(spec.velocity[0], 0, spec.velocity[1]),
        drive_mode_max=spec.drive_mode_max,
        shutdown=spec.shutdown,
        extra=spec.eeprom,
    )
    unit: float | None = None
    current_item = ("present_load", 1e-3, "fraction")
    goal_current = None
    if spec.current is not None:
        limit, unit = spec.current
        rows.insert(-4, _current_limit(limit, unit))
        current_item, goal_current = ("present_current", unit, "A"), (limit, limit)
    rows += _common_ram(
        gains=spec.gains,
        current_item=current_item,
        goal_current=goal_current,
        indirect=_X330_INDIRECT if spec.x330 else _X430_INDIRECT,
        indirect_max=227 if spec.x330 else 661,
        extra=spec.ram,
    )
    changed = dict(spec.defaults)
    rows = [
        replace(r, default=changed[r.name]) if r.name in changed else r
        for r in rows
        if r.name not in spec.without
    ]
    torque, current, volts = spec.stall
    return ServoModel(
        name=spec.name,
        model_number=spec.number,
        items=_items(rows, model_number=spec.number, firmware=46),
        no_load_speed=spec.no_load_rpm * _RPM,
        ticks_per_rev=TICKS_PER_REV,
        current_unit=unit,
        operating_modes=_ALL_MODES if unit is not None else _NO_CURRENT_MODES,
        stall_torque=torque,
        stall_current=current,
        nominal_voltage=volts,
        firmware_version=46,
        baud_values=(0, 1, 2, 3, 4, 5, 6) if spec.x330 else (0, 1, 2, 3, 4, 5, 6, 7),
    )


def _current_limit(default: int, unit: float) -> ControlItem:
    return _item(
        "current_limit", 38, 2, _RW, default=default, min=0, max=default, unit=unit, unit_name="A"
    )


def _external_ports() -> tuple[tuple[ControlItem, ...], tuple[ControlItem, ...]]:
    """External Port Mode 1-3 (EEPROM 56-58) and Data 1-3 (RAM 152-156) of the X540 family."""
    modes = tuple(
        _item(f"external_port_mode_{k + 1}", 56 + k, 1, _RW, default=3, min=0, max=3)
        for k in range(3)
    )
    data = tuple(
        _item(f"external_port_data_{k + 1}", 152 + 2 * k, 2, _RW, default=0, min=0, max=65535)
        for k in range(3)
    )
    return modes, data


_X330_EEPROM = (_STARTUP, _PWM_SLOPE)
_X330_VOLTAGE = ((70, 31, 70), (35, 31, 70))
_PORT_MODES, _PORT_DATA = _external_ports()

#: The models, one row each: name, Model Number, no-load speed (rpm), stall torque (N·m),
#: current (A) and voltage (V), Velocity Limit (default, max), gains, Current Limit
#: (default, A per unit) or None; then what the page has unlike the X-series defaults of
#: :class:`_Spec`. Each from ``docs/en/dxl/x/<model>.md``; the XM430 and XL430 pages have no
#: Startup Configuration / Backup Ready (see the module notes).
_SPECS = (
    _Spec("XM430-W350", 1020, 46.0, (4.1, 2.3, 12.0), (200, 1023), (1920, 100, 0, 0, 800),
          (1193, _MA), drive_mode_max=13, eeprom=(), ram=()),
    _Spec("XL430-W250", 1060, 61.0, (1.5, 1.4, 12.0), (265, 1023), (1000, 100, 4000, 0, 640),
          None, voltage=((140, 60, 140), (60, 60, 140)), temperature_limit=72,
          drive_mode_max=13, eeprom=(), ram=()),
    _Spec("XL330-M288", 1200, 103.0, (0.52, 1.47, 5.0), (445, 2047), (1600, 180, 0, 0, 400),
          (1750, 1e-3), voltage=_X330_VOLTAGE, temperature_limit=70, drive_mode_max=13,
          shutdown=53, x330=True, eeprom=_X330_EEPROM),
    _Spec("XM540-W270", 1120, 30.0, (10.6, 4.4, 12.0), (128, 1023), (1920, 100, 0, 0, 800),
          (2047, _MA), eeprom=(*_PORT_MODES, _STARTUP), ram=(_BACKUP_READY, *_PORT_DATA)),
    _Spec("XC430-W150", 1070, 106.0, (1.6, 1.4, 12.0), (460, 1023), (1920, 100, 0, 0, 460),
          None, voltage=((160, 60, 160), (60, 60, 160)), defaults=(("moving_threshold", 20),)),
    _Spec("XC330-M288", 1240, 81.0, (0.93, 1.80, 5.0), (350, 2047), (1600, 50, 500, 0, 1100),
          (2352, 1e-3), voltage=_X330_VOLTAGE, temperature_limit=70, x330=True,
          eeprom=_X330_EEPROM),
    # XH430-W350: the specification figures are not from the stored e-Manual (module notes)
    _Spec("XH430-W350", 1000, 30.0, (3.4, 1.3, 12.0), (130, 1023), (1920, 100, 0, 0, 900),
          (648, _MA)),
    # XW540-T260: no LED, no external ports
    _Spec("XW540-T260", 1170, 40.0, (9.5, 4.9, 12.0), (167, 1023), (1920, 100, 0, 0, 800),
          (2047, _MA), without=("led",)),
)  # fmt: skip


#: Servo models keyed by name.
MODELS: Mapping[str, ServoModel] = MappingProxyType({m.name: m for m in map(_model, _SPECS)})


def model_by_number(model_number: int) -> ServoModel:
    """Return the :class:`ServoModel` whose Model Number (address 0) is ``model_number``.

    Raises
    ------
    KeyError
        If no known model has that number; the message lists the known ones.
    """
    return _find_model(MODELS.values(), model_number, family="Dynamixel")
