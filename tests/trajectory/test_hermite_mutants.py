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
