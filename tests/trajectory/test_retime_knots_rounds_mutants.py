"""Knots mode's control flow (issue 15, the knots mutation run): the fallback to the guess when
IPOPT fails, the hull rows forced on the segments a first solution takes outside the position
limits (with a repeated waypoint, so that distinct segments and segments differ), and one
distinct segment after repeated waypoints."""

from __future__ import annotations

import numpy as np
import pytest

import trajectory as tj
from tests.trajectory._knots import knots_problem
from trajectory.retime import SolverCache, knots_ipm, tuning
from trajectory.retime import knots as knots_mode


def _near_the_limits(seed: int) -> tuple[tj.CubicHermite, tj.JointLimits]:
    """Catmull-Rom tangents through waypoints at and near the upper limit, one waypoint
    repeated: the guess's Bézier hull leaves the limits on some segments (no hull rows
    there), so a first solution can bulge out of them."""
    rng = np.random.default_rng(seed)
    n_j, n_k = int(rng.integers(1, 3)), int(rng.integers(4, 7))
    limits = tj.JointLimits(
        np.tile([-1.0, 1.0], (n_j, 1)), rng.uniform(0.5, 3, n_j), rng.uniform(1, 10, n_j)
    )
    wp = rng.uniform(-1, 1, (n_k, n_j))
    wp[rng.random(wp.shape) < 0.3] = 0.999
    k = int(rng.integers(1, n_k - 1))
    wp = np.insert(wp, k, wp[k], axis=0)
    return tj.plan(wp, limits, tangents="catmull-rom"), limits


