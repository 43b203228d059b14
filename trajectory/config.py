"""Robot configuration: the bus and the joints, loaded from a TOML file.

A config file describes the robot once, in SI units (radians, seconds)::

    [robot]
    name = "arm6"
    # rate = 50                # optional, Hz: the stream rate (default: the command's, 100)

    [bus]                      # optional table; every key optional
    family = "dynamixel"       # servo family: "dynamixel" (default) or "feetech"
    protocol = 2               # Dynamixel Protocol 1.0 or 2.0
    # port = "/dev/ttyUSB0"    # absent: commands use the simulated chain
    baudrate = 1000000

    [[joints]]                 # one table per joint, in joint order
    name = "base"              # required
    id = 1                     # required, servo ID 0..252
    model = "XM430-W350"       # required, servo model name
    min = -2.6                 # required, rad
    max = 2.6                  # required, rad
    max_velocity = 3.0         # required, rad/s
    max_acceleration = 8.0     # required, rad/s²
    max_jerk = 60.0            # optional, rad/s³ (all joints or none)
    offset = 0.0               # optional, rad (default 0)
    direction = 1              # optional, +1 or -1 (default +1)
    path_tolerance = 0.2       # optional, rad: largest tracking error while moving
    goal_tolerance = 0.02      # optional, rad: largest error at the end of a move
    operating_mode = "position"  # optional: "position" (default), "extended_position"
                               # (multi-turn), "current_based_position" (grippers)
    current_limit = 0.5        # optional, A: torque cap in current-based position mode
    torque_limit = 0.5         # optional, fraction of full torque (Feetech STS)
    # ids = [2, 3]             # instead of id: a primary and its shadow servo
    # shadow_reverse = true    # the shadow turns the other way (reverse drive mode)

Several buses in one robot (one USB adapter each): name them in ``[[buses]]`` tables
(instead of ``[bus]``; keys ``name`` plus the ``[bus]`` keys) and give each joint
``bus = "<name>"``. Servo IDs are unique per bus::

    [[buses]]
    name = "left"
    port = "/dev/ttyUSB0"

    [[buses]]
    name = "right"
    port = "/dev/ttyUSB1"

Limits can also come from a URDF and MoveIt's ``joint_limits.yaml``, merged under this
file's own values: :func:`trajectory.config_sources.load_robot`.

Angles in the file are *joint* angles. The servo sees
``servo_angle = direction * joint_angle + offset``, with tick 2048 = 0 rad.

Every value is checked once, when the config is built (:func:`load_config`,
:func:`parse_config` or the dataclass constructors). Errors are
:class:`~trajectory.errors.InvalidInput` naming the file, the table (``joints[3]``,
counted from 0) and the key. The servo model is kept as a string; the driver checks it
against its control tables.

Examples
--------
>>> config = parse_config({
...     "robot": {"name": "demo"},
...     "joints": [
...         {"name": "a", "id": 1, "model": "XM430-W350", "min": -1.0, "max": 1.0,
...          "max_velocity": 2.0, "max_acceleration": 5.0},
...         {"name": "b", "id": 2, "model": "XM430-W350", "min": -2.0, "max": 0.5,
...          "max_velocity": 3.0, "max_acceleration": 6.0, "direction": -1},
...     ],
... })
>>> config.joint_names, config.ids, config.bus.baudrate
(('a', 'b'), (1, 2), 1000000)
>>> config.limits.upper
array([1. , 0.5])
>>> parse_config({"robot": {"name": "x"}, "joints": [{"name": "a"}]}, source="x.toml")
Traceback (most recent call last):
...
trajectory.errors.InvalidInput: x.toml: joints[0] ('a'): missing required keys 'id', 'model', ...
"""

from __future__ import annotations

import difflib
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from trajectory._atomic import atomic_write_text
from trajectory.errors import InvalidInput

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

if TYPE_CHECKING:
    pass


from trajectory.config_model import (
    OPERATING_MODES,
    BusConfig,
    JointConfig,
    RobotConfig,
    _show,
    _text,
)

__all__ = [
    "OPERATING_MODES",
    "BusConfig",
    "JointConfig",
    "RobotConfig",
    "config_to_toml",
    "load_config",
    "parse_config",
    "write_config",
]


# --------------------------------------------------------------------------- parsing

_JOINT_REQUIRED = ("name", "id", "model", "min", "max", "max_velocity", "max_acceleration")
_JOINT_KEYS = (*(f.name for f in fields(JointConfig) if f.name != "shadow_ids"), "ids")
_BUS_KEYS = tuple(f.name for f in fields(BusConfig))
_ROBOT_KEYS = ("name", "rate")
_TOP_KEYS = ("robot", "bus", "buses", "joints")


