"""Recursive rigid-body algorithms written as straight-line symbolic code.

The generated functions are computed the way a numerical library computes
them, but once, symbolically, over the barycentric parameters (mass ``m``,
first moment ``h = m c`` and inertia ``L`` about the link-frame origin, in
link frame i):

* link velocities and accelerations outward from the base and forces inward
  from the tip (Luh, Walker and Paul's Newton–Euler recursion) for the
  inverse dynamics and ``h = C qd + G + F``;
* the joint-space inertia matrix by the composite-rigid-body algorithm
  (Featherstone's CRBA in DH link frames): composite inertias are carried
  inward one frame at a time and each entry ``M_ij`` is one projection of a
  composite-inertia force ``Ic_j S_j`` carried to frame i; ``G`` and the
  potential energy from the composite masses and first moments;
* the Coriolis matrix in Christoffel form as half the velocity Jacobian of
  the velocity-product torques ``c(q, qd) = C(q, qd) qd``: with Christoffel
  symbols ``Gamma_ijk`` symmetric in ``j, k``, ``dc_i/dqd_j = 2 C_ij``, so
  ``C = 1/2 dc/dqd`` is exactly the Christoffel ``C`` (``dM/dt - 2C`` skew)
  and is obtained by forward-mode differentiation of the recursion, without
  differentiating ``M``;
* the kinetic energy from the link velocities, ``sum 1/2 v^T I v``, and the
  forward kinematics and Jacobian from the transforms.

Every intermediate quantity is one assignment of a `Tape`, and identical
expressions are stored once, so the work shared between the entries of ``M``
(composite inertias, the transforms of the outer links) or between ``M`` and
``h`` in the forward dynamics is done once.  The code grows with n^2 (``M``,
``C``) or n (``h``), not with the size of the expanded closed form.

Spatial vectors are pairs of 3-vectors about the frame origin, angular part
first: a motion ``(w, v)`` (``v`` the velocity of the point at the origin), a
force ``(n, f)`` (``n`` the moment about the origin).  The inertia of a body
acts as ``I (w, v) = (L w + h x v, m v - h x w)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy

from .kinematics import Chain, simplify_trig

__all__ = ["Tape", "Recursive", "derive_recursive", "dependencies"]

E_Z = (sympy.Integer(0), sympy.Integer(0), sympy.Integer(1))
ZERO3 = (sympy.Integer(0),) * 3


class Tape:
    """Straight-line code: assignments ``t_k = expr`` in order, each distinct expression once.

    `let` returns a symbol standing for an expression (or the expression
    itself when it is a number, a symbol or a number times a symbol), so that
    the expressions built from it stay small.  An expression and its negative
    share one assignment.
    """

    def __init__(self, prefix: str = "t"):
        self.assignments: list[tuple[sympy.Symbol, sympy.Expr]] = []
        self.definitions: dict[sympy.Symbol, sympy.Expr] = {}
        self._index: dict[sympy.Expr, sympy.Symbol] = {}
        self._names = sympy.numbered_symbols(prefix, real=True)

    def let(self, expr) -> sympy.Expr:
        expr = sympy.sympify(expr)
        if expr.is_Atom:
            return expr
        if expr.is_Mul:
            coeff, rest = expr.as_coeff_Mul()
            if coeff != 1:
                return expr if rest.is_Atom else coeff * self.let(rest)
        if expr.is_Add and 2 * sum(1 for t in expr.args if t.as_coeff_Mul()[0].is_negative) > len(expr.args):
            return -self.let(-expr)
        found = self._index.get(expr)
        if found is None:
            found = next(self._names)
            self.assignments.append((found, expr))
            self.definitions[found] = expr
            self._index[expr] = found
        return found

    def vec(self, exprs) -> tuple:
        return tuple(self.let(e) for e in exprs)

    def evaluate(self, outputs, values: dict) -> list[float]:
        """``outputs`` as floats, given the float values of every other symbol they need (``values``)."""
        env = dict(values)
        needed = dependencies(self.definitions, [sympy.sympify(e) for e in outputs])
        for sym, expr in self.assignments:
            if sym in needed:
                env[sym] = sympy.Float(float(expr.xreplace(env)))
        return [float(sympy.sympify(e).xreplace(env)) for e in outputs]

    def derivatives(self, outputs, wrt, progress=None) -> list[list[sympy.Expr]]:
        """``d outputs / d wrt`` by forward-mode differentiation of the tape, one pass per symbol.

        Returns ``J`` with ``J[k][m] = d outputs[k] / d wrt[m]``, each entry
        an expression over the tape's symbols (new assignments are added).
        Only assignments that the outputs need and that depend on the symbol
        are differentiated;
        ``progress(k, len(wrt))``, if given, is called after each pass.
        """
        columns = []
        outputs = [sympy.sympify(out) for out in outputs]
        needed = dependencies(self.definitions, outputs)
        # the assignments the outputs need (not the derivatives added below), each with the symbols of
        # ``wrt`` it depends on: a pass differentiates only those that depend on its symbol
        wanted = set(wrt)
        reach = {}
        primal = []
        for sym, expr in self.assignments:
            if sym in needed:
                free = expr.free_symbols
                reach[sym] = frozenset(free & wanted).union(*[reach[s] for s in free if s in reach])
                primal.append((sym, expr))
        for done, x in enumerate(wrt, start=1):
            d = {x: sympy.Integer(1)}
            for sym, expr in primal:
                if sym in d or x not in reach[sym]:
                    continue
                value = _forward(expr, d)
                if value != 0:
                    d[sym] = self.let(value)
            columns.append([self.let(_forward(out, d)) for out in outputs])
            if progress is not None:
                progress(done, len(wrt))
        return [[columns[m][k] for m in range(len(wrt))] for k in range(len(outputs))]


def dependencies(definitions: dict, exprs) -> set:
    """The defined symbols ``exprs`` depend on, directly or through other ``definitions`` (symbol -> expr)."""
    needed = set()
    stack = [s for e in exprs for s in e.free_symbols if s in definitions]
    while stack:
        sym = stack.pop()
        if sym not in needed:
            needed.add(sym)
            stack.extend(s for s in definitions[sym].free_symbols if s in definitions and s not in needed)
    return needed


def _ordered_symbols(expr):
    return sorted(expr.free_symbols, key=sympy.default_sort_key)


def _forward(expr, d) -> sympy.Expr:
    """The derivative of ``expr`` along the symbol derivatives ``d`` (a symbol absent from ``d`` is constant)."""
    if expr.is_Symbol:
        return d.get(expr, 0)
    if expr.is_Atom:
        return 0
    if expr.is_Add:
        return sympy.Add(*[_forward(a, d) for a in expr.args])
    if expr.is_Mul:
        factors = expr.args
        terms = []
        for k, f in enumerate(factors):
            df = _forward(f, d)
            if df != 0:
                terms.append(sympy.Mul(*factors[:k], df, *factors[k + 1:]))
        return sympy.Add(*terms)
    if expr.is_Pow and expr.exp.is_Integer:
        db = _forward(expr.base, d)
        return 0 if db == 0 else expr.exp * expr.base ** (expr.exp - 1) * db
    if not any(s in d for s in expr.free_symbols):
        return 0
    return sympy.Add(*[expr.diff(s) * d[s] for s in _ordered_symbols(expr) if s in d])


# -- 3-vector algebra over tuples -------------------------------------------------------------------------

def _add(a, b):
    return tuple(x + y for x, y in zip(a, b))


def _scale(k, a):
    return tuple(k * x for x in a)


def _dot(a, b):
    return sympy.Add(*[x * y for x, y in zip(a, b)])


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _mat_vec(R, v):
    return tuple(sympy.Add(*[R[i, j] * v[j] for j in range(3)]) for i in range(3))


def _mat_t_vec(R, v):
    return tuple(sympy.Add(*[R[j, i] * v[j] for j in range(3)]) for i in range(3))


def _sym3(L):
    """``xx, yy, zz, xy, yz, xz`` as a 3x3 nested tuple."""
    xx, yy, zz, xy, yz, xz = L
    return ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))


@dataclass(frozen=True)
class _Inertia:
    """A (composite) rigid-body inertia: mass, first moment and inertia about the frame origin (xx yy zz xy yz xz)."""

    m: sympy.Expr
    h: tuple
    L: tuple

    def apply(self, w, v):
        """The momentum ``I (w, v)`` as a force ``(n, f)``."""
        L = _sym3(self.L)
        n = _add(tuple(_dot(L[i], w) for i in range(3)), _cross(self.h, v))
        f = _add(_scale(self.m, v), _scale(-1, _cross(self.h, w)))
        return n, f


def _shift(tape: Tape, I: _Inertia, d) -> _Inertia:
    """``I`` about the point ``-d`` (same axes): ``h' = h + m d``, ``L' = L - S(d)S(h) - S(h)S(d) - m S(d)S(d)``."""
    m, h = I.m, I.h
    # -S(a) S(b) = (a.b) 1 - b a^T, so the shift is (2 d.h + m d.d) 1 - h d^T - d h^T - m d d^T
    trace = 2 * _dot(d, h) + m * _dot(d, d)
    L = _sym3(I.L)

    def entry(i, j):
        value = L[i][j] - (h[i] * d[j] + d[i] * h[j]) - m * d[i] * d[j]
        return tape.let(value + trace if i == j else value)

    L_new = tuple(entry(i, j) for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)))
    return _Inertia(m, tape.vec(_add(h, _scale(m, d))), L_new)


def _rotate(tape: Tape, I: _Inertia, R) -> _Inertia:
    """``I`` in the axes of a frame in which ``I``'s frame has rotation ``R``: ``R h``, ``R L R^T``."""
    L = _sym3(I.L)
    RL = [[tape.let(sympy.Add(*[R[i, k] * L[k][j] for k in range(3)])) for j in range(3)] for i in range(3)]
    L_new = tuple(tape.let(sympy.Add(*[RL[i][k] * R[j, k] for k in range(3)]))
                  for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)))
    return _Inertia(I.m, tape.vec(_mat_vec(R, I.h)), L_new)


