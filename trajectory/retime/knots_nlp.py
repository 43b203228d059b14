"""The knot-time NLP: minimum segment durations with exact closed-form limits per cubic.

The classic formulation (Lin, Chang & Luh 1983) on cubic Hermite segments: the waypoints stay,
the variables are the segment durations ``T_k``, and the limits hold *exactly* because a cubic's
extrema on a segment are known in closed form. One casadi NLP (IPOPT, exact Hessian) is built
per problem shape and cached; repeated solves of the same shape pay only the solve. Every row
belongs to one element, a segment and joint (or, for ``"c2"``, an interior knot and joint): one
small function mapped over the elements, so the problem is banded. IPOPT's Jacobian and Hessian
are that function's own, derived once on it and scattered into place by index tables; casadi
never differentiates the whole NLP, which would cost more than a solve at every new shape.

Knot velocities
---------------
- ``"c1"`` keeps the *direction* of every interior knot velocity of the input (the joint-space
  vector ``v_k``) and optimizes one non-negative speed factor per interior knot:
  ``v_k = σ_k · v_k^input``. Joints that are still at a knot stay still there (monotone tangents
  keep their zero velocity at each joint's extrema); knots that stop stay stopped. The first and
  last knot velocities are kept exactly as given. ``σ = 1`` with the input's durations is the
  input itself, which is the initial guess.
- ``"c2"`` re-solves the velocities from the durations: the C2 condition at every interior knot
  (acceleration continuous), the first and last velocity clamped to the input's. Jerk is then
  constant per segment and continuous acceleration makes a jerk limit physically meaningful.

Exact limits per segment (``Δ = p1 − p0``, duration ``T``, knot velocities ``v0, v1``)
--------------------------------------------------------------------------------------
- acceleration is linear in time: ``a(0) = (6Δ − T(4v0 + 2v1)) / T²``, ``a(T) = (−6Δ + T(2v0 +
  4v1)) / T²``; both ends bounded.
- jerk is constant: ``(12(p0 − p1) + 6T(v0 + v1)) / T³`` bounded.
- every row is divided by its limit, so IPOPT's feasibility tolerance is relative (a short
  segment is held as tightly as a long one; rows multiplied out by ``T²`` let tiny segments
  through with percent-level violations).
- velocity is the quadratic with Bernstein coefficients ``v0, m, v1`` where
  ``m = 3Δ/T − v0 − v1``. ``V − v(u) ≥ 0`` on ``[0, 1]`` holds iff ``V − v0 ≥ 0``,
  ``V − v1 ≥ 0`` and ``V − m ≥ −√((V − v0)(V − v1))`` (substitute ``x = u/(1 − u)`` in the
  Bernstein form: a quadratic ``g0 + 2 g1 x + g2 x²`` is non-negative on ``x ≥ 0`` iff
  ``g0, g2 ≥ 0`` and ``g1 ≥ −√(g0 g2)``). The square root is not smooth where a knot velocity is
  at its limit, so a slack ``w ≥ 0`` per segment, joint and side carries it exactly and
  smoothly: ``w ≥ m − V`` and ``w² ≤ (V − v0)(V − v1)`` (a rotated second-order cone). Same for
  the lower side with ``V + v``. Nothing is sampled.
- position, ``"c1"``: the Bézier control points ``p0 + T v0 / 3`` and ``p1 − T v1 / 3`` stay
  within the position limits (the convex-hull property makes this sufficient). This is
  conservative, so it is only imposed on segments whose initial guess satisfies it; the result
  is verified by the exact :func:`trajectory.check` in any case.
- position, ``"c2"`` (the durations shape the spline, so the limits must be in the problem):
  exact. With Bézier control points ``P0..P3`` and ``F_k = U − P_k`` (upper limit ``U``; ``P_k −
  L`` for the lower), the cubic ``U − p(u)`` is non-negative on ``[0, 1]`` iff (Lukács) it is
  ``u S1(u) + (1 − u) S2(u)`` with ``S1, S2`` non-negative quadratics; in the Bernstein basis
  that is: some ``b, e`` with ``a = 3 F1 − 2 e >= 0``, ``g = 3 F2 − 2 b >= 0``,
  ``a F3 >= b²`` and ``F0 g >= e²`` (two variables and four smooth rows per segment, joint and
  side; ``F0, F3 >= 0`` are the waypoints). Nothing is sampled and nothing is conservative.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajectory.retime import tuning
from trajectory.retime.cache import SolverCache
from trajectory.retime.elements import block_rows, map_element, pairs, rows_in_order, sparse

__all__ = ["KnotProblem", "KnotSolution", "solve_knots"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class KnotProblem:
    """One mode-1 problem on distinct knots (no zero-length segments).

    Attributes
    ----------
    positions : ndarray, shape (K, J)
        Waypoints, rad.
    durations : ndarray, shape (K-1,)
        Feasible initial durations, s.
    velocities : ndarray, shape (K, J)
        Initial knot velocities (consistent with ``durations``), rad/s. For ``"c1"`` their
        interior directions are kept; for both the first and last rows are kept.
    vmax, amax : ndarray, shape (J,)
        Velocity and acceleration limits.
    jmax : ndarray, shape (J,) or None
        Jerk limits, or None for no jerk constraint.
    lower, upper : ndarray, shape (J,)
        Position limits, rad.
    continuity : str
        ``"c1"`` or ``"c2"``.
    """

    positions: FloatArray
    durations: FloatArray
    velocities: FloatArray
    vmax: FloatArray
    amax: FloatArray
    jmax: FloatArray | None
    lower: FloatArray
    upper: FloatArray
    continuity: str


@dataclass(frozen=True)
class KnotSolution:
    """Durations and knot velocities found by :func:`solve_knots`, with solver statistics."""

    durations: FloatArray
    velocities: FloatArray
    iterations: int
    solve_time: float
    status: str
    success: bool


_SEGMENT_ROWS = (
    "acc0",
    "acc1",
    "jerk",
    "vel_up_lin",
    "vel_up_cone",
    "vel_lo_lin",
    "vel_lo_cone",
    "hull0",
    "hull1",
)
_POSITION_ROWS = tuple(f"pos_{side}_{r}" for side in ("up", "lo") for r in ("a", "g", "ac", "dg"))
# An element is one segment and joint (or, for "c2", one interior knot and joint): its rows are
# a casadi function of the element's variables z and parameters q, named here in order. a0, a1
# are the two knots' shape variables (c2: the knot velocity; c1: the knot's speed factor, or 1
# at the first and last knot) and the knot velocity is a · d (c1: d the input's velocity; c2: 1).
_SEGMENT_VARS = ("T", "a0", "a1", "w_up", "w_lo")
_POSITION_VARS = ("b_up", "e_up", "b_lo", "e_lo")
_SEGMENT_PARAMS = ("d0", "d1", "p0", "p1", "vmax", "amax", "jmax", "lower", "upper")
_KNOT_VARS = ("Ta", "Tb", "va", "vk", "vb")
_KNOT_PARAMS = ("pa", "pk", "pb", "amax")


def _row_names(jerk: bool, exact_position: bool) -> list[str]:
    """The rows one segment has: no jerk row without a jerk limit, no hull rows under the
    exact position rows (a row that is never bounded still costs IPOPT a slack and a
    multiplier per segment and joint)."""
    names = [n for n in _SEGMENT_ROWS if jerk or n != "jerk"]
    if exact_position:
        names = [n for n in names if not n.startswith("hull")] + list(_POSITION_ROWS)
    return names


def _segment_function(jerk: bool, exact_position: bool) -> Any:
    """The rows of one segment and joint (a vector in :func:`_row_names` order) as a casadi
    function ``(z, q)`` (:data:`_SEGMENT_VARS`, :data:`_POSITION_VARS` under the exact position
    rows, :data:`_SEGMENT_PARAMS`)."""
    import casadi as ca  # lazy: importing trajectory must stay light

    z_names = _SEGMENT_VARS + (_POSITION_VARS if exact_position else ())
    z, q = ca.SX.sym("z", len(z_names)), ca.SX.sym("q", len(_SEGMENT_PARAMS))
    var = dict(zip(z_names, ca.vertsplit(z), strict=True))
    par = dict(zip(_SEGMENT_PARAMS, ca.vertsplit(q), strict=True))
    t, w_up, w_lo = var["T"], var["w_up"], var["w_lo"]
    v0, v1 = var["a0"] * par["d0"], var["a1"] * par["d1"]
    p0, p1, vm, am, jm = (par[n] for n in ("p0", "p1", "vmax", "amax", "jmax"))
    dp = p1 - p0
    # Every row is normalized by its limit (relative, so short segments are as exact as long
    # ones); T > 0 is a variable bound.
    inv = 1.0 / t
    mid = 3 * dp * inv - (v0 + v1)  # Bernstein middle coefficient m of the velocity
    hull = (p0, p0 + t * v0 / 3, p1 - t * v1 / 3, p1)  # the Bézier control points
    rows = {
        "acc0": (6 * dp * inv - (4 * v0 + 2 * v1)) * inv / am,  # a(0) / amax
        "acc1": (-6 * dp * inv + (2 * v0 + 4 * v1)) * inv / am,  # a(T) / amax
        "jerk": (-12 * dp * inv + 6 * (v0 + v1)) * inv * inv / jm,  # jerk / jmax
        # w_up >= m - V;   w_up² <= (V - v0)(V - v1)      (both over V resp. V²)
        "vel_up_lin": (w_up - mid + vm) / vm,
        "vel_up_cone": ((vm - v0) * (vm - v1) - w_up * w_up) / (vm * vm),
        # w_lo >= -m - V;  w_lo² <= (V + v0)(V + v1)
        "vel_lo_lin": (w_lo + mid + vm) / vm,
        "vel_lo_cone": ((vm + v0) * (vm + v1) - w_lo * w_lo) / (vm * vm),
        "hull0": hull[1],
        "hull1": hull[2],
    }
    if exact_position:
        lower, upper = par["lower"], par["upper"]
        span = upper - lower
        for side in ("up", "lo"):
            b_s, e_s = var[f"b_{side}"], var[f"e_{side}"]
            f0, f1, f2, f3 = (
                (upper - h for h in hull) if side == "up" else (h - lower for h in hull)
            )
            a_s = 3 * f1 - 2 * e_s
            g_s = 3 * f2 - 2 * b_s
            rows[f"pos_{side}_a"] = a_s / span
            rows[f"pos_{side}_g"] = g_s / span
            rows[f"pos_{side}_ac"] = (a_s * f3 - b_s * b_s) / (span * span)
            rows[f"pos_{side}_dg"] = (f0 * g_s - e_s * e_s) / (span * span)
    out = ca.vertcat(*(rows[n] for n in _row_names(jerk, exact_position)))
    return ca.Function("hermite_knot_segment", [z, q], [out])


def _knot_function() -> Any:
    """The C2 condition at one interior knot and joint, a(T) of segment k-1 = a(0) of k, as a
    casadi function ``(z, q)`` (:data:`_KNOT_VARS`, :data:`_KNOT_PARAMS`)."""
    import casadi as ca  # lazy: importing trajectory must stay light

    z, q = ca.SX.sym("z", len(_KNOT_VARS)), ca.SX.sym("q", len(_KNOT_PARAMS))
    ta, tb, va, vk, vb = ca.vertsplit(z)
    pa, pk, pb, am = ca.vertsplit(q)
    da, db = pk - pa, pb - pk
    ia, ib = 1.0 / ta, 1.0 / tb
    # 2 v_{k-1}/T_{k-1} + 4 v_k (1/T_{k-1} + 1/T_k) + 2 v_{k+1}/T_k
    #     - 6 Δ_{k-1}/T_{k-1}² - 6 Δ_k/T_k² = 0   (over amax).
    c2 = (2 * va * ia + 4 * vk * (ia + ib) + 2 * vb * ib - 6 * da * ia * ia - 6 * db * ib * ib) / am
    return ca.Function("hermite_knot_c2", [z, q], [c2])


def _index_tables(
    n_k: int, n_j: int, continuity: str
) -> tuple[int, int, list[tuple[NDArray[np.intp], NDArray[np.intp]]]]:
    """The NLP's sizes ``(n_x, n_p)`` and, per element function (the segments; c2: then the
    interior knots), where each element's ``z`` and ``q`` are in the vector ``(x, p, 1)``:
    index tables of shape ``(len(z), n)`` and ``(len(q), n)`` for ``n`` elements.

    ``x`` is ``[T (K-1), shape (c1: σ, K-2; c2: v, (K-2) x J by joint), w_up, w_lo (c2: then
    b_up, e_up, b_lo, e_lo), each (K-1) x J by joint]``; ``p`` is ``[positions, input
    velocities (K x J by joint), vmax, amax, jmax, lower, upper (J each)]``. Segment element
    ``s`` is segment ``s mod (K-1)`` of joint ``s div (K-1)``; knot element ``s`` is interior
    knot ``1 + s mod (K-2)`` of joint ``s div (K-2)``.
    """
    exact = continuity == "c2"
    n_seg = n_k - 1
    n_shape = (n_k - 2) * (n_j if exact else 1)
    n_x = n_seg + n_shape + (6 if exact else 2) * n_seg * n_j
    n_p = 2 * n_k * n_j + 5 * n_j
    one = n_x + n_p  # the constant 1 after x and p

    def pos(knot: Any, j: Any) -> Any:
        return n_x + j * n_k + knot

    def v_in(knot: Any, j: Any) -> Any:
        return n_x + n_k * n_j + j * n_k + knot

    def limit(i: int, j: Any) -> Any:  # i: vmax, amax, jmax, lower, upper
        return n_x + 2 * n_k * n_j + i * n_j + j

    def shape(knot: Any, j: Any) -> Any:  # a knot's shape variable (or its fixed value)
        inner = (knot > 0) & (knot < n_k - 1)
        if exact:
            return np.where(inner, n_seg + j * (n_k - 2) + knot - 1, v_in(knot, j))
        return np.where(inner, n_seg + knot - 1, one)

    j, k = pairs(n_j, np.arange(n_seg))
    blocks = [n_seg + n_shape + b * n_seg * n_j + j * n_seg + k for b in range(6 if exact else 2)]
    seg_z = [k, shape(k, j), shape(k + 1, j), *blocks]
    d = [np.full_like(k, one)] * 2 if exact else [v_in(k, j), v_in(k + 1, j)]
    seg_q = [*d, pos(k, j), pos(k + 1, j), *(limit(i, j) for i in range(5))]
    tables = [(np.array(seg_z), np.array(seg_q))]
    if exact:
        j, i = pairs(n_j, np.arange(1, n_k - 1))
        knot_z = [i - 1, i, shape(i - 1, j), shape(i, j), shape(i + 1, j)]
        knot_q = [pos(i - 1, j), pos(i, j), pos(i + 1, j), limit(1, j)]
        tables.append((np.array(knot_z), np.array(knot_q)))
    return n_x, n_p, tables


def _build_solver(
    n_knots: int, n_joints: int, continuity: str, jerk: bool
) -> tuple[Any, dict[str, slice]]:
    """Build the casadi NLP of one shape (cached by the caller). Returns it and g's layout.

    The rows and their derivatives are the elements' (:func:`.elements.map_element`), handed
    to IPOPT as ``jac_g`` and ``hess_lag``: nothing is differentiated at the size of the NLP.
    """
    import casadi as ca  # lazy: importing trajectory must stay light

    exact = continuity == "c2"
    n_x, n_p, tables = _index_tables(n_knots, n_joints, continuity)
    functions = [_segment_function(jerk, exact)] + ([_knot_function()] if exact else [])
    sizes = [f.size1_out(0) * t[0].shape[1] for f, t in zip(functions, tables, strict=True)]
    row0 = [int(r) for r in np.cumsum([0, *sizes])]
    x, p = ca.MX.sym("x", n_x), ca.MX.sym("p", n_p)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", row0[-1])
    ext = ca.vertcat(x, p, ca.MX(1.0))
    parts = [
        map_element(f, ext, t, block_rows(r0, f.size1_out(0), t[0].shape[1]), lam_g, n_x)
        for f, t, r0 in zip(functions, tables, row0, strict=False)
    ]
    g = rows_in_order(parts)
    n_elements = tables[0][0].shape[1]
    layout = {
        name: slice(r * n_elements, (r + 1) * n_elements)
        for r, name in enumerate(_row_names(jerk, exact))
    }
    if exact:
        layout["c2"] = slice(row0[1], row0[2])
    opts: dict[str, Any] = {
        "ipopt": dict(tuning.KNOT_IPOPT),
        "print_time": False,
        "error_on_fail": False,
        # only x is read: no multipliers after the solve, so no gradient function to build
        "calc_lam_p": False,
        "no_nlp_grad": True,
        "jac_g": ca.Function(
            "nlp_jac_g", [x, p], [g, sparse((row0[-1], n_x), [q.jac for q in parts])]
        ),
        # f (the total duration) is linear: the Lagrangian's Hessian is the rows' alone
        "hess_lag": ca.Function(
            "nlp_hess_l", [x, p, lam_f, lam_g], [sparse((n_x, n_x), [q.hess for q in parts])]
        ),
    }
    nlp = {"x": x, "p": p, "f": ca.sum1(x[: n_knots - 1]), "g": g}
    solver = ca.nlpsol(f"hermite_knots_{continuity}_{n_knots}x{n_joints}", "ipopt", nlp, opts)
    return solver, layout


def _slack_guess(g0: FloatArray, g1: FloatArray, g2: FloatArray) -> FloatArray:
    """A slack within ``[max(0, -g1), sqrt(g0 g2)]`` when possible (the midpoint)."""
    lo = np.maximum(0.0, -g1)
    hi = np.sqrt(np.maximum(g0 * g2, 0.0))
    return np.where(hi >= lo, 0.5 * (lo + hi), lo)


def solve_knots(
    problem: KnotProblem,
    force_hull: NDArray[np.bool_] | None = None,
    *,
    cache: SolverCache,
) -> KnotSolution:
    """Solve one knot-time problem (see the module notes); never raises for solver failures.

    Parameters
    ----------
    problem : KnotProblem
        The problem.
    force_hull : ndarray of bool, shape (K-1, J), optional
        Segments and joints whose position hull rows are imposed even where the initial guess
        violates them (the caller's second round after a position violation).
    cache : SolverCache
        Where the NLP of this shape is looked up (built on a miss), key
        ``("knots", K, J, continuity)``, with ``"jerk"`` appended under a jerk limit.

    Returns
    -------
    KnotSolution
        ``success`` False when IPOPT did not converge (the caller falls back).
    """
    t_start = _time.perf_counter()
    pos = problem.positions
    n_k, n_j = pos.shape
    n_seg = n_k - 1
    jerk = problem.jmax is not None
    key: tuple[object, ...] = ("knots", n_k, n_j, problem.continuity) + (("jerk",) if jerk else ())
    solver, layout = cache.get(key, lambda: _build_solver(n_k, n_j, problem.continuity, jerk))
    v_init = problem.velocities
    # Without a jerk limit the NLP has no jerk rows; its jmax parameter is unused.
    jmax = problem.jmax if problem.jmax is not None else np.ones(n_j)
    # The exact position rows hold within IPOPT's tolerance: aim a hair inside the limits (at
    # most as far as the waypoints allow), so the result passes the exact check.
    margin = tuning.POSITION_MARGIN * (problem.upper - problem.lower)
    lower = problem.lower + np.minimum(margin, np.min(pos, axis=0) - problem.lower)
    upper = problem.upper - np.minimum(margin, problem.upper - np.max(pos, axis=0))
    params = np.concatenate(
        (pos.T.reshape(-1), v_init.T.reshape(-1), problem.vmax, problem.amax, jmax, lower, upper)
    )
    x0, lbx, ubx = _start_and_bounds(problem)
    lbg, ubg = _row_bounds(problem, layout, force_hull)
    sol = solver(x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    x = np.asarray(sol["x"]).reshape(-1)
    durations = x[:n_seg]
    vel = v_init.copy()
    if problem.continuity == "c1":
        sigma = x[n_seg : n_seg + n_k - 2]
        vel[1:-1] = sigma[:, None] * v_init[1:-1]
    else:
        vel[1:-1] = x[n_seg : n_seg + (n_k - 2) * n_j].reshape(n_j, n_k - 2).T
    status = str(stats.get("return_status", ""))
    success = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
    return KnotSolution(
        durations=durations,
        velocities=vel,
        iterations=int(stats.get("iter_count", 0)),
        solve_time=_time.perf_counter() - t_start,
        status=status,
        success=success and bool(np.all(np.isfinite(x))),
    )


def _start_and_bounds(problem: KnotProblem) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The NLP's start point (the problem's feasible guess) and variable bounds."""
    pos, v_init = problem.positions, problem.velocities
    n_k, n_j = pos.shape
    n_seg = n_k - 1
    t0 = problem.durations
    lbt = np.full(n_seg, tuning.MIN_DURATION_SHARE * float(t0.sum()))
    ubt = np.full(n_seg, np.inf)
    if problem.continuity == "c1":
        norm = np.abs(v_init[1:-1])
        with np.errstate(divide="ignore"):
            cap = np.min(np.where(norm > 0, problem.vmax / norm, np.inf), axis=1)
        cap = np.where(np.isfinite(cap), cap, 0.0)  # a stopped knot stays stopped
        lb_shape = np.zeros(n_k - 2)
        ub_shape = cap
        x_shape0 = np.minimum(np.ones(n_k - 2), cap)
    else:
        x_shape0 = v_init[1:-1].T.reshape(-1)
        vm = np.broadcast_to(problem.vmax, (n_k - 2, n_j))
        lb_shape = (-vm).T.reshape(-1)
        ub_shape = vm.T.reshape(-1)
    v0, v1 = v_init[:-1], v_init[1:]
    dp = np.diff(pos, axis=0)
    vmx = problem.vmax
    mid = 3 * dp / t0[:, None] - v0 - v1
    w_up0 = _slack_guess(vmx - v0, vmx - mid, vmx - v1)
    w_lo0 = _slack_guess(vmx + v0, vmx + mid, vmx + v1)
    x0 = np.concatenate((t0, x_shape0, w_up0.T.reshape(-1), w_lo0.T.reshape(-1)))
    lbx = np.concatenate((lbt, lb_shape, np.zeros(2 * n_seg * n_j)))
    ubx = np.concatenate((ubt, ub_shape, np.full(2 * n_seg * n_j, np.inf)))
    if problem.continuity == "c2":
        # The Lukács multipliers start at 0 (feasible where the Bézier hull is inside).
        n_pos = 4 * n_seg * n_j
        x0 = np.concatenate((x0, np.zeros(n_pos)))
        lbx = np.concatenate((lbx, np.full(n_pos, -np.inf)))
        ubx = np.concatenate((ubx, np.full(n_pos, np.inf)))
    return x0, lbx, ubx


def _row_bounds(
    problem: KnotProblem, layout: dict[str, slice], force_hull: NDArray[np.bool_] | None
) -> tuple[FloatArray, FloatArray]:
    """Row bounds: limits ±1; c1: hull rows where they hold."""
    pos, t0, v_init = problem.positions, problem.durations, problem.velocities
    n_g = max(sl.stop for sl in layout.values())
    lbg = np.zeros(n_g)
    ubg = np.full(n_g, np.inf)
    for name in ("acc0", "acc1", "jerk"):
        if name in layout:  # no jerk rows without a jerk limit
            lbg[layout[name]] = -1.0
            ubg[layout[name]] = 1.0
    if problem.continuity == "c2":
        # Exact position rows (all >= 0, the lbg/ubg defaults); no hull rows.
        lbg[layout["c2"]] = 0.0
        ubg[layout["c2"]] = 0.0
        return lbg, ubg
    # Position hull rows: imposed where the initial guess satisfies them.
    for name, point in (
        ("hull0", pos[:-1] + t0[:, None] * v_init[:-1] / 3),
        ("hull1", pos[1:] - t0[:, None] * v_init[1:] / 3),
    ):
        ok = (point >= problem.lower) & (point <= problem.upper)
        if force_hull is not None:
            ok = ok | force_hull
        lbg[layout[name]] = np.where(ok, problem.lower, -np.inf).T.reshape(-1)
        ubg[layout[name]] = np.where(ok, problem.upper, np.inf).T.reshape(-1)
    return lbg, ubg
