"""The cubic Hermite segment in the power basis: the one place its maths is written.

Segment ``k`` (from ``t_k`` to ``t_{k+1}``, ``T = t_{k+1} - t_k``, ``u = (t - t_k) / T``) is

    p(u) = (2u³ − 3u² + 1) p_k + (u³ − 2u² + u) T v_k + (−2u³ + 3u²) p_{k+1} + (u³ − u²) T v_{k+1}

stored in the power basis of local time ``tau = t - t_k`` (seconds),
``p(tau) = c0 + c1 tau + c2 tau² + c3 tau³``.

Rules
-----
- :func:`segment_coefficients` is the only code that turns end states into coefficients;
  every trajectory type (:class:`trajectory.CubicHermite`, its precomputed tables, the
  on-demand :class:`trajectory.hermite_compact.CompactHermite`) and the recording fit use it.
- :func:`checked_knots` and :func:`checked_coefficients` are the one statement of the
  knot rules (non-decreasing times, a repeated time repeats its waypoint, no overflow).
- No state, no I/O; functions take arrays and return new ones.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory._validate import float_array, knots_and_positions, nondecreasing_times, readonly
from trajectory.errors import InvalidInput

__all__ = [
    "check_order",
    "checked_coefficients",
    "checked_knots",
    "derivative_table",
    "evaluate_coefficients",
    "hermite_coefficients",
    "sampler_tables",
    "segment_coefficients",
]

FloatArray = NDArray[np.float64]

# Derivative multipliers: row r of order n multiplies c_{n+r} by (n+r)!/r!.
_DERIV_FACTORS = (
    (1.0, 1.0, 1.0, 1.0),
    (1.0, 2.0, 3.0),
    (2.0, 6.0),
    (6.0,),
)


def hermite_coefficients(
    times: FloatArray, positions: FloatArray, velocities: FloatArray
) -> FloatArray:
    """Power-basis coefficients of the cubic Hermite segments (no validation).

    Parameters
    ----------
    times : ndarray, shape (K,)
        Non-decreasing knot times, s.
    positions, velocities : ndarray, shape (K, J)
        Knot positions (rad) and velocities (rad/s).

    Returns
    -------
    ndarray, shape (K-1, 4, J)
        ``c[k, n]`` multiplies ``tau**n`` with ``tau = t - times[k]``. Zero-length segments get
        ``c2 = c3 = 0``.

    Examples
    --------
    >>> import numpy as np
    >>> c = hermite_coefficients(np.array([0.0, 2.0]), np.array([[0.0], [1.0]]),
    ...                          np.zeros((2, 1)))
    >>> c[0, :, 0]
    array([ 0.  ,  0.  ,  0.75, -0.25])
    """
    h = np.diff(times)[:, None]
    return segment_coefficients(h, positions[:-1], velocities[:-1], positions[1:], velocities[1:])


def segment_coefficients(
    h: FloatArray, p0: FloatArray, v0: FloatArray, p1: FloatArray, v1: FloatArray
) -> FloatArray:
    """Power-basis coefficients of cubic Hermite segments from their end states: the one
    place the Hermite basis is written (no validation).

    Parameters
    ----------
    h : ndarray, shape (..., 1)
        Segment durations, s (>= 0).
    p0, v0, p1, v1 : ndarray, shape (..., J)
        Position (rad) and velocity (rad/s) at each segment's start and end; broadcast
        against each other and ``h``.

    Returns
    -------
    ndarray, shape (..., 4, J)
        ``c[..., n, :]`` multiplies ``tau**n``, ``tau`` = time since the segment's start, s.
        A zero-length segment gets ``c2 = c3 = 0``.

    Examples
    --------
    >>> import numpy as np
    >>> segment_coefficients(np.array([[2.0]]), np.zeros((1, 1)), np.zeros((1, 1)),
    ...                      np.ones((1, 1)), np.zeros((1, 1)))[0, :, 0]
    array([ 0.  ,  0.  ,  0.75, -0.25])
    """
    shape = np.broadcast_shapes(h.shape, p0.shape, v0.shape, p1.shape, v1.shape)
    out = np.empty((*shape[:-1], 4, shape[-1]))
    out[..., 0, :] = p0
    out[..., 1, :] = v0
    positive = h > 0
    every = bool(positive.all())
    safe_h = h if every else np.where(positive, h, 1.0)
    slope = (p1 - p0) / safe_h
    c2 = (3.0 * slope - 2.0 * v0 - v1) / safe_h
    c3 = (v0 + v1 - 2.0 * slope) / (safe_h * safe_h)
    out[..., 2, :] = c2 if every else np.where(positive, c2, 0.0)
    out[..., 3, :] = c3 if every else np.where(positive, c3, 0.0)
    return out


def checked_knots(
    times: ArrayLike, positions: ArrayLike, velocities: ArrayLike, *, copy: bool = True
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``times (K,)``, ``positions``, ``velocities (K, J)`` as float arrays, checked against the
    module's rules on times (non-decreasing; a repeated time repeats its waypoint).

    With ``copy=False`` float64 input is not copied. Raises :class:`InvalidInput`.
    """
    t, p = knots_and_positions(times, positions, copy=copy)
    v = float_array(velocities, "velocities", shape=(p.shape[0], p.shape[1]), copy=copy)
    nondecreasing_times(t, "times")
    for k in np.flatnonzero(np.diff(t) == 0).tolist():
        if not (np.array_equal(p[k], p[k + 1]) and np.array_equal(v[k], v[k + 1])):
            raise InvalidInput(
                f"times[{k}] == times[{k + 1}] = {float(t[k])} makes a zero-length segment, "
                f"which needs a repeated waypoint: positions[{k}] == positions[{k + 1}] and "
                f"velocities[{k}] == velocities[{k + 1}]"
            )
    return t, p, v


