"""Moves of the tool point: `task_space_move` (straight in joint or in task space) and `CartesianLine`.

A `CartesianLine` moves the tool point on a straight line in task space with
a normalised profile (`profiles`), the joints by inverse kinematics (`ik`) at
every controller sample.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi
import numpy as np

from .._core import validate
from ..errors import InputError
from ..model.limits import within_limits
from .base import BaseTrajectory
from .ik import ELBOWS, SHOULDERS, euclidean_norm, is_rrr_arm, numeric_ik, rrr_ik, rrr_ik_continuous
from .limits import RATE_SLACK, ceil_significant, check_scale, fixed_shape_rates, joint_limit, readonly
from .point_to_point import point_to_point
from .profiles import CASADI, NUMPY, PEAKS, PROFILES, named_profile

__all__ = ["task_space_move", "CartesianLine", "PATHS", "joint_rates"]

#: The paths `task_space_move` knows: a straight line in joint space or in task space.
PATHS = ("joint", "line")


def task_space_move(
    model,
    start_xyz,
    target_xyz,
    duration=None,
    profile: str = "quintic",
    shoulder: str = "front",
    elbow: str = "up",
    *,
    path: str = "joint",
    control_rate=None,
    t0: float = 0.0,
    q_guess=None,
    **limits,
):
    """A move of the tool point from ``start_xyz`` to ``target_xyz``: straight in joint space or in task space.

    ``path="joint"``: both points are solved by inverse kinematics
    (`rrr_sym.trajectory.ik`) and the joints move straight from one solution to the
    other with a point-to-point profile; the tool point starts and ends
    where asked, but its path in between is not a straight line.

    * An RRR articulated arm (see `rrr_sym.trajectory.ik.rrr_ik`) uses the closed form,
      the same ``shoulder``/``elbow`` branch at both ends.  Each joint moves
      directly between the two angles in (-pi, pi], never the short way
      across +-pi (which would cross the seed arm's joint limits).
    * Any other robot uses `rrr_sym.trajectory.ik.numeric_ik`: the start from
      ``q_guess`` (its default start when None), the target from the start
      solution, so that both lie on the same branch when the points are
      close; ``shoulder`` and ``elbow`` are then checked but not used.

    ``path="line"``: the tool point moves on the straight segment with the
    profile as its time scaling (the Robotics Toolbox's ``ctraj``), the joints
    by inverse kinematics at every controller sample: a `CartesianLine`.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot.
    start_xyz, target_xyz : array_like, shape (3,)
        Tool-point positions in the base frame (m).
    duration : float, optional
        Time for the move (s).  Omit it, with limits, for the shortest move
        (see `point_to_point`; for a line, the shortest duration at which
        the sampled joint rates stay within the limits).
    profile : {"quintic", "cubic", "trapezoidal"}
        The point-to-point profile, or the time scaling along the line.
    shoulder : {"front", "back"}
        The closed form's shoulder branch.
    elbow : {"up", "down"}
        The closed form's elbow branch.
    path : {"joint", "line"}
        Straight in joint space (the default) or in task space.
    control_rate : float, optional
        Controller samples per second (Hz), for ``path="line"``: the line is
        solved and checked at these samples (required for numeric IK;
        1000 Hz for the closed form without it).  Unused by ``path="joint"``
        (a value is still checked).
    t0 : float
        Start time (s).
    q_guess : array_like, shape (n,), optional
        Start of the numeric solution for ``start_xyz``.
    **limits
        ``qd_max``, ``qdd_max`` as in `point_to_point` (for a line, checked
        at every sample).

    Returns
    -------
    Quintic, Cubic, Trapezoidal or CartesianLine

    Raises
    ------
    ValueError
        Bad arguments; a point that inverse kinematics cannot reach (the
        message names ``start_xyz`` or ``target_xyz``, the point and the
        reason; for a line, any point of it, with its time); the errors of
        `point_to_point` and `CartesianLine`.
    """
    who = "task_space_move"
    path = validate.choice(path, PATHS, f"{who}: path")
    profile = validate.choice(profile, PROFILES, f"{who}: profile")
    shoulder = validate.choice(shoulder, SHOULDERS, f"{who}: shoulder")
    elbow = validate.choice(elbow, ELBOWS, f"{who}: elbow")
    start = validate.vector(start_xyz, 3, f"{who}: start_xyz", unit="m")
    target = validate.vector(target_xyz, 3, f"{who}: target_xyz", unit="m")
    if control_rate is not None:
        control_rate = validate.number(control_rate, f"{who}: control_rate", lo=0.0, lo_open=True, unit="Hz")
    if q_guess is not None:
        q_guess = validate.vector(q_guess, model.n, f"{who}: q_guess")
    if path == "line":
        return _line_move(who, model, start, target, duration, profile, shoulder, elbow, control_rate, t0,
                          q_guess, limits)
    if is_rrr_arm(model):
        q_a = rrr_ik(model, start, shoulder, elbow).q_or_raise(f"{who}: start_xyz")
        q_b = rrr_ik(model, target, shoulder, elbow).q_or_raise(f"{who}: target_xyz")
    else:
        q_a = numeric_ik(model, start, q0=q_guess).q_or_raise(f"{who}: start_xyz")
        q_b = numeric_ik(model, target, q0=q_a).q_or_raise(f"{who}: target_xyz")
    return point_to_point(profile, q_a, q_b, duration, t0=t0, **limits)


def _line_move(who, model, start, target, duration, profile, shoulder, elbow, control_rate, t0, q_guess, limits):
    """`task_space_move` with ``path="line"``: a `CartesianLine`, its duration from the limits when omitted."""
    unknown = sorted(set(limits) - {"qd_max", "qdd_max"})
    if unknown:
        raise InputError(f"{who}: unknown keyword {unknown[0]!r}; the limits are qd_max and qdd_max")
    vmax = joint_limit(limits.get("qd_max"), model.n, f"{who}: qd_max")
    amax = joint_limit(limits.get("qdd_max"), model.n, f"{who}: qdd_max")

    def line(T, checked=True):
        return CartesianLine(model, start, target, T, profile, shoulder, elbow, control_rate, t0, q_guess,
                             vmax if checked else None, amax if checked else None)

    if duration is not None:
        return line(duration)
    if vmax is None and amax is None:
        raise InputError(f"{who}: give a duration, or qd_max and/or qdd_max for the shortest line within them")
    if not np.any(np.asarray(target) != np.asarray(start)):
        return line(0.0)
    # Along a fixed path q(t) = Q(s(t / T)): the rates scale exactly as 1/T and 1/T^2, so one probe
    # of 1 s gives the duration; the samples of the final line fall elsewhere on the path, hence the retries.
    probe, T = line(1.0, checked=False), 0.0
    for _ in range(4):
        ratio_v = np.max(np.abs(probe.qd) / vmax) if vmax is not None else 0.0
        ratio_a = np.max(np.abs(probe.qdd) / amax) if amax is not None else 0.0
        T = ceil_significant(max(T, probe.duration * max(ratio_v, math.sqrt(ratio_a))))
        try:
            return line(T)
        except ValueError as exc:
            if "exceeds qd" not in str(exc):
                raise
            probe = line(T, checked=False)
    return line(T)


# -- task-space straight lines -------------------------------------------------
# A sample whose position Jacobian has sigma_min / sigma_max below this is
# treated as singular: the joint rates needed there grow as its inverse.
_SINGULAR_RATIO = 1e-3
# The tool point must be this close to the line at every sample (m).
_ON_LINE_TOL = 1e-9
# Newton corrections of the integrated numeric branch aim this close (m).
_CORRECT_TOL = 1e-12
# Between two samples the joints may not move more than this beyond what
# their velocities account for (rad or m): more is a jump to another branch.
_JUMP_TOL = 1e-4
# The closed form is checked at this many samples per second when no control rate is given.
_CHECK_RATE = 1000.0


def _pinv_apply(J, b, n: int):
    """``J^+ b`` for the 3 x n position Jacobian of full rank min(n, 3), and ``w = (J J^T)^-1 b`` (n >= 3)."""
    if n >= 3:
        w = casadi.solve(casadi.mtimes(J, J.T), b)
        return casadi.mtimes(J.T, w), w
    return casadi.solve(casadi.mtimes(J.T, J), casadi.mtimes(J.T, b)), None


def joint_rates(J, Jd, xd, xdd, n: int):
    """The joint rates that move the tool point at ``xd``, and their exact time derivative (`CartesianLine`, Notes).

    Parameters
    ----------
    J : casadi.SX or casadi.MX, shape (3, n)
        The position Jacobian, of full rank min(n, 3).
    Jd : callable
        ``Jd(qd)``: the time derivative of ``J`` along the joint velocity ``qd`` (it depends on qd).
    xd, xdd : casadi.SX, casadi.MX or casadi.DM, shape (3, 1)
        The tool point's velocity and acceleration.
    n : int
        Number of joints.

    Returns
    -------
    qd, qdd : casadi column vectors, shape (n, 1)
        ``qd = J^+ xd`` (the minimum-norm rates for n > 3) and its time derivative.
    """
    qd, w = _pinv_apply(J, xd, n)
    # Jd depends on qd: the caller passes a function of it
    Jd = Jd(qd)
    qdd = _pinv_apply(J, xdd - casadi.mtimes(Jd, qd), n)[0]
    if n > 3:
        # d(J^+)/dt xd has a null-space part as well: (I - J^+ J) Jd^T w
        z = casadi.mtimes(Jd.T, w)
        qdd = qdd + z - _pinv_apply(J, casadi.mtimes(J, z), n)[0]
    return qd, qdd


@dataclass(frozen=True, eq=False)
class CartesianLine(BaseTrajectory):
    """A straight line of the tool point in task space, with inverse kinematics along it (``ctraj``).

    The tool point moves from ``start_xyz`` to ``target_xyz`` on the straight
    segment, ``x(t) = start + s(t) (target - start)``, with the normalised
    profile ``s`` of `Quintic` (or `Cubic`, `Trapezoidal`) over ``duration``,
    as the Robotics Toolbox's ``ctraj`` does with ``tpoly``.  The joints follow
    by inverse kinematics:

    * an RRR articulated arm (`rrr_sym.trajectory.ik.is_rrr_arm`) uses the closed form of
      `rrr_sym.trajectory.ik.rrr_ik` on one ``shoulder``/``elbow`` branch, as a CasADi
      expression of t, exact at any time;
    * any other robot integrates ``qd = J^+ xd`` from the numeric solution
      of ``start_xyz`` (`rrr_sym.trajectory.ik.numeric_ik` from ``q_guess``) with one
      RK4 step per controller sample, each sample corrected onto the line by
      damped least squares started from the step, so the branch is
      continuous; for a redundant robot (n > 3) the joints take the
      minimum-norm rates.  The samples at ``t0 + k / control_rate`` are kept
      in a table; ``evaluate`` and ``casadi`` at another time take one RK4
      step from the sample before it.

    Every sample (at ``control_rate``, or 1000 per second for the closed form
    without one) is checked when the line is built: the tool point on the
    line within 1e-9 m (else the point is out of reach), a position Jacobian
    of full rank (``sigma_min / sigma_max >= 1e-3``), no jump between samples
    (a change of branch), the joint limits of the model, and ``qd_max``,
    ``qdd_max`` when given.

    Build it with `task_space_move` (``path="line"``) or directly.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot; its kinematic parameters are read once, here.
    start_xyz, target_xyz : array_like, shape (3,)
        The ends of the segment, tool-point positions in the base frame (m).
    duration : float
        Time for the move (s), > 0 (>= 0 when the two points are the same).
    profile : {"quintic", "cubic", "trapezoidal"}
        The time scaling along the line.
    shoulder : {"front", "back"}
        The closed form's shoulder branch (checked, unused by numeric IK).
    elbow : {"up", "down"}
        The closed form's elbow branch (checked, unused by numeric IK).
    control_rate : float, optional
        Samples per second (Hz) of the controller that will follow the line;
        required by numeric IK.
    t0 : float
        Start time (s).
    q_guess : array_like, shape (n,), optional
        Start of the numeric solution for ``start_xyz``.
    qd_max, qdd_max : float or array_like, shape (n,), optional
        Joint velocity and acceleration limits checked at every sample.

    Attributes
    ----------
    q0, qf : ndarray, shape (n,)
        The joints at the start and at the end (rad or m).
    n : int
        Number of joints.
    method : str
        ``"closed form"`` or ``"numeric"``.
    times : ndarray, shape (K + 1,)
        The checked samples, ``t0 + k / rate`` for k = 0..K, the last at or after the end.
    q, qd, qdd : ndarray, shape (K + 1, n)
        The joints at ``times``.

    Raises
    ------
    ValueError
        Bad arguments; a point of the line that cannot be reached (the
        message names the time and the point), a singular pose on the way, a
        jump of branch, a joint limit or a rate limit exceeded (each names the
        time, the point and the joint).

    Notes
    -----
    With J the 3 x n position rows of ``model.jacobian(q)`` and Jd its time
    derivative along the motion (exact, by CasADi's forward AD of the
    generated Jacobian), for n >= 3 and J of rank 3, ``w = (J J^T)^-1 xd``:

    * ``qd = J^T w`` (the minimum-norm rates, ``J^-1 xd`` for n = 3);
    * ``qdd = J^+ (xdd - Jd qd) + (I - J^+ J) Jd^T w``, the time derivative
      of ``qd``; the second term vanishes for n = 3.

    For n < 3, ``qd = (J^T J)^-1 J^T xd``, exact when the line lies in the
    reachable set (the line is refused otherwise), and ``qdd = J^+ (xdd - Jd qd)``.
    """

    model: object = field(repr=False)
    start_xyz: np.ndarray
    target_xyz: np.ndarray
    duration: float
    profile: str = "quintic"
    shoulder: str = "front"
    elbow: str = "up"
    control_rate: float | None = None
    t0: float = 0.0
    q_guess: np.ndarray | None = field(default=None, repr=False)
    qd_max: np.ndarray | None = None
    qdd_max: np.ndarray | None = None
    q0: np.ndarray = field(init=False)
    qf: np.ndarray = field(init=False)
    method: str = field(init=False)
    times: np.ndarray = field(init=False, repr=False)
    q: np.ndarray = field(init=False, repr=False)
    qd: np.ndarray = field(init=False, repr=False)
    qdd: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        who = "CartesianLine"
        model = self.model
        n = model.n
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("profile", validate.choice(self.profile, PROFILES, f"{who}: profile"))
        set_("shoulder", validate.choice(self.shoulder, SHOULDERS, f"{who}: shoulder"))
        set_("elbow", validate.choice(self.elbow, ELBOWS, f"{who}: elbow"))
        start = readonly(np.array(validate.vector(self.start_xyz, 3, f"{who}: start_xyz", unit="m")))
        target = readonly(np.array(validate.vector(self.target_xyz, 3, f"{who}: target_xyz", unit="m")))
        set_("start_xyz", start)
        set_("target_xyz", target)
        with np.errstate(over="ignore"):
            D = target - start
        if not np.all(np.isfinite(D)):
            raise InputError(f"{who}: target_xyz - start_xyz overflows; expected points of a physical size (m)")
        moves = bool(np.any(D != 0.0))
        T = validate.number(self.duration, f"{who}: duration", lo=None if moves else 0.0, unit="s")
        if moves and T <= 0.0:
            raise InputError(f"{who}: duration: expected a value > 0 s when start_xyz != target_xyz, got {T:g}")
        set_("duration", T)
        if moves:
            check_scale(who, D, T, *fixed_shape_rates(T, PEAKS[self.profile]))
        set_("t0", validate.number(self.t0, f"{who}: t0", unit="s"))
        rrr = is_rrr_arm(model)
        set_("method", "closed form" if rrr else "numeric")
        if self.control_rate is None:
            if not rrr:
                raise InputError(
                    f"{who}: control_rate: required for robot {model.name!r}, whose inverse kinematics is numeric "
                    "(the line is solved at the controller's samples); expected a rate in Hz, got None")
            rate = _CHECK_RATE
        else:
            rate = validate.number(self.control_rate, f"{who}: control_rate", lo=0.0, lo_open=True, unit="Hz")
            set_("control_rate", rate)
        if T * rate > 1e7:
            blame = "control_rate" if self.control_rate is not None else f"duration (checked at {rate:g} Hz)"
            raise InputError(f"{who}: {blame}: {rate:g} Hz over {T:g} s is {T * rate:.3g} samples; expected "
                             "at most 1e7 (a shorter move or a lower rate)")
        if self.q_guess is not None:
            set_("q_guess", readonly(np.array(validate.vector(self.q_guess, n, f"{who}: q_guess"))))
        set_("qd_max", joint_limit(self.qd_max, n, f"{who}: qd_max"))
        set_("qdd_max", joint_limit(self.qdd_max, n, f"{who}: qdd_max"))

        K = max(1, math.ceil(T * rate - 1e-9)) if moves else 1
        times = readonly(self.t0 + np.arange(K + 1) / rate)
        set_("times", times)
        set_("_rate", rate)
        set_("_params", casadi.DM(model.params))
        t = casadi.SX.sym("t")
        x = self._line(CASADI, t - self.t0)[0]
        self._build_kinematics()
        if rrr:
            q_start = rrr_ik(model, start, self.shoulder, self.elbow).q_or_raise(f"{who}: start_xyz")
            q_t = rrr_ik_continuous(model, x, q_start, self.shoulder, self.elbow)
            qd_t, qdd_t = self._rates_at(q_t, t)
            reference = casadi.Function("line_reference", [t], [q_t, qd_t, qdd_t], ["t"], ["q", "qd", "qdd"])
            Q, Qd, Qdd = (np.array(v).T for v in reference.map(K + 1)(times[None, :]))
        else:
            Q = self._integrate(who, times, start)
            Qd, Qdd = (np.array(v).T for v in self._rates_at.map(K + 1)(Q.T, times[None, :]))
            reference = self._table_reference(Q, t)
        set_("_reference", reference)
        for name, value in (("q", Q), ("qd", Qd), ("qdd", Qdd)):
            set_(name, readonly(np.ascontiguousarray(value)))
        set_("q0", readonly(Q[0].copy()))
        set_("qf", readonly(Q[-1].copy()))
        self._check(who)

    # -- construction -------------------------------------------------------
    def _line(self, ops, u):
        """x, xd, xdd at ``u = t - t0``, the profile written once (`named_profile`)."""
        D = self.target_xyz - self.start_xyz
        if not np.any(D != 0.0):
            zero = casadi.DM.zeros(3) if ops is CASADI else np.zeros(3)
            point = casadi.DM(self.start_xyz) if ops is CASADI else self.start_xyz
            return point * 1.0 + 0.0 * u, zero * u, zero * u
        s, sd, sdd = named_profile(ops, u, self.profile, self.duration)
        if ops is CASADI:
            start, target, D = (casadi.DM(v) for v in (self.start_xyz, self.target_xyz, D))
            return casadi.if_else(s >= 1.0, target, start + s * D), sd * D, sdd * D
        return np.where(s >= 1.0, self.target_xyz, self.start_xyz + s * D), sd * D, sdd * D

    def _position_jacobian(self, q):
        return self.model.casadi("jacobian")(q, self._params)[:3, :]

    def _rates(self, q, xd, xdd):
        """qd, qdd (CasADi) at the joints ``q`` for the tool velocity and acceleration xd, xdd."""
        n = self.n
        J = self._position_jacobian(q)
        vecJ = casadi.reshape(J, 3 * n, 1)
        Jd = lambda qd: casadi.reshape(casadi.jtimes(vecJ, q, qd), 3, n)  # noqa: E731
        return joint_rates(J, Jd, xd, xdd, n)

    def _build_kinematics(self):
        """CasADi functions of (q, t): the rates, the tool point and one RK4 step of qd = J^+ xd."""
        n = self.n
        q, t, h = casadi.SX.sym("q", n), casadi.SX.sym("t"), casadi.SX.sym("h")
        x, xd, xdd = self._line(CASADI, t - self.t0)
        qd, qdd = self._rates(q, xd, xdd)
        object.__setattr__(self, "_rates_at", casadi.Function("line_rates", [q, t], [qd, qdd], ["q", "t"],
                                                              ["qd", "qdd"]))

        def f(q_, t_):
            J = self._position_jacobian(q_)
            return _pinv_apply(J, self._line(CASADI, t_ - self.t0)[1], n)[0]

        k1 = f(q, t)
        k2 = f(q + 0.5 * h * k1, t + 0.5 * h)
        k3 = f(q + 0.5 * h * k2, t + 0.5 * h)
        k4 = f(q + h * k3, t + h)
        q_next = q + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        object.__setattr__(self, "_step", casadi.Function("line_step", [q, t, h], [q_next], ["q", "t", "h"],
                                                          ["q_next"]))

    def _integrate(self, who, times, start):
        """The numeric branch at ``times``: RK4 steps of qd = J^+ xd, each corrected onto the line."""
        model = self.model
        q = numeric_ik(model, start, q0=self.q_guess).q_or_raise(f"{who}: start_xyz")
        self._check_sample(who, 0, times[0], start, q)
        out = np.empty((times.size, self.n))
        out[0] = q
        X = self._line(NUMPY, (times - self.t0)[:, None])[0]
        for k in range(1, times.size):
            with np.errstate(all="ignore"):
                q_next = np.array(self._step(q, times[k - 1], times[k] - times[k - 1])).ravel()
            x_k = X[k]
            if not np.all(np.isfinite(q_next)):
                q_next = q  # a singular step: the check below names it
            if euclidean_norm(model.tool_pose(q_next)[:3, 3] - x_k) > _CORRECT_TOL:
                sol = numeric_ik(model, x_k, q0=q_next, tol=_CORRECT_TOL)
                q_next = sol.q
            self._check_sample(who, k, times[k], x_k, q_next)
            out[k] = q = q_next
        return out

    def _table_reference(self, Q, t):
        """``t -> (q, qd, qdd)``: the sample at or before t from the table, then one RK4 step to t."""
        rate, K = self._rate, Q.shape[0] - 1
        table = casadi.interpolant("line_table", "linear", [np.arange(K + 1, dtype=float)], Q.ravel())
        u = (t - self.t0) * rate
        # at a sample time u is an integer up to rounding: use the sample itself
        nearest = casadi.floor(u + 0.5)
        u = casadi.if_else(casadi.fabs(u - nearest) < 1e-6, nearest, u)
        k = casadi.fmin(casadi.fmax(casadi.floor(u), 0.0), float(K))
        t_k = self.t0 + k / rate
        h = casadi.fmax(casadi.if_else(k >= K, 0.0, t - t_k), 0.0)
        h = casadi.if_else(u <= 0.0, 0.0, h)
        q = self._step(table(k), t_k, h)
        qd, qdd = self._rates_at(q, t)
        return casadi.Function("line_reference", [t], [q, qd, qdd], ["t"], ["q", "qd", "qdd"])

    # -- checks -------------------------------------------------------------
    def _where(self, t, x) -> str:
        return f"at t = {t:.6g} s (tool point ({x[0]:.6g}, {x[1]:.6g}, {x[2]:.6g}) m)"

    def _check_sample(self, who, k, t, x, q):
        """Refuse a sample whose tool point misses the line or whose Jacobian is singular."""
        model = self.model
        miss = euclidean_norm(model.tool_pose(q)[:3, 3] - x) if np.all(np.isfinite(q)) else math.inf
        if miss > _ON_LINE_TOL:
            if self.method == "closed form":
                why = rrr_ik(model, x, self.shoulder, self.elbow).reason or f"the closed form misses it by {miss:.3g} m"
            else:
                why = (f"numeric inverse kinematics misses it by {miss:.3g} m (out of reach, or a branch the "
                       "integration cannot follow)")
            raise InputError(f"{who}: the line from start_xyz to target_xyz leaves the workspace: "
                             f"{self._where(t, x)}: no inverse-kinematics solution: {why}")
        sv = np.linalg.svd(model.jacobian(q)[:3], compute_uv=False)
        r = min(self.n, 3)
        ratio = sv[r - 1] / sv[0] if sv[0] > 0 else 0.0
        if ratio < _SINGULAR_RATIO:
            raise InputError(
                f"{who}: the line from start_xyz to target_xyz passes through a singular pose {self._where(t, x)}: "
                f"at the joints {_vector_text(q)} where the position Jacobian has sigma_min / sigma_max = {ratio:.3g} "
                f"(below {_SINGULAR_RATIO:g}): the joint rates would grow without bound; move the line away from "
                "the arm's singular poses (stretched out, folded, or the tool point over the base axis)")

    def _check(self, who):
        """Check every sample: on the line and regular (closed form; numeric did it while integrating),
        no jump between samples, joint limits, rate limits."""
        model, times, Q, Qd, Qdd = self.model, self.times, self.q, self.qd, self.qdd
        X = self._line(NUMPY, (times - self.t0)[:, None])[0]
        if self.method == "closed form":
            for k in range(times.size):
                self._check_sample(who, k, times[k], X[k], Q[k])
        h = np.diff(times)[:, None]
        jump = np.abs(np.diff(Q, axis=0) - 0.5 * h * (Qd[1:] + Qd[:-1]))
        if jump.size and np.max(jump) > _JUMP_TOL:
            k, j = np.unravel_index(int(np.argmax(jump > _JUMP_TOL)), jump.shape)
            raise InputError(
                f"{who}: the inverse kinematics changes branch on the way: between t = {times[k]:.6g} and "
                f"{times[k + 1]:.6g} s q[{j}] jumps from {Q[k, j]:.6g} to {Q[k + 1, j]:.6g}, more than its "
                f"velocity accounts for: the line passes near a singular pose {self._where(times[k + 1], X[k + 1])}")
        lo, hi = model.q_limits[:, 0], model.q_limits[:, 1]
        outside = ~within_limits(Q, model.q_limits)
        if np.any(outside):
            k, j = np.unravel_index(int(np.argmax(outside)), outside.shape)
            raise InputError(
                f"{who}: the line from start_xyz to target_xyz leaves the joint limits {self._where(times[k], X[k])}: "
                f"it needs q[{j}] = {Q[k, j]:.6g}, outside [{lo[j]:.6g}, {hi[j]:.6g}]")
        for name, quantity, values, limit, power in (("qd_max", "velocity", Qd, self.qd_max, 1),
                                                     ("qdd_max", "acceleration", Qdd, self.qdd_max, 2)):
            if limit is None:
                continue
            ratio = np.abs(values) / limit
            k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            if ratio[k, j] > 1 + RATE_SLACK:
                longer = ceil_significant(self.duration * ratio[k, j] ** (1.0 / power))
                raise InputError(
                    f"{who}: q[{j}] exceeds {name}[{j}] = {limit[j]:.6g}: its {quantity} is {values[k, j]:.6g} "
                    f"{self._where(times[k], X[k])}, with duration {self.duration:.6g} s; about {longer:.6g} s "
                    "keeps it within the limit (the rates along a line scale as 1/duration and 1/duration^2)")

    # -- the trajectory protocol -----------------------------------------------
    @property
    def n(self) -> int:
        """Number of joints."""
        return self.model.n

    def _evaluate(self, ts):
        # the holds exactly, and finite times for the function (inf - inf is NaN)
        end = self.times[-1] if self.method == "numeric" else self.t0 + self.duration
        clipped = np.clip(ts, self.t0, end)
        if ts.size:
            q, qd, qdd = (np.array(v).T for v in self._reference.map(ts.size)(clipped[None, :]))
        else:
            q, qd, qdd = (np.zeros((0, self.n)) for _ in range(3))
        before, after = ts <= self.t0, ts >= end
        q[before], q[after] = self.q0, self.qf
        qd[before | after] = 0.0
        qdd[before | after] = 0.0
        return q, qd, qdd

    def _casadi(self, t):
        q, qd, qdd = self._reference(t)
        return q, qd, qdd


def _vector_text(v) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"
