"""plan(): waypoints + joint limits → a cubic Hermite trajectory that passes :func:`check`.

Without times
-------------
1. Initial guess, per segment the largest over joints of
   ``max(D / v_max, sqrt(D / a_max), cbrt(D / j_max))`` for its displacement ``D``.
   ``D / v_max`` is a true lower bound (the mean speed cannot exceed the limit); the others are
   optimistic. The next steps only ever stretch, so an optimistic guess keeps the result short.
2. Repeat: tangents for the current times, :func:`~trajectory.limits.segment_extrema`, and
   stretch only the violating segments by their needed factor
   ``max(r_v, sqrt(r_a), cbrt(r_j))`` (a global time scaling by ``s`` divides velocity by
   ``s``, acceleration by ``s²`` and jerk by ``s³``), at least by ``1 + 1e-9``.
3. Termination is guaranteed, not hoped for. Step 2 runs at most ``_LOCAL_ITERATIONS``
   times (a ratio is accepted up to ``1 + 1e-12``, far inside :func:`check`'s ``1e-9``, so
   that a boundary speed exactly at its limit passes). If that did not make every ratio
   acceptable, all segments are scaled by the largest needed
   factor. For every tangent method the knot velocities are homogeneous of degree −1 in a
   global time scaling when the boundary velocities are zero (slopes scale 1/s, and each
   method is linear or degree-1 homogeneous in the slopes), so one global scaling by ``s``
   scales every velocity ratio by exactly 1/s, acceleration 1/s², jerk 1/s³, and the path is
   unchanged: the result passes (a few repeats absorb floating-point rounding). With non-zero
   boundary velocities (which do not scale) the global step is repeated, at least ×1.5 each
   time: the acceleration ratios fall like 1/s, jerk 1/s², and velocity tends to a profile
   bounded by the boundary speeds; if that still fails after ``_GLOBAL_ITERATIONS``
   :class:`~trajectory.errors.Infeasible` is raised (e.g. a boundary speed at its limit).

Position limits
---------------
Waypoints outside the position limits are :class:`~trajectory.errors.InvalidInput`.
``"monotone"`` (and ``"zero"``) segments stay within the hull of their waypoints, hence within
the limits; ``"catmull-rom"`` and ``"c2"`` may overshoot. Time scaling does not change the
path of a global scaling, so instead the knots of every segment that leaves the position
limits switch to monotone (Fritsch–Carlson) tangents — the segment then stays in its hull —
and the planning repeats; the set of switched knots only grows, so this ends after at most
``K`` rounds. (The switched knots lose the C2 property.) A boundary velocity that drives the
first or last segment out of the position range cannot be fixed by stretching time and raises
:class:`~trajectory.errors.Infeasible` (see below).

Jerk
----
A jerk limit bounds the constant jerk inside each segment. With the C1 methods
(``"monotone"``, ``"catmull-rom"``, ``"zero"``) the acceleration may still jump at a knot; use
``tangents="c2"`` when a continuous acceleration matters (knots switched to monotone by the
position fallback below lose that property).

Boundary velocities
-------------------
Non-zero ``start_velocity``/``end_velocity`` are honoured exactly and do not scale with time.
A joint that must arrive (or leave) at speed but has little distance to cover in a long segment
has to swing out first: a cubic cannot "wait then accelerate". If that swing leaves the
position limits, :class:`~trajectory.errors.Infeasible` (``status="position_limit"``) is
raised; add a waypoint, lower the boundary speed, or give times.

Repeated waypoints
------------------
Without times, a waypoint repeated consecutively gets a zero-length segment (it is merged:
the motion does not stop there; trajectory files write it as one point). With ``dwell=S``
each repetition is instead a stop of ``S`` seconds: the waypoints between repetitions are
planned as separate moves from rest to rest (boundary velocities only at the very start and
end), joined by stationary segments of length ``S``. Every piece passes :func:`check`, and
so does the whole (velocity is 0 on both sides of each joint, acceleration may jump there
as at any C1 knot, and a stationary segment has zero jerk).

With times
----------
The times are kept as given; the trajectory is built with the chosen tangents (or the given
velocities) and checked; ``strict=True`` raises :class:`~trajectory.errors.LimitViolation` for
the worst violation.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory._validate import float_array, joint_names_or_default, joint_vector
from trajectory.errors import Infeasible, InvalidInput, LimitViolation, OutsideLimits
from trajectory.hermite import CubicHermite
from trajectory.limits import JointLimits, check, first_outside, segment_extrema
from trajectory.tangents import TANGENT_METHODS
from trajectory.tangents import tangents as compute_tangents

__all__ = ["plan"]

FloatArray = NDArray[np.float64]

_LOCAL_ITERATIONS = 200
_GLOBAL_ITERATIONS = 60
_MIN_STRETCH = 1.0 + 1e-9
# A planned ratio is accepted up to this (far inside check()'s tolerance of 1e-9): a ratio of
# exactly 1 must pass, since a boundary speed may sit exactly at its limit.
_ACCEPT = 1.0 + 1e-12
#: Least share of the move's time a segment that moves starts with (many ulps of any time).
_MIN_SHARE = 1e-9


def plan(
    positions: ArrayLike,
    limits: JointLimits,
    *,
    times: ArrayLike | None = None,
    velocities: ArrayLike | None = None,
    tangents: str = "monotone",
    start_velocity: ArrayLike = 0.0,
    end_velocity: ArrayLike = 0.0,
    strict: bool = False,
    joint_names: Sequence[str] | None = None,
    dwell: float | None = None,
) -> CubicHermite:
    """Cubic Hermite trajectory through ``positions`` within ``limits``.

    Parameters
    ----------
    positions : array_like, shape (K, J)
        Waypoints, rad, within the position limits. ``K >= 2``.
    limits : JointLimits
        Joint limits (``J`` joints).
    times : array_like, shape (K,), optional
        Knot times, s. Without them, ``plan`` chooses segment durations so that
        :func:`~trajectory.check` passes, starting at t = 0 (see the module notes).
    velocities : array_like, shape (K, J), optional
        Knot velocities, rad/s, used as given instead of ``tangents``. Only with ``times``
        (without times, velocities that do not scale with time cannot be planned reliably).
    tangents : {"monotone", "catmull-rom", "c2", "zero"}
        Tangent method (see :func:`trajectory.tangents`).
    start_velocity, end_velocity : float or array_like, shape (J,)
        Boundary velocities, rad/s, within the velocity limits.
    strict : bool
        With ``times``: raise :class:`~trajectory.errors.LimitViolation` if the result violates
        a limit. (Without times the result always passes.)
    joint_names : sequence of str, optional
        Names for the trajectory; default the limits' names, else ``("j0", ...)``.
    dwell : float, optional
        Without ``times``: stop this long (s, > 0) at each consecutively repeated waypoint
        instead of merging it (see the module notes).

    Returns
    -------
    CubicHermite
        Starts at t = 0; passes ``check(traj, limits)`` when the times were chosen here.

    Raises
    ------
    InvalidInput
        Bad shapes or values, waypoints or boundary velocities outside the limits, unknown
        tangent method, names that disagree with the limits.
    LimitViolation
        ``strict=True`` with given times and a violated limit.
    Infeasible
        Non-zero boundary velocities that no segment duration can accommodate.

    Examples
    --------
    >>> from trajectory.limits import JointLimits, check
    >>> limits = JointLimits([[-2, 2]], velocity=1.0, acceleration=2.0)
    >>> traj = plan([[0.0], [1.0]], limits)
    >>> round(traj.duration, 4), check(traj, limits).ok
    (1.7321, True)
    >>> plan([[0.0], [1.0]], limits, times=[0, 0.5], strict=True)
    Traceback (most recent call last):
    ...
    trajectory.errors.LimitViolation: j0 acceleration ... exceeds its limit ...
    """
    if not isinstance(limits, JointLimits):
        raise InvalidInput(f"limits must be a JointLimits, got {type(limits).__name__}")
    if not isinstance(tangents, str) or tangents not in TANGENT_METHODS:
        raise InvalidInput(f"tangents must be one of {list(TANGENT_METHODS)}, got {tangents!r}")
    p = float_array(positions, "positions", ndim=2)
    if p.shape[0] < 2:
        raise InvalidInput(f"positions must have at least 2 waypoints, got {p.shape[0]}")
    n_j = p.shape[1]
    if n_j != limits.n_joints:
        raise InvalidInput(
            f"positions has {n_j} joint columns but limits has {limits.n_joints} joints"
        )
    names = _names(joint_names, limits, n_j)
    _within_position_limits(p, limits, names)
    v_start = joint_vector(start_velocity, "start_velocity", n_j)
    v_end = joint_vector(end_velocity, "end_velocity", n_j)
    for label, vel in (("start_velocity", v_start), ("end_velocity", v_end)):
        bad = np.flatnonzero(np.abs(vel) > limits.velocity)
        if bad.size:
            j = int(bad[0])
            raise InvalidInput(
                f"{label}[{j}] (joint {names[j]!r}) = {float(vel[j])} exceeds its velocity limit "
                f"{float(limits.velocity[j])} rad/s"
            )

    if times is not None:
        if dwell is not None:
            raise InvalidInput(
                "dwell applies only without times (with times, a waypoint repeated at a later "
                "time is already a stop)",
                argument="dwell",
            )
        t = float_array(times, "times", shape=(p.shape[0],))
        if velocities is not None:
            v = float_array(velocities, "velocities", shape=p.shape)
            _boundary_agrees(v, v_start, v_end, start_velocity, end_velocity)
        else:
            v = compute_tangents(t, p, tangents, v_start, v_end)
        traj = CubicHermite(t, p, v, joint_names=names)
        if strict:
            report = check(traj, limits)
            if not report.ok:
                w = report.violations[0]
                raise LimitViolation(
                    f"{w.joint} {w.quantity.value} {w.value:+.6g} {w.quantity.unit} at "
                    f"t={w.time:.6g} s exceeds its limit {w.limit:.6g} (ratio {w.ratio:.6g}); "
                    "give longer times, or plan without times",
                    joint=w.joint,
                    quantity=w.quantity.value,
                    time=w.time,
                    ratio=w.ratio,
                )
        return traj
    if velocities is not None:
        raise InvalidInput(
            "velocities can only be given together with times (plan chooses times only for "
            "tangents it computes)"
        )
    if dwell is not None:
        return _plan_dwells(p, _Problem(limits, tangents, v_start, v_end, names), dwell)
    return _plan_times(p, _Problem(limits, tangents, v_start, v_end, names))


@dataclass(frozen=True)
class _Problem:
    """What a timed plan of some waypoints must respect: limits, tangents, boundaries, names."""

    limits: JointLimits
    method: str
    v_start: FloatArray
    v_end: FloatArray
    names: tuple[str, ...]


def _dwell_time(dwell: object) -> float:
    if isinstance(dwell, bool) or not isinstance(dwell, (int, float)) or not dwell > 0:
        raise InvalidInput(f"dwell must be a positive number of seconds, got {dwell!r}")
    if not np.isfinite(dwell):
        raise InvalidInput(f"dwell must be finite, got {dwell!r}")
    return float(dwell)


def _plan_dwells(p: FloatArray, problem: _Problem, dwell: object) -> CubicHermite:
    """Moves between repeated waypoints, planned rest to rest, joined by stops of *dwell* s."""
    stop = _dwell_time(dwell)
    repeat = np.flatnonzero(np.all(np.diff(p, axis=0) == 0, axis=1))
    bounds = [0, *(int(k) + 1 for k in repeat), p.shape[0]]
    runs = [(a, b) for a, b in itertools.pairwise(bounds)]
    zero = np.zeros(p.shape[1])
    times: list[FloatArray] = []
    pos: list[FloatArray] = []
    vel: list[FloatArray] = []
    t0 = 0.0
    for i, (a, b) in enumerate(runs):
        first, last = i == 0, i == len(runs) - 1
        vs, ve = (problem.v_start if first else zero), (problem.v_end if last else zero)
        if b - a == 1:  # a single waypoint between two repetitions: only the stop
            if vs.any() or ve.any():
                raise InvalidInput(
                    "dwell: a boundary velocity needs a move before the first (after the last) "
                    "repeated waypoint; give start_velocity/end_velocity 0 or add a waypoint"
                )
            times.append(np.array([t0]))
            pos.append(p[a : a + 1])
            vel.append(zero[None, :])
        else:
            piece = _plan_times(p[a:b], replace(problem, v_start=vs, v_end=ve))
            times.append(piece.times + t0)
            pos.append(np.asarray(piece.positions))
            vel.append(np.asarray(piece.velocities))
        t0 = float(times[-1][-1]) + stop
    return CubicHermite(
        np.concatenate(times), np.concatenate(pos), np.concatenate(vel), joint_names=problem.names
    )


def _names(joint_names: Sequence[str] | None, limits: JointLimits, n_j: int) -> tuple[str, ...]:
    if joint_names is None:
        return joint_names_or_default(limits.joint_names, n_j)
    names = joint_names_or_default(joint_names, n_j)
    if limits.joint_names is not None and names != limits.joint_names:
        raise InvalidInput(f"joint_names {names} differ from the limits' {limits.joint_names}")
    return names


def _within_position_limits(p: FloatArray, limits: JointLimits, names: tuple[str, ...]) -> None:
    where = first_outside(p, limits)
    if where is not None:
        k, j = where
        raise OutsideLimits(
            f"positions[{k}][{j}] (joint {names[j]!r}) = {float(p[k, j])} is outside its position "
            f"limits [{float(limits.lower[j])}, {float(limits.upper[j])}]",
            waypoint=k,
            joint=names[j],
            value=float(p[k, j]),
            lower=float(limits.lower[j]),
            upper=float(limits.upper[j]),
        )


def _boundary_agrees(
    v: FloatArray,
    v_start: FloatArray,
    v_end: FloatArray,
    start_velocity: ArrayLike,
    end_velocity: ArrayLike,
) -> None:
    given_start = np.any(np.asarray(start_velocity) != 0)
    given_end = np.any(np.asarray(end_velocity) != 0)
    if given_start and not np.array_equal(v[0], v_start):
        raise InvalidInput("start_velocity disagrees with velocities[0]; give only one")
    if given_end and not np.array_equal(v[-1], v_end):
        raise InvalidInput("end_velocity disagrees with velocities[-1]; give only one")


def _initial_durations(p: FloatArray, limits: JointLimits) -> FloatArray:
    """Each segment's first duration, s: the least its distance needs at the limits.

    A segment that moves gets at least :data:`_MIN_SHARE` of the whole move's time, so that
    its end time differs from its start time after the running sum (a step of 1e-135 rad
    after a step of 1 rad would otherwise need 1e-68 s, lost in rounding: two knots at one
    time with different positions). The limits loop stretches it from there if needed.
    """
    dist = np.abs(np.diff(p, axis=0))  # (S, J)
    need = np.maximum(dist / limits.velocity, np.sqrt(dist / limits.acceleration))
    if limits.jerk is not None:
        need = np.maximum(need, np.cbrt(dist / limits.jerk))
    h = need.max(axis=1)
    return np.where(h > 0.0, np.maximum(h, _MIN_SHARE * h.sum()), 0.0)


def _plan_times(p: FloatArray, problem: _Problem) -> CubicHermite:
    limits, v_start, v_end, names = problem.limits, problem.v_start, problem.v_end, problem.names
    n_k = p.shape[0]
    h = _initial_durations(p, limits)
    if not h.any() and not np.array_equal(v_start, v_end):
        # Every waypoint is the same, but the velocity must change: that takes time (at least
        # |v_end - v_start| / a_max); give it to the first segment, the others stay merged.
        h[0] = float((np.abs(v_end - v_start) / limits.acceleration).max())
    monotone_knots = np.zeros(n_k, dtype=bool)
    for _ in range(n_k + 1):
        traj, h = _fit_durations(p, problem, h, monotone_knots)
        ext = segment_extrema(traj, limits)
        leave = (ext.position > 1.0 + 1e-12).any(axis=1)
        if not leave.any():
            return traj
        seg = np.flatnonzero(leave)
        newly = np.zeros(n_k, dtype=bool)
        newly[seg] = True
        newly[seg + 1] = True
        newly[0] = newly[-1] = False  # boundary velocities are fixed
        if not (newly & ~monotone_knots).any():
            break
        monotone_knots |= newly
    w, j = (int(x) for x in np.unravel_index(np.argmax(ext.position), ext.position.shape))
    raise Infeasible(
        f"segment {w} of joint {names[j]!r} leaves the position limits because of the "
        "boundary velocity; reduce start_velocity/end_velocity or move the first/last waypoint",
        status="position_limit",
        binding=(f"{names[j]} position on segment {w}",),
    )


def _velocities(
    t: FloatArray, p: FloatArray, problem: _Problem, monotone_knots: FloatArray
) -> FloatArray:
    method, v_start, v_end = problem.method, problem.v_start, problem.v_end
    v = compute_tangents(t, p, method, v_start, v_end)
    if monotone_knots.any() and method != "monotone":
        # Knots at the same time (a zero-length segment) must share their velocity.
        group = np.concatenate(([0], np.cumsum(np.diff(t) > 0)))
        flagged = np.zeros(int(group[-1]) + 1, dtype=bool)
        np.logical_or.at(flagged, group, monotone_knots)
        v = np.where(flagged[group][:, None], compute_tangents(t, p, "monotone", v_start, v_end), v)
    return v


def _fit_durations(
    p: FloatArray, problem: _Problem, h: FloatArray, monotone_knots: FloatArray
) -> tuple[CubicHermite, FloatArray]:
    limits, v_start, v_end = problem.limits, problem.v_start, problem.v_end
    h = h.copy()

    def build(durations: FloatArray) -> CubicHermite:
        t = np.concatenate(([0.0], np.cumsum(durations)))
        v = _velocities(t, p, problem, monotone_knots)
        return CubicHermite(t, p, v, joint_names=problem.names)

    traj = build(h)
    for _ in range(_LOCAL_ITERATIONS):
        need = segment_extrema(traj, limits).needed_stretch()
        violating = need > _ACCEPT
        if not violating.any():
            return traj, h
        h = np.where(violating, h * np.maximum(need, _MIN_STRETCH), h)
        traj = build(h)
    # Fallback: global scaling (exact for zero boundary velocities; see module notes).
    for _ in range(_GLOBAL_ITERATIONS):
        need = segment_extrema(traj, limits).needed_stretch()
        worst = float(need.max())
        if worst <= _ACCEPT:
            return traj, h
        h = h * max(worst, 1.5 if (v_start.any() or v_end.any()) else _MIN_STRETCH)
        traj = build(h)
    need = segment_extrema(traj, limits).needed_stretch()
    k = int(np.argmax(need))
    raise Infeasible(
        f"no segment durations satisfy the limits (segment {k} still needs ×{need[k]:.6g}); "
        "the boundary velocities are probably too close to the velocity limits",
        status="max_iterations",
        binding=(f"segment {k}",),
    )
