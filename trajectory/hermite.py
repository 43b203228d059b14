"""Cubic Hermite joint trajectories: the one trajectory type everyone consumes.

A :class:`CubicHermite` holds knot times ``(K,)``, knot positions ``(K, J)`` and knot
velocities ``(K, J)``. Segment ``k`` (from ``t_k`` to ``t_{k+1}``, ``T = t_{k+1} - t_k``,
``u = (t - t_k) / T``) is the cubic

    p(u) = (2u³ − 3u² + 1) p_k + (u³ − 2u² + u) T v_k + (−2u³ + 3u²) p_{k+1} + (u³ − u²) T v_{k+1}

stored in the power basis of local time ``tau = t - t_k`` (seconds),
``p(tau) = c0 + c1 tau + c2 tau² + c3 tau³`` (see :meth:`CubicHermite.coefficients`).

Rules
-----
Times
    Non-decreasing. A repeated time ``t_k == t_{k+1}`` (a zero-length segment) is allowed only
    when it repeats the waypoint exactly: ``positions[k] == positions[k+1]`` and
    ``velocities[k] == velocities[k+1]``, so position and velocity stay continuous. Such a
    segment is stored with ``c2 = c3 = 0`` (no division by its zero length) and is never
    selected for evaluation: the state at that instant comes from the neighbouring segments.
Outside ``[start_time, end_time]``
    Time is clamped: every query before the start returns the start state and every query
    after the end returns the end state, for every derivative order (position, velocity,
    acceleration and jerk of the first or last segment's end). Beyond the ends the velocity is
    therefore zero exactly when the end velocity is zero (rest-to-rest trajectories, what
    :func:`trajectory.plan` makes by default). A streamer that runs past the end thus keeps
    commanding the final position and never extrapolates away from it.
At a knot
    Position and velocity are continuous. Acceleration and jerk are taken from the segment that
    starts at the knot (right-continuous); at ``end_time`` from the last segment.
Immutability
    All arrays are copies marked read-only; there are no setters.

Examples
--------
>>> import numpy as np
>>> traj = CubicHermite([0.0, 1.0, 3.0], [[0.0, 1.0], [1.0, 1.0], [0.0, 0.0]],
...                     np.zeros((3, 2)), joint_names=("shoulder", "elbow"))
>>> traj.position(0.5)
array([0.5, 1. ])
>>> traj.velocity([0.5, 1.0]).shape
(2, 2)
>>> traj.position(10.0)          # after the end: holds the end state
array([0., 0.])
>>> s = traj.sampler()
>>> p, v, a = s.state(0.5)
>>> v
array([1.5, 0. ])
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory._validate import float_array, joint_names_or_default, readonly
from trajectory.errors import InvalidInput
from trajectory.hermite_basis import (
    check_order,
    checked_coefficients,
    checked_knots,
    derivative_table,
    hermite_coefficients,
    sampler_tables,
    segment_coefficients,
)

__all__ = [
    "CubicHermite",
    "HermiteSampler",
    "Motion",
    "Sampler",
    "hermite_coefficients",
    "segment_coefficients",
]

FloatArray = NDArray[np.float64]

# Points evaluated per block in the vectorized path: small enough that the temporaries stay in
# the CPU cache, large enough that numpy's per-call overhead is negligible.
_BLOCK = 4096

# Below this many samples (or for unsorted input) evaluation gathers coefficients per sample;
# above it, sorted input is evaluated per contiguous run of samples in one segment.
_RUN_MIN = 64
# ... and only when there are at least this many samples per segment on average (otherwise the
# per-segment loop would cost more than the gather).
_RUN_SAMPLES_PER_SEGMENT = 4

# Bucket lookup for unsorted input: about this many buckets per segment; used only when no
# bucket's lower bound is more than _BUCKET_MAX_STEPS knots below its samples.
_BUCKETS_PER_SEGMENT = 4
_BUCKET_MAX_STEPS = 3


@runtime_checkable
class Sampler(Protocol):
    """Per-tick sampling of a motion for non-decreasing times, O(1) per call.

    All methods take a time in seconds and return ``(J,)`` arrays (rad, rad/s, rad/s²).
    """

    def position(self, t: float) -> FloatArray:
        """Position at ``t``, ``(J,)`` rad."""
        ...

    def velocity(self, t: float) -> FloatArray:
        """Velocity at ``t``, ``(J,)`` rad/s."""
        ...

    def acceleration(self, t: float) -> FloatArray:
        """Acceleration at ``t``, ``(J,)`` rad/s²."""
        ...

    def state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(position, velocity, acceleration)`` at ``t``, each ``(J,)``."""
        ...


