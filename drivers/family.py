"""The servo families behind ``[bus] family`` in a config: one bus class, one scan each.

The command line and the simulator's façade build buses through :func:`make_bus`, so a
config with ``family = "feetech"`` streams, replays and scans like a Dynamixel one. Options
that only one family has are dropped for the other, as the docstrings say (STS has no Bus
Watchdog; Dynamixel has no Present Load in its state read).

Rule: nothing here names a family. Family ``name`` (one of
:data:`trajectory.config_model.FAMILIES`) is the folder ``drivers/<name>/``, whose
``family.py`` defines ``FAMILY``, a :class:`DriverFamily`; :func:`driver_family` loads it.
A new family is a new folder and its name in ``FAMILIES``.

Examples
--------
>>> from trajectory.config import load_config
>>> config = load_config("configs/so101.toml")
>>> round(1 / wire_cycle_time(config), 0)
769.0
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from drivers.bus import ServoBus, ServoInfo
    from drivers.units import UnitConverter
    from trajectory.config import JointConfig, RobotConfig

__all__ = [
    "DriverFamily",
    "check_models",
    "check_one_turn",
    "check_operating_mode",
    "check_shadows",
    "driver_family",
    "known_models",
    "make_bus",
    "operating_modes",
    "scan",
    "tick_ranges",
    "wire_cycle_time",
]


@dataclass(frozen=True)
class DriverFamily:
    """What every command asks of a servo family (``drivers/<name>/family.py``'s ``FAMILY``).

    The ``"module:attribute"`` fields name where the family keeps each piece; they load on
    first use (:meth:`load`), so that naming a family loads no serial library.

    Attributes
    ----------
    name : str
        The ``[bus] family`` value.
    label : str
        How the demo names the family's driver.
    bus : str
        The :class:`~drivers.bus.ServoBus` class, built as ``cls(config, **options)`` (plus
        ``watchdog=`` where ``has_watchdog``).
    has_watchdog : bool
        Whether the servos have a Bus Watchdog the bus arms.
    wire_cycle_time, scan : str
        ``f(n_joints, baudrate, *, return_delay) -> s`` and ``f(port, baudrates, *,
        latency_ms, on_skip) -> list[ServoInfo]``.
    models, baud_rates : str
        The models table (its keys the model names) and baud register value → bit/s.
    operating_modes : callable
        ``model -> tuple of operating_mode names`` a config may give it.
    shadow_refusal : callable
        ``joint -> str or None``: why the joint's shadow servos cannot follow it.
    goal_ticks : callable
        ``joint -> (first, last)``: the Goal Position ticks its servo can go to.
    one_turn_hint : str
        What else to do when position-mode limits leave one turn.
    """

    name: str
    label: str
    bus: str
    has_watchdog: bool
    wire_cycle_time: str
    scan: str
    models: str
    baud_rates: str
    operating_modes: Callable[[str], tuple[str, ...]]
    shadow_refusal: Callable[[JointConfig], str | None]
    goal_ticks: Callable[[JointConfig], tuple[int, int]]
    one_turn_hint: str

    def load(self, field: str) -> Any:
        """The object a ``"module:attribute"`` field names, its module imported."""
        module, attribute = getattr(self, field).split(":")
        return getattr(importlib.import_module(module), attribute)


def driver_family(name: str) -> DriverFamily:
    """The :class:`DriverFamily` of ``[bus] family = name`` (``drivers/<name>/family.py``).

    Raises
    ------
    InvalidInput
        ``argument="family"``: ``name`` is not one of
        :data:`trajectory.config_model.FAMILIES`.

    Examples
    --------
    >>> driver_family("feetech").operating_modes("STS3215")
    ('position',)
    """
    from trajectory.config_model import FAMILIES

    if name not in FAMILIES:
        raise InvalidInput(
            f"family {name!r}: not a servo family; choose one of {', '.join(FAMILIES)}",
            argument="family",
        )
    family: DriverFamily = importlib.import_module(f"drivers.{name}.family").FAMILY
    return family


def make_bus(config: RobotConfig, *, watchdog: float | None = 0.1, **options: Any) -> ServoBus:
    """The (unopened) bus of ``config``'s family; ``options`` go to that family's class.

    The options both classes take: ``port``, ``clock``, ``baudrate``, ``latency_ms``,
    ``return_delay_zero`` and ``on_close``, with the same defaults. ``watchdog`` (s) arms
    the Dynamixel Bus Watchdog; STS servos have none, so it is not used there (their
    acceleration and speed registers carry the safety instead).
    """
    family = driver_family(config.bus.family)
    if family.has_watchdog:
        options["watchdog"] = watchdog
    bus: ServoBus = family.load("bus")(config, **options)
    return bus


def wire_cycle_time(
    config: RobotConfig, baudrate: int | None = None, *, return_delay: float = 0.0
) -> float:
    """Wire time (s) of one streaming cycle of ``config``'s bus (its family's packets)."""
    baud = config.bus.baudrate if baudrate is None else int(baudrate)
    cycle = driver_family(config.bus.family).load("wire_cycle_time")
    seconds: float = cycle(config.n_joints, baud, return_delay=return_delay)
    return seconds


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

    Raises
    ------
    trajectory.errors.InvalidInput
        ``latency_ms`` not a finite number >= 0 (``argument="latency_ms"``), as a bus checks it.
    """
    from drivers._bus_common import check_port_settings

    _, latency_ms = check_port_settings(latency_ms=latency_ms)
    scan_family = driver_family(family).load("scan")
    found: list[ServoInfo] = scan_family(port, baudrates, latency_ms=latency_ms, on_skip=on_skip)
    return found


