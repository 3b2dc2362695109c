"""PD-gain optimisation (`rrr_sym.tune`) against references computed here.

The references are independent of the NLP: the LQR gain of a double
integrator (closed form, from the Riccati equation) and SciPy's sampled-data
LQR for the one-joint pendulum under exact computed torque; central finite
differences of the plain simulator's cost for the CasADi gradient; the NumPy
cost of a re-simulation for the NLP's cost; the gravity torque for a request
that cannot be met.

Every distinct structure (robot, controller, move, horizon, rate, schedule)
compiles one scenario loop, cached on disk by the hash of its graph (about
1 s for the rrr arm, less for the pendulum); weights, scenarios, limits and
initial gains are its inputs, so the tests below share few compiles.  The
damping-ratio bound of the natural parametrization is tested on the
pendulum, where the constrained optimum is known too.
"""
from __future__ import annotations

import math
import pathlib

import casadi
import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import minimize_scalar

from references import LIGHT_PENDULUM, ROBOTS, derive_robot
from rrr_sym.control import Gains
from rrr_sym.trajectory import Quintic
from rrr_sym.tune import (DEFAULT_SCENARIOS, GainOnBound, GainProblem, ReferenceBeyondTorque,
                          Scenario, Weights, gains_on_bounds, scenario_cost, torque_at_perfect_tracking, tune_gains)

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

# -- the default rrr task --------------------------------------------------------
Q_START = np.deg2rad([0.0, 20.0, -40.0])
Q_END = np.deg2rad([90.0, 60.0, -30.0])
MOVE_T = 3.0
RUN_T = 3.0


@pytest.fixture(scope="module")
def move():
    return Quintic(Q_START, Q_END, MOVE_T)


@pytest.fixture(scope="module")
def rrr_problem(rrr, move):
    """The default task's NLP (built, not compiled: its cost function runs in CasADi's virtual machine)."""
    return GainProblem(rrr, move, duration=RUN_T, zeta_min=0)   # as `mean_optimal`


@pytest.fixture(scope="module")
def mean_optimal(rrr, move):
    """The default task without the damping floor (its unconstrained optimum; tests/tune/test_trust.py tests the
    default floor)."""
    return tune_gains(rrr, move, duration=RUN_T, verbose=False, zeta_min=0)


# -- the one-joint pendulum with a known optimum ------------------------------

# Set-point q = 0.3 rad held, the plant starting 0.1 rad off it.
PEND_Q = 0.3
PEND_E0 = 0.1
PEND_RATE = 5000.0     # Hz: the sampled-data optimum is then 0.15 % from the continuous one (checked below)
PEND_T = 2.0           # s: 15 times the slowest error time constant 1/(zeta w) = 0.13 s, tail e^-30 of the cost
KP_STAR, KD_STAR = 100.0, 15.0
PEND_Q_W, PEND_W_U = 1.0, 1.0e-4               # Q and the weight w = W M^2 on v = e'' (see below)
PEND_R_W = PEND_W_U * (KD_STAR**2 - 2 * KP_STAR)  # = 25 w, so that Kd* = 15


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    return derive_robot(tmp_path_factory, LIGHT_PENDULUM, "pendulum")


def pendulum_inertia(model):
    M = float(np.ravel(model.mass_matrix([PEND_Q]))[0])
    assert M == pytest.approx(0.02 + 1.0 * 0.25**2, rel=1e-12)          # I_zz + m lc^2, constant
    assert float(np.ravel(model.mass_matrix([PEND_Q + 1.0]))[0]) == pytest.approx(M, rel=1e-12)
    return M


def pendulum_task(model, **problem):
    M = pendulum_inertia(model)
    weights = Weights.for_joints(1, Q=PEND_Q_W, R=PEND_R_W, W=PEND_W_U / M**2)
    return dict(controller="ctc", duration=PEND_T, control_rate=PEND_RATE, weights=weights,
                scenarios=(Scenario("offset", offset=(PEND_E0,)),), **problem)


def lqr_gains(Q, R, w):
    """The LQR gain of the double integrator e'' = v, cost integral (Q e^2 + R e'^2 + w v^2) dt.

    With x = (e, e'), A = [[0, 1], [0, 0]], B = [0, 1]^T and P = [[p11, p12], [p12, p22]],
    the algebraic Riccati equation A^T P + P A - P B B^T P / w + diag(Q, R) = 0 reads
    entry (1,1): Q - p12^2 / w = 0,  (2,2): 2 p12 + R - p22^2 / w = 0,  (1,2): p11 - p12 p22 / w = 0,
    so p12 = sqrt(Q w), p22 = sqrt(w (R + 2 p12)) (P > 0), and v = -K x with
    K = B^T P / w = (p12 / w, p22 / w):  Kp* = sqrt(Q / w),  Kd* = sqrt(R / w + 2 Kp*).
    By the LQR theorem (Kalman 1960; Anderson & Moore, "Optimal Control: Linear
    Quadratic Methods", 1990, ch. 3) this feedback minimises the cost from every
    initial state over all inputs, so over static gains too: any stabilising K
    has cost x0^T P_K x0 >= x0^T P x0.
    """
    Kp = math.sqrt(Q / w)
    return Kp, math.sqrt(R / w + 2 * Kp)


def zoh_double_integrator(Ts):
    Phi = np.array([[1.0, Ts], [0.0, 1.0]])
    Gam = np.array([[Ts**2 / 2], [Ts]])
    return Phi, Gam


def sampled_lqr_gains(Q, R, w, Ts):
    """The optimum of the NLP's own discretisation: torque held over Ts, cost Ts sum_k (Q e_k^2 + R ed_k^2 + w v_k^2)."""
    Phi, Gam = zoh_double_integrator(Ts)
    Rd = np.array([[Ts * w]])
    P = scipy.linalg.solve_discrete_are(Phi, Gam, Ts * np.diag([Q, R]), Rd)
    K = np.linalg.solve(Rd + Gam.T @ P @ Gam, Gam.T @ P @ Phi).ravel()
    return K[0], K[1]


def sampled_cost(Kp, Kd, Q, R, w, Ts, x0):
    """Ts sum_k (x_k^T diag(Q, R) x_k + w v_k^2) over k >= 0 for v_k = -(Kp e_k + Kd ed_k), by a Lyapunov equation."""
    Phi, Gam = zoh_double_integrator(Ts)
    K = np.array([[Kp, Kd]])
    A = Phi - Gam @ K
    assert np.abs(np.linalg.eigvals(A)).max() < 1
    P = scipy.linalg.solve_discrete_lyapunov(A.T, np.diag([Q, R]) + w * K.T @ K)
    return float(Ts * x0 @ P @ x0)


