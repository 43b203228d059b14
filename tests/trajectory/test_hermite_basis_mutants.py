"""Edges of the Hermite maths that mutation testing found unpinned (``tools/mutation.py
hermite``): the overflow bound of each derivative, segment lookup next to a bucket edge, the
compact form's conversion.

Oracles: hand-computed bounds of one segment (stated per test) and scipy's
``CubicHermiteSpline``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline

from trajectory import CubicHermite, InvalidInput
from trajectory.hermite_compact import CompactHermite

BIG = float(np.finfo(float).max)  # 1.798e308

# One segment from rest-free ends: p0 = p1 = P, v0 = v1 = V over T gives (by hand, slope 0)
# c1 = V, c2 = -3V/T, c3 = 2V/T², so the sums of absolute terms over [0, T] are
#   position      P + 6 V T
#   velocity      13 V
#   acceleration  18 V / T
#   jerk          12 V / T²
# Each case below overflows exactly one of them (the others stay below 1.8e308), and the
# "below" case is the same segment scaled to 0.99 of the overflow.
CASES = {
    # quantity: (T, P, V that overflows only it)
    "position": (1.0, 1.7e308, 2e306),  # P + 6V = 1.82e308; 13V = 2.6e307
    "velocity": (2.0, 0.0, 1.39e307),  # 13V = 1.807e308; 6VT = 1.67e308; 18V/T = 1.25e308
    "acceleration": (1.0, 0.0, 1.0084e307),  # 18V = 1.815e308; 13V = 1.31e308; 12V = 1.21e308
}


def _segment(t_len: float, p: float, v: float) -> CubicHermite:
    return CubicHermite([0.0, t_len], [[p], [p]], [[v], [v]])


def _refusal(times: list[float], p: list[list[float]], v: list[list[float]]) -> str:
    """The message of the InvalidInput that CubicHermite raises, with every warning an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidInput) as info:
            CubicHermite(times, p, v)
    return str(info.value)


def _overflow(k: int, t0: float, t1: float, quantity: str) -> str:
    return (
        f"segment {k} (times[{k}] = {t0} to times[{k + 1}] = {t1}): its {quantity} overflows "
        "floating point; the times, positions or velocities are far too large (check their units)"
    )


@pytest.mark.parametrize("quantity", list(CASES))
def test_each_overflowing_derivative_is_named(quantity: str) -> None:
    t_len, p, v = CASES[quantity]
    assert _refusal([0.0, t_len], [[p], [p]], [[v], [v]]) == _overflow(0, 0.0, t_len, quantity)


def test_an_overflowing_jerk_names_its_segment_without_warnings() -> None:
    # segment 1 lasts 1e-154 s with v = 0.5 at both ends and no net motion:
    # c3 = 1 / h² = 1e308 is finite, its jerk 6 c3 is not; everything else stays finite
    h = 1e-154
    refusal = _refusal([-1.0, 0.0, h], [[0.0], [0.0], [0.0]], [[0.0], [0.5], [0.5]])
    assert refusal == _overflow(1, 0.0, h, "jerk")


@pytest.mark.parametrize("quantity", list(CASES))
def test_a_segment_just_below_each_overflow_is_accepted(quantity: str) -> None:
    t_len, p, v = CASES[quantity]
    # the bound over BIG, computed without overflowing (the bound itself is above BIG)
    ratio = {
        "position": p / BIG + 6 * t_len * (v / BIG),
        "velocity": 13 * (v / BIG),
        "acceleration": 18 * (v / BIG) / t_len,
    }[quantity]
    scale = 0.99 / ratio
    assert 0.97 < scale < 0.99  # the segment stays within 3 % of the overflowing one
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        traj = _segment(t_len, p * scale, v * scale)
    np.testing.assert_allclose(traj.velocity(0.0), [v * scale], rtol=1e-12)


# --- segment lookup next to a bucket edge ------------------------------------------------
def test_a_time_between_a_bucket_edge_and_a_knot_just_after_it_is_in_the_earlier_segment() -> None:
    # knots 0, 1 + 1e-9, 2, 3, 4: the second lies 1e-9 s after a lookup-bucket edge at 1
    # (4 buckets per segment of 1 s); t = 1 + 0.5e-9 belongs to segment 0, whose
    # acceleration there (6) differs from segment 1's (-16)
    times = np.array([0.0, 1.0 + 1e-9, 2.0, 3.0, 4.0])
    p = np.array([0.0, 1.0, 0.0, 2.0, 1.0])
    v = np.array([0.0, 3.0, -1.0, 0.0, 0.0])
    traj = CubicHermite(times, p[:, None], v[:, None])
    scipy_spline = CubicHermiteSpline(times, p, v)
    t = np.concatenate(([1.0 + 0.5e-9], np.linspace(4.0, 0.0, 200)))  # unsorted, many
    for order in range(4):
        np.testing.assert_allclose(
            traj.evaluate(t, order)[:, 0], scipy_spline(t, order), rtol=1e-9, atol=1e-9
        )


def test_the_compact_form_converts_with_its_joint_names() -> None:
    compact = CompactHermite([0.0, 1.0], [[0.0, 1.0], [1.0, 0.0]], [[0.0] * 2] * 2, ["a", "b"])
    full = compact.to_cubic_hermite()
    assert full.joint_names == ("a", "b")
    np.testing.assert_array_equal(full.position(0.5), compact.position(0.5))


def test_a_fresh_compact_sampler_may_start_in_any_segment() -> None:
    # the on-demand table of the first segment asked for must be made, whichever it is
    times, p, v = [0.0, 1.0, 2.0, 3.0], [0.0, 1.0, -1.0, 0.5], [0.0, 2.0, 0.5, 0.0]
    scipy_spline = CubicHermiteSpline(times, p, v)
    for t in (1.5, 0.5, 2.5):
        sampler = CompactHermite(times, np.array(p)[:, None], np.array(v)[:, None]).sampler()
        np.testing.assert_allclose(sampler.position(t), [scipy_spline(t)], rtol=1e-12)
        np.testing.assert_allclose(sampler.velocity(t), [scipy_spline(t, 1)], rtol=1e-12)


def test_segments_next_to_a_zero_length_one_keep_their_own_duration() -> None:
    # times 0, 2, 2, 5: segments of 2 s and 3 s around a repeated waypoint; each positive
    # segment is scipy's two-knot spline of its own ends
    times = [0.0, 2.0, 2.0, 5.0]
    p = [0.0, 1.0, 1.0, -0.5]
    v = [0.5, -1.0, -1.0, 0.25]
    traj = CubicHermite(times, np.array(p)[:, None], np.array(v)[:, None])
    for a, b in ((0, 1), (2, 3)):
        ref = CubicHermiteSpline([times[a], times[b]], [p[a], p[b]], [v[a], v[b]])
        t = np.linspace(times[a], times[b], 7)[:-1] + 1e-9
        for order in range(4):
            np.testing.assert_allclose(
                traj.evaluate(t, order)[:, 0], ref(t, order), rtol=1e-9, atol=1e-9
            )


def test_overflowing_coefficients_raise_without_an_overflow_warning() -> None:
    # h = 1e-160: h² = 1e-320 is still a (subnormal) number, so c3 = 2 v / h² overflows
    # (an overflow, not a division by zero)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidInput, match="its coefficients overflow"):
            CubicHermite([0.0, 1e-160], [[0.0], [0.0]], [[1.0], [1.0]])
