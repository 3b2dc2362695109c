"""Joint-space controllers: computed torque (with integral action), PD with gravity compensation, PID,
adaptive computed torque and sliding mode.

The built-in control laws are written once, on CasADi expressions, so the
compiled closed loop (`rrr_sym.simulate`) and the plain Python loop evaluate
the same arithmetic.  With ``e = q_d - q`` and ``ed = qd_d - qd``:

* ``ctc``: ``tau = M^(q) (qdd_d + Kd ed + Kp e + Ki z) + h^(q, qd)``, with
  ``h^ = C^ qd + G^ + F^``, the hatted terms from the controller's own
  parameter set (its model of the arm); ``Ki = 0`` (the default) is plain
  computed torque, and ``Ki > 0`` removes the steady offset a model error
  leaves (a payload the model does not know about);
* ``pdg``: ``tau = Kp e + Kd ed + G^(q)``; it has no integral term, and a
  nonzero ``Ki`` with it is refused (`check_integral`);
* ``pid``: ``tau = Kp e + Kd ed + Ki z``;
* ``adaptive``: adaptive computed torque (Slotine and Li 1987),
  ``tau = Y_sl(q, qd, qr_d, qr_dd) pi^ - Kd s``, with the adaptation law
  ``pi^' = -Gamma Y_sl^T s`` on the adapted entries of ``pi^`` (see `Adaptation`);
* ``smc``: sliding-mode control with a boundary layer,
  ``tau = Y_sl(q, qd, qr_d, qr_dd) pi^ - Kd s - K sat(s / phi)``, ``pi^`` the
  controller model's parameters, held (see `SlidingMode`).

For the last two, ``Lambda = Kp / Kd`` per joint (0 where ``Kd = 0``),
``qr_d = qd_d + Lambda e``, ``qr_dd = qdd_d + Lambda ed`` and
``s = qd - qr_d = -(ed + Lambda e)`` (the sliding variable of Slotine and Li,
whose error is ``q - q_d = -e``), so ``-Kd s = Kd ed + Kp e``: the feedback
is PD with ``Kd`` and ``Kp = Kd Lambda``, and the gain machinery (`Gains`,
the tuner, the task files' kp/kd) serves them unchanged.  ``Y_sl`` is the
controller model's Slotine-Li regressor (`rrr_sym.Model.regressor_sl`:
``Y_sl pi = M qr_dd + C(q, qd) qr_d + G + F(qd)``) and ``pi^`` its
dynamic parameters (`rrr_sym.Model.dynamic_parameter_names`).  The adapted
entries move once per controller sample, with the measured state, by the
rectangle rule, projected onto box bounds (`adapt_parameters`); the estimate
keeps adapting while the torque is saturated.  Neither law has an integral
term (``Ki`` must be 0), and ``Kd`` must be > 0 where ``Kp`` is
(`check_sliding_gains`).

``z`` is the integral of ``e`` (the rectangle rule at the controller rate:
``z_{k+1} = z_k + Ts e_k``, ``z_0 = 0``), for ``pid`` and ``ctc`` alike, and
it stops integrating a joint while that joint's torque is saturated in the
direction of its error (conditional integration, the anti-windup):
``z_{k+1} = z_k + Ts e_k`` unless ``tau_k != demand_k`` and
``sign(e_k) = sign(demand_k)`` (`integrate_error`).

Gains are per joint.  A controller of a user's own is any callable
``controller(t, q, qd, q_d, qd_d, qdd_d) -> tau`` (see `simulate`, which then
runs the Python loop).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi
import numpy as np

from . import _inputs

__all__ = ["CONTROLLERS", "INTEGRAL_CONTROLLERS", "REGRESSOR_CONTROLLERS", "ADAPT_SUBSETS", "Adaptation",
           "SlidingMode", "sliding_variables", "regressor_law", "subset_columns", "check_sliding_gains",
           "adapt_parameters", "saturation", "GAIN_MAX", "DEFAULT_GAINS", "Gains", "GainSchedule", "scheduled_gains", "control_law", "controller_terms",
           "check_integral", "integrate_error", "scaled_inertia", "critically_damped"]

CONTROL_TERMS = ("mass_matrix", "nonlinear_effects", "gravity")

CONTROLLERS = ("ctc", "pdg", "pid", "adaptive", "smc")

#: The built-in controllers written on the Slotine-Li regressor (``Lambda = Kp / Kd``, the sliding variable s).
REGRESSOR_CONTROLLERS = ("adaptive", "smc")

#: The built-in controllers with an integral term (``Ki z``).
INTEGRAL_CONTROLLERS = ("ctc", "pid")

#: Largest gain (and gain bound) a task or a tuning may use: far beyond any gain a sampled loop can use, and
#: finite in every product the tuner's cost forms (a gain of 1e308 overflows it).
GAIN_MAX = 1.0e9

#: The default gains (Kp, Kd) by controller, for the command lines and the tuner's start: 400/40 is stable at
#: 1 kHz for computed torque (a double integrator), but not for PD + gravity or PID on the seed arm
#: (Kd Ts (M^-1)_33 reaches 8.8 > 2); 100/8 is.  ``adaptive`` and ``smc``: Kd = 4 N m s/rad acts on s
#: directly (Kd Ts (M^-1)_33 = 0.88 at 1 kHz), and Lambda = Kp / Kd = 20 rad/s, the rate of the error on s = 0
#: (computed torque's 400/40 has the same natural frequency).
DEFAULT_GAINS = {"ctc": (400.0, 40.0), "pdg": (100.0, 8.0), "pid": (100.0, 8.0), "adaptive": (80.0, 4.0),
                 "smc": (80.0, 4.0)}


@dataclass(frozen=True)
class Gains:
    """Per-joint gains of a controller.

    Parameters
    ----------
    Kp : float or array_like, shape (n,)
        Proportional gains; their count sets the number of joints n (a
        single number is one joint: use `for_joints` to give one value for all).
    Kd : float or array_like, shape (n,)
        Derivative gains, one per joint or one for all.
    Ki : float or array_like, shape (n,), optional
        Integral gains (used by ``pid`` and ``ctc``; ``pdg`` refuses a
        nonzero one), one per joint or one for all; default 0.

    Attributes
    ----------
    Kp, Kd, Ki : ndarray, shape (n,)
        Finite, >= 0, float64, read-only.

    Raises
    ------
    ValueError
        A gain that is not a finite real number >= 0, or counts that do not
        match; the message names the gain and the joint.
    """

    Kp: np.ndarray
    Kd: np.ndarray
    Ki: np.ndarray = field(default=None)

    def __post_init__(self):
        kp = _inputs.reals(self.Kp, "Gains: Kp", "one gain per joint, shape (n,)")
        if kp.ndim > 1 or kp.size == 0:
            raise ValueError(f"Gains: Kp: expected one gain per joint, shape (n,) with n >= 1, got shape {kp.shape}")
        n = kp.size
        for name in ("Kp", "Kd", "Ki"):
            value = getattr(self, name)
            value = 0.0 if value is None else value
            # a copy, so that freezing it never freezes the caller's array
            value = np.array(_inputs.vector(value, n, f"Gains: {name}", broadcast=True, lo=0.0))
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.Kp.shape[0]

    @classmethod
    def for_joints(cls, n: int, Kp, Kd, Ki=0.0) -> "Gains":
        """Gains for ``n`` joints; a single number applies to every joint.

        Parameters
        ----------
        n : int
            Number of joints, >= 1.
        Kp, Kd, Ki : float or array_like, shape (n,)
            Proportional, derivative and integral gains.

        Returns
        -------
        Gains
        """
        n = _inputs.integer(n, "Gains.for_joints: n", lo=1)
        return cls(*(_inputs.vector(v, n, f"Gains.for_joints: {name}", broadcast=True, lo=0.0)
                     for name, v in (("Kp", Kp), ("Kd", Kd), ("Ki", Ki))))


@dataclass(frozen=True)
class GainSchedule:
    """Per-joint gains that change over a run: piecewise-constant Kp and Kd over K segments.

    Accepted wherever `Gains` is by `rrr_sym.simulate.ClosedLoop` (built with
    ``segments=K``) and `rrr_sym.simulate.simulate`; a `Gains` is the
    one-segment schedule.  The controller sample at ``t_k`` uses the last
    segment whose start is at or before it.

    Parameters
    ----------
    Kp, Kd : array_like, shape (K, n)
        Segment j's gains in row j, finite, >= 0.
    Ki : float or array_like, shape (n,), optional
        Integral gains, the same in every segment (default 0).
    starts : array_like, shape (K,)
        The time (s) each segment starts, increasing, the first 0.  `equal`
        makes the equal segments the tuner uses.

    Attributes
    ----------
    Kp, Kd : ndarray, shape (K, n)
    Ki : ndarray, shape (n,)
    starts : ndarray, shape (K,)
        Read-only float64 arrays.

    Notes
    -----
    K is the number of segments and n of joints.  The equal segments of a
    run of ``N`` controller periods (samples ``k = 0..N``): sample ``k`` is in
    segment ``floor(k K / (N + 1))``, so segment j starts at sample
    ``ceil(j (N + 1) / K)``.
    """

    Kp: np.ndarray
    Kd: np.ndarray
    Ki: np.ndarray = field(default=None)
    starts: np.ndarray = field(default=None)

    def __post_init__(self):
        kp = _inputs.reals(self.Kp, "GainSchedule: Kp", "one row of gains per segment, shape (K, n)")
        if kp.ndim != 2 or kp.size == 0:
            raise ValueError(f"GainSchedule: Kp: expected one row of gains per segment, shape (K, n), got shape "
                             f"{kp.shape}")
        K, n = kp.shape
        for name in ("Kp", "Kd"):
            value = _inputs.reals(getattr(self, name), f"GainSchedule: {name}", "shape (K, n)")
            if value.shape != (K, n):
                raise ValueError(f"GainSchedule: {name}: expected shape ({K}, {n}) (as Kp), got shape {value.shape}")
            rows = np.array([_inputs.vector(row, n, f"GainSchedule: {name}[{j}]", lo=0.0) for j, row in
                             enumerate(value)])
            rows.setflags(write=False)
            object.__setattr__(self, name, rows)
        ki = np.array(_inputs.vector(0.0 if self.Ki is None else self.Ki, n, "GainSchedule: Ki", broadcast=True,
                                     lo=0.0))
        ki.setflags(write=False)
        object.__setattr__(self, "Ki", ki)
        if self.starts is None:
            raise ValueError("GainSchedule: starts: expected the start time of each segment (s), got none "
                             "(GainSchedule.equal makes equal segments)")
        starts = np.array(_inputs.vector(self.starts, K, "GainSchedule: starts", lo=0.0))
        if starts[0] != 0.0 or (np.diff(starts) <= 0).any():
            raise ValueError(f"GainSchedule: starts: expected increasing times from 0, got {starts.tolist()}")
        starts.setflags(write=False)
        object.__setattr__(self, "starts", starts)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.Kp.shape[1]

    @property
    def segments(self) -> int:
        """Number of segments K."""
        return self.Kp.shape[0]

    @staticmethod
    def equal_starts(segments: int, periods: int, Ts: float) -> np.ndarray:
        """The start times of ``segments`` equal segments of the ``periods + 1`` samples (see the Notes).

        Parameters
        ----------
        segments : int
            K, >= 1.
        periods : int
            N, the controller periods of the run.
        Ts : float
            The controller period (s).

        Returns
        -------
        ndarray, shape (K,)
            ``ceil(j (N + 1) / K) Ts`` for ``j = 0..K-1``.
        """
        return np.array([-(-j * (periods + 1) // segments) for j in range(segments)], dtype=float) * Ts

    @classmethod
    def equal(cls, Kp, Kd, Ki=None, *, duration: float, control_rate: float) -> "GainSchedule":
        """The schedule of equal segments over a run of ``duration`` s at ``control_rate`` Hz (see the Notes).

        Parameters
        ----------
        Kp, Kd : array_like, shape (K, n)
        Ki : float or array_like, shape (n,), optional
        duration : float
            The run (s), > 0.
        control_rate : float
            Hz, > 0.

        Returns
        -------
        GainSchedule
        """
        Ts = 1.0 / _inputs.number(control_rate, "control_rate", lo=0, lo_open=True, unit="Hz")
        periods = round(_inputs.number(duration, "duration", lo=0, lo_open=True, unit="s") / Ts)
        K = np.shape(Kp)[0] if np.ndim(Kp) == 2 else 1
        return cls(Kp, Kd, Ki, cls.equal_starts(K, periods, Ts))

    def at(self, segment: int) -> Gains:
        """One segment's gains as `Gains`.

        Parameters
        ----------
        segment : int
            Counted from 0.

        Returns
        -------
        Gains
        """
        return Gains(self.Kp[segment], self.Kd[segment], self.Ki)

    def to_dict(self) -> dict:
        """``{"Kp": [[...]], "Kd": [[...]], "Ki": [...], "starts": [...]}`` as plain lists."""
        return {"Kp": self.Kp.tolist(), "Kd": self.Kd.tolist(), "Ki": self.Ki.tolist(), "starts": self.starts.tolist()}


def scheduled_gains(Kp, Kd, k, starts, n: int):
    """The gains of sample ``k`` of a schedule, as CasADi expressions: segment j's where ``starts[j] <= k < starts[j + 1]``.

    Parameters
    ----------
    Kp, Kd : casadi column vectors, n K x 1
        Segment by segment (segment 0's n gains first).
    k : casadi scalar
        The sample.
    starts : casadi column vector or sequence of numbers, K
        The first sample of each segment, increasing, the first 0.
    n : int
        Joints.

    Returns
    -------
    Kp_k, Kd_k : casadi column vectors, n x 1
        A sum over the segments weighted by 0 or 1, so exactly the segment's gains.
    """
    K = Kp.numel() // n
    out = []
    for gains in (Kp, Kd):
        total = 0
        for j in range(K):
            inside = k >= starts[j]
            if j + 1 < K:
                inside = casadi.logic_and(inside, k < starts[j + 1])
            total = total + inside * gains[j * n:(j + 1) * n]
        out.append(total)
    return tuple(out)


def critically_damped(n: int, omega: float) -> Gains:
    """CTC gains giving every joint's error the dynamics ``e'' + 2 w e' + w^2 e = 0``.

    Parameters
    ----------
    n : int
        Number of joints, >= 1.
    omega : float
        Natural frequency w (rad/s), > 0.

    Returns
    -------
    Gains
        ``Kp = w^2``, ``Kd = 2 w``, ``Ki = 0`` for every joint.
    """
    omega = _inputs.number(omega, "critically_damped: omega", lo=0.0, lo_open=True, unit="rad/s")
    return Gains.for_joints(n, omega**2, 2.0 * omega)


def control_law(controller: str, functions: dict, q, qd, ref, z, gains, pi=None, switching=None):
    """The unsaturated torque of a built-in controller, on CasADi expressions.

    Parameters
    ----------
    controller : {"ctc", "pdg", "pid", "adaptive", "smc"}
        Which control law.
    functions : dict
        The controller model's terms by name, as callables on CasADi
        expressions: ``mass_matrix(q)``, ``nonlinear_effects(q, qd)``,
        ``gravity(q)``, and for ``adaptive`` and ``smc``
        ``regressor_sl(q, qd, qr_d, qr_dd)`` (their parameters already bound,
        or folded in).
    q, qd : casadi column vectors (n x 1)
        The measured state.
    ref : tuple of three casadi column vectors
        ``(q_d, qd_d, qdd_d)``.
    z : casadi column vector
        The integral of the error (used by ``pid`` and ``ctc``; see `integrate_error`).
    gains : tuple ``(Kp, Kd, Ki)`` of column vectors
        The gains as CasADi expressions (symbols, so one compiled loop serves any gains).
    pi : casadi column vector (14 n x 1), optional
        The parameter estimate ``pi^`` of ``adaptive`` and ``smc`` (required by them).
    switching : tuple ``(K, phi)`` of column vectors, optional
        The reaching gain and the boundary layer of ``smc`` (its
        ``-K sat(s / phi)``); None leaves that term out (the feedforward).

    Returns
    -------
    tau : casadi column vector (n x 1)

    Raises
    ------
    ValueError
        An unknown controller, or ``adaptive``/``smc`` without ``pi``.
    """
    if not isinstance(controller, str) or controller not in CONTROLLERS:
        raise ValueError(f"control_law: controller: unknown controller {_inputs.describe(controller)}: "
                         f"expected one of {', '.join(CONTROLLERS)}")
    q_d, qd_d, qdd_d = ref
    Kp, Kd, Ki = gains
    e, ed = q_d - q, qd_d - qd
    if controller == "ctc":
        v = qdd_d + Kd * ed + Kp * e + Ki * z
        return casadi.mtimes(functions["mass_matrix"](q), v) + functions["nonlinear_effects"](q, qd)
    if controller == "pdg":
        return Kp * e + Kd * ed + functions["gravity"](q)
    if controller in REGRESSOR_CONTROLLERS:
        if pi is None:
            raise ValueError(f"control_law: pi: {controller} needs the parameter estimate pi (14 n x 1)")
        s, qr_d, qr_dd = sliding_variables(q, qd, ref, Kp, Kd)
        tau = casadi.mtimes(functions["regressor_sl"](q, qd, qr_d, qr_dd), pi) - Kd * s
        if switching is not None:
            K, phi = switching
            tau = tau - K * saturation(s / phi)
        return tau
    return Kp * e + Kd * ed + Ki * z  # pid


def sliding_variables(q, qd, ref, Kp, Kd):
    """The sliding variable and the reference velocity and acceleration of ``adaptive`` and ``smc``.

    With ``e = q_d - q``, ``ed = qd_d - qd`` and ``Lambda = Kp / Kd`` per
    joint (0 where ``Kd = 0``): ``qr_d = qd_d + Lambda e``,
    ``qr_dd = qdd_d + Lambda ed`` and ``s = qd - qr_d``.

    Parameters
    ----------
    q, qd : casadi column vectors (n x 1)
        The measured state.
    ref : tuple of three casadi column vectors
        ``(q_d, qd_d, qdd_d)``.
    Kp, Kd : casadi column vectors (n x 1)
        The gains.

    Returns
    -------
    s, qr_d, qr_dd : casadi column vectors (n x 1)
    """
    q_d, qd_d, qdd_d = ref
    positive = Kd > 0
    lam = casadi.if_else(positive, Kp / casadi.if_else(positive, Kd, 1), 0)
    qr_d = qd_d + lam * (q_d - q)
    qr_dd = qdd_d + lam * (qd_d - qd)
    return qd - qr_d, qr_d, qr_dd


def saturation(x):
    """``sat(x) = min(max(x, -1), 1)``, elementwise, on CasADi expressions.

    Parameters
    ----------
    x : casadi expression

    Returns
    -------
    casadi expression, the shape of ``x``
    """
    return casadi.fmin(casadi.fmax(x, -1), 1)


def adapt_parameters(pi_adapted, Y_sl, s, columns, gamma, Ts, lo, hi):
    """The next estimate of the adapted parameters: the adaptation law by the rectangle rule, projected.

    ``pi_a,k+1 = min(max(pi_a,k - Ts Gamma Y_sl[:, columns]^T s, lo), hi)``,
    the adaptation law ``pi^' = -Gamma Y_sl^T s`` of Slotine and Li over one
    controller period, then the projection onto the box ``[lo, hi]`` (the
    nearest point of the box in the metric of ``Gamma^-1``, for a diagonal
    ``Gamma``: the projection keeps ``V`` non-increasing).

    Parameters
    ----------
    pi_adapted : casadi column vector (m x 1)
        The adapted entries of ``pi^`` at this sample.
    Y_sl : casadi matrix (n x 14 n)
        The Slotine-Li regressor at this sample.
    s : casadi column vector (n x 1)
        The sliding variable at this sample (`sliding_variables`).
    columns : sequence of int
        The m adapted entries of ``pi`` (indices into it).
    gamma : casadi column vector (m x 1)
        The diagonal of ``Gamma``.
    Ts : float
        The controller period (s).
    lo, hi : array_like, shape (m,)
        The bounds (``-inf``/``inf`` for none).

    Returns
    -------
    casadi column vector (m x 1)
    """
    step = pi_adapted - Ts * gamma * casadi.mtimes(Y_sl[:, list(columns)].T, s)
    return casadi.fmin(casadi.fmax(step, casadi.DM(lo)), casadi.DM(hi))


def regressor_law(controller: str, functions: dict, q, qd, ref, gains, pi0, adapted=None, switching=None,
                  Ts=None):
    """The torque, the feedforward and the next estimate of ``adaptive`` or ``smc``, on CasADi expressions.

    One formula for the compiled loop and the Python loop.

    Parameters
    ----------
    controller : {"adaptive", "smc"}
    functions : dict
        As `control_law` (``regressor_sl`` is used).
    q, qd : casadi column vectors (n x 1)
        The measured state.
    ref : tuple of three casadi column vectors
        ``(q_d, qd_d, qdd_d)``.
    gains : tuple ``(Kp, Kd, Ki)`` of column vectors
    pi0 : casadi column vector (14 n x 1)
        The controller model's parameters (the entries not adapted).
    adapted : dict, optional
        For ``adaptive``: ``pi`` (the m adapted entries now, a column), and
        ``columns``, ``gamma``, ``lo``, ``hi`` as `Adaptation.resolve` gives them.
    switching : tuple ``(K, phi)``, optional
        For ``smc``.
    Ts : float, optional
        The controller period (s), for ``adaptive``.

    Returns
    -------
    demand, feedforward : casadi column vectors (n x 1)
        The torque, and the torque with zero gains (``Y_sl(q, qd, qd_d, qdd_d) pi^``).
    pi_next : casadi column vector (m x 1) or None
        The adapted entries at the next sample (`adapt_parameters`); None for ``smc``.
    """
    pi = pi0
    if adapted is not None:
        where = {k: j for j, k in enumerate(adapted["columns"])}
        pi = casadi.vertcat(*[adapted["pi"][where[k]] if k in where else pi0[k] for k in range(pi0.shape[0])])
    n = q.shape[0]
    zero = casadi.DM.zeros(n)
    demand = control_law(controller, functions, q, qd, ref, None, gains, pi=pi, switching=switching)
    feedforward = control_law(controller, functions, q, qd, ref, None, (zero, zero, zero), pi=pi)
    outputs = [demand, feedforward]
    if adapted is not None:
        s, qr_d, qr_dd = sliding_variables(q, qd, ref, gains[0], gains[1])
        Y = functions["regressor_sl"](q, qd, qr_d, qr_dd)
        outputs.append(adapt_parameters(adapted["pi"], Y, s, adapted["columns"], adapted["gamma"], Ts,
                                        adapted["lo"], adapted["hi"]))
    if isinstance(demand, casadi.SX):
        # the torque and the adaptation build the regressor over the same arguments: share it, which changes
        # no operation, only how often it is done (a third fewer instructions per period)
        sizes = np.cumsum([0] + [v.shape[0] for v in outputs]).tolist()
        outputs = casadi.vertsplit(casadi.cse(casadi.vertcat(*outputs)), sizes)
    return outputs[0], outputs[1], outputs[2] if adapted is not None else None


def integrate_error(z, e, demand, tau, Ts):
    """The next integral of the error, with conditional integration (anti-windup).

    ``z + Ts e`` for the joints that are not saturated (``tau == demand``)
    or whose error pulls out of saturation (``sign(e) != sign(demand)``);
    ``z`` unchanged for the others.  One formula for both loops, on NumPy
    arrays or CasADi expressions.

    Parameters
    ----------
    z, e, demand, tau : ndarray, shape (n,), or casadi column vectors (n x 1)
        The integral so far, the measured error ``q_d - q_m``, the torque
        demanded and the torque applied (saturated) at this sample.
    Ts : float
        The controller period (s).

    Returns
    -------
    ndarray, shape (n,), or casadi column vector
    """
    if isinstance(z, (casadi.SX, casadi.MX, casadi.DM)):
        free = casadi.logic_or(demand == tau, casadi.sign(e) != casadi.sign(demand))
    else:
        free = (demand == tau) | (np.sign(e) != np.sign(demand))
    return z + Ts * e * free


def check_integral(controller, Ki, where: str = "Ki") -> None:
    """Refuse a nonzero integral gain for a controller without an integral term (``pdg``).

    Parameters
    ----------
    controller : str or callable
        The controller (a callable, a controller of the user's own, is not checked).
    Ki : array_like, shape (n,)
        The integral gains.
    where : str
        What to call ``Ki`` in the message.

    Raises
    ------
    ValueError
        ``controller`` is ``"pdg"`` and some ``Ki`` is not 0.
    """
    if isinstance(controller, str) and controller not in INTEGRAL_CONTROLLERS:
        Ki = np.asarray(Ki, dtype=float)
        if np.any(Ki != 0):
            j = int(np.flatnonzero(Ki)[0])
            raise ValueError(f"{where}: {controller} has no integral term, so Ki must be 0 (got {Ki[j]:g} for joint "
                             f"{j + 1}); for integral action use {' or '.join(INTEGRAL_CONTROLLERS[::-1])}")


def check_sliding_gains(controller, gains, where: str = "gains") -> None:
    """Refuse ``Kd = 0`` where ``Kp > 0`` for ``adaptive`` and ``smc`` (``Lambda = Kp / Kd``).

    Parameters
    ----------
    controller : str or callable
        The controller (others are not checked).
    gains : Gains
    where : str
        What to call the gains in the message.

    Raises
    ------
    ValueError
        ``Kd_j = 0 < Kp_j`` for some joint j.
    """
    if isinstance(controller, str) and controller in REGRESSOR_CONTROLLERS:
        bad = np.flatnonzero((gains.Kd == 0) & (gains.Kp > 0))
        if bad.size:
            j = int(bad[0])
            raise ValueError(f"{where}: Kd: {controller} uses Lambda = Kp / Kd, so Kd must be > 0 where Kp > 0 "
                             f"(joint {j + 1}: Kp {gains.Kp[j]:g}, Kd 0)")


def controller_terms(model, fold: bool = True, p=None) -> dict:
    """The model terms `control_law` uses, as callables on CasADi expressions.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model of the arm.
    fold : bool
        Fold the model's parameter values into the expressions (see
        `rrr_sym.Model.specialize`); otherwise each term is called with ``p``.
    p : casadi expression, shape (P, 1), optional
        The parameters when not folded; default the model's values.

    Returns
    -------
    dict
        ``{"mass_matrix": f(q), "nonlinear_effects": f(q, qd), "gravity": f(q),
        "regressor_sl": f(q, qd, qr_d, qr_dd)}``.
    """
    if not isinstance(fold, bool):
        raise ValueError(f"controller_terms: fold: expected True or False, got {_inputs.describe(fold)}")
    bound = casadi.DM(model.params) if fold or p is None else p
    # the regressor depends on the parameters through gravity only: bound as they are, also when folded
    regressor = {"regressor_sl": lambda *args: model.casadi("regressor_sl")(*args, bound)}
    if fold:
        from ._fold import folded_functions

        folded = folded_functions(model)
        return {name: folded[name] for name in CONTROL_TERMS} | regressor
    return {name: (lambda f: lambda *args: f(*args, bound))(model.casadi(name)) for name in CONTROL_TERMS} | regressor


def scaled_inertia(model, factor: float):
    """``model`` with every link's mass and inertia tensor multiplied by ``factor``.

    Centres of mass, motor inertia, friction, payload and gravity are kept.
    A relative model error ``e`` (as the simulate task's ``model_error``) is
    ``scaled_inertia(model, 1 + e)``.

    Parameters
    ----------
    model : rrr_sym.Model
        The model to scale.
    factor : float
        The scale, > 0.

    Returns
    -------
    rrr_sym.Model

    Raises
    ------
    ValueError
        ``factor`` is not a finite number > 0, or a scaled value is out of
        the parameters' range (see `rrr_sym.Model.with_params`).
    """
    factor = _inputs.number(factor, "scaled_inertia: factor", lo=0.0, lo_open=True)
    changes = {}
    for i in range(1, model.n + 1):
        for name in [f"m{i}"] + [f"I{i}{ax}" for ax in ("xx", "yy", "zz", "xy", "yz", "xz")]:
            changes[name] = model.param(name) * factor
    bad = [name for name, value in changes.items() if not np.isfinite(value)]
    if bad:
        raise ValueError(f"scaled_inertia: factor: {factor:g} makes {bad[0]} = {changes[bad[0]]:g}; expected a factor "
                         "that keeps every mass and inertia finite")
    return model.with_params(**changes)


#: The named subsets of `Adaptation`: every entry, the 10 inertial entries of every link (mass, first
#: moment, inertia), or those of the last link, where a payload at the tool point goes.
ADAPT_SUBSETS = ("all", "inertial", "last_link")

#: The entries of every link's 14 (`rrr_sym.Model.dynamic_parameter_names`) that are inertial.
_INERTIAL = ("M", "MX", "MY", "MZ", "LXX", "LYY", "LZZ", "LXY", "LYZ", "LXZ")
#: The entries bounded below by 0 by default: a mass, an inertia about an axis, an armature, a viscous friction.
_NONNEGATIVE = ("M", "LXX", "LYY", "LZZ", "IA", "FV")


def _entry(name: str) -> tuple:
    """``("LXX", 3)`` of ``"LXX_3"``."""
    kind, _, joint = name.rpartition("_")
    return kind, int(joint)


def subset_columns(subset, names) -> list:
    """The indices into ``names`` (a model's `dynamic_parameter_names`) of an `Adaptation` subset, in order.

    Parameters
    ----------
    subset : str or sequence of str
        One of `ADAPT_SUBSETS`, or entries of ``names``.
    names : tuple of str
        The dynamic parameter names, 14 per joint.

    Returns
    -------
    list of int

    Raises
    ------
    ValueError
        An unknown name, a name given twice, or an empty subset.
    """
    n = len(names) // 14
    if isinstance(subset, str) and subset in ADAPT_SUBSETS:
        if subset == "all":
            return list(range(len(names)))
        links = range(1, n + 1) if subset == "inertial" else (n,)
        return [k for k, name in enumerate(names) if _entry(name)[0] in _INERTIAL and _entry(name)[1] in links]
    items = [subset] if isinstance(subset, str) else subset
    try:
        items = list(items)
    except TypeError:
        items = None
    if not items or not all(isinstance(x, str) for x in items):
        raise ValueError(f"adaptation: subset: expected one of {', '.join(ADAPT_SUBSETS)} or a list of parameter "
                         f"names such as M_{n}, MX_{n}, got {_inputs.describe(subset)}")
    out = []
    for name in items:
        if name in ADAPT_SUBSETS:
            raise ValueError(f"adaptation: subset: {name!r} is a subset of its own: give it alone, not in a list "
                             f"with other names")
        if name not in names:
            raise ValueError(f"adaptation: subset: unknown parameter {name!r}: expected one of "
                             f"{', '.join(ADAPT_SUBSETS)} or names of the model's dynamic parameters "
                             f"({names[0]} ... {names[-1]})")
        if names.index(name) in out:
            raise ValueError(f"adaptation: subset: {name!r} given twice")
        out.append(names.index(name))
    return sorted(out)


@dataclass(frozen=True)
class Adaptation:
    """The options of the ``adaptive`` controller: what is adapted, how fast, within which bounds.

    Parameters
    ----------
    gamma : float or array_like, shape (m,)
        The diagonal of the adaptation gain ``Gamma`` (> 0, finite), one
        for every adapted entry or one per entry in the subset's order
        (kept as an array of shape (1,) or (m,)): an entry ``pi_j`` moves
        at ``-Gamma_j (Y_sl^T s)_j`` per second, so ``Gamma_j`` is in the
        unit of ``pi_j`` squared per joule.
    subset : str or sequence of str
        The adapted entries of ``pi`` (`rrr_sym.Model.dynamic_parameter_names`):
        ``"all"`` (default), ``"inertial"`` (every link's 10 inertial
        entries), ``"last_link"`` (the last link's 10, where a payload goes),
        or a list of names (``["M_3", "MX_3"]``).  The others are held at
        the controller model's values.
    bounds : dict, optional
        ``{name: (lo, hi)}`` box bounds of adapted entries (``lo <= hi``,
        not NaN; ``-inf``/``inf`` for none).  By default every mass, the
        diagonal inertias ``LXX, LYY, LZZ``, the armatures ``IA`` and the
        viscous frictions ``FV`` are bounded below by 0, and nothing else
        is bounded; a given bound replaces the default of its entry.

    Notes
    -----
    Every controller sample ``k`` (period ``Ts``), with the measured state,
    the adapted entries ``pi_a`` (m of them) move by the rectangle rule and
    are projected onto their box (`adapt_parameters`):
    ``pi_a,k+1 = clip(pi_a,k - Ts Gamma Y_sl[:, a]^T s_k, lo, hi)``.  The
    controller's model gives the start ``pi^_0`` (and the entries not
    adapted); a start outside the bounds is refused.
    """

    gamma: object = 1.0
    subset: object = "all"
    bounds: object = None

    def __post_init__(self):
        gamma = _inputs.reals(self.gamma, "adaptation: gamma", "a number > 0 or one per adapted entry")
        if gamma.ndim > 1 or gamma.size == 0 or not np.all(np.isfinite(gamma)) or np.any(gamma <= 0) \
                or np.any(gamma > GAIN_MAX):
            raise ValueError(f"adaptation: gamma: expected finite numbers in (0, {GAIN_MAX:g}] (one, or one per "
                             f"adapted entry), got {_inputs.describe(self.gamma)}")
        gamma = np.array(gamma, dtype=float).reshape(-1)  # one for all is kept as shape (1,)
        gamma.setflags(write=False)
        object.__setattr__(self, "gamma", gamma)
        if not (isinstance(self.subset, str) or isinstance(self.subset, (list, tuple))):
            raise ValueError(f"adaptation: subset: expected one of {', '.join(ADAPT_SUBSETS)} or a list of "
                             f"parameter names, got {_inputs.describe(self.subset)}")
        object.__setattr__(self, "subset", self.subset if isinstance(self.subset, str) else tuple(self.subset))
        bounds = {} if self.bounds is None else self.bounds
        if not isinstance(bounds, dict):
            raise ValueError(f"adaptation: bounds: expected a dict of name: (lo, hi), got {_inputs.describe(bounds)}")
        checked = {}
        for name, pair in bounds.items():
            where = f"adaptation: bounds: {name}"
            if not isinstance(name, str):
                raise ValueError(f"adaptation: bounds: expected parameter names as keys, got {_inputs.describe(name)}")
            try:
                lo, hi = (float(x) for x in pair)
                if any(isinstance(x, (bool, str)) for x in pair):
                    raise TypeError
            except (TypeError, ValueError):
                raise ValueError(f"{where}: expected two numbers (lo, hi), got {_inputs.describe(pair)}") from None
            if np.isnan(lo) or np.isnan(hi) or lo > hi or lo == np.inf or hi == -np.inf:
                raise ValueError(f"{where}: expected lo <= hi, not NaN (inf for none), got ({lo:g}, {hi:g})")
            checked[name] = (lo, hi)
        object.__setattr__(self, "bounds", checked)

    def resolve(self, model) -> dict:
        """The options for ``model`` (the controller's): columns, names, gamma, bounds and the start.

        Parameters
        ----------
        model : rrr_sym.Model
            The controller's model (its names and its pi, the start).

        Returns
        -------
        dict
            ``columns`` (m indices into pi), ``names`` (m), ``gamma``, ``lo``,
            ``hi`` (m each), ``pi0`` (14 n: the controller model's pi).

        Raises
        ------
        ValueError
            An unknown name, a gamma of another length than the subset, a
            bound on an entry not adapted, or a start outside its bounds.
        """
        names = model.dynamic_parameter_names
        columns = subset_columns(self.subset, names)
        m = len(columns)
        adapted = [names[k] for k in columns]
        if self.gamma.size not in (1, m):
            raise ValueError(f"adaptation: gamma: expected one number or {m} (one per adapted entry: "
                             f"{', '.join(adapted[:4])}{' ...' if m > 4 else ''}), got {self.gamma.size}")
        gamma = np.broadcast_to(self.gamma.ravel(), (m,)).copy()
        lo = np.array([0.0 if _entry(name)[0] in _NONNEGATIVE else -np.inf for name in adapted])
        hi = np.full(m, np.inf)
        for name, (a, b) in self.bounds.items():
            if name not in adapted:
                raise ValueError(f"adaptation: bounds: {name!r} is not an adapted entry (the subset: "
                                 f"{', '.join(adapted[:6])}{' ...' if m > 6 else ''})")
            lo[adapted.index(name)], hi[adapted.index(name)] = a, b
        pi0 = np.asarray(model.dynamic_parameters(), dtype=float)
        for j, k in enumerate(columns):
            if not lo[j] <= pi0[k] <= hi[j]:
                raise ValueError(f"adaptation: bounds: {adapted[j]}: the controller model's value {pi0[k]:g} is "
                                 f"outside [{lo[j]:g}, {hi[j]:g}]; widen the bounds or correct the model")
        return {"columns": columns, "names": tuple(adapted), "gamma": gamma, "lo": lo, "hi": hi, "pi0": pi0}


@dataclass(frozen=True)
class SlidingMode:
    """The options of the ``smc`` controller: the model-error bound its reaching gain is chosen from.

    Parameters
    ----------
    error_bound : float
        The relative error ``epsilon`` (>= 0) bounding every inertial entry
        of the controller's model: ``|pi_j - pi^_j| <= epsilon |pi^_j|`` for
        the 10 inertial entries of every link; default 0.2.
    payload_bound : float
        The largest payload (kg, >= 0) at the tool point the model does not
        know of, beyond ``epsilon``: it adds up to ``P |phi_j|`` to entry j,
        ``phi`` the parameters of 1 kg at the tool point; default 0.
    eta : float
        The margin (N m or N, >= 0) of the reaching condition; default 0.1.
    boundary_layer : float or array_like, shape (n,), optional
        ``phi`` (rad/s or m/s, > 0), one or per joint; default from the
        sampled loop (see Notes).
    gain : float or array_like, shape (n,), optional
        The reaching gain K (>= 0) itself, instead of the bound's.

    Notes
    -----
    With ``d = Y_sl (pi - pi^)`` the model error's torque, and the stated
    bound ``|pi_j - pi^_j| <= delta_j = epsilon |pi^_j| + P |phi_j|``
    (inertial entries; the others are taken as known),
    ``K_i = max_t sum_j |Y_sl,ij| delta_j + eta`` over the reference
    (``q = q_d``, ``qr_d = qd_d``, ``qr_dd = qdd_d``, at most 2001 times
    evenly over the run), so ``|d_i| <= K_i - eta`` while the arm tracks
    and, outside the layer, ``s_i d_i - K_i |s_i| <= -eta |s_i|``: the
    reaching condition.  Inside the layer the feedback on s is
    ``(Kd + K / phi) s``; the default ``phi_i = K_i Ts m_i / (1 - Kd_i Ts m_i)``,
    ``m_i`` the largest ``(M^-1)_ii`` of the controller's model over the
    reference, makes ``(Kd_i + K_i / phi_i) Ts m_i = 1``, half the bound 2 of
    the sampled loop (and needs ``Kd_i Ts m_i < 1``).  There the error
    settles to ``|s_i| ~ phi_i |d_i| / (K_i + Kd_i phi_i) < phi_i``.
    """

    error_bound: float = 0.2
    payload_bound: float = 0.0
    eta: float = 0.1
    boundary_layer: object = None
    gain: object = None

    #: Reference samples the reaching gain is computed over, at most.
    SAMPLES = 2001

    def __post_init__(self):
        object.__setattr__(self, "error_bound", _inputs.number(self.error_bound, "sliding_mode: error_bound", lo=0))
        object.__setattr__(self, "payload_bound", _inputs.number(self.payload_bound, "sliding_mode: payload_bound",
                                                                 lo=0, unit="kg"))
        object.__setattr__(self, "eta", _inputs.number(self.eta, "sliding_mode: eta", lo=0))
        for name, lo_open in (("boundary_layer", True), ("gain", False)):
            value = getattr(self, name)
            if value is not None:
                value = _inputs.reals(value, f"sliding_mode: {name}", "a number or one per joint")
                if value.ndim > 1 or value.size == 0 or not np.all(np.isfinite(value)) \
                        or np.any(value <= 0 if lo_open else value < 0):
                    raise ValueError(f"sliding_mode: {name}: expected finite numbers {'>' if lo_open else '>='} 0 "
                                     f"(one, or one per joint), got {_inputs.describe(getattr(self, name))}")
                value = np.array(value, dtype=float)
                value.setflags(write=False)
                object.__setattr__(self, name, value)

    def _per_joint(self, value, n, name):
        if value.size not in (1, n):
            raise ValueError(f"sliding_mode: {name}: expected one number or {n} (one per joint), got {value.size}")
        return np.broadcast_to(value.ravel(), (n,)).copy()

    def reference_terms(self, model, trajectory, duration: float) -> tuple:
        """``(bound, m)``: ``max_t sum_j |Y_sl,ij| delta_j`` and the largest ``(M^-1)_ii`` over the reference.

        Parameters
        ----------
        model : rrr_sym.Model
            The controller's model.
        trajectory : a trajectory of `rrr_sym.trajectory`
        duration : float
            The run's length (s): the reference is sampled over ``[0, duration]``.

        Returns
        -------
        bound, m : ndarray, shape (n,)
        """
        t = np.linspace(0.0, float(duration), self.SAMPLES)
        q, qd, qdd = (np.atleast_2d(np.asarray(v, dtype=float)) for v in trajectory.evaluate(t))
        Y = np.asarray(model.regressor_sl(q, qd, qd, qdd))                      # (N, n, 14 n)
        pi_hat = np.asarray(model.dynamic_parameters(), dtype=float)
        names = model.dynamic_parameter_names
        inertial = np.array([_entry(name)[0] in _INERTIAL for name in names])
        one_kg = model.with_params(payload=model.param("payload") + 1.0).dynamic_parameters() - pi_hat
        delta = np.where(inertial, self.error_bound * np.abs(pi_hat) + self.payload_bound * np.abs(one_kg), 0.0)
        with np.errstate(over="ignore", invalid="ignore"):  # a bound too large for a double: `resolve` says so
            bound = (np.abs(Y) @ delta).max(axis=0)
        M = np.asarray(model.mass_matrix(q))
        m = np.diagonal(np.linalg.inv(M), axis1=1, axis2=2).max(axis=0)
        return bound, m

    def resolve(self, model, trajectory, duration: float, Ts: float, Kd, terms=None) -> tuple:
        """``(K, phi)``, the reaching gain and the boundary layer per joint (see Notes).

        Parameters
        ----------
        model : rrr_sym.Model
            The controller's model.
        trajectory : a trajectory of `rrr_sym.trajectory`
        duration, Ts : float
            The run's length and the controller period (s).
        Kd : array_like, shape (n,)
            The derivative gains.
        terms : tuple, optional
            `reference_terms`' result, if already computed.

        Returns
        -------
        K, phi : ndarray, shape (n,)

        Raises
        ------
        ValueError
            A gain or boundary layer of another length than n, or (the
            default boundary layer) ``Kd_i Ts m_i >= 1``.
        """
        n = model.n
        bound, m = terms if terms is not None else self.reference_terms(model, trajectory, duration)
        K = bound + self.eta if self.gain is None else self._per_joint(self.gain, n, "gain")
        if not np.all(np.isfinite(K)):
            j = int(np.argmax(~np.isfinite(K)))
            raise ValueError(f"sliding_mode: error_bound: the bound makes joint {j + 1}'s reaching gain K "
                             f"{K[j]:g}; expected a bound whose K is finite")
        Kd = np.asarray(Kd, dtype=float)
        if self.boundary_layer is not None:
            return K, self._per_joint(self.boundary_layer, n, "boundary_layer")
        room = 1.0 - Kd * Ts * m
        if np.any(room <= 0):
            j = int(np.argmax(room <= 0))
            raise ValueError(f"sliding_mode: boundary_layer: no default for joint {j + 1}: Kd Ts (M^-1)_jj = "
                             f"{Kd[j] * Ts * m[j]:.3g} >= 1 leaves no room for the switching gain; lower Kd, raise "
                             "the control rate, or give boundary_layer")
        return K, np.maximum(K * Ts * m / room, 1e-12)
