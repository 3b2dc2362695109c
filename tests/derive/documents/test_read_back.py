"""The committed equations documents, read back: every printed entry is the model's.

For each bundled robot both documents (``equations.md`` / ``.tex`` in
symbols, ``equations_numeric.md`` / ``.tex`` with the robot file's numbers)
are split into their displayed equations and read back with the independent
reader of tests/references/latex_math.py, then compared with

* the symbolic model (the Lagrangian closed form of `derive_dynamics`, the
  DH transforms of `derive.kinematics`): symbolically, for the arms that have
  the closed form;
* the generated functions (`rrr_sym.load`), at seeded random states, for the
  entries of the arms without it — they are held to Pinocchio elsewhere;
* the symbolic document with the robot file's defaults substituted, for the
  numeric one;
* the regressor's entries (closed-form arms of up to 3 joints) against the
  generated regressor at seeded random states, and the regrouped base
  parameters against the rows of the runtime's ``K``
  (`rrr_sym.Model.base_parameters`).

The numeric document rounds every number to 5 significant digits, so a printed
entry may differ from the exact one by a few units in the fifth digit of its
largest coefficients: the tolerances below are that rounding, no more.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
import sympy

import rrr_sym
from derive.description import load_robot
from derive.kinematics import link_transform
from derive.lagrange import derive_dynamics
from references.latex_math import close, equations, names_for, parse, trig_equal
from references import ROBOTS

GENERATED = ROBOTS.parents[1] / "generated"
BUNDLED = ("planar2r", "rrr", "scara", "puma560", "panda")

#: the numeric document's rounding (5 significant digits), on the entry's scale
ROUNDING = 5e-4

# rows that state the notation rather than an entry of the model
GENERIC = {r"\tau", r"\bar{m}_{i}", "h_{i}", "L_{i}", r"I_{a,i}", "C_{kj}", "c_{ijk}"}


def _generic(lhs: str) -> bool:
    # the rows tau_i = M_i1 qdd_1 + ... name the entries, which are printed after them
    return lhs in GENERIC or re.fullmatch(r"\\tau_\{\d+\}", lhs) is not None


def _index(n, *idx):
    return ("," if n > 9 else "").join(str(i) for i in idx)


class Robot:
    """One bundled robot: its symbolic model, its runtime model, the defaults as exact numbers."""

    def __init__(self, name):
        self.name = name
        self.model = derive_dynamics(load_robot(ROBOTS / f"{name}.toml"))
        self.names = names_for(self.model)
        self.runtime = rrr_sym.load(name, backend="casadi")
        m = self.model
        values = {p.symbol: sympy.Rational(repr(float(p.default))) for p in m.params.parameters}
        bary = {s: v.xreplace(values) for s, v in m.params.barycentric_values(m.robot.tool.xyz)}
        self.defaults = {**values, **bary}

    def entries(self, numeric: bool) -> dict:
        """lhs -> (kind, reference): "exact" (a SymPy expression or matrix) or "runtime" (a function of a state)."""
        m, n = self.model, self.model.n
        out = {}
        if not numeric:
            for sym, value in m.params.barycentric_values(m.robot.tool.xyz):
                out[next(k for k, v in self.names.items() if v == sym)] = ("exact", value)
        for i, (link, qi) in enumerate(zip(m.robot.links, m.q), start=1):
            out[f"A_{{{i}}}"] = ("exact", link_transform(link, qi, m.robot.convention))
        rt = self.runtime
        closed = m.M is not None
        sub = (lambda e: e) if not numeric else (lambda e: sympy.sympify(e).xreplace(self.defaults))
        for r, axis in enumerate("xyz"):
            out[axis] = ("exact", m.tool_pose[r, 3]) if closed else ("runtime", lambda q, qd, r=r: rt.tool_pose(q)[r, 3])
        J = m.jacobian if closed else None
        for r in range(6):
            for c in range(n):
                if closed and J[r, c] == 0:
                    continue
                key = f"J_{{{_index(max(6, n), r + 1, c + 1)}}}"
                out[key] = ("exact", J[r, c]) if closed else ("runtime", lambda q, qd, r=r, c=c: rt.jacobian(q)[r, c])
        if closed or numeric:
            for j in range(n):
                for k in range(j, n):
                    key = f"M_{{{_index(n, j + 1, k + 1)}}}"
                    out[key] = ("exact", sub(m.M[j, k])) if closed else ("runtime", lambda q, qd, j=j, k=k: rt.mass_matrix(q)[j, k])
                if n <= 4:
                    for k in range(n):
                        key = f"C_{{{_index(n, j + 1, k + 1)}}}"
                        out[key] = ("exact", sub(m.C[j, k])) if closed else (
                            "runtime", lambda q, qd, j=j, k=k: rt.coriolis_matrix(q, qd)[j, k])
                else:
                    key = rf"\bigl(C\,\dot{{q}}\bigr)_{{{j + 1}}}"
                    out[key] = ("runtime", lambda q, qd, j=j: (rt.coriolis_matrix(q, qd) @ qd)[j])
                out[f"G_{{{j + 1}}}"] = ("exact", sub(m.G[j])) if closed else ("runtime", lambda q, qd, j=j: rt.gravity(q)[j])
        for i in range(n):
            out[f"F_{{{i + 1}}}"] = ("exact", sub(m.friction[i]))
        pi = [d.symbol for d in m.regressor.parameters]
        if closed and not numeric and n <= 3:
            # the regressor's inertial entries, against the generated regressor (held to Pinocchio elsewhere)
            for i in range(n):
                for k in range(len(pi)):
                    if k % 14 < 11:
                        out[f"Y_{{{i + 1},{k + 1}}}"] = ("regressor", (i, k))
        # the regrouped base parameters: the rows of the runtime's K
        base = rt.base_parameters
        latex = {v: k for k, v in self.names.items()}
        for r, name in enumerate(base.names):
            if name.endswith("R"):
                lhs = latex[pi[base.columns[r]]] + "^{R}"
                out[lhs] = ("linear", dict(zip(pi, base.K[r])))
        return out


@pytest.fixture(scope="module", params=BUNDLED)
def robot(request):
    return Robot(request.param)


def _document(name, stem, suffix="md"):
    return (GENERATED / name / f"{stem}.{suffix}").read_text(encoding="utf-8")


def _scale(expr) -> float:
    """The sum of the magnitudes of the numbers of ``expr`` expanded: what its rounding is relative to."""
    expr = sympy.expand(expr)
    return float(sum(abs(t.as_coeff_Mul()[0]) for t in sympy.Add.make_args(expr))) if expr != 0 else 0.0


def _states(model, count=8, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-2.5, 2.5, model.n), rng.uniform(-2, 2, model.n)


def _agrees(robot: Robot, lhs, printed, reference, numeric: bool) -> bool:
    kind, ref = reference
    m = robot.model
    q = m.q
    if kind == "regressor":  # an entry of Y, at random states with the robot file's gravity
        return not isinstance(printed, sympy.MatrixBase) and _regressor_entry_agrees(robot, printed, *ref)
    if kind == "linear":  # a combination of the dynamic parameters with numeric coefficients
        if isinstance(printed, sympy.MatrixBase):
            return False
        expr = sympy.expand(printed)
        if expr.free_symbols - set(ref):
            return False
        tol = ROUNDING if numeric else 1e-11
        return all(abs(float(expr.coeff(s)) - c) <= tol * max(1.0, abs(c)) for s, c in ref.items())
    if isinstance(printed, sympy.MatrixBase) or isinstance(ref, sympy.MatrixBase):
        return (isinstance(printed, sympy.MatrixBase) and isinstance(ref, sympy.MatrixBase)
                and printed.shape == ref.shape
                and all(trig_equal(a, b, q) for a, b in zip(printed, ref)))
    if kind == "exact" and not numeric:
        return trig_equal(printed, ref, q)
    if kind == "exact" and not printed.has(sympy.Piecewise) and not ref.has(sympy.Piecewise):
        scale = _scale(printed)
        return close(printed, ref, q, rel=ROUNDING, abs_tol=ROUNDING * scale + 1e-12)
    # at random states: the runtime's value, or a Piecewise reference (friction) evaluated
    symbols = (*m.q, *m.qd)
    f = sympy.lambdify(symbols, printed, modules="math")
    bound = sympy.lambdify(symbols, sum((abs(t) for t in sympy.Add.make_args(sympy.expand(printed))), sympy.Integer(0)),
                           modules="math")
    g = sympy.lambdify(symbols, ref, modules="math") if kind == "exact" else None
    for qv, qdv in _states(m):
        value = f(*qv, *qdv)
        want = g(*qv, *qdv) if g is not None else ref(qv, qdv)
        if not math.isclose(value, want, rel_tol=0, abs_tol=ROUNDING * bound(*qv, *qdv) + 1e-9):
            return False
    return True


def _regressor_states(model, count=8, seed=4):
    rng = np.random.default_rng(seed)
    return rng.uniform(-2.5, 2.5, (count, model.n)), rng.uniform(-2, 2, (count, model.n)), \
        rng.uniform(-3, 3, (count, model.n))


def _regressor_entry_agrees(robot: Robot, printed, i: int, k: int) -> bool:
    m = robot.model
    gravity = {g: robot.defaults[g] for g in m.params.gravity}
    f = sympy.lambdify((*m.q, *m.qd, *m.qdd), sympy.sympify(printed).xreplace(gravity), modules="math")
    q, qd, qdd = _regressor_states(m)
    Y = robot.runtime.regressor(q, qd, qdd)
    return all(math.isclose(f(*a, *b, *c), Y[s, i, k], rel_tol=1e-9, abs_tol=1e-9)
               for s, (a, b, c) in enumerate(zip(q, qd, qdd)))


def _mismatches(robot: Robot, document: str, numeric: bool) -> list[str]:
    """What in ``document`` is not the model: unknown rows, wrong entries, entries missing or printed twice."""
    expected = robot.entries(numeric)
    problems, seen = [], []
    for lhs, rhs in equations(document):
        if _generic(lhs):
            continue
        if lhs not in expected:
            problems.append(f"an equation for '{lhs}', which is no entry of the model")
            continue
        if not _agrees(robot, lhs, parse(rhs, robot.names), expected[lhs], numeric):
            problems.append(f"{lhs} is not the model's entry")
        seen.append(lhs)
    twice = sorted({lhs for lhs in seen if seen.count(lhs) > 1})
    missing = [lhs for lhs in expected if lhs not in seen and not _left_out(robot, document, lhs, expected[lhs])]
    unknown = sorted(set(seen) - set(expected))
    if twice or missing or unknown:
        problems.append(f"entries missing or printed twice: {sorted(set(twice + missing + unknown))}")
    return problems


def _left_out(robot: Robot, document: str, lhs: str, reference) -> bool:
    """An entry that is rightly not printed: a Jacobian entry that is 0, or one the document says is too long."""
    if re.search(rf"The entry \${re.escape(lhs)}\$ has (more than )?\d+ (terms|operations)[^.]*, too many", document):
        return True
    kind, ref = reference
    if kind == "regressor":  # "the entries of Y that are not zero"
        i, k = ref
        Y = robot.runtime.regressor(*_regressor_states(robot.model))
        return bool(np.all(np.abs(Y[:, i, k]) <= 1e-12 * np.abs(Y).max()))  # zero up to the recursion's rounding
    if lhs.startswith("J_") and kind == "runtime":  # "the entries not listed are 0"
        return all(abs(ref(q, qd)) < 1e-12 for q, qd in _states(robot.model))
    return False


@pytest.mark.parametrize("suffix", ("md", "tex"))
def test_symbolic_document_reads_back_to_the_model(robot, suffix):
    assert _mismatches(robot, _document(robot.name, "equations", suffix), numeric=False) == []


@pytest.mark.parametrize("suffix", ("md", "tex"))
def test_numeric_document_reads_back_to_the_model(robot, suffix):
    assert _mismatches(robot, _document(robot.name, "equations_numeric", suffix), numeric=True) == []


def test_numeric_document_is_the_symbolic_one_with_the_defaults(robot):
    """Entry by entry: the symbolic document's entry, defaults substituted, is the numeric document's."""
    symbolic = dict(equations(_document(robot.name, "equations")))
    numeric = dict(equations(_document(robot.name, "equations_numeric")))
    # (the regrouped base parameters, numbers times dynamic parameters in both, are read back against K above)
    common = [lhs for lhs in symbolic if lhs in numeric and not _generic(lhs) and not lhs.endswith("^{R}")]
    assert {"x", "y", "z", "F_{1}"} <= set(common)
    if robot.model.M is not None:
        assert {"M_{11}", "G_{1}", "C_{11}"} <= set(common)
    for lhs in common:
        sym = parse(symbolic[lhs], robot.names)
        num = parse(numeric[lhs], robot.names)
        if isinstance(sym, sympy.MatrixBase):
            assert all(trig_equal(a, b, robot.model.q) for a, b in zip(sym, num)), lhs
            continue
        exact = sym.xreplace(robot.defaults)
        assert _agrees(robot, lhs, num, ("exact", exact), numeric=True), lhs


@pytest.mark.slow
def test_a_changed_document_is_caught():
    """The comparisons above can fail: a coefficient, a sign, a dropped term, a dropped row, a regrouping, Y."""
    rrr = Robot("rrr")
    for stem, numeric in (("equations", False), ("equations_numeric", True)):
        document = _document("rrr", stem)
        assert _mismatches(rrr, document, numeric) == []
        rows = dict(equations(document))
        m11 = rows["M_{11}"]
        number = re.search(r"\d+\.\d+", m11).group(0)
        changed = f"{float(number) * 1.01:.5g}"
        at = document.index(" + ", document.index("G_{2} &= "))
        g2 = document[document.index("G_{2} &= "):at + 3]
        for old, new, problem in [
            ("M_{11} &= ", "M_{11} &= 1.5 + ", "M_{11} is not"),
            (number, changed, "is not the model's entry"),
            (g2, g2[:-3] + " - ", "G_{2} is not"),
            ("M_{33} &=", "M_{31} &=", "'M_{31}', which is no entry"),
        ]:
            assert old in document, old
            problems = _mismatches(rrr, document.replace(old, new, 1), numeric)
            assert any(problem in p for p in problems), (stem, old, problems)
        changes = [("h_{2,x}^{R} &= h_{2,x} + 0.3 ", "h_{2,x}^{R} &= h_{2,x} + 0.31 ", "h_{2,x}^{R} is not")]
        if not numeric:
            changes.append((r"Y_{2,21} &= \ddot{q}_{2}", r"Y_{2,21} &= 2 \ddot{q}_{2}", "Y_{2,21} is not"))
        for old, new, problem in changes:
            assert old in document, old
            problems = _mismatches(rrr, document.replace(old, new, 1), numeric)
            assert any(problem in p for p in problems), (stem, old, problems)
        problems = _mismatches(rrr, document.replace("M_{33} &=", r"\tau &=", 1), numeric)
        assert problems == ["entries missing or printed twice: ['M_{33}']"], stem
