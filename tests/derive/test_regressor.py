"""The generated regressors and base parameters against the dynamics, Pinocchio and their own definitions.

References: ``inverse_dynamics`` and ``M, C, G, F`` of the generated model (a separate derivation path,
held to Pinocchio by tests/model/test_pinocchio.py), Pinocchio's ``computeJointTorqueRegressor`` on a model built from
the robot file (tests/references/pinocchio_reference.py), and the numerical rank of Pinocchio's stacked regressor.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

import rrr_sym
from rrr_sym.model.generated import ModelFolderError
from references import GENERATED, MODIFIED_RPR, ROOT, angle, pinocchio_model, read_robot

ROBOTS = rrr_sym.bundled_robots()
PER_JOINT = 14


def states(model, N, seed):
    """Random states of an arm in motion (no velocity 0: the base parameters are those of a moving arm)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(model.q_limits[:, 0], -np.pi), np.minimum(model.q_limits[:, 1], np.pi)
    return rng.uniform(lo, hi, (N, model.n)), rng.uniform(-2, 2, (N, model.n)), rng.uniform(-4, 4, (N, model.n))


@pytest.fixture(scope="module", params=ROBOTS)
def model(request):
    return rrr_sym.load(request.param).with_params(payload=0.7)


def test_regressor_times_pi_is_the_inverse_dynamics(model):
    q, qd, qdd = states(model, 40, 1)
    pi = model.dynamic_parameters()
    tau = model.inverse_dynamics(q, qd, qdd)
    Y = model.regressor(q, qd, qdd)
    assert Y.shape == (40, model.n, PER_JOINT * model.n) and pi.shape == (PER_JOINT * model.n,)
    np.testing.assert_allclose(Y @ pi, tau, rtol=0, atol=1e-12 * np.abs(tau).max())
    # one state, and a state at rest (the Coulomb columns are zero there, as the friction is)
    np.testing.assert_allclose(model.regressor(q[0], qd[0], qdd[0]) @ pi, tau[0], rtol=0, atol=1e-12 * np.abs(tau).max())
    rest = model.regressor(q[0], np.zeros(model.n), qdd[0])
    np.testing.assert_allclose(rest @ pi, model.inverse_dynamics(q[0], np.zeros(model.n), qdd[0]), rtol=0,
                               atol=1e-12 * np.abs(tau).max())


def test_dynamic_parameters_from_the_robot_file(model):
    """pi from p by the parallel-axis theorem and the payload at the tool point, computed here independently."""
    n, p = model.n, dict(zip(model.param_names, model.params))
    tool = np.array(model.manifest["tool"]["xyz"])
    expected = []
    for i in range(1, n + 1):
        m, c = p[f"m{i}"], np.array([p[f"c{i}{a}"] for a in "xyz"])
        xx, yy, zz, xy, yz, xz = (p[f"I{i}{a}"] for a in ("xx", "yy", "zz", "xy", "yz", "xz"))
        L = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]) + m * (c @ c * np.eye(3) - np.outer(c, c))
        h = m * c
        if i == n:
            mp = p["payload"]
            m, h, L = m + mp, h + mp * tool, L + mp * (tool @ tool * np.eye(3) - np.outer(tool, tool))
        G = p[f"G{i}"]
        expected += [m, *h, L[0, 0], L[1, 1], L[2, 2], L[0, 1], L[1, 2], L[0, 2], p[f"Jm{i}"] * G * G,
                     p[f"B{i}"] * G * G, abs(G) * p[f"Tcp{i}"], abs(G) * p[f"Tcn{i}"]]
    np.testing.assert_allclose(model.dynamic_parameters(), expected, rtol=1e-14, atol=1e-15)
    names = model.dynamic_parameter_names
    assert names[:PER_JOINT] == ("M_1", "MX_1", "MY_1", "MZ_1", "LXX_1", "LYY_1", "LZZ_1", "LXY_1", "LYZ_1",
                                 "LXZ_1", "IA_1", "FV_1", "FCP_1", "FCN_1")
    assert len(names) == PER_JOINT * n and names[-1] == f"FCN_{n}"
    assert [d["unit"] for d in model.manifest["dynamic_parameters"][:4]] == ["kg", "kg m", "kg m", "kg m"]


