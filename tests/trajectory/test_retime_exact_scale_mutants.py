"""The exact check of :mod:`trajectory.retime.exact` without floating-point warnings, found
by mutation testing (``tools/mutation.py retime``) after ``test_retime_exact_mutants.py``.

Oracle: scale invariance — the path and its limits multiplied by the same factor leave every
ratio, hence the slow-down factor, unchanged; and the hand value of a one-interval path.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from trajectory.retime.exact import worst_factor
from trajectory.retime.grid import PathGrid


def _one_interval(coef: np.ndarray) -> PathGrid:
    return PathGrid.of(
        np.array([0.0, 1.0]), coef[None], np.array([0.0, 1.0]), np.zeros(1, dtype=np.intp)
    )


@pytest.mark.parametrize("scale", [1.0, 1e160])
def test_a_huge_path_with_matching_limits_has_the_same_factor_without_warnings(scale) -> None:
    # q = scale (4 s + s²) on [0, 1], b from 1 to 0.5; limits scaled alike
    coef = scale * np.array([[0.0], [4.0], [1.0], [0.0]])
    b = np.array([1.0, 0.5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c, *_ = worst_factor(
            _one_interval(coef), b, np.array([-0.25]), scale * np.ones(1), scale * np.full(1, 100.0)
        )
    # q' = 4 + 2 λ, squared velocity ratio (4 + 2 λ)² (1 − λ / 2), its derivative
    # (4 + 2 λ)(2 − 3 λ): the peak at λ = 2/3 is (16/3)² (2/3) = 512/27 (16 at 0, 18 at 1)
    assert c == pytest.approx(np.sqrt(512.0 / 27.0), rel=1e-12)


def test_a_constant_slope_on_a_slowing_interval_raises_no_warning() -> None:
    # q = 4 s: the velocity quadratic's leading coefficients vanish (0/0 and x/0 roots)
    coef = np.array([[0.0], [4.0], [0.0], [0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c, *_ = worst_factor(
            _one_interval(coef), np.array([1.0, 0.5]), np.array([-0.25]), np.ones(1), np.ones(1)
        )
    assert c == pytest.approx(4.0, rel=1e-12)
