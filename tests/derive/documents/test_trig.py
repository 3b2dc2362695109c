"""derive.documents.trig and .angles: the shortest form of every printed coefficient, and the chain's absolute angles.

References: a hand derivation of the seed arm's mass matrix (in `hand_mass_matrix`), ``sympy.fu`` applied to
each coefficient, the canonical form of `derive.lagrange.reduce_trig` (zero exactly when an expression is),
numeric evaluation at seeded random angles, and joint axes computed here with NumPy from the DH rules.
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
from sympy import Rational, cos, sin

from derive.description import load_robot, parse_robot
from derive.documents.angles import absolute_angles
from derive.documents.trig import fourier, shortest
from derive.lagrange import derive_dynamics, reduce_trig
from references import MODIFIED_RPR, ROBOTS, ROOT, angle

CLOSED_FORM = ("planar2r", "rrr", "scara", "mdh_rpr")
q1, q2, q3, q4 = sympy.symbols("q1:5", real=True)


def robot_of(name):
    return parse_robot(MODIFIED_RPR, "mdh_rpr") if name == "mdh_rpr" else load_robot(ROBOTS / f"{name}.toml")


@functools.lru_cache(maxsize=None)
def model(name):
    """The closed-form model (mdh_rpr's twist of pi/3 would leave it out by default)."""
    return derive_dynamics(robot_of(name), lagrangian=True)


def grouped(expr, outer, inner=()):
    """``{monomial: coefficient}`` of ``expr`` as a polynomial in ``outer`` and ``inner``: the printed grouping."""
    expr = sympy.sympify(expr)
    if expr == 0:
        return {}
    poly = sympy.Poly(expr, *outer, *inner)
    gens = (*outer, *inner)
    return {sympy.Mul(*[g**e for g, e in zip(gens, monom)]): c for monom, c in poly.terms()}


@functools.lru_cache(maxsize=None)
def coefficients(name):
    """The distinct coefficients of the printed M (by parameter), C and C qd (by parameter and qd), G (by
    parameter and gravity component)."""
    m = model(name)
    n = m.n
    bary = [s for b in m.params.barycentric for s in b.symbols()]
    out = []
    for j in range(n):
        for k in range(j, n):
            out += grouped(m.M[j, k], bary).values()
    for j in range(n):
        for k in range(n):
            out += grouped(m.C[j, k], bary, m.qd).values()
        out += grouped(sympy.Add(*[m.C[j, k] * m.qd[k] for k in range(n)]), bary, m.qd).values()
        out += grouped(m.G[j], bary, m.params.gravity).values()
    return tuple(dict.fromkeys(out))


def equal(a, b, q) -> bool:
    """``a == b`` exactly: the canonical form of the difference vanishes."""
    return reduce_trig(sympy.expand(a - b), q) == 0


def close(a, b, q, points=3, seed=1) -> bool:
    """``a == b`` numerically at seeded random angles."""
    rng = np.random.default_rng(seed)
    fa, fb = (sympy.lambdify(q, e, "math") for e in (a, b))
    for _ in range(points):
        x = rng.uniform(-3, 3, len(q))
        va, vb = float(fa(*x)), float(fb(*x))
        if not math.isclose(va, vb, rel_tol=1e-9, abs_tol=1e-12):
            return False
    return True


ops = sympy.count_ops


# --------------------------------------------------------------------------
# every coefficient of every closed-form robot
# --------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name", CLOSED_FORM)
def test_every_coefficient_is_equal_and_never_longer_than_fu(name):
    m = model(name)
    angles = absolute_angles(m.robot, m.q)
    longer = []
    for c in coefficients(name):
        # fu=False: the forms of derive.documents.trig alone are never longer than fu
        s = shortest(c, m.q, angles, fu=False)
        assert equal(s, c, m.q), (c, s)
        if ops(s) > ops(sympy.fu(c)):
            longer.append((c, s, sympy.fu(c)))
    assert not longer


@pytest.mark.slow
@pytest.mark.parametrize("name", CLOSED_FORM)
def test_numeric_entries_never_longer_than_fu(name):
    """Whole M and G entries with the robot's default parameters, as exact rationals."""
    m = model(name)
    values = {p.symbol: Rational(str(p.default)) for p in m.params.parameters}
    bary = {s: e.xreplace(values) for s, e in m.params.barycentric_values(m.robot.tool.xyz)}
    numeric = {**bary, **values}
    angles = absolute_angles(m.robot, m.q)
    entries = [m.M[j, k] for j in range(m.n) for k in range(j, m.n)] + list(m.G)
    for entry in entries:
        e = sympy.expand(entry.xreplace(numeric))
        s = shortest(e, m.q, angles, fu=False)
        assert equal(s, e, m.q), (e, s)
        assert close(s, e, m.q), (e, s)
        assert ops(s) <= ops(sympy.fu(e)), (e, s, sympy.fu(e))


def test_fu_candidate_keeps_the_value():
    m = model("rrr")
    angles = absolute_angles(m.robot, m.q)
    for c in coefficients("rrr")[:12]:
        with_fu = shortest(c, m.q, angles)
        assert equal(with_fu, c, m.q)
        assert ops(with_fu) <= ops(shortest(c, m.q, angles, fu=False))


# --------------------------------------------------------------------------
# the seed arm against a hand derivation
# --------------------------------------------------------------------------
#: Saad & Hussain, Table 1: link 2 is 300 mm, link 3 200 mm (joint 2 to joint 3, joint 3 to the wrist).
A2, A3 = Rational(3, 10), Rational(1, 5)


def hand_mass_matrix(bary, q):
    """The seed arm's M by hand, as ``{(j, k): {barycentric symbol: coefficient}}`` (upper triangle, 0-based).

    Frames: joint 1 turns about the vertical; frame 1 has y1 vertical and z1 along the horizontal axis of
    joints 2 and 3, which are parallel; frames 2 and 3 have x along links 2 and 3.  In frame i, with
    ``s23 = sin(q2 + q3)`` and so on,

    * link 1: ``w = (0, qd1, 0)``, its origin on the axis: ``v = 0``;
    * link 2: ``w = (qd1 s2, qd1 c2, qd2)``, ``v = w x (a2, 0, 0) = (0, a2 qd2, -a2 c2 qd1)``;
    * link 3: ``w = (qd1 s23, qd1 c23, qd2 + qd3)``, ``v = (a2 s3 qd2, a2 c3 qd2 + a3 (qd2 + qd3), -r qd1)``
      with ``r = a2 c2 + a3 c23`` the distance of frame 3's origin from the axis of joint 1.

    A link's kinetic energy about its frame origin is ``m v.v / 2 + v.(w x h) + w.L w / 2`` (first moment
    ``h = m c``, ``L`` the inertia about the origin: the parallel-axis theorem), and
    ``M_jk = d^2 T / dqd_j dqd_k``; the armatures add to the diagonal.
    """
    _, q2, q3 = q
    s2, c2, s3, c3 = sin(q2), cos(q2), sin(q3), cos(q3)
    s23, c23 = sin(q2 + q3), cos(q2 + q3)
    r = A2 * c2 + A3 * c23
    b1, b2, b3 = bary
    m2, (hx2, hy2, hz2), (xx2, yy2, zz2, xy2, yz2, xz2) = b2.mass, b2.first, b2.inertia
    m3, (hx3, hy3, hz3), (xx3, yy3, zz3, xy3, yz3, xz3) = b3.mass, b3.first, b3.inertia
    return {
        (0, 0): {b1.armature: 1, b1.inertia[1]: 1,
                 m2: A2**2 * c2**2, hx2: 2 * A2 * c2**2, hy2: -2 * A2 * s2 * c2,
                 xx2: s2**2, yy2: c2**2, xy2: 2 * s2 * c2,
                 m3: r**2, hx3: 2 * r * c23, hy3: -2 * r * s23,
                 xx3: s23**2, yy3: c23**2, xy3: 2 * s23 * c23},
        (0, 1): {hz2: -A2 * s2, yz2: c2, xz2: s2, hz3: -(A2 * s2 + A3 * s23), yz3: c23, xz3: s23},
        (0, 2): {hz3: -A3 * s23, yz3: c23, xz3: s23},
        (1, 1): {b2.armature: 1, m2: A2**2, hx2: 2 * A2, zz2: 1,
                 m3: A2**2 + A3**2 + 2 * A2 * A3 * c3, hx3: 2 * (A3 + A2 * c3), hy3: -2 * A2 * s3, zz3: 1},
        (1, 2): {m3: A3**2 + A2 * A3 * c3, hx3: 2 * A3 + A2 * c3, hy3: -A2 * s3, zz3: 1},
        (2, 2): {b3.armature: 1, m3: A3**2, hx3: 2 * A3, zz3: 1},
    }


def test_seed_arm_mass_matrix_equals_the_hand_derivation_and_prints_no_longer():
    m = model("rrr")
    bary = [s for b in m.params.barycentric for s in b.symbols()]
    hand = hand_mass_matrix(m.params.barycentric, m.q)
    angles = absolute_angles(m.robot, m.q)
    totals = {"hand": 0, "shortest": 0, "fu": 0, "canonical": 0}
    for (j, k), by_hand in hand.items():
        entry = m.M[j, k]
        assert equal(entry, sympy.Add(*[c * s for s, c in by_hand.items()]), m.q), (j, k)
        printed = grouped(entry, bary)
        assert set(printed) == set(by_hand), (j, k)
        for sym, coeff in printed.items():
            s = shortest(coeff, m.q, angles)
            assert equal(s, by_hand[sym], m.q), (j, k, sym, s)
            totals["hand"] += ops(sympy.sympify(by_hand[sym]))
            totals["shortest"] += ops(s)
            totals["fu"] += ops(sympy.fu(coeff))
            totals["canonical"] += ops(coeff)
    assert totals["shortest"] <= totals["hand"], totals
    assert totals["shortest"] <= totals["fu"] <= totals["canonical"], totals


def test_seed_arm_entries_read_as_by_hand():
    """The issue's three coefficients of M11, and the square of the distance from the axis of joint 1."""
    m = model("rrr")
    angles = absolute_angles(m.robot, m.q)
    b2, b3 = m.params.barycentric[1:]
    printed = grouped(m.M[0, 0], [s for b in m.params.barycentric for s in b.symbols()])
    _, q2, q3 = m.q
    assert shortest(printed[b3.inertia[0]], m.q, angles) == sin(q2 + q3) ** 2
    assert shortest(printed[b2.inertia[0]], m.q, angles) == sin(q2) ** 2
    assert shortest(printed[b3.inertia[3]], m.q, angles) == sin(2 * q2 + 2 * q3)
    assert ops(shortest(printed[b3.mass], m.q, angles)) <= ops((A2 * cos(q2) + A3 * cos(q2 + q3)) ** 2)


# --------------------------------------------------------------------------
# shortest on small inputs
# --------------------------------------------------------------------------
SEED_Q = (q1, q2, q3)
SEED_ANGLES = (q1, q2, q2 + q3)


def test_a_textbook_square_stays():
    assert shortest(sin(q2 + q3) ** 2, SEED_Q, SEED_ANGLES) == sin(q2 + q3) ** 2
    assert shortest(sin(q2 + q3) ** 2, SEED_Q) == sin(q2 + q3) ** 2
    assert shortest(Rational(1, 2) - cos(2 * q2 + 2 * q3) / 2, SEED_Q, SEED_ANGLES) == sin(q2 + q3) ** 2


def test_one_minus_cosine_squared_is_sine_squared():
    assert shortest(1 - cos(q2) ** 2, SEED_Q, SEED_ANGLES) == sin(q2) ** 2


def test_the_issue_coefficients():
    lxy3 = -2 * sin(q2) * cos(q2) - 2 * sin(q3) * cos(q3) + 4 * sin(q2 + q3) * cos(q2) * cos(q3)
    assert shortest(lxy3, SEED_Q, SEED_ANGLES) == sin(2 * q2 + 2 * q3)
    lxx3 = cos(q2) ** 2 - 2 * cos(q2) * cos(q3) * cos(q2 + q3) + cos(q3) ** 2
    assert shortest(lxx3, SEED_Q, SEED_ANGLES) == sin(q2 + q3) ** 2


def test_float_coefficients():
    expr = 0.3 * cos(q2) ** 2 + 0.3 * sin(q2) ** 2 + 1.25 * sin(q2) * cos(q2)
    s = shortest(expr, SEED_Q, SEED_ANGLES)
    assert close(s, expr, SEED_Q)
    assert ops(s) <= ops(sympy.fu(expr))
    assert s.atoms(sympy.Float) and not s.has(cos(q2) ** 2)


def test_a_prismatic_variable_is_a_coefficient():
    q = (q1, q2, q3)
    angles = (q1 + Rational(1, 10), None, q3)  # mdh_rpr: joint 2 slides
    expr = q2 * (1 - cos(q3) ** 2) + q2**2 * sin(q1 + Rational(1, 10)) * cos(q3)
    s = shortest(expr, q, angles)
    assert equal(s, expr, q)
    assert ops(s) <= ops(q2 * sin(q3) ** 2 + q2**2 * sin(q1 + Rational(1, 10)) * cos(q3))
    with pytest.raises(ValueError, match="not an integer combination"):
        shortest(sin(q2 + q3), q, angles)


def test_zero_and_constants():
    assert shortest(sin(q2 + q3) - sin(q2) * cos(q3) - sin(q3) * cos(q2), SEED_Q, SEED_ANGLES) == 0
    assert shortest(sympy.Integer(0), SEED_Q) == 0
    assert shortest(sin(q1) ** 2 + cos(q1) ** 2, SEED_Q) == 1
    x = sympy.Symbol("x")
    assert shortest(x * (sin(q1) ** 2 + cos(q1) ** 2), SEED_Q) == x


def test_an_anti_parallel_axis_gives_a_difference():
    # SCARA: joint 4 turns the other way round, angle q1 + q2 - q4
    q = (q1, q2, q3, q4)
    angles = (q1, q1 + q2, None, q1 + q2 - q4)
    expr = sympy.expand_trig(sin(q1 + q2 - q4) ** 2)
    assert shortest(expr, q, angles) == sin(q1 + q2 - q4) ** 2


def test_not_a_trigonometric_polynomial():
    with pytest.raises(ValueError, match="not a trigonometric polynomial"):
        shortest(1 / cos(q1), SEED_Q)
    with pytest.raises(ValueError, match="not a trigonometric polynomial"):
        shortest(sympy.Abs(q1) * sin(q2), SEED_Q)
    with pytest.raises(ValueError, match="not an integer combination"):
        shortest(sin(q1**2), SEED_Q)
    with pytest.raises(ValueError, match="not an integer combination"):
        shortest(sin(q1 / 2), SEED_Q)
    with pytest.raises(ValueError, match="not an integer basis"):
        shortest(sin(q1), SEED_Q, (q1, q1 + q2, q1 + q2))
    with pytest.raises(ValueError, match="2 angles for 3 joint variables"):
        shortest(sin(q1), SEED_Q, (q1, q2))


DETERMINISM = """
import sys, sympy
from sympy import sin, cos
from derive.documents.trig import shortest
q1, q2, q3 = sympy.symbols("q1:4", real=True)
a, b = sympy.symbols("a b")
exprs = [
    cos(q2)**2 - 2*cos(q2)*cos(q3)*cos(q2 + q3) + cos(q3)**2,
    a*cos(q2)**2/20 + 2*b*cos(q2)*cos(q3)*cos(q2 + q3)/25 + 3*cos(q2)*cos(q2 + q3)/25 - cos(q3)**2/25 + 1/25,
    sympy.expand(sympy.expand_trig((3*cos(q2)/10 + cos(q2 + q3)/5) * sin(q2 + q3))),
    -sin(q2)*cos(q3)*a + sin(q3)*cos(q2)*b + sin(q1)**2*cos(q2 + q3),
]
print(repr([sympy.srepr(shortest(e, (q1, q2, q3), (q1, q2, q2 + q3))) for e in exprs]))
"""


@pytest.mark.slow
def test_deterministic_under_hash_seeds_and_reordering():
    outputs = set()
    for seed in ("0", "4242"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        done = subprocess.run([sys.executable, "-c", DETERMINISM], env=env, capture_output=True, text=True,
                              check=True, cwd=ROOT)
        outputs.add(done.stdout)
    assert len(outputs) == 1
    # the same expression built from its terms in another order
    terms = [cos(q2) ** 2, -2 * cos(q2) * cos(q3) * cos(q2 + q3), cos(q3) ** 2, q1 * sin(q3)]
    forward = shortest(sympy.Add(*terms), SEED_Q, SEED_ANGLES)
    backward = shortest(sympy.Add(*terms[::-1], evaluate=False), SEED_Q, SEED_ANGLES)
    assert sympy.srepr(forward) == sympy.srepr(backward)


# --------------------------------------------------------------------------
# fourier
# --------------------------------------------------------------------------
def test_fourier_by_hand():
    assert fourier(cos(q1) ** 2, (q1,)) == {((0,), "cos"): Rational(1, 2), ((2,), "cos"): Rational(1, 2)}
    # sin(q2 - q1) = -sin(q1 - q2): the first frequency is positive
    assert fourier(sin(q2 - q1), (q1, q2)) == {((1, -1), "sin"): -1}
    assert fourier(sin(q1) * cos(q2), (q1, q2)) == {((1, -1), "sin"): Rational(1, 2),
                                                    ((1, 1), "sin"): Rational(1, 2)}
    assert fourier(sympy.Integer(0), (q1,)) == {}


def test_fourier_is_the_expression():
    x = sympy.Symbol("x")
    expr = x * sin(q1 + q2) ** 3 * cos(q3) + 2 * cos(q1 - q3) ** 2 - sin(q2) * sin(2 * q3) + Rational(3, 7)
    terms = fourier(expr, SEED_Q)
    rebuilt = sympy.Add(*[c * getattr(sympy, f)(sum(k_i * q_i for k_i, q_i in zip(k, SEED_Q)))
                          for (k, f), c in terms.items()])
    assert equal(rebuilt, expr, SEED_Q)
    assert list(terms) == sorted(terms)
    assert all(k[next(i for i, v in enumerate(k) if v)] > 0 for k, _ in terms if any(k))


# --------------------------------------------------------------------------
# absolute angles
# --------------------------------------------------------------------------
def _link(joint, a, alpha, d, theta):
    return (f'[[links]]\njoint = "{joint}"\na = {a}\nalpha = "{alpha}"\nd = {d}\ntheta = "{theta}"\n'
            "mass = 1.0\ncom = [0.1, 0.0, 0.0]\ninertia = [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]\n")


def _robot(convention, *links):
    return f'name = "arm"\nconvention = "{convention}"\n' + "".join(_link(*link) for link in links)


ARMS = {
    # a prismatic joint between two perpendicular twists that cancel: axes 1 and 3 parallel through it
    "sandwich": _robot("standard", ("revolute", 0.2, "pi/2", 0.1, "0"), ("prismatic", 0.0, "-pi/2", 0.3, "0"),
                       ("revolute", 0.2, "0", 0.0, "0")),
    # ... and with a quarter turn of the prismatic joint's frame they are not
    "sandwich_turned": _robot("standard", ("revolute", 0.2, "pi/2", 0.1, "0"),
                              ("prismatic", 0.0, "-pi/2", 0.3, "pi/2"), ("revolute", 0.2, "0", 0.0, "0")),
    # offsets and an anti-parallel axis, in Craig's convention
    "offsets": _robot("modified", ("revolute", 0.0, "0", 0.1, "0.1"), ("revolute", 0.3, "0", 0.0, "pi/2 + 0.2"),
                      ("revolute", 0.2, "pi", 0.0, "pi/3")),
    "offsets_turned": _robot("modified", ("revolute", 0.0, "0", 0.1, "0.1"), ("revolute", 0.3, "0", 0.0, "0.2"),
                             ("revolute", 0.2, "pi/2", 0.0, "pi/3")),
}


def _axes(data, q):
    """The unit axis of every joint in the base frame, from the DH rules (NumPy, not derive)."""
    def rz(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])

    def rx(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])

    R = np.eye(3)
    axes = []
    for link, qi in zip(data["links"], q):
        theta = angle(link["theta"]) + (qi if link["joint"] == "revolute" else 0.0)
        alpha = angle(link["alpha"])
        if data["convention"] == "standard":
            axes.append(R[:, 2].copy())
            R = R @ rz(theta) @ rx(alpha)
        else:
            R = R @ rx(alpha)
            axes.append(R[:, 2].copy())
            R = R @ rz(theta)
    return axes