@dataclass(frozen=True)
class Recursive:
    """The generated functions' expressions over one `Tape`.

    Every expression is over the joint symbols, the barycentric and friction
    symbols, gravity and the tape's symbols (``tape.definitions``).
    """

    tape: Tape
    M: tuple  # n x n, row-major
    C: tuple
    G: tuple
    h: tuple
    tau: tuple
    kinetic_energy: sympy.Expr
    potential_energy: sympy.Expr
    tool_pose: tuple  # 4 x 4
    jacobian: tuple  # 6 x n
    frame_origins: tuple  # (n + 2) x 3


class _Links:
    """Per-link geometry in link frames and the transforms between neighbouring frames.

    ``R[i]`` is the rotation of frame i in frame i-1 and ``S[i]`` joint i's
    motion axis in frame i.  The origin of frame i is kept where it is
    constant for a revolute joint: in frame i-1 (``p``, modified DH) or, as
    ``r``, in frame i (standard DH, where ``p = Rz(q) (a, 0, d)`` turns with
    the joint), so that the transforms multiply by DH constants.
    """

    def __init__(self, tape: Tape, robot, q):
        self.n = robot.n
        self.chain = Chain(robot, q)
        self.standard = robot.convention == "standard"
        self.revolute = [link.joint == "revolute" for link in robot.links]
        self.R, self.p, self.r, self.S = [], [], [], []
        for i in range(self.n):
            A = self.chain.A[i]
            R = A[:3, :3].applyfunc(tape.let)
            p = tuple(A[:3, 3])
            r = tuple(simplify_trig(e) for e in _mat_t_vec(A[:3, :3], p))  # origin i from origin i-1, frame i
            self.R.append(R)
            self.p.append(tape.vec(p))
            self.r.append(tape.vec(r))
            if self.standard:
                # joint i turns about (slides along) z of frame i-1, through origin i-1
                axis = tape.vec(simplify_trig(e) for e in _mat_t_vec(A[:3, :3], E_Z))
                S = (axis, tape.vec(_cross(axis, self.r[i]))) if self.revolute[i] else (ZERO3, axis)
            else:
                S = (E_Z, ZERO3) if self.revolute[i] else (ZERO3, E_Z)
            self.S.append(S)

    def motion_to_child(self, tape: Tape, i: int, w, v):
        """Link i-1's velocity ``(w, v)`` (frame i-1) at origin i, in frame i."""
        R = self.R[i]
        w_new = tape.vec(_mat_t_vec(R, w))
        if self.standard:
            return w_new, tape.vec(_add(_mat_t_vec(R, v), _cross(w_new, self.r[i])))
        return w_new, tape.vec(_mat_t_vec(R, _add(v, _cross(w, self.p[i]))))

    def acceleration_to_child(self, tape: Tape, i: int, w, wd, vd):
        """Link i-1's angular velocity, angular and linear (origin) acceleration, at origin i, in frame i."""
        R = self.R[i]
        w_new, wd_new = tape.vec(_mat_t_vec(R, w)), tape.vec(_mat_t_vec(R, wd))
        if self.standard:
            r = self.r[i]
            vd_new = _add(_add(_mat_t_vec(R, vd), _cross(wd_new, r)), _cross(w_new, _cross(w_new, r)))
        else:
            p = self.p[i]
            vd_new = _mat_t_vec(R, _add(_add(vd, _cross(wd, p)), _cross(w, _cross(w, p))))
        return w_new, wd_new, tape.vec(vd_new)

    def force_to_parent(self, tape: Tape, i: int, n, f):
        """A force ``(n, f)`` about origin i in frame i, about origin i-1 in frame i-1."""
        R = self.R[i]
        f_new = tape.vec(_mat_vec(R, f))
        if self.standard:
            return tape.vec(_mat_vec(R, _add(n, _cross(self.r[i], f)))), f_new
        return tape.vec(_add(_mat_vec(R, n), _cross(self.p[i], f_new))), f_new

    def inertia_to_parent(self, tape: Tape, i: int, I: _Inertia) -> _Inertia:
        """An inertia about origin i in frame i, about origin i-1 in frame i-1."""
        if self.standard:
            return _rotate(tape, _shift(tape, I, self.r[i]), self.R[i])
        return _shift(tape, _rotate(tape, I, self.R[i]), self.p[i])


