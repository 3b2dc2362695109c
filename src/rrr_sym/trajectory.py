"""Joint-space trajectories and task-space moves.

>>> import rrr_sym
>>> from rrr_sym.trajectory import Quintic, task_space_move
>>> model = rrr_sym.load("rrr")
>>> move = Quintic([0.0, 0.0, 0.0], [0.5, -0.3, 1.0], duration=2.0)
>>> q, qd, qdd = move.evaluate([0.0, 0.5, 1.0])          # each of shape (3, 3)
>>> move = task_space_move(model, [0.55, 0.0, 0.21], [0.3, 0.2, 0.4], 2.0)

Every trajectory is a frozen dataclass with

* ``evaluate(t)`` -> ``(q, qd, qdd)``: shape ``(n,)`` each for a scalar ``t``,
  ``(N, n)`` for a 1-D array of N times.  Before the start time ``t0`` the
  trajectory holds its first pose, after ``t0 + duration`` its last one, both
  with zero velocity and acceleration;
* ``casadi(t)`` -> ``(q, qd, qdd)``: the same trajectory as CasADi column
  vectors (n x 1) of a symbolic scalar ``t`` (SX or MX), piecewise by
  ``casadi.if_else``/``fmin``/``fmax``, for optimal-control problems.  Both
  come from one formula per profile, written over a NumPy or CasADi namespace;
* ``duration`` and ``t0`` (s).

Point-to-point moves (`Quintic`, `Cubic`, `Trapezoidal`) move every joint
along the straight line from ``q0`` to ``qf`` in joint space with one
normalised profile ``s(t)`` from 0 to 1, so all joints start and stop together:
``q = q0 + (qf - q0) s``.  `ViaPoints` passes through a sequence of poses.
`CartesianLine` (``task_space_move(..., path="line")``) moves the tool point
on a straight line in task space with such a profile, the joints by inverse
kinematics at every controller sample.

The inverse kinematics lives in `rrr_sym.ik`; its functions are importable
from here too, since `task_space_move` builds on them.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi
import numpy as np

from . import _inputs
from .ik import ELBOWS, SHOULDERS, IKSolution, _distance, _rrr_continuous, is_rrr_arm, numeric_ik, rrr_ik, rrr_ik_all
from .ik import within_limits

__all__ = [
    "Quintic",
    "Cubic",
    "Trapezoidal",
    "ViaPoints",
    "PiecewisePolynomial",
    "point_to_point",
    "PROFILES",
    "task_space_move",
    "CartesianLine",
    "PATHS",
    # re-exported from rrr_sym.ik
    "IKSolution",
    "rrr_ik",
    "rrr_ik_all",
    "numeric_ik",
    "within_limits",
    "SHOULDERS",
    "ELBOWS",
]

#: The point-to-point profiles `point_to_point` knows.
PROFILES = ("quintic", "cubic", "trapezoidal")

# Peak |ds/dtau| and |d2s/dtau2| of each fixed-shape normalised profile on
# tau in [0, 1]: a joint moving D in T peaks at k_v |D| / T and k_a |D| / T^2.
_QUINTIC_PEAKS = (15.0 / 8.0, 10.0 / math.sqrt(3.0))
_CUBIC_PEAKS = (1.5, 6.0)
_LSPB_PEAKS = (1.5, 4.5)  # cruise at 1.5x the mean velocity, blends of T/3

# Velocity/acceleration checks allow this relative slack, so that the shortest
# feasible duration a message reports is itself accepted.
_LIMIT_SLACK = 1e-9


# -- argument checking ---------------------------------------------------------
def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _joint_vector(value, name: str) -> np.ndarray:
    """Joint values of shape (n,), n taken from ``value`` itself: finite float64, read-only."""
    expected = "joint values, shape (n,) with n >= 1"
    a = _inputs.reals(value, name, expected)
    if np.ndim(value) == 0 or a.ndim != 1 or a.size == 0:
        found = f"a scalar {_inputs.describe(value)}" if np.ndim(value) == 0 else f"shape {a.shape}"
        raise ValueError(f"{name}: expected {expected}, got {found}")
    return _readonly(np.array(_inputs.vector(a, a.shape[0], name)))  # a copy: never freeze the caller's array


def _endpoints(q0, qf, who: str):
    q0 = _joint_vector(q0, f"{who}: q0")
    qf = _joint_vector(qf, f"{who}: qf")
    if q0.shape != qf.shape:
        raise ValueError(
            f"{who}: q0 and qf must have the same length (one value per joint), got {q0.shape[0]} and {qf.shape[0]}"
        )
    with np.errstate(over="ignore"):
        delta = qf - q0
    bad = np.flatnonzero(~np.isfinite(delta))
    if bad.size:
        j = int(bad[0])
        raise ValueError(f"{who}: qf - q0 overflows at joint {j} ({q0[j]:g} to {qf[j]:g}); expected joint values "
                         "of a physical size")
    return q0, qf, _readonly(delta)


def _duration(value, moves: bool, who: str) -> float:
    T = _inputs.number(value, f"{who}: duration", lo=None if moves else 0.0, unit="s")
    if moves and T <= 0.0:
        raise ValueError(f"{who}: duration: expected a value > 0 s when q0 != qf, got {T:g}")
    return T


def _check_scale(who: str, D, T: float, v: float, a: float, from_limits: bool = False) -> None:
    """Refuse a move whose duration or peak rates are not finite numbers.

    ``v`` and ``a`` are the peaks of ds/dt and d2s/dt2 of the normalised
    profile; a duration of 1e-200 s gives a = 1e400: inf, and NaN at the ends.
    The profiles divide by T * T, which must not be a subnormal number either.
    ``from_limits``: the duration was computed from qd_max and qdd_max, so
    the message blames them.
    """
    peak = float(np.max(np.abs(D)))
    if math.isfinite(T) and math.isfinite(v * peak) and math.isfinite(a * peak) and T * T >= sys.float_info.min:
        return
    rates = f"a peak velocity of {v * peak:g} and a peak acceleration of {a * peak:g}"
    if from_limits:
        raise ValueError(f"{who}: qd_max, qdd_max: the shortest move of {peak:g} within them lasts {T:g} s, with "
                         f"{rates}; expected limits for which all three are finite numbers")
    raise ValueError(f"{who}: duration: {T:g} s for a move of {peak:g} gives {rates}; expected a duration for "
                     "which both are finite numbers")


def _fixed_shape_rates(T: float, peaks) -> tuple:
    """Peak ds/dt and d2s/dt2 of a fixed-shape profile of duration T > 0 (inf when T underflows to 0)."""
    if T <= 0.0:
        return math.inf, math.inf
    return peaks[0] / T, peaks[1] / T / T


def _limit(value, n: int, name: str):
    """A per-joint limit given as a scalar or shape (n,): positive, finite; None stays None."""
    if value is None:
        return None
    return _readonly(np.array(_inputs.vector(value, n, name, broadcast=True, lo=0.0, lo_open=True)))


def _ceil_sig(x: float, digits: int = 6) -> float:
    """``x`` rounded *up* to ``digits`` significant digits, so a reported minimum is itself feasible."""
    if x <= 0.0:
        return x
    scale = 10.0 ** (digits - 1 - math.floor(math.log10(x)))
    return math.ceil(x * scale * (1 - 1e-15)) / scale


def _shortest_fixed_shape(D, peaks, qd_max, qdd_max) -> float:
    """Shortest duration at which a fixed-shape profile keeps every joint within the given limits."""
    kv, ka = peaks
    absD = np.abs(D)
    T = 0.0
    with np.errstate(over="ignore"):  # absurd limits give inf, which the callers refuse with a message
        if qd_max is not None:
            T = max(T, float(np.max(kv * absD / qd_max)))
        if qdd_max is not None:
            T = max(T, float(np.sqrt(np.max(ka * absD / qdd_max))))
    return T


def _check_limits(who, D, T, peaks, qd_max, qdd_max, hint=""):
    """Raise ValueError naming the joint and limit exceeded the most (by ratio), if any."""
    kv, ka = peaks
    absD = np.abs(D)
    checks = []
    if qd_max is not None:
        checks.append(("qd_max", "velocity", kv * absD / T, qd_max))
    if qdd_max is not None:
        checks.append(("qdd_max", "acceleration", ka * absD / (T * T), qdd_max))
    worst = None
    for limit_name, quantity, peak, limit in checks:
        j = int(np.argmax(peak / limit))
        ratio = peak[j] / limit[j]
        if ratio > 1 + _LIMIT_SLACK and (worst is None or ratio > worst[0]):
            worst = (ratio, j, limit_name, quantity, peak[j], limit[j])
    if worst is not None:
        _, j, limit_name, quantity, peak, limit = worst
        excess = peak - limit
        shortest = _ceil_sig(_shortest_fixed_shape(D, peaks, qd_max, qdd_max))
        raise ValueError(
            f"{who}: q[{j}] exceeds {limit_name}[{j}] = {limit:.6g}: its peak {quantity} {peak:.6g} is "
            f"{excess:.3g} ({100 * excess / limit:.3g}%) above the limit with duration {T:.6g} s; "
            f"the shortest feasible duration for this profile is {shortest:.6g} s{hint}"
        )


def _times(t):
    """``t`` as a float array of shape (N,) and whether it was a scalar; +-inf are allowed (the holds)."""
    expected = "a number or a 1-D array of times, shape (N,)"
    a = _inputs.reals(t, "t", expected)
    if a.ndim > 1:
        raise ValueError(f"t: expected {expected}, got shape {a.shape}")
    nan = np.flatnonzero(np.isnan(a))
    if nan.size:
        raise ValueError(f"t: expected times that are not NaN, got NaN at index {nan[0]}")
    return a.reshape(-1), np.ndim(t) == 0


def _symbolic_time(t):
    """``t`` as a 1 x 1 CasADi expression (SX/MX kept, numbers and DM become a checked DM)."""
    if isinstance(t, casadi.DM):
        if t.shape != (1, 1):
            raise ValueError(f"t: expected a CasADi scalar (1 x 1), got shape {t.shape[0]} x {t.shape[1]}")
        t = float(t)
    if not isinstance(t, (casadi.SX, casadi.MX)):
        return casadi.DM(_inputs.number(t, "t", unit="s"))
    if t.shape != (1, 1):
        raise ValueError(f"t: expected a CasADi scalar (1 x 1), got shape {t.shape[0]} x {t.shape[1]}")
    return t


def _column(t, values):
    """A constant column vector of the same CasADi type as ``t``."""
    return type(t)(casadi.DM(np.asarray(values, dtype=float)))


# -- one profile, two namespaces -----------------------------------------------
# Each profile is written once against these few operations, so the NumPy
# evaluation and the CasADi expression cannot drift apart (the Robotics
# Toolbox writes quintic_func once in the same spirit).  NumPy works on
# u of shape (N, 1), CasADi on a 1 x 1 expression.
_NUMPY = SimpleNamespace(
    where=np.where,
    both=np.logical_and,
    clip=np.clip,
)
_CASADI = SimpleNamespace(
    where=casadi.if_else,
    both=casadi.logic_and,
    clip=lambda x, lo, hi: casadi.fmin(casadi.fmax(x, lo), hi),
)


def _quintic_profile(ops, u, T):
    """s, ds/dt, d2s/dt2 of ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``, tau = u / T clamped to [0, 1]."""
    tau = ops.clip(u / T, 0.0, 1.0)
    # At the clamped ends every derivative of this s vanishes: the hold needs no branch.
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    sd = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
    sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
    return s, sd, sdd


def _cubic_profile(ops, u, T):
    """s, ds/dt, d2s/dt2 of ``s(tau) = 3 tau^2 - 2 tau^3``; the acceleration is 0 only outside [0, T]."""
    tau = ops.clip(u / T, 0.0, 1.0)
    inside = ops.both(u >= 0.0, u <= T)
    s = tau**2 * (3.0 - 2.0 * tau)
    sd = 6.0 * tau * (1.0 - tau) / T
    sdd = ops.where(inside, (6.0 - 12.0 * tau) / (T * T), 0.0)
    return s, sd, sdd


def _lspb_profile(ops, u, T, tb, v, a):
    """s, ds/dt, d2s/dt2 of the LSPB: +a for tb, cruise at v, -a for tb."""
    uc = ops.clip(u, 0.0, T)
    r = T - uc
    rising, falling = uc < tb, uc > T - tb
    s = ops.where(rising, 0.5 * a * uc**2, ops.where(falling, 1.0 - 0.5 * a * r**2, v * (uc - 0.5 * tb)))
    sd = ops.where(rising, a * uc, ops.where(falling, a * r, v))
    inside = ops.both(u >= 0.0, u <= T)
    sdd = ops.where(inside, ops.where(rising, a, ops.where(falling, -a, 0.0)), 0.0)
    return s, sd, sdd


# -- point-to-point trajectories ----------------------------------------------
class _Profiled:
    """Shared evaluation for moves q = q0 + (qf - q0) s(t - t0) with one normalised profile s.

    Subclasses provide ``_profile(ops, u)``: s, ds/dt and d2s/dt2 at
    ``u = t - t0``, written once over the namespace ``ops`` (`_NUMPY` or `_CASADI`).
    """

    def _init_common(self, who):
        q0, qf, delta = _endpoints(self.q0, self.qf, who)
        object.__setattr__(self, "q0", q0)
        object.__setattr__(self, "qf", qf)
        object.__setattr__(self, "t0", _inputs.number(self.t0, f"{who}: t0", unit="s"))
        object.__setattr__(self, "_delta", delta)
        object.__setattr__(self, "_moves", bool(np.any(delta != 0.0)))

    def _init_fixed_shape(self, who, peaks):
        """`_init_common` and the duration of a profile whose peak rates are ``peaks`` (k_v, k_a) times D / T^k."""
        self._init_common(who)
        T = _duration(self.duration, self._moves, who)
        object.__setattr__(self, "duration", T)
        if self._moves:
            _check_scale(who, self._delta, T, *_fixed_shape_rates(T, peaks))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q0.shape[0]

    def _lift(self, ops, u, q0, qf, D):
        """The joints' q, qd, qdd from the profile at ``u``; constants in the namespace's own type."""
        s, sd, sdd = self._profile(ops, u)
        # s == 1 gives qf itself: q0 + (qf - q0) can be an ulp off
        return ops.where(s >= 1.0, qf, q0 + s * D), sd * D, sdd * D

    def evaluate(self, t):
        """Position, velocity and acceleration at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in s; any real value, +-inf included (before the start and
            after the end the trajectory holds still); not NaN.

        Returns
        -------
        q, qd, qdd : ndarray, shape (n,) for a scalar ``t``, else (N, n)
        """
        ts, scalar = _times(t)
        if self._moves:
            q, qd, qdd = self._lift(_NUMPY, (ts - self.t0)[:, None], self.q0, self.qf, self._delta)
        else:
            q = np.broadcast_to(self.q0, (ts.size, self.n)).copy()
            qd = np.zeros_like(q)
            qdd = np.zeros_like(q)
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def casadi(self, t):
        """The trajectory as a CasADi expression of the scalar time ``t``.

        Parameters
        ----------
        t : casadi.SX or casadi.MX, shape (1, 1)
            Symbolic time (a number or DM gives numeric DM results).

        Returns
        -------
        q, qd, qdd : casadi column vectors, shape (n, 1), of the same type as ``t``
        """
        t = _symbolic_time(t)
        if not self._moves:
            zero = _column(t, np.zeros(self.n))
            return _column(t, self.q0), zero, zero
        return self._lift(_CASADI, t - self.t0, _column(t, self.q0), _column(t, self.qf), _column(t, self._delta))


@dataclass(frozen=True, eq=False)
class Quintic(_Profiled):
    """Quintic point-to-point move: zero velocity and acceleration at both ends.

    ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` with ``tau = (t - t0) / duration``;
    the peak velocity, at mid-time, is ``15/8 (qf - q0) / duration`` and the peak
    acceleration ``10/sqrt(3) (qf - q0) / duration^2``.  Position, velocity and
    acceleration are continuous everywhere, the hold before and after included.

    Parameters
    ----------
    q0, qf : array_like, shape (n,)
        Start and final joint positions.
    duration : float
        Time for the move (s); > 0, or >= 0 when ``q0 == qf`` (a constant trajectory).
    t0 : float
        Start time (s).

    Raises
    ------
    ValueError
        Different lengths, values that are not finite real numbers, a
        non-positive duration for a move, or one so short that the peak
        acceleration is not a finite number.
    """

    q0: np.ndarray
    qf: np.ndarray
    duration: float
    t0: float = 0.0

    def __post_init__(self):
        self._init_fixed_shape("Quintic", _QUINTIC_PEAKS)

    def _profile(self, ops, u):
        return _quintic_profile(ops, u, self.duration)


@dataclass(frozen=True, eq=False)
class Cubic(_Profiled):
    """Cubic point-to-point move: zero velocity at both ends.

    ``s(tau) = 3 tau^2 - 2 tau^3``; the peak velocity is ``1.5 (qf - q0) / duration``.
    The acceleration jumps at the ends (``+-6 (qf - q0) / duration^2`` inside,
    0 in the hold); at exactly ``t0`` and ``t0 + duration`` it takes the value
    from inside the move.

    Parameters
    ----------
    q0, qf : array_like, shape (n,)
        Start and final joint positions.
    duration : float
        Time for the move (s); > 0, or >= 0 when ``q0 == qf``.
    t0 : float
        Start time (s).

    Raises
    ------
    ValueError
        As `Quintic`.
    """

    q0: np.ndarray
    qf: np.ndarray
    duration: float
    t0: float = 0.0

    def __post_init__(self):
        self._init_fixed_shape("Cubic", _CUBIC_PEAKS)

    def _profile(self, ops, u):
        return _cubic_profile(ops, u, self.duration)


@dataclass(frozen=True, eq=False)
class Trapezoidal(_Profiled):
    """Linear segment with parabolic blends (LSPB, trapezoidal velocity).

    All joints follow one normalised profile: constant acceleration for the
    blend time, cruise, constant deceleration for the blend time.

    * With ``duration`` given, the cruise velocity is 1.5x the mean velocity
      ``(qf - q0) / duration`` (Corke's default) and the blends last
      ``duration / 3``; the peak acceleration is ``4.5 (qf - q0) / duration^2``.
      Limits given as well are checked.
    * With only ``qd_max`` and ``qdd_max``, the move takes the shortest
      duration that keeps every joint within both.  For one joint (or when
      the same joint binds both limits) that is the textbook minimum time
      ``D / V + V / A`` in its distance D and limits V, A, or, when it would
      reach V only after half the distance, a triangular profile (no cruise)
      of ``2 sqrt(D / A)``.  In general the normalised profile cruises at
      ``v = min_j V_j / |D_j|`` and accelerates at ``a = min_j A_j / |D_j|``,
      ``duration = 1 / v + v / a`` (triangular, ``2 / sqrt(a)``, when
      ``v^2 >= a``): when different joints bind the two limits this is
      longer than the slowest joint alone would need, the price of keeping
      the joints in sync.

    Parameters
    ----------
    q0, qf : array_like, shape (n,)
        Start and final joint positions.
    duration : float, optional
        > 0 (>= 0 when ``q0 == qf``).  Omit it to get the minimum-time move.
    qd_max, qdd_max : float or array_like, shape (n,), optional
        Velocity and acceleration limit magnitudes, per joint or one for all;
        positive.  Both are needed when ``duration`` is omitted.
    t0 : float
        Start time (s).

    Attributes
    ----------
    duration : float
        The given or computed duration (s).
    blend_time : float
        Length of each acceleration phase (s); ``duration / 2`` for a triangular profile.
    cruise_velocity : ndarray, shape (n,)
        Velocity of each joint in the linear segment (the peak velocity; for a
        triangular profile the velocity at mid-time).
    acceleration : ndarray, shape (n,)
        Acceleration of each joint in the first blend (the second has the opposite sign).

    Raises
    ------
    ValueError
        As `Quintic`; also a joint whose peak velocity or acceleration exceeds
        a given limit (the message names it, says by how much, and gives the
        shortest feasible duration), non-positive limits, or neither a
        duration nor both limits.
    """

    q0: np.ndarray
    qf: np.ndarray
    duration: float | None = None
    qd_max: np.ndarray | None = None
    qdd_max: np.ndarray | None = None
    t0: float = 0.0
    blend_time: float = field(init=False)
    cruise_velocity: np.ndarray = field(init=False)
    acceleration: np.ndarray = field(init=False)


    def __post_init__(self):
        who = "Trapezoidal"
        self._init_common(who)
        n = self.n
        vmax = _limit(self.qd_max, n, f"{who}: qd_max")
        amax = _limit(self.qdd_max, n, f"{who}: qdd_max")
        object.__setattr__(self, "qd_max", vmax)
        object.__setattr__(self, "qdd_max", amax)
        D = self._delta
        if self.duration is not None:
            T = _duration(self.duration, self._moves, who)
            if self._moves:
                hint = ""
                if vmax is not None and amax is not None:
                    fastest = _ceil_sig(_lspb_min_time(D, vmax, amax)[0])
                    hint = f" (leave duration out for the minimum-time profile: {fastest:.6g} s)"
                _check_limits(who, D, T, _LSPB_PEAKS, vmax, amax, hint)
                v, tb = 1.5 / T, T / 3.0
            else:
                v, tb = 0.0, T / 3.0
        elif vmax is None or amax is None:
            missing = " and ".join(name for name, x in (("qd_max", vmax), ("qdd_max", amax)) if x is None)
            raise ValueError(
                f"{who}: give a duration, or both qd_max and qdd_max for the minimum-time move; {missing} missing"
            )
        elif self._moves:
            T, v, tb = _lspb_min_time(D, vmax, amax)
        else:
            T, v, tb = 0.0, 0.0, 0.0
        a = v / tb if tb > 0 else 0.0
        if self._moves:
            _check_scale(who, D, T, v, a, from_limits=self.duration is None)
        object.__setattr__(self, "duration", T)
        object.__setattr__(self, "blend_time", tb)
        object.__setattr__(self, "cruise_velocity", _readonly(v * D))
        object.__setattr__(self, "acceleration", _readonly(a * D))
        # The normalised profile: ds/dt = v while cruising, d2s/dt2 = +-a in the blends.
        object.__setattr__(self, "_v", v)
        object.__setattr__(self, "_a", a)

    def _profile(self, ops, u):
        return _lspb_profile(ops, u, self.duration, self.blend_time, self._v, self._a)


def _lspb_min_time(D, vmax, amax):
    """Minimum-time LSPB for all joints in sync: (duration, normalised cruise speed, blend time).

    Joint j moves |D_j| s, so the normalised speed and acceleration are bounded
    by the tightest joint: v <= min V_j / |D_j|, a <= min A_j / |D_j|.  With
    a at its bound, T = 1/v + v/a falls as v grows up to sqrt(a), where the
    cruise vanishes (triangular profile).
    """
    moving = D != 0.0
    absD = np.abs(D[moving])
    v_lim = float(np.min(vmax[moving] / absD))
    a = float(np.min(amax[moving] / absD))
    v_tri = math.sqrt(a)
    if v_lim >= v_tri:
        tb = 1.0 / v_tri
        return 2.0 * tb, v_tri, tb
    return 1.0 / v_lim + v_lim / a, v_lim, v_lim / a


@dataclass(frozen=True, eq=False)
class ViaPoints:
    """A multi-segment trajectory through via points, one quintic per segment.

    The velocity at an interior via point is, per joint, the mean of the
    slopes ``(q[k+1] - q[k]) / (times[k+1] - times[k])`` of the two adjacent
    segments when they have the same sign, else 0 (so the trajectory does not
    overshoot a via point where the joint turns back); it is 0 at the first and
    last points.  The acceleration is 0 at every via point.  Position,
    velocity and acceleration are continuous.

    Parameters
    ----------
    points : array_like, shape (K, n)
        The poses to pass through, K >= 2.
    times : array_like, shape (K,)
        Strictly increasing arrival times (s); ``times[0]`` is the start time.

    Attributes
    ----------
    t0 : float
        ``times[0]``.
    duration : float
        ``times[-1] - times[0]``.
    velocities : ndarray, shape (K, n)
        The velocity at each via point.

    Raises
    ------
    ValueError
        A points array that is not (K, n) with K >= 2, times of the wrong
        length, non-finite values, or times that do not increase.
    """

    points: np.ndarray
    times: np.ndarray
    t0: float = field(init=False)
    duration: float = field(init=False)
    velocities: np.ndarray = field(init=False)

    def __post_init__(self):
        who = "ViaPoints"
        expected = "poses, shape (K, n) with K >= 2"
        P = _inputs.reals(self.points, f"{who}: points", expected)
        if P.ndim != 2 or P.shape[0] < 2 or P.shape[1] < 1:
            raise ValueError(f"{who}: points: expected {expected}, got shape {P.shape}")
        P = np.array(_inputs.states(P, P.shape[1], f"{who}: points")[0])
        ts = np.array(_inputs.vector(self.times, P.shape[0], f"{who}: times", unit="s"))
        steps = np.diff(ts)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise ValueError(
                f"{who}: times must be strictly increasing; "
                f"times[{k}] = {ts[k]} is not after times[{k - 1}] = {ts[k - 1]}"
            )
        slopes = np.diff(P, axis=0) / steps[:, None]
        V = np.zeros_like(P)
        same = np.sign(slopes[:-1]) * np.sign(slopes[1:]) > 0
        V[1:-1] = np.where(same, 0.5 * (slopes[:-1] + slopes[1:]), 0.0)
        # Quintic Hermite coefficients in tau = (t - t_k) / h_k, zero end accelerations:
        # q = c0 + c1 tau + c3 tau^3 + c4 tau^4 + c5 tau^5 (c2 = 0).
        h = steps[:, None]
        dq = P[1:] - P[:-1]
        v0, v1 = V[:-1] * h, V[1:] * h
        coeffs = np.stack(
            [
                P[:-1],
                v0,
                np.zeros_like(dq),
                10 * dq - 6 * v0 - 4 * v1,
                -15 * dq + 8 * v0 + 7 * v1,
                6 * dq - 3 * v0 - 3 * v1,
            ],
            axis=1,
        )  # (K - 1, 6, n)
        # Segments so short (or poses so far apart) that the accelerations overflow would give inf and NaN.
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            peak = 60.0 * np.abs(coeffs).max(axis=(1, 2)) / (steps * steps)
        if not np.all(np.isfinite(peak)):
            k = int(np.flatnonzero(~np.isfinite(peak))[0])
            raise ValueError(
                f"{who}: times: the segment from times[{k}] = {ts[k]:g} to times[{k + 1}] = {ts[k + 1]:g} s is too "
                "short for its poses: its acceleration is not a finite number"
            )
        for a in (P, ts, V, coeffs):
            a.setflags(write=False)
        object.__setattr__(self, "points", P)
        object.__setattr__(self, "times", ts)
        object.__setattr__(self, "velocities", V)
        object.__setattr__(self, "t0", float(ts[0]))
        object.__setattr__(self, "duration", float(ts[-1] - ts[0]))
        object.__setattr__(self, "_coeffs", coeffs)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.points.shape[1]

    def evaluate(self, t):
        """Position, velocity and acceleration at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in s; any real value, +-inf included; not NaN.

        Returns
        -------
        q, qd, qdd : ndarray, shape (n,) for a scalar ``t``, else (N, n)
        """
        ts, scalar = _times(t)
        K = self.times.shape[0]
        # At a via time the later segment is used; both give the same values there.
        k = np.clip(np.searchsorted(self.times, ts, side="right") - 1, 0, K - 2)
        h = (self.times[k + 1] - self.times[k])[:, None]
        tau = np.clip((ts - self.times[k])[:, None] / h, 0.0, 1.0)
        c = self._coeffs[k]  # (N, 6, n)
        q, qd, qdd = _quintic_poly(c[:, 0], c[:, 1], c[:, 3], c[:, 4], c[:, 5], tau, h)
        # The holds exactly: the polynomials reproduce the end poses and zero rates only to rounding.
        before, after = ts <= self.times[0], ts >= self.times[-1]
        q[before], q[after] = self.points[0], self.points[-1]
        qd[before | after] = 0.0
        qdd[before | after] = 0.0
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def casadi(self, t):
        """The trajectory as a CasADi expression of the scalar time ``t``.

        Parameters
        ----------
        t : casadi.SX or casadi.MX, shape (1, 1)
            Symbolic time (a number or DM gives numeric DM results).

        Returns
        -------
        q, qd, qdd : casadi column vectors, shape (n, 1)
        """
        t = _symbolic_time(t)
        K = self.times.shape[0]
        out = None
        for k in range(K - 2, -1, -1):
            t_k, h = float(self.times[k]), float(self.times[k + 1] - self.times[k])
            tau = casadi.fmin(casadi.fmax((t - t_k) / h, 0.0), 1.0)
            c = [_column(t, self._coeffs[k, i]) for i in range(6)]
            seg = _quintic_poly(c[0], c[1], c[3], c[4], c[5], tau, h)
            if out is None:
                out = seg
            else:
                before = t < float(self.times[k + 1])
                out = tuple(casadi.if_else(before, a, b) for a, b in zip(seg, out))
        # The holds exactly, as in evaluate.
        zero = _column(t, np.zeros(self.n))
        for hold, pose in ((t <= float(self.times[0]), self.points[0]), (t >= float(self.times[-1]), self.points[-1])):
            q, qd, qdd = out
            out = (
                casadi.if_else(hold, _column(t, pose), q),
                casadi.if_else(hold, zero, qd),
                casadi.if_else(hold, zero, qdd),
            )
        return out


@dataclass(frozen=True, eq=False)
class PiecewisePolynomial:
    """A trajectory of polynomial pieces in local time, e.g. a planned motion (`rrr_sym.plan`).

    On piece ``k``, ``times[k] <= t <= times[k + 1]``::

        q(t) = sum_j coefficients[k, j] (t - times[k])^j,   j = 0 .. d

    Before ``times[0]`` the trajectory holds its first pose and from
    ``times[-1]`` on its last one, with zero velocity and acceleration (as
    every trajectory here); from ``times[0]`` (included: a planned motion may
    start at full acceleration) q, qd and qdd are the polynomials' own,
    so the pieces are as continuous as their coefficients make them
    (`hermite` builds C2 pieces from knot values).

    Parameters
    ----------
    times : array_like, shape (N + 1,)
        Strictly increasing knot times (s), N >= 1; ``times[0]`` is the start time.
    coefficients : array_like, shape (N, d + 1, n)
        Per piece, the coefficients of ``(t - times[k])^0 .. ^d`` for each joint (SI units per second^j).

    Attributes
    ----------
    t0, duration : float
        ``times[0]`` and ``times[-1] - times[0]`` (s).
    """

    times: np.ndarray
    coefficients: np.ndarray
    t0: float = field(init=False)
    duration: float = field(init=False)

    def __post_init__(self):
        who = "PiecewisePolynomial"
        expected = "coefficients of shape (N, d + 1, n), N >= 1"
        C = _inputs.reals(self.coefficients, f"{who}: coefficients", expected)
        if C.ndim != 3 or min(C.shape) < 1:
            raise ValueError(f"{who}: coefficients: expected {expected}, got shape {C.shape}")
        bad = np.argwhere(~np.isfinite(C))
        if bad.size:
            raise ValueError(f"{who}: coefficients: expected finite numbers, got {C[tuple(bad[0])]} at index "
                             f"{tuple(int(i) for i in bad[0])}")
        ts = np.array(_inputs.vector(self.times, C.shape[0] + 1, f"{who}: times", unit="s"))
        steps = np.diff(ts)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise ValueError(f"{who}: times must be strictly increasing; times[{k}] = {ts[k]} is not after "
                             f"times[{k - 1}] = {ts[k - 1]}")
        C = np.array(C, dtype=float)
        for a in (ts, C):
            a.setflags(write=False)
        object.__setattr__(self, "times", ts)
        object.__setattr__(self, "coefficients", C)
        object.__setattr__(self, "t0", float(ts[0]))
        object.__setattr__(self, "duration", float(ts[-1] - ts[0]))

    @classmethod
    def hermite(cls, times, q, qd, qdd=None) -> "PiecewisePolynomial":
        """The pieces through given knot values: quintic with ``qdd`` (C2), cubic without (C1).

        Parameters
        ----------
        times : array_like, shape (N + 1,)
            Strictly increasing knot times (s).
        q, qd : array_like, shape (N + 1, n)
            Position and velocity at each knot.
        qdd : array_like, shape (N + 1, n), optional
            Acceleration at each knot.
        """
        who = "PiecewisePolynomial.hermite"
        ts = _inputs.reals(times, f"{who}: times", "knot times, shape (N + 1,)")
        if ts.ndim != 1 or ts.size < 2:
            raise ValueError(f"{who}: times: expected knot times, shape (N + 1,) with N >= 1, got shape {ts.shape}")
        values = []
        for name, v in (("q", q), ("qd", qd)) + ((("qdd", qdd),) if qdd is not None else ()):
            a = _inputs.reals(v, f"{who}: {name}", f"values at the knots, shape ({ts.size}, n)")
            if a.ndim != 2 or a.shape[0] != ts.size or (values and a.shape != values[0].shape):
                raise ValueError(f"{who}: {name}: expected values at the {ts.size} knots, shape ({ts.size}, n), "
                                 f"got shape {a.shape}")
            values.append(np.asarray(_inputs.states(a, a.shape[1], f"{who}: {name}")[0], dtype=float))
        h = np.diff(ts)[:, None]
        if np.any(h <= 0):
            k = int(np.flatnonzero(h.ravel() <= 0)[0]) + 1
            raise ValueError(f"{who}: times must be strictly increasing; times[{k}] = {ts[k]} is not after "
                             f"times[{k - 1}] = {ts[k - 1]}")
        accelerations = (values[2][:-1], values[2][1:]) if qdd is not None else (None, None)
        return cls(ts, _hermite_coefficients(h, values[0][:-1], values[0][1:], values[1][:-1], values[1][1:],
                                             *accelerations))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.coefficients.shape[2]

    @property
    def degree(self) -> int:
        """The pieces' polynomial degree d."""
        return self.coefficients.shape[1] - 1

    @staticmethod
    def _horner(c, u):
        """q, dq/du, d2q/du2 of ``sum_j c[j] u^j`` (``c`` a sequence of d + 1 terms of either namespace)."""
        d = len(c) - 1
        q, qd, qdd = c[d], d * c[d], d * (d - 1) * c[d]
        for j in range(d - 1, -1, -1):
            q = q * u + c[j]
            if j >= 1:
                qd = qd * u + j * c[j]
            if j >= 2:
                qdd = qdd * u + j * (j - 1) * c[j]
        if d < 1:
            qd = 0 * q
        if d < 2:
            qdd = 0 * q
        return q, qd, qdd

    def evaluate(self, t):
        """Position, velocity and acceleration at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in s; any real value, +-inf included; not NaN.

        Returns
        -------
        q, qd, qdd : ndarray, shape (n,) for a scalar ``t``, else (N, n)
        """
        ts, scalar = _times(t)
        pieces = self.coefficients.shape[0]
        k = np.clip(np.searchsorted(self.times, ts, side="right") - 1, 0, pieces - 1)
        u = np.clip(ts - self.times[k], 0.0, (self.times[k + 1] - self.times[k]))[:, None]
        c = self.coefficients[k]  # (N, d + 1, n)
        q, qd, qdd = (np.array(a, dtype=float) for a in self._horner([c[:, j] for j in range(c.shape[1])], u))
        # from times[0] on, the first piece's own rates: a planned motion may start at full acceleration
        before, after = ts < self.times[0], ts >= self.times[-1]
        last = self._horner(list(self.coefficients[-1]), self.times[-1] - self.times[-2])[0]
        q[before], q[after] = self.coefficients[0, 0], last
        qd[before | after] = 0.0
        qdd[before | after] = 0.0
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def casadi(self, t):
        """The trajectory as a CasADi expression of the scalar time ``t``.

        The piece's coefficients are chosen by ``if_else`` on ``t`` (a graph
        of O(N (d + 1) n) operations), then evaluated once.

        Parameters
        ----------
        t : casadi.SX or casadi.MX, shape (1, 1)
            Symbolic time (a number or DM gives numeric DM results).

        Returns
        -------
        q, qd, qdd : casadi column vectors, shape (n, 1)
        """
        t = _symbolic_time(t)
        pieces, terms, n = self.coefficients.shape
        chosen = None
        for k in range(pieces - 1, -1, -1):
            piece = _column(t, np.r_[self.times[k], self.times[k + 1] - self.times[k],
                                     self.coefficients[k].ravel()])
            chosen = piece if chosen is None else casadi.if_else(t < float(self.times[k + 1]), piece, chosen)
        u = casadi.fmin(casadi.fmax(t - chosen[0], 0.0), chosen[1])
        c = [chosen[2 + j * n: 2 + (j + 1) * n] for j in range(terms)]
        q, qd, qdd = self._horner(c, u)
        zero = _column(t, np.zeros(n))
        last = self._horner(list(self.coefficients[-1]), self.times[-1] - self.times[-2])[0]
        for hold, pose in ((t < float(self.times[0]), self.coefficients[0, 0]), (t >= float(self.times[-1]), last)):
            q = casadi.if_else(hold, _column(t, pose), q)
            qd = casadi.if_else(hold, zero, qd)
            qdd = casadi.if_else(hold, zero, qdd)
        return q, qd, qdd


def _hermite_coefficients(h, q0, q1, qd0, qd1, qdd0=None, qdd1=None):
    """Coefficients (N, d + 1, n) of the pieces through values at their own two ends.

    ``h`` (N, 1): the pieces' durations; ``q0, qd0, qdd0`` (N, n) at the start
    of each piece, ``q1, qd1, qdd1`` at its end: a quintic with the
    accelerations, a cubic without.  The end values of neighbouring pieces
    need not agree (a motion whose acceleration jumps at a knot).
    """
    v0, v1 = qd0 * h, qd1 * h
    dq = q1 - q0
    if qdd0 is None:  # in tau = (t - t_k) / h: q0 + v0 tau + c2 tau^2 + c3 tau^3
        scaled = [q0, v0, 3 * dq - 2 * v0 - v1, -2 * dq + v0 + v1]
    else:
        a0, a1 = qdd0 * h * h, qdd1 * h * h
        scaled = [q0, v0, 0.5 * a0, 10 * dq - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1,
                  -15 * dq + 8 * v0 + 7 * v1 + 1.5 * a0 - a1, 6 * dq - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1]
    return np.stack([c / h**j for j, c in enumerate(scaled)], axis=1)


def _quintic_poly(c0, c1, c3, c4, c5, tau, h):
    """q, dq/dt, d2q/dt2 of c0 + c1 tau + c3 tau^3 + c4 tau^4 + c5 tau^5, tau = (t - t_k) / h."""
    tau2 = tau * tau
    q = c0 + tau * (c1 + tau2 * (c3 + tau * (c4 + tau * c5)))
    qd = (c1 + tau2 * (3 * c3 + tau * (4 * c4 + tau * 5 * c5))) / h
    qdd = tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5)) / (h * h)
    return q, qd, qdd


def point_to_point(profile: str, q0, qf, duration=None, *, t0: float = 0.0, **limits):
    """A point-to-point move with the given profile.

    Parameters
    ----------
    profile : {"quintic", "cubic", "trapezoidal"}
        The normalised profile (`Quintic`, `Cubic` or `Trapezoidal`).
    q0, qf : array_like, shape (n,)
        Start and final joint positions.
    duration : float, optional
        Time for the move (s).  Omit it (with the limits) for the shortest
        move of that profile within the limits.
    t0 : float
        Start time (s).
    **limits
        ``qd_max``, ``qdd_max``: scalars or shape (n,).  Checked against the
        move's peak velocity and acceleration (quintic: ``15/8 D/T`` and
        ``10/sqrt(3) D/T^2``; cubic: ``1.5 D/T`` and ``6 D/T^2``), or used to
        compute the duration when it is omitted.

    Returns
    -------
    Quintic, Cubic or Trapezoidal

    Raises
    ------
    ValueError
        An unknown profile or limit name, exceeded limits, and the errors of the classes.
    """
    profile = _inputs.choice(profile, PROFILES, "point_to_point: profile")
    unknown = sorted(set(limits) - {"qd_max", "qdd_max"})
    if unknown:
        raise ValueError(f"point_to_point: unknown keyword {unknown[0]!r}; the limits are qd_max and qdd_max")
    if profile == "trapezoidal":
        return Trapezoidal(q0, qf, duration, limits.get("qd_max"), limits.get("qdd_max"), t0=t0)
    cls, peaks = (Quintic, _QUINTIC_PEAKS) if profile == "quintic" else (Cubic, _CUBIC_PEAKS)
    who = f"point_to_point({profile!r})"
    q0, qf, D = _endpoints(q0, qf, who)
    vmax = _limit(limits.get("qd_max"), len(D), f"{who}: qd_max")
    amax = _limit(limits.get("qdd_max"), len(D), f"{who}: qdd_max")
    if duration is None:
        if vmax is None and amax is None:
            raise ValueError(f"{who}: give a duration, or qd_max and/or qdd_max for the shortest move within them")
        duration = _shortest_fixed_shape(D, peaks, vmax, amax)
        if D.any():
            _check_scale(who, D, duration, *_fixed_shape_rates(duration, peaks), from_limits=True)
        return cls(q0, qf, duration, t0)
    move = cls(q0, qf, duration, t0)
    if move._moves:
        _check_limits(who, D, move.duration, peaks, vmax, amax)
    return move


# -- task space ----------------------------------------------------------------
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
    (`rrr_sym.ik`) and the joints move straight from one solution to the
    other with a point-to-point profile; the tool point starts and ends
    where asked, but its path in between is not a straight line.

    * An RRR articulated arm (see `rrr_sym.ik.rrr_ik`) uses the closed form,
      the same ``shoulder``/``elbow`` branch at both ends.  Each joint moves
      directly between the two angles in (-pi, pi], never the short way
      across +-pi (which would cross the seed arm's joint limits).
    * Any other robot uses `rrr_sym.ik.numeric_ik`: the start from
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
    path = _inputs.choice(path, PATHS, f"{who}: path")
    profile = _inputs.choice(profile, PROFILES, f"{who}: profile")
    shoulder = _inputs.choice(shoulder, SHOULDERS, f"{who}: shoulder")
    elbow = _inputs.choice(elbow, ELBOWS, f"{who}: elbow")
    start = _inputs.vector(start_xyz, 3, f"{who}: start_xyz", unit="m")
    target = _inputs.vector(target_xyz, 3, f"{who}: target_xyz", unit="m")
    if control_rate is not None:
        control_rate = _inputs.number(control_rate, f"{who}: control_rate", lo=0.0, lo_open=True, unit="Hz")
    if q_guess is not None:
        q_guess = _inputs.vector(q_guess, model.n, f"{who}: q_guess")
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
        raise ValueError(f"{who}: unknown keyword {unknown[0]!r}; the limits are qd_max and qdd_max")
    vmax = _limit(limits.get("qd_max"), model.n, f"{who}: qd_max")
    amax = _limit(limits.get("qdd_max"), model.n, f"{who}: qdd_max")

    def line(T, checked=True):
        return CartesianLine(model, start, target, T, profile, shoulder, elbow, control_rate, t0, q_guess,
                             vmax if checked else None, amax if checked else None)

    if duration is not None:
        return line(duration)
    if vmax is None and amax is None:
        raise ValueError(f"{who}: give a duration, or qd_max and/or qdd_max for the shortest line within them")
    if not np.any(np.asarray(target) != np.asarray(start)):
        return line(0.0)
    # Along a fixed path q(t) = Q(s(t / T)): the rates scale exactly as 1/T and 1/T^2, so one probe
    # of 1 s gives the duration; the samples of the final line fall elsewhere on the path, hence the retries.
    probe, T = line(1.0, checked=False), 0.0
    for _ in range(4):
        ratio_v = np.max(np.abs(probe.qd) / vmax) if vmax is not None else 0.0
        ratio_a = np.max(np.abs(probe.qdd) / amax) if amax is not None else 0.0
        T = _ceil_sig(max(T, probe.duration * max(ratio_v, math.sqrt(ratio_a))))
        try:
            return line(T)
        except ValueError as exc:
            if "exceeds qd" not in str(exc):
                raise
            probe = line(T, checked=False)
    return line(T)


# -- task-space straight lines -------------------------------------------------
#: The paths `task_space_move` knows: a straight line in joint space or in task space.
PATHS = ("joint", "line")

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


def _line_profile(ops, u, profile: str, T: float):
    """s, ds/dt, d2s/dt2 of the named profile over the duration T > 0 (the trapezoid of `Trapezoidal`)."""
    if profile == "quintic":
        return _quintic_profile(ops, u, T)
    if profile == "cubic":
        return _cubic_profile(ops, u, T)
    v, tb = 1.5 / T, T / 3.0
    return _lspb_profile(ops, u, T, tb, v, v / tb)


def _pinv_apply(J, b, n: int):
    """``J^+ b`` for the 3 x n position Jacobian of full rank min(n, 3), and ``w = (J J^T)^-1 b`` (n >= 3)."""
    if n >= 3:
        w = casadi.solve(casadi.mtimes(J, J.T), b)
        return casadi.mtimes(J.T, w), w
    return casadi.solve(casadi.mtimes(J.T, J), casadi.mtimes(J.T, b)), None


def _joint_rates(J, Jd, xd, xdd, n: int):
    """qd = J^+ xd and its exact time derivative qdd (see `CartesianLine`, Notes)."""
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
class CartesianLine:
    """A straight line of the tool point in task space, with inverse kinematics along it (``ctraj``).

    The tool point moves from ``start_xyz`` to ``target_xyz`` on the straight
    segment, ``x(t) = start + s(t) (target - start)``, with the normalised
    profile ``s`` of `Quintic` (or `Cubic`, `Trapezoidal`) over ``duration``,
    as the Robotics Toolbox's ``ctraj`` does with ``tpoly``.  The joints follow
    by inverse kinematics:

    * an RRR articulated arm (`rrr_sym.ik.is_rrr_arm`) uses the closed form of
      `rrr_sym.ik.rrr_ik` on one ``shoulder``/``elbow`` branch, as a CasADi
      expression of t, exact at any time;
    * any other robot integrates ``qd = J^+ xd`` from the numeric solution
      of ``start_xyz`` (`rrr_sym.ik.numeric_ik` from ``q_guess``) with one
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
        set_("profile", _inputs.choice(self.profile, PROFILES, f"{who}: profile"))
        set_("shoulder", _inputs.choice(self.shoulder, SHOULDERS, f"{who}: shoulder"))
        set_("elbow", _inputs.choice(self.elbow, ELBOWS, f"{who}: elbow"))
        start = _readonly(np.array(_inputs.vector(self.start_xyz, 3, f"{who}: start_xyz", unit="m")))
        target = _readonly(np.array(_inputs.vector(self.target_xyz, 3, f"{who}: target_xyz", unit="m")))
        set_("start_xyz", start)
        set_("target_xyz", target)
        with np.errstate(over="ignore"):
            D = target - start
        if not np.all(np.isfinite(D)):
            raise ValueError(f"{who}: target_xyz - start_xyz overflows; expected points of a physical size (m)")
        moves = bool(np.any(D != 0.0))
        T = _inputs.number(self.duration, f"{who}: duration", lo=None if moves else 0.0, unit="s")
        if moves and T <= 0.0:
            raise ValueError(f"{who}: duration: expected a value > 0 s when start_xyz != target_xyz, got {T:g}")
        set_("duration", T)
        if moves:
            peaks = {"quintic": _QUINTIC_PEAKS, "cubic": _CUBIC_PEAKS, "trapezoidal": _LSPB_PEAKS}[self.profile]
            _check_scale(who, D, T, *_fixed_shape_rates(T, peaks))
        set_("t0", _inputs.number(self.t0, f"{who}: t0", unit="s"))
        rrr = is_rrr_arm(model)
        set_("method", "closed form" if rrr else "numeric")
        if self.control_rate is None:
            if not rrr:
                raise ValueError(
                    f"{who}: control_rate: required for robot {model.name!r}, whose inverse kinematics is numeric "
                    "(the line is solved at the controller's samples); expected a rate in Hz, got None")
            rate = _CHECK_RATE
        else:
            rate = _inputs.number(self.control_rate, f"{who}: control_rate", lo=0.0, lo_open=True, unit="Hz")
            set_("control_rate", rate)
        if T * rate > 1e7:
            blame = "control_rate" if self.control_rate is not None else f"duration (checked at {rate:g} Hz)"
            raise ValueError(f"{who}: {blame}: {rate:g} Hz over {T:g} s is {T * rate:.3g} samples; expected "
                             "at most 1e7 (a shorter move or a lower rate)")
        if self.q_guess is not None:
            set_("q_guess", _readonly(np.array(_inputs.vector(self.q_guess, n, f"{who}: q_guess"))))
        set_("qd_max", _limit(self.qd_max, n, f"{who}: qd_max"))
        set_("qdd_max", _limit(self.qdd_max, n, f"{who}: qdd_max"))

        K = max(1, math.ceil(T * rate - 1e-9)) if moves else 1
        times = _readonly(self.t0 + np.arange(K + 1) / rate)
        set_("times", times)
        set_("_rate", rate)
        set_("_params", casadi.DM(model.params))
        t = casadi.SX.sym("t")
        x = self._line(_CASADI, t - self.t0)[0]
        self._build_kinematics()
        if rrr:
            q_start = rrr_ik(model, start, self.shoulder, self.elbow).q_or_raise(f"{who}: start_xyz")
            q_t = _rrr_continuous(model, x, q_start, self.shoulder, self.elbow)
            qd_t, qdd_t = self._rates_at(q_t, t)
            reference = casadi.Function("line_reference", [t], [q_t, qd_t, qdd_t], ["t"], ["q", "qd", "qdd"])
            Q, Qd, Qdd = (np.array(v).T for v in reference.map(K + 1)(times[None, :]))
        else:
            Q = self._integrate(who, times, start)
            Qd, Qdd = (np.array(v).T for v in self._rates_at.map(K + 1)(Q.T, times[None, :]))
            reference = self._table_reference(Q, t)
        set_("_reference", reference)
        for name, value in (("q", Q), ("qd", Qd), ("qdd", Qdd)):
            set_(name, _readonly(np.ascontiguousarray(value)))
        set_("q0", _readonly(Q[0].copy()))
        set_("qf", _readonly(Q[-1].copy()))
        self._check(who)

    # -- construction -------------------------------------------------------
    def _line(self, ops, u):
        """x, xd, xdd at ``u = t - t0``, the profile written once (`_line_profile`)."""
        D = self.target_xyz - self.start_xyz
        if not np.any(D != 0.0):
            zero = casadi.DM.zeros(3) if ops is _CASADI else np.zeros(3)
            point = casadi.DM(self.start_xyz) if ops is _CASADI else self.start_xyz
            return point * 1.0 + 0.0 * u, zero * u, zero * u
        s, sd, sdd = _line_profile(ops, u, self.profile, self.duration)
        if ops is _CASADI:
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
        return _joint_rates(J, Jd, xd, xdd, n)

    def _build_kinematics(self):
        """CasADi functions of (q, t): the rates, the tool point and one RK4 step of qd = J^+ xd."""
        n = self.n
        q, t, h = casadi.SX.sym("q", n), casadi.SX.sym("t"), casadi.SX.sym("h")
        x, xd, xdd = self._line(_CASADI, t - self.t0)
        qd, qdd = self._rates(q, xd, xdd)
        object.__setattr__(self, "_rates_at", casadi.Function("line_rates", [q, t], [qd, qdd], ["q", "t"],
                                                              ["qd", "qdd"]))

        def f(q_, t_):
            J = self._position_jacobian(q_)
            return _pinv_apply(J, self._line(_CASADI, t_ - self.t0)[1], n)[0]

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
        X = self._line(_NUMPY, (times - self.t0)[:, None])[0]
        for k in range(1, times.size):
            with np.errstate(all="ignore"):
                q_next = np.array(self._step(q, times[k - 1], times[k] - times[k - 1])).ravel()
            x_k = X[k]
            if not np.all(np.isfinite(q_next)):
                q_next = q  # a singular step: the check below names it
            if _distance(model.tool_pose(q_next)[:3, 3] - x_k) > _CORRECT_TOL:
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
        miss = _distance(model.tool_pose(q)[:3, 3] - x) if np.all(np.isfinite(q)) else math.inf
        if miss > _ON_LINE_TOL:
            if self.method == "closed form":
                why = rrr_ik(model, x, self.shoulder, self.elbow).reason or f"the closed form misses it by {miss:.3g} m"
            else:
                why = (f"numeric inverse kinematics misses it by {miss:.3g} m (out of reach, or a branch the "
                       "integration cannot follow)")
            raise ValueError(f"{who}: the line from start_xyz to target_xyz leaves the workspace: "
                             f"{self._where(t, x)}: no inverse-kinematics solution: {why}")
        sv = np.linalg.svd(model.jacobian(q)[:3], compute_uv=False)
        r = min(self.n, 3)
        ratio = sv[r - 1] / sv[0] if sv[0] > 0 else 0.0
        if ratio < _SINGULAR_RATIO:
            raise ValueError(
                f"{who}: the line from start_xyz to target_xyz passes through a singular pose {self._where(t, x)}: "
                f"at the joints {_vector_text(q)} where the position Jacobian has sigma_min / sigma_max = {ratio:.3g} "
                f"(below {_SINGULAR_RATIO:g}): the joint rates would grow without bound; move the line away from "
                "the arm's singular poses (stretched out, folded, or the tool point over the base axis)")

    def _check(self, who):
        """Check every sample: on the line and regular (closed form; numeric did it while integrating),
        no jump between samples, joint limits, rate limits."""
        model, times, Q, Qd, Qdd = self.model, self.times, self.q, self.qd, self.qdd
        X = self._line(_NUMPY, (times - self.t0)[:, None])[0]
        if self.method == "closed form":
            for k in range(times.size):
                self._check_sample(who, k, times[k], X[k], Q[k])
        h = np.diff(times)[:, None]
        jump = np.abs(np.diff(Q, axis=0) - 0.5 * h * (Qd[1:] + Qd[:-1]))
        if jump.size and np.max(jump) > _JUMP_TOL:
            k, j = np.unravel_index(int(np.argmax(jump > _JUMP_TOL)), jump.shape)
            raise ValueError(
                f"{who}: the inverse kinematics changes branch on the way: between t = {times[k]:.6g} and "
                f"{times[k + 1]:.6g} s q[{j}] jumps from {Q[k, j]:.6g} to {Q[k + 1, j]:.6g}, more than its "
                f"velocity accounts for: the line passes near a singular pose {self._where(times[k + 1], X[k + 1])}")
        lo, hi = model.q_limits[:, 0], model.q_limits[:, 1]
        outside = (Q < lo) | (Q > hi)
        if np.any(outside):
            k, j = np.unravel_index(int(np.argmax(outside)), outside.shape)
            raise ValueError(
                f"{who}: the line from start_xyz to target_xyz leaves the joint limits {self._where(times[k], X[k])}: "
                f"it needs q[{j}] = {Q[k, j]:.6g}, outside [{lo[j]:.6g}, {hi[j]:.6g}]")
        for name, quantity, values, limit, power in (("qd_max", "velocity", Qd, self.qd_max, 1),
                                                     ("qdd_max", "acceleration", Qdd, self.qdd_max, 2)):
            if limit is None:
                continue
            ratio = np.abs(values) / limit
            k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            if ratio[k, j] > 1 + _LIMIT_SLACK:
                longer = _ceil_sig(self.duration * ratio[k, j] ** (1.0 / power))
                raise ValueError(
                    f"{who}: q[{j}] exceeds {name}[{j}] = {limit[j]:.6g}: its {quantity} is {values[k, j]:.6g} "
                    f"{self._where(times[k], X[k])}, with duration {self.duration:.6g} s; about {longer:.6g} s "
                    "keeps it within the limit (the rates along a line scale as 1/duration and 1/duration^2)")

    # -- the trajectory protocol -----------------------------------------------
    @property
    def n(self) -> int:
        """Number of joints."""
        return self.model.n

    def evaluate(self, t):
        """Position, velocity and acceleration at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in s; any real value, +-inf included (before the start and
            after the end the trajectory holds still); not NaN.

        Returns
        -------
        q, qd, qdd : ndarray, shape (n,) for a scalar ``t``, else (N, n)
        """
        ts, scalar = _times(t)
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
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def casadi(self, t):
        """The trajectory as a CasADi expression of the scalar time ``t``.

        Parameters
        ----------
        t : casadi.SX or casadi.MX, shape (1, 1)
            Symbolic time (a number or DM gives numeric DM results).

        Returns
        -------
        q, qd, qdd : casadi column vectors, shape (n, 1), of the same type as ``t``
        """
        t = _symbolic_time(t)
        q, qd, qdd = self._reference(t)
        return q, qd, qdd


def _vector_text(v) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"
