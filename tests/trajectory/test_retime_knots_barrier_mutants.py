"""The c1 barrier method's stopping rules (issue 15, the knots mutation run): at most
``tuning.IPM_MAX_STEPS`` Newton steps, the step that reaches the tolerance counted, and the
statuses of its failures; and its barrier function's value is the sum of its per-segment
shares (what the line search splits it into)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.trajectory.test_retime_knots_barrier import _problem
from trajectory.retime import knots_ipm, tuning


def test_the_step_cap_counts_every_step(monkeypatch: pytest.MonkeyPatch) -> None:
    problem, _limits = _problem(7, 6, 2, jerk=True)
    free = knots_ipm.solve_knots_c1(problem)
    assert free.status == "Solve_Succeeded", free.status
    n = free.iterations
    assert n >= 3
    # a cap of exactly the steps it needs: the same answer
    monkeypatch.setattr(tuning, "IPM_MAX_STEPS", n)
    capped = knots_ipm.solve_knots_c1(problem)
    assert capped.status == "Solve_Succeeded"
    assert capped.iterations == n
    np.testing.assert_array_equal(capped.durations, free.durations)
    # one step fewer: the iteration limit, not a success
    monkeypatch.setattr(tuning, "IPM_MAX_STEPS", n - 1)
    short = knots_ipm.solve_knots_c1(problem)
    assert (short.success, short.status, short.iterations) == (False, "iteration limit", n - 1)


def test_no_positive_definite_system_is_a_failure_not_an_exception(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(tuning, "IPM_SHIFTS", 0)  # no shift tried: no step found
    problem, _limits = _problem(7, 6, 2, jerk=False)
    sol = knots_ipm.solve_knots_c1(problem)
    assert (sol.success, sol.status, sol.iterations) == (
        False,
        "no positive definite Newton system",
        1,
    )
    # the strictly feasible start: the guess stretched by 1 + tuning.IPM_START_STRETCH
    np.testing.assert_allclose(
        sol.durations, problem.durations * (1 + tuning.IPM_START_STRETCH), rtol=1e-15
    )


def test_the_barrier_value_is_the_sum_of_its_segment_shares() -> None:
    problem, _limits = _problem(4, 7, 3, jerk=True)
    free = np.ones(7, dtype=bool)
    free[[0, -1]] = False
    barrier = knots_ipm._Barrier(problem, free, np.full(7, 5.0))
    c = 1.0 + 1e-3
    sigma = np.where(free, 1.0 / c, 1.0)
    u = knots_ipm._start(problem, problem.durations * c, sigma)
    for mu in (1e-2, 0.3):
        whole = barrier.at(sigma, u, mu)
        shares = barrier.per_segment(sigma, u, mu)
        assert np.isfinite(whole)
        assert whole == pytest.approx(float(np.sum(shares)), rel=1e-12)
    # the objective's part: the durations over their mean (μ = 0 leaves only it)
    total = float(np.sum(u[:, 0])) / float(np.mean(problem.durations))
    assert barrier.at(sigma, u, 0.0) == pytest.approx(total, rel=1e-12)


def test_row_hessians_match_central_differences_of_the_gradients() -> None:
    # Oracle: numerical derivatives of the rows' exact gradients (checked against the
    # values by test_row_derivatives_match_central_differences).
    problem, _limits = _problem(4, 7, 3, jerk=True)
    rows = knots_ipm._Rows(problem, float(problem.durations.sum()))
    rng = np.random.default_rng(0)
    sigma = 1.0 + 0.1 * rng.uniform(-1, 1, 7)
    u = np.hstack((problem.durations[:, None] * 1.3, rng.uniform(0.1, 0.5, (6, 6))))
    exact = knots_ipm._rows_at(rows, sigma, u, True)
    h = 1e-6
    even = np.arange(6) % 2 == 0

    def grads(s: np.ndarray, uu: np.ndarray) -> list[list[np.ndarray]]:
        out = []
        for row in knots_ipm._rows_at(rows, s, uu, True):
            shape = row.c.shape
            out.append([np.broadcast_to(g, shape) for g in (*row.grad, row.c_w)])
        return out

    def hess(row: knots_ipm._Row, i: int, j: int) -> np.ndarray:
        value = row.hess.get((min(i, j), max(i, j)), 0.0)
        return np.broadcast_to(value, row.c.shape)

    def numeric(s_step: np.ndarray, u_step: np.ndarray) -> list[list[np.ndarray]]:
        plus, minus = grads(sigma + s_step, u + u_step), grads(sigma - s_step, u - u_step)
        return [
            [(p - m) / (2 * h) for p, m in zip(pr, mr, strict=True)]
            for pr, mr in zip(plus, minus, strict=True)
        ]

    # along T: column 1 of the core Hessian, and no slack-core second derivative
    u_step = np.zeros_like(u)
    u_step[:, 0] = h
    for row, num in zip(exact, numeric(np.zeros(7), u_step), strict=True):
        for i in range(3):
            np.testing.assert_allclose(num[i], hess(row, i, 1), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(num[3], 0.0, atol=1e-5)
    # along the even knots' σ: the first knot of even segments, the second of odd ones
    s_step = np.where(np.arange(7) % 2 == 0, h, 0.0)
    for row, num in zip(exact, numeric(s_step, np.zeros_like(u)), strict=True):
        for i in range(3):
            np.testing.assert_allclose(num[i][even], hess(row, i, 0)[even], rtol=1e-5, atol=1e-5)
            np.testing.assert_allclose(num[i][~even], hess(row, i, 2)[~even], rtol=1e-5, atol=1e-5)
    # along every slack: c_ww, and no core change
    u_step = np.zeros_like(u)
    u_step[:, 1:] = h
    for row, num in zip(exact, numeric(np.zeros(7), u_step), strict=True):
        np.testing.assert_allclose(num[3], np.broadcast_to(row.c_ww, row.c.shape), atol=1e-5)
        for i in range(3):
            np.testing.assert_allclose(num[i], 0.0, atol=1e-5)
