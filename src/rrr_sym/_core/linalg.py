"""Linear algebra on CasADi expressions that derive (build time) and the runtime both need.

`spd_solve` is the LDL^T solve the generated CasADi functions are emitted
with (`derive.emit_casadi`) and the folded functions use again
(`rrr_sym.model.folded`), so both give the generated C's operation order.
"""
from __future__ import annotations

import casadi

__all__ = ["spd_solve"]


def spd_solve(A, b, n: int):
    """Solve ``A x = b`` (SPD, n x n) by an unrolled LDL^T factorisation on CasADi expressions.

    ``A`` is indexable as ``A[i, j]`` (a CasADi matrix) and ``b`` as
    ``b[i]``.  No square roots and one division per pivot; a pivot that is
    not positive (``A`` not positive definite) makes the result NaN rather
    than a finite wrong number.  The operation order is that of the
    generated C (`derive.emit_c`), and the generated CasADi functions use
    this function itself.
    """
    L = [[None] * n for _ in range(n)]
    pivot, inverse = [None] * n, [None] * n
    nan = casadi.SX(float("nan")) if not isinstance(A, casadi.MX) else casadi.MX(float("nan"))
    for j in range(n):
        w = [L[j][k] * pivot[k] for k in range(j)]
        d = A[j, j]
        for k in range(j):
            d = d - L[j][k] * w[k]
        pivot[j] = d
        inverse[j] = casadi.if_else(d > 0, 1 / d, nan)
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t = t - L[i][k] * w[k]
            L[i][j] = t * inverse[j]
    y = [None] * n
    for i in range(n):
        t = b[i]
        for k in range(i):
            t = t - L[i][k] * y[k]
        y[i] = t
    x = [y[i] * inverse[i] for i in range(n)]
    for i in reversed(range(n)):
        t = x[i]
        for k in range(i + 1, n):
            t = t - L[k][i] * x[k]
        x[i] = t
    return casadi.vertcat(*x)
