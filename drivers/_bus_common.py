"""What every servo family's bus shares: its joints, its port settings, its lifecycle.

:class:`FamilyBus` is the small base of ``DynamixelBus`` and ``FeetechBus``: the
attributes both set from the config and the port arguments, the read-only properties of
:class:`~drivers.bus.ServoBus` that only return them, and the context-manager lifecycle
(``with bus:`` opens; leaving closes with ``raise_errors=False``, so that a problem making
the servos safe never masks the body's outcome; it is kept in ``close_errors``). Also the
family-independent steps: opening or adopting a port (:func:`open_or_adopt`), the connect
check of the pinged servos against the config (:func:`check_chain`) and closing an owned
port. Every byte on the wire is each family's own.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from numbers import Integral, Real
from typing import TYPE_CHECKING, Any, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.bus import ServoInfo
from drivers.clock import Clock, MonotonicClock
from drivers.errors import BusError, ChainMismatch, PortError, SetpointOutOfRange
from drivers.port import TRANSPORT_ERRORS
from drivers.registers import identified_model
from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    from trajectory import JointLimits
    from trajectory.config import RobotConfig

__all__ = ["FamilyBus", "check_chain", "check_port_settings", "open_or_adopt", "port_label"]

_B = TypeVar("_B", bound="FamilyBus")


def check_port_settings(
    baudrate: object = None, latency_ms: object = None
) -> tuple[int | None, float | None]:
    """``baudrate`` and ``latency_ms`` as a bus takes them, or the argument at fault.

    Parameters
    ----------
    baudrate : int or None
        Bit rate, bit/s: a positive integer (None: the config's).
    latency_ms : float or None
        The adapter's latency allowance, ms: finite and >= 0 (None: read from the adapter).

    Returns
    -------
    baudrate : int or None
    latency_ms : float or None

    Raises
    ------
    InvalidInput
        ``argument="baudrate"`` or ``argument="latency_ms"``, naming the rule.
    """
    baud: int | None = None
    if baudrate is not None:
        if isinstance(baudrate, bool) or not isinstance(baudrate, Integral) or baudrate <= 0:
            raise InvalidInput(
                f"baudrate must be a positive whole number of bit/s, got {baudrate!r}",
                argument="baudrate",
            )
        baud = int(baudrate)
    latency: float | None = None
    if latency_ms is not None:
        real = isinstance(latency_ms, Real) and not isinstance(latency_ms, bool)
        latency = float(latency_ms) if real else math.nan  # type: ignore[arg-type]
        if not (math.isfinite(latency) and latency >= 0):
            raise InvalidInput(
                "latency_ms must be a finite number of ms >= 0 (the adapter's latency timer, "
                f"typically 1 to 16), got {latency_ms!r}",
                argument="latency_ms",
            )
    return baud, latency


class FamilyBus:
    """Base of the family buses: shared state, properties and ``with`` lifecycle.

    Subclasses name their ``_port_class`` and ``_port_example``, call :meth:`_init_common`
    first in ``__init__`` (after checking their arguments), set ``_tick_lo``/``_tick_hi``
    (from :func:`drivers.family.tick_ranges`), and define ``open`` and ``close``.
    """

    config: RobotConfig
    _tick_lo: NDArray[np.int64]
    _tick_hi: NDArray[np.int64]
    #: The family's port class, opened as ``_port_class(path, latency_ms=...)``, and a
    #: device path the errors give as an example.
    _port_class: Callable[..., Any]
    _port_example: str

    def _init_common(
        self,
        config: RobotConfig,
        port: str | os.PathLike[str] | Any | None,
        clock: Clock | None,
        baudrate: int | None,
        latency_ms: float | None,
        on_close: Literal["torque_off", "hold"],
        retries: int,
    ) -> None:
        """Set the joints, limits, port settings and the closed-bus state from the arguments.

        Raises
        ------
        InvalidInput
            A ``baudrate`` or ``latency_ms`` :func:`check_port_settings` refuses.
        """
        baudrate, latency_ms = check_port_settings(baudrate, latency_ms)
        self.config = config
        self._joints = tuple(config.joints)
        self._ids = tuple(j.id for j in self._joints)
        self._names = tuple(j.name for j in self._joints)
        self._lower = np.array([j.min for j in self._joints], dtype=float)
        self._upper = np.array([j.max for j in self._joints], dtype=float)
        #: What a goal may be (rad): the limits with a rounding allowance.
        self._goal_lo, self._goal_hi = self._lower - 1e-9, self._upper + 1e-9
        self._port_arg = port if port is not None else config.bus.port
        self._baudrate = baudrate if baudrate is not None else config.bus.baudrate
        self._latency_ms = latency_ms
        self.clock: Clock = clock if clock is not None else MonotonicClock()
        self.on_close = on_close
        self.retries = retries
        self._port: Any = None
        self._owns_port = False
        self._open = False
        self._closing = False
        self._configured = False
        self._lost = False
        self._info: tuple[ServoInfo, ...] = ()
        self.last_goal_ticks: NDArray[np.int64] | None = None
        self.close_errors: tuple[BaseException, ...] = ()

    # ---------------------------------------------------------------- properties
    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in config order."""
        return self._names

    @property
    def ids(self) -> tuple[int, ...]:
        """Servo IDs in config order."""
        return self._ids

    @property
    def limits(self) -> JointLimits:
        """The config's joint limits."""
        return self.config.limits

    @property
    def info(self) -> tuple[ServoInfo, ...]:
        """What the connect ping found (one per joint)."""
        return self._info

    @property
    def tick_limits(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Goal Position range ``(lo, hi)`` in ticks (steps) per joint, inside the joint limits."""
        return self._tick_lo.copy(), self._tick_hi.copy()

    @property
    def port(self) -> Any:
        """The port object in use (the SDK's ``PortHandler`` or a ready port; None before open)."""
        return self._port

    def _port_label(self) -> str:
        """The name of the port for messages."""
        return port_label(self._port_arg, self._port)

    def _port_baud(self) -> int:
        """The port's baud rate (bit/s) as it reports it, else the one asked for."""
        try:
            return int(self._port.getBaudRate())
        except (AttributeError, TypeError, ValueError):
            return self._baudrate

    def _close_owned_port(self) -> BaseException | None:
        """End the close: not closing any more; close the port if the bus opened it.

        Returns the transport error closing raised (each family reports it its own way).
        """
        self._closing = False
        if self._owns_port and self._port is not None:
            try:
                self._port.closePort()
            except TRANSPORT_ERRORS as exc:
                return exc
        return None

    # ---------------------------------------------------------------- transactions
    def _check_usable(self, label: str, op: str) -> None:
        """Refuse ``op`` on a bus that is not open (or closing), or whose port was lost.

        Raises
        ------
        drivers.errors.PortError
            Naming the port ``label`` and what to do.
        """
        if not (self._open or self._closing):
            # before open(), or after close() on a port the caller still holds open: a
            # closed bus must not move (or re-enable) anything
            raise PortError(
                label,
                f"the bus is not open ({op})",
                hint=f"use 'with {type(self).__name__}(...) as bus:' or call open() first",
            )
        if self._lost:
            raise PortError(label, "the port was lost earlier in this session")

    def _port_lost(self, label: str, op: str, exc: BaseException) -> PortError:
        """Mark the port lost after transport error ``exc``; the error to raise from it."""
        self._lost = True
        return PortError(
            label,
            f"lost during {op} ({exc})",
            hint="check the USB cable, the adapter and the servo power, then reconnect",
        )

    def _write_item(self, k: int, name: str, value: int) -> None:
        """Write item ``name`` of servo ``k`` (each family's own)."""
        raise NotImplementedError

    # ---------------------------------------------------------------- torque
    def set_torque(self, enable: bool, joints: ArrayLike | None = None) -> None:
        """Torque on/off for all joints or the given joint indices (each one attempted).

        Raises
        ------
        trajectory.errors.InvalidInput
            A joint index outside ``0..J-1``; nothing is written then.
        drivers.errors.PortError
            At once, when the port is lost.
        drivers.errors.BusError
            The first servo's error, after every joint was attempted.
        """
        n = len(self._ids)
        ks = range(n) if joints is None else [int(k) for k in np.atleast_1d(joints)]
        bad = [k for k in ks if not 0 <= k < n]
        if bad:  # -1 used to switch the last joint, 7 raised an IndexError after some writes
            raise InvalidInput(
                f"set_torque: joint index {bad[0]} is not one of 0..{n - 1} "
                f"({', '.join(self._names)}); nothing was written",
                argument="joints",
            )
        errors: list[BusError] = []
        for k in ks:
            try:
                self._write_item(k, "torque_enable", 1 if enable else 0)
            except PortError:
                raise
            except BusError as exc:
                errors.append(exc)
        if errors:
            raise errors[0]

    # ---------------------------------------------------------------- context
    def open(self, *, configure: bool = True) -> None:
        """Open the port, ping and check every servo, configure, torque on.

        ``configure=False`` stops after the checks: nothing is written, torque stays as it
        is (calibration: the user moves the joints by hand). A failure closes the bus again
        (``raise_errors=False``) and raises.
        """
        if self._open:
            return
        self._open_port()
        self._open = True
        try:
            self.ping()
            if configure:
                self.configure()
        except BaseException:
            self.close(raise_errors=False)
            raise

    def _open_port(self) -> None:
        """Open (or adopt) the port and set ``_port``, ``_owns_port``; ``_lost`` is False."""
        self._port, self._owns_port = open_or_adopt(
            self._port_arg,
            lambda path: self._port_class(path, latency_ms=self._latency_ms),
            self._baudrate,
            example=self._port_example,
        )
        self._lost = False

    def _checked_goal(self, positions: ArrayLike) -> NDArray[np.float64]:
        """``positions`` (rad) as a ``(J,)`` array, each within its joint's [min, max].

        Raises
        ------
        SetpointOutOfRange
            The shape is not ``(J,)``, or a value is NaN or outside the limits (name, ID).
        """
        q = np.asarray(positions, dtype=float)
        n = len(self._ids)
        if q.shape != (n,):
            raise SetpointOutOfRange(f"positions must have shape ({n},), got {q.shape}")
        ok = (q >= self._goal_lo) & (q <= self._goal_hi)  # NaN fails both
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            raise SetpointOutOfRange(
                f"joint {self._names[k]!r} (ID {self._ids[k]}): goal {float(q[k])!r} rad is "
                f"outside [{self._lower[k]}, {self._upper[k]}]; nothing was sent"
            )
        return q

    def ping(self) -> tuple[ServoInfo, ...]:
        """Ping every configured servo and check it against the config (each family's own)."""
        raise NotImplementedError

    def configure(self) -> None:
        """Write the modes and limits the config asks for (each family's own)."""
        raise NotImplementedError

    def close(self, *, raise_errors: bool = True) -> None:
        """Make the servos safe and release the port (each family's own)."""
        raise NotImplementedError

    def __enter__(self: _B) -> _B:
        self.open()
        return self

    def __exit__(self, *exc_info: object) -> None:
        # never mask the body's outcome: problems making servos safe go to close_errors
        self.close(raise_errors=False)


def port_label(arg: Any, port: Any) -> str:
    """The name of a port for messages: the path given, else the port object's name."""
    if isinstance(arg, (str, os.PathLike)):
        return os.fspath(arg)
    return str(getattr(port, "port_name", None) or type(port).__name__)


def open_or_adopt(
    arg: Any,
    make: Callable[[str], Any],
    baudrate: int,
    *,
    example: str,
) -> tuple[Any, bool]:
    """Open a device path (owned: True) or check a ready port object (owned: False).

    Parameters
    ----------
    arg : str, os.PathLike, port object or None
        What the caller gave (or the config's ``[bus] port``).
    make : callable
        The family's port class for a path, ``make(path)``; opened with ``open(baudrate)``.
    baudrate : int
        bit/s.
    example : str
        A device path for the hint when there is no port, e.g. ``"/dev/ttyUSB0"``.

    Raises
    ------
    drivers.errors.PortError
        No port given, or it cannot be opened.
    """
    if arg is None:
        raise PortError(
            "(none)",
            "no serial port given and the config's [bus] has no port",
            hint=f"pass --port {example} (or --sim for the simulated chain)",
        )
    if isinstance(arg, (str, os.PathLike)):
        port = make(os.fspath(arg))
        port.open(baudrate)
        return port, True
    try:
        opened = getattr(arg, "is_open", True) or arg.openPort()
    except TRANSPORT_ERRORS as exc:
        raise PortError(port_label(arg, arg), f"cannot open it ({exc})") from exc
    if not opened:
        raise PortError(port_label(arg, arg), "openPort() failed")
    return arg, False


def check_chain(
    ids: Sequence[int],
    expected: Sequence[str],
    *,
    probe: Callable[[int, int], int | None],
    lookup: Callable[[int], Any],
    firmware: Callable[[int], int | None],
    baudrate: int,
    joints: Sequence[str],
    port: str,
) -> tuple[ServoInfo, ...]:
    """Check every pinged servo against the config; one error for all that differ.

    Parameters
    ----------
    ids, expected : sequence
        Servo IDs and the model names the config expects, in the same order.
    probe : callable
        ``probe(k, id)``: the Model Number servo ``k`` reported, or None when it is missing.
    lookup : callable
        The family's ``model_by_number``.
    firmware : callable
        ``firmware(k)``: the firmware number of servo ``k`` (read once its model matches).
    baudrate : int
        The rate the servos answered at, bit/s.
    joints : sequence of str
        Joint name per ID, for the message.
    port : str
        Port label, for the message.

    Raises
    ------
    drivers.errors.ChainMismatch
        One message listing every missing ID and every wrong model.
    """
    missing: list[int] = []
    wrong: list[tuple[int, str, str]] = []
    infos: list[ServoInfo] = []
    for k, (sid, name) in enumerate(zip(ids, expected, strict=True)):
        number = probe(k, sid)
        if number is None:
            missing.append(sid)
            continue
        found = identified_model(lookup, number)
        if found != name:
            wrong.append((sid, name, found))
            continue
        infos.append(ServoInfo(sid, number, found, firmware(k), baudrate))
    if missing or wrong:
        raise ChainMismatch(missing, wrong, joints=dict(zip(ids, joints, strict=True)), port=port)
    return tuple(infos)
