"""Knots mode against oracles that share none of its code (issue 15, the knots mutation run).

- Two segments: scipy's SLSQP on the durations (and, ``"c1"``, the interior speed factor)
  with the limits written here from the textbook Hermite cubic (numpy polynomials, the
  velocity's extremum by its vertex), from the input's timing and from stretched starts; the
  knots result, and the barrier method on the same problem, are as fast within a stated share
  and never slower by more.
- One segment at rest at both ends: the closed form ``T = max(3Δ/(2V), √(6Δ/A), ∛(12Δ/J))``.

Position limits are wide (the conservative Bézier-hull rows of ``"c1"`` never bind), so
the oracle's feasible set is the NLP's.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.optimize import minimize

import trajectory as tj
from tests.trajectory._knots import knots_problem
from trajectory.retime import SolverCache, knots_ipm

#: The knots result is within this share of scipy's optimum (both stop at a KKT tolerance).
SAME_OPTIMUM = 1e-5


def _cubic(p0: np.ndarray, p1: np.ndarray, v0: np.ndarray, v1: np.ndarray, t: np.ndarray) -> Any:
    """Power-basis coefficients ``c0..c3`` of the Hermite cubics on ``[0, t]`` (the textbook
    form: positions and velocities at both ends; arrays broadcast)."""
    d = p1 - p0
    return p0, v0, (3 * d / t - 2 * v0 - v1) / t, (-2 * d / t + v0 + v1) / t**2


def _position_margins(
    p: np.ndarray, v: np.ndarray, durations: np.ndarray, limits: tj.JointLimits
) -> np.ndarray:
    """The position limits' margins of the spline at both roots of each segment's velocity
    (clipped to the segment; a complex pair's real part), the extrema of the cubic."""
    lower, upper = np.asarray(limits.lower), np.asarray(limits.upper)
    t = durations[:, None]
    c0, c1, c2, c3 = _cubic(p[:-1], p[1:], v[:-1], v[1:], t)
    root = np.sqrt(np.maximum(4 * c2**2 - 12 * c3 * c1, 0.0))
    out = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for sign in (-1.0, 1.0):
            tr = np.clip(np.where(c3 != 0, (-2 * c2 + sign * root) / (6 * c3), 0.0), 0.0, t)
            pos = c0 + c1 * tr + c2 * tr**2 + c3 * tr**3
            out += [(upper - pos).ravel(), (pos - lower).ravel()]
    return np.concatenate(out)


def _margins(
    p: np.ndarray, v: np.ndarray, durations: np.ndarray, limits: tj.JointLimits
) -> np.ndarray:
    """Every limit's margin (>= 0 when within) of the Hermite spline with knot positions
    ``p`` (K, J), velocities ``v`` (K, J) and ``durations`` (K-1,): acceleration at both ends
    of each segment (it is linear), jerk (constant) when limited, and velocity at both ends
    and at the vertex of its parabola (clipped to the segment)."""
    vmax, amax = np.asarray(limits.velocity), np.asarray(limits.acceleration)
    t = durations[:, None]
    _c0, c1, c2, c3 = _cubic(p[:-1], p[1:], v[:-1], v[1:], t)
    acc = np.stack((2 * c2, 2 * c2 + 6 * c3 * t))
    out = [(amax - np.abs(acc)).ravel()]
    if limits.jerk is not None:
        out.append((np.asarray(limits.jerk) - np.abs(6 * c3)).ravel())
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.clip(np.where(c3 != 0, -c2 / (3 * c3), 0.0), 0.0, t)
    for tv in (np.zeros_like(t), t, vertex):
        vel = c1 + 2 * c2 * tv + 3 * c3 * tv**2
        out += [(vmax - vel).ravel(), (vmax + vel).ravel()]
    return np.concatenate(out)


def _best_by_scipy(
    fun: Any, cons: Any, starts: list[np.ndarray], bounds: list[tuple[float, float | None]]
) -> float:
    """The smallest objective of SLSQP's feasible answers from ``starts``."""
    best = np.inf
    for x0 in starts:
        res = minimize(
            fun,
            x0,
            method="SLSQP",
            bounds=bounds,
            constraints=[{"type": "ineq", "fun": cons}],
            options={"maxiter": 500, "ftol": 1e-12},
        )
        if np.min(cons(res.x)) >= -1e-9:
            best = min(best, float(fun(res.x)))
    assert np.isfinite(best), "scipy found no feasible point"
    return best


def _case(seed: int, jerk: bool) -> tuple[tj.CubicHermite, tj.JointLimits]:
    rng = np.random.default_rng(seed)
    n_j = int(rng.integers(1, 4))
    limits = tj.JointLimits(
        np.tile([-10.0, 10.0], (n_j, 1)),
        rng.uniform(0.5, 3.0, n_j),
        rng.uniform(1.0, 10.0, n_j),
        jerk=rng.uniform(1.0, 8.0, n_j) if jerk else None,  # low enough to bind
    )
    wp = rng.uniform(-1.5, 1.5, (3, n_j))
    traj = tj.plan(wp, limits, tangents="catmull-rom")
    if seed % 4 >= 2:
        # moving at both ends (kept as given): the end knots' speed factors are fixed at 1
        vel = traj.velocities.copy()
        vel[[0, -1]] = rng.uniform(-0.3, 0.3, (2, n_j)) * np.asarray(limits.velocity)
        traj = tj.CubicHermite(traj.times * 2.0, wp, vel)
    return traj, limits


def _scipy_c1(traj: tj.CubicHermite, limits: tj.JointLimits) -> float:
    p, d = traj.positions, traj.velocities

    def vel(x: np.ndarray) -> np.ndarray:
        v = d.copy()
        v[1] = x[2] * d[1]
        return v

    def fun(x: np.ndarray) -> float:
        return float(x[0] + x[1])

    def cons(x: np.ndarray) -> np.ndarray:
        return _margins(p, vel(x), x[:2], limits)

    t0 = np.diff(traj.times)
    starts = [np.array([*t0 * c, 1.0 / c]) for c in (1.0, 1.5, 3.0)]
    starts += [np.array([*t0 * 0.5, 1.0]), np.array([t0.sum() / 2, t0.sum() / 2, 0.5])]
    return _best_by_scipy(fun, cons, starts, [(1e-3, None), (1e-3, None), (0.0, None)])


def _c2_middle(p: np.ndarray, v0: np.ndarray, v2: np.ndarray, t1: float, t2: float) -> np.ndarray:
    """The interior velocity that makes acceleration continuous (solved here from a(T) of the
    first cubic = a(0) of the second, linear in it)."""
    # a1(T1) = (-6 d1/T1 + 2 v0 + 4 v1) / T1, a2(0) = (6 d2/T2 - 4 v1 - 2 v2) / T2
    d1, d2 = p[1] - p[0], p[2] - p[1]
    rhs = 6 * d2 / t2**2 - 2 * v2 / t2 + 6 * d1 / t1**2 - 2 * v0 / t1
    return rhs / (4 / t1 + 4 / t2)


def _scipy_c2(traj: tj.CubicHermite, limits: tj.JointLimits, position: bool = False) -> float:
    p, d = traj.positions, traj.velocities

    def vel(x: np.ndarray) -> np.ndarray:
        v = d.copy()
        v[1] = _c2_middle(p, d[0], d[2], x[0], x[1])
        return v

    def fun(x: np.ndarray) -> float:
        return float(x[0] + x[1])

    def cons(x: np.ndarray) -> np.ndarray:
        out = _margins(p, vel(x), x, limits)
        return np.concatenate((out, _position_margins(p, vel(x), x, limits))) if position else out

    t0 = np.diff(traj.times)
    # a start within the dynamic limits: the input's durations stretched until the C2
    # spline on them passes them (a uniform stretch does not move its positions)
    c = 1.0
    while np.min(_margins(p, vel(t0 * c), t0 * c, limits)) < 0:
        c *= 1.5
    starts = [t0 * c * f for f in (1.0, 2.0)] + [np.full(2, t0.sum() * c)]
    return _best_by_scipy(fun, cons, starts, [(1e-3, None), (1e-3, None)])


def _assert_same_optimum(duration: float, best: float) -> None:
    """Not slower than scipy's optimum by more than the tolerance, nor faster (a faster
    answer would break a limit the oracle holds)."""
    assert duration <= best * (1 + SAME_OPTIMUM), (duration, best)
    assert duration >= best * (1 - SAME_OPTIMUM), (duration, best)


@pytest.mark.parametrize("seed", range(8))
def test_two_segments_c1_as_fast_as_scipys_optimum(seed: int) -> None:
    traj, limits = _case(1500 + seed, jerk=seed % 2 == 1)
    best = _scipy_c1(traj, limits)
    result = tj.retime(traj, limits, "knots", continuity="c1", cache=SolverCache())
    assert not result.stats.status.startswith("fallback"), result.stats.status
    assert isinstance(result.trajectory, tj.CubicHermite)
    assert tj.check(result.trajectory, limits).ok
    _assert_same_optimum(result.duration, best)


@pytest.mark.parametrize("seed", range(8))
def test_two_segments_c1_barrier_as_fast_as_scipys_optimum(seed: int) -> None:
    # The barrier method directly (retime uses it from tuning.KNOTS_BARRIER_FROM
    # segment-joints on): the same optimum on the small problem.
    traj, limits = _case(1500 + seed, jerk=seed % 2 == 1)
    best = _scipy_c1(traj, limits)

    problem = knots_problem(traj, limits)
    sol = knots_ipm.solve_knots_c1(problem)
    assert sol.success, sol.status
    _assert_same_optimum(float(sol.durations.sum()), best)
    np.testing.assert_array_equal(sol.velocities[[0, -1]], traj.velocities[[0, -1]])
    # the interior velocity keeps its direction: a non-negative multiple of the input's
    ratio = sol.velocities[1] / np.where(traj.velocities[1] != 0, traj.velocities[1], 1.0)
    moving = traj.velocities[1] != 0
    assert np.all(ratio[moving] >= 0)
    np.testing.assert_allclose(ratio[moving], ratio[moving][0], rtol=1e-12)
    t = np.concatenate(([0.0], np.cumsum(sol.durations)))
    result = tj.CubicHermite(t, traj.positions, sol.velocities)
    assert tj.check(result, limits).worst().ratio <= 1 + 1e-7


@pytest.mark.parametrize("seed", range(8))
def test_two_segments_c2_as_fast_as_scipys_optimum(seed: int) -> None:
    traj, limits = _case(1600 + seed, jerk=seed % 2 == 1)
    best = _scipy_c2(traj, limits)
    result = tj.retime(traj, limits, "knots", continuity="c2", cache=SolverCache())
    assert not result.stats.status.startswith("fallback"), result.stats.status
    out = result.trajectory
    assert isinstance(out, tj.CubicHermite)
    assert tj.check(out, limits).ok
    _assert_same_optimum(result.duration, best)
    # the end velocities as given (up to the final stretch's factor, 1 + 1e-9 or so); C2 at
    # the interior knot: the oracle's own interior velocity on the result's durations
    np.testing.assert_allclose(
        out.velocities[[0, -1]], traj.velocities[[0, -1]], rtol=10 * result.stats.stretch - 10
    )
    h = np.diff(out.times)
    v1 = _c2_middle(out.positions, out.velocities[0], out.velocities[2], h[0], h[1])
    np.testing.assert_allclose(out.velocities[1], v1, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_one_segment_at_rest_takes_the_closed_form_time(seed: int) -> None:
    rng = np.random.default_rng(1700 + seed)
    n_j = int(rng.integers(1, 4))
    jerk = seed % 2 == 1
    vmax, amax = rng.uniform(0.5, 3.0, n_j), rng.uniform(1.0, 10.0, n_j)
    jmax = rng.uniform(5.0, 80.0, n_j)
    limits = tj.JointLimits(
        np.tile([-10.0, 10.0], (n_j, 1)), vmax, amax, jerk=jmax if jerk else None
    )
    # short moves (an optimum under 1 s) and long ones, from a start time that is not 0
    reach = 0.05 if seed < 3 else 5.0
    wp = rng.uniform(-reach, reach, (2, n_j))
    names = tuple(f"j{j}" for j in range(n_j))
    traj = tj.CubicHermite([3.0, 53.0], wp, np.zeros((2, n_j)), joint_names=names)
    d = np.abs(wp[1] - wp[0])
    # v peaks at the middle, 3Δ/(2T); |a| peaks at the ends, 6Δ/T²; jerk is 12Δ/T³
    need = [1.5 * d / vmax, np.sqrt(6 * d / amax)] + ([np.cbrt(12 * d / jmax)] if jerk else [])
    expected = float(np.max(need))
    assert (expected < 1.0) == (seed < 3)
    result = tj.retime(traj, limits, "knots", cache=SolverCache())
    assert result.duration == pytest.approx(expected, rel=1e-8)  # check()'s tolerance
    out = result.trajectory
    assert isinstance(out, tj.CubicHermite)
    assert tj.check(out, limits).ok
    assert out.times[0] == 3.0
    assert out.joint_names == names
    np.testing.assert_array_equal(out.positions, wp)


@pytest.mark.parametrize("seed", [15, 17, 20, 38])
def test_two_segments_c2_on_the_position_limits_as_fast_as_scipys_optimum(seed: int) -> None:
    # The interior waypoint near a position limit, where the optimum of the C2 spline is
    # held by the limit (the NLP's exact Lukács rows): scipy with the cubic's extrema.
    rng = np.random.default_rng(seed)
    n_j = int(rng.integers(1, 3))
    limits = tj.JointLimits(
        np.tile([-1.0, 1.0], (n_j, 1)), rng.uniform(0.5, 3, n_j), rng.uniform(1, 10, n_j)
    )
    wp = rng.uniform(-0.9, 0.9, (3, n_j))
    wp[1] = np.sign(wp[1]) * rng.uniform(0.9, 0.99, n_j)
    traj = tj.plan(wp, limits, tangents="c2")
    best = _scipy_c2(traj, limits, position=True)
    assert best > _scipy_c2(traj, limits) * (1 + 1e-4)  # the position limit binds
    result = tj.retime(traj, limits, "knots", continuity="c2", cache=SolverCache())
    assert result.stats.status == "Solve_Succeeded"
    assert isinstance(result.trajectory, tj.CubicHermite)
    assert tj.check(result.trajectory, limits).ok
    _assert_same_optimum(result.duration, best)


def test_two_segments_c2_that_leave_the_limits_at_every_timing_are_refused() -> None:
    # At rest at both ends, the C2 spline's shape depends only on the ratio of the two
    # durations (a uniform stretch keeps its positions): the oracle scans that ratio.
    rng = np.random.default_rng(10)
    n_j = int(rng.integers(1, 3))
    limits = tj.JointLimits(
        np.tile([-1.0, 1.0], (n_j, 1)), rng.uniform(0.5, 3, n_j), rng.uniform(1, 10, n_j)
    )
    wp = rng.uniform(-0.9, 0.9, (3, n_j))
    wp[1] = np.sign(wp[1]) * rng.uniform(0.9, 0.99, n_j)
    traj = tj.plan(wp, limits, tangents="c2")
    np.testing.assert_array_equal(traj.velocities[[0, -1]], 0.0)
    for r in np.geomspace(1e-3, 1e3, 2001):
        durations = np.array([r, 1.0])
        v = np.zeros_like(wp)
        v[1] = _c2_middle(wp, v[0], v[2], r, 1.0)
        assert np.min(_position_margins(wp, v, durations, limits)) < 0, r
    with pytest.raises(tj.Infeasible, match="no timing found keeps the C2 spline") as err:
        tj.retime(traj, limits, "knots", continuity="c2", cache=SolverCache())
    assert err.value.status == "position_limit"
    # the binding: the violations of the C2 spline on the input's durations (the oracle's
    # interior velocity)
    v = np.zeros_like(wp)
    h = np.diff(traj.times)
    v[1] = _c2_middle(wp, v[0], v[2], h[0], h[1])
    spline = tj.CubicHermite(traj.times, wp, v)
    violations = tj.check(spline, limits).violations
    own = tuple(f"{e.joint} {e.quantity.value} at t={e.time:.6g}" for e in violations)
    assert own
    assert err.value.binding == own
