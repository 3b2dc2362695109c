"""The robot's own numbers: the equations of motion with the robot file's values substituted.

`numeric_model` turns a derived model into matrices whose entries are
expressions in the joint symbols with number coefficients only: the robot
file's value of every runtime parameter (masses, centres of mass, inertias,
motor inertias and gear ratios, friction, the payload, gravity) is
substituted, every entry is expanded, and the terms that cancel are gone.

Canonical form
--------------
Every entry (but the friction's Coulomb branches) is a sum of terms
``number * monomial``, the monomial a product of powers of ``cos q_i`` and
``sin q_i`` (revolute joints), of ``q_i`` (prismatic joints) and of
``qd_i``, in which every sine has degree at most one: ``sin^2 q_i`` is
written ``1 - cos^2 q_i``.  These monomials are a basis of the
trigonometric polynomials, so the form is unique: an entry that vanishes is
the number 0, and two entries equal as functions are the same expression.
It is `derive.lagrange.reduce_trig`'s form before products are folded into
compound angles.

How
---
The entries are computed from the model's recursive form (its `Tape`, which
every model has, so the Puma 560 and the Panda too), one assignment at a
time, in the ring of such polynomials: a product is reduced modulo
``sin^2 q_i + cos^2 q_i = 1`` as it is formed, so that no intermediate grows
beyond the size of the function it stands for.  Rational numbers (the robot
file's decimals as the rationals they print as, ``sympy.Rational(repr(x))``;
the DH lengths; the sines and cosines of twists and offsets that are
multiples of pi/2) are carried exactly, as fractions.  The sines and cosines
of other constant angles (a twist of pi/3, an offset of 0.1 rad) are
irrational: the coefficients they reach are doubles, and such a coefficient
is dropped when it is at most `RELATIVE_ZERO` times the largest coefficient
of its entry (an exact zero left over by rounding).  For every bundled robot
the arithmetic is exact throughout and the entries equal the Lagrangian
closed form with the defaults substituted, term for term.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import cmp_to_key

import sympy

from ..kinematics import link_transform
from ..recursive import dependencies

__all__ = ["NumericModel", "numeric_model", "term_count", "RELATIVE_ZERO", "C_MAX_JOINTS", "MAX_TERMS", "TOO_LONG"]

#: A coefficient that is a double (it involves the sine or cosine of a constant angle that is not a multiple of
#: pi/2) is dropped when it is at most this times the largest coefficient of its entry: what is left of an exact
#: cancellation in double precision is some 1e-16 of it.
RELATIVE_ZERO = 1e-12

#: Most joints for which `numeric_model` builds the Coriolis matrix itself; beyond, only ``C(q, qd) qd``.
C_MAX_JOINTS = 4

#: A polynomial of more terms than this is not formed: the entries that need it are `TOO_LONG`.  The Panda's
#: longest intermediate has some 9000; a general 12-joint arm (no twist a multiple of pi/2) would grow to
#: millions and take hours.
MAX_TERMS = 20000

#: Nor is a product of two polynomials whose term counts multiply to more than this (a few seconds of work),
#: nor anything once this many terms have been touched in all (products count the pairs they multiply, sums
#: the terms they add): the Panda touches 0.6 million, a general 6-joint arm 5, a general 7-joint one 17 in
#: 25 s and a 12-joint one would take many minutes.  The link transforms are formed first, then the
#: kinematics, G, M and C, so that what the budget leaves out is mostly the longest (C first).
MAX_PRODUCTS = 2_000_000
MAX_WORK = 5_000_000

#: The value of an entry that would have more than `MAX_TERMS` terms (or needs a polynomial that would).
TOO_LONG = sympy.Symbol("too_long")


class _Long:
    """Stands for a polynomial of more than `MAX_TERMS` terms, which is not formed."""


_LONG = _Long()

# A polynomial is a dict {monomial: coefficient}, the coefficients Fractions or floats, no zero stored.  A monomial
# is one int holding its exponents in bit fields, so that multiplying monomials is adding ints: per revolute joint
# a 2-bit field for the sine (0 or 1; 2 only inside a product, until it is reduced) and a _WIDE-bit field for the
# cosine, per prismatic joint a _WIDE-bit field for q_i, and per joint a _WIDE-bit field for qd_i.
_WIDE = 8
_MASK = (1 << _WIDE) - 1


class _Ring:
    """Polynomials in ``sin q_i, cos q_i`` (revolute joints), ``q_i`` (prismatic) and ``qd_i``, sines of degree <= 1.

    ``revolute[i]`` says whether joint i is revolute.
    """

    def __init__(self, revolute):
        self.n = len(revolute)
        self.revolute = tuple(revolute)
        offset = 0
        self.sin_unit, self.cos_unit, self.qd_unit = [], [], []
        for r in revolute:
            self.sin_unit.append(1 << offset if r else 0)
            offset += 2 if r else 0
            self.cos_unit.append(1 << offset)
            offset += _WIDE
        for _ in revolute:
            self.qd_unit.append(1 << offset)
            offset += _WIDE
        # sin^2 c^k = c^k - c^(k+2): per revolute joint the bit that flags sin^2 (also its monomial) and cos^2
        self.squares = [(2 * s, 2 * c) for s, c in zip(self.sin_unit, self.cos_unit) if s]
        self.square_mask = sum(bit for bit, _ in self.squares)
        self.one = {0: Fraction(1)}

    @staticmethod
    def number(value):
        """A SymPy number as a Fraction when it is rational, else as a float."""
        if value.is_Rational:
            return Fraction(int(value.p), int(value.q))
        if not value.is_real:
            raise ValueError(f"cannot use the number {value}: it is not real")
        return float(value)

    @staticmethod
    def constant(c) -> dict:
        return {0: c} if c else {}

    def variable(self, unit: int) -> dict:
        return {unit: Fraction(1)}

    @staticmethod
    def add(polys) -> dict:
        out = {}
        get = out.get
        for p in polys:
            for m, c in p.items():
                out[m] = get(m, 0) + c
        return {m: c for m, c in out.items() if c}

    @staticmethod
    def scale(p: dict, k) -> dict:
        return {m: c * k for m, c in p.items()} if k else {}

    def mul(self, a: dict, b: dict) -> dict:
        if len(a) < len(b):
            a, b = b, a
        if not b:
            return {}
        if len(b) == 1 and 0 in b:
            return self.scale(a, b[0])
        out = {}
        get = out.get
        mask = self.square_mask
        for mb, cb in b.items():
            for ma, ca in a.items():
                m = ma + mb
                if m & mask:
                    for m2, c2 in self._reduce(m, ca * cb):
                        out[m2] = get(m2, 0) + c2
                else:
                    out[m] = get(m, 0) + ca * cb
        return {m: c for m, c in out.items() if c}

    def _reduce(self, m: int, c):
        """``c * monomial m`` with every ``sin^2`` replaced by ``1 - cos^2``, as (monomial, coefficient) pairs."""
        terms = [(m, c)]
        for sin2, cos2 in self.squares:
            if m & sin2:
                terms = [pair for mm, cc in terms for pair in ((mm - sin2, cc), (mm - sin2 + cos2, -cc))]
        return terms

    def power(self, p: dict, k: int) -> dict:
        out = self.one
        for _ in range(k):
            out = self.mul(out, p)
        return out

    def trig(self, func, arg, joints: dict) -> dict:
        """``func(arg)`` for ``func`` sin or cos and ``arg`` a revolute joint's ``q_i`` plus a constant."""
        qi = next((s for s in joints if arg.has(s)), None)
        rest = sympy.expand(arg - qi) if qi is not None else None
        if qi is None or not self.revolute[joints[qi]] or not rest.is_number:
            raise ValueError(f"cannot expand {func(arg)}: expected the sine or cosine of a revolute joint's angle "
                             "plus a constant")
        i = joints[qi]
        s, c = self.variable(self.sin_unit[i]), self.variable(self.cos_unit[i])
        ca, sa = self.number(sympy.cos(rest)), self.number(sympy.sin(rest))
        if func is sympy.cos:  # cos(q + a) = cos a cos q - sin a sin q
            return self.add([self.scale(c, ca), self.scale(s, -sa)])
        return self.add([self.scale(s, ca), self.scale(c, sa)])  # sin(q + a) = cos a sin q + sin a cos q

    def fields(self, q, qd):
        """Per bit field of a monomial: ``(unit, mask, base)``, base the SymPy expression the exponent is of."""
        out = []
        for i in range(self.n):
            if self.revolute[i]:
                out.append((self.sin_unit[i], 3, sympy.sin(q[i])))
            out.append((self.cos_unit[i], _MASK, sympy.cos(q[i]) if self.revolute[i] else q[i]))
        for i in range(self.n):
            out.append((self.qd_unit[i], _MASK, qd[i]))
        return out


