"""PD-gain optimisation through the simulated closed loop, with IPOPT and exact gradients.

The problem, for the decision variables ``Kp, Kd`` (per joint; or natural
frequency ``w`` and damping ratio ``z``, ``Kp = w^2``, ``Kd = 2 z w``)::

    minimise   mean_s J_s     (or max_s J_s, in epigraph form)
    J_s = Ts sum_k [ e_k^T Q e_k + ed_k^T R ed_k + (tau_k - tau_ff,k)^T W (tau_k - tau_ff,k) ]
    (plus, with a gain schedule, its smoothness penalty: see `GainProblem`)
    subject to |tau_i(t_k)| <= tau_max_i  at every controller sample of every scenario,
               Kd_i >= 2 zeta_min sqrt(Kp_i)  (optional),  |e_i(t_k)| <= e_max_i (optional),
               bounds on Kp and Kd,
               Kd_i <= 0.5 * 2 / (Ts max_{s,t} G_ii)  and  Kp_i Ts <= 0.5 * 2 Kd_i  (discrete-time stability)

over scenarios ``s`` (plant variants: payloads, mass errors, initial offsets;
the controller's model stays nominal), where ``e = q_d - q``, ``ed = qd_d -
qd``, ``tau_ff`` is the controller's torque with zero gains (its
feedforward) and ``Q, R, W`` are diagonal weights.  The torque constraints
enter the NLP aggregated per joint by a Kreisselmeier-Steinhauser function,
a smooth upper bound of the maximum over all samples and scenarios, so a
feasible solution respects every sample; the tuned gains are then
re-simulated with the plain simulator (with saturation on) and checked.

The last two keep the search inside the stable region of the sampled
loop (`rrr_sym.stability`: one joint's loop at the rate ``1/Ts`` is stable
exactly for ``Kp Ts / 2 < Kd < 2 / (Ts g)``, ``g`` its diagonal entry of
``G = M^-1``, or ``M^-1 M^`` for ``ctc``), halved (`STABILITY_MARGIN`):
the bound is one joint's, and the coupling between the joints through
``G`` makes the loop unstable well inside it (a 10 % margin let IPOPT reach
a coupled unstable loop when tuning PD + G on the seed arm); ``G`` is taken
along the reference over every scenario's plant.  The initial gains are
clipped into the bounds (and the stability cap on Kd) first, and refused
if their sampled loop is unstable (`rrr_sym.stability.check_gains`).

The ``adaptive`` controller is tuned the same way, its ``Kp = Kd Lambda``
and ``Kd`` (the gain on s) being the decision variables, with its
`rrr_sym.control.Adaptation` held (``GainProblem(adaptation=...)``): ``Kd``
feeds back a torque, so its cap is PD's (``G = M^-1``), and ``Kp Ts <= 2
STABILITY_MARGIN Kd`` is ``Lambda Ts <= 1``; `rrr_sym.stability.check_gains`
(whose linearisation is of the other laws) is not run for it.  ``smc`` is
not tuned: its switching term ``K sat(s / phi)`` makes the cost kinked in
the gains wherever a sample crosses the layer's edge, and IPOPT does not
converge on it (on the default task, with the layer following Kd, it stalls
after a few hundred iterations with the cost within 0.4 % of its start).

Single shooting: the decision variables are just 2n gains (2 n K with a
gain schedule of K segments, ``schedule=K``) and the closed loop is stable
over the gain bounds, so the simulation itself is the constraint-free
forward map.  What is compiled is one scenario's loop
(`rrr_sym._tune_loop.ScenarioLoop`): it returns ``J_s`` and the running
Kreisselmeier-Steinhauser aggregates of the torque and error ratios, with
their exact derivatives in the gains (sensitivities carried alongside the
RK4 step, or reverse mode for a schedule's many gains), every value that is
not structure (weights, plants, initial states, limits, ``e_max``) being an
input, so that changing them never recompiles; it is compiled once per
robot, controller, move, horizon, rate and schedule, cached by the hash of
its graph, and the run that compiles says so (`TuneResult.compile_note`).
IPOPT sees it through a CasADi callback that runs each scenario once per
point (on two threads) and serves the objective, the constraints and both
their derivatives from that run; the aggregation over the scenarios, the
stability and damping constraints and the epigraph are CasADi expressions of
the few decision variables, with a limited-memory Hessian.
"""
from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import casadi
import numpy as np

from . import _files, _inputs, _native
from ._tune_loop import KS_RHO as _KS_RHO, ScenarioLoop, aggregate_ks
from .control import DEFAULT_GAINS, GAIN_MAX, REGRESSOR_CONTROLLERS, Gains, GainSchedule, scaled_inertia
from .simulate import ClosedLoop, SimulationResult, _periods, _segments

__all__ = ["UnstableInitialGains", "OptimizationFailed", "Scenario", "Weights", "CostTerms", "GainOnBound", "ClippedGain", "TuneResult",
           "tune_gains", "cost_terms", "scenario_cost", "aggregate_terms", "torque_at_perfect_tracking",
           "gains_on_bounds", "stability_caps", "unstable_initial_gains", "DEFAULT_SCENARIOS", "INITIAL_GAINS",
           "BOUND_RTOL", "STABILITY_MARGIN", "GAIN_MAX", "main"]

#: Aggregation sharpness of the Kreisselmeier-Steinhauser constraints (the compiled loop's, `rrr_sym._tune_loop`).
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

#: A tuned gain within this fraction of a bound (of the bound's magnitude, or of the range for a bound of 0)
#: ended on it: IPOPT's interior point stops a relative 1e-8 or so inside an active bound.
BOUND_RTOL = 1e-3

#: The search keeps Kd and Kp this fraction inside their discrete-time stability bounds (see the module docstring).
STABILITY_MARGIN = 0.5

#: The controllers `GainProblem` tunes.
TUNED_CONTROLLERS = ("ctc", "pdg", "pid", "adaptive")

#: The default initial gains (Kp, Kd) by controller: `rrr_sym.control.DEFAULT_GAINS` (gains above
#: `rrr_sym.control.GAIN_MAX` are refused).
INITIAL_GAINS = DEFAULT_GAINS


class UnstableInitialGains(ValueError):
    """The initial gains make the sampled loop unstable for a plant (`unstable_initial_gains`); nothing was built.

    Attributes
    ----------
    gains : Gains
        The initial gains checked (after clipping into the bounds).
    findings : list of rrr_sym.stability.StabilityFinding
    """

    def __init__(self, gains, findings):
        self.gains, self.findings = gains, list(findings)
        super().__init__(f"initial: the initial gains Kp {_rounded(gains.Kp)}, Kd {_rounded(gains.Kd)} make the "
                         f"sampled loop unstable: {self.findings[0].message}; start from smaller gains")


