"""``DynamixelBus``: a :class:`~drivers.bus.ServoBus` for Dynamixel X-series, Protocol 2.0.

What it does that the usual drivers do not (see ``shared/reference/anchors.md``):

- **Connect** pings every configured ID and checks each model against the config, failing
  with *one* message listing the missing IDs and the wrong models; **configure** sets the
  modes, limits, profile and watchdog (rules in :mod:`drivers.dynamixel._connect`).
- **Close** (in ``finally``): torque off (or hold) first, retried per servo within a bounded
  time, the watchdog restored only after; a failure names the servos still powered (rules
  in :mod:`drivers.dynamixel._close`).
- **Streaming I/O**: sync write of Goal Position (or of the profile + goal block when the
  profile changes); Fast Sync Read of current/velocity/position with automatic fall-back to
  Sync Read, Bulk Read when the models' layouts differ; the cycle's packets are
  :mod:`drivers.dynamixel.protocol`'s on the port directly, connect/configure/close use
  dynamixel-sdk's packet handler (:mod:`drivers.dynamixel._cycle`). A read splits into
  :meth:`~DynamixelBus.read_begin` and :meth:`~DynamixelBus.read_end` (several buses
  overlap their replies).
- **Never stale data**: reads are all-or-nothing. A missing, short, corrupt or wrong-ID
  status raises (:class:`~drivers.errors.BusTimeout`, ``CorruptPacket``,
  ``UnexpectedStatus``) instead of returning the previous values.
- **Typed errors** naming IDs and joints; hardware alerts decoded per joint; every
  transport error of an SDK call (``termios.error``, ``serial.SerialException``,
  ``OSError``, ``EOFError``) becomes :class:`~drivers.errors.PortError`.
- A stalled host is noticed: after a gap longer than the watchdog period, the watchdog
  registers are read and :class:`~drivers.errors.WatchdogTripped` names the servos that
  stopped.

Examples
--------
Typical use against a real adapter (not run here)::

    config = load_config("configs/arm6.toml")
    with DynamixelBus(config, port="/dev/ttyUSB0") as bus:
        state = bus.read_state()
        bus.write_positions(state.position)

The simulator's in-process port plugs in the same way (``port=InProcessPort(chain),
clock=chain.clock``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    PacketHandler,
)
from numpy.typing import ArrayLike

from drivers._bus_common import FamilyBus
from drivers.bus import JointState, ServoInfo
from drivers.clock import Clock
from drivers.dynamixel._close import CLOSE_PASSES, CLOSE_TIMEOUT, close_bus
from drivers.dynamixel._connect import configure, ping_chain
from drivers.dynamixel._cycle import (
    Block,
    begin_read,
    decode_state,
    end_read,
    profile_raw,
    read_block,
    read_regular,
    state_layout,
    sync_write_goal,
    sync_write_profile_goal,
)
from drivers.dynamixel._joints import joint_servos
from drivers.dynamixel.control_table import WATCHDOG_TRIPPED, ServoModel
from drivers.dynamixel.models import MODELS
from drivers.dynamixel.port import SerialPortHandler
from drivers.dynamixel.protocol import ERROR_MASK, StatusErrorCode, SyncWriteTemplate
from drivers.dynamixel.scan import scan_bus, wire_cycle_time
from drivers.errors import (
    BusError,
    BusTimeout,
    CorruptPacket,
    StatusError,
    UnexpectedStatus,
    WatchdogTripped,
)
from drivers.family import tick_ranges
from drivers.port import TRANSPORT_ERRORS, settle
from drivers.units import JointUnits, UnitConverter, to_signed
from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    from trajectory.config import RobotConfig

__all__ = [
    "CLOSE_PASSES",
    "CLOSE_TIMEOUT",
    "DynamixelBus",
    "ReadMethod",
    "scan_bus",
    "wire_cycle_time",
]

ReadMethod = Literal["fast sync read", "sync read", "bulk read"]

#: Consecutive Fast Sync Read failures (with Sync Read working in between) before falling back
#: for good; ROBOTIS' hardware interface uses the same figure.
_FAST_FALLBACK_AFTER = 10


def _models(config: RobotConfig) -> tuple[ServoModel, ...]:
    """Each joint's model data; an unknown model is refused."""
    for j in config.joints:
        if j.model not in MODELS:
            raise InvalidInput(
                f"joint {j.name!r}: unknown servo model {j.model!r}; known: {', '.join(MODELS)}"
            )
    return tuple(MODELS[j.model] for j in config.joints)


