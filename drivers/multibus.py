"""Several buses as one :class:`~drivers.bus.ServoBus`: a robot on several USB adapters.

:class:`MultiBus` joins the buses of a ``[[buses]]`` config (ALOHA: four arms, four
adapters) so that the streamer sees one bus: one timeline, one log, one controlled stop.
Rules:

- **Config order.** Joint arrays (goals, read-backs, hardware errors, holding flags) are in
  the config's joint order; each bus gets the slice of its own joints.
- **Concurrently, in one thread where the buses allow it.** Every write and every read goes
  to all buses at once; a cycle costs the slowest bus, not the sum. Buses that are an
  :class:`OverlappedBus` (their write does not wait, their read splits into
  ``read_begin``/``read_end``, as :class:`~drivers.dynamixel.DynamixelBus`) are driven from
  the calling thread: every bus's goals are written, every bus's read is sent, then the
  replies are collected one after the other; meanwhile the adapters and the OS receive
  them in parallel, and no thread handoff costs the cycle. Other buses get one worker
  thread each (a bus is used by one thread at a time: the SDK is not thread-safe).
  Connecting, pinging, torque and closing always use the worker threads.
- **All or nothing, like one bus.** A read returns a complete :class:`JointState` or raises;
  its time is the latest of the buses' read times.
- **One stop for all arms.** A bus whose port is lost while the others still work raises a
  plain :class:`~drivers.errors.BusError` naming the bus (not ``PortError``, which would
  end the run at once without braking): the streamer counts failed cycles and, after its
  failure window, brakes *every* arm within the acceleration limits, the working buses
  still receiving the braking goals. Only when every bus lost its port is ``PortError``
  raised. A tripped Bus Watchdog (the host stalled, so every arm stopped already) is
  raised as it is. A hardware error on any servo reaches the streamer in the joined
  state, which stops every arm the same way.
- **Opened and closed concurrently**, each bus in its own thread, so that no arm sits idle
  with its watchdog armed while the others configure; leaving makes every bus safe even
  when another one failed.

Examples
--------
>>> import numpy as np
>>> from trajectory import JointLimits
>>> from drivers.bus import JointState
>>> class Arm:  # a tiny perfect bus
...     def __init__(self, names):
...         self.joint_names, self.q = names, np.zeros(len(names))
...     def write_positions(self, q): self.q = np.asarray(q, dtype=float)
...     def read_state(self):
...         n = len(self.q)
...         return JointState(0.0, self.q.copy(), np.zeros(n), np.zeros(n), (0,) * n)
>>> limits = JointLimits([[-1, 1]] * 3, 1.0, 1.0, joint_names=("a", "b", "c"))
>>> bus = MultiBus({"left": Arm(("a", "c")), "right": Arm(("b",))}, limits)
>>> bus.write_positions([0.1, 0.2, 0.3])
>>> bus.read_state().position.tolist(), bus.buses["left"].q.tolist()
([0.1, 0.2, 0.3], [0.1, 0.3])
>>> bus.close()
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.bus import JointState, ServoBus, ServoInfo
from drivers.errors import BusError, PortError, WatchdogTripped
from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    from trajectory import JointLimits
    from trajectory.config import RobotConfig

__all__ = ["MultiBus", "OverlappedBus", "open_buses"]

_T = TypeVar("_T")


@runtime_checkable
class OverlappedBus(Protocol):
    """A bus whose ``write_positions`` returns without waiting for the wire, and whose
    ``read_state`` is ``read_begin()`` (send, no wait) then ``read_end()`` (collect)."""

    def write_positions(self, positions: ArrayLike) -> None:
        """Send goal positions (rad); returns once they are handed to the port."""

    def read_begin(self) -> None:
        """Send the state read; the reply's timeout starts now."""

    def read_end(self) -> JointState:
        """Collect the read sent by :meth:`read_begin`."""


