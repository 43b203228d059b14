"""Knots mode: minimum-time knot times, the waypoints kept (Lin, Chang & Luh 1983).

The variables are the segment durations (:mod:`trajectory.retime.knots_nlp`). ``"c1"`` keeps
the direction of every interior knot velocity of the input and optimizes one speed factor per
knot (the first and last velocity are kept as given); ``"c2"`` re-solves the knot velocities
from the durations so that acceleration is continuous and jerk piecewise constant.

Rules: the initial guess is feasible (the input itself for ``"c1"``; the C2 spline on the
input's durations, stretched uniformly until it passes, for ``"c2"``), and the result is never
slower than it: if IPOPT fails or ends slower, that guess is returned (``status`` says
``"fallback: ..."``). Position limits, ``"c1"``: each segment's Bézier control points are kept
within the limits (sufficient by the convex hull, conservative) where the initial guess satisfies
that; if the result still leaves the limits, those segments get the rows and IPOPT runs again.
``"c2"``: the NLP holds them exactly (:mod:`trajectory.retime.knots_nlp`), so an initial guess
that leaves them only starts IPOPT, and a refusal means IPOPT found no timing that keeps them.
The result passes :func:`~trajectory.check` exactly (a solver point a hair outside a limit is
stretched by the tiny factor needed). A zero-length segment (a repeated waypoint) stays zero-length.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from trajectory.errors import Infeasible, InvalidInput
from trajectory.hermite import CubicHermite
from trajectory.limits import JointLimits, Quantity, check, segment_extrema
from trajectory.retime import tuning
from trajectory.retime.cache import SolverCache
from trajectory.retime.knots_ipm import solve_knots_c1
from trajectory.retime.knots_nlp import KnotProblem, KnotSolution, solve_knots
from trajectory.retime.result import RetimeResult, SolverStats
from trajectory.retime.stretch import binding, dynamic_ratio, stretch_until_ok
from trajectory.tangents import tangents as compute_tangents

__all__ = ["retime_knots"]

FloatArray = NDArray[np.float64]


def retime_knots(
    traj: CubicHermite, limits: JointLimits, continuity: str, cache: SolverCache
) -> RetimeResult:
    """Minimum-time knot times of ``traj`` within ``limits`` (arguments already validated)."""
    t_start = _time.perf_counter()
    times, pos, vel = traj.times, traj.positions, traj.velocities
    _require_waypoints_inside(pos, limits, traj.joint_names)
    # Distinct knots (a zero-length segment repeats its waypoint: it stays zero-length).
    step = np.concatenate(([True], np.diff(times) > 0))
    first = np.flatnonzero(step)
    group = np.cumsum(step) - 1
    if first.size < 2:
        stats = SolverStats(0, _time.perf_counter() - t_start, "nothing to do", "none")
        return RetimeResult(traj, traj.duration, stats, "knots")
    p_u, v_u = pos[first], vel[first]
    _require_size(first.size - 1, pos.shape[1], continuity)

    def build(durations: FloatArray, velocities: FloatArray) -> CubicHermite:
        t_new = times[0] + np.concatenate(([0.0], np.cumsum(durations)))
        return CubicHermite(t_new[group], pos, velocities[group], joint_names=traj.joint_names)

    guess, problem = _feasible_guess(times[first], p_u, v_u, limits, continuity, build)
    if p_u.shape[0] == 2:
        # A single segment: both knot velocities are fixed, only its duration is free.
        best = _single_segment(guess.duration, problem.velocities, limits, build)
        if not check(best, limits).ok:  # a shorter segment bulges less: none is feasible
            raise Infeasible(
                "the single segment leaves the position limits at every duration up to the "
                "input's; move the waypoints away from the limits or lower the end velocities",
                status="position_limit",
                binding=binding(best, limits),
            )
        stats = SolverStats(
            0, _time.perf_counter() - t_start, "single segment (bisection on check)", "ipopt"
        )
        return RetimeResult(best, best.duration, stats, "knots")
    best, stretch, status, iterations, solver = _optimize(
        guess, problem, limits, group, build, cache
    )
    stats = SolverStats(
        iterations=iterations,
        solve_time=_time.perf_counter() - t_start,
        status=status,
        solver=solver,
        stretch=stretch,
    )
    return RetimeResult(best, best.duration, stats, "knots")


def _require_waypoints_inside(pos: FloatArray, limits: JointLimits, names: tuple[str, ...]) -> None:
    """Raise Infeasible naming the first waypoint outside its joint's position limits."""
    outside = (pos < limits.lower) | (pos > limits.upper)
    if outside.any():
        k, j = (int(x) for x in np.argwhere(outside)[0])
        raise Infeasible(
            f"waypoint {k} of joint {names[j]!r} = {float(pos[k, j]):.6g} rad is outside its "
            f"position limits [{float(limits.lower[j])}, {float(limits.upper[j])}]",
            status="position_limit",
            binding=(f"{names[j]} position at waypoint {k}",),
        )


