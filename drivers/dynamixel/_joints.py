"""Per-joint servo options of a :class:`~drivers.dynamixel.bus.DynamixelBus`: operating
modes, current caps, holding, and dual-servo ("shadow") joints.

Rules:

- **Operating mode** per joint from the config: position (3), extended position (4) or
  current-based position (5); a model without the mode is refused when the bus is built.
  Min/Max Position Limit apply in position mode only (e-Manual), so they are written there
  only; in modes 4 and 5 the Goal Position range is the register's (±256 turns) and the
  config's limits are enforced in software.
- **Current cap** (mode 5): ``current_limit`` (A) goes to Current Limit (38, EEPROM, written
  only when it differs) and Goal Current (102); without one, Goal Current is set to the
  servo's Current Limit. A joint is **holding** when its current is within 90 % of the cap
  and it does not move (|velocity| < 0.1 rad/s): a gripper closed on an object.
- **Shadow servos** (``ids = [primary, shadow, ...]``): each shadow gets Secondary ID =
  the primary's ID, the primary's operating mode and limits, and reverse drive mode when
  ``shadow_reverse``; it then executes every RAM write addressed to the primary (torque,
  profile, the goal written once per cycle). Reads list the shadows too (each answers for
  itself); a shadow whose position differs from its primary's by more than
  :data:`SHADOW_TOLERANCE` marks the joint with
  :data:`~drivers.errors.SHADOW_DISAGREEMENT`, and its hardware errors count as the
  joint's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from drivers.dynamixel.control_table import DriveMode, OperatingMode, ServoModel
from drivers.errors import SHADOW_DISAGREEMENT
from trajectory.config import OPERATING_MODES
from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    from drivers.dynamixel.bus import DynamixelBus
    from trajectory.config import JointConfig

__all__ = [
    "HOLD_FRACTION",
    "HOLD_SPEED",
    "SHADOW_TOLERANCE",
    "JointServos",
    "configure_joint",
    "configure_shadow",
    "holding",
    "joint_servos",
    "shadow_check",
]

#: Largest primary/shadow position difference of a dual-servo joint, rad.
SHADOW_TOLERANCE = 0.1
#: A current-based joint holds when |current| >= this fraction of its cap ...
HOLD_FRACTION = 0.9
#: ... and |velocity| < this, rad/s.
HOLD_SPEED = 0.1


@dataclass(frozen=True)
class JointServos:
    """What one joint's servos are set to.

    Attributes
    ----------
    mode : OperatingMode
    current_raw : int or None
        Current Limit register value to write (mode 5 with ``current_limit``), else None.
    hold_current : float
        Current cap, A, above :data:`HOLD_FRACTION` of which the joint is holding (NaN when
        not current-based or the model has no current sensing).
    shadows : tuple of int
        Shadow servo IDs.
    shadow_reverse : bool
    """

    mode: OperatingMode
    current_raw: int | None
    hold_current: float
    shadows: tuple[int, ...]
    shadow_reverse: bool


def joint_servos(joint: JointConfig, model: ServoModel) -> JointServos:
    """Check ``joint``'s options against ``model`` and return them.

    Raises
    ------
    InvalidInput
        The model lacks the mode, or the current limit exceeds the model's range.
    """
    from drivers.family import check_operating_mode

    check_operating_mode(joint, "dynamixel")  # the rule every command's config load applies
    mode = OperatingMode(OPERATING_MODES[getattr(joint, "operating_mode", "position")])
    current_raw: int | None = None
    hold = math.nan
    limit = getattr(joint, "current_limit", None)
    if mode is OperatingMode.CURRENT_BASED_POSITION and model.current_unit is not None:
        item = model.items["current_limit"]
        if limit is not None:
            current_raw = round(limit / model.current_unit)
            if not 1 <= current_raw <= item.max:
                raise InvalidInput(
                    f"joint {joint.name!r}: current_limit {limit} A is outside the "
                    f"{model.name}'s range (0, {item.max * model.current_unit:.3f}] A",
                    argument="current_limit",
                )
        hold = (current_raw if current_raw is not None else item.default) * model.current_unit
    return JointServos(
        mode,
        current_raw,
        hold,
        tuple(getattr(joint, "shadow_ids", ())),
        bool(getattr(joint, "shadow_reverse", False)),
    )


def configure_joint(bus: DynamixelBus, k: int, row: int | None = None) -> None:
    """EEPROM of servo ``row`` (default the joint's own) for joint ``k``: operating mode,
    drive mode, position limits (mode 3), current limit (mode 5). Torque must be off."""
    from drivers.dynamixel._connect import ensure

    row = k if row is None else row
    servos = bus._servos[k]
    ensure(bus, row, "operating_mode", int(servos.mode))
    drive = bus._read_item(row, "drive_mode")
    wanted = drive & ~int(DriveMode.REVERSE | DriveMode.TIME_BASED_PROFILE)
    if row != k and servos.shadow_reverse:
        wanted |= int(DriveMode.REVERSE)
    if wanted != drive:
        bus._write_item(row, "drive_mode", wanted)
    if servos.mode is OperatingMode.POSITION:
        ensure(bus, row, "max_position_limit", int(bus._tick_hi[k]))
        ensure(bus, row, "min_position_limit", int(bus._tick_lo[k]))
    if servos.current_raw is not None:
        ensure(bus, row, "current_limit", servos.current_raw)


def configure_shadow(bus: DynamixelBus, k: int, row: int) -> None:
    """Shadow servo ``row`` of joint ``k``: torque off, watchdog clear, the joint's EEPROM
    settings, return delay, then Secondary ID = the primary's ID."""
    from drivers.dynamixel._connect import ensure

    bus._write_item(row, "torque_enable", 0)
    if bus._read_item(row, "bus_watchdog") != 0:
        bus._write_item(row, "bus_watchdog", 0)
    configure_joint(bus, k, row)
    if bus.return_delay_zero:
        ensure(bus, row, "return_delay_time", 0)
    ensure(bus, row, "secondary_id", bus._ids[k])


def goal_current(bus: DynamixelBus, k: int) -> None:
    """Goal Current of a current-based joint: its cap (the servo's Current Limit if none)."""
    servos = bus._servos[k]
    if servos.mode is not OperatingMode.CURRENT_BASED_POSITION:
        return
    if "goal_current" not in bus._models[k].items:
        return
    raw = servos.current_raw
    if raw is None:
        raw = bus._read_item(k, "current_limit")
    bus._write_item(k, "goal_current", raw)


def holding(
    bus: DynamixelBus, velocity: NDArray[np.float64], current: NDArray[np.float64]
) -> tuple[bool, ...]:
    """Per joint: a current-based joint pressing at its cap without moving."""
    cap = bus._hold_current
    if not bus._any_hold:
        return (False,) * len(cap)
    with np.errstate(invalid="ignore"):
        held = (np.abs(current) >= HOLD_FRACTION * cap) & (np.abs(velocity) < HOLD_SPEED)
    return tuple(bool(x) for x in np.where(np.isnan(cap), False, held))


def shadow_check(bus: DynamixelBus, positions: NDArray[np.float64], hardware: list[int]) -> None:
    """Mark joints whose shadows disagree with the primary (``positions``: raw ticks of
    every read row, primaries first); ``hardware`` is updated in place."""
    n = len(bus._ids)
    tol = SHADOW_TOLERANCE / bus._models[0].position_unit
    for row, k in enumerate(bus._shadow_of, start=n):
        if abs(positions[row] - positions[k]) > tol:
            hardware[k] |= SHADOW_DISAGREEMENT
        hardware[k] |= hardware[row]
