"""`plan_motion`: a rest-to-rest motion within the joint limits, planned with IPOPT (see `rrr_sym.plan`).

The arguments are checked, a quintic per leg gives the warm start, the
compiled NLP (`rrr_sym.plan.transcription`) is solved, again with a lower
velocity limit where a sampled loop would pass it, and the motion is
checked between the NLP's points (`rrr_sym.plan.limits`).
"""
from __future__ import annotations

import math
import threading
import time
import warnings

import numpy as np

from .._core import ipopt, validate
from ..errors import InputError
from ..model import Model
from ..model.limits import LIMIT_SLACK, first_beyond, first_outside
from ..model.units import as_joint_units, joint_types
from ..trajectory import PiecewisePolynomial, Quintic
from .limits import CHECK_RATE, LimitRatios, held_velocity, limit_ratios
from .result import CONTROL_RATE, DEFAULT_VELOCITY_MARGIN, OBJECTIVES, PlanningFailed, PlanResult
from .transcription import split_intervals, transcription

__all__ = ["plan_motion", "DEFAULT_TORQUE_MARGIN", "DEFAULT_SMOOTHING"]

#: The fraction of tau_max the NLP keeps free by default: the closed loop's feedback
#: (ZOH of a bang-bang reference at 1 kHz under CTC with Kp 400, Kd 40) adds a few percent.
DEFAULT_TORQUE_MARGIN = 0.05
#: The default weight of the effort in a minimum-time plan, relative to the duration (see `plan_motion`).
DEFAULT_SMOOTHING = 1e-4
#: How far (relative) a loop holding each sample's acceleration may pass the planned velocity limit before the
#: plan is solved again with that joint's limit lowered, and how many solves at most.
_HELD_TOL, _HELD_SOLVES = 1e-3, 6
#: Bounds of a leg's duration (s).
_LEG_TIME = (1e-3, 1e4)


# ----------------------------------------------------------------------------- checks and warm start

def _pose(value, model, name: str) -> np.ndarray:
    q = validate.vector(value, model.n, name)
    return q


def _inside(q, q_limits, name: str) -> None:
    found = first_outside(q, q_limits)
    if found is not None:
        j, lo, hi = found
        raise InputError(f"{name}: joint {j + 1} at {q[j]:.6g} is outside its limits [{lo:.6g}, {hi:.6g}] "
                         "(SI: rad or m)")


