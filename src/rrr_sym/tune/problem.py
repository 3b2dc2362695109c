"""`GainProblem`: the gain-tuning NLP of one task (see `rrr_sym.tune`), its compiled loop and its IPOPT.

The decision vector, its bounds and constraints, the objective over the
scenarios (mean, or worst in epigraph form) and a schedule's smoothness
penalty are CasADi expressions of a few gains around one compiled scenario
loop (`rrr_sym.tune.scenario_loop.ScenarioLoop`, seen by IPOPT through
`rrr_sym.tune.callbacks`).
"""
from __future__ import annotations

import contextlib
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

import casadi
import numpy as np

from .._core import validate
from .._core.ipopt import StopWhenInterrupted
from .scenario_loop import KS_RHO as _KS_RHO, ScenarioLoop, aggregate_ks
from ..control import GAIN_MAX, Adaptation, Gains, GainSchedule, default_gains
from ..errors import InputError
from ..model import native
from ..model.limits import first_beyond, first_outside
from ..model.units import as_joint_units
from ..simulate import ClosedLoop, controller_periods
from .bounds import (STABILITY_MARGIN, ZETA_MIN, damping_floors, diagonal_loop_gains, gains_on_bounds,
                     least_loop_gains, stability_caps, unstable_initial_gains)
from .callbacks import ScenarioCallback, ScenarioEvaluator
from .cost import aggregate, scenario_cost, torque_at_perfect_tracking
from .result import DEFAULT_SCENARIOS, TUNED_CONTROLLERS, ClippedGain, GainOnBound, OptimizationFailed, \
    ReferenceBeyondTorque, Scenario, UnstableInitialGains, Weights

__all__ = ["GainProblem", "KS_RHO", "SMOOTHNESS", "MAX_SEGMENTS", "MAX_SMOOTHNESS", "SCHEDULE_OBJ_CHANGE",
           "SCHEDULE_ACCEPTABLE_TOL"]

#: Aggregation sharpness of the Kreisselmeier-Steinhauser constraints (the compiled loop's, `rrr_sym.tune.scenario_loop`).
KS_RHO = _KS_RHO

#: The default weight of a gain schedule's smoothness penalty (see `GainProblem`): a step of the initial
#: gain between two consecutive segments of one joint costs this fraction of the initial objective.
SMOOTHNESS = 1e-2

#: Segments of a gain schedule at most (each segment must also hold at least one controller sample).
MAX_SEGMENTS = 64

#: The schedule's smoothness weight at most: beyond it the penalty swamps the objective (IPOPT's line
#: searches fail on its scale) and the schedule is the constant optimum anyway.
MAX_SMOOTHNESS = 1e6

#: A schedule's IPOPT stops at an acceptable point once the objective changes by less than this fraction
#: in each of 5 iterations (``acceptable_obj_change_tol``): the optimum is flat along a schedule's many gains.
SCHEDULE_OBJ_CHANGE = 1e-5

#: A schedule's IPOPT takes a point as acceptable at this scaled NLP error (``acceptable_tol``; constant
#: gains: 1e-5), together with `SCHEDULE_OBJ_CHANGE`.
SCHEDULE_ACCEPTABLE_TOL = 1e-3