class OptimizationFailed(RuntimeError):
    """IPOPT did not solve the problem, or its solution violates a constraint when re-simulated."""

    def __init__(self, status: str, iterations: int, x, detail: str = "", gains=None, segments: int = 1):
        self.status, self.iterations, self.x = status, iterations, np.asarray(x, dtype=float)
        #: The gains ``(Kp, Kd)`` of the last iterate (None if unknown); ``x`` is IPOPT's scaled vector.
        self.gains = None if gains is None else tuple(np.asarray(g, dtype=float).ravel() for g in gains)
        extra = f"; {detail}" if detail else ""
        if self.gains is not None and segments > 1:   # a schedule: one row of Kp and Kd per segment
            rows = "; ".join(f"segment {k + 1}: Kp {_rounded(kp)}, Kd {_rounded(kd)}" for k, (kp, kd) in
                             enumerate(zip(self.gains[0].reshape(segments, -1), self.gains[1].reshape(segments, -1))))
            last = f"; gains of the last iterate: {rows}"
        elif self.gains is not None:
            last = (f"; gains of the last iterate: Kp {_rounded(self.gains[0])}, Kd {_rounded(self.gains[1])}")
        else:
            last = f"; last iterate {np.round(self.x, 6).tolist()}"
        super().__init__(f"gain optimisation failed: IPOPT status {status} after {iterations} iterations"
                         f"{extra}{last}")


def _rounded(values) -> list:
    """Values to 4 significant digits, for messages."""
    return [float(f"{v:.4g}") for v in np.asarray(values, dtype=float).ravel()]


@dataclass(frozen=True)
class Scenario:
    """A plant variant: a payload (kg) at the tool, link masses and inertias scaled by ``1 + mass_error``,
    and an initial offset (SI: rad on revolute joints, m on prismatic ones) from the reference.

    Attributes
    ----------
    name : str
    payload : float
        Finite, >= 0 (kg).
    mass_error : float
        Finite, > -1.
    offset : tuple of float
        Empty (none), one value for every joint, or one per joint, finite, in SI:
        rad for a revolute joint, m for a prismatic one (one value for every
        joint is in both units at once: give one per joint on a robot with both).
    """

    name: str
    payload: float = 0.0
    mass_error: float = 0.0
    offset: tuple = ()

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise ValueError(f"Scenario: name: expected a string, got {_inputs.describe(self.name)}")
        where = f"Scenario {self.name!r}"
        object.__setattr__(self, "payload", _inputs.number(self.payload, f"{where}: payload", lo=0, unit="kg"))
        object.__setattr__(self, "mass_error", _inputs.number(self.mass_error, f"{where}: mass_error", lo=-1,
                                                              lo_open=True))
        raw = self.offset
        if not isinstance(raw, (str, bytes)) and np.ndim(raw) == 0:
            raw = [raw]
        size = 1 if isinstance(raw, (str, bytes)) else len(raw)
        offset = tuple(float(x) for x in _inputs.vector(raw, size, f"{where}: offset")) if size else ()
        object.__setattr__(self, "offset", offset)

    def plant(self, model):
        plant = scaled_inertia(model, 1.0 + self.mass_error) if self.mass_error else model
        return plant.with_params(payload=model.param("payload") + self.payload) if self.payload else plant

    def q0(self, q_ref0):
        n = len(q_ref0)
        if len(self.offset) not in (0, 1, n):
            raise ValueError(f"Scenario {self.name!r}: offset: expected 1 or {n} values, got {len(self.offset)}")
        offset = np.zeros(n) if not len(self.offset) else np.broadcast_to(self.offset, n)
        return np.asarray(q_ref0, float) + offset


DEFAULT_SCENARIOS = (Scenario("payload 0 kg"), Scenario("payload 0.25 kg", payload=0.25),
                     Scenario("payload 0.5 kg", payload=0.5))


@dataclass(frozen=True)
class Weights:
    """Diagonal weights, per joint: ``Q`` on the error (1/rad^2/s), ``R`` on its rate, ``W`` on the feedback torque."""

    Q: np.ndarray
    R: np.ndarray
    W: np.ndarray

    def __post_init__(self):
        n = np.size(self.Q)
        for name in ("Q", "R", "W"):
            object.__setattr__(self, name, _inputs.vector(getattr(self, name), n, f"weights: {name}", lo=0))
        if not (self.Q.any() or self.R.any() or self.W.any()):
            raise ValueError("weights: expected at least one weight > 0 in Q, R or W, got all zero "
                             "(the cost would be zero for every gain)")

    @classmethod
    def for_joints(cls, n, Q=1.0, R=0.0, W=1e-2):
        """Weights for n joints; a scalar applies to every joint."""
        n = _inputs.integer(n, "weights: n", lo=1)
        return cls(*(_inputs.vector(v, n, f"weights: {name}", broadcast=True, lo=0)
                     for name, v in (("Q", Q), ("R", R), ("W", W))))


@dataclass(frozen=True)
class CostTerms:
    """The three terms of a cost ``J`` (see the module docstring): ``J = error + rate + torque``.

    Attributes
    ----------
    error : float
        ``Ts sum_k e_k^T Q e_k``, the tracking error term.
    rate : float
        ``Ts sum_k ed_k^T R ed_k``, the error-rate term.
    torque : float
        ``Ts sum_k u_k^T W u_k``, ``u = tau - tau_ff``, the feedback-torque term.
    """

    error: float
    rate: float
    torque: float

    @property
    def total(self) -> float:
        """``error + rate + torque``: the cost."""
        return self.error + self.rate + self.torque

    def to_dict(self) -> dict:
        """``{"error", "rate", "torque", "total"}`` as floats."""
        return {"error": self.error, "rate": self.rate, "torque": self.torque, "total": self.total}


@dataclass(frozen=True)
class GainOnBound:
    """A tuned gain that ended on one of its bounds (within `BOUND_RTOL`).

    Attributes
    ----------
    gain : {"Kp", "Kd", "omega", "zeta"}
        The gain, or (``omega = sqrt(Kp)``, ``zeta = Kd / (2 sqrt(Kp))``) a
        variable of the natural parametrization, or the damping ratio of
        ``zeta_min``.
    joint : int
        The joint, counted from 1 (as in messages and ``tune_summary.json``).
    side : {"lower", "upper"}
    value : float
        The tuned value.
    bound : float
        The bound it ended on.
    reason : {"bounds", "stability"}
        ``bounds``: a bound the task set (``kp_bounds``, ``kd_bounds``,
        ``zeta_min``); ``stability``: the discrete-time stability cap of
        `stability_caps` (Kd) or ``Kp Ts <= STABILITY_MARGIN 2 Kd`` (Kp),
        which widening the bounds does not move (raising the control rate does).
    segment : int
        The segment of a gain schedule, counted from 1; 0 for constant gains.
    """

    gain: str
    joint: int
    side: str
    value: float
    bound: float
    reason: str = "bounds"
    segment: int = 0

    def to_dict(self) -> dict:
        """The attributes as a dict of plain values (``segment`` only for a schedule's gain)."""
        out = {"gain": self.gain, "joint": self.joint, "side": self.side, "value": self.value, "bound": self.bound,
               "reason": self.reason}
        return out | ({"segment": self.segment} if self.segment else {})