def test_lqr_reference_and_its_discretisation():
    """The closed form solves the Riccati equation, and 5 kHz sampling moves the optimum by under 0.2 %."""
    Kp, Kd = lqr_gains(PEND_Q_W, PEND_R_W, PEND_W_U)
    assert (Kp, Kd) == (pytest.approx(KP_STAR, rel=1e-12), pytest.approx(KD_STAR, rel=1e-12))
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    P = scipy.linalg.solve_continuous_are(A, B, np.diag([PEND_Q_W, PEND_R_W]), np.array([[PEND_W_U]]))
    np.testing.assert_allclose((B.T @ P).ravel() / PEND_W_U, [Kp, Kd], rtol=1e-9)
    Kp_s, Kd_s = sampled_lqr_gains(PEND_Q_W, PEND_R_W, PEND_W_U, 1.0 / PEND_RATE)
    assert abs(Kp_s / KP_STAR - 1) < 2e-3 and abs(Kd_s / KD_STAR - 1) < 2e-3
    # and the sampled-data optimum is a minimum of the sampled cost over static gains
    x0 = np.array([PEND_E0, 0.0])
    best = sampled_cost(Kp_s, Kd_s, PEND_Q_W, PEND_R_W, PEND_W_U, 1.0 / PEND_RATE, x0)
    for dp, dd in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        other = sampled_cost(Kp_s * (1 + 1e-3 * dp), Kd_s * (1 + 1e-3 * dd), PEND_Q_W, PEND_R_W, PEND_W_U,
                             1.0 / PEND_RATE, x0)
        assert other > best


def test_pendulum_gains_match_the_lqr_optimum(pendulum):
    """Exact-model CTC on a pendulum is a double integrator under feedback: IPOPT must find the LQR gain."""
    result = tune_gains(pendulum, Quintic([PEND_Q], [PEND_Q], 1.0), verbose=False, **pendulum_task(pendulum))
    assert result.status in SUCCESS
    Kp, Kd = result.gains.Kp[0], result.gains.Kd[0]
    assert abs(Kp - KP_STAR) / KP_STAR < 0.01, (Kp, KP_STAR)
    assert abs(Kd - KD_STAR) / KD_STAR < 0.01, (Kd, KD_STAR)
    # tighter: the optimum of the NLP's own (sampled) problem
    Kp_s, Kd_s = sampled_lqr_gains(PEND_Q_W, PEND_R_W, PEND_W_U, 1.0 / PEND_RATE)
    assert abs(Kp / Kp_s - 1) < 5e-4 and abs(Kd / Kd_s - 1) < 5e-4, (Kp, Kd, Kp_s, Kd_s)
    # and its cost is the sampled-data LQR cost from (e0, 0) (over a horizon long enough to be infinite)
    lqr = sampled_cost(Kp, Kd, PEND_Q_W, PEND_R_W, PEND_W_U, 1.0 / PEND_RATE, np.array([PEND_E0, 0.0]))
    assert result.cost == pytest.approx(lqr, rel=1e-3)
    assert result.cost < result.initial_cost
    assert result.on_bounds == ()                       # the optimum lies well inside the bounds
    assert result.torque_at_perfect_tracking == 0.0


def test_ipopt_log_prints_the_summary_objective(pendulum, capfd):
    """IPOPT's iteration 0 line shows the initial cost J (not J / J0), and its last the tuned cost."""
    import re

    capfd.readouterr()
    result = tune_gains(pendulum, Quintic([PEND_Q], [PEND_Q], 1.0), verbose=True, **pendulum_task(pendulum))
    log = capfd.readouterr().out
    iterations = re.findall(r"^\s*(\d+)r?\s+([-+0-9.eE]+)\s", log, flags=re.M)
    assert iterations and iterations[0][0] == "0"
    assert float(iterations[0][1]) == pytest.approx(result.initial_cost, rel=1e-6)
    assert float(iterations[-1][1]) == pytest.approx(result.cost, rel=1e-6)
    assert abs(result.initial_cost - 1) > 0.5           # a log of J / J0 (1 at iteration 0) would fail
    unscaled = re.search(r"^Objective\.+:\s+(\S+)\s+(\S+)", log, flags=re.M)
    assert float(unscaled.group(2)) == pytest.approx(result.cost, rel=1e-6)


def test_tight_bounds_are_reported(pendulum):
    """kp_bounds 10..50 below the LQR optimum Kp* = 100: Kp ends on 50, and only Kp does."""
    result = tune_gains(pendulum, Quintic([PEND_Q], [PEND_Q], 1.0), verbose=False,
                        **pendulum_task(pendulum, kp_bounds=(10.0, 50.0)))
    assert result.status in SUCCESS
    assert result.gains.Kp[0] == pytest.approx(50.0, rel=1e-6)
    assert [(h.gain, h.joint, h.side, h.bound) for h in result.on_bounds] == [("Kp", 1, "upper", 50.0)]


@pytest.fixture(scope="module")
def natural_pendulum(pendulum):
    def tune(**problem):
        return tune_gains(pendulum, Quintic([PEND_Q], [PEND_Q], 1.0), verbose=False,
                          **pendulum_task(pendulum, parametrization="natural", **problem))
    return tune


def test_natural_parametrization_finds_the_same_optimum(natural_pendulum):
    """w, z with Kp = w^2, Kd = 2 z w: the LQR optimum (z* = 0.75) is inside zeta_min = 0.7."""
    result = natural_pendulum(zeta_min=0.7)
    assert result.status in SUCCESS
    Kp, Kd = result.gains.Kp, result.gains.Kd
    assert (Kd >= 2 * 0.7 * np.sqrt(Kp) - 1e-6).all()
    assert abs(Kp[0] - KP_STAR) / KP_STAR < 0.01 and abs(Kd[0] - KD_STAR) / KD_STAR < 0.01, (Kp, Kd)


def test_natural_parametrization_with_an_active_damping_bound(natural_pendulum):
    """zeta_min = 0.9 above the LQR's 0.75: the optimum lies on Kd = 2 * 0.9 * sqrt(Kp), at the best w there."""
    zeta = 0.9
    result = natural_pendulum(zeta_min=zeta)
    assert result.status in SUCCESS
    Kp, Kd = result.gains.Kp[0], result.gains.Kd[0]
    assert Kd >= 2 * zeta * math.sqrt(Kp) - 1e-6
    assert Kd == pytest.approx(2 * zeta * math.sqrt(Kp), rel=1e-6)      # the bound is active
    assert [(h.gain, h.side, h.bound) for h in result.on_bounds] == [("zeta", "lower", zeta)]
    Ts, x0 = 1.0 / PEND_RATE, np.array([PEND_E0, 0.0])
    best = minimize_scalar(lambda w: sampled_cost(w * w, 2 * zeta * w, PEND_Q_W, PEND_R_W, PEND_W_U, Ts, x0),
                           bounds=(4.0, 40.0), method="bounded", options={"xatol": 1e-9})
    assert math.sqrt(Kp) == pytest.approx(best.x, rel=1e-3)


