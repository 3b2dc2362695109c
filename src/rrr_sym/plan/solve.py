"""Trajectory optimisation: motions the arm can follow, planned with its generated dynamics.

`plan_motion` finds a rest-to-rest motion from ``q0`` to ``qf`` (through
optional via poses) that respects the joint position, velocity and torque
limits, minimising its duration (``objective="time"``), its effort
``integral tau^T W tau dt`` over a given duration (``"effort"``), or
``time_weight T + integral tau^T W tau dt`` with the duration free
(``"mix"``).

The transcription is exact for a fully actuated arm: the acceleration is
constant on each of N intervals, so the double integrator gives q piecewise
quadratic and qd piecewise linear with no integration error, and the
torque is the robot's generated inverse dynamics
(``model.casadi("inverse_dynamics")``) at both ends of every interval with
that interval's acceleration.  The returned trajectory is that motion
itself, a `rrr_sym.trajectory.PiecewisePolynomial` of degree 2.  Between the
points the NLP checks, |qd| is at most its value at an end (it is linear),
and q and the torque are checked afterwards at the controller rate with the
model's own inverse dynamics (`PlanResult.ratios`); the torque limits of the
NLP are ``(1 - torque_margin) tau_max``, room for what a closed loop adds
to the planned torque.  A loop sampled at ``control_rate`` holds each
sample's acceleration for a period, past the knots where the plan's
acceleration drops: the NLP keeps the velocity one period past every
interval within the limit, and where the held accelerations of a finer
plan add up past qd_max (`held_velocity`) that joint is planned slower.

With via poses the motion has one segment per leg, each with its own
duration (its share of the intervals is fixed, its length is free), so a
via pose is passed at the end of its leg with whatever velocity suits.

Every value that is not structure (the poses, the limits, the weights, the
fixed duration, the model's parameters) is a parameter or a bound of the
NLP, which is generated as C, compiled once and cached by the hash of its
graph: a new move on the same robot with the same intervals and number of
legs never compiles again.  IPOPT runs with the exact Hessian of the
Lagrangian (CasADi's), which needs a fraction of L-BFGS's iterations here.
"""
from __future__ import annotations

import contextlib
import math
import os
import pathlib
import signal
import sys
import threading
import time
import zipfile
from dataclasses import dataclass, field

import casadi
import numpy as np

from . import _files, _inputs, _native
from .trajectory import PiecewisePolynomial, Quintic
from .units import as_joint_units, joint_types

# JointPath, cartesian_path, time_optimal_path and PathTiming come from rrr_sym.path_timing on first use
__all__ = ["PlanningFailed", "PlanResult", "LimitRatios", "Plan", "plan_motion", "limit_ratios", "save_plan",
           "read_plan", "OBJECTIVES", "PLAN_FORMAT", "DEFAULT_TORQUE_MARGIN", "DEFAULT_VELOCITY_MARGIN",
           "DEFAULT_SMOOTHING", "CHECK_RATE", "held_velocity", "CONTROL_RATE", "main", "JointPath", "cartesian_path", "time_optimal_path",
           "PathTiming"]

#: The objectives of `plan_motion`.
OBJECTIVES = ("time", "effort", "mix")
#: What each objective is, in words.
_TITLES = {"time": "minimum-time", "effort": "minimum-effort", "mix": "time + effort"}
#: The version of the plan file `save_plan` writes and `read_plan` reads.
PLAN_FORMAT = 1
#: The fraction of tau_max the NLP keeps free by default: the closed loop's feedback
#: (ZOH of a bang-bang reference at 1 kHz under CTC with Kp 400, Kd 40) adds a few percent.
DEFAULT_TORQUE_MARGIN = 0.05
#: The fraction of qd_max the NLP keeps free by default: a sampled loop overshoots a velocity that an
#: acceleration step between two samples levels off.
DEFAULT_VELOCITY_MARGIN = 0.05
#: The default weight of the effort in a minimum-time plan, relative to the duration (see `plan_motion`).
DEFAULT_SMOOTHING = 1e-4
#: The rate (Hz) at which a plan's limits are checked after the solve.
CHECK_RATE = 1000.0
#: The sample rate (Hz) of the loop a plan is made for by default (simulate's default control_rate).
CONTROL_RATE = 1000.0
#: The compiler flags of the NLP's library: -O0 compiles the seed arm's in a third of -O1's time, and its
#: solves take about as long (most of a solve is IPOPT's own linear algebra).
_FLAGS = (*_native.SHARED, "-O0")
#: How far (relative) a loop holding each sample's acceleration may pass the planned velocity limit before the
#: plan is solved again with that joint's limit lowered, and how many solves at most.
_HELD_TOL, _HELD_SOLVES = 1e-3, 6
#: Bounds of a leg's duration (s).
_LEG_TIME = (1e-3, 1e4)
#: The path-timing part of the package, re-exported here (imported on first use: it imports this module).
_PATH_TIMING = ("JointPath", "cartesian_path", "time_optimal_path", "PathTiming")


