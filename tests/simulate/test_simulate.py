"""Closed-loop simulation (`rrr_sym.simulate`) against independent references.

The references are written here, not taken from the library: the closed form
of ``e'' + Kd e' + Kp e = 0``, energy conservation of the passive arm, SciPy's
DOP853 on the model's forward dynamics, a NumPy zero-order-hold + RK4 loop
built on the model's own terms, an equilibrium balance for PD + G and PID,
and metrics computed by hand.

Compiled loops are few (each costs about a second to compile the first time,
later runs load the cached library) and are shared through module fixtures;
their gains, initial states and (``fold=False``) parameters are run-time
inputs, so one compiled loop serves many runs.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rrr_sym.control import Gains, scaled_inertia
from rrr_sym.simulate import ClosedLoop, SimulationDiverged, SimulationResult, simulate
from rrr_sym.trajectory import Quintic

Q_START = np.array([0.0, 0.3, -0.6])
Q_END = np.array([1.2, 0.8, -0.4])
MOVE_T = 2.0      # the reference move
RUN_T = 2.2       # simulated time for the move (s)


# -- independent references ----------------------------------------------------
def error_closed_form(t, e0, v0, Kp, Kd):
    """Solution of ``e'' + Kd e' + Kp e = 0``, ``e(0) = e0``, ``e'(0) = v0``, per joint; shape (N, n)."""
    t = np.asarray(t, dtype=float)
    out = np.empty((t.size, len(Kp)))
    for j, (kp, kd, x0, y0) in enumerate(zip(Kp, Kd, e0, v0)):
        a = kd / 2.0                      # characteristic roots -a +- sqrt(a^2 - kp)
        disc = a * a - kp
        if disc == 0.0:                   # critically damped: (x0 + (y0 + a x0) t) e^{-a t}
            out[:, j] = (x0 + (y0 + a * x0) * t) * np.exp(-a * t)
        elif disc < 0.0:                  # under-damped
            w = math.sqrt(-disc)
            out[:, j] = np.exp(-a * t) * (x0 * np.cos(w * t) + (y0 + a * x0) / w * np.sin(w * t))
        else:                             # over-damped: c1 e^{r1 t} + c2 e^{r2 t}
            s = math.sqrt(disc)
            r1, r2 = -a + s, -a - s
            c1 = (y0 - r2 * x0) / (r1 - r2)
            c2 = (r1 * x0 - y0) / (r1 - r2)
            out[:, j] = c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t)
    return out


def reference_ctc_loop(plant, ctrl, trajectory, Kp, Kd, Ts, substeps, K, tau_max, q0=None, qd0=None):
    """Computed torque with a zero-order hold, in NumPy on the models' own numeric terms.

    Every ``Ts`` the torque ``M^(q) (qdd_d + Kd ed + Kp e) + h^(q, qd)`` is
    computed, clipped, and held while RK4 takes ``substeps`` steps of the
    plant.  Returns (t, q, qd, tau) sampled at ``k Ts``.
    """
    t = np.arange(K + 1) * Ts
    q_des, qd_des, qdd_des = trajectory.evaluate(t)
    q = np.array(q_des[0] if q0 is None else q0, float)
    qd = np.array(qd_des[0] if qd0 is None else qd0, float)
    h = Ts / substeps
    f = lambda q_, qd_, tau_: plant.forward_dynamics(q_, qd_, tau_)  # noqa: E731
    Q, QD, TAU = (np.empty((K + 1, plant.n)) for _ in range(3))
    for k in range(K + 1):
        Q[k], QD[k] = q, qd
        v = qdd_des[k] + Kd * (qd_des[k] - qd) + Kp * (q_des[k] - q)
        tau = np.clip(ctrl.mass_matrix(q) @ v + ctrl.nonlinear_effects(q, qd), -tau_max, tau_max)
        TAU[k] = tau
        for _ in range(substeps):
            k1q, k1v = qd, f(q, qd, tau)
            k2q, k2v = qd + h / 2 * k1v, f(q + h / 2 * k1q, qd + h / 2 * k1v, tau)
            k3q, k3v = qd + h / 2 * k2v, f(q + h / 2 * k2q, qd + h / 2 * k2v, tau)
            k4q, k4v = qd + h * k3v, f(q + h * k3q, qd + h * k3v, tau)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return t, Q, QD, TAU


def dop853(plant, q0, qd0, tau, T, t_eval=None):
    """The plant under a constant torque ``tau`` from (q0, qd0) over [0, T], tight tolerances."""
    n = plant.n
    rhs = lambda _, y: np.concatenate([y[n:], plant.forward_dynamics(y[:n], y[n:], tau)])  # noqa: E731
    sol = solve_ivp(rhs, (0.0, T), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=t_eval)
    assert sol.success
    return sol.y[:n].T, sol.y[n:].T


def overshoot(result, joint):
    """How far the joint went past its setpoint (rad), in the direction it was travelling."""
    e = result.error[:, joint]
    return float(np.max(-e * np.sign(e[0])))


# -- shared models and loops -----------------------------------------------------
@pytest.fixture(scope="module")
def model(rrr):
    """The session's seed arm (tests/conftest.py), under the name these tests give it."""
    return rrr


