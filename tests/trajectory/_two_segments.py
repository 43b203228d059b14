"""The hand-written two-segment path of the path-mode mutant tests (rows, exact check).

Two segments on knots 0, 1, 3 (local parameter u = s - knot), two joints, power-basis
coefficients ``COEF[segment, power, joint]``:

- segment 0: qa = 1 + 2u - u² + 0.5u³,      qb = -u + 3u² - 2u³
- segment 1: qa = 2.5 + 0.5u + u² - 0.25u³, qb = 1 + 0.2u - 0.6u² + 0.1u³

``S`` is the grid of path points and ``SEGMENT`` the segment of each interval of it.
"""

from __future__ import annotations

import numpy as np

from trajectory.retime.grid import PathGrid

COEF = np.array(
    [
        [[1.0, 0.0], [2.0, -1.0], [-1.0, 3.0], [0.5, -2.0]],
        [[2.5, 1.0], [0.5, 0.2], [1.0, -0.6], [-0.25, 0.1]],
    ]
)
KNOTS = np.array([0.0, 1.0, 3.0])
S = np.array([0.0, 0.4, 1.0, 1.5, 3.0])
SEGMENT = np.array([0, 0, 1, 1], dtype=np.intp)


def two_segment_grid() -> PathGrid:
    """The :class:`PathGrid` of ``KNOTS``, ``COEF`` on the points ``S``."""
    return PathGrid.of(KNOTS, COEF, S, SEGMENT)
