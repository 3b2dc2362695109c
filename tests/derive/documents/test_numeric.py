"""The numeric equations of motion (derive/documents/numeric.py) against independent references.

* small arms: every entry equals the Lagrangian closed form with the robot
  file's values substituted, symbolically: the difference, with sines and
  cosines as symbols, reduces to 0 modulo ``sin^2 + cos^2 - 1`` (SymPy's
  ``reduced``);
* every arm, the Puma 560 and the Panda too: at 20 seeded random states every
  entry equals Pinocchio's (built from the robot file without the project's
  code, tests/references/) to 1e-12 of the matrix's largest entry;
* the seed arm by hand: its mass matrix, gravity torques and tool point as a
  textbook writes them;
* the canonical form: no leftover of a cancellation, sines of degree <= 1,
  the same expressions whatever the hash seed.
"""
from __future__ import annotations

import functools
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import sympy

from derive.description import load_robot, parse_robot
from derive.lagrange import derive_dynamics
from derive.documents.numeric import RELATIVE_ZERO, _Evaluator, _Ring, numeric_model
from references import MODIFIED_RPR, ROBOTS, ROOT, friction, pinocchio_model, read_robot

SMALL = ["planar2r", "rrr", "scara", "mdh_rpr"]
ALL = SMALL + ["puma560", "panda"]


@functools.lru_cache(maxsize=None)
def derived(name):
    """``(model, numeric model)``; the small arms with their closed form (mdh_rpr's twist of pi/3 would leave it
    out by default)."""
    robot = parse_robot(MODIFIED_RPR, "mdh_rpr") if name == "mdh_rpr" else load_robot(ROBOTS / f"{name}.toml")
    model = derive_dynamics(robot, lagrangian=True if name in SMALL else None)
    return model, numeric_model(model)


def robot_data(name):
    import tomllib

    return tomllib.loads(MODIFIED_RPR) if name == "mdh_rpr" else read_robot(name)


def entries(nm):
    """``(name, matrix)`` of every matrix of a numeric model whose entries are trigonometric polynomials."""
    out = [("M", nm.M), ("Cqd", nm.Cqd), ("G", nm.G), ("tool_position", nm.tool_position), ("jacobian", nm.jacobian)]
    if nm.C is not None:
        out.append(("C", nm.C))
    out += [(f"A{i}", A) for i, A in enumerate(nm.transforms, start=1)]
    return out


# -- 1. small arms: symbolic equality with the closed form -----------------------------------------------------

def as_polynomial(expr, q):
    """``expr`` with ``sin q_i, cos q_i`` as symbols ``S_i, C_i``, reduced modulo ``S_i^2 + C_i^2 - 1``."""
    S = sympy.symbols(f"S1:{len(q) + 1}")
    C = sympy.symbols(f"C1:{len(q) + 1}")
    expr = sympy.expand(sympy.expand_trig(expr))
    expr = expr.xreplace({sympy.sin(qi): s for qi, s in zip(q, S)} | {sympy.cos(qi): c for qi, c in zip(q, C)})
    assert not expr.has(sympy.sin, sympy.cos) or all(f.args[0].is_number for f in expr.atoms(sympy.sin, sympy.cos))
    circle = [s**2 + c**2 - 1 for s, c in zip(S, C)]
    gens = [x for pair in zip(S, C) for x in pair]
    # lex with S_i > C_i: the circle polynomials are a Groebner basis (coprime leading terms S_i^2)
    _, remainder = sympy.reduced(expr, circle, *gens, order="lex") if expr.free_symbols & set(gens) else (0, expr)
    return sympy.expand(remainder)


def closed_form_values(model):
    """The runtime parameters and the barycentric symbols at the robot file's values, exact rationals."""
    runtime = {p.symbol: sympy.Rational(repr(p.default)) for p in model.params.parameters}
    bary = {s: e.xreplace(runtime) for s, e in model.params.barycentric_values(model.robot.tool.xyz)}
    return runtime | bary