@pytest.fixture(scope="module")
def move():
    return Quintic(Q_START, Q_END, MOVE_T)


@pytest.fixture(scope="module")
def fine_ctc(model, move):
    """CTC, exact model, 20 kHz controller = integration rate, no limits."""
    return ClosedLoop(model, model, move, "ctc", RUN_T, control_rate=20_000, limits=False)


@pytest.fixture(scope="module")
def ctc_params(model, move):
    """CTC at 1 kHz with the parameters as inputs (payload sweeps without recompiling), no limits."""
    return ClosedLoop(model, model, move, "ctc", RUN_T, control_rate=1000, limits=False, fold=False)


@pytest.fixture(scope="module")
def pdg_params(model, move):
    return ClosedLoop(model, model, move, "pdg", RUN_T, control_rate=1000, limits=False, fold=False)


@pytest.fixture(scope="module")
def payload_plant(model):
    return model.with_params(payload=0.3)


@pytest.fixture(scope="module")
def heavy_controller(model):
    return scaled_inertia(model, 1.2)


@pytest.fixture(scope="module")
def ctc_folded_mismatch(model, move, payload_plant, heavy_controller):
    """CTC with both parameter sets folded in: payload 0.3 kg on the plant, inertia x1.2 in the controller."""
    return ClosedLoop(payload_plant, heavy_controller, move, "ctc", RUN_T, control_rate=1000, limits=False)


# -- 1. exact tracking ------------------------------------------------------------
def test_ctc_exact_model_tracks_to_1e_6_at_20khz(fine_ctc, ctc_params):
    """With the exact model and no initial error, only the zero-order hold leaves an error.

    At 20 kHz and Kp = 2500, Kd = 100 it stays below 1e-6 rad (Kp = 400,
    Kd = 40 leaves 2.6e-6 at 20 kHz and needs about 60 kHz).  The residual is
    the hold's: at 1 kHz it is about 20 times larger (first order in Ts).
    """
    gains = Gains.for_joints(3, 2500.0, 100.0)
    fine = fine_ctc.run(gains)
    assert fine.t[1] - fine.t[0] == pytest.approx(5e-5, rel=1e-12)
    assert np.abs(fine.error).max() < 1e-6
    assert np.isfinite(fine.error).all()
    coarse = ctc_params.run(gains)
    ratio = np.abs(coarse.error).max() / np.abs(fine.error).max()
    assert 10 < ratio < 40, ratio


# -- 2. the error dynamics ----------------------------------------------------------
@pytest.mark.parametrize("velocity_offset", [False, True], ids=["e0", "e0-and-v0"])
def test_ctc_error_follows_linear_second_order_dynamics(model, move, fine_ctc, velocity_offset):
    """Joint 1 critically damped, joint 2 under-damped (zeta 0.25), joint 3 over-damped (zeta 2.5)."""
    Kp = np.array([400.0, 400.0, 400.0])
    Kd = np.array([40.0, 10.0, 100.0])
    offset = np.array([0.05, -0.04, 0.06])
    v_offset = np.array([0.3, -0.2, 0.5]) if velocity_offset else np.zeros(3)
    q_des0, qd_des0, _ = move.evaluate(0.0)
    result = fine_ctc.run(Gains(Kp, Kd), q0=q_des0 + offset, qd0=qd_des0 + v_offset)
    expected = error_closed_form(result.t, -offset, -v_offset, Kp, Kd)   # e = q_des - q
    assert np.abs(result.error - expected).max() < 1e-4
    # the three regimes really differ: the under-damped joint changes sign, the others do not
    assert np.any(np.sign(expected[:, 1]) != np.sign(expected[0, 1]))
    if not velocity_offset:
        assert np.all(np.sign(expected[1:, [0, 2]]) == np.sign(expected[0, [0, 2]]))


# -- 3. the passive arm ---------------------------------------------------------------
@pytest.fixture(scope="module")
def passive(model):
    """tau = 0 exactly: PD + G with zero gains and a controller model without gravity, no limits."""
    q0 = np.array([0.3, 0.5, -0.4])
    hold = Quintic(q0, q0, 1.0)
    result = simulate(model, hold, "pdg", Kp=0.0, Kd=0.0, duration=5.0, control_rate=1000.0,
                      controller_model=model.with_params(g_z=0.0), limits=False, q0=q0, qd0=np.zeros(3))
    return q0, hold, result


