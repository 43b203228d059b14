"""Clocks: the one source of time for the streamer, the bus timeouts and the simulator.

Every component that needs time takes a clock object instead of calling :mod:`time`
directly. Production code uses :class:`MonotonicClock`; tests use the simulator's
virtual clock (``sim.VirtualClock``), which satisfies the same :class:`Clock` protocol
structurally, so tests never sleep.

Examples
--------
>>> clock = MonotonicClock()
>>> t0 = clock.now()
>>> clock.sleep_until(t0)  # a deadline in the past returns at once
>>> clock.now() >= t0
True
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "MonotonicClock", "PacedClock"]


@runtime_checkable
class Clock(Protocol):
    """What every time consumer needs: the current time and a way to wait for a deadline.

    Times are in seconds on an arbitrary but fixed origin; only differences matter.
    """

    def now(self) -> float:
        """Return the current time in seconds."""
        ...

    def sleep_until(self, deadline: float) -> None:
        """Block until ``now() >= deadline`` (return at once if it already is)."""
        ...


class MonotonicClock:
    """Wall-time clock on :func:`time.monotonic` (immune to NTP steps).

    ``sleep_until`` sleeps for the bulk of the wait and spins only for the last
    ``spin`` seconds, which keeps deadline error around tens of microseconds without
    burning a core.

    Parameters
    ----------
    spin : float, optional
        Seconds before a deadline during which it yields instead of sleeping
        (default 200 µs).
    """

    def __init__(self, spin: float = 200e-6) -> None:
        if not spin >= 0.0:
            raise ValueError(f"spin must be >= 0 seconds, got {spin!r}")
        self._spin = float(spin)

    def now(self) -> float:
        """Return :func:`time.monotonic` in seconds."""
        return time.monotonic()

    def sleep_until(self, deadline: float) -> None:
        """Sleep until the monotonic time reaches ``deadline`` (seconds)."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return
            if remaining > self._spin:
                time.sleep(remaining - self._spin)
            else:
                time.sleep(0)


class PacedClock:
    """A clock that follows ``inner`` (e.g. a simulator's virtual clock) at wall-time pace.

    ``now()`` is ``inner.now()``. ``sleep_until(deadline)`` first waits on the wall clock
    until as much real time has passed since construction as ``deadline`` is past the
    inner clock's start, then lets the inner clock reach ``deadline``. A simulated chain
    on a virtual clock thus plays in real time (``hermite stream`` without a port) while
    everything stays deterministic and driven by one clock.

    Parameters
    ----------
    inner : Clock
        The clock to follow; must accept ``sleep_until``.
    wall : MonotonicClock, optional
        Wall clock used for pacing.

    Examples
    --------
    >>> class Virtual:
    ...     t = 5.0
    ...     def now(self): return self.t
    ...     def sleep_until(self, d): self.t = max(self.t, d)
    >>> paced = PacedClock(Virtual())
    >>> paced.sleep_until(5.001)
    >>> round(paced.now(), 3)
    5.001
    """

    def __init__(self, inner: Clock, wall: Clock | None = None) -> None:
        self.inner = inner
        self.wall = wall if wall is not None else MonotonicClock()
        self._inner0 = inner.now()
        self._wall0 = self.wall.now()

    def now(self) -> float:
        """The inner clock's time, s."""
        return self.inner.now()

    def sleep_until(self, deadline: float) -> None:
        """Wait (wall time) until ``deadline`` is due, then advance the inner clock to it."""
        self.wall.sleep_until(self._wall0 + (deadline - self._inner0))
        self.inner.sleep_until(deadline)
