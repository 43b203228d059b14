"""Knot velocities (tangents) for cubic Hermite trajectories through waypoints.

Methods
-------
``"monotone"``
    Fritsch–Carlson with the Fritsch–Butland weighted harmonic mean (as in PCHIP): at an
    interior knot the velocity is 0 where the neighbouring slopes differ in sign (or one is
    zero), otherwise ``3 (h0 + h1) / ((2 h1 + h0) / d0 + (h1 + 2 h0) / d1)``. It never exceeds
    3 × either neighbouring slope, so every interior segment is monotone and stays within
    ``[min, max]`` of its two waypoints. The boundary velocities are honoured as given: the
    first (last) segment keeps the hull property when ``start_velocity / d0`` (``end_velocity
    / d_last``) lies in ``[0, 3]``, which includes the default 0; a boundary velocity pointing
    away from the next waypoint necessarily overshoots.
``"catmull-rom"``
    Finite differences ``(1 - tension) (p[k+1] - p[k-1]) / (t[k+1] - t[k-1])`` at interior
    knots (non-uniform times handled). ``tension`` in ``[0, 1]``: 0 is Catmull–Rom, 1 gives
    zero velocities.
``"c2"``
    The velocities that make acceleration continuous at every interior knot (clamped cubic
    spline with the given end velocities), from the tridiagonal system
    ``v[k-1]/h[k-1] + 2 v[k] (1/h[k-1] + 1/h[k]) + v[k+1]/h[k] = 3 (d[k-1]/h[k-1] + d[k]/h[k])``
    (``d`` the segment slopes), solved by the Thomas algorithm; the system is strictly
    diagonally dominant, so no pivoting is needed.
``"zero"``
    Zero at every interior knot (stop at every waypoint).

In every method ``velocities[0] = start_velocity`` and ``velocities[-1] = end_velocity``.

Zero-length segments: times must be non-decreasing; a repeated time must repeat the waypoint
exactly. Repeated knots are merged, the tangents computed on the distinct knots and copied to
the repeats, so the result is always a valid :class:`~trajectory.CubicHermite`.

Examples
--------
>>> import numpy as np
>>> t = np.array([0.0, 1.0, 2.0, 3.0])
>>> p = np.array([[0.0], [1.0], [1.0], [0.0]])
>>> tangents(t, p, "monotone")[:, 0]
array([0., 0., 0., 0.])
>>> tangents(t, p, "catmull-rom")[:, 0]
array([ 0. ,  0.5, -0.5,  0. ])
>>> tangents(t, p, "c2")[:, 0]
array([ 0.,  1., -1.,  0.])
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory._validate import joint_vector, knots_and_positions, nondecreasing_times
from trajectory.errors import InvalidInput

__all__ = ["TANGENT_METHODS", "tangents"]

FloatArray = NDArray[np.float64]

TANGENT_METHODS = ("monotone", "catmull-rom", "c2", "zero")
"""The names accepted by :func:`tangents`."""


def tangents(
    times: ArrayLike,
    positions: ArrayLike,
    method: str,
    start_velocity: ArrayLike = 0.0,
    end_velocity: ArrayLike = 0.0,
    *,
    tension: float = 0.0,
) -> FloatArray:
    """Knot velocities for the waypoints ``positions`` at ``times``.

    Parameters
    ----------
    times : array_like, shape (K,)
        Knot times, s, non-decreasing (a repeated time needs a repeated waypoint). ``K >= 2``.
    positions : array_like, shape (K, J)
        Waypoints, rad.
    method : {"monotone", "catmull-rom", "c2", "zero"}
        See the module notes.
    start_velocity, end_velocity : float or array_like, shape (J,)
        Velocity at the first and last knot, rad/s.
    tension : float
        Catmull–Rom tension in ``[0, 1]`` (ignored by the other methods).

    Returns
    -------
    ndarray, shape (K, J)
        Knot velocities, rad/s.

    Raises
    ------
    InvalidInput
        Unknown method, bad shapes, NaN/inf, decreasing times, a repeated time without a
        repeated waypoint, tension outside ``[0, 1]``.

    Examples
    --------
    >>> tangents([0, 1, 3], [[0.0], [2.0], [3.0]], "monotone", end_velocity=0.5)[:, 0]
    array([0.        , 0.85714286, 0.5       ])
    """
    if not isinstance(method, str) or method not in TANGENT_METHODS:
        raise InvalidInput(f"method must be one of {list(TANGENT_METHODS)}, got {method!r}")
    t, p = knots_and_positions(times, positions)
    n_j = p.shape[1]
    v_start = joint_vector(start_velocity, "start_velocity", n_j)
    v_end = joint_vector(end_velocity, "end_velocity", n_j)
    if not (isinstance(tension, (int, float)) and 0.0 <= float(tension) <= 1.0):
        raise InvalidInput(f"tension must be a number in [0, 1], got {tension!r}")
    nondecreasing_times(t, "times")
    repeat = np.diff(t) == 0
    for k in np.flatnonzero(repeat).tolist():
        if not np.array_equal(p[k], p[k + 1]):
            raise InvalidInput(
                f"times[{k}] == times[{k + 1}] = {float(t[k])} makes a zero-length segment, which "
                f"needs a repeated waypoint: positions[{k}] == positions[{k + 1}]"
            )
    # Merge repeated knots: group g holds knots with equal time.
    group = np.concatenate(([0], np.cumsum(~repeat)))
    first = np.flatnonzero(np.concatenate(([True], ~repeat)))
    tu, pu = t[first], p[first]
    if tu.shape[0] == 1:
        if not np.array_equal(v_start, v_end):
            raise InvalidInput(
                "all times are equal, so start_velocity and end_velocity apply to the same "
                "instant and must be equal"
            )
        return np.repeat(v_start[None, :], t.shape[0], axis=0)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        vu = _tangents_distinct(tu, pu, method, v_start, v_end, float(tension))
    if not np.isfinite(vu).all():
        k = int(np.flatnonzero(~np.isfinite(vu).all(axis=1))[0])
        raise InvalidInput(
            f"the {method} tangent at distinct knot {k} overflows: the times around it are too "
            "close together for the change of position; spread the times"
        )
    return vu[group]


def _tangents_distinct(
    t: FloatArray,
    p: FloatArray,
    method: str,
    v_start: FloatArray,
    v_end: FloatArray,
    tension: float,
) -> FloatArray:
    """Tangents for strictly increasing ``t`` (no validation)."""
    h = np.diff(t)[:, None]  # (S, 1)
    d = np.diff(p, axis=0) / h  # (S, J) slopes
    v = np.zeros_like(p)
    if p.shape[0] > 2:
        if method == "monotone":
            v[1:-1] = _monotone_interior(h, d)
        elif method == "catmull-rom":
            v[1:-1] = (1.0 - tension) * (p[2:] - p[:-2]) / (t[2:] - t[:-2])[:, None]
        elif method == "c2":
            v[1:-1] = _c2_interior(h, d, v_start, v_end)
    v[0] = v_start
    v[-1] = v_end
    return v


def _monotone_interior(h: FloatArray, d: FloatArray) -> FloatArray:
    h0, h1 = h[:-1], h[1:]
    d0, d1 = d[:-1], d[1:]
    w0 = 2.0 * h1 + h0
    w1 = h1 + 2.0 * h0
    same = (d0 * d1) > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        harmonic = (w0 + w1) / (w0 / d0 + w1 / d1)
    return np.where(same, harmonic, 0.0)


def _c2_interior(
    h: FloatArray, d: FloatArray, v_start: FloatArray, v_end: FloatArray
) -> FloatArray:
    """Solve the clamped C2 tridiagonal system for the interior velocities (Thomas)."""
    inv = 1.0 / h[:, 0]  # (S,)
    n = inv.shape[0] - 1  # interior unknowns
    lower = inv[:-1]  # coefficient of v[k-1] in row k (k = 1..n)
    upper = inv[1:]  # coefficient of v[k+1]
    diag = 2.0 * (inv[:-1] + inv[1:])
    rhs = 3.0 * (d[:-1] * inv[:-1, None] + d[1:] * inv[1:, None])  # (n, J)
    rhs[0] -= lower[0] * v_start
    rhs[-1] -= upper[-1] * v_end
    # Forward sweep.
    c_prime = np.empty(n)
    d_prime = np.empty_like(rhs)
    c_prime[0] = upper[0] / diag[0]
    d_prime[0] = rhs[0] / diag[0]
    for k in range(1, n):
        denom = diag[k] - lower[k] * c_prime[k - 1]
        c_prime[k] = upper[k] / denom
        d_prime[k] = (rhs[k] - lower[k] * d_prime[k - 1]) / denom
    # Back substitution.
    x = np.empty_like(rhs)
    x[-1] = d_prime[-1]
    for k in range(n - 2, -1, -1):
        x[k] = d_prime[k] - c_prime[k] * x[k + 1]
    return x
