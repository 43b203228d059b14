"""Closing a :class:`~drivers.dynamixel.bus.DynamixelBus`: make every servo safe, then restore.

Rules, in this order, the same for every family:

1. **Safe first.** Torque off (or, with ``on_close="hold"``, a goal at the measured
   position; a tripped or armed watchdog is cleared just before, since a tripped one
   refuses goals). Every servo gets one attempt; the ones that failed with a transient
   error (no status, a corrupt one, a CRC error status) are attempted again, round-robin,
   until all are safe, :data:`CLOSE_TIMEOUT` seconds have passed on the bus clock
   (:class:`~drivers.port.Deadline`), or :data:`CLOSE_PASSES` rounds were made.
2. **Watchdog restored only after**, and only on the servos made safe (a tripped one cleared
   first), retried the same way within its own :data:`CLOSE_TIMEOUT`: a servo whose
   torque is still on keeps its armed watchdog, which stops it when the host stays silent.
3. **Say what is left.** When servos could not be made safe, the first entry of
   ``close_errors`` is a :class:`~drivers.errors.BusError` naming exactly those servos
   (``.ids``) and saying that their torque is still on (or that they are not held).
4. The port (when the bus opened it) is closed last; a transport error there is a
   :class:`~drivers.errors.PortError`, never a traceback.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from drivers.dynamixel.protocol import StatusErrorCode
from drivers.errors import BusError, BusTimeout, CorruptPacket, PortError, StatusError
from drivers.port import Deadline

if TYPE_CHECKING:
    from drivers.dynamixel.bus import DynamixelBus

__all__ = ["CLOSE_PASSES", "CLOSE_TIMEOUT", "close_bus"]

#: Longest time close() keeps retrying servos that are not safe yet, s (bus clock).
CLOSE_TIMEOUT = 1.0
#: Most rounds over the servos that are not safe yet (bounds failures that cost no time).
CLOSE_PASSES = 8


def _transient(exc: BusError) -> bool:
    """Whether another attempt may succeed: a lost or garbled packet, not a refusal."""
    if isinstance(exc, StatusError):
        return exc.code == StatusErrorCode.CRC
    return isinstance(exc, (BusTimeout, CorruptPacket))


def close_bus(bus: DynamixelBus, *, raise_errors: bool) -> None:
    """Close ``bus`` by the module's rules (see :meth:`DynamixelBus.close`)."""
    if not bus._open:
        return
    bus._open = False
    errors: list[BaseException] = []
    interrupted: list[KeyboardInterrupt] = []
    touched, bus._configured = bus._configured, False
    # servos that failed the connect check were never written to: leave them alone
    unsafe = list(range(len(bus.ids))) if touched else []
    bus._closing = True
    try:
        deadline = Deadline(bus.clock, CLOSE_TIMEOUT)
        hold_goal = _hold_goal(bus, deadline, errors, interrupted) if unsafe else None
        unsafe = _make_safe(bus, unsafe, hold_goal, deadline, errors, interrupted)
        safe = [k for k in range(len(bus.ids)) if touched and k not in unsafe]
        _restore_watchdogs(bus, safe, errors, interrupted)
        bus._watchdog_armed = tuple(k in unsafe and a for k, a in enumerate(bus._watchdog_armed))
    finally:
        failed = bus._close_owned_port()
        if failed is not None:
            errors.append(PortError(bus._port_label(), f"closing it failed ({failed})"))
    bus.still_powered = tuple(bus.ids[k] for k in unsafe) if bus.on_close == "torque_off" else ()
    if unsafe:
        errors.insert(0, _unsafe_error(bus, unsafe))
    bus.close_errors = tuple(errors)
    if interrupted:
        raise interrupted[0]
    if errors and raise_errors:
        raise errors[0]


def _hold_goal(
    bus: DynamixelBus,
    deadline: Deadline,
    errors: list[BaseException],
    interrupted: list[KeyboardInterrupt],
) -> NDArray[np.int64] | None:
    """Ticks to hold at (the measured positions), or None when not holding or unreadable.

    Read again, like every close step, up to :data:`CLOSE_PASSES` times within ``deadline``:
    a run forced out mid-transaction leaves a reply on the line that spoils the first read.
    """
    if bus.on_close != "hold":
        return None
    last: BusError | None = None
    for attempt in range(CLOSE_PASSES):
        if bus._lost or (attempt and deadline.expired()):
            break
        try:
            return bus.units.ticks(bus.read_state().position)
        except BusError as exc:
            last = exc
        except KeyboardInterrupt as exc:  # Ctrl-C again: the servos come first
            interrupted.append(exc)
    if last is not None:
        errors.append(last)
    return None


