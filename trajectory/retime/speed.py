"""The time-optimal velocity/acceleration profile along a path: grid, solve, check, stretch.

Rules: the speed problem (:mod:`trajectory.retime.rows`) is solved once; only where the exact
check (:mod:`trajectory.retime.exact`) finds more than ``tuning.REFINE_ABOVE`` is it solved
again, with one more acceleration row per interval at the vertex and one velocity row where the
velocity peaked (at most ``tuning.LP_ROUNDS`` solves). What is left (``O(Δs²)``) is removed by
the uniform stretch, so the profile meets every limit exactly.
"""

from __future__ import annotations

import time as _time

import numpy as np
from numpy.typing import NDArray

from trajectory.retime import tuning
from trajectory.retime.cache import SolverCache
from trajectory.retime.exact import profile_from_b, worst_factor
from trajectory.retime.grid import PathGrid, make_grid
from trajectory.retime.lp import solve_lp
from trajectory.retime.profile import PathSolution
from trajectory.retime.reach import Reach
from trajectory.retime.rows import build_problem, refined

__all__ = ["solve_path_speed"]

FloatArray = NDArray[np.float64]


def solve_path_speed(
    knots: FloatArray,
    coef: FloatArray,
    vmax: FloatArray,
    amax: FloatArray,
    *,
    gridpoints: int,
    start_speed: float,
    end_speed: float,
    solver: str,
    joint_names: tuple[str, ...],
    cache: SolverCache,
    grid: str,
) -> PathSolution:
    """Time-optimal profile under velocity and acceleration limits.

    Parameters
    ----------
    knots : ndarray, shape (K,)
        Knot times of the path (its parameter ``s``), strictly increasing.
    coef : ndarray, shape (K-1, 4, J)
        Power-basis coefficients of the path per segment in local ``s``.
    vmax, amax : ndarray, shape (J,)
        Velocity (rad/s) and acceleration (rad/s²) limits.
    gridpoints : int
        Number of grid points (``N + 1``), at least ``K``.
    start_speed, end_speed : float
        Path speed ṡ at the ends (1 = the input's speed there), ≥ 0.
    solver : str
        ``"reach"`` (the sweeps of :mod:`~trajectory.retime.reach`) or a casadi conic plugin
        for the LP (``"highs"``, ``"clp"``, ``"qpoases"``).
    joint_names : tuple of str
        For error messages.
    cache : SolverCache
        Where the solver of this shape is looked up (built on a miss).
    grid : {"uniform", "adaptive"}
        How :func:`~trajectory.retime.grid.make_grid` spreads the points.

    Returns
    -------
    PathSolution

    Raises
    ------
    Infeasible
        No profile meets the limits (e.g. the requested end speed is too fast).
    """
    t0 = _time.perf_counter()
    if grid == "adaptive":
        s, segment = make_grid(knots, gridpoints, coef, amax)
    else:
        s, segment = make_grid(knots, gridpoints)
    path = PathGrid.of(knots, coef, s, segment)
    ds = path.ds
    b_ends = (float(start_speed) ** 2, float(end_speed) ** 2)
    problem = build_problem(path, vmax, amax, b_ends, joint_names)
    iterations = 0
    reach = Reach(problem) if solver == "reach" else None
    for _round in range(tuning.LP_ROUNDS):
        if reach is not None:
            b, exact = reach.solve()
            count, status = 0, "Optimal" if exact else "Feasible (split crossing rows)"
        else:
            b, count, status = solve_lp(problem, solver, cache)
        iterations += count
        b[0], b[-1] = b_ends
        a = (b[1:] - b[:-1]) / (2.0 * ds)
        factor, worst_j, worst_lam, vel_lam = worst_factor(path, b, a, vmax, amax)
        if factor <= 1.0 + tuning.REFINE_ABOVE:
            break
        worst = (worst_j, worst_lam, vel_lam)
        problem = refined(problem, path, vmax, amax, worst)
        if reach is not None:  # the rows prepared so far are kept, and the pieces chosen
            reach = reach.with_rows(problem)
    profile, slowdown = profile_from_b(s, segment, b, ds, max(1.0, factor))
    return PathSolution(
        profile=profile,
        iterations=iterations,
        solve_time=_time.perf_counter() - t0,
        status=status,
        solver=solver,
        slowdown=slowdown,
    )