class MultiBus:
    """Several :class:`~drivers.bus.ServoBus` objects driven as one, concurrently.

    Parameters
    ----------
    buses : mapping of str to ServoBus
        The buses by name (``[[buses]]`` order); their joint names together must be the
        joints of ``limits``, each once.
    limits : trajectory.JointLimits
        The robot's limits, joint names in config order.
    concurrent : bool
        One worker thread per bus (default). ``False`` runs the buses one after the other
        in the calling thread (for debugging; the cycle then costs the sum of the buses).

    Raises
    ------
    trajectory.errors.InvalidInput
        When the buses' joints do not match the limits' joints.
    """

    def __init__(
        self, buses: Mapping[str, ServoBus], limits: JointLimits, *, concurrent: bool = True
    ) -> None:
        if not buses:
            raise InvalidInput("MultiBus needs at least one bus", argument="buses")
        names = tuple(limits.joint_names or ())
        self.buses: dict[str, ServoBus] = dict(buses)
        self._limits = limits
        self._names = names
        self._index: dict[str, NDArray[np.intp]] = {}
        seen: list[str] = []
        for bus_name, bus in self.buses.items():
            idx = []
            for joint in bus.joint_names:
                if joint not in names or joint in seen:
                    raise InvalidInput(
                        f"bus {bus_name!r}: joint {joint!r} is not one of the robot's joints "
                        f"{names} or is on two buses",
                        argument="buses",
                    )
                seen.append(joint)
                idx.append(names.index(joint))
            self._index[bus_name] = np.asarray(idx, dtype=np.intp)
        if len(seen) != len(names):
            missing = [n for n in names if n not in seen]
            raise InvalidInput(f"joints {missing} are on no bus", argument="buses")
        self.concurrent = concurrent
        #: Whether the cycle's writes and reads run in the calling thread (every bus is
        #: an :class:`OverlappedBus`) instead of one worker thread per bus.
        self.overlapped = concurrent and all(
            isinstance(b, OverlappedBus) for b in self.buses.values()
        )
        self._pools: dict[str, ThreadPoolExecutor] = {}
        #: Buses whose port was lost or whose watchdog tripped, with the error.
        self.failed: dict[str, BusError] = {}
        self.close_errors: tuple[BaseException, ...] = ()
        self._open = False

    # ---------------------------------------------------------------- properties
    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in config order."""
        return self._names

    @property
    def limits(self) -> JointLimits:
        """The robot's joint limits."""
        return self._limits

    @property
    def read_method(self) -> str:
        """The buses' read method: one name when they agree, else ``"name: method"`` each."""
        methods = {name: str(getattr(bus, "read_method", "?")) for name, bus in self.buses.items()}
        if len(set(methods.values())) == 1:
            return next(iter(methods.values()))
        return ", ".join(f"{name}: {method}" for name, method in methods.items())

    @property
    def on_close(self) -> str:
        """What closing leaves the servos in (``"torque_off"`` or ``"hold"``), every bus alike."""
        return str(getattr(next(iter(self.buses.values())), "on_close", "torque_off"))

    @on_close.setter
    def on_close(self, value: str) -> None:
        for bus in self.buses.values():
            bus.on_close = value  # type: ignore[attr-defined]

    def joints_of(self, bus_name: str) -> NDArray[np.intp]:
        """Indices (config order) of the joints on bus ``bus_name``."""
        return self._index[bus_name].copy()

    # ---------------------------------------------------------------- threads
    def _pool(self, name: str) -> ThreadPoolExecutor:
        pool = self._pools.get(name)
        if pool is None:
            pool = self._pools[name] = ThreadPoolExecutor(1, thread_name_prefix=f"bus-{name}")
        return pool

    def _each(
        self,
        fn: Callable[[str, ServoBus], _T],
        *,
        only: list[str] | None = None,
        inline: bool = False,
    ) -> dict[str, _T | BaseException]:
        """Run ``fn(name, bus)`` on every bus (concurrently; one after the other in this
        thread when ``inline`` or not ``concurrent``); results or the errors raised."""
        out: dict[str, _T | BaseException] = {}
        chosen = {n: b for n, b in self.buses.items() if only is None or n in only}
        if inline or not self.concurrent:
            for name, bus in chosen.items():
                try:
                    out[name] = fn(name, bus)
                except Exception as exc:  # collected, re-raised by _raise
                    out[name] = exc
            return out
        futures: dict[str, Future[_T]] = {
            name: self._pool(name).submit(fn, name, bus) for name, bus in chosen.items()
        }
        for name, future in futures.items():
            error = future.exception()
            out[name] = error if error is not None else future.result()
        return out

    def _raise(self, results: Mapping[str, object], op: str) -> None:
        """Raise the errors of one operation on every bus, as one bus would (see module)."""
        errors = {n: r for n, r in results.items() if isinstance(r, BaseException)}
        if not errors:
            return
        for name, exc in errors.items():
            if isinstance(exc, PortError):
                self.failed[name] = exc
        lost = [e for e in errors.values() if isinstance(e, PortError)]
        if lost and len(self.failed) == len(self.buses):
            raise lost[0]
        first_other = [
            e
            for e in errors.values()
            if isinstance(e, WatchdogTripped) or not isinstance(e, BusError)
        ]
        if first_other:
            raise first_other[0]
        name, first = next(iter(errors.items()))
        ids = tuple(getattr(first, "ids", ()) or ())
        raise BusError(f"{op} on bus {name!r}: {first}", ids) from first

    # ---------------------------------------------------------------- context
    def __enter__(self) -> MultiBus:
        results = self._each(lambda _n, bus: bus.__enter__())
        errors = [r for r in results.values() if isinstance(r, BaseException)]
        if errors:
            opened = [n for n, r in results.items() if not isinstance(r, BaseException)]
            self._leave(opened)
            raise errors[0]
        self._open = True
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        """Leave every bus (each makes its servos safe), then stop the worker threads."""
        if self._open:
            self._open = False
            self._leave(list(self.buses))
        for pool in self._pools.values():
            pool.shutdown(wait=True)
        self._pools.clear()

    def _leave(self, names: list[str]) -> None:
        """``__exit__`` of the named buses, each in its thread; their errors are kept."""
        results = self._each(lambda _n, bus: bus.__exit__(None, None, None), only=names)
        errors: list[BaseException] = [r for r in results.values() if isinstance(r, BaseException)]
        for name in names:
            errors.extend(getattr(self.buses[name], "close_errors", ()) or ())
        self.close_errors = tuple(errors)

    # ---------------------------------------------------------------- ServoBus
    def ping(self) -> tuple[ServoInfo, ...]:
        """Ping every bus; the servos found, bus by bus."""
        results = self._each(lambda _n, bus: bus.ping())
        self._raise(results, "ping")
        return tuple(info for r in results.values() for info in r)  # type: ignore[union-attr]

    def set_torque(self, enable: bool, joints: ArrayLike | None = None) -> None:
        """Torque on/off for all joints or the given joint indices (config order)."""
        n = len(self._names)
        wanted = range(n) if joints is None else [int(k) for k in np.atleast_1d(joints)]
        bad = [k for k in wanted if not 0 <= k < n]
        if bad:
            raise InvalidInput(
                f"set_torque: joint index {bad[0]} is not one of 0..{n - 1}", argument="joints"
            )
        chosen = set(wanted)

        def one(name: str, bus: ServoBus) -> None:
            local = [i for i, k in enumerate(self._index[name]) if int(k) in chosen]
            if local:
                bus.set_torque(enable, local)

        self._raise(self._each(one), "set torque")

    def write_positions(self, positions: ArrayLike) -> None:
        """Goal positions (rad, ``(J,)``, config order) to every bus at once."""
        q = np.asarray(positions, dtype=float)
        if q.shape != (len(self._names),):
            from drivers.errors import SetpointOutOfRange

            raise SetpointOutOfRange(
                f"positions must have shape ({len(self._names)},), got {q.shape}"
            )
        results = self._each(
            lambda name, bus: bus.write_positions(q[self._index[name]]), inline=self.overlapped
        )
        self._raise(results, "write")

    def read_state(self) -> JointState:
        """Every bus's state at once, joined in config order (all-or-nothing)."""
        if self.overlapped:
            results = self._overlapped_read()
        else:
            results = self._each(lambda _n, bus: bus.read_state())
        self._raise(results, "read")
        states: dict[str, JointState] = results  # type: ignore[assignment]
        return join_states(states, self._index, len(self._names))

    def _overlapped_read(self) -> dict[str, JointState | BaseException]:
        """Send every bus's read, then collect each (see module: the OS waits in parallel)."""
        sent = self._each(lambda _n, bus: bus.read_begin(), inline=True)  # type: ignore[attr-defined]
        ok = [n for n, r in sent.items() if not isinstance(r, BaseException)]
        got = self._each(lambda _n, bus: bus.read_end(), only=ok, inline=True)  # type: ignore[attr-defined]
        return {n: got[n] if n in got else sent[n] for n in sent}

    def hold(self) -> None:
        """Every joint holds where it is."""
        self._raise(self._each(lambda _n, bus: bus.hold()), "hold")