def _motion_dot(S, w, v):
    """``S . (w, v)`` for a motion axis ``S``: the component of a force along the joint (its torque or force)."""
    return _dot(S[0], w) + _dot(S[1], v)


def _rnea(tape: Tape, links: _Links, params, qd, qdd, gravity):
    """Joint torques (no friction, no motor inertia) by the Newton–Euler recursion on ``tape``.

    ``qd`` and ``qdd`` are sequences of expressions (zeros drop the terms);
    ``gravity`` a 3-vector or None.  Returns the link velocities (w_i, v_i)
    too, for the kinetic energy.
    """
    n = links.n
    w, v, wd = ZERO3, ZERO3, ZERO3
    vd = _scale(-1, gravity) if gravity is not None else ZERO3  # gravity as an upward base acceleration
    velocities, wrenches = [], []
    for i in range(n):
        Sw, Sv = links.S[i]
        # the origin of frame i, moving with frame i-1, in frame i
        _, v_o = links.motion_to_child(tape, i, w, v)
        w_prev, wd_prev, vd_o = links.acceleration_to_child(tape, i, w, wd, vd)
        w = tape.vec(_add(w_prev, _scale(qd[i], Sw)))
        v = tape.vec(_add(v_o, _scale(qd[i], Sv)))
        # joint i moves link i relative to link i-1 about (along) an axis fixed in both: the angular
        # acceleration gains w_prev x (qd S_w), the origin's acceleration the relative and Coriolis terms
        rel = _scale(qd[i], Sv)
        wd = tape.vec(_add(_add(wd_prev, _scale(qdd[i], Sw)), _scale(qd[i], _cross(w_prev, Sw))))
        vd = tape.vec(_add(_add(vd_o, _scale(qdd[i], Sv)),
                           _add(_scale(qd[i], _cross(Sw, rel)), _scale(2, _cross(w_prev, rel)))))
        velocities.append((w, v))
        bp = params.barycentric[i]
        l, L = tuple(bp.first), _sym3(bp.inertia)
        F = tape.vec(_add(_add(_scale(bp.mass, vd), _cross(wd, l)), _cross(w, _cross(w, l))))
        Lw = tape.vec(tuple(_dot(L[k], w) for k in range(3)))
        N = tape.vec(_add(_add(tuple(_dot(L[k], wd) for k in range(3)), _cross(w, Lw)), _cross(l, vd)))
        wrenches.append((N, F))
    tau = [None] * n
    child = None
    for i in reversed(range(n)):
        N, F = wrenches[i]
        if child is not None:
            Nc, Fc = links.force_to_parent(tape, i + 1, *child)
            N, F = tape.vec(_add(N, Nc)), tape.vec(_add(F, Fc))
        tau[i] = _motion_dot(links.S[i], N, F)
        child = (N, F)
    return tau, velocities


