"""Closed-loop simulation: a trajectory, a controller at its own sample rate, and the plant.

>>> import rrr_sym
>>> from rrr_sym.trajectory import Quintic
>>> model = rrr_sym.load("rrr")
>>> traj = Quintic([0, 0.3, -0.6], [1.2, 0.8, -0.4], duration=2.0)
>>> result = rrr_sym.simulate.simulate(model, traj, "ctc", Kp=400, Kd=40, duration=3.0)   # doctest: +SKIP

The loop, every controller period ``Ts`` (``t_k = k Ts``)::

    q_m, qd_m = q + noise_q, qd + noise_qd                (measurement)
    tau_k = sat(controller(t_k, q_m, qd_m, q_d(t_k), ...)) (held for Ts: zero-order hold)
    (q, qd) <- RK4 over Ts in `substeps` steps of the plant  qdd = FD_plant(q, qd, tau_k)

The plant and the controller have separate parameter sets: a payload put on
the plant only, or a controller model whose masses are off, shows how
computed-torque control degrades when the model is wrong.

The fast path builds this whole loop (trajectory, controller, plant, RK4,
over all periods) as one CasADi function, ``mapaccum`` over the periods,
compiles it to C once (cached by the hash of its code) and runs it in one
call.  ``backend="python"`` runs the same arithmetic as a Python loop (and is
what a controller of a user's own, a plain callable, runs in);
``integrator="adaptive"`` integrates each period with SciPy's DOP853 at tight
tolerances instead of RK4, as a reference.
"""
from __future__ import annotations

import ctypes
import hashlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import casadi
import numpy as np
from scipy.integrate import solve_ivp

from . import _native
from ._fold import folded_functions
from .control import CONTROLLERS, Gains, control_law, controller_terms

__all__ = ["SimulationDiverged", "SimulationResult", "ClosedLoop", "simulate", "DIVERGENCE_BOUND", "main"]

#: A joint position beyond this (rad or m), or velocity beyond this (rad/s or m/s), means divergence.
DIVERGENCE_BOUND = 1.0e3


class SimulationDiverged(RuntimeError):
    """The state became non-finite or left `DIVERGENCE_BOUND`; ``time``, ``step`` and ``joint`` say where."""

    def __init__(self, time: float, step: int, joint: int, what: str):
        self.time, self.step, self.joint = time, step, joint
        super().__init__(
            f"the simulation diverged at t = {time:.4g} s (controller step {step}, joint {joint + 1}: {what}); "
            "try a smaller step (--dt), a higher controller rate or lower gains"
        )


@dataclass(frozen=True)
class SimulationResult:
    """The sampled closed-loop response, one row per controller sample ``t_k = k Ts``, k = 0..K.

    Attributes
    ----------
    t : ndarray, shape (K + 1,)
    q, qd, qdd : ndarray, shape (K + 1, n)
        Plant state at the samples; ``qdd`` is the plant's acceleration right
        after the sample, under the torque then applied.
    tau : ndarray, shape (K + 1, n)
        Torque applied (saturated) from ``t_k`` to ``t_k + Ts``.
    tau_demand : ndarray, shape (K + 1, n)
        What the controller asked for before saturation.
    q_des, qd_des, qdd_des : ndarray, shape (K + 1, n)
        The reference.
    tau_max : ndarray, shape (n,)
        The limits applied (inf with limits off).
    tau_feedforward : ndarray, shape (K + 1, n)
        The controller's torque with zero gains (its feedforward), so that
        ``tau_demand - tau_feedforward`` is the feedback effort.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    tau_demand: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    tau_max: np.ndarray
    tau_feedforward: np.ndarray = None
    settling_tolerance: float = 1e-3
    info: dict = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``q_des - q``, shape (K + 1, n)."""
        return self.q_des - self.q

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0

    @property
    def rms_error(self) -> np.ndarray:
        return np.sqrt(np.mean(self.error**2, axis=0))

    @property
    def max_error(self) -> np.ndarray:
        return np.abs(self.error).max(axis=0)

    @property
    def final_error(self) -> np.ndarray:
        return self.error[-1].copy()

    @property
    def peak_tau(self) -> np.ndarray:
        return np.abs(self.tau).max(axis=0)

    @property
    def time_over_limit(self) -> np.ndarray:
        """Time (s) each joint's demanded torque exceeded its limit (and was saturated)."""
        return (np.abs(self.tau_demand) > self.tau_max).sum(axis=0) * self.dt

    @property
    def settling_time(self) -> np.ndarray:
        """First time after which ``|error|`` stays within ``settling_tolerance`` (rad or m); nan if never."""
        inside = np.abs(self.error) <= self.settling_tolerance
        out = np.full(self.error.shape[1], np.nan)
        for j in range(out.size):
            outside = np.flatnonzero(~inside[:, j])
            if outside.size == 0:
                out[j] = self.t[0]
            elif outside[-1] + 1 < len(self.t):
                out[j] = self.t[outside[-1] + 1]
        return out

    @property
    def energy(self) -> float:
        """Actuator energy ``integral of sum_i |tau_i qd_i| dt`` (J), by the rectangle rule over the samples."""
        return float(np.sum(np.abs(self.tau * self.qd)) * self.dt)

    def metrics(self) -> dict:
        """The metrics as plain lists and floats (for JSON)."""
        return {
            "rms_error": self.rms_error.tolist(),
            "max_error": self.max_error.tolist(),
            "final_error": self.final_error.tolist(),
            "peak_tau": self.peak_tau.tolist(),
            "time_over_limit": self.time_over_limit.tolist(),
            "settling_time": [None if np.isnan(v) else float(v) for v in self.settling_time],
            "settling_tolerance": self.settling_tolerance,
            "energy": self.energy,
        }


