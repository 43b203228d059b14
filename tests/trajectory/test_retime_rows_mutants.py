"""The rows of the path-mode speed problem (:mod:`trajectory.retime.rows`), pinned for
mutation testing (``tools/mutation.py retime``).

The refinement rows only tighten a problem whose result is made exact by a uniform stretch
afterwards, so a wrong row there changes a duration by little; these tests check each row
against what it means. Oracle: the chain rule along the path, ``q̈ = q'(s) s̈ + q''(s) ṡ²``
and ``q̇ = q'(s) ṡ``, with ``q'`` and ``q''`` of hand-written polynomials (not the grid's
evaluation), ``b = ṡ²`` linear on an interval and ``s̈ = (b_{i+1} − b_i) / (2 Δs)``.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.trajectory._two_segments import COEF, KNOTS, SEGMENT, S, two_segment_grid
from trajectory.retime.rows import SpeedProblem, acc_row, refined

AMAX = np.array([2.0, 5.0])
VMAX = np.array([1.5, 0.5])


def _slopes(seg: int, joint: int, u: float) -> tuple[float, float]:
    """q' and q'' of one joint on one segment at local parameter u, by hand."""
    _c0, c1, c2, c3 = COEF[seg, :, joint]
    return c1 + 2.0 * c2 * u + 3.0 * c3 * u * u, 2.0 * c2 + 6.0 * c3 * u


def _accel(i: int, joint: int, lam: float, b0: float, b1: float) -> float:
    """q̈ of ``joint`` at fraction ``lam`` of interval ``i`` for b linear from b0 to b1."""
    ds = S[i + 1] - S[i]
    u = S[i] + lam * ds - KNOTS[SEGMENT[i]]
    d1, d2 = _slopes(int(SEGMENT[i]), joint, u)
    return d1 * (b1 - b0) / (2.0 * ds) + d2 * ((1.0 - lam) * b0 + lam * b1)


def test_an_acceleration_row_is_the_joints_acceleration_over_its_limit() -> None:
    rng = np.random.default_rng(7)
    joint = np.array([1, 0, 1, 0], dtype=np.intp)
    lam = np.array([0.3, 0.9, 0.0, 0.55])
    row = acc_row(two_segment_grid(), AMAX, joint, lam)
    assert row.shape == (4, 2)
    for b0, b1 in rng.uniform(0.0, 3.0, size=(5, 2)):
        got = row[:, 0] * b0 + row[:, 1] * b1
        want = [_accel(i, int(joint[i]), float(lam[i]), b0, b1) / AMAX[joint[i]] for i in range(4)]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def _problem(n_rows: int = 1) -> SpeedProblem:
    return SpeedProblem(
        coeff=np.ones((4, n_rows, 2)),
        lower=np.full(n_rows, -1.0),
        lbx=np.array([0.0, 0.1, 0.2, 0.3, 0.0]),
        ubx=np.array([0.0, 1.1, 1.2, 1.3, 0.0]),
        scale=2.5,
    )


def test_refined_adds_the_acceleration_and_velocity_rows_where_the_check_peaked() -> None:
    worst_j = np.array([0, 1, 1, 0], dtype=np.intp)
    worst_lam = np.array([0.25, 0.5, 0.8, 0.1])
    vel_lam = np.array([0.6, 0.2, 0.0, 0.95])
    base = _problem(n_rows=3)
    out = refined(base, two_segment_grid(), VMAX, AMAX, (worst_j, worst_lam, vel_lam))
    assert out.coeff.shape == (4, 5, 2)
    np.testing.assert_array_equal(out.coeff[:, :3], base.coeff)
    np.testing.assert_array_equal(out.lower, [-1.0, -1.0, -1.0, -1.0, -np.inf])
    np.testing.assert_array_equal(out.lbx, base.lbx)
    np.testing.assert_array_equal(out.ubx, base.ubx)
    assert out.scale == 2.5
    acc, vel = out.coeff[:, 3], out.coeff[:, 4]
    for b0, b1 in [(0.5, 1.5), (2.0, 0.25), (1.0, 1.0)]:
        for i in range(4):
            want = _accel(i, int(worst_j[i]), float(worst_lam[i]), b0, b1) / AMAX[worst_j[i]]
            assert acc[i, 0] * b0 + acc[i, 1] * b1 == pytest.approx(want, rel=1e-12, abs=1e-12)
            # velocity row: max_j (q̇_j / v_j)² = max_j (q'_j / v_j)² b at the peak fraction
            lam = float(vel_lam[i])
            u = S[i] + lam * (S[i + 1] - S[i]) - KNOTS[SEGMENT[i]]
            tight = max((_slopes(int(SEGMENT[i]), j, u)[0] / VMAX[j]) ** 2 for j in range(2))
            b = (1.0 - lam) * b0 + lam * b1
            assert vel[i, 0] * b0 + vel[i, 1] * b1 == pytest.approx(tight * b, rel=1e-12)