def assert_same(closed, ours, q, what, exact):
    difference = as_polynomial(closed - ours, q)
    if exact:
        assert difference == 0, f"{what}: {difference}"
        return
    # doubles where the constant angles' sines are irrational: the difference is rounding, at most some 1e-15
    scale = max([abs(float(t.as_coeff_Mul()[0])) for t in sympy.Add.make_args(sympy.expand(ours))] + [1e-300])
    for term in sympy.Add.make_args(sympy.expand(difference.evalf(30))):
        coeff = term.as_independent(*difference.free_symbols)[0] if difference.free_symbols else term
        assert abs(float(coeff)) <= 1e-13 * scale, f"{what}: {difference}"


@pytest.mark.parametrize("name", SMALL)
def test_small_arms_equal_the_closed_form_with_the_defaults(name):
    model, nm = derived(name)
    values = closed_form_values(model)
    exact = name != "mdh_rpr"
    assert nm.exact == exact
    pairs = [("M", model.M, nm.M), ("C", model.C, nm.C), ("Cqd", model.C * sympy.Matrix(model.qd), nm.Cqd),
             ("G", model.G, nm.G), ("tool_position", model.tool_pose[:3, 3], nm.tool_position),
             ("jacobian", model.jacobian, nm.jacobian)]
    for what, closed, ours in pairs:
        assert closed.shape == ours.shape, what
        for k, (a, b) in enumerate(zip(closed, ours)):
            assert_same(a.xreplace(values), b, model.q, f"{name} {what}[{k}]", exact)


def test_small_arms_friction_equals_the_closed_form_in_every_branch():
    """Viscous and Coulomb terms, for qd > 0, qd < 0 and qd = 0 (mdh_rpr's joint 2 has both)."""
    for name in SMALL:
        model, nm = derived(name)
        values = closed_form_values(model)
        for qd in (1.7, -0.6, 0):
            point = {s: sympy.Rational(qd).limit_denominator(10) for s in model.qd}
            for a, b in zip(model.friction, nm.friction):
                assert a.xreplace(values).xreplace(point) == b.xreplace(point), name
    _, rpr = derived("mdh_rpr")
    assert rpr.friction[0] == 0 and rpr.friction[1].has(sympy.Piecewise)


# -- 2. every arm against Pinocchio at random states -----------------------------------------------------------

def evaluator(nm, matrix, extra=()):
    """``matrix`` as a function of states ``(q, qd, *extra)`` (arrays of shape (N, n)) -> shape (N, rows, cols).

    Returns the values and the sum of the absolute values of the terms (the scale of the rounding error).

    Term by term from the printed expression (lambdify's one Python
    expression for an entry of thousands of terms does not compile); a term
    with a ``Piecewise`` goes through lambdify.
    """
    symbols = (*nm.q, *nm.qd, *[s for group in extra for s in group])
    entries = []
    for entry in matrix:
        terms = []
        for t in sympy.Add.make_args(entry):
            if t.has(sympy.Piecewise):
                terms.append((None, sympy.lambdify(symbols, t, modules="numpy")))
            else:
                coeff, rest = t.as_coeff_Mul()
                terms.append((float(coeff), [] if rest == 1 else list(rest.as_powers_dict().items())))
        entries.append(terms)

    def f(*states):
        columns = np.hstack(states)
        N = columns.shape[0]
        values = {s: columns[:, k] for k, s in enumerate(symbols)}
        values |= {sympy.sin(qi): np.sin(values[qi]) for qi in nm.q} | {sympy.cos(qi): np.cos(values[qi])
                                                                        for qi in nm.q}
        out, size = np.zeros((len(entries), N)), np.zeros((len(entries), N))
        for e, terms in enumerate(entries):
            for coeff, rest in terms:
                if coeff is None:
                    value = rest(*columns.T)
                else:
                    value = np.full(N, coeff)
                    for base, k in rest:
                        value = value * values[base] ** int(k)
                out[e] += value
                size[e] += abs(value)
        shape = (N, matrix.rows, matrix.cols)
        return out.T.reshape(shape), size.T.reshape(shape)

    return f


def assert_close(ours, ref, what):
    """``ours = (values, sizes)`` equal ``ref`` to 1e-12 of the matrix's largest value or sum of term sizes."""
    values, sizes = ours if isinstance(ours, tuple) else (ours, abs(ours))
    scale = max(abs(ref).max(), sizes.max(), 1e-300)
    np.testing.assert_allclose(values.reshape(ref.shape), ref, rtol=0, atol=1e-12 * scale, err_msg=what)


