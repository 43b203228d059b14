"""CompactHermite: the cubic Hermite curve stored as its knots only.

Oracles: scipy's CubicHermiteSpline through the same knots (values and derivatives inside),
CubicHermite (clamping, zero-length segments, the knot rules and their messages), and
tracemalloc for the memory a knot costs.
"""

from __future__ import annotations

import pickle
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.interpolate import CubicHermiteSpline

from trajectory.errors import InvalidInput
from trajectory.hermite import CubicHermite, Motion
from trajectory.hermite_compact import CompactHermite


@st.composite
def knots(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    k = draw(st.integers(min_value=2, max_value=40))
    j = draw(st.integers(min_value=1, max_value=4))
    steps = draw(hnp.arrays(float, k - 1, elements=st.floats(0.01, 2.0)))
    t = np.concatenate(([draw(st.floats(-10, 10))], steps)).cumsum()
    p = draw(hnp.arrays(float, (k, j), elements=st.floats(-3, 3)))
    v = draw(hnp.arrays(float, (k, j), elements=st.floats(-5, 5)))
    return t, p, v


@settings(max_examples=80, deadline=None)
@given(knots())
def test_values_and_derivatives_are_scipys(data: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    t, p, v = data
    motion = CompactHermite(t, p, v)
    oracle = CubicHermiteSpline(t, p, v)
    rng = np.random.default_rng(len(t))
    s = np.concatenate([rng.uniform(t[0], t[-1], 300), t])
    for order in range(4):
        want = oracle(s, order)
        np.testing.assert_allclose(motion.evaluate(s, order), want, rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(motion.state(s)[1], oracle(s, 1), rtol=1e-9, atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(knots())
def test_equal_to_cubic_hermite_everywhere_including_outside_and_per_tick(
    data: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    t, p, v = data
    compact, full = CompactHermite(t, p, v), CubicHermite(t, p, v)
    s = np.linspace(t[0] - 1.0, t[-1] + 1.0, 997)
    for order in range(5):
        np.testing.assert_allclose(
            compact.evaluate(s, order), full.evaluate(s, order), rtol=1e-12, atol=1e-10
        )
    ours, theirs = compact.sampler(), full.sampler()
    for x in s[::7]:
        for a, b in zip(ours.state(float(x)), theirs.state(float(x)), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-10)


def test_zero_length_segments_are_never_evaluated_as_cubic_hermite() -> None:
    t = np.array([0.0, 1.0, 1.0, 2.0, 3.0, 3.0])
    p = np.array([[0.0], [1.0], [1.0], [0.5], [2.0], [2.0]])
    v = np.array([[0.0], [0.3], [0.3], [-1.0], [0.0], [0.0]])
    compact, full = CompactHermite(t, p, v), CubicHermite(t, p, v)
    s = np.array([-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0])
    for order in range(4):
        np.testing.assert_allclose(compact.evaluate(s, order), full.evaluate(s, order))
    assert compact.acceleration(3.0)[0] == full.acceleration(3.0)[0] != 0.0


def test_shapes_properties_and_pickling() -> None:
    m = CompactHermite([0.0, 2.0], [[0.0, 1.0], [1.0, 1.0]], np.zeros((2, 2)), ("a", "b"))
    assert isinstance(m, Motion)
    assert m.position(1.0).shape == (2,)
    assert m.position(np.array(1.0)).shape == (2,)
    assert m.velocity([[0.5, 1.0, 1.5]]).shape == (1, 3, 2)
    assert (m.joint_names, m.n_joints, m.n_segments, m.duration) == (("a", "b"), 2, 1, 2.0)
    assert not m.positions.flags.writeable
    back = pickle.loads(pickle.dumps(m))
    np.testing.assert_array_equal(back.position([0.3, 1.7]), m.position([0.3, 1.7]))
    np.testing.assert_array_equal(m.to_cubic_hermite().jerk([0.5]), m.jerk([0.5]))


@pytest.mark.parametrize(
    ("times", "positions", "velocities"),
    [
        ([0.0, 1.0, 0.5], [[0.0]] * 3, [[0.0]] * 3),
        ([0.0, 1.0, 1.0], [[0.0], [1.0], [2.0]], [[0.0]] * 3),
        ([0.0], [[0.0]], [[0.0]]),
        ([0.0, 1.0], [[0.0], [np.nan]], [[0.0]] * 2),
        ([0.0, 1e-300], [[0.0], [1e300]], [[0.0]] * 2),
        ([0.0, 1.0], [[0.0], [1.0]], [[0.0]] * 3),
    ],
)
def test_bad_knots_are_refused_as_cubic_hermite_refuses_them(
    times: list, positions: list, velocities: list
) -> None:
    with pytest.raises(InvalidInput) as theirs:
        CubicHermite(times, positions, velocities)
    with pytest.raises(InvalidInput) as ours:
        CompactHermite(times, positions, velocities)
    assert str(ours.value) == str(theirs.value)


def test_an_overflowing_segment_far_into_a_long_motion_is_named() -> None:
    t = np.arange(10_000.0)
    t[9000] = t[8999] + 1e-9
    p = np.zeros((10_000, 1))
    p[9000] = 1e300
    with pytest.raises(InvalidInput, match="segment 8999 ") as theirs:
        CubicHermite(t, p, np.zeros_like(p))
    with pytest.raises(InvalidInput) as ours:
        CompactHermite(t, p, np.zeros_like(p))
    assert str(ours.value) == str(theirs.value)


def test_a_knot_costs_its_numbers_and_evaluation_scratch_is_bounded() -> None:
    k, j = 200_000, 6
    t = np.arange(k) * 0.005
    p = np.sin(t[:, None] + np.arange(j))
    v = np.cos(t[:, None] + np.arange(j))
    tracemalloc.start()
    try:
        m = CompactHermite(t, p, v, copy=False)
        built = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        m.position(t[::3])  # 66 667 queries: the output plus bounded scratch
        sampler = m.sampler()
        for x in t[:2000]:
            sampler.state(float(x))
        evaluated = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert built < 8 * k + 4_000_000  # no per-knot tables: CubicHermite's are ~2.2 KB a knot
    assert evaluated < 8 * j * (k // 3 + 1) + 6_000_000  # the output, blocks of scratch