def _check_keys(
    where: str, table: Mapping[str, Any], allowed: Sequence[str], required: Sequence[str]
) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise InvalidInput(f"{where}unknown key {key!r}{hint} (allowed: {', '.join(allowed)})")
    missing = [k for k in required if k not in table]
    if missing:
        plural = "s" if len(missing) > 1 else ""
        raise InvalidInput(
            f"{where}missing required key{plural} {', '.join(repr(k) for k in missing)}"
        )


def _table(where: str, value: object) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise InvalidInput(f"{where}must be a table, got {_show(value)}")
    return value


def parse_config(
    data: Mapping[str, Any], *, source: str | os.PathLike[str] | None = None
) -> RobotConfig:
    """Build a :class:`RobotConfig` from parsed TOML data (nested dicts and lists).

    Parameters
    ----------
    data : Mapping
        Top-level tables ``robot`` (required), ``bus`` (optional), ``joints`` (required,
        a list of tables).
    source : str or os.PathLike, optional
        File name used in error messages and stored as ``RobotConfig.source``.

    Returns
    -------
    RobotConfig

    Raises
    ------
    InvalidInput
        Unknown or missing keys, wrong types and broken rules; the message names the
        file, the table (``robot``, ``bus``, ``joints[i]``) and the key.
    """
    prefix = f"{os.fspath(source)}: " if source is not None else ""
    data = _table(prefix, data)
    _check_keys(f"{prefix}top level: ", data, _TOP_KEYS, ("robot", "joints"))

    robot = _table(f"{prefix}[robot] ", data["robot"])
    _check_keys(f"{prefix}[robot]: ", robot, _ROBOT_KEYS, ("name",))

    bus_table = _table(f"{prefix}[bus] ", data.get("bus", {}))
    _check_keys(f"{prefix}[bus]: ", bus_table, _BUS_KEYS, ())
    try:
        bus = BusConfig(**bus_table)
    except InvalidInput as exc:
        raise InvalidInput(f"{prefix}[bus]: {str(exc).removeprefix('bus: ')}") from None
    buses = _parse_buses(prefix, data)
    if buses:
        if "bus" in data:
            raise InvalidInput(f"{prefix}give either one [bus] table or [[buses]] tables, not both")
        bus = buses[0][1]

    raw_joints = data["joints"]
    if not isinstance(raw_joints, list):
        raise InvalidInput(
            f"{prefix}joints must be an array of tables ([[joints]]), got {_show(raw_joints)}"
        )
    joints = []
    for i, raw in enumerate(raw_joints):
        where = f"{prefix}joints[{i}]: "
        table = _table(where, raw)
        if isinstance(table.get("name"), str):
            where = f"{prefix}joints[{i}] ({table['name']!r}): "
        required = tuple(k for k in _JOINT_REQUIRED if k != "id" or "ids" not in table)
        _check_keys(where, table, _JOINT_KEYS, required)
        table = _joint_ids(where, table)
        try:
            joints.append(JointConfig(**table))
        except InvalidInput as exc:
            # The table prefix already names the joint: drop the constructor's "joint 'x': ".
            message = str(exc).removeprefix(f"joint {table.get('name')!r}: ")
            raise InvalidInput(f"{where}{message}") from None
    try:
        return RobotConfig(
            name=robot["name"],
            bus=bus,
            joints=tuple(joints),
            source=_as_path(source),
            buses=buses,
            rate=robot.get("rate"),
        )
    except InvalidInput as exc:
        message = str(exc)
        if message.startswith("robot: "):  # a [robot] key: name the table as the file does
            message = f"[robot]: {message.removeprefix('robot: ')}"
        raise InvalidInput(f"{prefix}{message}") from None


def _parse_buses(prefix: str, data: Mapping[str, Any]) -> tuple[tuple[str, BusConfig], ...]:
    """The ``[[buses]]`` tables as (name, BusConfig) pairs (empty when absent)."""
    raw = data.get("buses", [])
    if not isinstance(raw, list):
        raise InvalidInput(
            f"{prefix}buses must be an array of tables ([[buses]]), got {_show(raw)}"
        )
    out: list[tuple[str, BusConfig]] = []
    for k, entry in enumerate(raw):
        where = f"{prefix}buses[{k}]: "
        table = dict(_table(where, entry))
        _check_keys(where, table, ("name", *_BUS_KEYS), ("name",))
        name = _text(where, "name", table.pop("name"))
        try:
            out.append((name, BusConfig(**table)))
        except InvalidInput as exc:
            raise InvalidInput(f"{where}{str(exc).removeprefix('bus: ')}") from None
    return tuple(out)


