"""The ``"c1"`` knot-time problem by a primal-dual barrier method whose steps cost O(K).

The problem is :mod:`trajectory.retime.knots_nlp`'s ``"c1"`` NLP, row for row: variables the
segment durations ``T_k``, one speed factor ``σ_k`` per interior knot (``v_k = σ_k v_k^input``,
``0 <= σ_k <= cap_k``) and the velocity slacks ``w`` of every segment, joint and side; rows the
exact acceleration, jerk and velocity rows of each cubic (closed form, derivatives written out
here) and the Bézier hull rows where the initial guess meets them strictly.

Structure: segment ``k``'s rows involve only its core ``(σ_k, T_k, σ_{k+1})`` and its own
slacks, each slack only one joint's rows. So the Newton system is an arrowhead per segment
chained through the ``σ``: eliminating the slacks (diagonal), then each ``T_k``, leaves a
symmetric tridiagonal system in ``σ``; every pivot positive is exactly "the Hessian is positive
definite" (otherwise it is shifted by a multiple of the identity). Numpy over segments and
joints, no per-problem construction, so a first call costs what a later one does.

Method: IPOPT's monotone barrier strategy on ``Σ T_k / T̄ − μ Σ log c_i`` from a strictly
feasible start (the caller's feasible guess stretched by ``1 + tuning.IPM_START_STRETCH``:
times up, velocities down, the Bézier hull points unchanged), primal-dual Hessian
``Σ (λ_i / c_i) ∇c_i ∇c_iᵀ − λ_i ∇²c_i``, ``μ`` lowered when the barrier problem's error is
below ``tuning.IPM_CENTRED μ``; the bounds ``0 < σ < cap`` are rows like the others (with
multipliers). Every iterate stays feasible; the line search gives each segment its own step
length (:func:`_segment_line_search`) and each multiplier its own fraction to the boundary.
Newton steps are taken on ``log T`` and, for a rising ``σ`` of at least
``tuning.IPM_LOG_SPEED_FROM``, on ``log σ`` (:func:`_in_logs`: a segment many times faster
than its start then lies along a straight line), and a segment whose last step was cut
short gets its Hessian diagonal damped (Levenberg-Marquardt per segment,
``tuning.IPM_DAMP_*``).

Rules: never raises for solver trouble: ``success`` False (start not strictly feasible, no
positive definite system, iteration limit) and the caller falls back.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajectory.retime import tuning
from trajectory.retime.banded import tridiagonal_pd
from trajectory.retime.knots_nlp import KnotProblem, KnotSolution

__all__ = ["solve_knots_c1"]

FloatArray = NDArray[np.float64]


def solve_knots_c1(problem: KnotProblem) -> KnotSolution:
    """Solve the ``"c1"`` knot-time problem (see the module notes); never raises for solver
    failures (``success`` False: the caller falls back)."""
    t_start = _time.perf_counter()
    v_in = problem.velocities
    c = 1.0 + tuning.IPM_START_STRETCH
    norm = np.abs(v_in)
    with np.errstate(divide="ignore"):
        cap = np.min(np.where(norm > 0, problem.vmax / norm, np.inf), axis=1)
    free = np.isfinite(cap)
    free[[0, -1]] = False
    barrier = _Barrier(problem, free, np.where(free, cap, 1.0))
    sigma = np.where(free, 1.0 / c, 0.0)
    sigma[[0, -1]] = 1.0
    u = _start(problem, problem.durations * c, sigma)
    sigma, u, iterations, ok, status = _barrier_loop(sigma, u, barrier)
    vel = sigma[:, None] * v_in
    vel[[0, -1]] = v_in[[0, -1]]
    return KnotSolution(
        durations=u[:, 0].copy(),
        velocities=vel,
        iterations=iterations,
        solve_time=_time.perf_counter() - t_start,
        status=status,
        success=ok and bool(np.all(np.isfinite(u)) and np.all(np.isfinite(sigma))),
    )


class _Rows:
    """The problem's constants per segment and joint, ``(K − 1, J)`` each."""

    def __init__(self, problem: KnotProblem, t_total: float) -> None:
        pos, v_in = problem.positions, problem.velocities
        n_seg, n_j = pos.shape[0] - 1, pos.shape[1]
        self.dp = np.diff(pos, axis=0)
        self.d0, self.d1 = v_in[:-1], v_in[1:]
        self.vm = np.broadcast_to(problem.vmax, (n_seg, n_j))
        self.am = np.broadcast_to(problem.amax, (n_seg, n_j))
        self.jm = None if problem.jmax is None else np.broadcast_to(problem.jmax, (n_seg, n_j))
        span = problem.upper - problem.lower
        # Hull rows (scaled by the range) where the guess's control points meet them strictly;
        # a control point on a limit that cannot move (zero velocity) needs no row.
        h1 = pos[:-1] + problem.durations[:, None] * self.d0 / 3
        h2 = pos[1:] - problem.durations[:, None] * self.d1 / 3
        moving0, moving1 = self.d0 != 0, self.d1 != 0
        self.hull = (
            ((h1 > problem.lower) & moving0, (pos[:-1] - problem.lower) / span, self.d0 / span, 0),
            ((h1 < problem.upper) & moving0, (problem.upper - pos[:-1]) / span, -self.d0 / span, 0),
            ((h2 > problem.lower) & moving1, (pos[1:] - problem.lower) / span, -self.d1 / span, 1),
            ((h2 < problem.upper) & moving1, (problem.upper - pos[1:]) / span, self.d1 / span, 1),
        )
        self.tmin = tuning.MIN_DURATION_SHARE * t_total


