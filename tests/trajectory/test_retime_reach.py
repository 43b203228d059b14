"""The reachability sweeps (trajectory.retime.reach) against the path LP, the cross-check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import trajectory as tj
from trajectory.errors import Infeasible
from trajectory.retime import SolverCache, reach, tuning
from trajectory.retime.grid import PathGrid, make_grid
from trajectory.retime.lp import solve_lp
from trajectory.retime.path import distinct_knots
from trajectory.retime.reach import solve_reach
from trajectory.retime.rows import SpeedProblem, build_problem

AGREE = 1e-9  # the standard: the same profile to 1e-9 relative


def _violation(problem: SpeedProblem, b: np.ndarray) -> float:
    """Largest excess of any row or node bound at ``b`` (scaled units), beyond the rounding
    of the row's two terms (16 ulp of their magnitudes: they may cancel)."""
    x = b / problem.scale
    coeff = problem.coeff * problem.scale
    first, second = coeff[..., 0] * x[:-1, None], coeff[..., 1] * x[1:, None]
    rows = first + second
    rounding = 16 * np.finfo(float).eps * (np.abs(first) + np.abs(second))
    return float(
        max(
            np.max(rows - 1.0 - rounding),
            np.max(problem.lower - rows - rounding),
            np.max(x - problem.ubx),
            np.max(problem.lbx - x),
        )
    )


def _random_monotone_problem(seed: int, n: int, r: int, end: float) -> SpeedProblem:
    """Rows lower <= α x + β y <= 1 with α β <= 0 (a lattice), random node bounds."""
    rng = np.random.default_rng(seed)
    alpha = rng.uniform(0.1, 3.0, (n, r)) * rng.choice([-1.0, 1.0], (n, r))
    beta = -np.sign(alpha) * rng.uniform(0.1, 3.0, (n, r))
    beta[:, 0] = 0.0  # a row on b_i alone
    alpha[:, 1] = 0.0  # a row on b_{i+1} alone
    lower = np.where(rng.random(r) < 0.5, -1.0, -np.inf)
    ubx = rng.uniform(0.5, 4.0, n + 1)
    lbx = np.zeros(n + 1)
    lbx[0] = ubx[0] = 0.0
    lbx[-1] = ubx[-1] = end
    coeff = np.stack((alpha, beta), axis=-1)
    return SpeedProblem(coeff=coeff, lower=lower, lbx=lbx, ubx=ubx, scale=1.0)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(1, 60),
    r=st.integers(2, 9),
    end=st.sampled_from([0.0, 0.0, 0.05]),
)
def test_sweeps_reach_the_lp_optimum_on_monotone_rows(
    seed: int, n: int, r: int, end: float
) -> None:
    """A lattice: the sweeps' profile is the LP's optimum (HiGHS, an independent solver)."""
    problem = _random_monotone_problem(seed, n, r, end)
    try:
        b_lp, _iterations, _status = solve_lp(problem, "highs", SolverCache())
    except Infeasible:
        with pytest.raises(Infeasible):
            solve_reach(problem)
        return
    b, exact = solve_reach(problem)
    assert exact
    assert _violation(problem, b) <= 1e-12
    scale = max(float(np.max(b_lp)), 1e-300)
    assert float(np.max(np.abs(b - b_lp))) <= AGREE * scale, (b, b_lp)


def _path_problem(seed: int, gridpoints: int, start: float) -> SpeedProblem:
    rng = np.random.default_rng(seed)
    n_j = int(rng.integers(1, 5))
    n_k = int(rng.integers(3, 8))
    steps = rng.uniform(0.2, 1.0, (n_k - 1, n_j)) * rng.choice([-1.0, 1.0], n_j)
    if rng.random() < 0.5:  # turns as well as straight runs
        steps *= rng.choice([-1.0, 1.0], (n_k - 1, n_j))
    wp = np.vstack((np.zeros(n_j), np.cumsum(steps, axis=0)))
    limits = tj.JointLimits(
        np.tile([-10.0, 10.0], (n_j, 1)), rng.uniform(0.5, 3.0, n_j), rng.uniform(1.0, 10.0, n_j)
    )
    method = str(rng.choice(["catmull-rom", "c2", "monotone"]))
    planned = tj.plan(wp, limits, tangents=method, start_velocity=start * 0.1)
    knots, coef = distinct_knots(planned)
    s, segment = make_grid(knots, max(gridpoints, knots.size))
    b_ends = ((start * planned.velocities[0] @ planned.velocities[0] > 0) * start**2, 0.0)
    grid = PathGrid.of(knots, coef, s, segment)
    return build_problem(grid, limits.velocity, limits.acceleration, b_ends, planned.joint_names)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    gridpoints=st.sampled_from([60, 200, 800]),
    start=st.sampled_from([0.0, 0.0, 0.5]),
)
def test_sweeps_against_the_lp_on_paths(seed: int, gridpoints: int, start: float) -> None:
    """Generated paths: always feasible; where the sweeps certify their result (the profile
    without the crossing rows meets them) it is the LP's optimum to 1e-9 relative."""
    try:
        problem = _path_problem(seed, gridpoints, start)
    except Infeasible:
        return  # the start speed alone exceeds a velocity limit (build_problem says so)
    b_lp, _iterations, _status = solve_lp(problem, "highs", SolverCache())
    b_lp[0], b_lp[-1] = problem.lbx[0] * problem.scale, problem.lbx[-1] * problem.scale
    b, exact = solve_reach(problem)
    assert _violation(problem, b) <= 1e-12
    if exact:
        # Never above the LP's optimum; below it only by what HiGHS itself lets its rows
        # overshoot (its feasibility tolerance, ~1e-7 in scaled row units, can exceed 1e-9).
        tol = AGREE * float(np.max(b_lp))
        lp_overshoot = max(0.0, _violation(problem, b_lp)) * problem.scale
        assert float(np.max(b - b_lp)) <= tol
        assert float(np.max(b_lp - b)) <= tol + lp_overshoot
    else:
        # Not a lattice: both are maximal profiles of the same rows; neither lies above the
        # other everywhere, and their sums stay close.
        assert b.sum() >= 0.9 * b_lp.sum()


