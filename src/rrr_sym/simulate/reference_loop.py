"""The closed loop as a Python loop: for a controller of the user's own, and for the adaptive-step reference.

The same arithmetic as the compiled loop (`rrr_sym.simulate.ClosedLoop`),
sample by sample: the law of each segment as a CasADi function, RK4 (or
SciPy's DOP853 at tight tolerances, ``integrator="adaptive"``) on the
plant's forward dynamics, the metrics' sums by the registry's NumPy form.
"""
from __future__ import annotations

import casadi
import numpy as np
from scipy.integrate import solve_ivp

from ..control import INTEGRAL_CONTROLLERS, REGRESSOR_CONTROLLERS, GainSchedule, control_law, controller_terms, \
    integrate_error, regressor_law
from .checks import check_divergence, check_mass_matrix
from .graph import gain_segments, kept_rows, kept_steps, rk4_step
from .metrics import RunningSums, accumulated
from .position_limits import end_stop
from .result import SimulationResult, joint_types

__all__ = ["python_loop"]


def python_loop(plant, controller_model, trajectory, controller, gains, Ts, substeps, K, limits, noise,
                q0, qd0, integrator, record_every=1, adaptation=None, switching=None,
                position_limits="warn") -> SimulationResult:
    """The same loop in Python: for controllers of the user's own and for the adaptive-step reference.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : str or callable
        A built-in law, or ``f(t, q, qd, q_d, qd_d, qdd_d) -> tau``.
    gains : Gains or GainSchedule
    Ts : float
        The controller period (s).
    substeps : int
        RK4 steps per period.
    K : int
        The last sample (samples k = 0..K).
    limits : bool
        Saturate at the plant's ``tau_max``.
    noise : ndarray, shape (K + 1, 2n), or None
        Measurement noise per sample.
    q0, qd0 : ndarray, shape (n,), or None
        Initial state (None: the reference's).
    integrator : {"rk4", "adaptive"}
    record_every : int
    adaptation : rrr_sym.control.Adaptation, optional
    switching : (ndarray, ndarray), optional
        ``smc``'s resolved reaching gain and boundary layer.
    position_limits : {"warn", "stop", "ignore"}
        Checked by the caller; ``"stop"`` applies the plant's end stops
        (`rrr_sym.simulate.position_limits.end_stop`) after every RK4 step
        (with ``integrator="rk4"`` only: the caller refuses the adaptive one).

    Returns
    -------
    SimulationResult
    """
    n = plant.n
    tau_max = plant.tau_max if limits else np.full(n, np.inf)
    rows = kept_rows(K, record_every)
    t_all = np.arange(K + 1) * Ts
    kept = kept_steps(K, record_every)
    t = kept * Ts
    references = trajectory.evaluate(t_all)
    q = np.array(references[0][0] if q0 is None else q0, dtype=float)
    qd = np.array(references[1][0] if qd0 is None else qd0, dtype=float)
    check_mass_matrix(plant, q, plant.params, "plant")
    if isinstance(controller, str) and controller == "ctc":
        check_mass_matrix(controller_model, q, controller_model.params, "controller_model")
    z = np.zeros(n)
    metrics = RunningSums(n, tau_max, plant.q_limits, stops=position_limits == "stop")
    stop = end_stop(plant) if position_limits == "stop" else None
    last_q = q
    law_info, adapted, pi_a, pi_rows = {}, None, None, None
    segments = gain_segments(gains)
    # each sample's segment of a gain schedule (0 throughout for constant gains)
    starts = np.round(gains.starts / Ts) if isinstance(gains, GainSchedule) else np.zeros(1)
    segment_of = np.searchsorted(starts, np.arange(K + 1), side="right") - 1
    if isinstance(controller, str) and controller in REGRESSOR_CONTROLLERS:
        qs, qds = (casadi.SX.sym(s, n) for s in ("q", "qd"))
        refs = [casadi.SX.sym(s, n) for s in ("q_d", "qd_d", "qdd_d")]
        pi0 = casadi.DM(controller_model.dynamic_parameters())
        switching = None
        if adaptation is not None:
            adapted = adaptation.resolve(controller_model)
            law_info = {"gamma": adapted["gamma"], "pi_plant": plant.dynamic_parameters()[adapted["columns"]]}
            pis = casadi.SX.sym("pi_a", len(adapted["columns"]))
            pi_a = adapted["pi0"][adapted["columns"]].copy()
            pi_rows = np.zeros((rows, len(pi_a)))
        if switching is not None:  # smc's reaching gain and boundary layer (`SlidingMode.resolve`)
            K_s, phi = switching
            law_info = {"smc_gain": K_s, "boundary_layer": phi}
            switching = (casadi.DM(K_s), casadi.DM(phi))
        law_in = [qs, qds, *refs] + ([pis] if adapted is not None else [])
        law_fs = []
        for segment in segments:
            demand_x, ff_x, next_x = regressor_law(
                controller, controller_terms(controller_model, fold=False), qs, qds, refs,
                tuple(casadi.DM(g) for g in (segment.Kp, segment.Kd, segment.Ki)), pi0,
                None if adapted is None else {**adapted, "pi": pis, "gamma": casadi.DM(adapted["gamma"])}, switching,
                Ts)
            law_fs.append(casadi.Function("law", law_in, [demand_x, ff_x] + ([next_x] if adapted is not None else [])))

        def demand_of(k, qm, qdm, ref):
            nonlocal pi_a
            out = law_fs[segment_of[k]](qm, qdm, *ref, *([pi_a] if adapted is not None else []))
            if adapted is not None:
                pi_a = np.array(out[2]).ravel()  # the next sample's
            return np.array(out[0]).ravel(), np.array(out[1]).ravel()
    elif isinstance(controller, str):
        qs, qds, zs = (casadi.SX.sym(s, n) for s in ("q", "qd", "z"))
        refs = [casadi.SX.sym(s, n) for s in ("q_d", "qd_d", "qdd_d")]
        zero = tuple(casadi.DM.zeros(n) for _ in range(3))
        feedforward = control_law(controller, controller_terms(controller_model, fold=False), qs, qds, refs, zs, zero)
        law_fs = [casadi.Function("law", [qs, qds, zs, *refs], [
            control_law(controller, controller_terms(controller_model, fold=False), qs, qds, refs, zs,
                        tuple(casadi.DM(g) for g in (segment.Kp, segment.Kd, segment.Ki))), feedforward])
            for segment in segments]

        def demand_of(k, qm, qdm, ref):
            tau, ff = law_fs[segment_of[k]](qm, qdm, z, *ref)
            return np.array(tau).ravel(), np.array(ff).ravel()
    else:
        def demand_of(k, qm, qdm, ref):
            tau = np.asarray(controller(t_all[k], qm, qdm, *ref), dtype=float).reshape(n)
            return tau, np.zeros(n)
    out = {key: np.zeros((rows, n)) for key in ("q", "qd", "qdd", "tau", "demand", "ff")}
    h = Ts / substeps
    fd = plant.forward_dynamics
    row = 0
    for k in range(K + 1):
        check_divergence(t_all[k:k + 1], q[None], qd[None], first_step=k, plant=plant, p_plant=plant.params,
                          last_q=last_q)
        last_q = q
        ref = [r[k] for r in references]
        qm, qdm = (q, qd) if noise is None else (q + noise[k, :n], qd + noise[k, n:])
        pi_used = pi_a  # the estimate of this sample (adaptive), before demand_of moves it on
        demand, ff = demand_of(k, qm, qdm, ref)
        tau = np.clip(demand, -tau_max, tau_max)
        metrics.add(k, ref[0] - q, tau, demand, qd, q)
        if k == kept[row]:
            out["q"][row], out["qd"][row], out["tau"][row], out["demand"][row] = q, qd, tau, demand
            out["ff"][row], out["qdd"][row] = ff, fd(q, qd, tau)
            if pi_rows is not None:
                pi_rows[row] = pi_used
            row += 1
        if isinstance(controller, str) and controller in INTEGRAL_CONTROLLERS:
            z = integrate_error(z, ref[0] - qm, demand, tau, Ts)
        if k == K:
            break  # the state after the last sample is not part of the result
        if integrator == "rk4":
            for _ in range(substeps):
                q, qd = rk4_step(fd, q, qd, tau, h)
                if stop is not None:
                    q, qd = (np.array(v).ravel() for v in stop(q, qd, plant.params))
        else:
            sol = solve_ivp(lambda _, y: np.concatenate([y[n:], fd(y[:n], y[n:], tau)]), (0.0, Ts),
                            np.concatenate([q, qd]), method="DOP853", rtol=1e-10, atol=1e-12)
            q, qd = sol.y[:n, -1], sol.y[n:, -1]
    q_des, qd_des, qdd_des = (r[kept] for r in references)
    return SimulationResult(
        pi_hat=pi_rows, pi_hat_names=None if adapted is None else adapted["names"],
        t=t, q=out["q"], qd=out["qd"], qdd=out["qdd"], tau=out["tau"], tau_demand=out["demand"],
        q_des=q_des, qd_des=qd_des, qdd_des=qdd_des, tau_max=tau_max, tau_feedforward=out["ff"],
        accumulated=accumulated(metrics.values, K, Ts),
        controller=controller if isinstance(controller, str) else "custom", Kp=gains.Kp, Kd=gains.Kd, Ki=gains.Ki,
        control_rate=1.0 / Ts, integration_step=h,
        gain_starts=gains.starts if isinstance(gains, GainSchedule) else None, robot=plant.name,
        integrator=integrator, record_every=record_every, joint_types=joint_types(plant), backend="python",
        q_limits=plant.q_limits.copy(), position_limits=position_limits, **law_info)
