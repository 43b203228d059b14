"""Feetech STS as a driver family (``[bus] family = "feetech"``).

:data:`FAMILY` is what :func:`drivers.family.driver_family` returns for this folder (see
:mod:`drivers.dynamixel.family`). STS servos run in position mode only, have no Secondary
ID (no shadow servos), no multi-turn goal and no Bus Watchdog.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.family import DriverFamily

if TYPE_CHECKING:
    from trajectory.config import JointConfig

__all__ = ["FAMILY"]


def _shadow_refusal(joint: JointConfig) -> str | None:
    """Why ``joint`` cannot have a shadow servo (None when it has none)."""
    if not joint.shadow_ids:
        return None
    return (
        f"joint {joint.name!r}: ids = {list(joint.servo_ids)}, but Feetech STS servos "
        "have no Secondary ID to make a shadow servo follow its primary; give the joint "
        f"one servo (id = {joint.id}) and the other servo a joint of its own"
    )


def _goal_ticks(joint: JointConfig) -> tuple[int, int]:
    """Goal Position ticks of ``joint``'s model: its angle-limit register's range."""
    from drivers.feetech.control_table import MODELS

    item = MODELS[joint.model]["max_angle_limit"]
    return int(item.min), int(item.max)


FAMILY = DriverFamily(
    name="feetech",
    label="Feetech driver",
    bus="drivers.feetech.bus:FeetechBus",
    has_watchdog=False,  # the acceleration and speed registers carry the safety instead
    wire_cycle_time="drivers.feetech.link:wire_cycle_time",
    scan="drivers.feetech.link:scan_feetech",
    models="drivers.feetech.control_table:MODELS",
    baud_rates="drivers.feetech.control_table:BAUD_RATES",
    operating_modes=lambda model: ("position",),  # the driver writes operating mode 0
    shadow_refusal=_shadow_refusal,
    goal_ticks=_goal_ticks,
    one_turn_hint=(
        "the STS servos have no multi-turn mode: the range must not cross the 0/4095 "
        "wrap; hermite calibrate sets an offset that keeps it inside"
    ),
)
