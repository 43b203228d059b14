"""retime(mode="knots"): minimum-time knot times with exact closed-form limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import trajectory as tj
from tests._helpers import CASE, make_case, no_jerk
from trajectory.errors import Infeasible, InvalidInput
from trajectory.retime import DEFAULT_CACHE, SolverCache


def _c2_spline_leaves(planned: tj.CubicHermite, limits: tj.JointLimits) -> bool:
    """Whether the C2 spline on the plan's durations leaves the position limits: then the
    C2 result may be slower than the plan (whose tangents are not C2)."""
    v = tj.tangents(planned.times, planned.positions, "c2", planned.velocities[0],
                    planned.velocities[-1])  # fmt: skip
    spline = tj.CubicHermite(planned.times, planned.positions, v)
    return any(e.quantity is tj.Quantity.POSITION for e in tj.check(spline, limits).violations)


def _limits(n_j: int, rng: np.random.Generator, jerk: bool = False) -> tj.JointLimits:
    return tj.JointLimits(
        np.tile([-2.0, 2.0], (n_j, 1)),
        rng.uniform(0.5, 3.0, n_j),
        rng.uniform(1.0, 10.0, n_j),
        jerk=rng.uniform(5.0, 80.0, n_j) if jerk else None,
    )


@settings(max_examples=25, deadline=None)
@given(**CASE, n_k=st.integers(3, 8), with_jerk=st.booleans())
def test_exactly_within_limits_and_never_slower_than_plan(
    seed: int, n_k: int, n_j: int, method: str, with_jerk: bool
) -> None:
    rng = np.random.default_rng(seed)
    limits = _limits(n_j, rng, jerk=with_jerk)
    wp = rng.uniform(-1.5, 1.5, (n_k, n_j))
    planned = tj.plan(wp, limits, tangents=method)
    continuity = "c2" if method == "c2" else "c1"
    if continuity == "c2":
        # The only documented failure: the C2 spline leaves the position limits.
        try:
            result = tj.retime(planned, limits, "knots", continuity="c2", jerk=with_jerk)
        except Infeasible:
            with pytest.raises(Infeasible, match="position limits"):
                tj.retime(planned, limits, "knots", continuity="c2", jerk=with_jerk)
            return
    else:
        result = tj.retime(planned, limits, "knots", continuity=continuity, jerk=with_jerk)
    report = tj.check(result.trajectory, limits if with_jerk else no_jerk(limits))
    assert report.ok, report.table()
    if not (continuity == "c2" and _c2_spline_leaves(planned, limits)):
        assert result.duration <= planned.duration
    assert result.duration == pytest.approx(result.trajectory.duration)
    np.testing.assert_array_equal(result.trajectory.positions, planned.positions)


def test_jerk_limit_is_exact_and_c2_acceleration_continuous() -> None:
    rng = np.random.default_rng(7)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (3, 1)), 2.0, 5.0, jerk=8.0)
    wp = rng.uniform(-2.0, 2.0, (8, 3))
    planned = tj.plan(wp, limits, tangents="c2")
    result = tj.retime(planned, limits, "knots", continuity="c2", jerk=True)
    traj = result.trajectory
    assert isinstance(traj, tj.CubicHermite)
    report = tj.check(traj, limits)
    assert report.ok, report.table()
    assert report.worst(tj.Quantity.JERK).ratio <= 1.0 + 1e-9
    # The jerk limit binds (the result is not just the unconstrained optimum).
    assert report.worst(tj.Quantity.JERK).ratio > 0.999
    coef = traj.coefficients()
    h = np.diff(traj.times)[:, None]
    left = 2 * coef[:-1, 2] + 6 * coef[:-1, 3] * h[:-1]
    right = 2 * coef[1:, 2]
    np.testing.assert_allclose(left, right, atol=1e-6 * np.abs(coef[:, 2]).max())
    assert result.duration <= planned.duration


def test_c1_keeps_velocity_directions_and_boundary_velocities() -> None:
    rng = np.random.default_rng(3)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (4, 1)), 1.5, 4.0)
    wp = rng.uniform(-2.0, 2.0, (7, 4))
    planned = tj.plan(wp, limits, tangents="catmull-rom", start_velocity=0.3, end_velocity=-0.2)
    result = tj.retime(planned, limits, "knots", continuity="c1")
    v_in = planned.velocities
    v_out = result.trajectory.velocities
    np.testing.assert_allclose(v_out[0], v_in[0], rtol=1e-6)
    np.testing.assert_allclose(v_out[-1], v_in[-1], rtol=1e-6)
    for k in range(1, len(wp) - 1):
        sigma = float(v_out[k] @ v_in[k] / (v_in[k] @ v_in[k]))
        assert sigma >= 0.0
        np.testing.assert_allclose(v_out[k], sigma * v_in[k], atol=1e-12)
    assert tj.check(result.trajectory, limits).ok
    assert result.duration < planned.duration


def test_anchor_sized_problem_is_faster_and_reports_stats() -> None:
    rng = np.random.default_rng(1)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (7, 1)), 2.0, 5.0)
    planned = tj.plan(rng.uniform(-2, 2, (30, 7)), limits)
    result = tj.retime(planned, limits, "knots")
    assert result.duration < planned.duration
    assert result.stats.solver == "ipopt"
    assert result.stats.status == "Solve_Succeeded"
    assert result.stats.iterations > 0
    assert result.stats.solve_time > 0
    assert tj.check(result.trajectory, limits).ok


def test_problem_is_built_once_per_shape() -> None:
    rng = np.random.default_rng(11)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0)
    first = tj.plan(rng.uniform(-2, 2, (9, 2)), limits)
    cache = SolverCache(maxsize=4)
    tj.retime(first, limits, "knots", cache=cache)
    assert (cache.hits, cache.misses, len(cache)) == (0, 1, 1)
    assert ("knots", 9, 2, "c1") in cache
    second = tj.plan(rng.uniform(-2, 2, (9, 2)), limits)
    tj.retime(second, limits, "knots", cache=cache)
    assert (cache.hits, cache.misses) == (1, 1)
    cache.clear()
    assert len(cache) == 0


def test_default_cache_is_used_and_bounded() -> None:
    assert isinstance(DEFAULT_CACHE, SolverCache)
    assert DEFAULT_CACHE.maxsize == 32
    small = SolverCache(maxsize=1)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0)
    rng = np.random.default_rng(3)
    for n_k in (4, 5):
        tj.retime(tj.plan(rng.uniform(-2, 2, (n_k, 2)), limits), limits, "knots", cache=small)
    assert len(small) == 1
    assert ("knots", 5, 2, "c1") in small
    with pytest.raises(InvalidInput, match="cache"):
        tj.retime(tj.plan(rng.uniform(-2, 2, (4, 2)), limits), limits, cache={})  # type: ignore[arg-type]
    with pytest.raises(InvalidInput, match="maxsize"):
        SolverCache(maxsize=0)


def test_repeated_waypoint_keeps_its_zero_length_segment() -> None:
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0)
    wp = [[0.0, 0.0], [1.0, 0.5], [1.0, 0.5], [2.0, -1.0], [0.0, 0.0]]
    planned = tj.plan(wp, limits)
    assert np.any(np.diff(planned.times) == 0)
    for continuity in ("c1", "c2"):
        result = tj.retime(planned, limits, "knots", continuity=continuity)
        traj = result.trajectory
        assert isinstance(traj, tj.CubicHermite)
        assert traj.times.size == planned.times.size
        np.testing.assert_array_equal(np.diff(traj.times) == 0, np.diff(planned.times) == 0)
        assert tj.check(traj, limits).ok


def test_single_segment_shrinks_to_its_limit() -> None:
    limits = tj.JointLimits([[-3.0, 3.0]], 2.0, 5.0)
    slow = tj.CubicHermite([0.0, 10.0], [[0.0], [1.0]], [[0.0], [0.0]])
    result = tj.retime(slow, limits, "knots")
    # Rest to rest over distance 1: acceleration 6/T² binds -> T = sqrt(6/5).
    assert result.duration == pytest.approx(np.sqrt(6.0 / 5.0), rel=1e-9)
    assert tj.check(result.trajectory, limits).ok


def test_infeasible_waypoint_outside_position_limits_names_the_joint() -> None:
    limits = tj.JointLimits([[-1.0, 1.0], [-1.0, 1.0]], 2.0, 5.0, joint_names=("a", "b"))
    traj = tj.CubicHermite(
        [0.0, 1.0, 2.0], [[0.0, 0.0], [0.5, 1.5], [0.0, 0.0]], np.zeros((3, 2)), ("a", "b")
    )
    with pytest.raises(Infeasible, match="joint 'b'") as info:
        tj.retime(traj, limits, "knots")
    assert info.value.status == "position_limit"
    assert info.value.binding == ("b position at waypoint 1",)


def test_bad_arguments_are_invalid_input() -> None:
    limits = tj.JointLimits([[-3.0, 3.0]], 2.0, 5.0)
    traj = tj.plan([[0.0], [1.0], [0.0]], limits)
    with pytest.raises(InvalidInput, match="jerk limit"):
        tj.retime(traj, limits, "knots", jerk=True)
    with pytest.raises(InvalidInput, match="mode"):
        tj.retime(traj, limits, "fast")
    with pytest.raises(InvalidInput, match="continuity"):
        tj.retime(traj, limits, "knots", continuity="c3")
    with pytest.raises(InvalidInput, match="joints"):
        tj.retime(traj, tj.JointLimits([[-3, 3], [-3, 3]], 2.0, 5.0), "knots")


def test_infeasible_input_timing_is_stretched_first() -> None:
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 1.0, 2.0)
    wp = np.array([[0.0, 0.0], [1.0, -1.0], [2.0, 0.5], [0.0, 0.0]])
    times = [0.0, 0.2, 0.4, 0.6]  # far too fast
    traj = tj.plan(wp, limits, times=times)
    assert not tj.check(traj, limits).ok
    result = tj.retime(traj, limits, "knots")
    assert tj.check(result.trajectory, limits).ok


def test_robustness_200_seeded_cases() -> None:
    """Near-duplicates, U-turns, straight stretches, a still joint: success or a clear error."""
    outcomes = {"ok": 0, "infeasible": 0}
    for seed in range(200):
        wp, limits = make_case(seed)
        method = ("monotone", "catmull-rom", "c2")[seed % 3]
        continuity = "c2" if method == "c2" else "c1"
        with_jerk = seed % 4 == 0
        used = limits if with_jerk else no_jerk(limits)
        planned = tj.plan(wp, used, tangents=method)
        failure: Infeasible | None = None
        try:
            result = tj.retime(planned, limits, "knots", continuity=continuity, jerk=with_jerk)
        except Infeasible as err:
            failure = err
        if failure is not None:
            # The C2 spline through the waypoints leaves the position limits (the planner
            # switched those knots to monotone tangents; a C2 re-solve cannot).
            assert continuity == "c2", (seed, str(failure))
            assert "position limits" in str(failure)
            assert failure.binding
            outcomes["infeasible"] += 1
            continue
        report = tj.check(result.trajectory, used)
        assert report.ok, (seed, report.table())
        if not (continuity == "c2" and _c2_spline_leaves(planned, limits)):
            assert result.duration <= planned.duration, seed
        outcomes["ok"] += 1
    assert outcomes["ok"] >= 190, outcomes


def test_cli_plan_retime(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hermite import main

    root = Path(__file__).resolve().parents[2]
    moves = root / "configs" / "moves" / "wave.csv"
    config = root / "configs" / "arm6.toml"
    out = tmp_path / "fast.json"
    assert main(["plan", str(moves), "-c", str(config), "--retime", "knots", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "retime      knots (c1)" in text
    traj = tj.read_trajectory(out)
    limits = tj.load_config(config).limits
    assert tj.check(traj, limits).ok
    planned = main(["plan", str(moves), "-c", str(config)])
    assert planned == 0
    # A jerk-limited config needs a C2 path for --retime path: a one-line error, exit 2.
    assert main(["plan", str(moves), "-c", str(config), "--retime", "path"]) == 2
    assert "--tangents c2" in capsys.readouterr().err


def _near_limit_pick_and_place() -> tuple[tj.CubicHermite, tj.JointLimits]:
    """7 joints, Franka-like limits, joint 4 picking at 99.5% of its range both ways."""
    lower = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    upper = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    limits = tj.JointLimits(
        np.c_[lower, upper],
        [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61],
        [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
        jerk=[7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
    )
    rng = np.random.default_rng(3)
    home = 0.5 * (lower + upper)
    wp = [home]
    for k in range(3):
        pick = home + 0.3 * (upper - lower) * rng.uniform(-1, 1, 7)
        pick[4] = 0.995 * (upper[4] if k % 2 == 0 else lower[4])
        wp += [pick, home]
    return tj.plan(np.array(wp), limits, tangents="c2"), limits


def test_c2_near_the_position_limits_is_solved_not_refused() -> None:
    """The C2 spline on the plan's durations leaves joint 4's range; the durations shape the
    spline, and the NLP holds the position limits exactly, so retime finds a C2 timing."""
    planned, limits = _near_limit_pick_and_place()
    v = tj.tangents(planned.times, planned.positions, "c2")
    on_input = tj.check(tj.CubicHermite(planned.times, planned.positions, v), limits)
    assert on_input.worst(tj.Quantity.POSITION).ratio > 1.01  # the old refusal's case
    result = tj.retime(planned, limits, "knots", continuity="c2")
    traj = result.trajectory
    assert isinstance(traj, tj.CubicHermite)
    report = tj.check(traj, limits)
    assert report.ok, report.table()
    assert report.worst(tj.Quantity.POSITION).ratio > 0.999  # the position limit binds
    np.testing.assert_array_equal(traj.positions, planned.positions)
    coef = traj.coefficients()
    h = np.diff(traj.times)[:, None]
    left = 2 * coef[:-1, 2] + 6 * coef[:-1, 3] * h[:-1]  # acceleration at the end of seg k
    np.testing.assert_allclose(left, 2 * coef[1:, 2], atol=1e-6 * np.abs(coef[:, 2]).max())
    # Jerk is honoured by default: the limits carry a jerk limit.
    assert report.worst(tj.Quantity.JERK).ratio <= 1.0 + 1e-9


def test_options_of_the_other_mode_are_refused() -> None:
    limits = tj.JointLimits([[-3.0, 3.0]], 2.0, 5.0)
    traj = tj.plan([[0.0], [1.0], [0.0]], limits)
    for option in ({"gridpoints": 100}, {"solver": "highs"}, {"grid": "uniform"},
                   {"start_speed": 0.0}, {"end_speed": 0.0}):  # fmt: skip
        with pytest.raises(InvalidInput, match=next(iter(option))) as info:
            tj.retime(traj, limits, "knots", **option)  # type: ignore[arg-type]
        assert info.value.argument == next(iter(option))
    with pytest.raises(InvalidInput, match="continuity") as info:
        tj.retime(traj, limits, "path", continuity="c1")
    assert info.value.argument == "continuity"


def test_a_jerk_limit_is_honoured_by_default() -> None:
    """A JointLimits with jerk: retime limits jerk unless told otherwise (check passes with the
    same limits); jerk=False opts out."""
    rng = np.random.default_rng(7)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (3, 1)), 2.0, 5.0, jerk=8.0)
    planned = tj.plan(rng.uniform(-2.0, 2.0, (8, 3)), limits, tangents="c2")
    default = tj.retime(planned, limits, "knots", continuity="c2")
    assert tj.check(default.trajectory, limits).ok
    free = tj.retime(planned, limits, "knots", continuity="c2", jerk=False)
    assert not tj.check(free.trajectory, limits).ok  # the jerk limit binds
    assert tj.check(free.trajectory, no_jerk(limits)).ok
    path = tj.retime(planned, limits, "path", gridpoints=200)
    assert path.stats.solver.endswith("+ipopt")  # the jerk NLP ran


def test_a_knots_problem_above_the_bound_is_refused_before_building(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from trajectory.retime import tuning

    monkeypatch.setattr(tuning, "KNOTS_MAX_SEGMENT_JOINTS", 10)
    limits = tj.JointLimits(np.tile([-3.0, 3.0], (2, 1)), 2.0, 5.0)
    planned = tj.plan(np.random.default_rng(0).uniform(-2, 2, (7, 2)), limits)
    cache = SolverCache()
    with pytest.raises(InvalidInput, match="12 segment-joints exceeds its bound of 10"):
        tj.retime(planned, limits, "knots", continuity="c2", cache=cache)
    assert len(cache) == 0  # nothing was built
    monkeypatch.setattr(tuning, "KNOTS_C1_MAX_SEGMENT_JOINTS", 11)
    with pytest.raises(InvalidInput, match="'c1' on 6 segments x 2 joints = 12 segment-joints "
                       "exceeds its bound of 11"):  # fmt: skip
        tj.retime(planned, limits, "knots", continuity="c1", cache=cache)


@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n_k=st.integers(3, 7),
    n_j=st.integers(1, 3),
    continuity=st.sampled_from(["c1", "c2"]),
)
def test_no_jerk_rows_same_optimum_as_an_inactive_jerk_limit(
    seed: int, n_k: int, n_j: int, continuity: str
) -> None:
    # Without a jerk limit the NLP has no jerk rows. Oracle: the NLP with jerk rows whose
    # limit no timing near the optimum reaches (1e9 rad/s³) has the same optimum.
    rng = np.random.default_rng(seed)
    limits = _limits(n_j, rng)
    loose = tj.JointLimits(
        np.column_stack([limits.lower, limits.upper]), limits.velocity, limits.acceleration,
        jerk=np.full(n_j, 1e9),
    )  # fmt: skip
    planned = tj.plan(rng.uniform(-1.5, 1.5, (n_k, n_j)), limits)
    try:
        free = tj.retime(planned, limits, "knots", continuity=continuity, cache=SolverCache())
    except Infeasible:
        with pytest.raises(Infeasible):
            tj.retime(planned, loose, "knots", continuity=continuity, cache=SolverCache())
        return
    rows = tj.retime(planned, loose, "knots", continuity=continuity, cache=SolverCache())
    assert free.stats.status.startswith("fallback") == rows.stats.status.startswith("fallback")
    assert free.duration == pytest.approx(rows.duration, rel=1e-6)
