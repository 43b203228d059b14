"""The jerk-limited profile along a path: an IPOPT NLP on top of the velocity/acceleration one.

With a jerk limit, ``s(t)`` becomes a cubic in ``t`` on each interval with continuous ``ṡ`` and
``s̈`` (multiple shooting: node states ``ṡ_i``, ``s̈_i`` and interval durations ``h_i``), solved by
IPOPT from the velocity/acceleration profile. Velocity and acceleration are imposed at the
nodes and at every interval's time midpoint, jerk at both ends of every interval (one-sided
``q'''``), and acceleration and jerk also at fractions of the first and last interval (where
``q' = 0`` at rest hides the state from the node rows). The node, midpoint and jerk rows hold
``tuning.JERK_SLOTS`` joints per node or interval, the tightest there (chosen from the starting
profile, then re-chosen from the solution if a joint left out exceeds its limit; see
:class:`_JerkRows`): the slots are data, so the NLP is still built once per shape, and IPOPT's
linear systems shrink by about ``J / 2``. The result is checked on
``tuning.JERK_CHECK_SUBSAMPLES`` sub-samples per interval and slowed uniformly by the factor
needed (jerk scales by ``1/c³``). Every row belongs to one element (a grid interval, a node,
or the inside of the first or last interval), a small casadi function whose Jacobian and
Hessian are derived once and scattered into IPOPT's matrices (:mod:`.elements`); casadi never
differentiates the whole NLP.

Rules: continuous ``q̈`` needs a C2 path; a path whose acceleration jumps at knots is refused
(:func:`require_c2`) before anything is built.
"""

from __future__ import annotations

import functools
import time as _time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajectory.errors import Infeasible, PathNotC2
from trajectory.retime import tuning
from trajectory.retime.cache import SolverCache
from trajectory.retime.elements import map_element, rows_in_order, sparse
from trajectory.retime.profile import (
    PathProfile,
    PathSolution,
    dense_factor,
    poly_derivs,
    s_polynomials,
    slow_down,
)