@pytest.mark.parametrize("name", ALL)
def test_every_entry_equals_pinocchio_at_random_states(name):
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the independent reference")
    _, nm = derived(name)
    data = robot_data(name)
    pmodel, tool = pinocchio_model(data)
    pdata = pmodel.createData()
    n = pmodel.nq
    qdd = sympy.symbols(f"a1:{n + 1}", real=True)
    f = {k: evaluator(nm, m) for k, m in [("M", nm.M), ("Cqd", nm.Cqd), ("G", nm.G), ("F", nm.friction),
                                          ("x", nm.tool_position), ("J", nm.jacobian)]}
    if nm.C is not None:
        f["C"] = evaluator(nm, nm.C)
    f["tau"] = evaluator(nm, nm.inverse_dynamics(qdd), extra=[qdd])
    rng = np.random.default_rng(31)
    Q, QD, QDD = rng.uniform(-np.pi, np.pi, (20, n)), rng.uniform(-2, 2, (20, n)), rng.uniform(-3, 3, (20, n))
    ours = {k: g(Q, QD, QDD) if k == "tau" else g(Q, QD) for k, g in f.items()}
    ours = {k: [(v, m) for v, m in zip(*pair)] for k, pair in ours.items()}  # per state
    for s, (q, qd, qdd) in enumerate(zip(Q, QD, QDD)):
        M = pin.crba(pmodel, pdata, q)
        assert_close(ours["M"][s], np.triu(M) + np.triu(M, 1).T, "M")
        G = pin.computeGeneralizedGravity(pmodel, pdata, q)
        assert_close(ours["G"][s], G, "G")
        assert_close(ours["Cqd"][s], pin.nonLinearEffects(pmodel, pdata, q, qd) - G, "Cqd")
        if "C" in ours:
            assert_close(ours["C"][s], pin.computeCoriolisMatrix(pmodel, pdata, q, qd), "C")
        assert_close(ours["F"][s], friction(data, qd), "friction")
        ref_tau = pin.rnea(pmodel, pdata, q, qd, qdd) + friction(data, qd)
        assert_close(ours["tau"][s], ref_tau, "tau")
        pin.forwardKinematics(pmodel, pdata, q)
        joint = pdata.oMi[n]
        point = (joint * tool).translation
        assert_close(ours["x"][s], point, "tool position")
        pin.computeJointJacobians(pmodel, pdata, q)
        Jj = pin.getJointJacobian(pmodel, pdata, n, pin.LOCAL_WORLD_ALIGNED)  # linear rows first, at joint n
        r = point - joint.translation
        skew = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        J = np.vstack([Jj[:3] - skew @ Jj[3:], Jj[3:]])  # the velocity of the tool point: v + w x r
        assert_close(ours["J"][s], J, "jacobian")


@pytest.mark.parametrize("name", ALL)
def test_transforms_compose_to_the_tool_pose(name):
    """The product of the printed A_i and the tool offset is the tool point (Pinocchio, one random state)."""
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the independent reference")
    _, nm = derived(name)
    pmodel, tool = pinocchio_model(robot_data(name))
    pdata = pmodel.createData()
    q = np.random.default_rng(32).uniform(-np.pi, np.pi, nm.n)
    point = {s: sympy.Float(x, 30) for s, x in zip(nm.q, q)}
    T = sympy.eye(4)
    for A in nm.transforms:
        T = T * A.xreplace(point)
    pin.forwardKinematics(pmodel, pdata, q)
    frame_n = np.array(T.evalf(), dtype=float)  # the last link frame in the base frame
    ref = (pdata.oMi[nm.n] * tool).translation
    offset = [float(v) for v in robot_data(name).get("tool", {}).get("xyz", [0, 0, 0])]
    ours = frame_n[:3, :3] @ np.array(offset) + frame_n[:3, 3]
    assert_close(ours, ref, "A_1 ... A_n tool offset")


# -- 3. the seed arm by hand -----------------------------------------------------------------------------------

