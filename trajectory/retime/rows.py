"""The velocity/acceleration problem along the path: node bounds and two-variable rows.

On a grid ``s_0 < … < s_N`` that contains every knot of the path, the unknowns are
``b_i = ṡ²(s_i)``; between grid points ``s̈`` is constant (``a_i = (b_{i+1} − b_i) / (2 Δs_i)``),
so ``b`` is linear in ``s`` and ``s(t)`` is piecewise quadratic in ``t``. The acceleration limit
is imposed at *both* ends of every interval with that interval's one-sided path derivatives
(the path's ``q''`` jumps at knots; the grid contains the knots, so no interval straddles
one), and at its midpoint for the three joints whose acceleration bulges most between the ends
(inside an interval ``q̈`` is a quadratic in ``s`` that leaves its chord by
``15 c3 Δs² s̈ λ(λ − 1)``: the joints with the largest ``|c3| / a_max``). The velocity limit is a
bound on each ``b_i``, tightened so that the linear ``b`` stays below ``v²/q'(s)²`` between grid
points as well (that function is convex almost everywhere; where the tightening would cost more
than 1% the interval gets exact rows instead). Each ``b_i`` also gets the bound its
acceleration rows imply on it alone (:func:`acceleration_bound`).

Rules: every row couples only ``b_i`` and ``b_{i+1}`` and is normalized to
``lower <= row <= 1``; the feasible set has a greatest element (the pointwise-largest profile),
so any solver that maximizes ``Σ b_i`` over these rows and bounds finds the time-optimal
profile (:mod:`trajectory.retime.lp`, :mod:`trajectory.retime.reach`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from trajectory.errors import Infeasible
from trajectory.retime import tuning
from trajectory.retime.grid import PathGrid

__all__ = [
    "SpeedProblem",
    "acc_row",
    "acceleration_bound",
    "build_problem",
    "lp_rows",
    "refined",
    "velocity_bounds",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SpeedProblem:
    """``max Σ b`` s.t. ``lower_r <= coeff[i, r] · (b_i, b_{i+1}) <= 1``, ``lbx <= b <= ubx``.

    Solvers work in scaled units (``b / scale``, the node bounds here; rows times ``scale``),
    so the numbers are of order one.

    Attributes
    ----------
    coeff : ndarray, shape (N, R, 2)
        Row coefficients on ``b_i`` and ``b_{i+1}`` per interval, in unscaled ``b``.
    lower : ndarray, shape (R,)
        Lower bound per row kind (``-1`` or ``-inf``); every upper bound is 1.
    lbx, ubx : ndarray, shape (N+1,)
        Node bounds (equal at the fixed ends).
    scale : float
        ``b = scale × solution``.
    """

    coeff: FloatArray
    lower: FloatArray
    lbx: FloatArray
    ubx: FloatArray
    scale: float


def lp_rows(
    grid: PathGrid,
    vmax: FloatArray,
    amax: FloatArray,
    acc_points: tuple[float, ...],
    vel_rows: NDArray[np.bool_],
    known: dict[float, tuple[FloatArray, FloatArray]] | None = None,
    vel_peaks: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Constraint rows of the LP, normalized to ``-1 <= row <= 1`` (or ``<= 1``).

    Per interval: for each fraction λ in ``acc_points`` and each joint, the acceleration
    ``(q'(s_λ) a_i + q''(s_λ) b(s_λ)) / amax`` with ``a_i = (b_{i+1} − b_i) / (2 Δs_i)`` and
    ``b(s_λ) = (1 − λ) b_i + λ b_{i+1}`` (one-sided at the ends); then velocity rows at the
    fractions ``tuning.VEL_ROW_POINTS`` for the tightest joint there,
    ``q'(s_λ)² ((1 − λ) b_i + λ b_{i+1}) / v² <= 1``, nonzero only in the intervals ``vel_rows``
    (elsewhere :func:`velocity_bounds` tightened the node bounds instead). ``known`` maps
    fractions to already evaluated ``(q', q'')``, each ``(N, J)``, ``vel_peaks`` is
    ``max_j (q'_j / v_j)²`` at ``tuning.VEL_POINTS`` ``(N, L)`` (both optional, to avoid
    evaluating twice). At interior
    fractions (``0 < λ < 1``) only the ``tuning.MID_JOINTS`` joints with the largest
    ``|c3| / a_max`` per interval get rows.

    Returns
    -------
    coeff : ndarray, shape (N, R, 2)
        Coefficients on ``b_i`` and ``b_{i+1}``; ``R = 2 J + min(J, tuning.MID_JOINTS) + 3`` for
        the default ``acc_points`` (``+ 0`` instead of ``+ 3`` when no interval needs velocity
        rows).
    lower : ndarray, shape (R,)
        Lower bound per row kind (``-1`` for acceleration rows, ``-inf`` for velocity rows).
    """
    n_j = grid.coef.shape[2]
    inv = (0.5 / grid.ds)[:, None]
    blocks = []
    for lam in acc_points:
        d1, d2 = known[lam] if known is not None and lam in known else grid.slopes(lam)
        q1, q2 = d1 / amax, d2 / amax
        if 0.0 < lam < 1.0 and n_j > tuning.MID_JOINTS:
            # Interior rows for the joints whose acceleration bulges most between the ends
            # (the bulge is 15 c3 Δs² s̈ / 4, the same s̈ for all joints: largest |c3| / a_max).
            # These rows are slots: row k of the interval holds its k-th such joint.
            bulge = np.abs(grid.c[:, 3]) / amax
            order = np.argsort(-bulge, axis=1)[:, : tuning.MID_JOINTS]
            q1 = np.take_along_axis(q1, order, axis=1)
            q2 = np.take_along_axis(q2, order, axis=1)
        on_bi = q2 * (1.0 - lam) - q1 * inv
        on_bi1 = q2 * lam + q1 * inv
        blocks.append(np.stack((on_bi, on_bi1), axis=-1))  # (N, J, 2)
    n_acc = sum(b.shape[1] for b in blocks)
    vel_points = tuning.VEL_ROW_POINTS if vel_rows.any() else ()  # no rows at all when none needed
    for lam in vel_points:
        if vel_peaks is not None:
            peak = vel_peaks[:, tuning.VEL_POINTS.index(lam)]
        else:
            peak = np.max((grid.slopes(lam)[0] / vmax) ** 2, axis=1)
        tight = np.where(vel_rows, peak, 0.0)  # 1 / w(λ) or 0
        blocks.append(np.stack((tight * (1.0 - lam), tight * lam), axis=-1)[:, None, :])
    coeff = np.concatenate(blocks, axis=1)
    lower = np.concatenate((np.full(n_acc, -1.0), np.full(len(vel_points), -np.inf)))
    return coeff, lower


