"""The exact check of a path-mode profile (:mod:`trajectory.retime.exact`), pinned for
mutation testing (``tools/mutation.py retime``).

Oracles: the chain rule along hand-written path polynomials, ``q̇ = q'(s) ṡ`` and
``q̈ = q'(s) s̈ + q''(s) ṡ²`` with ``b = ṡ²`` linear on an interval; the ratios as functions
of the interval fraction λ (a quadratic for acceleration, a quintic for the squared
velocity ratio ``q'² b``) are recovered by ``numpy.polyfit`` through samples of those
functions and maximised with ``numpy.roots`` of their derivative; interval times by
constant-acceleration kinematics, ``h = 2 Δs / (ṡ_i + ṡ_{i+1})``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from tests.trajectory._two_segments import COEF, KNOTS, SEGMENT, S, two_segment_grid
from trajectory.errors import Infeasible
from trajectory.retime.exact import profile_from_b, worst_factor
from trajectory.retime.grid import PathGrid


def _slopes(i: int, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q' and q'' (each (L, J)) at fractions ``lam`` of interval ``i``, by hand."""
    u = S[i] + lam * (S[i + 1] - S[i]) - KNOTS[SEGMENT[i]]
    _c0, c1, c2, c3 = COEF[SEGMENT[i]]
    u = u[:, None]
    return c1 + 2.0 * c2 * u + 3.0 * c3 * u * u, 2.0 * c2 + 6.0 * c3 * u


def _acc_ratio(i: int, lam: np.ndarray, b: np.ndarray, amax: np.ndarray) -> np.ndarray:
    ds = S[i + 1] - S[i]
    d1, d2 = _slopes(i, lam)
    bl = ((1.0 - lam) * b[i] + lam * b[i + 1])[:, None]
    return (d1 * (b[i + 1] - b[i]) / (2.0 * ds) + d2 * bl) / amax  # signed, (L, J)


