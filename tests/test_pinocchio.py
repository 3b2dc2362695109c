"""The generated models against Pinocchio, built independently from the same DH tables."""
from __future__ import annotations

import json

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the independent reference")

from references import GENERATED, evaluate, friction, load_casadi, pinocchio_model, read_robot

TOL = 1e-10


@pytest.mark.parametrize("name", ["rrr", "puma560", "planar2r"])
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