def velocity_bounds(
    grid: PathGrid,
    vmax: FloatArray,
    d1: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], FloatArray]:
    """Node bounds on ``b`` that keep the velocity within its limit between grid points too.

    ``b`` is linear in ``s`` on an interval; the velocity bound ``w(s) = min_j v_j² / q'_j(s)²``
    is not (``1/q'²`` is convex almost everywhere), so the chord of ``w``'s node values rises
    above ``w``. Per interval, sampled at ``tuning.VEL_POINTS``: when the two node values are
    comparable (ratio below ``tuning.VEL_RATIO``) both are scaled by ``f = min_λ w(λ) / chord(λ)``;
    otherwise (e.g. next to a rest point, where ``w`` is huge) only the larger one is lowered
    until the chord to the smaller stays below ``w``. A node takes the smaller bound of its two
    intervals, so every ``b`` within the bounds stays below ``w`` at the sampled points. These
    are simple bounds: LP rows for this tripled the simplex iterations (measured).

    Returns
    -------
    ub : ndarray, shape (N+1,)
        Bounds on ``b`` (capped at ``tuning.SPEED_CAP²``).
    d1 : ndarray, shape (N+1, J)
        ``|q'|`` at the grid points.
    rows : ndarray of bool, shape (N,)
        Intervals where tightening the bounds would lose more than ``tuning.VEL_ROW_LOSS``: they
        keep ``w`` at their nodes and get exact velocity rows in the LP instead.
    peaks : ndarray, shape (N, L)
        ``max_j (q'_j / v_j)²`` at the fractions ``tuning.VEL_POINTS`` of every interval.

    ``d1`` (``|q'|`` at the grid points, ``(N+1, J)``) may be passed when already known.
    """
    if d1 is None:
        d1 = np.abs(np.concatenate((grid.slopes(0.0)[0], grid.slopes(1.0)[0][-1:])))
    cap = tuning.SPEED_CAP**2
    lam = np.asarray(tuning.VEL_POINTS)[None, :]
    inv_v = 1.0 / vmax
    # q'/v = (e0 + e1 λ + e2 λ²) / v at the fractions, (N, L, J), in place
    e0, e1, e2 = grid.in_interval[:3]
    lam3 = lam[:, :, None]
    qv = (e2 * inv_v)[:, None, :] * lam3
    qv += (e1 * inv_v)[:, None, :]
    qv *= lam3
    qv += (e0 * inv_v)[:, None, :]
    np.abs(qv, out=qv)
    peaks = np.max(qv, axis=2) ** 2  # (N, L)
    with np.errstate(divide="ignore"):
        # min_j (v_j / q'_j)² as 1 / max_j (q'_j / v_j)² (one division per point, not per joint)
        w = np.minimum(1.0 / np.max((d1 * inv_v) ** 2, axis=1), cap)
        w_in = np.minimum(1.0 / peaks, cap)  # (N, L)
    left, right = w[:-1], w[1:]
    chord = left[:, None] * (1.0 - lam) + right[:, None] * lam
    f = np.minimum(1.0, np.min(w_in / chord, axis=1))
    # Lower only the larger end, keeping the smaller: A' = min_λ (w(λ) − B λ) / (1 − λ).
    a_alt = np.min((w_in - right[:, None] * lam) / (1.0 - lam), axis=1)
    b_alt = np.min((w_in - left[:, None] * (1.0 - lam)) / lam, axis=1)
    lopsided = np.maximum(left, right) > tuning.VEL_RATIO * np.minimum(left, right)
    left_big = left >= right
    use_a = lopsided & left_big & (a_alt >= 0)
    use_b = lopsided & ~left_big & (b_alt >= 0)
    new_left = np.where(use_a, np.minimum(left, a_alt), np.where(use_b, left, f * left))
    new_right = np.where(use_b, np.minimum(right, b_alt), np.where(use_a, right, f * right))
    # Where this would cost more than tuning.VEL_ROW_LOSS of the bound, the interval keeps its node
    # values and gets exact LP rows instead (see lp_rows).
    rows = (new_left < (1.0 - tuning.VEL_ROW_LOSS) * left) | (
        new_right < (1.0 - tuning.VEL_ROW_LOSS) * right
    )
    new_left = np.where(rows, left, new_left)
    new_right = np.where(rows, right, new_right)
    ub = w.copy()
    ub[:-1] = np.minimum(ub[:-1], new_left)
    ub[1:] = np.minimum(ub[1:], new_right)
    return ub, d1, rows, peaks


