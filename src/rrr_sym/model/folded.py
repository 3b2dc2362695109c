"""A model's CasADi functions with its parameter values folded in.

Folding turns every parameter into a constant, and CasADi drops each term a
zero multiplies.  Which form of ``h = C qd + G + F`` folds smaller depends on
the parameters and on the form each generated function was emitted from
(the recursive algorithms or, for small arms, the closed form grouped by
monomials, whose coefficients fold to constants; the manifest's ``form``).
So both ``nonlinear_effects`` and ``C qd + G + F`` are built and the one
with fewer CasADi instructions is kept, and likewise for
``inverse_dynamics`` (the generated one or ``M qdd + h``) and
``forward_dynamics`` (the generated one or ``M qdd = tau - h`` solved by the
same LDL^T factorisation the generated code uses).
"""
from __future__ import annotations

import casadi

from .._core.linalg import spd_solve

__all__ = ["folded_functions"]


def _smaller(inputs, candidates):
    """The candidate expression whose function has the fewest instructions."""
    best = None
    for expr in candidates:
        size = casadi.Function("candidate", inputs, [expr]).n_instructions()
        if best is None or size < best[0]:
            best = (size, expr)
    return best[1]


def folded_functions(model, params=None) -> dict:
    """Every function of ``model`` with ``params`` (default: the model's) folded in.

    Returns
    -------
    dict of str to casadi.Function
        Same names, inputs and outputs as the generated functions, without ``p``.
    """
    p = casadi.DM(model.params if params is None else params)
    specs = {f["name"]: f for f in model.manifest["functions"]}
    n = model.n
    q, qd, v = (casadi.SX.sym(s, n) for s in ("q", "qd", "v"))
    C = model.casadi("coriolis_matrix")(q, qd, p)
    h_lagrange = casadi.mtimes(C, qd) + model.casadi("gravity")(q, p) + model.casadi("friction")(qd, p)
    h = _smaller([q, qd], [model.casadi("nonlinear_effects")(q, qd, p), h_lagrange])
    out = {}
    for name, spec in specs.items():
        f = model.casadi(name)
        args = [casadi.SX.sym(a["name"], a["size"]) for a in spec["inputs"][:-1]]
        if name == "nonlinear_effects":
            expr = casadi.substitute(h, casadi.vertcat(q, qd), casadi.vertcat(*args))
        elif name == "inverse_dynamics":
            M = model.casadi("mass_matrix")(q, p)
            expr = _smaller([q, qd, v], [f(q, qd, v, p), casadi.mtimes(M, v) + h])
            expr = casadi.substitute(expr, casadi.vertcat(q, qd, v), casadi.vertcat(*args))
        elif name == "forward_dynamics":
            M = model.casadi("mass_matrix")(q, p)
            mine = spd_solve(M, v - h, n)
            expr = _smaller([q, qd, v], [f(q, qd, v, p), mine])
            expr = casadi.substitute(expr, casadi.vertcat(q, qd, v), casadi.vertcat(*args))
        else:
            expr = f(*args, p)
        # one node per distinct subexpression: M and h of a candidate each compute the same sines and cosines
        expr = casadi.cse(expr)
        out[name] = casadi.Function(name, args, [expr], [a["name"] for a in spec["inputs"][:-1]],
                                    [spec["output"]["name"]])
    return out
