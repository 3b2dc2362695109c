"""Emit the equations of motion of a derived model as LaTeX and Markdown.

`emit_latex` writes two documents, each as ``.tex`` (a stand-alone
``article`` that compiles with one plain ``pdflatex`` pass, using only
``amsmath``, ``geometry`` and ``hyperref`` of texlive-latex-base) and as
``.md`` (GitHub-flavoured Markdown with ``$$`` math blocks and pipe tables):
``equations`` in symbols, every runtime parameter kept, and
``equations_numeric`` with the robot file's numbers substituted
(`derive.numeric.numeric_model`), printed to `DIGITS` significant digits.
Both hold the same sections:

1. the equation of motion, the Denavit–Hartenberg convention and a linked
   table of contents,
2. the DH table and the link transforms ``A_i``,
3. the tool position and the Jacobian,
4. (symbolic document) the barycentric parameters as expressions of the
   runtime parameters,
5. the rows of ``tau``, the entries of ``M`` (upper triangle), of ``C``
   (every entry up to 4 joints, ``C qd`` beyond; with the Christoffel
   formula), of ``G`` and of the friction ``F``,
6. the regressor: the order of the dynamic parameters ``pi`` (a table), the
   nonzero entries of ``Y`` (symbolic document, arms with the closed form
   and up to `REGRESSOR_MAX_JOINTS` joints) and the regrouped base
   parameters,
7. the table of the runtime parameters.

Notation (the symbol names of the model on the left):

=============================  =============================================
``q1, qd1, qdd1, tau1``        ``q_{1}, \\dot{q}_{1}, \\ddot{q}_{1}, \\tau_{1}``
``M_1``                        ``\\bar{m}_{1}`` (mass including the payload)
``MX_1, MY_1, MZ_1``           ``h_{1,x}, h_{1,y}, h_{1,z}`` (first moment)
``LXX_1 .. LXZ_1``             ``L_{1,xx} .. L_{1,xz}`` (inertia about origin)
``IA_1``                       ``I_{a,1}`` (armature)
``FV_1, FCP_1, FCN_1``         ``F_{v,1}, F_{c+,1}, F_{c-,1}`` (friction in pi)
``LZZ_1R``                     ``L_{1,zz}^{R}`` (a regrouped base parameter)
``m1, c1x, I1xx, Jm1, G1``     ``m_{1}, c_{1,x}, I_{1,xx}, J_{m,1}, N_{1}``
``B1, Tcp1, Tcn1``             ``B_{1}, T_{c+,1}, T_{c-,1}``
``payload, g_x``               ``m_{p}, g_{x}``
=============================  =============================================

The gear ratio is printed ``N_i`` so that it cannot be confused with the
gravity vector ``G``.  Exact rationals with a terminating decimal expansion
(all the DH values of a robot file) print as that decimal, which is still
exact; others print as fractions.

In the symbolic document entries are printed grouped by barycentric
parameter, in the order of ``model.params`` (``C`` by ``qd`` inside, ``G``
by ``g``), each coefficient in the shortest trigonometric form of
`derive.trig.shortest`; in the numeric document each entry (each ``qd``
monomial's coefficient, for ``C``) is in that form.  An entry with more than
`MAX_OPS` operations (symbolic) or `NUMERIC_MAX_TERMS` terms (numeric) is
not printed, nor one `derive.numeric` left `TOO_LONG`; a sentence names it
and refers to the generated C source instead.

The output is a function of the model and the banner only: no dates, no
paths, no iteration over unordered containers.
"""
from __future__ import annotations

import pathlib
import re
import unicodedata

import sympy
from sympy.printing.latex import LatexPrinter

from .lagrange import LAGRANGE_MAX_JOINTS
from .numeric import MAX_TERMS, TOO_LONG
from .trig import absolute_angles, shortest

__all__ = ["emit_latex", "MAX_OPS"]

#: Entries with more operations than this (``sympy.count_ops``) are not printed in symbols.
MAX_OPS = 3000

#: Entries of the numeric document with more terms than this are not printed (the Coriolis terms of a
#: 7-joint arm with full inertia tensors have thousands: pages of numbers no one reads).
NUMERIC_MAX_TERMS = 1000

#: Width budget of one line of a displayed equation, in the units of `_width`.
LINE_WIDTH = 85

_PAR_OPEN = r"\Bigl("
_PAR_CLOSE = r"\Bigr)"


# --------------------------------------------------------------------------
# numbers and the printer
# --------------------------------------------------------------------------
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


class _Printer(LatexPrinter):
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
        return _number(expr, self.digits)

    def _print_Float(self, expr):
        return _number(expr, self.digits)


def _number(value, digits: int | None = None) -> str:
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
        return _float(float(value))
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


def _float(x: float) -> str:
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


def _symbol_names(model) -> dict:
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


# --------------------------------------------------------------------------
# sums of terms, split into chunks that lines may break between
# --------------------------------------------------------------------------
class _Terms:
    """Prints terms as ``(negative, body)`` pairs with a fixed order of factors."""

    def __init__(self, model, digits: int | None = None):
        self.digits = digits
        self.printer = _Printer({"symbol_names": _symbol_names(model), "fold_func_brackets": True}, digits)
        params = model.params
        rank = {}
        for k, sym in enumerate(s for b in params.barycentric for s in b.symbols()):
            rank[sym] = (0, k)
        for k, sym in enumerate(params.symbols):
            rank.setdefault(sym, (1, k))
        for k, sym in enumerate((*model.qd, *model.qdd, *model.q)):
            rank.setdefault(sym, (2, k))
        self.rank = rank

    def latex(self, expr) -> str:
        return self.printer.doprint(expr)

    def _factor_key(self, f):
        base = f.base if f.is_Pow else f
        if base in self.rank:
            cls, k = self.rank[base]
            return (0, (cls, int(f.is_Pow)), k)
        if isinstance(f, sympy.Abs):
            return (1, (0, 0), 0)
        if isinstance(f, sympy.Piecewise):
            return (4, (0, 0), 0)
        if f.is_Add or (f.is_Pow and f.base.is_Add):
            return (3, (0, 0), 0)
        return (2, (0, 0), 0)

    def term(self, term) -> tuple[bool, str]:
        """``term`` (a product) as its sign and the LaTeX of its magnitude."""
        coeff, rest = term.as_coeff_Mul()
        negative = bool(coeff < 0)
        coeff = -coeff if negative else coeff
        parts = []
        if coeff != 1 or rest == 1:
            parts.append(_number(coeff, self.digits))
        if rest != 1:
            factors = sympy.Mul.make_args(rest)
            keyed = sorted(
                ((self._factor_key(f), sympy.default_sort_key(f), f) for f in factors),
                key=lambda t: (t[0], t[1]),
            )
            for _, _, f in keyed:
                if f.is_Add:
                    # a sum inside a product: its terms printed as every other term is
                    text = rf"\left({' '.join(_chunks_of_terms(self.sum(f)))}\right)"
                elif f.is_Pow and f.base.is_Add and f.exp.is_Integer and f.exp > 0:
                    text = rf"\left({' '.join(_chunks_of_terms(self.sum(f.base)))}\right)^{{{int(f.exp)}}}"
                else:
                    text = self.latex(f)
                parts.append(text)
        return negative, " ".join(parts)

    def sum(self, expr) -> list[tuple[bool, str]]:
        """The terms of ``expr`` in SymPy's print order."""
        expr = sympy.sympify(expr)
        if expr == 0:
            return []
        terms = expr.as_ordered_terms() if expr.is_Add else [expr]
        return [self.term(t) for t in terms]


