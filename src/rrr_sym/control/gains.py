"""Per-joint gains: constant (`Gains`) or piecewise constant over a run (`GainSchedule`), and their bounds."""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi
import numpy as np

from .._core import validate
from ..errors import InputError
from .laws import CONTROLLERS

__all__ = ["GAIN_MAX", "DEFAULT_BANDWIDTH", "Gains", "GainSchedule", "scheduled_gains", "critically_damped",
           "effective_inertia", "default_gains", "ADAPTATION_RATE", "ADAPTATION_SAMPLED", "reference_regressor",
           "adaptation_rate", "default_gamma"]

#: Largest gain (and gain bound) a task or a tuning may use: far beyond any gain a sampled loop can use, and
#: finite in every product the tuner's cost forms (a gain of 1e308 overflows it).
GAIN_MAX = 1.0e9

#: The natural frequency (rad/s) of the default gains' error dynamics (`default_gains`): a joint's error follows
#: ``e'' + 2 w e' + w^2 e = 0``.  Computed torque, adaptive computed torque and sliding mode cancel the arm's
#: dynamics with the model and use 20 rad/s; PD + gravity and PID have no feedforward of the acceleration, so
#: their tracking error is about ``qdd_d / w^2``, and they use 40 rad/s.
DEFAULT_BANDWIDTH = {"ctc": 20.0, "pdg": 40.0, "pid": 40.0, "adaptive": 20.0, "smc": 20.0}

#: The reference samples `default_gains` looks at the mass matrix at, at most.
DEFAULT_GAIN_SAMPLES = 401

#: The default adaptation's fastest rate (`default_gamma`), as a multiple of the gains' bandwidth w: the coupled
#: mode of the sliding variable and the estimate, ``lambda^2 + w lambda + a w = 0``, has the damping
#: ``zeta = sqrt(w / a) / 2``, 0.1 at ``a = 25 w``.
ADAPTATION_RATE = 25.0