def rk4_step(fd, q, qd, tau, h):
    """One classical Runge-Kutta step of ``q'' = fd(q, q', tau)`` with ``tau`` held; NumPy or CasADi types."""
    a1 = fd(q, qd, tau)
    v2 = qd + 0.5 * h * a1
    a2 = fd(q + 0.5 * h * qd, v2, tau)
    v3 = qd + 0.5 * h * a2
    a3 = fd(q + 0.5 * h * v2, v3, tau)
    v4 = qd + h * a3
    a4 = fd(q + h * v3, v4, tau)
    return q + h / 6.0 * (qd + 2 * v2 + 2 * v3 + v4), qd + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)


def _check_positive(name, value):
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive number, got {value}")


def _periods(duration, control_rate, dt):
    _check_positive("duration", duration)
    _check_positive("control_rate", control_rate)
    Ts = 1.0 / control_rate
    if dt is None:
        dt = Ts
    _check_positive("dt", dt)
    substeps = Ts / dt
    if dt > Ts * (1 + 1e-9) or abs(substeps - round(substeps)) > 1e-6 * substeps:
        raise ValueError(
            f"dt = {dt:g} s must divide the controller period 1/control_rate = {Ts:g} s into whole steps"
        )
    K = int(round(duration / Ts))
    if K < 1:
        raise ValueError(f"duration {duration:g} s is shorter than one controller period ({Ts:g} s)")
    return Ts, int(round(substeps)), K


