"""Banded linear algebra the knot-time solvers share: no allocation beyond the answer.

Rules: a system that is not positive definite gives None (the caller shifts its Hessian),
never an exception.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["tridiagonal_pd"]


def tridiagonal_pd(diag: FloatArray, off: FloatArray, rhs: FloatArray) -> FloatArray | None:
    """Solve the symmetric tridiagonal system, or None if a pivot is not positive.

    Parameters
    ----------
    diag : ndarray, shape (n,)
        The diagonal.
    off : ndarray, shape (n - 1,)
        The off-diagonal (the same above and below).
    rhs : ndarray, shape (n,)
        The right-hand side.

    Examples
    --------
    >>> import numpy as np
    >>> tridiagonal_pd(np.array([2.0, 2.0]), np.array([1.0]), np.array([3.0, 3.0])).tolist()
    [1.0, 1.0]
    >>> tridiagonal_pd(np.array([1.0, 1.0]), np.array([2.0]), np.array([1.0, 1.0])) is None
    True
    """
    d = diag.tolist()
    e = off.tolist()
    y = rhs.tolist()
    n = len(d)
    if d[0] <= 0:
        return None
    for i in range(1, n):
        m = e[i - 1] / d[i - 1]
        d[i] -= m * e[i - 1]
        y[i] -= m * y[i - 1]
        if d[i] <= 0:
            return None
    x = [0.0] * n
    x[-1] = y[-1] / d[-1]
    for i in range(n - 2, -1, -1):
        x[i] = (y[i] - e[i] * x[i + 1]) / d[i]
    return np.asarray(x)
