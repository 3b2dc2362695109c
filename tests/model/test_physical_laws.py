"""Physical laws of the generated CasADi functions at random states."""
from __future__ import annotations

import json

import casadi
import numpy as np
import pytest

from references import GENERATED, evaluate, load_casadi

ROBOTS = ["planar2r", "rrr", "puma560", "scara", "panda"]


def defaults(name):
    manifest = json.loads((GENERATED / name / "manifest.json").read_text())
    return np.array([p["default"] for p in manifest["parameters"]]), manifest["n"]


def states(n, count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)


@pytest.mark.parametrize("name", ROBOTS)
def test_mass_matrix_symmetric_positive_definite(name):
    p, n = defaults(name)
    f = load_casadi(name, "mass_matrix")
    for q, _, _ in states(n, 20, 1):
        M = evaluate(f, q, p)
        assert np.allclose(M, M.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("name", ROBOTS)
def test_mdot_minus_2c_is_skew(name):
    """N = dM/dt - 2C is skew-symmetric; dM/dt by CasADi's exact directional derivative."""
    p, n = defaults(name)
    M_f, C_f = load_casadi(name, "mass_matrix"), load_casadi(name, "coriolis_matrix")
    qs, qds = casadi.SX.sym("q", n), casadi.SX.sym("qd", n)
    Mdot = casadi.Function("Mdot", [qs, qds], [casadi.jtimes(M_f(qs, p), qs, qds)])
    for q, qd, _ in states(n, 10, 2):
        N = np.array(Mdot(q, qd)) - 2 * evaluate(C_f, q, qd, p)
        scale = max(1.0, np.abs(N).max())
        assert np.abs(N + N.T).max() < 1e-12 * scale


@pytest.mark.parametrize("name", ROBOTS)
def test_coriolis_vanishes_at_rest(name):
    p, n = defaults(name)
    C_f = load_casadi(name, "coriolis_matrix")
    for q, _, _ in states(n, 5, 3):
        assert np.abs(evaluate(C_f, q, np.zeros(n), p)).max() == 0.0


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_dynamics_inverts_inverse_dynamics(name):
    p, n = defaults(name)
    ID, FD = load_casadi(name, "inverse_dynamics"), load_casadi(name, "forward_dynamics")
    for q, qd, qdd in states(n, 20, 4):
        tau = evaluate(ID, q, qd, qdd, p)
        assert np.allclose(evaluate(FD, q, qd, tau, p), qdd, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", ROBOTS)
def test_power_balance(name):
    """dE/dt = qd^T (tau - F(qd)) for E = kinetic + potential, along qdd = FD(q, qd, tau)."""
    p, n = defaults(name)
    Ek, Ep = load_casadi(name, "kinetic_energy"), load_casadi(name, "potential_energy")
    FD, Fr = load_casadi(name, "forward_dynamics"), load_casadi(name, "friction")
    qs, qds, qdds = (casadi.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    E = Ek(qs, qds, p) + Ep(qs, p)
    dE = casadi.Function("dE", [qs, qds, qdds], [casadi.jtimes(E, casadi.vertcat(qs, qds), casadi.vertcat(qds, qdds))])
    rng = np.random.default_rng(5)
    for q, qd, _ in states(n, 10, 5):
        tau = rng.uniform(-5, 5, n)
        qdd = evaluate(FD, q, qd, tau, p)
        power = float(qd @ (tau - evaluate(Fr, qd, p)))
        assert abs(float(dE(q, qd, qdd)) - power) < 1e-9 * max(1.0, abs(power))


@pytest.mark.parametrize("name", ROBOTS)
def test_kinetic_energy_is_half_qd_M_qd(name):
    p, n = defaults(name)
    Ek, M_f = load_casadi(name, "kinetic_energy"), load_casadi(name, "mass_matrix")
    for q, qd, _ in states(n, 5, 6):
        assert np.isclose(float(Ek(q, qd, p)), 0.5 * qd @ evaluate(M_f, q, p) @ qd, rtol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_gravity_is_gradient_of_potential(name):
    p, n = defaults(name)
    Ep, G = load_casadi(name, "potential_energy"), load_casadi(name, "gravity")
    qs = casadi.SX.sym("q", n)
    grad = casadi.Function("dV", [qs], [casadi.gradient(Ep(qs, p), qs)])
    for q, _, _ in states(n, 5, 7):
        assert np.allclose(np.array(grad(q)).ravel(), evaluate(G, q, p), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_casadi_functions_have_named_inputs_and_outputs(name):
    manifest = json.loads((GENERATED / name / "manifest.json").read_text())
    for entry in manifest["functions"]:
        f = load_casadi(name, entry["name"])
        assert f.name() == entry["name"]
        assert f.name_in() == [arg["name"] for arg in entry["inputs"]]
        assert f.name_out() == [entry["output"]["name"]]


@pytest.mark.parametrize("name", ROBOTS)
def test_newton_euler_functions_equal_the_lagrangian_form(name):
    """inverse_dynamics and nonlinear_effects (recursive Newton-Euler) equal M qdd + C qd + G + F (Lagrangian)."""
    p, n = defaults(name)
    f = {k: load_casadi(name, k) for k in ("inverse_dynamics", "nonlinear_effects", "mass_matrix",
                                           "coriolis_matrix", "gravity", "friction")}
    p = p.copy()
    p[-4] = 0.37  # a payload, so that it is exercised too
    for q, qd, qdd in states(n, 10, 8):
        h = evaluate(f["coriolis_matrix"], q, qd, p) @ qd + evaluate(f["gravity"], q, p) + evaluate(f["friction"], qd, p)
        tau = evaluate(f["mass_matrix"], q, p) @ qdd + h
        scale = max(1.0, np.abs(tau).max())
        assert np.abs(evaluate(f["nonlinear_effects"], q, qd, p) - h).max() < 1e-11 * scale
        assert np.abs(evaluate(f["inverse_dynamics"], q, qd, qdd, p) - tau).max() < 1e-11 * scale