def _make_safe(
    bus: DynamixelBus,
    pending: list[int],
    hold_goal: NDArray[np.int64] | None,
    deadline: Deadline,
    errors: list[BaseException],
    interrupted: list[KeyboardInterrupt],
) -> list[int]:
    """Torque off (or hold) the joints ``pending``, retried; return those still not safe."""
    if bus.on_close == "hold" and hold_goal is None:
        return pending  # nothing to hold at: they keep their last goal, and the error says so
    return _retry_each(
        bus, pending, lambda k: _safe_one(bus, k, hold_goal), deadline, errors, interrupted
    )


def _retry_each(
    bus: DynamixelBus,
    pending: list[int],
    attempt: Callable[[int], None],
    deadline: Deadline,
    errors: list[BaseException],
    interrupted: list[KeyboardInterrupt],
) -> list[int]:
    """``attempt`` each joint of ``pending``; the transient failures again, round-robin.

    Stops when all succeeded, the port is lost, ``deadline`` expired or :data:`CLOSE_PASSES`
    rounds were made; the last error of each joint that failed goes to ``errors``. Returns
    the joints that failed.
    """
    refused: list[int] = []  # refusals (not transient): another attempt would be refused too
    last: dict[int, BaseException] = {}
    for round_ in range(CLOSE_PASSES):
        if not pending or bus._lost or (round_ and deadline.expired()):
            break
        retry: list[int] = []
        for k in pending:
            if bus._lost:
                retry.append(k)
                continue
            try:
                attempt(k)
                last.pop(k, None)
            except BusError as exc:
                last[k] = exc
                (retry if _transient(exc) else refused).append(k)
            except KeyboardInterrupt as exc:  # raised once every servo is safe
                interrupted.append(exc)
                retry.append(k)
        pending = retry
    errors.extend(last.values())
    return sorted(pending + refused)


def _safe_one(bus: DynamixelBus, k: int, hold_goal: NDArray[np.int64] | None) -> None:
    """One attempt at making joint ``k`` safe: torque off, or watchdog cleared and goal held."""
    if hold_goal is None:
        bus._write_item(k, "torque_enable", 0)
        return
    if bus._watchdog_armed[k] or bus._watchdog_restore[k]:
        bus._write_item(k, "bus_watchdog", 0)  # a tripped watchdog refuses goals
    goal = int(np.clip(hold_goal[k], bus._tick_lo[k], bus._tick_hi[k]))
    bus._write_item(k, "goal_position", goal)


def _restore_watchdogs(
    bus: DynamixelBus,
    joints: list[int],
    errors: list[BaseException],
    interrupted: list[KeyboardInterrupt],
) -> None:
    """Give the safe servos their watchdog setting from before the session back.

    A tripped watchdog (one that was armed) is cleared first. Retried like making safe,
    within its own :data:`CLOSE_TIMEOUT`: a servo made safe is never left tripped for one
    lost packet.
    """

    def restore_one(k: int) -> None:
        restore = bus._watchdog_restore[k]
        if (bus._watchdog_armed[k] and bus.on_close == "torque_off") or restore:
            bus._write_item(k, "bus_watchdog", 0)  # a tripped one takes only 0
        if restore:
            bus._write_item(k, "bus_watchdog", restore)

    deadline = Deadline(bus.clock, CLOSE_TIMEOUT)
    _retry_each(bus, joints, restore_one, deadline, errors, interrupted)


def _unsafe_error(bus: DynamixelBus, unsafe: list[int]) -> BusError:
    """The error naming the servos that could not be made safe."""
    labels = ", ".join(f"ID {bus.ids[k]} ({bus.joint_names[k]})" for k in unsafe)
    why = "the port was lost" if bus._lost else f"they did not answer within {CLOSE_TIMEOUT:g} s"
    if bus.on_close == "torque_off":
        what = f"torque is still on for {labels}"
        todo = "switch their power off, or reconnect and run again to switch torque off"
        if bus.watchdog is not None and all(bus._watchdog_armed[k] for k in unsafe):
            todo = f"their Bus Watchdog ({bus.watchdog:g} s) stops them in place; " + todo
    else:
        what = f"could not hold {labels} (they keep their last goal)"
        todo = "check them before the next run"
    return BusError(f"close: {what}: {why}; {todo}", [bus.ids[k] for k in unsafe])
