"""CompactHermite behaviours that the mutation run of ``hermite`` found unpinned: ``state``,
the default derivative order, a motion whose every segment has zero length, read-only
storage, and motions longer than one evaluation block. Oracle: CubicHermite on the same
knots (itself checked against scipy in test_hermite.py)."""

from __future__ import annotations

import numpy as np
import pytest

from trajectory.errors import InvalidInput
from trajectory.hermite import CubicHermite
from trajectory.hermite_compact import BLOCK, CompactHermite


def _knots(k: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.05, 0.3, k))
    return t, rng.normal(size=(k, 2)), rng.normal(size=(k, 2))


def test_state_is_position_velocity_acceleration() -> None:
    t, p, v = _knots(7)
    compact, full = CompactHermite(t, p, v), CubicHermite(t, p, v)
    for s in (t[0], 0.5 * (t[2] + t[3]), t[-1], t[-1] + 1.0, np.linspace(t[0], t[-1], 9)):
        got = compact.state(s)
        want = (full.position(s), full.velocity(s), full.acceleration(s))
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-12)


def test_evaluate_defaults_to_position() -> None:
    t, p, v = _knots(5)
    m = CompactHermite(t, p, v)
    s = np.linspace(t[0], t[-1], 11)
    np.testing.assert_array_equal(m.evaluate(s), m.evaluate(s, 0))
    np.testing.assert_allclose(m.evaluate(s), CubicHermite(t, p, v).position(s), atol=1e-12)


@pytest.mark.parametrize("k", [2, 3])
def test_a_motion_of_only_zero_length_segments_holds_its_point(k: int) -> None:
    # k = 2: one zero-length segment; k = 3: every segment has zero length
    t = np.full(k, 1.0)
    p = np.tile([0.5, -0.5], (k, 1))
    v = np.zeros((k, 2))
    compact, full = CompactHermite(t, p, v), CubicHermite(t, p, v)
    s = np.array([0.0, 1.0, 2.0])
    for order in range(4):
        np.testing.assert_array_equal(compact.evaluate(s, order), full.evaluate(s, order))
    np.testing.assert_array_equal(compact.position(1.0), [0.5, -0.5])


def test_storage_is_read_only_and_copied_by_default() -> None:
    t, p, v = _knots(4)
    t2 = t.copy()
    m = CompactHermite(t2, p, v)
    t2[1] = 99.0  # the caller's array is not the motion's
    assert m.times[1] == t[1]
    for a in (m.times, m.positions, m.velocities):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 0.0
    rep = np.array([0.0, 1.0, 1.0, 2.0])
    m2 = CompactHermite(rep, np.zeros((4, 1)), np.zeros((4, 1)))
    assert m2._keep is not None
    assert not m2._keep.flags.writeable


def test_an_overflow_in_the_last_block_is_found() -> None:
    """Coefficients are checked block by block: the last knot's segment is checked too."""
    k = BLOCK + 2
    t = np.arange(k, dtype=float)
    p = np.zeros((k, 1))
    v = np.zeros((k, 1))
    t[-1] = t[-2] + 1e-300  # the last segment is tiny: its jerk overflows
    p[-1] = 1.0
    with pytest.raises(InvalidInput, match="segment"):
        CompactHermite(t, p, v)
