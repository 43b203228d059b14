"""Edges of trajectory.hermite that mutation testing found unpinned (tools/mutation.py).

Oracle: the closed form of the segment ``p = 3t² - 2t³`` on ``[0, 1]`` (``v = 6t - 6t²``,
``a = 6 - 12t``, ``j = -12``) followed by a straight line, worked out by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajectory import CubicHermite, InvalidInput


def _traj() -> CubicHermite:
    # [0, 1]: 3t² - 2t³ from 0 to 1, at rest at both ends; [1, 2]: constant 1
    return CubicHermite([0.0, 1.0, 2.0], [[0.0], [1.0], [1.0]], [[0.0], [0.0], [0.0]])


@pytest.mark.parametrize("t", [0.0, 0.25, 0.5, 0.9])
def test_named_derivatives_match_the_closed_form(t: float) -> None:
    traj = _traj()
    np.testing.assert_allclose(traj.position(t), [3 * t**2 - 2 * t**3], atol=1e-12)
    np.testing.assert_allclose(traj.velocity(t), [6 * t - 6 * t**2], atol=1e-12)
    np.testing.assert_allclose(traj.acceleration(t), [6 - 12 * t], atol=1e-12)
    np.testing.assert_allclose(traj.jerk(t), [-12.0], atol=1e-12)


def test_named_derivatives_on_arrays_and_past_the_last_segment() -> None:
    traj = _traj()
    t = np.array([0.5, 1.5])
    np.testing.assert_allclose(traj.acceleration(t), [[0.0], [0.0]], atol=1e-12)
    np.testing.assert_allclose(traj.jerk(t), [[-12.0], [0.0]], atol=1e-12)
    assert traj.jerk(t).shape == (2, 1)


def test_sampler_at_the_exact_ends_of_a_fresh_sampler() -> None:
    traj = _traj()
    np.testing.assert_allclose(traj.sampler().position(0.0), [0.0], atol=1e-15)
    np.testing.assert_allclose(traj.sampler().acceleration(0.0), [6.0], atol=1e-12)
    np.testing.assert_allclose(traj.sampler().position(2.0), [1.0], atol=1e-15)


def test_sampler_rejects_nan_with_the_rule() -> None:
    with pytest.raises(InvalidInput) as info:
        _traj().sampler().position(float("nan"))
    assert str(info.value) == "t must be finite, got nan"


# --- evaluate: defaults, 0-d arrays, orders, messages --------------------------------------


def test_evaluate_defaults_to_position_and_takes_a_0d_array() -> None:
    traj = _traj()
    np.testing.assert_allclose(traj.evaluate(0.5), [0.5], atol=1e-15)
    for order in range(4):
        out = traj.evaluate(np.array(0.25), order)
        assert out.shape == (1,)
        np.testing.assert_array_equal(out, traj.evaluate(0.25, order))


def test_orders_above_three_are_zero_scalar_and_array() -> None:
    traj = CubicHermite([0.0, 1.0, 2.0], [[0.0, 1.0, 2.0]] * 3, [[1.0, 2.0, 3.0]] * 3)
    assert traj.evaluate(0.5, 4).tolist() == [0.0, 0.0, 0.0]
    # freed memory full of 7.0 is what np.empty would hand out again: zeros must be written
    junk = np.full((1000, 3), 7.0)
    del junk
    out = traj.evaluate(np.linspace(0.0, 2.0, 1000), 4)
    assert out.shape == (1000, 3)
    assert not out.any()


def test_an_empty_time_array_gives_an_empty_result() -> None:
    assert _traj().evaluate(np.array([]), 1).shape == (0, 1)


@pytest.mark.parametrize("order", [1.5, True, -1])
def test_order_must_be_a_non_negative_integer(order: object) -> None:
    with pytest.raises(InvalidInput) as info:
        _traj().evaluate(0.5, order)  # type: ignore[arg-type]
    assert str(info.value) == f"order must be a non-negative integer, got {order!r}"


def test_evaluate_rejects_nan_with_the_rule() -> None:
    with pytest.raises(InvalidInput) as info:
        _traj().evaluate(float("nan"))
    assert str(info.value) == "t must be finite, got nan"


def test_at_a_knot_the_segment_that_starts_there_gives_the_acceleration() -> None:
    # left of t = 1 the acceleration is 6 - 12 = -6; the constant segment from 1 has 0
    traj = _traj()
    assert traj.evaluate(1.0, 2).tolist() == [0.0]
    assert traj.sampler().acceleration(1.0).tolist() == [0.0]


# --- the vectorized paths (sorted runs, bucket lookup) against scalar evaluation ----------


def _uneven() -> CubicHermite:
    # starts at t = 10 (not 0) with a knot inside the first lookup bucket
    times = [10.0, 10.05, 11.0, 12.0, 13.0]
    p = [[0.0], [0.1], [1.0], [-0.5], [0.3]]
    v = [[0.0], [1.0], [-0.5], [0.2], [0.0]]
    return CubicHermite(times, p, v)


def _scalar_oracle(traj: CubicHermite, t: np.ndarray, order: int) -> np.ndarray:
    return np.array([traj.evaluate(float(x), order) for x in t])


@pytest.mark.parametrize("order", [0, 1, 2, 3])
def test_unsorted_large_arrays_match_scalar_evaluation(order: int) -> None:
    traj = _uneven()
    t = np.random.default_rng(3).uniform(9.5, 13.5, 400)
    t[0] = 9.0  # the minimum comes first: a sortedness check must look at every pair
    np.testing.assert_allclose(traj.evaluate(t, order), _scalar_oracle(traj, t, order), atol=1e-9)


@pytest.mark.parametrize(
    "t",
    [
        np.linspace(9.0, 12.5, 200),  # sorted, only the start before the trajectory
        np.linspace(10.5, 14.0, 200),  # sorted, only the end after it
        np.concatenate(([9.0], np.linspace(10.0, 12.5, 199))),  # only the first sample before
        np.concatenate((np.linspace(10.5, 13.0, 199), [14.0])),  # only the last sample after
    ],
    ids=["below", "above", "first-below", "last-above"],
)
def test_sorted_arrays_past_one_end_are_clamped(t: np.ndarray) -> None:
    traj = _uneven()
    for order in (0, 1):
        np.testing.assert_allclose(
            traj.evaluate(t, order), _scalar_oracle(traj, t, order), atol=1e-9
        )


# --- construction: zero-length segments, overflow ------------------------------------------


def test_a_zero_length_segment_has_no_quadratic_or_cubic_term() -> None:
    traj = CubicHermite(
        [0.0, 1.0, 1.0, 2.0], [[0.0], [1.0], [1.0], [0.0]], [[0.0], [2.0], [2.0], [0.0]]
    )
    coef = traj.coefficients()
    np.testing.assert_array_equal(coef[1, :, 0], [1.0, 2.0, 0.0, 0.0])


@pytest.mark.parametrize(
    ("velocities", "message"),
    [
        (
            [[0.0]],
            "velocities must have shape (2, 1), got (1, 1) (axis 0 has length 1, expected 2)",
        ),
        (
            [[0.0, 0.0], [0.0, 0.0]],
            "velocities must have shape (2, 1), got (2, 2) (axis 1 has length 2, expected 1)",
        ),
    ],
)
def test_velocities_of_the_wrong_shape_are_named(velocities: list, message: str) -> None:
    with pytest.raises(InvalidInput) as info:
        CubicHermite([0.0, 1.0], [[0.0], [1.0]], velocities)
    assert str(info.value) == message


def test_decreasing_times_are_named() -> None:
    with pytest.raises(InvalidInput) as info:
        CubicHermite([1.0, 0.0], [[0.0], [1.0]], [[0.0], [0.0]])
    assert str(info.value) == "times must be non-decreasing, but times[1] = 0.0 < times[0] = 1.0"


def test_a_zero_length_segment_without_a_repeated_waypoint_is_named() -> None:
    with pytest.raises(InvalidInput) as info:
        CubicHermite(
            [0.0, 1.0, 1.0, 2.0], [[0.0], [1.0], [1.0], [0.0]], [[0.0], [0.0], [1.0], [0.0]]
        )
    assert str(info.value) == (
        "times[1] == times[2] = 1.0 makes a zero-length segment, which needs a repeated "
        "waypoint: positions[1] == positions[2] and velocities[1] == velocities[2]"
    )


def test_overflowing_coefficients_name_the_short_segment_without_warnings() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidInput) as info:
            CubicHermite([-1.0, 0.0, 1e-200], [[0.0], [0.0], [0.0]], [[0.0], [1.0], [1.0]])
    assert str(info.value) == (
        "segment 1 (times[1] = 0.0 to times[2] = 1e-200) is too short for its change of "
        "position and velocity: its coefficients overflow; spread the times or merge the "
        "waypoints"
    )
