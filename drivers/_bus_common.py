"""What every servo family's bus shares: its joints, its port settings, its lifecycle.

:class:`FamilyBus` is the small base of ``DynamixelBus`` and ``FeetechBus``: the
attributes both set from the config and the port arguments, the read-only properties of
:class:`~drivers.bus.ServoBus` that only return them, and the context-manager lifecycle
(``with bus:`` opens; leaving closes with ``raise_errors=False``, so that a problem making
the servos safe never masks the body's outcome; it is kept in ``close_errors``). Opening,
closing and every byte on the wire are each family's own.
"""

from __future__ import annotations

import math
from numbers import Integral, Real
from typing import TYPE_CHECKING, Any, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.bus import ServoInfo
from drivers.clock import Clock, MonotonicClock
from drivers.errors import BusError, PortError
from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    import os

    from trajectory import JointLimits
    from trajectory.config import RobotConfig

__all__ = ["FamilyBus", "check_port_settings"]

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

    Subclasses call :meth:`_init_common` first in ``__init__`` (after checking their
    arguments), set ``_tick_lo``/``_tick_hi``, and define ``open`` and ``close``.
    """

    config: RobotConfig
    _tick_lo: NDArray[np.int64]
    _tick_hi: NDArray[np.int64]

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
        raise NotImplementedError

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
