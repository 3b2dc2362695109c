"""The symbolic model against textbook closed forms and structural laws."""
from __future__ import annotations

import sympy
import pytest

from derive.description import load_robot, parse_robot
from derive.lagrange import derive_dynamics
from references import COMPOUND_PENDULUM, ROBOTS


def in_runtime_parameters(model, expr):
    """Substitute the barycentric symbols by their expressions of the parameter vector p."""
    values = dict(model.params.barycentric_values(model.robot.tool.xyz))
    return expr.xreplace(values)


@pytest.fixture(scope="module")
def planar2r():
    return derive_dynamics(load_robot(ROBOTS / "planar2r.toml"))


@pytest.fixture(scope="module")
def rrr():
    return derive_dynamics(load_robot(ROBOTS / "rrr.toml"))


@pytest.mark.slow
def test_planar2r_matches_spong_closed_form(planar2r):
    """Spong, Hutchinson & Vidyasagar, Robot Modeling and Control, section 7.4 (two-link planar arm)."""
    model = planar2r
    m1, m2, lc1, lc2, I1, I2, g = sympy.symbols("m1 m2 l_c1 l_c2 I1 I2 g", positive=True)
    l1, l2 = sympy.Integer(1), sympy.Rational(4, 5)
    q1, q2 = model.q
    qd1, qd2 = model.qd
    P = {p.name: p.symbol for p in model.params.parameters}
    # the general parameters, restricted to the textbook's: centres of mass on the links, inertia about z only
    subs = {P[name]: 0 for name in P}
    subs.update({P["m1"]: m1, P["m2"]: m2, P["c1x"]: lc1 - l1, P["c2x"]: lc2 - l2,
                 P["I1zz"]: I1, P["I2zz"]: I2, P["G1"]: 1, P["G2"]: 1, P["g_y"]: -g})

    def ours(matrix):
        return in_runtime_parameters(model, matrix).xreplace(subs)

    d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * sympy.cos(q2)) + I1 + I2
    d12 = m2 * (lc2**2 + l1 * lc2 * sympy.cos(q2)) + I2
    d22 = m2 * lc2**2 + I2
    M_book = sympy.Matrix([[d11, d12], [d12, d22]])
    h = -m2 * l1 * lc2 * sympy.sin(q2)
    C_book = sympy.Matrix([[h * qd2, h * qd2 + h * qd1], [-h * qd1, 0]])
    G_book = sympy.Matrix([
        (m1 * lc1 + m2 * l1) * g * sympy.cos(q1) + m2 * lc2 * g * sympy.cos(q1 + q2),
        m2 * lc2 * g * sympy.cos(q1 + q2),
    ])
    for name, mine, book in (("M", model.M, M_book), ("C", model.C, C_book), ("G", model.G, G_book)):
        difference = sympy.simplify(ours(mine) - book)
        assert difference == sympy.zeros(2, mine.cols), f"{name}: {difference}"




def test_one_link_pendulum():
    """Compound pendulum with a point payload at its tip (l = 0.7 m from the axis):
    M = Izz + m lc^2 + mp l^2 + Jm G^2, G = (m lc + mp l) g cos q, F = B G^2 qd + |G| Tc."""
    model = derive_dynamics(parse_robot(COMPOUND_PENDULUM, "pendulum.toml"))
    P = {p.name: p.symbol for p in model.params.parameters}
    q, qd = model.q[0], model.qd[0]
    lc = sympy.Rational(7, 10) + P["c1x"]  # the centre of mass measured from the joint axis
    M = in_runtime_parameters(model, model.M[0, 0]).xreplace({P["c1y"]: 0, P["c1z"]: 0})
    l, mp = sympy.Rational(7, 10), P["payload"]
    expected_M = P["I1zz"] + P["m1"] * lc**2 + mp * l**2 + P["Jm1"] * P["G1"] ** 2
    assert sympy.expand(M - expected_M) == 0
    G = in_runtime_parameters(model, model.G[0]).xreplace({P["c1y"]: 0, P["c1z"]: 0, P["g_x"]: 0})
    assert sympy.simplify(G - (-P["g_y"]) * (P["m1"] * lc + mp * l) * sympy.cos(q)) == 0
    assert model.C == sympy.zeros(1, 1)
    F = model.friction[0]
    assert F.subs(qd, 2) == 2 * P["B1"] * P["G1"] ** 2 + sympy.Abs(P["G1"]) * P["Tcp1"]
    assert F.subs(qd, -2) == -2 * P["B1"] * P["G1"] ** 2 + sympy.Abs(P["G1"]) * P["Tcn1"]
    assert F.subs(qd, 0) == 0


@pytest.mark.parametrize("fixture", ["planar2r", "rrr"])
def test_mdot_minus_2c_is_skew_symbolically(fixture, request):
    model = request.getfixturevalue(fixture)
    Mdot = sum((model.M.diff(qi) * qdi for qi, qdi in zip(model.q, model.qd)), sympy.zeros(model.n, model.n))
    N = Mdot - 2 * model.C
    assert (N + N.T).applyfunc(sympy.expand) == sympy.zeros(model.n, model.n)


@pytest.mark.parametrize("fixture", ["planar2r", "rrr"])
def test_coriolis_vanishes_at_rest_symbolically(fixture, request):
    model = request.getfixturevalue(fixture)
    assert model.C.xreplace({qd: 0 for qd in model.qd}) == sympy.zeros(model.n, model.n)


def test_mass_matrix_is_symmetric_and_linear_in_barycentric_parameters(rrr):
    assert rrr.M == rrr.M.T
    inertial = [s for b in rrr.params.barycentric for s in b.symbols()]
    for entry in rrr.M:
        assert sympy.Poly(entry, *inertial).total_degree() <= 1


def test_seed_arm_gravity_and_tool_at_zero(rrr):
    """The seed arm's documented figures: tool at (0.55, 0, 0.21) m, gravity torque (0, 4.905, 0.7848) N m."""
    zero = {qi: 0 for qi in rrr.q}
    defaults = {p.symbol: sympy.nsimplify(p.default) for p in rrr.params.parameters}
    G = in_runtime_parameters(rrr, rrr.G).xreplace(zero).xreplace(defaults)
    assert [sympy.nsimplify(x) for x in G] == [0, sympy.Rational(4905, 1000), sympy.Rational(7848, 10000)]
    assert list(rrr.tool_pose[:3, 3].xreplace(zero)) == [sympy.Rational(55, 100), 0, sympy.Rational(21, 100)]
