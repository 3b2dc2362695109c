"""The recursive form (derive/recursive.py) against independent references.

* small arms: every recursive expression, inlined from its tape, equals the
  Lagrangian closed form symbolically (``reduce_trig`` of the difference is 0);
* large arms: the recursive mass matrix equals the Lagrangian sum over the
  link Jacobians, evaluated numerically at random states, and the generated
  Coriolis matrix equals Pinocchio's ``computeCoriolisMatrix``;
* the building blocks: `Tape.derivatives` against ``sympy.diff``, `Tape.let`'s
  sharing, and `codegen.compound_angles` against the addition formulas.

The kinetic energy's generated function is held to ``1/2 qd^T M qd`` in
tests/model/test_physical_laws.py for every bundled robot; here the recursive one is held to
the closed form (motor inertia included) for the small arms.
"""
from __future__ import annotations

import functools
import json
import random

import numpy as np
import pytest
import sympy

from derive.codegen import compound_angles
from derive.description import load_robot, parse_robot
from derive.kinematics import Chain
from derive.lagrange import derive_dynamics, reduce_trig
from derive.recursive import Tape
from references import GENERATED, MODIFIED_RPR, ROBOTS, evaluate, load_casadi, pinocchio_model, read_robot

SMALL = ["planar2r", "rrr", "scara", "mdh_rpr"]
BUNDLED = ["planar2r", "rrr", "scara", "puma560", "panda"]


@functools.lru_cache(maxsize=None)
def model(name):
    """The symbolic model of a bundled robot, or of ``MODIFIED_RPR`` for ``"mdh_rpr"``; the small arms' with their
    closed form (mdh_rpr's twist of pi/3 would leave it out by default)."""
    robot = parse_robot(MODIFIED_RPR, "mdh_rpr") if name == "mdh_rpr" else load_robot(ROBOTS / f"{name}.toml")
    return derive_dynamics(robot, lagrangian=True if name in SMALL else None)


def inline(tape: Tape, exprs):
    """``exprs`` with every tape symbol replaced by its definition, recursively: expressions over the inputs."""
    done = {}

    def expand(sym):
        if sym not in done:
            expr = tape.definitions[sym]
            done[sym] = expr.xreplace({s: expand(s) for s in expr.free_symbols if s in tape.definitions})
        return done[sym]

    out = []
    for expr in exprs:
        expr = sympy.sympify(expr)
        out.append(expr.xreplace({s: expand(s) for s in expr.free_symbols if s in tape.definitions}))
    return out


def vanishes(expr, q, seed=0) -> bool:
    """Whether ``expr`` is identically zero: ``reduce_trig`` gives 0, or, where sines and cosines of
    constant angles are left (tool and joint offsets such as ``cos(1/10)``, which ``reduce_trig`` treats as
    independent coefficients), its value at random rational points is 0 to 50 digits."""
    expr = reduce_trig(expr, q)
    if expr == 0:
        return True
    if not any(f.args[0].is_number for f in expr.atoms(sympy.sin, sympy.cos)):
        return False
    rng = random.Random(seed)
    for _ in range(3):
        point = {s: sympy.Rational(rng.randint(-300, 300), 97) for s in sorted(expr.free_symbols, key=str)}
        if abs(expr.xreplace(point).evalf(50)) > 1e-40:
            return False
    return True


def assert_equal_to_closed_form(d, recursive, closed, what):
    inlined = inline(d.recursive.tape, recursive)
    assert len(inlined) == len(closed)
    for k, (a, b) in enumerate(zip(inlined, closed)):
        assert vanishes(a - b, d.q, seed=k), f"{what}[{k}]: recursive and Lagrangian forms differ"