def _chunks_of_terms(terms) -> list[str]:
    """Join signed terms into chunks, each with its leading operator."""
    out = []
    for k, (negative, body) in enumerate(terms):
        if k == 0:
            out.append(("- " if negative else "") + body)
        else:
            out.append(("- " if negative else "+ ") + body)
    return out


def _group_chunks(factor: str, inner: list[tuple[bool, str]], first: bool) -> list[str]:
    """``factor (inner...)`` as chunks; a common minus sign is taken out."""
    negate = all(neg for neg, _ in inner)
    if negate:
        inner = [(False, body) for _, body in inner]
    lead = ("- " if negate else "") if first else ("- " if negate else "+ ")
    body = _chunks_of_terms(inner)
    body[0] = f"{lead}{factor} {_PAR_OPEN}{body[0]}"
    body[-1] = f"{body[-1]}{_PAR_CLOSE}"
    return body


def _width(tex: str) -> float:
    """A rough printed width of a piece of math, in characters."""
    s = re.sub(r"\\(left|right|Bigl|Bigr|bigl|bigr)(?![a-zA-Z])", "", tex)
    s = re.sub(r"\\(sin|cos|tan)(?![a-zA-Z])", "www", s)
    s = re.sub(r"\\(dot|ddot|bar|mathrm|text|frac|sqrt)(?![a-zA-Z])", "", s)
    s = re.sub(r"\\quad(?![a-zA-Z])", "ww", s)
    s = re.sub(r"\\[a-zA-Z]+", "w", s)
    s = s.replace("\\,", "").replace("\\", "")
    width = 0.0
    script = []  # per open brace: is it a sub/superscript group?
    pending = False
    for ch in s:
        if ch in "_^":
            pending = True
            continue
        small = any(script) or pending
        if ch == "{":
            script.append(pending)
            pending = False
            continue
        if ch == "}":
            if script:
                script.pop()
            continue
        pending = False
        if ch == " ":
            continue
        if ch in "+-=" and not small:
            width += 2.2
        else:
            width += 0.6 if small else 1.0
    return width


def _break_lines(chunks: list[str], first_budget: float) -> list[str]:
    """Pack chunks greedily into lines of at most `LINE_WIDTH` (the first one shorter)."""
    lines: list[str] = []
    current: list[str] = []
    used = 0.0
    budget = first_budget
    for chunk in chunks:
        w = _width(chunk)
        if current and used + w > budget:
            lines.append(" ".join(current))
            current, used, budget = [], 0.0, LINE_WIDTH - 3
        current.append(chunk)
        used += w
    if current:
        lines.append(" ".join(current))
    return lines or ["0"]


# --------------------------------------------------------------------------
# entries grouped by parameter, each coefficient in its shortest form
# --------------------------------------------------------------------------
def _groups(expr, outer, inner, simplify) -> list[tuple[sympy.Expr, list[sympy.Expr]]]:
    """``expr`` as ``sum_k outer_k * sum(terms_k)``, grouped by the monomials of ``outer``.

    ``expr`` is a polynomial in ``outer`` and ``inner``.  The coefficient of
    each monomial (a trigonometric polynomial of the joint angles) is brought
    to the form ``simplify`` returns; a group's terms are those coefficients
    times their ``inner`` monomials.  The groups follow the order of
    ``outer``; the terms without an ``outer`` symbol (factor 1) come last.
    """
    expr = sympy.expand(expr)
    if expr == 0:
        return []
    poly = sympy.Poly(expr, *outer, *inner)
    nout = len(outer)
    collected: dict[tuple, list] = {}
    for monom, coeff in poly.terms():
        coeff = simplify(coeff)
        if coeff == 0:
            continue
        mono = sympy.Mul(*[g**k for g, k in zip(inner, monom[nout:])])
        if mono == 1:
            parts = list(sympy.Add.make_args(coeff))
        elif coeff.is_Add:
            parts = [sympy.Mul(mono, coeff, evaluate=False)]
        else:
            parts = [coeff * mono]
        collected.setdefault(tuple(monom[:nout]), []).extend(parts)

    def order(key):
        nz = [k for k, e in enumerate(key) if e]
        return (0, nz, key) if nz else (1, [], key)

    return [
        (sympy.Mul(*[g**e for g, e in zip(outer, key)]), collected[key])
        for key in sorted(collected, key=order)
    ]


def _term_chunks(terms: "_Terms", term, first: bool) -> list[str]:
    """One term as chunks: a product with a sum in it opens a group that lines may break in."""
    coeff, rest = term.as_coeff_Mul()
    sums = [f for f in sympy.Mul.make_args(rest) if f.is_Add]
    if len(sums) == 1 and len(sympy.Add.make_args(sums[0])) > 2:
        inner = sums[0]
        outside = sympy.Mul(coeff, *[f for f in sympy.Mul.make_args(rest) if f is not inner], evaluate=False)
        negative, factor = terms.term(outside) if outside != 1 else (False, "")
        parts = [terms.term(t) for t in inner.as_ordered_terms()]
        if negative:
            parts = [(not neg, body) for neg, body in parts]
        if factor in ("", "1"):
            return _continue(_chunks_of_terms(parts), first)
        return _group_chunks(factor, parts, first)
    return _continue(_chunks_of_terms([terms.term(term)]), first)


def _expr_chunks(terms: "_Terms", expr) -> list[str]:
    """Chunks of ``expr``: its terms, a factored term as a group of its own."""
    expr = sympy.sympify(expr)
    chunks: list[str] = []
    for t in expr.as_ordered_terms() if expr.is_Add else [expr]:
        chunks.extend(_term_chunks(terms, t, not chunks))
    return chunks or ["0"]


def _grouped_chunks(terms: "_Terms", expr, outer, inner, simplify) -> list[str]:
    """Chunks of ``expr`` grouped by ``outer`` (see `_groups`): ``outer_k (inner terms)``."""
    chunks: list[str] = []
    for factor, parts in _groups(expr, outer, inner, simplify):
        first = not chunks
        if factor == 1:
            for t in parts:
                chunks.extend(_term_chunks(terms, t, not chunks))
        elif len(parts) == 1:
            chunks.extend(_term_chunks(terms, factor * parts[0], first))
        else:
            chunks.extend(_group_chunks(terms.latex(factor), [terms.term(t) for t in parts], first))
    return chunks or ["0"]


