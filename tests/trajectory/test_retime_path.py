"""retime(mode="path"): time-optimal speed along the fixed path (LP, jerk NLP)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import trajectory as tj
from tests._helpers import CASE, dense_ratios, make_case, no_jerk
from trajectory.errors import Infeasible, InvalidInput
from trajectory.retime import SolverCache, tuning
from trajectory.retime import grid as retime_grid
from trajectory.retime import rows as retime_rows

DENSE_TOL = 1e-3  # the standard: dense samples within 0.1% of every limit


@settings(max_examples=25, deadline=None)
@given(**CASE, n_k=st.integers(2, 8), gridpoints=st.sampled_from([50, 120, 300]))
def test_dense_samples_within_limits_and_path_kept(
    seed: int, n_k: int, n_j: int, method: str, gridpoints: int
) -> None:
    rng = np.random.default_rng(seed)
    limits = tj.JointLimits(
        np.tile([-2.0, 2.0], (n_j, 1)), rng.uniform(0.5, 3.0, n_j), rng.uniform(1.0, 10.0, n_j)
    )
    planned = tj.plan(rng.uniform(-1.5, 1.5, (n_k, n_j)), limits, tangents=method)
    result = tj.retime(planned, limits, "path", gridpoints=gridpoints)
    motion = result.trajectory
    assert isinstance(motion, tj.PathMotion)
    assert isinstance(motion, tj.Motion)
    ratios = dense_ratios(motion, limits)
    assert max(ratios.values()) <= 1.0 + DENSE_TOL, ratios
    # The path is the input's: positions at the grid equal the input at the grid's s.
    np.testing.assert_allclose(
        motion.position(motion.grid_times), planned.position(motion.grid), atol=1e-9
    )
    np.testing.assert_allclose(motion.position(motion.end_time), planned.positions[-1])
    assert result.duration == pytest.approx(motion.duration)
    assert result.stats.solver == "reach"


def test_time_optimal_beats_the_planned_timing() -> None:
    rng = np.random.default_rng(2024)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (6, 1)), 2.0, 5.0)
    planned = tj.plan(rng.uniform(-2, 2, (10, 6)), limits)
    result = tj.retime(planned, limits, "path", gridpoints=500)
    assert result.duration < 0.9 * planned.duration
    assert result.stats.stretch < 1.001
    assert max(dense_ratios(result.trajectory, limits).values()) <= 1.0 + DENSE_TOL


def test_sampler_and_evaluate_agree() -> None:
    rng = np.random.default_rng(5)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (3, 1)), 2.0, 5.0)
    motion = tj.retime(tj.plan(rng.uniform(-2, 2, (5, 3)), limits), limits, "path").trajectory
    sampler = motion.sampler()
    times = np.linspace(motion.start_time - 0.5, motion.end_time + 0.5, 777)
    for t in times:
        p, v, a = sampler.state(float(t))
        np.testing.assert_allclose(p, motion.position(t), atol=1e-12)
        np.testing.assert_allclose(v, motion.velocity(t), atol=1e-12)
        np.testing.assert_allclose(a, motion.acceleration(t), atol=1e-12)
    np.testing.assert_allclose(sampler.position(motion.end_time), motion.position(times[-1]))
    assert motion.evaluate(times, 1).shape == (777, 3)
    assert motion.position(0.3).shape == (3,)
    # Held end state beyond the ends (like CubicHermite).
    np.testing.assert_allclose(motion.velocity(motion.end_time + 1.0), 0.0, atol=1e-12)


def test_velocity_continuous_and_derivatives_consistent() -> None:
    rng = np.random.default_rng(8)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0)
    motion = tj.retime(tj.plan(rng.uniform(-2, 2, (6, 2)), limits), limits, "path").trajectory
    t = np.linspace(motion.start_time, motion.end_time, 4001)
    dt = t[1] - t[0]
    p = motion.position(t)
    v = motion.velocity(t)
    np.testing.assert_allclose(np.diff(p, axis=0) / dt, 0.5 * (v[1:] + v[:-1]), atol=3e-3)
    tg = motion.grid_times[1:-1]
    np.testing.assert_allclose(motion.velocity(tg - 1e-9), motion.velocity(tg), atol=1e-6)


@pytest.mark.parametrize("tangents", ["monotone", "c2"])
def test_velocity_between_sub_samples_is_within_the_limit(tangents: str) -> None:
    # A slow velocity limit with a fast acceleration limit and a coarse grid: the velocity
    # q'(s)^2 b(s) peaks between the 8 sub-samples of an interval (it used to exceed the limit
    # by 0.22% there, more than the 0.1%); the check now finds each interval's maximum.
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 0.1, 10.0)
    waypoints = np.random.default_rng(4).uniform(-2, 2, (4, 2))
    planned = tj.plan(waypoints, limits, tangents=tangents)
    motion = tj.retime(planned, limits, "path", gridpoints=50).trajectory
    assert dense_ratios(motion, limits, n=200001)["velocity"] <= 1.0 + 1e-9


def test_to_hermite_passes_check_exactly() -> None:
    rng = np.random.default_rng(9)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (3, 1)), 2.0, 5.0)
    result = tj.retime(tj.plan(rng.uniform(-2, 2, (6, 3)), limits), limits, "path")
    refit = result.trajectory.to_hermite(limits)
    assert tj.check(refit, limits).ok
    assert refit.duration == pytest.approx(result.duration, rel=0.02)


def test_jerk_limit_on_c2_path() -> None:
    rng = np.random.default_rng(2024)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (6, 1)), 2.0, 5.0, jerk=20.0)
    planned = tj.plan(rng.uniform(-2, 2, (10, 6)), no_jerk(limits), tangents="c2")
    free = tj.retime(planned, limits, "path", gridpoints=200, jerk=False)
    limited = tj.retime(planned, limits, "path", gridpoints=200, jerk=True)
    ratios = dense_ratios(limited.trajectory, limits)
    assert max(ratios.values()) <= 1.0 + DENSE_TOL, ratios
    assert ratios["jerk"] > 0.9  # the jerk limit binds (up to the uniform stretch)
    assert limited.duration > free.duration
    assert limited.stats.solver == "reach+ipopt"
    # Acceleration is continuous in time (s̈ continuous, C2 path).
    motion = limited.trajectory
    tg = motion.grid_times[1:-1]
    np.testing.assert_allclose(
        motion.acceleration(tg - 1e-9), motion.acceleration(tg), atol=1e-4 * 5.0
    )


def test_jerk_on_c1_path_is_refused_with_advice() -> None:
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0, jerk=20.0)
    planned = tj.plan([[0, 0], [1, -1], [2, 0.5], [0, 0]], no_jerk(limits))
    with pytest.raises(InvalidInput, match="tangents='c2'"):
        tj.retime(planned, limits, "path", jerk=True)


def test_nonzero_path_speed_at_the_ends() -> None:
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0)
    wp = [[0.0, 0.0], [1.0, -1.0], [2.0, 0.5], [1.0, 1.0]]
    planned = tj.plan(wp, limits, start_velocity=[0.5, -0.5], end_velocity=[-0.3, 0.2])
    result = tj.retime(planned, limits, "path", start_speed=1.0, end_speed=1.0)
    motion = result.trajectory
    # The path speed at the ends is kept, divided by the uniform stretch (if one was needed).
    c = result.stats.stretch
    assert c < 1.001
    np.testing.assert_allclose(motion.velocity(motion.start_time), np.array([0.5, -0.5]) / c)
    np.testing.assert_allclose(motion.velocity(motion.end_time), np.array([-0.3, 0.2]) / c)
    assert max(dense_ratios(motion, limits).values()) <= 1.0 + DENSE_TOL


def test_too_fast_end_speed_is_infeasible_and_names_the_joint() -> None:
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0, joint_names=("hip", "knee"))
    planned = tj.plan([[0.0, 0.0], [1.0, 1.0]], limits, end_velocity=[0.1, 1.5])
    with pytest.raises(Infeasible, match="knee") as info:
        tj.retime(planned, limits, "path", end_speed=2.0)
    assert info.value.status == "infeasible_boundary"
    assert info.value.binding == ("knee velocity at end",)


def test_bad_arguments() -> None:
    limits = tj.JointLimits([[-3.0, 3.0]], 2.0, 5.0)
    planned = tj.plan([[0.0], [1.0], [0.0], [1.0]], limits)
    with pytest.raises(InvalidInput, match="gridpoints"):
        tj.retime(planned, limits, "path", gridpoints=3)
    with pytest.raises(InvalidInput, match="solver"):
        tj.retime(planned, limits, "path", solver="gurobi")
    with pytest.raises(InvalidInput, match="start_speed"):
        tj.retime(planned, limits, "path", start_speed=-1.0)
    with pytest.raises(InvalidInput, match="order"):
        tj.retime(planned, limits, "path").trajectory.evaluate(0.0, 4)


def test_clp_agrees_with_highs() -> None:
    rng = np.random.default_rng(4)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (3, 1)), 2.0, 5.0)
    planned = tj.plan(rng.uniform(-2, 2, (5, 3)), limits)
    ref = tj.retime(planned, limits, "path", gridpoints=100, solver="highs")
    other = tj.retime(planned, limits, "path", gridpoints=100, solver="clp")
    assert other.duration == pytest.approx(ref.duration, rel=1e-4)
    assert other.stats.solver == "clp"


def test_lp_is_built_once_per_shape() -> None:
    rng = np.random.default_rng(12)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0)
    cache = SolverCache()
    first = tj.plan(rng.uniform(-2, 2, (5, 2)), limits)
    tj.retime(first, limits, "path", gridpoints=77, cache=cache, solver="highs")
    assert ("path_lp", 76, 2 * 2 + 2 + 3, "highs") in cache  # 2 joints: ends, midpoints, velocity
    misses = cache.misses
    # A repeated solve of the same shape reuses the built LP: only the solve is paid.
    again = tj.CubicHermite(first.times, first.positions + 0.1, first.velocities)
    tj.retime(again, limits, "path", gridpoints=77, cache=cache, solver="highs")
    assert cache.misses == misses
    assert cache.hits >= 1


def test_path_leaving_position_limits_is_infeasible() -> None:
    limits = tj.JointLimits([[-1.0, 1.0]], 2.0, 5.0)
    traj = tj.CubicHermite([0.0, 1.0], [[0.0], [0.9]], [[6.0], [0.0]])  # overshoots 1.0
    with pytest.raises(Infeasible, match="position limits") as info:
        tj.retime(traj, limits, "path")
    assert info.value.status == "position_limit"


def test_robustness_200_seeded_cases() -> None:
    """Near-duplicates, U-turns, straight stretches, a still joint: success or a clear error."""
    for seed in range(200):
        wp, limits = make_case(seed)
        method = ("monotone", "catmull-rom", "c2")[seed % 3]
        planned = tj.plan(wp, no_jerk(limits), tangents=method)
        with_jerk = method == "c2" and seed % 4 == 0
        failure: InvalidInput | None = None
        try:
            result = tj.retime(planned, limits, "path", jerk=with_jerk, gridpoints=60)
        except InvalidInput as err:
            failure = err
        if failure is not None:
            # plan() switched knots of this "c2" path to monotone (position limits): not C2.
            assert with_jerk, (seed, str(failure))
            assert "tangents='c2'" in str(failure)
            continue
        used = limits if with_jerk else no_jerk(limits)
        ratios = dense_ratios(result.trajectory, used, n=4001)
        assert max(ratios.values()) <= 1.0 + DENSE_TOL, (seed, ratios)
        if not with_jerk:
            assert result.duration <= planned.duration * 1.001, seed


def test_jerk_slots_give_the_all_joint_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    """The jerk NLP holds rows for the 2 tightest joints per node/interval only; the answer is
    the one with rows for every joint, and the limits hold densely."""
    rng = np.random.default_rng(31)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (4, 1)), 2.0, 5.0, jerk=15.0)
    planned = tj.plan(rng.uniform(-2, 2, (6, 4)), no_jerk(limits), tangents="c2")
    slots = tj.retime(planned, limits, "path", gridpoints=120, jerk=True, cache=SolverCache())
    monkeypatch.setattr(tuning, "JERK_SLOTS", 4)
    full = tj.retime(planned, limits, "path", gridpoints=120, jerk=True, cache=SolverCache())
    assert slots.duration == pytest.approx(full.duration, rel=1e-5)
    ratios = dense_ratios(slots.trajectory, limits)
    assert max(ratios.values()) <= 1.0 + DENSE_TOL, ratios


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n_j=st.integers(1, 6),
    zero=st.booleans(),
)
def test_acceleration_bound_is_the_two_variable_lp_optimum(seed: int, n_j: int, zero: bool) -> None:
    """The implied bound on b alone equals max b s.t. |q' a + q'' b| <= amax (linprog)."""
    linprog = pytest.importorskip("scipy.optimize").linprog
    rng = np.random.default_rng(seed)
    q1 = rng.normal(0.0, 2.0, (1, n_j))
    q2 = rng.normal(0.0, 2.0, (1, n_j))
    if zero:
        q1[0, 0] = 0.0  # a joint at rest on the path: bounds b by itself
    amax = rng.uniform(0.5, 5.0, n_j)
    got = float(retime_rows.acceleration_bound(q1, q2, amax)[0])
    a_ub = np.vstack((np.c_[q1[0], q2[0]], -np.c_[q1[0], q2[0]]))
    res = linprog(
        [0.0, -1.0],
        A_ub=a_ub,
        b_ub=np.concatenate((amax, amax)),
        bounds=[(None, None), (0.0, 1e9)],
        method="highs",
    )
    assert res.status == 0
    want = -float(res.fun)
    if want >= 1e9 * (1 - 1e-9):
        assert not np.isfinite(got) or got >= 1e8
    else:
        assert got == pytest.approx(want, rel=1e-7)