def join_states(
    states: Mapping[str, JointState], index: Mapping[str, NDArray[np.intp]], n: int
) -> JointState:
    """One :class:`JointState` of ``n`` joints from per-bus states placed at ``index``."""
    position, velocity, current = np.zeros(n), np.zeros(n), np.full(n, np.nan)
    hardware = [0] * n
    holding = [False] * n
    for name, state in states.items():
        idx = index[name]
        position[idx] = state.position
        velocity[idx] = state.velocity
        current[idx] = state.current
        joints = idx.tolist()
        if state.hardware_error:  # empty: no error reported; otherwise one per joint
            for k, error in zip(joints, state.hardware_error, strict=True):
                hardware[k] = error
        if state.holding:
            for k, held in zip(joints, state.holding, strict=True):
                holding[k] = bool(held)
    return JointState(
        time=max(s.time for s in states.values()),
        position=position,
        velocity=velocity,
        current=current,
        hardware_error=tuple(hardware),
        holding=tuple(holding),
    )


def open_buses(
    config: RobotConfig,
    make_bus: Callable[[RobotConfig], ServoBus] | None = None,
    *,
    concurrent: bool = True,
) -> ServoBus:
    """The :class:`MultiBus` of a ``[[buses]]`` config (each bus built by ``make_bus`` from
    :meth:`~trajectory.config.RobotConfig.for_bus`; default the bus of that bus's ``family``
    (:func:`drivers.family.make_bus`) on its port), or, for a single-bus
    config, ``make_bus(config)`` itself. Not opened: use it as a context manager."""
    if make_bus is None:
        make_bus = _dynamixel_bus
    if not config.buses:
        return make_bus(config)
    buses = {name: make_bus(config.for_bus(name)) for name in config.bus_names}
    return MultiBus(buses, config.limits, concurrent=concurrent)


def _dynamixel_bus(config: RobotConfig) -> ServoBus:
    from drivers.family import make_bus

    return make_bus(config)  # the bus of its [bus] family