def _continue(chunks: list[str], first: bool) -> list[str]:
    """Give the first of ``chunks`` a leading ``+`` unless it opens the expression."""
    if first or not chunks or chunks[0].startswith("- "):
        return chunks
    return ["+ " + chunks[0], *chunks[1:]]


# --------------------------------------------------------------------------
# the document model: blocks rendered to both syntaxes
# --------------------------------------------------------------------------
class _Text:
    """A run of prose: ("t", text), ("m", inline math), ("c", code name) and ("u", unit) pieces."""

    def __init__(self, *pieces):
        self.pieces = list(pieces)


def _txt(text):
    """Prose."""
    return ("t", text)


def _math(tex):
    """Inline math."""
    return ("m", tex)


_TEX_ESCAPES = {
    "\\": r"\textbackslash{}",
    "{": r"\{",
    "}": r"\}",
    "_": r"\_",
    "^": r"\^{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "~": r"\textasciitilde{}",
    "<": r"\textless{}",
    ">": r"\textgreater{}",
    "|": r"\textbar{}",
    '"': "''",
}

_UNICODE_TEX = {
    "\u2013": "--",
    "\u2014": "---",
    "\u2018": "`",
    "\u2019": "'",
    "\u201c": "``",
    "\u201d": "''",
    "\u00a0": "~",
    "\u00b2": r"\textsuperscript{2}",
    "\u00b3": r"\textsuperscript{3}",
    "\u00b0": r"\ensuremath{^\circ}",
    "\u00b5": r"\ensuremath{\mu}",
    "\u03bc": r"\ensuremath{\mu}",
    "\u00b1": r"\ensuremath{\pm}",
    "\u00d7": r"\ensuremath{\times}",
    "\u2212": "-",
}


def _tex_text(text: str) -> str:
    """Escape prose for LaTeX; non-ASCII characters become ASCII or LaTeX commands."""
    out = []
    for ch in text:
        if ch in _TEX_ESCAPES:
            out.append(_TEX_ESCAPES[ch])
        elif ord(ch) < 128:
            out.append(ch if ch.isprintable() else " ")
        elif ch in _UNICODE_TEX:
            out.append(_UNICODE_TEX[ch])
        else:
            base = unicodedata.normalize("NFKD", ch)
            accents = {"\u0301": "'", "\u0300": "`", "\u0308": '"', "\u0302": "^", "\u0303": "~", "\u0327": "c"}
            if len(base) == 2 and base[0].isascii() and base[1] in accents:
                cmd = accents[base[1]]
                out.append(rf"\{cmd}{{{base[0]}}}" if cmd != "c" else rf"\c{{{base[0]}}}")
            else:
                ascii_ = "".join(c for c in base if c.isascii() and c.isprintable())
                out.append(_tex_text(ascii_) if ascii_ else "?")
    return "".join(out)


_MD_SPECIAL = set("\\`*_[]|#$")


def _md_text(text: str) -> str:
    """Escape prose for Markdown (``<`` only where it could open an HTML tag)."""
    out = []
    for k, ch in enumerate(text):
        after = text[k + 1 : k + 2]
        if ch in _MD_SPECIAL or (ch == "<" and (after.isalpha() or after in ("/", "!", "?"))):
            out.append("\\" + ch)
        else:
            out.append(ch)
    return "".join(out)


def _code(text):
    """A name, in typewriter type."""
    return ("c", text)


def _render_code_tex(s):
    return rf"\texttt{{{_tex_text(s)}}}"


class _Heading:
    def __init__(self, level: int, text: _Text):
        self.level, self.text = level, text


class _Contents:
    """The table of contents: a linked list of the sections that follow."""


class _Para:
    def __init__(self, text: _Text):
        self.text = text


class _Equations:
    """Displayed equations: rows of (lhs, [line, ...]); one aligned block."""

    def __init__(self, rows):
        self.rows = rows


class _Table:
    """A table: headers and rows of `_Text` cells; ``spec`` is the LaTeX column spec."""

    def __init__(self, spec: str, headers, rows):
        self.spec, self.headers, self.rows = spec, headers, rows


def _equation(lhs: str, chunks: list[str]):
    return (lhs, _break_lines(chunks, LINE_WIDTH - _width(lhs) - 3))


# --------------------------------------------------------------------------
# content
# --------------------------------------------------------------------------
def _index(n: int, *idx: int) -> str:
    return ("," if n > 9 else "").join(str(i) for i in idx)


def _too_large(name: str, size: int | None, robot: str, functions: tuple[str, ...], numeric: bool = False) -> _Para:
    if size is None:  # derive.numeric.TOO_LONG
        what = (f" has more than {MAX_TERMS} terms with the robot file's numbers (or needs more work than the "
                "derivation spends on the numeric document), too many to compute; see ")
    elif numeric:
        what = (f" has {size} terms with the robot file's numbers, too many to read (the limit is "
                f"{NUMERIC_MAX_TERMS}); see ")
    else:
        what = f" has {size} operations, too many to print (the limit is {MAX_OPS}); see "
    pieces = [_txt("The entry "), _math(name), _txt(what)]
    for k, fn in enumerate(functions):
        if k:
            pieces.append(_txt(" and "))
        pieces.append(_code(f"{robot}_{fn}"))
    pieces += [_txt(" in the generated C source "), _code(f"{robot}.c")]
    if not numeric:
        pieces += [_txt(", or the entry with the robot file's numbers in "), _code("equations_numeric.md")]
    pieces.append(_txt("."))
    return _Para(_Text(*pieces))


class _Context:
    """What every section needs: the model, its numbers, the printer and the block list."""

    def __init__(self, model, numeric, digits: int | None):
        self.model = model
        self.numeric = numeric
        self.is_numeric = digits is not None
        self.terms = _Terms(model, digits)
        self.robot = model.robot
        self.params = model.params
        self.n = model.n
        self.bary = [s for b in model.params.barycentric for s in b.symbols()]
        angles = absolute_angles(model.robot, model.q)
        # fu is left out: it is slow, and the tests hold every printed coefficient to be no longer than its form
        self.short = lambda expr: shortest(expr, model.q, angles, fu=False)
        self.blocks: list = []

    def add(self, block):
        # consecutive equations share one aligned block, as a hand-written derivation does
        if isinstance(block, _Equations) and self.blocks and isinstance(self.blocks[-1], _Equations):
            self.blocks[-1] = _Equations(self.blocks[-1].rows + block.rows)
        else:
            self.blocks.append(block)

    def entry(self, name: str, expr, *, outer=(), inner=(), functions=()):
        """Print ``name = expr``: grouped by ``outer`` with ``inner`` inside (see `_groups`), or whole."""
        if expr == TOO_LONG:
            self.add(_too_large(name, None, self.robot.name, functions, numeric=True))
            return
        if self.is_numeric:
            count = len(sympy.Add.make_args(expr))
            if count > NUMERIC_MAX_TERMS:
                self.add(_too_large(name, count, self.robot.name, functions, numeric=True))
                return
        else:
            ops = sympy.count_ops(expr)
            if ops > MAX_OPS:
                self.add(_too_large(name, ops, self.robot.name, functions))
                return
        if outer or inner:
            chunks = _grouped_chunks(self.terms, expr, list(outer), list(inner), self.short)
        else:
            chunks = _expr_chunks(self.terms, self.short(expr))
        self.add(_Equations([_equation(name, chunks)]))