def __getattr__(name):
    if name in _PATH_TIMING:
        from . import path_timing

        return getattr(path_timing, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class PlanningFailed(RuntimeError):
    """A motion that cannot be planned: IPOPT failed, or the limits cannot hold (e.g. gravity alone exceeds a
    torque limit at a pose the motion must reach).

    Attributes
    ----------
    status : str
        IPOPT's return status, or ``"infeasible"`` when it was found before solving.
    reason : str
        What went wrong, in words.
    iterations : int
    """

    def __init__(self, status: str, reason: str, iterations: int = 0):
        self.status, self.reason, self.iterations = status, reason, int(iterations)
        after = f" after {iterations} IPOPT iterations" if iterations else ""
        super().__init__(f"planning failed ({status}{after}): {reason}")


@dataclass(frozen=True)
class LimitRatios:
    """The largest use of each limit along a motion, as a fraction of the limit (1 = on it).

    Attributes
    ----------
    tau, qd, q : ndarray, shape (n,)
        ``max |tau| / tau_max``, ``max |qd| / qd_max`` and, for the position,
        ``max |q - mid| / half`` with ``mid, half`` the middle and half-width
        of ``q_limits`` (1 on a limit).
    rate : float
        The sample rate (Hz) they were measured at.
    qd_held : ndarray, shape (n,)
        ``max |qd| / qd_max`` of a loop at ``control_rate`` that holds each
        sample's acceleration for a period (`held_velocity`); NaN when not measured.
    control_rate : float
        The rate (Hz) of that loop (NaN when not measured).
    """

    tau: np.ndarray
    qd: np.ndarray
    q: np.ndarray
    rate: float
    qd_held: np.ndarray = None
    control_rate: float = math.nan

    @property
    def worst(self) -> float:
        """The largest ratio of all."""
        held = self.qd_held.max() if self.qd_held is not None else -math.inf
        return float(max(self.tau.max(), self.qd.max(), self.q.max(), held))

    def to_dict(self) -> dict:
        out = {"tau": self.tau.tolist(), "qd": self.qd.tolist(), "q": self.q.tolist(), "rate": self.rate,
               "worst": self.worst}
        if self.qd_held is not None:
            out.update(qd_held=self.qd_held.tolist(), control_rate=self.control_rate)
        return out


def held_velocity(trajectory, control_rate: float = 1000.0) -> np.ndarray:
    """The largest |qd| of a loop that applies, over each period ``1 / control_rate`` from ``t0``, the
    trajectory's acceleration at the period's start (a zero-order hold, feedforward alone), per joint.

    Parameters
    ----------
    trajectory : rrr_sym.trajectory.PiecewisePolynomial
        Starting at rest.
    control_rate : float
        Samples per second (Hz).

    Returns
    -------
    ndarray, shape (n,)

    Notes
    -----
    Between samples the held velocity is linear, so its largest value is at
    a sample.  Where the acceleration drops at a knot inside a period, the
    held acceleration carries on to the period's end: the drops add up, so a
    reference that levels off at a limit in many small steps is passed by
    up to ``Ts`` times the whole drop (a closed loop's feedback removes the
    excess only over its own time constant, tens of ms for Kp 400, Kd 40).
    """
    Ts = 1.0 / control_rate
    count = int(math.ceil(trajectory.duration / Ts))
    t = trajectory.t0 + np.minimum(np.arange(count) * Ts, trajectory.duration)
    _, _, qdd = trajectory.evaluate(t)
    steps = qdd * np.minimum(Ts, trajectory.duration - np.arange(count) * Ts)[:, None]
    return np.abs(np.cumsum(steps, axis=0)).max(axis=0) if count else np.zeros(trajectory.n)


def limit_ratios(model, trajectory, tau_max, qd_max, q_limits, rate: float = CHECK_RATE,
                 control_rate: float | None = None) -> LimitRatios:
    """`LimitRatios` of a trajectory sampled at ``rate``, torques by the model's inverse dynamics.

    Parameters
    ----------
    model : rrr_sym.Model
    trajectory : rrr_sym.trajectory.PiecewisePolynomial
        Sampled from ``t0`` to its end, and at its inner knots with the
        acceleration of the piece that ends there as well.
    tau_max, qd_max : ndarray, shape (n,)
    q_limits : ndarray, shape (n, 2)
    rate : float
        Samples per second (Hz).
    control_rate : float, optional
        If given, ``qd_held`` as well: `held_velocity` at this rate (Hz).
    """
    count = max(2, int(math.ceil(trajectory.duration * rate)) + 1)
    q, qd, qdd = trajectory.evaluate(trajectory.t0 + np.linspace(0.0, trajectory.duration, count))
    # and both ends of every piece with its own rates (a sample at a knot takes the next piece's acceleration)
    C = trajectory.coefficients
    h = np.diff(trajectory.times)[:, None]
    ends = [np.asarray(a, dtype=float) for a in PiecewisePolynomial._horner([C[:, j] for j in range(C.shape[1])], h)]
    starts = [np.asarray(a, dtype=float) for a in PiecewisePolynomial._horner([C[:, j] for j in range(C.shape[1])],
                                                                              0.0 * h)]
    q, qd, qdd = (np.concatenate([a, b, c]) for a, b, c in zip((q, qd, qdd), starts, ends))
    tau = model.inverse_dynamics(q, qd, qdd)
    mid, half = q_limits.mean(axis=1), np.diff(q_limits, axis=1).ravel() / 2
    return LimitRatios(tau=np.abs(tau).max(axis=0) / tau_max, qd=np.abs(qd).max(axis=0) / qd_max,
                       q=np.abs(q - mid).max(axis=0) / half, rate=float(rate),
                       qd_held=None if control_rate is None else held_velocity(trajectory, control_rate) / qd_max,
                       control_rate=math.nan if control_rate is None else float(control_rate))


@dataclass
class PlanResult:
    """What `plan_motion` found.

    Attributes
    ----------
    trajectory : rrr_sym.trajectory.PiecewisePolynomial
        The planned motion (degree 2: constant acceleration per interval),
        accepted by `rrr_sym.simulate.simulate` and `rrr_sym.tune.tune_gains`.
    duration : float
        Its duration (s).
    t : ndarray, shape (N + 1,)
        The knot times (s).
    q, qd : ndarray, shape (N + 1, n)
        Position and velocity at the knots.
    qdd : ndarray, shape (N, n)
        The acceleration on each interval.
    tau : ndarray, shape (N, 2, n)
        The torque at the start ``[:, 0]`` and the end ``[:, 1]`` of each interval.
    objective : str
        ``"time"``, ``"effort"`` or ``"mix"``.
    value : float
        The objective's value: T (s) for time, ``integral tau^T W tau dt``
        for effort, ``time_weight T + integral tau^T W tau dt`` for mix.
    effort : float
        ``integral tau^T W tau dt`` of the plan (trapezoidal over each interval's ends).
    status : str
        IPOPT's return status.
    iterations : int
        IPOPT's iteration count.
    wall_time, compile_time : float
        Seconds for the whole planning, and of it for compiling the NLP (0 when cached).
    ratios : LimitRatios
        The limits' use at the controller rate (`CHECK_RATE`), by the model's inverse dynamics.
    robot : str
    tau_max, qd_max : ndarray, shape (n,)
    q_limits : ndarray, shape (n, 2)
        The limits planned for (the NLP's torque limit is ``(1 - torque_margin) tau_max``).
    torque_margin : float
    effort_weights : ndarray, shape (n,)
        W.
    via : ndarray, shape (m, n)
        The via poses, passed at ``t[via_knots]``.
    via_knots : tuple of int
    warm_start : float
        The duration of the quintic warm start (s).
    velocity_margin : float
        The NLP's velocity limit is ``(1 - velocity_margin) qd_max``.
    control_rate : float
        The sample rate (Hz) of the loop the plan was made for.
    joint_types : tuple of str
        ``"revolute"`` or ``"prismatic"`` per joint (how `plot` shows them).
    """

    trajectory: PiecewisePolynomial
    duration: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    objective: str
    value: float
    effort: float
    status: str
    iterations: int
    wall_time: float
    compile_time: float
    ratios: LimitRatios
    robot: str
    tau_max: np.ndarray
    qd_max: np.ndarray
    q_limits: np.ndarray
    torque_margin: float
    effort_weights: np.ndarray
    via: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    via_knots: tuple = ()
    warm_start: float = math.nan
    velocity_margin: float = DEFAULT_VELOCITY_MARGIN
    control_rate: float = CONTROL_RATE
    joint_types: tuple = ()

    def limits(self) -> dict:
        """The limits planned for, as plain lists."""
        return {"tau_max": self.tau_max.tolist(), "qd_max": self.qd_max.tolist(),
                "q_limits": self.q_limits.tolist(), "torque_margin": self.torque_margin,
                "velocity_margin": self.velocity_margin, "control_rate": self.control_rate,
                "effort_weights": self.effort_weights.tolist()}

    def summary(self) -> dict:
        """The numbers of the plan (SI), for a summary file."""
        return {"robot": self.robot, "objective": self.objective, "duration": self.duration, "value": self.value,
                "effort": self.effort, "status": self.status, "iterations": self.iterations,
                "wall_time": self.wall_time, "compile_time": self.compile_time, "intervals": len(self.t) - 1,
                "limits": self.limits(), "ratios": self.ratios.to_dict(), "q0": self.q[0].tolist(),
                "qf": self.q[-1].tolist(), "via": self.via.tolist(), "via_times": self.t[list(self.via_knots)].tolist(),
                "warm_start_duration": self.warm_start}

    def save(self, path) -> pathlib.Path:
        """Write the plan file (`save_plan`); returns its path.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (``plan.npz``), replaced atomically.
        """
        return save_plan(path, self.trajectory, robot=self.robot, objective=self.objective, limits=self.limits(),
                         duration=self.duration)

    def plot(self, units="deg"):
        """A figure of q and qd against their limits and the torque (sampled at the check rate) against tau_max,
        one column per joint; returns the matplotlib Figure.

        Parameters
        ----------
        units : rrr_sym.units.JointUnits or {"deg", "rad"}
            Unit of the revolute joints' positions and velocities (prismatic
            joints in m, their forces in N).
        """
        n = self.q.shape[1]
        units = as_joint_units(units, self.joint_types or ("revolute",) * n, n)
        from .plots import _pyplot

        plt = _pyplot()
        scales = units.scale("position")
        t = np.linspace(0.0, self.duration, max(2, int(math.ceil(self.duration * CHECK_RATE)) + 1))
        q, qd, _ = self.trajectory.evaluate(self.trajectory.t0 + t)
        fig, axes = plt.subplots(3, n, figsize=(3.6 * n, 7.2), sharex=True, squeeze=False)
        knots = self.t - self.t[0]
        taus = self.tau.reshape(-1, n)
        tk = np.stack([knots[:-1], knots[1:]], axis=1).ravel()
        for j in range(n):
            scale = scales[j]
            ax = axes[0, j]
            ax.plot(t, q[:, j] * scale, color="C0")
            for bound in self.q_limits[j]:
                if abs(bound * scale) < 2 * np.abs(q[:, j] * scale).max() + 1:
                    ax.axhline(bound * scale, color="k", ls="--", lw=0.8)
            ax.set_title(f"joint {j + 1} ({units.types[j]})")
            ax.set_ylabel(f"q ({units.label('position', j)})")
            ax = axes[1, j]
            ax.plot(t, qd[:, j] * scale, color="C1")
            for sign in (-1, 1):
                ax.axhline(sign * self.qd_max[j] * scale, color="k", ls="--", lw=0.8)
            ax.set_ylabel(f"qd ({units.label('velocity', j)})")
            ax = axes[2, j]
            ax.plot(tk, taus[:, j], color="C2", lw=1.0, label="tau")
            for sign in (-1, 1):
                ax.axhline(sign * self.tau_max[j], color="k", ls="--", lw=0.8,
                           label="tau_max" if sign > 0 else None)
                if self.torque_margin > 0:
                    ax.axhline(sign * self.tau_max[j] * (1 - self.torque_margin), color="0.6", ls=":", lw=0.8,
                               label="planned limit" if sign > 0 else None)
            ax.set_xlabel("t (s)")
            ax.set_ylabel(f"{'tau' if units.types[j] == 'revolute' else 'force'} ({units.label('effort', j)})")
        axes[2, 0].legend(loc="best", fontsize="small")
        fig.suptitle(f"{self.robot}: {_TITLES[self.objective]} plan, {self.duration:.4g} s (worst limit ratio "
                     f"{self.ratios.worst:.3f} at {self.ratios.rate:g} Hz)")
        fig.tight_layout()
        return fig

    def save_figures(self, out, fmt: str = "png", units="deg") -> list:
        """Write ``plan.<fmt>`` (`plot`) into a folder; returns the file names.

        Parameters
        ----------
        out : str or os.PathLike
            An existing folder.
        fmt : {"png", "pdf", "svg"}
        units : rrr_sym.units.JointUnits or {"deg", "rad"}
            As `plot`'s.
        """
        fig = self.plot(units=units)
        path = pathlib.Path(out) / f"plan.{fmt}"
        fig.savefig(path, dpi=110)
        from .plots import _pyplot

        _pyplot().close(fig)
        return [path.name]


# ----------------------------------------------------------------------------- the NLP

def _split(intervals: int, legs: int) -> list:
    """Intervals per leg: as equal as they can be, the first legs one longer."""
    base, extra = divmod(intervals, legs)
    return [base + (1 if s < extra else 0) for s in range(legs)]


class _Transcription:
    """The NLP of one structure: a robot's inverse dynamics, N intervals, and their split into legs.

    Notes
    -----
    With n joints, N intervals and S legs (``counts[s]`` intervals each),
    the decision vector is::

        x = [vec Q (n (N+1)), vec QD (n (N+1)), vec A (n N), T (S)]

    columns of Q, QD the knots, columns of A the intervals' accelerations
    divided by ``a_scale``, T the legs' durations; an interval of leg s lasts
    ``h = T[s] / counts[s]``.  The parameter vector is::

        p = [p_model (n_p), W (n), tau_scale (n), a_scale (n), w_time, w_effort, T_fixed, Ts]

    and the constraints, in order: the position and velocity defects
    (n N each), the torques at the start and at the end of each interval
    divided by ``tau_scale`` (n N each), the velocity one controller period
    ``Ts`` past the end of each interval with that interval's acceleration,
    ``qd_{k+1} + a_k Ts`` (n N), and ``sum T - T_fixed`` (one).  The
    objective is ``w_time sum T + w_effort E``, ``E = sum h (tau_a^T W tau_a
    + tau_b^T W tau_b) / 2``.
    """

    def __init__(self, model, counts):
        n, N, S = model.n, int(sum(counts)), len(counts)
        self.n, self.N, self.S, self.counts, self.n_p = n, N, S, tuple(counts), len(model.params)
        x = casadi.MX.sym("x", 2 * n * (N + 1) + n * N + S)
        p = casadi.MX.sym("p", self.n_p + 3 * n + 4)
        Q = casadi.reshape(x[: n * (N + 1)], n, N + 1)
        QD = casadi.reshape(x[n * (N + 1): 2 * n * (N + 1)], n, N + 1)
        offset = 2 * n * (N + 1)
        T = x[offset + n * N:]
        pm = p[: self.n_p]
        W, tau_scale, a_scale = (p[self.n_p + k * n: self.n_p + (k + 1) * n] for k in range(3))
        w_time, w_effort, T_fixed, Ts = p[-4], p[-3], p[-2], p[-1]
        A = casadi.reshape(x[offset: offset + n * N], n, N) * casadi.repmat(a_scale, 1, N)
        select = np.zeros((S, N))
        start = 0
        for s, count in enumerate(counts):
            select[s, start: start + count] = 1.0 / count
            start += count
        h = casadi.mtimes(T.T, casadi.DM(select))  # (1, N)
        H = casadi.repmat(h, n, 1)
        q0, q1, v0, v1 = Q[:, :N], Q[:, 1:], QD[:, :N], QD[:, 1:]
        defect_q = q1 - q0 - H * v0 - 0.5 * H * H * A
        defect_qd = v1 - v0 - H * A
        inverse = model.casadi("inverse_dynamics").map("inverse_dynamics_map", "serial", 2 * N, [3], [])  # p shared
        tau = inverse(casadi.horzcat(q0, q1), casadi.horzcat(v0, v1), casadi.horzcat(A, A), pm)
        tau_a, tau_b = tau[:, :N], tau[:, N:]
        scale = casadi.repmat(tau_scale, 1, 2 * N)
        effort = 0.5 * casadi.sum2(h * casadi.mtimes(W.T, tau_a * tau_a + tau_b * tau_b))
        f = w_time * casadi.sum1(T) + w_effort * effort
        # a sampled loop holds a period's torque: an interval's acceleration carries on up to Ts past its end
        held = casadi.vec(v1 + Ts * A)
        g = casadi.vertcat(casadi.vec(defect_q), casadi.vec(defect_qd), casadi.vec(tau / scale), held,
                           casadi.sum1(T) - T_fixed)
        self.nlp = {"x": x, "p": p, "f": f, "g": g}
        self.nx, self.ng, self.np = x.numel(), g.numel(), p.numel()
        self.parts = casadi.Function("plan_parts", [x, p], [tau_a, tau_b, effort], ["x", "p"],
                                     ["tau_a", "tau_b", "effort"])
        self.robot = model.name

    def options(self, max_iter: int, verbose: bool, stop, hessian: str, warm: bool = False) -> dict:
        """IPOPT's options; ``warm``: start from the given x and multipliers, near the solution."""
        opts = {"ipopt.hessian_approximation": hessian, "ipopt.max_iter": int(max_iter),
                "ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": 1e-8, "ipopt.acceptable_tol": 1e-6, "iteration_callback": stop}
        if warm:
            opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                         "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6})
        return opts

    def solver(self, opts: dict, hessian: str, verbose: bool):
        """IPOPT on the compiled NLP (compiled on first use of this structure, then cached by its graph's hash),
        and the seconds spent compiling."""
        why = (f"rrr_sym.plan: compiling the NLP of {self.robot} with {self.N} intervals in {self.S} "
               f"leg{'s' if self.S > 1 else ''} ({hessian} Hessian): the first plan of this structure (cached "
               "afterwards)...")
        return _native.compiled_nlpsol("plan", self.nlp, opts, extra=hessian, note=why, flags=_FLAGS)

    def split(self, x):
        n, N = self.n, self.N
        Q = x[: n * (N + 1)].reshape(N + 1, n)
        QD = x[n * (N + 1): 2 * n * (N + 1)].reshape(N + 1, n)
        A = x[2 * n * (N + 1): 2 * n * (N + 1) + n * N].reshape(N, n)
        T = x[2 * n * (N + 1) + n * N:]
        return Q, QD, A, T

    def join(self, Q, QD, A, T):
        return np.concatenate([np.ravel(Q), np.ravel(QD), np.ravel(A), np.ravel(T)])


_TRANSCRIPTIONS = {}
_TRANSCRIPTIONS_LOCK = threading.Lock()


def _transcription(model, counts) -> _Transcription:
    """The NLP of a structure, built once per process (the compiled library is cached on disk as well)."""
    key = (str(model.folder), model.name, tuple(counts))
    with _TRANSCRIPTIONS_LOCK:
        if key not in _TRANSCRIPTIONS:
            _TRANSCRIPTIONS[key] = _Transcription(model, counts)
        return _TRANSCRIPTIONS[key]


# ----------------------------------------------------------------------------- checks and warm start

def _pose(value, model, name: str) -> np.ndarray:
    q = _inputs.vector(value, model.n, name)
    return q


def _inside(q, q_limits, name: str) -> None:
    slack = 1e-9
    for j in range(len(q)):
        lo, hi = q_limits[j]
        if not lo - slack <= q[j] <= hi + slack:
            raise ValueError(f"{name}: joint {j + 1} at {q[j]:.6g} is outside its limits [{lo:.6g}, {hi:.6g}] "
                             "(SI: rad or m)")


def _holdable(model, poses, names, tau_limit) -> None:
    """Gravity alone at a pose the motion must rest at or pass through, within the planned torque limit."""
    units = as_joint_units("rad", model, model.n)
    for q, name in zip(poses, names):
        G = np.atleast_1d(model.gravity(q))
        over = np.flatnonzero(np.abs(G) > tau_limit)
        if over.size:
            j = int(over[0])
            unit = units.label("effort", j)
            raise PlanningFailed("infeasible", f"{name}: holding the pose against gravity takes {abs(G[j]):.4g} "
                                 f"{unit} on joint {j + 1}, more than its planned limit {tau_limit[j]:.4g} {unit} "
                                 "((1 - torque_margin) tau_max)")


def _shortest_quintic(model, a, b, tau_limit, qd_limit, samples: int = 101) -> float:
    """The shortest duration of the quintic from ``a`` to ``b`` within the limits at ``samples`` points, with 5 %
    to spare between them (inf if gravity on the way alone is too much; 0 for no move)."""
    if np.allclose(a, b):
        return 0.0
    unit = Quintic(a, b, 1.0)
    q, qd1, qdd1 = unit.evaluate(np.linspace(0.0, 1.0, samples))
    G = model.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q))
    K = model.inverse_dynamics(q, qd1, qdd1) - G  # the rest scales as 1 / T^2
    if np.any(np.abs(G) > tau_limit):
        return math.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(K > 0, (tau_limit - G) / K, np.where(K < 0, (tau_limit + G) / -K, np.inf))
    x = float(room.min())
    T_tau = 1.0 / math.sqrt(x) if x > 0 else math.inf
    T_qd = float((np.abs(qd1).max(axis=0) / qd_limit).max())
    return 1.05 * max(T_tau, T_qd)