@dataclass(frozen=True)
class ClippedGain:
    """An initial gain moved into the search box before the optimisation started.

    Attributes
    ----------
    gain : {"Kp", "Kd"}
    joint : int
        Counted from 1.
    given, clipped : float
        The initial value asked for, and the start the optimisation used.
    reason : {"bounds", "stability"}
        Into ``kp_bounds``/``kd_bounds``, or under the stability cap on Kd (`stability_caps`).
    """

    gain: str
    joint: int
    given: float
    clipped: float
    reason: str = "bounds"

    @property
    def message(self) -> str:
        """``initial Kp 400 of joint 1 clipped to the bound 300``."""
        what = "the bound" if self.reason == "bounds" else "the discrete-time stability cap"
        return f"initial {self.gain} {self.given:g} of joint {self.joint} clipped to {what} {self.clipped:.4g}"

    def to_dict(self) -> dict:
        """The attributes and the message as a dict of plain values."""
        return {"gain": self.gain, "joint": self.joint, "given": self.given, "clipped": self.clipped,
                "reason": self.reason, "message": self.message}


@dataclass
class TuneResult:
    """What `tune_gains` found.

    Attributes
    ----------
    gains : Gains or GainSchedule
        The tuned gains: a `rrr_sym.control.GainSchedule` when tuned with
        ``schedule`` > 1 (its equal segments, see `GainProblem`).
    initial : Gains
        The initial gains (the start of the search: the gains asked for
        clipped into the bounds, see ``clipped``; every segment of a schedule
        starts there); ``Ki`` (``pid``, or CTC with integral action) is the
        initial one, held fixed.
    cost, initial_cost : float
        The objective (mean or worst over the scenarios) of the two, from re-simulation.
    scenario_costs, initial_scenario_costs : list of float
    after, before : list of SimulationResult
        Re-simulations (saturation on) of every scenario.
    status : str
        IPOPT's return status; ``iterations`` its iteration count.
    cost_history : list of float
        IPOPT's objective per iteration, in the units of ``cost`` (the mean or
        worst ``J`` of the NLP's loop, without saturation): ``cost_history[0]``
        is ``initial_cost`` when the initial gains do not saturate.
    wall_time, compile_time : float
        Seconds for the whole tuning, and of it for compiling (0 when cached).
    scenarios : tuple of Scenario
    warning : str
        Empty, or why the result deserves a second look.
    terms, initial_terms : CostTerms
        ``cost`` and ``initial_cost`` split into their terms (the mean of
        each over the scenarios, or the worst scenario's terms).
    scenario_terms, initial_scenario_terms : list of CostTerms
        Each scenario's ``J_s`` split.
    scenario_torque_at_perfect_tracking : list of float
        Per scenario, the torque term of ``J_s`` if the arm followed the
        reference exactly (`torque_at_perfect_tracking`): a reference point,
        not a lower bound (a loop that tracks worse feeds back another torque).
    torque_at_perfect_tracking : float
        Those aggregated as ``cost`` is (mean, or the worst scenario's).
    on_bounds : tuple of GainOnBound
        Every tuned gain that ended on a bound (`gains_on_bounds`); empty if none.
    clipped : tuple of ClippedGain
        The initial gains moved into the search box before the start; empty if none.
    kd_caps : ndarray, shape (n,)
        The upper bound the search used for each joint's Kd: the smaller of
        ``kd_bounds[1]`` and the stability cap (`stability_caps`).
    control_rate : float
        The controller rate (Hz) the caps are for.
    compile_note : str
        Empty when the tuning problem was cached; else the line that said it
        was compiled, why (the first run of its structure: robot,
        controller, move, horizon, rate, schedule) and how long it took.
    evaluations : int
        Runs of the compiled scenario loops (each scenario's cost,
        constraints and their derivatives at one point of IPOPT's).
    smoothness : float
        The schedule's smoothness weight (0 for constant gains); IPOPT's
        objective (`cost_history`) includes its penalty, ``cost`` does not.
    """

    gains: Gains
    initial: Gains
    cost: float
    initial_cost: float
    scenario_costs: list
    initial_scenario_costs: list
    after: list
    before: list
    status: str
    iterations: int
    cost_history: list = field(default_factory=list)
    wall_time: float = 0.0
    compile_time: float = 0.0
    scenarios: tuple = ()
    warning: str = ""
    terms: CostTerms = None
    initial_terms: CostTerms = None
    scenario_terms: list = field(default_factory=list)
    initial_scenario_terms: list = field(default_factory=list)
    scenario_torque_at_perfect_tracking: list = field(default_factory=list)
    torque_at_perfect_tracking: float = 0.0
    on_bounds: tuple = ()
    clipped: tuple = ()
    kd_caps: np.ndarray = None
    control_rate: float = 0.0
    compile_note: str = ""
    evaluations: int = 0
    smoothness: float = 0.0

    def stability_capped(self, kd_bounds) -> list:
        """The joints whose Kd upper bound is the stability cap, not ``kd_bounds[1]``: ``(joint from 1, cap)``.

        Parameters
        ----------
        kd_bounds : (float, float)
            The task's bounds on Kd.
        """
        if self.kd_caps is None:
            return []
        return [(j + 1, float(c)) for j, c in enumerate(self.kd_caps) if c < kd_bounds[1]]

    def comparison(self, angles: str = "deg") -> list:
        """Per scenario, RMS error, max error and peak |tau| per joint, initial and tuned, in shown units.

        Parameters
        ----------
        angles : {"deg", "rad"}
            The unit of revolute joints' errors (prismatic joints in m; torques in N m or N), as
            `rrr_sym.units.JointUnits`.

        Returns
        -------
        list of dict
            One per scenario: ``{"scenario": name, "units": {"error": [...], "torque": [...]},
            "rms_error": {"before": [...], "after": [...]}, "max_error": {...}, "peak_tau": {...}}``,
            lists of one value per joint.
        """
        from .units import JointUnits

        units = JointUnits(self.after[0], angles)
        rows = []
        for scenario, before, after in zip(self.scenarios, self.before, self.after):
            row = {"scenario": scenario.name,
                   "units": {"error": units.labels("position"), "torque": units.labels("effort")}}
            for key, quantity in (("rms_error", "position"), ("max_error", "position"), ("peak_tau", "effort")):
                row[key] = {label: units.show(quantity, getattr(run, key)).tolist()
                            for label, run in (("before", before), ("after", after))}
            rows.append(row)
        return rows


