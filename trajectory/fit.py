"""Smooth replay of a recording: the fewest knots whose trajectory stays near every sample.

A recording (e.g. 30 Hz teleoperation, with sensor noise) is ``N`` timestamped samples
``y[k]`` of ``J`` joints. :func:`fit_recording` keeps a subset of the samples as the knots of
a :class:`~trajectory.CubicHermite` such that, per joint, ``|traj(t_k) - y[k]| <= tolerance``
at **every** sample ``k``, then makes it pass :func:`~trajectory.check`.

Rules
-----
1. Knot values, independent of which samples become knots: position and velocity of a local
   quadratic least-squares fit over ``2 * SMOOTHING + 1`` samples around each sample
   (a Savitzky–Golay filter on the sample times). Where the smoothed position is farther
   than the tolerance from the sample (a noise spike), it is moved to the edge of the
   sample's tolerance band: the trajectory passes as close to the smooth curve as allowed.
2. Knot selection: a segment between samples ``i < j`` is *feasible* when it stays within
   the tolerance at every sample in between and, with ``limits``, within the velocity,
   acceleration and jerk limits at the recorded timing (exact extrema of the cubic). The
   knots are a shortest path from the first to the last sample through feasible segments
   (dynamic programming; the fewest knots for these knot values). The search is exhaustive:
   a segment goes untested only when bounds on its cubic's coefficients, from pairs of the
   samples inside it, prove that it leaves the tolerance. A segment of adjacent
   samples beyond the limits is allowed too, at the cost of ``N`` knots, so that a path
   always exists and such a segment is taken only where no path avoids it (rule 4 then
   slows the whole).
3. Position limits (with ``limits``): a segment that leaves them (exact extrema) is split
   at its middle sample; a segment of adjacent samples that still leaves them gets zero
   velocity at both knots (then it stays between its two knot values, inside the limits);
   segments changed that way are re-checked against the tolerance and split if needed.
   The samples must be within the position limits.
4. Timing: the recording's times are kept when the result passes :func:`check` (it does
   unless rule 2 had to take a segment beyond the limits, rule 3 changed a segment, or the
   recorded motion itself is faster than they allow). Otherwise, first each segment of
   adjacent samples beyond the limits is lengthened alone (it has no sample inside, so the
   bound still holds; the rest of the trajectory keeps its shape and is only delayed); then,
   if a limit is still exceeded, time is scaled uniformly by the smallest factor ``s > 1``
   that makes it pass (the path is unchanged, velocities divide by ``s``, accelerations by
   ``s²``, jerk by ``s³``). Deviations are always measured on the path: each sample against
   the trajectory at its place between the knots (:attr:`RecordingFit.sample_times`).

Examples
--------
>>> import numpy as np
>>> t = np.arange(0.0, 2.0, 1 / 30)
>>> y = np.column_stack([np.sin(t), 0.5 * t])
>>> fit = fit_recording(t, y, 0.005)
>>> fit.trajectory.n_segments + 1 < t.size, bool(fit.worst_deviation <= 0.005)
(True, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory._validate import float_array, joint_names_or_default, joint_vector
from trajectory.errors import InvalidInput
from trajectory.hermite import CubicHermite, segment_coefficients
from trajectory.limits import JointLimits, check, segment_extrema
from trajectory.planning import _within_position_limits

__all__ = ["SMOOTHING", "RecordingFit", "fit_recording"]

FloatArray = NDArray[np.float64]

#: Half-width (samples) of the local quadratic fit that gives the knot values.
SMOOTHING = 3

_GAPS = (2, 8, 32)  # the sample pairs (k - gap, k) that bound a segment's coefficients
_ACCEPT = 1.0 + 1e-12


@dataclass(frozen=True)
class RecordingFit:
    """The result of :func:`fit_recording`.

    Attributes
    ----------
    trajectory : CubicHermite
        The fitted trajectory, within the limits when they were given.
    knots : ndarray of int, shape (K,)
        Indices of the samples that became knots.
    n_samples : int
        Samples in the recording ``N``.
    deviation : ndarray, shape (J,)
        Largest ``|trajectory - sample|`` per joint over all samples, rad (on the path).
    time_scale : float
        The uniform time scaling applied for the limits (1.0: the recording's timing).
    stretched : int
        Segments of adjacent samples lengthened alone for the limits (rule 4).
    sample_times : ndarray, shape (N,)
        Where each sample is on the trajectory, s (the recorded times when
        ``time_scale == 1`` and ``stretched == 0``); *deviation* is measured there.
    """

    trajectory: CubicHermite
    knots: NDArray[np.intp]
    n_samples: int
    deviation: FloatArray
    time_scale: float
    stretched: int
    sample_times: FloatArray

    @property
    def worst_deviation(self) -> float:
        """Largest deviation over joints, rad."""
        return float(self.deviation.max())

    @property
    def reduction(self) -> float:
        """Samples per knot, ``N / K``."""
        return self.n_samples / self.knots.size


def _smoothed(t: FloatArray, y: FloatArray, tol: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Position and velocity of a local quadratic least-squares fit at every sample."""
    n = t.size
    h = min(SMOOTHING, (n - 1) // 2)
    if h == 0:  # two samples: the line through them
        return y.copy(), np.tile((y[-1] - y[0]) / (t[-1] - t[0]), (n, 1))
    width = 2 * h + 1
    start = np.clip(np.arange(n) - h, 0, n - width)
    window = start[:, None] + np.arange(width)  # (N, W): the samples around each sample
    dt = t[window] - t[:, None]
    design = np.stack([np.ones_like(dt), dt, dt * dt], axis=2)  # (N, W, 3)
    normal = np.einsum("nwi,nwk->nik", design, design)
    rhs = np.einsum("nwi,nwj->nij", design, y[window])  # (N, 3, J)
    coef = np.linalg.solve(normal, rhs)
    pos, vel = coef[:, 0, :], coef[:, 1, :]
    band = tol * (1.0 - 1e-9)  # inside the band, also after rounding of |knot - sample|
    return np.clip(pos, y - band, y + band), vel


@dataclass(frozen=True)
class _Recording:
    """The samples ``t (N,)``, ``y (N, J)``, the knot values ``pos``, ``vel (N, J)`` at every
    sample (rule 1), the tolerance ``tol (J,)`` and the samples' size ``max |y|`` per joint
    ``scale (J,)``, rad."""

    t: FloatArray
    y: FloatArray
    pos: FloatArray
    vel: FloatArray
    tol: FloatArray
    scale: FloatArray


@dataclass
class _Front:
    """The starts whose segments are still being lengthened, with their knot values
    ``t0 (A, 1)``, ``p0``, ``v0 (A, J)`` and the coefficient bounds ``(4, A, J)``: c3 low,
    -c3 high, c2 low, -c2 high (see :func:`_segments_within_tolerance`)."""

    starts: NDArray[np.intp]
    t0: FloatArray
    p0: FloatArray
    v0: FloatArray
    bounds: FloatArray

    def keep(self, which: NDArray[np.bool_] | slice) -> _Front:
        b = self.bounds[:, which]
        return _Front(self.starts[which], self.t0[which], self.p0[which], self.v0[which], b)


def _strip(
    rec: _Recording, front: _Front, samples: NDArray[np.intp], wide: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Sample ``samples[a]`` seen from the knot of ``front.starts[a]``: local time ``tau (A, 1)``,
    s, and the band ``[lo, hi] (A, J)`` that ``c2 + c3 tau`` of a segment from that start
    keeps to pass within *wide* (rad, per joint) of it."""
    tau = rec.t[samples][:, None] - front.t0
    r = rec.y[samples] - front.p0 - front.v0 * tau
    inv = 1.0 / (tau * tau)
    return tau, (r - wide) * inv, (r + wide) * inv


def _tighten(rec: _Recording, front: _Front, length: int, wide: FloatArray) -> NDArray[np.bool_]:
    """Add the pairs ``(l - gap, l)`` of sample ``l = starts + length - 1`` to the front's
    bounds (in place); whether each start's bounds have crossed, shape ``(A,)``."""
    newest = front.starts + length - 1
    tau_l, lo_l, hi_l = _strip(rec, front, newest, wide)
    bounds = front.bounds
    for gap in _GAPS:
        if gap > length - 2:
            break
        tau_k, lo_k, hi_k = _strip(rec, front, newest - gap, wide)
        inv = 1.0 / (tau_l - tau_k)
        np.maximum(bounds[0], (lo_l - hi_k) * inv, out=bounds[0])
        np.maximum(bounds[1], (lo_k - hi_l) * inv, out=bounds[1])
        np.maximum(bounds[2], (tau_l * lo_k - tau_k * hi_l) * inv, out=bounds[2])
        np.maximum(bounds[3], (tau_k * lo_l - tau_l * hi_k) * inv, out=bounds[3])
    crossed = (bounds[0] + bounds[1] > 0) | (bounds[2] + bounds[3] > 0)
    return np.asarray(crossed.any(axis=1), dtype=bool)


def _long_segments(
    rec: _Recording, limits: JointLimits | None
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Every segment ``i -> j > i + 1`` within the tolerance at each sample strictly inside it
    and (when given) within the limits: ``(starts, ends)``, grouped by length.

    Every segment from start ``i`` is ``pos_i + vel_i tau + c2 tau² + c3 tau³`` (rule 1's knot
    values). It is within ``tol`` of sample ``k`` exactly when ``c2 + c3 tau_k`` lies in
    ``[lo_k, hi_k] = (r_k -+ tol) / tau_k²``, ``r_k = y_k - pos_i - vel_i tau_k``. Two samples
    ``k < l`` then bound each coefficient alone (``d = tau_l - tau_k``)::

        (lo_l - hi_k) / d <= c3 <= (hi_l - lo_k) / d
        (tau_l lo_k - tau_k hi_l) / d <= c2 <= (tau_l hi_k - tau_k lo_l) / d

    The lengths are searched in increasing order, all starts at once. At length ``L`` the
    bounds of the pairs ``(l - gap, l)`` (``_GAPS``) of the inner samples so far bound every
    segment from ``i`` of length ``L`` or more: once they cross, no such segment is within
    the tolerance and the start is done; a segment of length ``L`` whose ``c2``, ``c3`` are
    outside them is not either. The remaining ones are tested against the limits, then at
    every inner sample. The bounds use only some pairs and a tolerance widened far above
    rounding, so they never drop a segment within the tolerance: the search is exhaustive.
    """
    n, n_j = rec.t.size, rec.tol.size
    everything = np.arange(n - 1)
    front = _Front(
        everything,
        rec.t[:-1, None],
        rec.pos[:-1],
        rec.vel[:-1],
        np.full((4, n - 1, n_j), -np.inf),
    )
    # |r| <= scale + |pos| + |vel| * span: the rounding of r and of the bounds is far below
    wide = rec.tol * (1.0 + 1e-6) + 1e-9 * (
        rec.scale + float(rec.t[-1] - rec.t[0]) * (np.abs(rec.vel).max(axis=0) + 1.0)
    )
    found_s, found_e = [everything[:0]], [everything[:0]]
    for length in range(2, n):
        front = front.keep(slice(0, int(np.searchsorted(front.starts, n - 1 - length, "right"))))
        front = front.keep(~_tighten(rec, front, length, wide))
        if not front.starts.size:
            break
        ends = front.starts + length
        h = rec.t[ends][:, None] - front.t0
        coef = segment_coefficients(h, front.p0, front.v0, rec.pos[ends], rec.vel[ends])
        c2, c3 = coef[:, 2], coef[:, 3]
        b = front.bounds
        maybe = (c3 >= b[0]) & (-c3 >= b[1]) & (c2 >= b[2]) & (-c2 >= b[3])
        cand = np.flatnonzero(maybe.all(axis=1))
        if limits is not None:
            cand = cand[
                _within_limits(rec.t, rec.pos, rec.vel, front.starts[cand], ends[cand], limits)
            ]
        ok = _within_tolerance(rec, front.starts[cand], length, c2[cand], c3[cand])
        found_s.append(front.starts[cand[ok]])
        found_e.append(ends[cand[ok]])
    return np.concatenate(found_s), np.concatenate(found_e)


def _within_tolerance(
    rec: _Recording, starts: NDArray[np.intp], length: int, c2: FloatArray, c3: FloatArray
) -> NDArray[np.bool_]:
    """Whether segments ``starts[p] -> starts[p] + length`` with power-basis coefficients
    ``c2``, ``c3`` ``(P, J)`` are within *tol* at every sample strictly inside, shape ``(P,)``."""
    inner = starts[:, None] + np.arange(1, length)  # (P, L-1)
    tau = (rec.t[inner] - rec.t[starts][:, None])[..., None]
    p0, v0 = rec.pos[starts][:, None], rec.vel[starts][:, None]
    values = p0 + tau * (v0 + tau * (c2[:, None] + tau * c3[:, None])) - rec.y[inner]
    return np.asarray((np.abs(values) <= rec.tol).all(axis=(1, 2)), dtype=bool)


def _within_limits(
    t: FloatArray,
    pos: FloatArray,
    vel: FloatArray,
    starts: NDArray[np.intp],
    ends: NDArray[np.intp],
    limits: JointLimits,
) -> NDArray[np.bool_]:
    """Whether each segment ``starts[m] -> ends[m]`` keeps the velocity, acceleration and
    jerk limits (exact extrema of the cubic; position is rule 3's job)."""
    h = (t[ends] - t[starts])[:, None]  # (M, 1)
    p0, v0, p1, v1 = pos[starts], vel[starts], pos[ends], vel[ends]
    a2 = 3 * (p1 - p0) - h * (2 * v0 + v1)  # p(u) = p0 + h v0 u + a2 u² + a3 u³
    a3 = 2 * (p0 - p1) + h * (v0 + v1)
    acc = np.maximum(np.abs(2 * a2), np.abs(2 * a2 + 6 * a3)) / h**2
    speed = np.maximum(np.abs(v0), np.abs(v1))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = -a2 / (3 * a3)  # where the velocity is extremal
        inside = (u > 0) & (u < 1)
        peak = np.abs(h * v0 + 2 * a2 * u + 3 * a3 * u * u) / h
    speed = np.where(inside, np.maximum(speed, peak), speed)
    ok = (speed <= limits.velocity) & (acc <= limits.acceleration)
    if limits.jerk is not None:
        ok &= np.abs(6 * a3) / h**3 <= limits.jerk
    return np.asarray(ok.all(axis=1), dtype=bool)


def _feasible(
    rec: _Recording, limits: JointLimits | None
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """Every feasible segment: ``(seg_starts, seg_ends, costs)`` sorted by start, then end.

    A segment ``i -> j`` is feasible when it is within *tol* at every inner sample and within
    the limits (:func:`_long_segments`); it costs 1, or ``n`` for ``j = i + 1`` beyond the
    limits (always allowed, so that a path exists, but taken only where nothing else is).
    """
    n = rec.t.size
    adjacent = np.arange(n - 1)
    costs = np.ones(n - 1, dtype=np.intp)
    if limits is not None:
        within = _within_limits(rec.t, rec.pos, rec.vel, adjacent, adjacent + 1, limits)
        costs[~within] = n
    long_starts, long_ends = _long_segments(rec, limits)
    seg_starts = np.concatenate([adjacent, long_starts])
    seg_ends = np.concatenate([adjacent + 1, long_ends])
    order = np.lexsort((seg_ends, seg_starts))
    costs = np.concatenate([costs, np.ones(long_starts.size, dtype=np.intp)])
    return seg_starts[order], seg_ends[order], costs[order]


def _select(rec: _Recording, limits: JointLimits | None) -> list[int]:
    """Fewest knots (a shortest path through feasible segments), as sample indices."""
    n = rec.t.size
    seg_starts, seg_ends, costs = _feasible(rec, limits)
    bounds = np.searchsorted(seg_starts, np.arange(n)).tolist()
    dist = np.full(n, n * n + 1, dtype=np.intp)
    prev = np.zeros(n, dtype=np.intp)
    dist[0] = 0
    for i in range(n - 1):  # in order: dist[i] is final when i is reached
        ends, cost = seg_ends[bounds[i] : bounds[i + 1]], costs[bounds[i] : bounds[i + 1]]
        better = dist[i] + cost < dist[ends]
        dist[ends[better]] = dist[i] + cost[better]
        prev[ends[better]] = i
    path = [n - 1]
    while path[-1] != 0:
        path.append(int(prev[path[-1]]))
    return path[::-1]


def _deviation(traj: CubicHermite, t: FloatArray, y: FloatArray) -> FloatArray:
    return np.abs(traj.position(t) - y)


def _bad_segments(
    traj: CubicHermite, knots: list[int], t: FloatArray, y: FloatArray, tol: FloatArray
) -> set[int]:
    """Segments (by index) with an inner sample beyond the tolerance."""
    over = np.setdiff1d(np.flatnonzero((_deviation(traj, t, y) > tol).any(axis=1)), knots)
    return {int(s) for s in np.searchsorted(knots, over) - 1}


def _enforce_positions(
    t: FloatArray,
    y: FloatArray,
    pos: FloatArray,
    vel: FloatArray,
    tol: FloatArray,
    knots: list[int],
    limits: JointLimits,
    names: tuple[str, ...],
) -> tuple[CubicHermite, list[int]]:
    """Split or stop the segments that leave the position limits (rule 3)."""
    stopped: set[int] = set()
    while True:
        v = vel[knots].copy()
        v[[i for i, k in enumerate(knots) if k in stopped]] = 0.0
        traj = CubicHermite(t[knots], pos[knots], v, joint_names=names)
        leave = np.flatnonzero((segment_extrema(traj, limits).position > _ACCEPT).any(axis=1))
        bad = {int(s) for s in leave}
        if stopped:  # a zero velocity changes the segments on both sides of its knot
            bad |= _bad_segments(traj, knots, t, y, tol)
        if not bad:
            return traj, knots
        new_knots = set(knots)
        before = len(stopped)
        for s in bad:
            a, b = knots[s], knots[s + 1]
            if b - a > 1:
                new_knots.add((a + b) // 2)
            else:
                stopped |= {a, b}
        if len(new_knots) == len(knots) and len(stopped) == before:
            return traj, knots  # cannot happen (see the module rules); never loop forever
        knots = sorted(new_knots)


def _stretch_adjacent(
    traj: CubicHermite, knots: list[int], limits: JointLimits
) -> tuple[CubicHermite, int]:
    """Lengthen, alone, each segment of adjacent samples beyond the limits (rule 4)."""
    need = segment_extrema(traj, limits).needed_stretch()
    bad = np.flatnonzero((need > _ACCEPT) & (np.diff(knots) == 1))
    if not bad.size:
        return traj, 0
    h = np.diff(traj.times)
    p, v = np.asarray(traj.positions), np.asarray(traj.velocities)
    done = 0
    for s in bad.tolist():
        factor = 1.0
        for _ in range(30):
            factor *= max(float(need[s]), 1.05)
            seg = CubicHermite([0.0, h[s] * factor], p[s : s + 2], v[s : s + 2])
            ext = segment_extrema(seg, _single(limits))
            need[s] = float(ext.needed_stretch()[0])
            if need[s] <= _ACCEPT and (ext.position <= _ACCEPT).all():
                h[s] *= factor
                done += 1
                break
    times = traj.start_time + np.concatenate(([0.0], np.cumsum(h)))
    return CubicHermite(times, p, v, joint_names=traj.joint_names), done


def _single(limits: JointLimits) -> JointLimits:
    """*limits* without joint names (for a segment built without them)."""
    return JointLimits(
        limits.position, limits.velocity, limits.acceleration, limits.jerk, joint_names=None
    )


def _scale_time(traj: CubicHermite, limits: JointLimits) -> tuple[CubicHermite, float]:
    """Uniform time scaling by the smallest factor that passes :func:`check` (rule 4)."""
    scale = 1.0
    for _ in range(60):
        need = float(segment_extrema(traj, limits).needed_stretch().max())
        if need <= _ACCEPT and check(traj, limits).ok:
            return traj, scale
        factor = max(need, 1.0 + 1e-9)
        t0 = traj.start_time
        traj = CubicHermite(
            t0 + (traj.times - t0) * factor,
            traj.positions,
            np.asarray(traj.velocities) / factor,
            joint_names=traj.joint_names,
        )
        scale *= factor
    raise InvalidInput("the recording could not be scaled into the limits")  # pragma: no cover


def fit_recording(
    times: ArrayLike,
    samples: ArrayLike,
    tolerance: ArrayLike,
    limits: JointLimits | None = None,
    *,
    joint_names: Sequence[str] | None = None,
) -> RecordingFit:
    """The fewest-knot trajectory within *tolerance* of every sample (see the module rules).

    Parameters
    ----------
    times : array_like, shape (N,)
        Sample times, s, strictly increasing; ``N >= 2``.
    samples : array_like, shape (N, J)
        Recorded positions, rad (within the position limits when *limits* are given).
    tolerance : float or array_like, shape (J,)
        Largest allowed ``|trajectory - sample|`` per joint, rad, > 0.
    limits : JointLimits, optional
        When given, the result passes :func:`check` against them (rules 3 and 4).
    joint_names : sequence of str, optional
        Names for the trajectory; default the limits' names, else ``("j0", ...)``.

    Returns
    -------
    RecordingFit

    Raises
    ------
    InvalidInput
        Bad shapes or values, times not strictly increasing, a non-positive tolerance,
        samples outside the position limits.
    """
    t = float_array(times, "times", ndim=1)
    y = float_array(samples, "samples", shape=(t.size, None))
    if t.size < 2:
        raise InvalidInput(f"a recording needs at least 2 samples, got {t.size}")
    step = np.diff(t)
    if (step <= 0).any():
        k = int(np.flatnonzero(step <= 0)[0])
        raise InvalidInput(
            f"times must be strictly increasing, but times[{k + 1}] = {float(t[k + 1])!r} <= "
            f"times[{k}] = {float(t[k])!r}",
            argument="times",
        )
    n_j = y.shape[1]
    if limits is not None and limits.n_joints != n_j:
        raise InvalidInput(
            f"samples has {n_j} joint columns but limits has {limits.n_joints} joints"
        )
    tol = joint_vector(tolerance, "tolerance", n_j)
    if not (tol > 0).all():
        raise InvalidInput(f"tolerance must be positive (rad), got {tol.tolist()}")
    names = joint_names_or_default(
        joint_names if joint_names is not None else (limits.joint_names if limits else None), n_j
    )
    if limits is not None:
        _within_position_limits(y, limits, names)  # the rows of samples are "positions"
    pos, vel = _smoothed(t, y, tol)
    if limits is not None:  # nearer the (inside) sample than before: still within tol
        pos = np.clip(pos, limits.lower, limits.upper)
    knots = _select(_Recording(t, y, pos, vel, tol, np.abs(y).max(axis=0)), limits)
    traj = CubicHermite(t[knots], pos[knots], vel[knots], joint_names=names)
    scale, stretched = 1.0, 0
    if limits is not None:
        traj, knots = _enforce_positions(t, y, pos, vel, tol, knots, limits, names)
        traj, stretched = _stretch_adjacent(traj, knots, limits)
        traj, scale = _scale_time(traj, limits)
    # where each sample is on the trajectory: knots map to knots, linear in between
    on_path = t.copy() if scale == 1.0 and not stretched else np.interp(t, t[knots], traj.times)
    deviation = _deviation(traj, on_path, y).max(axis=0)
    return RecordingFit(
        traj, np.asarray(knots, dtype=np.intp), int(t.size), deviation, scale, stretched, on_path
    )