class ClosedLoop:
    """The compiled closed loop of one task: build once, run many times (other gains, states, noise).

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
        The arm simulated, and the controller's model of it (its parameters
        are the hatted terms of computed torque).
    trajectory : object with ``casadi(t)`` and ``evaluate(t)``
        The reference (see `rrr_sym.trajectory`).
    kind : {"ctc", "pdg", "pid"}
    duration : float
        Simulated time (s); the loop runs K = duration * control_rate periods.
    control_rate : float
        Controller sample rate (Hz), default 1 kHz.
    dt : float, optional
        Integration step; must divide the controller period (default: one step per period).
    limits : bool
        Saturate the torque at the plant's ``tau_max``.
    fold : bool or "controller"
        Fold the plant's and the controller's parameters into the compiled
        code (fastest); with ``False`` both are inputs of the loop (`run`'s
        ``p_plant``, ``p_controller``), for sweeping them without
        recompiling; with ``"controller"`` only the controller's are folded
        (plant variants, one controller).
    """

    def __init__(self, plant, controller_model, trajectory, kind="ctc", duration=3.0, control_rate=1000.0,
                 dt=None, limits=True, fold=True):
        if kind not in CONTROLLERS:
            raise ValueError(f"unknown controller {kind!r}: expected one of {', '.join(CONTROLLERS)}")
        if plant.n != controller_model.n or plant.name != controller_model.name:
            raise ValueError("the plant and the controller's model must be the same robot")
        self.Ts, self.substeps, self.K = _periods(duration, control_rate, dt)
        self.plant, self.controller_model, self.trajectory = plant, controller_model, trajectory
        if fold not in (True, False, "controller"):
            raise ValueError(f"fold must be True, False or 'controller', got {fold!r}")
        self.kind, self.limits = kind, limits
        self.fold_plant = fold is True
        self.fold_controller = fold in (True, "controller")
        self.n = n = plant.n
        self.tau_max = plant.tau_max.copy() if limits else np.full(n, np.inf)
        self.period = self._period_function()
        self.function = self._loop_function()
        self._lib_function = None
        self.t = np.arange(self.K + 1) * self.Ts

    def _period_function(self) -> casadi.Function:
        n, Ts = self.n, self.Ts
        x = casadi.SX.sym("x", 3 * n)
        t = casadi.SX.sym("t")
        w = casadi.SX.sym("noise", 2 * n)
        Kp, Kd, Ki = (casadi.SX.sym(name, n) for name in ("Kp", "Kd", "Ki"))
        inputs = [x, t, w, Kp, Kd, Ki]
        names = ["x", "t", "noise", "Kp", "Kd", "Ki"]
        if self.fold_plant:
            fd = folded_functions(self.plant)["forward_dynamics"]
        else:
            p_plant = casadi.SX.sym("p_plant", len(self.plant.params))
            inputs.append(p_plant)
            names.append("p_plant")
            fd_p = self.plant.casadi("forward_dynamics")
            fd = lambda q_, qd_, tau_: fd_p(q_, qd_, tau_, p_plant)  # noqa: E731
        if self.fold_controller:
            functions = controller_terms(self.controller_model, fold=True)
        else:
            p_ctrl = casadi.SX.sym("p_controller", len(self.controller_model.params))
            inputs.append(p_ctrl)
            names.append("p_controller")
            functions = controller_terms(self.controller_model, fold=False, p=p_ctrl)
        q, qd, z = x[:n], x[n:2 * n], x[2 * n:]
        ref = self.trajectory.casadi(t)
        q_m, qd_m = q + w[:n], qd + w[n:]
        demand = control_law(self.kind, functions, q_m, qd_m, ref, z, (Kp, Kd, Ki))
        zero = casadi.DM.zeros(n)
        feedforward = control_law(self.kind, functions, q_m, qd_m, ref, z, (zero, zero, zero))
        if self.limits:
            tau_max = casadi.DM(self.tau_max)
            tau = casadi.fmin(casadi.fmax(demand, -tau_max), tau_max)
        else:
            tau = demand
        if self.kind == "pid":
            e = ref[0] - q_m
            # integrate unless saturated with the error pushing further into saturation
            free = casadi.logic_or(demand == tau, casadi.sign(e) != casadi.sign(demand))
            z_next = z + Ts * e * free
        else:
            z_next = z
        h = Ts / self.substeps
        qk, qdk = q, qd
        for _ in range(self.substeps):
            qk, qdk = rk4_step(fd, qk, qdk, tau, h)
        qdd0 = fd(q, qd, tau)
        outputs = [casadi.densify(casadi.vertcat(qk, qdk, z_next)),
                   casadi.densify(casadi.vertcat(tau, qdd0, demand, feedforward))]
        return casadi.Function("period", inputs, outputs, names, ["x_next", "y"])

    def _loop_function(self) -> casadi.Function:
        """All K + 1 periods: ``(x0, t, noise, Kp, Kd, Ki[, p_plant, p_controller]) -> (X, Y)``.

        ``X`` (3n x (K+1)) holds the state after each period and ``Y`` the
        torque, acceleration and demanded torque at each sample.  Gains and
        parameters are the same in every period (repeated to the map).
        """
        count = self.K + 1
        period = self.period
        args = [casadi.MX.sym(period.name_in(i), period.size1_in(i), 1) for i in range(period.n_in())]
        args[1] = casadi.MX.sym("t", 1, count)
        args[2] = casadi.MX.sym("noise", period.size1_in(2), count)
        per_period = args[:3] + [casadi.repmat(a, 1, count) for a in args[3:]]
        X, Y = period.mapaccum("periods", count)(*per_period)
        return casadi.Function("closed_loop", args, [X, Y], period.name_in(), ["X", "Y"])

    def _compiled(self):
        if self._lib_function is None:
            f = self.function  # dense already; mapaccum's code is a loop over the periods
            digest = hashlib.sha256(f.serialize().encode()).hexdigest()[:16]
            export = f"{self.plant.name}_closed_loop_{digest}"
            self._lib_function = _native.compile_casadi([(export, f)], f"{self.plant.name}-loop")[export]
        return self._lib_function

    def run(self, gains: Gains, q0=None, qd0=None, noise=None, p_plant=None, p_controller=None,
            compiled: bool = True) -> SimulationResult:
        """Simulate; returns a `SimulationResult` (raises `SimulationDiverged`).

        Parameters
        ----------
        gains : Gains
        q0, qd0 : ndarray, shape (n,), optional
            Initial state (default: the reference at t = 0).
        noise : ndarray, shape (K + 1, 2n), optional
            Measurement noise added to (q, qd) at each sample.
        p_plant, p_controller : ndarray, optional
            Parameter vectors, for the ones the loop takes as inputs (see ``fold``).
        compiled : bool
            Run the compiled C (default) or CasADi's virtual machine.
        """
        n, K = self.n, self.K
        ref0 = self.trajectory.evaluate(0.0)
        q0 = np.array(ref0[0] if q0 is None else q0, dtype=float)
        qd0 = np.array(ref0[1] if qd0 is None else qd0, dtype=float)
        for name, v in (("q0", q0), ("qd0", qd0)):
            if v.shape != (n,) or not np.isfinite(v).all():
                raise ValueError(f"{name} must be {n} finite numbers, got {v.tolist()}")
        x0 = np.concatenate([q0, qd0, np.zeros(n)])
        w = np.zeros((K + 1, 2 * n)) if noise is None else np.ascontiguousarray(noise, dtype=float)
        if w.shape != (K + 1, 2 * n):
            raise ValueError(f"noise must have shape ({K + 1}, {2 * n}), got {w.shape}")
        args = [x0, self.t, w, gains.Kp, gains.Kd, gains.Ki]
        for name, value, folded in (("p_plant", p_plant, self.fold_plant),
                                    ("p_controller", p_controller, self.fold_controller)):
            if value is not None and folded:
                raise ValueError(f"{name} was given, but this loop has those parameters folded in; "
                                 "build it with fold=False (or fold='controller' for p_plant)")
        if not self.fold_plant:
            args.append(self.plant.params if p_plant is None else np.asarray(p_plant, float))
        if not self.fold_controller:
            args.append(self.controller_model.params if p_controller is None else np.asarray(p_controller, float))
        if compiled:
            X = np.empty((K + 1, 3 * n))
            Y = np.empty((K + 1, 4 * n))
            arrays = [np.ascontiguousarray(a, dtype=float) for a in args] + [X, Y]
            self._compiled()(*[ctypes.c_void_p(a.ctypes.data) for a in arrays])
        else:
            Xm, Ym = self.function(x0, self.t.reshape(1, -1), w.T, *args[3:])
            X, Y = np.array(Xm).T, np.array(Ym).T
        states = np.vstack([x0, X[:-1]])
        return self._result(states, Y, gains)

    def run_many(self, gains: Gains, p_plants, reduce=None, threads: int = 2) -> list:
        """Run the loop once per plant parameter vector (a loop whose plant is not folded).

        Parameters
        ----------
        gains : Gains
        p_plants : ndarray, shape (S, n_p)
            One plant parameter vector per scenario (e.g. payloads).
        reduce : callable, optional
            Applied to each `SimulationResult` as soon as it is done (for
            example ``lambda r: r.max_error``), so that S long runs need not
            be kept in memory; default keeps the results.
        threads : int
            The compiled runs release the GIL and share the cores.
        """
        if self.fold_plant:
            raise ValueError("run_many needs a loop built with fold=False or 'controller' (plant parameters as inputs)")
        p_plants = np.atleast_2d(np.asarray(p_plants, dtype=float))
        if p_plants.shape[1] != len(self.plant.params):
            raise ValueError(f"p_plants: expected {len(self.plant.params)} parameters per row, "
                             f"got {p_plants.shape[1]}")
        reduce = reduce or (lambda result: result)
        self._compiled()
        with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
            return list(pool.map(lambda p: reduce(self.run(gains, p_plant=p)), p_plants))

    def _result(self, states, Y, gains) -> SimulationResult:
        n = self.n
        q, qd = states[:, :n], states[:, n:2 * n]
        _check_divergence(self.t, q, qd)
        q_des, qd_des, qdd_des = self.trajectory.evaluate(self.t)
        return SimulationResult(
            t=self.t, q=q, qd=qd, qdd=Y[:, n:2 * n], tau=Y[:, :n], tau_demand=Y[:, 2 * n:3 * n],
            q_des=q_des, qd_des=qd_des, qdd_des=qdd_des, tau_max=self.tau_max, tau_feedforward=Y[:, 3 * n:],
            info={"controller": self.kind, "Kp": gains.Kp.tolist(), "Kd": gains.Kd.tolist(),
                  "Ki": gains.Ki.tolist(), "control_rate": 1.0 / self.Ts, "dt": self.Ts / self.substeps,
                  "robot": self.plant.name},
        )


