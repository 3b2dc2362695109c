"""The tuner's data: the scenarios and weights `rrr_sym.tune.tune_gains` takes, and what it gives back.

`Scenario` (a plant variant), `Weights` (the cost's diagonal weights),
`CostTerms`, `GainOnBound`, `ClippedGain` and `TuneResult` (what a tuning
found); `UnstableInitialGains` and `OptimizationFailed` (why it did not).
The cost and the NLP are described in `rrr_sym.tune`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._core import validate
from ..control import Gains
from ..errors import InputError, RunFailed
from ..model import added_payload, scaled_inertia
from ..model.units import JointUnits

__all__ = ["UnstableInitialGains", "OptimizationFailed", "ReferenceBeyondTorque", "Scenario", "Weights", "CostTerms",
           "GainOnBound", "ClippedGain", "ErrorGrowth", "TuneResult", "DEFAULT_SCENARIOS", "TUNED_CONTROLLERS",
           "GROWTH_RTOL"]

#: The controllers `GainProblem` tunes.
TUNED_CONTROLLERS = ("ctc", "pdg", "pid", "adaptive")

#: A scenario's error "grew" under the tuned gains when it ends above the initial gains' by more than this
#: fraction (`ErrorGrowth`): a change of a few tenths of a percent is not a trade a user needs to hear of.
GROWTH_RTOL = 1e-2


class UnstableInitialGains(InputError):
    """The initial gains make the sampled loop unstable for a plant (`unstable_initial_gains`); nothing was built.

    Attributes
    ----------
    gains : Gains
        The initial gains checked (after clipping into the bounds).
    findings : list of rrr_sym.control.stability.StabilityFinding
    """

    def __init__(self, gains, findings):
        self.gains, self.findings = gains, list(findings)
        super().__init__(f"initial: the initial gains Kp {_rounded(gains.Kp)}, Kd {_rounded(gains.Kd)} make the "
                         f"sampled loop unstable: {self.findings[0].message}; start from smaller gains")


class OptimizationFailed(RunFailed):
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


class ReferenceBeyondTorque(InputError):
    """Following the reference exactly takes more than tau_max in a scenario: no gains keep the torque within the
    limits and track it, so nothing is tuned.

    Attributes
    ----------
    scenario : str
        The first scenario (in order) whose plant needs too much.
    joint : int
        The joint, counted from 1.
    time : float
        When, first (s).
    torque, tau_max : float
        The torque needed then and the joint's limit (SI: N m, or N on a prismatic joint).
    gravity : bool
        Whether gravity alone needs it (the pose cannot be held at rest).
    used : list of (str, ndarray)
        Per scenario, the largest |tau| / tau_max per joint along the reference.
    finding : str
        The message without what to do (a command line adds its own flags).
    """

    def __init__(self, scenario, joint, time, torque, tau_max, gravity, used, unit="N m"):
        self.scenario, self.joint, self.time, self.torque, self.tau_max = scenario, joint, time, torque, tau_max
        self.gravity, self.used, self.unit = gravity, list(used), unit
        if gravity:
            what = (f"holding the pose at t = {time:.4g} s against gravity takes {abs(torque):.4g} {unit} on joint "
                    f"{joint}, more than its limit {tau_max:.4g} {unit}")
        else:
            what = (f"following the reference exactly takes {abs(torque):.4g} {unit} on joint {joint} at t = "
                    f"{time:.4g} s, {abs(torque) / tau_max:.0%} of its limit {tau_max:.4g} {unit}")
        use = "; ".join(f"{name}: " + ", ".join(f"{u:.0%}" for u in fraction) for name, fraction in self.used)
        self.finding = (f"scenario {scenario!r}: {what}, so no gains can track it within the torque limits (to "
                        f"follow it exactly, each scenario needs at most, of tau_max per joint, {use})")
        super().__init__(f"{self.finding}; give a slower reference, or fewer or lighter scenarios")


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
            raise InputError(f"Scenario: name: expected a string, got {validate.describe(self.name)}")
        where = f"Scenario {self.name!r}"
        object.__setattr__(self, "payload", validate.number(self.payload, f"{where}: payload", lo=0, unit="kg"))
        object.__setattr__(self, "mass_error", validate.number(self.mass_error, f"{where}: mass_error", lo=-1,
                                                              lo_open=True))
        raw = self.offset
        if not isinstance(raw, (str, bytes)) and np.ndim(raw) == 0:
            raw = [raw]
        size = 1 if isinstance(raw, (str, bytes)) else len(raw)
        offset = tuple(float(x) for x in validate.vector(raw, size, f"{where}: offset")) if size else ()
        object.__setattr__(self, "offset", offset)

    def plant(self, model):
        try:
            plant = scaled_inertia(model, 1.0 + self.mass_error) if self.mass_error else model
            return added_payload(plant, self.payload)
        except ValueError as exc:  # parameters beyond the robot file's rules (rrr_sym.Model.with_params)
            raise InputError(f"Scenario {self.name!r}: {str(exc).removeprefix('with_params: ')}") from None

    def q0(self, q_ref0):
        n = len(q_ref0)
        if len(self.offset) not in (0, 1, n):
            raise InputError(f"Scenario {self.name!r}: offset: expected 1 or {n} values, got {len(self.offset)}")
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
            object.__setattr__(self, name, validate.vector(getattr(self, name), n, f"weights: {name}", lo=0))
        if not (self.Q.any() or self.R.any() or self.W.any()):
            raise InputError("weights: expected at least one weight > 0 in Q, R or W, got all zero "
                             "(the cost would be zero for every gain)")

    @classmethod
    def for_joints(cls, n, Q=1.0, R=0.0, W=1e-2):
        """Weights for n joints; a scalar applies to every joint."""
        n = validate.integer(n, "weights: n", lo=1)
        return cls(*(validate.vector(v, n, f"weights: {name}", broadcast=True, lo=0)
                     for name, v in (("Q", Q), ("R", R), ("W", W))))


@dataclass(frozen=True)
class CostTerms:
    """The three terms of a cost ``J`` (see `rrr_sym.tune`): ``J = error + rate + torque``.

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
    reason : {"bounds", "stability", "damping"}
        Into ``kp_bounds``/``kd_bounds``, under the stability cap on Kd
        (`stability_caps`), or onto the damping floor ``zeta_min`` (Kd
        raised, or Kp lowered where Kd's cap is in the way).
    """

    gain: str
    joint: int
    given: float
    clipped: float
    reason: str = "bounds"

    @property
    def message(self) -> str:
        """``initial Kp 400 of joint 1 clipped to the bound 300``."""
        what = {"bounds": "the bound", "stability": "the discrete-time stability cap",
                "damping": "the damping floor (zeta_min)"}[self.reason]
        return f"initial {self.gain} {self.given:g} of joint {self.joint} clipped to {what} {self.clipped:.4g}"

    def to_dict(self) -> dict:
        """The attributes and the message as a dict of plain values."""
        return {"gain": self.gain, "joint": self.joint, "given": self.given, "clipped": self.clipped,
                "reason": self.reason, "message": self.message}


@dataclass(frozen=True)
class ErrorGrowth:
    """A scenario and joint whose tracking error the tuned gains made larger than the initial ones did.

    Attributes
    ----------
    scenario : str
    joint : int
        Counted from 1.
    metric : {"max_error", "rms_error"}
    before, after : float
        The initial and tuned gains' values, SI (rad or m).
    """

    scenario: str
    joint: int
    metric: str
    before: float
    after: float

    def message(self, units) -> str:
        """``payload 0.5 kg, joint 2: max |error| 0.99 -> 1.17 deg (+18 %)`` in ``units`` (a `JointUnits`)."""
        scale, unit = units.scale("position")[self.joint - 1], units.label("position", self.joint - 1)
        label = {"max_error": "max |error|", "rms_error": "rms error"}[self.metric]
        change = f"+{(self.after / self.before - 1) * 100:.2g} %" if self.before > 0 else "from 0"
        return (f"{self.scenario}, joint {self.joint}: {label} {self.before * scale:.4g} -> {self.after * scale:.4g} "
                f"{unit} ({change})")

    def to_dict(self) -> dict:
        """The attributes as a dict of plain values (SI)."""
        return {"scenario": self.scenario, "joint": self.joint, "metric": self.metric, "before": self.before,
                "after": self.after}


def error_growth(scenarios, before, after, rtol=GROWTH_RTOL) -> tuple:
    """Every scenario, joint and error metric (max, rms) the tuned gains made larger (by over ``rtol``).

    Parameters
    ----------
    scenarios : sequence of Scenario
    before, after : sequence of SimulationResult
        The re-simulations of the initial and tuned gains, one per scenario.
    rtol : float

    Returns
    -------
    tuple of ErrorGrowth
        Scenario by scenario, joint by joint, max before rms.
    """
    found = []
    for sc, b, a in zip(scenarios, before, after):
        for j in range(len(b.max_error)):
            for metric in ("max_error", "rms_error"):
                old, new = float(getattr(b, metric)[j]), float(getattr(a, metric)[j])
                if new > old * (1 + rtol) and new > 0:
                    found.append(ErrorGrowth(sc.name, j + 1, metric, old, new))
    return tuple(found)


def growth_message(growth, units, weights, terms, initial_terms) -> str:
    """The warning of `tune_gains` when the tuned gains track worse somewhere: where, by how much, and why
    (what the cost weighs, and how its terms moved).

    Parameters
    ----------
    growth : sequence of ErrorGrowth
        At least one.
    units : JointUnits
    weights : Weights
    terms, initial_terms : CostTerms
        The aggregated terms of the tuned and the initial gains.
    """
    shown = "; ".join(g.message(units) for g in growth)

    def arrow(a, b):
        return f"{a:.4g} -> {b:.4g}"

    return (f"the tuned gains track worse than the initial ones in {len(growth)} place{'s' if len(growth) > 1 else ''}:"
            f" {shown}. The trade lowers J = error + rate + torque (weights Q {_rounded(weights.Q)}, R "
            f"{_rounded(weights.R)}, W {_rounded(weights.W)} per joint): error term "
            f"{arrow(initial_terms.error, terms.error)}, torque term {arrow(initial_terms.torque, terms.torque)}, "
            f"J {arrow(initial_terms.total, terms.total)}; to keep an error from growing, bound it (e_max) or weigh "
            f"the error more (a larger Q, a smaller W)")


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
    error_growth : tuple of ErrorGrowth
        Every scenario and joint whose max or RMS error the tuned gains made
        larger (`error_growth`); the `warning` says so.
    zeta_min : float
        The damping floor (0: none).
    damping, initial_damping : ndarray, shape (n,)
        Per joint, the damping ratio of the tuned and the initial gains
        (`rrr_sym.tune.bounds.damping_ratios`: at the least damped sample of
        every scenario; for a schedule, of its least damped segment).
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
    error_growth: tuple = ()
    zeta_min: float = 0.0
    damping: np.ndarray = None
    initial_damping: np.ndarray = None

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
            `rrr_sym.model.units.JointUnits`.

        Returns
        -------
        list of dict
            One per scenario: ``{"scenario": name, "units": {"error": [...], "torque": [...]},
            "rms_error": {"before": [...], "after": [...]}, "max_error": {...}, "peak_tau": {...}}``,
            lists of one value per joint.
        """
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