def cost_terms(result: SimulationResult, weights: Weights) -> CostTerms:
    """``J_s`` of a simulation split into its terms, computed in NumPy from its samples.

    Parameters
    ----------
    result : SimulationResult
        A run recorded at every controller sample (``record_every = 1``).
    weights : Weights
        For the result's joints.

    Returns
    -------
    CostTerms
    """
    e, ed = result.error, result.qd_des - result.qd
    u = result.tau - result.tau_feedforward
    return CostTerms(error=float(result.dt * np.sum(e**2 * weights.Q)),
                     rate=float(result.dt * np.sum(ed**2 * weights.R)),
                     torque=float(result.dt * np.sum(u**2 * weights.W)))


def scenario_cost(result: SimulationResult, weights: Weights) -> float:
    """``J_s`` of a simulation, computed in NumPy from its samples (a check on the NLP's cost).

    Parameters
    ----------
    result : SimulationResult
        A run recorded at every controller sample.
    weights : Weights
        For the result's joints.
    """
    return cost_terms(result, weights).total


def aggregate_terms(terms, objective) -> CostTerms:
    """The terms of the aggregated cost: the mean of each over the scenarios, or the worst scenario's.

    Parameters
    ----------
    terms : sequence of CostTerms
        One per scenario, at least one.
    objective : {"mean", "worst"}
    """
    terms = list(terms)
    if objective == "worst":
        return max(terms, key=lambda c: c.total)
    return CostTerms(*(float(np.mean([getattr(c, k) for c in terms])) for k in ("error", "rate", "torque")))


def torque_at_perfect_tracking(model, plant, trajectory, controller, t, weights) -> float:
    """The feedback-torque term of ``J_s`` if the arm followed the reference exactly.

    Tracking the reference exactly, the controller's torque is its zero-gain
    torque ``tau_ff`` at the reference, and the plant needs its own inverse
    dynamics there; the feedback ``u`` must supply the difference::

        u_k = ID_plant(q_d, qd_d, qdd_d)(t_k) - tau_ff(q_d, qd_d, qdd_d)(t_k)
        T = Ts sum_k u_k^T W u_k

    with ``tau_ff = ID_model`` for ``ctc`` (``u`` is what the model lacks:
    0 for an exact model, a payload's weight otherwise), ``G_model(q_d)`` for
    ``pdg`` (the inertial and Coriolis torque of the move, nonzero with no
    payload) and 0 for ``pid`` (the whole inverse dynamics).  It is a
    reference point, not a lower bound: the tuned torque term can end below
    it, by tracking a little worse where that costs less in the error term.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model of the arm.
    plant : rrr_sym.Model
        The simulated arm (a scenario's `Scenario.plant`).
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : {"ctc", "pdg", "pid", "adaptive"}
        (``adaptive``'s torque at the reference, ``Y_sl(q_d, qd_d, qd_d, qdd_d) pi^``, is ``ID_model``, as ``ctc``'s.)
    t : ndarray, shape (K + 1,)
        The controller's sample times, evenly spaced.
    weights : Weights

    Returns
    -------
    float
    """
    _inputs.choice(controller, TUNED_CONTROLLERS, "controller")
    t = np.asarray(t, dtype=float)
    q, qd, qdd = (np.atleast_2d(a) for a in trajectory.evaluate(t))
    need = np.atleast_2d(plant.inverse_dynamics(q, qd, qdd))
    if controller in ("ctc", "adaptive"):
        need = need - np.atleast_2d(model.inverse_dynamics(q, qd, qdd))
    elif controller == "pdg":
        need = need - np.atleast_2d(model.gravity(q))
    Ts = float(t[1] - t[0]) if t.size > 1 else 0.0
    return float(Ts * np.sum(need**2 * weights.W))


def gains_on_bounds(Kp, Kd, kp_bounds, kd_bounds, parametrization="gains", zeta_min=None,
                    rtol=BOUND_RTOL, kd_caps=None, Ts=None) -> tuple:
    """Every gain within ``rtol`` of a bound of `GainProblem`'s, once, in the terms the NLP bounds it.

    ``gains``: Kp against ``kp_bounds``, Kd against ``kd_bounds``, with
    ``zeta_min`` the damping ratio ``zeta = Kd / (2 sqrt(Kp))`` against it.
    ``natural``: ``omega = sqrt(Kp)`` against ``sqrt(kp_bounds)`` (Kp is
    not reported again), ``zeta`` against ``[zeta_min or 0.05, 5]`` and Kd
    against ``kd_bounds`` (constraints there).  With ``kd_caps``, Kd's upper
    bound is ``min(kd_bounds[1], kd_caps[j])``, reported with reason
    ``stability`` where the cap is the smaller; with ``Ts``, Kp on
    ``STABILITY_MARGIN 2 Kd / Ts`` (below ``kp_bounds[1]``) is too.

    Parameters
    ----------
    Kp, Kd : array_like, shape (n,)
        The tuned gains.
    kp_bounds, kd_bounds : (float, float)
        ``(lower, upper)``.
    parametrization : {"gains", "natural"}
    zeta_min : float, optional
    rtol : float
        Tolerance, relative to the bound (to the range for a bound of 0).
    kd_caps : array_like, shape (n,), optional
        The stability caps on Kd (`stability_caps`).
    Ts : float, optional
        The controller period (s), for the stability constraint on Kp.

    Returns
    -------
    tuple of GainOnBound
        In the order Kp, Kd, omega, zeta, and by joint within each.
    """
    Kp, Kd = np.asarray(Kp, dtype=float).ravel(), np.asarray(Kd, dtype=float).ravel()
    n = Kp.size
    omega = np.sqrt(Kp)
    zeta = Kd / (2 * np.where(omega > 0, omega, np.inf))
    caps = np.full(n, np.inf) if kd_caps is None else np.asarray(kd_caps, dtype=float).ravel()

    def per_joint(lo, hi, reason_hi="bounds"):
        return [(lo, hi, "bounds", reason_hi)] * n

    kd_upper = [(kd_bounds[0], min(kd_bounds[1], c), "bounds", "stability" if c < kd_bounds[1] else "bounds")
                for c in caps]
    kp_upper = per_joint(*kp_bounds)
    if Ts is not None:
        stable = STABILITY_MARGIN * 2 * Kd / Ts
        kp_upper = [(kp_bounds[0], min(kp_bounds[1], c), "bounds", "stability" if c < kp_bounds[1] else "bounds")
                    for c in stable]
    if parametrization == "natural":
        omega_bounds = [(np.sqrt(lo), np.sqrt(hi), r_lo, r_hi) for lo, hi, r_lo, r_hi in kp_upper]
        checks = [("Kd", Kd, kd_upper), ("omega", omega, omega_bounds),
                  ("zeta", zeta, per_joint(zeta_min or 0.05, 5.0))]
    else:
        checks = [("Kp", Kp, kp_upper), ("Kd", Kd, kd_upper)]
        if zeta_min is not None:
            checks += [("zeta", zeta, per_joint(zeta_min, None))]
    checks.sort(key=lambda c: ("Kp", "Kd", "omega", "zeta").index(c[0]))
    hits = []
    for name, values, bounds in checks:
        for j, (v, (lo, hi, r_lo, r_hi)) in enumerate(zip(values, bounds)):
            span = (hi - lo) if hi is not None else abs(lo)
            for side, bound, reason in (("lower", lo, r_lo), ("upper", hi, r_hi)):
                if bound is None:
                    continue
                tol = rtol * (abs(bound) if bound else span)
                if abs(v - bound) <= tol:
                    hits.append(GainOnBound(name, j + 1, side, float(v), float(bound), reason))
                    break
    return tuple(hits)


