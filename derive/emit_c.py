"""C99 emitter: ``<name>.c`` and ``<name>.h``, depending on nothing but libm.

API (outputs last, matrices row-major)::

    void <name>_<function>(const double *in1, ..., const double *p, double *out);
    void <name>_<function>_batch(long N, const double *in1, ..., const double *p, double *out);

A batch call evaluates N states stored one after the other (``q`` is N x n,
``out`` N x size) with one shared parameter vector ``p``.  The header defines
``<NAME>_NQ``, ``<NAME>_NP``, ``<NAME>_P_<param>`` (index of each parameter in
``p``) and declares ``<name>_default_params``.
"""
from __future__ import annotations

import pathlib

import sympy
from sympy.printing.c import C99CodePrinter

from .codegen import Lowered

__all__ = ["emit_c", "c_source", "c_header"]


class _Printer(C99CodePrinter):
    """Prints doubles exactly, small powers as products and Piecewise as one ternary."""

    def __init__(self, names: dict):
        super().__init__()
        self.names = names

    def _print_Symbol(self, expr):
        return self.names[expr]

    def _print_Rational(self, expr):
        return _double(float(expr))

    def _print_Integer(self, expr):
        return _double(float(expr))

    def _print_Float(self, expr):
        return _double(float(expr))

    def _print_Pow(self, expr):
        base, exponent = expr.base, expr.exp
        if exponent == sympy.Rational(1, 2):
            return f"sqrt({self._print(base)})"
        if exponent.is_Integer and -4 <= int(exponent) <= 4 and int(exponent) != 0:
            k = int(exponent)
            b = self.parenthesize(base, 100)  # always parenthesised as a factor
            product = "*".join([b] * abs(k))
            return product if k > 0 else f"(1.0/({product}))"
        return f"pow({self._print(base)}, {self._print(exponent)})"

    def _print_Piecewise(self, expr):
        out = None
        for value, cond in reversed(expr.args):
            v = self._print(value)
            out = v if out is None else f"(({self._print(cond)}) ? ({v}) : ({out}))"
        return out


def _double(x: float) -> str:
    text = repr(float(x))
    if "e" not in text and "." not in text and "inf" not in text and "nan" not in text:
        text += ".0"
    return text


def _signature(name: str, low: Lowered, batch: bool) -> str:
    args = [f"const double *{arg.name}" for arg, _ in low.spec.inputs]
    args.append(f"double *{low.spec.output.name}")
    if batch:
        args.insert(0, "long N")
    suffix = "_batch" if batch else ""
    return f"void {name}_{low.spec.name}{suffix}({', '.join(args)})"


def _body(name: str, low: Lowered, n: int) -> list[str]:
    spec = low.spec
    names = {}
    for arg, symbols in spec.inputs:
        for k, sym in enumerate(symbols):
            names[sym] = f"{arg.name}[{k}]"
    for sym, _ in low.prologue + low.assignments:
        names[sym] = str(sym)
    printer = _Printer(names)
    lines = []
    used = set()
    for expr in [e for _, e in low.prologue + low.assignments] + list(low.results):
        used |= expr.free_symbols
    for arg, symbols in spec.inputs:
        if not any(s in used for s in symbols):
            lines.append(f"    (void){arg.name};")
    for sym, value in low.prologue:
        lines.append(f"    const double {sym} = {printer.doprint(value)};")
    for sym, value in low.assignments:
        lines.append(f"    const double {sym} = {printer.doprint(value)};")
    out = spec.output.name
    if spec.solve:
        lines.append(f"    double A[{n * n}];")
        lines.append(f"    double b[{n}];")
        for k, value in enumerate(low.results[: n * n]):
            lines.append(f"    A[{k}] = {printer.doprint(value)};")
        for k, value in enumerate(low.results[n * n :]):
            lines.append(f"    b[{k}] = {printer.doprint(value)};")
        lines.append(f"    {name}_spd_solve(A, b, {out});")
    else:
        for k, value in enumerate(low.results):
            lines.append(f"    {out}[{k}] = {printer.doprint(value)};")
    return lines