def test_natural_parametrization_respects_kd_bounds(natural_pendulum):
    result = natural_pendulum(kd_bounds=(1.0, 10.0))      # the unconstrained optimum has Kd = 15
    assert result.gains.Kd[0] <= 10.0          # clipped into the bound, exactly
    assert result.gains.Kd[0] == pytest.approx(10.0, rel=1e-6)   # and the bound is active
    assert [(h.gain, h.side, h.bound) for h in result.on_bounds] == [("Kd", "upper", 10.0)]


# -- the gradient --------------------------------------------------------------
def test_casadi_gradient_matches_finite_differences_of_the_simulator(rrr, move, rrr_problem):
    problem = rrr_problem
    x0 = problem.x_initial()
    assert x0.shape == (6,)
    np.testing.assert_allclose(x0, 1.0)
    x = casadi.MX.sym("x", x0.size)
    gradient = casadi.Function("gradient", [x], [casadi.jacobian(casadi.sum1(problem.cost_function(x)), x)])
    g = np.array(gradient(x0)).ravel()
    q_ref0, qd_ref0, _ = move.evaluate(0.0)

    def total_cost(xv):
        """sum_s J_s by the plain compiled simulator (no saturation, as in the NLP) and the NumPy cost."""
        Kp, Kd = (np.array(v, dtype=float).ravel() for v in problem.gains_of(xv))
        total = 0.0
        for sc in problem.scenarios:
            result = problem.loop.run(Gains(Kp, Kd), q0=sc.q0(q_ref0), qd0=qd_ref0, p_plant=sc.plant(rrr).params)
            total += scenario_cost(result, problem.weights)
        return total

    assert total_cost(x0) == pytest.approx(problem.costs_at(x0).sum(), rel=1e-12)
    h = 1e-4          # relative (x is scaled to 1 at the initial gains)
    fd = np.array([(total_cost(x0 + h * e) - total_cost(x0 - h * e)) / (2 * h) for e in np.eye(x0.size)])
    assert (g != 0).all()
    np.testing.assert_array_less(np.abs(fd - g) / np.abs(g), 1e-5)


# -- tuning the rrr arm ---------------------------------------------------------
@pytest.mark.slow
def test_tuned_gains_lower_the_cost_within_the_torque_limits(rrr, rrr_problem, mean_optimal):
    result = mean_optimal
    assert result.status in SUCCESS
    assert result.iterations > 0
    assert [s.name for s in result.scenarios] == [s.name for s in DEFAULT_SCENARIOS]
    assert result.cost == pytest.approx(np.mean(result.scenario_costs), rel=1e-15)
    assert result.initial_cost == pytest.approx(np.mean(result.initial_scenario_costs), rel=1e-15)
    assert result.cost < result.initial_cost
    # IPOPT's objective is the summary's: no saturation at either end, so they agree
    assert result.cost_history[0] == pytest.approx(result.initial_cost, rel=1e-9)
    assert result.cost_history[-1] == pytest.approx(result.cost, rel=1e-6)
    gains = result.gains
    assert (gains.Kp >= 10).all() and (gains.Kp <= 2500).all()       # clipped into the bounds, exactly
    assert (gains.Kd >= 1).all() and (gains.Kd <= 100).all()
    for sc, after, before in zip(result.scenarios, result.after, result.before):
        np.testing.assert_array_equal(after.tau_max, rrr.tau_max)    # re-simulated with saturation on
        assert (np.abs(after.tau_demand) <= after.tau_max).all(), sc.name
        np.testing.assert_array_equal(after.tau, after.tau_demand)
        assert after.Kp.tolist() == gains.Kp.tolist()
        assert before.Kp.tolist() == result.initial.Kp.tolist()
    # no saturation, so the NLP's own cost at the solution is the re-simulated one
    x = np.concatenate([gains.Kp, gains.Kd]) / rrr_problem._scale()
    np.testing.assert_allclose(rrr_problem.costs_at(x), result.scenario_costs, rtol=1e-9, atol=0)
    np.testing.assert_allclose(rrr_problem.costs_at(rrr_problem.x_initial()), result.initial_scenario_costs,
                               rtol=1e-9, atol=0)


def numpy_terms(run, weights):
    """Q e^2, R ed^2 and W (tau - tau_ff)^2 summed over the samples, from the run's arrays (not `cost_terms`)."""
    Ts = run.t[1] - run.t[0]
    return (Ts * ((run.q_des - run.q) ** 2 @ weights.Q).sum(), Ts * ((run.qd_des - run.qd) ** 2 @ weights.R).sum(),
            Ts * ((run.tau - run.tau_feedforward) ** 2 @ weights.W).sum())


def test_split_terms_sum_to_the_cost(mean_optimal):
    result = mean_optimal
    weights = Weights.for_joints(3, Q=1.0, R=0.25, W=1e-2)     # every term nonzero, unlike the default weights
    from rrr_sym.tune import cost_terms

    for run in result.after + result.before:
        t = cost_terms(run, weights)
        np.testing.assert_allclose([t.error, t.rate, t.torque], numpy_terms(run, weights), rtol=1e-12)
        assert min(t.error, t.rate, t.torque) > 0
    # the result's own terms, with its (default) weights, re-derived from the re-simulated samples
    default = Weights.for_joints(3)
    for terms, runs, costs in ((result.scenario_terms, result.after, result.scenario_costs),
                               (result.initial_scenario_terms, result.before, result.initial_scenario_costs)):
        for t, run, cost in zip(terms, runs, costs):
            np.testing.assert_allclose([t.error, t.rate, t.torque], numpy_terms(run, default), rtol=1e-12)
            assert t.total == pytest.approx(cost, rel=1e-12)
    for agg, terms, cost in ((result.terms, result.scenario_terms, result.cost),
                             (result.initial_terms, result.initial_scenario_terms, result.initial_cost)):
        assert agg.total == pytest.approx(cost, rel=1e-12)
        assert agg.torque == pytest.approx(np.mean([t.torque for t in terms]), rel=1e-12)
    # the default tune: the error term falls many times over while the torque term sits near its floor
    assert result.terms.error < result.initial_terms.error / 10
    assert result.scenario_torque_at_perfect_tracking[0] == 0.0                       # no payload: the plant is the model
    for t, floor in zip(result.scenario_terms[1:], result.scenario_torque_at_perfect_tracking[1:]):
        assert floor > 0 and abs(t.torque / floor - 1) < 0.05
    assert result.torque_at_perfect_tracking == pytest.approx(np.mean(result.scenario_torque_at_perfect_tracking), rel=1e-12)


