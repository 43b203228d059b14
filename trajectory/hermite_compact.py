"""A cubic Hermite motion that keeps only its knots: for very long trajectories.

:class:`CompactHermite` is the same curve as :class:`~trajectory.CubicHermite` through the
same knots (the coefficients come from :func:`trajectory.hermite_basis.segment_coefficients`,
the one statement of the Hermite basis) but stores only ``times (K,)``, ``positions (K, J)``
and ``velocities (K, J)``: ``8 (1 + 2J)`` bytes a knot, against about 2 KB a knot for
``CubicHermite``'s precomputed tables. Each evaluation gathers the coefficients of the
queried segments on the fly, in blocks of a few thousand times, so its scratch memory is
bounded whatever the number of knots or query times.

Rules
-----
- The rules of :mod:`trajectory.hermite` (times, clamping outside the ends, right-continuous
  acceleration and jerk at knots, zero-length segments never evaluated) hold unchanged; the
  knots are checked by the same functions (:func:`trajectory.hermite_basis.checked_knots`,
  :func:`~trajectory.hermite_basis.checked_coefficients`, the latter over blocks of knots).
- Values agree with ``CubicHermite``'s to rounding (the same coefficients, Horner's rule).
- Immutable: arrays are read-only; with ``copy=False`` float64 input is taken as it is and
  marked read-only (the caller must not write to it afterwards).

Examples
--------
>>> import numpy as np
>>> m = CompactHermite([0.0, 1.0, 3.0], [[0.0], [1.0], [0.0]], np.zeros((3, 1)))
>>> m.position([0.5, 2.0])[:, 0]
array([0.5, 0.5])
>>> p, v, a = m.sampler().state(0.5)
>>> float(v[0])
1.5
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory._validate import float_array, readonly
from trajectory.hermite import CubicHermite, HermiteSampler, _KnotMotion
from trajectory.hermite_basis import (
    check_order,
    checked_coefficients,
    checked_knots,
    evaluate_coefficients,
    sampler_tables,
    segment_coefficients,
)

__all__ = ["CompactHermite"]

FloatArray = NDArray[np.float64]

#: Query times (or knots, when checking) handled per block: bounds the scratch memory.
BLOCK = 4096


class CompactHermite(_KnotMotion):
    """Piecewise cubic Hermite motion of ``J`` joints through ``K`` knots, stored as its knots.

    Parameters
    ----------
    times, positions, velocities, joint_names
        The knots, as :class:`~trajectory.CubicHermite` takes them: times ``(K,)`` s,
        positions ``(K, J)`` rad, velocities ``(K, J)`` rad/s, ``J`` names.
    copy : bool
        Copy the arrays (default). False takes float64 input as it is (no copy; it is marked
        read-only): for arrays of millions of knots that the caller made for this motion.

    Raises
    ------
    InvalidInput
        As :class:`~trajectory.CubicHermite`.

    Examples
    --------
    >>> m = CompactHermite([0, 1], [[0.0], [2.0]], [[0.0], [0.0]])
    >>> m.evaluate([0.0, 0.5, 1.0], order=1)[:, 0]
    array([0., 3., 0.])
    >>> m.to_cubic_hermite().position(0.25)
    array([0.3125])
    """

    __slots__ = ("_keep", "_search", "_starts")

    def __init__(
        self,
        times: ArrayLike,
        positions: ArrayLike,
        velocities: ArrayLike,
        joint_names: Sequence[str] | None = None,
        *,
        copy: bool = True,
    ) -> None:
        t, p, v = checked_knots(times, positions, velocities, copy=copy)
        for a in range(0, t.shape[0] - 1, BLOCK):  # coefficients checked, never stored
            b = min(a + BLOCK, t.shape[0] - 1) + 1
            checked_coefficients(t[a:b], p[a:b], v[a:b], first=a)
        self._store_knots(t, p, v, joint_names)
        # Evaluation segments: those of positive length (all, unless times repeat); if there
        # is none, the first. ``_keep`` maps them to knot indices (None: the identity).
        positive = np.diff(t) > 0
        keep: NDArray[np.intp] | None = None
        if not positive.all():
            keep = np.flatnonzero(positive) if positive.any() else np.array([0], dtype=np.intp)
            keep.flags.writeable = False
        self._keep = keep
        self._starts = self._times[:-1] if keep is None else readonly(t[keep])
        self._search = self._starts[1:]

    # ----------------------------------------------------------------------------- evaluation
    def evaluate(self, t: ArrayLike, order: int = 0) -> FloatArray:
        """Derivative of order ``order`` at ``t`` (as :meth:`CubicHermite.evaluate`).

        Parameters
        ----------
        t : float or array_like
            Time(s), s, clamped to ``[start_time, end_time]``; any shape, result
            ``t.shape + (J,)``.
        order : int
            0 position (rad), 1 velocity (rad/s), 2 acceleration (rad/s²), 3 jerk (rad/s³);
            higher orders are zero.
        """
        return self._evaluate_orders(t, (check_order(order),))[0]

    def state(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration at ``t`` with one segment search."""
        p, v, a = self._evaluate_orders(t, (0, 1, 2))
        return p, v, a

    def _evaluate_orders(self, t: ArrayLike, orders: tuple[int, ...]) -> list[FloatArray]:
        tt = float_array(t, "t", copy=False)
        shape, n_j = tt.shape, self.n_joints
        flat = np.clip(tt.reshape(-1), self._times[0], self._times[-1])
        outs = [np.zeros((flat.shape[0], n_j)) for _ in orders]
        for a in range(0, flat.shape[0], BLOCK):
            x = flat[a : a + BLOCK]
            seg = self._segments(x)
            coef = self._coefficients(seg)
            tau = x - self._times[seg]
            for o, out in zip(orders, outs, strict=True):
                if o <= 3:
                    evaluate_coefficients(coef, tau, o, out=out[a : a + BLOCK])
        return [out.reshape(*shape, n_j) for out in outs]

    def _segments(self, x: FloatArray) -> NDArray[np.intp]:
        """Knot index of the evaluation segment of each clamped time."""
        idx = np.searchsorted(self._search, x, side="right")
        return idx if self._keep is None else self._keep[idx]

    def _coefficients(self, seg: NDArray[np.intp]) -> FloatArray:
        """Power-basis coefficients ``(M, 4, J)`` of the segments starting at knots ``seg``."""
        t, p, v = self._times, self._positions, self._velocities
        nxt = seg + 1
        h = (np.take(t, nxt) - np.take(t, seg))[:, None]
        p0, v0 = np.take(p, seg, axis=0), np.take(v, seg, axis=0)
        return segment_coefficients(h, p0, v0, np.take(p, nxt, axis=0), np.take(v, nxt, axis=0))

    def sampler(self) -> HermiteSampler:
        """A per-tick :class:`~trajectory.HermiteSampler`; each segment's matrix is made when
        the sampler enters it (O(1) memory)."""
        return HermiteSampler(
            self._starts, _OnDemandTables(self), self.start_time, self.end_time, self.n_joints
        )

    def to_cubic_hermite(self) -> CubicHermite:
        """The same curve as a :class:`~trajectory.CubicHermite` (its tables cost ~2 KB a knot)."""
        return CubicHermite(self._times, self._positions, self._velocities, self._joint_names)


class _OnDemandTables:
    """The sampler matrix of evaluation segment ``k`` of a :class:`CompactHermite`, made on
    request; the last one is kept (a sampler asks for the same segment many ticks running)."""

    __slots__ = ("_k", "_motion", "_table")

    def __init__(self, motion: CompactHermite) -> None:
        self._motion = motion
        self._k = -1
        self._table: FloatArray = np.empty(0)

    def __getitem__(self, k: int, /) -> FloatArray:
        if k != self._k:
            seg = np.array([k]) if self._motion._keep is None else self._motion._keep[[k]]
            self._table = sampler_tables(self._motion._coefficients(seg))[0]
            self._k = k
        return self._table