def _sources():
    import tomllib

    out = {name: tomllib.loads((ROBOTS / f"{name}.toml").read_text())
           for name in ("planar2r", "rrr", "scara", "puma560", "panda")}
    out["mdh_rpr"] = tomllib.loads(MODIFIED_RPR)
    out.update({name: tomllib.loads(text) for name, text in ARMS.items()})
    return out


SOURCES = _sources()


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_absolute_angles_follow_the_parallel_axes(name):
    """The angle of link i about the first axis of the run of parallel revolute axes that ends at joint i:
    d angle_i / d q_j is the dot product of axis j with that first axis (+-1) for the joints j of the run, and
    0 for every other joint."""
    data = SOURCES[name]
    text = MODIFIED_RPR if name == "mdh_rpr" else ARMS.get(name)
    robot = parse_robot(text, name) if text else load_robot(ROBOTS / f"{name}.toml")
    q = sympy.symbols(f"q1:{robot.n + 1}", real=True)
    angles = absolute_angles(robot, q)
    revolute = [link["joint"] == "revolute" for link in data["links"]]
    axes = _axes(data, np.random.default_rng(3).uniform(-3, 3, robot.n))
    for i in range(robot.n):
        if not revolute[i]:
            assert angles[i] is None
            continue
        run = [i]  # revolute joints back to the last one whose axis is not parallel to axis i
        for j in range(i - 1, -1, -1):
            if revolute[j]:
                if abs(abs(axes[j] @ axes[i]) - 1) > 1e-9:
                    break
                run.append(j)
        for j in range(robot.n):
            expected = round(float(axes[j] @ axes[run[-1]])) if j in run else 0
            assert sympy.diff(angles[i], q[j]) == expected, (name, i, j, angles)


