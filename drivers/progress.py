"""A one-line progress bar for ``hermite stream``, shown only on a terminal.

Examples
--------
>>> import io
>>> bar = ProgressBar(2.0, stream=io.StringIO())   # not a TTY: silent
>>> bar.enabled
False
>>> bar.update(1.0, 0.01); bar.close()
>>> forced = ProgressBar(2.0, stream=io.StringIO(), enabled=True, width=10)
>>> forced.render(1.0, 0.0123)
'[#####-----]   1.0/2.0 s  worst err 0.0123 rad'
"""

from __future__ import annotations

import sys
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """Elapsed / duration and the worst tracking error so far.

    Parameters
    ----------
    duration : float
        Planned duration, s.
    stream : text stream, optional
        Default ``sys.stderr``.
    enabled : bool, optional
        Default: only when ``stream`` is a terminal.
    width : int
        Bar width in characters.
    every : int
        Redraw every this many updates (the streamer updates once per cycle).
    """

    def __init__(
        self,
        duration: float,
        *,
        stream: TextIO | None = None,
        enabled: bool | None = None,
        width: int = 30,
        every: int = 10,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty()) if callable(isatty) else False
        self.enabled = enabled
        self.duration = max(float(duration), 1e-9)
        self.width = int(width)
        self.every = max(int(every), 1)
        self._n = 0
        self._drawn = False
        self._last: tuple[float, float] | None = None  # the latest update, drawn or not
        self._shown: tuple[float, float] | None = None  # what the line shows now

    def render(self, elapsed: float, worst_error: float) -> str:
        """The bar text for ``elapsed`` seconds and ``worst_error`` rad."""
        frac = min(max(elapsed / self.duration, 0.0), 1.0)
        filled = round(frac * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        return f"[{bar}] {elapsed:5.1f}/{self.duration:.1f} s  worst err {worst_error:.4f} rad"

    def update(self, elapsed: float, worst_error: float) -> None:
        """Redraw (throttled) when enabled."""
        if not self.enabled:
            return
        self._last = (elapsed, worst_error)
        self._n += 1
        if self._n % self.every:
            return
        self._draw(elapsed, worst_error)

    def _draw(self, elapsed: float, worst_error: float) -> None:
        self.stream.write("\r" + self.render(elapsed, worst_error))
        self.stream.flush()
        self._drawn = True
        self._shown = (elapsed, worst_error)

    def close(self) -> None:
        """Draw the latest state (the finished one, even if throttled), then end the line."""
        if not self.enabled:
            return
        if self._last is not None and self._last != self._shown:
            self._draw(*self._last)
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