def test_seed_arm_matches_the_hand_derivation():
    """Saad & Hussain's arm (rrr.toml): a2 = 0.3, a3 = 0.2 plus a 0.05 tool, d1 = 0.21; links as cylinders.

    Joints 2 and 3 form a planar two-link arm about parallel axes, so
    ``M22 = I2zz + m2 lc2^2 + I3zz + m3 (a2^2 + lc3^2 + 2 a2 lc3 cos q3)``,
    ``M23 = I3zz + m3 (lc3^2 + a2 lc3 cos q3)``, ``M33 = I3zz + m3 lc3^2`` with
    ``lc2 = 0.15, lc3 = 0.1`` (the centres of mass at the links' middles);
    ``G1 = 0`` (joint 1 is vertical), ``G2 = g (m2 lc2 + m3 a2) cos q2 + g m3
    lc3 cos(q2 + q3)``, and the tool point is
    ``x = cos q1 (0.3 cos q2 + 0.25 cos(q2 + q3))``, ``z = 0.21 + 0.3 sin q2 +
    0.25 sin(q2 + q3)``.
    """
    model, nm = derived("rrr")
    q1, q2, q3 = model.q
    R = sympy.Rational
    m2, m3, I2zz, I3zz, a2, lc2, lc3, g = R("1.2"), R("0.8"), R("0.0091875"), R("0.00274667"), R("0.3"), \
        R("0.15"), R("0.1"), R("9.81")
    hand = {
        (1, 1): I2zz + m2 * lc2**2 + I3zz + m3 * (a2**2 + lc3**2 + 2 * a2 * lc3 * sympy.cos(q3)),
        (1, 2): I3zz + m3 * (lc3**2 + a2 * lc3 * sympy.cos(q3)),
        (2, 2): I3zz + m3 * lc3**2,
    }
    for (i, j), expr in hand.items():
        assert sympy.expand(nm.M[i, j] - expr) == 0 and nm.M[j, i] == nm.M[i, j], (i, j)
    # M33 is a constant, M22 and M23 a constant plus a multiple of cos q3
    assert nm.M[2, 2].is_Rational
    for i, j in ((1, 1), (1, 2)):
        const, rest = nm.M[i, j].as_independent(q3)
        assert const.is_Rational and (rest / sympy.cos(q3)).is_Rational
    assert nm.G[0] == 0 and nm.G[0] is sympy.S.Zero
    G2 = g * (m2 * lc2 + m3 * a2) * sympy.cos(q2) + g * m3 * lc3 * sympy.cos(q2 + q3)
    assert sympy.expand(sympy.expand_trig(G2 - nm.G[1])) == 0
    x = sympy.cos(q1) * (R("0.3") * sympy.cos(q2) + R("0.25") * sympy.cos(q2 + q3))
    z = R("0.21") + R("0.3") * sympy.sin(q2) + R("0.25") * sympy.sin(q2 + q3)
    assert sympy.expand(sympy.expand_trig(x - nm.tool_position[0])) == 0
    assert sympy.expand(sympy.expand_trig(z - nm.tool_position[2])) == 0
    assert nm.friction == sympy.zeros(3, 1)


# -- 4. the canonical form -------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ALL)
def test_no_leftover_terms_and_sines_of_degree_one(name):
    """Every coefficient is above 1e-13 of its entry's largest; no sin^2; numbers and q, qd only."""
    model, nm = derived(name)
    allowed = set(model.q) | set(model.qd)
    for what, matrix in entries(nm):
        for k, entry in enumerate(matrix):
            assert entry.free_symbols <= allowed, (what, k)
            if entry == 0:
                continue
            terms = sympy.Add.make_args(entry)
            coeffs = [abs(float(t.as_coeff_Mul()[0])) for t in terms]
            assert min(coeffs) > 1e-13 * max(coeffs), (what, k)
            for t in terms:
                for base, e in t.as_powers_dict().items():
                    assert not (isinstance(base, sympy.sin) and e > 1), (what, k, t)
                    assert not base.is_Add, (what, k, t)  # expanded
    assert nm.exact == (name != "mdh_rpr")


