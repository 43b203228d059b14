"""Several simulated chains, one per bus of a ``[[buses]]`` config, side by side in time.

Each bus is its own :class:`~sim.SimulatedChain` on its own :class:`~sim.VirtualClock`
(its own USB adapter: the chains' wire times overlap, they do not add up).
:class:`ParallelClock` is the one clock the streamer sees: ``now()`` is the latest of the
chains' clocks (a cycle that talked to four buses at once took as long as the slowest),
and ``sleep_until`` moves every chain's clock up to the deadline.

Examples
--------
>>> from sim.clock import VirtualClock
>>> a, b = VirtualClock(), VirtualClock()
>>> clock = ParallelClock([a, b])
>>> _ = b.advance(0.004)           # bus b's transaction took 4 ms, bus a's none
>>> clock.now()
0.004
>>> clock.sleep_until(0.01)
>>> a.now(), b.now()
(0.01, 0.01)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from sim.errors import SimConfigError

if TYPE_CHECKING:
    from sim.arm import SimulatedArm
    from sim.clock import VirtualClock
    from sim.faults import Faults
    from trajectory.config import RobotConfig

__all__ = ["ParallelClock", "bus_arms", "faults_by_bus"]


class ParallelClock:
    """One clock over several virtual clocks running side by side.

    Parameters
    ----------
    clocks : sequence of VirtualClock
        The chains' clocks.
    """

    def __init__(self, clocks: Sequence[VirtualClock]) -> None:
        if not clocks:
            raise SimConfigError("ParallelClock needs at least one clock")
        self.clocks = tuple(clocks)

    def now(self) -> float:
        """The latest of the clocks, s."""
        return max(c.now() for c in self.clocks)

    def sleep_until(self, deadline: float) -> None:
        """Move every clock up to ``deadline`` (s); earlier deadlines are no-ops per clock."""
        for c in self.clocks:
            c.sleep_until(deadline)

    def advance(self, dt: float) -> float:
        """Move every clock to ``now() + dt`` (s) and return that time."""
        if not (dt >= 0.0 and math.isfinite(dt)):
            raise SimConfigError(f"advance(dt) needs a finite dt >= 0 seconds, got {dt!r}")
        t = self.now() + dt
        self.sleep_until(t)
        return t

    def __repr__(self) -> str:
        return f"ParallelClock(now={self.now()!r}, buses={len(self.clocks)})"


def faults_by_bus(
    config: RobotConfig, faults: Faults | str | Mapping[str, Faults | str] | None
) -> dict[str, Faults]:
    """The faults each bus's chain gets, by bus name (``""`` for a single-bus robot).

    ``faults`` is one spec for the whole robot (its ``BUS:`` items go to that bus only, the
    others to every bus: :meth:`sim.faults.Faults.for_bus`) or a mapping from bus name to
    spec.

    Raises
    ------
    SimConfigError
        A bus name the config does not have (or any, on a single-bus robot), or a spec in
        the mapping addressed to another bus than its key.
    """
    from sim.faults import Faults

    def parsed(spec: Faults | str | None) -> Faults:
        return Faults.parse(spec) if isinstance(spec, str) else (spec or Faults())

    names = config.bus_names
    where = f" ({config.source})" if config.source else ""
    if not names:
        if isinstance(faults, Mapping):
            raise SimConfigError("faults by bus name need a config with [[buses]]")
        one = parsed(faults)
        if one.buses:
            raise SimConfigError(
                f"faults {str(one)!r} name bus {one.buses[0]!r}, but the robot{where} has no "
                "[[buses]]: drop the 'BUS:' prefix"
            )
        return {"": one}
    if isinstance(faults, Mapping):
        unknown = sorted(set(faults) - set(names))
        if unknown:
            raise SimConfigError(f"faults name unknown buses {unknown}; buses: {names}")
        out = {}
        for name in names:
            spec = parsed(faults.get(name))
            stray = [b for b in spec.buses if b != name]
            if stray:
                raise SimConfigError(
                    f"the faults of bus {name!r} ({str(spec)!r}) are addressed to bus {stray[0]!r}"
                )
            out[name] = spec.for_bus(name)
        return out
    whole = parsed(faults)
    unknown = [b for b in whole.buses if b not in names]
    if unknown:
        raise SimConfigError(
            f"faults {str(whole)!r} name bus {unknown[0]!r}, which the robot{where} does not "
            f"have; its buses: {', '.join(names)}"
        )
    return {name: whole.for_bus(name) for name in names}


def bus_arms(
    config: RobotConfig,
    *,
    faults: Faults | str | Mapping[str, Faults | str] | None,
    seed: int,
    initial_positions: Sequence[float] | None,
    latency_ms: float,
) -> dict[str, SimulatedArm]:
    """One single-bus :class:`~sim.arm.SimulatedArm` per ``[[buses]]`` entry, each on its
    own clock, with its faults (:func:`faults_by_bus`); ``initial_positions`` are in the
    whole robot's joint order."""
    from sim.arm import SimulatedArm

    names = config.joint_names
    each = faults_by_bus(config, faults)
    arms: dict[str, SimulatedArm] = {}
    for k, bus_name in enumerate(config.bus_names):
        sub = config.for_bus(bus_name)
        q0 = None
        if initial_positions is not None:
            q0 = [float(initial_positions[names.index(n)]) for n in sub.joint_names]
        arms[bus_name] = SimulatedArm(
            sub, faults=each[bus_name], seed=seed + k, initial_positions=q0, latency_ms=latency_ms
        )
    return arms
