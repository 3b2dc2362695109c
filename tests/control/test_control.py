"""Controllers: the gains' checks, the control laws against their textbook formulas, scaled models."""
from __future__ import annotations

import inspect
import math

import casadi
import numpy as np
import pytest

from rrr_sym.control import (CONTROLLER_NAMES, CONTROLLERS, Gains, control_law, controller_terms,
                             critically_damped, scaled_inertia)


def test_gains_convert_and_broadcast():
    kp = np.array([100.0, 200.0, 300.0])
    gains = Gains(kp, 20, [1, 2, 3])
    np.testing.assert_array_equal(gains.Kd, [20.0, 20.0, 20.0])
    np.testing.assert_array_equal(gains.Ki, [1.0, 2.0, 3.0])
    assert gains.Ki.dtype == np.float64 and gains.n == 3
    np.testing.assert_array_equal(Gains(kp, kp).Ki, np.zeros(3))
    with pytest.raises(ValueError):
        gains.Kp[0] = 1.0  # read-only
    kp[0] = 5.0  # ... and the caller's array was copied, not frozen
    assert gains.Kp[0] == 100.0
    strided = np.arange(12.0)[::4]  # any stride
    np.testing.assert_array_equal(Gains(strided, strided).Kp, [0.0, 4.0, 8.0])
    assert Gains(5.0, 1.0).n == 1
    full = Gains.for_joints(4, 9.0, [1, 2, 3, 4])
    np.testing.assert_array_equal(full.Kp, np.full(4, 9.0))
    np.testing.assert_array_equal(full.Ki, np.zeros(4))


@pytest.mark.parametrize("call, message", [
    (lambda: Gains(np.ones(3), np.ones(2)), r"^Gains: Kd: expected 3 numbers \(or one for all\), got 2 values$"),
    (lambda: Gains([1.0, 2.0, -3.0], 1.0), r"^Gains: Kp\[2\]: expected a value >= 0, got -3$"),
    (lambda: Gains([1.0, math.nan], 1.0), r"^Gains: Kp: expected finite values, got nan at index 1$"),
    (lambda: Gains([1.0, 2.0], [1.0, math.inf]), r"^Gains: Kd: expected finite values, got inf at index 1$"),
    (lambda: Gains([1.0, 2.0], 1.0, [0.0, 1e400]), r"^Gains: Ki: expected finite values, got inf"),
    (lambda: Gains([1.0, 2.0j], 1.0), r"^Gains: Kp: expected real numbers"),
    (lambda: Gains("100", 1.0), r"^Gains: Kp: expected .*got the string '100'$"),
    (lambda: Gains([True, False], 1.0), r"^Gains: Kp: expected numbers .*got booleans$"),
    (lambda: Gains([[1.0], [2.0, 3.0]], 1.0), r"^Gains: Kp: expected .*ragged"),
    (lambda: Gains(np.ones((2, 3)), 1.0), r"^Gains: Kp: expected one gain per joint, .*got shape \(2, 3\)$"),
    (lambda: Gains([], []), r"^Gains: Kp: expected one gain per joint, shape \(n,\) with n >= 1, got shape \(0,\)$"),
    (lambda: Gains([1.0, 2.0], "x"), r"^Gains: Kd: expected .*got the string 'x'$"),
    (lambda: Gains.for_joints(0, 1.0, 1.0), r"^Gains.for_joints: n: expected an integer >= 1, got 0$"),
    (lambda: Gains.for_joints(2.5, 1.0, 1.0), r"^Gains.for_joints: n: expected an integer, got 2.5$"),
    (lambda: Gains.for_joints(3, [1.0, 2.0], 1.0), r"^Gains.for_joints: Kp: expected 3 numbers .*got 2 values$"),
    (lambda: critically_damped(3, 0.0), r"^critically_damped: omega: expected a value > 0 rad/s, got 0$"),
    (lambda: critically_damped(3, math.nan), r"^critically_damped: omega: expected a finite number, got nan$"),
    (lambda: critically_damped(3, "10"), r"^critically_damped: omega: expected a number, got '10'$"),
    (lambda: control_law("lqr", {}, None, None, (None, None, None), None, (None, None, None)),
     r"^control_law: controller: unknown controller 'lqr': expected one of ctc, pdg, pid, adaptive, smc$"),
    (lambda: control_law(["ctc"], {}, None, None, (None, None, None), None, (None, None, None)),
     r"^control_law: controller: unknown controller \['ctc'\]: expected one of ctc, pdg, pid, adaptive, smc$"),
])
def test_argument_errors(call, message):
    with pytest.raises(ValueError, match=message):
        call()


@pytest.mark.parametrize("factor, message", [
    (0.0, r"^scaled_inertia: factor: expected a value > 0, got 0$"),
    (-1.0, r"^scaled_inertia: factor: expected a value > 0, got -1$"),
    (math.nan, r"^scaled_inertia: factor: expected a finite number, got nan$"),
    (math.inf, r"^scaled_inertia: factor: expected a finite number, got inf$"),
    ("2", r"^scaled_inertia: factor: expected a number, got '2'$"),
    (True, r"^scaled_inertia: factor: expected a number, got True$"),
    (1.7e308, r"^scaled_inertia: factor: 1.7e\+308 makes m1 = inf; expected a factor that keeps every mass and inertia "
            r"finite$"),
])
def test_scaled_inertia_errors(rrr, factor, message):
    with pytest.raises(ValueError, match=message):
        scaled_inertia(rrr, factor)