def test_gains_on_their_bounds_in_the_default_tune(mean_optimal):
    """The default tune ends with Kp = 2500, the upper bound, on joints 1 and 3: named, with nothing else."""
    hits = {(h.gain, h.joint, h.side) for h in mean_optimal.on_bounds}
    assert {("Kp", 1, "upper"), ("Kp", 3, "upper")} <= hits
    gains = mean_optimal.gains
    for h in mean_optimal.on_bounds:
        value = getattr(gains, h.gain)[h.joint - 1]
        assert h.value == value and abs(value - h.bound) <= 1e-3 * h.bound
    for name, bounds in (("Kp", (10.0, 2500.0)), ("Kd", (1.0, 100.0))):
        for j, v in enumerate(getattr(gains, name)):
            if min(abs(v - b) for b in bounds) > 0.01 * bounds[1]:
                assert (name, j + 1) not in {(h.gain, h.joint) for h in mean_optimal.on_bounds}


def test_gains_on_bounds_tolerance_and_natural_terms():
    hits = gains_on_bounds([2500 * (1 - 1e-4), 2490.0, 10.0], [1.0, 50.0, 100.0], (10.0, 2500.0), (1.0, 100.0))
    assert hits == (GainOnBound("Kp", 1, "upper", 2500 * (1 - 1e-4), 2500.0), GainOnBound("Kp", 3, "lower", 10.0, 10.0),
                    GainOnBound("Kd", 1, "lower", 1.0, 1.0), GainOnBound("Kd", 3, "upper", 100.0, 100.0))
    assert gains_on_bounds([400.0], [40.0], (10.0, 2500.0), (1.0, 100.0)) == ()
    assert gains_on_bounds([0.0], [5.0], (0.0, 100.0), (1.0, 100.0)) == (GainOnBound("Kp", 1, "lower", 0.0, 0.0),)
    # natural: omega = sqrt(Kp) and zeta = Kd / (2 omega) against their own bounds (0.05 and 5 unless zeta_min)
    hits = gains_on_bounds([100.0, 400.0], [1.0, 200.0], (100.0, 2500.0), (1.0, 250.0), "natural")
    assert {(h.gain, h.joint, h.side, h.bound) for h in hits} == {
        ("Kd", 1, "lower", 1.0), ("omega", 1, "lower", 10.0),  # Kp's bound is omega's: reported once
        ("zeta", 1, "lower", 0.05), ("zeta", 2, "upper", 5.0)}
    # gains with zeta_min: the damping constraint Kd >= 2 zeta_min sqrt(Kp), as a bound on zeta
    hits = gains_on_bounds([100.0], [14.0], (10.0, 2500.0), (1.0, 100.0), zeta_min=0.7)
    assert hits == (GainOnBound("zeta", 1, "lower", pytest.approx(0.7), 0.7),)


# -- the torque floor against closed forms ----------------------------------------------------------
@pytest.mark.parametrize("controller, holding", [("ctc", 0.0), ("pdg", 0.0), ("pid", 1.3)])
def test_torque_floor_of_a_scara_payload_is_its_weight(controller, holding, scara):
    """SCARA, posture held: joints 1, 2, 4 turn about vertical axes (no gravity torque); the vertical quill
    (joint 3) carries the payload's weight m g, and with PID (no model) also the 1.3 kg of links 3 and 4."""
    q = np.array([0.3, -0.7, 0.1, 0.5])
    weights = Weights.for_joints(4, W=[0.5, 2.0, 1e-2, 3.0])
    t = np.arange(101) * 1e-3
    m = 0.5
    plant = Scenario("m", payload=m).plant(scara)
    floor = torque_at_perfect_tracking(scara, plant, Quintic(q, q, 1.0), controller, t, weights)
    assert floor == pytest.approx(1e-3 * 101 * 1e-2 * ((m + holding) * 9.81) ** 2, rel=1e-9)


def test_torque_floor_of_an_rrr_payload_is_the_jacobian_transpose_of_its_weight(rrr):
    """Held posture: the payload's weight at the tool point needs tau = J_v(q)^T m (0, 0, 9.81) on each joint."""
    q = np.array([0.4, 0.7, -0.9])
    m = 0.25
    weights = Weights.for_joints(3, W=[1.0, 0.1, 2.0])
    t = np.arange(51) * 2e-3
    tau = rrr.jacobian(q)[:3].T @ np.array([0.0, 0.0, m * 9.81])
    assert abs(tau[0]) < 1e-12 and np.abs(tau[1:]).min() > 0.1   # the base turns about the vertical
    for controller in ("ctc", "pdg"):
        floor = torque_at_perfect_tracking(rrr, Scenario("m", payload=m).plant(rrr), Quintic(q, q, 1.0), controller, t, weights)
        assert floor == pytest.approx(2e-3 * 51 * np.sum(weights.W * tau**2), rel=1e-9)
    assert torque_at_perfect_tracking(rrr, rrr, Quintic(q, q + 0.5, 1.0), "ctc", t, weights) == 0.0


@pytest.mark.slow
def test_worst_case_objective(rrr, move, mean_optimal):
    worst = tune_gains(rrr, move, duration=RUN_T, objective="worst", verbose=False, zeta_min=0)   # as mean_optimal
    assert worst.status in SUCCESS
    assert worst.cost == pytest.approx(max(worst.scenario_costs), rel=1e-15)
    assert worst.cost_history[0] == pytest.approx(worst.initial_cost, rel=1e-9)     # the summary's objective
    assert worst.cost_history[-1] == pytest.approx(worst.cost, rel=1e-6)
    k = int(np.argmax(worst.scenario_costs))
    assert worst.terms == worst.scenario_terms[k] and worst.torque_at_perfect_tracking == worst.scenario_torque_at_perfect_tracking[k]
    assert worst.initial_cost == pytest.approx(max(mean_optimal.initial_scenario_costs), rel=1e-12)
    assert worst.cost < worst.initial_cost
    assert worst.cost <= max(mean_optimal.scenario_costs) * (1 + 1e-6)
    # and the other way round: the mean-optimal gains have the lower mean
    assert mean_optimal.cost <= np.mean(worst.scenario_costs) * (1 + 1e-6)
    for after in worst.after:
        assert (np.abs(after.tau_demand) <= after.tau_max).all()