def test_angle_offsets_are_the_model_s():
    """Every sine and cosine in mdh_rpr's model is of an integer combination of the angles, no constant left."""
    m = model("mdh_rpr")
    robot = m.robot
    angles = absolute_angles(robot, m.q)
    us = sympy.symbols(f"u1:{robot.n + 1}")
    pairs = [(qi, u, a) for qi, u, a in zip(m.q, us, angles) if a is not None]
    solution = sympy.solve([u - a for _, u, a in pairs], [qi for qi, _, _ in pairs], dict=True)[0]
    args = {f.args[0] for e in (*m.M, *m.G) for f in e.atoms(sympy.sin, sympy.cos) if f.has(*m.q)}
    assert args
    for arg in args:
        in_angles = sympy.expand(arg.xreplace(solution))
        assert in_angles.as_independent(*us, as_Add=True)[0] == 0, (arg, in_angles)


def test_absolute_angles_by_hand():
    q = sympy.symbols("q1:5", real=True)
    assert absolute_angles(robot_of("rrr"), q[:3]) == (q[0], q[1], q[1] + q[2])
    assert absolute_angles(robot_of("scara"), q) == (q[0], q[0] + q[1], None, q[0] + q[1] - q[3])
    assert absolute_angles(robot_of("mdh_rpr"), q[:3]) == (q[0] + Rational(1, 10), None, q[2])
    # multiples of pi become numbers in the model (sin(q + pi/3) = sin q / 2 + sqrt(3) cos q / 2), 0.1 stays
    offsets = absolute_angles(parse_robot(ARMS["offsets"], "offsets"), q[:3])
    assert offsets == (q[0] + Rational(1, 10), q[0] + q[1] + Rational(3, 10), q[0] + q[1] - q[2] + Rational(3, 10))
    turned = absolute_angles(parse_robot(ARMS["offsets_turned"], "offsets_turned"), q[:3])
    assert turned == (q[0] + Rational(1, 10), q[0] + q[1] + Rational(3, 10), q[2])
    with pytest.raises(ValueError, match="2 joint variables for a robot of 3 joints"):
        absolute_angles(robot_of("rrr"), q[:2])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["offsets", "offsets_turned"])
def test_offset_arms(name):
    """Arms whose mass matrix keeps angle offsets (q3 + pi/3) and constants (sin(1/5)**2 + cos(1/5)**2)."""
    m = derive_dynamics(parse_robot(ARMS[name], name), lagrangian=True)
    bary = [s for b in m.params.barycentric for s in b.symbols()]
    angles = absolute_angles(m.robot, m.q)
    coeffs = [c for j in range(m.n) for k in range(j, m.n) for c in grouped(m.M[j, k], bary).values()]
    for c in dict.fromkeys(coeffs):
        # with fu: a sum A cos x + B sin x with A / B = tan(pi/6) folds into one cosine only there
        s = shortest(c, m.q, angles)
        assert close(s, c, m.q), (c, s)
        assert ops(s) <= ops(c), (c, s)