# -- 1. small arms: symbolic equality with the Lagrangian closed form ----------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", SMALL)
def test_recursive_dynamics_equal_the_lagrangian_closed_form(name):
    """M (CRBA), C (1/2 dc/dqd), G (Newton-Euler), h and tau equal the Lagrangian M, C, G symbolically.

    The Lagrangian form is built independently, from the link Jacobians and
    Christoffel symbols of M; both are in the same barycentric and friction
    symbols, so the comparison holds for every parameter value.
    """
    d = model(name)
    r = d.recursive
    assert_equal_to_closed_form(d, r.M, list(d.M), "M")
    assert_equal_to_closed_form(d, r.C, list(d.C), "C")
    assert_equal_to_closed_form(d, r.G, list(d.G), "G")
    assert_equal_to_closed_form(d, r.h, list(d.h()), "h")
    assert_equal_to_closed_form(d, r.tau, list(d.inverse_dynamics()), "tau")


@pytest.mark.slow
@pytest.mark.parametrize("name", SMALL)
def test_recursive_energies_and_kinematics_equal_the_closed_form(name):
    """Kinetic energy from link velocities equals 1/2 qd^T M qd of the Lagrangian M (motor inertia included);
    potential energy, tool pose, Jacobian and frame origins equal the products of the DH transforms."""
    d = model(name)
    r = d.recursive
    assert_equal_to_closed_form(d, [r.kinetic_energy], [d.kinetic_energy], "kinetic energy")
    assert_equal_to_closed_form(d, [r.potential_energy], [d.potential_energy], "potential energy")
    assert_equal_to_closed_form(d, r.tool_pose, list(d.tool_pose), "tool pose")
    assert_equal_to_closed_form(d, r.jacobian, list(d.jacobian), "jacobian")
    assert_equal_to_closed_form(d, r.frame_origins, list(d.frame_origins), "frame origins")


def test_small_arms_cover_prismatic_joints_offsets_and_motor_inertia():
    """The symbolic comparison above sees a prismatic joint, both conventions and a non-zero angle offset."""
    robots = [model(name).robot for name in SMALL]
    assert {r.convention for r in robots} == {"standard", "modified"}
    assert any(link.joint == "prismatic" for r in robots for link in r.links)
    assert any(link.theta != 0 and link.joint == "revolute" for r in robots for link in r.links)


# -- 2. large arms at random states ---------------------------------------------------------------------------

def parameter_values(d, payload=0.37):
    """The file's default ``p`` (with a payload) and the barycentric values it gives, as SymPy Floats."""
    p = {prm.symbol: sympy.Float(prm.default) for prm in d.params.parameters}
    p[d.params.payload] = sympy.Float(payload)
    return {sym: sympy.Float(float(expr.xreplace(p))) for sym, expr in d.params.barycentric_values(d.robot.tool.xyz)}


def lagrangian_mass_matrix(d, q, bary):
    """``sum_i m_i Jv^T Jv + Jw^T L Jw + Jw^T S(l) Jv + (.)^T`` plus the armature, at numeric ``q``.

    The joint angles are numbers before the transforms are multiplied, so
    every product is of floats.
    """
    chain = Chain(d.robot, [sympy.Float(x) for x in q])
    n = d.n
    M = np.zeros((n, n))
    for i, bp in enumerate(d.params.barycentric, start=1):
        Jv, Jw = (np.array(J.evalf(), dtype=float) for J in chain.local_jacobian(i))
        m = float(bary[bp.mass])
        lx, ly, lz = (float(bary[s]) for s in bp.first)
        L = np.array(bp.tensor().xreplace(bary).evalf(), dtype=float)
        S = np.array([[0, -lz, ly], [lz, 0, -lx], [-ly, lx, 0]])
        cross = Jw.T @ S @ Jv
        M += m * Jv.T @ Jv + Jw.T @ L @ Jw + cross + cross.T
    M += np.diag([float(bary[bp.armature]) for bp in d.params.barycentric])
    return M


@pytest.mark.parametrize("name", ["puma560", "panda"])
def test_crba_mass_matrix_equals_the_lagrangian_sum_at_random_states(name):
    """The recursive M (CRBA, evaluated from its tape) equals the Lagrangian sum over the link Jacobians."""
    d = model(name)
    bary = parameter_values(d)
    rng = np.random.default_rng(21)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, d.n)
        values = dict(bary)
        values.update({s: sympy.Float(x) for s, x in zip(d.q, q)})
        ours = np.array(d.recursive.tape.evaluate(d.recursive.M, values)).reshape(d.n, d.n)
        ref = lagrangian_mass_matrix(d, q, bary)
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12 * abs(ref).max())


