"""Two edges of the Hermite evaluation found by the complete mutation run of ``hermite``
(``tools/mutation.py hermite``): ``evaluate_coefficients`` without a caller's buffer, and a
compact motion's time-argument message (its zero-length segment case is in
test_hermite_compact_mutants.py).

Oracles: the closed form of ``q(τ) = 3 τ² − 2 τ³`` (``q̇ = 6 τ − 6 τ²``, ``q̈ = 6 − 12 τ``,
jerk ``−12``) and :class:`~trajectory.hermite.CubicHermite`, whose evaluation is separate code.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajectory.errors import InvalidInput
from trajectory.hermite import CubicHermite
from trajectory.hermite_basis import evaluate_coefficients
from trajectory.hermite_compact import CompactHermite


@pytest.mark.parametrize(
    ("order", "want"),
    [
        (0, lambda x: 3 * x**2 - 2 * x**3),
        (1, lambda x: 6 * x - 6 * x**2),
        (2, lambda x: 6 - 12 * x),
        (3, lambda x: -12 + 0 * x),
    ],
)
def test_evaluate_coefficients_allocates_its_own_output(order, want) -> None:
    # three queries, two joints: q and -2 q (power-basis coefficients c0..c3 per joint)
    one = np.array([[0.0, 0.0], [0.0, 0.0], [3.0, -6.0], [-2.0, 4.0]])
    coef = np.stack([one, one, one])  # (3, 4, 2)
    tau = np.array([0.0, 0.25, 1.0])
    out = evaluate_coefficients(coef, tau, order)
    assert out.shape == (3, 2)
    np.testing.assert_allclose(out[:, 0], want(tau), atol=1e-12)
    np.testing.assert_allclose(out[:, 1], -2.0 * want(tau), atol=1e-12)


def test_a_compact_motion_names_its_time_argument_like_the_full_form() -> None:
    # the message of a bad time is CubicHermite's (separate evaluation code), naming t
    t, p, v = [0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]]
    compact, full = CompactHermite(t, p, v), CubicHermite(t, p, v)
    for bad in ([np.nan], [[np.inf]], "x"):
        with pytest.raises(InvalidInput) as want:
            full.evaluate(bad)
        with pytest.raises(InvalidInput) as got:
            compact.evaluate(bad)
        assert str(got.value) == str(want.value)
        assert str(got.value).startswith("t must be")


def test_long_segments_are_found_by_the_bucket_lookup() -> None:
    # ten 10 s segments (lookup buckets 2.5 s wide), 300 unsorted times: against scipy
    from scipy.interpolate import CubicHermiteSpline

    t = np.arange(11) * 10.0
    rng = np.random.default_rng(3)
    p = rng.uniform(-1.0, 1.0, (11, 2))
    v = rng.uniform(-0.1, 0.1, (11, 2))
    traj = CubicHermite(t, p, v)
    s = rng.uniform(0.0, 100.0, 300)
    want = CubicHermiteSpline(t, p, v)(s)
    np.testing.assert_allclose(traj.position(s), want, atol=1e-12)
