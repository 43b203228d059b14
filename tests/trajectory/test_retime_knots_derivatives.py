"""The knots NLP's derivatives (trajectory.retime.knots_nlp): the Jacobian and Hessian it hands
IPOPT, scattered from one element's, are casadi's own derivatives of the whole NLP, and IPOPT
reaches the same optimum with them as with casadi's (the construction before issue 13's cold
start, which differentiated the whole NLP at every shape)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import trajectory as tj
from tests.trajectory._knots import knots_problem
from tests.trajectory._nlp_derivatives import assert_derivatives_are_casadis, whole_nlp_solver
from trajectory.retime import SolverCache, knots_nlp, tuning


@settings(max_examples=30, deadline=None)
@given(
    n_k=st.integers(3, 8),
    n_j=st.integers(1, 4),
    continuity=st.sampled_from(["c1", "c2"]),
    jerk=st.booleans(),
    seed=st.integers(0, 2**31 - 1),
)
def test_scattered_derivatives_are_casadis_of_the_whole_nlp(
    n_k: int, n_j: int, continuity: str, jerk: bool, seed: int
) -> None:
    # Oracle: casadi's automatic differentiation of the NLP's own (x, p) -> g.
    solver, _layout = knots_nlp._build_solver(n_k, n_j, continuity, jerk)
    rng = np.random.default_rng(seed)
    nlp = solver.oracle()
    x = rng.uniform(-1.0, 1.0, nlp.size1_in(0))
    x[: n_k - 1] = rng.uniform(0.2, 2.0, n_k - 1)  # durations
    p = rng.uniform(-1.0, 1.0, nlp.size1_in(1))
    p[-5 * n_j : -2 * n_j] = rng.uniform(0.5, 3.0, 3 * n_j)  # vmax, amax, jmax > 0
    p[-2 * n_j :] = np.concatenate((rng.uniform(-3, -2, n_j), rng.uniform(2, 3, n_j)))
    lam_g = rng.uniform(-1.0, 1.0, nlp.size1_out(1))
    assert_derivatives_are_casadis(solver, x, p, lam_g)


def _casadi_derivatives(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make knots_nlp build its solvers on casadi's derivatives of the whole NLP."""
    build = knots_nlp._build_solver

    def whole_nlp_ad(*args: Any) -> tuple[Any, dict[str, slice]]:
        solver, layout = build(*args)
        return whole_nlp_solver(solver, tuning.KNOT_IPOPT), layout

    monkeypatch.setattr(knots_nlp, "_build_solver", whole_nlp_ad)


@pytest.mark.parametrize("seed", range(8))
def test_same_optimum_as_with_casadis_derivatives(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(500 + seed)
    n_k, n_j = int(rng.integers(4, 13)), int(rng.integers(1, 7))
    continuity = ("c1", "c2")[seed % 2]
    jerk = seed % 4 >= 2
    limits = tj.JointLimits(
        np.tile([-2.0, 2.0], (n_j, 1)),
        rng.uniform(0.5, 3.0, n_j),
        rng.uniform(1.0, 10.0, n_j),
        jerk=rng.uniform(5.0, 80.0, n_j) if jerk else None,
    )
    wp = rng.uniform(-1.5, 1.5, (n_k, n_j))
    planned = tj.plan(wp, limits, tangents="monotone" if continuity == "c1" else "c2")

    problem = knots_problem(planned, limits, continuity)
    ours = knots_nlp.solve_knots(problem, None, cache=SolverCache())
    _casadi_derivatives(monkeypatch)
    ref = knots_nlp.solve_knots(problem, None, cache=SolverCache())
    assert ours.success, ours.status
    assert ref.success, ref.status
    np.testing.assert_allclose(ours.durations, ref.durations, rtol=1e-9)
    vmax = np.asarray(limits.velocity)
    np.testing.assert_allclose(ours.velocities / vmax, ref.velocities / vmax, rtol=0, atol=1e-9)