def _crba(tape: Tape, links: _Links, params):
    """The joint-space inertia matrix (row-major, n x n) by the composite-rigid-body algorithm.

    Returns it with the composite inertias: ``composites[j]`` is that of
    links j..n about origin j, in frame j.
    """
    n = links.n
    M = [[None] * n for _ in range(n)]
    composites = [None] * n
    composite = None
    for j in reversed(range(n)):
        bp = params.barycentric[j]
        own = _Inertia(bp.mass, tuple(bp.first), tuple(bp.inertia))
        if composite is not None:
            child = links.inertia_to_parent(tape, j + 1, composite)
            own = _Inertia(tape.let(own.m + child.m), tape.vec(_add(own.h, child.h)),
                           tape.vec(_add(own.L, child.L)))
        composite = composites[j] = own
        Sw, Sv = links.S[j]
        n_j, f_j = composite.apply(Sw, Sv)
        n_j, f_j = tape.vec(n_j), tape.vec(f_j)
        M[j][j] = tape.let(_motion_dot(links.S[j], n_j, f_j) + bp.armature)
        for i in reversed(range(j)):
            n_j, f_j = links.force_to_parent(tape, i + 1, n_j, f_j)
            M[i][j] = M[j][i] = tape.let(_motion_dot(links.S[i], n_j, f_j))
    return tuple(M[i][j] for i in range(n) for j in range(n)), composites


