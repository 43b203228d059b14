"""Cross-check of retime(mode="path") against toppra (a dev dependency) on the same paths."""

from __future__ import annotations

import numpy as np
import pytest

import trajectory as tj
from tests._helpers import dense_ratios
from trajectory.retime import grid as retime_grid

ta = pytest.importorskip("toppra")
constraint = pytest.importorskip("toppra.constraint")
algorithm = pytest.importorskip("toppra.algorithm")
interpolate = pytest.importorskip("scipy.interpolate")

DENSE_TOL = 1e-3


def _toppra(path: object, grid: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> object:
    instance = algorithm.TOPPRA(
        [
            constraint.JointVelocityConstraint(np.c_[-vmax, vmax]),
            constraint.JointAccelerationConstraint(np.c_[-amax, amax]),
        ],
        path,
        gridpoints=grid,
        parametrizer="ParametrizeConstAccel",
    )
    traj = instance.compute_trajectory(0.0, 0.0)
    assert traj is not None
    return traj


def _dense_max(motion: tj.Motion, limits: tj.JointLimits) -> float:
    ratios = dense_ratios(motion, limits)
    return max(ratios["velocity"], ratios["acceleration"])


def _case(seed: int, method: str) -> tuple[tj.CubicHermite, tj.JointLimits]:
    rng = np.random.default_rng(100 + seed)
    n_j = int(rng.integers(2, 7))
    n_k = int(rng.integers(4, 9))
    limits = tj.JointLimits(
        np.tile([-10.0, 10.0], (n_j, 1)), rng.uniform(0.5, 3.0, n_j), rng.uniform(1.0, 10.0, n_j)
    )
    planned = tj.plan(rng.uniform(-2, 2, (n_k, n_j)), limits, tangents=method)
    if method == "c2":  # plan() may switch knots to monotone near position limits: re-solve
        v = tj.tangents(planned.times, planned.positions, "c2")
        planned = tj.CubicHermite(planned.times, planned.positions, v)
    return planned, limits


def _ours_and_toppra(
    planned: tj.CubicHermite, limits: tj.JointLimits, gridpoints: int
) -> tuple[tj.RetimeResult, object]:
    """retime(mode="path") and toppra on the same cubic path and the same (uniform) grid."""
    ours = tj.retime(planned, limits, "path", gridpoints=gridpoints)
    grid, _segment = retime_grid.make_grid(planned.times, gridpoints)
    path = ta.SimplePath(planned.times, planned.positions, planned.velocities)
    return ours, _toppra(path, grid, limits.velocity, limits.acceleration)


def _toppra_dense(traj: object, limits: tj.JointLimits) -> float:
    """toppra output's worst dense ratio as a time stretch: max(r_v, sqrt(r_a))."""
    t = np.linspace(0.0, traj.duration, 20001)  # type: ignore[attr-defined]
    r_v = np.max(np.abs(traj(t, 1)) / limits.velocity)  # type: ignore[operator]
    r_a = np.max(np.abs(traj(t, 2)) / limits.acceleration)  # type: ignore[operator]
    return float(max(r_v, np.sqrt(r_a)))


@pytest.mark.parametrize("seed", range(5))
def test_same_c2_path_same_grid(seed: int) -> None:
    """Same C2 cubic path (toppra's SimplePath of our knots), same grid (contains the knots)."""
    planned, limits = _case(seed, "c2")
    ours, theirs = _ours_and_toppra(planned, limits, gridpoints=500)
    assert ours.duration <= theirs.duration * (1 + 1e-3), (ours.duration, theirs.duration)
    assert _dense_max(ours.trajectory, limits) <= 1.0 + DENSE_TOL


@pytest.mark.parametrize("seed", range(3))
def test_c1_path_we_hold_the_limits_toppra_does_not(seed: int) -> None:
    """On a C1 path q'' jumps at knots; toppra evaluates one side there and overshoots.

    Fair comparison: toppra's duration stretched until its own output respects the limits.
    """
    planned, limits = _case(seed, "monotone")
    ours, theirs = _ours_and_toppra(planned, limits, gridpoints=500)
    assert _dense_max(ours.trajectory, limits) <= 1.0 + DENSE_TOL
    stretch = _toppra_dense(theirs, limits)
    # toppra's output does break the acceleration limit on this path (by 5 % or more as a
    # time stretch: 1.06 to 1.64 on these seeds), far beyond our dense tolerance
    assert stretch > 1.05, stretch
    assert ours.duration <= theirs.duration * max(stretch, 1.0) * (1 + 1e-3)


def _anchor_problem() -> tuple[np.ndarray, np.ndarray, tj.CubicHermite, tj.JointLimits]:
    """anchors.md: 6 joints, 10 waypoints (rng 2024) at path parameters ss, v <= 2, a <= 5;
    toppra's spline path (a scipy CubicSpline through them) as a CubicHermite."""
    rng = np.random.default_rng(2024)
    wp = rng.uniform(-2, 2, (10, 6))
    ss = np.linspace(0.0, 1.0, 10)
    spline = interpolate.CubicSpline(ss, wp)
    planned = tj.CubicHermite(ss, wp, spline(ss, 1))
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (6, 1)), 2.0, 5.0)
    return ss, wp, planned, limits


