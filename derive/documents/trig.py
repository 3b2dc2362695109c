"""The shortest printed form of a trigonometric coefficient of the dynamics.

Every entry of ``M``, ``C`` and ``G`` is a polynomial in the barycentric
parameters (and ``qd``, ``g``) whose coefficients are trigonometric
polynomials of the joint angles.  `shortest` writes one such coefficient in
the form with the fewest operations (``sympy.count_ops``) among

* products of sines and cosines of the chain's absolute angles
  (`derive.documents.angles.absolute_angles`: ``q2 + q3`` for two parallel
  axes), each angle's squares reduced either way (``sin^2 -> 1 - cos^2`` or
  ``cos^2 -> 1 - sin^2``), expanded or factored,
* the multiple-angle (Fourier) form over the same angles,
* the canonical form of `derive.lagrange.reduce_trig`,
* the expression as given, and what ``sympy.fu`` makes of it (for
  expressions of at most `FU_MAX_OPS` operations),

so that the result is never longer than any of them.  On a tie the product
form wins: ``sin(q2 + q3)**2`` rather than ``1/2 - cos(2 q2 + 2 q3)/2``.

The multiple-angle form is computed with exact dictionary arithmetic
(`fourier`): a term ``c * prod_j f_j(k_j . q)`` with ``f`` sine or cosine is
turned into a sum by the product-to-sum formulas, ``cos a cos b = (cos(a - b)
+ cos(a + b)) / 2`` and so on, so that no ``simplify`` is needed and the form
is unique for a given expression.

Notes
-----
A frequency vector ``k`` (integers, one per angle) stands for the angle
``k . u = sum_j k_j u_j``; its first non-zero entry is positive (``cos`` is
even, ``sin`` odd), and the zero vector only goes with ``cos`` (the constant
term).  Symbols other than the angle variables, prismatic joint variables
among them, are coefficients; so are numbers (Rational, Float, ``sqrt(3)``)
and sines and cosines of constants.
"""
from __future__ import annotations

import itertools
from fractions import Fraction
from functools import lru_cache

import sympy

from ..lagrange import reduce_trig
from .angles import constant_phase

__all__ = ["fourier", "shortest", "FU_MAX_OPS"]

#: ``sympy.fu`` is tried on expressions of at most this many operations only: its time grows quickly with the
#: size (the coefficients of the bundled arms have at most some 40).
FU_MAX_OPS = 150

_COS, _SIN = 0, 1
_KIND_NAMES = ("cos", "sin")


# --------------------------------------------------------------------------
# Fourier dictionaries: (frequency vector, kind) -> coefficient
# --------------------------------------------------------------------------
def _normal(k: tuple, kind: int, w):
    """``(k, kind, w)`` with the first non-zero entry of ``k`` positive; None for ``sin 0``."""
    for x in k:
        if x:
            if x > 0:
                return k, kind, w
            return tuple(-y for y in k), kind, (w if kind == _COS else -w)
    return (None if kind == _SIN else (k, kind, w))


def _times(a: tuple, kind_a: int, b: tuple, kind_b: int):
    """``f(a) g(b)`` as ``[(k, kind, weight)]`` by the product-to-sum formulas."""
    plus = tuple(x + y for x, y in zip(a, b))
    minus = tuple(x - y for x, y in zip(a, b))
    half = Fraction(1, 2)
    if kind_a == _COS and kind_b == _COS:
        pieces = [(minus, _COS, half), (plus, _COS, half)]
    elif kind_a == _SIN and kind_b == _SIN:
        pieces = [(minus, _COS, half), (plus, _COS, -half)]
    elif kind_a == _SIN:
        pieces = [(plus, _SIN, half), (minus, _SIN, half)]
    else:
        pieces = [(plus, _SIN, half), (minus, _SIN, -half)]
    return [p for p in (_normal(*piece) for piece in pieces) if p is not None]


@lru_cache(maxsize=4096)
def _pure_product(factors: tuple) -> tuple:
    """The product of ``factors`` (sorted ``(k, kind)`` pairs) as sorted ``((k, kind), Fraction)`` pairs."""
    k0, kind0 = factors[0]
    acc = {(k0, kind0): Fraction(1)}
    for k, kind in factors[1:]:
        nxt: dict = {}
        for (a, kind_a), w in acc.items():
            for kk, kd, v in _times(a, kind_a, k, kind):
                nxt[(kk, kd)] = nxt.get((kk, kd), 0) + w * v
        acc = {key: w for key, w in nxt.items() if w}
    return tuple(sorted(acc.items()))


