"""The robot config's data: joints, buses and the robot, validated on construction.

:mod:`trajectory.config` reads and writes these from TOML (its docstring describes the file);
this module holds the classes and the rules each value must meet (finite numbers, positive
limits, IDs in range, known families and operating modes), so a config built in code is held
to the same rules as one read from a file.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from trajectory.errors import InvalidInput, NotFound

if TYPE_CHECKING:
    from trajectory.limits import JointLimits


__all__ = ["FAMILIES", "MAX_SERVO_ID", "OPERATING_MODES", "BusConfig", "JointConfig", "RobotConfig"]

#: Largest servo ID a joint may use (253 is reserved, 254 is the broadcast ID).
MAX_SERVO_ID = 252
#: Servo families a bus may have (each has its folder in ``drivers/``).
FAMILIES = ("dynamixel", "feetech")

_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_/\-]*")
#: A ``[[buses]]`` name: as a joint name, without ``/`` (``--faults BUS:ITEM`` names a bus).
BUS_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*")

#: Operating modes a joint may use (the Dynamixel Operating Mode register values).
#: The stream rate, Hz, of a robot whose config names none (``[robot] rate``).
DEFAULT_RATE = 100.0

OPERATING_MODES = {"position": 3, "extended_position": 4, "current_based_position": 5}


# --------------------------------------------------------------------------- value checks


def _number(owner: str, key: str, value: object, unit: str) -> float:
    """A finite real number (TOML integer or float) as ``float``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInput(f"{owner}{key} must be a number ({unit}), got {_show(value)}")
    result = float(value)
    if not math.isfinite(result):
        raise InvalidInput(f"{owner}{key} must be finite ({unit}), got {value!r}")
    return result


def _positive(owner: str, key: str, value: object, unit: str) -> float:
    result = _number(owner, key, value, unit)
    if result <= 0.0:
        raise InvalidInput(f"{owner}{key} must be positive ({unit}), got {value!r}")
    return result


