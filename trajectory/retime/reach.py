"""The O(N·J) solver of the speed problem: TOPP-RA's reachability sweeps, vectorised.

The problem of :mod:`trajectory.retime.rows` couples only neighbouring nodes: every row reads
``lower <= α b_i + β b_{i+1} <= 1``, i.e. one or two one-sided rows ``a x + c y <= d``
(``x = b_i``, ``y = b_{i+1}``, ``d > 0``). Where every row has ``a c <= 0`` (a *monotone* row:
raising one node never forces the other down) the feasible set is a lattice and has a greatest
element, which the two sweeps of TOPP-RA (Pham & Pham, IEEE T-RO 2018) reach without an LP:

- **backward**, the controllable sets ``K_i = [kmin_i, kmax_i]``: ``kmax_i`` is the minimum of
  the node bound and of affine, increasing functions of ``kmax_{i+1}`` (the rows with
  ``c < 0``, solved for ``x``); ``kmin_i`` likewise the maximum over ``kmin_{i+1}``;
- **forward**, greedily: ``b_0`` is the fixed start value and ``b_{i+1}`` the minimum of
  ``kmax_{i+1}`` and of affine, increasing functions of ``b_i`` (the rows with ``c > 0``).

Each sweep is a recursion ``u_i = min(cap_i, min_k (e_ik + f_ik u_{i±1}))`` with ``f >= 0``. For
a choice of one piece ``k`` per interval it is a chain of maps ``x ↦ min(C, E + F x)``, closed
under composition, so all ``N`` values come from one parallel-prefix scan (at most ``log₂ N``
vectorised steps, fewer once every map left is constant); the piece is then re-chosen where
it was not the minimum at the result, until none changes (policy iteration: the fixed point
is the recursion's unique solution, so the result is exact). A recursion that does not settle
within ``tuning.REACH_POLICY_ROUNDS`` rounds is finished by the plain loop.

Rows with ``a c > 0`` (both nodes push the same way: the acceleration where a joint's ``q'`` is
nearly zero, and velocity rows between nodes) break the lattice. Each is replaced by the two
node bounds ``x <= X``, ``y <= Y`` on its boundary ``a X + c Y = d`` (sufficient): first
through the relaxed solution (without them) scaled onto the boundary, so a row it meets binds
nothing, then, ``tuning.REACH_SPLITS`` times, through the last solution, which only raises the
profile (the last solution stays feasible); a fixed end node keeps its value. Without such rows
the result is the LP's optimum to rounding (the LP of :mod:`trajectory.retime.lp` is the
cross-check); with them it is a feasible profile of the same rows.

The rows are sorted into the sweeps' pieces once per problem, column by column (a two-sided
row gives at most one piece to each sweep, so no packing is needed); a refined problem adds
only its new columns (:meth:`Reach.with_rows`), and each sweep starts from the pieces it last
settled on.

Rules: the solution meets every row to rounding; an empty controllable set raises
:class:`~trajectory.errors.Infeasible`; a coefficient below ``tuning.REACH_ZERO`` of its row's
other one counts as zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from trajectory.errors import Infeasible
from trajectory.retime import tuning
from trajectory.retime.rows import SpeedProblem

__all__ = ["Reach", "monotone", "solve_reach"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Picks = dict[str, NDArray[np.intp] | None]


def monotone(problem: SpeedProblem) -> bool:
    """Whether every row of ``problem`` is monotone (``a c <= 0``): the sweeps are exact."""
    return _Columns.of(problem.coeff, problem.lower, problem.scale).cross_row.size == 0


def solve_reach(problem: SpeedProblem) -> tuple[FloatArray, bool]:
    """A feasible ``b`` of ``problem`` (unscaled), and whether it is the greatest one.

    See the module notes: exact (the LP's optimum, ``True``) when the greatest element of the
    problem without its crossing rows meets them too; otherwise the split profile (``False``).

    Raises
    ------
    Infeasible
        Some controllable set is empty (the limits cannot be met with the end speeds).
    """
    return Reach(problem).solve()


@dataclass(frozen=True)
class _Columns:
    """The rows of a problem sorted into the sweeps' pieces, column by column (scaled units).

    A two-sided row ``lower <= α x + β y <= 1`` is the one-sided pair ``α x + β y <= 1``,
    ``−α x − β y <= −lower``; a one-sided row has ``−lower = inf`` (its second side vacuous).
    Where ``α β < 0`` (monotone) one side bounds ``x`` from above by an increasing function of
    ``y`` (``up``: ``x <= e + f y``), the other from below (``low``: ``−x <= e_lo + f (−y)``),
    and likewise ``y`` by ``x`` (``fwd``: ``y <= g + h x``; ``y >= −g_dn + h x``). Where
    ``α β > 0`` the side with both coefficients positive is a crossing row: one entry of
    ``(cross_row, ca, cc, cd)`` (its interval, and ``ca x + cc y <= cd``).
    A coefficient zero against the other makes a bound on one node alone (``x_hi`` … per node).
    Unused entries are padding: ``e = inf``, ``f = 0``; the piece arrays keep only the row
    columns with a monotone entry in some interval (at least one), ``width`` counts the
    problem's row columns they were sorted from.
    """

    width: int
    up_e: FloatArray
    lo_e: FloatArray
    f: FloatArray
    g: FloatArray
    g_dn: FloatArray
    h: FloatArray
    cross_row: NDArray[np.intp]
    ca: FloatArray
    cc: FloatArray
    cd: FloatArray
    x_hi: FloatArray
    x_lo: FloatArray
    y_hi: FloatArray
    y_lo: FloatArray

    @staticmethod
    def of(coeff: FloatArray, lower: FloatArray, scale: float) -> _Columns:
        """The columns of rows ``lower <= coeff · (x, y) <= 1`` (``coeff`` unscaled)."""
        alpha, beta = coeff[..., 0] * scale, coeff[..., 1] * scale
        aa, bb = np.abs(alpha), np.abs(beta)
        za = aa <= tuning.REACH_ZERO * bb
        zb = bb <= tuning.REACH_ZERO * aa
        general = ~(za | zb)
        apos, bpos = alpha > 0, beta > 0
        mono = general & (apos != bpos)
        d_dn = -np.asarray(lower, dtype=float)[None, :]  # the lower side's bound (inf: none)
        inf = np.inf
        with np.errstate(divide="ignore", invalid="ignore"):
            # d of the side where x's (y's) coefficient is positive, over that coefficient
            ax_pos, ax_neg = np.where(apos, 1.0, d_dn) / aa, np.where(apos, d_dn, 1.0) / aa
            by_pos, by_neg = np.where(bpos, 1.0, d_dn) / bb, np.where(bpos, d_dn, 1.0) / bb
            f = np.where(mono, bb / aa, 0.0)
            h = np.where(mono, aa / bb, 0.0)
        cd = np.where(general & (apos == bpos) & apos, 1.0, inf)
        cd = np.where(general & (apos == bpos) & ~apos, d_dn, cd)  # both negative: lower side
        ri, rc = np.nonzero(np.isfinite(cd))
        x_alone = zb & (alpha != 0)
        y_alone = za & (beta != 0)
        # (a column without a monotone entry, e.g. a velocity row, is padding in every piece)
        keep = np.flatnonzero(np.any(mono, axis=0))
        if keep.size == 0 and mono.shape[1] > 0:
            keep = np.zeros(1, dtype=np.intp)
        mk = mono[:, keep]
        return _Columns(
            width=coeff.shape[1],
            up_e=np.where(mk, ax_pos[:, keep], inf),
            lo_e=np.where(mk, ax_neg[:, keep], inf),
            f=f[:, keep],
            g=np.where(mk, by_pos[:, keep], inf),
            g_dn=np.where(mk, by_neg[:, keep], inf),
            h=h[:, keep],
            cross_row=ri,
            ca=aa[ri, rc],
            cc=bb[ri, rc],
            cd=cd[ri, rc],
            x_hi=np.min(np.where(x_alone, ax_pos, inf), axis=1, initial=inf),
            x_lo=np.max(np.where(x_alone, -ax_neg, -inf), axis=1, initial=-inf),
            y_hi=np.min(np.where(y_alone, by_pos, inf), axis=1, initial=inf),
            y_lo=np.max(np.where(y_alone, -by_neg, -inf), axis=1, initial=-inf),
        )

    def joined(self, other: _Columns) -> _Columns:
        """These columns followed by ``other``'s (node bounds: the tighter of both)."""
        cat = {
            name: np.concatenate((getattr(self, name), getattr(other, name)), axis=1)
            for name in ("up_e", "lo_e", "f", "g", "g_dn", "h")
        }
        flat = {
            name: np.concatenate((getattr(self, name), getattr(other, name)))
            for name in ("cross_row", "ca", "cc", "cd")
        }
        return _Columns(
            width=self.width + other.width,
            **cat,
            **flat,
            x_hi=np.minimum(self.x_hi, other.x_hi),
            x_lo=np.maximum(self.x_lo, other.x_lo),
            y_hi=np.minimum(self.y_hi, other.y_hi),
            y_lo=np.maximum(self.y_lo, other.y_lo),
        )


class Reach:
    """The sweeps of one problem, prepared once; :meth:`with_rows` adds the rows of a refined
    problem (its extra columns only), keeping the pieces the last sweeps settled on."""

    __slots__ = ("columns", "picks", "problem")

    def __init__(
        self, problem: SpeedProblem, columns: _Columns | None = None, picks: Picks | None = None
    ) -> None:
        self.problem = problem
        if columns is None:
            columns = _Columns.of(problem.coeff, problem.lower, problem.scale)
        self.columns = columns
        self.picks: Picks = {"up": None, "low": None, "fwd": None} if picks is None else picks

    def with_rows(self, problem: SpeedProblem) -> Reach:
        """This solver for ``problem``: the same rows (and node bounds) plus more columns."""
        width = self.columns.width
        extra = _Columns.of(problem.coeff[:, width:], problem.lower[width:], problem.scale)
        return Reach(problem, self.columns.joined(extra), dict(self.picks))

    def solve(self) -> tuple[FloatArray, bool]:
        """See :func:`solve_reach`."""
        cols = self.columns
        problem = self.problem
        lbx, ubx = problem.lbx.copy(), problem.ubx.copy()
        ubx[:-1] = np.minimum(ubx[:-1], cols.x_hi)
        lbx[:-1] = np.maximum(lbx[:-1], cols.x_lo)
        ubx[1:] = np.minimum(ubx[1:], cols.y_hi)
        lbx[1:] = np.maximum(lbx[1:], cols.y_lo)
        lo_x, hi_x = _pair_bounds(cols, lbx[:-1], ubx[:-1])
        lbx[:-1] = np.maximum(lbx[:-1], lo_x)
        ubx[:-1] = np.minimum(ubx[:-1], hi_x)
        sweeps = _Sweeps(cols, lbx, float(problem.lbx[0]), self.picks)
        # The relaxation without the crossing rows first: its greatest element bounds every
        # feasible b from above, so when it meets the crossing rows too it is the optimum.
        b = sweeps.solve(lbx, ubx)
        rows, ca, cc, cd = cols.cross_row, cols.ca, cols.cc, cols.cd
        if rows.size == 0:
            return np.maximum(b, 0.0) * problem.scale, True
        load = ca * b[rows] + cc * b[rows + 1]
        if not np.any(load > cd * (1.0 + tuning.REACH_SLACK)):
            return np.maximum(b, 0.0) * problem.scale, True
        # Split each crossing row into two node bounds on its boundary, through the relaxed
        # solution scaled onto it first, then through the last solution (which stays
        # feasible: b only rises).
        fixed = lbx >= ubx  # (the ends: the split keeps their value)
        split = _through(b, rows, ca, cc, cd, fixed, cd / (ca + cc), cd / (ca + cc))
        best = -np.inf
        for round_ in range(tuning.REACH_SPLITS + 1):
            hi = ubx.copy()
            np.minimum.at(hi, rows, split[0])
            np.minimum.at(hi, rows + 1, split[1])
            b = sweeps.solve(lbx, hi)
            total = float(b.sum())
            if total <= best * (1.0 + tuning.REACH_SPLIT_GAIN) or round_ == tuning.REACH_SPLITS:
                break
            best = total
            split = _through(b, rows, ca, cc, cd, fixed, *split)
        return np.maximum(b, 0.0) * problem.scale, False


def _through(
    b: FloatArray,
    rows: NDArray[np.intp],
    ca: FloatArray,
    cc: FloatArray,
    cd: FloatArray,
    fixed: BoolArray,
    last_x: FloatArray,
    last_y: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Split points ``(X, Y)`` of the crossing rows ``ca x + cc y <= cd`` (of intervals
    ``rows``) on their boundaries through ``b``: ``b_i, b_{i+1}`` scaled onto the row, or where
    a node is ``fixed`` its value and the other coordinate solved from the row (``last_x``,
    ``last_y`` where ``b`` is zero at both nodes)."""
    x, y = b[rows], b[rows + 1]
    load = ca * x + cc * y
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(load > 0, cd / load, np.inf)
        ok = np.isfinite(t)
        split_x = np.where(ok, t * x, last_x)
        split_y = np.where(ok, t * y, last_y)
        fx, fy = fixed[rows], fixed[rows + 1]
        fx, fy = fx & ~fy, fy & ~fx  # (both fixed: scaled, so a violated row stays violated)
        split_x = np.where(fx, x, np.where(fy, (cd - cc * y) / ca, split_x))
        split_y = np.where(fy, y, np.where(fx, (cd - ca * x) / cc, split_y))
    return split_x, split_y


def _pair_bounds(cols: _Columns, lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Bounds on ``b_i`` from pairs of rows alone (some ``y`` must meet all rows of ``i``).

    The ``y`` interval the rows leave at ``x`` (``−g_dn + h x <= y <= g + h x`` per monotone
    column) shrinks concavely in ``x``; where it is not empty at both node bounds ``lo`` and
    ``hi`` it is not empty between them and no pair bounds ``x`` there. Only the other
    intervals get the pairwise bounds (an upper side ``p`` against a lower side ``q``).
    """
    n = lo.size
    out_lo = np.full(n, -np.inf)
    out_hi = np.full(n, np.inf)
    g, g_dn, h = cols.g, cols.g_dn, cols.h
    need = np.zeros(n, dtype=bool)
    for x in (lo, hi):
        hx = h * np.minimum(x, np.finfo(float).max)[:, None]
        need |= np.max(hx - g_dn, axis=1) > np.min(g + hx, axis=1)
    rows = np.flatnonzero(need)
    if rows.size == 0:
        return out_lo, out_hi
    # y <= g_p + h_p x  and  y >= -g_dn_q + h_q x:  (h_q - h_p) x <= g_p + g_dn_q.
    gp, hp = g[rows][:, :, None], h[rows][:, :, None]
    gq, hq = g_dn[rows][:, None, :], h[rows][:, None, :]
    k = hq - hp
    m = gp + gq
    pair = np.isfinite(m)  # (padding is inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = m / np.where(k != 0, k, 1.0)
    out_hi[rows] = np.min(np.where(pair & (k > 0), bound, np.inf), axis=(1, 2))
    out_lo[rows] = np.max(np.where(pair & (k < 0), bound, -np.inf), axis=(1, 2))
    bad = np.any(pair & (k == 0) & (m < 0), axis=(1, 2))
    out_hi[rows[bad]] = -np.inf
    return out_lo, out_hi


class _Sweeps:
    """The backward and forward sweeps over the monotone pieces of ``cols``.

    ``picks`` holds, per sweep, the piece each interval's last solution settled on; it is
    updated by every solve.
    """

    def __init__(self, cols: _Columns, lbx: FloatArray, start: float, picks: Picks) -> None:
        # up: x <= e + f kmax_{i+1}; low: -x <= e_lo + f (-kmin_{i+1}); forward: y <= g + h b_i.
        self._pieces = {"up": (cols.up_e, cols.f), "fwd": (cols.g, cols.h)}
        # Without a positive lower bound after the start, (0, 0) meeting every row keeps
        # kmin = lbx.
        if np.any(lbx[1:] > 0):
            self._pieces["low"] = (cols.lo_e, cols.f)
        self._start = start
        self._picks = picks

    def solve(self, lbx: FloatArray, ubx: FloatArray) -> FloatArray:
        """The greatest ``b`` within the node bounds and the rows: backward, then forward."""
        kmax = self._run("up", ubx, backward=True)
        kmin = lbx if "low" not in self._pieces else -self._run("low", -lbx, backward=True)
        empty = kmin > kmax + tuning.REACH_SLACK * np.maximum(np.abs(kmax), 1.0)
        if empty.any():
            _infeasible(int(np.flatnonzero(empty)[-1]))
        slack = tuning.REACH_SLACK * max(abs(float(kmax[0])), 1.0)
        if not kmin[0] - slack <= self._start <= kmax[0] + slack:
            _infeasible(0)
        cap = kmax.copy()
        cap[0] = self._start
        return self._run("fwd", cap, backward=False)

    def _run(self, name: str, cap: FloatArray, *, backward: bool) -> FloatArray:
        """:func:`_recursion`, starting from the pieces the last solve of this sweep chose."""
        e, f = self._pieces[name]
        u, self._picks[name] = _recursion(cap, e, f, backward=backward, pick=self._picks[name])
        return u


def _recursion(
    cap: FloatArray,
    e: FloatArray,
    f: FloatArray,
    *,
    backward: bool,
    pick: NDArray[np.intp] | None = None,
) -> tuple[FloatArray, NDArray[np.intp] | None]:
    """``u`` with ``u_i = min(cap_i, min_k (e_ik + f_ik u_j))``, ``j = i + 1`` (backward, from
    ``u_N = cap_N``) or ``j = i - 1`` (forward, from ``u_0 = cap_0``); ``f >= 0``.

    Policy iteration from the pieces ``pick`` (default: the minima at ``u = cap``); returns
    ``u`` and the pieces it settled on (None when the plain loop finished it).
    """
    n, width = e.shape
    at = np.arange(n) * width  # flat index of each interval's first piece
    flat_e, flat_f = e.reshape(-1), f.reshape(-1)
    nonneg = bool(np.min(cap) >= 0.0) and bool(np.min(e, initial=0.0) >= 0.0)

    def chain(pick: NDArray[np.intp]) -> FloatArray:
        k = at + pick
        return _scan(cap, flat_e.take(k), flat_f.take(k), backward, nonneg)

    u = cap if pick is None else chain(pick)
    last = pick
    value = np.empty_like(e)
    for _round in range(tuning.REACH_POLICY_ROUNDS):
        if not np.isfinite(u).all():
            break
        nxt = u[1:] if backward else u[:-1]
        np.multiply(f, nxt[:, None], out=value)
        value += e
        pick = np.argmin(value, axis=1)
        if last is not None and (pick == last).all():
            return u, pick  # every piece is the minimum at the solution: the recursion holds
        u = chain(pick)
        last = pick
    return _settle(cap, e, f, backward), None


def _scan(
    cap: FloatArray, e: FloatArray, f: FloatArray, backward: bool, nonneg: bool
) -> FloatArray:
    """Solve the one-piece chain ``u_i = min(cap_i, e_i + f_i u_j)`` by a parallel prefix
    (``e`` and ``f`` are overwritten).

    Each interval is the map ``x ↦ min(C, E + F x)``; composing two gives
    ``min(min(C1, E1 + F1 C2), (E1 + F1 E2) + F1 F2 x)``. When every ``cap`` and ``e`` is
    ``>= 0`` (``nonneg``: so is every value) the doubling stops as soon as each map still to
    be composed is constant (``E >= C``): the sweeps reach their caps within a few intervals,
    so a few steps replace ``log₂ N``.
    """
    ee, ff = e, f
    n = ee.size
    tmp = np.empty(n)
    shift = 1
    with np.errstate(over="ignore", invalid="ignore"):
        if backward:  # interval i's map takes u_{i+1}; compose with the block after it
            cc, start = cap[:-1].copy(), cap[-1]
            while shift < n:
                m = n - shift
                if nonneg and bool((ee[:m] >= cc[:m]).all()):
                    break
                t = tmp[:m]
                # (in place, each right side read before its left side is written)
                np.multiply(ff[:m], cc[shift:], out=t)
                t += ee[:m]
                np.minimum(cc[:m], t, out=cc[:m])
                np.multiply(ff[:m], ee[shift:], out=t)
                ee[:m] += t
                np.multiply(ff[:m], ff[shift:], out=ff[:m])
                shift *= 2
        else:  # interval i's map takes u_i to u_{i+1}; compose with the block before it
            cc, start = cap[1:].copy(), cap[0]
            while shift < n:
                m = n - shift
                if nonneg and bool((ee[shift:] >= cc[shift:]).all()):
                    break
                t = tmp[:m]
                np.multiply(ff[shift:], cc[:m], out=t)
                t += ee[shift:]
                np.minimum(cc[shift:], t, out=cc[shift:])
                np.multiply(ff[shift:], ee[:m], out=t)
                ee[shift:] += t
                np.multiply(ff[shift:], ff[:m], out=ff[shift:])
                shift *= 2
        vals = np.minimum(cc, ee + ff * start)
    if backward:
        return np.append(vals, start)
    return np.concatenate(([start], vals))


def _settle(cap: FloatArray, e: FloatArray, f: FloatArray, backward: bool) -> FloatArray:
    """The plain loop (exact), from the end (backward) or the start (forward)."""
    out = cap.astype(float).tolist()
    e_l, f_l = e.tolist(), f.tolist()
    n = len(out) - 1
    order = range(n - 1, -1, -1) if backward else range(n)
    for i in order:
        j, k = (i, i + 1) if backward else (i + 1, i)
        x = out[k]
        best = out[j]
        for ei, fi in zip(e_l[i], f_l[i], strict=True):
            v = ei + fi * x  # (padding: inf + 0 x)
            if v < best:
                best = v
        out[j] = best
    return np.asarray(out)


def _infeasible(i: int) -> None:
    raise Infeasible(
        f"no path speed at grid point {i} can still meet the limits to the end (the limits "
        "cannot be met along this path with the requested end speeds)",
        status="infeasible",
        binding=("acceleration limits with the boundary path speeds (start_speed / end_speed)",),
    )