def test_a_double_leftover_is_dropped_relative_to_its_entry():
    """Where a constant angle's sine is irrational, what rounding leaves of a cancellation goes, and only that.

    ``(cos(q1 + a) cos a + sin(q1 + a) sin a) sin q1 = cos q1 sin q1`` exactly; with ``cos a, sin a`` as
    doubles (a = 1.6) the coefficient of ``sin q1 cos q1`` after subtracting it is 2.2e-16, not 0.
    """
    q1, qd1 = sympy.symbols("q1 qd1", real=True)
    ring = _Ring([True])
    ev = _Evaluator(ring, {}, {}, {q1: 0}, (q1,), (qd1,))
    a = sympy.Rational(16, 10)
    assert math.cos(1.6) ** 2 + math.sin(1.6) ** 2 - 1 != 0
    identity = (sympy.cos(q1 + a) * sympy.cos(a) + sympy.sin(q1 + a) * sympy.sin(a)) * sympy.sin(q1)
    poly = ev.poly(identity - sympy.sin(q1) * sympy.cos(q1) + sympy.Rational(1, 7) + 1e-9 * sympy.cos(q1))
    assert len(poly) == 3  # the leftover is there before the output is cleaned ...
    assert ev.expr(poly) == sympy.Rational(1, 7) + sympy.Float(1e-9) * sympy.cos(q1)  # ... and gone after
    assert 1e-9 > 7 * RELATIVE_ZERO  # a small but genuine term stays


def test_entries_do_not_depend_on_the_hash_seed():
    """The same expressions (srepr) under two hash seeds, for an arm with a prismatic joint and doubles."""
    code = ("import hashlib, sys; sys.path.insert(0, 'tests');"
            "from references import MODIFIED_RPR; from derive.description import parse_robot;"
            "from derive.lagrange import derive_dynamics; from derive.documents.numeric import numeric_model; import sympy;"
            "nm = numeric_model(derive_dynamics(parse_robot(MODIFIED_RPR, 'x')));"
            "print(hashlib.sha256(sympy.srepr([nm.M, nm.Cqd, nm.G, nm.friction, nm.tool_position, nm.jacobian,"
            " *nm.transforms]).encode()).hexdigest())")
    digests = set()
    for seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                             check=True)
        digests.add(out.stdout.strip())
    assert len(digests) == 1


def test_progress_counts_up_to_its_total():
    model, _ = derived("planar2r")
    calls = []
    numeric_model(model, progress=lambda step, total: calls.append((step, total)))
    totals = {total for _, total in calls}
    assert len(totals) == 1 and [step for step, _ in calls] == list(range(1, totals.pop() + 1))


# -- 5. error paths --------------------------------------------------------------------------------------------

def test_an_expression_outside_the_ring_is_named():
    q1, q2, qd1 = sympy.symbols("q1 q2 qd1", real=True)
    ring = _Ring([True, False])
    ev = _Evaluator(ring, {}, {q2: ring.variable(ring.cos_unit[1])}, {q1: 0, q2: 1}, (q1, q2), (qd1, qd1))
    with pytest.raises(ValueError, match=r"cannot expand exp\(q1\)"):
        ev.poly(sympy.exp(q1))
    with pytest.raises(ValueError, match=r"cannot expand sin\(2\*q1\).*revolute joint's angle plus a constant"):
        ev.poly(sympy.sin(2 * q1))
    with pytest.raises(ValueError, match=r"cannot expand cos\(q2\).*revolute"):
        ev.poly(sympy.cos(q2))
    with pytest.raises(ValueError, match="no value for the symbol qd1"):
        ev.poly(qd1 * q2)


# -- 6. the budget ---------------------------------------------------------------------------------------------

def test_a_spent_budget_leaves_the_longest_entries_out_and_the_document_says_so(monkeypatch, tmp_path):
    """With a tiny budget the kinematics are still computed, C is not, and the document names what it left out."""
    import derive.documents.numeric as numeric
    from derive.emit_latex import emit_latex

    model, _ = derived("rrr")
    full = numeric_model(model)
    monkeypatch.setattr(numeric, "MAX_WORK", 1000)
    cut = numeric_model(model)
    assert cut.tool_position == full.tool_position and cut.transforms == full.transforms
    assert all(e == numeric.TOO_LONG for e in cut.C) and any(e != numeric.TOO_LONG for e in cut.M)
    for matrix in ("M", "C", "Cqd", "G", "jacobian"):  # what is there is right
        for a, b in zip(getattr(cut, matrix), getattr(full, matrix)):
            assert a == numeric.TOO_LONG or a == b, matrix
    emit_latex(model, cut, tmp_path, ["banner"])
    md = (tmp_path / "equations_numeric.md").read_text(encoding="utf-8")
    assert "too many to compute" in md and r"The entry $C_{11}$ has more than 20000 terms" in md
    assert "too_long" not in md and "x &= " in md