def acceleration_bound(q1: FloatArray, q2: FloatArray, amax: FloatArray) -> FloatArray:
    """Largest ``b = ṡ²`` with some path acceleration ``a`` meeting every joint's limit.

    ``max b`` subject to ``|q1_j a + q2_j b| <= amax_j`` for all ``j`` (``a`` free) at each of
    ``M`` points: a 2-variable LP whose optimum is fixed by at most two of its constraints, so
    it is the smallest of the pairwise bounds ``(|α_j| + |α_k|) / |β_j α_k − β_k α_j|``
    (``α = q1 / amax``, ``β = q2 / amax``) and the single-joint bounds ``1 / |β_j|`` of joints
    with ``α_j = 0``.

    Parameters
    ----------
    q1, q2 : ndarray, shape (M, J)
        ``q'`` and ``q''`` of the path at the points.
    amax : ndarray, shape (J,)
        Acceleration limits, rad/s².

    Returns
    -------
    ndarray, shape (M,)
        The bounds (``inf`` where nothing bounds ``b``).

    Examples
    --------
    >>> acceleration_bound(np.array([[1.0, 0.0]]), np.array([[0.0, 2.0]]), np.array([1.0, 4.0]))
    array([2.])
    """
    alpha = q1 / amax
    beta = q2 / amax
    mag = np.abs(alpha)
    j, k = np.triu_indices(alpha.shape[1], 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        den = np.abs(beta[:, j] * alpha[:, k] - beta[:, k] * alpha[:, j])
        pair = np.where(den > 0, (mag[:, j] + mag[:, k]) / den, np.inf)
        single = np.where(mag == 0, 1.0 / np.abs(beta), np.inf)
    out = np.min(single, axis=1)
    if pair.shape[1]:
        out = np.minimum(out, np.min(pair, axis=1))
    return out


def acc_row(
    grid: PathGrid, amax: FloatArray, joint: NDArray[np.intp], lam: FloatArray
) -> FloatArray:
    """Acceleration row (on ``b_i``, ``b_{i+1}``) per interval for one joint at fraction λ."""
    d1, d2 = grid.slopes(lam)
    rows = np.arange(grid.ds.size)
    q1 = d1[rows, joint] / amax[joint]
    q2 = d2[rows, joint] / amax[joint]
    inv = 0.5 / grid.ds
    return np.stack((q2 * (1.0 - lam) - q1 * inv, q2 * lam + q1 * inv), axis=-1)


def build_problem(
    grid: PathGrid,
    vmax: FloatArray,
    amax: FloatArray,
    b_ends: tuple[float, float],
    joint_names: tuple[str, ...],
) -> SpeedProblem:
    """The rows and node bounds on the grid ``s`` (see the module notes).

    ``b_ends`` are ``(ṡ², ṡ²)`` at the start and the end. Raises :class:`Infeasible` when a
    boundary speed alone exceeds a velocity limit.
    """
    n_int = grid.ds.size
    segment = grid.segment
    d_start = grid.slopes(0.0)
    d_end = grid.slopes(1.0)
    d1 = np.abs(np.concatenate((d_start[0], d_end[0][-1:])))
    ub_b, d1, vel_rows, vel_peaks = velocity_bounds(grid, vmax, d1)
    _check_boundary(b_ends, ub_b, d1, vmax, joint_names)
    coeff, lower = lp_rows(
        grid,
        vmax,
        amax,
        tuning.ACC_POINTS,
        vel_rows,
        known={0.0: d_start, 1.0: d_end},
        vel_peaks=vel_peaks,
    )
    # The acceleration rows at both ends of every interval imply a bound on each b alone (the
    # largest b any path acceleration allows there): the same feasible set, but solvers start
    # nearer the optimum.
    ends = np.flatnonzero(np.diff(segment, append=-1) != 0)  # intervals ending at a knot
    bound = acceleration_bound(  # one call: start of every interval, then the knot ends
        np.concatenate((d_start[0], d_end[0][ends])),
        np.concatenate((d_start[1], d_end[1][ends])),
        amax,
    )
    ub_acc = np.append(bound[:n_int], np.inf)
    ub_acc[ends + 1] = np.minimum(ub_acc[ends + 1], bound[n_int:])
    scale = float(np.median(ub_b))
    lbx = np.zeros(n_int + 1)
    ubx = np.minimum(ub_b, ub_acc * (1.0 + tuning.BOUND_TOL)) / scale
    lbx[0] = ubx[0] = b_ends[0] / scale
    lbx[-1] = ubx[-1] = b_ends[1] / scale
    return SpeedProblem(coeff=coeff, lower=lower, lbx=lbx, ubx=ubx, scale=scale)


def _check_boundary(
    b_ends: tuple[float, float],
    ub_b: FloatArray,
    d1: FloatArray,
    vmax: FloatArray,
    joint_names: tuple[str, ...],
) -> None:
    """Raise Infeasible if a boundary path speed alone drives a joint past its velocity limit."""
    for name, bval, idx in (("start_speed", b_ends[0], 0), ("end_speed", b_ends[1], -1)):
        if bval > ub_b[idx] * (1 + tuning.BOUND_TOL):
            j = int(np.argmax(d1[idx] ** 2 * bval / vmax**2))
            where = "start" if idx == 0 else "end"
            raise Infeasible(
                f"{name}={np.sqrt(bval):.6g} drives joint {joint_names[j]!r} faster than its "
                f"velocity limit {vmax[j]:.6g} rad/s at the path's {where}",
                status="infeasible_boundary",
                binding=(f"{joint_names[j]} velocity at {where}",),
            )


def refined(
    problem: SpeedProblem,
    grid: PathGrid,
    vmax: FloatArray,
    amax: FloatArray,
    worst: tuple[NDArray[np.intp], FloatArray, FloatArray],
) -> SpeedProblem:
    """``problem`` with two more rows per interval where the exact check found the maxima.

    ``worst`` is :func:`trajectory.retime.exact.worst_factor`'s per-interval worst joint, the
    fraction where its acceleration peaks and the fraction where the velocity peaks: one more
    acceleration row for that joint there, and a velocity row (tightest joint) there.
    """
    worst_j, worst_lam, vel_lam = worst
    extra = acc_row(grid, amax, worst_j, worst_lam)
    qd = grid.slopes(vel_lam)[0]
    tight = np.max((qd / vmax) ** 2, axis=1)
    vrow = np.stack((tight * (1.0 - vel_lam), tight * vel_lam), axis=-1)
    return SpeedProblem(
        coeff=np.concatenate((problem.coeff, extra[:, None, :], vrow[:, None, :]), axis=1),
        lower=np.concatenate((problem.lower, [-1.0, -np.inf])),
        lbx=problem.lbx,
        ubx=problem.ubx,
        scale=problem.scale,
    )