def _check_divergence(t, q, qd, first_step: int = 0):
    """Raise `SimulationDiverged` at the first bad sample; rows of q, qd are steps from ``first_step``."""
    bad = ~np.isfinite(q) | ~np.isfinite(qd) | (np.abs(q) > DIVERGENCE_BOUND) | (np.abs(qd) > DIVERGENCE_BOUND)
    if bad.any():
        step, joint = np.argwhere(bad)[0]
        value = q[step, joint] if not np.isfinite(q[step, joint]) or abs(q[step, joint]) > DIVERGENCE_BOUND \
            else qd[step, joint]
        what = "not finite" if not np.isfinite(value) else f"|state| = {abs(value):.3g} > {DIVERGENCE_BOUND:g}"
        raise SimulationDiverged(float(t[step]), int(step) + first_step, int(joint), what)


def simulate(model, trajectory, controller="ctc", Kp=400.0, Kd=40.0, Ki=0.0, duration=None,
             control_rate=1000.0, dt=None, plant=None, controller_model=None, limits=True,
             noise_std=(0.0, 0.0), seed=0, q0=None, qd0=None, integrator="rk4", backend="compiled"):
    """Simulate the closed loop and return a `SimulationResult`.

    Parameters
    ----------
    model : rrr_sym.Model
        The nominal arm; it is the plant and the controller's model unless
        ``plant`` or ``controller_model`` replace them.
    trajectory : a trajectory of `rrr_sym.trajectory` (``evaluate``, ``casadi``, ``duration``).
    controller : {"ctc", "pdg", "pid"} or callable
        A built-in law, or ``f(t, q, qd, q_d, qd_d, qdd_d) -> tau`` of the
        user's own (runs the Python loop).
    Kp, Kd, Ki : float or array of shape (n,)
        Gains (>= 0).
    duration : float, optional
        Simulated time (s); default the trajectory's duration plus 1 s.
    control_rate : float
        Controller sample rate (Hz); the torque is held between samples.
    dt : float, optional
        Integration step, dividing 1/control_rate (default: equal to it).
    plant, controller_model : rrr_sym.Model, optional
        Replace the plant (e.g. ``model.with_params(payload=0.5)``) or the
        controller's model (e.g. ``control.scaled_inertia(model, 1.2)``).
    limits : bool
        Saturate at the plant's ``tau_max``.
    noise_std : (float, float)
        Standard deviation of the measurement noise on q and on qd.
    seed : int
        Seed of the noise.
    q0, qd0 : array, optional
        Initial state (default: the reference at t = 0).
    integrator : {"rk4", "adaptive"}
        Fixed-step RK4, or SciPy's DOP853 per period (rtol 1e-10) as a reference.
    backend : {"compiled", "casadi", "python"}
        Compiled C closed loop, the same graph in CasADi's virtual machine, or a Python loop.
    """
    plant = plant or model
    controller_model = controller_model or model
    if duration is None:
        duration = float(trajectory.t0 + trajectory.duration) + 1.0 if hasattr(trajectory, "t0") \
            else float(trajectory.duration) + 1.0
    gains = Gains.for_joints(model.n, Kp, Kd, Ki)
    Ts, substeps, K = _periods(duration, control_rate, dt)
    sigma_q, sigma_qd = noise_std
    if sigma_q < 0 or sigma_qd < 0:
        raise ValueError(f"noise standard deviations must be >= 0, got {noise_std}")
    noise = None
    if sigma_q or sigma_qd:
        rng = np.random.default_rng(seed)
        noise = rng.standard_normal((K + 1, 2 * model.n)) * np.repeat([sigma_q, sigma_qd], model.n)
    if backend not in ("compiled", "casadi", "python"):
        raise ValueError(f"backend must be compiled, casadi or python, got {backend!r}")
    if integrator not in ("rk4", "adaptive"):
        raise ValueError(f"integrator must be rk4 or adaptive, got {integrator!r}")
    if callable(controller) or backend == "python" or integrator == "adaptive":
        return _python_loop(plant, controller_model, trajectory, controller, gains, Ts, substeps, K, limits,
                            noise, q0, qd0, integrator)
    loop = ClosedLoop(plant, controller_model, trajectory, controller, duration, control_rate, dt, limits)
    return loop.run(gains, q0, qd0, noise, compiled=backend == "compiled")