def test_anchor_problem_spline_path() -> None:
    """anchors.md: 6 joints, 10 waypoints (rng 2024), v <= 2, a <= 5, toppra's spline path."""
    ss, wp, planned, limits = _anchor_problem()
    theirs = _toppra(
        ta.SplineInterpolator(ss, wp), np.linspace(0, 1, 500), limits.velocity, limits.acceleration
    )
    ours = tj.retime(planned, limits, "path", gridpoints=500)
    assert ours.duration <= theirs.duration * (1 + 1e-3), (ours.duration, theirs.duration)
    assert ours.duration == pytest.approx(14.09, rel=2e-3)
    assert _dense_max(ours.trajectory, limits) <= 1.0 + DENSE_TOL


def test_anchor_problem_adaptive_grid_meets_toppra_within_a_hundredth_percent() -> None:
    """grid="adaptive" (denser where the path bends): the issue's target, 500 points, toppra's
    duration + 0.01% at most, every limit held densely."""
    ss, wp, planned, limits = _anchor_problem()
    theirs = algorithm.TOPPRA(
        [
            constraint.JointVelocityConstraint(np.c_[-limits.velocity, limits.velocity]),
            constraint.JointAccelerationConstraint(
                np.c_[-limits.acceleration, limits.acceleration]
            ),
        ],
        ta.SplineInterpolator(ss, wp),
        gridpoints=np.linspace(0, 1, 500),
    ).compute_trajectory(0.0, 0.0)
    ours = tj.retime(planned, limits, "path", gridpoints=500, grid="adaptive")
    assert ours.duration <= theirs.duration * (1 + 1e-4), (ours.duration, theirs.duration)
    assert _dense_max(ours.trajectory, limits) <= 1.0 + DENSE_TOL


@pytest.mark.parametrize("seed", range(3))
def test_adaptive_grid_same_c2_path_same_grid(seed: int) -> None:
    """toppra on our adaptive grid (it contains the knots): we are within 0.1% or shorter."""
    planned, limits = _case(seed, "c2")
    ours = tj.retime(planned, limits, "path", gridpoints=500, grid="adaptive")
    motion = ours.trajectory
    assert isinstance(motion, tj.PathMotion)
    path = ta.SimplePath(planned.times, planned.positions, planned.velocities)
    theirs = _toppra(path, motion.grid, limits.velocity, limits.acceleration)
    assert ours.duration <= theirs.duration * (1 + 1e-3), (ours.duration, theirs.duration)
    assert _dense_max(motion, limits) <= 1.0 + DENSE_TOL