def test_slotine_li_regressor(model):
    q, qd, qdd = states(model, 20, 2)
    qr_d, qr_dd = states(model, 20, 3)[1:]
    np.testing.assert_allclose(model.regressor_sl(q, qd, qd, qdd), model.regressor(q, qd, qdd), rtol=0, atol=1e-11)
    pi = model.dynamic_parameters()
    expected = (np.einsum("kij,kj->ki", model.mass_matrix(q), qr_dd) + np.einsum("kij,kj->ki", model.coriolis_matrix(q, qd), qr_d)
                + model.gravity(q) + model.friction(qd))
    np.testing.assert_allclose(model.regressor_sl(q, qd, qr_d, qr_dd) @ pi, expected, rtol=0,
                               atol=1e-12 * np.abs(expected).max())


def _parse(expression, names):
    """``"B = c1 P1 - P2 + ..."`` -> (B, row of K), read independently of the code that wrote it."""
    name, body = expression.split(" = ")
    row = np.zeros(len(names))
    for sign, coeff, pname in re.findall(r"([+-]?)\s*(\d+(?:\.\d*)?(?:e[+-]?\d+)?)?\s*([A-Z]+_\d+)", body):
        row[names.index(pname)] += (-1 if sign == "-" else 1) * (float(coeff) if coeff else 1.0)
    return name, row


def test_base_parameters(model):
    base, names = model.base_parameters, model.dynamic_parameter_names
    nb = len(base.names)
    assert base.K.shape == (nb, PER_JOINT * model.n) and base.columns.shape == (nb,)
    np.testing.assert_array_equal(base.K[np.arange(nb), base.columns], 1.0)
    for r, expression in enumerate(base.expressions):
        name, row = _parse(expression, list(names))
        assert name == base.names[r]
        np.testing.assert_allclose(row, base.K[r], rtol=1e-11, atol=0)
        regrouped = np.count_nonzero(base.K[r]) > 1
        assert name == names[base.columns[r]] + ("R" if regrouped else "")
    q, qd, qdd = states(model, 30, 4)
    pi = model.dynamic_parameters()
    Yb = model.regressor_base(q, qd, qdd)
    assert Yb.shape == (30, model.n, nb)
    Y = model.regressor(q, qd, qdd)
    np.testing.assert_allclose(Yb, Y[..., base.columns], rtol=0, atol=1e-13 * np.abs(Y).max())  # its own CSE
    tau = model.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(Yb @ base.of(pi), tau, rtol=0, atol=1e-11 * np.abs(tau).max())
    # any pi with the same base parameters gives the same torques: K's null space is unidentifiable
    rng = np.random.default_rng(5)
    null = np.linalg.svd(base.K)[2][nb:].T
    other = pi + null @ rng.normal(size=null.shape[1])
    np.testing.assert_allclose(model.regressor(q, qd, qdd) @ other, tau, rtol=0, atol=1e-9 * np.abs(tau).max())


def test_the_armature_is_regrouped_into_the_link_inertia():
    """Khalil and Gautier's choice: the first joint's armature joins the first link's inertia, not the reverse."""
    base = rrr_sym.load("planar2r").base_parameters
    first = [e for e in base.expressions if e.startswith("LZZ_1R = LZZ_1")]
    assert first and "IA_1" in first[0] and not any(n.startswith("IA_1") for n in base.names)


# -- Pinocchio --------------------------------------------------------------------------------------------
pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the independent reference")

#: Our per-link order (M, MX, MY, MZ, LXX, LYY, LZZ, LXY, LYZ, LXZ) as indices of Pinocchio's
#: (m, mc_x, mc_y, mc_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz).
_OURS_IN_PIN = [0, 1, 2, 3, 4, 6, 9, 5, 8, 7]


def _link_map(X, seed):
    """``T`` with ``pi_pin = T pi_ours`` for one link whose frame has placement ``X`` in its joint's frame.

    Ours are about the link frame's origin in its axes, Pinocchio's about the joint frame's; the 10
    parameters transform linearly under a rigid motion, so ``T`` is fitted exactly on 12 random bodies.
    """
    rng = np.random.default_rng(seed)
    ours, theirs = [], []
    for _ in range(12):
        A = rng.normal(size=(3, 3))
        inertia = pin.Inertia(rng.uniform(0.5, 2), rng.normal(size=3), A @ A.T + np.eye(3))
        ours.append(inertia.toDynamicParameters()[_OURS_IN_PIN])
        theirs.append(X.act(inertia).toDynamicParameters())
    return np.linalg.lstsq(np.array(ours), np.array(theirs), rcond=None)[0].T


