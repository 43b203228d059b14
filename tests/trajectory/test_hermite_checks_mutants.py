"""The knot checks shared by both Hermite forms (issue 15, the hermite mutation run): the
caller's arrays are copied (never made read-only or shared), an overflow that makes ``inf -
inf`` is refused without a warning, and a compact motion checked in blocks names the segment
by its index in the whole motion (CubicHermite's message)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import trajectory as tj
from trajectory.errors import InvalidInput
from trajectory.hermite_compact import BLOCK, CompactHermite


@pytest.mark.parametrize("cls", [tj.CubicHermite, CompactHermite])
def test_the_callers_arrays_stay_the_callers(cls: type) -> None:
    times = np.array([0.0, 1.0])
    positions = np.array([[0.0], [1.0]])
    velocities = np.array([[0.0], [1.0]])
    motion = cls(times, positions, velocities)
    # still writeable, and writing them does not move the motion
    times[1] = 3.0
    positions[1, 0] = 7.0
    velocities[1, 0] = 5.0
    assert motion.position(1.0)[0] == 1.0
    assert motion.velocity(1.0)[0] == 1.0


def test_coefficients_that_overflow_to_inf_minus_inf_are_refused_without_warnings() -> None:
    # 3Δ/h overflows to +inf and 2 v0 to +inf: the quadratic coefficient is inf - inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidInput, match=r"segment 0 .* its coefficients overflow"):
            tj.CubicHermite([0.0, 1.0], [[-1.7e308], [1.7e308]], [[1e308], [0.0]])


def test_a_compact_motion_names_an_overflowing_segment_past_its_first_block() -> None:
    n = BLOCK + 1000
    times = np.arange(n) * 2.0
    positions = np.zeros((n, 1))
    positions[BLOCK + 4] = -0.5e308  # finite coefficients, an overflowing position bound
    positions[BLOCK + 5] = 0.5e308
    velocities = np.zeros((n, 1))
    with pytest.raises(InvalidInput) as full:
        tj.CubicHermite(times, positions, velocities)
    assert str(full.value).startswith(f"segment {BLOCK + 3} ")
    with pytest.raises(InvalidInput) as compact:
        CompactHermite(times, positions, velocities)
    assert str(compact.value) == str(full.value)