def _python_loop(plant, controller_model, trajectory, controller, gains, Ts, substeps, K, limits, noise,
                 q0, qd0, integrator):
    """The same loop in Python: for controllers of the user's own and for the adaptive reference."""
    n = plant.n
    tau_max = plant.tau_max if limits else np.full(n, np.inf)
    t = np.arange(K + 1) * Ts
    q_des, qd_des, qdd_des = trajectory.evaluate(t)
    q = np.array(q_des[0] if q0 is None else q0, dtype=float)
    qd = np.array(qd_des[0] if qd0 is None else qd0, dtype=float)
    z = np.zeros(n)
    if isinstance(controller, str):
        if controller not in CONTROLLERS:
            raise ValueError(f"unknown controller {controller!r}: expected one of {', '.join(CONTROLLERS)}")
        qs, qds, zs = (casadi.SX.sym(s, n) for s in ("q", "qd", "z"))
        refs = [casadi.SX.sym(s, n) for s in ("q_d", "qd_d", "qdd_d")]
        law = control_law(controller, controller_terms(controller_model, fold=False), qs, qds, refs, zs,
                          tuple(casadi.DM(g) for g in (gains.Kp, gains.Kd, gains.Ki)))
        zero = tuple(casadi.DM.zeros(n) for _ in range(3))
        feedforward = control_law(controller, controller_terms(controller_model, fold=False), qs, qds, refs, zs, zero)
        law_f = casadi.Function("law", [qs, qds, zs, *refs], [law, feedforward])

        def demand_of(k, qm, qdm):
            tau, ff = law_f(qm, qdm, z, q_des[k], qd_des[k], qdd_des[k])
            out["ff"][k] = np.array(ff).ravel()
            return np.array(tau).ravel()
    else:
        demand_of = lambda k, qm, qdm: np.asarray(controller(t[k], qm, qdm, q_des[k], qd_des[k], qdd_des[k]),
                                                  dtype=float).reshape(n)
    out = {key: np.zeros((K + 1, n)) for key in ("q", "qd", "qdd", "tau", "demand", "ff")}
    h = Ts / substeps
    fd = plant.forward_dynamics
    for k in range(K + 1):
        out["q"][k], out["qd"][k] = q, qd
        _check_divergence(t[k:k + 1], q[None], qd[None], first_step=k)
        qm, qdm = (q, qd) if noise is None else (q + noise[k, :n], qd + noise[k, n:])
        demand = demand_of(k, qm, qdm)
        tau = np.clip(demand, -tau_max, tau_max)
        out["tau"][k], out["demand"][k] = tau, demand
        out["qdd"][k] = fd(q, qd, tau)
        if isinstance(controller, str) and controller == "pid":
            e = q_des[k] - qm
            z = z + Ts * e * ((demand == tau) | (np.sign(e) != np.sign(demand)))
        if integrator == "rk4":
            for _ in range(substeps):
                q, qd = rk4_step(fd, q, qd, tau, h)
        else:
            sol = solve_ivp(lambda _, y: np.concatenate([y[n:], fd(y[:n], y[n:], tau)]), (0.0, Ts),
                            np.concatenate([q, qd]), method="DOP853", rtol=1e-10, atol=1e-12)
            q, qd = sol.y[:n, -1], sol.y[n:, -1]
    return SimulationResult(
        t=t, q=out["q"], qd=out["qd"], qdd=out["qdd"], tau=out["tau"], tau_demand=out["demand"],
        q_des=q_des, qd_des=qd_des, qdd_des=qdd_des, tau_max=tau_max, tau_feedforward=out["ff"],
        info={"controller": controller if isinstance(controller, str) else "custom", "Kp": gains.Kp.tolist(),
              "Kd": gains.Kd.tolist(), "Ki": gains.Ki.tolist(), "control_rate": 1.0 / Ts, "dt": h,
              "robot": plant.name, "integrator": integrator},
    )


def main(argv=None) -> int:
    """``python -m rrr_sym.simulate``: see ``--help``."""
    from ._simulate_cli import main as cli

    return cli(argv)


if __name__ == "__main__":
    raise SystemExit(main())
