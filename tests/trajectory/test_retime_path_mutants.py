"""More edges of path-mode retiming found by mutation testing (``tools/mutation.py
retime_path``), after ``test_retime_reach_mutants.py``: what the stats report, and the
crossing-row splits without floating-point warnings.

Oracles: the rows of the problem itself (feasibility checked row by row, by hand-sized
numbers) and the documented fields of :class:`~trajectory.retime.SolverStats`.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import trajectory as tj
from trajectory.retime.reach import solve_reach
from trajectory.retime.rows import SpeedProblem


def test_the_solve_time_of_a_path_retime_is_the_calls_own_wall_time() -> None:
    traj = tj.CubicHermite([0.0, 1.0, 2.0], [[0.0], [1.0], [0.0]], [[0.0], [0.0], [0.0]])
    limits = tj.JointLimits(position=[[-3.0, 3.0]], velocity=[1.0], acceleration=[2.0])
    result = tj.retime(traj, limits, mode="path", gridpoints=50)
    assert 0.0 < result.stats.solve_time < 3600.0  # s; not a clock reading
    assert result.stats.solver == "reach"
    assert result.mode == "path"


def test_splitting_crossing_rows_raises_no_floating_point_warnings() -> None:
    # rows b_i + b_{i+1} <= 1 (both coefficients positive: crossing rows) on 3 intervals,
    # b_0 = b_1 = 0 by their bounds, b_2, b_3 <= 4: the relaxed solution 0, 0, 4, 4 meets the
    # first row with zero load (a 0/0 split) and breaks the other two
    row = [[1.0, 1.0]]
    problem = SpeedProblem(
        coeff=np.array([row, row, row]),
        lower=np.array([-np.inf]),
        lbx=np.zeros(4),
        ubx=np.array([0.0, 0.0, 4.0, 4.0]),
        scale=1.0,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b, exact = solve_reach(problem)
    assert not exact
    assert np.all(b[:-1] + b[1:] <= 1.0 + 1e-12)
    assert np.all(b >= 0.0)
    assert np.all(b <= problem.ubx + 1e-12)
    assert b[2] + b[3] > 0.5  # not collapsed to zero


_ROW = [[1.0, 1.0]]  # b_i + b_{i+1} <= 1: a crossing row
_NONE = [[0.0, 0.0]]  # no row on this interval


@pytest.mark.parametrize(
    ("coeff", "lbx", "ubx", "expected"),
    [
        # start speed fixed at 0.8, the row on the first interval: b_1 <= 0.2, b_2 free
        ([_ROW, _NONE], [0.8, 0.0, 0.0], [0.8, 4.0, 4.0], [0.8, 0.2, 4.0]),
        # end speed fixed at 0.8, the row on the last interval: b_1 <= 0.2
        ([_NONE, _ROW], [0.0, 0.0, 0.8], [4.0, 4.0, 0.8], [0.0, 0.2, 0.8]),
    ],
)
def test_a_crossing_row_at_a_fixed_end_node_is_split_through_that_nodes_value(
    coeff, lbx, ubx, expected
) -> None:
    # by hand, the greatest profile meeting the rows and bounds (b_0 is the start value)
    problem = SpeedProblem(
        coeff=np.array(coeff),
        lower=np.array([-np.inf]),
        lbx=np.array(lbx),
        ubx=np.array(ubx),
        scale=1.0,
    )
    b, _exact = solve_reach(problem)
    np.testing.assert_allclose(b, expected, rtol=1e-12, atol=1e-12)
