"""The servo families behind ``[bus] family`` in a config: one bus class, one scan each.

The command line and the simulator's façade build buses through :func:`make_bus`, so a
config with ``family = "feetech"`` streams, replays and scans like a Dynamixel one. Options
that only one family has are dropped for the other, as the docstrings say (STS has no Bus
Watchdog; Dynamixel has no Present Load in its state read).

Examples
--------
>>> from trajectory.config import load_config
>>> config = load_config("configs/so101.toml")
>>> round(1 / wire_cycle_time(config), 0)
769.0
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from drivers.bus import ServoBus, ServoInfo
    from trajectory.config import RobotConfig

__all__ = ["check_models", "known_models", "make_bus", "scan", "wire_cycle_time"]


def make_bus(config: RobotConfig, *, watchdog: float | None = 0.1, **options: Any) -> ServoBus:
    """The (unopened) bus of ``config``'s family; ``options`` go to that family's class.

    The options both classes take: ``port``, ``clock``, ``baudrate``, ``latency_ms``,
    ``return_delay_zero`` and ``on_close``, with the same defaults. ``watchdog`` (s) arms
    the Dynamixel Bus Watchdog; STS servos have none, so it is not used there (their
    acceleration and speed registers carry the safety instead).
    """
    if config.bus.family == "feetech":
        from drivers.feetech.bus import FeetechBus

        return FeetechBus(config, **options)
    from drivers.dynamixel import DynamixelBus

    return DynamixelBus(config, watchdog=watchdog, **options)


def wire_cycle_time(
    config: RobotConfig, baudrate: int | None = None, *, return_delay: float = 0.0
) -> float:
    """Wire time (s) of one streaming cycle of ``config``'s bus (its family's packets)."""
    baud = config.bus.baudrate if baudrate is None else int(baudrate)
    if config.bus.family == "feetech":
        from drivers.feetech.link import wire_cycle_time as feetech_cycle

        return feetech_cycle(config.n_joints, baud, return_delay=return_delay)
    from drivers.dynamixel import wire_cycle_time as dynamixel_cycle

    return dynamixel_cycle(config.n_joints, baud, return_delay=return_delay)


def scan(
    family: str,
    port: str | Any,
    baudrates: Iterable[int],
    *,
    latency_ms: float | None = None,
    on_skip: Callable[[int, str], object] | None = None,
) -> list[ServoInfo]:
    """Every servo of ``family`` answering a broadcast ping on ``port``, rate by rate.

    A rate the adapter refuses (after the first, at which the port opens) is skipped, not
    fatal: ``--baud all`` includes rates such as 4.5 Mbps that many adapters cannot do.

    Parameters
    ----------
    family : {"dynamixel", "feetech"}
    port : str or port object
        Device path, or a ready port object (e.g. the simulator's in-process port).
    baudrates : iterable of int
        Rates to try, bit/s.
    latency_ms : float, optional
        Latency allowance when ``port`` is a path.
    on_skip : callable, optional
        Called as ``on_skip(rate, reason)`` for each rate the adapter refused.

    Returns
    -------
    list of ServoInfo
        Sorted by baud rate, then ID.
    """
    if family == "feetech":
        from drivers.feetech.link import scan_feetech

        return scan_feetech(port, baudrates, latency_ms=latency_ms, on_skip=on_skip)
    from drivers.dynamixel import scan_bus

    return scan_bus(port, baudrates, latency_ms=latency_ms, on_skip=on_skip)


def known_models(family: str) -> tuple[str, ...]:
    """The servo model names the driver of ``family`` knows (its models table)."""
    if family == "feetech":
        from drivers.feetech.control_table import MODELS as FEETECH

        return tuple(FEETECH)
    from drivers.dynamixel.models import MODELS as DYNAMIXEL

    return tuple(DYNAMIXEL)


def check_models(config: RobotConfig) -> None:
    """Refuse a joint whose servo model its bus's family does not know.

    A joint without a servo (model :data:`trajectory.config_sources.UNKNOWN_MODEL`, from a
    URDF) passes: it can be planned and checked, and the driver refuses it when streaming.

    Raises
    ------
    InvalidInput
        Naming the joint, the model, the config and the family's known models.
    """
    from trajectory.config_sources import UNKNOWN_MODEL
    from trajectory.errors import InvalidInput

    families = dict(config.buses)
    for joint in config.joints:
        bus = families[joint.bus] if joint.bus is not None else config.bus
        known = known_models(bus.family)
        if joint.model != UNKNOWN_MODEL and joint.model not in known:
            where = f"{config.source}: " if config.source else ""
            raise InvalidInput(
                f"{where}joint {joint.name!r}: unknown {bus.family} servo model "
                f"{joint.model!r}; known: {', '.join(known)}"
            )
