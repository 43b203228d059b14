"""An exact multiset of float samples in memory bounded by its distinct values.

:class:`Samples` takes one float at a time (a streamer cycle's period or lateness, a run
log's cycle step) and answers the order statistics a summary prints: ``percentile`` (the
same value as :func:`numpy.percentile`'s default ``linear`` method over every sample, bit
for bit), ``median`` (as :func:`numpy.median`), ``max``.

Rules
-----
- Exact: the samples are kept as sorted distinct values with their counts, never rounded
  or binned; the quantiles are numpy's formulas applied to the two order statistics they
  interpolate (a test holds them equal to numpy's on arbitrary data).
- Memory: ``16`` bytes per distinct value plus a buffer of :data:`BUFFER` values,
  whatever the number of samples, while there are at most :data:`MAX_DISTINCT` distinct
  values (a run on a virtual clock has a handful); past that the samples are kept as they
  come, 8 bytes each (a wall clock's nanosecond jitter makes most values distinct), and
  the merge work per sample stays O(1) so that a real-time loop never waits on it.
- No NaN: a NaN sample is refused (:class:`ValueError`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["BUFFER", "MAX_DISTINCT", "Samples"]

FloatArray = NDArray[np.float64]

#: Samples gathered before they are merged into the distinct values.
BUFFER = 4096
#: Distinct values kept as (value, count) pairs; past this the samples are kept raw.
MAX_DISTINCT = 8192


class Samples:
    """A growing multiset of floats with exact quantiles (see the module rules).

    Examples
    --------
    >>> s = Samples()
    >>> for x in [0.005, 0.005, 0.004, 0.006, 0.005]:
    ...     s.append(x)
    >>> s.size, s.median(), s.max()
    (5, 0.005, 0.006)
    """

    __slots__ = ("_buffer", "_counts", "_fill", "_raw", "_values")

    def __init__(self) -> None:
        self._values: FloatArray = np.zeros(0)
        self._counts: NDArray[np.int64] = np.zeros(0, dtype=np.int64)
        self._buffer: FloatArray = np.empty(BUFFER)
        self._fill = 0
        self._raw: list[FloatArray] | None = None  # full buffers, once too many are distinct

    def append(self, value: float) -> None:
        """Add one sample."""
        if math.isnan(value):
            raise ValueError("Samples.append: NaN is not a sample")
        self._buffer[self._fill] = value
        self._fill += 1
        if self._fill == BUFFER:
            self._spill()

    def _spill(self) -> None:
        block, self._fill = self._buffer[: self._fill].copy(), 0
        if self._raw is not None:
            self._raw.append(block)
            return
        values, counts = _merge(self._values, self._counts, block)
        if values.size > MAX_DISTINCT:
            self._raw = [block]  # keep the merged values; later buffers as they come
            return
        self._values, self._counts = values, counts

    def _sorted(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """Every sample as sorted distinct values and counts (the buffers merged in)."""
        pending = [*(self._raw or []), self._buffer[: self._fill]]
        return _merge(self._values, self._counts, np.concatenate(pending))

    @property
    def size(self) -> int:
        """Number of samples."""
        raw = sum(b.size for b in self._raw or [])
        return int(self._counts.sum()) + raw + self._fill

    def __len__(self) -> int:
        return self.size

    def __array__(self, dtype: None = None, copy: bool | None = None) -> FloatArray:
        """Every sample, sorted (``n`` floats: for inspection, not for long runs)."""
        values, counts = self._sorted()
        out: FloatArray = np.repeat(values, counts)
        return out

    def mapped(self, func: Callable[[FloatArray], FloatArray]) -> Samples:
        """The samples with the elementwise ``func`` applied (e.g. ``abs(x - nominal)``)."""
        values, counts = self._sorted()
        out = Samples()
        mapped = np.asarray(func(values), dtype=np.float64)
        order = np.argsort(mapped, kind="stable")
        mapped, counts = mapped[order], counts[order]
        if mapped.size:
            starts = np.flatnonzero(np.r_[True, mapped[1:] != mapped[:-1]])
            out._values, out._counts = mapped[starts], np.add.reduceat(counts, starts)
        return out

    def max(self, *args: object, **kwargs: object) -> float:
        """The largest sample (ValueError when there is none).

        ``numpy.max(samples)`` calls this; with numpy's arguments (``axis``, ``out``, ...)
        it is ``numpy.max`` of the sorted samples.
        """
        if args or any(v is not None and v is not False for v in kwargs.values()):
            return np.max(np.asarray(self), *args, **kwargs)  # type: ignore[call-overload]
        values, _ = self._sorted()
        if not values.size:
            raise ValueError("Samples.max: no samples")
        return float(values[-1])

    def percentile(self, q: float) -> float:
        """``numpy.percentile(samples, q)`` (``linear``), exactly; ValueError when empty."""
        values, counts = self._sorted()
        n = int(counts.sum())
        if n == 0:
            raise ValueError("Samples.percentile: no samples")
        quantile = np.true_divide(q, 100)
        virtual = (n - 1) * quantile  # numpy's virtual index of the ``linear`` method
        below = float(np.floor(virtual))
        if virtual >= n - 1:
            lo = hi = n - 1
            below = -1.0
        elif virtual < 0:
            lo = hi = 0
        else:
            lo, hi = int(below), int(below) + 1
        gamma = np.float64(virtual - below)
        ends = np.cumsum(counts)
        a, b = values[np.searchsorted(ends, [lo, hi], side="right")]
        return float(_lerp(a, b, gamma))

    def median(self) -> float:
        """``numpy.median(samples)``, exactly; ValueError when empty."""
        values, counts = self._sorted()
        n = int(counts.sum())
        if n == 0:
            raise ValueError("Samples.median: no samples")
        ends = np.cumsum(counts)
        half = n // 2
        ranks = [half - 1, half] if n % 2 == 0 else [half]
        middle = values[np.searchsorted(ends, ranks, side="right")]
        return float(np.mean(middle))


def _lerp(a: np.float64, b: np.float64, t: np.float64) -> np.float64:
    """numpy's interpolation between two order statistics (``numpy.lib``'s ``_lerp``)."""
    diff = b - a
    out: np.float64 = b - diff * (1 - t) if t >= 0.5 else a + diff * t
    return out


def _merge(
    values: FloatArray, counts: NDArray[np.int64], block: FloatArray
) -> tuple[FloatArray, NDArray[np.int64]]:
    """The sorted distinct ``values`` with ``counts`` and the samples of ``block`` merged."""
    if not block.size:
        return values, counts
    new, new_counts = np.unique(block, return_counts=True)
    both = np.concatenate([values, new])
    weight = np.concatenate([counts, new_counts.astype(np.int64)])
    order = np.argsort(both, kind="stable")
    both, weight = both[order], weight[order]
    starts = np.flatnonzero(np.r_[True, both[1:] != both[:-1]])
    return both[starts], np.add.reduceat(weight, starts)