def _holdable(model, poses, names, tau_limit) -> None:
    """Gravity alone at a pose the motion must rest at or pass through, within the planned torque limit."""
    units = as_joint_units("rad", model, model.n)
    for q, name in zip(poses, names):
        G = np.atleast_1d(model.gravity(q))
        found = first_beyond(G, tau_limit)
        if found is not None:
            j = found[1]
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
    return validate.vector(value, n, name, broadcast=True, lo=0)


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
        Ctrl-C (or SIGTERM, once the solve has returned; `rrr_sym._core.ipopt.solve`): IPOPT stops at the end
        of its current iteration.

    Notes
    -----
    See `rrr_sym.plan.transcription.Transcription` for the layout of the NLP.  A leg's duration is
    between 1 ms and 10^4 s.
    """
    start = time.perf_counter()
    if not isinstance(model, Model):
        raise InputError(f"model: expected a loaded robot (rrr_sym.load(name)), got {validate.describe(model)}")
    n = model.n
    objective = validate.choice(objective, OBJECTIVES, "objective")
    intervals = validate.integer(intervals, "intervals", lo=1, hi=2000)
    max_iter = validate.integer(max_iter, "max_iter", lo=1, hi=100000)
    hessian = validate.choice(hessian, ("exact", "limited-memory"), "hessian")
    if not isinstance(verbose, (bool, np.bool_)):
        raise InputError(f"verbose: expected True or False, got {validate.describe(verbose)}")
    tau_max = model.tau_max if tau_max is None else validate.vector(tau_max, n, "tau_max", broadcast=True, lo=0,
                                                                   lo_open=True)
    qd_max = model.qd_max if qd_max is None else validate.vector(qd_max, n, "qd_max", broadcast=True, lo=0,
                                                                lo_open=True)
    if q_limits is None:
        q_limits = model.q_limits
    else:
        q_limits = validate.reals(q_limits, "q_limits", f"an array of shape ({n}, 2), lower and upper per joint")
        if q_limits.shape != (n, 2):
            raise InputError(f"q_limits: expected an array of shape ({n}, 2), lower and upper per joint, got shape "
                             f"{q_limits.shape}")
        validate.vector(q_limits.ravel(), 2 * n, "q_limits")
        bad = np.flatnonzero(q_limits[:, 0] >= q_limits[:, 1])
        if bad.size:
            j = int(bad[0])
            raise InputError(f"q_limits: joint {j + 1}: expected lower < upper, got [{q_limits[j, 0]:g}, "
                             f"{q_limits[j, 1]:g}]")
    q_limits = np.asarray(q_limits, dtype=float)
    torque_margin = validate.number(torque_margin, "torque_margin", lo=0, hi=0.5)
    velocity_margin = validate.number(velocity_margin, "velocity_margin", lo=0, hi=0.5)
    smoothing = validate.number(smoothing, "smoothing", lo=0, hi=1.0)
    time_weight = validate.number(time_weight, "time_weight", lo=0, lo_open=True, hi=1e9)
    check_rate = validate.number(check_rate, "check_rate", lo=1, hi=1e6, unit="Hz")
    Ts = 1.0 / validate.number(control_rate, "control_rate", lo=1, hi=1e6, unit="Hz")
    W = 1.0 / tau_max**2 if effort_weights is None else _positive_weights(effort_weights, n, "effort_weights")
    if objective != "time" and not np.any(W):
        raise InputError("effort_weights: expected at least one weight > 0 for the effort objective, got all zero")
    if objective == "effort":
        if duration is None:
            raise InputError("duration: the effort objective needs the motion's duration (s), got none")
        duration = validate.number(duration, "duration", lo=_LEG_TIME[0], hi=_LEG_TIME[1], unit="s")
    elif duration is not None:
        raise InputError(f"duration: only the effort objective takes a fixed duration; objective {objective!r} "
                         f"chooses it, got {validate.describe(duration)}")
    q0, qf = _pose(q0, model, "q0"), _pose(qf, model, "qf")
    via = validate.reals(via, "via", f"via poses, shape (m, {n})")
    if via.size == 0:
        via = np.empty((0, n))
    elif via.ndim == 1 and via.size == n:
        via = via[None, :]
    if via.ndim != 2 or via.shape[1] != n:
        raise InputError(f"via: expected via poses of shape (m, {n}), got shape {via.shape}")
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
            raise InputError(f"{names[s + 1]}: the motion does not move ({what}); give poses that differ")
    if intervals < 2 * legs:
        raise InputError(f"intervals: expected at least two per leg ({2 * legs} for {legs} leg"
                         f"{'s' if legs > 1 else ''}: a leg from or to rest needs an interval to speed up and one "
                         f"to slow down), got {intervals}")
    tau_limit = (1.0 - torque_margin) * tau_max
    _holdable(model, poses, names, tau_limit)
    counts = split_intervals(intervals, legs)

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
    prob = transcription(model, counts)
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
    stop = ipopt.StopWhenInterrupted(interrupt, prob.nx, prob.ng, prob.np)
    solver, compile_time = prob.solver(prob.options(max_iter, verbose, stop, hessian), hessian)
    qd_limit, iterations, solves, duals = (1.0 - velocity_margin) * qd_max, 0, 0, {}
    while True:
        lbx, ubx, lbg, ubg = bounds(qd_limit)
        sol, stats = ipopt.solve(solver, interrupt, "planning", iterations, x0=np.clip(x0, lbx, ubx), p=p, lbx=lbx,
                                 ubx=ubx, lbg=lbg, ubg=ubg, **duals)
        solves += 1
        status = stats.get("return_status", "unknown")
        iterations += int(stats.get("iter_count", 0))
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
            solver, _ = prob.solver(prob.options(max_iter, verbose, stop, hessian, warm=True), hessian)
        duals = {"lam_x0": sol["lam_x"], "lam_g0": sol["lam_g"]}
        if verbose:
            print(f"rrr_sym.plan: a loop sampled at {1.0 / Ts:g} Hz would pass the velocity limit by "
                  f"{100 * (over.max() - 1):.3g} % on joint {int(np.argmax(over)) + 1}: planning it slower "
                  f"(solve {solves + 1})", flush=True)
    tau_a, tau_b, effort = (np.array(v) for v in prob.parts(x, np.concatenate([p[:-4], [0.0, 1.0, 0.0, Ts]])))
    effort = float(effort.item())
    ratios = limit_ratios(model, trajectory, tau_max, qd_max, q_limits, check_rate, control_rate=1.0 / Ts)
    _warn_over(ratios, q_limits)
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


#: A limit ratio above 1 by more than this is warned about (the NLP's own points hold to IPOPT's tolerance).
_OVER_TOL = 1e-6


def _warn_over(ratios: LimitRatios, q_limits) -> None:
    """Warn when the motion exceeds a limit between the points the NLP checks (a position within
    `rrr_sym.model.limits.LIMIT_SLACK` of its limit is on it, as the check of the poses says)."""
    q_tol = np.maximum(_OVER_TOL, LIMIT_SLACK / (np.diff(q_limits, axis=1).ravel() / 2))
    for name, values, what, tol in (("tau", ratios.tau, "with a larger torque_margin or more intervals", _OVER_TOL),
                                    ("qd", ratios.qd, "with a larger velocity_margin", _OVER_TOL),
                                    ("q", ratios.q, "within narrower q_limits or with more intervals", q_tol)):
        over = values - 1 - tol
        j = int(np.argmax(over))
        if over[j] > 0:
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