def checked_coefficients(
    t: FloatArray, p: FloatArray, v: FloatArray, *, first: int = 0
) -> FloatArray:
    """:func:`hermite_coefficients` of checked knots, raising :class:`InvalidInput` where a
    segment's coefficients or derivatives overflow (segments named from index ``first``)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        coef = hermite_coefficients(t, p, v)
    if not np.isfinite(coef).all():
        k = int(np.flatnonzero(~np.isfinite(coef).all(axis=(1, 2)))[0])
        raise InvalidInput(
            f"segment {first + k} (times[{first + k}] = {float(t[k])} to times[{first + k + 1}]"
            f" = {float(t[k + 1])}) is too short for its change of position and velocity: its "
            "coefficients overflow; spread the times or merge the waypoints"
        )
    _require_finite_derivatives(t, coef, first)
    return coef


def evaluate_coefficients(
    coef: FloatArray, tau: FloatArray, order: int, out: FloatArray | None = None
) -> FloatArray:
    """The ``order``-th derivative of power-basis segments at local times (Horner's rule).

    Parameters
    ----------
    coef : ndarray, shape (M, 4, J)
        Each query's segment coefficients (:func:`segment_coefficients`).
    tau : ndarray, shape (M,)
        Time since each query's segment start, s.
    order : int
        0 to 3.
    out : ndarray, shape (M, J), optional
        Where to write the result.
    """
    rows = derivative_table(coef, order)  # (M, 4 - order, J)
    x = tau[:, None]
    if out is None:
        out = np.empty(rows.shape[::2])
    np.copyto(out, rows[:, -1])
    for r in range(rows.shape[1] - 2, -1, -1):
        out *= x
        out += rows[:, r]
    return out


def _require_finite_derivatives(times: FloatArray, coef: FloatArray, first: int = 0) -> None:
    """Raise InvalidInput if a segment's position or a derivative can overflow inside it.

    Bounds ``|d^n p / dt^n|`` on ``[0, T]`` by the sum of the absolute terms (conservative:
    finite for anything but absurd values, e.g. a velocity of 1e308 rad/s).
    """
    h = np.diff(times)[:, None]
    a = np.abs(coef)
    with np.errstate(over="ignore", invalid="ignore"):
        bounds = (
            a[:, 0] + h * (a[:, 1] + h * (a[:, 2] + h * a[:, 3])),
            a[:, 1] + h * (2.0 * a[:, 2] + 3.0 * h * a[:, 3]),
            2.0 * a[:, 2] + 6.0 * h * a[:, 3],
            6.0 * a[:, 3],
        )
    for name, bound in zip(("position", "velocity", "acceleration", "jerk"), bounds, strict=True):
        bad = ~np.isfinite(bound).all(axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            g = first + k
            raise InvalidInput(
                f"segment {g} (times[{g}] = {float(times[k])} to times[{g + 1}] = "
                f"{float(times[k + 1])}): its {name} overflows floating point; the times, "
                "positions or velocities are far too large (check their units)"
            )


def derivative_table(coefficients: FloatArray, order: int) -> FloatArray:
    """Coefficients ``(S, 4 - order, J)`` of the ``order``-th derivative in the power basis."""
    factors = np.asarray(_DERIV_FACTORS[order])[None, :, None]
    return np.ascontiguousarray(coefficients[:, order:, :] * factors)


def check_order(order: int) -> int:
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
        raise InvalidInput(f"order must be a non-negative integer, got {order!r}")
    return int(order)


def sampler_tables(coef: FloatArray) -> FloatArray:
    """Per segment a ``(4, 3J)`` matrix M with ``[1, tau, tau², tau³] @ M = [p, v, a]``."""
    n_s, _, n_j = coef.shape
    tables = np.zeros((n_s, 4, 3 * n_j))
    tables[:, :, :n_j] = coef
    tables[:, :3, n_j : 2 * n_j] = derivative_table(coef, 1)
    tables[:, :2, 2 * n_j :] = derivative_table(coef, 2)
    return readonly(tables)
