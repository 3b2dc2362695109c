"""The metric registry: each metric of a run defined once, with its unit, its meaning and how it accumulates.

Two tables:

* `METRICS`, what a `SimulationResult` reports (``rms_error``,
  ``settling_time``, ...): name, label, the quantity of its unit
  (`rrr_sym.model.units.QUANTITIES`, or ``"s"``/``"J"``), per joint or not, and
  whether a study (`rrr_sym.sweep`) can keep it per run.  The CLIs, the
  figures and the studies read their tables from it.
* `SUMS`, the per-step sums the loops accumulate over every controller step,
  kept or not, from which the result's metrics come when the rows are not
  every step (``record_every`` > 1).  Each sum's update is written once, over
  a namespace (`NUMPY` or `CASADI`): the compiled loop and the Python loop
  run the same arithmetic.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi
import numpy as np

from ..model.limits import LIMIT_SLACK

__all__ = ["Metric", "Sum", "METRICS", "STUDY_METRICS", "SUMS", "METRIC_OUTPUTS", "SETTLING_TOLERANCE",
           "CHATTER_WINDOW", "CHATTER_SHARE", "CHATTER_FLOOR", "NUMPY", "CASADI", "Namespace", "metric",
           "sums_start", "next_sums", "position_excess", "position_on_stop", "RunningSums", "accumulated"]

#: The band of `SimulationResult.settling_time` (rad or m) the loops accumulate against.
SETTLING_TOLERANCE = 1e-3

#: `SimulationResult.chattering_onset`: a window of this many consecutive sample-to-sample steps...
CHATTER_WINDOW = 40
#: ... in which at least this share are sign changes of the feedback torque (34 of 40) is chattering...
CHATTER_SHARE = 0.85
#: ... each change between two samples above this fraction of the joint's largest demanded torque in the run.
CHATTER_FLOOR = 1e-3


@dataclass(frozen=True)
class Metric:
    """One metric of a run, as `SimulationResult` reports it.

    Attributes
    ----------
    name : str
        The `SimulationResult` attribute (and the key of ``metrics()``).
    label : str
        How tables and figures name it.
    quantity : str
        The quantity of its unit (`rrr_sym.model.units.QUANTITIES`: ``position``,
        ``effort``) or a fixed unit (``s``, ``J``).
    per_joint : bool
        One value per joint (else one value for the run).
    in_studies : bool
        Whether a study can keep it per run (``chattering_onset`` needs every
        sample, which a study's runs do not keep).
    sums : tuple of str
        The `SUMS` it is computed from when the rows are not every step
        (empty: the last row, or every row, gives it).
    description : str
    """

    name: str
    label: str
    quantity: str
    per_joint: bool
    in_studies: bool
    sums: tuple
    description: str


@dataclass(frozen=True)
class Namespace:
    """The elementwise operations a `Sum` update is written in, for NumPy or CasADi values.

    Attributes
    ----------
    fabs, fmax : callable
        ``|x|`` and the elementwise maximum.
    where : callable
        ``where(condition, a, b)``: a where the condition holds, else b.
    column : callable
        ``column(x, n)``: a scalar as n entries.
    constant : callable
        An array of numbers as a constant of the namespace.
    """

    fabs: Callable
    fmax: Callable
    where: Callable
    column: Callable
    constant: Callable


NUMPY = Namespace(fabs=np.abs, fmax=np.fmax, where=np.where, column=lambda x, n: x, constant=np.asarray)
CASADI = Namespace(fabs=casadi.fabs, fmax=casadi.fmax, where=casadi.if_else, column=lambda x, n: casadi.repmat(x, n, 1),
                   constant=casadi.DM)


@dataclass(frozen=True)
class Sum:
    """One per-step sum of the loops, n values (one per joint).

    Attributes
    ----------
    name : str
        Its name in `SimulationResult.accumulated` and among the loop's outputs.
    start : float
        Its value before the first step.
    update : callable
        ``update(ns, value, step) -> value after the step``, with ``ns`` a
        `Namespace` and ``step`` a dict of ``e`` (q_des - q), ``tau``
        (applied), ``demand`` (before saturation), ``qd``, ``k`` (the step),
        ``tau_max`` (in the namespace's type), ``excess`` (how far q is beyond
        its position limits, 0 within them and within `LIMIT_SLACK` of them),
        ``on_stop`` (1 where the joint rests on an end stop, `position_on_stop`),
        each n values (``k`` one), and ``n``, the number of joints.
    description : str
    """

    name: str
    start: float
    update: Callable
    description: str


#: The sums of every controller step, in the order the loop carries them (see `Sum`).
SUMS = (
    Sum("max_error", 0.0, lambda ns, v, s: ns.fmax(v, ns.fabs(s["e"])), "max |e|"),
    Sum("sum_error2", 0.0, lambda ns, v, s: v + s["e"]**2, "sum of e^2"),
    Sum("peak_tau", 0.0, lambda ns, v, s: ns.fmax(v, ns.fabs(s["tau"])), "peak |tau|"),
    Sum("steps_over_limit", 0.0, lambda ns, v, s: v + (ns.fabs(s["demand"]) > s["tau_max"]),
        "steps whose demand exceeded tau_max"),
    Sum("last_unsettled_step", -1.0,
        lambda ns, v, s: ns.where(ns.fabs(s["e"]) <= SETTLING_TOLERANCE, v, ns.column(s["k"], s["n"])),
        "the last step with |e| > SETTLING_TOLERANCE (-1 if none)"),
    Sum("energy_sum", 0.0, lambda ns, v, s: v + ns.fabs(s["tau"] * s["qd"]), "sum of |tau qd|"),
    Sum("steps_beyond_position", 0.0, lambda ns, v, s: v + (s["excess"] > 0),
        "steps whose position was beyond its limits"),
    Sum("peak_excess", 0.0, lambda ns, v, s: ns.fmax(v, s["excess"]), "the largest distance beyond the limits"),
    Sum("first_beyond_step", -1.0,
        lambda ns, v, s: ns.where((v < 0) * (s["excess"] > 0), ns.column(s["k"], s["n"]), v),
        "the first step whose position was beyond its limits (-1 if none)"),
    Sum("steps_on_stop", 0.0, lambda ns, v, s: v + (s["on_stop"] > 0), "steps the joint rested on an end stop"),
    Sum("first_on_stop_step", -1.0,
        lambda ns, v, s: ns.where((v < 0) * (s["on_stop"] > 0), ns.column(s["k"], s["n"]), v),
        "the first step the joint rested on an end stop (-1 if none)"),
)

#: The names of `SUMS`, in order: each of n values per joint.
METRIC_OUTPUTS = tuple(s.name for s in SUMS)

#: What a `SimulationResult` reports (see `Metric`), in the order of its tables.
METRICS = (
    Metric("rms_error", "rms error", "position", True, True, ("sum_error2",),
           "RMS of the tracking error over every controller step"),
    Metric("max_error", "max error", "position", True, True, ("max_error",),
           "largest |error| over every controller step"),
    Metric("final_error", "final error", "position", True, True, (), "the error at the last step"),
    Metric("peak_tau", "peak |tau|", "effort", True, True, ("peak_tau",),
           "largest |tau| applied over every controller step"),
    Metric("time_over_limit", "time over limit", "s", True, True, ("steps_over_limit",),
           "time the demanded torque exceeded its limit (and was saturated)"),
    Metric("settling_time", "settling time", "s", True, True, ("last_unsettled_step",),
           "first time after which |error| stays within settling_tolerance; nan if never"),
    Metric("chattering_onset", "chattering from", "s", True, False, (),
           "where sample-rate chattering of the feedback torque begins; nan where it does not chatter"),
    Metric("time_beyond_position_limit", "time beyond q limits", "s", True, True, ("steps_beyond_position",),
           "time the joint's position was beyond its limits (q_limits, by more than LIMIT_SLACK)"),
    Metric("position_overshoot", "beyond q limits by", "position", True, True, ("peak_excess",),
           "largest distance of the joint's position beyond its limits; 0 within them"),
    Metric("time_on_end_stop", "time on end stops", "s", True, True, ("steps_on_stop",),
           "time the joint rested on an end stop at its limits (position_limits='stop'; 0 without stops)"),
    Metric("energy", "energy", "J", False, True, ("energy_sum",),
           "actuator energy, integral of sum_i |tau_i qd_i| dt, by the rectangle rule over every step"),
)

#: The metrics a study can keep per run (one column per joint, ``energy`` one column).
STUDY_METRICS = tuple(m for m in METRICS if m.in_studies)


def metric(name: str) -> Metric:
    """The `Metric` of that name.

    Parameters
    ----------
    name : str

    Raises
    ------
    KeyError
        No metric of that name.
    """
    for m in METRICS:
        if m.name == name:
            return m
    raise KeyError(name)


def sums_start(n: int) -> np.ndarray:
    """The sums of `SUMS` before the first step, sum by sum (n each), shape (len(SUMS) n,).

    Parameters
    ----------
    n : int
        Number of joints.
    """
    return np.repeat([s.start for s in SUMS], n).astype(float)


def position_excess(ns: Namespace, q, q_limits):
    """How far each joint's position is beyond its limits: ``max(q - hi, lo - q)`` where that is more than
    `LIMIT_SLACK`, else 0 (a joint without limits, a NaN row, is never beyond).

    Parameters
    ----------
    ns : Namespace
        `NUMPY` or `CASADI`.
    q : n values
    q_limits : ndarray, shape (n, 2)
        Lower and upper limit per joint (SI).
    """
    limits = np.asarray(q_limits, dtype=float)
    excess = ns.fmax(q - ns.constant(limits[:, 1]), ns.constant(limits[:, 0]) - q)
    return ns.where(excess > LIMIT_SLACK, excess, ns.column(0.0, len(limits)))


def position_on_stop(ns: Namespace, q, q_limits, stops: bool):
    """1 where a joint rests on an end stop, else 0: its position exactly on a limit, which is where a stop
    puts it (`rrr_sym.simulate.position_limits.end_stop`); 0 throughout for a plant without stops.

    Parameters
    ----------
    ns : Namespace
        `NUMPY` or `CASADI`.
    q : n values
    q_limits : ndarray, shape (n, 2)
        Lower and upper limit per joint (SI).
    stops : bool
        Whether the plant has end stops (``position_limits="stop"``).
    """
    limits = np.asarray(q_limits, dtype=float)
    if not stops:
        return ns.column(0.0, len(limits))
    return (q == ns.constant(limits[:, 0])) + (q == ns.constant(limits[:, 1]))


def next_sums(ns: Namespace, values: list, e, tau, demand, qd, k, tau_max, n: int, excess, on_stop) -> list:
    """Every sum of `SUMS` after one step: a list in their order.

    Parameters
    ----------
    ns : Namespace
        `NUMPY` or `CASADI`.
    values : list
        The sums before the step, in the order of `SUMS` (n values each).
    e, tau, demand, qd : n values
        The step's error, applied torque, demanded torque and velocity.
    k : scalar
        The step.
    tau_max : array-like, shape (n,)
        The torque limits.
    n : int
        Number of joints.
    excess : n values
        `position_excess` of the step's position.
    on_stop : n values
        `position_on_stop` of the step's position.
    """
    step = {"e": e, "tau": tau, "demand": demand, "qd": qd, "k": k, "tau_max": ns.constant(tau_max), "n": n,
            "excess": excess, "on_stop": on_stop}
    return [s.update(ns, v, step) for s, v in zip(SUMS, values)]


class RunningSums:
    """`SUMS` accumulated step by step in NumPy (the Python loop's).

    Parameters
    ----------
    n : int
        Number of joints.
    tau_max : ndarray, shape (n,)
        The torque limits.
    q_limits : ndarray, shape (n, 2)
        The position limits.
    stops : bool
        Whether the plant has end stops at them (`position_on_stop`).
    """

    def __init__(self, n, tau_max, q_limits, stops=False):
        self.n, self.tau_max, self.q_limits, self.stops = n, tau_max, q_limits, bool(stops)
        self.values = dict(zip(METRIC_OUTPUTS, sums_start(n).reshape(len(SUMS), n)))

    def add(self, k, e, tau, demand, qd, q) -> None:
        """Add step ``k``.

        Parameters
        ----------
        k : int
            The step.
        e, tau, demand, qd, q : ndarray, shape (n,)
            Its error, applied torque, demanded torque, velocity and position.
        """
        after = next_sums(NUMPY, list(self.values.values()), e, tau, demand, qd, k, self.tau_max, self.n,
                          position_excess(NUMPY, q, self.q_limits),
                          position_on_stop(NUMPY, q, self.q_limits, self.stops))
        self.values = dict(zip(METRIC_OUTPUTS, after))


def accumulated(values: dict, K: int, Ts: float) -> dict:
    """``SimulationResult.accumulated`` from the loop's sums (`METRIC_OUTPUTS`) over the steps 0..K.

    Parameters
    ----------
    values : dict
        Each sum's n values.
    K : int
        The last step.
    Ts : float
        The controller period (s).
    """
    out = {key: np.asarray(values[key], dtype=float).ravel().copy() for key in METRIC_OUTPUTS}
    out.update(steps=K + 1, Ts=float(Ts), settling_tolerance=SETTLING_TOLERANCE)
    return out
