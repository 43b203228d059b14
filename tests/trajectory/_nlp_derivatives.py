"""The shared oracle of the NLP derivative tests: casadi's own derivatives of the whole NLP."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np


def assert_derivatives_are_casadis(solver: Any, x: Any, p: Any, lam_g: Any) -> None:
    """``solver``'s ``jac_g`` and ``hess_lag`` at ``(x, p, lam_g)`` equal casadi's automatic
    differentiation of its NLP's ``(x, p) -> g``, and cover every place casadi's can be
    nonzero (the upper triangle for the Hessian)."""
    nlp = solver.oracle()
    auto_jac = nlp.factory("auto_jac", ["x", "p"], ["g", "jac:g:x"])
    auto_hess = nlp.factory(
        "auto_hess", ["x", "p", "lam:f", "lam:g"], ["triu:hess:gamma:x:x"], {"gamma": ["f", "g"]}
    )
    g, jac = solver.get_function("nlp_jac_g")(x, p)
    g_ref, jac_ref = auto_jac(x, p)
    hess = solver.get_function("nlp_hess_l")(x, p, 1.0, lam_g)
    hess_ref = auto_hess(x, p, 1.0, lam_g)
    for ours, ref in ((g, g_ref), (jac, jac_ref), (hess, hess_ref)):
        ours_d, ref_d = np.asarray(ca.densify(ours)), np.asarray(ca.densify(ref))
        scale = max(1.0, float(np.max(np.abs(ref_d))))
        np.testing.assert_allclose(ours_d, ref_d, rtol=0, atol=1e-12 * scale)
    for ours, ref in ((jac, jac_ref), (hess, hess_ref)):
        mine = set(zip(*ours.sparsity().get_triplet(), strict=True))
        assert set(zip(*ref.sparsity().get_triplet(), strict=True)) <= mine


def whole_nlp_solver(solver: Any, ipopt: dict[str, Any]) -> Any:
    """``solver``'s NLP as an IPOPT solver on casadi's own derivatives of the whole problem
    (the reference the scattered element derivatives are compared with)."""
    opts = {"ipopt": dict(ipopt), "print_time": False, "error_on_fail": False}
    return ca.nlpsol("reference", "ipopt", solver.oracle(), opts)
