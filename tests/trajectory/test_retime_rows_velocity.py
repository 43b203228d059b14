"""The velocity bound's samples (trajectory.retime.rows.velocity_bounds) against the path
evaluated directly: ``q'(s) = c1 + 2 c2 τ + 3 c3 τ²`` per segment, written out here (an
oracle independent of the grid's interval polynomials the bound reads)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from trajectory.retime import tuning
from trajectory.retime.grid import PathGrid, make_grid
from trajectory.retime.rows import velocity_bounds


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n_seg=st.integers(1, 6),
    n_j=st.integers(1, 7),
    extra=st.integers(0, 40),
)
def test_sampled_peaks_are_the_largest_squared_velocity_ratios(
    seed: int, n_seg: int, n_j: int, extra: int
) -> None:
    rng = np.random.default_rng(seed)
    knots = np.concatenate(([0.0], np.cumsum(rng.uniform(0.2, 2.0, n_seg))))
    coef = rng.uniform(-3.0, 3.0, (n_seg, 4, n_j))
    vmax = rng.uniform(0.5, 3.0, n_j)
    s, segment = make_grid(knots, n_seg + 1 + extra)
    grid = PathGrid.of(knots, coef, s, segment)
    ub, _d1, rows, peaks = velocity_bounds(grid, vmax)
    lam = np.asarray(tuning.VEL_POINTS)
    assert peaks.shape == (s.size - 1, lam.size)
    for i in range(s.size - 1):
        c = coef[segment[i]]
        tau = s[i] + lam * (s[i + 1] - s[i]) - knots[segment[i]]  # (L,)
        qd = c[1] + 2.0 * c[2] * tau[:, None] + 3.0 * c[3] * tau[:, None] ** 2  # (L, J)
        want = np.max((qd / vmax) ** 2, axis=1)
        np.testing.assert_allclose(peaks[i], want, rtol=1e-12, atol=1e-12 * np.max(want))
    # every node bound keeps the linear b below v² / q'² at the samples of both intervals
    w = np.minimum(1.0 / peaks, tuning.SPEED_CAP**2)
    chord = ub[:-1, None] * (1.0 - lam) + ub[1:, None] * lam
    assert np.all((chord <= w * (1.0 + 1e-9)) | rows[:, None])
