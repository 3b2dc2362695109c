"""The functions every emitter writes, as straight-line code after one CSE each.

`function_specs` lists what a robot's generated code offers (names, inputs,
outputs) and, for each function, its candidate forms (the recursive one over
a tape of assignments, and for small arms the closed form grouped by
monomials); `lower` runs one ``sympy.cse`` over a form's assignments and
outputs, in a fixed order, and returns the assignments the emitters print;
`choose` keeps the smallest form.
Emitters never see the symbolic model itself, only these `Lowered` functions,
so the C, CasADi and LaTeX outputs all describe the same code.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy

from .lagrange import Dynamics
from .recursive import dependencies

__all__ = ["Argument", "FunctionSpec", "Lowered", "function_specs", "regressor_base_forms", "lower", "choose",
           "count_ops", "by_monomials", "compound_angles"]


@dataclass(frozen=True)
class Argument:
    """A named vector or matrix argument; matrices are stored row-major."""

    name: str
    shape: tuple[int, int]
    description: str

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]


@dataclass(frozen=True)
class FunctionSpec:
    """One generated function.

    ``exprs`` are the output entries, row-major.  For a ``solve`` function the
    expressions are those of an SPD matrix ``A`` (n x n, row-major) followed by
    a right-hand side ``b`` (n); the function returns ``A^{-1} b`` computed by a
    LDL^T factorisation in the emitted code.

    ``form`` names how the expressions were obtained: ``"closed"`` (the
    Lagrangian closed form, reduced per parameter) or ``"recursive"`` (the
    recursive algorithms of `recursive`, whose expressions refer to the
    assignments of ``tape``, in order).
    """

    name: str
    doc: str
    inputs: tuple[tuple[Argument, tuple[sympy.Symbol, ...]], ...]
    output: Argument
    exprs: tuple[sympy.Expr, ...]
    solve: bool = False
    form: str = "closed"
    tape: tuple[tuple[sympy.Symbol, sympy.Expr], ...] = ()


@dataclass(frozen=True)
class Lowered:
    """A function as straight-line code.

    ``prologue`` computes the barycentric parameters the function uses from
    ``p``; ``assignments`` are the CSE temporaries ``x0, x1, ...``;
    ``results`` the output entries (for a ``solve`` function, ``A`` then ``b``).
    """

    spec: FunctionSpec
    prologue: tuple[tuple[sympy.Symbol, sympy.Expr], ...]
    assignments: tuple[tuple[sympy.Symbol, sympy.Expr], ...]
    results: tuple[sympy.Expr, ...]

    @property
    def ops(self) -> int:
        """SymPy operation count of the straight-line code (prologue, temporaries, results)."""
        exprs = [e for _, e in self.prologue] + [e for _, e in self.assignments] + list(self.results)
        return count_ops(exprs)


def count_ops(exprs) -> int:
    """Operations in ``exprs``: a sum or product of n terms counts n - 1 (a
    leading -1 factor is free), every power, function call, relation or
    conditional counts 1, and a subtree repeated within one expression counts
    once.  Linear in the size of the trees, unlike ``sympy.count_ops``.
    """
    total = 0
    for expr in exprs:
        seen = set()
        stack = [expr]
        while stack:
            node = stack.pop()
            if node.is_Atom or node in seen:
                continue
            seen.add(node)
            args = node.args
            if isinstance(node, (sympy.Add, sympy.Mul)):
                total += len(args) - 1
                if isinstance(node, sympy.Mul) and args[0] == -1:
                    total -= 1 if len(args) > 2 else 0
            else:
                total += 1
            stack.extend(args)
    return total


def _flat(matrix: sympy.Matrix) -> tuple[sympy.Expr, ...]:
    return tuple(matrix[i, j] for i in range(matrix.rows) for j in range(matrix.cols))


def by_monomials(expr, variables) -> sympy.Expr:
    """``expr`` as a sum over its monomials in ``variables`` (and functions of them), each with one coefficient.

    The closed form is reduced per parameter (``sum_k c_k(q) pi_k``); grouped
    by monomials instead (``sum_j phi_j(q, qd) beta_j(p)``) each monomial is
    computed once and multiplied by one coefficient that depends on the
    parameters only, which with the parameters folded in is a constant.
    """
    variables = set(variables)
    groups: dict = {}
    for term in sympy.Add.make_args(sympy.expand(expr)):
        monomial, coefficient = [], []
        for factor in sympy.Mul.make_args(term):
            (monomial if factor.free_symbols & variables else coefficient).append(factor)
        groups.setdefault(sympy.Mul(*monomial), []).append(sympy.Mul(*coefficient))
    return sympy.Add(*[key * sympy.Add(*parts) for key, parts in groups.items()])


def function_specs(model: Dynamics) -> tuple[tuple[FunctionSpec, ...], ...]:
    """The generated functions of a robot, in the order they are emitted, each as its candidate forms.

    ``regressor_base`` follows them (`regressor_base_forms`), once the base
    parameters are known from the numbers of ``regressor``.

    Every function has its recursive form (`recursive`); where the model has
    the Lagrangian closed form (small arms), that form grouped by monomials
    (`by_monomials`) is a second candidate, and the emitter keeps the smaller
    (`choose`).
    """
    n = model.n
    np_ = len(model.params.parameters)
    q = (Argument("q", (n, 1), "joint positions (rad or m)"), model.q)
    qd = (Argument("qd", (n, 1), "joint velocities"), model.qd)
    qdd = (Argument("qdd", (n, 1), "joint accelerations"), model.qdd)
    tau = (Argument("tau", (n, 1), "joint torques (N m or N)"), model.tau)
    p = (Argument("p", (np_, 1), "parameter vector (see the manifest)"), model.params.symbols)
    rec = model.recursive
    tape = tuple(rec.tape.assignments)
    # the barycentric symbols are computed from p by every function's prologue (`lower`)
    armature_or_inertial = {s for bp in model.params.barycentric for s in bp.symbols()}
    friction = _flat(model.friction)
    closed = {}
    if model.M is not None:
        variables = (*model.q, *model.qd, *model.qdd)
        group = lambda exprs: tuple(by_monomials(e, variables) for e in exprs)
        M = group(_flat(model.M))
        h = [sympy.Add(*[model.C[i, j] * model.qd[j] for j in range(n)]) + model.G[i] for i in range(n)]
        h = group(h)
        closed = {
            "mass_matrix": M,
            "coriolis_matrix": group(_flat(model.C)),
            "gravity": group(_flat(model.G)),
            "nonlinear_effects": tuple(e + f for e, f in zip(h, friction)),
            "inverse_dynamics": tuple(e + f for e, f in zip(group(
                sympy.Add(*[model.M[i, j] * model.qdd[j] for j in range(n)]) + h[i] for i in range(n)), friction)),
            "forward_dynamics": M + tuple(t - e - f for t, e, f in zip(model.tau, h, friction)),
            "tool_pose": _flat(model.tool_pose),
            "jacobian": _flat(model.jacobian),
            "frame_origins": _flat(model.frame_origins),
            "kinetic_energy": group([model.kinetic_energy]),
            "potential_energy": group([model.potential_energy]),
        }
    reg = model.regressor
    qr_d = (Argument("qr_d", (n, 1), "reference joint velocities"), reg.qr_d)
    qr_dd = (Argument("qr_dd", (n, 1), "reference joint accelerations"), reg.qr_dd)
    n_pi = len(reg.parameters)
    if model.M is not None:
        closed["regressor"], closed["regressor_sl"] = _closed_regressors(model)
    recursive_fd = tuple(rec.M) + tuple(t - h for t, h in zip(model.tau, rec.h))
    # (name, doc, inputs, output, recursive exprs, solve)
    table = [
        ("mass_matrix", "joint-space inertia matrix M(q), motor inertia included", (q, p),
         Argument("M", (n, n), "mass matrix, row-major"), rec.M, False),
        ("coriolis_matrix", "Coriolis and centrifugal matrix C(q, qd), Christoffel form", (q, qd, p),
         Argument("C", (n, n), "Coriolis matrix, row-major"), rec.C, False),
        ("gravity", "gravity torque G(q) = dV/dq", (q, p),
         Argument("g", (n, 1), "gravity torques"), rec.G, False),
        ("friction", "joint friction F(qd): viscous B G^2 qd plus Coulomb |G| Tc", (qd, p),
         Argument("f", (n, 1), "friction torques"), friction, False),
        ("nonlinear_effects", "h(q, qd) = C(q, qd) qd + G(q) + F(qd)", (q, qd, p),
         Argument("h", (n, 1), "torques other than the inertial ones"), rec.h, False),
        ("inverse_dynamics", "tau = M(q) qdd + C(q, qd) qd + G(q) + F(qd)", (q, qd, qdd, p),
         Argument("tau", (n, 1), "joint torques"), rec.tau, False),
        ("forward_dynamics", "qdd solving M(q) qdd = tau - h(q, qd) by LDL^T", (q, qd, tau, p),
         Argument("qdd", (n, 1), "joint accelerations"), recursive_fd, True),
        ("tool_pose", "4x4 homogeneous pose of the tool frame in the base frame", (q, p),
         Argument("T", (4, 4), "tool pose, row-major"), rec.tool_pose, False),
        ("jacobian", "6 x n geometric Jacobian of the tool point, base frame, linear rows first", (q, p),
         Argument("J", (6, n), "Jacobian, row-major"), rec.jacobian, False),
        ("frame_origins", "origins of the base frame, frames 1..n and the tool point, in the base frame", (q, p),
         Argument("O", (n + 2, 3), "one point per row (x, y, z)"), rec.frame_origins, False),
        ("kinetic_energy", "kinetic energy qd^T M(q) qd / 2", (q, qd, p),
         Argument("Ek", (1, 1), "kinetic energy (J)"), (rec.kinetic_energy,), False),
        ("potential_energy", "gravitational potential energy V(q)", (q, p),
         Argument("Ep", (1, 1), "potential energy (J)"), (rec.potential_energy,), False),
        ("regressor", "regressor Y(q, qd, qdd) with tau = Y pi (pi: the manifest's dynamic_parameters)",
         (q, qd, qdd, p), Argument("Y", (n, n_pi), "regressor, row-major"), reg.Y, False),
        ("regressor_sl", "Slotine-Li regressor with Y_sl pi = M(q) qr_dd + C(q, qd) qr_d + G(q) + F(qd)",
         (q, qd, qr_d, qr_dd, p), Argument("Y_sl", (n, n_pi), "Slotine-Li regressor, row-major"), reg.Y_sl, False),
        ("dynamic_parameters", "the dynamic parameters pi of p (the payload in the last link)", (p,),
         Argument("pi", (n_pi, 1), "dynamic parameters (see the manifest)"),
         tuple(d.value if d.symbol not in armature_or_inertial else d.symbol for d in reg.parameters), False),
    ]
    specs = []
    for name, doc, inputs, output, recursive_exprs, solve in table:
        forms = [FunctionSpec(name, doc, inputs, output, tuple(sympy.sympify(e) for e in recursive_exprs), solve,
                              "recursive", tape)]
        if name in closed:
            forms.append(FunctionSpec(name, doc, inputs, output, tuple(sympy.sympify(e) for e in closed[name]),
                                      solve, "closed"))
        specs.append(tuple(forms))
    return tuple(specs)


def regressor_base_forms(regressor_forms, columns) -> tuple[FunctionSpec, ...]:
    """``regressor_base``: the ``columns`` (the base parameters' kept columns) of each form of ``regressor``."""
    out = []
    for spec in regressor_forms:
        rows, cols = spec.output.shape
        exprs = tuple(spec.exprs[i * cols + j] for i in range(rows) for j in columns)
        output = Argument("Y_b", (rows, len(columns)), "base regressor, row-major")
        out.append(FunctionSpec("regressor_base", "base regressor Y_b(q, qd, qdd) with tau = Y_b pi_b (pi_b: the "
                                "manifest's base_parameters)", spec.inputs, output, exprs, False, spec.form, spec.tape))
    return tuple(out)


def _closed_regressors(model: Dynamics):
    """``Y`` and ``Y_sl`` from the closed form: each column the coefficient of its parameter, grouped by monomials."""
    n = model.n
    reg = model.regressor
    qr_d, qr_dd = reg.qr_d, reg.qr_dd
    symbols = [s for bp in model.params.barycentric for s in bp.symbols()]
    variables = (*model.q, *model.qd, *model.qdd, *qr_d, *qr_dd)
    group = lambda exprs: tuple(by_monomials(e, variables) for e in exprs)
    tau = [sympy.Add(*[model.M[i, j] * model.qdd[j] + model.C[i, j] * model.qd[j] for j in range(n)]) + model.G[i]
           for i in range(n)]
    sl = [sympy.Add(*[model.M[i, j] * qr_dd[j] + model.C[i, j] * qr_d[j] for j in range(n)]) + model.G[i]
          for i in range(n)]
    out = []
    for rows in (tau, sl):
        entries = []
        for i, row in enumerate(rows):
            row = sympy.expand(row)
            for j in range(n):
                entries += [row.coeff(s) for s in symbols[11 * j:11 * (j + 1)]]
                entries += reg.Y[i * 14 * n + 14 * j + 11:i * 14 * n + 14 * j + 14]  # the friction columns
        out.append(group(entries))
    return out


def compound_angles(exprs):
    """Sines and cosines of compound angles (``q2 + q3``, ``2 q1``) as symbols defined once.

    Returns ``(definitions, exprs)``: each ``sin``/``cos`` of a sum or
    multiple of joint angles in ``exprs`` is replaced by a symbol, and
    ``definitions`` (in dependency order) computes it from those of smaller
    angles by the addition formulas, so that the code calls ``sin``/``cos``
    once per joint and builds each compound angle's once from products.
    """
    names = sympy.numbered_symbols("a", real=True)
    table, definitions = {}, []

    def angle(kind, arg):
        key = (kind, arg)
        if key in table:
            return table[key]
        if arg.is_Symbol or arg.is_Atom:
            return kind(arg)
        if arg.could_extract_minus_sign():  # sin(-x) = -sin(x), cos(-x) = cos(x)
            value = angle(kind, -arg)
            return -value if kind is sympy.sin else value
        if arg.is_Add:
            first, *others = sympy.Add.make_args(arg)
            a, b = first, sympy.Add(*others)
        else:
            k, base = arg.as_coeff_Mul()
            if not (k.is_Integer and abs(k) >= 2):
                return kind(arg)
            a, b = base, (k - 1) * base
        sa, ca, sb, cb = angle(sympy.sin, a), angle(sympy.cos, a), angle(sympy.sin, b), angle(sympy.cos, b)
        for which, value in ((sympy.sin, sa * cb + ca * sb), (sympy.cos, ca * cb - sa * sb)):
            sym = next(names)
            definitions.append((sym, value))
            table[(which, arg)] = sym
        return table[key]

    def replace(expr):
        return expr.replace(
            lambda e: isinstance(e, (sympy.sin, sympy.cos)) and not e.args[0].is_Symbol,
            lambda e: angle(type(e), e.args[0]),
        )

    out = [replace(e) for e in exprs]
    return definitions, out


def _numbers(expr):
    """``expr`` with every constant that is not a rational (``pi``, ``cos(pi/7)``, ``sqrt(2)``) as a double.

    The emitters print rationals and floats; a DH angle such as ``pi/7``
    leaves sines and cosines without a closed form in radicals.
    """
    return expr.replace(lambda e: e.is_number and not e.is_Rational and not e.is_Float,
                        lambda e: sympy.Float(float(e), 17))


def _dependency_order(definitions: dict, rank: dict, exprs) -> list:
    """The defined symbols ``exprs`` need, each after those it uses (ties broken by ``rank``)."""
    done, order = set(), []
    for root in sorted(dependencies(definitions, exprs), key=rank.__getitem__):
        if root in done:
            continue
        stack = [(root, False)]
        while stack:
            sym, expanded = stack.pop()
            if sym in done:
                continue
            if expanded:
                done.add(sym)
                order.append(sym)
                continue
            stack.append((sym, True))
            deps = [s for s in definitions[sym].free_symbols if s in definitions and s not in done]
            stack.extend((s, False) for s in sorted(deps, key=rank.__getitem__, reverse=True))
    return order


def lower(model: Dynamics, spec: FunctionSpec) -> Lowered:
    """Straight-line code of ``spec``: the barycentric parameters and tape assignments it needs, and one CSE.

    The barycentric parameters (from ``p``), the tape's assignments the
    outputs need and the compound angles go through one canonical CSE with
    the outputs; the CSE temporaries and the assignments are merged in
    dependency order and numbered ``x0, x1, ...`` in that order (the
    barycentric parameters keep their names and come first).
    """
    bary = model.params.barycentric_values(model.robot.tool.xyz)
    tape = dict(spec.tape)
    definitions = {**dict(bary), **tape}
    needed = dependencies(definitions, spec.exprs)
    kept = [s for s, _ in bary if s in needed] + [s for s, _ in spec.tape if s in needed]
    angles, exprs = compound_angles([_numbers(definitions[s]) for s in kept] + [_numbers(e) for e in spec.exprs])
    pre = angles + list(zip(kept, exprs[: len(kept)]))
    exprs = exprs[len(kept):]
    temporaries = sympy.numbered_symbols("_cse", real=True)
    replacements, reduced = sympy.cse([e for _, e in pre] + list(exprs), symbols=temporaries, order="canonical")
    definitions = dict(replacements)
    definitions.update({s: e for (s, _), e in zip(pre, reduced[: len(pre)])})
    results = reduced[len(pre):]
    parameters = {s for s, _ in bary}
    # the parameters first, then the rest in the order of the assignments, the temporaries after them
    rank = {s: (0 if s in parameters else 1, k) for k, (s, _) in enumerate(pre)}
    rank.update({s: (1, len(pre) + k) for k, (s, _) in enumerate(replacements)})
    order = _dependency_order(definitions, rank, results)
    names = sympy.numbered_symbols("x", real=True)
    rename = {s: (s if s in parameters else next(names)) for s in order}
    assignments = tuple((rename[s], definitions[s].xreplace(rename)) for s in order)
    results = tuple(e.xreplace(rename) for e in results)
    return Lowered(spec, (), assignments, results)


def choose(model: Dynamics, forms, size) -> Lowered:
    """The lowered form of a function with the smallest ``size`` (the first on a tie)."""
    best = None
    for spec in forms:
        low = lower(model, spec)
        key = size(low)
        if best is None or key < best[0]:
            best = (key, low)
    return best[1]