def _gravity(tape: Tape, links: _Links, params, composites):
    """``G`` and ``V`` from the composite masses and first moments.

    Gravity is a uniform acceleration: joint j carries the weight of links
    j..n, ``G_j = S_j . (hc_j x a_j, mc_j a_j)`` with ``a_j = -g`` in frame
    j; and ``V = -g . (first moment of the whole arm about the base
    origin)``.
    """
    a = tuple(-x for x in params.gravity)
    G = []
    for j, I in enumerate(composites):
        a = tape.vec(_mat_t_vec(links.R[j], a))
        G.append(tape.let(_motion_dot(links.S[j], _cross(I.h, a), _scale(I.m, a))))
    base = composites[0]
    if links.standard:
        first = _mat_vec(links.R[0], _add(base.h, _scale(base.m, links.r[0])))
    else:
        first = _add(_mat_vec(links.R[0], base.h), _scale(base.m, links.p[0]))
    return tuple(G), tape.let(-_dot(params.gravity, first))


def _kinetic_energy(tape: Tape, params, velocities, qd):
    """``sum_i 1/2 (w.L w + m v.v + 2 w.(h x v) + IA_i qd_i^2)`` over the links, motor inertia included."""
    total = [bp.armature * qd_i**2 for bp, qd_i in zip(params.barycentric, qd)]
    for bp, (w, v) in zip(params.barycentric, velocities):
        L = _sym3(bp.inertia)
        Lw = tuple(_dot(L[k], w) for k in range(3))
        total.append(tape.let(_dot(w, Lw) + bp.mass * _dot(v, v) + 2 * _dot(w, _cross(tuple(bp.first), v))))
    return sympy.Rational(1, 2) * sympy.Add(*total)