# -- a request that cannot be met ---------------------------------------------------
@pytest.mark.slow
def test_torque_limit_below_gravity_is_refused_before_any_work(tmp_path_factory, move):
    text = (ROBOTS / "rrr.toml").read_text(encoding="utf-8")
    assert text.count("tau_max = 25.0") == 1 and text.count('name = "rrr"') == 1
    weak = derive_robot(tmp_path_factory, text.replace("tau_max = 25.0", "tau_max = 0.5")
                  .replace('name = "rrr"', 'name = "rrr_weak"'), "rrr_weak")
    np.testing.assert_array_equal(weak.tau_max, [10.0, 0.5, 10.0])
    # the shoulder must hold up the arm: its gravity torque is 4.6 N m at the start, over 5 times its limit
    # all along the move (and any torque demand follows it, as exact-model CTC tracks the reference)
    q = move.evaluate(np.linspace(0.0, MOVE_T, 31))[0]
    assert (np.abs(weak.gravity(q)[:, 1]) > 5 * weak.tau_max[1]).all()
    with pytest.raises(ReferenceBeyondTorque) as info:      # before IPOPT, which ended on an infeasible status
        tune_gains(weak, move, duration=1.0, scenarios=(Scenario("nominal"),), verbose=False)
    exc = info.value
    assert isinstance(exc, ValueError) and exc.gravity and (exc.scenario, exc.joint, exc.time) == ("nominal", 2, 0.0)
    assert exc.torque == pytest.approx(weak.gravity(Q_START)[1], rel=1e-12) and exc.tau_max == 0.5
    assert "against gravity takes" in str(exc) and "on joint 2, more than its limit 0.5 N m" in str(exc)


# -- error paths (no compilation: GainProblem checks its arguments first) ---------------
@pytest.mark.parametrize("change, message", [
    (dict(objective="median"), r"objective: expected one of mean, worst, got 'median'"),
    (dict(parametrization="polar"), r"parametrization: expected one of gains, natural, got 'polar'"),
    (dict(kp_bounds=(100.0, 100.0)), r"kp_bounds: expected 0 <= lower < upper, got \[100, 100\]"),
    (dict(kp_bounds=(500.0, 10.0)), r"kp_bounds: expected 0 <= lower < upper"),
    (dict(kp_bounds=(10.0, float("nan"))), r"kp_bounds: expected finite values, got nan"),
    (dict(kp_bounds=(-1.0, 10.0)), r"kp_bounds\[0\]: expected a value >= 0, got -1"),
    (dict(kp_bounds=(1.0, 2.0, 3.0)), r"kp_bounds: expected 2 numbers, got 3 values"),
    (dict(kd_bounds=(50.0, 5.0)), r"kd_bounds: expected 0 <= lower < upper"),
    (dict(kd_bounds=(1.0, float("inf"))), r"kd_bounds: expected finite values, got inf"),
    (dict(zeta_min=-0.5), r"zeta_min: expected a value >= 0, got -0.5"),
    (dict(zeta_min=float("nan")), r"zeta_min: expected a finite number, got nan"),
    (dict(zeta_min="0.5"), r"zeta_min: expected a number, got '0.5'"),
    (dict(zeta_min=5.0, parametrization="natural"), r"zeta_min: expected a value < 5, got 5"),
    (dict(e_max=0.0), r"e_max\[0\]: expected a value > 0, got 0"),
    (dict(e_max=float("inf")), r"e_max: expected finite values, got inf at index 0"),
    (dict(e_max=[0.1, 0.2]), r"e_max: expected 3 numbers \(or one for all\), got 2 values"),
    (dict(scenarios=()), r"scenarios: expected at least one Scenario, got none"),
    (dict(scenarios=("payload=0.5",)), r"scenarios\[0\]: expected a Scenario, got 'payload=0.5'"),
    (dict(scenarios=(Scenario("two", offset=(0.1, 0.2)),)), r"Scenario 'two': offset: expected 1 or 3 values"),
    (dict(weights=(1.0, 0.0, 0.01)), r"weights: expected a Weights"),
    (dict(weights=Weights.for_joints(2)), r"weights: expected weights for 3 joints, got 2"),
    (dict(Ki=-1.0), r"Ki\[0\]: expected a value >= 0, got -1"),
    (dict(controller="lqr"), r"controller: expected one of ctc, pdg, pid, adaptive, got 'lqr'"),
])
def test_bad_requests_raise_value_error(rrr, move, change, message):
    with pytest.raises(ValueError, match=message):
        GainProblem(rrr, move, **change)
    with pytest.raises(ValueError, match=message):
        tune_gains(rrr, move, verbose=False, **change)


def test_kind_is_not_an_argument_any_more(rrr, move):
    """One vocabulary: the controller is `controller=` (as in simulate), never `kind=`."""
    with pytest.raises(TypeError, match="kind"):
        GainProblem(rrr, move, kind="ctc")


@pytest.mark.parametrize("args, message", [
    (dict(W=-1.0), r"weights: W\[0\]: expected a value >= 0, got -1"),
    (dict(Q=float("nan")), r"weights: Q: expected finite values, got nan"),
    (dict(R="abc"), r"weights: R: expected 3 numbers \(or one for all\), got the string 'abc'"),
    (dict(Q=[1.0, 2.0]), r"weights: Q: expected 3 numbers \(or one for all\), got 2 values"),
    (dict(Q=0.0, R=0.0, W=0.0), r"weights: expected at least one weight > 0 in Q, R or W, got all zero"),
])
def test_bad_weights_raise_value_error(args, message):
    with pytest.raises(ValueError, match=message):
        Weights.for_joints(3, **args)


@pytest.mark.parametrize("args, message", [
    (dict(payload=float("nan")), r"Scenario 's': payload: expected a finite number, got nan"),
    (dict(payload=-0.5), r"Scenario 's': payload: expected a value >= 0 kg, got -0.5"),
    (dict(payload=True), r"Scenario 's': payload: expected a number, got True"),
    (dict(mass_error=-1.0), r"Scenario 's': mass_error: expected a value > -1, got -1"),
    (dict(mass_error=float("inf")), r"Scenario 's': mass_error: expected a finite number, got inf"),
    (dict(offset=(0.1, float("nan"))), r"Scenario 's': offset: expected finite values, got nan at index 1"),
    (dict(offset="abc"), r"Scenario 's': offset: expected 1 numbers, got the string 'abc'"),
])
def test_bad_scenarios_raise_value_error(args, message):
    with pytest.raises(ValueError, match=message):
        Scenario("s", **args)