def _spd_solver(name: str, n: int) -> list[str]:
    """LDL^T solve of an n x n SPD system; the operation order matches `rrr_sym._core.linalg.spd_solve`."""
    N = f"{name.upper()}_NQ"
    return [
        f"/* Solve A x = b for symmetric positive definite A ({N} x {N}, row-major) by LDL^T, without square",
        "   roots.  A's lower triangle is overwritten by L; a pivot that is not positive (A not positive",
        "   definite) gives NaN. */",
        f"static void {name}_spd_solve(double *A, const double *b, double *x)",
        "{",
        f"    double d[{N}], inv[{N}], w[{N}];",
        "    int i, j, k;",
        f"    for (j = 0; j < {N}; ++j) {{",
        f"        double s = A[j * {N} + j];",
        f"        for (k = 0; k < j; ++k) w[k] = A[j * {N} + k] * d[k];",
        f"        for (k = 0; k < j; ++k) s -= A[j * {N} + k] * w[k];",
        "        d[j] = s;",
        "        inv[j] = s > 0 ? 1.0 / s : NAN;",
        f"        for (i = j + 1; i < {N}; ++i) {{",
        f"            double t = A[i * {N} + j];",
        f"            for (k = 0; k < j; ++k) t -= A[i * {N} + k] * w[k];",
        f"            A[i * {N} + j] = t * inv[j];",
        "        }",
        "    }",
        f"    for (i = 0; i < {N}; ++i) {{",
        "        double t = b[i];",
        f"        for (k = 0; k < i; ++k) t -= A[i * {N} + k] * x[k];",
        "        x[i] = t;",
        "    }",
        f"    for (i = 0; i < {N}; ++i) x[i] *= inv[i];",
        f"    for (i = {N} - 1; i >= 0; --i) {{",
        "        double t = x[i];",
        f"        for (k = i + 1; k < {N}; ++k) t -= A[k * {N} + i] * x[k];",
        "        x[i] = t;",
        "    }",
        "}",
    ]


def _comment(banner: list[str]) -> list[str]:
    return ["/*"] + [f" * {line}".rstrip() for line in banner] + [" */"]


def c_header(name: str, n: int, param_names, lowered: list[Lowered], banner: list[str]) -> str:
    guard = f"{name.upper()}_H"
    NAME = name.upper()
    lines = _comment(banner) + [
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        "/* number of joints and length of the parameter vector p */",
        f"#define {NAME}_NQ {n}",
        f"#define {NAME}_NP {len(param_names)}",
        "",
        "/* index of each parameter in p (units and meaning: manifest.json) */",
    ]
    lines += [f"#define {NAME}_P_{pname} {k}" for k, pname in enumerate(param_names)]
    lines += [
        "",
        "/* the parameters of the robot file */",
        f"extern const double {name}_default_params[{NAME}_NP];",
        "",
    ]
    for low in lowered:
        spec = low.spec
        ins = ", ".join(f"{arg.name}[{arg.size}]" for arg, _ in spec.inputs)
        out = spec.output
        lines.append(f"/* {spec.doc}.")
        lines.append(f"   in: {ins}; out: {out.name}[{out.size}] ({out.description}) */")
        lines.append(_signature(name, low, batch=False) + ";")
        lines.append("/* the same for N states stored one after another; p is shared */")
        lines.append(_signature(name, low, batch=True) + ";")
        lines.append("")
    lines += ["#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {guard} */"]
    return "\n".join(lines) + "\n"


def c_source(name: str, n: int, param_names, defaults, lowered: list[Lowered], banner: list[str]) -> str:
    NAME = name.upper()
    lines = _comment(banner) + [
        f'#include "{name}.h"',
        "",
        "#include <math.h>",
        "",
        f"const double {name}_default_params[{NAME}_NP] = {{",
    ]
    lines += [f"    {_double(v)},  /* {pname} */" for pname, v in zip(param_names, defaults)]
    lines += ["};", ""]
    if any(low.spec.solve for low in lowered):
        lines += _spd_solver(name, n) + [""]
    for low in lowered:
        spec = low.spec
        lines.append(f"/* {spec.doc} */")
        lines.append(_signature(name, low, batch=False))
        lines.append("{")
        lines += _body(name, low, n)
        lines.append("}")
        lines.append("")
        lines.append(_signature(name, low, batch=True))
        lines.append("{")
        lines.append("    long k;")
        lines.append("    for (k = 0; k < N; ++k) {")
        call_args = [f"{arg.name} + k * {arg.size}" for arg, _ in spec.inputs if arg.name != "p"]
        call_args.append("p")
        call_args.append(f"{spec.output.name} + k * {spec.output.size}")
        lines.append(f"        {name}_{spec.name}({', '.join(call_args)});")
        lines.append("    }")
        lines.append("}")
        lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"


def emit_c(name: str, n: int, param_names, defaults, lowered: list[Lowered], out_dir: pathlib.Path,
           banner: list[str]) -> list[pathlib.Path]:
    """Write ``<name>.h`` and ``<name>.c`` into ``out_dir``; returns their paths."""
    header = out_dir / f"{name}.h"
    source = out_dir / f"{name}.c"
    header.write_text(c_header(name, n, param_names, lowered, banner), encoding="utf-8", newline="\n")
    source.write_text(c_source(name, n, param_names, defaults, lowered, banner), encoding="utf-8", newline="\n")
    return [header, source]