class _Basis:
    """The angle variables of an expression and the change to the absolute angles ``u = A q + c``."""

    def __init__(self, q, angles):
        q = tuple(q)
        if angles is None:
            angles = q
        angles = tuple(angles)
        if len(angles) != len(q):
            raise ValueError(f"shortest: {len(angles)} angles for {len(q)} joint variables")
        self.variables = tuple(qi for qi, a in zip(q, angles) if a is not None)
        self.angles = tuple(sympy.sympify(a) for a in angles if a is not None)
        self.others = tuple(qi for qi, a in zip(q, angles) if a is None)
        n = len(self.variables)
        A = sympy.zeros(n, n)
        c = []
        self.rows = []
        for i, angle in enumerate(self.angles):
            k, const = self._linear(angle, f"angle {angle}")
            A[i, :] = sympy.Matrix([k])
            self.rows.append(k)
            c.append(const)
        if n and A.det() not in (1, -1):
            raise ValueError(f"shortest: the angles {self.angles} are not an integer basis of {self.variables}")
        inverse = A.inv() if n else A
        self.inverse = [[int(inverse[i, j]) for j in range(n)] for i in range(n)]
        self.offsets = c
        self.zero = (0,) * n

    def relative(self) -> "_Basis":
        """The basis of the joints' own angles: ``u_i - u_p`` where ``u_i = u_p +- q_i + c`` continues ``u_p``."""
        own = []
        for i, (row, angle) in enumerate(zip(self.rows, self.angles)):
            sign = row[i]
            rest = tuple(0 if j == i else x for j, x in enumerate(row))
            before = [p for p in range(i) if self.rows[p] == rest]
            if before:
                angle = sign * (angle - self.angles[before[-1]])
            elif any(rest) or sign not in (1, -1):
                angle = self.variables[i]
            else:
                angle = sign * angle
            angle = sympy.expand(angle)
            constant = angle.as_independent(*self.variables, as_Add=True)[0]
            own.append(sympy.expand(angle - constant + constant_phase(constant)))
        return _Basis(self.variables + self.others, own + [None] * len(self.others))

    def _linear(self, arg, what):
        """``arg`` as ``(k, c)``: integer coefficients of the variables and the constant rest."""
        index = {v: i for i, v in enumerate(self.variables)}
        k = [0] * len(self.variables)
        const = []
        for term, coeff in sympy.expand(arg).as_coefficients_dict().items():
            if term in index and coeff.is_Integer:
                k[index[term]] += int(coeff)
            elif term.has(*self.variables) or term.has(*self.others):
                raise ValueError(f"{what} is not an integer combination of {self.variables}")
            else:
                const.append(coeff * term)
        return tuple(k), sympy.Add(*const)

    def factor(self, f):
        """The trigonometric factor ``f`` (sin or cos) as ``[(k, kind, weight)]`` over the absolute angles."""
        kq, const = self._linear(f.args[0], f"the argument of {f}")
        n = len(kq)
        k = tuple(sum(kq[i] * self.inverse[i][j] for i in range(n)) for j in range(n))
        rest = sympy.expand(const - sum((k[j] * self.offsets[j] for j in range(n)), sympy.Integer(0)))
        kind = _COS if isinstance(f, sympy.cos) else _SIN
        if rest == 0:
            pieces = [(k, kind, sympy.Integer(1))]
        elif kind == _COS:  # cos(x + r) = cos r cos x - sin r sin x
            pieces = [(k, _COS, sympy.cos(rest)), (k, _SIN, -sympy.sin(rest))]
        else:  # sin(x + r) = cos r sin x + sin r cos x
            pieces = [(k, _SIN, sympy.cos(rest)), (k, _COS, sympy.sin(rest))]
        return [p for p in (_normal(*piece) for piece in pieces) if p is not None and p[2] != 0]


def _is_angle_trig(f, variables) -> bool:
    return isinstance(f, (sympy.sin, sympy.cos)) and f.args[0].has(*variables)


