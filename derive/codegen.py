"""The functions every emitter writes, as straight-line code after one CSE each.

`function_specs` lists what a robot's generated code offers (names, inputs,
outputs, expressions); `lower` runs one ``sympy.cse`` over all outputs of a
function, in a fixed order, and returns the assignments the emitters print.
Emitters never see the symbolic model itself, only these `Lowered` functions,
so the C, CasADi and LaTeX outputs all describe the same code.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy

from .lagrange import Dynamics
from .newton_euler import newton_euler

__all__ = ["Argument", "FunctionSpec", "Lowered", "function_specs", "lower", "count_ops"]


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
    Cholesky factorisation in the emitted code.
    """

    name: str
    doc: str
    inputs: tuple[tuple[Argument, tuple[sympy.Symbol, ...]], ...]
    output: Argument
    exprs: tuple[sympy.Expr, ...]
    solve: bool = False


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


def function_specs(model: Dynamics) -> tuple[FunctionSpec, ...]:
    """The generated functions of a robot, in the order they are emitted."""
    n = model.n
    np_ = len(model.params.parameters)
    q = (Argument("q", (n, 1), "joint positions (rad or m)"), model.q)
    qd = (Argument("qd", (n, 1), "joint velocities"), model.qd)
    qdd = (Argument("qdd", (n, 1), "joint accelerations"), model.qdd)
    tau = (Argument("tau", (n, 1), "joint torques (N m or N)"), model.tau)
    p = (Argument("p", (np_, 1), "parameter vector (see the manifest)"), model.params.symbols)
    # inverse dynamics and h by the recursive Newton-Euler pass: the same model as the
    # Lagrangian M qdd + C qd + G + F (tests check it), in far smaller code
    h = newton_euler(model, [sympy.Integer(0)] * n)
    tau_expr = newton_euler(model, model.qdd)
    return (
        FunctionSpec("mass_matrix", "joint-space inertia matrix M(q), motor inertia included",
                     (q, p), Argument("M", (n, n), "mass matrix, row-major"), _flat(model.M)),
        FunctionSpec("coriolis_matrix", "Coriolis and centrifugal matrix C(q, qd), Christoffel form",
                     (q, qd, p), Argument("C", (n, n), "Coriolis matrix, row-major"), _flat(model.C)),
        FunctionSpec("gravity", "gravity torque G(q) = dV/dq",
                     (q, p), Argument("g", (n, 1), "gravity torques"), _flat(model.G)),
        FunctionSpec("friction", "joint friction F(qd): viscous B G^2 qd plus Coulomb |G| Tc",
                     (qd, p), Argument("f", (n, 1), "friction torques"), _flat(model.friction)),
        FunctionSpec("nonlinear_effects", "h(q, qd) = C(q, qd) qd + G(q) + F(qd), by recursive Newton-Euler",
                     (q, qd, p), Argument("h", (n, 1), "torques other than the inertial ones"), _flat(h)),
        FunctionSpec("inverse_dynamics", "tau = M(q) qdd + C(q, qd) qd + G(q) + F(qd), by recursive Newton-Euler",
                     (q, qd, qdd, p), Argument("tau", (n, 1), "joint torques"), _flat(tau_expr)),
        FunctionSpec("forward_dynamics", "qdd solving M(q) qdd = tau - h(q, qd) by Cholesky",
                     (q, qd, tau, p), Argument("qdd", (n, 1), "joint accelerations"),
                     _flat(model.M) + _flat(sympy.Matrix(model.tau) - h), solve=True),
        FunctionSpec("tool_pose", "4x4 homogeneous pose of the tool frame in the base frame",
                     (q, p), Argument("T", (4, 4), "tool pose, row-major"), _flat(model.tool_pose)),
        FunctionSpec("jacobian", "6 x n geometric Jacobian of the tool point, base frame, linear rows first",
                     (q, p), Argument("J", (6, n), "Jacobian, row-major"), _flat(model.jacobian)),
        FunctionSpec("frame_origins", "origins of the base frame, frames 1..n and the tool point, in the base frame",
                     (q, p), Argument("O", (n + 2, 3), "one point per row (x, y, z)"), _flat(model.frame_origins)),
        FunctionSpec("kinetic_energy", "kinetic energy qd^T M(q) qd / 2",
                     (q, qd, p), Argument("Ek", (1, 1), "kinetic energy (J)"), (model.kinetic_energy,)),
        FunctionSpec("potential_energy", "gravitational potential energy V(q)",
                     (q, p), Argument("Ep", (1, 1), "potential energy (J)"), (model.potential_energy,)),
    )


def single_angles(expr):
    """Rewrite sines and cosines of compound angles (``q2 + q3``, ``2 q1``) by the addition formulas.

    The emitted code then calls ``sin``/``cos`` once per joint and builds the
    rest from products, which is cheaper than a libm call per compound angle.
    """
    return expr.replace(
        lambda e: isinstance(e, (sympy.sin, sympy.cos)) and not e.args[0].is_Symbol,
        lambda e: sympy.expand_trig(e),
    )


def lower(model: Dynamics, spec: FunctionSpec) -> Lowered:
    """One canonical CSE over all outputs of ``spec``; the prologue holds only the parameters used."""
    temporaries = sympy.numbered_symbols("x", real=True)
    exprs = [single_angles(e) for e in spec.exprs]
    assignments, results = sympy.cse(exprs, symbols=temporaries, order="canonical")
    used = set()
    for expr in [e for _, e in assignments] + list(results):
        used |= expr.free_symbols
    prologue = tuple(
        (sym, value) for sym, value in model.params.barycentric_values(model.robot.tool.xyz) if sym in used
    )
    return Lowered(spec, prologue, tuple(assignments), tuple(results))
