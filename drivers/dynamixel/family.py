"""The Dynamixel X series as a driver family (``[bus] family = "dynamixel"``).

:data:`FAMILY` is what :func:`drivers.family.driver_family` returns for this folder: the
family's answers to the questions every command asks (which bus class, which models, which
modes, which Goal Position ticks, how long a cycle takes on the wire). Its imports are lazy:
the models table and the rules load no serial library; only :meth:`make_bus` and
:meth:`scan` load the SDK.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from drivers.bus import ServoBus, ServoInfo
    from trajectory.config import JointConfig, RobotConfig

__all__ = ["FAMILY", "DynamixelFamily"]


class DynamixelFamily:
    """Protocol 2.0, X series: Bus Watchdog, Secondary ID shadows, several operating modes."""

    name = "dynamixel"
    label = "dynamixel-sdk"
    one_turn_hint = "or, for a multi-turn joint, operating_mode = 'extended_position'"

    def make_bus(self, config: RobotConfig, *, watchdog: float | None, **options: Any) -> ServoBus:
        """:class:`~drivers.dynamixel.DynamixelBus` of ``config``; ``watchdog`` arms its Bus
        Watchdog (s, None for off)."""
        from drivers.dynamixel import DynamixelBus

        return DynamixelBus(config, watchdog=watchdog, **options)

    def wire_cycle_time(self, n_joints: int, baudrate: int, *, return_delay: float) -> float:
        """Wire time (s) of one Sync Write + Sync Read cycle of ``n_joints`` servos."""
        from drivers.dynamixel import wire_cycle_time

        return wire_cycle_time(n_joints, baudrate, return_delay=return_delay)

    def scan(
        self,
        port: str | Any,
        baudrates: Iterable[int],
        *,
        latency_ms: float | None,
        on_skip: Callable[[int, str], object] | None,
    ) -> list[ServoInfo]:
        """Every servo answering a broadcast ping (see :func:`drivers.family.scan`)."""
        from drivers.dynamixel import scan_bus

        return scan_bus(port, baudrates, latency_ms=latency_ms, on_skip=on_skip)

    def models(self) -> tuple[str, ...]:
        """The model names of :data:`drivers.dynamixel.models.MODELS`."""
        from drivers.dynamixel.models import MODELS

        return tuple(MODELS)

    def baud_rates(self) -> Mapping[int, int]:
        """Baud Rate register value → bit/s."""
        from drivers.dynamixel.control_table import BAUD_RATES

        return BAUD_RATES

    def operating_modes(self, model: str) -> tuple[str, ...]:
        """The config ``operating_mode`` names ``model``'s table has."""
        from drivers.dynamixel.models import MODELS
        from trajectory.config_model import OPERATING_MODES

        has = {int(m) for m in MODELS[model].operating_modes}
        return tuple(name for name, value in OPERATING_MODES.items() if value in has)

    def shadow_refusal(self, joint: JointConfig) -> str | None:
        """None: a shadow servo follows its primary through Secondary ID."""
        return None

    def goal_ticks(self, joint: JointConfig) -> tuple[int, int]:
        """Goal Position ticks of ``joint``'s model in its operating mode (one turn in
        position mode, the register's range in the multi-turn modes)."""
        from drivers.dynamixel.models import MODELS

        one_turn = joint.operating_mode == "position"
        item = MODELS[joint.model].items["max_position_limit" if one_turn else "goal_position"]
        return int(item.min), int(item.max)


FAMILY = DynamixelFamily()