def _warm_start(model, poses, counts, durations):
    """Knot values of the legs' quintics, rest to rest through the poses, and the intervals' accelerations
    consistent with the velocity defects."""
    Qs, QDs = [], []
    for s, count in enumerate(counts):
        T = durations[s]
        t = np.linspace(0.0, T, count + 1)
        q, qd, _ = Quintic(poses[s], poses[s + 1], T).evaluate(t)
        if s:
            q, qd = q[1:], qd[1:]
        Qs.append(q)
        QDs.append(qd)
    Q, QD = np.concatenate(Qs), np.concatenate(QDs)
    h = np.concatenate([np.full(c, durations[s] / c) for s, c in enumerate(counts)])
    A = np.diff(QD, axis=0) / h[:, None]
    return Q, QD, A


def _positive_weights(value, n, name):
    return _inputs.vector(value, n, name, broadcast=True, lo=0)


def plan_motion(model, q0, qf, *, via=(), objective: str = "time", intervals: int = 100, duration=None,
                effort_weights=None, time_weight: float = 1.0, tau_max=None, qd_max=None, q_limits=None,
                torque_margin: float = DEFAULT_TORQUE_MARGIN, velocity_margin: float = DEFAULT_VELOCITY_MARGIN,
                smoothing: float = DEFAULT_SMOOTHING, max_iter: int = 500, hessian: str = "exact",
                check_rate: float = CHECK_RATE, control_rate: float = CONTROL_RATE,
                verbose: bool = False) -> PlanResult:
    """Plan a rest-to-rest motion within the joint limits (see the module docstring).

    Parameters
    ----------
    model : rrr_sym.Model
        The robot; its parameters are the dynamics planned with.
    q0, qf : array_like, shape (n,)
        Start and final poses (SI: rad, m), within ``q_limits``.
    via : array_like, shape (m, n)
        Poses the motion passes through, in order (none by default).
    objective : {"time", "effort", "mix"}
        ``time``: the shortest motion; ``effort``: the least ``integral
        tau^T W tau dt`` over ``duration``; ``mix``: the least ``time_weight T +
        integral tau^T W tau dt``, T free.
    intervals : int
        N, the number of constant-acceleration intervals (at least two per leg, at most 2000).
    duration : float, optional
        The motion's duration (s) for ``effort`` (required there; refused with the others).
    effort_weights : float or array_like, shape (n,), optional
        W (>= 0); default ``1 / tau_max^2`` (the effort is then in seconds).
    time_weight : float
        The weight of T in ``mix`` (> 0).
    tau_max, qd_max : array_like, shape (n,), optional
        Torque and velocity limits (> 0); default the model's.
    q_limits : array_like, shape (n, 2), optional
        Position limits, lower < upper; default the model's.
    torque_margin : float
        The NLP keeps ``|tau| <= (1 - torque_margin) tau_max``, in [0, 0.5]:
        room for the feedback of the loop that follows the plan.
    velocity_margin : float
        The NLP keeps ``|qd| <= (1 - velocity_margin) qd_max``, in [0, 0.5]: a
        sampled loop overshoots a velocity that the plan reaches with an
        acceleration step between two controller samples.
    smoothing : float
        For ``time``: the objective is ``T + smoothing (T0 / E0) E``, ``E`` the
        effort and ``T0, E0`` the warm start's, in [0, 1]; without it a joint
        whose limits do not bind moves in arbitrary bangs, which cost the loop
        that follows them; the default lengthens the seed arm's default move by 2e-8 relative.
    max_iter : int
        IPOPT's iteration limit.
    hessian : {"exact", "limited-memory"}
        The Hessian IPOPT uses.
    check_rate : float
        The rate (Hz) at which the solution is checked (`PlanResult.ratios`).
    control_rate : float
        The sample rate (Hz) of the loop that will follow the plan, in [1,
        1e6]: a loop holding its torque over a period ``Ts = 1 / control_rate``
        carries an interval's acceleration up to ``Ts`` past its end, so the
        NLP keeps ``|qd_{k+1} + a_k Ts|`` within ``(1 - velocity_margin)
        qd_max`` as well; and where the drops of the acceleration at several
        knots add up (`held_velocity`) to more than qd_max, that joint's
        velocity limit is lowered and the NLP solved again (at most
        `_HELD_SOLVES` times, warm-started).  A parameter of the compiled
        NLP: a new rate does not compile.
    verbose : bool
        Print IPOPT's log.

    Returns
    -------
    PlanResult

    Raises
    ------
    ValueError
        A bad argument (before any work): poses outside the limits, a
        ``duration`` missing for ``effort`` or given for another objective, ...
    PlanningFailed
        Gravity alone exceeds a planned torque limit at a pose the motion
        rests at or passes through; IPOPT does not converge or finds the
        problem infeasible.
    KeyboardInterrupt
        Ctrl-C: IPOPT stops at the end of its current iteration.

    Notes
    -----
    See `_Transcription` for the layout of the NLP.  A leg's duration is
    between 1 ms and 10^4 s.
    """
    from .tune import _sigint_sets, _StopWhenInterrupted

    start = time.perf_counter()
    from .model import Model

    if not isinstance(model, Model):
        raise ValueError(f"model: expected a loaded robot (rrr_sym.load(name)), got {_inputs.describe(model)}")
    n = model.n
    objective = _inputs.choice(objective, OBJECTIVES, "objective")
    intervals = _inputs.integer(intervals, "intervals", lo=1, hi=2000)
    max_iter = _inputs.integer(max_iter, "max_iter", lo=1, hi=100000)
    hessian = _inputs.choice(hessian, ("exact", "limited-memory"), "hessian")
    if not isinstance(verbose, (bool, np.bool_)):
        raise ValueError(f"verbose: expected True or False, got {_inputs.describe(verbose)}")
    tau_max = model.tau_max if tau_max is None else _inputs.vector(tau_max, n, "tau_max", broadcast=True, lo=0,
                                                                   lo_open=True)
    qd_max = model.qd_max if qd_max is None else _inputs.vector(qd_max, n, "qd_max", broadcast=True, lo=0,
                                                                lo_open=True)
    if q_limits is None:
        q_limits = model.q_limits
    else:
        q_limits = _inputs.reals(q_limits, "q_limits", f"an array of shape ({n}, 2), lower and upper per joint")
        if q_limits.shape != (n, 2):
            raise ValueError(f"q_limits: expected an array of shape ({n}, 2), lower and upper per joint, got shape "
                             f"{q_limits.shape}")
        _inputs.vector(q_limits.ravel(), 2 * n, "q_limits")
        bad = np.flatnonzero(q_limits[:, 0] >= q_limits[:, 1])
        if bad.size:
            j = int(bad[0])
            raise ValueError(f"q_limits: joint {j + 1}: expected lower < upper, got [{q_limits[j, 0]:g}, "
                             f"{q_limits[j, 1]:g}]")
    q_limits = np.asarray(q_limits, dtype=float)
    torque_margin = _inputs.number(torque_margin, "torque_margin", lo=0, hi=0.5)
    velocity_margin = _inputs.number(velocity_margin, "velocity_margin", lo=0, hi=0.5)
    smoothing = _inputs.number(smoothing, "smoothing", lo=0, hi=1.0)
    time_weight = _inputs.number(time_weight, "time_weight", lo=0, lo_open=True, hi=1e9)
    check_rate = _inputs.number(check_rate, "check_rate", lo=1, hi=1e6, unit="Hz")
    Ts = 1.0 / _inputs.number(control_rate, "control_rate", lo=1, hi=1e6, unit="Hz")
    W = 1.0 / tau_max**2 if effort_weights is None else _positive_weights(effort_weights, n, "effort_weights")
    if objective != "time" and not np.any(W):
        raise ValueError("effort_weights: expected at least one weight > 0 for the effort objective, got all zero")
    if objective == "effort":
        if duration is None:
            raise ValueError("duration: the effort objective needs the motion's duration (s), got none")
        duration = _inputs.number(duration, "duration", lo=_LEG_TIME[0], hi=_LEG_TIME[1], unit="s")
    elif duration is not None:
        raise ValueError(f"duration: only the effort objective takes a fixed duration; objective {objective!r} "
                         f"chooses it, got {_inputs.describe(duration)}")
    q0, qf = _pose(q0, model, "q0"), _pose(qf, model, "qf")
    via = _inputs.reals(via, "via", f"via poses, shape (m, {n})")
    if via.size == 0:
        via = np.empty((0, n))
    elif via.ndim == 1 and via.size == n:
        via = via[None, :]
    if via.ndim != 2 or via.shape[1] != n:
        raise ValueError(f"via: expected via poses of shape (m, {n}), got shape {via.shape}")
    via = np.array([_pose(v, model, f"via[{k}]") for k, v in enumerate(via)]).reshape(-1, n)
    poses = [q0, *via, qf]
    names = ["q0", *(f"via[{k}]" for k in range(len(via))), "qf"]
    for q, name in zip(poses, names):
        _inside(q, q_limits, name)
    legs = len(poses) - 1
    for s in range(legs):
        if np.array_equal(poses[s], poses[s + 1]):
            what = (f"{names[s + 1]} is the same pose as {names[s]}" if legs > 1 else
                    "q0 and qf are the same pose")
            raise ValueError(f"{names[s + 1]}: the motion does not move ({what}); give poses that differ")
    if intervals < 2 * legs:
        raise ValueError(f"intervals: expected at least two per leg ({2 * legs} for {legs} leg"
                         f"{'s' if legs > 1 else ''}: a leg from or to rest needs an interval to speed up and one "
                         f"to slow down), got {intervals}")
    tau_limit = (1.0 - torque_margin) * tau_max
    _holdable(model, poses, names, tau_limit)
    counts = _split(intervals, legs)

    # the warm start: each leg's quintic over its shortest feasible duration (scaled to the fixed one for effort)
    shortest = [_shortest_quintic(model, poses[s], poses[s + 1], tau_limit, (1.0 - velocity_margin) * qd_max)
                for s in range(legs)]
    finite = [T for T in shortest if math.isfinite(T) and T > 0]
    fallback = max(finite) if finite else 1.0
    legs_T = np.array([T if math.isfinite(T) and T > 0 else (fallback if not math.isfinite(T) else 0.1 * fallback)
                       for T in shortest])
    if objective == "effort":
        legs_T = legs_T * (duration / legs_T.sum())
    legs_T = np.clip(legs_T, 2 * _LEG_TIME[0], _LEG_TIME[1] / 2)
    Q, QD, A = _warm_start(model, poses, counts, legs_T)
    M = np.atleast_2d(model.mass_matrix(q0))
    a_scale = tau_max / np.maximum(np.abs(np.diag(M)), 1e-12)

    # the effort of the warm start scales the objective to about one
    prob = _transcription(model, counts)
    x0 = prob.join(Q, QD, A / a_scale, legs_T)
    p_probe = np.concatenate([model.params, W, tau_max, a_scale, [0.0, 1.0, 0.0, Ts]])
    effort0 = float(np.array(prob.parts(x0, p_probe)[2]).item())
    if objective == "time":
        w_time, w_effort = 1.0, smoothing * legs_T.sum() / max(effort0, 1e-300)
    elif objective == "effort":
        w_time, w_effort = 0.0, 1.0 / max(effort0, 1e-300)
    else:
        scale = time_weight * legs_T.sum() + effort0
        w_time, w_effort = time_weight / scale, 1.0 / scale
    p = np.concatenate([model.params, W, tau_max, a_scale, [w_time, w_effort, duration or 0.0, Ts]])

    knots = np.concatenate([[0], np.cumsum(counts)])

    def bounds(qd_limit):
        """lbx, ubx, lbg, ubg with the velocity limits ``qd_limit`` (n,) at the knots and one period past them."""
        lbx, ubx = prob.split(np.full(prob.nx, -np.inf)), prob.split(np.full(prob.nx, np.inf))
        lbx, ubx = [np.array(a) for a in lbx], [np.array(a) for a in ubx]
        lbx[0][:], ubx[0][:] = q_limits[:, 0], q_limits[:, 1]
        lbx[1][:], ubx[1][:] = -qd_limit, qd_limit
        for k, q in zip(knots, poses):
            lbx[0][k], ubx[0][k] = q, q
        for k in (0, intervals):
            lbx[1][k], ubx[1][k] = 0.0, 0.0
        lbx[3][:], ubx[3][:] = _LEG_TIME
        held = np.tile(qd_limit, intervals)
        limit = 1.0 - torque_margin
        lbg = np.concatenate([np.zeros(2 * n * intervals), np.full(2 * n * intervals, -limit), -held,
                              [0.0 if objective == "effort" else -np.inf]])
        ubg = np.concatenate([np.zeros(2 * n * intervals), np.full(2 * n * intervals, limit), held,
                              [0.0 if objective == "effort" else np.inf]])
        return prob.join(*lbx), prob.join(*ubx), lbg, ubg

    interrupt = threading.Event()
    stop = _StopWhenInterrupted(interrupt, prob.nx, prob.ng, prob.np)
    solver, compile_time = prob.solver(prob.options(max_iter, verbose, stop, hessian), hessian, verbose)
    qd_limit, iterations, solves, duals = (1.0 - velocity_margin) * qd_max, 0, 0, {}
    while True:
        lbx, ubx, lbg, ubg = bounds(qd_limit)
        with _sigint_sets(interrupt), _sigterm_after_the_iteration(interrupt):
            sol = solver(x0=np.clip(x0, lbx, ubx), p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **duals)
        solves += 1
        stats = solver.stats()
        status = stats.get("return_status", "unknown")
        iterations += int(stats.get("iter_count", 0))
        if interrupt.is_set():
            raise KeyboardInterrupt(f"planning interrupted after {iterations} IPOPT iterations")
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            reasons = {"Infeasible_Problem_Detected": "the limits cannot all hold on this motion (IPOPT found the "
                       "constraints locally infeasible): widen the limits, lower torque_margin, or move the via "
                       "poses", "Maximum_Iterations_Exceeded": "IPOPT reached max_iter before converging: raise "
                       "max_iter"}
            raise PlanningFailed(status, reasons.get(status, "IPOPT did not converge"), iterations)
        x = np.array(sol["x"]).ravel()
        Q, QD, As, T = prob.split(x)
        A = As * a_scale
        h = np.concatenate([np.full(c, T[s] / c) for s, c in enumerate(counts)])
        times = np.concatenate([[0.0], np.cumsum(h)])
        trajectory = PiecewisePolynomial(times, np.stack([Q[:-1], QD[:-1], 0.5 * A], axis=1))
        # a loop holding each sample's acceleration for Ts sums the drops of the acceleration at the knots that
        # fall inside a period (up to Ts each): where that takes it over qd_max, plan that joint slower
        over = held_velocity(trajectory, 1.0 / Ts) / qd_max
        if over.max() <= 1.0 + _HELD_TOL or solves >= _HELD_SOLVES:
            break
        qd_limit = qd_limit * np.where(over > 1.0 + _HELD_TOL, (1.0 - _HELD_TOL) / np.maximum(over, 1.0), 1.0)
        x0 = x
        if not duals:  # the solves again start from the last solution and its multipliers
            solver, _ = prob.solver(prob.options(max_iter, verbose, stop, hessian, warm=True), hessian, verbose)
        duals = {"lam_x0": sol["lam_x"], "lam_g0": sol["lam_g"]}
        if verbose:
            print(f"rrr_sym.plan: a loop sampled at {1.0 / Ts:g} Hz would pass the velocity limit by "
                  f"{100 * (over.max() - 1):.3g} % on joint {int(np.argmax(over)) + 1}: planning it slower "
                  f"(solve {solves + 1})", flush=True)
    tau_a, tau_b, effort = (np.array(v) for v in prob.parts(x, np.concatenate([p[:-4], [0.0, 1.0, 0.0, Ts]])))
    effort = float(effort.item())
    ratios = limit_ratios(model, trajectory, tau_max, qd_max, q_limits, check_rate, control_rate=1.0 / Ts)
    _warn_over(ratios)
    value = float(sol["f"])
    if objective == "effort":
        value = float(effort)
    elif objective == "mix":
        value = time_weight * float(T.sum()) + float(effort)
    else:
        value = float(T.sum())
    return PlanResult(
        trajectory=trajectory, duration=float(times[-1]), t=times, q=Q, qd=QD, qdd=A,
        tau=np.stack([tau_a.T, tau_b.T], axis=1), objective=objective, value=value, effort=float(effort),
        status=status, iterations=iterations, wall_time=time.perf_counter() - start, compile_time=compile_time,
        ratios=ratios, robot=model.name, tau_max=np.array(tau_max, dtype=float), qd_max=np.array(qd_max, dtype=float),
        q_limits=q_limits.copy(), torque_margin=torque_margin, effort_weights=np.array(W, dtype=float),
        via=np.array(via, dtype=float).reshape(len(via), n), via_knots=tuple(int(k) for k in knots[1:-1]),
        warm_start=float(legs_T.sum()), velocity_margin=velocity_margin, control_rate=1.0 / Ts,
        joint_types=joint_types(model))