def stability_caps(model, trajectory, controller, control_rate, t, plants=None) -> np.ndarray:
    """Per joint, the largest Kd the search may use: `STABILITY_MARGIN` of the discrete-time bound.

    One joint's sampled loop is stable only for ``Kd Ts g < 2`` (see
    `rrr_sym.stability`), ``g`` the joint's diagonal entry of the loop gain
    ``G`` (`rrr_sym.stability.loop_gain`: ``M^-1``, or ``M^-1 M^`` for
    ``ctc``), so the cap is ``STABILITY_MARGIN * 2 / (Ts max g)``, the
    maximum over the reference samples ``t`` and every plant.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model.
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : {"ctc", "pdg", "pid", "adaptive"}
    control_rate : float
        The controller rate (Hz).
    t : ndarray, shape (N,)
        The reference times to look at (s).
    plants : sequence of rrr_sym.Model, optional
        The simulated arms (default: the model itself).

    Returns
    -------
    ndarray, shape (n,)
        In the units of Kd; inf for a joint whose ``g`` is never positive.
    """
    from .stability import loop_gain

    q = np.atleast_2d(np.asarray(trajectory.evaluate(np.asarray(t, dtype=float))[0], dtype=float))
    worst = np.zeros(model.n)
    for plant in plants or (model,):
        g = np.diagonal(loop_gain(plant, model, controller, q), axis1=1, axis2=2)
        worst = np.maximum(worst, np.nanmax(np.where(np.isfinite(g), g, 0.0), axis=0))
    with np.errstate(divide="ignore"):
        return np.where(worst > 0, STABILITY_MARGIN * 2.0 * control_rate / np.where(worst > 0, worst, 1.0), np.inf)


def unstable_initial_gains(model, trajectory, controller, initial, control_rate, duration, plants=None) -> list:
    """`rrr_sym.stability.check_gains` of the initial gains for every plant: the findings, first plant first.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model.
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : {"ctc", "pdg", "pid", "adaptive"}
    initial : rrr_sym.control.Gains
    control_rate, duration : float
        Hz and s.
    plants : sequence of rrr_sym.Model, optional
        The simulated arms (default: the model itself).

    Returns
    -------
    list of rrr_sym.stability.StabilityFinding
        Empty when the sampled loop is stable along the reference for every plant; one plant's findings otherwise.
    """
    from .stability import check_gains

    if controller in REGRESSOR_CONTROLLERS:  # the check's linearisation is of ctc, pdg and pid
        return []
    for plant in plants or (model,):
        findings = check_gains(plant, model, trajectory, controller, initial, control_rate, duration=duration)
        if findings:
            return list(findings)
    return []