def _clean(p: dict, scale: float = 0.0) -> dict:
    """``p`` without the double coefficients of at most `RELATIVE_ZERO` times its largest coefficient or ``scale``.

    ``scale`` is the largest coefficient of the matrix the entry belongs to: an entry that is exactly 0
    (``G_1`` of an arm whose first axis is vertical) is all rounding, its own largest coefficient too.
    """
    if all(type(c) is Fraction for c in p.values()):
        return p
    floor = RELATIVE_ZERO * max(scale, max(abs(float(c)) for c in p.values()))
    return {m: c for m, c in p.items() if type(c) is Fraction or abs(c) > floor}


def _scale(polys) -> float:
    """The largest coefficient of the polynomials (those not `_LONG`)."""
    return max((abs(float(c)) for p in polys if p is not _LONG for c in p.values()), default=0.0)


class _Powers:
    """The powers ``base**k`` of the output's bases, and their rank in SymPy's canonical order of a product.

    `monomial` builds ``coeff * prod(factors)`` directly in that order:
    ``sympy.Mul(coeff, *factors)`` gives the same expression, but its general
    flattening, with its sorting by `sympy.Basic.compare` term after term,
    dominates the time for arms with tens of thousands of terms.
    """

    def __init__(self):
        self.factors = {}
        self.rank = {}

    def get(self, base, k: int) -> sympy.Expr:
        found = self.factors.get((base, k))
        if found is None:
            found = self.factors[base, k] = base**k
            ordered = sorted(self.factors.values(), key=cmp_to_key(sympy.Basic.compare))
            self.rank = {f: r for r, f in enumerate(ordered)}
        return found

    def monomial(self, coeff, factors: list) -> sympy.Expr:
        if not factors:
            return coeff
        if len(factors) == 1 and coeff == 1:
            return factors[0]
        factors.sort(key=self.rank.__getitem__)
        return sympy.Mul._from_args(factors if coeff == 1 else [coeff, *factors], True)


