"""CasADi emitter: each lowered function becomes an SX `casadi.Function`, saved with `Function.save`.

Inputs and outputs are named (``q, qd, qdd, tau, qr_d, qr_dd, p`` in;
``M, C, g, f, h, tau, qdd, T, J, O, Ek, Ep, Y, Y_sl, pi, Y_b`` out).  ``forward_dynamics`` solves ``M qdd = tau - h``
with the unrolled LDL^T factorisation of `rrr_sym._core.linalg.spd_solve`, in the
operation order the C emitter writes, so the two agree to rounding.
"""
from __future__ import annotations

import pathlib

import casadi
import sympy

from rrr_sym._core.linalg import spd_solve

from .codegen import Lowered

__all__ = ["to_casadi", "build_function", "emit_casadi", "folded_instructions"]


def _relational(op):
    return {
        sympy.StrictGreaterThan: lambda a, b: a > b,
        sympy.StrictLessThan: lambda a, b: a < b,
        sympy.GreaterThan: lambda a, b: a >= b,
        sympy.LessThan: lambda a, b: a <= b,
    }[op]


def to_casadi(expr, env: dict):
    """Translate a SymPy expression into CasADi, symbols looked up in ``env``."""
    if expr in env:
        return env[expr]
    if expr.is_Number:
        return casadi.SX(float(expr))
    if expr is sympy.true:
        return casadi.SX(1.0)
    args = [to_casadi(a, env) for a in expr.args] if not isinstance(expr, sympy.Piecewise) else None
    if isinstance(expr, sympy.Add):
        out = args[0]
        for a in args[1:]:
            out = out + a
        return out
    if isinstance(expr, sympy.Mul):
        out = args[0]
        for a in args[1:]:
            out = out * a
        return out
    if isinstance(expr, sympy.Pow):
        base, exponent = args[0], expr.exp
        if exponent == sympy.Rational(1, 2):
            return casadi.sqrt(base)
        if exponent.is_Integer:
            k = int(exponent)
            if k == -1:
                return 1.0 / base
            if 1 < k <= 4:
                out = base
                for _ in range(k - 1):
                    out = out * base
                return out
            return casadi.constpow(base, float(k))
        return casadi.power(base, args[1])
    if isinstance(expr, sympy.sin):
        return casadi.sin(args[0])
    if isinstance(expr, sympy.cos):
        return casadi.cos(args[0])
    if isinstance(expr, sympy.Abs):
        return casadi.fabs(args[0])
    if isinstance(expr, sympy.Piecewise):
        out = None
        for value, cond in reversed(expr.args):
            v = to_casadi(value, env)
            out = v if out is None else casadi.if_else(to_casadi(cond, env), v, out)
        return out
    if isinstance(expr, (sympy.StrictGreaterThan, sympy.StrictLessThan, sympy.GreaterThan, sympy.LessThan)):
        return _relational(type(expr))(args[0], args[1])
    raise TypeError(f"no CasADi translation for {type(expr).__name__}: {expr}")


def build_function(low: Lowered) -> casadi.Function:
    """The `casadi.Function` of a lowered function."""
    spec = low.spec
    env = {}
    inputs = []
    for arg, symbols in spec.inputs:
        sx = casadi.SX.sym(arg.name, arg.size)
        inputs.append(sx)
        for k, sym in enumerate(symbols):
            env[sym] = sx[k]
    for sym, value in low.prologue + low.assignments:
        env[sym] = to_casadi(value, env)
    values = [to_casadi(e, env) for e in low.results]
    out = spec.output
    if spec.solve:
        n = out.size
        A = casadi.SX(n, n)
        for k, value in enumerate(values[: n * n]):
            A[k // n, k % n] = value
        values = casadi.vertsplit(spd_solve(A, values[n * n :], n))
    rows, cols = out.shape
    result = casadi.SX(rows, cols)
    for i in range(rows):
        for j in range(cols):
            result[i, j] = values[i * cols + j]
    return casadi.Function(
        spec.name,
        inputs,
        [result],
        [arg.name for arg, _ in spec.inputs],
        [out.name],
    )


def folded_instructions(f: casadi.Function, p) -> int:
    """Instructions of ``f`` with its last input (the parameter vector) fixed to ``p``.

    CasADi drops every term a zero multiplies and evaluates what the
    constants alone determine, as `rrr_sym.Model.specialize` does.
    """
    args = [casadi.SX.sym(f.name_in(i), f.size1_in(i), f.size2_in(i)) for i in range(f.n_in() - 1)]
    return int(casadi.Function("folded", args, [f(*args, casadi.DM(p))]).n_instructions())


def emit_casadi(lowered: list[Lowered], out_dir: pathlib.Path, built=None) -> tuple[list[pathlib.Path], dict]:
    """Save every function as ``out_dir/casadi/<name>.casadi``.

    ``built`` maps a lowered function to its `build_function` where that is
    already known.  Returns the written paths and, per function, its CasADi
    instruction count.
    """
    built = built or {}
    folder = out_dir / "casadi"
    folder.mkdir(parents=True, exist_ok=True)
    paths, counts = [], {}
    for low in lowered:
        f = built[low] if low in built else build_function(low)
        path = folder / f"{low.spec.name}.casadi"
        f.save(str(path))
        paths.append(path)
        counts[low.spec.name] = int(f.n_instructions())
    return paths, counts