def _title(ctx: _Context):
    robot, n = ctx.robot, ctx.n
    if ctx.is_numeric:
        add_title = _Text(_txt("Equations of motion of "), _code(robot.name), _txt(", with the robot file's numbers"))
    else:
        add_title = _Text(_txt("Equations of motion of "), _code(robot.name))
    ctx.add(_Heading(0, add_title))
    if robot.description:
        # one paragraph: a line break in the description must not start a heading or a list in Markdown
        ctx.add(_Para(_Text(_txt(" ".join(robot.description.split()).rstrip(".") + "."))))
    if ctx.is_numeric:
        ctx.add(
            _Para(
                _Text(
                    _txt("Every runtime parameter (masses, centres of mass, inertias, motor and friction terms, "
                         "payload, gravity) has the value of the robot file, listed in the last section; numbers "
                         f"are printed to {ctx.terms.digits} significant digits and terms that vanish exactly are "
                         "left out. The same equations in symbols, as functions of the parameters, are in "),
                    _code("equations.md"),
                    _txt(" ("),
                    _code("equations.tex"),
                    _txt(")."),
                )
            )
        )
    else:
        ctx.add(
            _Para(
                _Text(
                    _txt("The equations below keep every inertial, motor and friction parameter and gravity as a "
                         "symbol, as the generated functions take them at run time; the same equations with the "
                         "robot file's numbers substituted are in "),
                    _code("equations_numeric.md"),
                    _txt(" ("),
                    _code("equations_numeric.tex"),
                    _txt(")."),
                )
            )
        )
    ctx.add(_Para(_Text(_txt(f"The {n} joint torques (forces, for prismatic joints) of the robot satisfy"))))
    ctx.add(_Equations([(r"\tau", [r"M(q)\,\ddot{q} + C(q, \dot{q})\,\dot{q} + G(q) + F(\dot{q})"])]))
    standard = robot.convention == "standard"
    if standard:
        conv = (
            r"A_{i} = R_{z}(\theta_{i})\, T_{z}(d_{i})\, T_{x}(a_{i})\, R_{x}(\alpha_{i})",
            "standard (distal) Denavit-Hartenberg convention",
            ("joint ", "i", " moves about the z axis of frame ", "i-1"),
        )
    else:
        conv = (
            r"A_{i} = R_{x}(\alpha_{i-1})\, T_{x}(a_{i-1})\, R_{z}(\theta_{i})\, T_{z}(d_{i})",
            "modified (proximal, Craig) Denavit-Hartenberg convention",
            ("joint ", "i", " moves about the z axis of frame ", "i"),
        )
    gravity = r"g = (g_{x}, g_{y}, g_{z})" if not ctx.is_numeric else "g"
    ctx.add(
        _Para(
            _Text(
                _txt("with "),
                _math("q = (" + ", ".join(f"q_{{{i}}}" for i in range(1, n + 1)) + ")" if n <= 3 else rf"q = (q_{{1}}, \dots, q_{{{n}}})"),
                _txt(" the joint coordinates, "),
                _math(r"M(q)"),
                _txt(" the (symmetric) inertia matrix, "),
                _math(r"C(q, \dot{q})\,\dot{q}"),
                _txt(" the Coriolis and centrifugal terms, "),
                _math("G(q)"),
                _txt(" the gravity terms and "),
                _math(r"F(\dot{q})"),
                _txt(" the joint friction. The frames follow the " + conv[1] + ": the transform from frame "),
                _math("i-1"),
                _txt(" to frame "),
                _math("i"),
                _txt(" is "),
                _math(conv[0]),
                _txt(", where " + conv[2][0]),
                _math(conv[2][1]),
                _txt(conv[2][2]),
                _math(conv[2][3]),
                _txt("; a revolute joint adds "),
                _math("q_{i}"),
                _txt(" to "),
                _math(r"\theta_{i}"),
                _txt(", a prismatic one to "),
                _math("d_{i}"),
                _txt(". Frame 0 is the base frame; the inertial parameters of link "),
                _math("i"),
                _txt(" are given in frame "),
                _math("i"),
                _txt(", gravity "),
                _math(gravity),
                _txt(" in frame 0. Lengths are in m and angles in rad; the units of the parameters are listed in the table of runtime parameters at the end."),
            )
        )
    )
    ctx.add(_Contents())


def _dh(ctx: _Context):
    robot, model, terms = ctx.robot, ctx.model, ctx.terms
    n = ctx.n
    standard = robot.convention == "standard"
    ctx.add(_Heading(1, _Text(_txt("Denavit-Hartenberg parameters"))))
    sub = "i" if standard else "i-1"
    headers = [
        _Text(_math("i")),
        _Text(_txt("joint")),
        _Text(_math(f"a_{{{sub}}}"), _txt(" (m)")),
        _Text(_math(rf"\alpha_{{{sub}}}"), _txt(" (rad)")),
        _Text(_math("d_{i}"), _txt(" (m)")),
        _Text(_math(r"\theta_{i}"), _txt(" (rad)")),
    ]
    rows = []
    for i, (link, qi) in enumerate(zip(robot.links, model.q), start=1):
        revolute = link.joint == "revolute"
        theta = link.theta + qi if revolute else link.theta
        d = link.d if revolute else link.d + qi
        rows.append(
            [
                _Text(_math(str(i))),
                _Text(_txt(link.joint)),
                _Text(_math(terms.latex(link.a))),
                _Text(_math(terms.latex(link.alpha))),
                _Text(_math(terms.latex(d))),
                _Text(_math(terms.latex(theta))),
            ]
        )
    ctx.add(_Table("rlcccc", headers, rows))
    tool = robot.tool
    xyz = ", ".join(terms.latex(v) for v in tool.xyz)
    rpy = ", ".join(terms.latex(v) for v in tool.rpy)
    ctx.add(
        _Para(
            _Text(
                _txt("The tool point is "),
                _math(rf"t = ({xyz})"),
                _txt(f" m in frame {n}, the tool frame turned by roll, pitch, yaw "),
                _math(f"({rpy})"),
                _txt(" rad from it (about x, y, z of frame "),
                _math(str(n)),
                _txt(", applied as "),
                _math(r"R_{z}\,R_{y}\,R_{x}"),
                _txt(")."),
            )
        )
    )
    ctx.add(_Heading(2, _Text(_txt("Link transforms"))))
    ctx.add(
        _Para(
            _Text(
                _txt("The homogeneous transform from frame "),
                _math("i-1"),
                _txt(" to frame "),
                _math("i"),
                _txt(", from the table:"),
            )
        )
    )
    for i, A in enumerate(ctx.numeric.transforms, start=1):
        if A.has(TOO_LONG):
            ctx.add(_too_large(f"A_{{{i}}}", None, ctx.robot.name, ("tool_pose",), numeric=True))
        else:
            ctx.add(_Equations([(f"A_{{{i}}}", [_matrix(terms, A)])]))


