"""Edges of the sweeps' exactness claim and of the grid found by mutation testing
(``tools/mutation.py retime_path``), after ``test_retime_reach_mutants.py``.

Oracles: HiGHS through :func:`trajectory.retime.lp.solve_lp` (an independent LP solver),
hand-solved two-node problems, and the grid rules of :mod:`trajectory.retime.grid` (every
knot on the grid, at least one interval per segment, the caller's number of points).
"""

from __future__ import annotations

import numpy as np
import pytest

from trajectory.retime import SolverCache
from trajectory.retime.grid import make_grid
from trajectory.retime.lp import solve_lp
from trajectory.retime.reach import solve_reach
from trajectory.retime.rows import SpeedProblem


@pytest.mark.parametrize("scale", [0.25, 4.0])
def test_a_scaled_monotone_problem_gives_the_lps_unscaled_optimum(scale: float) -> None:
    # |b_{i+1} - b_i| <= 1 (unscaled b) from b_0 = 0 fixed, b <= 3 (node bounds are in
    # scaled units, b / scale): by hand b = 0, 1, 2, 3
    row = [[-1.0, 1.0]]
    problem = SpeedProblem(
        coeff=np.array([row, row, row]),
        lower=np.array([-1.0]),
        lbx=np.zeros(4),
        ubx=np.array([0.0, *[3.0 / scale] * 3]),
        scale=scale,
    )
    b, exact = solve_reach(problem)
    assert exact
    np.testing.assert_allclose(b, [0.0, 1.0, 2.0, 3.0], rtol=1e-9, atol=1e-12)
    b_lp, _, _ = solve_lp(problem, "highs", SolverCache())
    np.testing.assert_allclose(b, b_lp, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(("bound", "why"), [(10.0, "loose"), (1.0, "met with equality")])
def test_a_crossing_row_the_relaxed_solution_meets_leaves_it_exact(bound: float, why) -> None:
    # |y - x| <= 1 from x = 0, y <= 4: the relaxed greatest element is (0, 1); the crossing
    # row x + y <= bound holds there (with equality for bound 1), so it is the optimum
    problem = SpeedProblem(
        coeff=np.array([[[-1.0, 1.0], [1.0 / bound, 1.0 / bound]]]),
        lower=np.array([-1.0, -np.inf]),
        lbx=np.zeros(2),
        ubx=np.array([0.0, 4.0]),
        scale=1.0,
    )
    b, exact = solve_reach(problem)
    assert exact, why
    np.testing.assert_allclose(b, [0.0, 1.0], atol=1e-12)
    b_lp, _, _ = solve_lp(problem, "highs", SolverCache())
    np.testing.assert_allclose(b, b_lp, atol=1e-9)


def test_short_segments_keep_one_interval_when_the_grid_is_tight() -> None:
    # one long segment and three short ones, 6 points (5 intervals): by length the short
    # ones would get none; each keeps one, the long one the rest
    knots = np.array([0.0, 10.0, 10.1, 10.2, 10.3])
    s, segment = make_grid(knots, 6)
    assert s.size == 6
    assert np.all(np.isin(knots, s))
    np.testing.assert_array_equal(np.bincount(segment, minlength=4), [2, 1, 1, 1])
    assert np.all(np.diff(s) > 0)
