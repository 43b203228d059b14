"""``DynamixelBus``: a :class:`~drivers.bus.ServoBus` on dynamixel-sdk, Protocol 2.0.

What it does that the usual drivers do not (see ``shared/reference/anchors.md``):

- **Connect** pings every configured ID and checks each model against the config, failing
  with *one* message listing the missing IDs and the wrong models.
- **Configure** (torque off → EEPROM, written only when it differs): position operating
  mode, drive mode without reverse / time-based profile (direction and offset live in
  software), Min/Max Position Limit from the config, Return Delay Time 0 (opt-out); then
  RAM: profile 0 (the servo chases each streamed goal), goal = present position (no jump
  at torque on), torque on, Bus Watchdog armed (~100 ms, opt-out).
- **Close** (in ``finally``): watchdog restored, torque off (or hold); errors of one servo
  do not stop the others from being made safe.
- **Streaming I/O**: sync write of Goal Position (or of the 108–119 profile + goal block
  when the profile changes); Fast Sync Read of current/velocity/position with automatic
  fall-back to Sync Read, Bulk Read when the models' layouts differ.
- **Never stale data**: reads are all-or-nothing. A missing, short, corrupt or wrong-ID
  status raises (:class:`~drivers.errors.BusTimeout`, ``CorruptPacket``,
  ``UnexpectedStatus``) instead of returning the previous values.
- **Typed errors** naming IDs and joints; hardware alerts decoded per joint; a serial
  exception mid-run becomes :class:`~drivers.errors.PortError`.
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
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import serial
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    PacketHandler,
)
from numpy.typing import ArrayLike, NDArray

from drivers.bus import JointState, ServoInfo
from drivers.clock import Clock, MonotonicClock
from drivers.control_table import (
    ALERT_BIT,
    MODELS,
    ControlItem,
    DriveMode,
    OperatingMode,
    ServoModel,
    model_by_number,
)
from drivers.errors import (
    BusError,
    BusTimeout,
    ChainMismatch,
    CorruptPacket,
    HardwareFault,
    PortError,
    SetpointOutOfRange,
    StatusError,
    UnexpectedStatus,
    WatchdogTripped,
)
from drivers.port import SerialPortHandler
from drivers.units import JointUnits, UnitConverter, to_signed
from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    from trajectory import JointLimits
    from trajectory.config import RobotConfig

__all__ = ["DynamixelBus", "ReadMethod", "scan_bus", "wire_cycle_time"]

ReadMethod = Literal["fast sync read", "sync read", "bulk read"]

_PKT_ID = 4
_PKT_LEN_L = 5
_PKT_LEN_H = 6
_PKT_ERROR = 8
_PARAM = 9
#: Watchdog register value read back after it tripped (−1 as a signed byte).
_WATCHDOG_TRIPPED = -1
#: Consecutive Fast Sync Read failures (with Sync Read working in between) before falling back
#: for good; ROBOTIS' hardware interface uses the same figure.
_FAST_FALLBACK_AFTER = 10
#: Status error number "CRC error": the servo received a garbled instruction.
_STATUS_CRC = 3
#: First firmware with the Bus Watchdog (e-Manual).
_WATCHDOG_FIRMWARE = 38


@dataclass(frozen=True)
class _Block:
    """One contiguous read block of one servo: which items sit where."""

    address: int
    length: int
    current: ControlItem | None
    velocity: ControlItem
    position: ControlItem


def _read_block(model: ServoModel) -> _Block:
    items = model.items
    cur = items.get("present_current") or items.get("present_load")
    vel = items["present_velocity"]
    pos = items["present_position"]
    parts = [p for p in (cur, vel, pos) if p is not None]
    start = min(p.address for p in parts)
    end = max(p.end for p in parts)
    return _Block(start, end - start, items.get("present_current"), vel, pos)


def _field(data: Sequence[int], block: _Block, item: ControlItem) -> int:
    a = item.address - block.address
    return int.from_bytes(bytes(data[a : a + item.size]), "little", signed=item.signed)


class DynamixelBus:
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
        self.config = config
        self._joints = tuple(config.joints)
        self._ids = tuple(j.id for j in self._joints)
        self._names = tuple(j.name for j in self._joints)
        models = []
        for j in self._joints:
            if j.model not in MODELS:
                raise InvalidInput(
                    f"joint {j.name!r}: unknown servo model {j.model!r}; known: {', '.join(MODELS)}"
                )
            models.append(MODELS[j.model])
        self._models = tuple(models)
        self.units = UnitConverter(
            [
                JointUnits.from_model(m, offset=j.offset, direction=j.direction)
                for m, j in zip(self._models, self._joints, strict=True)
            ]
        )
        lower = np.array([j.min for j in self._joints], dtype=float)
        upper = np.array([j.max for j in self._joints], dtype=float)
        self._lower, self._upper = lower, upper
        self._tick_lo, self._tick_hi = self.units.tick_limits(lower, upper)
        for k, (j, m) in enumerate(zip(self._joints, self._models, strict=True)):
            item = m.items["max_position_limit"]
            if self._tick_lo[k] < item.min or self._tick_hi[k] > item.max:
                raise InvalidInput(
                    f"joint {j.name!r}: limits [{j.min}, {j.max}] rad map to ticks "
                    f"[{self._tick_lo[k]}, {self._tick_hi[k]}], outside the servo's position "
                    f"range {item.min}..{item.max}; adjust min/max or offset"
                )
        self._blocks = tuple(_read_block(m) for m in self._models)
        self._uniform = not bulk_read and len({(b.address, b.length) for b in self._blocks}) == 1
        self._port_arg = port if port is not None else config.bus.port
        self._baudrate = int(baudrate) if baudrate is not None else config.bus.baudrate
        self._latency_ms = latency_ms
        self.clock: Clock = clock if clock is not None else MonotonicClock()
        self.return_delay_zero = return_delay_zero
        self.watchdog = watchdog
        self.on_close = on_close
        self._fast_enabled = fast_read and self._uniform
        self._fast_failures = 0
        self._use_fast_next = self._fast_enabled
        self.retries = retries
        self._ph = PacketHandler(2.0)
        self._port: Any = None
        self._owns_port = False
        self._open = False
        self._closing = False
        self._configured = False
        self._lost = False
        self._watchdog_value = 0 if watchdog is None else math.ceil(watchdog / 0.02 - 1e-9)
        self._watchdog_armed: tuple[bool, ...] = (False,) * len(self._ids)
        self._watchdog_restore: tuple[int, ...] = (0,) * len(self._ids)
        self._last_traffic = -math.inf
        self._profile: tuple[tuple[int, ...], tuple[int, ...]] = ((), ())
        self._info: tuple[ServoInfo, ...] = ()
        self.last_goal_ticks: NDArray[np.int64] | None = None
        self.close_errors: tuple[BaseException, ...] = ()
        self.stats = {"reads": 0, "read_failures": 0, "fast_failures": 0, "writes": 0}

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
    def read_method(self) -> ReadMethod:
        """The read currently used: fast sync read, sync read or bulk read."""
        if not self._uniform:
            return "bulk read"
        return "fast sync read" if self._fast_enabled else "sync read"

    @property
    def tick_limits(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Goal Position range ``(lo, hi)`` in ticks per joint (inside the joint limits)."""
        return self._tick_lo.copy(), self._tick_hi.copy()

    @property
    def port(self) -> Any:
        """The ``PortHandler`` in use (None before :meth:`open`)."""
        return self._port

    @property
    def watchdog_armed(self) -> tuple[bool, ...]:
        """Per joint: whether the Bus Watchdog was armed by :meth:`configure`."""
        return self._watchdog_armed

    # ---------------------------------------------------------------- context
    def __enter__(self) -> DynamixelBus:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        # never mask the body's outcome: problems making servos safe go to close_errors
        self.close(raise_errors=False)

    def open(self) -> None:
        """Open the port, ping and check every servo, configure, torque on."""
        if self._open:
            return
        self._open_port()
        self._open = True
        try:
            self.ping()
            self.configure()
        except BaseException:
            self.close(raise_errors=False)
            raise

    def _port_label(self) -> str:
        if isinstance(self._port_arg, (str, os.PathLike)):
            return os.fspath(self._port_arg)
        return str(getattr(self._port, "port_name", None) or type(self._port).__name__)

    def _open_port(self) -> None:
        arg = self._port_arg
        if arg is None:
            raise PortError(
                "(none)",
                "no serial port given and the config's [bus] has no port",
                hint="pass --port /dev/ttyUSB0 (or --sim for the simulated chain)",
            )
        if isinstance(arg, (str, os.PathLike)):
            port = SerialPortHandler(os.fspath(arg), latency_ms=self._latency_ms)
            port.open(self._baudrate)
            self._port = port
            self._owns_port = True
        else:
            self._port = arg
            self._owns_port = False
            if not getattr(arg, "is_open", True) and not arg.openPort():
                raise PortError(self._port_label(), "openPort() failed")
        self._lost = False

    # ---------------------------------------------------------------- low level
    def _sdk(self, fn: Callable[..., Any], *args: Any, op: str = "transaction") -> Any:
        """Run one SDK call; a serial/OS failure means the port is gone."""
        if not (self._open or self._closing):
            # before open(), or after close() on a port the caller still holds open: a
            # closed bus must not move (or re-enable) anything
            raise PortError(
                self._port_label(),
                f"the bus is not open ({op})",
                hint="use 'with DynamixelBus(...) as bus:' or call open() first",
            )
        if self._lost:
            raise PortError(self._port_label(), "the port was lost earlier in this session")
        try:
            out = fn(self._port, *args)
        except (OSError, serial.SerialException, EOFError) as exc:
            self._lost = True
            if self._port is not None:
                self._port.is_using = False
            raise PortError(
                self._port_label(),
                f"lost during {op} ({exc})",
                hint="check the USB cable, the adapter and the servo power, then reconnect",
            ) from exc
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
            return self._names[self._ids.index(servo_id)]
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
        if error & 0x7F:
            raise StatusError(servo_id, error & 0x7F, joint=self._name_of(servo_id), operation=op)

    def _retry(self, fn: Callable[[], Any]) -> Any:
        for attempt in range(self.retries + 1):
            try:
                return fn()
            except (BusTimeout, CorruptPacket, StatusError) as exc:
                # a CRC error status means our instruction was garbled on the wire: resend
                crc = isinstance(exc, StatusError) and exc.code == _STATUS_CRC
                if attempt == self.retries or not (crc or not isinstance(exc, StatusError)):
                    raise
        raise AssertionError("unreachable")  # pragma: no cover

    def _write_item(self, k: int, name: str, value: int) -> None:
        item = self._models[k].items[name]
        sid = self._ids[k]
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
        item = self._models[k].items[name]
        sid = self._ids[k]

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
        missing: list[int] = []
        wrong: list[tuple[int, str, str]] = []
        infos: list[ServoInfo] = []
        for k, (sid, model) in enumerate(zip(self._ids, self._models, strict=True)):
            number: int | None = None
            for _ in range(self.retries + 1):
                n, result, _err = self._sdk(self._ph.ping, sid, op="ping")
                if result == COMM_SUCCESS:
                    number = int(n)
                    break
            if number is None:
                missing.append(sid)
                continue
            try:
                found = model_by_number(number).name
            except KeyError:
                found = f"unknown model {number}"
            if found != model.name:
                wrong.append((sid, model.name, found))
                continue
            firmware = self._read_item(k, "firmware_version")
            infos.append(ServoInfo(sid, number, found, firmware, self._port_baud()))
        if missing or wrong:
            raise ChainMismatch(
                missing,
                wrong,
                joints=dict(zip(self._ids, self._names, strict=True)),
                port=self._port_label(),
            )
        self._info = tuple(infos)
        return self._info

    def _port_baud(self) -> int:
        try:
            return int(self._port.getBaudRate())
        except (AttributeError, TypeError, ValueError):
            return self._baudrate

    def configure(self) -> None:
        """Operating mode, limits, return delay, profile, goal, torque on, watchdog."""
        self._configured = True
        restore: list[int] = []
        for k in range(len(self._ids)):
            self._write_item(k, "torque_enable", 0)
            wd = self._read_item(k, "bus_watchdog")
            restore.append(0 if wd == _WATCHDOG_TRIPPED else wd)
            if wd != 0:
                self._write_item(k, "bus_watchdog", 0)
            self._ensure(k, "operating_mode", int(OperatingMode.POSITION))
            drive = self._read_item(k, "drive_mode")
            wanted = drive & ~int(DriveMode.REVERSE | DriveMode.TIME_BASED_PROFILE)
            if wanted != drive:
                self._write_item(k, "drive_mode", wanted)
            self._ensure(k, "max_position_limit", int(self._tick_hi[k]))
            self._ensure(k, "min_position_limit", int(self._tick_lo[k]))
            if self.return_delay_zero:
                self._ensure(k, "return_delay_time", 0)
            self._write_item(k, "profile_acceleration", 0)
            self._write_item(k, "profile_velocity", 0)
            present = self._read_item(k, "present_position")
            goal = int(np.clip(present, self._tick_lo[k], self._tick_hi[k]))
            self._write_item(k, "goal_position", goal)
        self._watchdog_restore = tuple(restore)
        self._profile = ((0,) * len(self._ids), (0,) * len(self._ids))
        faults = []
        for k in range(len(self._ids)):
            bits = self._read_item(k, "hardware_error_status")
            if bits:
                faults.append((self._ids[k], self._names[k], bits))
        if faults:
            raise HardwareFault(faults)
        for k in range(len(self._ids)):
            self._write_item(k, "torque_enable", 1)
        armed = []
        for k, info in enumerate(self._info or [None] * len(self._ids)):
            ok = self.watchdog is not None and (
                info is None or info.firmware is None or info.firmware >= _WATCHDOG_FIRMWARE
            )
            if ok:
                self._write_item(k, "bus_watchdog", self._watchdog_value)
            armed.append(ok)
        self._watchdog_armed = tuple(armed)

    def _ensure(self, k: int, name: str, value: int) -> None:
        """Write an (EEPROM) item only when it differs: EEPROM wears out."""
        if self._read_item(k, name) != value:
            self._write_item(k, name, value)

    # ---------------------------------------------------------------- close
    def close(self, *, raise_errors: bool = True) -> None:
        """Restore the watchdog, torque off (or hold), close an owned port.

        Every servo is attempted even when another fails; the errors are kept in
        :attr:`close_errors` and the first one is raised afterwards when ``raise_errors``
        (leaving a ``with`` block never raises from here: it would hide the body's outcome).
        A ``KeyboardInterrupt`` (Ctrl-C) arriving meanwhile is raised only after every
        servo was made safe.
        """
        if not self._open:
            return
        self._open = False
        errors: list[BaseException] = []
        interrupted: KeyboardInterrupt | None = None
        touched, self._configured = self._configured, False
        self._closing = True
        try:
            hold_goal: NDArray[np.int64] | None = None
            if self.on_close == "hold" and touched and not self._lost:
                try:
                    hold_goal = self.units.ticks(self.read_state().position)
                except BusError as exc:
                    errors.append(exc)
                except KeyboardInterrupt as exc:  # Ctrl-C again: the servos come first
                    interrupted = exc
            # servos that failed the connect check were never written to: leave them alone
            for k in range(len(self._ids) if touched else 0):
                # a Ctrl-C while closing is raised once every servo is safe; the servo it
                # interrupted gets a second attempt
                for _attempt in range(2):
                    if self._lost:
                        break
                    try:
                        self._make_safe(k, hold_goal)
                    except BusError as exc:
                        errors.append(exc)
                    except KeyboardInterrupt as exc:
                        interrupted = exc
                        continue
                    break
            self._watchdog_armed = (False,) * len(self._ids)
        finally:
            self._closing = False
            if self._owns_port and self._port is not None:
                try:
                    self._port.closePort()
                except (OSError, serial.SerialException) as exc:
                    errors.append(exc)
        self.close_errors = tuple(errors)
        if interrupted is not None:
            raise interrupted
        if errors and raise_errors:
            raise errors[0]

    def _make_safe(self, k: int, hold_goal: NDArray[np.int64] | None) -> None:
        """Close one servo: watchdog off, torque off (or hold), watchdog restored."""
        if any(self._watchdog_armed) or self._watchdog_restore[k]:
            self._write_item(k, "bus_watchdog", 0)
        if self.on_close == "torque_off":
            self._write_item(k, "torque_enable", 0)
        elif hold_goal is not None:
            goal = int(np.clip(hold_goal[k], self._tick_lo[k], self._tick_hi[k]))
            self._write_item(k, "goal_position", goal)
        if self._watchdog_restore[k]:
            self._write_item(k, "bus_watchdog", self._watchdog_restore[k])

    # ---------------------------------------------------------------- torque
    def set_torque(self, enable: bool, joints: ArrayLike | None = None) -> None:
        """Torque on/off for all joints or the given joint indices (each one attempted)."""
        n = len(self._ids)
        ks = range(n) if joints is None else [int(k) for k in np.atleast_1d(joints)]
        bad = [k for k in ks if not 0 <= k < n]
        if bad:  # -1 used to switch the last joint, 7 raised an IndexError after some writes
            raise InvalidInput(
                f"set_torque: joint index {bad[0]} is not one of 0..{n - 1} "
                f"({', '.join(self._names)}); nothing was written"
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
            if armed and v == _WATCHDOG_TRIPPED
        ]
        if tripped:
            raise WatchdogTripped(tripped, joints=[self._name_of(i) for i in tripped])

    def _sync_read_items(self, name: str) -> list[int]:
        """Sync read one item from every servo (same address on every model)."""
        item = self._models[0].items[name]
        blocks = [_Block(item.address, item.size, None, item, item)] * len(self._ids)
        raw = self._read_regular(blocks, op=f"sync read {name}")
        return [int.from_bytes(bytes(d), "little", signed=item.signed) for d, _err in raw]

    def hold(self) -> None:
        """Hold every joint where it is now; clears a tripped watchdog first."""
        for k in range(len(self._ids)):
            if self._watchdog_armed[k]:
                self._write_item(k, "bus_watchdog", 0)
        state = self.read_state()
        ticks = np.clip(self.units.ticks(state.position), self._tick_lo, self._tick_hi)
        self._sync_write_goal(ticks)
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
        q = np.asarray(positions, dtype=float)
        if q.shape != (len(self._ids),):
            raise SetpointOutOfRange(
                f"positions must have shape ({len(self._ids)},), got {q.shape}"
            )
        bad = ~np.isfinite(q) | (q < self._lower - 1e-9) | (q > self._upper + 1e-9)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise SetpointOutOfRange(
                f"joint {self._names[k]!r} (ID {self._ids[k]}): goal {float(q[k])!r} rad is "
                f"outside [{self._lower[k]}, {self._upper[k]}]; nothing was sent"
            )
        self._check_gap()
        ticks = np.clip(self.units.ticks(q), self._tick_lo, self._tick_hi)
        if profile_velocity is None and profile_acceleration is None:
            self._sync_write_goal(ticks)
            return
        n = len(self._ids)
        pv = self._profile[0] or (0,) * n
        pa = self._profile[1] or (0,) * n
        if profile_velocity is not None:
            pv = self._profile_raw(profile_velocity, "profile_velocity", self.units.velocity_raw)
        if profile_acceleration is not None:
            pa = self._profile_raw(
                profile_acceleration, "profile_acceleration", self.units.accel_raw
            )
        if (pv, pa) == self._profile:
            self._sync_write_goal(ticks)
            return
        param: list[int] = []
        for sid, a, v, t in zip(self._ids, pa, pv, ticks, strict=True):
            param.append(sid)
            for value in (a, v, int(t)):
                param.extend((int(value) & 0xFFFFFFFF).to_bytes(4, "little"))
        result = self._sdk(
            self._ph.syncWriteTxOnly, 108, 12, param, len(param), op="sync write profile+goal"
        )
        if result != COMM_SUCCESS:
            raise BusError(f"sync write: {self._ph.getTxRxResult(result)}", self._ids)
        self._profile = (pv, pa)
        self.last_goal_ticks = ticks
        self.stats["writes"] += 1

    def _profile_raw(
        self,
        values: ArrayLike,
        name: str,
        convert: Callable[[ArrayLike], NDArray[np.int64]],
    ) -> tuple[int, ...]:
        """Profile values (SI, one or ``(J,)``) as register values, checked against the range."""
        n = len(self._ids)
        try:
            v = np.broadcast_to(np.asarray(values, dtype=float), (n,))
        except ValueError:
            raise SetpointOutOfRange(
                f"{name} must be one number or shape ({n},), got {np.shape(values)}"
            ) from None
        raw = convert(np.where(np.isfinite(v), v, 0.0))
        for k, item in enumerate(m.items[name] for m in self._models):
            if not math.isfinite(v[k]) or raw[k] > item.max:
                top = item.max * item.unit
                raise SetpointOutOfRange(
                    f"joint {self._names[k]!r} (ID {self._ids[k]}): {name} {float(v[k])!r} is "
                    f"not a number in [0, {top:.4g}] {item.unit_name} (0 = no profile); nothing "
                    "was sent"
                )
        return tuple(int(x) for x in raw)

    def _sync_write_goal(self, ticks: NDArray[np.int64]) -> None:
        param: list[int] = []
        for sid, t in zip(self._ids, ticks, strict=True):
            param.append(sid)
            param.extend((int(t) & 0xFFFFFFFF).to_bytes(4, "little"))
        result = self._sdk(self._ph.syncWriteTxOnly, 116, 4, param, len(param), op="sync write")
        if result != COMM_SUCCESS:
            raise BusError(f"sync write: {self._ph.getTxRxResult(result)}", self._ids)
        self.last_goal_ticks = ticks
        self.stats["writes"] += 1

    # ---------------------------------------------------------------- read
    def read_state(self) -> JointState:
        """Read current, velocity and position of every joint in one transaction.

        All-or-nothing: any missing, corrupt, short or wrong-ID status raises and no value
        from this call is returned. Servos with the Alert bit set get their Hardware Error
        Status read and reported in :attr:`JointState.hardware_error`.

        Raises
        ------
        BusTimeout, CorruptPacket, UnexpectedStatus, StatusError, PortError
        """
        self._check_gap()
        self.stats["reads"] += 1
        try:
            if self._uniform and self._use_fast_next:
                try:
                    raw = self._read_fast(self._blocks)
                    self._fast_failures = 0
                except (BusTimeout, CorruptPacket, UnexpectedStatus):
                    self.stats["fast_failures"] += 1
                    self._fast_failures += 1
                    self._use_fast_next = False  # the next attempt names the culprit
                    if self._fast_failures >= _FAST_FALLBACK_AFTER:
                        self._fast_enabled = False
                    raise
            else:
                raw = self._read_regular(
                    self._blocks,
                    op="sync read" if self._uniform else "bulk read",
                    bulk=not self._uniform,
                )
                self._use_fast_next = self._fast_enabled
        except BusError:
            self.stats["read_failures"] += 1
            raise
        n = len(self._ids)
        cur = np.zeros(n)
        vel = np.zeros(n)
        pos = np.zeros(n)
        alerts: list[int] = []
        for k, ((data, err), block) in enumerate(zip(raw, self._blocks, strict=True)):
            if err & 0x7F:
                raise StatusError(
                    self._ids[k], err & 0x7F, joint=self._names[k], operation="read state"
                )
            if err & ALERT_BIT:
                alerts.append(k)
            pos[k] = _field(data, block, block.position)
            vel[k] = _field(data, block, block.velocity)
            cur[k] = _field(data, block, block.current) if block.current is not None else np.nan
        hw = [0] * n
        for k in alerts:
            try:
                hw[k] = self._read_item(k, "hardware_error_status") or 0x80
            except BusError:
                hw[k] = 0x80
        return JointState(
            time=self.clock.now(),
            position=self.units.radians(pos),
            velocity=self.units.velocity(vel),
            current=self.units.current(cur),
            hardware_error=tuple(hw),
        )

    def _read_fast(self, blocks: Sequence[_Block]) -> list[tuple[list[int], int]]:
        block = blocks[0]
        n = len(self._ids)
        result = self._sdk(
            self._ph.syncReadTx,
            block.address,
            block.length,
            list(self._ids),
            n,
            True,
            op="fast sync read",
        )
        if result != COMM_SUCCESS:
            raise BusError(f"fast sync read: {self._ph.getTxRxResult(result)}", self._ids)
        rx, result = self._sdk(self._ph.rxPacket, True, op="fast sync read")
        if result == COMM_RX_TIMEOUT:
            raise BusTimeout(self._ids, joints=self._names, operation="fast sync read")
        if result != COMM_SUCCESS:
            raise CorruptPacket(
                "fast sync read: corrupt or incomplete reply (one servo may be silent); "
                "the next read uses sync read to find which",
                self._ids,
            )
        per = block.length + 4
        expected = 8 + n * per
        length = rx[_PKT_LEN_L] | (rx[_PKT_LEN_H] << 8)
        if rx[_PKT_ID] != 0xFE or length != expected - 7 or len(rx) < expected:
            raise CorruptPacket(
                f"fast sync read: reply of {len(rx)} bytes (LEN {length}), "
                f"expected {expected} for {n} servos",
                self._ids,
            )
        out: list[tuple[list[int], int]] = []
        idx = 8
        for sid in self._ids:
            err, rid = rx[idx], rx[idx + 1]
            if rid != sid:
                raise UnexpectedStatus(sid, rid, operation="fast sync read")
            out.append((list(rx[idx + 2 : idx + 2 + block.length]), int(err)))
            idx += per
        return out

    def _read_regular(
        self, blocks: Sequence[_Block], *, op: str, bulk: bool = False
    ) -> list[tuple[list[int], int]]:
        """Sync read (uniform blocks) or bulk read, one status per ID, in ID order."""
        n = len(self._ids)
        if not bulk and len({(b.address, b.length) for b in blocks}) == 1:
            b0 = blocks[0]
            result = self._sdk(
                self._ph.syncReadTx, b0.address, b0.length, list(self._ids), n, False, op=op
            )
        else:
            param: list[int] = []
            for sid, b in zip(self._ids, blocks, strict=True):
                param += [sid, b.address & 0xFF, b.address >> 8, b.length & 0xFF, b.length >> 8]
            result = self._sdk(self._ph.bulkReadTx, param, len(param), False, op=op)
        if result != COMM_SUCCESS:
            raise BusError(f"{op}: {self._ph.getTxRxResult(result)}", self._ids)
        out: list[tuple[list[int], int]] = []
        for k, (sid, b) in enumerate(zip(self._ids, blocks, strict=True)):
            rx, result = self._sdk(self._ph.rxPacket, False, op=op)
            if result == COMM_RX_TIMEOUT or (result == COMM_RX_CORRUPT and not rx):
                rest = self._ids[k:]
                raise BusTimeout(rest, joints=self._names[k:], operation=op)
            if result != COMM_SUCCESS:
                raise CorruptPacket(
                    f"{op}: corrupt status where ID {sid} ({self._names[k]}) was due; "
                    "check cabling, termination and baud rate",
                    [sid],
                )
            rid = rx[_PKT_ID]
            if rid != sid:
                later = self._ids[k + 1 :]
                if rid in later:  # the servos before it stayed silent
                    j = k + 1 + later.index(rid)
                    raise BusTimeout(self._ids[k:j], joints=self._names[k:j], operation=op)
                raise UnexpectedStatus(sid, rid, operation=op)
            length = rx[_PKT_LEN_L] | (rx[_PKT_LEN_H] << 8)
            data = list(rx[_PARAM : _PARAM + b.length])
            if length != b.length + 4 or len(data) != b.length:
                raise CorruptPacket(
                    f"{op}: status from ID {sid} carries {length - 4} bytes, expected {b.length}",
                    [sid],
                )
            out.append((data, int(rx[_PKT_ERROR])))
        return out