class GainProblem:
    """The NLP of the module docstring for one task, with its compiled solver.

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
        Finite, > 0 (< 5 with ``parametrization="natural"``, whose upper bound on the damping ratio is 5).
    e_max : float or array_like of shape (n,), optional
        The largest tracking error per joint, SI (rad, or m for a prismatic
        joint), finite, > 0; one value stands for every joint.
    parametrization : {"gains", "natural"}
    Ki : float or array of shape (n,), optional
        Integral gains of ``pid``, held fixed (default zero).
    adaptation : rrr_sym.control.Adaptation, optional
        The ``adaptive`` controller's options, held while its gains are tuned (default ``Adaptation()``).
    initial : Gains, optional
        The starting point (default `INITIAL_GAINS` of the controller);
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
        How the compiled loop computes its derivatives (`rrr_sym._tune_loop`);
        default: the fastest measured for the number of gains.

    Notes
    -----
    n joints, S scenarios, K segments.  The decision vector ``x`` is the n K
    values of Kp (or of ``omega``), segment by segment, then the n K of Kd
    (or ``zeta``), each divided by its initial value (``omega``'s; ``zeta``
    is not scaled), and for ``worst`` the epigraph variable.  What is
    compiled (`rrr_sym._tune_loop.ScenarioLoop`, cached by its content):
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
                 kd_bounds=(1.0, 100.0), zeta_min=None, e_max=None, parametrization="gains", Ki=None,
                 initial=None, adaptation=None, controller_model=None, schedule=1, smoothness=SMOOTHNESS, threads=2,
                 derivatives=None):
        if isinstance(controller, str) and controller == "smc":
            raise ValueError("controller: smc is not tuned (its switching term K sat(s / phi) makes the cost kinked "
                             "in the gains, and IPOPT does not converge on it); tune ctc, pdg, pid or adaptive, or "
                             "set smc's gains by hand")
        _inputs.choice(controller, TUNED_CONTROLLERS, "controller")
        _inputs.choice(objective, ("mean", "worst"), "objective")
        _inputs.choice(parametrization, ("gains", "natural"), "parametrization")
        bounds = {}
        for name, value in (("kp_bounds", kp_bounds), ("kd_bounds", kd_bounds)):
            lo, hi = _inputs.vector(value, 2, name, lo=0, hi=GAIN_MAX)
            if not lo < hi:
                raise ValueError(f"{name}: expected 0 <= lower < upper, got [{lo:g}, {hi:g}]")
            bounds[name] = (float(lo), float(hi))
        if zeta_min is not None:
            zeta_min = _inputs.number(zeta_min, "zeta_min", lo=0, lo_open=True,
                                      hi=5.0 if parametrization == "natural" else None, hi_open=True)
        scenarios = tuple(scenarios) if not isinstance(scenarios, Scenario) else (scenarios,)
        if not scenarios:
            raise ValueError("scenarios: expected at least one Scenario, got none")
        for k, sc in enumerate(scenarios):
            if not isinstance(sc, Scenario):
                raise ValueError(f"scenarios[{k}]: expected a Scenario, got {_inputs.describe(sc)}")
        if weights is not None and not isinstance(weights, Weights):
            raise ValueError(f"weights: expected a Weights (see Weights.for_joints), got {_inputs.describe(weights)}")
        if initial is not None and not isinstance(initial, Gains):
            raise ValueError(f"initial: expected a Gains, got {_inputs.describe(initial)}")
        self.segments = _inputs.integer(schedule, "schedule", lo=1, hi=MAX_SEGMENTS)
        self.smoothness = _inputs.number(smoothness, "smoothness", lo=0, hi=MAX_SMOOTHNESS)
        self.threads = _inputs.integer(threads, "threads", lo=1, hi=64)
        if derivatives is not None:
            _inputs.choice(derivatives, ("sensitivity", "forward", "reverse"), "derivatives")
        self.derivatives = derivatives
        self.model, self.trajectory, self.controller = model, trajectory, controller
        if controller_model is not None and (not isinstance(controller_model, type(model))
                                             or controller_model.name != model.name or controller_model.n != model.n):
            raise ValueError(f"controller_model: expected a model of {model.name!r} ({model.n} joints), got "
                             f"{_inputs.describe(controller_model)}")
        #: The controller's model (default ``model``, whose scenarios are the plants).
        self.controller_model = model if controller_model is None else controller_model
        self.scenarios = scenarios
        n = self.n = model.n
        self.weights = weights or Weights.for_joints(n)
        if self.weights.Q.shape != (n,):
            raise ValueError(f"weights: expected weights for {n} joints, got {self.weights.Q.shape[0]}")
        for sc in scenarios:
            sc.q0(np.zeros(n))  # checks the offset's length
        self.objective, self.parametrization = objective, parametrization
        self.kp_bounds, self.kd_bounds = bounds["kp_bounds"], bounds["kd_bounds"]
        if e_max is not None:
            e_max = _inputs.vector(e_max, n, "e_max", broadcast=True, lo=0, lo_open=True)
        self.zeta_min, self.e_max = zeta_min, e_max
        self.Ki = np.zeros(n) if Ki is None else _inputs.vector(Ki, n, "Ki", broadcast=True, lo=0, hi=GAIN_MAX)
        asked = initial or Gains.for_joints(n, *INITIAL_GAINS[controller])
        if asked.Kp.shape != (n,):
            raise ValueError(f"initial: expected gains for {n} joints, got {asked.Kp.shape[0]}")
        for name in ("Kp", "Kd"):
            _inputs.vector(getattr(asked, name), n, f"initial: {name}", hi=GAIN_MAX)
        Ts, _, K = _periods(duration, control_rate, dt)
        self.Ts, self.duration = Ts, K * Ts
        if self.segments > K + 1:
            raise ValueError(f"schedule: {self.segments} segments over the {K + 1} controller samples of "
                             f"{self.duration:g} s at {1 / Ts:g} Hz leave segments without a sample; expected at "
                             f"most {K + 1} segments")
        plants = [sc.plant(model) for sc in scenarios]
        self.kd_caps = np.minimum(self.kd_bounds[1], stability_caps(self.controller_model, trajectory, controller,
                                                                    1.0 / self.Ts,
                                                                    np.arange(K + 1) * Ts, plants))
        if np.any(self.kd_caps <= self.kd_bounds[0]):
            j = int(np.argmax(self.kd_caps <= self.kd_bounds[0]))
            raise ValueError(f"kd_bounds: the lower bound {self.kd_bounds[0]:g} is at or above the discrete-time "
                             f"stability cap {self.kd_caps[j]:.4g} of joint {j + 1}'s Kd at {control_rate:g} Hz; "
                             f"lower it, or raise control_rate")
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
        #: Set (by `tune_gains`' SIGINT handler) to ask IPOPT to stop at the end of its current iteration.
        self.interrupt = threading.Event()
        self._build()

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
            lo = np.r_[[np.sqrt(self.kp_bounds[0])] * n * K, [self.zeta_min or 0.05] * n * K]
            hi = np.r_[[np.sqrt(self.kp_bounds[1])] * n * K, [5.0] * n * K]
        return lo / s, hi / s

    def _runtime_inputs(self) -> list:
        """Per scenario, the inputs of the compiled scenario loop but the gains (`rrr_sym._tune_loop`)."""
        q_des0, qd_des0, _ = self.trajectory.evaluate(0.0)
        law = self.loop.law_values(self.initial)
        common = [law[name] for name in self.scenario_loop.law_names]
        inv_e_max = np.zeros(self.n) if self.e_max is None else 1.0 / self.e_max
        common += [self.weights.Q, self.weights.R, self.weights.W, 1.0 / self.model.tau_max, inv_e_max]
        return [[sc.q0(q_des0), np.asarray(qd_des0, float), sc.plant(self.model).params, common]
                for sc in self.scenarios]

    def _build(self):
        self.scenario_loop = ScenarioLoop(self.loop, self.segments, self.derivatives)
        self._evaluator = _ScenarioEvaluator(self, self.scenario_loop, self.threads)
        self._callback = _ScenarioCallback(self._evaluator)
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
        if self.zeta_min is not None and self.parametrization == "gains":
            g += [2 * self.zeta_min * casadi.sqrt(Kp[i]) - Kd[i] for i in range(n * K)]
            names += [f"damping ratio >= {self.zeta_min:g}, {w}" for w in where]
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
            evaluator = _ScenarioEvaluator(self, loop, self.threads)
            evaluator.function = loop.compiled()
            callback = _ScenarioCallback(evaluator)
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
            with contextlib.suppress(_native.CompileError):   # its run() falls back and warns
                self.check._compiled()
                if self.check_schedule is not self.check:
                    self.check_schedule._compiled()

        with ThreadPoolExecutor(max_workers=1) as pool:
            pool.submit(check_loop)
            try:
                self.scenario_loop.compiled(note=why + "...")
            except _native.CompileError as exc:
                _native.warn_fallback(exc, stacklevel=3)
                self._evaluator.function = None
                return
        self._evaluator.function = self.scenario_loop.compiled()
        self.compile_time = self.scenario_loop.compile_time
        self.compile_note = f"{why}: {self.compile_time:.1f} s" if self.compile_time > 0 else ""
        # the re-simulations' loops may be rebuilt when the scenario loop is cached (e.g. a deleted library)
        rebuilt = sum(_library_seconds(loop) for loop in {id(self.check): self.check,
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
        self._stop = _StopWhenInterrupted(self.interrupt, self._x.numel(), ng, 1)   # p: f0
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
                                    self.zeta_min, kd_caps=self.kd_caps, Ts=self.Ts)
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


class _ScenarioEvaluator:
    """The compiled scenario loop of a `GainProblem` at the gains IPOPT asks for, each point once.

    `values` and `jacobian` of the same gains share one evaluation (IPOPT asks for the objective, the
    constraints and both their derivatives at each point: all four are served from it); the scenarios
    run on ``threads`` threads (the compiled C releases the GIL).
    """

    def __init__(self, problem, loop, threads):
        self.problem, self.threads = problem, threads
        self.loop = loop
        self.function = None   # the compiled loop; None runs it in CasADi's virtual machine
        self._key, self._values, self._jacobian = None, None, None
        self.evaluations = 0
        self._inputs = None
        self._pool = None

    def _evaluate(self, z):
        key = z.tobytes()
        if key == self._key:
            return
        if self._inputs is None:
            self._inputs = self.problem._runtime_inputs()
        nK = self.loop.n * self.loop.segments
        Kp, Kd = z[:nK], z[nK:]
        Ki = self.problem.Ki

        def one(inputs):
            q0, qd0, p_plant, common = inputs
            y, dy, step = self.loop.evaluate([q0, qd0, Kp, Kd, Ki, p_plant, *common], self.function)
            if step >= 0:   # a diverged run: not a number, so that IPOPT steps back
                y, dy = np.full_like(y, np.nan), np.full_like(dy, np.nan)
            return y, dy

        if self.threads > 1 and len(self._inputs) > 1 and self.function is not None:
            if self._pool is None:   # one pool for the problem's life: a pool per point costs a few ms
                self._pool = ThreadPoolExecutor(max_workers=min(self.threads, len(self._inputs)),
                                                thread_name_prefix="rrr_sym-tune")
            out = list(self._pool.map(one, self._inputs))
        else:
            out = [one(inputs) for inputs in self._inputs]
        self.evaluations += 1
        self._values = np.stack([y for y, _ in out], axis=1)            # (1 + 2n) x S
        self._jacobian = np.concatenate([dy for _, dy in out], axis=0)  # S (1 + 2n) x 2nK, scenario by scenario
        self._key = key

    def values(self, z):
        self._evaluate(np.ascontiguousarray(z, dtype=float).ravel())
        return self._values

    def jacobian(self, z):
        self._evaluate(np.ascontiguousarray(z, dtype=float).ravel())
        return self._jacobian


class _ScenarioCallback(casadi.Callback):
    """The scenario loops as one CasADi function of the gains: ``z = (Kp, Kd) -> vec(Y)``, Y (1 + 2n) x S
    with a column ``(J_s, L_tau, L_e)`` per scenario (`rrr_sym._tune_loop`), and its Jacobian from the
    same evaluation."""

    def __init__(self, evaluator):
        casadi.Callback.__init__(self)
        self.evaluator = evaluator
        loop = evaluator.loop
        self.nz = 2 * loop.n * loop.segments
        self.ny = (1 + 2 * loop.n) * len(evaluator.problem.scenarios)
        self.construct("scenario_loops", {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return casadi.Sparsity.dense(self.nz)

    def get_sparsity_out(self, i):
        return casadi.Sparsity.dense(self.ny)

    def eval(self, arg):
        return [casadi.DM(self.evaluator.values(np.array(arg[0]).ravel()).T.ravel())]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _ScenarioJacobian(name, self.evaluator, self.nz, self.ny, opts)
        return self._jac


class _ScenarioJacobian(casadi.Callback):
    """The Jacobian of `_ScenarioCallback`: inputs (z, its output), output d vec(Y) / dz."""

    def __init__(self, name, evaluator, nz, ny, opts):
        casadi.Callback.__init__(self)
        self.evaluator, self.nz, self.ny = evaluator, nz, ny
        self.construct(name, opts)

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return casadi.Sparsity.dense(self.nz) if i == 0 else casadi.Sparsity.dense(self.ny)

    def get_sparsity_out(self, i):
        return casadi.Sparsity.dense(self.ny, self.nz)

    def eval(self, arg):
        return [casadi.DM(self.evaluator.jacobian(np.array(arg[0]).ravel()))]


def aggregate(costs, objective):
    return float(np.mean(costs) if objective == "mean" else np.max(costs))


class _StopWhenInterrupted(casadi.Callback):
    """IPOPT's iteration callback: returns 1 (stop) once ``event`` is set.

    CasADi runs IPOPT without returning to Python, so a Python SIGINT
    handler runs only when Python code does: here, once per iteration, which
    is what makes Ctrl-C stop the optimisation within an iteration.
    """

    def __init__(self, event: threading.Event, nx: int, ng: int, np_: int = 0):
        casadi.Callback.__init__(self)
        self.event, self.nx, self.ng, self.np = event, nx, ng, np_
        self.construct("stop_when_interrupted", {})

    def get_n_in(self):
        return casadi.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return casadi.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        name = casadi.nlpsol_out(i)
        if name == "f":
            return casadi.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return casadi.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return casadi.Sparsity.dense(self.ng)
        if name == "lam_p":
            return casadi.Sparsity.dense(self.np)
        return casadi.Sparsity(0, 0)

    def eval(self, arg):
        return [1 if self.event.is_set() else 0]


@contextlib.contextmanager
def _sigint_sets(event: threading.Event):
    """Inside the block, the first Ctrl-C sets ``event`` (IPOPT then stops at its next iteration) and a
    second one raises KeyboardInterrupt at once; outside the main thread, nothing changes."""
    def handler(signum, frame):
        if event.is_set():
            raise KeyboardInterrupt
        event.set()

    with _files.signal_handled(signal.SIGINT, handler):
        yield


def _library_seconds(loop) -> float:
    """Seconds a `ClosedLoop`'s compiled library took to build in this process (0 if cached or not built)."""
    function = getattr(loop, "_lib_function", None)
    library = getattr(function, "library", None)
    return float(getattr(library, "compile_time", 0.0) or 0.0)


