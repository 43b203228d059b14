"""Two overflow bounds of :func:`trajectory.hermite_basis.checked_coefficients` that the
complete mutation run of ``hermite`` found loose (``tools/mutation.py hermite``), after
``test_hermite_basis_mutants.py``: the jerk bound, and the position bound's ``c2`` term.

Oracle, by hand: the segment ``p0 = p1 = P``, ``v0 = v1 = V`` over ``T`` has ``c1 = V``,
``c2 = −3V/T``, ``c3 = 2V/T²``; the sums of absolute terms over ``[0, T]`` are position
``P + 6VT``, velocity ``13V``, acceleration ``18V/T`` and jerk ``12V/T²``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from trajectory.errors import InvalidInput
from trajectory.hermite import CubicHermite

BIG = float(np.finfo(float).max)  # 1.798e308

CASES = {
    # T = 0.5: jerk 48V = 1.824e308 overflows; acceleration 36V = 1.37e308 does not
    "jerk": (0.5, 0.0, 3.8e306, 48.0 * (3.8e306 / BIG)),
    # T = 1: position P + 6V = 1.808e308 overflows, and P + 5V = 1.79e308 would not (the
    # c2 term 3V counts, not c3's 2V twice); velocity 13V = 2.3e307
    "position": (1.0, 1.7e308, 1.8e306, 1.7e308 / BIG + 6.0 * (1.8e306 / BIG)),
}


def _segment(t_len: float, p: float, v: float) -> CubicHermite:
    return CubicHermite([0.0, t_len], [[p], [p]], [[v], [v]])


@pytest.mark.parametrize("quantity", list(CASES))
def test_the_overflow_is_named_and_a_segment_just_below_it_is_accepted(quantity: str) -> None:
    t_len, p, v, ratio = CASES[quantity]
    assert 1.0 < ratio < 1.02  # the case overflows by less than 2 %
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidInput, match=f"its {quantity} overflows floating point"):
            _segment(t_len, p, v)
        scale = 0.99 / ratio
        traj = _segment(t_len, p * scale, v * scale)
    np.testing.assert_allclose(traj.velocity(0.0), [v * scale], rtol=1e-12)