def _kinematics(tape: Tape, links: _Links, robot):
    """Tool pose (4x4), Jacobian (6 x n) and frame origins ((n+2) x 3), in the base frame."""
    n = links.n
    R = sympy.eye(3)
    o = ZERO3
    rotations, origins = [R], [o]
    for i in range(n):
        o = tape.vec(_add(o, _mat_vec(R, links.p[i])))
        R = (R * links.R[i]).applyfunc(tape.let)
        rotations.append(R)
        origins.append(o)
    T_tool = links.chain.tool_offset()
    R_tool = (R * T_tool[:3, :3]).applyfunc(tape.let)
    o_tool = tape.vec(_add(o, _mat_vec(R, tuple(T_tool[:3, 3]))))
    pose = tuple(R_tool[i, j] for i in range(3) for j in range(3))
    pose = pose[0:3] + (o_tool[0],) + pose[3:6] + (o_tool[1],) + pose[6:9] + (o_tool[2],) + (0, 0, 0, 1)
    J = [[sympy.Integer(0)] * n for _ in range(6)]
    for j in range(n):
        k = links.chain.axis_frame(j + 1)
        z = tuple(rotations[k][:, 2])
        if links.revolute[j]:
            lin = tape.vec(_cross(z, tuple(a - b for a, b in zip(o_tool, origins[k]))))
            for r in range(3):
                J[r][j], J[3 + r][j] = lin[r], z[r]
        else:
            for r in range(3):
                J[r][j] = z[r]
    jacobian = tuple(J[r][c] for r in range(6) for c in range(n))
    frames = tuple(x for point in origins + [o_tool] for x in point)
    return pose, jacobian, frames


def derive_recursive(robot, params, q, qd, qdd, friction, progress=None) -> Recursive:
    """The recursive form of every generated function of ``robot``.

    Parameters
    ----------
    robot : Robot
        A validated description.
    params : ParameterSet
        Its parameters (`parameters.parameter_set`).
    q, qd, qdd : tuple of sympy.Symbol
        Joint symbols.
    friction : sequence of sympy.Expr
        Friction torques ``F(qd)``, added to ``h`` and ``tau``.
    progress : callable, optional
        ``progress(k, n)``, called after each of the n passes that
        differentiate the velocity terms for the Coriolis matrix.
    """
    n = robot.n
    tape = Tape()
    links = _Links(tape, robot, q)
    zeros = (sympy.Integer(0),) * n
    armature = [bp.armature for bp in params.barycentric]
    M, composites = _crba(tape, links, params)
    tau_rnea, velocities = _rnea(tape, links, params, qd, qdd, params.gravity)
    tau = tuple(tape.let(t + a * dd + f) for t, a, dd, f in zip(tau_rnea, armature, qdd, friction))
    h_rnea, _ = _rnea(tape, links, params, qd, zeros, params.gravity)
    h = tuple(tape.let(t + f) for t, f in zip(h_rnea, friction))
    G, V = _gravity(tape, links, params, composites)
    c, _ = _rnea(tape, links, params, qd, zeros, None)
    dc = tape.derivatives(tape.vec(c), qd, progress)
    C = tuple(tape.let(sympy.Rational(1, 2) * dc[i][j]) for i in range(n) for j in range(n))
    kinetic = _kinetic_energy(tape, params, velocities, qd)
    pose, jacobian, frames = _kinematics(tape, links, robot)
    return Recursive(tape, M, C, G, h, tau, kinetic, V, pose, jacobian, frames)