def _require_size(n_segments: int, n_joints: int, continuity: str) -> None:
    """Refuse, before anything is built, a problem above its bound:
    ``tuning.KNOTS_C1_MAX_SEGMENT_JOINTS`` for ``"c1"`` (the barrier method, linear in the
    knots), ``tuning.KNOTS_MAX_SEGMENT_JOINTS`` for ``"c2"`` (one IPOPT NLP)."""
    size = n_segments * n_joints
    if continuity == "c1":
        bound = tuning.KNOTS_C1_MAX_SEGMENT_JOINTS
        why = "its memory and time grow linearly with that product"
        advice = "split the waypoints into shorter moves"
    else:
        bound = tuning.KNOTS_MAX_SEGMENT_JOINTS
        why = "one NLP over all knot times: its memory and time grow with that product"
        advice = "use continuity='c1' (bound "
        advice += f"{tuning.KNOTS_C1_MAX_SEGMENT_JOINTS}), split the waypoints into shorter moves"
    if size > bound:
        raise InvalidInput(
            f"mode='knots' with continuity={continuity!r} on {n_segments} segments x "
            f"{n_joints} joints = {size} segment-joints exceeds its bound of {bound} ({why}); "
            f"{advice}, or use mode='path' (linear in the waypoints)",
            argument="traj",
        )


def _feasible_guess(
    t_u: FloatArray,
    p_u: FloatArray,
    v_u: FloatArray,
    limits: JointLimits,
    continuity: str,
    build: Callable[[FloatArray, FloatArray], CubicHermite],
) -> tuple[CubicHermite, KnotProblem]:
    """The feasible initial guess (stretched uniformly; c2: velocities re-solved each time)."""
    durations0 = np.diff(t_u)
    v_init = compute_tangents(t_u, p_u, "c2", v_u[0], v_u[-1]) if continuity == "c2" else v_u.copy()
    guess = build(durations0, v_init)
    for _ in range(tuning.STRETCH_ROUNDS):
        need, _pos = dynamic_ratio(guess, limits)
        if need <= 1.0 + tuning.GUESS_TOL:
            break
        c = need * (1.0 + tuning.STRETCH_MARGIN)
        durations0 = durations0 * c
        if continuity == "c2":
            t_s = np.concatenate(([0.0], np.cumsum(durations0)))
            v_init = compute_tangents(t_s, p_u, "c2", v_u[0], v_u[-1])
        else:
            v_init = v_init.copy()
            v_init[1:-1] /= c
        guess = build(durations0, v_init)
    report = check(guess, limits)
    # c2: the durations shape the spline, and the NLP holds the position limits exactly, so a
    # guess that leaves them is a start, not a refusal.
    dynamic = [e for e in report.violations if e.quantity is not Quantity.POSITION]
    if dynamic or (continuity == "c1" and not report.ok):
        w = report.worst()
        text = (
            f"no feasible initial timing: {w.joint} {w.quantity.value} ratio {w.ratio:.6g} "
            f"at t={w.time:.6g} s"
        )
        raise Infeasible(text, status="infeasible_start", binding=binding(guess, limits))
    problem = KnotProblem(
        positions=p_u,
        durations=durations0,
        velocities=v_init,
        vmax=np.asarray(limits.velocity, dtype=float),
        amax=np.asarray(limits.acceleration, dtype=float),
        jmax=None if limits.jerk is None else np.asarray(limits.jerk, dtype=float),
        lower=np.asarray(limits.lower, dtype=float),
        upper=np.asarray(limits.upper, dtype=float),
        continuity=continuity,
    )
    return guess, problem