@contextlib.contextmanager
def _sigterm_after_the_iteration(event: threading.Event):
    """Inside the block, SIGTERM sets ``event`` (IPOPT stops at the end of its iteration) and is handled as it
    would have been (the previous handler, or the default: the process ends) once the block is left.

    A handler that raised inside IPOPT's iteration callback would be caught by CasADi, which prints
    "Unknown Exception caught in Ipopt" and carries on; outside the main thread nothing changes.
    """
    received = []

    def handler(signum, frame):
        received.append(signum)
        event.set()

    try:
        with _files.signal_handled(signal.SIGTERM, handler) as previous:
            yield
    finally:
        if received:
            if callable(previous):
                previous(signal.SIGTERM, None)
            elif previous != signal.SIG_IGN:
                os.kill(os.getpid(), signal.SIGTERM)  # the default action, now restored


#: A limit ratio above 1 by more than this is warned about (the NLP's own points hold to IPOPT's tolerance).
_OVER_TOL = 1e-6


def _warn_over(ratios: LimitRatios) -> None:
    """Warn when the motion exceeds a limit between the points the NLP checks."""
    import warnings

    for name, values, what in (("tau", ratios.tau, "with a larger torque_margin or more intervals"),
                               ("qd", ratios.qd, "with a larger velocity_margin"),
                               ("q", ratios.q, "within narrower q_limits or with more intervals")):
        j = int(np.argmax(values))
        if values[j] > 1 + _OVER_TOL:
            warnings.warn(f"rrr_sym.plan: the plan exceeds the {name} limit of joint {j + 1} by "
                          f"{100 * (values[j] - 1):.3g} % between the points the NLP checks (sampled at "
                          f"{ratios.rate:g} Hz); plan {what}", RuntimeWarning,
                          stacklevel=3)
    if ratios.qd_held is not None:
        j = int(np.argmax(ratios.qd_held))
        if ratios.qd_held[j] > 1 + _HELD_TOL:  # the tolerance of the solves again
            warnings.warn(f"rrr_sym.plan: a loop at {ratios.control_rate:g} Hz holding each sample's acceleration "
                          f"for a period would pass the velocity limit of joint {j + 1} by "
                          f"{100 * (ratios.qd_held[j] - 1):.3g} %; plan with a larger velocity_margin",
                          RuntimeWarning, stacklevel=3)


