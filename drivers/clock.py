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

from trajectory.errors import InvalidInput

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

    ``sleep_until`` sleeps for the whole remaining time in one call (``clock_nanosleep``
    on the monotonic clock on Linux with Python >= 3.11; the kernel's timer slack, 50 µs by
    default, bounds how late it wakes on an idle core) and sleeps again if it woke early.
    It never spins.

    Parameters
    ----------
    spin : float, optional
        Kept for compatibility and ignored (it once gave the seconds before a deadline
        during which the clock yielded in a loop); must be >= 0.
    """

    def __init__(self, spin: float = 0.0) -> None:
        if not spin >= 0.0:
            raise InvalidInput(f"spin must be >= 0 seconds, got {spin!r}", argument="spin")

    def now(self) -> float:
        """Return :func:`time.monotonic` in seconds."""
        return time.monotonic()

    def sleep_until(self, deadline: float) -> None:
        """Sleep until the monotonic time reaches ``deadline`` (seconds)."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return
            time.sleep(remaining)


class PacedClock:
    """A clock that follows ``inner`` (e.g. a simulator's virtual clock) at wall-time pace.

    ``now()`` is ``inner.now()``. ``sleep_until(deadline)`` first waits on the wall clock
    until as much real time has passed since the first ``sleep_until`` as ``deadline`` is
    past the inner clock's time then, and then lets the inner clock reach ``deadline``. A
    simulated chain on a virtual clock thus plays in real time (``hermite stream`` without
    a port) while everything it sees stays deterministic and driven by one clock.

    Because ``now()`` is virtual, it cannot tell how late a wake-up really was: the inner
    clock is exactly at the deadline after every ``sleep_until``. :meth:`wall_now` (and the
    clock :attr:`wall_timeline`) gives the wall time on the inner clock's timeline, so
    ``wall_now() - deadline`` right after ``sleep_until(deadline)`` is the real lateness.
    The :class:`~drivers.streamer.Streamer` times its cycles on it when it runs on a
    ``PacedClock``.

    Parameters
    ----------
    inner : Clock
        The clock to follow; must accept ``sleep_until``.
    wall : Clock, optional
        Wall clock used for pacing (default :class:`MonotonicClock`).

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
    >>> 0.0 <= paced.wall_now() - 5.001 < 0.5   # how late the wake-up really was, s
    True
    """

    def __init__(self, inner: Clock, wall: Clock | None = None) -> None:
        self.inner = inner
        self.wall = wall if wall is not None else MonotonicClock()
        self._anchor: tuple[float, float] | None = None  # (inner, wall) at the first sleep

    def now(self) -> float:
        """The inner clock's time, s."""
        return self.inner.now()

    def wall_now(self) -> float:
        """Wall time on the inner clock's timeline, s.

        The inner time at the first :meth:`sleep_until` plus the wall seconds since then
        (before that, the inner time). It runs ahead of :meth:`now` by how far the pacing
        is behind real time.
        """
        if self._anchor is None:
            return self.inner.now()
        inner0, wall0 = self._anchor
        return inner0 + (self.wall.now() - wall0)

    @property
    def wall_timeline(self) -> Clock:
        """A :class:`Clock` whose ``now()`` is :meth:`wall_now` (it sleeps as this clock)."""
        return _WallTimeline(self)

    def sleep_until(self, deadline: float) -> None:
        """Wait (wall time) until ``deadline`` is due, then advance the inner clock to it."""
        if self._anchor is None:
            self._anchor = (self.inner.now(), self.wall.now())
        inner0, wall0 = self._anchor
        self.wall.sleep_until(wall0 + (deadline - inner0))
        self.inner.sleep_until(deadline)


class _WallTimeline:
    """The wall-time view of a :class:`PacedClock` (see :attr:`PacedClock.wall_timeline`)."""

    def __init__(self, paced: PacedClock) -> None:
        self._paced = paced

    def now(self) -> float:
        return self._paced.wall_now()

    def sleep_until(self, deadline: float) -> None:
        self._paced.sleep_until(deadline)