@pytest.mark.parametrize("name", BUNDLED)
def test_coriolis_matrix_equals_pinocchio_christoffel_matrix(name):
    """The generated C(q, qd) equals Pinocchio's computeCoriolisMatrix entry by entry.

    Both are the Christoffel-consistent C (Echeandia and Wensing 2021), not
    merely a C with the same C qd; Pinocchio's model is built from the robot
    file without the project's code (tests/references/pinocchio_reference.py).
    """
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the independent reference")
    data = read_robot(name)
    pmodel, _ = pinocchio_model(data)
    pdata = pmodel.createData()
    manifest = json.loads((GENERATED / name / "manifest.json").read_text())
    p = np.array([x["default"] for x in manifest["parameters"]])
    C_f = load_casadi(name, "coriolis_matrix")
    rng = np.random.default_rng(22)
    n = pmodel.nq
    for _ in range(10):
        q, qd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n)
        ref = pin.computeCoriolisMatrix(pmodel, pdata, q, qd)
        ours = evaluate(C_f, q, qd, p)
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10 * max(1.0, abs(ref).max()))


# -- 3. Tape.derivatives against sympy.diff ---------------------------------------------------------------

def random_tape(seed, symbols, size=12):
    """A tape of ``size`` assignments, each a product, power, sum or sin/cos of earlier ones and the inputs."""
    rng = random.Random(seed)
    tape = Tape()
    pool = list(symbols)
    x, y, z = symbols
    for _ in range(size):
        a, b = rng.choice(pool), rng.choice(pool)
        k = sympy.Integer(rng.choice([2, 3, -1]))
        expr = rng.choice([
            a * b + rng.choice(symbols),
            a**k * b - 3 * a,
            sympy.sin(rng.choice(symbols)) * a + sympy.cos(rng.choice(symbols)) * b,
            a * b * rng.choice(symbols) + 2,
            sympy.sqrt(a**2 + 1) * b,
        ])
        pool.append(tape.let(expr))
    return tape, pool[len(symbols):]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_tape_derivatives_equal_sympy_diff_of_the_inlined_expression(seed):
    """Forward-mode differentiation of a random tape equals ``sympy.diff`` of the expressions it stands for."""
    symbols = sympy.symbols("x y z", real=True)
    tape, made = random_tape(seed, symbols)
    outputs = [made[-1], made[-2] * made[-3], sympy.sin(symbols[0]) * made[-4]]
    J = tape.derivatives(outputs, symbols)
    full = inline(tape, outputs)
    rng = np.random.default_rng(seed)
    point = {s: sympy.Float(v) for s, v in zip(symbols, rng.uniform(0.3, 1.2, 3))}
    for k, out in enumerate(full):
        for m, s in enumerate(symbols):
            ours, ref = inline(tape, [J[k][m]])[0], sympy.diff(out, s)
            a, b = float(ours.xreplace(point)), float(ref.xreplace(point))
            assert abs(a - b) <= 1e-12 * max(1.0, abs(b)), f"d out[{k}] / d {s}: {a} != {b}"
    assert any(inline(tape, [J[k][m]])[0] != 0 for k in range(len(outputs)) for m in range(3))


def test_tape_derivatives_keep_every_term_of_a_product_rule():
    """``t = x^2 y sin(x)``: two of its three factors depend on x, and d/dx keeps both terms (exact comparison)."""
    x, y = sympy.symbols("x y", real=True)
    tape = Tape()
    t = tape.let(x**2 * y * sympy.sin(x))
    u = tape.let(t * x + y**3)
    J = tape.derivatives([u], [x, y])
    full = inline(tape, [u])[0]
    for m, s in enumerate((x, y)):
        assert sympy.expand(inline(tape, [J[0][m]])[0] - sympy.diff(full, s)) == 0


