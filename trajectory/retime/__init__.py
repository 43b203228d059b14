"""Time scaling with casadi: the fastest timing of a trajectory under joint limits.

:func:`retime` validates its arguments once and dispatches to a mode:

``mode="knots"`` — minimum-time knot times (:mod:`trajectory.retime.knots`)
    The spline still passes through the waypoints; the variables are the segment durations.
    Velocity, acceleration and (optionally) jerk limits hold exactly: every cubic segment's
    extrema are written in closed form (:mod:`trajectory.retime.knots_nlp`), nothing is
    sampled. The result is a :class:`~trajectory.CubicHermite` that passes
    :func:`~trajectory.check` exactly and is never slower than the feasible initial guess.

``mode="path"`` — time-optimal speed along the fixed path (:mod:`trajectory.retime.path`)
    The geometric path ``q(s)`` of the input is kept; only the speed along it changes, on a
    grid that contains every knot (:mod:`~trajectory.retime.grid`). Velocity and acceleration
    limits make a two-variable-per-row problem in ``b = ṡ²`` (:mod:`~trajectory.retime.rows`)
    solved as an LP (:mod:`~trajectory.retime.lp`), checked exactly and stretched uniformly
    (:mod:`~trajectory.retime.exact`); a jerk limit adds an IPOPT NLP on top
    (:mod:`~trajectory.retime.jerk`, needs a C2 path). The output is a :class:`PathMotion`,
    the exact composition ``q(s(t))`` (:mod:`~trajectory.retime.motion`);
    :meth:`PathMotion.to_hermite` refits it as a CubicHermite that passes ``check`` exactly.

Rules: casadi problems are built once per problem shape and kept in a :class:`SolverCache`
(:mod:`~trajectory.retime.cache`); :func:`retime` uses :data:`DEFAULT_CACHE` unless given
``cache=``. Every iteration cap and tolerance is named in :mod:`~trajectory.retime.tuning`.
Uniform stretches divide the boundary velocities by the (tiny) stretch factor too. Path speeds
at the ends (``start_speed``, ``end_speed``) are in units of the input's time: 1 keeps the
input's velocity there; rest to rest (0) is the default, like toppra's.

Examples
--------
>>> import numpy as np
>>> import trajectory as tj
>>> limits = tj.JointLimits([[-3, 3], [-3, 3]], velocity=2.0, acceleration=5.0)
>>> traj = tj.plan([[0, 0], [1, -1], [2, 0], [0, 1]], limits)
>>> fast = tj.retime(traj, limits, mode="knots")
>>> tj.check(fast.trajectory, limits).ok, fast.duration <= traj.duration
(True, True)
>>> along = tj.retime(traj, limits, mode="path", gridpoints=200)
>>> along.duration < traj.duration
True
>>> t = np.linspace(along.trajectory.start_time, along.trajectory.end_time, 2001)
>>> bool(np.max(np.abs(along.trajectory.acceleration(t))) <= 5.0 * (1 + 1e-9))
True
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trajectory.errors import InvalidInput
from trajectory.hermite import CubicHermite
from trajectory.limits import JointLimits, check
from trajectory.retime.cache import DEFAULT_CACHE, SolverCache
from trajectory.retime.grid import default_gridpoints
from trajectory.retime.lp import LP_SOLVERS
from trajectory.retime.motion import PathMotion, PathSampler
from trajectory.retime.path import distinct_knots, retime_path
from trajectory.retime.result import RetimeResult, SolverStats
from trajectory.retime.stretch import without_jerk

__all__ = [
    "DEFAULT_CACHE",
    "MODES",
    "PathMotion",
    "PathSampler",
    "RetimeResult",
    "SolverCache",
    "SolverStats",
    "retime",
]

MODES = ("knots", "path")
"""The modes of :func:`retime`."""

_CONTINUITY = ("c1", "c2")
_GRIDS = ("uniform", "adaptive")


def retime(
    traj: CubicHermite,
    limits: JointLimits,
    mode: str = "knots",
    *,
    jerk: bool | None = None,
    continuity: str | None = None,
    gridpoints: int | None = None,
    start_speed: float | None = None,
    end_speed: float | None = None,
    solver: str | None = None,
    cache: SolverCache | None = None,
    grid: str | None = None,
) -> RetimeResult:
    """The fastest timing of ``traj`` within ``limits`` (see the package notes).

    Every limit given is honoured: a ``limits`` with a jerk limit limits jerk unless
    ``jerk=False``. An option of the other mode is refused (``InvalidInput``), not ignored.

    Parameters
    ----------
    traj : CubicHermite
        Input trajectory: its waypoints (mode ``"knots"``) or its geometric path (mode
        ``"path"``).
    limits : JointLimits
        Joint limits.
    mode : {"knots", "path"}
        Minimum-time knot times, or time-optimal speed along the fixed path.
    jerk : bool, optional
        Limit jerk; default: when ``limits`` has a jerk limit. ``True`` needs one.
    continuity : {"c1", "c2"}, optional
        Mode ``"knots"`` only: keep the knot velocity directions (``"c1"``, default) or re-solve
        a C2 spline (``"c2"``).
    gridpoints : int, optional
        Mode ``"path"`` only: number of grid points (at least the number of distinct knots;
        every knot is a grid point). Default: the automatic grid, which follows the waypoints
        (:func:`trajectory.retime.grid.default_gridpoints`; coarser with a jerk limit).
    start_speed, end_speed : float, optional
        Mode ``"path"`` only: path speed ṡ at the ends, ≥ 0 (1 keeps the input's velocity
        there; the default 0 starts and ends at rest).
    solver : str, optional
        Mode ``"path"`` only: ``"reach"`` (default: the O(N·J) reachability sweeps of
        :mod:`trajectory.retime.reach`) or a casadi conic plugin for the LP (``"highs"``,
        ``"clp"``, ``"qpoases"``).
    cache : SolverCache, optional
        Where built casadi problems are kept and looked up by shape (default
        :data:`DEFAULT_CACHE`).
    grid : {"uniform", "adaptive"}, optional
        Mode ``"path"`` only: grid points spread by segment duration, or denser where the path
        bends hard (its acceleration time scale). Default: ``"adaptive"`` on the automatic
        grid without a jerk limit, else ``"uniform"``.

    Returns
    -------
    RetimeResult

    Raises
    ------
    InvalidInput
        Bad arguments; an option of the other mode; ``jerk=True`` without a jerk limit; mode
        ``"path"`` with a jerk limit on a path whose acceleration jumps at knots (use
        ``tangents="c2"``, or ``jerk=False``).
    Infeasible
        No timing meets the limits (a waypoint outside the position limits, a boundary speed
        too fast, a failed solve); ``status`` and ``binding`` say which.
    """
    if not isinstance(traj, CubicHermite):
        raise InvalidInput(
            f"traj must be a CubicHermite, got {type(traj).__name__}", argument="traj"
        )
    if not isinstance(limits, JointLimits):
        raise InvalidInput(
            f"limits must be a JointLimits, got {type(limits).__name__}", argument="limits"
        )
    _one_of("mode", mode, MODES)
    given = {
        "continuity": continuity,
        "gridpoints": gridpoints,
        "start_speed": start_speed,
        "end_speed": end_speed,
        "solver": solver,
        "grid": grid,
    }
    for name, value in given.items():
        if value is not None and mode not in _MODES_OF[name]:
            raise InvalidInput(
                f"{name} applies only to mode={_MODES_OF[name][0]!r}, not mode={mode!r}; "
                f"leave it out",
                argument=name,
            )
    if cache is None:
        cache = DEFAULT_CACHE
    elif not isinstance(cache, SolverCache):
        raise InvalidInput(
            f"cache must be a SolverCache, got {type(cache).__name__}", argument="cache"
        )
    eff = _effective_limits(limits, jerk)
    report = check(traj, limits)  # validates joint count and names
    if mode == "knots":
        cont = "c1" if continuity is None else continuity
        _one_of("continuity", cont, _CONTINUITY)
        # (imported here: path mode, and a process that only uses it, need none of its NLPs)
        from trajectory.retime.knots import retime_knots

        return retime_knots(traj, eff, cont, cache)
    options = _path_options(traj, given, jerk=eff.jerk is not None)
    return retime_path(traj, eff, cache=cache, report=report, **options)


_MODES_OF = {
    "continuity": ("knots",),
    "gridpoints": ("path",),
    "start_speed": ("path",),
    "end_speed": ("path",),
    "solver": ("path",),
    "grid": ("path",),
}


def _effective_limits(limits: JointLimits, jerk: bool | None) -> JointLimits:
    """``limits`` with or without its jerk limit, as ``jerk`` says (default: as given)."""
    if jerk is None:
        return limits
    if not isinstance(jerk, bool):
        raise InvalidInput(f"jerk must be True or False, got {jerk!r}", argument="jerk")
    if jerk and limits.jerk is None:
        raise InvalidInput(
            "jerk=True needs limits with a jerk limit (JointLimits(..., jerk=...))",
            argument="jerk",
        )
    return limits if jerk else without_jerk(limits)


def _path_options(traj: CubicHermite, given: dict[str, Any], *, jerk: bool) -> dict[str, Any]:
    """Validated path-mode options, defaults filled in (the automatic grid depends on
    ``jerk``: the jerk NLP's cost grows faster than the sweeps')."""
    solver = "reach" if given["solver"] is None else given["solver"]
    _one_of("solver", solver, ("reach", *LP_SOLVERS))
    speeds = {}
    for label in ("start_speed", "end_speed"):
        value = 0.0 if given[label] is None else given[label]
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
            raise InvalidInput(
                f"{label} must be a finite number >= 0, got {value!r}", argument=label
            )
        speeds[label] = float(value)
    knots = distinct_knots(traj)[0]
    gridpoints = given["gridpoints"]
    grid = given["grid"]
    if gridpoints is None:
        gridpoints = default_gridpoints(knots.size - 1, jerk=jerk)
        grid = ("uniform" if jerk else "adaptive") if grid is None else grid
    elif not isinstance(gridpoints, (int, np.integer)) or gridpoints < knots.size:
        raise InvalidInput(
            f"gridpoints must be an integer >= the number of distinct knots ({knots.size}), "
            f"got {gridpoints!r}",
            argument="gridpoints",
        )
    grid = "uniform" if grid is None else grid
    _one_of("grid", grid, _GRIDS)
    return {"gridpoints": int(gridpoints), "solver": solver, "grid": grid, **speeds}


def _one_of(name: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise InvalidInput(f"{name} must be one of {list(choices)}, got {value!r}", argument=name)
