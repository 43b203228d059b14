"""Time scaling with casadi: the fastest timing of a trajectory under joint limits.

:func:`retime` offers two modes.

``mode="knots"`` — minimum-time knot times
    The spline still passes through the waypoints; the variables are the segment durations
    (Lin, Chang & Luh 1983). Velocity, acceleration and (optionally) jerk limits hold exactly:
    every cubic segment's extrema are written in closed form (see
    :mod:`trajectory._retime_knots`), nothing is sampled. ``continuity="c1"`` keeps the
    direction of every interior knot velocity of the input and optimizes one speed factor per
    knot (the first and last velocity are kept as given); ``continuity="c2"`` re-solves the
    knot velocities from the durations so that acceleration is continuous and jerk piecewise
    constant. The initial guess is feasible (the input itself for ``"c1"``; the C2 spline on the
    input's durations, stretched uniformly until it passes, for ``"c2"``), and the result is never
    slower than it: if IPOPT fails or ends slower, that guess is returned. The result is a
    :class:`~trajectory.CubicHermite` that passes :func:`~trajectory.check` exactly (a solver
    point a hair outside a limit is stretched by the tiny factor needed).

``mode="path"`` — time-optimal speed along the fixed path
    The geometric path ``q(s)`` of the input (parameterized by the input's time) is kept; only
    the speed along it changes. Velocity and acceleration limits make a linear program in
    ``b = ṡ²`` on a grid that contains every knot (HiGHS through casadi's conic interface); a
    jerk limit adds an IPOPT NLP on top (needs a C2 path). The output is a :class:`PathMotion`,
    the exact composition ``q(s(t))`` (no interpolation), checked densely and stretched
    uniformly by the factor needed so every limit holds (see :mod:`trajectory._retime_path`);
    :meth:`PathMotion.to_hermite` refits it as a CubicHermite that passes ``check`` exactly.
    The grid is spread by segment duration, or with ``grid="adaptive"`` denser where the path
    bends hard (a slightly shorter result on the same number of points, for a slower LP).

casadi problems are built once per problem shape and kept in a :class:`SolverCache` (an explicit,
bounded LRU object keyed by the shape, with ``clear()``); repeated solves of the same shape pay
only the solve. :func:`retime` uses :data:`DEFAULT_CACHE` unless given ``cache=`` (pass your own
for isolation or a different size bound).

Notes
-----
- Mode 1 position limits: each segment's Bézier control points are kept within the limits
  (sufficient by the convex hull, conservative) where the initial guess satisfies that; if the
  result still leaves the limits, those segments get the rows and IPOPT runs again; if that is
  slower than the initial guess, the guess is returned (``status`` says ``"fallback: ..."``).
- Uniform stretches divide the boundary velocities by the (tiny) stretch factor too.
- Mode 2 path speeds at the ends (``start_speed``, ``end_speed``) are in units of the input's
  time: 1 keeps the input's velocity there. Rest to rest (0) is the default, like toppra's.
- This module is ``trajectory.time_scaling``; ``trajectory.retime`` is its function (the
  package re-exports it; no module of that name shadows it). Import the other names from
  ``trajectory`` or ``trajectory.time_scaling`` (``from trajectory.time_scaling import
  PathMotion``).

Examples
--------
>>> import numpy as np
>>> import trajectory as tj
>>> limits = tj.JointLimits([[-3, 3], [-3, 3]], velocity=2.0, acceleration=5.0)
>>> traj = tj.plan([[0, 0], [1, -1], [2, 0], [0, 1]], limits)
>>> fast = retime(traj, limits, mode="knots")
>>> tj.check(fast.trajectory, limits).ok, fast.duration <= traj.duration
(True, True)
>>> along = retime(traj, limits, mode="path", gridpoints=200)
>>> along.duration < traj.duration
True
>>> t = np.linspace(along.trajectory.start_time, along.trajectory.end_time, 2001)
>>> bool(np.max(np.abs(along.trajectory.acceleration(t))) <= 5.0 * (1 + 1e-9))
True
"""