def _matrix(terms: "_Terms", A) -> str:
    rows = [" & ".join(" ".join(_expr_chunks(terms, A[r, c])) for c in range(A.cols)) for r in range(A.rows)]
    return r"\begin{pmatrix} " + r" \\ ".join(rows) + r" \end{pmatrix}"


def _kinematics(ctx: _Context):
    num, n = ctx.numeric, ctx.n
    ctx.add(_Heading(1, _Text(_txt("Kinematics"))))
    ctx.add(_Heading(2, _Text(_txt("Tool position"))))
    ctx.add(
        _Para(
            _Text(
                _txt("The tool point "),
                _math("t"),
                _txt(" in the base frame, "),
                _math(rf"A_{{1}} \cdots A_{{{n}}}\, (t, 1)^{{T}}"),
                _txt(":"),
            )
        )
    )
    for axis, value in zip("xyz", num.tool_position):
        ctx.entry(axis, value, functions=("tool_pose",))
    ctx.add(_Heading(2, _Text(_txt("Jacobian"))))
    ctx.add(
        _Para(
            _Text(
                _txt("The geometric Jacobian "),
                _math("J"),
                _txt(f" (6 by {n}) of the tool point, in the base frame: rows 1 to 3 give its linear velocity "),
                _math(r"\dot{x} = J_{1:3}\, \dot{q}"),
                _txt(", rows 4 to 6 the angular velocity of the tool frame. The entries not listed are 0."),
            )
        )
    )
    J = num.jacobian
    for r in range(J.rows):
        for c in range(J.cols):
            if J[r, c] != 0:
                ctx.entry(f"J_{{{_index(max(6, n), r + 1, c + 1)}}}", J[r, c], functions=("jacobian",))


def _barycentric(ctx: _Context):
    params, terms, n = ctx.params, ctx.terms, ctx.n
    tool = ctx.robot.tool
    ctx.add(_Heading(1, _Text(_txt("Barycentric parameters"))))
    ctx.add(
        _Para(
            _Text(
                _txt("The dynamics are linear in the barycentric parameters of each link "),
                _math("i"),
                _txt(": the mass "),
                _math(r"\bar{m}_{i}"),
                _txt(", the first moment of mass "),
                _math(r"h_{i} = (h_{i,x}, h_{i,y}, h_{i,z})"),
                _txt(" and the inertia tensor "),
                _math(r"L_{i}"),
                _txt(" about the origin of frame "),
                _math("i"),
                _txt(" (elements "),
                _math(r"L_{i,xx}, L_{i,yy}, L_{i,zz}, L_{i,xy}, L_{i,yz}, L_{i,xz}"),
                _txt("), all in frame "),
                _math("i"),
                _txt(", and the armature "),
                _math(r"I_{a,i}"),
                _txt(" (the motor inertia reflected through the gear). From the runtime parameters (mass "),
                _math("m_{i}"),
                _txt(", centre of mass "),
                _math(r"c_{i} = (c_{i,x}, c_{i,y}, c_{i,z})"),
                _txt(", inertia tensor "),
                _math("I_{i}"),
                _txt(" about the centre of mass with elements "),
                _math(r"I_{i,xx}, \dots, I_{i,xz}"),
                _txt(" (tensor elements: "),
                _math(r"I_{i,xy} = -\int x y \, dm"),
                _txt("), motor inertia "),
                _math("J_{m,i}"),
                _txt(" and gear ratio "),
                _math("N_{i}"),
                _txt(") they are, by the parallel-axis theorem,"),
            )
        )
    )
    ctx.add(
        _Equations(
            [
                (r"\bar{m}_{i}", ["m_{i}"]),
                (r"h_{i}", [r"m_{i}\, c_{i}"]),
                (r"L_{i}", [r"I_{i} + m_{i} \bigl(c_{i}^{T} c_{i}\, \mathbf{1} - c_{i}\, c_{i}^{T}\bigr)"]),
                (r"I_{a,i}", [r"J_{m,i}\, N_{i}^{2}"]),
            ]
        )
    )
    ctx.add(
        _Para(
            _Text(
                _txt("The payload, a point mass "),
                _math("m_{p}"),
                _txt(" at the tool point "),
                _math("t"),
                _txt(", is added to the last link: "),
                _math(rf"\bar{{m}}_{{{n}}} \mathrel{{+}}= m_{{p}}"),
                _txt(", "),
                _math(rf"h_{{{n}}} \mathrel{{+}}= m_{{p}}\, t"),
                _txt(", "),
                _math(rf"L_{{{n}}} \mathrel{{+}}= m_{{p}} \bigl(t^{{T}} t\, \mathbf{{1}} - t\, t^{{T}}\bigr)"),
                _txt(". Link by link:"),
            )
        )
    )
    values = params.barycentric_values(tool.xyz)
    per_link = len(params.barycentric[0].symbols()) if params.barycentric else 0
    for i in range(n):
        rows = []
        for sym, value in values[i * per_link : (i + 1) * per_link]:
            rows.append(_equation(terms.latex(sym), _chunks_of_terms(terms.sum(value)) or ["0"]))
        ctx.add(_Equations(rows))