def wire_cycle_time(
    n_servos: int,
    baudrate: int,
    *,
    fast: bool = True,
    read_length: int = 10,
    return_delay: float = 0.0,
) -> float:
    """Wire time (s) of one streaming cycle: sync write of goals + (fast) sync read.

    Reference §5: 10 bit-times per byte; every servo's return delay with Sync Read, one
    with Fast Sync Read. An upper bound on the cycle rate (host and USB latency come on top).

    Parameters
    ----------
    n_servos : int
    baudrate : int
        bit/s.
    fast : bool
        Fast Sync Read (one reply frame) instead of Sync Read.
    read_length : int
        Bytes read per servo (10 = current + velocity + position, what ``read_state`` reads).
    return_delay : float
        Return Delay Time per servo, s.

    Examples
    --------
    >>> round(1 / wire_cycle_time(6, 1_000_000, fast=False, read_length=4))  # ref §5: 649 Hz
    649
    >>> round(1 / wire_cycle_time(6, 1_000_000, fast=True, read_length=4))   # 833 Hz
    833
    """
    n = int(n_servos)
    write = 14 + 5 * n
    instruction = 14 + n
    reply = 8 + n * (read_length + 4) if fast else n * (11 + read_length)
    delays = return_delay if fast else n * return_delay
    return (write + instruction + reply) * 10.0 / float(baudrate) + delays