def test_policy_rounds_and_the_plain_loop_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    """The sweeps' scan with re-chosen pieces gives what the plain loop gives."""
    problem = _path_problem(7, 300, 0.0)
    fast, _ = solve_reach(problem)
    monkeypatch.setattr(tuning, "REACH_POLICY_ROUNDS", 0)  # straight to the plain loop
    slow, _ = solve_reach(problem)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-15 * float(np.max(slow)))


def test_unreachable_end_speed_is_infeasible() -> None:
    """A lattice whose end value cannot be reached: Infeasible, like the LP."""
    coeff = np.array([[[-1.0, 1.0]]])  # y - x <= 1 and >= -1
    problem = SpeedProblem(
        coeff=coeff,
        lower=np.array([-1.0]),
        lbx=np.array([0.0, 5.0]),
        ubx=np.array([0.0, 5.0]),
        scale=1.0,
    )
    with pytest.raises(Infeasible):
        solve_lp(problem, "highs", SolverCache())
    with pytest.raises(Infeasible) as info:
        solve_reach(problem)
    assert info.value.status == "infeasible"


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 300), backward=st.booleans())
def test_scan_agrees_with_the_plain_loop(seed: int, n: int, backward: bool) -> None:
    """The parallel prefix (stopping early once the maps left are constant) gives the plain
    loop's values for one piece per interval."""
    rng = np.random.default_rng(seed)
    cap = rng.uniform(0.0, 5.0, n)
    e = rng.uniform(0.0, 0.5, n - 1)
    f = rng.uniform(0.5, 1.2, n - 1)
    slow = reach._settle(cap, e[:, None], f[:, None], backward)
    fast = reach._scan(cap, e.copy(), f.copy(), backward, nonneg=True)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)


def test_crossing_row_between_fixed_nodes_is_infeasible() -> None:
    """Both nodes fixed at 1 and a crossing row x + y <= 1: no profile, like the LP."""
    problem = SpeedProblem(
        coeff=np.array([[[1.0, 1.0], [-1.0, 1.0]]]),
        lower=np.array([-np.inf, -1.0]),
        lbx=np.array([1.0, 1.0]),
        ubx=np.array([1.0, 1.0]),
        scale=1.0,
    )
    with pytest.raises(Infeasible):
        solve_lp(problem, "highs", SolverCache())
    with pytest.raises(Infeasible):
        solve_reach(problem)


def _franka_like_path(n_k: int) -> tuple[tj.CubicHermite, tj.JointLimits]:
    """The issue-13 benchmark path: 7 joints, Franka-like limits, monotone tangents."""
    lower = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    upper = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    vel = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
    acc = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
    rng = np.random.default_rng(13)
    wp = 0.5 * (lower + upper) + 0.4 * (upper - lower) * rng.uniform(-1.0, 1.0, (n_k, 7))
    limits = tj.JointLimits(np.c_[lower, upper], vel, acc)
    return tj.plan(wp, limits, tangents="monotone"), limits


@pytest.mark.parametrize(("n_k", "gridpoints"), [(10, 3000), (40, 500)])
def test_policy_rounds_settle_without_the_plain_loop(
    monkeypatch: pytest.MonkeyPatch, n_k: int, gridpoints: int
) -> None:
    """On the benchmark's paths every sweep settles by re-chosen pieces within the round cap
    (the plain loop, O(N·R) Python steps, is the fallback only): a guard against choices of
    the first pieces that make the rounds crawl along a long chain one interval at a time."""
    calls: list[int] = []
    settle = reach._settle

    def counted(*args: object, **kwargs: object) -> np.ndarray:
        calls.append(1)
        return settle(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(reach, "_settle", counted)
    traj, limits = _franka_like_path(n_k)
    res = tj.retime(traj, limits, "path", gridpoints=gridpoints)
    assert res.duration > 0
    assert calls == []
