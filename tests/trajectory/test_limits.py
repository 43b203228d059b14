"""JointLimits and the exact check: never less than dense sampling, and attained."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trajectory import (
    CubicHermite,
    InvalidInput,
    JointLimits,
    LimitEntry,
    Quantity,
    check,
    segment_extrema,
)


@st.composite
def traj_and_limits(draw: st.DrawFn) -> tuple[CubicHermite, JointLimits]:
    k = draw(st.integers(2, 6))
    j = draw(st.integers(1, 3))
    floats = st.floats(-3.0, 3.0)
    h = np.array(draw(st.lists(st.floats(0.1, 3.0), min_size=k - 1, max_size=k - 1)))
    times = np.concatenate(([0.0], np.cumsum(h)))
    p = np.array(draw(st.lists(floats, min_size=k * j, max_size=k * j))).reshape(k, j)
    v = np.array(draw(st.lists(floats, min_size=k * j, max_size=k * j))).reshape(k, j)
    lo = np.array(draw(st.lists(st.floats(-4.0, -0.1), min_size=j, max_size=j)))
    hi = np.array(draw(st.lists(st.floats(0.1, 4.0), min_size=j, max_size=j)))
    positive = st.floats(0.1, 20.0)
    vel = draw(st.lists(positive, min_size=j, max_size=j))
    acc = draw(st.lists(positive, min_size=j, max_size=j))
    jerk = draw(st.one_of(st.none(), st.lists(positive, min_size=j, max_size=j)))
    limits = JointLimits(np.stack([lo, hi], axis=1), vel, acc, jerk)
    return CubicHermite(times, p, v), limits


def _dense_ratios(traj: CubicHermite, limits: JointLimits, n: int = 10_000) -> dict:
    t = np.linspace(traj.start_time, traj.end_time, n)
    t = np.unique(np.concatenate([t, traj.times]))
    centre = 0.5 * (limits.lower + limits.upper)
    half = 0.5 * (limits.upper - limits.lower)
    out = {
        Quantity.POSITION: np.abs(traj.position(t) - centre) / half,
        Quantity.VELOCITY: np.abs(traj.velocity(t)) / limits.velocity,
        Quantity.ACCELERATION: np.abs(traj.acceleration(t)) / limits.acceleration,
    }
    # Acceleration is only piecewise continuous: include left limits at the knots.
    coef = traj.coefficients()
    h = np.diff(traj.times)[:, None]
    left = (2 * coef[:, 2] + 6 * coef[:, 3] * h) / limits.acceleration
    out[Quantity.ACCELERATION] = np.vstack([out[Quantity.ACCELERATION], np.abs(left)])
    if limits.jerk is not None:
        out[Quantity.JERK] = np.abs(6 * coef[:, 3]) / limits.jerk
    return {q: r.max(axis=0) for q, r in out.items()}


@given(traj_and_limits())
def test_check_never_reports_less_than_dense_sampling(
    data: tuple[CubicHermite, JointLimits],
) -> None:
    traj, limits = data
    report = check(traj, limits)
    dense = _dense_ratios(traj, limits)
    for entry in report.entries:
        j = traj.joint_names.index(entry.joint)
        sampled = dense[entry.quantity][j]
        assert entry.ratio >= sampled * (1 - 1e-12) - 1e-15, (entry, sampled)
        # and it is attained: the dense maximum is close to it (within sampling error).
        assert entry.ratio <= sampled * (1 + 1e-3) + 1e-9, (entry, sampled)


@given(traj_and_limits())
def test_reported_value_is_attained_at_reported_time(
    data: tuple[CubicHermite, JointLimits],
) -> None:
    traj, limits = data
    report = check(traj, limits)
    order = {Quantity.POSITION: 0, Quantity.VELOCITY: 1, Quantity.ACCELERATION: 2, Quantity.JERK: 3}
    for entry in report.entries:
        j = traj.joint_names.index(entry.joint)
        assert traj.start_time <= entry.time <= traj.end_time
        n = order[entry.quantity]
        got = traj.evaluate(entry.time, n)[j]
        if n >= 2:
            # acceleration and jerk may step at a knot, where evaluation is right-continuous:
            # the value may be the left limit there (the end of the segment before)
            eps = 1e-9 * max(1.0, abs(entry.time))
            left = traj.evaluate(entry.time - eps, n)[j]
            slope = abs(traj.evaluate(entry.time - eps, n + 1)[j]) if n == 2 else 0.0
            tol = 1e-9 + 1e-9 * abs(entry.value) + 2 * eps * slope
            assert min(abs(got - entry.value), abs(left - entry.value)) <= tol, (entry, got, left)
        else:
            assert got == pytest.approx(entry.value, rel=1e-9, abs=1e-9)
        if entry.quantity is Quantity.POSITION:
            lo, hi = limits.lower[j], limits.upper[j]
            assert entry.limit in (lo, hi)
            expected = abs(entry.value - (lo + hi) / 2) / ((hi - lo) / 2)
            assert entry.ratio == pytest.approx(expected)
        else:
            assert entry.ratio == pytest.approx(abs(entry.value) / entry.limit)


def test_report_structure_ok_violations_worst_and_table() -> None:
    traj = CubicHermite(
        [0.0, 1.0, 2.0],
        [[0.0, 0.0], [1.0, -1.0], [0.0, 0.0]],
        np.zeros((3, 2)),
        joint_names=("shoulder", "elbow"),
    )
    limits = JointLimits([[-2.0, 2.0], [-0.5, 2.0]], [2.0, 1.0], [10.0, 10.0], jerk=[100, 100])
    report = check(traj, limits)
    assert len(report.entries) == 8
    assert {e.quantity for e in report.entries} == set(Quantity)
    assert not report.ok
    bad = report.violations
    assert [(e.joint, e.quantity) for e in bad] == [
        ("elbow", Quantity.VELOCITY),
        ("elbow", Quantity.POSITION),
    ]
    assert bad[0].ratio == pytest.approx(1.5)  # 1.5 D / T against 1 rad/s
    assert bad[0].time == pytest.approx(0.5)
    assert bad[1].ratio == pytest.approx(1.75 / 1.25)  # |-1 - 0.75| / 1.25
    assert bad[1].limit == -0.5
    assert report.worst() is bad[0]
    assert report.worst("velocity").joint == "elbow"
    assert abs(report.worst(Quantity.JERK).value) == pytest.approx(12.0)
    text = report.table()
    assert str(report) == text
    for word in ("shoulder", "elbow", "position", "velocity", "acceleration", "jerk", "!"):
        assert word in text
    assert "2 limit(s) exceeded" in text
    assert text.count("!") == 2


def test_no_jerk_entries_without_a_jerk_limit() -> None:
    traj = CubicHermite([0, 1], [[0.0], [1.0]], [[0.0], [0.0]])
    report = check(traj, JointLimits([[-1, 1]], 2.0, 10.0))
    assert report.ok
    assert "ok" in report.table()
    assert {e.quantity for e in report.entries} == {
        Quantity.POSITION,
        Quantity.VELOCITY,
        Quantity.ACCELERATION,
    }
    with pytest.raises(InvalidInput, match="no jerk entries"):
        report.worst(Quantity.JERK)
    with pytest.raises(InvalidInput, match="quantity must be one of"):
        report.worst("speed")


def test_exact_values_of_a_rest_to_rest_segment() -> None:
    # p = 3 u² - 2 u³ over T = 2: v_max = 1.5 D / T at the middle, a = 6 D / T² at the ends.
    traj = CubicHermite([0.0, 2.0], [[0.0], [1.0]], [[0.0], [0.0]])
    limits = JointLimits([[-1.0, 1.0]], 1.0, 1.0, jerk=1.0)
    ext = segment_extrema(traj, limits)
    assert ext.velocity[0, 0] == pytest.approx(0.75)
    assert ext.velocity_tau[0, 0] == pytest.approx(1.0)
    assert ext.acceleration[0, 0] == pytest.approx(1.5)
    assert ext.jerk is not None
    assert ext.jerk[0, 0] == pytest.approx(1.5)
    assert ext.position[0, 0] == pytest.approx(1.0)
    report = check(traj, limits)
    entry = report.worst(Quantity.POSITION)
    assert entry.value == pytest.approx(1.0)
    assert entry.limit == 1.0
    assert report.ok is False
    assert check(traj, limits, tol=0.6).ok


def test_position_overshoot_is_found_between_knots() -> None:
    # Both knots at 0.9 inside [-1, 1] but the velocities push the cubic out in between.
    traj = CubicHermite([0.0, 1.0], [[0.9], [0.9]], [[2.0], [-2.0]])
    report = check(traj, JointLimits([[-1.0, 1.0]], 10.0, 100.0))
    entry = report.worst(Quantity.POSITION)
    assert entry.ratio == pytest.approx(1.4)  # p(0.5) = 0.9 + 0.5 = 1.4
    assert entry.time == pytest.approx(0.5)
    assert not report.ok


def test_zero_length_segments_are_fine() -> None:
    traj = CubicHermite([0.0, 1.0, 1.0, 2.0], [[0.0], [1.0], [1.0], [0.0]], np.zeros((4, 1)))
    with np.errstate(all="raise"):
        report = check(traj, JointLimits([[-2.0, 2.0]], 10.0, 100.0))
    assert report.ok
    assert all(np.isfinite(e.ratio) for e in report.entries)


def test_joint_limits_basics() -> None:
    lim = JointLimits([[-1, 1], [0, 2]], velocity=[1, 2], acceleration=5.0, joint_names=["a", "b"])
    assert lim.n_joints == 2
    assert lim.joint_names == ("a", "b")
    np.testing.assert_array_equal(lim.lower, [-1.0, 0.0])
    np.testing.assert_array_equal(lim.upper, [1.0, 2.0])
    np.testing.assert_array_equal(lim.acceleration, [5.0, 5.0])
    assert lim.jerk is None
    assert lim == JointLimits([[-1, 1], [0, 2]], [1, 2], [5, 5], joint_names=("a", "b"))
    assert lim != JointLimits([[-1, 1], [0, 2]], [1, 2], [5, 5], jerk=3.0, joint_names=("a", "b"))
    assert hash(lim) == hash(JointLimits([[-1, 1], [0, 2]], [1, 2], [5, 5], None, ("a", "b")))
    with pytest.raises(AttributeError):
        lim.velocity = np.ones(2)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        lim.velocity[0] = 3.0
    copy = pickle.loads(pickle.dumps(lim))
    assert copy == lim
    assert not copy.velocity.flags.writeable
    assert dataclasses.replace(lim, jerk=2.0).jerk.tolist() == [2.0, 2.0]


def test_names_must_match() -> None:
    traj = CubicHermite([0, 1], np.zeros((2, 2)), np.zeros((2, 2)), joint_names=("a", "b"))
    with pytest.raises(InvalidInput, match="joint names differ"):
        check(traj, JointLimits([[-1, 1]] * 2, 1, 1, joint_names=("a", "c")))
    with pytest.raises(InvalidInput, match="2 joints but limits has 1"):
        check(traj, JointLimits([[-1, 1]], 1, 1))
    with pytest.raises(InvalidInput, match="tol must be"):
        check(traj, JointLimits([[-1, 1]] * 2, 1, 1), tol=-1.0)
    assert check(traj, JointLimits([[-1, 1]] * 2, 1, 1)).ok  # unnamed limits: by order


def test_check_of_a_path_motion_says_how_to_get_a_cubic() -> None:
    # retime(mode="path") returns a PathMotion (q(s(t)), not cubic segments): check() must
    # say so and point at to_hermite(), not fail with an AttributeError.
    from trajectory import plan, retime

    limits = JointLimits([[-2, 2]], 1.0, 4.0, joint_names=("a",))
    traj = plan([[0.0], [1.0], [0.5]], limits, tangents="c2", joint_names=("a",))
    motion = retime(traj, limits, mode="path").trajectory
    with pytest.raises(InvalidInput, match=r"CubicHermite.*PathMotion.*to_hermite\(limits\)"):
        check(motion, limits)  # type: ignore[arg-type]
    assert check(motion.to_hermite(limits), limits).ok  # type: ignore[union-attr]
    with pytest.raises(InvalidInput, match=r"got list$"):
        check([[0.0], [1.0]], limits)  # type: ignore[arg-type]


def test_limit_entry_is_frozen() -> None:
    entry = LimitEntry("a", Quantity.VELOCITY, 0.5, 1.0, 1.0, 2.0)
    with pytest.raises(AttributeError):
        entry.ratio = 2.0  # type: ignore[misc]
    assert Quantity.VELOCITY == "velocity"
    assert str(Quantity.JERK) == "jerk"
    assert Quantity.ACCELERATION.unit == "rad/s²"


def test_position_margin_reads_plainly_on_an_asymmetric_range() -> None:
    # A gripper from -0.4 to 1.2 rad: mid-range is 0.4, so the ratio from the centre of the
    # range reads oddly (0 rad is at 0.5); the margin to the nearer bound does not.
    limits = JointLimits([[-0.4, 1.2]], 2.0, 6.0, joint_names=["gripper"])
    still = CubicHermite([0.0, 1.0], [[0.0], [0.0]], [[0.0], [0.0]], joint_names=["gripper"])
    entry = check(still, limits).worst(Quantity.POSITION)
    assert entry.ratio == pytest.approx(0.5)
    assert entry.limit == -0.4
    assert entry.margin == pytest.approx(0.4)
    assert entry.describe() == "+0 rad, 0.4 rad inside min -0.4"

    up = CubicHermite([0.0, 1.0], [[0.0], [0.9]], [[0.0], [0.0]], joint_names=["gripper"])
    entry = check(up, limits).worst(Quantity.POSITION)
    assert (entry.ratio, entry.limit) == (pytest.approx(0.625), 1.2)
    assert entry.margin == pytest.approx(0.3)
    assert entry.describe() == "+0.9 rad, 0.3 rad inside max 1.2"
    # The margin is the ratio's complement in rad: margin = half_range * (1 - ratio).
    assert entry.margin == pytest.approx(0.8 * (1.0 - entry.ratio))


@pytest.mark.parametrize(
    ("value", "limit", "ratio", "text"),
    [
        (1.5, 1.2, 1.375, "+1.5 rad, 0.3 rad beyond max 1.2"),
        (-0.5, -0.4, 1.125, "-0.5 rad, 0.1 rad beyond min -0.4"),
        (-0.3, -0.4, 0.875, "-0.3 rad, 0.1 rad inside min -0.4"),
    ],
)
def test_position_margin_sign_and_bound(
    value: float, limit: float, ratio: float, text: str
) -> None:
    entry = LimitEntry("gripper", Quantity.POSITION, ratio, 0.0, value, limit)
    assert entry.margin == pytest.approx(abs(value - limit) if ratio <= 1 else -abs(value - limit))
    assert entry.describe() == text


def test_margin_of_derivatives_and_ok_semantics_unchanged() -> None:
    over = LimitEntry("elbow", Quantity.VELOCITY, 1.2, 0.5, -3.0, 2.5)
    assert over.margin == pytest.approx(-0.5)
    assert over.describe() == "-3 rad/s vs limit 2.5, 0.5 over"
    at = LimitEntry("elbow", Quantity.ACCELERATION, 1.0 + 1e-12, 0.5, 6.0 + 6e-12, 6.0)
    assert at.describe() == "+6 rad/s² vs limit 6"  # within the tolerance: no "over"
    # ok is still decided by the ratio alone: the position exactly at its limit is within
    # it; the acceleration (6 * 1.2 = 7.2 rad/s² against 6) is the one violation.
    limits = JointLimits([[-0.4, 1.2]], 2.0, 6.0)
    edge = CubicHermite([0.0, 1.0], [[0.0], [1.2]], [[0.0], [0.0]])
    report = check(edge, limits)
    assert report.worst(Quantity.POSITION).ratio == pytest.approx(1.0)
    assert [e.quantity for e in report.violations] == [Quantity.ACCELERATION]
    assert report.violations[0].ratio == pytest.approx(1.2)
    assert not report.ok


# A rest-to-rest cubic over D = 1 rad in T = 1 s: peak velocity 1.5 rad/s (mid-way), peak
# acceleration 6 rad/s² (at the ends), jerk 12 rad/s³; ratios set by choosing the limits.
_ONE = CubicHermite([0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]])


@pytest.mark.parametrize(
    ("quantity", "ratio", "tol", "ok"),
    [
        ("velocity", 1.0, 0.0, True),  # exactly at the limit: within it, even with tol 0
        ("velocity", 1.0 + 1e-12, 0.0, False),
        ("velocity", 1.0 + 0.5e-9, 1e-9, True),  # the default tolerance
        ("velocity", 1.0 + 2e-9, 1e-9, False),
        ("acceleration", 1.0 + 0.9e-3, 1e-3, True),
        ("acceleration", 1.0 + 1.1e-3, 1e-3, False),
        ("jerk", 1.0 - 1e-6, 0.0, True),
        ("jerk", 1.0 + 1e-6, 0.0, False),
        ("position", 1.0, 0.0, True),
        ("position", 1.0 + 1e-6, 0.0, False),
    ],
)
def test_ok_flips_exactly_where_a_ratio_passes_one_plus_tol(
    quantity: str, ratio: float, tol: float, ok: bool
) -> None:
    """The peaks are known in closed form; each limit is set to peak / ratio (the others are
    loose), so the reported ratio is ``ratio`` up to rounding and ``ok`` must be ``ok``."""
    peaks = {"velocity": 1.5, "acceleration": 6.0, "jerk": 12.0}
    loose = {"velocity": 10.0, "acceleration": 100.0, "jerk": 1000.0}
    if quantity == "position":
        position = [[-1.0 / ratio, 1.0 / ratio]]  # centre 0, half-width 1 / ratio; ends at 1
    else:
        position = [[-10.0, 10.0]]
        loose[quantity] = peaks[quantity] / ratio
    limits = JointLimits(position, loose["velocity"], loose["acceleration"], jerk=loose["jerk"])
    report = check(_ONE, limits, tol=tol)
    worst = report.worst(Quantity(quantity))
    assert worst.ratio == pytest.approx(ratio, rel=1e-14)
    assert report.ok is ok, report.table()
    assert (worst in report.violations) is not ok


def test_check_with_huge_position_limits_has_no_overflow() -> None:
    # upper - lower = 2e308 overflowed (a numpy RuntimeWarning on hermite plan's stderr).
    import warnings

    limits = JointLimits([[-1e308, 1e308]], velocity=2.0, acceleration=5.0)
    traj = CubicHermite([0.0, 2.0], [[0.0], [1.0]], [[0.0], [0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        report = check(traj, limits)
    assert report.ok
    entry = next(e for e in report.entries if e.quantity is Quantity.POSITION)
    assert entry.ratio == pytest.approx(1e-308)


@given(
    st.lists(st.floats(-323.3, 1.0), min_size=4, max_size=4),
)
def test_limits_so_small_the_ratios_overflow_are_violated_without_a_warning(
    exponents: list[float],
) -> None:
    # p = 3t² - 2t³ on [0, 1]: peaks (by hand) |p| 1, |v| 1.5, |a| 6, |j| 12. A limit so
    # small that peak / limit passes 1.8e308 used to emit numpy's overflow RuntimeWarning.
    import warnings

    pos, vel, acc, jerk = (10.0**e for e in exponents)
    traj = CubicHermite([0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]])
    limits = JointLimits([[-pos, pos]], vel, acc, jerk=jerk)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        report = check(traj, limits)
        text = str(report)
    expected = {"position": 1.0 / pos, "velocity": 1.5 / vel, "acceleration": 6.0 / acc}
    expected["jerk"] = 12.0 / jerk  # Python floats: inf past the range, as the check says
    for entry in report.entries:
        assert entry.ratio == pytest.approx(expected[entry.quantity.value], rel=1e-9)
    assert report.ok == all(r <= 1.0 + report.tol for r in expected.values())
    assert ("inf" in text) == any(r == float("inf") for r in expected.values())
