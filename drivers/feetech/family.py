"""Feetech STS as a driver family (``[bus] family = "feetech"``).

:data:`FAMILY` is what :func:`drivers.family.driver_family` returns for this folder (see
:mod:`drivers.dynamixel.family` for the questions it answers). STS servos run in position
mode only, have no Secondary ID (no shadow servos) and no multi-turn goal. Imports are lazy:
only :meth:`make_bus` and :meth:`scan` load pyserial.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from drivers.bus import ServoBus, ServoInfo
    from trajectory.config import JointConfig, RobotConfig

__all__ = ["FAMILY", "FeetechFamily"]


class FeetechFamily:
    """STS3215 and kin: no Bus Watchdog, no shadow servos, one-turn position mode."""

    name = "feetech"
    label = "Feetech driver"
    one_turn_hint = (
        "the STS servos have no multi-turn mode: the range must not cross the 0/4095 "
        "wrap; hermite calibrate sets an offset that keeps it inside"
    )

    def make_bus(self, config: RobotConfig, *, watchdog: float | None, **options: Any) -> ServoBus:
        """:class:`~drivers.feetech.FeetechBus` of ``config``; ``watchdog`` is not used (STS
        servos have none: their acceleration and speed registers carry the safety)."""
        from drivers.feetech.bus import FeetechBus

        return FeetechBus(config, **options)

    def wire_cycle_time(self, n_joints: int, baudrate: int, *, return_delay: float) -> float:
        """Wire time (s) of one SYNC WRITE + SYNC READ cycle of ``n_joints`` servos."""
        from drivers.feetech.link import wire_cycle_time

        return wire_cycle_time(n_joints, baudrate, return_delay=return_delay)

    def scan(
        self,
        port: str | Any,
        baudrates: Iterable[int],
        *,
        latency_ms: float | None,
        on_skip: Callable[[int, str], object] | None,
    ) -> list[ServoInfo]:
        """Every servo answering a ping (see :func:`drivers.family.scan`)."""
        from drivers.feetech.link import scan_feetech

        return scan_feetech(port, baudrates, latency_ms=latency_ms, on_skip=on_skip)

    def models(self) -> tuple[str, ...]:
        """The model names of :data:`drivers.feetech.control_table.MODELS`."""
        from drivers.feetech.control_table import MODELS

        return tuple(MODELS)

    def baud_rates(self) -> Mapping[int, int]:
        """Baud rate register value → bit/s."""
        from drivers.feetech.control_table import BAUD_RATES

        return BAUD_RATES

    def operating_modes(self, model: str) -> tuple[str, ...]:
        """Position mode only: the driver writes operating mode 0."""
        return ("position",)

    def shadow_refusal(self, joint: JointConfig) -> str | None:
        """Why ``joint`` cannot have a shadow servo (None when it has none)."""
        if not joint.shadow_ids:
            return None
        return (
            f"joint {joint.name!r}: ids = {list(joint.servo_ids)}, but Feetech STS servos "
            "have no Secondary ID to make a shadow servo follow its primary; give the joint "
            f"one servo (id = {joint.id}) and the other servo a joint of its own"
        )

    def goal_ticks(self, joint: JointConfig) -> tuple[int, int]:
        """Goal Position ticks of ``joint``'s model: its angle-limit register's range."""
        from drivers.feetech.control_table import MODELS

        item = MODELS[joint.model]["max_angle_limit"]
        return int(item.min), int(item.max)


FAMILY = FeetechFamily()
