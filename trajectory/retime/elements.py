"""Banded NLPs from one small element function: rows, Jacobian and Hessian by index tables.

An element (a segment and joint, a grid interval, ...) is one casadi function ``(z, q)`` of
its few variables ``z`` and parameters ``q``, mapped over the elements. Its Jacobian and the
Hessian of its multiplier-weighted rows are derived once, on the small function, and
scattered into the NLP's sparse matrices by numpy index tables; casadi never differentiates
the whole NLP.

Rules: every element's ``z`` and ``q`` are indices into the vector ``ext = (x, p, 1)``
(entries at or after ``len(x)`` are fixed values: their derivatives are dropped); every row
of every element has its own place in ``g``; entries that land on the same matrix place add
up; the Hessian is the upper triangle.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["Entries", "Mapped", "block_rows", "map_element", "pairs", "rows_in_order", "sparse"]


def pairs(n_a: int, b: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """All pairs ``(a, b_i)``, ``a < n_a``, ``a``-major: two flat index arrays."""
    a_grid, b_grid = np.meshgrid(np.arange(n_a), b, indexing="ij")
    return a_grid.ravel(), b_grid.ravel()


def block_rows(row0: int, n_rows: int, n: int) -> NDArray[np.intp]:
    """Row table ``(n_rows, n)`` of ``n`` elements whose row ``r`` of element ``s`` is
    ``g[row0 + r n + s]`` (row-major blocks: one block of ``n`` per element row)."""
    return row0 + np.arange(n_rows)[:, None] * n + np.arange(n)[None, :]


class Entries(NamedTuple):
    """Sparse matrix entries: entry ``i`` at ``(rows[i], cols[i])`` is ``values[picks[i]]``
    (a casadi column); entries at the same place add up."""

    values: Any
    rows: NDArray[np.intp]
    cols: NDArray[np.intp]
    picks: NDArray[np.intp]


class Mapped(NamedTuple):
    """One element function mapped over its elements: its rows (a casadi column whose entry
    ``i`` is ``g[places[i]]``), its Jacobian entries and its Hessian's (upper triangle)."""

    values: Any
    places: NDArray[np.intp]
    jac: Entries
    hess: Entries


def map_element(
    function: Any, ext: Any, tables: tuple[NDArray[np.intp], NDArray[np.intp]],
    rows: NDArray[np.intp], lam_g: Any, n_x: int,
) -> Mapped:  # fmt: skip
    """``function`` mapped over its ``n`` elements.

    Parameters
    ----------
    function : casadi.Function
        ``(z, q) -> rows``, a column of ``n_rows``.
    ext : casadi.MX, shape (n_x + n_p + 1,)
        ``(x, p, 1)``.
    tables : pair of ndarray of int, shapes (len(z), n) and (len(q), n)
        Where each element's ``z`` and ``q`` are in ``ext``.
    rows : ndarray of int, shape (n_rows, n)
        The place in ``g`` of row ``r`` of element ``s``.
    lam_g : casadi.MX
        The rows' multipliers (all of ``g``).
    n_x : int
        Number of variables (``ext`` entries from ``n_x`` on are fixed).
    """
    import casadi as ca  # lazy: importing trajectory must stay light

    z_at, _q_at = tables
    n_z, n = z_at.shape
    n_rows = function.size1_out(0)
    zq_sym = [ca.SX.sym("z", n_z), ca.SX.sym("q", function.size1_in(1))]
    lam_sym = ca.SX.sym("lam", n_rows)
    rows_sym = function(*zq_sym)
    jac_sym = ca.jacobian(rows_sym, zq_sym[0])
    hess_sym = ca.triu(ca.hessian(ca.dot(lam_sym, rows_sym), zq_sym[0])[0])
    jac_f = ca.Function(f"{function.name()}_jac", zq_sym, [jac_sym.nz[:]])
    hess_f = ca.Function(f"{function.name()}_hess", [*zq_sym, lam_sym], [hess_sym.nz[:]])
    zq = [ca.reshape(ext[t.ravel(order="F").tolist()], t.shape[0], n) for t in tables]
    lam = ca.reshape(lam_g[rows.ravel(order="F").tolist()], n_rows, n)
    out = []
    for values, sym in ((jac_f.map(n)(*zq), jac_sym), (hess_f.map(n)(*zq, lam), hess_sym)):
        local_r, local_c = (np.asarray(a) for a in sym.sparsity().get_triplet())
        s, e = pairs(n, np.arange(local_r.size))  # entry e of element s: values[e, s]
        out.append((ca.vec(values), local_r[e], local_c[e], s))
    (jac_v, jac_r, jac_c, jac_s), (hess_v, hess_r, hess_c, hess_s) = out
    col = z_at[jac_c, jac_s]
    keep = col < n_x  # derivatives by fixed values are dropped
    jac = Entries(jac_v, rows[jac_r, jac_s][keep], col[keep], np.flatnonzero(keep))
    a, b = z_at[hess_r, hess_s], z_at[hess_c, hess_s]
    keep = (a < n_x) & (b < n_x)
    hess = Entries(hess_v, np.minimum(a, b)[keep], np.maximum(a, b)[keep], np.flatnonzero(keep))
    return Mapped(ca.vec(function.map(n)(*zq).T), rows.ravel(), jac, hess)


def rows_in_order(parts: list[Mapped]) -> Any:
    """``g``: the rows of all ``parts`` (which fill ``g`` exactly once) in ``g``'s order."""
    import casadi as ca  # lazy: importing trajectory must stay light

    values = ca.vertcat(*(part.values for part in parts))
    places = np.concatenate([part.places for part in parts])
    if np.array_equal(places, np.arange(places.size)):
        return values  # already in order
    return values[np.argsort(places).tolist()]


def sparse(shape: tuple[int, int], parts: list[Entries]) -> Any:
    """The sparse casadi matrix of ``shape`` holding the entries of ``parts``."""
    import casadi as ca  # lazy: importing trajectory must stay light

    n_r, n_c = shape
    offsets = np.cumsum([0, *(part.values.shape[0] for part in parts)])
    values = ca.vertcat(*(part.values for part in parts))
    rows, cols = (np.concatenate([getattr(part, a) for part in parts]) for a in ("rows", "cols"))
    picks = np.concatenate([part.picks + at for part, at in zip(parts, offsets, strict=False)])
    places, place_of = np.unique(cols * n_r + rows, return_inverse=True)
    colind = np.searchsorted(places // n_r, np.arange(n_c + 1))
    sparsity = ca.Sparsity(n_r, n_c, colind.tolist(), (places % n_r).tolist())
    if places.size == rows.size:  # one entry per place: a permutation
        return ca.MX(sparsity, values[picks[np.argsort(place_of)].tolist()])
    add = ca.Sparsity.triplet(places.size, values.shape[0], place_of.tolist(), picks.tolist())
    return ca.MX(sparsity, ca.mtimes(ca.DM(add, 1.0), values))