def test_passive_arm_conserves_energy(model, passive):
    _, _, result = passive
    assert np.all(result.tau == 0.0) and np.all(result.tau_demand == 0.0)
    kinetic = model.kinetic_energy(result.q, result.qd)
    energy = kinetic + model.potential_energy(result.q)
    assert kinetic.max() > 1.0          # it does swing (peak kinetic energy about 7 J)
    assert np.abs(energy - energy[0]).max() <= 1e-6 * kinetic.max()


def test_passive_arm_matches_dop853(model, passive):
    """RK4 at 1 ms against DOP853 (SciPy, ours) and against the library's adaptive integrator."""
    q0, hold, result = passive
    samples = result.t[:1001]
    q_ref, _ = dop853(model, q0, np.zeros(3), np.zeros(3), 1.0, t_eval=samples)
    assert np.abs(result.q[:1001] - q_ref).max() < 1e-6
    adaptive = simulate(model, hold, "pdg", Kp=0.0, Kd=0.0, duration=1.0, controller_model=model.with_params(g_z=0.0),
                        limits=False, q0=q0, qd0=np.zeros(3), integrator="adaptive", backend="python")
    assert adaptive.integrator == "adaptive"
    assert np.abs(adaptive.q - result.q[:1001]).max() < 1e-6
    assert np.abs(adaptive.q - q_ref).max() < 1e-8


# -- 4. model mismatch ------------------------------------------------------------------
def test_ctc_error_grows_with_plant_payload(model, ctc_params):
    gains = Gains.for_joints(3, 400.0, 40.0)
    errors = [ctc_params.run(gains, p_plant=model.with_params(payload=m).params).max_error for m in (0.0, 0.25, 0.5)]
    for lighter, heavier in zip(errors, errors[1:]):
        assert np.all(heavier > lighter), errors
    assert errors[0].max() < 1e-4 < errors[1].max()


@pytest.mark.slow
def test_pd_gravity_tracks_worse_than_ctc(ctc_params, pdg_params):
    """Same Kp, Kd (100, 10; PD + G at Kd = 40 is unstable at 1 kHz on joint 3, whose inertia is 0.01 kg m^2)."""
    gains = Gains.for_joints(3, 100.0, 10.0)
    ctc = ctc_params.run(gains)
    pdg = pdg_params.run(gains)
    assert np.all(pdg.rms_error > 10 * ctc.rms_error), (pdg.rms_error, ctc.rms_error)


# -- 5. saturation and the controller rate -------------------------------------------
def test_saturation_is_exact_and_limits_off_exceeds(model):
    fast = Quintic(Q_START, Q_END, 0.25)      # peak acceleration 111 rad/s^2 on joint 1
    kw = dict(Kp=400.0, Kd=40.0, duration=0.6)
    sat = simulate(model, fast, "ctc", **kw)
    assert np.array_equal(sat.tau_max, model.tau_max)
    assert np.array_equal(sat.tau, np.clip(sat.tau_demand, -model.tau_max, model.tau_max))
    assert np.all(np.abs(sat.tau) <= model.tau_max)
    over = np.abs(sat.tau_demand) > model.tau_max
    assert over[:, 0].sum() > 50                              # joint 1 saturates for a while
    assert np.array_equal(np.abs(sat.tau[over]), np.broadcast_to(model.tau_max, over.shape)[over])
    assert sat.peak_tau[0] == model.tau_max[0]
    assert sat.time_over_limit[0] == pytest.approx(over[:, 0].sum() * 1e-3, rel=1e-12)
    # the Python loop saturates the same way
    sat_py = simulate(model, fast, "ctc", **kw, backend="python")
    assert np.abs(sat_py.q - sat.q).max() < 1e-12
    assert np.array_equal(sat_py.tau, np.clip(sat_py.tau_demand, -model.tau_max, model.tau_max))
    # without limits the torque is the demand, and exceeds the limit
    free = simulate(model, fast, "ctc", **kw, limits=False, backend="python")
    assert np.all(np.isinf(free.tau_max))
    assert np.array_equal(free.tau, free.tau_demand)
    assert np.abs(free.tau[:, 0]).max() > 1.5 * model.tau_max[0]
    assert np.all(free.time_over_limit == 0)
    assert free.max_error[0] < 0.1 * sat.max_error[0]


@pytest.fixture(scope="module")
def slow_controller(model, move):
    """CTC at 100 Hz over RK4 at 1 ms (10 steps per period)."""
    return simulate(model, move, "ctc", Kp=400.0, Kd=40.0, duration=RUN_T, control_rate=100.0, dt=1e-3)