class GainProblem:
    """The NLP of `rrr_sym.tune` (its docstring) for one task, with its compiled solver.

    Build once; `solver` returns IPOPT on it (compiled, cached) for `tune_gains` to run.

    Parameters
    ----------
    model : rrr_sym.Model
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : {"ctc", "pdg", "pid", "adaptive"} (``smc`` is refused)
    duration, control_rate, dt
        As `rrr_sym.simulate.ClosedLoop`.
    scenarios : sequence of Scenario
        At least one.
    weights : Weights, optional
        Default ``Weights.for_joints(n)``; not all zero.
    objective : {"mean", "worst"}
    kp_bounds, kd_bounds : (float, float)
        Finite, ``0 <= lo < hi <= GAIN_MAX``.  Kd's upper bound is lowered per
        joint to the stability cap (`stability_caps`, over every scenario's
        plant) where that is smaller, and ``Kp Ts <= STABILITY_MARGIN 2 Kd``
        is a constraint.
    zeta_min : float, optional
        The damping floor: every joint's damping ratio ``zeta = Kd sqrt(g) /
        (2 sqrt(Kp))`` at least this (`rrr_sym.tune.bounds`: ``g`` the
        joint's loop gain at its smallest along the reference over the
        plants; 1 for ``ctc`` with an exact model), a constraint of the NLP
        (``(2 zeta_min)^2 Kp / g <= Kd^2``, or the lower bound of the natural
        parametrization's damping variable); default `ZETA_MIN` (0.5); 0 or
        None: no floor.  Finite, >= 0 (< 5 with ``parametrization="natural"``,
        whose upper bound on ``Kd / (2 sqrt(Kp))`` is 5).  ``adaptive`` needs
        none (its damping ratio is at least 1).  Initial gains below it are
        raised onto it (Kd, or Kp lowered where Kd's cap is in the way).
    e_max : float or array_like of shape (n,), optional
        The largest tracking error per joint, SI (rad, or m for a prismatic
        joint), finite, > 0; one value stands for every joint.
    parametrization : {"gains", "natural"}
    Ki : float or array of shape (n,), optional
        Integral gains of ``pid``, held fixed (default zero).
    adaptation : rrr_sym.control.Adaptation, optional
        The ``adaptive`` controller's options, held while its gains are tuned (default ``Adaptation()``;
        a default gamma is `rrr_sym.control.default_gamma` of the start's gains).
    initial : Gains, optional
        The starting point (default `rrr_sym.control.default_gains` of the
        controller, the controller's model and the reference);
        clipped into the bounds and the stability cap (``clipped`` lists what
        moved); refused (ValueError) if its sampled loop is unstable for a
        scenario's plant (`unstable_initial_gains`).
    controller_model : rrr_sym.Model, optional
        The controller's model of the arm (e.g. identified parameters,
        `rrr_sym.identify`); default ``model``.  The plants are the scenarios
        of ``model`` either way.
    schedule : int
        K >= 1 (at most `MAX_SEGMENTS`, and at most the run's controller samples): tune per joint piecewise-constant
        Kp and Kd over K equal segments of the run (sample ``k`` of the
        ``N + 1`` is in segment ``floor(k K / (N + 1))``; see
        `rrr_sym.control.GainSchedule`).  Every segment has the bounds, caps
        and constraints of constant gains; `tune_gains` starts every segment
        at the constant optimum, which it tunes first (`x_initial`'s ``start``).
        1 (default): constant gains.  The structure of the compiled loop:
        another K compiles it anew.
    smoothness : float
        In [0, `MAX_SMOOTHNESS`]: the weight of the schedule's smoothness penalty
        ``smoothness * f0 * sum_{j, s} [((Kp_j,s+1 - Kp_j,s) / Kp0_j)^2 +
        ((Kd_j,s+1 - Kd_j,s) / Kd0_j)^2]`` added to the objective, ``f0`` the
        objective at the initial gains ``Kp0, Kd0``: a step of the initial gain
        between two segments costs this fraction of ``f0`` (default
        `SMOOTHNESS`).  Unused with one segment.
    threads : int
        The scenarios' loops run on this many threads (>= 1, default 2).
    derivatives : {"sensitivity", "forward", "reverse"}, optional
        How the compiled loop computes its derivatives (`rrr_sym.tune.scenario_loop`);
        default: the fastest measured for the number of gains.

    Notes
    -----
    n joints, S scenarios, K segments.  The decision vector ``x`` is the n K
    values of Kp (or of ``omega``), segment by segment, then the n K of Kd
    (or ``zeta``), each divided by its initial value (``omega``'s; ``zeta``
    is not scaled), and for ``worst`` the epigraph variable.  What is
    compiled (`rrr_sym.tune.scenario_loop.ScenarioLoop`, cached by its content):
    the loop of one scenario, returning its ``J_s``, its running
    Kreisselmeier-Steinhauser aggregates of the torque and error ratios and
    their derivatives in the 2 n K gains.  Everything else is an input of
    it or an expression of the few decision variables built in
    milliseconds: the weights, the scenarios' plants and initial states, the
    torque limits, ``e_max``, ``zeta_min``, the bounds, the initial gains;
    changing them never compiles.
    """

    def __init__(self, model, trajectory, controller="ctc", duration=3.0, control_rate=1000.0, dt=None,
                 scenarios=DEFAULT_SCENARIOS, weights=None, objective="mean", kp_bounds=(10.0, 2500.0),
                 kd_bounds=(1.0, 100.0), zeta_min=ZETA_MIN, e_max=None, parametrization="gains", Ki=None,
                 initial=None, adaptation=None, controller_model=None, schedule=1, smoothness=SMOOTHNESS, threads=2,
                 derivatives=None):
        if isinstance(controller, str) and controller == "smc":
            raise InputError("controller: smc is not tuned (its switching term K sat(s / phi) makes the cost kinked "
                             "in the gains, and IPOPT does not converge on it); tune ctc, pdg, pid or adaptive, or "
                             "set smc's gains by hand")
        validate.choice(controller, TUNED_CONTROLLERS, "controller")
        validate.choice(objective, ("mean", "worst"), "objective")
        validate.choice(parametrization, ("gains", "natural"), "parametrization")
        bounds = {}
        for name, value in (("kp_bounds", kp_bounds), ("kd_bounds", kd_bounds)):
            lo, hi = validate.vector(value, 2, name, lo=0, hi=GAIN_MAX)
            if not lo < hi:
                raise InputError(f"{name}: expected 0 <= lower < upper, got [{lo:g}, {hi:g}]")
            bounds[name] = (float(lo), float(hi))
        zeta_min = 0.0 if zeta_min is None else validate.number(
            zeta_min, "zeta_min", lo=0, hi=5.0 if parametrization == "natural" else None, hi_open=True)
        scenarios = tuple(scenarios) if not isinstance(scenarios, Scenario) else (scenarios,)
        if not scenarios:
            raise InputError("scenarios: expected at least one Scenario, got none")
        for k, sc in enumerate(scenarios):
            if not isinstance(sc, Scenario):
                raise InputError(f"scenarios[{k}]: expected a Scenario, got {validate.describe(sc)}")
        if weights is not None and not isinstance(weights, Weights):
            raise InputError(f"weights: expected a Weights (see Weights.for_joints), got {validate.describe(weights)}")
        if initial is not None and not isinstance(initial, Gains):
            raise InputError(f"initial: expected a Gains, got {validate.describe(initial)}")
        self.segments = validate.integer(schedule, "schedule", lo=1, hi=MAX_SEGMENTS)
        self.smoothness = validate.number(smoothness, "smoothness", lo=0, hi=MAX_SMOOTHNESS)
        self.threads = validate.integer(threads, "threads", lo=1, hi=64)
        if derivatives is not None:
            validate.choice(derivatives, ("sensitivity", "forward", "reverse"), "derivatives")
        self.derivatives = derivatives
        self.model, self.trajectory, self.controller = model, trajectory, controller
        if controller_model is not None and (not isinstance(controller_model, type(model))
                                             or controller_model.name != model.name or controller_model.n != model.n):
            raise InputError(f"controller_model: expected a model of {model.name!r} ({model.n} joints), got "
                             f"{validate.describe(controller_model)}")
        #: The controller's model (default ``model``, whose scenarios are the plants).
        self.controller_model = model if controller_model is None else controller_model
        self.scenarios = scenarios
        n = self.n = model.n
        self.weights = weights or Weights.for_joints(n)
        if self.weights.Q.shape != (n,):
            raise InputError(f"weights: expected weights for {n} joints, got {self.weights.Q.shape[0]}")
        self._check_starts(trajectory)
        self.objective, self.parametrization = objective, parametrization
        self.kp_bounds, self.kd_bounds = bounds["kp_bounds"], bounds["kd_bounds"]
        if e_max is not None:
            e_max = validate.vector(e_max, n, "e_max", broadcast=True, lo=0, lo_open=True)
        self.zeta_min, self.e_max = zeta_min, e_max
        self.Ki = np.zeros(n) if Ki is None else validate.vector(Ki, n, "Ki", broadcast=True, lo=0, hi=GAIN_MAX)
        asked = initial or default_gains(controller, self.controller_model, trajectory, duration)
        if asked.Kp.shape != (n,):
            raise InputError(f"initial: expected gains for {n} joints, got {asked.Kp.shape[0]}")
        for name in ("Kp", "Kd"):
            validate.vector(getattr(asked, name), n, f"initial: {name}", hi=GAIN_MAX)
        Ts, _, K = controller_periods(duration, control_rate, dt)
        self.Ts, self.duration = Ts, K * Ts
        if self.segments > K + 1:
            raise InputError(f"schedule: {self.segments} segments over the {K + 1} controller samples of "
                             f"{self.duration:g} s at {1 / Ts:g} Hz leave segments without a sample; expected at "
                             f"most {K + 1} segments")
        plants = [sc.plant(model) for sc in scenarios]
        self._check_torque_needed(plants, np.arange(K + 1) * Ts)
        self.kd_caps = np.minimum(self.kd_bounds[1], stability_caps(self.controller_model, trajectory, controller,
                                                                    1.0 / self.Ts,
                                                                    np.arange(K + 1) * Ts, plants))
        if np.any(self.kd_caps <= self.kd_bounds[0]):
            j = int(np.argmax(self.kd_caps <= self.kd_bounds[0]))
            raise InputError(f"kd_bounds: the lower bound {self.kd_bounds[0]:g} is at or above the discrete-time "
                             f"stability cap {self.kd_caps[j]:.4g} of joint {j + 1}'s Kd at {control_rate:g} Hz; "
                             f"lower it, or raise control_rate")
        # the damping floor, per joint on Kd / (2 sqrt(Kp)), at each joint's least loop gain
        g = diagonal_loop_gains(self.controller_model, trajectory, controller, np.arange(K + 1) * Ts, plants)
        #: Per joint, the loop gain ``g`` of its damping ratio (`rrr_sym.tune.bounds`) and the floor on Kd / (2 sqrt(Kp)).
        self.loop_gains, self.zeta_floors = least_loop_gains(g), damping_floors(controller, zeta_min, g)
        self.loop_diagonal = g
        self._check_damping_floor(control_rate)
        # the start: the gains asked for, clipped into the search box, and stable
        clipped = []
        Kp = asked.Kp.copy()
        Kd = asked.Kd.copy()
        for name, values, lo, hi in (("Kp", Kp, self.kp_bounds[0], np.full(n, self.kp_bounds[1])),
                                     ("Kd", Kd, self.kd_bounds[0], self.kd_caps)):
            for j in range(n):
                target = min(max(values[j], lo), hi[j])
                if target != values[j]:
                    reason = "stability" if name == "Kd" and values[j] > hi[j] and hi[j] < self.kd_bounds[1] \
                        else "bounds"
                    clipped.append(ClippedGain(name, j + 1, float(values[j]), float(target), reason))
                    values[j] = target
        clipped += self._onto_damping_floor(Kp, Kd)
        self.clipped = tuple(sorted(clipped, key=lambda c: (c.gain, c.joint)))
        self.asked = asked
        self.initial = Gains(Kp, Kd, asked.Ki)
        # the gains asked for (inside the bounds) first, so that a refusal names them; then the start itself
        in_bounds = Gains(np.clip(asked.Kp, *self.kp_bounds), np.clip(asked.Kd, *self.kd_bounds), self.Ki)
        start = Gains(Kp, Kd, self.Ki)
        same = np.array_equal(in_bounds.Kp, Kp) and np.array_equal(in_bounds.Kd, Kd)
        for gains in (in_bounds,) if same else (in_bounds, start):   # the start checked once when nothing moved
            self.initial_findings = unstable_initial_gains(self.controller_model, trajectory, controller, gains,
                                                           1.0 / self.Ts,
                                                           self.duration, plants)
            if self.initial_findings:
                raise UnstableInitialGains(gains, self.initial_findings)
        if controller == "adaptive":  # a default gamma from the start's gains, held while the gains move
            adaptation = (adaptation or Adaptation()).for_gains(self.controller_model, trajectory, self.initial.Kd,
                                                                control_rate, self.duration)
        # the NLP's loop: no saturation (the torque limits are its constraints) and no noise input
        self.loop = ClosedLoop(model, self.controller_model, trajectory, controller, duration, control_rate, dt,
                               limits=False, fold="controller", noise=False, adaptation=adaptation)
        self._loop_options = (duration, control_rate, dt, adaptation)   # `simulated_costs`' schedule loop
        self._loop_schedule = None
        self.check = ClosedLoop(model, self.controller_model, trajectory, controller, duration, control_rate, dt,
                                limits=True, fold="controller", adaptation=adaptation)
        # a schedule's re-simulations (the start, constant gains, runs on `check`)
        self.check_schedule = self.check if self.segments == 1 else ClosedLoop(
            model, self.controller_model, trajectory, controller, duration, control_rate, dt, limits=True,
            fold="controller", adaptation=adaptation, segments=self.segments)
        self.compile_time = 0.0
        #: Empty, or the line that said the scenario loop was compiled and why (a first run of its structure).
        self.compile_note = ""
        #: Set (by `tune_gains`' SIGINT and SIGTERM handlers, `rrr_sym._core.ipopt.solve`) to ask IPOPT to stop at
        #: the end of its current iteration.
        self.interrupt = threading.Event()
        self._build()

    def _check_torque_needed(self, plants, t):
        """Refuse a reference that some scenario's plant cannot follow within tau_max (`ReferenceBeyondTorque`):
        gravity at its poses, then its inverse dynamics along it, at the controller samples ``t``."""
        q, qd, qdd = (np.atleast_2d(a) for a in self.trajectory.evaluate(t))
        tau_max = self.model.tau_max
        used, first = [], None
        for sc, plant in zip(self.scenarios, plants):
            need = np.atleast_2d(plant.inverse_dynamics(q, qd, qdd))
            used.append((sc.name, np.abs(need).max(axis=0) / tau_max))
            if first is not None:
                continue
            G = np.atleast_2d(plant.gravity(q))
            for torque, gravity in ((G, True), (need, False)):
                found = first_beyond(torque, tau_max)
                if found is not None:
                    first = (sc.name, found, float(torque[found]), gravity)
                    break
        if first is not None:
            name, (k, j), torque, gravity = first
            unit = as_joint_units("rad", self.model, self.n).label("effort", j)
            raise ReferenceBeyondTorque(name, j + 1, float(t[k]), torque, float(tau_max[j]), gravity, used, unit)

    def _check_damping_floor(self, control_rate):
        """Refuse a damping floor that no gains within the bounds and the stability caps meet."""
        for j, floor in enumerate(self.zeta_floors):
            if self.parametrization == "natural" and floor >= 5.0:
                raise InputError(f"zeta_min: a damping ratio of {self.zeta_min:g} on joint {j + 1} is Kd / (2 sqrt(Kp)) "
                                 f">= {floor:.4g} there (its loop gain is {self.loop_gains[j]:.4g}), at or above the "
                                 f"natural parametrization's upper bound 5; use parametrization gains, or lower "
                                 f"zeta_min")
            need = 2 * floor * np.sqrt(self.kp_bounds[0])
            if need > self.kd_caps[j]:
                cap = ("its discrete-time stability cap" if self.kd_caps[j] < self.kd_bounds[1]
                       else "its upper bound (kd_bounds)")
                raise InputError(f"zeta_min: a damping ratio of {self.zeta_min:g} on joint {j + 1} needs Kd >= "
                                 f"{need:.4g} even at the lowest Kp {self.kp_bounds[0]:g} (kp_bounds), above "
                                 f"{cap} {self.kd_caps[j]:.4g} at {control_rate:g} Hz; lower zeta_min or "
                                 f"kp_bounds[0], widen kd_bounds, or raise control_rate")

    def _onto_damping_floor(self, Kp, Kd) -> list:
        """Raise initial gains (in place) below the damping floor onto it: Kd up to its cap, then Kp down."""
        moved = []
        for j, floor in enumerate(self.zeta_floors):
            need = 2 * floor * np.sqrt(Kp[j])
            if Kd[j] >= need:
                continue
            target = min(need, self.kd_caps[j])
            moved.append(ClippedGain("Kd", j + 1, float(Kd[j]), float(target), "damping"))
            Kd[j] = target
            if need > target:    # Kd's cap is in the way: a lower Kp, at or above its lower bound (checked)
                lower = max(self.kp_bounds[0], (target / (2 * floor)) ** 2)
                moved.append(ClippedGain("Kp", j + 1, float(Kp[j]), float(lower), "damping"))
                Kp[j] = lower
        return moved

    # the decision vector, scaled to be of order one
    def _scale(self):
        g, K = self.initial, self.segments
        if self.parametrization == "gains":
            return np.concatenate([np.tile(g.Kp, K), np.tile(g.Kd, K)])
        omega = np.sqrt(g.Kp)
        return np.concatenate([np.tile(omega, K), np.ones(self.n * K)])

    def gains_of(self, x) -> tuple:
        """(Kp, Kd) as expressions (or arrays) of the scaled decision vector: n K values each, segment by segment."""
        nK, s = self.n * self.segments, self._scale()
        z = [s[k] * x[k] for k in range(2 * nK)]
        if self.parametrization == "gains":
            return casadi.vertcat(*z[:nK]), casadi.vertcat(*z[nK:])
        omega, zeta = casadi.vertcat(*z[:nK]), casadi.vertcat(*z[nK:])
        return omega**2, 2 * zeta * omega

    def _bounds(self):
        n, K, s = self.n, self.segments, self._scale()
        if self.parametrization == "gains":
            lo = np.r_[[self.kp_bounds[0]] * n * K, [self.kd_bounds[0]] * n * K]
            hi = np.r_[[self.kp_bounds[1]] * n * K, np.tile(self.kd_caps, K)]
        else:
            lo = np.r_[[np.sqrt(self.kp_bounds[0])] * n * K, np.tile(np.where(self.zeta_floors > 0, self.zeta_floors,
                                                                               0.05), K)]
            hi = np.r_[[np.sqrt(self.kp_bounds[1])] * n * K, [5.0] * n * K]
        return lo / s, hi / s

    def _check_starts(self, trajectory) -> None:
        """Refuse a scenario whose start (the reference's plus its offset) is outside a joint's position limits."""
        q_ref0 = np.asarray(trajectory.evaluate(0.0)[0], dtype=float)
        units = as_joint_units("rad", self.model, self.n)
        for sc in self.scenarios:
            start = sc.q0(q_ref0)  # checks the offset's length
            found = first_outside(start, self.model.q_limits)
            if found is None:
                continue
            j, lo, hi = found
            unit = units.label("position", j)
            raise InputError(f"scenarios: Scenario {sc.name!r} starts joint {j + 1} at {start[j]:.4g} {unit}, outside "
                             f"its limits [{lo:.4g}, {hi:.4g}] {unit} (the reference's start {q_ref0[j]:.4g} {unit} "
                             f"plus the offset {start[j] - q_ref0[j]:.4g} {unit}); give a smaller offset")

    def _runtime_inputs(self) -> list:
        """Per scenario, the inputs of the compiled scenario loop but the gains (`rrr_sym.tune.scenario_loop`)."""
        q_des0, qd_des0, _ = self.trajectory.evaluate(0.0)
        law = self.loop.law_values(self.initial)
        common = [law[name] for name in self.scenario_loop.law_names]
        inv_e_max = np.zeros(self.n) if self.e_max is None else 1.0 / self.e_max
        common += [self.weights.Q, self.weights.R, self.weights.W, 1.0 / self.model.tau_max, inv_e_max]
        return [[sc.q0(q_des0), np.asarray(qd_des0, float), sc.plant(self.model).params, common]
                for sc in self.scenarios]

    def _build(self):
        self.scenario_loop = ScenarioLoop(self.loop, self.segments, self.derivatives)
        self._evaluator = ScenarioEvaluator(self.scenario_loop, self._runtime_inputs, self.Ki, len(self.scenarios),
                                            self.threads)
        self._callback = ScenarioCallback(self._evaluator)
        self._x, self._costs, self._g_fixed = self._graph(self._callback, keep_names=True)
        self.cost_function = casadi.Function("scenario_costs", [self._x], [casadi.vertcat(*self._costs)])

    def _graph(self, callback, keep_names=False):
        """The decision vector, the scenario costs and the constraints but the epigraph's, over ``callback``."""
        n, K, S = self.n, self.segments, len(self.scenarios)
        x = casadi.MX.sym("x", 2 * n * K + (1 if self.objective == "worst" else 0))
        Kp, Kd = self.gains_of(x)
        Y = casadi.reshape(callback(casadi.vertcat(Kp, Kd)), 1 + 2 * n, S)
        costs = [Y[0, k] for k in range(S)]
        g = [aggregate_ks(Y[1 + j, :]) for j in range(n)]
        names = [f"torque limit, joint {j + 1}" for j in range(n)]
        if self.e_max is not None:
            g += [aggregate_ks(Y[1 + n + j, :]) for j in range(n)]
            names += [f"max tracking error, joint {j + 1}" for j in range(n)]
        where = [f"joint {j + 1}" + (f", segment {s + 1}" if K > 1 else "") for s in range(K) for j in range(n)]
        caps = [float(c) for c in np.tile(self.kd_caps, K)]
        if self.parametrization == "natural":  # Kd = 2 zeta omega is bounded by constraints, not by x's bounds
            lo_kd, hi_kd = self.kd_bounds
            g += [(lo_kd - Kd[i]) / hi_kd for i in range(n * K)] + [(Kd[i] - caps[i]) / hi_kd for i in range(n * K)]
            names += [f"Kd >= {lo_kd:g}, {w}" for w in where]
            names += [f"Kd <= {caps[i]:g}, {where[i]}" for i in range(n * K)]
        # discrete-time stability of the proportional loop: Kp Ts < 2 Kd, with the margin
        if self.kp_bounds[1] * self.Ts > STABILITY_MARGIN * 2 * self.kd_bounds[0]:
            g += [(Kp[i] * self.Ts - STABILITY_MARGIN * 2 * Kd[i]) / (self.kp_bounds[1] * self.Ts)
                  for i in range(n * K)]
            names += [f"Kp Ts <= {STABILITY_MARGIN:g} * 2 Kd, {w}" for w in where]
        if self.parametrization == "gains":  # the damping floor, squared (smooth at Kp = 0), per initial Kd^2
            floors = np.tile(self.zeta_floors, K)
            kd0 = np.tile(np.where(self.initial.Kd > 0, self.initial.Kd, 1.0), K)
            damped = [i for i in range(n * K) if floors[i] > 0]
            g += [((2 * floors[i]) ** 2 * Kp[i] - Kd[i] ** 2) / kd0[i] ** 2 for i in damped]
            names += [f"damping ratio >= {self.zeta_min:g}, {where[i]}" for i in damped]
        if self.objective == "worst":
            names += [f"epigraph, scenario {k + 1}" for k in range(S)]
        if keep_names:
            self.constraint_names = names
        # the schedule's smoothness: squared steps between consecutive segments, relative to the initial gains
        steps = [((Kp[(s + 1) * n + j] - Kp[s * n + j]) / self.initial.Kp[j]) ** 2
                 + ((Kd[(s + 1) * n + j] - Kd[s * n + j]) / self.initial.Kd[j]) ** 2
                 for s in range(K - 1) for j in range(n)]
        self._roughness = casadi.Function("roughness", [x], [sum(steps) if steps else casadi.MX(0)])
        return x, costs, g

    def _objective(self, x, costs, g, scale):
        """The NLP's objective and all its constraints (the epigraph's too) for the objective scale ``f0``."""
        penalty = self.smoothness * scale * self._roughness(x) if self.segments > 1 else 0
        if self.objective == "worst":  # epigraph: minimise f0 s subject to J_s / f0 <= s
            return scale * x[-1] + penalty, list(g) + [c / scale - x[-1] for c in costs]
        return sum(costs) / len(costs) + penalty, list(g)

    def derivative_free(self):
        """The NLP's ``(x, f0) -> (f, g)`` on the compiled scenario loops without derivatives (``g <= 0``
        feasible), for a derivative-free method on the same simulation: Nelder-Mead in the benchmarks."""
        if getattr(self, "_values_function", None) is None:
            loop = ScenarioLoop(self.loop, self.segments, "values")
            evaluator = ScenarioEvaluator(loop, self._runtime_inputs, self.Ki, len(self.scenarios), self.threads)
            evaluator.function = loop.compiled()
            callback = ScenarioCallback(evaluator)
            x, costs, g = self._graph(callback)
            scale = casadi.MX.sym("f0")
            f, g = self._objective(x, costs, g, scale)
            self._values_parts = (loop, evaluator, callback)   # the callback must outlive the function
            self._values_function = casadi.Function("nlp_values", [x, scale], [f, casadi.vertcat(*g)])
        return self._values_function

    def solver(self, max_iter=100, verbose=True):
        """IPOPT on the NLP, and ``f0``, the objective at the initial gains.

        The NLP's objective is the summary's (the mean or worst ``J``, plus
        the schedule's smoothness penalty), so IPOPT's log and
        `TuneResult.cost_history` are in its units; IPOPT works on it scaled
        by ``1 / f0`` (``obj_scaling_factor``).  ``f0`` is the NLP's parameter
        ``p`` (it scales the epigraph variable of ``worst`` and the
        smoothness penalty), so call the solver with ``p=f0``.  The scenario
        loop is compiled once per structure (`compile_note`), every other value
        being an input of it; IPOPT's functions around it are CasADi
        expressions of a few gains, built here in milliseconds.
        """
        x = self._x
        self._compile(verbose)
        f0 = aggregate(self.costs_at(self.x_initial_gains()), self.objective)
        if not np.isfinite(f0) or f0 <= 0:
            self.simulated_costs(self.initial.Kp, self.initial.Kd)     # raises SimulationDiverged if one diverges
            raise OptimizationFailed("Invalid_Number_Detected", 0, self.x_initial_gains(),
                                     "the initial gains give a non-finite or zero cost",
                                     gains=(self.initial.Kp, self.initial.Kd))
        scale = casadi.MX.sym("f0")
        f, g = self._objective(x, self._costs, self._g_fixed, scale)
        self.scale = f0
        nlp = {"x": x, "p": scale, "f": f, "g": casadi.vertcat(*g)}
        opts = self.ipopt_options(max_iter, verbose)
        opts["ipopt.obj_scaling_factor"] = 1.0 / f0
        return casadi.nlpsol("tune", "ipopt", nlp, opts), f0

    def _compile(self, verbose):
        """Compile the scenario loop (or find it cached); ``compile_time`` and `compile_note` say which."""
        why = (f"compiling the tuning problem (first run for this robot, controller, move, horizon, rate"
               f"{', schedule' if self.segments > 1 else ''}): {self.model.name}, {self.controller}, "
               f"{self.duration:g} s at {1 / self.Ts:g} Hz{f', {self.segments} segments' if self.segments > 1 else ''}")
        def check_loop():   # the re-simulations' loop, built beside it (a compiler on each core)
            with contextlib.suppress(native.CompileError):   # its run() falls back and warns
                self.check.compiled()
                if self.check_schedule is not self.check:
                    self.check_schedule.compiled()

        with ThreadPoolExecutor(max_workers=1) as pool:
            pool.submit(check_loop)
            try:
                self.scenario_loop.compiled(note=why + "...")
            except native.CompileError as exc:
                native.warn_fallback(exc, stacklevel=3)
                self._evaluator.function = None
                return
        self._evaluator.function = self.scenario_loop.compiled()
        self.compile_time = self.scenario_loop.compile_time
        self.compile_note = f"{why}: {self.compile_time:.1f} s" if self.compile_time > 0 else ""
        # the re-simulations' loops may be rebuilt when the scenario loop is cached (e.g. a deleted library)
        rebuilt = sum(loop.compile_time for loop in {id(self.check): self.check,
                                                    id(self.check_schedule): self.check_schedule}.values())
        if rebuilt > 0:
            self.compile_time += rebuilt
            self.compile_note = "; ".join(n for n in (self.compile_note, f"compiling the re-simulation loop (not "
                                                      f"cached): {rebuilt:.1f} s") if n)
        if self.compile_note and verbose:
            print(f"rrr_sym.tune: {self.compile_note}", file=sys.stderr, flush=True)

    @property
    def evaluations(self) -> int:
        """Runs of the compiled scenario loops so far (one per point IPOPT asked about)."""
        return self._evaluator.evaluations

    def ipopt_options(self, max_iter=100, verbose=True) -> dict:
        """The options of `solver`'s ``nlpsol``: IPOPT's settings and the iteration callback that stops it
        (``User_Requested_Stop``) once `interrupt` has been set, e.g. by Ctrl-C during `tune_gains`."""
        ng = len(self._g_fixed) + (len(self._costs) if self.objective == "worst" else 0)
        self._stop = StopWhenInterrupted(self.interrupt, self._x.numel(), ng, 1)   # p: f0
        return {"ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": int(max_iter),
                "ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": 1e-8, "ipopt.acceptable_tol": 1e-5, "iteration_callback": self._stop,
                # a schedule's optimum is flat along its many gains (and it starts at the constant optimum,
                # `tune_gains`): stop once the objective has stalled near a stationary point
                **({"ipopt.acceptable_iter": 5, "ipopt.acceptable_obj_change_tol": SCHEDULE_OBJ_CHANGE,
                    "ipopt.acceptable_tol": SCHEDULE_ACCEPTABLE_TOL} if self.segments > 1 else {})}

    def x_initial_gains(self):
        """The initial gains as a scaled decision vector, without the epigraph variable."""
        return self.x_of(self.initial.Kp, self.initial.Kd)

    def x_of(self, Kp, Kd):
        """Constant gains ``Kp, Kd`` (n values each) in every segment, as a scaled decision vector without
        the epigraph variable (a schedule's start from the constant optimum)."""
        Kp, Kd = np.asarray(Kp, float).ravel(), np.asarray(Kd, float).ravel()
        if self.parametrization == "gains":
            z = np.concatenate([np.tile(Kp, self.segments), np.tile(Kd, self.segments)])
        else:
            omega = np.sqrt(Kp)
            z = np.concatenate([np.tile(omega, self.segments), np.tile(Kd / (2 * omega), self.segments)])
        return z / self._scale()

    def x_initial(self, scale=1.0, start=None):
        """The initial gains (or constant gains ``start = (Kp, Kd)`` in every segment) as a scaled decision
        vector (with the epigraph variable for ``worst``)."""
        x = self.x_initial_gains() if start is None else self.x_of(*start)
        if self.objective == "worst":
            x = np.append(x, self.costs_at(x).max() / scale)
        return x

    def simulated_costs(self, Kp, Kd) -> np.ndarray:
        """The scenario costs ``J_s`` by the compiled loop (no saturation, as in the NLP) and NumPy."""
        gains = self.gains(Kp, Kd)
        loop = self.loop
        if isinstance(gains, GainSchedule):    # the loop of K segments, built (and compiled) on first use
            if self._loop_schedule is None:
                duration, control_rate, dt, adaptation = self._loop_options
                self._loop_schedule = ClosedLoop(self.model, self.controller_model, self.trajectory, self.controller,
                                                 duration, control_rate, dt, limits=False, fold="controller",
                                                 noise=False, adaptation=adaptation, segments=self.segments)
            loop = self._loop_schedule
        q_des0, qd_des0, _ = self.trajectory.evaluate(0.0)
        return np.array([scenario_cost(loop.run(gains, q0=sc.q0(q_des0), qd0=qd_des0,
                                                     p_plant=sc.plant(self.model).params), self.weights)
                         for sc in self.scenarios])

    def costs_at(self, x) -> np.ndarray:
        """The scenario costs ``J_s`` at a decision vector, from the NLP's own loop."""
        x = np.asarray(x, dtype=float).ravel()[: 2 * self.n * self.segments]
        Kp, Kd = (np.array(v, dtype=float).ravel() for v in self.gains_of(x))
        return self._evaluator.values(np.concatenate([Kp, Kd]))[0, :].copy()

    def gains(self, Kp, Kd):
        """The loop's gains for NLP gains ``Kp, Kd`` (n K values each): a `Gains`, or with segments a `GainSchedule`."""
        Kp, Kd = np.asarray(Kp, float).ravel(), np.asarray(Kd, float).ravel()
        if Kp.size == self.n:
            return Gains(Kp, Kd, self.Ki)
        return GainSchedule(Kp.reshape(self.segments, self.n), Kd.reshape(self.segments, self.n), self.Ki,
                            self.scenario_loop.starts[:-1] * self.Ts)

    def bounds(self):
        lo, hi = self._bounds()
        if self.objective == "worst":
            lo, hi = np.append(lo, 0.0), np.append(hi, np.inf)
        return lo, hi

    def torque_at_perfect_tracking(self) -> list:
        """Per scenario, `torque_at_perfect_tracking`: the feedback-torque term if the arm followed the reference."""
        return [torque_at_perfect_tracking(self.controller_model, sc.plant(self.model), self.trajectory,
                                           self.controller, self.loop.t,
                             self.weights) for sc in self.scenarios]

    def on_bounds(self, Kp, Kd) -> tuple:
        """`gains_on_bounds` with this problem's bounds and parametrization (every segment of a schedule).

        Parameters
        ----------
        Kp, Kd : array_like, shape (n,) or (n K,)
        """
        Kp, Kd = np.asarray(Kp, float).ravel(), np.asarray(Kd, float).ravel()
        hits = []
        for s in range(self.segments):
            part = slice(s * self.n, (s + 1) * self.n)
            found = gains_on_bounds(Kp[part], Kd[part], self.kp_bounds, self.kd_bounds, self.parametrization,
                                    self.zeta_min if self.zeta_floors.any() else None, kd_caps=self.kd_caps,
                                    Ts=self.Ts, loop_gains=self.loop_gains)
            hits += [GainOnBound(h.gain, h.joint, h.side, h.value, h.bound, h.reason, segment=s + 1)
                     if self.segments > 1 else h for h in found]
        return tuple(hits)

    def resimulate(self, Kp, Kd):
        """Every scenario re-simulated by the plain compiled simulator, saturation on."""
        gains = self.gains(Kp, Kd)
        loop = self.check_schedule if isinstance(gains, GainSchedule) else self.check
        q_des0 = self.trajectory.evaluate(0.0)
        results, costs = [], []
        for sc in self.scenarios:
            result = loop.run(gains, q0=sc.q0(q_des0[0]), qd0=q_des0[1], p_plant=sc.plant(self.model).params)
            results.append(result)
            costs.append(scenario_cost(result, self.weights))
        return results, costs
