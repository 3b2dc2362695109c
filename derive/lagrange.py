"""The dynamics of a serial chain: the recursive form the code uses, and the Lagrangian closed form.

``tau = M(q) qdd + C(q, qd) qd + G(q) + F(qd)``

`derive_dynamics` builds the recursive form of every generated function
(`recursive`: composite-rigid-body ``M``, Newton–Euler torques, ``C`` from
the velocity terms), whose code grows with n^2, and, for arms of up to
`LAGRANGE_MAX_JOINTS` joints, the Lagrangian closed form below: what the
equations document prints, what the tests hold the recursive form equal to,
and, where its code is smaller, what a function is emitted from.

* ``M`` is built link by link from the Jacobians of each link frame,
  ``M = sum_i m_i Jv_i^T Jv_i + Jw_i^T L_i Jw_i + Jw_i^T S(l_i) Jv_i + (.)^T``
  with the barycentric parameters of link i (mass ``m_i``, first moment
  ``l_i = m_i c_i`` and inertia ``L_i`` about the frame origin, all in frame
  i), which is ``sum_i m_i Jc_i^T Jc_i + Jw_i^T R_i I_i R_i^T Jw_i`` rewritten
  about the frame origin; plus the reflected motor inertia ``Jm_i G_i^2`` on
  the diagonal.
* ``C`` in Christoffel form,
  ``C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i``, so that
  ``dM/dt - 2 C`` is skew-symmetric.
* ``G = dV/dq`` with ``V = -sum_i g . (m_i o_i + R_i l_i)``.
* ``F_i = B_i G_i^2 qd_i + |G_i| Tc_i(sign qd_i)``.

Every entry of ``M`` and ``V`` is linear in the barycentric parameters; the
coefficient of each parameter is a trigonometric polynomial of ``q`` that is
reduced to a canonical form (`reduce_trig`), which is where the expressions
become as small as hand-derived ones.  No global ``simplify`` is used and
``M`` is never inverted symbolically.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy

from .description import Robot
from .kinematics import Chain, simplify_trig
from .parameters import ParameterSet, parameter_set
from .recursive import Recursive, derive_recursive
from .regressor import Regressor, derive_regressor

__all__ = ["Dynamics", "derive_dynamics", "reduce_trig", "joint_symbols", "friction_torques", "LAGRANGE_MAX_JOINTS",
           "LAGRANGE_MAX_TERMS"]

#: Largest arm whose Lagrangian closed form `derive_dynamics` builds by default: beyond it the entries are
#: too long to read and reducing them takes minutes, while the recursive form stays small.
LAGRANGE_MAX_JOINTS = 4
#: ... and whose expanded mass matrix (link-Jacobian form, before reduction) has at most this many terms in all:
#: the bundled arms have 37-107; a 3-joint arm with general twists and full inertias has some 160 (20 s to
#: reduce), a 4-joint one some 1000 (minutes).
LAGRANGE_MAX_TERMS = 150


@dataclass(frozen=True)
class Dynamics:
    """The symbolic model of a robot.

    ``recursive`` holds the recursive form of every generated function (the
    code path), ``regressor`` the regressors on the same tape.  ``M, C, G``, the energies and the kinematics are the
    Lagrangian closed form, reduced per parameter, where it was built (arms of
    up to `LAGRANGE_MAX_JOINTS` joints by default): what the equations
    document prints and what the tests hold the recursive form equal to.

    All expressions are in terms of the joint symbols ``q, qd`` and of the
    barycentric symbols of ``params.barycentric``, the friction parameters
    and ``g_x, g_y, g_z``; ``params.barycentric_values`` maps the barycentric
    symbols to the runtime vector ``p``.
    """

    robot: Robot
    params: ParameterSet
    q: tuple[sympy.Symbol, ...]
    qd: tuple[sympy.Symbol, ...]
    qdd: tuple[sympy.Symbol, ...]
    tau: tuple[sympy.Symbol, ...]
    friction: sympy.Matrix
    recursive: Recursive
    regressor: Regressor
    # the Lagrangian closed form, or None where it is not built (`derive_dynamics`)
    M: sympy.Matrix | None = None
    C: sympy.Matrix | None = None
    G: sympy.Matrix | None = None
    kinetic_energy: sympy.Expr | None = None
    potential_energy: sympy.Expr | None = None
    tool_pose: sympy.Matrix | None = None
    jacobian: sympy.Matrix | None = None
    frame_origins: sympy.Matrix | None = None  # (n + 2) x 3: base, frames 1..n, tool point, in the base frame

    @property
    def n(self) -> int:
        return self.robot.n

    def h(self) -> sympy.Matrix:
        """``C qd + G + F``: everything but the inertial term."""
        return _times(self.C, self.qd) + self.G + self.friction

    def inverse_dynamics(self) -> sympy.Matrix:
        return _times(self.M, self.qdd) + self.h()


def joint_symbols(n: int):
    """``q, qd, qdd, tau`` as tuples of real symbols ``q1..qn`` etc."""
    make = lambda stem: tuple(sympy.Symbol(f"{stem}{i}", real=True) for i in range(1, n + 1))
    return make("q"), make("qd"), make("qdd"), make("tau")


def reduce_trig(expr, q):
    """A canonical, compact form of a trigonometric polynomial in ``q``.

    Sines and cosines of sums are expanded to those of the single angles, the
    polynomial is reduced modulo ``sin^2 q_i + cos^2 q_i = 1`` (every sine
    ends up with degree at most one, which makes the form unique), then
    products are folded back into compound angles.  Symbols other than
    ``sin q_i, cos q_i`` are treated as coefficients.
    """
    expr = sympy.expand(sympy.expand_trig(expr))
    if expr == 0:
        return expr
    sines = {sympy.sin(qi): sympy.cos(qi) for qi in q}
    terms = []
    for term in sympy.Add.make_args(expr):
        factors = []
        for base, k in term.as_powers_dict().items():
            if base in sines and k >= 2:
                # sin^k = sin^(k mod 2) (1 - cos^2)^(k // 2)
                factors.append(base ** (k % 2) * (1 - sines[base] ** 2) ** (k // 2))
            else:
                factors.append(base**k)
        terms.append(sympy.Mul(*factors))
    return simplify_trig(sympy.Add(*terms))


def _linear_reduce(expr, symbols, q, tick=None):
    """Write ``expr`` (linear in ``symbols``) as sum coeff_k symbol_k with each coefficient reduced.

    ``tick()``, if given, is called after each piece of work (one entry of a
    large robot's mass matrix takes many seconds).
    """
    tick = tick or (lambda: None)
    expr = sympy.expand(expr)
    tick()
    if expr == 0:
        return expr
    wanted = set(symbols)
    groups = {}
    for term in sympy.Add.make_args(expr):
        factors = sympy.Mul.make_args(term)
        hits = [f for f in factors if f in wanted]
        if len(hits) > 1 or any(isinstance(f, sympy.Pow) and f.base in wanted for f in factors):
            raise ValueError(f"not linear in the parameters: {term}")
        key = hits[0] if hits else None
        groups.setdefault(key, []).append(sympy.Mul(*[f for f in factors if f is not key]))
    out = []
    for sym in symbols:
        if sym in groups:
            out.append(reduce_trig(sympy.Add(*groups[sym]), q) * sym)
            tick()
    if None in groups:
        out.append(reduce_trig(sympy.Add(*groups[None]), q))
    return sympy.Add(*out)


def _times(A: sympy.Matrix, x) -> sympy.Matrix:
    """``A x`` as plain sums (Matrix products of large entries are slow in SymPy)."""
    return sympy.Matrix([sympy.Add(*[A[i, j] * x[j] for j in range(A.cols)]) for i in range(A.rows)])


def _skew(v) -> sympy.Matrix:
    return sympy.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def friction_torques(params: ParameterSet, qd) -> sympy.Matrix:
    """``F_i = B_i G_i^2 qd_i + |G_i| Tc_i(sign qd_i)`` for every joint."""
    F = []
    for i, lp in enumerate(params.links):
        # the branch follows the joint velocity's sign, the Robotics Toolbox's
        # convention, also for a negative gear ratio
        coulomb = sympy.Piecewise((lp.Tcp, qd[i] > 0), (lp.Tcn, qd[i] < 0), (0, True))
        F.append(lp.B * lp.G**2 * qd[i] + sympy.Abs(lp.G) * coulomb)
    return sympy.Matrix(F)


def derive_dynamics(robot: Robot, progress=None, lagrangian: bool | None = None) -> Dynamics:
    """Derive the dynamics of ``robot``: the recursive form, and the Lagrangian closed form where asked.

    Parameters
    ----------
    robot : Robot
        A validated description.
    progress : callable, optional
        ``progress(message, step=None)``: called with a short message before
        each stage, and with ``step=(k, total)`` after each of the ``total``
        pieces of the long stages (the directions of the Coriolis matrix's
        derivative; the entries of the closed-form mass matrix, the
        derivatives of ``M`` for its Coriolis matrix), so that a caller can
        show that a large robot is still being derived.
    lagrangian : bool, optional
        Build the Lagrangian closed form too (``M, C, G``, energies,
        kinematics).  Default: for arms of up to `LAGRANGE_MAX_JOINTS` joints
        whose twists are multiples of pi/2 and whose expanded mass matrix has
        at most `LAGRANGE_MAX_TERMS` terms.
    """
    say = progress or (lambda msg, step=None: None)
    n = robot.n
    q, qd, qdd, tau = joint_symbols(n)
    params = parameter_set(robot)
    say("friction")
    friction = friction_torques(params, qd)
    say("recursive algorithms")
    recursive = derive_recursive(robot, params, q, qd, qdd, friction,
                                 progress=lambda k, total: say("recursive algorithms", step=(k, total)))
    say("regressor")
    regressor = derive_regressor(robot, params, recursive, qd)
    base = dict(robot=robot, params=params, q=q, qd=qd, qdd=qdd, tau=tau, friction=friction, recursive=recursive,
                regressor=regressor)
    automatic = lagrangian is None
    if automatic:
        # a twist other than a multiple of pi/2 multiplies every term of the transforms by sin and cos of it:
        # the closed form grows beyond reading and takes minutes to reduce
        right_angles = all(sympy.sin(link.alpha) * sympy.cos(link.alpha) == 0 for link in robot.links)
        lagrangian = n <= LAGRANGE_MAX_JOINTS and right_angles
    if not lagrangian:
        return Dynamics(**base)
    chain = Chain(robot, q)

    say("kinematics")
    pose = chain.tool_pose()
    jacobian = chain.geometric_jacobian()

    say("mass matrix")
    inertial = [s for b in params.barycentric for s in b.symbols()]
    M_raw = sympy.zeros(n, n)
    entries = [(j, k) for j in range(n) for k in range(j, n)]
    steps = n + len(entries)  # one per link's contribution, then one per reduced entry
    for i in range(1, n + 1):
        bp = params.barycentric[i - 1]
        Jv, Jw = chain.local_jacobian(i)
        L = bp.tensor()
        Sl = _skew(bp.first)
        cross = Jw.T * Sl * Jv
        M_raw += bp.mass * (Jv.T * Jv) + Jw.T * L * Jw + cross + cross.T
        say("mass matrix", step=(i, steps))
    expanded = {(j, k): sympy.expand(M_raw[j, k]) for j, k in entries}
    if automatic and sum(len(sympy.Add.make_args(e)) for e in expanded.values()) > LAGRANGE_MAX_TERMS:
        # reducing it would take minutes (general twists, full inertias); the recursive form stands alone
        say("the closed form is too large to reduce: recursive form only")
        return Dynamics(**base)
    M = sympy.zeros(n, n)
    for done, (j, k) in enumerate(entries, start=n + 1):
        # while an entry is reduced, the step shown stays at the entries done so far
        entry = _linear_reduce(expanded[j, k], inertial, q, tick=lambda: say("mass matrix", step=(done - 1, steps)))
        if j == k:
            entry += params.barycentric[j].armature
        M[j, k] = M[k, j] = entry
        say("mass matrix", step=(done, steps))

    say("Coriolis matrix")
    dM = []
    for i, qi in enumerate(q, start=1):
        dM.append(M.diff(qi))
        say("Coriolis matrix", step=(i, n))
    C = sympy.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sympy.Add(
                *[sympy.Rational(1, 2) * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * qd[i] for i in range(n)]
            )

    say("gravity")
    g = sympy.Matrix(params.gravity)
    V = sympy.Integer(0)
    for i in range(1, n + 1):
        bp = params.barycentric[i - 1]
        T = chain.transform(0, i)
        R, o = T[:3, :3], T[:3, 3]
        V -= (g.T * (bp.mass * o + R * sympy.Matrix(bp.first)))[0, 0]
    V = _linear_reduce(V, [*params.gravity], q)
    G = V.diff(sympy.Matrix(q))

    kinetic = sympy.Rational(1, 2) * sympy.Add(*[qd[j] * v for j, v in enumerate(_times(M, qd))])
    return Dynamics(
        **base,
        M=M,
        C=C,
        G=G,
        kinetic_energy=kinetic,
        potential_energy=V,
        tool_pose=pose,
        jacobian=jacobian,
        frame_origins=sympy.Matrix(
            [list(chain.transform(0, i)[:3, 3]) for i in range(n + 1)] + [list(pose[:3, 3])]
        ),
    )
