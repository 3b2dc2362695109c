"""Numbers and symbols in LaTeX: the printer of the equations documents.

Exact rationals with a terminating decimal expansion (all the DH values of a
robot file) print as that decimal, which is still exact; others print as
fractions.  With a number of significant digits (the numeric document) every
number that is not an integer prints rounded to it.  `symbol_names` gives
every symbol of a model its LaTeX name (see `derive.emit_latex` for the
notation).
"""
from __future__ import annotations

import sympy
from sympy.printing.latex import LatexPrinter

__all__ = ["Printer", "number_latex", "float_latex", "symbol_names"]


def _decimal(r: sympy.Rational) -> str | None:
    """The exact decimal expansion of ``r`` if it terminates (within 15 places), else None."""
    p, q = int(r.p), int(r.q)
    twos = fives = 0
    while q % 2 == 0:
        q //= 2
        twos += 1
    while q % 5 == 0:
        q //= 5
        fives += 1
    if q != 1:
        return None
    places = max(twos, fives)
    if places > 15:
        return None
    sign = "-" if p < 0 else ""
    digits = str(abs(p) * 10**places // int(r.q))
    if places == 0:
        return sign + digits
    digits = digits.rjust(places + 1, "0")
    return f"{sign}{digits[:-places]}.{digits[-places:]}"


class Printer(LatexPrinter):
    """LaTeX printer with readable numbers.

    With ``digits`` None (the symbolic document) rationals with a terminating
    decimal expansion print as that decimal, which is exact, others as
    fractions.  With ``digits`` set (the numeric document) every number that is
    not an integer prints rounded to that many significant digits.
    """

    def __init__(self, settings=None, digits: int | None = None):
        super().__init__(settings)
        self.digits = digits

    def _print_Rational(self, expr):
        return number_latex(expr, self.digits)

    def _print_Float(self, expr):
        return number_latex(expr, self.digits)


def number_latex(value, digits: int | None = None) -> str:
    """LaTeX (math mode) of a SymPy number, rounded to ``digits`` significant digits if given."""
    value = sympy.sympify(value)
    if digits is not None and value.is_number and not value.is_Integer:
        return _significant(float(value), digits)
    if isinstance(value, sympy.Rational):
        dec = _decimal(value)
        if dec is not None:
            return dec
        sign = "-" if value < 0 else ""
        return rf"{sign}\frac{{{abs(int(value.p))}}}{{{int(value.q)}}}"
    if isinstance(value, sympy.Float):
        return float_latex(float(value))
    return sympy.latex(value)


def _significant(x: float, digits: int) -> str:
    """LaTeX of ``x`` rounded to ``digits`` significant digits, trailing zeros dropped.

    Magnitudes from 10^-3 to below 10^5 print as decimals, others in
    scientific notation (``1.2345 \\times 10^{-5}``).
    """
    if x == 0:
        return "0"
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    e = int(exponent)
    if -3 <= e < 5:
        text = f"{x:.{max(digits - 1 - e, 0)}f}"
        if "." in text:
            text = text.rstrip("0").rstrip(".")
        return text
    if "." in mantissa:
        mantissa = mantissa.rstrip("0").rstrip(".")
    if mantissa in ("1", "-1"):
        return ("-" if mantissa == "-1" else "") + f"10^{{{e}}}"
    return rf"{mantissa} \times 10^{{{e}}}"


def float_latex(x: float) -> str:
    """LaTeX (math mode) of a float, the shortest repr that round-trips."""
    text = repr(float(x))
    if "e" in text:
        mantissa, exponent = text.split("e")
        mantissa = "" if mantissa == "1.0" or mantissa == "1" else mantissa + r" \times "
        return rf"{mantissa}10^{{{int(exponent)}}}"
    if text.endswith(".0"):
        text = text[:-2]
    return text


#: The friction entries of the dynamic parameters: ``FV_i -> F_{v,i}``, ``FCP_i -> F_{c+,i}``, ``FCN_i -> F_{c-,i}``.
_FRICTION_NAMES = {"FV": "v", "FCP": "c+", "FCN": "c-"}


def symbol_names(model) -> dict:
    """The LaTeX name of every symbol of the model, from its structure (not its names)."""
    names = {}
    for i, (q, qd, qdd, tau) in enumerate(zip(model.q, model.qd, model.qdd, model.tau), start=1):
        names[q] = f"q_{{{i}}}"
        names[qd] = rf"\dot{{q}}_{{{i}}}"
        names[qdd] = rf"\ddot{{q}}_{{{i}}}"
        names[tau] = rf"\tau_{{{i}}}"
    params = model.params
    axes3 = ("x", "y", "z")
    axes6 = ("xx", "yy", "zz", "xy", "yz", "xz")
    for i, (lp, bp) in enumerate(zip(params.links, params.barycentric), start=1):
        names[lp.m] = f"m_{{{i}}}"
        for sym, ax in zip(lp.c, axes3):
            names[sym] = f"c_{{{i},{ax}}}"
        for sym, ax in zip(lp.inertia, axes6):
            names[sym] = f"I_{{{i},{ax}}}"
        names[lp.Jm] = f"J_{{m,{i}}}"
        names[lp.G] = f"N_{{{i}}}"
        names[lp.B] = f"B_{{{i}}}"
        names[lp.Tcp] = f"T_{{c+,{i}}}"
        names[lp.Tcn] = f"T_{{c-,{i}}}"
        names[bp.mass] = rf"\bar{{m}}_{{{i}}}"
        for sym, ax in zip(bp.first, axes3):
            names[sym] = f"h_{{{i},{ax}}}"
        for sym, ax in zip(bp.inertia, axes6):
            names[sym] = f"L_{{{i},{ax}}}"
        names[bp.armature] = f"I_{{a,{i}}}"
    for d in model.regressor.parameters:
        stem, i = d.name.split("_")
        if stem in _FRICTION_NAMES:
            names[d.symbol] = f"F_{{{_FRICTION_NAMES[stem]},{i}}}"
    names[params.payload] = "m_{p}"
    for sym, ax in zip(params.gravity, axes3):
        names[sym] = f"g_{{{ax}}}"
    return names
