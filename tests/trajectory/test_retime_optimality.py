"""Optimality of ``retime``, each against a solve that shares no code with it.

- Knots mode, one rest-to-rest segment: the closed form ``T* = max_j max(1.5 D/V, √(6 D/A),
  ∛(12 D/J))`` (a rest-to-rest cubic peaks at 1.5 D/T in velocity, 6 D/T² in acceleration and
  has jerk 12 D/T³). Agreement within 1e-6 (IPOPT's tolerance and the final exact check).
- Knots mode, two segments ("c1": the durations and one speed factor of the interior knot
  velocity's direction): scipy's SLSQP on the same variables, with the cubic's velocity sampled
  at 64 points per segment and its end accelerations and jerk exact, from several starts.
  Sampling only relaxes the problem, so its best duration is a lower bound; knots mode must
  be within 0.1 % of it, above or (by the sampling) below.
- No ``fallback`` status and no stretch on seeded feasible cases (a fallback hides a solver
  that failed behind the feasible initial guess).
- Path mode: a time-optimal LP of our own (scipy's HiGHS, ``b = ṡ²`` on a fine grid, the
  path from scipy's CubicHermiteSpline, the limits at both ends of every interval),
  extrapolated to an infinitely fine grid: path mode's duration is within 0.5 % above it and
  not below it by more than 0.1 %.
- Path mode with a jerk limit: the final uniform stretch that makes the limits hold is at
  most 2 % (a loose NLP hides behind a large stretch), and the duration is never below the
  velocity/acceleration optimum (the fine-grid LP), which ignores jerk.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize, sparse
from scipy.interpolate import CubicHermiteSpline

import trajectory as tj
from tests._helpers import make_case, no_jerk

# ----------------------------------------------------------------------- knots: one segment


def _random_case(
    seed: int, n_knots: int, max_joints: int, low: tuple[float, float, float]
) -> tuple[np.ndarray, tj.JointLimits]:
    """Seeded waypoints ``(n_knots, J)`` and wide position limits; velocity, acceleration and
    (odd seeds) jerk limits drawn from ``low`` (each kind's lower end) up to 3, 10 and 80."""
    rng = np.random.default_rng(seed)
    n_j = int(rng.integers(1, max_joints + 1))
    wp = rng.uniform(-1.5, 1.5, (n_knots, n_j))
    limits = tj.JointLimits(
        np.tile([-10.0, 10.0], (n_j, 1)),
        rng.uniform(low[0], 3.0, n_j),
        rng.uniform(low[1], 10.0, n_j),
        jerk=rng.uniform(low[2], 80.0, n_j) if seed % 2 else None,
    )
    return wp, limits


def _one_segment_case(seed: int) -> tuple[np.ndarray, tj.JointLimits]:
    return _random_case(seed, 2, 3, (0.3, 0.5, 2.0))


def _closed_form(wp: np.ndarray, limits: tj.JointLimits) -> float:
    d = np.abs(wp[1] - wp[0])
    t = np.maximum(1.5 * d / limits.velocity, np.sqrt(6.0 * d / limits.acceleration))
    if limits.jerk is not None:
        t = np.maximum(t, np.cbrt(12.0 * d / limits.jerk))
    return float(t.max())


@pytest.mark.parametrize("seed", range(8))
def test_knots_one_segment_is_the_closed_form_minimum(seed: int) -> None:
    wp, limits = _one_segment_case(seed)
    result = tj.retime(tj.plan(wp, limits), limits, "knots")
    assert not result.stats.status.startswith("fallback"), result.stats
    assert result.duration == pytest.approx(_closed_form(wp, limits), rel=1e-6)


# ---------------------------------------------------------------------- knots: two segments

U = np.linspace(0.0, 1.0, 64)


def _segment_rows(
    p0: np.ndarray, p1: np.ndarray, v0: np.ndarray, v1: np.ndarray, t: float, lim: tj.JointLimits
) -> np.ndarray:
    """Constraint values ``>= 0`` of one cubic Hermite segment (own formulas)."""
    d = p1 - p0
    # velocity at fractions U: derivative of the Hermite basis, divided by T
    h00 = 6 * U**2 - 6 * U
    h10 = 3 * U**2 - 4 * U + 1
    h11 = 3 * U**2 - 2 * U
    vel = (h00[:, None] * (-d) + t * (h10[:, None] * v0 + h11[:, None] * v1)) / t
    a0 = (6 * d - t * (4 * v0 + 2 * v1)) / t**2
    a1 = (-6 * d + t * (2 * v0 + 4 * v1)) / t**2
    rows = [
        (1 - np.abs(vel) / lim.velocity).ravel(),
        1 - np.abs(a0) / lim.acceleration,
        1 - np.abs(a1) / lim.acceleration,
    ]
    if lim.jerk is not None:
        jerk = (12 * (p0 - p1) + 6 * t * (v0 + v1)) / t**3
        rows.append(1 - np.abs(jerk) / lim.jerk)
    return np.concatenate(rows)


def _two_segment_optimum(wp: np.ndarray, direction: np.ndarray, lim: tj.JointLimits) -> float:
    """min T1 + T2 over (T1, T2, σ ≥ 0), interior velocity σ · direction, rest at the ends."""
    zero = np.zeros(wp.shape[1])

    def rows(x: np.ndarray) -> np.ndarray:
        t1, t2, sigma = x
        vm = sigma * direction
        return np.concatenate(
            [
                _segment_rows(wp[0], wp[1], zero, vm, t1, lim),
                _segment_rows(wp[1], wp[2], vm, zero, t2, lim),
            ]
        )

    best = np.inf
    t_scale = _closed_form(wp[[0, 2]], lim) + _closed_form(wp[[0, 1]], lim)
    for f in (0.5, 1.0, 2.0):
        for sigma in (0.0, 0.5, 1.0, 2.0):
            res = optimize.minimize(
                lambda x: x[0] + x[1],
                np.array([f * t_scale, f * t_scale, sigma]),
                method="SLSQP",
                constraints=[{"type": "ineq", "fun": rows}],
                bounds=[(1e-3, None), (1e-3, None), (0.0, None)],
                options={"ftol": 1e-12, "maxiter": 500},
            )
            if res.success and rows(res.x).min() >= -1e-9:
                best = min(best, float(res.x[0] + res.x[1]))
    assert np.isfinite(best), "the oracle found no feasible point"
    return best


@pytest.mark.parametrize("seed", range(6))
def test_knots_two_segments_match_an_independent_optimizer(seed: int) -> None:
    wp, limits = _random_case(1000 + seed, 3, 2, (0.5, 1.0, 5.0))
    planned = tj.plan(wp, limits, tangents="catmull-rom")
    result = tj.retime(planned, limits, "knots")
    assert not result.stats.status.startswith("fallback"), result.stats
    direction = planned.velocities[1]
    oracle = _two_segment_optimum(wp, direction, limits)
    assert result.duration <= oracle * (1 + 1e-3), (result.duration, oracle)
    assert result.duration >= oracle * (1 - 1e-3), (result.duration, oracle)


@pytest.mark.parametrize("jerk", [False, True])
def test_knots_never_falls_back_or_stretches_on_seeded_feasible_cases(jerk: bool) -> None:
    for seed in range(30):
        wp, limits = make_case(seed)
        used = limits if jerk else no_jerk(limits)
        result = tj.retime(tj.plan(wp, used), limits, "knots", jerk=jerk)
        assert not result.stats.status.startswith("fallback"), (seed, result.stats)
        assert result.stats.stretch <= 1.0 + 1e-4, (seed, result.stats)


# ---------------------------------------------------------------------------- path mode


def fine_lp_duration(traj: tj.CubicHermite, limits: tj.JointLimits, n: int = 2000) -> float:
    """Time-optimal duration along the path of ``traj`` by our own LP (rest to rest).

    Variables ``b_i = ṡ²`` on a grid of ``n`` intervals plus the knots; per interval
    ``s̈ = (b_{i+1} − b_i) / (2 Δs)``; limits ``|q' ṡ| ≤ V`` at the points and
    ``|q' s̈ + q'' ṡ²| ≤ A`` at both ends of every interval (one-sided at the knots).
    Maximise Σ b; duration Σ 2 Δs / (√b_i + √b_{i+1}).
    """
    spline = CubicHermiteSpline(traj.times, traj.positions, traj.velocities)
    d1, d2 = spline.derivative(1), spline.derivative(2)
    s = np.unique(np.concatenate([np.linspace(traj.start_time, traj.end_time, n + 1), traj.times]))
    ds = np.diff(s)
    eps = 1e-9 * ds
    m = s.size
    vmax, amax = limits.velocity, limits.acceleration
    q1 = d1(s)
    with np.errstate(divide="ignore"):
        b_max = np.min(np.where(q1 != 0, (vmax / np.abs(q1)) ** 2, np.inf), axis=1)
    b_max = np.minimum(b_max, 1e9)
    rows, rhs = [], []
    n_i = ds.size
    i = np.arange(n_i)
    for side, at in ((0, s[:-1] + eps), (1, s[1:] - eps)):
        q1s, q2s = d1(at), d2(at)
        for j in range(traj.n_joints):
            # q' (b_{i+1} - b_i) / (2 ds) + q'' b_k, both signs
            coef_next = q1s[:, j] / (2 * ds)
            data_next = coef_next + (q2s[:, j] if side == 1 else 0.0)
            data_prev = -coef_next + (q2s[:, j] if side == 0 else 0.0)
            a = sparse.csr_matrix(
                (
                    np.concatenate([data_prev, data_next]),
                    (np.concatenate([i, i]), np.concatenate([i, i + 1])),
                ),
                shape=(n_i, m),
            )
            rows += [a, -a]
            rhs += [np.full(n_i, amax[j]), np.full(n_i, amax[j])]
    bounds = np.c_[np.zeros(m), b_max]
    bounds[0, 1] = bounds[-1, 1] = 0.0
    res = optimize.linprog(
        -np.ones(m),
        A_ub=sparse.vstack(rows),
        b_ub=np.concatenate(rhs),
        bounds=bounds,
        method="highs",
    )
    assert res.status == 0, res.message
    b = np.maximum(res.x, 0.0)
    return float(np.sum(2 * ds / (np.sqrt(b[:-1]) + np.sqrt(b[1:]))))


def lp_optimum(traj: tj.CubicHermite, limits: tj.JointLimits, n: int = 800) -> float:
    """:func:`fine_lp_duration` extrapolated to an infinitely fine grid: its error falls as
    1/N (s̈ constant per interval), so ``2 T(2n) − T(n)`` (Richardson)."""
    return 2.0 * fine_lp_duration(traj, limits, 2 * n) - fine_lp_duration(traj, limits, n)


def _path_case(seed: int) -> tuple[tj.CubicHermite, tj.JointLimits]:
    wp, limits = make_case(seed)
    planned = tj.plan(wp, limits, tangents="c2")
    v = tj.tangents(planned.times, planned.positions, "c2")
    return tj.CubicHermite(planned.times, planned.positions, v), limits


@pytest.mark.parametrize("seed", [0, 4, 7])
def test_path_mode_is_within_half_a_percent_of_the_lp_optimum(seed: int) -> None:
    traj, limits = _path_case(seed)
    lim = no_jerk(limits)
    ours = tj.retime(traj, lim, "path")
    optimum = lp_optimum(traj, lim)
    assert ours.duration >= optimum * (1 - 1e-3), (ours.duration, optimum)
    assert ours.duration <= optimum * (1 + 5e-3), (ours.duration, optimum)


@pytest.mark.parametrize("seed", [0, 3, 8])
def test_path_jerk_stretch_is_bounded_and_never_beats_the_lp(seed: int) -> None:
    traj, limits = _path_case(seed)
    result = tj.retime(traj, limits, "path", gridpoints=100)
    assert 1.0 <= result.stats.stretch <= 1.02, result.stats
    bound = lp_optimum(traj, no_jerk(limits))
    assert result.duration >= bound * (1 - 1e-3), (result.duration, bound)