class DynamixelBus(FamilyBus):
    """A configured chain of Dynamixel X-series servos (Protocol 2.0).

    Parameters
    ----------
    config : trajectory.config.RobotConfig
        Joints (IDs, models, limits, offset, direction) and bus settings.
    port : str or dynamixel_sdk.PortHandler, optional
        A device path (opened with :class:`~drivers.port.SerialPortHandler`), or an
        already-built ``PortHandler`` such as the simulator's ``InProcessPort`` (then the
        caller owns it). Default: ``config.bus.port``.
    clock : Clock, optional
        Time source for state timestamps and watchdog bookkeeping; pass the simulated
        chain's clock with an in-process port. Default :class:`MonotonicClock`.
    baudrate : int, optional
        Overrides ``config.bus.baudrate`` when the bus opens a device path.
    latency_ms : float, optional
        Latency allowance of the port (see :class:`~drivers.port.SerialPortHandler`).
    return_delay_zero : bool
        Set Return Delay Time to 0 (default True; the factory 500 µs costs 3 ms per
        6-servo sync read).
    watchdog : float or None
        Bus Watchdog period in seconds (rounded up to 20 ms steps, 0.02–2.54 s); ``None``
        leaves it disarmed. Default 0.1 s.
    on_close : {"torque_off", "hold"}
        What the servos do when the bus closes.
    fast_read : bool
        Try Fast Sync Read first (falls back to Sync Read automatically).
    bulk_read : bool
        Read with Bulk Read even when every model shares the state layout (Bulk Read is
        used automatically when the layouts differ).
    retries : int
        Extra attempts for single-servo transactions during connect/configure/close.

    Raises
    ------
    trajectory.errors.InvalidInput
        Unknown model, Protocol 1.0, or limits outside the servo's position range.
    """

    _port_class = SerialPortHandler
    _port_example = "/dev/ttyUSB0"

    def __init__(
        self,
        config: RobotConfig,
        *,
        port: str | os.PathLike[str] | Any | None = None,
        clock: Clock | None = None,
        baudrate: int | None = None,
        latency_ms: float | None = None,
        return_delay_zero: bool = True,
        watchdog: float | None = 0.1,
        on_close: Literal["torque_off", "hold"] = "torque_off",
        fast_read: bool = True,
        bulk_read: bool = False,
        retries: int = 2,
    ) -> None:
        if config.bus.protocol != 2:
            raise InvalidInput(
                f"bus.protocol = {config.bus.protocol}: DynamixelBus speaks Protocol 2.0 only "
                "(Protocol 1.0 has no sync read)"
            )
        if on_close not in ("torque_off", "hold"):
            raise InvalidInput(f"on_close must be 'torque_off' or 'hold', got {on_close!r}")
        if watchdog is not None and not 0.0 < watchdog <= 127 * 0.02:
            raise InvalidInput(f"watchdog must be in (0, 2.54] seconds or None, got {watchdog!r}")
        if retries < 0:
            raise InvalidInput(f"retries must be >= 0, got {retries!r}")
        self._init_common(config, port, clock, baudrate, latency_ms, on_close, retries)
        self._models = _models(config)
        self._servos = tuple(
            joint_servos(j, m) for j, m in zip(self._joints, self._models, strict=True)
        )
        #: Per shadow servo (read rows after the joints'), the index of its joint.
        self._shadow_of = tuple(k for k, sv in enumerate(self._servos) for _ in sv.shadows)
        shadow_ids = tuple(sid for sv in self._servos for sid in sv.shadows)
        self._all_ids = self._ids + shadow_ids
        self._all_models = self._models + tuple(self._models[k] for k in self._shadow_of)
        self._read_names = self._names + tuple(f"{self._names[k]} shadow" for k in self._shadow_of)
        self._hold_current = np.array([sv.hold_current for sv in self._servos])
        self._any_hold = bool(np.isfinite(self._hold_current).any())  # a current-based joint
        self.units = UnitConverter(
            [
                JointUnits.from_model(m, offset=j.offset, direction=j.direction)
                for m, j in zip(self._models, self._joints, strict=True)
            ]
        )
        self._tick_lo, self._tick_hi = tick_ranges(
            config.joints, "dynamixel", self.units, argument="config"
        )
        self._blocks = tuple(read_block(m) for m in self._all_models)
        self._layout = state_layout(self._blocks)
        self._uniform = not bulk_read and len({(b.address, b.length) for b in self._blocks}) == 1
        self.return_delay_zero = return_delay_zero
        self.watchdog = watchdog
        self._fast_enabled = fast_read and self._uniform
        self._fast_failures = 0
        self._use_fast_next = self._fast_enabled
        self._ph = PacketHandler(2.0)
        self._watchdog_value = 0 if watchdog is None else math.ceil(watchdog / 0.02 - 1e-9)
        self._watchdog_armed: tuple[bool, ...] = (False,) * len(self._ids)
        self._watchdog_restore: tuple[int, ...] = (0,) * len(self._ids)
        self._last_traffic = -math.inf
        self._profile: tuple[tuple[int, ...], tuple[int, ...]] = ((), ())
        self._goal_template: SyncWriteTemplate | None = None  # built at the first write
        self._read_packets: dict[str, bytes] = {}  # per read method, for self._blocks
        self._reading: ReadMethod | None = None  # sent by read_begin, not collected yet
        #: IDs whose torque the last close() could not switch off (empty: all safe).
        self.still_powered: tuple[int, ...] = ()
        self.stats = {"reads": 0, "read_failures": 0, "fast_failures": 0, "writes": 0}

    # ---------------------------------------------------------------- properties
    @property
    def read_method(self) -> ReadMethod:
        """The read currently used: fast sync read, sync read or bulk read."""
        if not self._uniform:
            return "bulk read"
        return "fast sync read" if self._fast_enabled else "sync read"

    @property
    def watchdog_armed(self) -> tuple[bool, ...]:
        """Per joint: whether the Bus Watchdog was armed by :meth:`configure`."""
        return self._watchdog_armed

    # ---------------------------------------------------------------- context
    # ---------------------------------------------------------------- low level
    def _sdk(self, fn: Callable[..., Any], *args: Any, op: str = "transaction") -> Any:
        """Run one SDK call; a serial/OS failure means the port is gone."""
        if self._lost or not (self._open or self._closing):
            self._check_usable(self._port_label(), op)
        try:
            out = fn(self._port, *args)
        except BusError:  # BusTimeout is a TimeoutError, an OSError: not a lost port
            raise
        except TRANSPORT_ERRORS as exc:
            if self._port is not None:
                self._port.is_using = False
            raise self._port_lost(self._port_label(), op, exc) from exc
        except BaseException:
            # interrupted mid-transaction (Ctrl-C): the SDK marked the port in use and would
            # refuse every later packet ("Port is in use!"), including close()'s torque off
            if self._port is not None:
                self._port.is_using = False
            raise
        self._last_traffic = self.clock.now()
        return out

    def _name_of(self, servo_id: int) -> str | None:
        try:
            return self._read_names[self._all_ids.index(servo_id)]
        except ValueError:
            return None

    def _check(self, result: int, error: int, servo_id: int, op: str) -> None:
        if result == COMM_RX_TIMEOUT:
            raise BusTimeout([servo_id], joints=[self._name_of(servo_id)], operation=op)
        if result == COMM_RX_CORRUPT:
            raise CorruptPacket(
                f"{op}: corrupt status from ID {servo_id} ({self._name_of(servo_id)}); "
                "check cabling, termination and baud rate",
                [servo_id],
            )
        if result != COMM_SUCCESS:
            raise BusError(f"{op} ID {servo_id}: {self._ph.getTxRxResult(result)}", [servo_id])
        if error & ERROR_MASK:
            code = error & ERROR_MASK
            raise StatusError(servo_id, code, joint=self._name_of(servo_id), operation=op)

    def _retry(self, fn: Callable[[], Any]) -> Any:
        for attempt in range(self.retries + 1):
            try:
                return fn()
            except (BusTimeout, CorruptPacket, StatusError) as exc:
                # a CRC error status means our instruction was garbled on the wire: resend
                crc = isinstance(exc, StatusError) and exc.code == StatusErrorCode.CRC
                if attempt == self.retries or not (crc or not isinstance(exc, StatusError)):
                    raise
                self._sdk(lambda port: settle(port, self.clock), op="settle")  # late replies
        raise AssertionError("unreachable")  # pragma: no cover

    def _write_item(self, k: int, name: str, value: int) -> None:
        """Write item ``name`` of servo ``k`` (joints first, then the shadow servos)."""
        item = self._all_models[k].items[name]
        sid = self._all_ids[k]
        fn = {
            1: self._ph.write1ByteTxRx,
            2: self._ph.write2ByteTxRx,
            4: self._ph.write4ByteTxRx,
        }[item.size]
        raw = int(value) & ((1 << (8 * item.size)) - 1)

        def once() -> None:
            result, error = self._sdk(fn, sid, item.address, raw, op=f"write {name}")
            self._check(result, error, sid, f"write {name}")

        self._retry(once)

    def _read_item(self, k: int, name: str) -> int:
        """Read item ``name`` of servo ``k`` (joints first, then the shadow servos)."""
        item = self._all_models[k].items[name]
        sid = self._all_ids[k]

        def once() -> int:
            data, result, error = self._sdk(
                self._ph.readTxRx, sid, item.address, item.size, op=f"read {name}"
            )
            self._check(result, error, sid, f"read {name}")
            if len(data) != item.size:
                raise CorruptPacket(f"read {name}: short reply from ID {sid}", [sid])
            raw = int.from_bytes(bytes(data), "little")
            return to_signed(raw, 8 * item.size) if item.signed else raw

        return int(self._retry(once))

    # ---------------------------------------------------------------- connect
    def ping(self) -> tuple[ServoInfo, ...]:
        """Ping every configured ID and check its model.

        Raises
        ------
        ChainMismatch
            One message listing every missing ID and every wrong model.
        """
        self._info = ping_chain(self)
        return self._info

    def configure(self) -> None:
        """Operating mode, limits, return delay, profile, goal, torque on, watchdog."""
        configure(self)

    # ---------------------------------------------------------------- close
    def close(self, *, raise_errors: bool = True) -> None:
        """Torque off (or hold) first, then restore the watchdog, close an owned port.

        Each servo is retried until it is safe or :data:`CLOSE_TIMEOUT` has passed on the
        bus clock; one failing servo does not stop the others. The errors are kept in
        :attr:`close_errors`, :attr:`still_powered` names the servos left with torque on,
        and a :class:`~drivers.errors.BusError` naming them is raised afterwards when
        ``raise_errors`` (leaving a ``with`` block never raises from here: it would hide
        the body's outcome). A ``KeyboardInterrupt`` (Ctrl-C) arriving meanwhile is raised
        only after every servo was made safe.
        """
        close_bus(self, raise_errors=raise_errors)

    # ---------------------------------------------------------------- watchdog
    def _check_gap(self) -> None:
        if self.watchdog is None or not any(self._watchdog_armed):
            return
        if self.clock.now() - self._last_traffic <= 0.8 * self.watchdog:
            return
        values = self._sync_read_items("bus_watchdog")
        tripped = [
            sid
            for sid, v, armed in zip(self._ids, values, self._watchdog_armed, strict=True)
            if armed and v == WATCHDOG_TRIPPED
        ]
        if tripped:
            raise WatchdogTripped(tripped, joints=[self._name_of(i) for i in tripped])

    def _sync_read_items(self, name: str) -> list[int]:
        """Sync read one item from every servo (same address on every model)."""
        item = self._models[0].items[name]
        blocks = [Block(item.address, item.size, None, item, item)] * len(self._all_ids)
        raw = read_regular(self, blocks, op=f"sync read {name}")
        values = [int.from_bytes(bytes(d), "little", signed=item.signed) for d, _err in raw]
        return values[: len(self._ids)]

    def hold(self) -> None:
        """Hold every joint where it is now; clears a tripped watchdog first."""
        for k in range(len(self._ids)):
            if self._watchdog_armed[k]:
                self._write_item(k, "bus_watchdog", 0)
        state = self.read_state()
        ticks = np.clip(self.units.ticks(state.position), self._tick_lo, self._tick_hi)
        sync_write_goal(self, ticks)
        for k in range(len(self._ids)):
            if self._watchdog_armed[k]:
                self._write_item(k, "bus_watchdog", self._watchdog_value)

    # ---------------------------------------------------------------- write
    def write_positions(
        self,
        positions: ArrayLike,
        *,
        profile_velocity: ArrayLike | None = None,
        profile_acceleration: ArrayLike | None = None,
    ) -> None:
        """Sync-write goal positions (rad, ``(J,)``, config order).

        Parameters
        ----------
        positions : array_like, shape (J,)
            Joint angles, rad; each must lie within the joint's [min, max].
        profile_velocity, profile_acceleration : array_like, shape (J,), optional
            Servo-side profile (rad/s, rad/s²; 0 = none). When they differ from the last
            written values, the whole 108–119 block (profile + goal) goes in one packet.

        Raises
        ------
        SetpointOutOfRange
            A value is NaN or outside the limits (nothing is sent).
        WatchdogTripped
            After a host stall, when servos' watchdogs expired.
        """
        q = self._checked_goal(positions)
        self._check_gap()
        ticks = np.clip(self.units.ticks(q), self._tick_lo, self._tick_hi)
        if profile_velocity is None and profile_acceleration is None:
            sync_write_goal(self, ticks)
            return
        n = len(self._ids)
        pv = self._profile[0] or (0,) * n
        pa = self._profile[1] or (0,) * n
        if profile_velocity is not None:
            pv = profile_raw(self, profile_velocity, "profile_velocity", self.units.velocity_raw)
        if profile_acceleration is not None:
            pa = profile_raw(
                self, profile_acceleration, "profile_acceleration", self.units.accel_raw
            )
        if (pv, pa) == self._profile:
            sync_write_goal(self, ticks)
            return
        sync_write_profile_goal(self, pv, pa, ticks)

    # ---------------------------------------------------------------- read
    def read_state(self) -> JointState:
        """Read current, velocity and position of every joint in one transaction.

        All-or-nothing: any missing, corrupt, short or wrong-ID status raises and no value
        from this call is returned. Servos with the Alert bit set get their Hardware Error
        Status read and reported in :attr:`JointState.hardware_error`. The same as
        :meth:`read_begin` then :meth:`read_end`.

        Raises
        ------
        BusTimeout, CorruptPacket, UnexpectedStatus, StatusError, PortError
        """
        self.read_begin()
        return self.read_end()

    def _next_method(self) -> ReadMethod:
        if not self._uniform:
            return "bulk read"
        return "fast sync read" if self._use_fast_next else "sync read"

    def read_begin(self) -> None:
        """Send the read of :meth:`read_state` and return without waiting for the reply.

        :meth:`read_end` collects it; the reply's timeout runs from here, so a
        :class:`~drivers.multibus.MultiBus` sends every bus's read first and the adapters
        answer in parallel. Writes in between are not allowed (they drop the reply).

        Raises
        ------
        PortError, WatchdogTripped, BusError
        """
        self._check_gap()
        self.stats["reads"] += 1
        method = self._next_method()
        self._reading = None
        try:
            begin_read(self, self._blocks, method)
        except BusError:
            self.stats["read_failures"] += 1
            raise
        self._reading = method

    def read_end(self) -> JointState:
        """Collect the read sent by :meth:`read_begin` (all-or-nothing, as :meth:`read_state`).

        Without a read pending, reads as :meth:`read_state` does.
        """
        method = self._reading
        if method is None:
            return self.read_state()
        self._reading = None
        try:
            if method == "fast sync read":
                try:
                    raw = end_read(self, self._blocks, method)
                    self._fast_failures = 0
                except (BusTimeout, CorruptPacket, UnexpectedStatus):
                    self.stats["fast_failures"] += 1
                    self._fast_failures += 1
                    self._use_fast_next = False  # the next attempt names the culprit
                    if self._fast_failures >= _FAST_FALLBACK_AFTER:
                        self._fast_enabled = False
                    raise
            else:
                raw = end_read(self, self._blocks, method)
                self._use_fast_next = self._fast_enabled
        except BusError:
            self.stats["read_failures"] += 1
            raise
        return decode_state(self, raw)