def test_the_deprecated_info_still_answers_and_warns(slow_controller):
    """``SimulationResult.info`` and ``SimulationResult(info=...)``: `run_info()` by its old keys, with a warning."""
    res = slow_controller
    with pytest.warns(DeprecationWarning, match=r"^SimulationResult\.info is deprecated: read the named attributes"):
        info = res.info
    assert info == res.run_info()
    assert info["controller"] == "ctc" and info["Kp"] == res.Kp.tolist() and info["Kd"] == res.Kd.tolist()
    assert info["control_rate"] == res.control_rate == pytest.approx(100.0)
    assert info["dt"] == res.integration_step == pytest.approx(1e-3)
    rows = {key: getattr(res, key) for key in ("t", "q", "qd", "qdd", "tau", "tau_demand", "q_des", "qd_des",
                                               "qdd_des", "tau_max")}
    with pytest.warns(DeprecationWarning, match=r"^SimulationResult\(info=\.\.\.\) is deprecated"):
        again = SimulationResult(**rows, info=info)
    assert again.run_info() == info and again.integration_step == res.integration_step


def test_controller_rate_is_honoured(model, move, slow_controller):
    res = slow_controller
    assert len(res.t) == 221
    assert np.allclose(np.diff(res.t), 0.01, rtol=0, atol=1e-15)
    assert res.control_rate == pytest.approx(100.0) and res.integration_step == pytest.approx(1e-3)
    # the Python loop and our own NumPy loop, both holding the torque for 10 ms
    py = simulate(model, move, "ctc", Kp=400.0, Kd=40.0, duration=RUN_T, control_rate=100.0, dt=1e-3, backend="python")
    assert np.abs(py.q - res.q).max() < 1e-12 and np.abs(py.qd - res.qd).max() < 1e-11
    _, q_ref, qd_ref, tau_ref = reference_ctc_loop(model, model, move, 400.0, 40.0, 0.01, 10, 220, model.tau_max)
    assert np.abs(q_ref - res.q).max() < 1e-11 and np.abs(tau_ref - res.tau).max() < 1e-9
    # each period is the plant under the constant torque of its sample (DOP853, ours)
    for k in (0, 37, 100, 150, 199):
        q1, qd1 = dop853(model, res.q[k], res.qd[k], res.tau[k], 0.01)
        assert np.abs(q1[-1] - res.q[k + 1]).max() < 1e-10 and np.abs(qd1[-1] - res.qd[k + 1]).max() < 1e-10
    # and the hold matters: updating the torque every 1 ms instead gives a visibly different motion
    _, q_1k, _, _ = reference_ctc_loop(model, model, move, 400.0, 40.0, 1e-3, 1, 2200, model.tau_max)
    assert np.abs(q_1k[::10] - res.q).max() > 1e-4


def test_noise_is_the_same_in_both_loops(model, move, slow_controller):
    kw = dict(Kp=400.0, Kd=40.0, duration=RUN_T, control_rate=100.0, dt=1e-3, noise_std=(1e-4, 1e-3), seed=3)
    noisy = simulate(model, move, "ctc", **kw)
    noisy_py = simulate(model, move, "ctc", **kw, backend="python")
    assert np.abs(noisy.q - noisy_py.q).max() < 1e-12
    assert np.abs(noisy.q - slow_controller.q).max() > 1e-6


@pytest.mark.parametrize("rate, dt", [(100.0, 3e-3), (100.0, 0.02), (1000.0, 3e-4)])
def test_dt_must_divide_the_period(model, move, rate, dt):
    with pytest.raises(ValueError, match="must divide the controller period"):
        simulate(model, move, "ctc", duration=1.0, control_rate=rate, dt=dt)


# -- 6. backends and parameter folding -------------------------------------------------
def test_backends_agree(model, move, payload_plant, heavy_controller, ctc_folded_mismatch):
    """Compiled C, CasADi's VM and the Python loop, with a mismatched plant and controller."""
    gains = Gains.for_joints(3, 400.0, 40.0)
    compiled = ctc_folded_mismatch.run(gains)
    vm = ctc_folded_mismatch.run(gains, compiled=False)
    assert np.abs(vm.q - compiled.q).max() < 1e-12
    kw = dict(Kp=400.0, Kd=40.0, duration=0.5, plant=payload_plant, controller_model=heavy_controller, limits=False)
    short = {backend: simulate(model, move, "ctc", **kw, backend=backend) for backend in ("casadi", "python")}
    for backend, res in short.items():
        assert len(res.t) == 501
        assert np.abs(res.q - compiled.q[:501]).max() < 1e-12, backend
        assert np.abs(res.tau - compiled.tau[:501]).max() < 1e-10, backend


