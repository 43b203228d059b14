"""CubicHermite and its sampler: interpolation, continuity, scipy agreement, derivatives."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicHermiteSpline

from trajectory import CubicHermite, HermiteSampler, InvalidInput, Motion, Sampler


@st.composite
def hermite_data(
    draw: st.DrawFn, max_knots: int = 8, max_joints: int = 4, min_h: float = 0.05
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    k = draw(st.integers(2, max_knots))
    j = draw(st.integers(1, max_joints))
    floats = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
    h = np.array(draw(st.lists(st.floats(min_h, 5.0), min_size=k - 1, max_size=k - 1)))
    t0 = draw(st.floats(-10.0, 10.0))
    times = t0 + np.concatenate(([0.0], np.cumsum(h)))
    p = np.array(draw(st.lists(floats, min_size=k * j, max_size=k * j))).reshape(k, j)
    v = np.array(draw(st.lists(floats, min_size=k * j, max_size=k * j))).reshape(k, j)
    return times, p, v


def _poly_at(coef: np.ndarray, tau: float, order: int) -> np.ndarray:
    """Derivative ``order`` of power-basis coefficients ``(4, J)`` at ``tau``."""
    c = coef.copy()
    for _ in range(order):
        c = np.stack([c[1], 2 * c[2], 3 * c[3], np.zeros_like(c[0])])
    return c[0] + tau * (c[1] + tau * (c[2] + tau * c[3]))


def _scale(*arrays: np.ndarray) -> float:
    return max(1.0, *(float(np.abs(a).max()) for a in arrays))


@given(hermite_data())
def test_knots_are_interpolated(data: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    times, p, v = data
    traj = CubicHermite(times, p, v)
    # Left end of every segment is exact (tau = 0): c0 = p_k, c1 = v_k.
    np.testing.assert_array_equal(traj.position(times[:-1]), p[:-1])
    np.testing.assert_array_equal(traj.velocity(times[:-1]), v[:-1])
    # The last knot is reached through the polynomial: exact up to rounding.
    tol = 1e-12 * _scale(p, v) * max(1.0, float(np.diff(times).max())) ** 3
    np.testing.assert_allclose(traj.position(times[-1]), p[-1], rtol=0, atol=tol)
    np.testing.assert_allclose(traj.velocity(times[-1]), v[-1], rtol=0, atol=tol)


@given(hermite_data())
def test_position_and_velocity_continuous_at_knots(
    data: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    times, p, v = data
    coef = CubicHermite(times, p, v).coefficients()
    h = np.diff(times)  # one per segment
    for k in range(h.size):
        # End of segment k (left limit at knot k+1) equals the knot values.
        scale = _scale(p, v, coef[k] * np.array([1, h[k], h[k] ** 2, h[k] ** 3])[:, None])
        np.testing.assert_allclose(_poly_at(coef[k], h[k], 0), p[k + 1], atol=1e-12 * scale)
        np.testing.assert_allclose(_poly_at(coef[k], h[k], 1), v[k + 1], atol=1e-12 * scale / h[k])


@given(hermite_data(), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=200))
def test_agrees_with_scipy(
    data: tuple[np.ndarray, np.ndarray, np.ndarray], fractions: list[float]
) -> None:
    times, p, v = data
    traj = CubicHermite(times, p, v)
    ref = CubicHermiteSpline(times, p, v)
    t = times[0] + np.array(fractions) * (times[-1] - times[0])
    t = np.clip(t, times[0], times[-1])
    h_min = float(np.diff(times).min())
    for order in range(4):
        expected = ref(t, order)
        # 1e-12 relative to the size of the terms that are summed.
        tol = 1e-12 * _scale(p, v, expected) * (1.0 / h_min) ** order
        for sample in (t, np.sort(t)):
            got = traj.evaluate(sample, order)
            np.testing.assert_allclose(got, ref(sample, order), rtol=0, atol=tol)
        np.testing.assert_allclose(traj.evaluate(float(t[0]), order), expected[0], atol=tol)


@given(hermite_data(min_h=0.2), st.floats(0.05, 0.95), st.integers(0, 6))
def test_derivatives_match_finite_differences(
    data: tuple[np.ndarray, np.ndarray, np.ndarray], u: float, seg: int
) -> None:
    times, p, v = data
    traj = CubicHermite(times, p, v)
    k = seg % traj.n_segments
    h = times[k + 1] - times[k]
    t = times[k] + u * h
    eps = 1e-5 * h
    for order in (1, 2, 3):
        lo, hi = traj.evaluate(t - eps, order - 1), traj.evaluate(t + eps, order - 1)
        fd = (hi - lo) / (2 * eps)
        exact = traj.evaluate(t, order)
        scale = _scale(p, v) / h**order
        np.testing.assert_allclose(fd, exact, rtol=1e-5, atol=1e-5 * scale)


def test_shapes_scalar_vector_and_nd() -> None:
    traj = CubicHermite([0, 1, 2], np.zeros((3, 2)), np.zeros((3, 2)))
    assert traj.position(0.5).shape == (2,)
    assert traj.position(np.float64(0.5)).shape == (2,)
    assert traj.position(1).shape == (2,)
    assert traj.position([0.5]).shape == (1, 2)
    assert traj.position(np.zeros(100)).shape == (100, 2)
    assert traj.velocity(np.zeros((3, 4))).shape == (3, 4, 2)
    assert traj.acceleration(np.array([])).shape == (0, 2)
    assert traj.evaluate(0.5, order=7).tolist() == [0.0, 0.0]
    assert traj.evaluate(np.linspace(0, 2, 100), order=4).shape == (100, 2)


def test_properties_and_default_names() -> None:
    traj = CubicHermite([1.0, 2.0, 4.0], np.zeros((3, 3)), np.zeros((3, 3)))
    assert traj.joint_names == ("j0", "j1", "j2")
    assert (traj.start_time, traj.end_time, traj.duration) == (1.0, 4.0, 3.0)
    assert (traj.n_joints, traj.n_segments) == (3, 2)
    assert traj.coefficients().shape == (2, 4, 3)
    assert "CubicHermite" in repr(traj)
    named = CubicHermite([0, 1], np.zeros((2, 2)), np.zeros((2, 2)), joint_names=["a", "b"])
    assert named.joint_names == ("a", "b")


def test_immutable_and_independent_of_inputs() -> None:
    t = np.array([0.0, 1.0])
    p = np.array([[0.0], [1.0]])
    v = np.zeros((2, 1))
    traj = CubicHermite(t, p, v)
    p[1, 0] = 99.0
    t[1] = 50.0
    assert traj.positions[1, 0] == 1.0
    assert traj.end_time == 1.0
    for array in (traj.times, traj.positions, traj.velocities, traj.coefficients()):
        with pytest.raises(ValueError, match="read-only"):
            array.flat[0] = 1.0
    with pytest.raises(AttributeError):
        traj.extra = 1  # type: ignore[attr-defined]


def test_holds_end_state_outside_the_range() -> None:
    # Non-zero end velocities: the state is the end state (clamped time), documented rule.
    traj = CubicHermite([0, 1], [[0.0], [1.0]], [[0.5], [2.0]])
    for order in range(4):
        np.testing.assert_array_equal(traj.evaluate(-3.0, order), traj.evaluate(0.0, order))
        np.testing.assert_array_equal(traj.evaluate(7.0, order), traj.evaluate(1.0, order))
        np.testing.assert_array_equal(
            traj.evaluate([-3.0, 7.0], order), traj.evaluate([0.0, 1.0], order)
        )
    assert traj.velocity(-1.0)[0] == 0.5
    np.testing.assert_allclose(traj.velocity(2.0), [2.0])
    # Rest-to-rest: zero velocity beyond both ends.
    rest = CubicHermite([0, 1], [[0.0], [1.0]], [[0.0], [0.0]])
    assert rest.velocity(-1.0)[0] == 0.0
    assert abs(rest.velocity(5.0)[0]) < 1e-15
    assert rest.position(5.0)[0] == pytest.approx(1.0, abs=1e-15)


def test_zero_length_segments_do_not_divide_by_zero() -> None:
    times = [0.0, 1.0, 1.0, 2.0, 2.0]
    p = [[0.0], [1.0], [1.0], [0.0], [0.0]]
    v = [[0.0], [0.5], [0.5], [0.0], [0.0]]
    with np.errstate(all="raise"):
        traj = CubicHermite(times, p, v)
        assert np.isfinite(traj.coefficients()).all()
        t = np.linspace(-1, 3, 1001)
        for order in range(4):
            assert np.isfinite(traj.evaluate(t, order)).all()
            assert np.isfinite(traj.evaluate(np.sort(t)[::-1], order)).all()
    assert traj.position(1.0)[0] == 1.0
    assert traj.velocity(1.0)[0] == 0.5
    # Same as the trajectory without the repeats.
    plain = CubicHermite([0.0, 1.0, 2.0], [[0.0], [1.0], [0.0]], [[0.0], [0.5], [0.0]])
    np.testing.assert_allclose(traj.position(t), plain.position(t), atol=1e-15)
    s = traj.sampler()
    for x in np.linspace(0, 2, 21):
        np.testing.assert_allclose(s.position(float(x)), plain.position(float(x)), atol=1e-15)
    # Degenerate: every time equal.
    still = CubicHermite([3.0, 3.0], [[1.0, 2.0], [1.0, 2.0]], np.zeros((2, 2)))
    assert still.duration == 0.0
    np.testing.assert_array_equal(still.position([0.0, 3.0, 9.0]), [[1.0, 2.0]] * 3)
    assert still.sampler().state(3.0)[0].tolist() == [1.0, 2.0]


@given(hermite_data(max_knots=12), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=80))
def test_sampler_matches_evaluate(
    data: tuple[np.ndarray, np.ndarray, np.ndarray], fractions: list[float]
) -> None:
    times, p, v = data
    traj = CubicHermite(times, p, v)
    span = times[-1] - times[0]
    ticks = np.sort(times[0] - 0.1 * span + np.array(fractions) * 1.2 * span)
    sampler = traj.sampler()
    p_all, v_all, a_all = traj.state(ticks)
    tol = 1e-9 * _scale(p_all, v_all, a_all)
    for i, t in enumerate(ticks.tolist()):
        pos, vel, acc = sampler.state(t)
        np.testing.assert_allclose(pos, p_all[i], atol=tol)
        np.testing.assert_allclose(vel, v_all[i], atol=tol)
        np.testing.assert_allclose(acc, a_all[i], atol=tol)
        np.testing.assert_allclose(sampler.position(t), p_all[i], atol=tol)
        np.testing.assert_allclose(sampler.velocity(t), v_all[i], atol=tol)
        np.testing.assert_allclose(sampler.acceleration(t), a_all[i], atol=tol)
    # Going backwards falls back to a search and stays correct.
    for i in range(len(ticks) - 1, -1, -1):
        np.testing.assert_allclose(sampler.position(float(ticks[i])), p_all[i], atol=tol)


def test_large_arrays_sorted_unsorted_and_clustered_agree() -> None:
    rng = np.random.default_rng(1)
    # Uniform-ish knots (bucket lookup) and clustered knots (binary search fallback).
    for h in (rng.uniform(0.5, 1.5, 200), np.concatenate([np.full(50, 1e-4), [10.0, 10.0]])):
        times = np.concatenate(([0.0], np.cumsum(h)))
        p = rng.uniform(-1, 1, (times.size, 3))
        v = rng.uniform(-1, 1, (times.size, 3))
        traj = CubicHermite(times, p, v)
        ref = CubicHermiteSpline(times, p, v)
        t = np.concatenate([rng.uniform(times[0], times[-1], 5000), times, times[:-1] + 0.0])
        for order in range(3):
            got_random = traj.evaluate(t, order)
            got_sorted = traj.evaluate(np.sort(t), order)
            expected = ref(t, order)
            scale = _scale(expected) * (1 / h.min()) ** order
            np.testing.assert_allclose(got_random, expected, atol=1e-11 * scale)
            np.testing.assert_allclose(got_sorted, ref(np.sort(t), order), atol=1e-11 * scale)


def test_protocols_and_pickle() -> None:
    traj = CubicHermite([0, 1], [[0.0], [1.0]], [[0.0], [0.0]])
    assert isinstance(traj, Motion)
    sampler = traj.sampler()
    assert isinstance(sampler, HermiteSampler)
    assert isinstance(sampler, Sampler)
    assert sampler.position(0.5)[0] == pytest.approx(0.5)
    copy = pickle.loads(pickle.dumps(traj))
    np.testing.assert_array_equal(copy.position([0.25, 0.75]), traj.position([0.25, 0.75]))


def test_nan_time_is_rejected() -> None:
    traj = CubicHermite([0, 1], [[0.0], [1.0]], [[0.0], [0.0]])
    with pytest.raises(InvalidInput, match="t must be finite"):
        traj.position(float("nan"))
    with pytest.raises(InvalidInput, match="t must be finite"):
        traj.position([0.0, float("nan")])
    with pytest.raises(InvalidInput, match="t must be finite"):
        traj.sampler().position(float("nan"))


@settings(max_examples=20)
@given(hermite_data())
def test_coefficients_reproduce_hermite_basis(
    data: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    times, p, v = data
    coef = CubicHermite(times, p, v).coefficients()
    for k, h in enumerate(np.diff(times)):
        for u in (0.25, 0.5, 0.8):
            basis = (
                (2 * u**3 - 3 * u**2 + 1) * p[k]
                + (u**3 - 2 * u**2 + u) * h * v[k]
                + (-2 * u**3 + 3 * u**2) * p[k + 1]
                + (u**3 - u**2) * h * v[k + 1]
            )
            np.testing.assert_allclose(
                _poly_at(coef[k], u * h, 0), basis, atol=1e-12 * _scale(p, v * h)
            )