__all__ = ["require_c2", "solve_path_jerk"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


def _interval_function(n_slots: int) -> Any:
    """The rows of one grid interval as a casadi function ``(z, q)``.

    ``z = (ṡ_a, ṡ_b, s̈_a, s̈_b, h)`` (its two nodes' states and its duration); ``q = (Δs,
    q' q'' q''' at its start (``n_slots`` each), the same at its end, vmid, m1, m2 (``n_slots``
    each))``. Rows: the two continuity equations, the jerk at its start and at its end (per
    slot), the velocity (tightest joint) and the acceleration (per slot) at its time midpoint.
    """
    import casadi as ca  # lazy: importing trajectory must stay light

    k = n_slots
    z, q = ca.SX.sym("z", 5), ca.SX.sym("q", 8 * k + 2)
    sd_a, sd_b, a_a, a_b, h = ca.vertsplit(z)
    ds, vmid = q[0], q[6 * k + 1]
    p1s, p2s, p3s, p1e, p2e, p3e = (q[1 + i * k : 1 + (i + 1) * k] for i in range(6))
    m1, m2 = q[6 * k + 2 : 7 * k + 2], q[7 * k + 2 :]
    e1 = sd_b - sd_a - 0.5 * (a_a + a_b) * h
    e2 = ds - sd_a * h - (2.0 * a_a + a_b) * h * h / 6.0
    jk = (a_b - a_a) / h
    jerk_s = p3s * sd_a * sd_a * sd_a + 3.0 * p2s * sd_a * a_a + p1s * jk
    jerk_e = p3e * sd_b * sd_b * sd_b + 3.0 * p2e * sd_b * a_b + p1e * jk
    # At the interval's time midpoint, with the path derivatives taken where the LP profile is
    # at that time (parameters).
    sd_m = sd_a + (3.0 * a_a + a_b) * h / 8.0
    sdd_m = 0.5 * (a_a + a_b)
    acc_mid = m1 * sdd_m + m2 * sd_m * sd_m
    out = ca.vertcat(e1, e2, jerk_s, jerk_e, vmid * sd_m, acc_mid)
    return ca.Function("hermite_jerk_interval", [z, q], [out])


def _node_function(n_slots: int) -> Any:
    """The acceleration rows of one node, ``z = (ṡ, s̈)``, ``q = (q', q'')`` (per slot)."""
    import casadi as ca  # lazy: importing trajectory must stay light

    z, q = ca.SX.sym("z", 2), ca.SX.sym("q", 2 * n_slots)
    sd, sdd = ca.vertsplit(z)
    out = q[:n_slots] * sdd + q[n_slots:] * sd * sd
    return ca.Function("hermite_jerk_node", [z, q], [out])


def _end_function(n_joints: int) -> Any:
    """Acceleration and jerk of every joint inside the first or last interval, at ``τ = h f``
    for each ``f`` in ``tuning.END_FRACTIONS`` (per fraction: the ``n_joints`` accelerations,
    then the jerks), with the path evaluated exactly at ``s(τ)``; ``z`` as for
    :func:`_interval_function`, ``q = (the segment's power-basis coefficients, 4 x n_joints by
    joint, s_i minus its knot)``. There ``q' = 0`` at rest hides ``ṡ``, ``s̈`` from the node
    rows."""
    import casadi as ca  # lazy: importing trajectory must stay light

    z, q = ca.SX.sym("z", 5), ca.SX.sym("q", 4 * n_joints + 1)
    sd_a, _sd_b, a_a, a_b, h = ca.vertsplit(z)
    cf = ca.reshape(q[: 4 * n_joints], 4, n_joints)
    off = q[4 * n_joints]
    jj = (a_b - a_a) / h
    rows = []
    for f in tuning.END_FRACTIONS:
        tau = f * h
        u = off + sd_a * tau + a_a * tau * tau / 2 + jj * tau * tau * tau / 6
        v_s = sd_a + a_a * tau + jj * tau * tau / 2
        a_s = a_a + jj * tau
        d1 = cf[1, :] + u * (2 * cf[2, :] + 3 * u * cf[3, :])
        d2 = 2 * cf[2, :] + 6 * u * cf[3, :]
        d3 = 6 * cf[3, :]
        rows.append((d1 * a_s + d2 * v_s * v_s).T)  # bounded by ±amax
        rows.append((d3 * v_s**3 + 3 * d2 * v_s * a_s + d1 * jj).T)  # by ±jmax
    return ca.Function("hermite_jerk_end", [z, q], [ca.vertcat(*rows)])


def _jerk_tables(
    n: int, k: int, n_joints: int
) -> tuple[int, int, list[tuple[tuple[IntArray, IntArray], IntArray]]]:
    """The jerk NLP's sizes ``(n_x, n_p)`` and, per element function (intervals, nodes, the
    first and last interval's inside), the index tables of its ``z`` and ``q`` into ``(x, p)``
    and the place in ``g`` of each of its rows (see :func:`.elements.map_element`).

    ``x = [ṡ (N+1), s̈ (N+1), h (N)]``; ``p = [Δs (N), q', q'' at the nodes ((N+1) x k by
    slot), q', q'', q''' at the interval starts, the same at the ends (N x k by slot each),
    vmid (N), m1, m2 (N x k by slot each), the first interval's coefficients (4 x J by joint)
    and offset, the same for the last]``; ``g = [continuity (2N), node acceleration ((N+1) x k
    by slot), jerk at the starts, at the ends (N x k by slot each), midpoint velocity (N),
    midpoint acceleration (N x k by slot), inside the first and the last interval]``.
    """
    n_x = 3 * n + 2
    i = np.arange(n)
    slots = np.arange(k)[:, None]
    interval_z = np.array([i, i + 1, n + 1 + i, n + 2 + i, 2 * n + 2 + i])
    p_node = n_x + n  # q' at the nodes, then q''
    p_ends = p_node + 2 * (n + 1) * k  # the six interval-end blocks
    p_vmid = p_ends + 6 * n * k
    p_mid = p_vmid + n  # m1, then m2
    p_end = p_mid + 2 * n * k  # the first and last interval's coefficients and offset
    n_end = 4 * n_joints + 1
    n_p = p_end + 2 * n_end - n_x
    interval_q = np.concatenate(
        (
            (n_x + i)[None, :],
            *(p_ends + b * n * k + slots * n + i for b in range(6)),
            (p_vmid + i)[None, :],
            *(p_mid + b * n * k + slots * n + i for b in range(2)),
        )
    )
    g_node = 2 * n
    g_jerk = g_node + (n + 1) * k
    g_mid = g_jerk + 2 * n * k  # velocity, then acceleration
    g_end = g_mid + n + n * k
    interval_rows = np.concatenate(
        (
            i[None, :],
            (n + i)[None, :],
            *(g_jerk + b * n * k + slots * n + i for b in range(2)),
            (g_mid + i)[None, :],
            g_mid + n + slots * n + i,
        )
    )
    node = np.arange(n + 1)
    node_z = np.array([node, n + 1 + node])
    node_q = np.concatenate([p_node + b * (n + 1) * k + slots * (n + 1) + node for b in range(2)])
    node_rows = g_node + slots * (n + 1) + node
    ends = np.array([0, n - 1])
    n_end_rows = 2 * n_joints * len(tuning.END_FRACTIONS)
    end_q = p_end + np.arange(n_end)[:, None] + n_end * np.arange(2)[None, :]
    end_rows = g_end + np.arange(n_end_rows)[:, None] + n_end_rows * np.arange(2)[None, :]
    return (
        n_x,
        n_p,
        [
            ((interval_z, interval_q), interval_rows),
            ((node_z, node_q), node_rows),
            ((interval_z[:, ends], end_q), end_rows),
        ],
    )


def _build_jerk_solver(n_int: int, n_slots: int, n_joints: int) -> Any:
    """IPOPT NLP of the jerk-limited profile for ``n_int`` intervals (cached by the caller).

    Variables, parameters and rows as in :func:`_jerk_tables`; ``s(t)`` is cubic on each
    interval with jerk ``(s̈_{i+1} − s̈_i) / h_i``; which joint fills a slot is data (see
    :class:`_JerkRows`). Every row belongs to one element (a grid interval, a node, or the
    inside of the first or last interval): the rows' Jacobian and Hessian are the elements'
    own, scattered by index tables (:func:`.elements.map_element`) and handed to IPOPT as
    ``jac_g`` and ``hess_lag``.
    """
    import casadi as ca  # lazy: importing trajectory must stay light

    n_x, n_p, tables = _jerk_tables(n_int, n_slots, n_joints)
    functions = [_interval_function(n_slots), _node_function(n_slots), _end_function(n_joints)]
    n_g = sum(rows.size for _t, rows in tables)
    x, p = ca.MX.sym("x", n_x), ca.MX.sym("p", n_p)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
    ext = ca.vertcat(x, p, ca.MX(1.0))
    parts = [
        map_element(f, ext, t, rows, lam_g, n_x)
        for f, (t, rows) in zip(functions, tables, strict=True)
    ]
    g = rows_in_order(parts)
    opts: dict[str, Any] = {
        "ipopt": dict(tuning.JERK_IPOPT),
        "print_time": False,
        "error_on_fail": False,
        # x and IPOPT's own multipliers are read, never lam_p: no gradient function to build
        "calc_lam_p": False,
        "no_nlp_grad": True,
        "jac_g": ca.Function("nlp_jac_g", [x, p], [g, sparse((n_g, n_x), [q.jac for q in parts])]),
        # f (the total duration) is linear: the Lagrangian's Hessian is the rows' alone
        "hess_lag": ca.Function(
            "nlp_hess_l", [x, p, lam_f, lam_g], [sparse((n_x, n_x), [q.hess for q in parts])]
        ),
    }
    nlp = {"x": x, "p": p, "f": ca.sum1(x[2 * n_int + 2 :]), "g": g}
    return ca.nlpsol(f"hermite_path_jerk_{n_int}x{n_slots}", "ipopt", nlp, opts)


def require_c2(knots: FloatArray, coef: FloatArray, joint_names: tuple[str, ...]) -> None:
    """Raise PathNotC2 if the path's acceleration jumps at an interior knot."""
    if knots.size < 3:
        return
    h = np.diff(knots)
    left = 2.0 * coef[:-1, 2] + 6.0 * coef[:-1, 3] * h[:-1, None]  # q'' at the end of seg k
    right = 2.0 * coef[1:, 2]  # q'' at the start of seg k+1
    jump = np.abs(left - right)
    scale = max(float(np.max(np.abs(coef[:, 2]))) * 2.0, 1e-12)
    bad = jump > tuning.C2_JUMP_TOL * scale
    if bad.any():
        k, j = (int(x) for x in np.argwhere(bad)[0])
        raise PathNotC2(
            f"a jerk limit along the path needs a C2 path, but the path acceleration of joint "
            f"{joint_names[j]!r} jumps by {float(jump[k, j]):.6g} at knot {k + 1} "
            f"(s = {float(knots[k + 1]):.6g}); plan the path with tangents='c2' "
            "(trajectory.plan(..., tangents='c2')), retime with mode='knots', continuity='c2', "
            "or pass jerk=False to leave jerk unlimited",
            argument="traj",
        )


class _JerkRows:
    """Every joint's path derivatives for the jerk NLP rows, and the joints in the slots.

    The row families (acceleration at the nodes, jerk at both ends of every interval,
    acceleration at every interval's time midpoint) hold ``k`` joints per node or interval in
    the NLP, not all ``J``: the ``k`` whose rows are largest at the current point (the LP
    profile first, then the NLP solution). This shrinks IPOPT's linear systems by about
    ``J / k``. A joint left out that exceeds its limit at the solution triggers another solve
    with the slots re-filled there; the dense check and uniform stretch afterwards guarantee
    the limits in every case.

    Parameters
    ----------
    node : tuple of ndarray, each (N+1, J)
        ``q'``, ``q''`` at the nodes over the acceleration limits.
    start, end : tuple of ndarray, each (N, J)
        ``q'``, ``q''``, ``q'''`` one-sided at the start / end of every interval over the jerk
        limits.
    mid : tuple of ndarray, each (N, J)
        ``q'``, ``q''`` at every interval's time midpoint over the acceleration limits.
    """

    def __init__(
        self,
        node: tuple[FloatArray, FloatArray],
        start: tuple[FloatArray, FloatArray, FloatArray],
        end: tuple[FloatArray, FloatArray, FloatArray],
        mid: tuple[FloatArray, FloatArray],
    ) -> None:
        self._node, self._start, self._end, self._mid = node, start, end, mid
        self._chosen: list[NDArray[np.intp]] = []

    def values(self, x: FloatArray, bound: bool = False) -> list[FloatArray]:
        """Rows of every joint at ``x`` over the limits: node acc, jerk start, jerk end, mid acc.

        With ``bound`` each jerk term counts with its magnitude and the path jerk ``s⃛`` is the
        largest of the nearest few intervals (a guess for an initial point whose ``s⃛`` is
        rough, like the LP profile's).
        """
        n = self._start[0].shape[0]
        sd, sdd, h = x[: n + 1, None], x[n + 1 : 2 * n + 2, None], x[2 * n + 2 :, None]
        sa, sb, aa, ab = sd[:-1], sd[1:], sdd[:-1], sdd[1:]
        jk = (ab - aa) / h
        if bound:
            near = np.abs(jk[:, 0])
            for shift in range(1, tuning.JERK_WINDOW + 1):
                near = np.maximum(near, np.roll(np.abs(jk[:, 0]), shift))
                near = np.maximum(near, np.roll(np.abs(jk[:, 0]), -shift))
            p1, p2, p3, e1, e2, e3 = (np.abs(a) for a in (*self._start, *self._end))
            ua, ub, va, vb = np.abs(sa), np.abs(sb), np.abs(aa), np.abs(ab)
            exact = self.values(x)
            jb = near[:, None]
            return [
                exact[0],
                p3 * ua**3 + 3.0 * p2 * ua * va + p1 * jb,
                e3 * ub**3 + 3.0 * e2 * ub * vb + e1 * jb,
                exact[3],
            ]
        p1, p2, p3 = self._start
        e1, e2, e3 = self._end
        sd_m = sa + (3.0 * aa + ab) * h / 8.0
        sdd_m = 0.5 * (aa + ab)
        return [
            self._node[0] * sdd + self._node[1] * sd * sd,
            p3 * sa**3 + 3.0 * p2 * sa * aa + p1 * jk,
            e3 * sb**3 + 3.0 * e2 * sb * ab + e1 * jk,
            self._mid[0] * sdd_m + self._mid[1] * sd_m * sd_m,
        ]

    def select(
        self, x: FloatArray, k: int, bound: bool = False
    ) -> tuple[list[FloatArray], list[FloatArray], list[FloatArray]]:
        """Slot parameters (column-major) of the ``k`` largest rows per node/interval at ``x``.

        Returns the node acceleration, the jerk (start then end) and the midpoint acceleration
        parameters, in the NLP's order. ``bound``: rank by :meth:`values` ``(x, bound=True)``.
        """
        vals = self.values(x, bound)
        self._chosen = [np.argsort(-np.abs(v), axis=1)[:, :k] for v in vals]
        c_node, c_start, c_end, c_mid = self._chosen

        def take(arrays: tuple[FloatArray, ...], chosen: NDArray[np.intp]) -> list[FloatArray]:
            return [np.take_along_axis(a, chosen, axis=1).T.reshape(-1) for a in arrays]

        return (
            take(self._node, c_node),
            take(self._start, c_start) + take(self._end, c_end),
            take(self._mid, c_mid),
        )

    def worst_unselected(self, x: FloatArray) -> float:
        """Largest row at ``x`` (over its limit) among the joints outside the slots."""
        worst = 0.0
        for v, chosen in zip(self.values(x), self._chosen, strict=True):
            a = np.abs(v)
            np.put_along_axis(a, chosen, 0.0, axis=1)
            worst = max(worst, float(np.max(a)))
        return worst


def solve_path_jerk(
    knots: FloatArray,
    coef: FloatArray,
    vmax: FloatArray,
    amax: FloatArray,
    jmax: FloatArray,
    start: PathSolution,
    *,
    start_speed: float,
    end_speed: float,
    cache: SolverCache,
) -> PathSolution:
    """Jerk-limited time-optimal profile, from the velocity/acceleration profile ``start``.

    Same grid; the NLP of this shape is looked up in ``cache`` (built on a miss).

    Returns
    -------
    PathSolution
        With a ``jerk_profile`` PathProfile (``sdd`` are node values).

    Raises
    ------
    Infeasible
        IPOPT did not converge to a feasible point.
    """
    t0 = _time.perf_counter()
    prof = start.profile
    n = prof.s.size - 1
    n_j = coef.shape[2]
    k_slots = min(n_j, tuning.JERK_SLOTS)
    solver = cache.get(
        ("path_jerk", n, k_slots, n_j), functools.partial(_build_jerk_solver, n, k_slots, n_j)
    )
    setup = _JerkSetup(knots, coef, vmax, amax, jmax, prof, start_speed, end_speed, k_slots)
    x = setup.x0
    iterations = 0
    status = ""
    lam_x = np.zeros(x.size)
    lam_g = np.zeros(setup.lbg.size)
    for _round in range(tuning.JERK_ROUNDS):
        # Fill the slots with the joints whose rows are largest at the current point.
        sol = solver(
            x0=x,
            p=setup.parameters(x, first=_round == 0),
            lbx=setup.lbx,
            ubx=setup.ubx,
            lbg=setup.lbg,
            ubg=setup.ubg,
            lam_x0=lam_x,
            lam_g0=lam_g,
        )
        stats = solver.stats()
        status = str(stats.get("return_status", ""))
        iterations += int(stats.get("iter_count", 0))
        ok = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
        x = np.asarray(sol["x"]).reshape(-1)
        lam_x = np.asarray(sol["lam_x"]).reshape(-1)
        lam_g = np.asarray(sol["lam_g"]).reshape(-1)
        if not ok or not np.all(np.isfinite(x)):
            raise Infeasible(
                f"jerk-limited path NLP did not converge: {status}; try fewer gridpoints or a "
                "larger jerk limit",
                status=status,
                binding=("jerk",),
            )
        if k_slots == n_j or setup.rows.worst_unselected(x) <= 1.0 + tuning.JERK_SLOT_TOL:
            break
    profile = PathProfile(
        s=prof.s,
        segment=prof.segment,
        sd=np.maximum(x[: n + 1], 0.0),
        sdd=x[n + 1 : 2 * n + 2],
        h=x[2 * n + 2 :],
        jerk_profile=True,
    )
    subsamples = tuning.JERK_CHECK_SUBSAMPLES
    c = max(1.0, dense_factor(profile, knots, coef, vmax, amax, jmax, subsamples))
    return PathSolution(
        profile=slow_down(profile, c),
        iterations=iterations,
        solve_time=_time.perf_counter() - t0 + start.solve_time,
        status=status,
        solver=f"{start.solver}+ipopt",
        slowdown=c,
    )


class _JerkSetup:
    """The jerk NLP's start point, variable and row bounds, and slot parameters on one grid."""

    def __init__(
        self,
        knots: FloatArray,
        coef: FloatArray,
        vmax: FloatArray,
        amax: FloatArray,
        jmax: FloatArray,
        prof: PathProfile,
        start_speed: float,
        end_speed: float,
        k_slots: int,
    ) -> None:
        s, segment = prof.s, prof.segment
        n = s.size - 1
        self._k = k_slots
        self._ds = ds = np.diff(s)
        base = knots[segment]
        st = poly_derivs(coef, segment, s[:-1] - base)
        en = poly_derivs(coef, segment, s[1:] - base)
        node1 = np.concatenate((st[1], en[1][-1:]))
        node2 = np.concatenate((st[2], en[2][-1:]))
        # Where the starting profile is at the time midpoint of each interval (fraction of Δs).
        sp = s_polynomials(prof)
        half = 0.5 * prof.h
        lam_mid = np.clip(half * (sp[:, 1] + half * sp[:, 2]) / ds, 0.0, 1.0)
        mid = poly_derivs(coef, segment, s[:-1] + lam_mid * ds - base)
        self.rows = _JerkRows(
            node=(node1 / amax, node2 / amax),
            start=(st[1] / jmax, st[2] / jmax, st[3] / jmax),
            end=(en[1] / jmax, en[2] / jmax, en[3] / jmax),
            mid=(mid[1] / amax, mid[2] / amax),
        )
        self._vmid = [np.max(np.abs(mid[1]) / vmax, axis=1)]
        self._inner: list[FloatArray] = []
        for i in (0, n - 1):
            # Raw coefficients: these rows are bounded by the limits themselves (lbg/ubg below),
            # alternating acceleration and jerk per fraction.
            k = int(segment[i])
            self._inner += [coef[k].T.reshape(-1), np.array([s[i] - knots[k]])]
        # Initial guess: node accelerations as averages of the adjacent intervals.
        a_lp = prof.sdd
        sdd0 = np.concatenate(([a_lp[0]], 0.5 * (a_lp[:-1] + a_lp[1:]), [a_lp[-1]]))
        self.x0 = np.concatenate((prof.sd, sdd0, prof.h))
        with np.errstate(divide="ignore"):
            ub_sd = np.min(vmax / np.abs(node1), axis=1)
        ub_sd = np.minimum(ub_sd, tuning.SPEED_CAP)
        min_h = tuning.JERK_MIN_H_SHARE * prof.h
        self.lbx = np.concatenate((np.zeros(n + 1), np.full(n + 1, -np.inf), min_h))
        self.ubx = np.concatenate((ub_sd, np.full(n + 1, np.inf), np.full(n, np.inf)))
        self.lbx[0] = self.ubx[0] = start_speed
        self.lbx[n] = self.ubx[n] = end_speed
        n_eq = 2 * n
        n_ineq = (n + 1) * k_slots + 2 * n * k_slots
        inner_lim = np.tile(np.concatenate((amax, jmax)), 2 * len(tuning.END_FRACTIONS))
        self.lbg = np.concatenate(
            (
                np.zeros(n_eq),
                -np.ones(n_ineq),
                np.full(n, -np.inf),
                -np.ones(n * k_slots),
                -inner_lim,
            )
        )
        self.ubg = np.concatenate(
            (np.zeros(n_eq), np.ones(n_ineq), np.ones(n), np.ones(n * k_slots), inner_lim)
        )

    def parameters(self, x: FloatArray, first: bool) -> FloatArray:
        """The NLP's parameters with the slots filled by the tightest joints at ``x``."""
        node_p, jerk_p, mid_p = self.rows.select(x, self._k, bound=first)
        return np.concatenate([self._ds, *node_p, *jerk_p, *self._vmid, *mid_p, *self._inner])