def _vel_ratio2(i: int, lam: np.ndarray, b: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    d1, _ = _slopes(i, lam)
    bl = ((1.0 - lam) * b[i] + lam * b[i + 1])[:, None]
    return (d1 / vmax) ** 2 * bl  # squared velocity ratios, (L, J)


def _poly_max(fun, degree: int) -> tuple[float, float]:
    """Largest |fun| over [0, 1] of a polynomial of ``degree`` in λ, and where."""
    x = np.linspace(0.0, 1.0, degree + 3)
    p = np.polyfit(x, fun(x), degree)
    crit = np.roots(np.polyder(p))
    crit = crit[np.isreal(crit)].real
    cand = np.concatenate(([0.0, 1.0], crit[(crit > 0.0) & (crit < 1.0)]))
    vals = np.abs(np.polyval(p, cand))
    k = int(np.argmax(vals))
    return float(vals[k]), float(cand[k])


def _oracle(b, vmax, amax):
    n = S.size - 1
    a = (b[1:] - b[:-1]) / (2.0 * np.diff(S))
    acc = max(
        _poly_max(lambda x, i=i, j=j: _acc_ratio(i, x, b, amax)[:, j], 2)[0]
        for i in range(n)
        for j in range(2)
    )
    vel = [
        max(
            (_poly_max(lambda x, i=i, j=j: _vel_ratio2(i, x, b, vmax)[:, j], 5) for j in range(2)),
            key=lambda r: r[0],
        )
        for i in range(n)
    ]
    return a, acc, vel


CASES = [
    (np.array([0.05, 0.8, 1.5, 0.6, 0.1]), np.array([1.5, 0.5]), np.array([2.0, 5.0])),
    (np.array([0.3, 2.0, 0.2, 1.0, 0.45]), np.array([0.7, 2.0]), np.array([6.0, 1.0])),
    (np.array([1.0, 1.0, 1.0, 1.0, 1.0]), np.array([3.0, 3.0]), np.array([0.5, 0.5])),
    # slow and acceleration-bound: every |q̈| well below 1 rad/s², the factor below 1
    (np.array([0.02, 0.05, 0.03, 0.04, 0.01]), np.array([50.0, 50.0]), np.array([0.1, 0.2])),
]


@pytest.mark.parametrize(("b", "vmax", "amax"), CASES)
def test_the_factor_is_the_exact_worst_of_velocity_and_root_acceleration(b, vmax, amax) -> None:
    a, acc, vel = _oracle(b, vmax, amax)
    c, _j, _lam, _vlam = worst_factor(two_segment_grid(), b, a, vmax, amax)
    vel_max = max(v for v, _ in vel)
    assert c == pytest.approx(max(np.sqrt(vel_max), np.sqrt(acc)), rel=1e-9)


@pytest.mark.parametrize(("b", "vmax", "amax"), CASES)
def test_the_velocity_peaks_where_the_squared_ratio_is_largest(b, vmax, amax) -> None:
    a, _acc, vel = _oracle(b, vmax, amax)
    _c, _j, _lam, vel_lam = worst_factor(two_segment_grid(), b, a, vmax, amax)
    assert vel_lam.shape == (S.size - 1,)
    for i, (peak, where) in enumerate(vel):
        # the reported fraction attains the interval's peak (up to the sub-grid's guard)
        got = float(np.max(_vel_ratio2(i, np.array([vel_lam[i]]), b, vmax)))
        assert got == pytest.approx(peak, rel=1e-9), (i, where, vel_lam[i])


@pytest.mark.parametrize(("b", "vmax", "amax"), CASES)
def test_the_worst_acceleration_joint_and_fraction_are_its_interior_peak(b, vmax, amax) -> None:
    # per interval: among the joints whose acceleration has its vertex inside (0, 1), the
    # one with the largest |q̈| / a_max there, at that vertex; none inside: joint 0 at 0.5
    a, _acc, _vel = _oracle(b, vmax, amax)
    _c, worst_j, worst_lam, _vlam = worst_factor(two_segment_grid(), b, a, vmax, amax)
    x = np.linspace(0.0, 1.0, 5)
    for i in range(S.size - 1):
        best, best_j, best_lam = 0.0, 0, 0.5
        for j in range(2):
            p = np.polyfit(x, _acc_ratio(i, x, b, amax)[:, j], 2)
            if abs(p[0]) < 1e-12:
                continue
            vertex = -p[1] / (2.0 * p[0])
            assert min(abs(vertex), abs(vertex - 1.0)) > 1e-6  # the cases avoid the edges
            if 0.0 < vertex < 1.0 and abs(np.polyval(p, vertex)) > best:
                best, best_j, best_lam = abs(np.polyval(p, vertex)), j, vertex
        assert int(worst_j[i]) == best_j, i
        assert worst_lam[i] == pytest.approx(best_lam, rel=1e-9, abs=1e-12), i


def test_a_profile_from_b_is_slowed_by_c_and_timed_by_constant_acceleration() -> None:
    s = np.array([0.0, 1.0, 3.0])
    segment = np.array([0, 0], dtype=np.intp)
    b = np.array([0.0, 4.0, 1.0])
    profile, c = profile_from_b(s, segment, b, np.diff(s), 2.0)
    assert c == 2.0
    # b / c² = 0, 1, 0.25: speeds 0, 1, 0.5; s̈ = Δb / (2 Δs) / c² = 0.5, -0.1875
    np.testing.assert_allclose(profile.sd, [0.0, 1.0, 0.5])
    np.testing.assert_allclose(profile.sdd, [0.5, -0.1875])
    np.testing.assert_allclose(profile.h, [2.0, 2.0 * 2.0 / 1.5])
    np.testing.assert_array_equal(profile.s, s)
    np.testing.assert_array_equal(profile.segment, segment)
    assert profile.jerk_profile is False
    assert profile.duration == pytest.approx(2.0 + 4.0 / 1.5)


def test_two_stops_in_a_row_are_a_stalled_profile_naming_the_grid_points() -> None:
    s = np.array([0.0, 0.5, 2.0, 3.0])
    b = np.array([1.0, 0.0, 0.0, 1.0])
    with pytest.raises(Infeasible) as info:
        profile_from_b(s, np.zeros(3, dtype=np.intp), b, np.diff(s), 1.0)
    assert info.value.status == "stalled"
    assert info.value.binding == ("path speed at s=0.5",)
    assert "(s = 0.5 and 2)" in str(info.value)
    assert "at least two intervals per segment" in str(info.value)


# One interval [0, 1] of one segment, three joints: q0 = s (no acceleration bulge: its
# quadratic is 0/0), q1 = s + s³ (vertex of q̈(λ) by hand below), q2 = s² (q̈ linear in λ:
# a division by zero for the vertex).
EDGE_COEF = np.array([[[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]])


def _edge_grid() -> PathGrid:
    return PathGrid.of(
        np.array([0.0, 1.0]), EDGE_COEF, np.array([0.0, 1.0]), np.zeros(1, dtype=np.intp)
    )


@pytest.mark.parametrize(
    ("b", "why"),
    [
        # q1: q̈ = (b1 - b0)/2 (1 + 3λ²) + 6λ (b0 + (b1 - b0) λ); with b = (2.5, 1.5):
        # -0.5 + 15 λ - 7.5 λ², vertex at λ = 1 exactly (an end, not inside)
        (np.array([2.5, 1.5]), "vertex exactly at 1"),
        # with b = (0, 1): 0.5 + 7.5 λ², vertex at λ = 0 exactly (an end, not inside)
        (np.array([0.0, 1.0]), "vertex exactly at 0"),
    ],
)
def test_a_vertex_at_an_end_of_the_interval_is_not_an_interior_peak(b, why) -> None:
    amax = np.ones(3)
    a = (b[1:] - b[:-1]) / 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 0/0 (q0) and x/0 (q2) for the vertex, silenced
        c, worst_j, worst_lam, _vel_lam = worst_factor(_edge_grid(), b, a, np.full(3, 100.0), amax)
    # no joint has its vertex strictly inside: the defaults, joint 0 at 0.5
    assert (int(worst_j[0]), float(worst_lam[0])) == (0, 0.5), why
    # velocity far below its limit; |q̈| peaks at an end: q1's 7 at λ = 1 (first case; q2's
    # q̈ = 5 - 3 λ), q1's 8 at λ = 1 (second; q2's 3 λ)
    assert c == pytest.approx(np.sqrt(7.0 if b[0] else 8.0), rel=1e-12)


def test_a_slowing_interval_keeps_the_joint_that_holds_the_velocity_peak() -> None:
    # one interval [0, 1], b falls from 1 to 0.1; joint p: q = 2 s (q' = 2, its squared
    # ratio 4 b peaks at λ = 0: 4), joint k: q = 1.5 s² (q' = 3 λ, 9 λ² b(λ) peaks near
    # λ = 0.74 at about 1.64): the factor is sqrt(4) = 2, at λ = 0
    coef = np.array([[[0.0, 0.0], [2.0, 0.0], [0.0, 1.5], [0.0, 0.0]]])
    grid = PathGrid.of(np.array([0.0, 1.0]), coef, np.array([0.0, 1.0]), np.zeros(1, dtype=np.intp))
    b = np.array([1.0, 0.1])
    c, _j, _lam, vel_lam = worst_factor(grid, b, np.array([-0.45]), np.ones(2), np.full(2, 1e6))
    assert c == pytest.approx(2.0, rel=1e-12)
    assert vel_lam[0] == 0.0


def _one_interval(coef: list[list[float]]) -> PathGrid:
    return PathGrid.of(
        np.array([0.0, 1.0]), np.array([coef]), np.array([0.0, 1.0]), np.zeros(1, dtype=np.intp)
    )


def test_a_steep_joint_at_its_end_peak_is_the_factor() -> None:
    # q = 4 s, b from 1 to 0.5: the squared velocity ratio 16 b peaks at λ = 0 (16)
    grid = _one_interval([[0.0], [4.0], [0.0], [0.0]])
    c, _j, _lam, vel_lam = worst_factor(
        grid, np.array([1.0, 0.5]), np.array([-0.25]), np.ones(1), np.full(1, 1e6)
    )
    assert c == pytest.approx(4.0, rel=1e-12)
    assert vel_lam[0] == 0.0


def test_a_path_that_does_not_move_needs_no_slow_down() -> None:
    grid = _one_interval([[0.5, -1.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    c, worst_j, worst_lam, vel_lam = worst_factor(
        grid, np.array([1.0, 2.0]), np.array([0.5]), np.ones(2), np.ones(2)
    )
    assert c == 0.0
    assert (worst_j.tolist(), worst_lam.tolist(), vel_lam.shape) == ([0], [0.5], (1,))
