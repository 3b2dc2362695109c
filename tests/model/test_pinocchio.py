"""The generated models against Pinocchio, built independently from the same DH tables."""
from __future__ import annotations

import json

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the independent reference")

from references import GENERATED, MODIFIED_RPR, SEVENTHS, evaluate, friction, load_casadi, pinocchio_model, read_robot

TOL = 1e-10


@pytest.mark.parametrize("name", ["rrr", "puma560", "planar2r", "scara", "panda"])
def test_against_pinocchio(name):
    data = read_robot(name)
    model, tool = pinocchio_model(data)
    pdata = model.createData()
    manifest = json.loads((GENERATED / name / "manifest.json").read_text())
    p = np.array([x["default"] for x in manifest["parameters"]])
    f = {k: load_casadi(name, k) for k in ("mass_matrix", "coriolis_matrix", "gravity", "inverse_dynamics",
                                           "forward_dynamics", "tool_pose", "nonlinear_effects")}
    rng = np.random.default_rng(11)
    n = model.nq
    for _ in range(10):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
        M = pin.crba(model, pdata, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(evaluate(f["mass_matrix"], q, p), M, rtol=0, atol=TOL * max(1, abs(M).max()))
        G = pin.computeGeneralizedGravity(model, pdata, q)
        np.testing.assert_allclose(evaluate(f["gravity"], q, p), G, rtol=0, atol=TOL * max(1, abs(G).max()))
        Cqd = pin.nonLinearEffects(model, pdata, q, qd) - G
        ours = evaluate(f["coriolis_matrix"], q, qd, p) @ qd
        np.testing.assert_allclose(ours, Cqd, rtol=0, atol=TOL * max(1, abs(Cqd).max()))
        tau = pin.rnea(model, pdata, q, qd, qdd) + friction(data, qd)
        np.testing.assert_allclose(evaluate(f["inverse_dynamics"], q, qd, qdd, p), tau, rtol=0,
                                   atol=TOL * max(1, abs(tau).max()))
        np.testing.assert_allclose(evaluate(f["forward_dynamics"], q, qd, tau, p), qdd, rtol=0, atol=1e-9)
        pin.forwardKinematics(model, pdata, q)
        T = (pdata.oMi[n] * tool).homogeneous
        np.testing.assert_allclose(evaluate(f["tool_pose"], q, p), T, rtol=0, atol=TOL)




@pytest.mark.slow
@pytest.mark.parametrize("text", [MODIFIED_RPR, SEVENTHS], ids=["mdh_rpr", "sevenths"])
def test_derived_arm_against_pinocchio(tmp_path, text):
    """Craig's convention, a prismatic joint, offsets, off-diagonal inertias, a payload and a tilted gravity;
    and DH angles such as pi/7 whose sines have no closed form (the C source must compile too)."""
    import tomllib

    from derive.__main__ import main as derive_main
    from rrr_sym.model import native as _native
    import references

    data = tomllib.loads(text)
    path = tmp_path / f"{data['name']}.toml"
    path.write_text(text)
    assert derive_main([str(path), "--out", str(tmp_path / "gen"), "--quiet"]) == 0
    model, tool = pinocchio_model(data)
    pdata = model.createData()
    folder = tmp_path / "gen" / data["name"]
    _native.build([folder / f"{data['name']}.c"], f"test-{data['name']}", include_dirs=[folder])
    manifest = json.loads((folder / "manifest.json").read_text())
    p = np.array([x["default"] for x in manifest["parameters"]])
    load = lambda k: __import__("casadi").Function.load(str(folder / "casadi" / f"{k}.casadi"))
    M_f, G_f, ID_f, FD_f, T_f, C_f = (load(k) for k in ("mass_matrix", "gravity", "inverse_dynamics",
                                                         "forward_dynamics", "tool_pose", "coriolis_matrix"))
    rng = np.random.default_rng(12)
    for _ in range(10):
        q, qd, qdd = rng.uniform(-1.5, 1.5, 3), rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)
        M = pin.crba(model, pdata, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(evaluate(M_f, q, p), M, rtol=0, atol=TOL)
        G = pin.computeGeneralizedGravity(model, pdata, q)
        np.testing.assert_allclose(evaluate(G_f, q, p), G, rtol=0, atol=TOL * max(1, abs(G).max()))
        Cqd = pin.nonLinearEffects(model, pdata, q, qd) - G
        np.testing.assert_allclose(evaluate(C_f, q, qd, p) @ qd, Cqd, rtol=0, atol=TOL * max(1, abs(Cqd).max()))
        tau = pin.rnea(model, pdata, q, qd, qdd) + references.friction(data, qd)
        np.testing.assert_allclose(evaluate(ID_f, q, qd, qdd, p), tau, rtol=0, atol=TOL * max(1, abs(tau).max()))
        np.testing.assert_allclose(evaluate(FD_f, q, qd, tau, p), qdd, rtol=0, atol=1e-9)
        pin.forwardKinematics(model, pdata, q)
        np.testing.assert_allclose(evaluate(T_f, q, p), (pdata.oMi[3] * tool).homogeneous, rtol=0, atol=TOL)


def test_payload_parameter_equals_a_point_mass_in_pinocchio():
    """Changing p's payload entry matches Pinocchio with that point mass added at the tool point."""
    data = read_robot("rrr")
    manifest = json.loads((GENERATED / "rrr" / "manifest.json").read_text())
    names = [x["name"] for x in manifest["parameters"]]
    p = np.array([x["default"] for x in manifest["parameters"]])
    p[names.index("payload")] = 0.75
    model, _ = pinocchio_model(data, payload=0.75)
    pdata = model.createData()
    ID = load_casadi("rrr", "inverse_dynamics")
    rng = np.random.default_rng(13)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)
        np.testing.assert_allclose(evaluate(ID, q, qd, qdd, p), pin.rnea(model, pdata, q, qd, qdd), rtol=0, atol=1e-10)