def known_models(family: str) -> tuple[str, ...]:
    """The servo model names the driver of ``family`` knows (its models table)."""
    return tuple(driver_family(family).load("models"))


def check_models(config: RobotConfig) -> None:
    """Refuse a joint its servo cannot serve: a model its bus's family does not know, an
    operating mode the model lacks (:func:`check_operating_mode`), a shadow servo the family
    cannot make follow (:func:`check_shadows`), or position-mode limits beyond one servo
    turn (:func:`check_one_turn`).

    Every command reads its config through this check (``hermite plan`` and ``check`` as
    well as ``stream`` and ``sim serve``), so a config one command accepts no other refuses
    for its servos. A joint without a servo (model
    :data:`trajectory.config_sources.UNKNOWN_MODEL`, from a URDF) passes: it can be planned
    and checked, and the driver refuses it when streaming.

    Raises
    ------
    InvalidInput
        Naming the config, the joint and the rule (the known models, the model's modes, the
        ticks the limits map to).
    """
    from trajectory.config_sources import UNKNOWN_MODEL

    families = dict(config.buses)
    where = f"{config.source}: " if config.source else ""
    for joint in config.joints:
        bus = families[joint.bus] if joint.bus is not None else config.bus
        known = known_models(bus.family)
        if joint.model == UNKNOWN_MODEL:
            continue
        if joint.model not in known:
            raise InvalidInput(
                f"{where}joint {joint.name!r}: unknown {bus.family} servo model "
                f"{joint.model!r}; known: {', '.join(known)}"
            )
        try:
            check_operating_mode(joint, bus.family)
            check_shadows(joint, bus.family)
            check_one_turn(joint, bus.family)
        except InvalidInput as exc:
            raise InvalidInput(f"{where}{exc}", argument=exc.argument) from None


def operating_modes(family: str, model: str) -> tuple[str, ...]:
    """The ``operating_mode`` values a config may give servo ``model`` of ``family``.

    Feetech STS servos are driven in position mode only; a Dynamixel model has the modes of
    its table (no ``current_based_position`` without current sensing, e.g. XC430-W150).
    """
    return driver_family(family).operating_modes(model)


def check_operating_mode(joint: JointConfig, family: str) -> None:
    """Refuse ``joint`` when its servo model (of ``family``) lacks its operating mode.

    Raises
    ------
    InvalidInput
        ``argument="operating_mode"``, naming the joint, the model and its modes.
    """

    modes = operating_modes(family, joint.model)
    if joint.operating_mode not in modes:
        raise InvalidInput(
            f"joint {joint.name!r}: {joint.model} has no {joint.operating_mode} mode "
            f"(its modes: {', '.join(modes)})",
            argument="operating_mode",
        )


