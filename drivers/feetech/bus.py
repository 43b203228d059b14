"""``FeetechBus``: a :class:`~drivers.bus.ServoBus` for Feetech STS servos, over pyserial.

The packets are :mod:`drivers.feetech.protocol`'s; the port is
:class:`drivers.feetech.port.FeetechPort` (it waits on the file descriptor, never spins, adds
the adapter's latency allowance to each timeout, takes any baud rate), or any object with
its ``writePort`` / ``readPort`` / ``setPacketTimeout`` / ``isPacketTimeout`` /
``getBytesAvailable`` methods, such as the simulator's in-process port.

- **Connect** pings every configured ID, reads its model number (3) and firmware (0, 1) and
  fails with one message naming the missing IDs and wrong models, or the firmware of each
  servo when they differ (read a second time, after a settle, before it says so).
  **Configure** (torque off; each EEPROM write only when the value differs, between
  Lock = 0 and Lock = 1): operating mode 0, Min/Max Angle Limit from the config's position
  limits, Phase bit 4 (multi-turn feedback) cleared unless asked, Max Torque from the
  joint's ``torque_limit``, Return Delay 0; then RAM: Torque Limit, goal = present
  position, torque on.
- **No Bus Watchdog on STS.** A host that stops sending leaves each servo moving to its last
  goal, one period ahead of the last sample. So every goal goes out in the SDK's 7-byte
  block from Acceleration (41): acceleration and goal speed come from the joint's
  ``max_acceleration`` / ``max_velocity`` (times ``profile_scale``), and a stalled host's
  servos stop within those limits.
- **Per cycle** one SYNC WRITE of the goal blocks and one SYNC READ of present position and
  speed (+ load with ``read_load``, + current with ``read_current``), their packets built
  once (:mod:`drivers.feetech.cycle`). The SYNC WRITE, which has no reply, goes out without
  dropping the input first; every read drops it before it asks. Reads are
  all-or-nothing: a missing, corrupt, short or wrong-ID status raises
  (:class:`~drivers.errors.BusTimeout`, ``CorruptPacket``, ``UnexpectedStatus``); the
  streamer retries within its cycle and never sees stale values.
- The ERR byte of each status (voltage, angle sensor, overheat, over-current, overload) is
  :attr:`JointState.hardware_error` per joint; at connect it raises
  :class:`~drivers.errors.HardwareFault` with the STS bit names.

Examples
--------
Typical use (not run here)::

    config = load_config("configs/so101.toml")
    with FeetechBus(config, port="/dev/ttyACM0") as bus:
        state = bus.read_state()
        bus.write_positions(state.position)
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from functools import partial
from typing import TYPE_CHECKING, Any, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers._bus_common import FamilyBus, check_chain
from drivers.bus import JointState, ServoInfo
from drivers.clock import Clock
from drivers.errors import (
    BusError,
    BusTimeout,
    CorruptPacket,
    HardwareFault,
    MixedFirmware,
    UnexpectedStatus,
)
from drivers.family import check_operating_mode, check_shadows, tick_ranges
from drivers.feetech import protocol as p
from drivers.feetech.control_table import (
    ERROR_BITS,
    MODELS,
    OperatingMode,
    Phase,
    ServoModel,
    model_by_number,
)
from drivers.feetech.cycle import GoalWrite, StateRead, cycle_state
from drivers.feetech.link import collect, exchange, firmware_number, partial_write, request, send
from drivers.feetech.port import FeetechPort
from drivers.feetech.units import FeetechUnits
from drivers.port import TRANSPORT_ERRORS, settle
from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    from trajectory.config import RobotConfig

__all__ = ["FeetechBus"]

_T = TypeVar("_T")
#: The registers of the goal block the SDK writes in one packet, contiguous, in address
#: order (a test checks that every model's table lays them out so).
GOAL_BLOCK = ("acceleration", "goal_position", "goal_time", "goal_speed")
_REMEDY = "remove the cause, then power-cycle the servo (STS latches overload)"


class FeetechBus(FamilyBus):
    """A configured chain of Feetech STS servos.

    Parameters
    ----------
    config : trajectory.config.RobotConfig
        Joints (IDs, models, limits, offset, direction, torque_limit) and bus settings.
    port : str or port object, optional
        A device path (opened with :class:`~drivers.feetech.port.FeetechPort`) or a ready port
        object (the caller owns it). Default ``config.bus.port``.
    clock : Clock, optional
        Time source of state timestamps (the simulated chain's clock with an in-process port).
    baudrate : int, optional
        Overrides ``config.bus.baudrate``.
    latency_ms : float, optional
        Latency allowance of the port (see :class:`~drivers.feetech.port.FeetechPort`).
    read_load, read_current : bool
        Also read Present Load (kept in :attr:`last_load`) / Present Current (into
        :attr:`JointState.current`); default position and speed only.
    multi_turn_feedback : bool
        Leave Phase bit 4 set (positions beyond one turn); default clear it.
    return_delay_zero : bool
        Write Return Delay 0 (default True).
    profile_scale : float
        Factor on the acceleration and goal speed written from the joint limits (>= 1;
        default 1: the servo-side limits are the joint limits).
    on_close : {"torque_off", "hold"}
    allow_mixed_firmware : bool
        Accept servos with different firmware on the bus.
    retries : int
        Extra attempts of single-servo transactions during connect/configure/close.
    """

    _port_class = FeetechPort
    _port_example = "/dev/ttyACM0"

    def __init__(
        self,
        config: RobotConfig,
        *,
        port: str | os.PathLike[str] | Any | None = None,
        clock: Clock | None = None,
        baudrate: int | None = None,
        latency_ms: float | None = None,
        read_load: bool = False,
        read_current: bool = False,
        multi_turn_feedback: bool = False,
        return_delay_zero: bool = True,
        profile_scale: float = 1.0,
        on_close: Literal["torque_off", "hold"] = "torque_off",
        allow_mixed_firmware: bool = False,
        retries: int = 2,
    ) -> None:
        if config.bus.family != "feetech":
            raise InvalidInput(
                f"bus.family = {config.bus.family!r}: FeetechBus drives family 'feetech'",
                argument="config",
            )
        if on_close not in ("torque_off", "hold"):
            raise InvalidInput(
                f"on_close must be 'torque_off' or 'hold', got {on_close!r}", argument="on_close"
            )
        if retries < 0 or not profile_scale >= 1.0:
            raise InvalidInput(
                f"retries must be >= 0 and profile_scale >= 1, got {retries!r}, {profile_scale!r}",
                argument="retries" if retries < 0 else "profile_scale",
            )
        self._init_common(config, port, clock, baudrate, latency_ms, on_close, retries)
        self._models = tuple(self._model_of(j.name, j.model) for j in self._joints)
        for joint in self._joints:  # the rules every command's config load applies
            check_operating_mode(joint, "feetech")
            check_shadows(joint, "feetech")
        self.units = FeetechUnits.for_joints(
            [(m, j.offset, j.direction) for m, j in zip(self._models, self._joints, strict=True)]
        )
        self._tick_lo, self._tick_hi = tick_ranges(
            config.joints, "feetech", self.units, argument="config"
        )
        vel = np.array([j.max_velocity for j in self._joints]) * profile_scale
        acc = np.array([j.max_acceleration for j in self._joints]) * profile_scale
        self._speed_raw = self.units.goal_speed_raw(vel)
        self._accel_raw = self.units.acceleration_raw(acc)
        self._read_items = ["present_position", "present_speed"]
        if read_load or read_current:
            self._read_items.append("present_load")
        if read_current:
            self._read_items.append("present_current")
        self.multi_turn_feedback = multi_turn_feedback
        self.return_delay_zero = return_delay_zero
        self.allow_mixed_firmware = allow_mixed_firmware
        self._homing: list[int] | None = None
        self.errors: list[int] = [0] * len(self._ids)
        #: Present Load per joint (fraction of full torque) from the last read, or None.
        self.last_load: NDArray[np.float64] | None = None
        self.stats = {"reads": 0, "read_failures": 0, "writes": 0}
        self._goal_write: GoalWrite | None = None  # built at the first write
        self._goal_ticks: Sequence[int] | None = None
        self._shape = (len(self._ids),)
        self._encode_goals = self.units.goal_encoder(
            self._goal_lo, self._goal_hi, self._tick_lo, self._tick_hi
        )
        self._no_current = np.full(len(self._ids), np.nan)
        self._state_read = StateRead(self._models[0], self._ids, self._read_items)

    @staticmethod
    def _model_of(joint: str, name: str) -> ServoModel:
        if name not in MODELS:
            raise InvalidInput(
                f"joint {joint!r}: unknown Feetech model {name!r}; known: {', '.join(MODELS)}",
                argument="model",
            )
        return MODELS[name]

    # ---------------------------------------------------------------- properties
    @property
    def read_method(self) -> str:
        """How each cycle reads the state (STS has one way: SYNC READ)."""
        return "sync read"

    @property
    def read_length(self) -> int:
        """Bytes each servo returns per cycle (4: position and speed; more with load/current)."""
        return self._state_read.length

    @property
    def error_bit_names(self) -> Mapping[int, str]:
        """Names of the bits of :attr:`JointState.hardware_error` for this family."""
        return ERROR_BITS

    # ---------------------------------------------------------------- context
    # ---------------------------------------------------------------- transactions
    def _io(self, fn: Callable[..., _T], op: str, *args: Any) -> _T:
        """``fn(*args)`` for ``op`` on the open bus; a transport error is a lost port."""
        if self._lost or not (self._open or self._closing):
            self._check_usable(self._port_label(), op)
        try:
            return fn(*args)
        except BusError:  # BusTimeout is a TimeoutError, an OSError: not a lost port
            raise
        except TRANSPORT_ERRORS as exc:
            raise self._port_lost(self._port_label(), op, exc) from exc

    def _transact(self, packet: bytes, ids: Sequence[int], length: int, op: str) -> list[p.Frame]:
        """Send ``packet``; collect one status per ID (in order) carrying ``length`` bytes."""
        return self._io(lambda: exchange(self._port, packet, ids, length, op, self._names_of), op)

    def _names_of(self, ids: Sequence[int]) -> list[str | None]:
        return [self._names[self._ids.index(i)] if i in self._ids else None for i in ids]

    def _send_only(self, packet: bytes, op: str) -> None:
        self._io(lambda: send(self._port, packet, op, self._ids), op)

    def _retry(self, fn: Callable[[], _T]) -> _T:
        for attempt in range(self.retries + 1):
            try:
                return fn()
            except (BusTimeout, CorruptPacket, UnexpectedStatus):
                if attempt == self.retries:
                    raise
                self._io(lambda: settle(self._port, self.clock), "settle")  # drop late replies
        raise AssertionError("unreachable")  # pragma: no cover

    def _read_raw(self, k: int, address: int, length: int, op: str) -> bytes:
        sid = self._ids[k]

        def once() -> bytes:
            (frame,) = self._transact(p.read(sid, address, length), [sid], length, op)
            self.errors[k] = frame.error
            return frame.params

        return self._retry(once)

    def _read_item(self, k: int, name: str) -> int:
        item = self._models[k][name]
        return item.decode(self._read_raw(k, item.address, item.size, f"read {name}"))

    def _write_raw(self, k: int, address: int, data: bytes, op: str) -> None:
        sid = self._ids[k]

        def once() -> None:
            (frame,) = self._transact(p.write(sid, address, data), [sid], 0, op)
            self.errors[k] = frame.error

        self._retry(once)

    def _write_item(self, k: int, name: str, value: int) -> None:
        item = self._models[k][name]
        self._write_raw(k, item.address, item.encode(value), f"write {name}")

    # ---------------------------------------------------------------- connect
    def ping(self) -> tuple[ServoInfo, ...]:
        """Ping every configured ID; check model numbers and firmware.

        Raises
        ------
        ChainMismatch
            Missing IDs and wrong models, in one message.
        MixedFirmware
            The servos' firmware differs (unless ``allow_mixed_firmware``), read twice.
        """

        def probe(k: int, sid: int) -> int | None:
            try:
                self._retry(partial(self._transact, p.ping(sid), [sid], 0, "ping"))
                return self._read_item(k, "model_number")
            except (BusTimeout, CorruptPacket, UnexpectedStatus):
                return None

        def firmware(k: int) -> int:
            major, minor = self._read_raw(k, 0, 2, "read firmware")
            return firmware_number(major, minor)

        infos = check_chain(
            self._ids,
            [model.name for model in self._models],
            probe=probe,
            lookup=model_by_number,
            firmware=firmware,
            baudrate=self._port_baud(),
            joints=self._names,
            port=self._port_label(),
        )
        if len({i.firmware for i in infos}) > 1:
            # The firmware read follows the Model Number read of the same servo with the
            # same length: a late Model Number reply (a stalled host or adapter, later than
            # the retry's settle time) is taken for the firmware. Settle, then read all again.
            self._io(lambda: settle(self._port, self.clock), "settle")
            infos = tuple(replace(i, firmware=firmware(k)) for k, i in enumerate(infos))
        versions = {i.id: f"{i.firmware // 100}.{i.firmware % 100}" for i in infos if i.firmware}
        if len(set(versions.values())) > 1 and not self.allow_mixed_firmware:
            raise MixedFirmware(versions, port=self._port_label())
        self._info = infos
        return self._info

    def configure(self) -> None:
        """EEPROM through the lock, then RAM: torque limit, goal = present, torque on."""
        self._configured = True
        for k in range(len(self._ids)):
            self._ensure_answers(k)
            self._write_item(k, "torque_enable", 0)
            eeprom = self._eeprom_plan(k)
            if eeprom:
                self._write_item(k, "lock", 0)
                for name, value in eeprom.items():
                    self._write_item(k, name, value)
                self._write_item(k, "lock", 1)
            limit = self._joints[k].torque_limit
            if limit is not None:
                self._write_item(k, "torque_limit", round(limit * 1000))
            present = self._read_item(k, "present_position")
            goal = int(np.clip(present, self._tick_lo[k], self._tick_hi[k]))
            self._write_raw(k, self._goal_address(k), self._goal_block(k, goal), "write goal")
        faults = [(self._ids[k], self._names[k], e) for k, e in enumerate(self.errors) if e]
        if faults:
            raise HardwareFault(faults, names=ERROR_BITS, remedy=_REMEDY)
        for k in range(len(self._ids)):
            self._write_item(k, "torque_enable", 1)

    def _ensure_answers(self, k: int) -> None:
        """Status Return Level 1, so that writes are acknowledged (reads always are)."""
        if self._read_item(k, "status_return_level") == 1:
            return
        item = self._models[k]["status_return_level"]
        self._send_only(p.write(self._ids[k], item.address, item.encode(1)), "write srl")
        if self._read_item(k, "status_return_level") != 1:
            raise BusError(
                f"ID {self._ids[k]} ({self._names[k]}): Status Return Level stays 0 after "
                "writing 1; check the servo's Lock register and firmware",
                [self._ids[k]],
            )

    def _eeprom_plan(self, k: int) -> dict[str, int]:
        """EEPROM items whose value must change (EEPROM wears: only those are written)."""
        wanted = {
            "operating_mode": int(OperatingMode.POSITION),
            "min_angle_limit": int(self._tick_lo[k]),
            "max_angle_limit": int(self._tick_hi[k]),
        }
        phase = self._read_item(k, "phase")
        bit = int(Phase.MULTI_TURN_FEEDBACK)
        wanted["phase"] = phase | bit if self.multi_turn_feedback else phase & ~bit
        if self.return_delay_zero:
            wanted["return_delay"] = 0
        limit = self._joints[k].torque_limit
        if limit is not None:
            wanted["max_torque"] = round(limit * 1000)
        return {name: v for name, v in wanted.items() if self._read_item(k, name) != v}

    def _goal_address(self, k: int) -> int:
        return self._models[k][GOAL_BLOCK[0]].address

    def _goal_block(self, k: int, goal: int) -> bytes:
        """The goal block of joint ``k``: acceleration and speed from its limits, time 0."""
        m = self._models[k]
        values = (int(self._accel_raw[k]), goal, 0, int(self._speed_raw[k]))
        return b"".join(m[name].encode(v) for name, v in zip(GOAL_BLOCK, values, strict=True))

    # ---------------------------------------------------------------- close
    def close(self, *, raise_errors: bool = True) -> None:
        """Torque off (or hold) every servo, each attempted; close an owned port."""
        if not self._open:
            return
        self._open = False
        errors: list[BaseException] = []
        touched, self._configured = self._configured, False
        self._closing = True
        try:
            hold: NDArray[np.int64] | None = None
            if self.on_close == "hold" and touched and not self._lost:
                try:
                    hold = self.units.ticks(self.read_state().position)
                except BusError as exc:
                    errors.append(exc)
            for k in range(len(self._ids) if touched else 0):
                if self._lost:
                    break
                try:
                    if self.on_close == "torque_off":
                        self._write_item(k, "torque_enable", 0)
                    elif hold is not None:
                        goal = int(np.clip(hold[k], self._tick_lo[k], self._tick_hi[k]))
                        block = self._goal_block(k, goal)
                        self._write_raw(k, self._goal_address(k), block, "write goal")
                except BusError as exc:
                    errors.append(exc)
        finally:
            failed = self._close_owned_port()
            if failed is not None:
                errors.append(failed)
        self.close_errors = tuple(errors)
        if errors and raise_errors:
            raise errors[0]

    # ---------------------------------------------------------------- streaming
    def write_positions(self, positions: ArrayLike) -> None:
        """Sync-write the goal blocks (rad, ``(J,)``, config order), no reply.

        Raises
        ------
        SetpointOutOfRange
            A value is NaN or outside the limits (nothing is sent).
        """
        q = np.asarray(positions, dtype=float)
        ticks = self._encode_goals(q.tolist()) if q.shape == self._shape else None
        if ticks is None:  # a goal outside its range (or the wrong shape): say which
            self._checked_goal(q)
            raise AssertionError("unreachable: the check above raises")  # pragma: no cover
        self._sync_write(ticks)

    def _sync_write(self, ticks: Sequence[int]) -> None:
        """The goal SYNC WRITE; no drain first: the next read drains before it asks."""
        if self._goal_write is None:  # the blocks' fixed bytes (acceleration, time, speed)
            blocks = {sid: self._goal_block(k, 0) for k, sid in enumerate(self._ids)}
            item = self._models[0]["goal_position"]
            self._goal_write = GoalWrite(item, self._goal_address(0), blocks)
        packet = self._goal_write.packet(ticks)
        if self._io(self._port.writePort, "sync write", packet) != len(packet):
            raise partial_write("sync write", self._ids)
        self._goal_ticks = ticks
        self.stats["writes"] += 1

    @property
    def last_goal_ticks(self) -> NDArray[np.int64] | None:
        """The goal ticks of the last SYNC WRITE ``(J,)``, or None before the first."""
        ticks = self._goal_ticks
        return None if ticks is None else np.array(ticks, dtype=np.int64)

    @last_goal_ticks.setter
    def last_goal_ticks(self, ticks: NDArray[np.int64] | None) -> None:
        self._goal_ticks = None if ticks is None else [int(t) for t in ticks]

    def read_state(self) -> JointState:
        """One SYNC READ of every joint; all or nothing.

        Raises
        ------
        BusTimeout, CorruptPacket, UnexpectedStatus, PortError
        """
        read = self._state_read
        self.stats["reads"] += 1
        op, port, ids = "sync read", self._port, self._ids
        try:
            data = self._io(request, op, port, read.packet, read.reply_length, op, ids)
            got = read.decode(data)
            if got is None:  # anything but the whole reply in order: the full decoder
                frames = self._io(collect, op, port, data, ids, read.length, op, self._names_of)
                got = read.of_frames(frames)
        except BusError:  # a lost port too (PortError)
            self.stats["read_failures"] += 1
            raise
        errors, values = got
        self.errors = list(errors)
        if "present_load" in values:
            self.last_load = self.units.load(values["present_load"])
        current = values.get("present_current")
        return cycle_state(
            self.clock.now(),
            self.units.radians_of(values["present_position"]),
            self.units.velocity_of(values["present_speed"]),
            self._no_current.copy() if current is None else self.units.current(current),
            tuple(errors),
        )

    # ---------------------------------------------------------------- calibration
    def actual_steps(self) -> NDArray[np.int64]:
        """Encoder steps per joint without the servos' homing offsets (0..4095), one read.

        STS reports ``present = actual − homing offset``; the offsets are read once.
        """
        if self._homing is None:
            self._homing = [self._read_item(k, "homing_offset") for k in range(len(self._ids))]
        item = self._models[0]["present_position"]
        packet = p.sync_read(item.address, item.size, self._ids)
        frames = self._transact(packet, self._ids, item.size, "sync read position")
        present = np.array([item.decode(f.params) for f in frames], dtype=np.int64)
        return np.asarray((present + np.array(self._homing)) % 4096, dtype=np.int64)

    def write_homing_offsets(self, steps: Sequence[int]) -> None:
        """Store each servo's homing offset (±2047 steps) in EEPROM, torque off, via Lock."""
        for k, value in enumerate(steps):
            self._write_item(k, "torque_enable", 0)
            self._write_item(k, "lock", 0)
            self._write_item(k, "homing_offset", int(value))
            self._write_item(k, "lock", 1)
        self._homing = [int(v) for v in steps]

    def hold(self) -> None:
        """Hold every joint where it is now."""
        state = self.read_state()
        ticks = np.clip(self.units.ticks(state.position), self._tick_lo, self._tick_hi)
        self._sync_write(ticks.tolist())