def _optimize(
    guess: CubicHermite,
    problem: KnotProblem,
    limits: JointLimits,
    group: NDArray[np.intp],
    build: Callable[[FloatArray, FloatArray], CubicHermite],
    cache: SolverCache,
) -> tuple[CubicHermite, float, str, int, str]:
    """The solver from the guess, with hull rounds: ``(best, stretch, status, iterations,
    solver)``."""
    feasible = check(guess, limits).ok
    best = guess
    stretch = 1.0
    iterations = 0
    status = ""
    solver = "ipopt"
    force = np.zeros((problem.positions.shape[0] - 1, problem.positions.shape[1]), dtype=bool)
    for _round in range(tuning.KNOT_ROUNDS):
        sol, solver = _solve(problem, force, cache)
        status = sol.status
        iterations += sol.iterations
        if not sol.success:
            break
        cand = build(sol.durations, sol.velocities)
        need, pos_ratio = dynamic_ratio(cand, limits)
        if pos_ratio > 1.0 + tuning.POSITION_TOL:
            # The hull rows were off where the initial guess's hull was outside: impose
            # them on the segments that left the limits and solve again.
            ext = segment_extrema(cand, limits)
            leave = ext.position[_group_segments(group)] > 1.0 + tuning.HULL_FORCE_TOL
            if not (leave & ~force).any():
                break
            force |= leave
            continue
        if need <= 1.0 + tuning.KNOT_ACCEPT:
            fixed = stretch_until_ok(cand, limits)
            if check(fixed, limits).ok and (fixed.duration <= guess.duration or not feasible):
                stretch = fixed.duration / cand.duration if cand.duration > 0 else 1.0
                best = fixed
        break
    if best is guess and not feasible:
        w = check(guess, limits).worst()
        raise Infeasible(
            f"continuity='c2': no timing found keeps the C2 spline through the waypoints within "
            f"the position limits (the spline on the input's durations leaves those of joint "
            f"{w.joint!r}, ratio {w.ratio:.6g} at t={w.time:.6g} s; IPOPT: {status}); use "
            "continuity='c1' (keeps the input's tangents) or move the waypoints away from the "
            "limits",
            status="position_limit",
            binding=binding(guess, limits),
        )
    if best is guess:
        status = f"fallback: {status}"
    return best, stretch, status, iterations, solver


def _solve(
    problem: KnotProblem, force: NDArray[np.bool_], cache: SolverCache
) -> tuple[KnotSolution, str]:
    """``"c1"`` from ``tuning.KNOTS_BARRIER_FROM`` segment-joints: the barrier method
    (:mod:`trajectory.retime.knots_ipm`), IPOPT when it fails or when hull rows the start
    violates are forced (and the NLP is within its bound); smaller ``"c1"`` and ``"c2"``:
    IPOPT. Returns the solution and the solver's name."""
    within = force.size <= tuning.KNOTS_MAX_SEGMENT_JOINTS
    if problem.continuity == "c1" and force.size >= tuning.KNOTS_BARRIER_FROM:
        if not force.any():
            sol = solve_knots_c1(problem)
            if sol.success:
                return sol, "barrier"
            if not within:
                # Every barrier iterate is strictly feasible: the last one is still a timing
                # (checked and stretched like any solution), only not proven optimal.
                usable = replace(sol, status=f"{sol.status}, last feasible iterate", success=True)
                return usable, "barrier"
        elif not within:
            return KnotSolution(
                problem.durations, problem.velocities, 0, 0.0, "hull rows need IPOPT", False
            ), "barrier"
    return solve_knots(problem, force, cache=cache), "ipopt"


def _group_segments(group: NDArray[np.intp]) -> NDArray[np.intp]:
    """Indices of the positive-length segments of the expanded trajectory (one per distinct
    knot interval), given the distinct-knot index ``group`` of every knot."""
    return np.flatnonzero(np.diff(group) > 0)


def _single_segment(
    duration: float,
    velocities: FloatArray,
    limits: JointLimits,
    build: Callable[[FloatArray, FloatArray], CubicHermite],
) -> CubicHermite:
    """One distinct segment with fixed end ``velocities`` (2, J), feasible at ``duration``:
    shrink it by bisection on check() (``build`` keeps any zero-length segments)."""

    def make(length: float) -> CubicHermite:
        return build(np.array([length]), velocities)

    hi = duration
    lo = 0.0
    for _ in range(tuning.BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if mid > 0 and check(make(mid), limits).ok:
            hi = mid
        else:
            lo = mid
    return make(hi)
