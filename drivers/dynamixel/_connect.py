"""Connecting a :class:`~drivers.dynamixel.bus.DynamixelBus`: ping and check, then configure.

Rules: connect pings every configured ID (shadow servos included) and checks each model
against the config, failing with *one* :class:`~drivers.errors.ChainMismatch` listing the
missing IDs and the wrong models. Configure (torque off → EEPROM, written only when it
differs, since EEPROM wears out): shadow servos first (:mod:`drivers.dynamixel._joints`),
then each joint's operating mode, drive mode without reverse / time-based profile
(direction and offset live in software), Min/Max Position Limit from the config (position
mode), Current Limit (current-based mode), Return Delay Time 0 (opt-out); then RAM: Goal
Current (current-based mode), profile 0 (the servo chases each streamed goal), goal =
present position (no jump at torque on), torque on, Bus Watchdog armed (opt-out; firmware
>= 38).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from dynamixel_sdk import COMM_SUCCESS

from drivers._bus_common import check_chain
from drivers.dynamixel._joints import configure_joint, configure_shadow, goal_current
from drivers.dynamixel.control_table import WATCHDOG_TRIPPED
from drivers.dynamixel.models import model_by_number
from drivers.errors import HardwareFault

if TYPE_CHECKING:
    from drivers.bus import ServoInfo
    from drivers.dynamixel.bus import DynamixelBus

__all__ = ["WATCHDOG_FIRMWARE", "configure", "ensure", "ping_chain"]

#: First firmware with the Bus Watchdog (e-Manual).
WATCHDOG_FIRMWARE = 38


def ping_chain(bus: DynamixelBus) -> tuple[ServoInfo, ...]:
    """Ping every configured ID and check its model.

    Raises
    ------
    ChainMismatch
        One message listing every missing ID and every wrong model.
    """

    def probe(_k: int, sid: int) -> int | None:
        for _ in range(bus.retries + 1):
            n, result, _err = bus._sdk(bus._ph.ping, sid, op="ping")
            if result == COMM_SUCCESS:
                return int(n)
        return None

    bus._info = check_chain(
        bus._all_ids,
        [model.name for model in bus._all_models],
        probe=probe,
        lookup=model_by_number,
        firmware=lambda k: bus._read_item(k, "firmware_version"),
        baudrate=bus._port_baud(),
        joints=bus._read_names,
        port=bus._port_label(),
    )
    return bus._info


def configure(bus: DynamixelBus) -> None:
    """Operating mode, limits, return delay, profile, goal, torque on, watchdog."""
    bus._configured = True
    restore: list[int] = []
    n = len(bus._ids)
    for row, k in enumerate(bus._shadow_of, start=n):  # shadows first: they then follow
        configure_shadow(bus, k, row)
    for k in range(n):
        bus._write_item(k, "torque_enable", 0)
        wd = bus._read_item(k, "bus_watchdog")
        restore.append(0 if wd == WATCHDOG_TRIPPED else wd)
        if wd != 0:
            bus._write_item(k, "bus_watchdog", 0)
        configure_joint(bus, k)
        if bus.return_delay_zero:
            ensure(bus, k, "return_delay_time", 0)
        goal_current(bus, k)
        bus._write_item(k, "profile_acceleration", 0)
        bus._write_item(k, "profile_velocity", 0)
        present = bus._read_item(k, "present_position")
        goal = int(np.clip(present, bus._tick_lo[k], bus._tick_hi[k]))
        bus._write_item(k, "goal_position", goal)
    bus._watchdog_restore = tuple(restore)
    bus._profile = ((0,) * n, (0,) * n)
    faults = []
    for k in range(len(bus._all_ids)):
        bits = bus._read_item(k, "hardware_error_status")
        if bits:
            faults.append((bus._all_ids[k], bus._read_names[k], bits))
    if faults:
        raise HardwareFault(faults)
    for k in range(len(bus._ids)):
        bus._write_item(k, "torque_enable", 1)
    armed = []
    for k, info in enumerate(bus._info[:n] or [None] * n):
        ok = bus.watchdog is not None and (
            info is None or info.firmware is None or info.firmware >= WATCHDOG_FIRMWARE
        )
        if ok:
            bus._write_item(k, "bus_watchdog", bus._watchdog_value)
        armed.append(ok)
    bus._watchdog_armed = tuple(armed)


def ensure(bus: DynamixelBus, k: int, name: str, value: int) -> None:
    """Write an (EEPROM) item only when it differs: EEPROM wears out."""
    if bus._read_item(k, name) != value:
        bus._write_item(k, name, value)
