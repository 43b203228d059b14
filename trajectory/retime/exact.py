"""The exact check of a velocity/acceleration profile, and its uniform stretch.

Rules: the maxima are exact per interval, nothing is sampled for acceleration (a quadratic in
the interval fraction λ, checked at both ends and its vertex) and velocity is checked at the
roots of its derivative (a quintic's extrema) plus a guard sub-grid; what the check finds above
the limits is removed by slowing the whole profile uniformly (``b → b / c²`` scales velocity by
``1/c`` and acceleration by ``1/c²``), so the returned profile meets every limit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from trajectory.errors import Infeasible
from trajectory.retime import tuning
from trajectory.retime.grid import PathGrid
from trajectory.retime.profile import PathProfile

__all__ = ["profile_from_b", "worst_factor"]

FloatArray = NDArray[np.float64]


def worst_factor(
    grid: PathGrid, b: FloatArray, a: FloatArray, vmax: FloatArray, amax: FloatArray
) -> tuple[float, NDArray[np.intp], FloatArray, FloatArray]:
    """Uniform slow-down factor c ≥ 0 making the piecewise-constant-s̈ profile exact.

    Also returns, per interval, the joint with the largest acceleration ratio and the fraction
    λ where it peaks (the vertex when inside, else 0.5), and the fraction where the velocity
    ratio peaks.

    Acceleration inside interval i: ``q̈(λ) = q'(s) a_i + q''(s) b(s)`` with ``b`` linear in λ —
    a quadratic in λ ∈ [0, 1] (q' quadratic, q'' linear in s): checked at both ends and at the
    vertex. Velocity ``q'(s)² b(s)``, a quintic in λ: checked at the roots of its derivative
    and both ends (and on a sub-grid).
    """
    e0, e1, e2, f0, f1 = grid.in_interval
    bi = b[:-1, None]
    db = (b[1:] - b[:-1])[:, None]
    ai = a[:, None]
    # q̈(λ) = ai (e0 + e1 λ + e2 λ²) + (f0 + f1 λ)(bi + db λ) = A0 + A1 λ + A2 λ²
    a0 = ai * e0 + f0 * bi
    a1 = ai * e1 + f0 * db + f1 * bi
    a2 = ai * e2 + f1 * db
    acc_end = np.maximum(np.abs(a0), np.abs(a0 + a1 + a2))
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = -a1 / (2 * a2)
    inside = (lam > 0) & (lam < 1) & np.isfinite(lam)
    lam = np.where(inside, lam, 0.0)
    vert = np.where(inside, np.abs(a0 + lam * (a1 + lam * a2)), 0.0)
    acc_all = np.maximum(acc_end, vert) / amax
    acc_ratio = float(np.max(acc_all))
    worst_j = np.argmax(np.where(inside, vert / amax, 0.0), axis=1)
    rows = np.arange(worst_j.size)
    worst_lam = np.where(inside[rows, worst_j], lam[rows, worst_j], 0.5)
    vel_ratio, vel_lam = _velocity_peaks(e0, e1, e2, bi, db, vmax)
    return (
        max(vel_ratio, float(np.sqrt(max(acc_ratio, 0.0)))),
        worst_j,
        worst_lam,
        vel_lam,
    )


def _velocity_peaks(
    e0: FloatArray, e1: FloatArray, e2: FloatArray, bi: FloatArray, db: FloatArray, vmax: FloatArray
) -> tuple[float, FloatArray]:
    """The largest velocity ratio, and per interval the fraction where its ratio peaks.

    The squared ratio ``g(λ) = (q'(λ)/v)² b(λ)`` (``q' = e0 + e1 λ + e2 λ²``, ``b = bi + db λ``,
    ``(N, J)`` and ``(N, 1)``) is a quintic in λ; its interior extrema are where ``q' = 0`` (a
    minimum) or ``2 q'_λ b + q' b_λ = 0``, a quadratic in λ:
    ``5 e2 db λ² + (3 e1 db + 4 e2 bi) λ + (2 e1 bi + e0 db) = 0``. g is evaluated at those roots
    (in [0, 1]) and on a sub-grid that includes both ends (a guard should a root be lost to
    rounding), for every joint whose bound ``(|e0| + |e1| + |e2|)² max(b) / v²`` reaches the
    interval's largest end value (the others cannot hold the interval's peak).
    """
    inv_v = 1.0 / vmax
    b_end = bi + db
    g_ends = np.maximum(
        (e0 * inv_v) ** 2 * np.maximum(bi, 0.0),
        ((e0 + e1 + e2) * inv_v) ** 2 * np.maximum(b_end, 0.0),
    )
    bound = ((np.abs(e0) + np.abs(e1) + np.abs(e2)) * inv_v) ** 2 * np.maximum(
        np.maximum(bi, b_end), 0.0
    )
    floor = np.max(g_ends, axis=1, keepdims=True)
    ii, jj = np.nonzero(bound * (1.0 + 1e-9) >= floor)  # row-major: sorted by interval
    e0, e1, e2 = e0[ii, jj][:, None], e1[ii, jj][:, None], e2[ii, jj][:, None]
    bi, db = bi[ii], db[ii]
    lam_v = np.linspace(0.0, 1.0, tuning.VEL_SUBSAMPLES + 1)[None, :]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        qa = 5.0 * e2 * db
        qb = 3.0 * e1 * db + 4.0 * e2 * bi
        qc = 2.0 * e1 * bi + e0 * db
        disc = np.sqrt(np.maximum(qb * qb - 4.0 * qa * qc, 0.0))
        qq = -0.5 * (qb + np.where(qb >= 0.0, disc, -disc))
        roots = np.concatenate((qq / qa, qc / qq, -qc / qb), axis=1)  # the last if qa = 0
    roots = np.where(np.isfinite(roots) & (roots > 0.0) & (roots < 1.0), roots, 0.0)
    lam_all = np.concatenate((np.broadcast_to(lam_v, (ii.size, lam_v.shape[1])), roots), axis=1)
    qd = (e0 + lam_all * (e1 + lam_all * e2)) / vmax[jj][:, None]
    bl = np.maximum(bi + lam_all * db, 0.0)
    vel = qd * qd * bl  # (K, L), squared ratios of the candidate (interval, joint) pairs
    peak = np.max(vel, axis=1)
    starts = np.flatnonzero(np.diff(ii, prepend=-1))
    best = np.maximum.reduceat(peak, starts)  # every interval has a candidate (its end peak)
    # The first candidate (lowest joint) at its interval's peak, and its first peak fraction.
    at_peak = np.flatnonzero(peak == best[ii])
    first = at_peak[np.flatnonzero(np.diff(ii[at_peak], prepend=-1))]
    vel_lam = lam_all[first, np.argmax(vel[first], axis=1)]
    return float(np.sqrt(np.max(best))), vel_lam


def profile_from_b(
    s: FloatArray, segment: NDArray[np.intp], b: FloatArray, ds: FloatArray, c: float
) -> tuple[PathProfile, float]:
    """Turn an LP solution into a profile slowed uniformly by ``c`` (so exact limits hold)."""
    a = (b[1:] - b[:-1]) / (2.0 * ds)
    b = b / c**2
    a = a / c**2
    sd = np.sqrt(b)
    denom = sd[:-1] + sd[1:]
    if np.any(denom <= 0):
        i = int(np.flatnonzero(denom <= 0)[0])
        raise Infeasible(
            f"the path speed is zero at two consecutive grid points (s = {s[i]:.6g} and "
            f"{s[i + 1]:.6g}): a constant path acceleration cannot leave a stop within one grid "
            "interval; use more gridpoints (at least two intervals per segment that starts and "
            "ends at rest)",
            status="stalled",
            binding=(f"path speed at s={s[i]:.6g}",),
        )
    h = 2.0 * ds / denom
    return PathProfile(s=s, segment=segment, sd=sd, sdd=a, h=h, jerk_profile=False), c