def check_shadows(joint: JointConfig, family: str) -> None:
    """Refuse a dual-servo ``joint`` (``ids = [primary, shadow]``) of a family without one.

    A shadow servo follows its primary through the Dynamixel Secondary ID; Feetech STS
    servos have no such register, so their bus would drive the primary alone.

    Raises
    ------
    InvalidInput
        ``argument="ids"``, naming the joint, its IDs and what to do.
    """

    refusal = driver_family(family).shadow_refusal(joint)
    if refusal is not None:
        raise InvalidInput(refusal, argument="ids")


def check_one_turn(joint: JointConfig, family: str) -> None:
    """Refuse a position-mode ``joint`` whose limits leave one servo turn.

    The config-load side of :func:`tick_ranges` (other modes are the bus's to check: their
    Goal Position range depends on nothing a config can get wrong short of ±256 turns).

    Raises
    ------
    InvalidInput
        Naming the joint, its limits and the ticks they map to.
    """
    if joint.operating_mode == "position":
        tick_ranges([joint], family)


def tick_ranges(
    joints: Sequence[JointConfig],
    family: str,
    units: UnitConverter | None = None,
    *,
    argument: str | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Goal Position ticks ``(lo, hi)`` per joint lying inside its limits; refused when the
    servo cannot go there.

    In position mode (operating mode 3, and always on Feetech STS) the Goal Position is a
    tick of one turn, 0..4095 (tick 2048 is servo angle 0, ``servo angle = direction *
    joint angle + offset``): the limits must map inside it, i.e. within ±π of the joint angle
    whose servo angle is 0. In the Dynamixel multi-turn modes they must map inside the Goal
    Position register's range. Both the config load (:func:`check_one_turn`) and each
    family's bus apply this one rule.

    Parameters
    ----------
    joints : sequence of JointConfig
        ``J`` joints of one ``family`` bus, with known models.
    family : {"dynamixel", "feetech"}
    units : UnitConverter, optional
        The bus's converter of the ``J`` joints; default the 4096-tick turn centred on 2048.
    argument : str, optional
        The :attr:`InvalidInput.argument` of the error (a bus names its ``"config"``).

    Returns
    -------
    lo, hi : ndarray of int64, shape (J,)
        Every tick in ``lo[k]..hi[k]`` decodes to an angle within joint ``k``'s limits.

    Raises
    ------
    InvalidInput
        Naming the joint, its limits, the ticks they map to and the servo's range.
    """
    import numpy as np

    from drivers.units import JointUnits, UnitConverter

    if units is None:
        units = UnitConverter([JointUnits(offset=j.offset, direction=j.direction) for j in joints])
    lo, hi = units.tick_limits(
        np.array([j.min for j in joints], dtype=float),
        np.array([j.max for j in joints], dtype=float),
    )
    for k, joint in enumerate(joints):
        first, last = _goal_ticks(joint, family)
        if lo[k] < first or hi[k] > last:
            message = _outside(joint, family, (first, last), (int(lo[k]), int(hi[k])))
            raise InvalidInput(message, argument=argument)
    return lo, hi


def _goal_ticks(joint: JointConfig, family: str) -> tuple[int, int]:
    """The Goal Position ticks ``joint``'s servo can go to in its operating mode."""
    return driver_family(family).goal_ticks(joint)


def _outside(
    joint: JointConfig, family: str, servo: tuple[int, int], ticks: tuple[int, int]
) -> str:
    """The message of :func:`tick_ranges` for ``joint`` mapping to ``ticks``, outside ``servo``."""
    mapped = (
        f"limits [{joint.min}, {joint.max}] rad with offset {joint.offset} map to ticks "
        f"{ticks[0]}..{ticks[1]}"
    )
    if joint.operating_mode != "position":
        return (
            f"joint {joint.name!r}: {mapped}, outside the {joint.model}'s Goal Position range "
            f"{servo[0]}..{servo[1]} in {joint.operating_mode} mode; narrow min/max or move "
            "the offset"
        )
    extended = driver_family(family).one_turn_hint
    return (
        f"joint {joint.name!r}: in position mode the servo turns once (ticks "
        f"{servo[0]}..{servo[1]}, ±π rad around the offset), but {mapped}; narrow min/max "
        f"or move the offset ({extended})"
    )
