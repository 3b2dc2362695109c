"""Sums of printed terms, grouped by parameter and broken into lines of a displayed equation.

`Terms` prints a product as its sign and the LaTeX of its magnitude, with a
fixed order of factors; `chunks_of_terms`, `expr_chunks` and
`grouped_chunks` turn a sum into chunks, each with its leading operator, that
a line may break between (a group ``outer_k (inner terms)`` opens with its
factor and may break inside); `equation` packs the chunks of one entry into
lines of at most `LINE_WIDTH`.
"""
from __future__ import annotations

import re

import sympy

from .format import Printer, number_latex, symbol_names

__all__ = ["LINE_WIDTH", "Terms", "chunks_of_terms", "expr_chunks", "grouped_chunks", "equation"]


#: Width budget of one line of a displayed equation, in the units of `_width`.
LINE_WIDTH = 85

_PAR_OPEN = r"\Bigl("
_PAR_CLOSE = r"\Bigr)"


class Terms:
    """Prints terms as ``(negative, body)`` pairs with a fixed order of factors."""

    def __init__(self, model, digits: int | None = None):
        self.digits = digits
        self.printer = Printer({"symbol_names": symbol_names(model), "fold_func_brackets": True}, digits)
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
        """The LaTeX of ``expr``, by the printer of readable numbers."""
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
            parts.append(number_latex(coeff, self.digits))
        if rest != 1:
            factors = sympy.Mul.make_args(rest)
            keyed = sorted(
                ((self._factor_key(f), sympy.default_sort_key(f), f) for f in factors),
                key=lambda t: (t[0], t[1]),
            )
            for _, _, f in keyed:
                if f.is_Add:
                    # a sum inside a product: its terms printed as every other term is
                    text = rf"\left({' '.join(chunks_of_terms(self.sum(f)))}\right)"
                elif f.is_Pow and f.base.is_Add and f.exp.is_Integer and f.exp > 0:
                    text = rf"\left({' '.join(chunks_of_terms(self.sum(f.base)))}\right)^{{{int(f.exp)}}}"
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


def chunks_of_terms(terms) -> list[str]:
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
    body = chunks_of_terms(inner)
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


def _term_chunks(terms: Terms, term, first: bool) -> list[str]:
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
            return _continue(chunks_of_terms(parts), first)
        return _group_chunks(factor, parts, first)
    return _continue(chunks_of_terms([terms.term(term)]), first)


def expr_chunks(terms: Terms, expr) -> list[str]:
    """Chunks of ``expr``: its terms, a factored term as a group of its own."""
    expr = sympy.sympify(expr)
    chunks: list[str] = []
    for t in expr.as_ordered_terms() if expr.is_Add else [expr]:
        chunks.extend(_term_chunks(terms, t, not chunks))
    return chunks or ["0"]


def grouped_chunks(terms: Terms, expr, outer, inner, simplify) -> list[str]:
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


def equation(lhs: str, chunks: list[str]):
    """The row ``(lhs, lines)`` of an `Equations` block: ``chunks`` broken into lines after ``lhs =``."""
    return (lhs, _break_lines(chunks, LINE_WIDTH - _width(lhs) - 3))