#: The default adaptation's fastest rate times the controller period, at most (`default_gamma`): half the bound 1
#: of the sampled update (`rrr_sym.control.adaptation_stability.check_adaptation_rate`).
ADAPTATION_SAMPLED = 0.5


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
        kp = validate.reals(self.Kp, "Gains: Kp", "one gain per joint, shape (n,)")
        if kp.ndim > 1 or kp.size == 0:
            raise InputError(f"Gains: Kp: expected one gain per joint, shape (n,) with n >= 1, got shape {kp.shape}")
        n = kp.size
        for name in ("Kp", "Kd", "Ki"):
            value = getattr(self, name)
            value = 0.0 if value is None else value
            # a copy, so that freezing it never freezes the caller's array
            value = np.array(validate.vector(value, n, f"Gains: {name}", broadcast=True, lo=0.0))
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
        n = validate.integer(n, "Gains.for_joints: n", lo=1)
        return cls(*(validate.vector(v, n, f"Gains.for_joints: {name}", broadcast=True, lo=0.0)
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
        kp = validate.reals(self.Kp, "GainSchedule: Kp", "one row of gains per segment, shape (K, n)")
        if kp.ndim != 2 or kp.size == 0:
            raise InputError(f"GainSchedule: Kp: expected one row of gains per segment, shape (K, n), got shape "
                             f"{kp.shape}")
        K, n = kp.shape
        for name in ("Kp", "Kd"):
            value = validate.reals(getattr(self, name), f"GainSchedule: {name}", "shape (K, n)")
            if value.shape != (K, n):
                raise InputError(f"GainSchedule: {name}: expected shape ({K}, {n}) (as Kp), got shape {value.shape}")
            rows = np.array([validate.vector(row, n, f"GainSchedule: {name}[{j}]", lo=0.0) for j, row in
                             enumerate(value)])
            rows.setflags(write=False)
            object.__setattr__(self, name, rows)
        ki = np.array(validate.vector(0.0 if self.Ki is None else self.Ki, n, "GainSchedule: Ki", broadcast=True,
                                     lo=0.0))
        ki.setflags(write=False)
        object.__setattr__(self, "Ki", ki)
        if self.starts is None:
            raise InputError("GainSchedule: starts: expected the start time of each segment (s), got none "
                             "(GainSchedule.equal makes equal segments)")
        starts = np.array(validate.vector(self.starts, K, "GainSchedule: starts", lo=0.0))
        if starts[0] != 0.0 or (np.diff(starts) <= 0).any():
            raise InputError(f"GainSchedule: starts: expected increasing times from 0, got {starts.tolist()}")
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
        Ts = 1.0 / validate.number(control_rate, "control_rate", lo=0, lo_open=True, unit="Hz")
        periods = round(validate.number(duration, "duration", lo=0, lo_open=True, unit="s") / Ts)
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
    omega = validate.number(omega, "critically_damped: omega", lo=0.0, lo_open=True, unit="rad/s")
    return Gains.for_joints(n, omega**2, 2.0 * omega)


def effective_inertia(model, trajectory, duration=None) -> np.ndarray:
    """Each joint's smallest effective inertia along the reference: ``m_j = 1 / max_t (M^-1)_jj``.

    Parameters
    ----------
    model : rrr_sym.Model
        The arm (the controller's model, for gains).
    trajectory : a trajectory of `rrr_sym.trajectory`
        The reference; its positions are sampled at `DEFAULT_GAIN_SAMPLES`
        evenly spaced times over ``[0, duration]``.
    duration : float, optional
        The run (s); default the trajectory's end plus 1 s.

    Returns
    -------
    ndarray, shape (n,)
        kg m^2 for a revolute joint, kg for a prismatic one.

    Raises
    ------
    ValueError
        The mass matrix is not positive definite somewhere along the reference.
    """
    if duration is None:
        duration = float(getattr(trajectory, "t0", 0.0) + trajectory.duration) + 1.0
    t = np.linspace(0.0, float(duration), DEFAULT_GAIN_SAMPLES)
    q = np.atleast_2d(np.asarray(trajectory.evaluate(t)[0], dtype=float))
    M = np.asarray(model.mass_matrix(q), dtype=float)
    with np.errstate(all="ignore"):
        g = np.diagonal(np.linalg.pinv(M), axis1=1, axis2=2).max(axis=0)
    if not (np.isfinite(g).all() and (g > 0).all()):
        raise InputError(f"default gains: the mass matrix of {model.name} is not positive definite along the "
                         "reference, so no gains follow from it; give Kp and Kd")
    return 1.0 / g


def default_gains(controller: str, model, trajectory, duration=None, bandwidth=None) -> Gains:
    """The default gains of a built-in controller for this arm and reference: the error dynamics
    ``e'' + 2 w e' + w^2 e = 0`` on every joint, ``w = DEFAULT_BANDWIDTH[controller]``.

    Parameters
    ----------
    controller : {"ctc", "pdg", "pid", "adaptive", "smc"}
    model : rrr_sym.Model
        The controller's model of the arm.
    trajectory : a trajectory of `rrr_sym.trajectory`
        The reference.
    duration : float, optional
        The run (s); default the trajectory's end plus 1 s.
    bandwidth : float, optional
        ``w`` (rad/s, > 0) in place of `DEFAULT_BANDWIDTH`'s.

    Returns
    -------
    Gains
        ``Ki = 0`` but for ``pid``.

    Notes
    -----
    With ``m_j`` the joint's smallest effective inertia along the reference
    (`effective_inertia`, of the controller's model):

    * ``ctc``: ``Kp = w^2``, ``Kd = 2 w`` on every joint (the model turns the
      arm into a double integrator, so the gains do not depend on it);
    * ``pdg``: ``Kp_j = w^2 m_j``, ``Kd_j = 2 w m_j``: the joint's loop
      ``m_j e'' = -Kd e' - Kp e`` where its inertia is smallest, more damped
      and slower where it is larger;
    * ``pid``: the poles of ``pdg`` and a slower one at ``-w / 5`` for the
      integral, which takes out the gravity it does not compensate:
      ``(s + w/5)(s + w)^2`` gives ``Kp_j = 1.4 w^2 m_j``,
      ``Kd_j = 2.2 w m_j``, ``Ki_j = 0.2 w^3 m_j`` (the continuous loop
      needs ``Ki < Kp Kd (M^-1)_jj``, which holds while the joint's inertia
      is within 15 times its smallest);
    * ``adaptive``, ``smc``: ``Lambda = w`` and ``Kd_j = w m_j``, so
      ``Kp_j = Lambda Kd_j = w^2 m_j``: with an exact model the error follows
      ``(d/dt + Kd_j / m_j)(d/dt + Lambda) e = 0``, the same double pole at
      ``-w``.

    Every gain scales with its joint's inertia, so a light wrist gets the
    same error dynamics as a heavy shoulder.  The sampled loop's
    ``Kd Ts (M^-1)_jj`` is then at most ``2 w Ts`` (0.08 at 1 kHz for 40
    rad/s), far below its bound 2.
    """
    controller = validate.choice(controller, CONTROLLERS, "controller")
    w = DEFAULT_BANDWIDTH[controller] if bandwidth is None else \
        validate.number(bandwidth, "bandwidth", lo=0.0, lo_open=True, unit="rad/s")
    if controller == "ctc":
        return Gains.for_joints(model.n, w**2, 2.0 * w)
    m = effective_inertia(model, trajectory, duration)
    if controller == "pdg":
        return Gains(w**2 * m, 2.0 * w * m)
    if controller == "pid":
        return Gains(1.4 * w**2 * m, 2.2 * w * m, 0.2 * w**3 * m)
    return Gains(w**2 * m, w * m)


def reference_regressor(model, trajectory, columns, duration=None, samples: int = DEFAULT_GAIN_SAMPLES) -> np.ndarray:
    """The adapted columns of the Slotine-Li regressor along the reference: ``Y_sl(q_d, qd_d, qd_d, qdd_d)[:, columns]``.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model.
    trajectory : a trajectory of `rrr_sym.trajectory`
    columns : sequence of int
        The m adapted entries of pi (`rrr_sym.control.Adaptation.resolve`'s ``columns``).
    duration : float, optional
        The run (s); default the trajectory's end plus 1 s.
    samples : int
        Evenly spaced times over ``[0, duration]``.

    Returns
    -------
    ndarray, shape (samples, n, m)
    """
    if duration is None:
        duration = float(getattr(trajectory, "t0", 0.0) + trajectory.duration) + 1.0
    t = np.linspace(0.0, float(duration), max(int(samples), 2))
    q, qd, qdd = (np.atleast_2d(np.asarray(v, dtype=float)) for v in trajectory.evaluate(t))
    return np.asarray(model.regressor_sl(q, qd, qd, qdd), dtype=float)[:, :, list(columns)]


def adaptation_rate(Y, Kd, gamma=1.0) -> np.ndarray:
    """The adaptation's fastest rate (1/s) at each sample: ``lambda_max(Gamma Y^T Kd^-1 Y)``.

    Parameters
    ----------
    Y : ndarray, shape (N, n, m)
        `reference_regressor`.
    Kd : array_like, shape (n,) or (K, n)
        The derivative gains (> 0); of a schedule, each joint's smallest.
    gamma : float or array_like, shape (m,)
        The diagonal of Gamma.

    Returns
    -------
    ndarray, shape (N,)
        Computed as ``lambda_max(Kd^-1/2 Y Gamma Y^T Kd^-1/2)`` (n x n, the
        same nonzero eigenvalues); 0 where the move excites no adapted entry.
    """
    Kd = np.min(np.atleast_2d(np.asarray(Kd, dtype=float)), axis=0)
    scale = 1.0 / np.sqrt(Kd)
    gamma = np.broadcast_to(np.asarray(gamma, dtype=float).ravel(), (Y.shape[-1],))
    with np.errstate(over="ignore", invalid="ignore"):
        inner = np.einsum("tij,j,tkj->tik", Y, gamma, Y) * scale[None, :, None] * scale[None, None, :]
        return np.maximum(np.linalg.eigvalsh(inner)[:, -1], 0.0)


def default_gamma(model, trajectory, Kd, columns, control_rate, duration=None, bandwidth=None, regressor=None) \
        -> float:
    """The default adaptation gain of ``adaptive``: one Gamma for every adapted entry, from the arm, the move and Kd.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model.
    trajectory : a trajectory of `rrr_sym.trajectory`
    Kd : array_like, shape (n,) or (K, n)
        The derivative gains in use (> 0).
    columns : sequence of int
        The adapted entries of pi.
    control_rate : float
        Hz.
    duration : float, optional
        The run (s); default the trajectory's end plus 1 s.
    bandwidth : float, optional
        ``w`` (rad/s) in place of ``DEFAULT_BANDWIDTH["adaptive"]``.
    regressor : ndarray, optional
        `reference_regressor`'s, if already computed.

    Returns
    -------
    float
        ``Gamma = a / max_t lambda_max(Y^T Kd^-1 Y)`` with
        ``a = min(ADAPTATION_RATE w, ADAPTATION_SAMPLED / Ts)``; 1 when the
        move excites no adapted entry (the estimate does not move along it).

    Notes
    -----
    With ``pi~ = pi^ - pi`` the estimate's error, the sliding variable
    follows ``M s' + (C + Kd) s = Y pi~`` and the estimate
    ``pi~' = -Gamma Y^T s``.  Where ``s`` settles fast, ``s ~ Kd^-1 Y pi~``
    and ``pi~' ~ -Gamma Y^T Kd^-1 Y pi~``: the adaptation's rates are the
    eigenvalues of ``Gamma Y^T Kd^-1 Y``, its fastest ``a`` where the move
    is fastest.  The default makes ``a`` along the move:

    * at most ``ADAPTATION_RATE w`` (25 w, 500 /s at the default 20 rad/s):
      one joint's ``s`` and the torque error ``r = Y pi~`` form the loop
      ``lambda^2 + b lambda + a b = 0``, ``b = Kd / M ~ w``, damped at
      ``zeta = sqrt(b / a) / 2``, 0.1 there;
    * at most ``ADAPTATION_SAMPLED / Ts`` (half the sampled bound): held
      over a period, ``s_{k+1} = s_k + Ts M^-1 (r_k - Kd s_k)``,
      ``r_{k+1} = r_k - Ts Y Gamma Y^T s_k``, whose roots for one joint
      are inside the unit circle only while ``Ts a < 1``.

    One Gamma for all, not one per entry: the move's fastest direction
    bounds the rates, and every other direction adapts more slowly.  A
    Gamma per entry scaled to its own column of ``Y`` gives the entries the
    move hardly excites a large gain, and off the reference (the measured
    state) they drift.
    """
    w = DEFAULT_BANDWIDTH["adaptive"] if bandwidth is None else \
        validate.number(bandwidth, "bandwidth", lo=0.0, lo_open=True, unit="rad/s")
    control_rate = validate.number(control_rate, "control_rate", lo=0.0, lo_open=True, unit="Hz")
    Kd = np.min(np.atleast_2d(np.asarray(Kd, dtype=float)), axis=0)
    if not np.all(Kd > 0):
        j = int(np.argmin(Kd > 0))
        raise InputError(f"default gamma: Kd of joint {j + 1} is {Kd[j]:g}: the default adaptation gain needs Kd > 0 "
                         "on every joint (the adaptation's rate is Gamma Y^T Kd^-1 Y); give gamma")
    Y = reference_regressor(model, trajectory, columns, duration) if regressor is None else regressor
    fastest = float(adaptation_rate(Y, Kd).max(initial=0.0))
    if not np.isfinite(fastest):
        raise InputError(f"default gamma: the regressor of {model.name} along the reference is not finite, so no "
                         "adaptation gain follows from it; give gamma")
    if fastest <= 0.0:
        return 1.0
    return float(min(min(ADAPTATION_RATE * w, ADAPTATION_SAMPLED * control_rate) / fastest, GAIN_MAX))