def test_unfolded_parameters_equal_folded_loop(ctc_params, ctc_folded_mismatch, payload_plant, heavy_controller):
    gains = Gains.for_joints(3, 400.0, 40.0)
    unfolded = ctc_params.run(gains, p_plant=payload_plant.params, p_controller=heavy_controller.params)
    folded = ctc_folded_mismatch.run(gains)
    assert np.abs(unfolded.q - folded.q).max() < 1e-12
    assert np.abs(unfolded.tau - folded.tau).max() < 1e-10
    assert unfolded.max_error.max() > 1e-3      # the mismatch is there


# -- 7. divergence ------------------------------------------------------------------------
def _diverge(ctc_params, move):
    q_des0, qd_des0, _ = move.evaluate(0.0)
    with pytest.raises(SimulationDiverged) as info:
        ctc_params.run(Gains.for_joints(3, 1e9, 0.0), q0=q_des0 + 0.01, qd0=qd_des0)
    return info.value


def test_divergence_is_reported(ctc_params, move):
    err = _diverge(ctc_params, move)
    assert isinstance(err, RuntimeError)
    assert err.step >= 1 and 0 <= err.joint < 3
    assert err.time == pytest.approx(err.step * 1e-3, rel=1e-12)
    text = str(err)
    assert f"t = {err.time:.4g} s" in text
    assert f"step {err.step}" in text and f"joint {err.joint + 1}" in text
    assert "smaller step" in text and "lower gains" in text


def test_divergence_python_backend_reports_the_same_place(model, move, ctc_params):
    compiled = _diverge(ctc_params, move)
    q_des0, qd_des0, _ = move.evaluate(0.0)
    with pytest.raises(SimulationDiverged) as info:
        simulate(model, move, "ctc", Kp=1e9, Kd=0.0, duration=0.05, limits=False, q0=q_des0 + 0.01, qd0=qd_des0,
                 backend="python")
    err = info.value
    assert (err.time, err.joint) == (compiled.time, compiled.joint)
    assert err.step == round(err.time / 1e-3) == compiled.step, (
        f"python backend: step {err.step} at t = {err.time} s; compiled: step {compiled.step} at t = {compiled.time} s")


# -- 8. bad input -------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, word", [
    (dict(Kp=-1.0), "Kp"),
    (dict(Kp=[400.0, -1.0, 400.0]), "Kp"),
    (dict(Kd=-1.0), "Kd"),
    (dict(Ki=-0.5), "Ki"),
    (dict(duration=0.0), "duration"),
    (dict(duration=-1.0), "duration"),
    (dict(control_rate=0.0), "control_rate"),
    (dict(control_rate=-10.0), "control_rate"),
    (dict(dt=0.0), "dt"),
    (dict(dt=-1e-3), "dt"),
])
@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_bad_arguments(model, move, kwargs, word, backend):
    args = dict(duration=1.0, **kwargs) if "duration" not in kwargs else kwargs
    with pytest.raises(ValueError, match=word):
        simulate(model, move, "ctc", backend=backend, **args)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_unknown_controller(model, move, backend):
    with pytest.raises(ValueError) as info:
        simulate(model, move, "lqr", duration=1.0, backend=backend)
    assert all(name in str(info.value) for name in ("ctc", "pdg", "pid")) and "lqr" in str(info.value)
    with pytest.raises(ValueError, match="ctc, pdg, pid"):
        ClosedLoop(model, model, move, "lqr")


# -- 9. PID ---------------------------------------------------------------------------------
SETPOINT = np.array([0.4, 0.7, -0.6])


@pytest.fixture(scope="module")
def setpoint_loops(model):
    """PID and PD + G holding a setpoint with 0.5 kg the controllers do not know about (limits on)."""
    plant = model.with_params(payload=0.5)
    hold = Quintic(SETPOINT, SETPOINT, 1.0)
    pid = ClosedLoop(plant, model, hold, "pid", 4.0, 1000.0)
    pdg = ClosedLoop(plant, model, hold, "pdg", 4.0, 1000.0)
    return plant, hold, pid, pdg


@pytest.mark.slow
def test_pid_removes_the_steady_state_error_pdg_leaves(model, setpoint_loops):
    plant, _, pid_loop, pdg_loop = setpoint_loops
    Kp, Kd, Ki = 100.0, 10.0, 200.0
    gains = Gains.for_joints(3, Kp, Kd, Ki)
    pid, pdg = pid_loop.run(gains), pdg_loop.run(Gains.for_joints(3, Kp, Kd))  # pdg has no integral term
    assert np.abs(pid.final_error).max() < 1e-3
    assert np.abs(pdg.final_error).max() > 1e-2
    # PD + G settles where Kp e balances the gravity it does not compensate (the payload's)
    q_f = pdg.q[-1]
    assert np.abs(pdg.qd[-1]).max() < 1e-9
    assert np.allclose(Kp * pdg.final_error, plant.gravity(q_f) - model.gravity(q_f), rtol=0, atol=1e-8)
    # PID's integral holds the whole gravity torque: Ki z = G(q) (z recovered from the demand)
    g_f = plant.gravity(pid.q[-1])
    assert np.allclose(pid.tau_demand[-1], g_f, rtol=0, atol=1e-4)       # at rest: the torque holds gravity
    z = (pid.tau_demand[-1] - Kp * pid.error[-1] - Kd * (pid.qd_des[-1] - pid.qd[-1])) / Ki
    assert np.allclose(Ki * z, g_f, rtol=0, atol=1e-3)