@runtime_checkable
class Motion(Protocol):
    """The sampling interface every motion consumer types its input as.

    :class:`CubicHermite` implements it; so does anything else that produces motion (e.g. the
    time-scaled result of ``trajectory.retime``). Scalar ``t`` gives ``(J,)``, an array of
    shape ``(M,)`` gives ``(M, J)``.
    """

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names, in the robot config's order."""
        ...

    @property
    def n_joints(self) -> int:
        """Number of joints ``J``."""
        ...

    @property
    def duration(self) -> float:
        """``end_time - start_time``, seconds."""
        ...

    @property
    def start_time(self) -> float:
        """First time, seconds."""
        ...

    @property
    def end_time(self) -> float:
        """Last time, seconds."""
        ...

    def position(self, t: ArrayLike) -> FloatArray:
        """Position, rad."""
        ...

    def velocity(self, t: ArrayLike) -> FloatArray:
        """Velocity, rad/s."""
        ...

    def acceleration(self, t: ArrayLike) -> FloatArray:
        """Acceleration, rad/s²."""
        ...

    def jerk(self, t: ArrayLike) -> FloatArray:
        """Jerk, rad/s³."""
        ...

    def evaluate(self, t: ArrayLike, order: int = 0) -> FloatArray:
        """Derivative of the given order (0 = position)."""
        ...

    def sampler(self) -> Sampler:
        """A per-tick :class:`Sampler` for non-decreasing times."""
        ...


class _DerivativeMethods:
    """``position``/``velocity``/``acceleration``/``jerk`` of a :class:`Motion` in terms of its
    ``evaluate(t, order)``: one definition for every motion type (mix it in first)."""

    __slots__ = ()

    def evaluate(self, t: ArrayLike, order: int = 0) -> FloatArray:  # pragma: no cover
        raise NotImplementedError

    def position(self, t: ArrayLike) -> FloatArray:
        """Position at ``t`` (s): scalar → ``(J,)``, ``(M,)`` → ``(M, J)``, rad."""
        return self.evaluate(t, 0)

    def velocity(self, t: ArrayLike) -> FloatArray:
        """Velocity at ``t`` (s): scalar → ``(J,)``, ``(M,)`` → ``(M, J)``, rad/s."""
        return self.evaluate(t, 1)

    def acceleration(self, t: ArrayLike) -> FloatArray:
        """Acceleration at ``t`` (s): scalar → ``(J,)``, ``(M,)`` → ``(M, J)``, rad/s²."""
        return self.evaluate(t, 2)

    def jerk(self, t: ArrayLike) -> FloatArray:
        """Jerk at ``t`` (s): scalar → ``(J,)``, ``(M,)`` → ``(M, J)``, rad/s³ (inside the
        segments; at a knot the segment that starts there)."""
        return self.evaluate(t, 3)


