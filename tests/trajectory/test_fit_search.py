"""The knot search of trajectory.fit against a brute-force shortest path.

Oracle: for a recording short enough that every segment fits in the search window, every
pair of samples ``i < j`` is tried as a one-segment :class:`CubicHermite` (evaluated by the
trajectory class, not by the search's batched product), and a breadth-first search gives the
fewest knots. The fit must need exactly that many.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from trajectory.fit import _smoothed, fit_recording
from trajectory.hermite import CubicHermite


def fewest_knots(t: np.ndarray, y: np.ndarray, tol: np.ndarray) -> int:
    pos, vel = _smoothed(t, y, tol)
    n = t.size
    best = [n + 1] * n
    best[0] = 1
    for i in range(n - 1):
        for j in range(i + 1, n):
            seg = CubicHermite([t[i], t[j]], pos[[i, j]], vel[[i, j]])
            inner = np.abs(seg.position(t[i + 1 : j]) - y[i + 1 : j]) if j > i + 1 else None
            if inner is None or (inner <= tol).all():
                best[j] = min(best[j], best[i] + 1)
    return best[-1]


@st.composite
def recordings(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    n = draw(st.integers(min_value=2, max_value=30))
    steps = draw(hnp.arrays(float, n - 1, elements=st.floats(0.01, 0.1)))
    t = np.concatenate(([0.0], steps)).cumsum()
    slope = draw(st.floats(-2.0, 2.0))
    noise = draw(hnp.arrays(float, (n, 2), elements=st.floats(-0.02, 0.02)))
    y = np.column_stack([np.sin(3 * t), slope * t]) + noise
    return t, y


@settings(max_examples=60, deadline=None)
@given(recordings(), st.floats(min_value=1e-3, max_value=0.03))
def test_knot_count_is_the_brute_force_shortest_path(
    recording: tuple[np.ndarray, np.ndarray], tolerance: float
) -> None:
    t, y = recording
    tol = np.array([tolerance, 2 * tolerance])
    fit = fit_recording(t, y, tol)
    assert fit.knots.size == fewest_knots(t, y, tol)


def test_long_segments_beyond_the_first_window_are_found() -> None:
    # A straight line sampled 200 times: one segment through all of it (the window doubles).
    t = np.linspace(0.0, 4.0, 200)
    y = np.column_stack([0.3 * t, -0.2 * t])
    fit = fit_recording(t, y, 1e-3)
    assert fit.knots.tolist() == [0, 199]