from __future__ import annotations

import bisect
import time as _time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory import _retime_path as _path
from trajectory._retime_knots import KnotProblem, solve_knots
from trajectory._solver_cache import SolverCache
from trajectory.errors import Infeasible, InvalidInput
from trajectory.hermite import CubicHermite, _DerivativeMethods
from trajectory.limits import JointLimits, LimitReport, Quantity, check, segment_extrema
from trajectory.tangents import tangents as compute_tangents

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

FloatArray = NDArray[np.float64]

MODES = ("knots", "path")
"""The modes of :func:`retime`."""

DEFAULT_CACHE = SolverCache(maxsize=32)
"""The solver cache :func:`retime` uses when not given one (the only shared state: built casadi
solvers keyed by problem shape, at most 32, dropped least-recently-used; ``clear()`` empties it).
"""

_CONTINUITY = ("c1", "c2")
_LP_SOLVERS = ("highs", "clp", "qpoases")
_GRIDS = ("uniform", "adaptive")


@dataclass(frozen=True)
class SolverStats:
    """What the solver did.

    Attributes
    ----------
    iterations : int
        Solver iterations (IPOPT iterations; simplex iterations for the LP when reported).
    solve_time : float
        Wall time of :func:`retime`, s. The first call for a problem shape also builds (and
        caches) the casadi problem; later calls of that shape pay only the solve.
    status : str
        Solver status (e.g. ``"Solve_Succeeded"``, ``"Optimal"``); prefixed with
        ``"fallback: "`` when mode 1 returned its feasible initial guess.
    solver : str
        ``"ipopt"``, ``"highs"``, ``"highs+ipopt"``, ...
    stretch : float
        Uniform time stretch applied after the solve so the limits hold exactly (1 = none).
    """

    iterations: int
    solve_time: float
    status: str
    solver: str
    stretch: float = 1.0


@dataclass(frozen=True)
class RetimeResult:
    """Result of :func:`retime`.

    Attributes
    ----------
    trajectory : CubicHermite or PathMotion
        The retimed motion (a :class:`~trajectory.Motion`).
    duration : float
        Its duration, s.
    stats : SolverStats
        Solver statistics.
    mode : str
        ``"knots"`` or ``"path"``.
    """

    trajectory: CubicHermite | PathMotion
    duration: float
    stats: SolverStats
    mode: str


# --------------------------------------------------------------------------------------------
# The path composition
# --------------------------------------------------------------------------------------------