@pytest.mark.parametrize("args, message", [
    (dict(max_iter=0), r"max_iter: expected an integer >= 1"),
    (dict(max_iter=2.5), r"max_iter: expected an integer, got 2.5"),
    (dict(verbose="no"), r"verbose: expected True or False, got 'no'"),
])
def test_bad_tune_arguments_raise_before_any_work(rrr, move, args, message):
    with pytest.raises(ValueError, match=message):
        tune_gains(rrr, move, **args)


# -- Ctrl-C ----------------------------------------------------------------------------------------
def test_stop_callback_ends_ipopt_as_user_requested_stop():
    """The iteration callback `tune_gains` hands IPOPT: once the event is set, IPOPT stops at its next iteration."""
    import threading

    import casadi

    from rrr_sym._core.ipopt import StopWhenInterrupted

    x = casadi.MX.sym("x", 2)
    event = threading.Event()
    stop = StopWhenInterrupted(event, 2, 1)
    nlp = {"x": x, "f": (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, "g": x[0] + x[1]}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "iteration_callback": stop}
    solver = casadi.nlpsol("rosenbrock", "ipopt", nlp, opts)
    solver(x0=[-1.2, 1.0], ubg=10.0)
    assert solver.stats()["return_status"] == "Solve_Succeeded"      # the event unset: no effect
    event.set()
    solver(x0=[-1.2, 1.0], ubg=10.0)
    assert solver.stats()["return_status"] == "User_Requested_Stop"
    assert solver.stats()["iter_count"] == 0


def test_ctrl_c_during_ipopt_raises_keyboard_interrupt_not_optimization_failed(rrr, move, monkeypatch):
    """SIGINT while the solver runs: KeyboardInterrupt (whatever status IPOPT returns), the handler restored."""
    import signal

    class Interrupted:
        def __call__(self, **kwargs):
            signal.raise_signal(signal.SIGINT)   # as Ctrl-C in the middle of IPOPT's iterations
            return {"x": kwargs["x0"]}

        def stats(self):
            return {"return_status": "User_Requested_Stop", "iter_count": 7}

    monkeypatch.setattr(GainProblem, "solver", lambda self, max_iter=100, verbose=True: (Interrupted(), 1.0))
    monkeypatch.setattr(GainProblem, "scale", 1.0, raising=False)
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt, match="interrupted after 7 IPOPT iterations"):
        tune_gains(rrr, move, duration=0.05, scenarios=(Scenario("nominal"),), verbose=False)
    assert signal.getsignal(signal.SIGINT) is before


# -- stability caps, clipped and refused initial gains, bounds reported once ------------------------------

def test_stability_caps_against_the_inverse_mass_matrix(rrr, move):
    """STABILITY_MARGIN * 2 / (Ts max_t (M^-1)_jj), M^-1 by numpy's inverse over the samples and both plants."""
    from rrr_sym.tune import STABILITY_MARGIN, stability_caps

    t = np.linspace(0.0, 3.0, 301)
    plants = [rrr, Scenario("p", payload=0.5).plant(rrr)]
    caps = stability_caps(rrr, move, "pdg", 500.0, t, plants)
    q = move.evaluate(t)[0]
    worst = np.max([np.diagonal(np.linalg.inv(p.mass_matrix(q)), axis1=1, axis2=2).max(axis=0) for p in plants],
                   axis=0)
    assert caps == pytest.approx(STABILITY_MARGIN * 2 * 500.0 / worst, rel=1e-12)
    # computed torque with an exact model: g = 1, the double integrator's bound 2 / Ts
    assert stability_caps(rrr, move, "ctc", 1000.0, t) == pytest.approx([STABILITY_MARGIN * 2000.0] * 3, rel=1e-9)
    # the bound is the decoupled loop's: a brute-force run of z'' = -Kd Ts g z' (ZOH) grows just above it
    g, Ts = worst[2], 1 / 500.0
    for factor, grows in ((0.99, False), (1.01, True)):
        Kd = factor * 2 / (Ts * g)
        x, v = 0.0, 1.0
        for _ in range(2000):
            u = -Kd * v - 1e-9 * x
            x, v = x + Ts * v + Ts**2 / 2 * g * u, v + Ts * g * u
        assert (abs(v) > 1.0) == grows


def test_initial_gains_outside_the_bounds_are_clipped_and_unstable_ones_refused(rrr, move):
    from rrr_sym.control import Gains, default_gains
    from rrr_sym.tune import GainProblem, UnstableInitialGains

    prob = GainProblem(rrr, move, controller="ctc", duration=0.05, scenarios=(Scenario("a"),),
                       kp_bounds=(10.0, 300.0))
    assert prob.initial.Kp.tolist() == [300.0] * 3 and prob.initial.Kd.tolist() == [40.0] * 3
    assert [c.message for c in prob.clipped] == [f"initial Kp 400 of joint {j} clipped to the bound 300"
                                                 for j in (1, 2, 3)]
    with pytest.raises(UnstableInitialGains, match=r"initial: the initial gains Kp \[400.0, 400.0, 400.0\], Kd "
                                                   r"\[40.0, 40.0, 40.0\] make the sampled loop unstable: joint 3: Kd = 40"):
        GainProblem(rrr, move, controller="pdg", duration=0.05, scenarios=(Scenario("a"),),
                    initial=Gains.for_joints(3, 400.0, 40.0))
    prob = GainProblem(rrr, move, controller="pdg", duration=0.05, scenarios=(Scenario("a"),))
    # the robot's pdg default, clipped into the bounds only (it is stable: no stability cap)
    expected = default_gains("pdg", rrr, move, 0.05)
    assert prob.initial.Kp.tolist() == pytest.approx(np.clip(expected.Kp, *prob.kp_bounds).tolist())
    assert prob.initial.Kd.tolist() == pytest.approx(np.clip(expected.Kd, *prob.kd_bounds).tolist())
    assert not any("stability cap" in c.message for c in prob.clipped)
    prob = GainProblem(rrr, move, controller="pdg", duration=0.05, scenarios=(Scenario("a"),),
                       initial=Gains.for_joints(3, 100.0, 8.0))
    # Kd of joint 3 clipped to its stability cap
    assert prob.initial.Kp.tolist() == [100.0] * 3 and prob.initial.Kd.tolist()[:2] == [8.0] * 2
    assert prob.initial.Kd[2] == prob.kd_caps[2] and "clipped to the discrete-time stability cap" in prob.clipped[-1].message
    assert prob.kd_caps[2] < 10 < prob.kd_caps[0] <= 100.0   # joint 3 capped well below joint 1, within kd_bounds


