"""Edges of trajectory.limits that mutation testing found unpinned (tools/mutation.py).

Each test states a behaviour with an oracle worked out by hand: the exact report table, the
tie rules of the reported time and bound, the tolerance boundary, equality with a jerk
limit, the stretch a jerk limit demands, and that the exact check emits no floating-point
warnings on linear, quadratic or huge segments.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from trajectory import CubicHermite, InvalidInput, JointLimits, LimitEntry, Quantity, check
from trajectory.limits import DEFAULT_TOL, LimitReport, segment_extrema

P, V = Quantity.POSITION, Quantity.VELOCITY


def _one_segment(p1: float, v0: float, v1: float, h: float = 1.0) -> CubicHermite:
    return CubicHermite([0.0, h], [[0.0], [p1]], [[v0], [v1]])


# --- JointLimits: construction, equality, hash ---------------------------------------------


def test_zero_joints_are_rejected_with_the_shape_rule() -> None:
    with pytest.raises(InvalidInput, match=r"shape \(J, 2\)"):
        JointLimits(np.zeros((0, 2)), 1.0, 1.0)


def test_min_not_below_max_names_both_values() -> None:
    with pytest.raises(InvalidInput) as info:
        JointLimits([[0.0, 1.0], [3.0, 2.0]], 1.0, 1.0)
    assert str(info.value) == "position[1] (joint 'j1'): min = 3.0 must be < max = 2.0"


def test_equal_limits_with_a_jerk_limit_are_equal() -> None:
    a = JointLimits([[-1, 1]], 1.0, 2.0, jerk=5.0)
    assert a == JointLimits([[-1, 1]], 1.0, 2.0, jerk=5.0)
    assert a != JointLimits([[-1, 1]], 1.0, 2.0, jerk=6.0)
    assert a != JointLimits([[-1, 1]], 1.0, 2.0)
    assert JointLimits([[-1, 1]], 1.0, 2.0) == JointLimits([[-1, 1]], 1.0, 2.0)


def test_hash_tells_limits_apart_that_differ_only_in_jerk() -> None:
    # Equal objects hash equal (the contract); distinct ones should not all collide.
    limits = [JointLimits([[-1, 1]], 1.0, 2.0, jerk=j) for j in (None, 5.0, 6.0)]
    assert len({hash(x) for x in limits}) == 3
    assert hash(limits[1]) == hash(JointLimits([[-1, 1]], 1.0, 2.0, jerk=5.0))


# --- LimitEntry.describe: the tolerance boundary and the bound at equality -----------------


def test_a_ratio_exactly_one_plus_tol_is_inside() -> None:
    e = LimitEntry("j", V, 1.0 + DEFAULT_TOL, 0.0, 2.0, 2.0)
    assert e.describe() == "+2 rad/s vs limit 2"


def test_position_within_tol_beyond_the_bound_reads_zero_inside() -> None:
    # 1e-10 beyond max, ratio 1 + 1e-10 <= 1 + tol: within the limit, so no negative margin
    e = LimitEntry("g", P, 1.0 + 1e-10, 0.0, 1.2 + 1e-10, 1.2)
    assert e.describe() == "+1.2 rad, 0 rad inside max 1.2"


def test_position_exactly_on_the_upper_bound_names_max() -> None:
    assert LimitEntry("g", P, 1.0, 0.0, 1.2, 1.2).describe() == "+1.2 rad, 0 rad inside max 1.2"


# --- LimitReport.table: the whole text ------------------------------------------------------


def test_table_text_marks_only_ratios_beyond_tol() -> None:
    report = LimitReport(
        (
            LimitEntry("a", P, 0.5, 0.25, 0.5, 1.0),
            LimitEntry("a", V, 1.0, 1.0, -2.0, 2.0),  # on the limit: not marked
            LimitEntry("b", P, 1.0 + DEFAULT_TOL, 3.0, -1.0, -1.0),  # within tol: not marked
            LimitEntry("b", V, 1.5, 2.0, 3.0, 2.0),  # beyond: marked
        )
    )
    assert report.table() == (
        "joint                 position                 velocity\n"
        "-------------------------------------------------------\n"
        "a         0.5000  @    0.250 s     1.0000  @    1.000 s\n"
        "b         1.0000  @    3.000 s     1.5000! @    2.000 s\n"
        "1 limit(s) exceeded; worst b velocity ratio 1.5000 at t=2.000 s"
        " (+3 rad/s vs limit 2, 1 over)"
    )


def test_table_of_an_ok_report_and_of_an_empty_one() -> None:
    ok = LimitReport((LimitEntry("a", V, 0.5, 1.0, 1.0, 2.0),))
    assert ok.table().splitlines()[-1] == (
        "ok; worst a velocity ratio 0.5000 at t=1.000 s (+1 rad/s vs limit 2)"
    )
    assert LimitReport(()).table() == "joint\n-----\nok"


# --- segment_extrema / check: times, ties, stretch ------------------------------------------


def test_acceleration_worst_at_the_segment_end_is_reported_there() -> None:
    # p0=0, p1=1, v0=0, v1=3 over 1 s: c2 = 0, c3 = 1, so a(t) = 6 t, worst at t = 1
    report = check(_one_segment(1.0, 0.0, 3.0), JointLimits([[-5, 5]], 10.0, 100.0))
    worst = report.worst(Quantity.ACCELERATION)
    assert (worst.time, worst.value) == (1.0, 6.0)


def test_acceleration_tie_between_the_ends_reports_the_start() -> None:
    # p = 3t² - 2t³: a(0) = 6, a(1) = -6, the same |a|; the earliest time is reported
    report = check(_one_segment(1.0, 0.0, 0.0), JointLimits([[-5, 5]], 10.0, 100.0))
    worst = report.worst(Quantity.ACCELERATION)
    assert (worst.time, worst.value) == (0.0, 6.0)


def test_position_at_the_centre_is_measured_against_max() -> None:
    traj = CubicHermite([0.0, 1.0], [[0.0], [0.0]], [[0.0], [0.0]])
    entry = check(traj, JointLimits([[-1, 1]], 1.0, 1.0)).worst(Quantity.POSITION)
    assert (entry.value, entry.limit) == (0.0, 1.0)


def test_needed_stretch_follows_a_dominant_jerk_limit_per_segment() -> None:
    # p = 3t² - 2t³ on [0, 1] then back on [1, 3]: jerk -12 then 12 / 8 = 1.5
    traj = CubicHermite([0.0, 1.0, 3.0], [[0.0], [1.0], [0.0]], [[0.0], [0.0], [0.0]])
    ext = segment_extrema(traj, JointLimits([[-5, 5]], 100.0, 1000.0, jerk=1.0))
    np.testing.assert_allclose(ext.needed_stretch(), [12.0 ** (1 / 3), 1.5 ** (1 / 3)])


def test_tol_zero_is_accepted() -> None:
    report = check(_one_segment(1.0, 0.0, 0.0), JointLimits([[-5, 5]], 1.5, 6.0), tol=0)
    assert report.tol == 0.0
    assert report.ok  # v peaks at exactly 1.5, a at exactly 6: on the limits is within


def test_a_path_motion_is_refused_with_the_refit_hint() -> None:
    class PathLike:
        times = np.array([0.0, 1.0])
        n_joints = 1

        def to_hermite(self, limits: JointLimits) -> None:  # pragma: no cover - not called
            raise AssertionError

    with pytest.raises(InvalidInput) as info:
        check(PathLike(), JointLimits([[-1, 1]], 1.0, 1.0))  # type: ignore[arg-type]
    assert str(info.value).endswith(
        "got PathLike; refit it with traj.to_hermite(limits), which passes check() exactly"
    )


@pytest.mark.parametrize(
    ("p1", "v0", "v1", "scale"),
    [
        (1.0, 1.0, 1.0, 1.0),  # linear: c2 = c3 = 0 (0/0 and 1/0 in the root formulas)
        (1.0, 0.0, 2.0, 1.0),  # quadratic: c3 = 0, c2 = 1
        (1.0, 0.0, 0.0, 1e160),  # huge: b² overflows in the discriminant
    ],
    ids=["linear", "quadratic", "huge"],
)
def test_check_emits_no_floating_point_warnings(
    p1: float, v0: float, v1: float, scale: float
) -> None:
    traj = _one_segment(p1 * scale, v0 * scale, v1 * scale)
    limits = JointLimits([[-1e300, 1e300]], 1e300, 1e300)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        report = check(traj, limits)
    assert report.worst(Quantity.POSITION).value == pytest.approx(p1 * scale)


def test_a_velocity_root_beyond_the_segment_is_not_sampled() -> None:
    # p = 3τ - τ²/2 - τ³/3 on [0, 1] (p0 = 0, v0 = 3, p1 = 13/6, v1 = 1): v > 0 inside, so
    # the maximum is p(1) = 13/6; v's root at τ ≈ 1.30, beyond the end, has p ≈ 2.32
    traj = _one_segment(13.0 / 6.0, 3.0, 1.0)
    entry = check(traj, JointLimits([[-5, 5]], 10.0, 100.0)).worst(Quantity.POSITION)
    assert entry.time == 1.0
    assert entry.value == pytest.approx(13.0 / 6.0, rel=1e-12)
