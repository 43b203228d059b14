"""A velocity peak at the larger root of the stationary-point quadratic of
:func:`trajectory.retime.exact.worst_factor` (the ``qq / qa`` root), found by mutation
testing (``tools/mutation.py retime``): every interior peak of ``test_retime_exact_mutants.py``
was at the other root.

Oracle: the squared velocity ratio ``g(λ) = q'(λ)² b(λ)`` of one interval, a quintic
recovered by ``numpy.polyfit`` from samples and maximised with ``numpy.roots``.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajectory.retime.exact import worst_factor
from trajectory.retime.grid import PathGrid


def test_a_peak_at_the_larger_root_is_found_exactly() -> None:
    c1, c2, c3 = -0.5, 2.0, -0.75  # q = c1 s + c2 s² + c3 s³ on [0, 1]
    b0, b1 = 0.5, 1.75
    coef = np.array([[[0.0], [c1], [c2], [c3]]])
    grid = PathGrid.of(np.array([0.0, 1.0]), coef, np.array([0.0, 1.0]), np.zeros(1, dtype=np.intp))
    c, *_ = worst_factor(
        grid, np.array([b0, b1]), np.array([(b1 - b0) / 2.0]), np.ones(1), np.full(1, 1e6)
    )
    x = np.linspace(0.0, 1.0, 8)
    p = np.polyfit(x, (c1 + 2 * c2 * x + 3 * c3 * x * x) ** 2 * (b0 + (b1 - b0) * x), 5)
    crit = np.roots(np.polyder(p))
    crit = crit[np.isreal(crit)].real
    cand = np.concatenate(([0.0, 1.0], crit[(crit > 0.0) & (crit < 1.0)]))
    peak = float(np.max(np.polyval(p, cand)))
    assert c == pytest.approx(np.sqrt(peak), rel=1e-9)