def test_natural_parametrization_reports_a_gain_once():
    from rrr_sym.tune import gains_on_bounds

    hits = gains_on_bounds([2500.0, 100.0], [50.0, 10.0], (10.0, 2500.0), (1.0, 100.0), "natural")
    assert [(h.gain, h.joint, h.side) for h in hits] == [("omega", 1, "upper")]
    hits = gains_on_bounds([100.0], [7.8], (10.0, 2500.0), (1.0, 100.0), kd_caps=[7.8])
    assert [(h.gain, h.side, h.reason, h.bound) for h in hits] == [("Kd", "upper", "stability", 7.8)]
    hits = gains_on_bounds([1000.0], [1.0], (10.0, 2500.0), (1.0, 100.0), Ts=1e-3)   # Kp Ts = 0.5 * 2 Kd
    assert ("Kp", "upper", "stability") in [(h.gain, h.side, h.reason) for h in hits]


def test_optimization_failed_shows_the_gains_of_the_last_iterate():
    from rrr_sym.tune import OptimizationFailed

    exc = OptimizationFailed("Maximum_Iterations_Exceeded", 1, [0.626, 1.003], gains=([250.4, 300.0], [12.0, 8.0]))
    assert str(exc).endswith("gains of the last iterate: Kp [250.4, 300.0], Kd [12.0, 8.0]")
    assert "0.626" not in str(exc)
    # a schedule's last iterate: one row of Kp and Kd per segment, not 2 n K flat numbers
    exc = OptimizationFailed("Maximum_Iterations_Exceeded", 3, np.ones(8), segments=2,
                             gains=([250.4, 300.0, 260.0, 310.0], [12.0, 8.0, 13.0, 9.0]))
    assert str(exc).endswith("gains of the last iterate: segment 1: Kp [250.4, 300.0], Kd [12.0, 8.0]; "
                             "segment 2: Kp [260.0, 310.0], Kd [13.0, 9.0]")


# -- the compiled tuning problem: runtime values never recompile ----------------------------------------
def cache_files(folder):
    return {p.name: p.stat().st_mtime_ns for p in pathlib.Path(folder).rglob("*") if p.is_file()}


def test_other_weights_scenarios_and_limits_reuse_the_compiled_loop(pendulum, tmp_path, monkeypatch):
    """A fresh cache: the first tuning compiles (and says so); then other weights, scenarios, bounds, limits
    and initial gains compile nothing (no note, no compile time, the cache's files untouched), and each
    result is the optimum of its own values (the sampled LQR of the new weights)."""
    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path / "cache"))
    move = Quintic([PEND_Q], [PEND_Q], 1.0)
    first = tune_gains(pendulum, move, verbose=False, **pendulum_task(pendulum))
    assert first.compile_time > 0 and first.compile_note.startswith("compiling the tuning problem (first run")
    assert "pendulum, ctc, 2 s at 5000 Hz" in first.compile_note
    files = cache_files(tmp_path / "cache")
    assert any("pendulum-tune" in name for name in files)
    M = pendulum_inertia(pendulum)
    Q, R, w = 4.0, 2.0e-4 * (20.0**2 - 2 * 200.0), 1.0e-4     # the LQR of these: Kp* = 200, Kd* = 20
    assert lqr_gains(Q, R, w) == (pytest.approx(200.0), pytest.approx(20.0))
    changes = [dict(weights=Weights.for_joints(1, Q=Q, R=R, W=w / M**2)),
               dict(scenarios=(Scenario("other offset", offset=(-0.05,), payload=0.1),)),
               dict(e_max=0.2, zeta_min=0.5, kp_bounds=(5.0, 3000.0), initial=Gains([150.0], [12.0]))]
    results = []
    for change in changes:
        task = pendulum_task(pendulum)
        task.update(change)
        result = tune_gains(pendulum, move, verbose=False, **task)
        assert result.compile_time == 0.0 and result.compile_note == "", change
        assert cache_files(tmp_path / "cache") == files, change
        results.append(result)
    Kp_s, Kd_s = sampled_lqr_gains(Q, R, w, 1.0 / PEND_RATE)
    assert abs(results[0].gains.Kp[0] / Kp_s - 1) < 5e-4 and abs(results[0].gains.Kd[0] / Kd_s - 1) < 5e-4
    # a payload on the pendulum: its cost is no longer the double integrator's, and the gains move
    assert results[1].cost != pytest.approx(first.cost, rel=1e-3)
    assert results[2].initial.Kp[0] == 150.0 and results[2].status in SUCCESS


def test_scenario_loop_values_and_derivatives_against_the_simulator(rrr):
    """The compiled scenario loop's J and aggregates against NumPy of the plain simulator's samples, and its
    derivatives in the six gains against central differences of those (a short move with torques near the limits)."""
    from scipy.special import logsumexp

    from rrr_sym.tune.scenario_loop import KS_RHO, ScenarioLoop
    from rrr_sym.simulate import ClosedLoop

    move = Quintic(Q_START, Q_END, 0.4)
    loop = ClosedLoop(rrr, rrr, move, "ctc", 0.4, 1000.0, limits=False, fold="controller", noise=False)
    scenario = ScenarioLoop(loop)
    assert scenario.method == "sensitivity"
    compiled = scenario.compiled()
    weights = Weights.for_joints(3, Q=[1.0, 2.0, 0.5], R=0.1, W=[1e-2, 2e-2, 5e-3])
    p = Scenario("p", payload=0.3).plant(rrr).params
    q0 = move.evaluate(0.0)[0] + [0.02, -0.01, 0.03]
    e_max = np.array([0.05, 0.04, 0.06])
    Kp, Kd = np.array([300.0, 500.0, 200.0]), np.array([30.0, 45.0, 25.0])

    def inputs(kp, kd):
        return [q0, np.zeros(3), kp, kd, np.zeros(3), p, weights.Q, weights.R, weights.W, 1 / rrr.tau_max, 1 / e_max]

    def reference(kp, kd):
        run = loop.run(Gains(kp, kd), q0=q0, qd0=np.zeros(3), p_plant=p)
        ratios = [(run.tau / rrr.tau_max) ** 2 - 1, (run.error / e_max) ** 2 - 1]
        return np.concatenate([[scenario_cost(run, weights)], *(logsumexp(KS_RHO * r, axis=0) / KS_RHO for r in ratios)])

    y, dy, step = scenario.evaluate(inputs(Kp, Kd), compiled)
    assert step == -1
    np.testing.assert_allclose(y, reference(Kp, Kd), rtol=1e-12, atol=1e-13)
    assert np.ptp(y[1:4]) > 0.05 and y[1:4].max() > -0.9       # the torque aggregates differ and are not idle
    h = 1e-5
    for i in range(6):
        step_kp, step_kd = np.zeros(3), np.zeros(3)
        (step_kp if i < 3 else step_kd)[i % 3] = h * (Kp if i < 3 else Kd)[i % 3]
        fd = (reference(Kp + step_kp, Kd + step_kd) - reference(Kp - step_kp, Kd - step_kd)) / (2 * h * (Kp if i < 3 else Kd)[i % 3])
        np.testing.assert_allclose(dy[:, i], fd, rtol=2e-5, atol=1e-7 * np.abs(fd).max())