class _Evaluator:
    """Evaluates SymPy expressions over a tape's symbols in a `_Ring`, every tape symbol once.

    ``values`` maps every other symbol the expressions hold (parameters,
    ``qd_i``, prismatic ``q_i``) to its polynomial; ``joints`` maps ``q_i``
    to its index.
    """

    def __init__(self, ring: _Ring, definitions: dict, values: dict, joints: dict, q, qd):
        self.ring = ring
        self.definitions = definitions
        self.env = dict(values)
        self.joints = joints
        self.fields = ring.fields(q, qd)
        self.powers = _Powers()
        self.work = 0  # pairs of terms multiplied so far

    def run(self, outputs, tick):
        """Evaluate the assignments ``outputs`` depend on, in tape order; ``tick()`` after each."""
        needed = dependencies(self.definitions, outputs)
        for sym in self.definitions:  # insertion order: the tape's
            if sym in needed and sym not in self.env:
                self.env[sym] = self.poly(self.definitions[sym])
                tick()

    def _spend(self, work: int) -> bool:
        """Count ``work`` (terms touched) against `MAX_WORK`; False once it is spent."""
        self.work += work
        return self.work <= MAX_WORK

    def steps(self, outputs) -> int:
        """How many assignments `run` evaluates for ``outputs``."""
        return sum(1 for s in dependencies(self.definitions, outputs) if s not in self.env)

    def poly(self, e) -> dict:
        """The polynomial of expression ``e``."""
        ring = self.ring
        found = self.env.get(e)
        if found is not None:
            return found
        if e.is_number:
            return ring.constant(ring.number(e))
        if e.is_Symbol:
            raise ValueError(f"no value for the symbol {e}")
        if e.is_Add:
            terms = [self.poly(a) for a in e.args]
            if any(t is _LONG for t in terms) or not self._spend(sum(len(t) for t in terms)):
                return _LONG
            return _bounded(ring.add(terms))
        if e.is_Mul:
            coeff, rest = e.as_coeff_Mul()
            factors = [self.poly(a) for a in sympy.Mul.make_args(rest)]
            if any(f is _LONG for f in factors):
                return _LONG
            factors.sort(key=len)
            out = factors[0]
            for f in factors[1:]:
                pairs = len(out) * len(f)
                if pairs > MAX_PRODUCTS or not self._spend(pairs):  # seconds of work, or minutes in all
                    return _LONG
                out = _bounded(ring.mul(out, f))
                if out is _LONG:
                    return _LONG
            if coeff == 1:
                return out
            return ring.scale(out, ring.number(coeff)) if self._spend(len(out)) else _LONG
        if e.is_Pow and e.exp.is_Integer and e.exp >= 0:
            base = self.poly(e.base)
            return _LONG if base is _LONG else _bounded(ring.power(base, int(e.exp)))
        if isinstance(e, (sympy.sin, sympy.cos)):
            return ring.trig(type(e), e.args[0], self.joints)
        raise ValueError(f"cannot expand {e}: not a polynomial in the joint variables")

    def expr(self, p: dict, scale: float = 0.0) -> sympy.Expr:
        """The SymPy expression of polynomial ``p`` (double coefficients next to zero dropped, `_clean`)."""
        if p is _LONG:
            return TOO_LONG
        if not p:
            return sympy.Integer(0)
        terms = []
        for m, c in _clean(p, scale).items():
            factors = [self.powers.get(base, (m // unit) & mask) for unit, mask, base in self.fields
                       if (m // unit) & mask]
            coeff = sympy.Rational(c.numerator, c.denominator) if type(c) is Fraction else sympy.Float(c)
            terms.append(self.powers.monomial(coeff, factors))
        return sympy.Add(*terms)


def _bounded(p):
    """``p``, or `_LONG` if it has more than `MAX_TERMS` terms."""
    return _LONG if p is _LONG or len(p) > MAX_TERMS else p


def term_count(expr) -> int:
    """Number of terms of an expanded expression (0 for 0).

    Parameters
    ----------
    expr : sympy.Expr
        An entry of a `NumericModel` (a sum of terms).
    """
    expr = sympy.sympify(expr)
    return 0 if expr == 0 else len(sympy.Add.make_args(expr))


@dataclass(frozen=True)
class NumericModel:
    """The model with the robot file's numbers substituted, every entry in the canonical form.

    The canonical form is that of the module docstring: a sum of number
    times a product of powers of ``cos q_i``, ``sin q_i`` (degree <= 1),
    prismatic ``q_i`` and ``qd_i``.

    Attributes
    ----------
    M : sympy.Matrix, shape (n, n)
        Mass matrix, in ``q`` (motor inertia included).
    C : sympy.Matrix, shape (n, n), or None
        Coriolis matrix in Christoffel form, in ``q, qd`` (``dM/dt - 2 C``
        skew-symmetric); None for more than `C_MAX_JOINTS` joints.
    Cqd : sympy.Matrix, shape (n, 1)
        ``C(q, qd) qd``, in ``q, qd``.
    G : sympy.Matrix, shape (n, 1)
        Gravity torques, in ``q``.
    friction : sympy.Matrix, shape (n, 1)
        ``F_i = B_i G_i^2 qd_i + |G_i| Tc_i(sign qd_i)`` with numbers: the
        viscous term, plus the Coulomb term as a ``Piecewise`` in the sign of
        ``qd_i`` with the factor ``|G_i|`` taken into its branches; a term
        that is zero is left out.
    tool_position : sympy.Matrix, shape (3, 1)
        The tool point in the base frame, in ``q``.
    jacobian : sympy.Matrix, shape (6, n)
        Geometric Jacobian of the tool point in the base frame: rows 0-2
        the linear velocity, rows 3-5 the angular velocity
        (``model.jacobian``'s and the generated ``jacobian``'s layout).
    transforms : tuple of sympy.Matrix, shape (4, 4)
        The DH link transforms ``A_1 .. A_n`` (frame i in frame i-1).
    q, qd : tuple of sympy.Symbol
        The joint symbols the entries are in (the model's).
    """

    M: sympy.Matrix
    C: sympy.Matrix | None
    Cqd: sympy.Matrix
    G: sympy.Matrix
    friction: sympy.Matrix
    tool_position: sympy.Matrix
    jacobian: sympy.Matrix
    transforms: tuple
    q: tuple
    qd: tuple

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def exact(self) -> bool:
        """Whether every coefficient is an exact rational (no double, see `RELATIVE_ZERO`)."""
        matrices = [self.M, self.Cqd, self.G, self.friction, self.tool_position, self.jacobian, *self.transforms]
        return not any(m.has(sympy.Float) for m in matrices)

    def inverse_dynamics(self, qdd) -> sympy.Matrix:
        """``tau = M qdd + C(q, qd) qd + G + F``, expanded.

        Parameters
        ----------
        qdd : sequence of sympy.Expr, length n
            Joint accelerations (symbols or numbers).

        Returns
        -------
        sympy.Matrix, shape (n, 1)
        """
        def row(i):
            inertial = [t * qdd[j] for j in range(self.n) for t in sympy.Add.make_args(self.M[i, j])]
            return sympy.Add(*inertial, self.Cqd[i], self.G[i], self.friction[i])

        return sympy.Matrix([row(i) for i in range(self.n)])

    def term_counts(self) -> dict:
        """Number of terms per matrix, summed over its entries: ``{"M": .., "C": .., "Cqd": .., ...}``.

        ``M`` counts both triangles; ``C`` is there only where built.
        """
        names = ["M", "C", "Cqd", "G", "tool_position", "jacobian"]
        return {k: sum(term_count(e) for e in getattr(self, k)) for k in names if getattr(self, k) is not None}


def _runtime_values(model) -> dict:
    """Every runtime parameter's symbol -> the robot file's value as the rational it prints as."""
    return {p.symbol: sympy.Rational(repr(float(p.default))) for p in model.params.parameters}


def _friction(model, runtime: dict) -> sympy.Matrix:
    """``model.friction`` with numbers, the factor of a Coulomb ``Piecewise`` taken into its branches."""
    out = []
    for F in model.friction:
        terms = []
        for t in sympy.Add.make_args(sympy.expand(F.xreplace(runtime))):
            if t.has(sympy.Piecewise):
                t = sympy.piecewise_fold(t)
                if all(value == 0 for value, _ in t.args):  # no Coulomb friction on this joint
                    continue
            terms.append(t)
        out.append(sympy.Add(*terms))
    return sympy.Matrix(out)


def numeric_model(model, progress=None) -> NumericModel:
    """The equations of motion of ``model`` with the robot file's numbers substituted.

    Parameters
    ----------
    model : derive.lagrange.Dynamics
        A derived model (`derive.lagrange.derive_dynamics`).  Only its
        recursive form is used: the arms without a Lagrangian closed form
        get their entries too.
    progress : callable, optional
        ``progress(step, total)``, called after each of ``total`` pieces of
        work (the tape's assignments the outputs need, then the entries).

    Returns
    -------
    NumericModel
        Every entry in the canonical form of the module docstring; exact
        (rational coefficients) wherever the DH table's constant angles have
        rational sines and cosines, as in every bundled robot.

    Raises
    ------
    ValueError
        If the model's expressions hold something other than polynomials in
        the sines and cosines of the revolute joints' angles plus constants,
        the prismatic joints' variables and the joint velocities.
    """
    n = model.n
    q, qd = model.q, model.qd
    rec = model.recursive
    revolute = [link.joint == "revolute" for link in model.robot.links]
    ring = _Ring(revolute)
    runtime = _runtime_values(model)
    values = {sym: ring.constant(ring.number(value)) for sym, value in runtime.items()}
    for sym, expr in model.params.barycentric_values(model.robot.tool.xyz):
        values[sym] = ring.constant(ring.number(sympy.expand(expr.xreplace(runtime))))
    for i in range(n):
        values[qd[i]] = ring.variable(ring.qd_unit[i])
        if not revolute[i]:
            values[q[i]] = ring.variable(ring.cos_unit[i])
    ev = _Evaluator(ring, rec.tape.definitions, values, {qi: i for i, qi in enumerate(q)}, q, qd)

    position = (rec.tool_pose[3], rec.tool_pose[7], rec.tool_pose[11])
    outputs = [sympy.sympify(e) for e in (*rec.M, *rec.C, *rec.G, *position, *rec.jacobian)]
    transforms = [link_transform(link, qi, model.robot.convention) for link, qi in zip(model.robot.links, q)]
    entries = n * n + (n * n if n <= C_MAX_JOINTS else 0) + n + n + 3 + 6 * n + 16 * n
    total = ev.steps(outputs) + entries
    done = 0

    def tick():
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    # the short entries first, so that a budget spent on C leaves them computed
    transform_polys = [[ev.poly(e) for e in A] for A in transforms]
    for group in (position + tuple(rec.jacobian), rec.G, rec.M, rec.C):
        ev.run([sympy.sympify(e) for e in group], tick)
    polys = iter([ev.poly(e) for e in outputs])
    M, C, G, pos, J = ([next(polys) for _ in range(k)] for k in (n * n, n * n, n, 3, 6 * n))
    Cqd = [_LONG if any(C[i * n + j] is _LONG for j in range(n))
           else _bounded(ring.add([ring.mul(C[i * n + j], values[qd[j]]) for j in range(n)])) for i in range(n)]

    def exprs(polys):
        scale = _scale(polys)
        out = []
        for p in polys:
            tick()
            out.append(ev.expr(p, scale))
        return out

    return NumericModel(
        M=sympy.Matrix(n, n, exprs(M)),
        C=sympy.Matrix(n, n, exprs(C)) if n <= C_MAX_JOINTS else None,
        Cqd=sympy.Matrix(exprs(Cqd)),
        G=sympy.Matrix(exprs(G)),
        friction=_friction(model, runtime),
        tool_position=sympy.Matrix(exprs(pos)),
        jacobian=sympy.Matrix(6, n, exprs(J)),
        transforms=tuple(sympy.Matrix(4, 4, exprs(A)) for A in transform_polys),
        q=tuple(q),
        qd=tuple(qd),
    )