def _dynamics(ctx: _Context):
    model, num, n = ctx.model, ctx.numeric, ctx.n
    params = ctx.params
    ctx.add(_Heading(1, _Text(_txt("Equations of motion"))))
    if ctx.is_numeric:
        intro = _Text(
            _txt("Each entry is a sum of trigonometric terms of the joint angles, each with its number, in the "
                 "shortest form found. The joint torques are"),
        )
    else:
        intro = _Text(
            _txt("Every entry of "),
            _math("M"),
            _txt(", "),
            _math("C"),
            _txt(" and "),
            _math("G"),
            _txt(" is linear in the barycentric parameters"
                 + (" and is printed grouped by them, each coefficient in the shortest trigonometric form found."
                    if model.M is not None else ".")
                 + " The joint torques are"),
        )
    ctx.add(_Para(intro))
    tau_rows = []
    for i in range(1, n + 1):
        parts = [f"M_{{{_index(n, i, j)}}}\\, \\ddot{{q}}_{{{j}}}" for j in range(1, n + 1)]
        if n <= 4:
            parts += [f"C_{{{_index(n, i, j)}}}\\, \\dot{{q}}_{{{j}}}" for j in range(1, n + 1)]
        else:
            parts.append(rf"\bigl(C\,\dot{{q}}\bigr)_{{{i}}}")
        parts += [f"G_{{{i}}}", f"F_{{{i}}}"]
        tau_rows.append(_equation(f"\\tau_{{{i}}}", _chunks_of_terms([(False, part) for part in parts])))
    ctx.add(_Equations(tau_rows))
    ctx.add(_Para(_Text(_txt("with "), _math(r"M_{kj} = M_{jk}"), _txt("."))))

    symbolic_closed = not ctx.is_numeric and model.M is not None
    if not ctx.is_numeric and model.M is None:
        ctx.add(
            _Para(
                _Text(
                    _txt("The closed form in symbols is built for arms of up to "
                         f"{LAGRANGE_MAX_JOINTS} joints whose twists are multiples of a right angle and whose "
                         "inertia matrix is short enough to read; it is not built for this arm. The entries "
                         "with the robot file's numbers are in "),
                    _code("equations_numeric.md"),
                    _txt(". The generated functions compute "),
                    _math("M"),
                    _txt(" by the composite-rigid-body algorithm, "),
                    _math("C"),
                    _txt(" in Christoffel form as half the velocity Jacobian of the Newton-Euler velocity terms, "
                         "and "),
                    _math("G"),
                    _txt(" and the joint torques by the recursive Newton-Euler algorithm, each as straight-line "
                         "code over the barycentric parameters; manifest.json gives the size of each."),
                )
            )
        )
    else:
        M = model.M if symbolic_closed else num.M
        C = model.C if symbolic_closed else num.C
        G = model.G if symbolic_closed else num.G
        outer = ctx.bary if symbolic_closed else ()
        ctx.add(_Heading(2, _Text(_txt("Inertia matrix"))))
        ctx.add(_Para(_Text(_txt("The upper triangle; "), _math("M"), _txt(" is symmetric."))))
        for j in range(n):
            for k in range(j, n):
                ctx.entry(f"M_{{{_index(n, j + 1, k + 1)}}}", M[j, k], outer=outer, functions=("mass_matrix",))

        ctx.add(_Heading(2, _Text(_txt("Coriolis and centrifugal terms"))))
        ctx.add(
            _Para(
                _Text(
                    _math("C"),
                    _txt(" is formed from the Christoffel symbols of "),
                    _math("M"),
                    _txt(", so that "),
                    _math(r"\dot{M} - 2C"),
                    _txt(" is skew-symmetric:"),
                )
            )
        )
        ctx.add(
            _Equations(
                [
                    (r"C_{kj}", [r"\sum_{i=1}^{%d} c_{ijk}\, \dot{q}_{i}" % n]),
                    (
                        r"c_{ijk}",
                        [
                            r"\frac{1}{2} \left(\frac{\partial M_{kj}}{\partial q_{i}} + \frac{\partial M_{ki}}{\partial q_{j}}"
                            r" - \frac{\partial M_{ij}}{\partial q_{k}}\right)"
                        ],
                    ),
                ]
            )
        )
        if C is not None:
            ctx.add(_Para(_Text(_txt("The entries of "), _math("C"), _txt(", every one:"))))
            for k in range(n):
                for j in range(n):
                    ctx.entry(f"C_{{{_index(n, k + 1, j + 1)}}}", C[k, j], outer=outer, inner=model.qd,
                              functions=("coriolis_matrix",))
        else:
            ctx.add(_Para(_Text(_txt(f"For {n} joints the {n * n} entries of "), _math("C"),
                                _txt(" are not printed; the entries of the vector "), _math(r"C(q, \dot{q})\,\dot{q}"),
                                _txt(" are"))))
            for i in range(n):
                ctx.entry(rf"\bigl(C\,\dot{{q}}\bigr)_{{{i + 1}}}", num.Cqd[i], inner=model.qd,
                          functions=("coriolis_matrix", "nonlinear_effects"))

        ctx.add(_Heading(2, _Text(_txt("Gravity"))))
        for i in range(n):
            ctx.entry(f"G_{{{i + 1}}}", G[i], outer=outer, inner=params.gravity if symbolic_closed else (),
                      functions=("gravity",))

    ctx.add(_Heading(2, _Text(_txt("Friction"))))
    ctx.add(
        _Para(
            _Text(
                _txt("Viscous and Coulomb friction, given motor side and reflected through the gear ratio "),
                _math("N_{i}"),
                _txt(" ("),
                _math(r"T_{c+,i}"),
                _txt(" acts for "),
                _math(r"\dot{q}_{i} > 0"),
                _txt(", "),
                _math(r"T_{c-,i}"),
                _txt(" for "),
                _math(r"\dot{q}_{i} < 0"),
                _txt("):"),
            )
        )
    )
    F = num.friction if ctx.is_numeric else model.friction
    for i in range(n):
        ctx.add(_Equations([_equation(f"F_{{{i + 1}}}", _chunks_of_terms(ctx.terms.sum(F[i])) or ["0"])]))


def _parameters(ctx: _Context):
    params, terms = ctx.params, ctx.terms
    ctx.add(_Heading(1, _Text(_txt("Runtime parameters"))))
    if ctx.is_numeric:
        lead = _txt(f"The values substituted above: the defaults of the robot file, in the order of the parameter "
                    f"vector p of the generated functions ({len(params.parameters)} entries):")
    else:
        lead = _txt(f"The entries of the parameter vector p of the generated functions, in order "
                    f"({len(params.parameters)} entries), with the defaults of the robot file:")
    ctx.add(_Para(_Text(lead)))
    headers = [_Text(_txt("name")), _Text(_txt("symbol")), _Text(_txt("unit")), _Text(_txt("default")), _Text(_txt("description"))]
    rows = []
    for prm in params.parameters:
        rows.append(
            [
                _Text(_code(prm.name)),
                _Text(_math(terms.latex(prm.symbol))),
                _Text(("u", prm.unit)),
                _Text(_math(_float(prm.default))),
                _Text(_txt(prm.description)),
            ]
        )
    ctx.add(_Table(r"lllrp{0.45\textwidth}", headers, rows))


#: The regressor's entries are printed for arms with the closed form and at most this many joints.
REGRESSOR_MAX_JOINTS = 3