class _KnotMotion(_DerivativeMethods):
    """The knot properties of a motion stored as ``times``, ``positions``, ``velocities``
    (:class:`CubicHermite`, :class:`~trajectory.hermite_compact.CompactHermite`)."""

    __slots__ = ("_joint_names", "_positions", "_times", "_velocities")

    def _store_knots(
        self, t: FloatArray, p: FloatArray, v: FloatArray, joint_names: Sequence[str] | None
    ) -> None:
        """Keep the checked knots read-only, and the joint names (default ``j0, j1, ...``)."""
        self._joint_names = joint_names_or_default(joint_names, p.shape[1])
        self._times = readonly(t)
        self._positions = readonly(p)
        self._velocities = readonly(v)

    @property
    def times(self) -> FloatArray:
        """Knot times ``(K,)``, s (read-only)."""
        return self._times

    @property
    def positions(self) -> FloatArray:
        """Knot positions ``(K, J)``, rad (read-only)."""
        return self._positions

    @property
    def velocities(self) -> FloatArray:
        """Knot velocities ``(K, J)``, rad/s (read-only)."""
        return self._velocities

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names, ``J`` strings."""
        return self._joint_names

    @property
    def n_joints(self) -> int:
        """Number of joints ``J``."""
        return int(self._positions.shape[1])

    @property
    def n_segments(self) -> int:
        """Number of segments ``K - 1`` (zero-length ones included)."""
        return int(self._times.shape[0] - 1)

    @property
    def start_time(self) -> float:
        """``times[0]``, s."""
        return float(self._times[0])

    @property
    def end_time(self) -> float:
        """``times[-1]``, s."""
        return float(self._times[-1])

    @property
    def duration(self) -> float:
        """``times[-1] - times[0]``, s."""
        return float(self._times[-1] - self._times[0])

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self._times, self._positions, self._velocities, self._joint_names))

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(n_segments={self.n_segments}, "
            f"joint_names={self.joint_names!r}, "
            f"start_time={self.start_time!r}, end_time={self.end_time!r})"
        )


class CubicHermite(_KnotMotion):
    """Piecewise cubic Hermite trajectory of ``J`` joints through ``K`` knots.

    Parameters
    ----------
    times : array_like, shape (K,)
        Knot times, s, non-decreasing (a repeated time needs a repeated waypoint and velocity;
        see the module notes). ``K >= 2``.
    positions : array_like, shape (K, J)
        Knot positions, rad.
    velocities : array_like, shape (K, J)
        Knot velocities, rad/s.
    joint_names : sequence of str, optional
        ``J`` unique names; default ``("j0", "j1", ...)``.

    Raises
    ------
    InvalidInput
        NaN/inf values, ragged or mismatched shapes, fewer than two knots, decreasing times, a
        repeated time without a repeated waypoint, bad joint names.

    Examples
    --------
    >>> traj = CubicHermite([0, 1], [[0.0], [2.0]], [[0.0], [0.0]])
    >>> traj.duration, traj.n_joints, traj.n_segments, traj.joint_names
    (1.0, 1, 1, ('j0',))
    >>> traj.evaluate([0.0, 0.5, 1.0], order=1)[:, 0]
    array([0., 3., 0.])
    >>> traj.coefficients()[0, :, 0]
    array([ 0.,  0.,  6., -4.])
    """

    __slots__ = (
        "_buckets",
        "_coef",
        "_deriv",
        "_eval_coef",
        "_eval_starts",
        "_eval_starts_list",
        "_rows",
        "_sampler_tables",
        "_search_knots",
        "_t0",
        "_t_end",
    )

    def __init__(
        self,
        times: ArrayLike,
        positions: ArrayLike,
        velocities: ArrayLike,
        joint_names: Sequence[str] | None = None,
    ) -> None:
        t, p, v = checked_knots(times, positions, velocities)
        self._store_knots(t, p, v, joint_names)
        coef = checked_coefficients(t, p, v)
        self._coef = readonly(coef)
        # Evaluation uses only the segments of positive length (a zero-length segment's state
        # equals its neighbours' at that instant). If there is none, the single first segment.
        keep = np.flatnonzero(np.diff(t) > 0)
        if keep.size == 0:
            keep = np.array([0])
        self._eval_coef = readonly(np.ascontiguousarray(coef[keep]))
        self._eval_starts = readonly(t[keep].copy())
        self._eval_starts_list: list[float] = [float(x) for x in t[keep]]
        self._search_knots = readonly(t[keep][1:].copy())
        self._t0 = float(t[0])
        self._t_end = float(t[-1])
        self._deriv = tuple(readonly(derivative_table(self._eval_coef, o)) for o in range(4))
        self._rows = tuple(
            readonly(np.ascontiguousarray(d.transpose(1, 0, 2))) for d in self._deriv
        )
        self._sampler_tables = sampler_tables(self._eval_coef)
        self._buckets = _bucket_table(self._eval_starts, float(t[-1]))

    def coefficients(self) -> FloatArray:
        """Power-basis coefficients ``(K-1, 4, J)`` in local time ``tau = t - times[k]``.

        ``p(tau) = c0 + c1 tau + c2 tau² + c3 tau³`` on segment ``k``; units rad, rad/s,
        rad/s², rad/s³. Read-only.
        """
        return self._coef

    # ----------------------------------------------------------------------------- evaluation
    def evaluate(self, t: ArrayLike, order: int = 0) -> FloatArray:
        """Derivative of order ``order`` at ``t``.

        Parameters
        ----------
        t : float or array_like
            Time(s), s. Clamped to ``[start_time, end_time]``. Any shape; the result has shape
            ``t.shape + (J,)``. Sorted input is fastest.
        order : int
            0 position (rad), 1 velocity (rad/s), 2 acceleration (rad/s²), 3 jerk (rad/s³);
            higher orders are zero.

        Returns
        -------
        ndarray
            ``(J,)`` for scalar ``t``, ``(M, J)`` for ``(M,)``.
        """
        return self._evaluate_orders(t, (check_order(order),))[0]

    def state(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration at ``t`` with one segment search.

        Examples
        --------
        >>> traj = CubicHermite([0, 1], [[0.0], [2.0]], [[0.0], [0.0]])
        >>> p, v, a = traj.state([0.0, 0.5])
        >>> p[:, 0], v[:, 0], a[:, 0]
        (array([0., 1.]), array([0., 3.]), array([12.,  0.]))
        """
        p, v, a = self._evaluate_orders(t, (0, 1, 2))
        return p, v, a

    def _evaluate_orders(self, t: ArrayLike, orders: tuple[int, ...]) -> list[FloatArray]:
        if isinstance(t, (float, int, np.floating, np.integer)) and not isinstance(t, bool):
            return self._evaluate_scalar(float(t), orders)
        tt = float_array(t, "t", copy=False)
        if tt.ndim == 0:
            return self._evaluate_scalar(float(tt), orders)
        n_j = self.n_joints
        shape = tt.shape
        flat = tt.reshape(-1)
        m = flat.shape[0]
        outs = [np.empty((m, n_j)) if o <= 3 else np.zeros((m, n_j)) for o in orders]
        live = [(o, out) for o, out in zip(orders, outs, strict=True) if o <= 3]
        if live and m:
            t0, t_end = self._times[0], self._times[-1]
            runs = m >= max(_RUN_MIN, _RUN_SAMPLES_PER_SEGMENT * len(self._eval_starts_list))
            if runs and bool((flat[1:] >= flat[:-1]).all()):
                if flat[0] < t0 or flat[-1] > t_end:
                    flat = np.clip(flat, t0, t_end)
                self._evaluate_sorted(flat, live)
            else:
                self._evaluate_gather(np.clip(flat, t0, t_end), live)
        return [out.reshape(*shape, n_j) for out in outs]

    def _segment_index(self, t: FloatArray) -> NDArray[np.intp]:
        """Index of the evaluation segment of every clamped time (searchsorted 'right')."""
        buckets = self._buckets
        if buckets is None or t.shape[0] < _RUN_MIN:
            return np.searchsorted(self._search_knots, t, side="right")
        # Bucket lookup: a lower bound from a uniform grid, then step up past the knots <= t.
        table, scale, ends = buckets
        b = ((t - self._times[0]) * scale).astype(np.intp)
        np.clip(b, 0, table.shape[0] - 1, out=b)
        idx = table[b]
        while True:
            step = t >= ends[idx]
            if not step.any():
                return idx
            idx += step

    def _evaluate_gather(self, t: FloatArray, live: list[tuple[int, FloatArray]]) -> None:
        idx = self._segment_index(t)
        tau = t - self._eval_starts[idx]
        n_j = self.n_joints
        buf = np.empty((min(_BLOCK, t.shape[0]), n_j))
        for start in range(0, t.shape[0], _BLOCK):
            stop = min(start + _BLOCK, t.shape[0])
            ii = idx[start:stop]
            x = tau[start:stop, None]
            b = buf[: stop - start]
            for o, out in live:
                rows = self._rows[o]
                acc = out[start:stop]
                np.take(rows[-1], ii, axis=0, out=acc)
                for r in range(rows.shape[0] - 2, -1, -1):
                    acc *= x
                    np.take(rows[r], ii, axis=0, out=b)
                    acc += b

    def _evaluate_sorted(self, t: FloatArray, live: list[tuple[int, FloatArray]]) -> None:
        # Sorted times form one contiguous run per segment: per run (in blocks of at most
        # _BLOCK samples) one small matrix product [1, tau, tau², tau³] @ coefficients per
        # order; no per-sample search or gather, and the scratch stays in cache.
        m = t.shape[0]
        inner = np.searchsorted(t, self._search_knots, side="left")
        edges = [0, *inner.tolist(), m]
        starts = self._eval_starts_list
        scratch = np.empty((min(_BLOCK, m), 4))
        scratch[:, 0] = 1.0
        tables = [(4 - o, self._deriv[o], out) for o, out in live]
        for k in range(len(edges) - 1):
            a, c = edges[k], edges[k + 1]
            start_k = starts[k]
            while a < c:
                b = min(a + _BLOCK, c)
                n = b - a
                powers = scratch[:n]
                tau = powers[:, 1]
                np.subtract(t[a:b], start_k, out=tau)
                np.multiply(tau, tau, out=powers[:, 2])
                np.multiply(powers[:, 2], tau, out=powers[:, 3])
                for width, table, out in tables:
                    np.dot(powers[:, :width], table[k], out=out[a:b])
                a = b

    def _evaluate_scalar(self, t: float, orders: tuple[int, ...]) -> list[FloatArray]:
        if not (self._t0 <= t <= self._t_end):
            if t != t:
                raise InvalidInput("t must be finite, got nan")
            t = self._t0 if t < self._t0 else self._t_end
        starts = self._eval_starts_list
        k = max(bisect.bisect_right(starts, t) - 1, 0)
        tau = t - starts[k]
        powers = np.array((1.0, tau, tau * tau, tau * tau * tau))
        result = []
        for o in orders:
            if o > 3:
                result.append(np.zeros(self.n_joints))
            else:
                result.append(powers[: 4 - o] @ self._deriv[o][k])
        return result

    def sampler(self) -> HermiteSampler:
        """A per-tick :class:`HermiteSampler` that remembers its segment.

        Examples
        --------
        >>> traj = CubicHermite([0, 1, 2], [[0.0], [1.0], [0.0]], [[0.0], [0.0], [0.0]])
        >>> s = traj.sampler()
        >>> [float(s.position(t)[0]) for t in (0.0, 0.5, 1.0, 1.5, 2.0, 9.0)]
        [0.0, 0.5, 1.0, 0.5, 0.0, 0.0]
        """
        return HermiteSampler(
            self._eval_starts_list,
            self._sampler_tables,
            self.start_time,
            self.end_time,
            self.n_joints,
        )