class PathMotion(_DerivativeMethods):
    """The exact composition ``q(s(t))`` of a path and a speed profile (a :class:`Motion`).

    On grid interval ``i`` (time ``t_i .. t_{i+1}``) ``s(t)`` is a polynomial in ``τ = t − t_i``
    (quadratic for the velocity/acceleration profile, cubic with a jerk limit) and ``q`` is the
    path's cubic segment containing the interval. Derivatives follow the chain rule
    ``q̇ = q' ṡ``, ``q̈ = q'' ṡ² + q' s̈``, ``q⃛ = q''' ṡ³ + 3 q'' ṡ s̈ + q' s⃛``. At a grid time the
    interval that starts there is used (right-continuous, like :class:`CubicHermite`); outside
    ``[start_time, end_time]`` the end state is held. Without a jerk limit ``s̈`` steps at grid
    times (the acceleration is piecewise continuous), so :meth:`jerk` gives the jerk inside the
    intervals only. ``position``/``velocity``/``acceleration``/``jerk`` come from
    ``evaluate`` (orders 0..3) through ``trajectory.hermite._DerivativeMethods``.

    Built by :func:`retime`; not meant to be constructed directly.
    """

    __slots__ = ("_coef", "_joint_names", "_knots", "_profile", "_spoly", "_t0", "_tk", "_tlist")

    def __init__(
        self,
        profile: _path.PathProfile,
        knots: FloatArray,
        coef: FloatArray,
        joint_names: tuple[str, ...],
        start_time: float,
    ) -> None:
        self._profile = profile
        self._knots = knots
        self._coef = coef
        self._joint_names = joint_names
        self._t0 = float(start_time)
        self._tk = self._t0 + np.concatenate(([0.0], np.cumsum(profile.h)))
        self._tlist: list[float] = self._tk.tolist()
        self._spoly = _path.s_polynomials(profile)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names."""
        return self._joint_names

    @property
    def n_joints(self) -> int:
        """Number of joints ``J``."""
        return len(self._joint_names)

    @property
    def start_time(self) -> float:
        """First time, s."""
        return self._t0

    @property
    def end_time(self) -> float:
        """Last time, s."""
        return float(self._tk[-1])

    @property
    def duration(self) -> float:
        """``end_time - start_time``, s."""
        return float(self._tk[-1] - self._t0)

    @property
    def grid_times(self) -> FloatArray:
        """Times of the grid points ``(N+1,)``, s."""
        return self._tk.copy()

    @property
    def grid(self) -> FloatArray:
        """Grid in the path parameter ``(N+1,)`` (the input trajectory's time), s."""
        return self._profile.s.copy()

    @property
    def path_speed(self) -> FloatArray:
        """Path speed ``ṡ`` at the grid points ``(N+1,)``."""
        return self._profile.sd.copy()

    def _locate(self, t: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
        n = self._profile.h.size
        tc = np.clip(t, self._tk[0], self._tk[-1])
        i = np.clip(np.searchsorted(self._tk, tc, side="right") - 1, 0, n - 1)
        return i, tc - self._tk[i]

    def evaluate(self, t: ArrayLike, order: int = 0) -> FloatArray:
        """Derivative ``order`` (0..3) at ``t`` (s): scalar → ``(J,)``, ``(M,)`` → ``(M, J)``."""
        if order not in (0, 1, 2, 3):
            raise InvalidInput(f"order must be 0, 1, 2 or 3, got {order!r}")
        arr = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise InvalidInput("t must be finite")
        flat = arr.reshape(-1)
        i, tau = self._locate(flat)
        out = _path.compose(self._profile, self._spoly, self._knots, self._coef, i, tau, order)
        val = out[order]
        return val[0] if arr.ndim == 0 else val.reshape(*arr.shape, -1)

    def sampler(self) -> PathSampler:
        """A per-tick sampler for non-decreasing times (O(1) per call)."""
        return PathSampler(self)

    def to_hermite(self, limits: JointLimits | None = None) -> CubicHermite:
        """Refit as a CubicHermite through the states at the grid times.

        Positions and velocities at every grid time are the composition's exact values. With
        ``limits`` the refit is stretched uniformly (times × c, velocities / c) until
        :func:`~trajectory.check` passes exactly.

        Parameters
        ----------
        limits : JointLimits, optional
            Limits to make the refit pass.

        Returns
        -------
        CubicHermite
        """
        p = self.position(self._tk)
        v = self.velocity(self._tk)
        traj = CubicHermite(self._tk, p, v, joint_names=self._joint_names)
        if limits is None:
            return traj
        return _stretch_until_ok(traj, limits)

    def __repr__(self) -> str:
        return (
            f"PathMotion(joints={self._joint_names}, duration={self.duration:.6g}, "
            f"gridpoints={self._tk.size})"
        )


class PathSampler:
    """Per-tick sampler of a :class:`PathMotion` for non-decreasing times."""

    __slots__ = ("_i", "_last", "_motion")

    def __init__(self, motion: PathMotion) -> None:
        self._motion = motion
        self._i = 0
        self._last = motion._profile.h.size - 1

    def _index(self, t: float) -> int:
        tl = self._motion._tlist
        i = self._i
        if t < tl[i]:
            i = max(bisect.bisect_right(tl, t) - 1, 0)
        else:
            while i < self._last and tl[i + 1] <= t:
                i += 1
        self._i = i
        return i

    def _eval(self, t: float, order: int) -> list[FloatArray]:
        if t != t:
            raise InvalidInput("t must be finite, got nan")
        m = self._motion
        t = min(max(t, m._t0), m.end_time)
        i = self._index(t)
        idx = np.array([i])
        tau = np.array([t - m._tlist[i]])
        out = _path.compose(m._profile, m._spoly, m._knots, m._coef, idx, tau, order)
        return [o[0] for o in out]

    def state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(position, velocity, acceleration)`` at ``t`` (s), each ``(J,)``."""
        p, v, a = self._eval(t, 2)
        return p, v, a

    def position(self, t: float) -> FloatArray:
        """Position at ``t`` (s), rad."""
        return self._eval(t, 0)[0]

    def velocity(self, t: float) -> FloatArray:
        """Velocity at ``t`` (s), rad/s."""
        return self._eval(t, 1)[1]

    def acceleration(self, t: float) -> FloatArray:
        """Acceleration at ``t`` (s), rad/s²."""
        return self._eval(t, 2)[2]


# --------------------------------------------------------------------------------------------
# retime
# --------------------------------------------------------------------------------------------


def retime(
    traj: CubicHermite,
    limits: JointLimits,
    mode: str = "knots",
    *,
    jerk: bool = False,
    continuity: str = "c1",
    gridpoints: int = 500,
    start_speed: float = 0.0,
    end_speed: float = 0.0,
    solver: str = "highs",
    cache: SolverCache | None = None,
    grid: str = "uniform",
) -> RetimeResult:
    """The fastest timing of ``traj`` within ``limits`` (see the module notes).

    Parameters
    ----------
    traj : CubicHermite
        Input trajectory: its waypoints (mode ``"knots"``) or its geometric path (mode
        ``"path"``).
    limits : JointLimits
        Joint limits; ``limits.jerk`` is required with ``jerk=True`` (and ignored otherwise).
    mode : {"knots", "path"}
        Minimum-time knot times, or time-optimal speed along the fixed path.
    jerk : bool
        Also limit jerk.
    continuity : {"c1", "c2"}
        Mode ``"knots"`` only: keep the knot velocity directions (``"c1"``) or re-solve a C2
        spline (``"c2"``).
    gridpoints : int
        Mode ``"path"`` only: number of grid points (at least the number of distinct knots;
        every knot is a grid point).
    start_speed, end_speed : float
        Mode ``"path"`` only: path speed ṡ at the ends, ≥ 0 (1 keeps the input's velocity
        there; the default 0 starts and ends at rest).
    solver : str
        Mode ``"path"`` only: casadi conic plugin for the LP (``"highs"``, ``"clp"``,
        ``"qpoases"``, ``"cbc"``).
    cache : SolverCache, optional
        Where built casadi problems are kept and looked up by shape (default
        :data:`DEFAULT_CACHE`).
    grid : {"uniform", "adaptive"}
        Mode ``"path"`` only: grid points spread by segment duration (default), or denser
        where the path bends hard (its acceleration time scale): a shorter result on the same
        number of points (measured at 500: −0.04% on the anchors problem, −0.02% on 7 joints ×
        30 waypoints) for 10–15% more simplex iterations.

    Returns
    -------
    RetimeResult

    Raises
    ------
    InvalidInput
        Bad arguments; ``jerk=True`` without a jerk limit; mode ``"path"`` with ``jerk=True`` on
        a path whose acceleration jumps at knots (use ``tangents="c2"``).
    Infeasible
        No timing meets the limits (a waypoint outside the position limits, a boundary speed
        too fast, a failed LP/NLP); ``status`` and ``binding`` say which.
    """
    if not isinstance(traj, CubicHermite):
        raise InvalidInput(f"traj must be a CubicHermite, got {type(traj).__name__}")
    if not isinstance(limits, JointLimits):
        raise InvalidInput(f"limits must be a JointLimits, got {type(limits).__name__}")
    if mode not in MODES:
        raise InvalidInput(f"mode must be one of {list(MODES)}, got {mode!r}")
    if continuity not in _CONTINUITY:
        raise InvalidInput(f"continuity must be one of {list(_CONTINUITY)}, got {continuity!r}")
    if not isinstance(jerk, bool):
        raise InvalidInput(f"jerk must be True or False, got {jerk!r}")
    if jerk and limits.jerk is None:
        raise InvalidInput("jerk=True needs limits with a jerk limit (JointLimits(..., jerk=...))")
    report = check(traj, limits)  # validates joint count and names
    if cache is None:
        cache = DEFAULT_CACHE
    elif not isinstance(cache, SolverCache):
        raise InvalidInput(f"cache must be a SolverCache, got {type(cache).__name__}")
    if grid not in _GRIDS:
        raise InvalidInput(f"grid must be one of {list(_GRIDS)}, got {grid!r}")
    eff = limits if jerk else _without_jerk(limits)
    if mode == "knots":
        return _retime_knots(traj, eff, continuity, cache)
    return _retime_path(traj, eff, gridpoints, start_speed, end_speed, solver, cache, report, grid)


def _without_jerk(limits: JointLimits) -> JointLimits:
    if limits.jerk is None:
        return limits
    return JointLimits(
        limits.position, limits.velocity, limits.acceleration, joint_names=limits.joint_names
    )


def _dynamic_ratio(traj: CubicHermite, limits: JointLimits) -> tuple[float, float]:
    """``(max(r_v, sqrt(r_a), cbrt(r_j)), r_position)`` from the exact check."""
    report = check(traj, limits)
    need = 0.0
    pos = 0.0
    for e in report.entries:
        if e.quantity is Quantity.POSITION:
            pos = max(pos, e.ratio)
        elif e.quantity is Quantity.VELOCITY:
            need = max(need, e.ratio)
        elif e.quantity is Quantity.ACCELERATION:
            need = max(need, float(np.sqrt(e.ratio)))
        else:
            need = max(need, float(np.cbrt(e.ratio)))
    return need, pos


def _stretch_until_ok(traj: CubicHermite, limits: JointLimits) -> CubicHermite:
    """Uniform time stretch (times × c about the start, velocities / c) until check passes.

    Boundary velocities scale too (exact for rest-to-rest; otherwise they change by the
    factor, which is tiny when the input was nearly feasible).
    """
    out = traj
    for _ in range(60):
        need, _pos = _dynamic_ratio(out, limits)
        if check(out, limits).ok or need <= 1.0:
            return out
        c = need * (1.0 + 1e-12) if need < 1.0 + 1e-6 else need * (1.0 + 1e-9)
        t0 = out.times[0]
        out = CubicHermite(
            t0 + (out.times - t0) * c,
            out.positions,
            out.velocities / c,
            joint_names=out.joint_names,
        )
    return out


# ----------------------------------------------------------------------------- mode 1


def _retime_knots(
    traj: CubicHermite, limits: JointLimits, continuity: str, cache: SolverCache
) -> RetimeResult:
    t_start = _time.perf_counter()
    times, pos, vel = traj.times, traj.positions, traj.velocities
    names = traj.joint_names
    outside = (pos < limits.lower) | (pos > limits.upper)
    if outside.any():
        k, j = (int(x) for x in np.argwhere(outside)[0])
        raise Infeasible(
            f"waypoint {k} of joint {names[j]!r} = {float(pos[k, j]):.6g} rad is outside its "
            f"position limits [{float(limits.lower[j])}, {float(limits.upper[j])}]",
            status="position_limit",
            binding=(f"{names[j]} position at waypoint {k}",),
        )
    # Distinct knots (a zero-length segment repeats its waypoint: it stays zero-length).
    first = np.flatnonzero(np.concatenate(([True], np.diff(times) > 0)))
    group = np.cumsum(np.concatenate(([True], np.diff(times) > 0))) - 1
    if first.size < 2:
        stats = SolverStats(0, _time.perf_counter() - t_start, "nothing to do", "none")
        return RetimeResult(traj, traj.duration, stats, "knots")
    p_u, v_u = pos[first], vel[first]
    t_u = times[first]

    def build(durations: FloatArray, velocities: FloatArray) -> CubicHermite:
        t_new = times[0] + np.concatenate(([0.0], np.cumsum(durations)))
        return CubicHermite(t_new[group], pos, velocities[group], joint_names=names)

    durations0 = np.diff(t_u)
    v_init = compute_tangents(t_u, p_u, "c2", v_u[0], v_u[-1]) if continuity == "c2" else v_u.copy()
    guess = build(durations0, v_init)
    # Make the initial guess feasible: stretch uniformly (c2: re-solve velocities each time).
    for _ in range(60):
        need, _pos = _dynamic_ratio(guess, limits)
        if need <= 1.0 + 1e-9:
            break
        durations0 = durations0 * need * (1.0 + 1e-9)
        if continuity == "c2":
            t_s = np.concatenate(([0.0], np.cumsum(durations0)))
            v_init = compute_tangents(t_s, p_u, "c2", v_u[0], v_u[-1])
        else:
            v_init = v_init.copy()
            v_init[1:-1] /= need * (1.0 + 1e-9)
        guess = build(durations0, v_init)
    report = check(guess, limits)
    if not report.ok:
        w = report.worst()
        if w.quantity is Quantity.POSITION and continuity == "c2":
            text = (
                f"continuity='c2': the C2 spline through the waypoints leaves the position "
                f"limits of joint {w.joint!r} (ratio {w.ratio:.6g} at t={w.time:.6g} s) and a "
                "time stretch does not change its path; use continuity='c1' (keeps the input's "
                "tangents) or move the waypoints away from the limits"
            )
        else:
            text = (
                f"no feasible initial timing: {w.joint} {w.quantity.value} ratio {w.ratio:.6g} "
                f"at t={w.time:.6g} s"
            )
        raise Infeasible(text, status="infeasible_start", binding=_binding(guess, limits))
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
    best = guess
    stretch = 1.0
    iterations = 0
    if p_u.shape[0] == 2:
        # A single segment: both knot velocities are fixed, only its duration is free.
        sol = None
        status = "single segment (bisection on check)"
        best = _single_segment(guess, limits)
    else:
        force = np.zeros((p_u.shape[0] - 1, p_u.shape[1]), dtype=bool)
        for _round in range(3):
            sol = solve_knots(problem, force, cache=cache)
            status = sol.status
            iterations += sol.iterations
            if not sol.success:
                break
            cand = build(sol.durations, sol.velocities)
            need, pos_ratio = _dynamic_ratio(cand, limits)
            if pos_ratio > 1.0 + 1e-9:
                # The hull rows were off where the initial guess's hull was outside: impose
                # them on the segments that left the limits and solve again.
                ext = segment_extrema(cand, limits)
                leave = ext.position[_group_segments(group)] > 1.0 + 1e-12
                if not (leave & ~force).any():
                    break
                force |= leave
                continue
            if need <= 1.0 + 1e-3:
                fixed = _stretch_until_ok(cand, limits)
                if check(fixed, limits).ok and fixed.duration <= guess.duration:
                    stretch = fixed.duration / cand.duration if cand.duration > 0 else 1.0
                    best = fixed
            break
    if best is guess and sol is not None:
        status = f"fallback: {status}"
    stats = SolverStats(
        iterations=iterations,
        solve_time=_time.perf_counter() - t_start,
        status=status,
        solver="ipopt",
        stretch=stretch,
    )
    return RetimeResult(best, best.duration, stats, "knots")


def _group_segments(group: NDArray[np.intp]) -> NDArray[np.intp]:
    """Indices of the positive-length segments of the expanded trajectory (one per distinct
    knot interval), given the distinct-knot index ``group`` of every knot."""
    return np.flatnonzero(np.diff(group) > 0)


def _single_segment(guess: CubicHermite, limits: JointLimits) -> CubicHermite:
    """One segment with fixed end velocities: shrink its duration by bisection on check()."""
    t0 = guess.times[0]

    def make(duration: float) -> CubicHermite:
        return CubicHermite(
            [t0, t0 + duration], guess.positions, guess.velocities, joint_names=guess.joint_names
        )

    hi = guess.duration
    lo = 0.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if mid > 0 and check(make(mid), limits).ok:
            hi = mid
        else:
            lo = mid
    return make(hi)


def _binding(traj: CubicHermite, limits: JointLimits) -> tuple[str, ...]:
    return tuple(
        f"{e.joint} {e.quantity.value} at t={e.time:.6g}" for e in check(traj, limits).violations
    )


# ----------------------------------------------------------------------------- mode 2


def _retime_path(
    traj: CubicHermite,
    limits: JointLimits,
    gridpoints: int,
    start_speed: float,
    end_speed: float,
    solver: str,
    cache: SolverCache,
    report: LimitReport,
    grid: str = "uniform",
) -> RetimeResult:
    t_start = _time.perf_counter()
    names = traj.joint_names
    if solver not in _LP_SOLVERS:
        raise InvalidInput(f"solver must be one of {list(_LP_SOLVERS)}, got {solver!r}")
    for label, value in (("start_speed", start_speed), ("end_speed", end_speed)):
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
            raise InvalidInput(f"{label} must be a finite number >= 0, got {value!r}")
    pos_bad = [e for e in report.violations if e.quantity is Quantity.POSITION]
    if pos_bad:
        e = pos_bad[0]
        raise Infeasible(
            f"the path leaves the position limits of joint {e.joint!r} at s={e.time:.6g} "
            f"({e.value:.6g} rad, limit {e.limit:.6g}); no speed along it can fix that",
            status="position_limit",
            binding=(f"{e.joint} position at s={e.time:.6g}",),
        )
    keep = np.flatnonzero(np.diff(traj.times) > 0)
    if keep.size == 0:
        stats = SolverStats(0, _time.perf_counter() - t_start, "nothing to do", "none")
        return RetimeResult(traj, traj.duration, stats, "path")
    knots = np.concatenate((traj.times[keep], traj.times[-1:]))
    coef = np.ascontiguousarray(traj.coefficients()[keep])
    if not isinstance(gridpoints, (int, np.integer)) or gridpoints < knots.size:
        raise InvalidInput(
            f"gridpoints must be an integer >= the number of distinct knots ({knots.size}), "
            f"got {gridpoints!r}"
        )
    vmax = np.asarray(limits.velocity, dtype=float)
    amax = np.asarray(limits.acceleration, dtype=float)
    if limits.jerk is not None:
        _path.require_c2(knots, coef, names)
    lp = _path.solve_path_lp(
        knots,
        coef,
        vmax,
        amax,
        gridpoints=int(gridpoints),
        start_speed=float(start_speed),
        end_speed=float(end_speed),
        solver=solver,
        joint_names=names,
        cache=cache,
        grid=grid,
    )
    sol = lp
    if limits.jerk is not None:
        sol = _path.solve_path_jerk(
            knots,
            coef,
            vmax,
            amax,
            np.asarray(limits.jerk, dtype=float),
            lp,
            start_speed=float(start_speed),
            end_speed=float(end_speed),
            joint_names=names,
            cache=cache,
        )
    motion = PathMotion(sol.profile, knots, coef, names, traj.start_time)
    stats = SolverStats(
        iterations=sol.iterations,
        solve_time=_time.perf_counter() - t_start,
        status=sol.status,
        solver=sol.solver,
        stretch=sol.slowdown,
    )
    return RetimeResult(motion, motion.duration, stats, "path")
