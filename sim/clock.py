"""A virtual clock: simulated time that advances only when asked to, instantly.

It satisfies the :class:`drivers.clock.Clock` protocol structurally, so the streamer, the
bus timeouts and the simulated chain can all share one, and a test that "waits" a minute
finishes in microseconds.

Examples
--------
>>> clock = VirtualClock()
>>> clock.now()
0.0
>>> clock.sleep_until(1.5)   # returns at once, time jumps
>>> clock.now()
1.5
>>> clock.sleep_until(1.0)   # a past deadline changes nothing
>>> clock.advance(0.25)
1.75
"""

from __future__ import annotations

import math

from sim.errors import SimConfigError

__all__ = ["VirtualClock"]


class VirtualClock:
    """Simulated time in seconds that only moves forward, and only when told to.

    Parameters
    ----------
    start : float, optional
        Initial time in seconds (default 0.0).
    """

    __slots__ = ("_now",)

    def __init__(self, start: float = 0.0) -> None:
        if not math.isfinite(start):
            raise SimConfigError(
                f"VirtualClock start must be a finite time in seconds, got {start!r}"
            )
        self._now = float(start)

    def now(self) -> float:
        """Return the current virtual time in seconds."""
        return self._now

    def sleep_until(self, deadline: float) -> None:
        """Advance to ``deadline`` (seconds) at once; a deadline in the past is a no-op."""
        if deadline > self._now:
            if not math.isfinite(deadline):
                raise SimConfigError(f"sleep_until deadline must be finite, got {deadline!r}")
            self._now = float(deadline)

    def advance(self, dt: float) -> float:
        """Advance by ``dt >= 0`` seconds and return the new time."""
        if not (dt >= 0.0 and math.isfinite(dt)):
            raise SimConfigError(f"advance(dt) needs a finite dt >= 0 seconds, got {dt!r}")
        self._now += float(dt)
        return self._now

    def __repr__(self) -> str:
        return f"VirtualClock(now={self._now!r})"