def _bucket_table(
    starts: FloatArray, t_end: float
) -> tuple[NDArray[np.intp], float, FloatArray] | None:
    """Uniform-grid lookup of segment indices: ``(table, 1/width, segment ends)`` or None.

    ``table[b]`` is a lower bound of the segment index of every time in bucket ``b``; at most
    ``_BUCKET_MAX_STEPS`` steps up reach the right one. None when the knots are too clustered
    (or there is a single segment), and plain binary search is used instead.
    """
    n_s = starts.shape[0]
    span = t_end - float(starts[0])
    if n_s < 2 or not span > 0:
        return None
    n_b = _BUCKETS_PER_SEGMENT * n_s
    width = span / n_b
    edges = float(starts[0]) + width * np.arange(n_b + 1)
    knots = starts[1:]
    # Lower bound with a margin far above rounding of floor((t - t0) / width).
    table = np.searchsorted(knots, edges[:-1] - 1e-6 * width, side="right")
    top = np.searchsorted(knots, edges[1:] + 1e-6 * width, side="right")
    if int((top - table).max()) > _BUCKET_MAX_STEPS:
        return None
    ends = np.append(knots, np.inf)
    lookup: NDArray[np.intp] = table.astype(np.intp)
    lookup.flags.writeable = False
    return lookup, 1.0 / width, readonly(ends)