def test_pid_anti_windup(model, setpoint_loops):
    """Joint 1 starts 1 rad off: Kp e = 100 N m against a 10 N m limit saturates it for about 0.13 s."""
    plant, hold, pid_loop, _ = setpoint_loops
    Kp, Kd, Ki, Ts = 100.0, 10.0, 300.0, 1e-3
    q0 = SETPOINT - np.array([1.0, 0.0, 0.0])
    res = pid_loop.run(Gains.for_joints(3, Kp, Kd, Ki), q0=q0, qd0=np.zeros(3))
    assert res.time_over_limit[0] > 0.1
    assert np.abs(res.final_error).max() < 1e-3

    # the integrator is frozen while a joint is saturated in the direction of its error
    z = (res.tau_demand - Kp * res.error - Kd * (res.qd_des - res.qd)) / Ki
    pushing = (res.tau != res.tau_demand) & (np.sign(res.error) == np.sign(res.tau_demand))
    assert pushing[:, 0].sum() > 100
    assert np.abs(np.diff(z, axis=0)[pushing[:-1]]).max() < 1e-12
    free = ~pushing[:-1]
    assert np.allclose(np.diff(z, axis=0)[free], (Ts * res.error[:-1])[free], rtol=0, atol=1e-12)

    # the same law written here, conditional integration included, in the Python loop
    def conditional_pid(t, q, qd, q_d, qd_d, qdd_d, state={"z": np.zeros(3)}):
        e = q_d - q
        demand = Kp * e + Kd * (qd_d - qd) + Ki * state["z"]
        saturated = np.clip(demand, -plant.tau_max, plant.tau_max) != demand
        state["z"] = state["z"] + Ts * e * ~(saturated & (np.sign(e) == np.sign(demand)))
        return demand

    ours = simulate(plant, hold, conditional_pid, duration=1.0, q0=q0, qd0=np.zeros(3))
    assert np.abs(ours.q - res.q[:1001]).max() < 1e-10

    # a naive integrator (always integrating) winds up and overshoots much more
    def naive_pid(t, q, qd, q_d, qd_d, qdd_d, state={"z": np.zeros(3)}):
        e = q_d - q
        demand = Kp * e + Kd * (qd_d - qd) + Ki * state["z"]
        state["z"] = state["z"] + Ts * e
        return demand

    naive = simulate(plant, hold, naive_pid, duration=2.0, q0=q0, qd0=np.zeros(3))
    assert overshoot(res, 0) < 0.15
    assert overshoot(naive, 0) > 2 * overshoot(res, 0), (overshoot(naive, 0), overshoot(res, 0))


def test_pid_python_loop_matches_compiled(setpoint_loops):
    plant, hold, pid_loop, _ = setpoint_loops
    q0 = SETPOINT - np.array([1.0, 0.3, -0.3])
    compiled = pid_loop.run(Gains.for_joints(3, 100.0, 10.0, 300.0), q0=q0, qd0=np.zeros(3))
    py = simulate(plant, hold, "pid", Kp=100.0, Kd=10.0, Ki=300.0, duration=0.5, q0=q0, qd0=np.zeros(3),
                  backend="python")
    assert np.any(py.tau != py.tau_demand)
    assert np.abs(py.q - compiled.q[:501]).max() < 1e-12