def _integer(owner: str, key: str, value: object) -> int:
    """An integer (TOML integer; ``true``/``false`` and floats are refused)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidInput(f"{owner}{key} must be an integer, got {_show(value)}")
    return value


def _text(owner: str, key: str, value: object) -> str:
    if not isinstance(value, str):
        raise InvalidInput(f"{owner}{key} must be a string, got {_show(value)}")
    if not value.strip():
        raise InvalidInput(f"{owner}{key} must not be empty")
    return value


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _show(value: object) -> str:
    return f"{value!r} ({type(value).__name__})"


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class JointConfig:
    """One joint: its servo, its limits and how joint angles map to servo angles.

    Parameters
    ----------
    name : str
        Joint name: a letter or ``_``, then letters, digits, ``_``, ``-`` or ``/`` (it becomes
        a CSV column name); not ``time``, ``nan`` or ``inf``.
    id : int
        Servo ID on the bus, 0..252.
    model : str
        Servo model name, e.g. ``"XM430-W350"`` (checked by the driver).
    min, max : float
        Position limits of the joint angle, rad; ``min < max``.
    max_velocity : float
        Velocity limit, rad/s, positive.
    max_acceleration : float
        Acceleration limit, rad/s², positive.
    max_jerk : float or None
        Jerk limit, rad/s³, positive; ``None`` for no jerk limit.
    offset : float
        Servo angle at joint angle 0, rad.
    direction : {1, -1}
        ``-1`` when the servo turns the other way from the joint.
    path_tolerance, goal_tolerance : float or None
        Largest tracking error allowed while moving / at the end of a move, rad, positive;
        ``None`` leaves the choice to the streamer.
    bus : str or None
        Name of the ``[[buses]]`` entry the servo is on; ``None`` on a single-bus robot.
    operating_mode : str
        One of :data:`OPERATING_MODES`: ``"position"`` (default), ``"extended_position"``
        (multi-turn) or ``"current_based_position"`` (a gripper that may hold an object).
    current_limit : float or None
        A, positive: the torque cap in current-based position mode (default: the servo's
        own Current Limit).
    shadow_ids : tuple of int
        The servo that follows this joint's servo through Secondary ID (a joint driven by
        two servos), at most one; written in TOML as ``ids = [primary, shadow]``.
    shadow_reverse : bool
        The shadow servo turns the other way (reverse drive mode); only with a shadow.
    torque_limit : float or None
        Fraction of full torque the servo may use, in (0, 1] (a gripper; Feetech STS:
        Max Torque and Torque Limit); ``None`` leaves the servo's setting alone.

    Raises
    ------
    InvalidInput
        When a value has the wrong type or breaks its rule; the message names the joint and
        the key.

    Examples
    --------
    >>> j = JointConfig("elbow", 3, "XM430-W350", -2.2, 2.2, 2.5, 6.0, direction=-1,
    ...                 offset=0.1)
    >>> j.servo_angle(0.5)
    -0.4
    >>> j.joint_angle(-0.4)
    0.5
    >>> JointConfig("elbow", 3, "XM430-W350", 1.0, -1.0, 2.5, 6.0)
    Traceback (most recent call last):
    ...
    trajectory.errors.InvalidInput: joint 'elbow': min must be less than max, got min=1.0, max=-1.0
    """

    name: str
    id: int
    model: str
    min: float
    max: float
    max_velocity: float
    max_acceleration: float
    max_jerk: float | None = None
    offset: float = 0.0
    direction: int = 1
    path_tolerance: float | None = None
    goal_tolerance: float | None = None
    bus: str | None = None
    operating_mode: str = "position"
    current_limit: float | None = None
    shadow_ids: tuple[int, ...] = ()
    shadow_reverse: bool = False
    torque_limit: float | None = None

    def __post_init__(self) -> None:
        name = _text("", "joint name", self.name)
        if not _NAME_RE.fullmatch(name) or name == "time" or _is_number(name):
            raise InvalidInput(
                f"joint name {name!r} is not allowed: start with a letter or '_', then letters, "
                "digits, '_', '-' or '/' (it becomes a CSV column; 'time', 'nan' and 'inf' are "
                "reserved)"
            )
        owner = f"joint {name!r}: "
        ident = _integer(owner, "id", self.id)
        if not 0 <= ident <= MAX_SERVO_ID:
            raise InvalidInput(
                f"{owner}id must be a servo ID in 0..{MAX_SERVO_ID} "
                f"(253 is reserved, 254 is broadcast), got {ident}"
            )
        set_ = object.__setattr__
        set_(self, "id", ident)
        set_(self, "model", _text(owner, "model", self.model))
        lo = _number(owner, "min", self.min, "rad")
        hi = _number(owner, "max", self.max, "rad")
        if not lo < hi:
            raise InvalidInput(f"{owner}min must be less than max, got min={lo!r}, max={hi!r}")
        set_(self, "min", lo)
        set_(self, "max", hi)
        set_(self, "max_velocity", _positive(owner, "max_velocity", self.max_velocity, "rad/s"))
        set_(
            self,
            "max_acceleration",
            _positive(owner, "max_acceleration", self.max_acceleration, "rad/s²"),
        )
        if self.max_jerk is not None:
            set_(self, "max_jerk", _positive(owner, "max_jerk", self.max_jerk, "rad/s³"))
        set_(self, "offset", _number(owner, "offset", self.offset, "rad"))
        direction = self.direction
        if (
            not isinstance(direction, int)
            or isinstance(direction, bool)
            or direction not in (1, -1)
        ):
            raise InvalidInput(f"{owner}direction must be 1 or -1, got {_show(direction)}")
        set_(self, "direction", int(direction))
        for key in ("path_tolerance", "goal_tolerance"):
            value = getattr(self, key)
            if value is not None:
                set_(self, key, _positive(owner, key, value, "rad"))
        if self.torque_limit is not None:
            limit = _positive(owner, "torque_limit", self.torque_limit, "fraction")
            if limit > 1.0:
                raise InvalidInput(f"{owner}torque_limit must be in (0, 1], got {limit!r}")
            set_(self, "torque_limit", limit)
        self._check_servo_options(owner)

    def _check_servo_options(self, owner: str) -> None:
        """Bus name, operating mode, current limit, shadow servos."""
        set_ = object.__setattr__
        if self.bus is not None:
            set_(self, "bus", _text(owner, "bus", self.bus))
        if self.operating_mode not in OPERATING_MODES:
            raise InvalidInput(
                f"{owner}operating_mode must be one of {', '.join(map(repr, OPERATING_MODES))}"
                f", got {_show(self.operating_mode)}"
            )
        if self.current_limit is not None:
            if self.operating_mode != "current_based_position":
                raise InvalidInput(
                    f"{owner}current_limit applies in operating_mode = "
                    f"'current_based_position' only (got {self.operating_mode!r})"
                )
            set_(self, "current_limit", _positive(owner, "current_limit", self.current_limit, "A"))
        shadows = self.shadow_ids
        if not isinstance(shadows, (tuple, list)):
            raise InvalidInput(
                f"{owner}shadow_ids must be a list of servo IDs, got {_show(shadows)}"
            )
        checked = tuple(_integer(owner, "ids", sid) for sid in shadows)
        if len(checked) > 1:
            raise InvalidInput(
                f"{owner}ids {[self.id, *checked]} name {len(checked) + 1} servos; a joint has "
                "one servo (id = N) or a primary and one shadow (ids = [primary, shadow])"
            )
        for sid in checked:
            if not 0 <= sid <= MAX_SERVO_ID or sid == self.id:
                raise InvalidInput(
                    f"{owner}shadow servo ID {sid} must be in 0..{MAX_SERVO_ID} and differ from "
                    f"the primary ID {self.id}"
                )
        if len(set(checked)) != len(checked):
            raise InvalidInput(f"{owner}ids {[self.id, *checked]} repeat an ID")
        set_(self, "shadow_ids", checked)
        if not isinstance(self.shadow_reverse, bool):
            raise InvalidInput(f"{owner}shadow_reverse must be true or false")
        if self.shadow_reverse and not checked:
            raise InvalidInput(
                f"{owner}shadow_reverse applies to a joint with a shadow servo "
                f"(ids = [primary, shadow]); this joint has one servo (id = {self.id})"
            )

    @property
    def servo_ids(self) -> tuple[int, ...]:
        """The primary servo ID, then the shadow IDs."""
        return (self.id, *self.shadow_ids)

    def servo_angle(self, joint_angle: float) -> float:
        """Servo angle (rad, 0 = tick 2048) for a joint angle (rad)."""
        return self.direction * joint_angle + self.offset

    def joint_angle(self, servo_angle: float) -> float:
        """Joint angle (rad) for a servo angle (rad, 0 = tick 2048)."""
        return self.direction * (servo_angle - self.offset)


@dataclass(frozen=True)
class BusConfig:
    """The servo bus.

    Parameters
    ----------
    protocol : {1, 2}
        Dynamixel protocol version (1.0 or 2.0).
    port : str or None
        Serial device, e.g. ``"/dev/ttyUSB0"``; ``None`` when not given (commands then use
        the simulated chain or ask for ``--port``).
    baudrate : int
        Bits per second, positive.
    family : str
        Servo family, one of :data:`FAMILIES` (``"dynamixel"`` or ``"feetech"``).

    Examples
    --------
    >>> BusConfig()
    BusConfig(protocol=2, port=None, baudrate=1000000, family='dynamixel')
    """

    protocol: int = 2
    port: str | None = None
    baudrate: int = 1_000_000
    family: str = "dynamixel"

    def __post_init__(self) -> None:
        owner = "bus: "
        if self.family not in FAMILIES:
            raise InvalidInput(
                f"{owner}family must be one of {', '.join(map(repr, FAMILIES))}, "
                f"got {_show(self.family)}"
            )
        protocol = self.protocol
        if isinstance(protocol, float) and protocol in (1.0, 2.0):
            protocol = int(protocol)
        if isinstance(protocol, bool) or protocol not in (1, 2):
            raise InvalidInput(
                f"{owner}protocol must be 1 or 2 (Dynamixel Protocol 1.0 or 2.0), "
                f"got {_show(self.protocol)}"
            )
        object.__setattr__(self, "protocol", int(protocol))
        if self.port is not None:
            object.__setattr__(self, "port", _text(owner, "port", self.port))
        baudrate = _integer(owner, "baudrate", self.baudrate)
        if baudrate <= 0:
            raise InvalidInput(f"{owner}baudrate must be positive (bit/s), got {baudrate}")
        object.__setattr__(self, "baudrate", baudrate)


@dataclass(frozen=True)
class RobotConfig:
    """A robot: its name, bus and joints (in joint order).

    Parameters
    ----------
    name : str
        Robot name.
    bus : BusConfig
        The servo bus.
    joints : tuple of JointConfig
        At least one joint; names and servo IDs unique; ``max_jerk`` given for all joints or
        for none.
    source : pathlib.Path or None
        The file it was loaded from (not part of equality).
    buses : tuple of (str, BusConfig)
        Named buses of a robot on several adapters (``[[buses]]``), in file order; empty
        for a single-bus robot, whose one bus is ``bus``. Each joint names its bus; servo
        IDs are unique per bus.
    rate : float or None
        The stream rate the robot is driven at, Hz, positive (ALOHA: 50); ``None`` leaves
        it to the command (``hermite stream`` and ``hermite demo``: 100 Hz).

    Raises
    ------
    InvalidInput
        On duplicate names or IDs, no joints, jerk limits on only some joints, or a joint
        on a bus the config does not name.
    """

    name: str
    bus: BusConfig
    joints: tuple[JointConfig, ...]
    source: Path | None = field(default=None, compare=False)
    buses: tuple[tuple[str, BusConfig], ...] = ()
    rate: float | None = None

    def __post_init__(self) -> None:
        _text("robot: ", "name", self.name)
        if self.rate is not None:
            object.__setattr__(self, "rate", _positive("robot: ", "rate", self.rate, "Hz"))
        if not isinstance(self.bus, BusConfig):
            raise InvalidInput(f"bus must be a BusConfig, got {_show(self.bus)}")
        joints = tuple(self.joints)
        if not joints:
            raise InvalidInput("joints: a robot needs at least one joint ([[joints]] table)")
        for i, joint in enumerate(joints):
            if not isinstance(joint, JointConfig):
                raise InvalidInput(f"joints[{i}] must be a JointConfig, got {_show(joint)}")
        object.__setattr__(self, "joints", joints)
        if self.source is not None:
            object.__setattr__(self, "source", Path(self.source))
        self._check_buses()
        seen_names: dict[str, int] = {}
        seen_ids: dict[tuple[str | None, int], int] = {}
        for i, joint in enumerate(joints):
            if joint.name in seen_names:
                raise InvalidInput(
                    f"joints[{i}]: name {joint.name!r} is already used by "
                    f"joints[{seen_names[joint.name]}]; joint names must be unique"
                )
            for sid in joint.servo_ids:
                if (joint.bus, sid) in seen_ids:
                    other = seen_ids[(joint.bus, sid)]
                    where = "" if joint.bus is None else f" on bus {joint.bus!r}"
                    raise InvalidInput(
                        f"joints[{i}] ({joint.name!r}): id {sid} is already used by "
                        f"joints[{other}] ({joints[other].name!r}){where}; servo IDs must be "
                        "unique"
                    )
                seen_ids[(joint.bus, sid)] = i
            seen_names[joint.name] = i
        with_jerk = [j.max_jerk is not None for j in joints]
        if any(with_jerk) and not all(with_jerk):
            missing = ", ".join(
                f"joints[{i}] ({j.name!r})" for i, j in enumerate(joints) if j.max_jerk is None
            )
            raise InvalidInput(
                f"max_jerk is given for some joints but not for {missing}; "
                "give it for every joint or for none"
            )

    def _check_buses(self) -> None:
        buses = tuple(tuple(pair) for pair in self.buses)
        names: list[str] = []
        for k, pair in enumerate(buses):
            if len(pair) != 2 or not isinstance(pair[1], BusConfig):
                raise InvalidInput(f"buses[{k}] must be a (name, BusConfig) pair, got {pair!r}")
            name = _text(f"buses[{k}]: ", "name", pair[0])
            if not BUS_NAME_RE.fullmatch(name):
                raise InvalidInput(
                    f"buses[{k}]: name {name!r} is not allowed: a letter or '_', then letters, "
                    "digits, '_' or '-' (commands address a bus by it: --faults left:drop=0.02)"
                )
            if name in names:
                raise InvalidInput(
                    f"buses[{k}]: name {name!r} is already used; bus names must be unique"
                )
            names.append(name)
            port = pair[1].port
            ports = [(o, n, b.port) for o, (n, b) in enumerate(self.buses[:k])]
            for other, other_name, other_port in ports:
                if port and other_port and os.path.normpath(port) == os.path.normpath(other_port):
                    raise InvalidInput(
                        f"buses[{k}] ({name!r}): port {port!r} is already the port of "
                        f"buses[{other}] ({other_name!r}); each bus is its own adapter: give "
                        "each its own port, or put the joints on one bus"
                    )
        object.__setattr__(self, "buses", buses)
        for i, joint in enumerate(self.joints):
            if names and joint.bus not in names:
                raise InvalidInput(
                    f"joints[{i}] ({joint.name!r}): bus = {joint.bus!r} names none of the "
                    f"[[buses]] ({', '.join(map(repr, names))}); give each joint its bus"
                )
            if not names and joint.bus is not None:
                raise InvalidInput(
                    f"joints[{i}] ({joint.name!r}): bus = {joint.bus!r} but the config has no "
                    "[[buses]] tables; name the buses or drop the joint's bus key"
                )

    @property
    def bus_names(self) -> tuple[str, ...]:
        """Names of the ``[[buses]]`` in file order (empty for a single-bus robot)."""
        return tuple(name for name, _ in self.buses)

    def for_bus(self, name: str) -> RobotConfig:
        """The robot restricted to the joints on bus ``name``, with that bus as its ``bus``.

        Raises
        ------
        NotFound
            When the config has no bus of that name (a ``KeyError``).
        """
        for bus_name, bus in self.buses:
            if bus_name == name:
                joints = tuple(replace(j, bus=None) for j in self.joints if j.bus == name)
                return RobotConfig(f"{self.name}/{name}", bus, joints, self.source, rate=self.rate)
        raise NotFound(f"robot {self.name!r} has no bus {name!r} (buses: {self.bus_names})")

    def stream_rate(self, rate: float | None = None) -> float:
        """The rate to stream at, Hz: ``rate`` when given, else ``[robot] rate``, else
        :data:`DEFAULT_RATE`.
        """
        if rate is not None:
            return rate
        return self.rate if self.rate is not None else DEFAULT_RATE

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in joint order."""
        return tuple(j.name for j in self.joints)

    @property
    def ids(self) -> tuple[int, ...]:
        """Servo IDs in joint order."""
        return tuple(j.id for j in self.joints)

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def limits(self) -> JointLimits:
        """The joints' limits as a :class:`trajectory.JointLimits` (rad, rad/s, rad/s², rad/s³)."""
        from trajectory.limits import JointLimits

        jerk = None
        if self.joints[0].max_jerk is not None:
            jerk = np.array([j.max_jerk for j in self.joints], dtype=float)
        return JointLimits(
            position=np.array([[j.min, j.max] for j in self.joints], dtype=float),
            velocity=np.array([j.max_velocity for j in self.joints], dtype=float),
            acceleration=np.array([j.max_acceleration for j in self.joints], dtype=float),
            jerk=jerk,
            joint_names=self.joint_names,
        )

    def joint(self, key: str | int) -> JointConfig:
        """The joint with this name (``str``) or servo ID (``int``).

        Raises
        ------
        NotFound
            When no joint has that name or ID (a ``KeyError``).
        """
        for j in self.joints:
            if (isinstance(key, str) and j.name == key) or (
                not isinstance(key, str) and j.id == key
            ):
                return j
        what = "name" if isinstance(key, str) else "servo ID"
        raise NotFound(f"robot {self.name!r} has no joint with {what} {key!r}")

    def index(self, name: str) -> int:
        """Position of the joint called *name* in joint order (raises ``NotFound``)."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise NotFound(
                f"robot {self.name!r} has no joint {name!r} (joints: {', '.join(self.joint_names)})"
            ) from None