class SegmentTables(Protocol):
    """Per evaluation segment ``k`` the ``(4, 3J)`` matrix of
    :func:`trajectory.hermite_basis.sampler_tables` (an array of them, or something that makes
    them on demand)."""

    def __getitem__(self, k: int, /) -> FloatArray:
        """The matrix of segment ``k``."""
        ...


class HermiteSampler:
    """Per-tick sampler of a :class:`CubicHermite` (implements :class:`Sampler`).

    Remembers the current segment, so a non-decreasing sequence of times costs O(1) per call
    (a time earlier than the current segment falls back to a binary search). Times are clamped
    to the trajectory's ends like :meth:`CubicHermite.evaluate`. Not thread-safe: give each
    consumer its own sampler.
    """

    __slots__ = ("_k", "_last", "_n_j", "_starts", "_t0", "_t_end", "_tables")

    def __init__(
        self,
        starts: Sequence[float] | FloatArray,
        tables: SegmentTables,
        t0: float,
        t_end: float,
        n_joints: int,
    ) -> None:
        self._starts = starts
        self._tables = tables
        self._t0 = t0
        self._t_end = t_end
        self._n_j = n_joints
        self._k = 0
        self._last = len(starts) - 1

    def _row(self, t: float) -> tuple[FloatArray, float]:
        if not (self._t0 <= t <= self._t_end):
            if t != t:
                raise InvalidInput("t must be finite, got nan")
            t = self._t0 if t < self._t0 else self._t_end
        starts = self._starts
        k = self._k
        if t < starts[k]:
            k = max(bisect.bisect_right(starts, t) - 1, 0)
        else:
            last = self._last
            while k < last and starts[k + 1] <= t:
                k += 1
        self._k = k
        return self._tables[k], t - starts[k]

    def state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(position, velocity, acceleration)`` at ``t`` (s), each ``(J,)``."""
        m, tau = self._row(t)
        out = np.array((1.0, tau, tau * tau, tau * tau * tau)) @ m
        n = self._n_j
        return out[:n], out[n : 2 * n], out[2 * n :]

    def position(self, t: float) -> FloatArray:
        """Position at ``t`` (s), ``(J,)`` rad."""
        m, tau = self._row(t)
        return np.array((1.0, tau, tau * tau, tau * tau * tau)) @ m[:, : self._n_j]

    def velocity(self, t: float) -> FloatArray:
        """Velocity at ``t`` (s), ``(J,)`` rad/s."""
        m, tau = self._row(t)
        n = self._n_j
        return np.array((1.0, tau, tau * tau, tau * tau * tau)) @ m[:, n : 2 * n]

    def acceleration(self, t: float) -> FloatArray:
        """Acceleration at ``t`` (s), ``(J,)`` rad/s²."""
        m, tau = self._row(t)
        n = self._n_j
        return np.array((1.0, tau, tau * tau, tau * tau * tau)) @ m[:, 2 * n :]
