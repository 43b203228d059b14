"""The tridiagonal solver of the knot-time barrier against numpy's dense solve."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from trajectory.retime.banded import tridiagonal_pd


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 12), seed=st.integers(0, 2**32 - 1))
def test_solves_a_positive_definite_system_as_numpy_does(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    off = rng.uniform(-1.0, 1.0, n - 1)
    diag = rng.uniform(0.1, 3.0, n) + np.r_[0.0, np.abs(off)] + np.r_[np.abs(off), 0.0]
    rhs = rng.normal(size=n)
    dense = np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)
    x = tridiagonal_pd(diag, off, rhs)
    assert x is not None
    np.testing.assert_allclose(x, np.linalg.solve(dense, rhs), rtol=1e-10, atol=1e-12)


@given(seed=st.integers(0, 2**32 - 1), at=st.integers(0, 4))
def test_an_indefinite_system_gives_none(seed: int, at: int) -> None:
    rng = np.random.default_rng(seed)
    diag, off = rng.uniform(1.0, 2.0, 5), rng.uniform(-0.1, 0.1, 4)
    diag[at] = -1.0  # a negative diagonal entry: not positive definite
    assert np.linalg.eigvalsh(np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)).min() < 0
    assert tridiagonal_pd(diag, off, np.ones(5)) is None
