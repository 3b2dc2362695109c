"""What Model's methods accept and return: any array-like, the same shapes on both backends and for n = 1.

The references are independent of the code under test: Pinocchio for the
3-joint arm, and the closed form of a pendulum for a one-link robot derived
here into a temporary folder.
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import rrr_sym
from references import PENDULUM, ROOT, pinocchio_model, read_robot

pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the independent reference")

BACKENDS = ("compiled", "casadi")

MASS, LC, IZZ, JM, GEAR, G0 = 2.0, 0.25, 0.05, 0.01, 3.0, 9.81


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    out = tmp_path_factory.mktemp("pendulum")
    (out / "pendulum.toml").write_text(PENDULUM)
    result = subprocess.run([sys.executable, "-m", "derive", str(out / "pendulum.toml"), "--out", str(out), "--quiet"],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return {b: rrr_sym.load(out / "pendulum", backend=b) for b in BACKENDS}


@pytest.fixture(scope="module")
def rrr():
    return {b: rrr_sym.load("rrr", backend=b) for b in BACKENDS}


@pytest.fixture(scope="module")
def pin_rrr():
    pmodel, _ = pinocchio_model(read_robot("rrr"))
    return pmodel, pmodel.createData()


def pin_mass(pmodel, pdata, q):
    M = pin.crba(pmodel, pdata, np.asarray(q, dtype=float))
    return np.triu(M) + np.triu(M, 1).T


@pytest.mark.parametrize("backend", BACKENDS)
def test_any_stride_order_and_dtype_gives_the_right_numbers_never_none(rrr, pin_rrr, backend):
    """The reported bug: m.mass_matrix(Q[:, 0]) returned None with the compiled backend."""
    m = rrr[backend]
    Q = np.array([[.1, .2, .3], [.4, .5, .6], [.7, .8, .9]])
    cases = {
        "a column of a history": (Q[:, 0], Q[:, 0].copy()),
        "a reversed array": (Q[0][::-1], Q[0][::-1].copy()),
        "a strided row": (np.arange(6.0)[::2] / 10, np.array([0.0, 0.2, 0.4])),
        "an integer array": (np.array([1, 0, 2]), np.array([1.0, 0.0, 2.0])),
        "a list": ([0.1, 0.2, 0.3], np.array([0.1, 0.2, 0.3])),
        "a tuple of ints": ((1, 2, 3), np.array([1.0, 2.0, 3.0])),
        "float32": (np.array([0.5, 0.25, 0.125], dtype=np.float32), np.array([0.5, 0.25, 0.125])),
    }
    for what, (q, ref) in cases.items():
        M = m.mass_matrix(q)
        assert isinstance(M, np.ndarray) and M.shape == (3, 3), what
        np.testing.assert_allclose(M, pin_mass(*pin_rrr, ref), rtol=0, atol=1e-12, err_msg=what)
    # a Fortran-ordered batch and a batch of non-contiguous rows
    QF = np.asfortranarray(np.vstack([Q, Q[::-1]]))
    out = m.mass_matrix(QF)
    assert out.shape == (6, 3, 3)
    for k in range(6):
        np.testing.assert_allclose(out[k], pin_mass(*pin_rrr, QF[k].copy()), rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.gravity(QF[:, ::-1]), [m.gravity(r[::-1].copy()) for r in QF], rtol=0, atol=1e-13)


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_method_on_non_contiguous_input_matches_contiguous(rrr, backend):
    m = rrr[backend]
    rng = np.random.default_rng(41)
    H = rng.uniform(-2, 2, (3, 9))  # columns of a history: non-contiguous (3,) views
    args = {"q": H[:, 0], "qd": H[:, 1], "qdd": H[:, 2], "tau": H[:, 3]}
    for method, names in (("mass_matrix", "q"), ("coriolis_matrix", "q qd"), ("gravity", "q"), ("friction", "qd"),
                          ("nonlinear_effects", "q qd"), ("inverse_dynamics", "q qd qdd"),
                          ("forward_dynamics", "q qd tau"), ("tool_pose", "q"), ("jacobian", "q"),
                          ("frame_origins", "q"), ("kinetic_energy", "q qd"), ("potential_energy", "q")):
        views = [args[k] for k in names.split()]
        got = getattr(m, method)(*views)
        expected = getattr(m, method)(*[v.copy() for v in views])
        assert got is not None and np.shape(got) == np.shape(expected), method
        np.testing.assert_array_equal(got, expected, err_msg=method)


@pytest.mark.parametrize("backend", BACKENDS)
def test_batch_of_one_keeps_its_axis_and_empty_batch_gives_empty_arrays(rrr, backend):
    m = rrr[backend]
    q = np.array([[0.1, 0.2, 0.3]])
    assert m.mass_matrix(q).shape == (1, 3, 3)
    assert m.gravity(q).shape == (1, 3)
    assert m.forward_dynamics(q, q, q).shape == (1, 3)
    assert m.kinetic_energy(q, q).shape == (1,)
    np.testing.assert_allclose(m.mass_matrix(q)[0], m.mass_matrix(q[0]), rtol=0, atol=1e-15)
    e = np.empty((0, 3))
    for method, args, shape in (("mass_matrix", (e,), (0, 3, 3)), ("gravity", (e,), (0, 3)),
                                ("forward_dynamics", (e, e, e), (0, 3)), ("jacobian", (e,), (0, 6, 3)),
                                ("frame_origins", (e,), (0, 5, 3)), ("kinetic_energy", (e, e), (0,)),
                                ("potential_energy", (e,), (0,)), ("tool_pose", (e,), (0, 4, 4))):
        out = getattr(m, method)(*args)
        assert isinstance(out, np.ndarray) and out.shape == shape and out.dtype == np.float64, method


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("value,match", [
    (np.zeros((3, 1)), r"mass_matrix: q: expected shape \(3,\) or \(N, 3\), got a column of shape \(3, 1\)"),
    (np.array([0.1, 0.2, 0.3]) + 1e-3j, r"mass_matrix: q: expected real numbers .*got complex values"),
    ([[0.1, 0.2, 0.3], [0.1, 0.2]], r"mass_matrix: q: .*ragged"),
    ([True, False, True], r"mass_matrix: q: expected numbers .*got booleans"),
    (["0.1", "0.2", "0.3"], r"mass_matrix: q: expected numbers"),
    (0.3, r"mass_matrix: q: expected shape \(3,\) or \(N, 3\), got a scalar 0.3"),
])
def test_refused_inputs_name_the_argument(rrr, backend, value, match):
    with pytest.raises(ValueError, match=match):
        rrr[backend].mass_matrix(value)


def test_both_backends_give_the_same_shapes_and_numbers(rrr):
    rng = np.random.default_rng(42)
    for shape in ((3,), (1, 3), (4, 3)):
        q, qd, x = (rng.uniform(-2, 2, shape) for _ in range(3))
        for method, args in (("mass_matrix", (q,)), ("coriolis_matrix", (q, qd)), ("forward_dynamics", (q, qd, x)),
                             ("inverse_dynamics", (q, qd, x)), ("jacobian", (q,)), ("kinetic_energy", (q, qd)),
                             ("potential_energy", (q,)), ("frame_origins", (q,))):
            a, b = (getattr(rrr[k], method)(*args) for k in BACKENDS)
            assert type(a) is type(b) and np.shape(a) == np.shape(b), (method, shape)
            assert np.abs(np.asarray(a) - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), (method, shape)


@pytest.mark.parametrize("backend", BACKENDS)
def test_one_joint_robot_has_array_shapes_and_the_pendulum_closed_form(pendulum, backend):
    m = pendulum[backend]
    assert m.n == 1
    q, qd, tau = np.array([0.7]), np.array([-1.3]), np.array([2.0])
    M = IZZ + MASS * LC ** 2 + JM * GEAR ** 2
    G = MASS * G0 * LC * np.cos(q[0])
    shapes = {"mass_matrix": (1, 1), "coriolis_matrix": (1, 1), "gravity": (1,), "friction": (1,),
              "nonlinear_effects": (1,), "inverse_dynamics": (1,), "forward_dynamics": (1,), "tool_pose": (4, 4),
              "jacobian": (6, 1), "frame_origins": (3, 3)}
    values = {"mass_matrix": m.mass_matrix(q), "coriolis_matrix": m.coriolis_matrix(q, qd), "gravity": m.gravity(q),
              "friction": m.friction(qd), "nonlinear_effects": m.nonlinear_effects(q, qd),
              "inverse_dynamics": m.inverse_dynamics(q, qd, tau), "forward_dynamics": m.forward_dynamics(q, qd, tau),
              "tool_pose": m.tool_pose(q), "jacobian": m.jacobian(q), "frame_origins": m.frame_origins(q)}
    for name, shape in shapes.items():
        assert isinstance(values[name], np.ndarray) and values[name].shape == shape, name
    assert values["mass_matrix"][0, 0] == pytest.approx(M, abs=1e-14)
    assert values["coriolis_matrix"][0, 0] == pytest.approx(0.0, abs=1e-14)
    assert values["gravity"][0] == pytest.approx(G, abs=1e-13)
    assert values["forward_dynamics"][0] == pytest.approx((tau[0] - G) / M, abs=1e-12)
    assert values["inverse_dynamics"][0] == pytest.approx(M * tau[0] + G, abs=1e-12)
    np.testing.assert_allclose(values["jacobian"][:, 0], [-0.5 * np.sin(0.7), 0.5 * np.cos(0.7), 0, 0, 0, 1],
                               atol=1e-14)
    ek, ep = m.kinetic_energy(q, qd), m.potential_energy(q)
    assert isinstance(ek, float) and ek == pytest.approx(0.5 * M * qd[0] ** 2, abs=1e-13)
    assert isinstance(ep, float) and ep == pytest.approx(MASS * G0 * LC * np.sin(0.7), abs=1e-13)
    # a batch of N one-joint states is (N, 1), and (1, 1) is a batch of one, never a column
    Q = np.array([[0.1], [0.2], [0.3], [0.4]])
    assert m.mass_matrix(Q).shape == (4, 1, 1) and m.jacobian(Q).shape == (4, 6, 1)
    assert m.gravity(Q).shape == (4, 1) and m.kinetic_energy(Q, Q).shape == (4,)
    assert m.forward_dynamics(Q[:1], Q[:1], Q[:1]).shape == (1, 1)
    np.testing.assert_allclose(m.gravity(Q)[:, 0], MASS * G0 * LC * np.cos(Q[:, 0]), atol=1e-13)


def test_one_joint_robot_backends_agree(pendulum):
    rng = np.random.default_rng(43)
    for shape in ((1,), (1, 1), (5, 1), (0, 1)):
        q, qd, x = (rng.uniform(-2, 2, shape) for _ in range(3))
        for method, args in (("mass_matrix", (q,)), ("jacobian", (q,)), ("forward_dynamics", (q, qd, x)),
                             ("kinetic_energy", (q, qd)), ("tool_pose", (q,))):
            a, b = (getattr(pendulum[k], method)(*args) for k in BACKENDS)
            assert type(a) is type(b) and np.shape(a) == np.shape(b), (method, shape)
            if np.size(b):
                assert np.abs(np.asarray(a) - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), (method, shape)


@pytest.mark.parametrize("changes,match", [
    (dict(m2=-1), r"with_params: m2 = -1: expected a mass >= 0 and <= 1e\+06 kg for link 2"),
    (dict(payload=-5), r"with_params: payload = -5: expected a payload mass >= 0"),
    (dict(G1=0), r"with_params: G1 = 0: expected a gear ratio of magnitude >= 1e-06 .* \(a nonzero ratio\)"),
    (dict(Jm3=-0.1), r"with_params: Jm3 = -0.1: expected a motor inertia >= 0"),
    (dict(B2=-1), r"with_params: B2 = -1: expected viscous friction >= 0"),
    (dict(Tcp1=-0.5), r"with_params: Tcp1 = -0.5: expected Coulomb friction Tc\+ >= 0"),
    (dict(Tcn1=0.5), r"with_params: Tcn1 = 0.5: expected Coulomb friction Tc- <= 0"),
    (dict(I2xx=-1), r"with_params: I2xx = -1, .*expected the inertia of link 2 .* positive semidefinite"),
    (dict(I1xy=1.0), r"inertia of link 1 about its centre of mass to be positive semidefinite, got principal"),
    (dict(g_z=float("inf")), r"with_params: g_z: expected a finite number, got inf"),
    (dict(m1=True), r"with_params: m1: expected a number, got True"),
    (dict(m1=10 ** 400), r"with_params: m1: expected a finite number, got an integer of 401 digits"),
])
def test_with_params_applies_the_robot_file_rules(changes, match):
    with pytest.raises(ValueError, match=match):
        rrr_sym.load("rrr", backend="casadi").with_params(**changes)


def test_with_params_checks_a_whole_vector_too():
    m = rrr_sym.load("rrr", backend="casadi")
    p = m.params
    p[m.param_names.index("m3")] = -2.0
    with pytest.raises(ValueError, match=r"with_params: m3 = -2: expected a mass >= 0"):
        m.with_params(p)
    with pytest.raises(ValueError, match=r"with_params: values: expected real numbers .*complex"):
        m.with_params(m.params + 0j)
    ok = m.with_params(m2=0.0, payload=0.0, Tcp1=0.0, I1xy=0.0)  # the boundaries are allowed
    assert ok.param("m2") == 0.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_singular_mass_matrix_raises_and_names_the_rows(backend):
    """A point mass on link 2 of a massless link 1: det M ~ sin(q2)^2, so M is singular at q2 = 0 and pi."""
    m = rrr_sym.load("planar2r", backend=backend).with_params(
        m1=0.0, I1xx=0.0, I1yy=0.0, I1zz=0.0, I2xx=0.0, I2yy=0.0, I2zz=0.0)
    Q = np.array([[0.3, 0.0], [0.3, 0.5], [1.0, np.pi], [0.2, -1.0]])
    zeros, ones = np.zeros((4, 2)), np.ones((4, 2))
    with pytest.raises(rrr_sym.SingularMassMatrix, match=r"forward_dynamics: the mass matrix M is singular or not "
                       r"positive definite in 2 of 4 states \(rows 0, 2;") as info:
        m.forward_dynamics(Q, zeros, ones)
    assert info.value.rows == [0, 2] and isinstance(info.value, ValueError)
    with pytest.raises(rrr_sym.SingularMassMatrix, match=r"singular or not positive definite at q = \[0.3, 0.0\]"):
        m.forward_dynamics(Q[0], zeros[0], ones[0])
    good = m.forward_dynamics(Q[[1, 3]], zeros[:2], ones[:2])  # the regular states still evaluate
    assert np.isfinite(good).all()
    # a robot with no mass at all (derive warns about it; with_params may set it)
    massless = {f"{a}{i}{b}": 0.0 for i in (1, 2, 3) for a, b in
                (("m", ""), ("I", "xx"), ("I", "yy"), ("I", "zz"), ("Jm", ""))}
    empty = rrr_sym.load("rrr", backend=backend).with_params(**massless)
    with pytest.raises(rrr_sym.SingularMassMatrix, match="singular or not positive definite") as info:
        empty.forward_dynamics([0.1, 0.2, 0.3], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    assert info.value.rows is None


def test_threads_must_be_an_integer_of_at_least_one():
    for value, match in ((0, r"threads: expected an integer >= 1, got 0"), (1.5, r"threads: expected an integer"),
                         ("2", r"threads: expected an integer, got '2'"), (True, r"threads: expected an integer")):
        with pytest.raises(ValueError, match=match):
            rrr_sym.load("rrr", backend="casadi", threads=value)
    assert rrr_sym.load("rrr", backend="casadi", threads=4).with_params(m1=1.0).threads == 4


@pytest.mark.parametrize("changes,match", [
    (dict(m3=1e300), r"^with_params: m3 = 1e\+300: expected a mass >= 0 and <= 1e\+06 kg for link 3$"),
    (dict(payload=2e6), r"^with_params: payload = 2000000: expected a payload mass >= 0 and <= 1e\+06 kg$"),
    (dict(c2x=5e3), r"^with_params: c2x = 5000: expected a centre of mass coordinate >= -1000 and <= 1000 m for "
                    r"link 2$"),
    (dict(I1xx=1e7, I1yy=1e7, I1zz=1e7), r"^with_params: I1xx = 10000000: expected an inertia entry >= -1e\+06 and "
                                         r"<= 1e\+06 kg m\^2 for link 1$"),
    (dict(Jm2=1e9), r"^with_params: Jm2 = 1000000000: expected a motor inertia >= 0 and <= 1e\+06 for joint 2$"),
    (dict(G1=1e-9), r"^with_params: G1 = 1e-09: expected a gear ratio of magnitude >= 1e-06 and <= 1e\+06 for "
                    r"joint 1 \(a nonzero ratio\)$"),
    (dict(G3=-2e6), r"^with_params: G3 = -2000000: expected a gear ratio of magnitude >= 1e-06"),
    (dict(B1=1e300), r"^with_params: B1 = 1e\+300: expected viscous friction >= 0 and <= 1e\+06 for joint 1$"),
    (dict(Tcp2=2e6), r"^with_params: Tcp2 = 2000000: expected Coulomb friction Tc\+ .*<= 1e\+06 for joint 2$"),
    (dict(Tcn2=-2e6), r"^with_params: Tcn2 = -2000000: expected Coulomb friction Tc- .*<= 0 and >= -1e\+06"),
    (dict(g_z=-1e4), r"^with_params: g_z = -10000: expected a gravity component >= -1000 and <= 1000 m/s\^2$"),
])
def test_with_params_holds_values_to_the_robot_file_ranges(changes, match):
    """A value a robot file refuses (derive/description.py's LIMITS) is refused by with_params too."""
    with pytest.raises(ValueError, match=match):
        rrr_sym.load("rrr", backend="casadi").with_params(**changes)
    m = rrr_sym.load("rrr", backend="casadi")
    p = m.params
    for name, value in changes.items():
        p[m.param_names.index(name)] = value
    with pytest.raises(ValueError, match=match):  # a whole vector, as identification passes one
        m.with_params(p)


def test_with_params_allows_the_ends_of_the_ranges():
    m = rrr_sym.load("rrr", backend="casadi")
    ok = m.with_params(m3=1e6, payload=1e6, G1=-1e6, G2=1e-6, c1x=-1e3, g_x=1e3, B1=1e6, Tcn1=-1e6)
    assert ok.param("m3") == 1e6 and ok.param("G2") == 1e-6


def test_every_bundled_parameter_has_the_robot_file_rule():
    """Each name in every bundled manifest maps to a robot-file key (derive names them), and the robot file's
    table is the one the runtime checks: a renamed parameter fails here, not silently unchecked."""
    from derive import description
    from rrr_sym._core import rules

    assert description.LIMITS is rules.LIMITS and description.MIN_GEAR_RATIO == rules.MIN_GEAR_RATIO
    for name in rrr_sym.bundled_robots():
        m = rrr_sym.load(name, backend="casadi")
        for pname, default in zip(m.param_names, m.params):
            rule = rules.parameter_rule(pname)
            assert rule is not None, (name, pname)
            assert rule.allows(default), (name, pname, default)
            unit = next(p["unit"] for p in m.manifest["parameters"] if p["name"] == pname)
            assert rule.unit in ("", unit), (name, pname, rule.unit, unit)
