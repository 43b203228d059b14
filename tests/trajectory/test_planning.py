"""plan(): always passes check, dense sampling agrees, given times kept, strictness."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajectory import (
    TANGENT_METHODS,
    CubicHermite,
    Infeasible,
    InvalidInput,
    JointLimits,
    LimitViolation,
    Quantity,
    check,
    plan,
)


@st.composite
def planning_problem(
    draw: st.DrawFn,
) -> tuple[np.ndarray, JointLimits, str, np.ndarray, np.ndarray]:
    k = draw(st.integers(2, 8))
    j = draw(st.integers(1, 4))
    lo = np.array(draw(st.lists(st.floats(-4.0, -0.5), min_size=j, max_size=j)))
    hi = np.array(draw(st.lists(st.floats(0.5, 4.0), min_size=j, max_size=j)))
    fractions = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=k * j, max_size=k * j)))
    # Waypoints inside the limits, sometimes exactly on a bound or repeated.
    p = np.clip(lo + fractions.reshape(k, j) * (hi - lo), lo, hi)
    if draw(st.booleans()):
        p[draw(st.integers(0, k - 1))] = hi
    if k > 2 and draw(st.booleans()):
        i = draw(st.integers(1, k - 1))
        p[i] = p[i - 1]
    positive = st.floats(0.2, 10.0)
    vel = np.array(draw(st.lists(positive, min_size=j, max_size=j)))
    acc = draw(st.lists(positive, min_size=j, max_size=j))
    jerk = draw(st.one_of(st.none(), st.lists(st.floats(1.0, 50.0), min_size=j, max_size=j)))
    limits = JointLimits(np.stack([lo, hi], axis=1), vel, acc, jerk)
    method = draw(st.sampled_from(TANGENT_METHODS))
    v_frac = draw(st.sampled_from([0.0, 0.0, 0.3]))
    signs = np.array(draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=2 * j, max_size=2 * j)))
    v0 = v_frac * vel * signs[:j]
    v1 = v_frac * vel * signs[j:]
    return p, limits, method, v0, v1


def _dense_excess(traj: CubicHermite, limits: JointLimits, n: int = 10_000) -> float:
    """Largest relative excess over any limit found by dense sampling (<= 0 is within)."""
    t = np.linspace(traj.start_time, traj.end_time, n)
    p, v, a = traj.state(t)
    span = limits.upper - limits.lower
    excess = [
        float(((p - limits.upper) / span).max()),
        float(((limits.lower - p) / span).max()),
        float((np.abs(v) / limits.velocity - 1).max()),
        float((np.abs(a) / limits.acceleration - 1).max()),
    ]
    if limits.jerk is not None:
        excess.append(float((np.abs(traj.jerk(t)) / limits.jerk - 1).max()))
    return max(excess)


@settings(max_examples=80)
@given(planning_problem())
def test_plan_always_passes_check_and_dense_sampling(
    problem: tuple[np.ndarray, JointLimits, str, np.ndarray, np.ndarray],
) -> None:
    p, limits, method, v0, v1 = problem
    failure: Infeasible | None = None
    try:
        traj = plan(p, limits, tangents=method, start_velocity=v0, end_velocity=v1)
    except Infeasible as exc:
        failure = exc
    if failure is not None:
        # Only allowed when a boundary velocity pushes the first/last segment out of range.
        assert np.any(v0) or np.any(v1)
        assert failure.status == "position_limit"
        # (zero-length segments of repeated waypoints do not count)
        moving = [k for k in range(len(p) - 1) if not np.array_equal(p[k], p[k + 1])] or [0]
        ends = (f"segment {moving[0]} ", f"segment {moving[-1]} ")
        assert str(failure).startswith(ends), str(failure)
        return
    report = check(traj, limits)
    assert report.ok, report.table()
    assert max(e.ratio for e in report.entries) <= 1.0 + 1e-12
    assert _dense_excess(traj, limits) <= 1e-9
    np.testing.assert_array_equal(traj.positions, p)
    np.testing.assert_array_equal(traj.velocities[0], v0)
    np.testing.assert_array_equal(traj.velocities[-1], v1)
    assert traj.start_time == 0.0


def test_single_rest_to_rest_segment_is_time_optimal_for_a_cubic() -> None:
    # A rest-to-rest cubic over distance D: v_max = 1.5 D / T, a_max = 6 D / T², j = 12 D / T³.
    limits = JointLimits([[-5, 5]], velocity=1.0, acceleration=2.0, jerk=4.0)
    traj = plan([[0.0], [3.0]], limits)
    expected = max(1.5 * 3.0 / 1.0, np.sqrt(6 * 3.0 / 2.0), np.cbrt(12 * 3.0 / 4.0))
    assert traj.duration == pytest.approx(expected, rel=1e-6)
    assert check(traj, limits).ok


def test_plan_is_not_needlessly_slow_on_the_anchor_problem() -> None:
    rng = np.random.default_rng(2024)
    waypoints = rng.uniform(-2.0, 2.0, size=(10, 6))
    limits = JointLimits(np.tile([-np.pi, np.pi], (6, 1)), velocity=2.0, acceleration=5.0)
    traj = plan(waypoints, limits)
    assert check(traj, limits).ok
    # toppra's time-optimal duration on this problem is 14.076 s (anchors.md); plan is a
    # heuristic on a different (C1 Hermite) path, so allow a margin, but not a big one.
    assert traj.duration < 1.4 * 14.076


def test_given_times_are_kept_and_checked() -> None:
    limits = JointLimits([[-2, 2], [-2, 2]], velocity=1.0, acceleration=2.0)
    p = [[0.0, 0.0], [1.0, -1.0], [0.0, 0.5]]
    traj = plan(p, limits, times=[0.0, 0.5, 1.0])
    np.testing.assert_array_equal(traj.times, [0.0, 0.5, 1.0])
    assert not check(traj, limits).ok
    with pytest.raises(LimitViolation) as info:
        plan(p, limits, times=[0.0, 0.5, 1.0], strict=True)
    err = info.value
    worst = check(traj, limits).violations[0]
    assert err.joint == worst.joint
    assert err.quantity == worst.quantity.value
    assert err.time == pytest.approx(worst.time)
    assert err.ratio == pytest.approx(worst.ratio)
    assert err.joint in str(err)
    assert worst.quantity.value in str(err)
    assert "ratio" in str(err)
    slow = plan(p, limits, times=[0.0, 10.0, 20.0], strict=True)
    assert check(slow, limits).ok


def test_given_velocities_are_used() -> None:
    limits = JointLimits([[-2, 2]], velocity=1.0, acceleration=2.0)
    traj = plan([[0.0], [1.0], [0.0]], limits, times=[0, 2, 4], velocities=[[0], [0.2], [0]])
    np.testing.assert_array_equal(traj.velocities[:, 0], [0.0, 0.2, 0.0])
    with pytest.raises(InvalidInput, match="start_velocity disagrees"):
        plan([[0.0], [1.0]], limits, times=[0, 2], velocities=[[0], [0]], start_velocity=0.5)
    with pytest.raises(InvalidInput, match="only be given together with times"):
        plan([[0.0], [1.0]], limits, velocities=[[0], [0]])


def test_overshooting_tangents_fall_back_to_monotone_inside_position_limits() -> None:
    # Catmull-Rom and C2 overshoot 1.0 between these waypoints; plan must stay in [-1, 1].
    p = np.array([[0.0], [0.95], [1.0], [0.95], [-1.0], [-0.9], [-1.0]])
    limits = JointLimits([[-1.0, 1.0]], velocity=2.0, acceleration=5.0)
    for method in ("catmull-rom", "c2"):
        times = np.arange(len(p), dtype=float)
        free = CubicHermite(times, p, _tangents(times, p, method))
        assert not check(free, limits).ok  # the raw method does overshoot
        traj = plan(p, limits, tangents=method)
        report = check(traj, limits)
        assert report.ok, report.table()
        assert report.worst(Quantity.POSITION).ratio <= 1.0 + 1e-12


def _tangents(times: np.ndarray, p: np.ndarray, method: str) -> np.ndarray:
    from trajectory import tangents

    return tangents(times, p, method)


def test_boundary_velocity_out_of_the_range_is_infeasible() -> None:
    limits = JointLimits([[-1.0, 1.0]], velocity=2.0, acceleration=5.0)
    with pytest.raises(Infeasible) as info:
        plan([[1.0], [0.0]], limits, start_velocity=1.0)
    assert info.value.status == "position_limit"
    assert "j0" in str(info.value)
    assert info.value.binding


def test_nonzero_boundary_velocities_are_planned() -> None:
    limits = JointLimits([[-3.0, 3.0]] * 2, velocity=2.0, acceleration=5.0, jerk=30.0)
    p = [[0.0, 0.0], [1.0, 1.0], [2.0, -1.0]]
    for method in TANGENT_METHODS:
        traj = plan(p, limits, tangents=method, start_velocity=[1.0, 0.5], end_velocity=1.9)
        assert check(traj, limits).ok
        assert _dense_excess(traj, limits) <= 1e-9
        np.testing.assert_array_equal(traj.velocities[-1], [1.9, 1.9])


@pytest.mark.parametrize("method", TANGENT_METHODS)
def test_boundary_speed_exactly_at_the_limit(method: str) -> None:
    limits = JointLimits([[-3.0, 3.0]] * 2, velocity=2.0, acceleration=5.0)
    p = [[0.0, 0.0], [1.5, 1.0], [2.5, -1.0]]
    traj = plan(p, limits, tangents=method, start_velocity=[2.0, 2.0], end_velocity=[2.0, -2.0])
    report = check(traj, limits)
    assert report.ok, report.table()
    assert report.worst("velocity").ratio == pytest.approx(1.0)


def test_all_waypoints_equal_but_velocity_changes() -> None:
    limits = JointLimits([[-3.0, 3.0]] * 2, velocity=2.0, acceleration=5.0)
    traj = plan([[0.0, 1.0]] * 3, limits, start_velocity=[1.0, 0.0], end_velocity=[-1.0, 0.5])
    assert traj.duration > 0
    assert check(traj, limits).ok
    np.testing.assert_array_equal(traj.velocities[0], [1.0, 0.0])
    np.testing.assert_array_equal(traj.velocities[-1], [-1.0, 0.5])


def test_repeated_waypoints_become_zero_length_segments() -> None:
    limits = JointLimits([[-3.0, 3.0]], velocity=2.0, acceleration=5.0)
    traj = plan([[0.0], [1.0], [1.0], [0.0]], limits)
    assert traj.times[1] == traj.times[2]
    assert check(traj, limits).ok
    still = plan([[1.0], [1.0]], limits)
    assert still.duration == 0.0


@settings(max_examples=60)
@given(
    st.floats(0.1, 1.5) | st.floats(-1.5, -0.1),
    st.floats(5e-324, 1e-12) | st.floats(-1e-12, -5e-324),
    st.sampled_from(TANGENT_METHODS),
    st.booleans(),
)
def test_a_tiny_step_between_waypoints_is_planned_through_every_waypoint(
    big: float, tiny: float, method: str, reverse: bool
) -> None:
    # plan([[1.0], [2.4e-135], [0.0]]) used to raise "times[1] == times[2] makes a
    # zero-length segment": the tiny step's duration was lost when the times were summed.
    limits = JointLimits([[-2.0, 2.0]], velocity=1.0, acceleration=4.0, jerk=30.0)
    p = np.array([[big], [tiny], [0.0]])[:: -1 if reverse else 1]
    traj = plan(p, limits, tangents=method)
    np.testing.assert_array_equal(traj.positions, p)  # every waypoint, none merged
    np.testing.assert_allclose(traj.position(traj.times), p, rtol=0.0, atol=1e-15)
    assert np.all(np.diff(traj.times) > 0.0)
    assert check(traj, limits).ok
    assert _dense_excess(traj, limits) <= 1e-9


def test_names_come_from_limits_or_argument() -> None:
    limits = JointLimits([[-3.0, 3.0]] * 2, 2.0, 5.0, joint_names=("a", "b"))
    assert plan([[0, 0], [1, 1]], limits).joint_names == ("a", "b")
    unnamed = JointLimits([[-3.0, 3.0]] * 2, 2.0, 5.0)
    assert plan([[0, 0], [1, 1]], unnamed, joint_names=["x", "y"]).joint_names == ("x", "y")
    assert plan([[0, 0], [1, 1]], unnamed).joint_names == ("j0", "j1")
    with pytest.raises(InvalidInput, match="differ from the limits"):
        plan([[0, 0], [1, 1]], limits, joint_names=["x", "y"])