# -- 4. Tape.let shares identical expressions and negatives ---------------------------------------------

def test_tape_let_stores_an_expression_once():
    x, y, z = sympy.symbols("x y z", real=True)
    tape = Tape()
    a = tape.let(x * y + sympy.sin(z))
    b = tape.let(sympy.sin(z) + y * x)
    assert a == b and len(tape.assignments) == 1
    assert tape.definitions[a] == x * y + sympy.sin(z)


@pytest.mark.parametrize("first_negative", [False, True])
def test_tape_let_shares_one_assignment_between_an_expression_and_its_negative(first_negative):
    x, y, z = sympy.symbols("x y z", real=True)
    expr = x * y - z + x
    tape = Tape()
    a, b = (tape.let(-expr), tape.let(expr)) if first_negative else (tape.let(expr), tape.let(-expr))
    assert len(tape.assignments) == 1
    assert sympy.expand(a + b) == 0
    assert sympy.expand(inline(tape, [a])[0] - (-expr if first_negative else expr)) == 0


def test_tape_let_leaves_atoms_and_scaled_symbols_alone():
    x = sympy.Symbol("x", real=True)
    tape = Tape()
    assert tape.let(x) == x and tape.let(sympy.Integer(2)) == 2 and tape.let(-4 * x) == -4 * x
    assert tape.assignments == []


# -- 5. compound angles ---------------------------------------------------------------------------------

def test_compound_angles_reproduce_sin_and_cos_of_sums_and_multiples():
    """The definitions give sin/cos of 2- and 3-term sums, differences, multiples and offsets,
    checked against NumPy's sin/cos of the angle at random values; no compound angle is left."""
    q1, q2, q3, q4 = qs = sympy.symbols("q1:5", real=True)
    exprs = [
        sympy.sin(q2 + q3), sympy.cos(q2 + q3), sympy.cos(q2 + q3 + q4) * q1, sympy.sin(q2 + q3 + q4),
        sympy.sin(2 * q1) + sympy.cos(2 * q1), sympy.cos(-q2 + q3), sympy.sin(-q2 + q3) * sympy.cos(q1),
        sympy.sin(3 * q4), sympy.cos(q1 + sympy.Rational(1, 10)), sympy.sin(2 * q1 - q2),
    ]
    definitions, out = compound_angles(exprs)
    assert definitions, "expected compound angles to be defined"
    names = {s for s, _ in definitions}

    def trig_args(e):
        return [f.args[0] for f in e.atoms(sympy.sin, sympy.cos)]

    for expr in [v for _, v in definitions] + list(out):
        for arg in trig_args(expr):
            assert arg.is_Symbol or not (arg.free_symbols & set(qs)), f"compound angle {arg} left in {expr}"
    rng = np.random.default_rng(31)
    for _ in range(5):
        values = dict(zip(qs, rng.uniform(-np.pi, np.pi, 4)))
        env = {s: sympy.Float(v) for s, v in values.items()}
        for sym, value in definitions:  # in dependency order: each uses only earlier ones
            assert value.free_symbols <= set(env) | set(qs), f"{sym} uses an undefined symbol"
            env[sym] = sympy.Float(float(value.xreplace(env)))
        assert names <= set(env)
        ref = sympy.lambdify(qs, exprs, "numpy")(*values.values())
        ours = [float(e.xreplace(env)) for e in out]
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12)


def test_compound_angles_of_a_sum_with_a_negative_multiple():
    """sin(q1 - 2 q3) (which TR10i can fold a product into) by the addition formulas, at a random point."""
    q1, q3 = sympy.symbols("q1 q3", real=True)
    definitions, out = compound_angles([sympy.sin(q1 - 2 * q3)])
    env = {q1: sympy.Float(0.7), q3: sympy.Float(-1.3)}
    for sym, value in definitions:
        env[sym] = value.xreplace(env)
    assert abs(float(out[0].xreplace(env)) - np.sin(0.7 + 2.6)) < 1e-12
