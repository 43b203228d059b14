"""The path jerk NLP's derivatives (trajectory.retime.jerk): the Jacobian and Hessian it hands
IPOPT, scattered from its elements' (a grid interval, a node, the inside of the first and last
interval), are casadi's own derivatives of the whole NLP, and IPOPT reaches the same optimum
with them as with casadi's (the construction before issue 13's cold start, which
differentiated the whole NLP at every shape)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import trajectory as tj
from tests._helpers import no_jerk
from tests.trajectory._nlp_derivatives import assert_derivatives_are_casadis, whole_nlp_solver
from trajectory.retime import SolverCache, jerk, tuning


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(1, 9),
    n_j=st.integers(1, 5),
    k=st.integers(1, 3),
    seed=st.integers(0, 2**31 - 1),
)
def test_scattered_derivatives_are_casadis_of_the_whole_nlp(
    n: int, n_j: int, k: int, seed: int
) -> None:
    # Oracle: casadi's automatic differentiation of the NLP's own (x, p) -> g.
    k = min(k, n_j)
    solver = jerk._build_jerk_solver(n, k, n_j)
    rng = np.random.default_rng(seed)
    nlp = solver.oracle()
    x = rng.uniform(-1.0, 1.0, nlp.size1_in(0))
    x[2 * n + 2 :] = rng.uniform(0.2, 2.0, n)  # durations
    p = rng.uniform(-1.0, 1.0, nlp.size1_in(1))
    lam_g = rng.uniform(-1.0, 1.0, nlp.size1_out(1))
    assert_derivatives_are_casadis(solver, x, p, lam_g)


def test_rows_are_the_hand_written_ones() -> None:
    """g at a point, against the rows written out in numpy from the documented layout."""
    n, k, n_j = 4, 2, 3
    rng = np.random.default_rng(7)
    nlp = jerk._build_jerk_solver(n, k, n_j).oracle()
    x = rng.uniform(0.2, 1.5, nlp.size1_in(0))
    p = rng.uniform(-1.0, 1.0, nlp.size1_in(1))
    g = np.asarray(nlp.call([x, p])[1]).ravel()
    sd, sdd, h = x[: n + 1], x[n + 1 : 2 * n + 2], x[2 * n + 2 :]
    ds = p[:n]
    q1, q2 = (
        p[n + b * (n + 1) * k : n + (b + 1) * (n + 1) * k].reshape(k, n + 1).T for b in (0, 1)
    )
    e1 = sd[1:] - sd[:-1] - 0.5 * (sdd[:-1] + sdd[1:]) * h
    e2 = ds - sd[:-1] * h - (2 * sdd[:-1] + sdd[1:]) * h * h / 6
    acc = q1 * sdd[:, None] + q2 * (sd * sd)[:, None]
    np.testing.assert_allclose(g[:n], e1, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(g[n : 2 * n], e2, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(g[2 * n : 2 * n + (n + 1) * k], acc.T.ravel(), rtol=1e-14)


def _casadi_derivatives(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make jerk build its solvers on casadi's derivatives of the whole NLP."""
    build = jerk._build_jerk_solver

    def whole_nlp_ad(*args: Any) -> Any:
        return whole_nlp_solver(build(*args), tuning.JERK_IPOPT)

    monkeypatch.setattr(jerk, "_build_jerk_solver", whole_nlp_ad)


@pytest.mark.parametrize("seed", range(4))
def test_same_optimum_as_with_casadis_derivatives(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(900 + seed)
    n_k, n_j = int(rng.integers(3, 8)), int(rng.integers(1, 6))
    limits = tj.JointLimits(
        np.tile([-3.0, 3.0], (n_j, 1)),
        rng.uniform(0.5, 3.0, n_j),
        rng.uniform(1.0, 10.0, n_j),
        jerk=rng.uniform(5.0, 80.0, n_j),
    )
    planned = tj.plan(rng.uniform(-2, 2, (n_k, n_j)), no_jerk(limits), tangents="c2")
    ours = tj.retime(planned, limits, "path", gridpoints=80, jerk=True, cache=SolverCache())
    _casadi_derivatives(monkeypatch)
    ref = tj.retime(planned, limits, "path", gridpoints=80, jerk=True, cache=SolverCache())
    assert ours.duration == pytest.approx(ref.duration, rel=1e-9)