@dataclass
class _Row:
    """One family of rows ``c > 0``, ``(n_seg, J)`` or ``(n_seg, 1)``, with its derivatives on
    the segment's core ``(σ_k, T_k, σ_{k+1})`` (``grad``; ``hess`` sparse, keys ``i <= j``) and,
    for velocity rows, on the slacks ``w[:, cols]`` (``c_w``, ``c_ww``; no slack-core second
    derivatives)."""

    c: FloatArray
    grad: tuple[Any, Any, Any] = (0.0, 0.0, 0.0)
    hess: dict[tuple[int, int], Any] = field(default_factory=dict)
    cols: slice | None = None
    c_w: Any = 0.0
    c_ww: Any = 0.0


def _rows_at(rows: _Rows, sigma: FloatArray, u: FloatArray, derivs: bool) -> list[_Row]:
    """Every row family at ``(sigma, u)`` (with derivatives when ``derivs``)."""
    n_j = rows.dp.shape[1]
    t = u[:, :1]
    r = 1.0 / t
    a, b = sigma[:-1, None], sigma[1:, None]
    d0, d1, dp = rows.d0, rows.d1, rows.dp
    powers = [np.ones_like(r), r, r * r, r**3, r**4, r**5]
    out: list[_Row] = []
    # X = (kd Δ r^n + (ka a d0 + kb b d1) r^(n−1)) / lim within ±1: acceleration at both ends
    # (n = 2) and jerk (n = 3).
    kinds = [(2, 6.0, -4.0, -2.0, rows.am), (2, -6.0, 2.0, 4.0, rows.am)]
    if rows.jm is not None:
        kinds.append((3, -12.0, 6.0, 6.0, rows.jm))
    for n, kd, ka, kb, lim in kinds:
        lin = ka * a * d0 + kb * b * d1
        x = (kd * dp * powers[n] + lin * powers[n - 1]) / lim
        if not derivs:
            out += [_Row(1 - x), _Row(1 + x)]
            continue
        x_a = ka * d0 * powers[n - 1] / lim
        x_b = kb * d1 * powers[n - 1] / lim
        x_t = (-n * kd * dp * powers[n + 1] - (n - 1) * lin * powers[n]) / lim
        x_tt = (n * (n + 1) * kd * dp * powers[n + 2] + (n - 1) * n * lin * powers[n + 1]) / lim
        x_at = -(n - 1) * ka * d0 * powers[n] / lim
        x_bt = -(n - 1) * kb * d1 * powers[n] / lim
        for sign in (-1.0, 1.0):  # 1 − X > 0 and 1 + X > 0
            out.append(
                _Row(
                    1 + sign * x,
                    (sign * x_a, sign * x_t, sign * x_b),
                    {(1, 1): sign * x_tt, (0, 1): sign * x_at, (1, 2): sign * x_bt},
                )
            )
    inv_v = 1.0 / rows.vm
    inv_v2 = inv_v * inv_v
    mid = 3 * dp * r - a * d0 - b * d1
    mid_t, mid_tt = -3 * dp * powers[2], 6 * dp * powers[3]
    for s, cols in ((-1.0, slice(0, n_j)), (1.0, slice(n_j, 2 * n_j))):
        w = u[:, 1:][:, cols]
        ga, gb = rows.vm + s * a * d0, rows.vm + s * b * d1
        lin_row = (w + s * mid + rows.vm) * inv_v  # w >= −s m − V (s = −1: the upper side)
        cone = (ga * gb - w * w) * inv_v2  # w² <= (V + s v0)(V + s v1)
        if not derivs:
            out += [_Row(lin_row), _Row(cone), _Row(w * inv_v)]
            continue
        out.append(
            _Row(
                lin_row,
                (-s * d0 * inv_v, s * mid_t * inv_v, -s * d1 * inv_v),
                {(1, 1): s * mid_tt * inv_v},
                cols,
                inv_v,
            )
        )
        out.append(
            _Row(
                cone,
                (s * d0 * gb * inv_v2, 0.0, s * d1 * ga * inv_v2),
                {(0, 2): d0 * d1 * inv_v2},
                cols,
                -2 * w * inv_v2,
                -2 * inv_v2,
            )
        )
        out.append(_Row(w * inv_v, cols=cols, c_w=inv_v))
    out.append(_Row(t - rows.tmin, (0.0, 1.0, 0.0)) if derivs else _Row(t - rows.tmin))
    for mask, base, slope, side in rows.hull:
        sig = a if side == 0 else b
        c = np.where(mask, base + t * sig * slope / 3, 1.0)
        if not derivs:
            out.append(_Row(c))
            continue
        m = mask * slope / 3
        if side == 0:
            out.append(_Row(c, (m * t, m * sig, 0.0), {(0, 1): m}))
        else:
            out.append(_Row(c, (0.0, m * sig, m * t), {(1, 2): m}))
    return out