# -- 10. metrics ------------------------------------------------------------------------------
def test_metrics_by_hand():
    t = np.array([0.0, 0.1, 0.2, 0.3])
    # errors (q_des - q): joint 1 settles at 0.2, joint 2 at 0.3, joint 3 never, joint 4 from the start
    err = np.array([
        [0.3, 0.002, 0.0, 1e-4],
        [-0.4, -0.0005, 0.0, -1e-4],
        [0.0, 0.002, 0.0, 0.0],
        [0.0, 0.0, 0.5, 1e-3],
    ])
    q_des = np.zeros((4, 4))
    q = q_des - err
    qd = np.array([
        [1.0, 0.0, 2.0, 0.0],
        [-2.0, 1.0, 0.0, 0.0],
        [0.5, -1.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 3.0],
    ])
    tau_max = np.array([1.0, 2.0, 3.0, 4.0])
    demand = np.array([
        [1.5, 2.0, 0.0, 0.0],          # joint 2 exactly at its limit: not over
        [-3.0, -2.5, 1.0, 0.0],
        [0.5, 1.0, 3.5, 0.0],
        [1.0, 0.0, -1.0, 0.0],
    ])
    tau = np.clip(demand, -tau_max, tau_max)
    res = SimulationResult(t=t, q=q, qd=qd, qdd=np.zeros((4, 4)), tau=tau, tau_demand=demand, q_des=q_des,
                           qd_des=np.zeros((4, 4)), qdd_des=np.zeros((4, 4)), tau_max=tau_max, settling_tolerance=1e-3)
    assert np.allclose(res.error, err, rtol=0, atol=1e-15)
    rms = [0.25, math.sqrt(8.25e-6 / 4), 0.25, math.sqrt((2e-8 + 1e-6) / 4)]
    assert np.allclose(res.rms_error, rms, rtol=1e-12, atol=0)
    assert np.allclose(res.max_error, [0.4, 0.002, 0.5, 1e-3], rtol=1e-12, atol=0)
    assert np.allclose(res.final_error, [0.0, 0.0, 0.5, 1e-3], rtol=0, atol=1e-15)
    # tau = clip(demand): rows (1, 2, 0, 0), (-1, -2, 1, 0), (0.5, 1, 3, 0), (1, 0, -1, 0)
    assert np.array_equal(res.peak_tau, [1.0, 2.0, 3.0, 0.0])
    # over: joint 1 at samples 0, 1; joint 2 at 1; joint 3 at 2 -> counts x 0.1 s
    assert np.allclose(res.time_over_limit, [0.2, 0.1, 0.1, 0.0], rtol=1e-12, atol=0)
    settle = res.settling_time
    assert settle[0] == pytest.approx(0.2) and settle[1] == pytest.approx(0.3)
    assert math.isnan(settle[2]) and settle[3] == 0.0
    # sum |tau qd|: sample 0: 1; 1: 2 + 2; 2: 0.25 + 1 + 3; 3: 0 -> 9.25, times 0.1 s
    assert res.energy == pytest.approx(0.925, rel=1e-12)
    m = res.metrics()
    assert m["settling_time"][2] is None and m["settling_time"][0] == pytest.approx(0.2)
    assert m["energy"] == pytest.approx(0.925) and m["settling_tolerance"] == 1e-3
    assert m["peak_tau"] == [1.0, 2.0, 3.0, 0.0]


# -- 11. computed torque with integral action ---------------------------------------------------
DEFAULT_Q0 = np.radians([0.0, 20.0, -40.0])   # the CLI's default move
DEFAULT_QF = np.radians([90.0, 60.0, -30.0])


@pytest.fixture(scope="module")
def ctc_payload_loop(model):
    """CTC on the default move (3 s, 5 s simulated) with 0.5 kg the controller's model does not know about."""
    plant = model.with_params(payload=0.5)
    move = Quintic(DEFAULT_Q0, DEFAULT_QF, 3.0)
    return plant, move, ClosedLoop(plant, model, move, "ctc", 5.0, 1000.0)


def ctc_offset_closed_form(plant, ctrl, q_d, Kp):
    """The CTC steady state at rest: M^(q) Kp e + G^(q) = G(q), q = q_d - e, solved by fixed-point iteration."""
    e = np.zeros(plant.n)
    for _ in range(200):
        q = q_d - e
        e = np.linalg.solve(ctrl.mass_matrix(q), plant.gravity(q) - ctrl.gravity(q)) / Kp
    return e


def test_ctc_integral_removes_the_payload_offset(model, ctc_payload_loop):
    plant, move, loop = ctc_payload_loop
    ctc = loop.run(Gains.for_joints(3, 400.0, 40.0))
    offset = ctc_offset_closed_form(plant, model, DEFAULT_QF, 400.0)
    assert abs(offset[1]) > 0.02 and abs(offset[2]) > 0.3        # a real offset on joints 2 and 3
    np.testing.assert_allclose(ctc.final_error, offset, rtol=0, atol=1e-6)
    ctc_i = loop.run(Gains.for_joints(3, 400.0, 40.0, 1000.0))
    assert np.abs(ctc_i.final_error).max() < 1e-4, ctc_i.final_error
    assert np.all(np.abs(ctc_i.final_error[1:]) < 1e-3 * np.abs(offset[1:]))
    # at rest the integral holds what the model's gravity misses: M^ Ki z = G - G^
    z = ctc_integral(model, ctc_i, 400.0, 40.0, 1000.0)[-1]
    q = ctc_i.q[-1]
    np.testing.assert_allclose(model.mass_matrix(q) @ (1000.0 * z), plant.gravity(q) - model.gravity(q),
                               rtol=0, atol=1e-4)