def _pinocchio_columns(name):
    """The robot file, Pinocchio's model of it and, per joint, the map of our 10 inertial parameters to its 10."""
    data = read_robot(name)
    pmodel, _ = pinocchio_model(data, payload=0.0)
    maps = []
    for k, link in enumerate(data["links"], start=1):
        if data["convention"] == "standard":  # link k's frame: Rz(theta) Tz(d) Tx(a) Rx(alpha) from joint k's
            a, alpha, d, theta = float(link["a"]), angle(link["alpha"]), float(link["d"]), angle(link["theta"])
            X = (pin.SE3(pin.utils.rotate("z", theta), np.zeros(3)) * pin.SE3(np.eye(3), np.array([a, 0, d]))
                 * pin.SE3(pin.utils.rotate("x", alpha), np.zeros(3)))
        else:  # Craig's convention: joint k's frame is link frame k
            X = pin.SE3.Identity()
        maps.append(_link_map(X, k))
    return data, pmodel, maps


def _pinocchio_regressors(name, count, seed):
    """The model, the column maps, ``count`` random states and Pinocchio's regressor at each."""
    _, pmodel, maps = _pinocchio_columns(name)
    pdata = pmodel.createData()
    model = rrr_sym.load(name)
    q, qd, qdd = states(model, count, seed)
    return model, maps, (q, qd, qdd), [pin.computeJointTorqueRegressor(pmodel, pdata, *s) for s in zip(q, qd, qdd)]


def _armature_and_friction(qd, qdd):
    """The columns IA_j, FV_j, FCP_j, FCN_j of every joint (n x 4 n): qdd_j, qd_j, [qd_j > 0], [qd_j < 0] in row j."""
    n = len(qd)
    out = np.zeros((n, 4 * n))
    for j in range(n):
        out[j, 4 * j:4 * j + 4] = [qdd[j], qd[j], qd[j] > 0, qd[j] < 0]
    return out


@pytest.mark.parametrize("name", ROBOTS)
def test_against_pinocchio_regressor(name):
    model, maps, (q, qd, qdd), Ypin = _pinocchio_regressors(name, 8, 6)
    n = model.n
    Y = model.regressor(q, qd, qdd)
    for k in range(len(q)):
        extra = _armature_and_friction(qd[k], qdd[k])
        for j in range(n):
            ours = Y[k][:, PER_JOINT * j:PER_JOINT * j + 10]
            np.testing.assert_allclose(ours, Ypin[k][:, 10 * j:10 * (j + 1)] @ maps[j], rtol=0, atol=1e-10)
            np.testing.assert_array_equal(Y[k][:, PER_JOINT * j + 10:PER_JOINT * (j + 1)], extra[:, 4 * j:4 * j + 4])


@pytest.mark.parametrize("name", ROBOTS)
def test_base_count_is_the_rank_of_pinocchios_regressor(name):
    model, _, (q, qd, qdd), Ypin = _pinocchio_regressors(name, 6 * PER_JOINT, 7)
    rows = [np.hstack([Ypin[k], _armature_and_friction(qd[k], qdd[k])]) for k in range(len(q))]
    W = np.vstack(rows)
    W = W[:, np.linalg.norm(W, axis=0) > 1e-12]
    W = W / np.linalg.norm(W, axis=0)
    s = np.linalg.svd(W, compute_uv=False)
    rank = int(np.sum(s > 1e-9 * s[0]))
    assert len(model.base_parameters.names) == rank


# -- backends, shapes, inputs, derivation ----------------------------------------------------------------
@pytest.mark.slow
def test_backends_agree_and_batches_have_their_shapes():
    compiled = rrr_sym.load("puma560", backend="compiled")
    symbolic = rrr_sym.load("puma560", backend="casadi")
    q, qd, qdd = states(compiled, 5, 8)
    for fname, args in (("regressor", (q, qd, qdd)), ("regressor_sl", (q, qd, qdd, q)), ("regressor_base", (q, qd, qdd))):
        a, b = getattr(compiled, fname)(*args), getattr(symbolic, fname)(*args)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1, np.abs(a).max()))
        one = getattr(compiled, fname)(*(x[0] for x in args))
        assert one.shape == a.shape[1:]
        np.testing.assert_array_equal(one, a[0])
        assert getattr(symbolic, fname)(*(x[:0] for x in args)).shape == (0,) + a.shape[1:]
        assert getattr(compiled, fname)(*(x[:1] for x in args)).shape == (1,) + a.shape[1:]
    np.testing.assert_allclose(compiled.dynamic_parameters(), symbolic.dynamic_parameters(), rtol=1e-15)
    folded = compiled.specialize()
    np.testing.assert_allclose(folded.regressor(q, qd, qdd), compiled.regressor(q, qd, qdd), rtol=0, atol=1e-11)
    np.testing.assert_allclose(folded.dynamic_parameters(), compiled.dynamic_parameters(), rtol=1e-15)