# ----------------------------------------------------------------------------- the plan file

@dataclass(frozen=True)
class Plan:
    """A plan file's contents (`read_plan`).

    Attributes
    ----------
    trajectory : PiecewisePolynomial
    robot, objective : str
    limits : dict
        ``tau_max``, ``qd_max``, ``q_limits`` (and the margin, weights) planned for, SI.
    duration : float
    version : int
    path : pathlib.Path
    """

    trajectory: PiecewisePolynomial
    robot: str
    objective: str
    limits: dict
    duration: float
    version: int
    path: pathlib.Path


_PLAN_KEYS = ("format", "robot", "objective", "times", "coefficients", "duration", "limits")


#: How far q and qd may jump at a plan's knot (relative to their largest value, plus this absolute) and still join.
_JOIN_TOL = 1e-5


def _broken_knot(trajectory) -> str | None:
    """Where the pieces of a trajectory do not join (q or qd jumps at an inner knot), in words; None if they do."""
    C = trajectory.coefficients
    if C.shape[0] < 2:
        return None
    h = np.diff(trajectory.times)[:, None]
    columns = [C[:, j] for j in range(C.shape[1])]
    ends = PiecewisePolynomial._horner(columns, h)
    starts = PiecewisePolynomial._horner(columns, 0.0 * h)
    for name, end, begin in zip(("q", "qd"), ends[:2], starts[:2]):
        end, begin = np.asarray(end, dtype=float)[:-1], np.asarray(begin, dtype=float)[1:]
        tol = _JOIN_TOL * (1.0 + max(np.abs(end).max(), np.abs(begin).max()))
        jump = np.abs(end - begin)
        if jump.max() > tol:
            k, j = np.unravel_index(int(np.argmax(jump)), jump.shape)
            return (f"its pieces do not join: {name} of joint {j + 1} jumps by {jump[k, j]:.4g} (SI) at knot {k + 1} "
                    f"(t = {trajectory.times[k + 1]:.6g} s); expected a continuous motion")
    return None


