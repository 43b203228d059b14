"""The Dynamixel X series as a driver family (``[bus] family = "dynamixel"``).

:data:`FAMILY` is what :func:`drivers.family.driver_family` returns for this folder: where
its bus class, scan, wire timing and tables live (loaded on first use: naming them loads no
SDK), and its rules for operating modes, shadow servos and Goal Position ticks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.family import DriverFamily

if TYPE_CHECKING:
    from trajectory.config import JointConfig

__all__ = ["FAMILY"]


def _operating_modes(model: str) -> tuple[str, ...]:
    """The config ``operating_mode`` names ``model``'s table has."""
    from drivers.dynamixel.models import MODELS
    from trajectory.config_model import OPERATING_MODES

    has = {int(m) for m in MODELS[model].operating_modes}
    return tuple(name for name, value in OPERATING_MODES.items() if value in has)


def _goal_ticks(joint: JointConfig) -> tuple[int, int]:
    """Goal Position ticks of ``joint``'s model in its operating mode (one turn in position
    mode, the register's range in the multi-turn modes)."""
    from drivers.dynamixel.models import MODELS

    one_turn = joint.operating_mode == "position"
    item = MODELS[joint.model].items["max_position_limit" if one_turn else "goal_position"]
    return int(item.min), int(item.max)


FAMILY = DriverFamily(
    name="dynamixel",
    label="dynamixel-sdk",
    bus="drivers.dynamixel.bus:DynamixelBus",
    has_watchdog=True,
    wire_cycle_time="drivers.dynamixel.scan:wire_cycle_time",
    scan="drivers.dynamixel.scan:scan_bus",
    models="drivers.dynamixel.models:MODELS",
    baud_rates="drivers.dynamixel.control_table:BAUD_RATES",
    operating_modes=_operating_modes,
    shadow_refusal=lambda joint: None,  # Secondary ID makes a shadow follow its primary
    goal_ticks=_goal_ticks,
    one_turn_hint="or, for a multi-turn joint, operating_mode = 'extended_position'",
)