@pytest.mark.parametrize("backend", ["compiled", "casadi"])
def test_bad_inputs_name_the_argument(backend):
    model = rrr_sym.load("rrr", backend=backend)
    with pytest.raises(ValueError, match="regressor: qdd"):
        model.regressor([0, 0, 0], [0, 0, 0], [0, 0])
    with pytest.raises(ValueError, match="regressor_sl: qr_dd"):
        model.regressor_sl([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, np.nan, 0])
    with pytest.raises(ValueError, match="regressor_base: qd"):
        model.regressor_base(np.zeros((4, 3)), np.zeros((3, 3)), np.zeros((4, 3)))


def test_base_parameters_refuse_another_gravity():
    """Which combinations are identifiable depends on the gravity (the SCARA's joint 3 moves along it)."""
    model = rrr_sym.load("scara").with_params(g_z=-9.0)
    with pytest.raises(ValueError, match=r"base parameters: they were found for the robot file's gravity "
                                         r"\(g_x = 0, g_y = 0, g_z = -9.81\), and this model has .*g_z = -9"):
        model.base_parameters
    with pytest.raises(ValueError, match="robot file's gravity"):
        model.regressor_base(np.zeros(4), np.zeros(4), np.zeros(4))
    model.regressor(np.zeros(4), np.ones(4), np.zeros(4))  # the full regressor holds for any gravity


def test_manifest_base_parameters_are_checked(tmp_path):
    folder = tmp_path / "rrr"
    shutil.copytree(GENERATED / "rrr", folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    good = json.loads(json.dumps(manifest))
    manifest["base_parameters"]["K"][0][manifest["base_parameters"]["columns"][0]] = 0.5
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ModelFolderError, match=r"key 'base_parameters'.*row 0.*should hold 1"):
        rrr_sym.load(folder)
    good["base_parameters"]["K"][1] = good["base_parameters"]["K"][1][:-1]
    (folder / "manifest.json").write_text(json.dumps(good))
    with pytest.raises(ModelFolderError, match=r"key 'base_parameters': key 'K': expected \d+ rows of 42"):
        rrr_sym.load(folder)
    missing = json.loads(json.dumps(good))
    del missing["base_parameters"]
    (folder / "manifest.json").write_text(json.dumps(missing))
    with pytest.raises(ModelFolderError, match=r"key 'base_parameters': expected an object with names, columns, K "
                                               r"and expressions, got nothing"):
        rrr_sym.load(folder)
    good["dynamic_parameters"] = good["dynamic_parameters"][:5]
    (folder / "manifest.json").write_text(json.dumps(good))
    with pytest.raises(ModelFolderError, match=r"key 'dynamic_parameters': expected 42 entries named M_1"):
        rrr_sym.load(folder)


@pytest.mark.slow
def test_modified_dh_prismatic_arm(tmp_path):
    """Craig's convention, a prismatic joint, twists of pi/3, friction and a payload: derived here."""
    robot = tmp_path / "mdh_rpr.toml"
    robot.write_text(MODIFIED_RPR)
    result = subprocess.run([sys.executable, "-m", "derive", str(robot), "--out", str(tmp_path), "--quiet"],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    model = rrr_sym.load(tmp_path / "mdh_rpr", backend="casadi")
    q, qd, qdd = states(model, 20, 9)
    tau = model.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(model.regressor(q, qd, qdd) @ model.dynamic_parameters(), tau, rtol=0,
                               atol=1e-12 * np.abs(tau).max())
    base = model.base_parameters
    np.testing.assert_allclose(model.regressor_base(q, qd, qdd) @ base.of(model.dynamic_parameters()), tau, rtol=0,
                               atol=1e-11 * np.abs(tau).max())
    assert [d["unit"] for d in model.manifest["dynamic_parameters"][PER_JOINT + 10:2 * PER_JOINT]] == \
        ["kg", "N s", "N", "N"]


def test_base_parameters_of_checks_pi():
    base = rrr_sym.load("rrr").base_parameters
    with pytest.raises(ValueError, match="BaseParameters.of: pi"):
        base.of(np.zeros(41))
    with pytest.raises(ValueError, match="BaseParameters.of: pi"):
        base.of(np.full(42, np.nan))