def _fourier(expr, basis: _Basis) -> dict:
    """The Fourier dictionary ``{(k, kind): coefficient}`` of ``expr`` over ``basis``'s absolute angles."""
    expr = sympy.expand(sympy.sympify(expr))
    variables = basis.variables
    acc: dict = {}
    for term in sympy.Add.make_args(expr):
        if term == 0:
            continue
        coeff = []
        factors = []
        for f in sympy.Mul.make_args(term):
            base, e = f.as_base_exp()
            if _is_angle_trig(base, variables):
                if not (e.is_Integer and e > 0):
                    raise ValueError(f"not a trigonometric polynomial: {f} in {term}")
                factors.extend([base] * int(e))
            elif f.has(*variables) and not (base.is_Symbol and e.is_Integer and e > 0):
                # a joint variable outside a sine or cosine is a coefficient only as a polynomial factor
                raise ValueError(f"not a trigonometric polynomial: {f} in {term}")
            else:
                coeff.append(f)
        c = sympy.Mul(*coeff)
        # every factor as one or two pure pieces; a constant phase gives two
        choices = [basis.factor(f) for f in factors]
        for combo in itertools.product(*choices):
            weight = c * sympy.Mul(*[w for _, _, w in combo])
            if not combo:
                acc.setdefault((basis.zero, _COS), []).append(weight)
                continue
            pure = tuple(sorted((k, kind) for k, kind, _ in combo))
            for key, frac in _pure_product(pure):
                acc.setdefault(key, []).append(weight * sympy.Rational(frac.numerator, frac.denominator))
    out = {}
    for key in sorted(acc):
        value = _constant_squares(sympy.expand(sympy.Add(*acc[key])))
        if value != 0:
            out[key] = value
    return out


