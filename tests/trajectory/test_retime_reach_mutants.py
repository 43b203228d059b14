"""Edges of path-mode retiming (trajectory.retime reach / path / grid) that mutation testing
found unpinned (``tools/mutation.py retime_path``).

Oracles: problems small enough to solve by hand (stated per test), HiGHS through
:func:`trajectory.retime.lp.solve_lp` as the independent LP, and the documented rules.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajectory.errors import Infeasible
from trajectory.retime import SolverCache, tuning
from trajectory.retime.grid import default_gridpoints
from trajectory.retime.lp import solve_lp
from trajectory.retime.reach import monotone, solve_reach
from trajectory.retime.rows import SpeedProblem


def _one_interval(coeff: list[list[float]], lower: list[float], end: float = 0.5) -> SpeedProblem:
    return SpeedProblem(
        coeff=np.array([coeff]),
        lower=np.array(lower),
        lbx=np.array([0.0, 0.0]),
        ubx=np.array([0.0, end]) if end else np.array([0.0, 4.0]),
        scale=1.0,
    )


# --- monotone: a c <= 0 in every row (the module's definition) ----------------------------
@pytest.mark.parametrize(
    ("coeff", "lower", "expected"),
    [
        ([[-1.0, 1.0]], [-1.0], True),  # |y - x| <= 1: opposite signs
        ([[1.0, 0.0], [0.0, 2.0]], [-np.inf, -np.inf], True),  # one node per row
        ([[1.0, 1.0]], [-np.inf], False),  # x + y <= 1: both push the same way
        ([[-1.0, -1.0]], [-np.inf], True),  # -x - y <= 1 only: vacuous for b >= 0
        ([[-1.0, -1.0]], [-1.0], False),  # ... but x + y <= 1 from its lower side
        ([[2.0, 3.0], [-1.0, 1.0]], [-np.inf, -1.0], False),
    ],
)
def test_monotone_is_the_sign_rule(coeff, lower, expected) -> None:
    assert monotone(_one_interval(coeff, lower)) is expected


def test_a_monotone_row_is_solved_exactly() -> None:
    # |y - x| <= 1 from x = 0, y <= 4 free: y = 1 (the LP optimum, by hand and by HiGHS)
    lattice = _one_interval([[-1.0, 1.0]], [-1.0], end=0.0)
    b, exact = solve_reach(lattice)
    assert exact
    assert monotone(lattice)
    np.testing.assert_allclose(b, [0.0, 1.0], atol=1e-12)
    b_lp, _, _ = solve_lp(lattice, "highs", SolverCache())
    np.testing.assert_allclose(b, b_lp, atol=1e-9)


# --- the Infeasible raised by the sweeps -------------------------------------------------
def test_an_empty_controllable_set_names_the_grid_point_and_the_binding_limits() -> None:
    # y - x <= 1 with b_0 = 0 fixed and b_1 = 5 fixed: no b_0 can reach b_1 (by hand: x >= 4)
    problem = SpeedProblem(
        coeff=np.array([[[-1.0, 1.0]]]),
        lower=np.array([-1.0]),
        lbx=np.array([0.0, 5.0]),
        ubx=np.array([0.0, 5.0]),
        scale=1.0,
    )
    with pytest.raises(Infeasible) as info:
        solve_reach(problem)
    assert str(info.value) == (
        "no path speed at grid point 0 can still meet the limits to the end (the limits "
        "cannot be met along this path with the requested end speeds)"
    )
    assert info.value.status == "infeasible"
    assert info.value.binding == (
        "acceleration limits with the boundary path speeds (start_speed / end_speed)",
    )


def test_the_last_empty_set_is_named() -> None:
    # three intervals, |b_{i+1} - b_i| <= 1, b_3 = 5 fixed: b_2 >= 4, b_1 >= 3, b_0 >= 2, but
    # b_1 <= 0.5 and b_2 <= 0.5 by their node bounds: the sets at 2 and 1 are empty; the
    # sweep names the one nearest the end (the first it meets going backward)
    row = [[-1.0, 1.0]]
    problem = SpeedProblem(
        coeff=np.array([row, row, row]),
        lower=np.array([-1.0]),
        lbx=np.array([0.0, 0.0, 0.0, 5.0]),
        ubx=np.array([0.0, 0.5, 0.5, 5.0]),
        scale=1.0,
    )
    with pytest.raises(Infeasible, match="at grid point 2 can"):
        solve_reach(problem)
    with pytest.raises(Infeasible):
        solve_lp(problem, "highs", SolverCache())


# --- the automatic grid ------------------------------------------------------------------
def test_default_gridpoints_follows_the_waypoints_by_its_documented_rule() -> None:
    # max(MIN, PER_SEGMENT × segments + 1); the jerk NLP has its own, coarser counts
    assert default_gridpoints(1) == tuning.GRID_MIN_POINTS
    assert default_gridpoints(1, jerk=True) == tuning.JERK_GRID_MIN_POINTS
    n = 4 * max(tuning.GRID_MIN_POINTS, tuning.JERK_GRID_MIN_POINTS)
    assert default_gridpoints(n) == tuning.GRID_PER_SEGMENT * n + 1
    assert default_gridpoints(n, jerk=False) == tuning.GRID_PER_SEGMENT * n + 1
    assert default_gridpoints(n, jerk=True) == tuning.JERK_GRID_PER_SEGMENT * n + 1


# --- a path with nothing to retime -------------------------------------------------------
def test_a_path_of_zero_length_is_returned_as_it_is() -> None:
    import trajectory as tj

    traj = tj.CubicHermite([2.0, 2.0], [[1.0], [1.0]], [[0.0], [0.0]])
    limits = tj.JointLimits(position=[[-3.0, 3.0]], velocity=[1.0], acceleration=[2.0])
    result = tj.retime(traj, limits, mode="path")
    assert result.trajectory is traj
    assert result.duration == 0.0
    assert result.mode == "path"
    assert (result.stats.iterations, result.stats.status) == (0, "nothing to do")
    assert (result.stats.solver, result.stats.stretch) == ("none", 1.0)
    assert 0.0 <= result.stats.solve_time < 3600.0  # a wall time of this call, s