def _joint_ids(where: str, table: Mapping[str, Any]) -> Mapping[str, Any]:
    """``ids = [primary, shadow, ...]`` as ``id`` and ``shadow_ids``."""
    if "ids" not in table:
        return table
    ids = table["ids"]
    if "id" in table:
        raise InvalidInput(f"{where}give either id or ids, not both")
    if not isinstance(ids, list) or not ids:
        raise InvalidInput(f"{where}ids must be a list [primary, shadow], got {_show(ids)}")
    out = {k: v for k, v in table.items() if k != "ids"}
    out["id"] = ids[0]
    out["shadow_ids"] = tuple(ids[1:])
    return out


def _as_path(source: str | os.PathLike[str] | None) -> Path | None:
    return None if source is None else Path(source)


def load_config(path: str | os.PathLike[str]) -> RobotConfig:
    """Load a robot config from a TOML file.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.toml`` file (see the module docstring for its keys).

    Returns
    -------
    RobotConfig
        With ``source`` set to *path*.

    Raises
    ------
    InvalidInput
        When the file is not valid TOML (the message gives the line and column) or its
        content breaks a rule (the message names the file, the table and the key).
    OSError
        When the file cannot be read.
    """
    path = Path(path)
    return parse_config(_read_toml(path), source=path)


def _read_toml(path: Path) -> dict[str, Any]:
    with open(path, "rb") as f:
        raw = f.read()
    try:
        return tomllib.loads(raw.decode("utf-8-sig"))  # tolerate the BOM Windows editors write
    except UnicodeDecodeError as exc:
        raise InvalidInput(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInput(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise InvalidInput(f"{path}: invalid TOML: nested too deeply") from None


# --------------------------------------------------------------------------- writing


def _toml_string(text: str) -> str:
    out = ['"']
    for ch in text:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\t" or (ord(ch) >= 0x20 and ord(ch) != 0x7F):
            out.append(ch)
        else:
            out.append(f"\\u{ord(ch):04X}")
    out.append('"')
    return "".join(out)


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, float):
        return repr(value)  # shortest repr round-trips exactly and is valid TOML
    return str(value)


def config_to_toml(config: RobotConfig) -> str:
    """Render *config* as TOML text that :func:`load_config` reads back equal.

    Floats are written with ``repr`` (shortest round-trip form), so loading the text gives
    exactly the same numbers. Optional keys equal to their defaults are left out.

    Examples
    --------
    >>> config = RobotConfig("r", BusConfig(), (JointConfig("a", 1, "XL330-M288", -1.0, 1.0,
    ...                                                     2.0, 5.0),))
    >>> print(config_to_toml(config))
    [robot]
    name = "r"
    <BLANKLINE>
    [bus]
    protocol = 2
    baudrate = 1000000
    <BLANKLINE>
    [[joints]]
    name = "a"
    id = 1
    model = "XL330-M288"
    min = -1.0
    max = 1.0
    max_velocity = 2.0
    max_acceleration = 5.0
    <BLANKLINE>
    >>> parse_config(tomllib.loads(config_to_toml(config))) == config
    True
    """
    lines = ["[robot]", f"name = {_toml_value(config.name)}"]
    if config.rate is not None:
        lines.append(f"rate = {_toml_value(config.rate)}")
    named = config.buses or ((None, config.bus),)
    for bus_name, bus in named:
        lines += ["", "[bus]" if bus_name is None else "[[buses]]"]
        if bus_name is not None:
            lines.append(f"name = {_toml_value(bus_name)}")
        for f in fields(BusConfig):
            value = getattr(bus, f.name)
            if value is not None and not (f.name == "family" and value == f.default):
                lines.append(f"{f.name} = {_toml_value(value)}")
    for joint in config.joints:
        lines += ["", "[[joints]]"]
        for f in fields(JointConfig):
            value = getattr(joint, f.name)
            if f.name == "id" and joint.shadow_ids:
                lines.append(f"ids = [{', '.join(str(i) for i in joint.servo_ids)}]")
                continue
            if f.name == "shadow_ids" or value is None:
                continue
            if f.name not in _JOINT_REQUIRED and value == f.default:
                continue
            lines.append(f"{f.name} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def write_config(path: str | os.PathLike[str], config: RobotConfig) -> None:
    """Write *config* to a TOML file atomically (see :func:`config_to_toml`).

    Parameters
    ----------
    path : str or os.PathLike
        Destination ``.toml`` file; its directory must exist. Whole file or nothing.
    config : RobotConfig
        The config; :func:`load_config` reads the file back to an equal config.

    Raises
    ------
    OSError
        When the file cannot be written (the destination is untouched).
    """
    atomic_write_text(path, config_to_toml(config))