def base_name(ctx: _Context, base, r: int) -> str:
    """The LaTeX name of base parameter r: its kept parameter's, with a superscript R if regrouped."""
    symbol = ctx.model.regressor.parameters[base.columns[r]].symbol
    return ctx.terms.latex(symbol) + ("^{R}" if base.names[r].endswith("R") else "")


def _regressor(ctx: _Context, base):
    model, terms, n = ctx.model, ctx.terms, ctx.n
    reg = model.regressor
    ctx.add(_Heading(1, _Text(_txt("Regressor and base parameters"))))
    ctx.add(_Para(_Text(
        _txt("Every term of the dynamics is linear in the "), _math(f"{len(reg.parameters)}"),
        _txt(" dynamic parameters "), _math(r"\pi"), _txt(", so that "),
        _math(r"\tau = Y(q, \dot{q}, \ddot{q})\, \pi"),
        _txt(" exactly (generated as "), _code(f"{ctx.robot.name}_regressor"), _txt("; the Slotine–Li form "),
        _math(r"Y_{sl}(q, \dot{q}, \dot{q}_{r}, \ddot{q}_{r})\, \pi = M \ddot{q}_{r} + C \dot{q}_{r} + G + F"),
        _txt(" as "), _code(f"{ctx.robot.name}_regressor_sl"), _txt("). The entries of "), _math(r"\pi"),
        _txt(", in order (the payload is part of the last link's):"))))
    headers = [_Text(_txt("index")), _Text(_txt("name")), _Text(_txt("symbol")), _Text(_txt("unit")),
               _Text(_txt("meaning"))]
    rows = [[_Text(_math(str(k + 1))), _Text(_code(d.name)), _Text(_math(terms.latex(d.symbol))), _Text(("u", d.unit)),
             _Text(_txt(d.description))] for k, d in enumerate(reg.parameters)]
    ctx.add(_Table(r"rllll", headers, rows))
    if model.M is not None and n <= REGRESSOR_MAX_JOINTS and not ctx.is_numeric:
        ctx.add(_Heading(2, _Text(_txt("The regressor"))))
        ctx.add(_Para(_Text(
            _txt("The entries of "), _math("Y"), _txt(" that are not zero, "), _math("Y_{i,k}"),
            _txt(" the coefficient of the k-th entry of "), _math(r"\pi"), _txt(" in "), _math(r"\tau_{i}"),
            _txt("; the friction columns of joint i are "), _math(r"\dot{q}_{i}"), _txt(", "),
            _math(r"[\dot{q}_{i} > 0]"), _txt(" and "), _math(r"[\dot{q}_{i} < 0]"), _txt(" in row i:"))))
        symbols = [d.symbol for d in reg.parameters]
        for i in range(n):
            tau = sympy.expand(sympy.Add(*[model.M[i, j] * model.qdd[j] + model.C[i, j] * model.qd[j]
                                           for j in range(n)]) + model.G[i])
            for k, sym in enumerate(symbols):
                if k % 14 < 11:
                    coefficient = tau.coeff(sym)
                    if coefficient != 0:
                        ctx.entry(f"Y_{{{i + 1},{k + 1}}}", coefficient, functions=("regressor",))
    if base is None:
        return
    ctx.add(_Heading(2, _Text(_txt("Base parameters"))))
    regrouped = [r for r, name in enumerate(base.names) if name.endswith("R")]
    ctx.add(_Para(_Text(
        _txt(f"The torques determine {len(base.names)} combinations of "), _math(r"\pi"),
        _txt(", the base parameters "), _math(r"\pi_{b} = K \pi"),
        _txt(" with "), _math(r"\tau = Y_{b}\, \pi_{b}"), _txt(" ("), _code(f"{ctx.robot.name}_regressor_base"),
        _txt(f"; Gautier's method: the numerical rank of Y stacked over {base.states} random states, relative "
             f"tolerance {base.rank_tolerance:g}, the columns kept link by link in Khalil's order, inertia before "
             f"first moments, mass, armature and friction). {len(regrouped)} of them are regrouped, marked R:"))))
    symbols = [d.symbol for d in model.regressor.parameters]
    for r in regrouped:
        ordered = [base.K[r][base.columns[r]] * symbols[base.columns[r]]]
        ordered += [c * sym for k, (c, sym) in enumerate(zip(base.K[r], symbols)) if c != 0 and k != base.columns[r]]
        chunks = _chunks_of_terms([terms.term(t) for t in ordered])
        ctx.add(_Equations([_equation(base_name(ctx, base, r), chunks)]))
    plain = [r for r in range(len(base.names)) if r not in regrouped]
    if plain:
        pieces = [_txt("The others are dynamic parameters as they are: ")]
        for k, r in enumerate(plain):
            pieces += ([_txt(", ")] if k else []) + [_math(base_name(ctx, base, r))]
        pieces.append(_txt(". A dynamic parameter in none of them does not act on the torques."))
        ctx.add(_Para(_Text(*pieces)))


def _content(model, numeric, digits: int | None = None, base=None) -> list:
    """The blocks of the symbolic document (``digits`` None) or of the numeric one."""
    ctx = _Context(model, numeric, digits)
    _title(ctx)
    _dh(ctx)
    _kinematics(ctx)
    if not ctx.is_numeric:
        _barycentric(ctx)
    _dynamics(ctx)
    _regressor(ctx, base)
    _parameters(ctx)
    return ctx.blocks


# --------------------------------------------------------------------------
# the two syntaxes
# --------------------------------------------------------------------------
def _unit_tex(unit: str) -> str:
    parts = []
    for tok in unit.split():
        m = re.fullmatch(r"(.*?)\^(-?\d+)", tok)
        if m:
            parts.append(f"{_tex_text(m.group(1))}$^{{{m.group(2)}}}$")
        else:
            parts.append(_tex_text(tok))
    return r"\,".join(parts)


def _text_tex(text: _Text) -> str:
    out = []
    for kind, s in text.pieces:
        if kind == "t":
            out.append(_tex_text(s))
        elif kind == "m":
            out.append(f"${s}$")
        elif kind == "c":
            out.append(_render_code_tex(s))
        else:  # unit
            out.append(_unit_tex(s))
    return "".join(out)


def _text_md(text: _Text, cell: bool = False) -> str:
    out = []
    for kind, s in text.pieces:
        if kind == "t":
            out.append(_md_text(s))
        elif kind == "m":
            out.append(f"${s}$")
        elif kind == "c":
            out.append(f"`{s}`")
        else:  # unit
            out.append(_md_text(s))
    joined = "".join(out)
    return joined.replace("|", r"\|") if cell else joined