def test_scaled_inertia_scales_masses_and_inertias_only(rrr):
    scaled = scaled_inertia(rrr, 1.25)
    inertial = {f"m{i}" for i in (1, 2, 3)} | {f"I{i}{ax}" for i in (1, 2, 3)
                                                for ax in ("xx", "yy", "zz", "xy", "yz", "xz")}
    for name in rrr.param_names:
        assert scaled.param(name) == rrr.param(name) * (1.25 if name in inertial else 1.0), name
    # M(q) is linear in the masses and inertia tensors, and the seed arm has no motor inertia or payload:
    # M scales by the factor, and G (linear in the masses; the centres of mass are kept) too
    assert all(rrr.param(name) == 0.0 for name in ("Jm1", "Jm2", "Jm3", "payload"))
    q = np.array([0.3, -0.7, 1.1])
    np.testing.assert_allclose(scaled.mass_matrix(q), 1.25 * rrr.mass_matrix(q), rtol=1e-13)
    np.testing.assert_allclose(scaled.gravity(q), 1.25 * rrr.gravity(q), rtol=1e-13)


def test_critically_damped_gives_a_double_pole_at_minus_omega():
    gains = critically_damped(3, 7.0)
    for kp, kd in zip(gains.Kp, gains.Kd):
        # e'' + Kd e' + Kp e = 0: characteristic roots of s^2 + Kd s + Kp
        np.testing.assert_allclose(np.roots([1.0, kd, kp]), [-7.0, -7.0], atol=1e-6)


def test_control_laws_are_their_textbook_formulas():
    n = 2
    rng = np.random.default_rng(3)
    M = np.array([[2.0, 0.3], [0.3, 1.0]])
    h, G = np.array([0.4, -0.2]), np.array([1.5, 0.7])
    functions = {"mass_matrix": lambda q: casadi.DM(M), "nonlinear_effects": lambda q, qd: casadi.DM(h),
                 "gravity": lambda q: casadi.DM(G)}
    q, qd, q_d, qd_d, qdd_d, z = (rng.uniform(-1, 1, n) for _ in range(6))
    Kp, Kd, Ki = np.array([100.0, 50.0]), np.array([20.0, 10.0]), np.array([5.0, 1.0])
    e, ed = q_d - q, qd_d - qd
    expected = {"ctc": M @ (qdd_d + Kd * ed + Kp * e + Ki * z) + h, "pdg": Kp * e + Kd * ed + G,
                "pid": Kp * e + Kd * ed + Ki * z}
    # Slotine-Li: a regressor whose columns are qr_dd, qr_d, qd and a constant, stacked per joint
    def regressor(q_, qd_, qr_d, qr_dd):
        return casadi.horzcat(casadi.diag(qr_dd), casadi.diag(qr_d), casadi.diag(qd_ * q_), casadi.DM.eye(n))
    functions["regressor_sl"] = regressor
    pi = rng.uniform(0.5, 2.0, 4 * n)
    lam = Kp / Kd
    qr_d, qr_dd = qd_d + lam * e, qdd_d + lam * ed
    s = qd - qr_d
    Y = np.hstack([np.diag(qr_dd), np.diag(qr_d), np.diag(qd * q), np.eye(n)])
    K, phi = np.array([3.0, 2.0]), np.array([0.05, 10.0])
    expected["adaptive"] = Y @ pi - Kd * s
    expected["smc"] = Y @ pi - Kd * s - K * np.clip(s / phi, -1, 1)
    assert expected["adaptive"] == pytest.approx(Kd * ed + Kp * e + Y @ pi)  # -Kd s is PD with Kp = Kd Lambda
    dm = lambda a: casadi.DM(a)
    for controller in CONTROLLERS:
        extra = {"pi": dm(pi)} if controller in ("adaptive", "smc") else {}
        if controller == "smc":
            extra["switching"] = (dm(K), dm(phi))
        tau = control_law(controller, functions, dm(q), dm(qd), (dm(q_d), dm(qd_d), dm(qdd_d)), dm(z),
                          (dm(Kp), dm(Kd), dm(Ki)), **extra)
        np.testing.assert_allclose(np.array(tau).ravel(), expected[controller], rtol=1e-13)


def test_one_vocabulary():
    assert list(inspect.signature(control_law).parameters)[0] == "controller"


def test_controller_terms_refuses_a_non_bool_fold(rrr):
    with pytest.raises(ValueError, match=r"^controller_terms: fold: expected True or False, got 'controller'$"):
        controller_terms(rrr, fold="controller")


def test_one_table_names_the_controllers():
    assert CONTROLLERS == ("ctc", "pdg", "pid", "adaptive", "smc") == tuple(CONTROLLER_NAMES)
    assert CONTROLLER_NAMES["pdg"].title == "PD + gravity compensation" and CONTROLLER_NAMES["pdg"].short == "PD + gravity"
    assert all(name.title and name.short for name in CONTROLLER_NAMES.values())