@pytest.mark.parametrize("seed", [74, 120, 223])
def test_a_segment_that_leaves_the_limits_gets_its_hull_rows(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    planned, limits = _near_the_limits(seed)
    assert np.any(np.diff(planned.times) == 0)  # a zero-length segment
    assert tj.check(planned, limits).ok
    forced: list[np.ndarray] = []
    solve = knots_mode._solve

    def spy(problem: object, force: np.ndarray, cache: SolverCache) -> object:
        forced.append(force.copy())
        return solve(problem, force, cache)  # type: ignore[arg-type]

    monkeypatch.setattr(knots_mode, "_solve", spy)
    result = tj.retime(planned, limits, "knots", continuity="c1", cache=SolverCache())
    # the second round forced hull rows on a distinct segment the first solution left by
    assert len(forced) == 2, len(forced)
    assert not forced[0].any()
    assert forced[1].any()
    n_distinct = int(np.sum(np.diff(planned.times) > 0))
    assert forced[1].shape == (n_distinct, planned.positions.shape[1])
    out = result.trajectory
    assert isinstance(out, tj.CubicHermite)
    assert result.stats.status == "Solve_Succeeded"
    assert tj.check(out, limits).ok
    assert result.duration < planned.duration
    assert result.mode == "knots"
    # the forced segments' Bézier control points are within the limits
    h = np.diff(out.times)
    seg = np.flatnonzero(h > 0)
    p, v = out.positions, out.velocities
    inner = np.stack(
        (p[seg] + h[seg, None] * v[seg] / 3, p[seg + 1] - h[seg, None] * v[seg + 1] / 3)
    )
    on = np.broadcast_to(forced[1], inner.shape)
    assert np.all(inner[on] <= 1.0 + 1e-9)
    assert np.all(inner[on] >= -1.0 - 1e-9)
    np.testing.assert_array_equal(np.diff(out.times) == 0, np.diff(planned.times) == 0)


def test_an_ipopt_failure_returns_the_guess_as_a_fallback(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A real IPOPT failure (an iteration cap of 2) on a feasible plan: the plan itself
    # comes back, unstretched, and the status says so.
    monkeypatch.setitem(tuning.KNOT_IPOPT, "max_iter", 2)
    rng = np.random.default_rng(3)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0)
    planned = tj.plan(rng.uniform(-2, 2, (6, 2)), limits)
    result = tj.retime(planned, limits, "knots", continuity="c1", cache=SolverCache())
    assert result.stats.status == "fallback: Maximum_Iterations_Exceeded"
    assert result.stats.solver == "ipopt"
    assert result.stats.iterations == 2
    assert result.stats.stretch == 1.0
    assert result.duration == planned.duration
    out = result.trajectory
    assert isinstance(out, tj.CubicHermite)
    np.testing.assert_array_equal(out.times, planned.times)
    np.testing.assert_array_equal(out.velocities, planned.velocities)


def test_one_distinct_segment_after_repeated_waypoints_keeps_them() -> None:
    # Waypoints 0..3 equal: one distinct segment, three zero-length ones before it. Oracle:
    # the closed form of one segment at rest, T = max(3Δ/(2V), √(6Δ/A)).
    wp = np.array([[0.9], [0.9], [0.9], [0.9], [-0.4]])
    limits = tj.JointLimits([[-1.0, 1.0]], 2.0, 5.0)
    traj = tj.CubicHermite([0.0, 0.0, 0.0, 0.0, 4.0], wp, np.zeros((5, 1)))
    result = tj.retime(traj, limits, "knots", cache=SolverCache())
    out = result.trajectory
    assert isinstance(out, tj.CubicHermite)
    d = 1.3
    assert result.duration == pytest.approx(max(1.5 * d / 2.0, np.sqrt(6 * d / 5.0)), rel=1e-8)
    np.testing.assert_array_equal(out.times[:4], 0.0)
    np.testing.assert_array_equal(out.positions, wp)
    assert tj.check(out, limits).ok
    assert result.mode == "knots"
    assert result.stats.status == "single segment (bisection on check)"
    assert (result.stats.iterations, result.stats.solver) == (0, "ipopt")


def test_hull_rows_above_ipopts_bound_fall_back_to_the_guess(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The barrier method has no hull rows a start violates: above IPOPT's bound (here 1
    # segment-joint) the second round cannot be solved, and the guess comes back.
    monkeypatch.setattr(tuning, "KNOTS_BARRIER_FROM", 1)
    monkeypatch.setattr(tuning, "KNOTS_MAX_SEGMENT_JOINTS", 1)
    planned, limits = _near_the_limits(74)
    result = tj.retime(planned, limits, "knots", continuity="c1", cache=SolverCache())
    assert result.stats.status == "fallback: hull rows need IPOPT"
    assert result.stats.solver == "barrier"
    assert result.duration == planned.duration
    assert result.mode == "knots"


def test_motion_without_a_positive_length_segment_is_returned_as_it_is() -> None:
    traj = tj.CubicHermite([1.0, 1.0, 1.0], [[0.1], [0.1], [0.1]], np.zeros((3, 1)))
    result = tj.retime(traj, tj.JointLimits([[-1.0, 1.0]], 1.0, 1.0), "knots")
    assert result.trajectory is traj
    assert result.duration == 0.0
    assert result.mode == "knots"
    assert (result.stats.iterations, result.stats.status, result.stats.solver) == (
        0,
        "nothing to do",
        "none",
    )


def test_c2_single_segment_that_bulges_out_at_every_duration_is_refused() -> None:
    # Oracle by hand: Δ = 0 with end velocities ±a gives p(T/2) = p0 + aT/4 and |a(0)| =
    # 2a/T; with a = 0.5, amax = 1 every feasible duration (T >= 1) bulges past 1 rad
    # (0.9 + T/8 > 1 needs T > 0.8).
    limits = tj.JointLimits([[-1.0, 1.0]], 2.0, 1.0)
    traj = tj.CubicHermite([0.0, 2.0], [[0.9], [0.9]], [[0.5], [-0.5]])
    with pytest.raises(tj.Infeasible, match="single segment leaves the position limits") as err:
        tj.retime(traj, limits, "knots", continuity="c2", cache=SolverCache())
    assert err.value.status == "position_limit"
    # the binding is the input's own violation (its peak, at the middle)
    assert err.value.binding == ("j0 position at t=1",)


@pytest.mark.parametrize("seed", [3, 15, 17])  # each side of each end of a segment
def test_the_barrier_leaves_out_the_hull_rows_its_start_violates(seed: int) -> None:
    # Where the guess's Bézier control point is outside the limits the row is left out (as
    # in IPOPT's NLP), so the barrier's start is strictly feasible: it takes steps. (On
    # these tiny problems it may then stall; retime runs IPOPT then.)
    planned, limits = _near_the_limits(seed)
    problem = knots_problem(planned, limits)
    p, h, v = problem.positions, problem.durations[:, None], problem.velocities
    hull = np.concatenate((p[:-1] + h * v[:-1] / 3, p[1:] - h * v[1:] / 3))
    assert np.any(np.abs(hull) >= 1.0)  # some rows are left out
    ours = knots_ipm.solve_knots_c1(problem)
    assert ours.status != "start not strictly feasible"
    assert ours.iterations > 0