# -- gain schedules -------------------------------------------------------------------------------------
@pytest.mark.slow
def test_schedule_of_one_segment_and_strong_smoothing_reproduce_constant_gains(pendulum):
    """K = 1 is the constant tuning; K = 2 with a smoothness weight of 1e4 forces the segments together onto
    the constant optimum (the sampled LQR), at its cost."""
    from rrr_sym.control import GainSchedule

    move = Quintic([PEND_Q], [PEND_Q], 1.0)
    constant = tune_gains(pendulum, move, verbose=False, **pendulum_task(pendulum))
    one = tune_gains(pendulum, move, verbose=False, **pendulum_task(pendulum, schedule=1))
    assert isinstance(one.gains, Gains) and one.gains == constant.gains and one.cost == constant.cost
    two = tune_gains(pendulum, move, verbose=False, **pendulum_task(pendulum, schedule=2, smoothness=1e4))
    assert two.status in SUCCESS
    assert isinstance(two.gains, GainSchedule) and two.gains.Kp.shape == (2, 1)
    np.testing.assert_allclose(two.gains.starts, [0.0, 5001 / PEND_RATE])   # ceil(10001 / 2) samples
    Kp_s, Kd_s = sampled_lqr_gains(PEND_Q_W, PEND_R_W, PEND_W_U, 1.0 / PEND_RATE)
    np.testing.assert_allclose(two.gains.Kp[:, 0], Kp_s, rtol=2e-3)
    np.testing.assert_allclose(two.gains.Kd[:, 0], Kd_s, rtol=2e-3)
    assert two.cost == pytest.approx(constant.cost, rel=1e-5)
    assert two.after[0].gain_starts.tolist() == two.gains.starts.tolist()   # re-simulated with the schedule


def test_schedule_without_smoothing_is_no_worse_and_reverse_derivatives_hold(pendulum):
    """A pendulum moved with a payload its model lacks: K = 4 (8 gains, the loop's derivatives by reverse
    mode) with no smoothing penalty ends below the constant gains' cost, and the derivative of J in every
    segment's gains matches central differences of the plain scheduled simulator's cost."""
    from rrr_sym.control import GainSchedule
    from rrr_sym.simulate import ClosedLoop

    move = Quintic([PEND_Q], [PEND_Q + 0.8], 0.5)
    scenario = Scenario("payload", payload=0.3)
    task = dict(controller="ctc", duration=0.5, control_rate=1000.0, scenarios=(scenario,),
                weights=Weights.for_joints(1, Q=1.0, R=0.0, W=1e-4))
    constant = tune_gains(pendulum, move, verbose=False, **task)
    four = tune_gains(pendulum, move, verbose=False, schedule=4, smoothness=0.0, **task)
    assert four.status in SUCCESS and four.cost < constant.cost * (1 - 1e-3)
    problem = GainProblem(pendulum, move, schedule=4, smoothness=0.0, **task)
    assert problem.scenario_loop.method == "reverse"
    plain = ClosedLoop(pendulum, pendulum, move, "ctc", 0.5, 1000.0, limits=False, fold="controller", noise=False,
                       segments=4)
    z = np.array([900.0, 1200.0, 600.0, 1500.0, 54.0, 61.0, 46.0, 79.0])
    starts = GainSchedule.equal_starts(4, plain.K, plain.Ts)

    def cost(zv):
        run = plain.run(GainSchedule(zv[:4, None], zv[4:, None], 0.0, starts), p_plant=scenario.plant(pendulum).params)
        return scenario_cost(run, problem.weights)

    problem._compile(False)
    assert problem._evaluator.values(z)[0, 0] == pytest.approx(cost(z), rel=1e-12)
    # the plain simulator's cost of a schedule row, as the NLP's loop has it
    assert problem.simulated_costs(z[:4], z[4:])[0] == pytest.approx(cost(z), rel=1e-12)
    # started from the constant optimum, the schedule's IPOPT counts both solves' iterations
    assert four.iterations > constant.iterations and four.cost_history[:len(constant.cost_history)] == \
        constant.cost_history
    gradient = problem._evaluator.jacobian(z)[0]
    h = 1e-5
    fd = np.array([(cost(z + h * z[i] * e) - cost(z - h * z[i] * e)) / (2 * h * z[i]) for i, e in enumerate(np.eye(8))])
    np.testing.assert_allclose(gradient, fd, rtol=1e-5)


@pytest.mark.parametrize("change, message", [
    (dict(schedule=0), r"schedule: expected an integer >= 1 and <= 64, got 0"),
    (dict(schedule=2.5), r"schedule: expected an integer, got 2.5"),
    (dict(schedule=10**6), r"schedule: expected an integer >= 1 and <= 64, got 1000000"),
    (dict(schedule=12, duration=0.01), r"schedule: 12 segments over the 11 controller samples of 0.01 s at 1000 Hz "
                                       r"leave segments without a sample; expected at most 11 segments"),
    (dict(smoothness=float("nan")), r"smoothness: expected a finite number, got nan"),
    (dict(smoothness=1e300), r"smoothness: expected a value <= 1e\+06, got 1e\+300"),
    (dict(smoothness=-1.0), r"smoothness: expected a value >= 0, got -1"),
    (dict(smoothness="a"), r"smoothness: expected a number, got 'a'"),
    (dict(threads=0), r"threads: expected an integer >= 1 and <= 64, got 0"),
    (dict(derivatives="adjoint"), r"derivatives: expected one of sensitivity, forward, reverse, got 'adjoint'"),
])
def test_bad_schedule_options_raise_value_error(rrr, move, change, message):
    with pytest.raises(ValueError, match=message):
        GainProblem(rrr, move, **change)