def _in_logs(
    row: _Row,
    scales: tuple[FloatArray, FloatArray, FloatArray],
    logs: tuple[FloatArray, FloatArray, FloatArray],
) -> _Row:
    """The row's derivatives on ``(log σ_k, log T_k, log σ_{k+1})`` instead of ``(σ_k, T_k,
    σ_{k+1})``: the chain rule ``∂/∂log x = x ∂/∂x``, ``∂²/∂log x² = x² ∂²/∂x² + x ∂/∂x``;
    ``scales`` are ``(σ_k, T_k, σ_{k+1})``, ``(K − 1, 1)`` each.

    Why logs: the rows go as ``1 / T^n`` and as ``σ / T`` (a cubic retimed by a factor ``c``
    is the same curve at knot speeds ``σ / c``), so in logs a segment whose optimum is many
    times faster than its start lies along a straight line (``log T`` down, both ``log σ``
    up by as much), where Newton's model holds and a step goes the whole way; in ``(σ, T)``
    that valley is the curve ``σ T`` constant, and the steps crawl along it. ``T`` and the
    free ``σ`` stay positive (as the barrier keeps them anyway)."""
    grad = tuple(g if _is_zero(g) else x * g for g, x in zip(row.grad, scales, strict=True))
    hess: dict[tuple[int, int], Any] = {}
    for (i, j), value in row.hess.items():
        hess[(i, j)] = scales[i] * scales[j] * value
    for i in range(3):
        if not _is_zero(grad[i]):
            extra = grad[i] * logs[i]
            hess[(i, i)] = hess[(i, i)] + extra if (i, i) in hess else extra
    return _Row(row.c, (grad[0], grad[1], grad[2]), hess, row.cols, row.c_w, row.c_ww)


class _Newton:
    """The primal-dual Newton system of the barrier problem at one point: arrowhead blocks per
    segment (core ``(σ_k, T_k, σ_{k+1})`` and its slacks), summed over the rows.

    ``g`` is the barrier gradient ``∇f − μ Σ ∇c / c``, ``lag`` the Lagrangian gradient
    ``∇f − Σ λ ∇c``; the Hessian is ``Σ (λ / c) ∇c ∇cᵀ − λ ∇²c``.
    """

    def __init__(self, n_seg: int, n_w: int) -> None:
        self.g = np.zeros((3, n_seg))
        self.lag = np.zeros((3, n_seg))
        self.h = np.zeros((3, 3, n_seg))
        self.g_w = np.zeros((n_seg, n_w))
        self.lag_w = np.zeros((n_seg, n_w))
        self.h_ww = np.zeros((n_seg, n_w))
        self.h_wc = np.zeros((3, n_seg, n_w))

    def add(self, row: _Row, lam: FloatArray, mu: float) -> None:
        """Add one row family with its multipliers ``lam`` (the shape of ``row.c``); a
        derivative that is the literal ``0.0`` (the row does not depend on that variable)
        adds nothing and is skipped."""
        inv = 1.0 / row.c
        weight = lam * inv
        live = [i for i in range(3) if not _is_zero(row.grad[i])]
        for i in live:
            grad = row.grad[i]
            self.g[i] -= mu * np.sum(grad * inv, axis=1)
            self.lag[i] -= np.sum(grad * lam, axis=1)
            for j in live:
                if j >= i:
                    self.h[i, j] += np.sum(weight * grad * row.grad[j], axis=1)
        for (i, j), second in row.hess.items():
            self.h[i, j] -= np.sum(lam * second, axis=1)
        if row.cols is not None:
            c_w = row.c_w
            self.g_w[:, row.cols] -= mu * c_w * inv
            self.lag_w[:, row.cols] -= lam * c_w
            self.h_ww[:, row.cols] += weight * c_w * c_w - lam * row.c_ww
            for i in live:
                self.h_wc[i][:, row.cols] += weight * row.grad[i] * c_w