def ctc_integral(ctrl, result, Kp, Kd, Ki):
    """z at every sample, recovered from the demand: z = (M^-1 (tau_d - h^) - qdd_d - Kd ed - Kp e) / Ki."""
    v = np.linalg.solve(ctrl.mass_matrix(result.q),
                        (result.tau_demand - ctrl.nonlinear_effects(result.q, result.qd))[..., None])[..., 0]
    return (v - result.qdd_des - Kd * (result.qd_des - result.qd) - Kp * result.error) / Ki


def test_ctc_integral_python_loop_matches_compiled_and_ki_zero_is_plain_ctc(model, ctc_payload_loop, move):
    plant, traj, loop = ctc_payload_loop
    q0 = DEFAULT_Q0 + np.array([0.8, -0.2, 0.3])             # far enough off to saturate joint 1 at first
    gains = Gains.for_joints(3, 400.0, 40.0, 1000.0)
    compiled = loop.run(gains, q0=q0)
    py = simulate(plant, traj, "ctc", Kp=400.0, Kd=40.0, Ki=1000.0, duration=0.6, q0=q0, controller_model=model,
                  backend="python")
    assert np.any(py.tau != py.tau_demand)
    assert np.abs(py.q - compiled.q[:601]).max() < 1e-9
    assert np.abs(py.tau_demand - compiled.tau_demand[:601]).max() < 1e-7
    # Ki = 0: exactly the computed torque of the NumPy reference loop (no integral term)
    plain = simulate(model, move, "ctc", Kp=400.0, Kd=40.0, Ki=0.0, duration=RUN_T, limits=False)
    _, q_ref, _, tau_ref = reference_ctc_loop(model, model, move, 400.0, 40.0, 1e-3, 1, len(plain.t) - 1,
                                              np.full(3, np.inf))
    assert np.abs(plain.q - q_ref).max() < 1e-12 and np.abs(plain.tau - tau_ref).max() < 1e-10


def test_ctc_integral_anti_windup(model, ctc_payload_loop):
    """Joint 1 starts 0.8 rad off: the demand is far beyond 10 N m, and z must not wind up meanwhile."""
    plant, traj, loop = ctc_payload_loop
    Kp, Kd, Ki, Ts = 400.0, 40.0, 1000.0, 1e-3
    q0 = DEFAULT_Q0 + np.array([0.8, 0.0, 0.0])
    res = loop.run(Gains.for_joints(3, Kp, Kd, Ki), q0=q0)
    assert res.time_over_limit[0] > 0.05
    z = ctc_integral(model, res, Kp, Kd, Ki)
    pushing = (res.tau != res.tau_demand) & (np.sign(res.error) == np.sign(res.tau_demand))
    assert pushing[:, 0].sum() > 50
    steps = np.diff(z, axis=0)
    assert np.abs(steps[pushing[:-1]]).max() < 1e-9                       # frozen while pushing
    free = ~pushing[:-1]
    np.testing.assert_allclose(steps[free], (Ts * res.error[:-1])[free], rtol=0, atol=1e-9)

    # the same law without the conditional integration, in the Python loop: z winds up
    def naive_ctc_i(t, q, qd, q_d, qd_d, qdd_d, state={"z": np.zeros(3)}):
        e = q_d - q
        v = qdd_d + Kd * (qd_d - qd) + Kp * e + Ki * state["z"]
        state["z"] = state["z"] + Ts * e
        return model.mass_matrix(q) @ v + model.nonlinear_effects(q, qd)

    naive = simulate(plant, traj, naive_ctc_i, duration=2.0, q0=q0)
    z_naive = ctc_integral(model, naive, Kp, Kd, Ki)
    assert np.abs(z_naive[:, 0]).max() > 2 * np.abs(z[:2001, 0]).max(), (np.abs(z_naive[:, 0]).max(), np.abs(z[:, 0]).max())
    assert overshoot(naive, 0) > 2 * overshoot(res, 0), (overshoot(naive, 0), overshoot(res, 0))
    assert np.abs(res.final_error).max() < 1e-4


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_pdg_refuses_an_integral_gain(model, move, backend):
    with pytest.raises(ValueError, match=r"^Ki: pdg has no integral term, so Ki must be 0 \(got 5 for joint 2\); "
                                         r"for integral action use pid or ctc$"):
        simulate(model, move, "pdg", Ki=[0.0, 5.0, 0.0], duration=0.1, backend=backend)


def test_closed_loop_pdg_refuses_an_integral_gain(model, pdg_params):
    with pytest.raises(ValueError, match=r"^gains: Ki: pdg has no integral term, .* use pid or ctc$"):
        pdg_params.run(Gains.for_joints(3, 100.0, 10.0, 1.0))