def scan_bus(
    port: str | Any,
    baudrates: Iterable[int] = (1_000_000,),
    *,
    latency_ms: float | None = None,
    on_skip: Callable[[int, str], object] | None = None,
) -> list[ServoInfo]:
    """Find every servo answering a broadcast ping, at each baud rate in turn.

    A rate the adapter refuses (after the first, at which the port opens) is skipped, not
    fatal: ``--baud all`` includes rates such as 4.5 Mbps that many adapters cannot do.

    Parameters
    ----------
    port : str or dynamixel_sdk.PortHandler
        Device path, or a ready ``PortHandler`` (e.g. the simulator's in-process port).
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
    PortError
        The port cannot be opened, is lost, or refused every rate.
    """
    ph = PacketHandler(2.0)
    owns = isinstance(port, (str, os.PathLike))
    handler: Any = SerialPortHandler(os.fspath(port), latency_ms=latency_ms) if owns else port
    label = os.fspath(port) if owns else str(getattr(port, "port_name", "port"))
    found: list[ServoInfo] = []
    refused: list[int] = []
    rates = list(baudrates)
    try:
        for k, rate in enumerate(rates):
            if owns and k == 0:
                handler.open(rate)
            else:
                try:
                    ok = handler.setBaudRate(rate)
                    reason = "the adapter refused it"
                except (ValueError, OSError, serial.SerialException) as exc:
                    ok, reason = False, f"the adapter refused it ({exc})"
                if not ok:
                    refused.append(rate)
                    if on_skip is not None:
                        on_skip(rate, reason)
                    continue
            data, _result = _handler_call(ph.broadcastPing, handler, label)
            for sid, (number, firmware) in sorted(data.items()):
                try:
                    name = model_by_number(int(number)).name
                except KeyError:
                    name = f"unknown ({number})"
                found.append(ServoInfo(int(sid), int(number), name, int(firmware), int(rate)))
        if rates and len(refused) == len(rates):
            raise PortError(label, f"cannot set {', '.join(map(str, refused))} baud")
    finally:
        if owns and getattr(handler, "is_open", False):
            handler.closePort()
    return found


def _handler_call(fn: Callable[..., Any], handler: Any, label: str) -> Any:
    """Call an SDK function on ``handler``, turning serial failures into PortError."""
    try:
        return fn(handler)
    except (OSError, serial.SerialException) as exc:
        handler.is_using = False
        raise PortError(label, f"lost during scan ({exc})") from exc
