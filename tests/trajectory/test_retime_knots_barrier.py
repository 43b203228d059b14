"""The c1 knots problem by the O(K) barrier method (trajectory.retime.knots_ipm): the same
optimum as IPOPT on the same NLP, exact derivatives, nothing built per shape."""

from __future__ import annotations

import numpy as np
import pytest

import trajectory as tj
from tests.trajectory._knots import knots_problem
from trajectory.retime import SolverCache, knots_ipm, tuning
from trajectory.retime.knots_nlp import KnotProblem, solve_knots


def _problem(seed: int, n_k: int, n_j: int, jerk: bool) -> tuple[KnotProblem, tj.JointLimits]:
    rng = np.random.default_rng(seed)
    limits = tj.JointLimits(
        np.tile([-2.0, 2.0], (n_j, 1)),
        rng.uniform(0.5, 3.0, n_j),
        rng.uniform(1.0, 10.0, n_j),
        jerk=rng.uniform(5.0, 80.0, n_j) if jerk else None,
    )
    planned = tj.plan(rng.uniform(-1.5, 1.5, (n_k, n_j)), limits)

    problem = knots_problem(planned, limits)
    return problem, limits


def test_barrier_reaches_ipopts_optimum() -> None:
    # Oracle: IPOPT on the same NLP (knots_nlp), from the same feasible guess, on seeded
    # problems (the barrier method may stall on a tiny one: retime then runs IPOPT).
    outcomes = {"same": 0, "stalled": 0}
    for seed in range(40):
        rng = np.random.default_rng(seed)
        n_k, n_j, jerk = int(rng.integers(3, 13)), int(rng.integers(1, 5)), seed % 2 == 0
        problem, limits = _problem(seed, n_k, n_j, jerk)
        ref = solve_knots(problem, None, cache=SolverCache())
        ours = knots_ipm.solve_knots_c1(problem)
        if not (ours.success and ref.success):
            outcomes["stalled"] += not ours.success
            continue
        assert ours.durations.sum() <= ref.durations.sum() * (1 + 1e-6), seed
        assert ours.durations.sum() >= ref.durations.sum() * (1 - 1e-4), seed  # same optimum
        t = np.concatenate(([0.0], np.cumsum(ours.durations)))
        traj = tj.CubicHermite(t, problem.positions, ours.velocities)
        used = (
            limits
            if jerk
            else tj.JointLimits(limits.position, limits.velocity, limits.acceleration)
        )
        worst = tj.check(traj, used).worst()
        assert worst.ratio <= 1.0 + 1e-7, (seed, worst)  # feasible up to the last μ
        outcomes["same"] += 1
    assert outcomes["same"] >= 38, outcomes


def test_row_derivatives_match_central_differences() -> None:
    # Oracle: numerical derivatives of the row values (a code path without derivatives).
    problem, _limits = _problem(4, 7, 3, jerk=True)
    rows = knots_ipm._Rows(problem, float(problem.durations.sum()))
    rng = np.random.default_rng(0)
    sigma = 1.0 + 0.1 * rng.uniform(-1, 1, 7)
    u = np.hstack((problem.durations[:, None] * 1.3, rng.uniform(0.1, 0.5, (6, 6))))
    exact = knots_ipm._rows_at(rows, sigma, u, True)
    h = 1e-6
    even = np.arange(6) % 2 == 0

    def numeric(s_step: np.ndarray, u_step: np.ndarray) -> list[np.ndarray]:
        plus = knots_ipm._rows_at(rows, sigma + s_step, u + u_step, False)
        minus = knots_ipm._rows_at(rows, sigma - s_step, u - u_step, False)
        return [(p.c - m.c) / (2 * h) for p, m in zip(plus, minus, strict=True)]

    # Knots 0, 2, 4, 6 moved: even segments see their first knot move, odd ones their second.
    s_step = np.where(np.arange(7) % 2 == 0, h, 0.0)
    for row, num in zip(exact, numeric(s_step, np.zeros_like(u)), strict=True):
        grad_a = np.broadcast_to(row.grad[0], row.c.shape)
        grad_b = np.broadcast_to(row.grad[2], row.c.shape)
        np.testing.assert_allclose(num[even], grad_a[even], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(num[~even], grad_b[~even], rtol=1e-5, atol=1e-6)
    u_step = np.zeros_like(u)
    u_step[:, 0] = h
    for row, num in zip(exact, numeric(np.zeros(7), u_step), strict=True):
        grad_t = np.broadcast_to(row.grad[1], row.c.shape)
        np.testing.assert_allclose(num, grad_t, rtol=1e-5, atol=1e-6)
    u_step = np.zeros_like(u)
    u_step[:, 1:] = h  # every slack: a row depends on one slack only
    for row, num in zip(exact, numeric(np.zeros(7), u_step), strict=True):
        grad_w = np.broadcast_to(row.c_w, row.c.shape)
        np.testing.assert_allclose(num, grad_w, rtol=1e-5, atol=1e-6)


def test_c1_builds_nothing_so_a_first_call_costs_a_later_ones() -> None:
    rng = np.random.default_rng(2)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (6, 1)), 2.0, 5.0)
    wp = np.clip(np.cumsum(rng.uniform(-0.3, 0.3, (120, 6)), axis=0), -2.5, 2.5)
    planned = tj.plan(wp, limits)
    assert tuning.KNOTS_BARRIER_FROM <= 119 * 6
    cache = SolverCache()
    first = tj.retime(planned, limits, "knots", cache=cache)
    assert len(cache) == 0
    assert first.stats.solver == "barrier"
    again = tj.retime(planned, limits, "knots", cache=cache)
    assert again.duration == first.duration
    assert isinstance(first.trajectory, tj.CubicHermite)
    assert tj.check(first.trajectory, limits).ok


def test_barrier_failure_falls_back_to_ipopt(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(tuning, "IPM_MAX_STEPS", 1)
    monkeypatch.setattr(tuning, "KNOTS_BARRIER_FROM", 1)
    rng = np.random.default_rng(1)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (3, 1)), 2.0, 5.0)
    planned = tj.plan(rng.uniform(-2, 2, (8, 3)), limits)
    result = tj.retime(planned, limits, "knots", cache=SolverCache())
    assert result.stats.solver == "ipopt"
    assert result.stats.status == "Solve_Succeeded"
    assert isinstance(result.trajectory, tj.CubicHermite)
    assert tj.check(result.trajectory, limits).ok


def test_above_ipopts_bound_a_stalled_barrier_keeps_its_feasible_iterate(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(tuning, "IPM_MAX_STEPS", 8)
    monkeypatch.setattr(tuning, "KNOTS_BARRIER_FROM", 1)
    monkeypatch.setattr(tuning, "KNOTS_MAX_SEGMENT_JOINTS", 1)  # no IPOPT fallback
    rng = np.random.default_rng(1)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (3, 1)), 2.0, 5.0)
    planned = tj.plan(rng.uniform(-2, 2, (8, 3)), limits)
    result = tj.retime(planned, limits, "knots", cache=SolverCache())
    assert result.stats.status == "iteration limit, last feasible iterate"
    assert isinstance(result.trajectory, tj.CubicHermite)
    assert tj.check(result.trajectory, limits).ok
    assert result.duration < planned.duration