def test_adaptive_grid_robustness_200_seeded_cases() -> None:
    """grid="adaptive" on the same 200 cases: dense within limits, never slower than planned."""
    for seed in range(200):
        wp, limits = make_case(seed)
        method = ("monotone", "catmull-rom", "c2")[seed % 3]
        plain = no_jerk(limits)
        planned = tj.plan(wp, plain, tangents=method)
        result = tj.retime(planned, plain, "path", gridpoints=60, grid="adaptive")
        ratios = dense_ratios(result.trajectory, plain, n=4001)
        assert max(ratios.values()) <= 1.0 + DENSE_TOL, (seed, ratios)
        assert result.duration <= planned.duration * 1.001, seed
        if not isinstance(result.trajectory, tj.PathMotion):
            assert result.stats.status == "nothing to do", seed  # the path does not move
            continue
        grid = result.trajectory.grid
        assert grid.size == 60, seed
        assert np.all(np.diff(grid) > 0), seed
        distinct = planned.times[np.concatenate(([True], np.diff(planned.times) > 0))]
        assert np.isin(distinct, grid).all(), seed  # every knot is a grid point


def test_adaptive_grid_is_denser_where_the_path_bends() -> None:
    """One segment bends hard (large q''), the other barely: the first gets more points."""
    traj = tj.CubicHermite([0.0, 1.0, 2.0], [[0.0], [1.0], [1.05]], [[0.0], [0.1], [0.0]])
    knots = traj.times
    coef = traj.coefficients()
    _s_uni, seg_uni = retime_grid.make_grid(knots, 41)
    s_ad, seg_ad = retime_grid.make_grid(knots, 41, coef, np.array([5.0]))
    assert np.bincount(seg_uni).tolist() == [20, 20]
    counts = np.bincount(seg_ad)
    assert counts.sum() == 40
    assert counts[0] > counts[1] >= 8  # (1 - α) keeps a uniform share
    assert (s_ad[0], s_ad[counts[0]], s_ad[-1]) == (0.0, 1.0, 2.0)
    with pytest.raises(InvalidInput, match="grid"):
        tj.retime(traj, tj.JointLimits([[-3.0, 3.0]], 2.0, 5.0), "path", grid="fine")
