"""Optimality of the c1 knots barrier method (issues 13 and 15): on seeded problems it
converges (no iteration limit, no fallback) to IPOPT's optimum on the same NLP."""

from __future__ import annotations

import numpy as np
import pytest

import trajectory as tj
from tests.trajectory._knots import knots_problem
from tests.trajectory.test_retime_knots_barrier import _problem
from trajectory.retime import SolverCache, knots_ipm, tuning
from trajectory.retime.knots_nlp import solve_knots

#: The barrier's total duration is IPOPT's within this share (both stop at a KKT tolerance:
#: the barrier at μ = tuning.IPM_MU_FINAL, IPOPT at tol 1e-9).
SAME_OPTIMUM = 2e-6


@pytest.mark.parametrize("seed", range(6))
def test_barrier_converges_to_ipopts_optimum_on_mid_size_moves(seed: int) -> None:
    # Oracle: IPOPT (knots_nlp) on the same NLP from the same feasible guess.
    rng = np.random.default_rng(100 + seed)
    n_k, n_j = int(rng.integers(20, 41)), int(rng.integers(2, 7))
    problem, _limits = _problem(100 + seed, n_k, n_j, jerk=seed % 2 == 0)
    ref = solve_knots(problem, None, cache=SolverCache())
    ours = knots_ipm.solve_knots_c1(problem)
    assert ref.success, ref.status
    assert ours.success, ours.status
    assert ours.status == "Solve_Succeeded"
    assert ours.iterations <= tuning.IPM_MAX_STEPS // 2, ours.iterations  # well within the cap
    total, best = float(ours.durations.sum()), float(ref.durations.sum())
    assert abs(total / best - 1.0) <= SAME_OPTIMUM, (total, best)


def test_retime_uses_the_converged_barrier_without_fallback() -> None:
    rng = np.random.default_rng(13)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (6, 1)), 2.0, 5.0)
    wp = np.clip(np.cumsum(rng.uniform(-0.3, 0.3, (100, 6)), axis=0), -2.5, 2.5)
    planned = tj.plan(wp, limits)
    assert tuning.KNOTS_BARRIER_FROM <= 99 * 6  # the barrier range
    result = tj.retime(planned, limits, "knots", cache=SolverCache())
    assert result.stats.solver == "barrier"
    assert result.stats.status == "Solve_Succeeded"  # not "fallback: ...", not a last iterate
    assert result.stats.iterations <= tuning.IPM_MAX_STEPS // 2
    assert isinstance(result.trajectory, tj.CubicHermite)
    assert tj.check(result.trajectory, limits).ok
    assert result.duration < planned.duration


def _walk(n_k: int, seed: int) -> tuple[tj.CubicHermite, tj.JointLimits]:
    """The benchmark's 6-joint random walk (clipped at ±2.5 rad): it has stops and
    single-joint segments whose optimum is many times shorter than the input's."""
    rng = np.random.default_rng(seed)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (6, 1)), 2.0, 5.0)
    wp = np.clip(np.cumsum(rng.uniform(-0.3, 0.3, (n_k, 6)), axis=0), -2.5, 2.5)
    return tj.plan(wp, limits), limits


def test_barrier_converges_to_ipopts_optimum_on_300_waypoints() -> None:
    # Oracle: IPOPT (knots_nlp) on the same NLP from the same feasible guess.
    planned, limits = _walk(300, 5)
    problem = knots_problem(planned, limits)
    assert problem.positions.shape[0] > 250  # most waypoints are distinct
    ours = knots_ipm.solve_knots_c1(problem)
    assert ours.status == "Solve_Succeeded", (ours.status, ours.iterations)
    ref = solve_knots(problem, None, cache=SolverCache())
    assert ref.success, ref.status
    total, best = float(ours.durations.sum()), float(ref.durations.sum())
    assert abs(total / best - 1.0) <= SAME_OPTIMUM, (total, best)
    result = tj.retime(planned, limits, "knots", cache=SolverCache())
    assert result.stats.solver == "barrier"
    assert result.stats.status == "Solve_Succeeded"  # no fallback, not a last iterate
    assert isinstance(result.trajectory, tj.CubicHermite)
    assert tj.check(result.trajectory, limits).ok
    assert result.duration <= planned.duration