def _is_zero(x: Any) -> bool:
    """True for the literal ``0.0`` a row uses for a variable it does not depend on."""
    return isinstance(x, float) and x == 0.0


def _directional(row: _Row, d_s: FloatArray, d_u: FloatArray) -> FloatArray:
    """``∇c · Δ`` of one row family along the step ``(Δσ, Δu)``."""
    core = (d_s[:-1, None], d_u[:, :1], d_s[1:, None])
    out = np.zeros_like(row.c)
    for i in range(3):
        out = out + row.grad[i] * core[i]
    if row.cols is not None:
        out = out + row.c_w * d_u[:, 1:][:, row.cols]
    return out


class _Barrier:
    """The barrier problem ``min Σ T / T̄ − μ Σ log c`` of one problem: values and steps.

    The variables are ``sigma`` ``(K,)`` (fixed where not ``free``; its bounds ``0 < σ < cap``
    are a primal barrier) and ``u`` ``(K − 1, 2 J + 1)``, each segment's ``(T, w_up, w_lo)``.
    """

    def __init__(self, problem: KnotProblem, free: NDArray[np.bool_], cap: FloatArray) -> None:
        self.rows = _Rows(problem, float(np.sum(problem.durations)))
        self.free = free
        self.cap = cap[free]
        self.t_bar = float(np.mean(problem.durations))

    def gaps(self, sigma: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The free knots' ``σ`` and ``cap − σ``."""
        sf = sigma[self.free]
        return sf, self.cap - sf

    def values(self, sigma: FloatArray, u: FloatArray) -> list[FloatArray]:
        """Every row family's values (a trial ``T`` near 0 may overflow: not finite, so the
        line search shortens that segment's step)."""
        with np.errstate(over="ignore", invalid="ignore"):
            return [row.c for row in _rows_at(self.rows, sigma, u, False)]

    def at(self, sigma: FloatArray, u: FloatArray, mu: float) -> float:
        """The barrier function (``inf`` outside the strictly feasible set)."""
        lo, hi = self.gaps(sigma)
        if np.any(lo <= 0) or np.any(hi <= 0):
            return np.inf
        total = -float(np.sum(np.log(lo)) + np.sum(np.log(hi)))
        for c in self.values(sigma, u):
            if not np.all(c > 0):
                return np.inf
            total -= float(np.sum(np.log(c)))
        return float(np.sum(u[:, 0])) / self.t_bar + mu * total

    def per_segment(self, sigma: FloatArray, u: FloatArray, mu: float) -> FloatArray:
        """The barrier function split over the segments (``T_k / T̄ − μ Σ log c`` of segment
        ``k``'s rows, knot ``k``'s bounds with segment ``k``, the last knot's with the last
        segment), ``inf`` where a row is not positive; the terms sum to :meth:`at`."""
        n_seg = u.shape[0]
        logs = np.zeros(n_seg)
        for c in self.values(sigma, u):
            with np.errstate(divide="ignore", invalid="ignore"):
                logs -= np.sum(np.where(c > 0, np.log(np.where(c > 0, c, 1.0)), -np.inf), axis=1)
        lo, hi = self.gaps(sigma)
        knot = np.zeros(sigma.size)
        with np.errstate(divide="ignore", invalid="ignore"):
            knot[self.free] = -np.where((lo > 0) & (hi > 0), np.log(lo) + np.log(hi), -np.inf)
        logs += knot[:-1]
        logs[-1] += knot[-1]
        return u[:, 0] / self.t_bar + mu * logs

    def prepare(
        self,
        sigma: FloatArray,
        u: FloatArray,
        duals: tuple[list[FloatArray], FloatArray],
        rising: NDArray[np.bool_],
        mu: float,
    ) -> _Point:
        """The rows and the Newton system at one point (for :meth:`direction`); ``duals`` the
        rows' multipliers and ``(2, free knots)`` those of ``σ > 0`` and ``σ < cap``.

        Knots whose speed factor is at least ``tuning.IPM_LOG_SPEED_FROM`` and ``rising``
        (their last step raised it) step on ``log σ`` (see :func:`_in_logs`); the others on
        ``σ``: a ``σ`` falling toward 0 is held by the curvature of its bound ``σ > 0``, which
        ``log σ`` takes away."""
        lam, z = duals
        log_s = self.free & (sigma >= tuning.IPM_LOG_SPEED_FROM) & rising
        x = np.where(log_s, sigma, 1.0)
        on = log_s.astype(float)
        scales = (x[:-1, None], u[:, :1], x[1:, None])
        logs = (on[:-1, None], np.ones_like(u[:, :1]), on[1:, None])
        rows = [_in_logs(row, scales, logs) for row in _rows_at(self.rows, sigma, u, True)]
        sys = _Newton(u.shape[0], u.shape[1] - 1)
        for row, la in zip(rows, lam, strict=True):
            sys.add(row, la, mu)
        share = u[:, 0] / self.t_bar  # Σ T / T̄ = Σ exp(log T) / T̄: gradient = Hessian
        sys.g[1] += share
        sys.lag[1] += share
        sys.h[1, 1] += share
        # The bounds 0 < σ < cap as rows c = σ, c = cap − σ (primal-dual, like the others):
        # on σ, or on log σ (the chain rule as in _in_logs).
        lo, hi = self.gaps(sigma)
        on = log_s[self.free]
        xs = x[self.free]
        g_knot, lag_knot, h_knot = (np.zeros(sigma.size) for _ in range(3))
        g_knot[self.free] = xs * mu * (-1.0 / lo + 1.0 / hi)
        lag_knot[self.free] = xs * (z[1] - z[0])
        h_knot[self.free] = xs * xs * (z[0] / lo + z[1] / hi) + on * xs * (z[1] - z[0])
        err = self._error(sys, lag_knot, rows, lam, mu)
        comp = np.abs(np.concatenate((z[0] * lo, z[1] * hi)) - mu)
        err = max(err, float(np.max(comp))) if comp.size else err
        return _Point(rows, sys, g_knot, h_knot, err, log_s, xs)

    def direction(
        self,
        point: _Point,
        sigma: FloatArray,
        duals: tuple[list[FloatArray], FloatArray],
        mu: float,
        shift: float,
        damping: FloatArray,
    ) -> _Step | None:
        """The primal-dual Newton step, the Hessian's diagonal scaled by ``1 + damping`` and
        shifted by ``shift`` (or more, until it is positive definite); None if no shift did."""
        lam, z = duals
        scale = float(max(np.max(np.abs(point.sys.h[1, 1])), 1e-300))
        for _ in range(tuning.IPM_SHIFTS):
            found = _arrowhead_step(
                point.sys, point.g_knot, point.h_knot, self.free, shift, damping
            )
            if found is not None:
                d_s, d_u, slope = found
                d_lam = [
                    mu / row.c - la - la / row.c * _directional(row, d_s, d_u)
                    for row, la in zip(point.rows, lam, strict=True)
                ]
                lo, hi = self.gaps(sigma)
                d_lo = point.knot_scale * d_s[self.free]  # the change of σ, linearized
                d_z = np.stack(
                    (mu / lo - z[0] - z[0] / lo * d_lo, mu / hi - z[1] + z[1] / hi * d_lo)
                )
                return _Step(d_s, d_u, d_lam, d_z, slope, point.log_speed, shift)
            shift = max(1e-12 * scale, 10.0 * shift)
        return None

    def _error(
        self, sys: _Newton, lag_knot: FloatArray, rows: list[_Row], lam: list[FloatArray], mu: float
    ) -> float:
        """The barrier problem's optimality error: Lagrangian gradient and the rows'
        complementarity."""
        lag_sig = np.zeros(lag_knot.size)
        lag_sig[:-1] += sys.lag[0]
        lag_sig[1:] += sys.lag[2]
        lag_sig += lag_knot
        lag_sig[~self.free] = 0.0
        dual = max(
            float(np.max(np.abs(lag_sig))),
            float(np.max(np.abs(sys.lag[1]))),
            float(np.max(np.abs(sys.lag_w))) if sys.lag_w.size else 0.0,
        )
        comp = max(
            float(np.max(np.abs(la * row.c - mu))) for row, la in zip(rows, lam, strict=True)
        )
        return max(dual, comp)


@dataclass(frozen=True)
class _Point:
    """The rows and the Newton system at one point, and its optimality error."""

    rows: list[_Row]
    sys: _Newton
    g_knot: FloatArray
    h_knot: FloatArray
    error: float
    log_speed: NDArray[np.bool_]
    knot_scale: FloatArray  # ∂σ / ∂(the free knots' step variable): σ on log σ, else 1


#: gᵀΔ split: per segment at its first knot, at its second, on its own variables; per knot on
#: its bounds (see _Step.local_slopes).
_Slopes = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


@dataclass(frozen=True)
class _Step:
    """A primal-dual Newton step and what it was computed with."""

    d_sigma: FloatArray
    d_u: FloatArray
    d_lam: list[FloatArray]
    d_z: FloatArray  # (2, free knots): the bounds' multipliers
    slope: _Slopes  # see local_slopes
    log_speed: NDArray[np.bool_]  # the knots whose step is on log σ (the others': on σ)
    shift: float

    def local_slopes(self, lengths: FloatArray) -> FloatArray:
        """The slope of each segment's share of the barrier function (its rows and ``T``,
        its first knot's bounds, the last segment also the last knot's; see
        :meth:`_Barrier.per_segment`) along the step with one length per segment (each
        knot's the smaller of its two segments'); they sum to the whole function's slope."""
        at_a, at_b, own, bound = self.slope
        a_knot = _knot_lengths(lengths)
        out = at_a * a_knot[:-1] + at_b * a_knot[1:] + own * lengths + bound[:-1] * a_knot[:-1]
        out[-1] += bound[-1] * a_knot[-1]
        return out


def _arrowhead_step(
    sys: _Newton,
    g_knot: FloatArray,
    h_knot: FloatArray,
    free: NDArray[np.bool_],
    shift: float,
    damping: FloatArray,
) -> tuple[FloatArray, FloatArray, _Slopes] | None:
    """The Newton step ``(Δσ, Δu, gᵀΔ)`` by block elimination: every slack (a diagonal block
    coupled to its segment's core only), then every ``T_k``, leaves a tridiagonal system in
    ``σ``. None when a pivot is not positive (the shifted Hessian is not positive definite)."""
    g = sys.g
    h = sys.h
    h_ww = sys.h_ww + shift + damping[:, None] * np.abs(sys.h_ww)
    if not np.all(h_ww > 0):
        return None
    g_w, h_wc = sys.g_w, sys.h_wc
    # Eliminate the slacks: core -= h_wc h_wcᵀ / h_ww, g_core -= h_wc g_w / h_ww.
    ratio = h_wc / h_ww  # (3, n_seg, n_w)
    hc = np.empty_like(h)
    for i in range(3):
        for j in range(i, 3):
            hc[i, j] = h[i, j] - np.sum(ratio[i] * h_wc[j], axis=1)
            hc[j, i] = hc[i, j]
    gc = g - np.sum(ratio * g_w, axis=2)
    hc[1, 1] += shift + damping * np.abs(h[1, 1])
    p_t = hc[1, 1]
    if not np.all(p_t > 0):
        return None
    # Eliminate T: the 2 x 2 on (σ_k, σ_{k+1}) per segment.
    h_aa = hc[0, 0] - hc[0, 1] ** 2 / p_t
    h_bb = hc[2, 2] - hc[2, 1] ** 2 / p_t
    h_ab = hc[0, 2] - hc[0, 1] * hc[2, 1] / p_t
    g_a = gc[0] - hc[0, 1] * gc[1] / p_t
    g_b = gc[2] - hc[2, 1] * gc[1] / p_t
    full = h_knot.copy()  # the σ diagonal of the full Hessian
    full[:-1] += h[0, 0]
    full[1:] += h[2, 2]
    knot_damping = np.maximum(np.append(damping, 0.0), np.insert(damping, 0, 0.0))
    diag = h_knot + shift + knot_damping * np.abs(full)
    diag[:-1] += h_aa
    diag[1:] += h_bb
    rhs = -g_knot.copy()
    rhs[:-1] -= g_a
    rhs[1:] -= g_b
    off = h_ab.copy()
    fixed = ~free
    diag[fixed] = 1.0
    rhs[fixed] = 0.0
    off[fixed[:-1] | fixed[1:]] = 0.0
    d_s = tridiagonal_pd(diag, off, rhs)
    if d_s is None:
        return None
    da, db = d_s[:-1], d_s[1:]
    d_t = -(gc[1] + hc[0, 1] * da + hc[2, 1] * db) / p_t
    core = (da[:, None], d_t[:, None], db[:, None])
    d_w = -(g_w + sum(h_wc[i] * core[i] for i in range(3))) / h_ww
    # gᵀΔ split over the segments' shares of the barrier function (see _Step.local_slopes).
    bound = g_knot * d_s
    bound[fixed] = 0.0
    own = g[1] * d_t + np.sum(g_w * d_w, axis=1)
    return d_s, np.hstack((d_t[:, None], d_w)), (g[0] * da, g[2] * db, own, bound)


def _start(problem: KnotProblem, t0: FloatArray, sigma0: FloatArray) -> FloatArray:
    """The strictly feasible start ``u``: stretched durations and central slacks."""
    pos, v_in = problem.positions, problem.velocities
    vel = sigma0[:, None] * v_in
    v0, v1 = vel[:-1], vel[1:]
    vm = problem.vmax
    mid = 3 * np.diff(pos, axis=0) / t0[:, None] - v0 - v1
    w_up = _central(vm - v0, vm - mid, vm - v1)
    w_lo = _central(vm + v0, vm + mid, vm + v1)
    return np.hstack((t0[:, None], w_up, w_lo))


def _central(g0: FloatArray, g1: FloatArray, g2: FloatArray) -> FloatArray:
    """A slack strictly inside ``(max(0, −g1), √(g0 g2))`` (the midpoint)."""
    lo = np.maximum(0.0, -g1)
    hi = np.sqrt(np.maximum(g0 * g2, 0.0))
    return 0.5 * (lo + hi)


def _barrier_loop(
    sigma: FloatArray, u: FloatArray, barrier: _Barrier
) -> tuple[FloatArray, FloatArray, int, bool, str]:
    """Primal-dual Newton steps on the barrier problem for a falling ``μ`` (IPOPT's monotone
    strategy): ``(sigma, u, steps, ok, status)``.

    Globalization: :func:`_segment_line_search` (a step length per segment).
    """
    mu = tuning.IPM_MU_INIT
    if not np.isfinite(barrier.at(sigma, u, mu)):
        return sigma, u, 0, False, "start not strictly feasible"
    lam = [mu / c for c in barrier.values(sigma, u)]
    z = mu / np.stack(barrier.gaps(sigma))
    rising = np.ones(sigma.size, dtype=bool)
    shift = 0.0
    damping = np.zeros(u.shape[0])
    acceptable = 0
    for steps in range(1, tuning.IPM_MAX_STEPS + 1):
        point = barrier.prepare(sigma, u, (lam, z), rising, mu)
        near = mu <= tuning.IPM_MU_FINAL and point.error <= tuning.IPM_ACCEPTABLE
        acceptable = acceptable + 1 if near else 0
        if acceptable > tuning.IPM_ACCEPTABLE_STEPS:
            return sigma, u, steps, True, "Solved_To_Acceptable_Level"
        if point.error <= tuning.IPM_CENTRED * mu:
            if mu <= tuning.IPM_MU_FINAL:
                return sigma, u, steps, True, "Solve_Succeeded"
            mu = max(tuning.IPM_MU_FINAL, min(tuning.IPM_MU_FACTOR * mu, mu**1.5))
            continue  # the system was for the old μ
        step = barrier.direction(point, sigma, (lam, z), mu, shift / 3.0, damping)
        if step is None:
            return sigma, u, steps, False, "no positive definite Newton system"
        moved = _segment_line_search(barrier, sigma, u, step, mu)
        if moved is None:
            return sigma, u, steps, False, "line search failed"
        rising = np.where(step.d_sigma != 0, step.d_sigma > 0, rising)
        sigma, u, alpha = moved
        # Levenberg-Marquardt per segment: a segment whose step was cut short gets a damped
        # (shorter, better predicted) Newton step next time; one that went far, less damping.
        short = alpha < tuning.IPM_DAMP_BELOW
        damping = np.where(short, np.maximum(tuning.IPM_DAMP_MIN, 10.0 * damping), damping / 10.0)
        damping[damping < tuning.IPM_DAMP_MIN] = 0.0
        shift = step.shift
        d_lam = [dl * alpha[:, None] for dl in step.d_lam]
        lam = _dual_update(lam, d_lam, barrier.values(sigma, u), mu)
        d_z = step.d_z * _knot_lengths(alpha)[barrier.free]
        z = np.stack(_dual_update(list(z), list(d_z), list(barrier.gaps(sigma)), mu))
    return sigma, u, tuning.IPM_MAX_STEPS, False, "iteration limit"


def _segment_line_search(
    barrier: _Barrier, sigma: FloatArray, u: FloatArray, step: _Step, mu: float
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """Take the step with one length per segment: ``(sigma, u, alpha)``, or None if the
    barrier function could not be decreased.

    Segment ``k``'s variables ``u_k`` move by ``α_k``, knot ``k``'s speed factor by the smaller
    length of its two segments. First every segment whose rows would not all stay positive
    has its length halved, until all do; then the segments whose own share of the barrier
    function does not decrease enough (Armijo on its own slope) are halved until the whole
    function does (Armijo on the slope along the step with these lengths). A segment near
    its boundary or with a poor Newton model does not hold back the others, as one global
    length would, so the number of steps does not grow with the number of segments.
    """
    current = barrier.per_segment(sigma, u, mu)
    total = float(np.sum(current))
    n_seg = u.shape[0]
    alpha = np.ones(n_seg)

    def trial(lengths: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        a_knot = _knot_lengths(lengths)
        s_try = np.where(
            step.log_speed, sigma * np.exp(a_knot * step.d_sigma), sigma + a_knot * step.d_sigma
        )
        u_try = u + lengths[:, None] * step.d_u
        u_try[:, 0] = u[:, 0] * np.exp(lengths * step.d_u[:, 0])
        return s_try, u_try, barrier.per_segment(s_try, u_try, mu)

    for _ in range(tuning.IPM_BACKTRACKS):
        s_try, u_try, shares = trial(alpha)
        bad = ~np.isfinite(shares)
        if not bad.any():
            break
        alpha[bad] *= 0.5
        alpha[bad & (alpha < tuning.IPM_MIN_STEP)] = 0.0
    else:
        return None
    # Lengths that differ per segment change the direction: keep them while it descends, else
    # take the shortest length everywhere.
    if not float(np.sum(step.local_slopes(alpha))) < 0.0:
        alpha[:] = np.min(alpha)
        s_try, u_try, shares = trial(alpha)
    for _ in range(tuning.IPM_BACKTRACKS):
        local = step.local_slopes(alpha)
        if float(np.sum(shares)) <= total + 1e-4 * float(np.sum(local)):
            return s_try, u_try, alpha
        # Halve the segments whose own share the linear model mispredicts by more than half
        # (if the direction still descends), else all: one segment's poor Newton model does
        # not hold back the others.
        fail = shares - current > local + 0.5 * np.abs(local)
        fewer = np.where(fail, 0.5 * alpha, alpha)
        if fail.any() and not fail.all() and float(np.sum(step.local_slopes(fewer))) < 0.0:
            alpha = fewer
        else:
            alpha = 0.5 * alpha
        s_try, u_try, shares = trial(alpha)
    return None


def _knot_lengths(lengths: FloatArray) -> FloatArray:
    """Each knot's step length: the smaller of its segments' (an end knot: its one)."""
    return np.minimum(np.append(lengths, lengths[-1]), np.insert(lengths, 0, lengths[0]))


def _dual_update(
    lam: list[FloatArray], d_lam: list[FloatArray], c: list[FloatArray], mu: float
) -> list[FloatArray]:
    """Multipliers after the step: each moves as far as the fraction to the boundary allows
    it (one multiplier near zero does not hold back the others), then is kept within a factor
    ``tuning.IPM_DUAL_SPREAD`` of ``μ / c`` (IPOPT's safeguard)."""
    tau = max(0.99, 1.0 - mu)
    k = tuning.IPM_DUAL_SPREAD
    out = []
    for la, dl, ci in zip(lam, d_lam, c, strict=True):
        with np.errstate(divide="ignore", invalid="ignore"):
            length = np.where(dl < 0, np.minimum(1.0, -tau * la / dl), 1.0)
        out.append(np.clip(la + length * dl, mu / (k * ci), k * mu / ci))
    return out