def _constant_squares(value):
    """``value`` with ``sin(r)**2`` of constants ``r`` written ``1 - cos(r)**2``.

    The model holds such constants where an angle offset such as ``theta = 0.2`` was not folded back into
    an angle (``9 sin(1/5)**2/100 + 9 cos(1/5)**2/100``); this makes them cancel.
    """
    powers = {p for p in value.atoms(sympy.Pow)
              if isinstance(p.base, sympy.sin) and p.exp.is_Integer and p.exp >= 2 and not p.base.free_symbols}
    if not powers:
        return value
    rule = {p: p.base ** (p.exp % 2) * (1 - sympy.cos(p.base.args[0]) ** 2) ** (p.exp // 2) for p in powers}
    return sympy.expand(value.xreplace(rule))


def fourier(expr, q) -> dict:
    """The multiple-angle form of a trigonometric polynomial: ``{(k, "cos" | "sin"): coefficient}``.

    Parameters
    ----------
    expr : sympy.Expr
        A polynomial in sines and cosines of integer combinations of ``q``
        (plus constants); any other symbol, and any ``q`` outside a sine or
        cosine, is part of the coefficients.
    q : sequence of sympy.Symbol, length n
        The angle variables.

    Returns
    -------
    dict
        ``expr == sum(c * f(k . q))`` over the items ``((k, f), c)``, ``k`` a
        tuple of n integers whose first non-zero entry is positive (the zero
        vector only with ``"cos"``), ``c`` expanded and non-zero, in sorted
        key order.  The form is unique: two expressions are equal exactly
        when their dictionaries are (for coefficients free of sines and
        cosines of constants, which constant phases such as ``sin(q1 + 1/10)``
        put there).

    Raises
    ------
    ValueError
        If ``expr`` is not such a polynomial (a negative power of a cosine, an
        angle ``q1**2`` or ``q1/2``).
    """
    return {(k, _KIND_NAMES[kind]): c for (k, kind), c in _fourier(expr, _Basis(q, None)).items()}


# --------------------------------------------------------------------------
# the candidate forms
# --------------------------------------------------------------------------
def _trig_of(kind: int, k: tuple, angles: tuple):
    arg = sympy.Add(*[kj * a for kj, a in zip(k, angles) if kj])
    return sympy.cos(arg) if kind == _COS else sympy.sin(arg)


@lru_cache(maxsize=4096)
def _as_products(k: tuple, kind: int) -> tuple:
    """``f(k . u)`` as a polynomial in ``cos u_j, sin u_j``: sorted ``(exponents, int)`` pairs.

    ``exponents`` holds ``(a_j, b_j)`` for ``cos^a_j u_j sin^b_j u_j``; from
    ``exp(i k . u) = prod_j (cos u_j + i sin u_j)^k_j``.
    """
    poly = {tuple((0, 0) for _ in k): (1, 0)}  # exponents -> Gaussian integer (re, im)
    for j, kj in enumerate(k):
        sign = 1 if kj >= 0 else -1
        for _ in range(abs(kj)):
            nxt: dict = {}
            for exps, (re, im) in poly.items():
                a, b = exps[j]
                # times cos: (re, im); times i sign sin: (-sign im, sign re)
                e_cos = exps[:j] + ((a + 1, b),) + exps[j + 1:]
                e_sin = exps[:j] + ((a, b + 1),) + exps[j + 1:]
                r, m = nxt.get(e_cos, (0, 0))
                nxt[e_cos] = (r + re, m + im)
                r, m = nxt.get(e_sin, (0, 0))
                nxt[e_sin] = (r - sign * im, m + sign * re)
            poly = nxt
    part = 0 if kind == _COS else 1
    return tuple(sorted((e, v[part]) for e, v in poly.items() if v[part]))


@lru_cache(maxsize=8192)
def _reduced(k: tuple, kind: int, modes: tuple) -> tuple:
    """`_as_products` reduced modulo ``cos^2 + sin^2 = 1``: per angle, mode 0 removes ``sin^2``, mode 1 ``cos^2``."""
    poly = {e: v for e, v in _as_products(k, kind)}
    for j, mode in enumerate(modes):
        nxt: dict = {}
        for exps, v in poly.items():
            a, b = exps[j]
            # sin^b = sin^(b%2) (1 - cos^2)^(b//2), or cos^a likewise
            high, low = (b, a) if mode == 0 else (a, b)
            half = high // 2
            for t in range(half + 1):
                coeff = v * (-1) ** t * _binomial(half, t)
                pair = (low + 2 * t, high % 2) if mode == 0 else (high % 2, low + 2 * t)
                e = exps[:j] + (pair,) + exps[j + 1:]
                nxt[e] = nxt.get(e, 0) + coeff
        poly = {e: v for e, v in nxt.items() if v}
    return tuple(sorted(poly.items()))


def _binomial(n: int, k: int) -> int:
    out = 1
    for i in range(k):
        out = out * (n - i) // (i + 1)
    return out


#: The ways one angle can be written: products with ``sin^2`` removed, products with ``cos^2`` removed, or
#: multiple angles.
_SIN2, _COS2, _MULTIPLE = 0, 1, 2


@lru_cache(maxsize=16384)
def _mixed(k: tuple, kind: int, modes: tuple) -> tuple:
    """``f(k . u)`` with each angle written as ``modes`` says: sorted ``((exponents, kf, kind_f), int)`` pairs.

    The angles in product mode give the monomial ``exponents`` (as in
    `_reduced`, zero for the others), those in multiple-angle mode the factor
    ``f(kf . u)``; from ``cos(A + B) = cos A cos B - sin A sin B`` and ``sin(A +
    B) = sin A cos B + cos A sin B`` with ``A`` the product angles' part.
    """
    multiple = tuple(m == _MULTIPLE for m in modes)
    kp = tuple(0 if mj else x for x, mj in zip(k, multiple))
    kf = tuple(x if mj else 0 for x, mj in zip(k, multiple))
    product_modes = tuple(_SIN2 if m == _MULTIPLE else m for m in modes)
    if kind == _COS:
        pairs = [(_COS, _COS, 1), (_SIN, _SIN, -1)]
    else:
        pairs = [(_SIN, _COS, 1), (_COS, _SIN, 1)]
    out: dict = {}
    for kind_a, kind_b, sign in pairs:
        b = _normal(kf, kind_b, sign)
        if b is None:
            continue
        kb, kind_b, sign = b
        for exps, v in _reduced(kp, kind_a, product_modes):
            key = (exps, kb, kind_b)
            out[key] = out.get(key, 0) + sign * v
    return tuple(sorted((key, v) for key, v in out.items() if v))


def _mixed_poly(F: dict, modes: tuple) -> dict:
    """``F`` written as `_mixed` says, ``{(exponents, kf, kind_f): coefficient}`` in sorted order."""
    poly: dict = {}
    for (k, kind), c in F.items():
        for key, v in _mixed(k, kind, modes):
            poly.setdefault(key, []).append(c * v)
    out = {}
    for key in sorted(poly):
        value = sympy.expand(sympy.Add(*poly[key]))
        if value != 0:
            out[key] = value
    return out


class _Atoms:
    """The sines and cosines of the absolute angles, as expressions or as stand-in symbols for `sympy.factor`."""

    def __init__(self, angles: tuple):
        self.angles = angles
        self.cos = tuple(sympy.cos(a) for a in angles)
        self.sin = tuple(sympy.sin(a) for a in angles)

    def form(self, poly: dict):
        return sympy.Add(*[value * self.term(key) for key, value in poly.items()])

    def term(self, key):
        exps, kf, kind = key
        out = [c**a * s**b for (a, b), c, s in zip(exps, self.cos, self.sin) if a or b]
        if any(kf):
            out.append(_trig_of(kind, kf, self.angles))
        return sympy.Mul(*out)

    def factored(self, poly: dict):
        """``poly`` factored over the rationals, every sine and cosine a generator."""
        stand_in = {}
        terms = []
        for key, value in poly.items():
            atoms = []
            exps, kf, kind = key
            for j, (a, b) in enumerate(exps):
                if a:
                    atoms.append(stand_in.setdefault(("c", j), sympy.Dummy(f"c{j}")) ** a)
                if b:
                    atoms.append(stand_in.setdefault(("s", j), sympy.Dummy(f"s{j}")) ** b)
            if any(kf):
                atoms.append(stand_in.setdefault((kf, kind), sympy.Dummy("f")))
            terms.append(value * sympy.Mul(*atoms))
        back = {}
        for name, dummy in stand_in.items():
            if name[0] == "c":
                back[dummy] = self.cos[name[1]]
            elif name[0] == "s":
                back[dummy] = self.sin[name[1]]
            else:
                back[dummy] = _trig_of(name[1], name[0], self.angles)
        return sympy.factor(sympy.Add(*terms)).xreplace(back)


def _degree(key) -> int:
    """The degree of a term of `_mixed_poly` in the sines and cosines (a multiple angle counts one)."""
    exps, kf, _ = key
    return sum(a + b for a, b in exps) + int(any(kf))


def _ops(expr) -> int:
    return sympy.count_ops(expr)


#: Up to this many angles every combination of their forms is tried (3^k); beyond, one angle at a time,
#: in this many sweeps over the angles.
EXHAUSTIVE_ANGLES = 3
SWEEPS = 1


def _modes(used: list, size: int, cost, quick: bool = False):
    """The ways of writing the ``used`` angles to try, products first (the textbook form wins a tie).

    Every combination for up to `EXHAUSTIVE_ANGLES` angles; for more (the
    entries of a 6- or 7-joint arm, 3^6 forms of hundreds of terms each), a
    descent from the all-products form that changes one angle's form at a
    time while ``cost(modes)`` drops, `SWEEPS` times over the angles.  ``quick``: the
    two pure product forms alone (``sin^2`` or ``cos^2`` removed everywhere).
    """
    def full(choice):
        modes = [_MULTIPLE] * size
        for j, m in zip(used, choice):
            modes[j] = m
        return sum(m == _MULTIPLE for m in choice), tuple(modes)

    if quick:
        yield full([_SIN2] * len(used))
        yield full([_COS2] * len(used))
        return
    if len(used) <= EXHAUSTIVE_ANGLES:
        choices = sorted(itertools.product((_SIN2, _COS2, _MULTIPLE), repeat=len(used)),
                         key=lambda c: (sum(m == _MULTIPLE for m in c), c))
        for choice in choices:
            yield full(choice)
        return
    current = [_SIN2] * len(used)
    best = cost(full(current)[1])
    yield full(current)
    for _ in range(SWEEPS):
        changed = False
        for k in range(len(used)):
            for m in (_SIN2, _COS2, _MULTIPLE):
                if m == current[k]:
                    continue
                trial = current[:k] + [m] + current[k + 1:]
                c = cost(full(trial)[1])
                yield full(trial)
                if c < best:
                    best, current, changed = c, trial, True
        if not changed:
            break


def shortest(expr, q, angles=None, fu: bool = True) -> sympy.Expr:
    """The form of a trigonometric polynomial with the fewest operations.

    Parameters
    ----------
    expr : sympy.Expr
        A polynomial in sines and cosines of integer combinations of the
        revolute joint variables; other symbols (prismatic joint variables,
        parameters) and numbers (Rational, Float, ``sqrt(3)``) are
        coefficients.
    q : sequence of sympy.Symbol, length n
        The joint variables.
    angles : sequence of sympy.Expr or None, length n, optional
        The absolute angle of each joint, None for a joint without one
        (`derive.documents.angles.absolute_angles`); the product forms are
        built over these angles and over each joint's own angle.  Default:
        each ``q_i`` its own angle.
    fu : bool, optional
        Also try ``sympy.fu`` (on inputs of at most `FU_MAX_OPS` operations).
        It takes some 10 ms per call even on small inputs, most of the time
        `shortest` spends; on the bundled arms it is never shorter than the
        other forms (the tests check every coefficient), so a caller that
        reduces thousands of coefficients may leave it out.

    Returns
    -------
    sympy.Expr
        An expression equal to ``expr`` (exactly, for exact coefficients) with
        the fewest ``sympy.count_ops`` among the candidates of the module
        docstring; on a tie the earlier one (products before multiple angles).

    Raises
    ------
    ValueError
        If ``expr`` is not a trigonometric polynomial of the angles, or the
        angles are not an integer basis of the joint variables they contain.
    """
    return _shortest(sympy.sympify(expr), tuple(q), None if angles is None else tuple(angles), bool(fu))


#: Entries with more multiple-angle terms than this (the numeric entries of 6- and 7-joint arms) are
#: written as products over the absolute angles with sin^2 or cos^2 removed, or as given, whichever is
#: shortest: the search over mixed forms, factoring and the canonical form cost seconds per entry there.
LARGE_TERMS = 40

#: Forms with more terms than this are not factored (sympy.factor takes a tenth of a second and more on
#: them, and a long sum rarely has a common polynomial factor); a sine or cosine common to some terms is
#: still taken out of them.
FACTOR_TERMS = 8

#: Entries with more multiple-angle terms than this (a 7-joint arm's inertia matrix has entries of 800) are
#: written in the product form alone, over the absolute angles: no other form is searched.
HUGE_TERMS = 160


@lru_cache(maxsize=8192)
def _shortest(expr, q: tuple, angles: tuple | None, fu: bool):
    # cached: the entries of C and C qd share most of their coefficients
    absolute = _Basis(q, angles)
    bases = [absolute]
    relative = absolute.relative()
    if relative.angles != absolute.angles:
        bases.append(relative)
    if relative.angles == absolute.angles and len(sympy.Add.make_args(expr)) > HUGE_TERMS:
        # no parallel axes to gather into absolute angles, and too long to search: as given
        return expr
    candidates = []  # (ops, rank, form); the lowest rank wins a tie
    large = False
    for b, basis in enumerate(bases):
        F = _fourier(expr, basis)
        if not F:
            return sympy.Integer(0)
        large = large or len(F) > LARGE_TERMS
        atoms = _Atoms(basis.angles)
        used = [j for j in range(len(basis.angles)) if any(k[j] for k, _ in F)]
        forms = {}  # modes -> (ops, poly, form), each built once

        def build(modes, F=F, atoms=atoms, forms=forms):
            if modes not in forms:
                poly = _mixed_poly(F, modes)
                form = atoms.form(poly)
                forms[modes] = (_ops(form), poly, form)
            return forms[modes][0]

        seen = set()
        best = {}  # the shortest expanded form with and without multiple angles, to factor
        for multiples, modes in _modes(used, len(basis.angles), build, quick=large):
            if len(F) > HUGE_TERMS and forms:
                break
            build(modes)
            ops, poly, form = forms[modes]
            key = tuple(poly.items())
            if key in seen:  # an angle without squares reads the same in both product modes
                continue
            seen.add(key)
            candidates.append((ops, (multiples, b, len(candidates)), form))
            kind = multiples > 0
            if kind not in best or ops < best[kind][0]:
                best[kind] = (ops, poly)
        if large:
            break  # the joint angles' basis adds little to a long entry, at the cost of its search
        for kind in sorted(best):
            poly = best[kind][1]
            # a sum that is linear in the sines and cosines has no factor but a number
            if 1 < len(poly) <= FACTOR_TERMS and max(_degree(key) for key in poly) > 1:
                form = atoms.factored(poly)
                candidates.append((_ops(form), (len(used) + 1, b, len(candidates)), form))
    rank = (len(q) + 2, 0)
    if not large:
        form = reduce_trig(expr, absolute.variables)
        candidates.append((_ops(form), rank + (0,), form))
    ops = _ops(expr)
    candidates.append((ops, rank + (1,), expr))
    if fu and ops <= FU_MAX_OPS:
        form = sympy.fu(expr)
        candidates.append((_ops(form), rank + (2,), form))
    absorbed = []
    for ops, rank, form in candidates:
        better = _absorb(form)
        absorbed.append((ops if better is form else _ops(better), rank, better))
    ops, rank, form = min(absorbed, key=lambda t: (t[0], t[1]))
    if not large and form.is_Add:
        # a sine or cosine common to some of the terms, taken out of them: x = 0.15 sin q1 + cos q1 (...)
        for atom in sorted(form.atoms(sympy.sin, sympy.cos), key=sympy.default_sort_key):
            collected = _absorb(_collect(form, atom))
            count = _ops(collected)
            if count < ops:
                ops, form = count, collected
    return form


def _collect(expr, atom):
    """``expr`` with ``atom`` (to the first power) taken out of the terms that have it.

    Written out rather than `sympy.collect`, whose choice of the sign to take
    out with a group follows the order of the terms, which is not the same in
    every process.
    """
    inside, outside = [], []
    for term in sympy.Add.make_args(expr):
        powers = term.as_powers_dict()
        (inside if powers.get(atom, 0) == 1 else outside).append(term)
    if len(inside) < 2:
        return expr
    return sympy.Add(sympy.Mul(atom, sympy.Add(*[t / atom for t in inside])), *outside)


def _canonical_sign(terms) -> tuple[int, list]:
    """``(sign, terms')`` with ``sign * sum(terms') == sum(terms)`` and the sign fixed by the terms alone.

    More positive than negative terms inside, or as many and the first (in
    SymPy's sort order) positive.  Which sign ``sympy.factor`` or
    ``sympy.collect`` take out follows the order of the terms, which is not
    the same in every process; this choice is.
    """
    terms = list(terms)
    negative = sum(1 for t in terms if t.could_extract_minus_sign())
    if 2 * negative < len(terms):
        return 1, terms
    if 2 * negative == len(terms):
        first = min(terms, key=lambda t: sympy.default_sort_key(-t if t.could_extract_minus_sign() else t))
        if not first.could_extract_minus_sign():
            return 1, terms
    return -1, [-t for t in terms]


def _absorb(expr):
    """``expr`` with each term's number moved into the sum it multiplies, where there is one.

    ``0.05 cos q1 (6 cos q2 + 5 cos(q2 + q3))`` reads ``cos q1 (0.3 cos q2 +
    0.25 cos(q2 + q3))``, the lengths of the links (the sign stays outside), and ``0.01 (3 cos q2 + 2
    cos(q2 + q3))^2`` reads ``(0.3 cos q2 + 0.2 cos(q2 + q3))^2`` (a positive
    number with a rational square root goes into a square).  The result is the
    same expression, returned as ``expr`` itself when nothing moved.
    """
    terms = sympy.Add.make_args(expr)
    out, moved = [], False
    for term in terms:
        coeff, rest = term.as_coeff_Mul()
        factors = list(sympy.Mul.make_args(rest))
        sums = [k for k, f in enumerate(factors) if f.is_Add]
        squares = [k for k, f in enumerate(factors) if f.is_Pow and f.exp == 2 and f.base.is_Add]
        if coeff == 1 and len(sums) == 1:
            sign, inner = _canonical_sign(factors[sums[0]].args)
            if sign == 1:
                out.append(term)
                continue
            factors[sums[0]] = sympy.Add(*inner)
            out.append(sympy.Mul(-1, *factors))
            moved = True
            continue
        if coeff == 1 or len(sums) + len(squares) != 1:
            out.append(term)
            continue
        if sums:
            k = sums[0]
            sign, inner = _canonical_sign([coeff * t for t in factors[k].args])
            factors[k] = sympy.Add(*inner)
            coeff = sympy.Integer(sign)
        else:
            root = sympy.sqrt(abs(coeff))
            if not root.is_Rational:
                out.append(term)
                continue
            k = squares[0]
            factors[k] = sympy.Add(*[root * t for t in factors[k].base.args]) ** 2
            coeff = sympy.sign(coeff)
        out.append(sympy.Mul(coeff, *factors))
        moved = True
    return sympy.Add(*out) if moved else expr