def _clip(values, bounds):
    """Gains into their bounds: IPOPT's interior point may end a rounding error outside them."""
    return np.clip(np.asarray(values, float).ravel(), bounds[0], bounds[1])


def tune_gains(model, trajectory, max_iter=100, verbose=True, **problem) -> TuneResult:
    """Optimise the gains (see the module docstring); keyword arguments as `GainProblem`.

    The solution is clipped into ``kp_bounds``/``kd_bounds`` (IPOPT may end
    a rounding error outside them) and re-simulated with the clipped gains.

    A schedule (``schedule`` K > 1) is a continuation: the constant gains are
    tuned first, and the K-segment problem starts from their optimum in every
    segment (a feasible schedule), IPOPT stopping once its objective stalls
    (`SCHEDULE_OBJ_CHANGE`, `SCHEDULE_ACCEPTABLE_TOL`); ``max_iter`` holds for
    each of the two solves, and ``iterations``, ``cost_history``,
    ``compile_time`` and ``evaluations`` of the result count both.  The
    schedule is never worse than the constant optimum: if its re-simulated
    cost is higher, or it exceeds a torque limit, the constant optimum is
    returned in every segment, with a warning; the schedule's iteration
    limit only warns.

    Raises
    ------
    ValueError
        Bad arguments (before anything is built): ``max_iter`` not an integer >= 1, or see `GainProblem`.
    OptimizationFailed
        If IPOPT does not return ``Solve_Succeeded`` (``Solved_To_Acceptable_Level``
        only warns), or the tuned gains violate a torque limit in re-simulation.
    KeyboardInterrupt
        Ctrl-C (SIGINT): during IPOPT it stops the optimisation at the end of the current iteration.
    rrr_sym.simulate.SimulationDiverged
        A scenario diverges at the initial gains.
    """
    max_iter = _inputs.integer(max_iter, "max_iter", lo=1, hi=2**31 - 1)
    if not isinstance(verbose, (bool, np.bool_)):
        raise ValueError(f"verbose: expected True or False, got {_inputs.describe(verbose)}")
    start = time.perf_counter()
    prob = GainProblem(model, trajectory, **problem)
    constant = None
    if prob.segments > 1:
        # a continuation: the constant-gain problem (fast) first, the schedule started from its optimum in
        # every segment, which is a feasible schedule; the schedule is never worse than it
        constant = tune_gains(model, trajectory, max_iter=max_iter, verbose=verbose,
                              **dict(problem, schedule=1))
    solver, f0 = prob.solver(max_iter=max_iter, verbose=verbose)
    lo, hi = prob.bounds()
    x0 = prob.x_initial(prob.scale, None if constant is None else (constant.gains.Kp, constant.gains.Kd))
    with _sigint_sets(prob.interrupt):
        sol = solver(x0=x0, p=f0, lbx=lo, ubx=hi, ubg=0.0)
    stats = solver.stats()
    status = stats.get("return_status", "unknown")
    iterations = int(stats.get("iter_count", 0)) + (constant.iterations if constant is not None else 0)
    if prob.interrupt.is_set():
        raise KeyboardInterrupt(f"gain optimisation interrupted after {iterations} IPOPT iterations")
    x = np.array(sol["x"]).ravel()
    Kp, Kd = (np.array(v, dtype=float).ravel() for v in prob.gains_of(x))
    notes = []
    stalled = constant is not None and status == "Maximum_Iterations_Exceeded"
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and not stalled:
        raise OptimizationFailed(status, iterations, x, gains=(Kp, Kd), segments=prob.segments)
    Kp, Kd = _clip(Kp, prob.kp_bounds), _clip(Kd, (prob.kd_bounds[0], np.tile(prob.kd_caps, prob.segments)))
    after, costs = prob.resimulate(Kp, Kd)
    over = [(s.name, float(r.time_over_limit.max())) for s, r in zip(prob.scenarios, after)
            if (np.abs(r.tau_demand) > r.tau_max * (1 + 1e-9)).any()]
    if constant is not None and (over or aggregate(costs, prob.objective) > constant.cost):
        why = (f"exceeds a torque limit ({over[0][0]})" if over else
               f"costs {aggregate(costs, prob.objective):.6g}, more than the constant gains' {constant.cost:.6g}")
        notes.append(f"the schedule IPOPT ended at ({status}) {why} in re-simulation: the constant optimum is "
                     f"kept in every segment")
        Kp, Kd = np.tile(constant.gains.Kp, prob.segments), np.tile(constant.gains.Kd, prob.segments)
        (after, costs), over = prob.resimulate(Kp, Kd), []   # as a schedule: the constant loop's runs, bit for bit
    elif stalled:
        notes.append(f"IPOPT stopped at its iteration limit ({max_iter}) on the schedule, at a point better "
                     f"than the constant gains")
    tuned = prob.gains(Kp, Kd)
    before, initial_costs = prob.resimulate(prob.initial.Kp, prob.initial.Kd)
    if over:
        raise OptimizationFailed(status, iterations, x,
                                 f"the tuned gains exceed a torque limit in re-simulation ({over[0][0]})",
                                 gains=(Kp, Kd), segments=prob.segments)
    if status == "Solved_To_Acceptable_Level":
        notes.append("IPOPT stopped at an acceptable, not an optimal, point")
    # the caps hold each joint alone inside its stable region; the coupled loop is checked as well
    for j, segment in enumerate(_segments(tuned)):
        unstable = unstable_initial_gains(prob.controller_model, prob.trajectory, prob.controller, segment,
                                          1.0 / prob.Ts, prob.duration, [sc.plant(prob.model) for sc in prob.scenarios])
        if unstable:
            where = f" (segment {j + 1})" if prob.segments > 1 else ""
            notes.append(f"the tuned gains{where} make the coupled sampled loop unstable: {unstable[0].message}")
            break
    warning = "; ".join(notes)
    if warning:
        warnings.warn(f"rrr_sym.tune: {warning}", RuntimeWarning, stacklevel=2)
    history = (constant.cost_history if constant is not None else []) + \
        [float(v) for v in stats.get("iterations", {}).get("obj", [])]
    terms = [cost_terms(r, prob.weights) for r in after]
    initial_terms = [cost_terms(r, prob.weights) for r in before]
    floors = prob.torque_at_perfect_tracking()
    worst = int(np.argmax(costs))
    return TuneResult(
        gains=tuned, initial=prob.initial,
        cost=aggregate(costs, prob.objective), initial_cost=aggregate(initial_costs, prob.objective),
        scenario_costs=costs, initial_scenario_costs=initial_costs, after=after, before=before,
        status=status, iterations=iterations, cost_history=history,
        wall_time=time.perf_counter() - start,
        compile_time=prob.compile_time + (constant.compile_time if constant is not None else 0.0),
        scenarios=prob.scenarios, warning=warning,
        terms=aggregate_terms(terms, prob.objective), initial_terms=aggregate_terms(initial_terms, prob.objective),
        scenario_terms=terms, initial_scenario_terms=initial_terms, scenario_torque_at_perfect_tracking=floors,
        torque_at_perfect_tracking=float(np.mean(floors)) if prob.objective == "mean" else floors[worst],
        on_bounds=prob.on_bounds(Kp, Kd), clipped=prob.clipped, kd_caps=prob.kd_caps.copy(),
        control_rate=1.0 / prob.Ts,
        compile_note="; ".join(n for n in (constant.compile_note if constant is not None else "", prob.compile_note)
                               if n),
        evaluations=prob.evaluations + (constant.evaluations if constant is not None else 0),
        smoothness=prob.smoothness if prob.segments > 1 else 0.0,
    )


def main(argv=None) -> int:
    """``python -m rrr_sym.tune``: see ``--help``."""
    from .cli.tune import main as cli

    return cli(argv)


if __name__ == "__main__":
    raise SystemExit(main())