def _sections(blocks) -> list[tuple[int, str, _Text]]:
    """The numbered sections and subsections: (level, number, title), in order."""
    out = []
    section = subsection = 0
    for block in blocks:
        if isinstance(block, _Heading) and block.level >= 1:
            if block.level == 1:
                section += 1
                subsection = 0
                out.append((1, f"{section}", block.text))
            else:
                subsection += 1
                out.append((2, f"{section}.{subsection}", block.text))
    return out


#: Rows per table in the .tex file: a ``tabular`` does not break across pages, and
#: ``longtable`` would need a second pdflatex pass.
TABLE_ROWS = 36


def _render_tex(blocks, banner, stem: str) -> str:
    out = [f"% {line}".rstrip() for line in banner]
    out.append(f"% build: pdflatex {stem}.tex (one pass), or make pdf")
    out += [
        r"\documentclass[10pt]{article}",
        r"\usepackage[margin=2cm]{geometry}",
        r"\usepackage{amsmath}",
        r"\usepackage[bookmarks=false,hidelinks]{hyperref}",
        r"\allowdisplaybreaks",
        r"\setlength{\parindent}{0pt}",
        r"\setlength{\parskip}{0.6ex}",
        r"\begin{document}",
        "",
    ]
    sections = iter(_sections(blocks))
    toc = _sections(blocks)
    for block in blocks:
        if isinstance(block, _Heading):
            if block.level == 0:
                out += [r"\begin{center}", rf"\Large\bfseries {_text_tex(block.text)}", r"\end{center}", ""]
            else:
                _, number, _ = next(sections)
                command = r"\section" if block.level == 1 else r"\subsection"
                out += [rf"\hypertarget{{s{number}}}{{}}{command}{{{_text_tex(block.text)}}}", ""]
        elif isinstance(block, _Contents):
            out.append(r"\textbf{Contents}\\")
            for level, number, text in toc:
                indent = r"\quad " if level == 2 else ""
                out.append(rf"{indent}\hyperlink{{s{number}}}{{{number}\enspace {_text_tex(text)}}}\\")
            out.append("")
        elif isinstance(block, _Para):
            out += [_text_tex(block.text), ""]
        elif isinstance(block, _Equations):
            out.append(r"\begin{align*}")
            rows = []
            for lhs, lines in block.rows:
                body = [f"{lhs} &= {lines[0]}"] + [rf"&\quad {line}" for line in lines[1:]]
                rows.append(" \\\\\n".join(body))
            out.append(" \\\\[0.5ex]\n".join(rows))
            out += [r"\end{align*}", ""]
        elif isinstance(block, _Table):
            head = " & ".join(_text_tex(h) for h in block.headers) + r" \\"
            for start in range(0, max(len(block.rows), 1), TABLE_ROWS):
                out += [r"\begin{center}", rf"\begin{{tabular}}{{{block.spec}}}", r"\hline", head, r"\hline"]
                for row in block.rows[start : start + TABLE_ROWS]:
                    out.append(" & ".join(_text_tex(c) for c in row) + r" \\")
                out += [r"\hline", r"\end{tabular}", r"\end{center}", ""]
    out.append(r"\end{document}")
    return "\n".join(out) + "\n"


def _md_comment_line(line: str) -> str:
    """A banner line inside an HTML comment, which ``-->`` (or ``--!>``) would end."""
    while "-->" in line or "--!>" in line:
        line = line.replace("-->", "- ->").replace("--!>", "- -!>")
    return line.rstrip()


def _md_anchor(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = heading.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _render_md(blocks, banner) -> str:
    out = ["<!--", *(_md_comment_line(line) for line in banner), "-->", ""]
    sections = iter(_sections(blocks))
    toc = _sections(blocks)
    for block in blocks:
        if isinstance(block, _Heading):
            if block.level == 0:
                out += [f"# {_text_md(block.text)}", ""]
            else:
                _, number, _ = next(sections)
                marks = "##" if block.level == 1 else "###"
                out += [f"{marks} {number}. {_text_md(block.text)}", ""]
        elif isinstance(block, _Contents):
            out.append("**Contents**")
            out.append("")
            for level, number, text in toc:
                title = f"{number}. {_text_md(text)}"
                indent = "  " if level == 2 else ""
                out.append(f"{indent}- [{title}](#{_md_anchor(title)})")
            out.append("")
        elif isinstance(block, _Para):
            out += [_text_md(block.text), ""]
        elif isinstance(block, _Equations):
            out += ["$$", r"\begin{aligned}"]
            rows = []
            for lhs, lines in block.rows:
                body = [f"{lhs} &= {lines[0]}"] + [rf"&\quad {line}" for line in lines[1:]]
                rows.append(" \\\\\n".join(body))
            out.append(" \\\\[0.5ex]\n".join(rows))
            out += [r"\end{aligned}", "$$", ""]
        elif isinstance(block, _Table):
            out.append("| " + " | ".join(_text_md(h, cell=True) for h in block.headers) + " |")
            aligns = {"l": ":---", "r": "---:", "c": ":---:"}
            spec = re.sub(r"p\{[^}]*\}", "l", block.spec)
            out.append("| " + " | ".join(aligns.get(ch, "---") for ch in spec) + " |")
            for row in block.rows:
                out.append("| " + " | ".join(_text_md(c, cell=True) for c in row) + " |")
            out.append("")
    while out and out[-1] == "":
        out.pop()
    return "\n".join(out) + "\n"


def _banner_lines(banner) -> list[str]:
    lines = []
    for entry in banner:
        lines.extend(str(entry).splitlines() or [""])
    return lines


#: Significant digits of the numbers of the numeric document.
DIGITS = 5


def emit_latex(model, numeric, out_dir, banner, base=None) -> list[pathlib.Path]:
    """Write the symbolic and the numeric equations of ``model`` into ``out_dir``.

    Parameters
    ----------
    model : derive.lagrange.Dynamics
        The derived model.
    numeric : derive.numeric.NumericModel
        The same model with the robot file's parameters substituted
        (`derive.numeric.numeric_model`).
    out_dir : pathlib.Path
        An existing directory.
    banner : list of str
        Plain-text lines that open every file as comments (``% `` lines in
        the .tex files, one ``<!-- ... -->`` block in the .md files).
    base : derive.regressor.BaseParameters, optional
        The base parameters, whose regrouping the documents print.

    Returns
    -------
    list of pathlib.Path
        The paths of ``equations.tex``, ``equations.md``,
        ``equations_numeric.tex`` and ``equations_numeric.md``, in that order.
    """
    out_dir = pathlib.Path(out_dir)
    lines = _banner_lines(banner)
    files = []
    for stem, digits in (("equations", None), ("equations_numeric", DIGITS)):
        blocks = _content(model, numeric, digits, base)
        files += [(out_dir / f"{stem}.tex", _render_tex(blocks, lines, stem)), (out_dir / f"{stem}.md", _render_md(blocks, lines))]
    for path, text in files:
        with open(path, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
    return [path for path, _ in files]
