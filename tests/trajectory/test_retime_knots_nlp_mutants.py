"""The knots NLP's start (issue 15, the knots mutation run): IPOPT starts from the problem's
feasible guess, so every row and bound holds at its start point. Oracle: the NLP's own
``(x, p) -> g`` (casadi's function of the whole problem) at the point and parameters
:func:`~trajectory.retime.knots_nlp.solve_knots` hands IPOPT, against the row bounds it hands
it; and the guess's knot velocities against the start's speed factors."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import trajectory as tj
from tests.trajectory._knots import knots_problem
from trajectory.retime import SolverCache, knots_nlp


class _Recorder:
    """An IPOPT solver that records the arguments of its calls."""

    def __init__(self, solver: Any) -> None:
        self.solver = solver
        self.calls: list[dict[str, Any]] = []

    def __call__(self, **kwargs: Any) -> Any:
        self.calls.append(kwargs)
        return self.solver(**kwargs)

    def stats(self) -> Any:
        return self.solver.stats()


def _start(seed: int, continuity: str, jerk: bool) -> tuple[dict[str, Any], Any, Any]:
    rng = np.random.default_rng(seed)
    n_k, n_j = int(rng.integers(4, 9)), int(rng.integers(1, 4))
    limits = tj.JointLimits(
        np.tile([-4.0, 4.0], (n_j, 1)),
        rng.uniform(0.5, 3.0, n_j),
        rng.uniform(1.0, 10.0, n_j),
        jerk=rng.uniform(5.0, 80.0, n_j) if jerk else None,
    )
    planned = tj.plan(rng.uniform(-1.5, 1.5, (n_k, n_j)), limits, tangents="catmull-rom")

    problem = knots_problem(planned, limits, continuity)
    solver, layout = knots_nlp._build_solver(n_k, n_j, continuity, jerk)
    recorder = _Recorder(solver)
    cache = SolverCache()
    key = ("knots", n_k, n_j, continuity) + (("jerk",) if jerk else ())
    cache.get(key, lambda: (recorder, layout))
    sol = knots_nlp.solve_knots(problem, None, cache=cache)
    assert sol.success, sol.status
    (call,) = recorder.calls
    return call, solver, problem


@pytest.mark.parametrize("seed", range(6))
def test_ipopt_starts_at_the_feasible_guess(seed: int) -> None:
    continuity = ("c1", "c2")[seed % 2]
    call, solver, problem = _start(1800 + seed, continuity, jerk=seed % 4 >= 2)
    x0, p = np.asarray(call["x0"], float), np.asarray(call["p"], float)
    g = np.asarray(solver.oracle()(x0, p)[1]).reshape(-1)
    lbg, ubg = np.asarray(call["lbg"], float), np.asarray(call["ubg"], float)
    assert np.all(g >= lbg - 1e-7), np.flatnonzero(g < lbg - 1e-7)
    assert np.all(g <= ubg + 1e-7), np.flatnonzero(g > ubg + 1e-7)
    lbx, ubx = np.asarray(call["lbx"], float), np.asarray(call["ubx"], float)
    assert np.all(lbx <= x0)
    assert np.all(x0 <= ubx)
    n_seg = problem.durations.size
    np.testing.assert_array_equal(x0[:n_seg], problem.durations)
    if continuity == "c1":
        # the guess itself: every interior speed factor 1 (or its cap, for a fast knot)
        np.testing.assert_array_equal(x0[n_seg : 2 * n_seg - 1], 1.0)
    else:
        # the guess's interior velocities, joint by joint
        v = problem.velocities[1:-1].T.reshape(-1)
        np.testing.assert_array_equal(x0[n_seg : n_seg + v.size], v)