def save_plan(path, trajectory, *, robot: str, objective: str, limits: dict, duration: float) -> pathlib.Path:
    """Write a plan file (npz, atomically): the trajectory's times and coefficients, the robot's name, the
    objective, the limits (as JSON text), the duration and `PLAN_FORMAT`.

    Parameters
    ----------
    path : str or os.PathLike
        The file (``plan.npz``).
    trajectory : rrr_sym.trajectory.PiecewisePolynomial
    robot : str
        The robot's name (`read_plan` refuses the file for another).
    objective : str
    limits : dict
        The limits planned for (plain values: JSON).
    duration : float
        The motion's duration (s), the trajectory's.

    Returns
    -------
    pathlib.Path
    """
    import io

    path = pathlib.Path(path)
    buffer = io.BytesIO()
    np.savez(buffer, format=np.array(PLAN_FORMAT), robot=np.array(str(robot)), objective=np.array(str(objective)),
             times=np.asarray(trajectory.times, dtype=float),
             coefficients=np.asarray(trajectory.coefficients, dtype=float),
             duration=np.array(float(duration)), limits=np.array(_files.to_json(limits)))
    _files.write_bytes_atomically(path, buffer.getvalue())
    return path


def read_plan(path, model=None) -> Plan:
    """Read a plan file `save_plan` wrote.

    Parameters
    ----------
    path : str or os.PathLike
    model : rrr_sym.Model, optional
        If given, a plan of another robot (or another number of joints) is refused.

    Raises
    ------
    ValueError
        A missing, unreadable or corrupt file, one of another format version,
        or of another robot than ``model``: one line naming the file.
    """
    import json

    path = pathlib.Path(path)
    where = f"{path}: plan file"
    if not path.is_file():
        raise ValueError(f"{where}: no such file" if not path.exists() else f"{where}: not a file")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in _PLAN_KEYS if k not in data.files]
            if missing:
                raise ValueError(f"{where}: key {missing[0]!r} is missing (expected a plan written by "
                                 "python -m rrr_sym.plan)")
            arrays = {k: data[k] for k in _PLAN_KEYS}
    except ValueError as exc:
        if str(exc).startswith(where):
            raise
        raise ValueError(f"{where}: not a plan file (cannot read it as npz: {exc})") from None
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{where}: not a plan file (cannot read it as npz: {exc})") from None
    try:
        version = int(arrays["format"])
    except (TypeError, ValueError):
        raise ValueError(f"{where}: key 'format': expected an integer, got {arrays['format']!r}") from None
    if version != PLAN_FORMAT:
        raise ValueError(f"{where}: format {version}, expected {PLAN_FORMAT} (written by another version of "
                         "rrr_sym)")
    robot, objective = str(arrays["robot"]), str(arrays["objective"])
    try:
        limits = json.loads(str(arrays["limits"]))
        trajectory = PiecewisePolynomial(arrays["times"], arrays["coefficients"])
        duration = float(arrays["duration"])
    except ValueError as exc:
        raise ValueError(f"{where}: corrupt: {exc}") from None
    if not math.isclose(duration, trajectory.duration, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError(f"{where}: corrupt: its duration {duration:g} s is not its trajectory's "
                         f"{trajectory.duration:g} s")
    broken = _broken_knot(trajectory)
    if broken is not None:
        raise ValueError(f"{where}: corrupt: {broken}")
    if model is not None:
        if robot != model.name:
            raise ValueError(f"{where}: planned for the robot {robot!r}, not {model.name!r}; plan the motion for "
                             f"{model.name}")
        if trajectory.n != model.n:
            raise ValueError(f"{where}: {trajectory.n} joints, but {model.name} has {model.n}")
    return Plan(trajectory=trajectory, robot=robot, objective=objective, limits=limits, duration=duration,
                version=version, path=path)


def main(argv=None) -> int:
    """``python -m rrr_sym.plan``: see ``--help``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``); returns the exit code.
    """
    from .cli.plan import main as cli

    return cli(argv)


if __name__ == "__main__":
    raise SystemExit(main())
