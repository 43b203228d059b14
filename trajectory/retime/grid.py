"""The path-mode grid: where along the path the speed profile has its nodes.

Rules: the grid contains every knot of the path exactly (no grid interval straddles a knot,
where the path's ``q''`` may jump), every segment gets at least one interval, and the number
of points is the caller's or follows the waypoints (:func:`default_gridpoints`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from trajectory.retime import tuning

__all__ = ["PathGrid", "default_gridpoints", "make_grid"]

FloatArray = NDArray[np.float64]


def default_gridpoints(n_segments: int, *, jerk: bool = False) -> int:
    """Points of the automatic grid for a path of ``n_segments`` segments.

    ``max(tuning.GRID_MIN_POINTS, tuning.GRID_PER_SEGMENT × n_segments + 1)``: the duration
    converges as ``1/N``, and the error of a segment shrinks with its own points, so the count
    follows the waypoints. With ``jerk`` (an IPOPT NLP on the grid, whose cost grows faster)
    the ``tuning.JERK_GRID_*`` counts instead.
    """
    if jerk:
        return max(tuning.JERK_GRID_MIN_POINTS, tuning.JERK_GRID_PER_SEGMENT * n_segments + 1)
    return max(tuning.GRID_MIN_POINTS, tuning.GRID_PER_SEGMENT * n_segments + 1)


def make_grid(
    knots: FloatArray,
    gridpoints: int,
    coef: FloatArray | None = None,
    amax: FloatArray | None = None,
) -> tuple[FloatArray, NDArray[np.intp]]:
    """Grid of ``gridpoints`` points containing every knot.

    Without ``coef``/``amax`` the points are spread uniformly by segment duration. With them,
    by the density ``(1 − α) / L + α g(s) / ∫g`` (``α = tuning.GRID_ACC_SHARE``, ``L`` the path's
    length) where ``g = sqrt(max_j |q''_j(s)| / amax_j)`` is the time scale of motion at the
    acceleration limit: more points where the path bends hard, where a piecewise-constant
    ``s̈`` loses most (measured at 500 points: anchors problem 1.00038 → 0.99997 of toppra's
    duration, 7 joints × 30 waypoints 1.00360 → 1.00338, at the cost of 10–15% more simplex
    iterations, hence ``retime(..., grid="adaptive")`` is an option, not the default). ``g``
    is sampled at ``tuning.GRID_SAMPLES`` points per segment; the density is piecewise constant
    between them.

    Parameters
    ----------
    knots : ndarray, shape (K,)
        Strictly increasing knot values of the path parameter.
    gridpoints : int
        Number of grid points (``N + 1``); at least ``K``.
    coef : ndarray, shape (K-1, 4, J), optional
        Power-basis coefficients of the path per segment.
    amax : ndarray, shape (J,), optional
        Acceleration limits, rad/s².

    Returns
    -------
    s : ndarray, shape (N+1,)
    segment : ndarray of int, shape (N,)
        Knot interval each grid interval lies in.
    """
    n_seg = knots.size - 1
    n_int = gridpoints - 1
    lengths = np.diff(knots)
    cell_mass = None
    if coef is not None and amax is not None:
        n_f = tuning.GRID_SAMPLES
        tau = lengths[:, None] * ((np.arange(n_f) + 0.5) / n_f)  # (S, F)
        q2 = 2.0 * coef[:, None, 2] + 6.0 * tau[..., None] * coef[:, None, 3]  # (S, F, J)
        g = np.sqrt(np.max(np.abs(q2) / amax, axis=2))
        cell = lengths[:, None] / n_f
        total = float(np.sum(g * cell))
        if total > 0.0 and np.isfinite(total):
            dens = (1.0 - tuning.GRID_ACC_SHARE) / lengths.sum() + tuning.GRID_ACC_SHARE * g / total
            cell_mass = dens * cell  # (S, F), every cell > 0
    share_of = lengths if cell_mass is None else cell_mass.sum(axis=1)
    share = share_of / share_of.sum() * n_int
    counts = np.maximum(1, np.floor(share).astype(np.intp))
    # Largest remainders get the leftover intervals; remove from the largest counts if over.
    while counts.sum() < n_int:
        counts[np.argmax(share - counts)] += 1
    while counts.sum() > n_int:
        candidates = np.where(counts > 1)[0]
        counts[candidates[np.argmin((share - counts)[candidates])]] -= 1
    segment = np.repeat(np.arange(n_seg, dtype=np.intp), counts)
    # Local fraction (of its segment's share) of each grid interval's start.
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    local = (np.arange(n_int) - first[segment]) / counts[segment]
    s = np.empty(n_int + 1)
    if cell_mass is None:
        s[:-1] = knots[segment] + local * lengths[segment]
    else:
        # Invert the cumulative mass (piecewise linear over the cells) at the targets.
        n_f = cell_mass.shape[1]
        cum = np.concatenate(([0.0], np.cumsum(cell_mass)))
        x = np.concatenate(
            ((knots[:-1, None] + lengths[:, None] * (np.arange(n_f) / n_f)).reshape(-1), knots[-1:])
        )
        seg_start = cum[np.arange(n_seg) * n_f]
        target = seg_start[segment] + local * share_of[segment]
        s[:-1] = np.interp(target, cum, x)
    s[-1] = knots[-1]
    s[first] = knots[:-1]  # exact knots
    return s, segment


@dataclass(frozen=True)
class PathGrid:
    """The path on a grid: what every row and check of the speed problem reads.

    Attributes
    ----------
    knots : ndarray, shape (K,)
        Knot values of the path parameter.
    coef : ndarray, shape (K-1, 4, J)
        Power-basis coefficients of the path per segment (local ``s``).
    s : ndarray, shape (N+1,)
        The grid (contains every knot).
    segment : ndarray of int, shape (N,)
        Segment each grid interval lies in.
    ds : ndarray, shape (N,)
        Interval lengths.
    base : ndarray, shape (N,)
        Start knot of each interval's segment.
    c : ndarray, shape (N, 4, J)
        Each interval's segment coefficients (``coef[segment]``).
    """

    knots: FloatArray
    coef: FloatArray
    s: FloatArray
    segment: NDArray[np.intp]
    ds: FloatArray
    base: FloatArray
    c: FloatArray

    @staticmethod
    def of(
        knots: FloatArray, coef: FloatArray, s: FloatArray, segment: NDArray[np.intp]
    ) -> PathGrid:
        """The grid ``s`` (with ``segment``) of :func:`make_grid` on the path ``knots``/``coef``."""
        return PathGrid(knots, coef, s, segment, np.diff(s), knots[segment], coef[segment])

    @functools.cached_property
    def in_interval(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(e0, e1, e2, f0, f1)``, each ``(N, J)``: ``q' = e0 + e1 λ + e2 λ²`` and
        ``q'' = f0 + f1 λ`` in the interval fraction λ (computed once per grid)."""
        c1, c2, c3 = self.c[:, 1], self.c[:, 2], self.c[:, 3]
        tau0 = (self.s[:-1] - self.base)[:, None]
        h = self.ds[:, None]
        e0 = c1 + tau0 * (2 * c2 + 3 * tau0 * c3)
        e1 = h * (2 * c2 + 6 * tau0 * c3)
        e2 = 3 * c3 * h * h
        f0 = 2 * c2 + 6 * tau0 * c3
        f1 = 6 * c3 * h
        return e0, e1, e2, f0, f1

    def tau(self, lam: float | FloatArray) -> FloatArray:
        """Local ``s`` (in its segment) at fraction ``lam`` of every interval, ``(N,)``."""
        if isinstance(lam, float) and lam == 1.0:
            return self.s[1:] - self.base
        return self.s[:-1] + lam * self.ds - self.base

    def slopes(self, lam: float | FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(q', q'')`` at fraction ``lam`` of every interval, each ``(N, J)``."""
        t = self.tau(lam)[:, None]
        c1, c2, c3 = self.c[:, 1], self.c[:, 2], self.c[:, 3]
        return c1 + t * (2.0 * c2 + 3.0 * t * c3), 2.0 * c2 + 6.0 * t * c3
