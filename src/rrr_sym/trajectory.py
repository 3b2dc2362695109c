"""Joint-space trajectories and task-space targets.

>>> import rrr_sym
>>> from rrr_sym.trajectory import Quintic, rrr_ik, task_space_move
>>> model = rrr_sym.load("rrr")
>>> move = Quintic([0.0, 0.0, 0.0], [0.5, -0.3, 1.0], duration=2.0)
>>> q, qd, qdd = move.evaluate([0.0, 0.5, 1.0])          # each of shape (3, 3)
>>> q = rrr_ik(model, [0.3, 0.2, 0.4], shoulder="front", elbow="up")
>>> move = task_space_move(model, [0.55, 0.0, 0.21], [0.3, 0.2, 0.4], 2.0)

Every trajectory is a frozen dataclass with

* ``evaluate(t)`` -> ``(q, qd, qdd)``: shape ``(n,)`` each for a scalar ``t``,
  ``(N, n)`` for a 1-D array of N times.  Before the start time ``t0`` the
  trajectory holds its first pose, after ``t0 + duration`` its last one, both
  with zero velocity and acceleration;
* ``casadi(t)`` -> ``(q, qd, qdd)``: the same trajectory as CasADi column
  vectors (n x 1) of a symbolic scalar ``t`` (SX or MX), piecewise by
  ``casadi.if_else``/``fmin``/``fmax``, for optimal-control problems;
* ``duration`` and ``t0`` (s).

Point-to-point moves (`Quintic`, `Cubic`, `Trapezoidal`) move every joint
along the straight line from ``q0`` to ``qf`` in joint space with one
normalised profile ``s(t)`` from 0 to 1, so all joints start and stop together:
``q = q0 + (qf - q0) s``.  `ViaPoints` passes through a sequence of poses.

The inverse kinematics (`rrr_ik`, `numeric_ik`) places the tool *point*; the
tool's orientation is not controlled.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi
import numpy as np

__all__ = [
    "Quintic",
    "Cubic",
    "Trapezoidal",
    "ViaPoints",
    "point_to_point",
    "KINDS",
    "rrr_ik",
    "rrr_ik_all",
    "numeric_ik",
    "task_space_move",
    "within_limits",
    "SHOULDERS",
    "ELBOWS",
]

#: The point-to-point profiles `point_to_point` knows.
KINDS = ("quintic", "cubic", "trapezoidal")
SHOULDERS = ("front", "back")
ELBOWS = ("up", "down")

# Peak |ds/dtau| and |d2s/dtau2| of each fixed-shape normalised profile on
# tau in [0, 1]: a joint moving D in T peaks at k_v |D| / T and k_a |D| / T^2.
_QUINTIC_PEAKS = (15.0 / 8.0, 10.0 / math.sqrt(3.0))
_CUBIC_PEAKS = (1.5, 6.0)
_LSPB_PEAKS = (1.5, 4.5)  # cruise at 1.5x the mean velocity, blends of T/3

# Velocity/acceleration checks allow this relative slack, so that the shortest
# feasible duration a message reports is itself accepted.
_LIMIT_SLACK = 1e-9


# -- argument checking ---------------------------------------------------------
def _joint_vector(value, name: str, n: int | None = None) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, shape (n,); got {value!r}") from None
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name} must be a 1-D array of joint values, shape (n,) with n >= 1; got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} must have length {n}, got length {a.shape[0]}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"{name} must be finite, got {_short(name)}[{bad[0]}] = {a[bad[0]]}")
    a.setflags(write=False)
    return a


def _short(name: str) -> str:
    """The argument's own name in a label like "Quintic: q0"."""
    return name.rsplit(": ", 1)[-1]


def _endpoints(q0, qf, who: str):
    q0 = _joint_vector(q0, f"{who}: q0")
    qf = _joint_vector(qf, f"{who}: qf")
    if q0.shape != qf.shape:
        raise ValueError(
            f"{who}: q0 and qf must have the same length (one value per joint), got {q0.shape[0]} and {qf.shape[0]}"
        )
    return q0, qf


def _number(value, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def _duration(value, moves: bool, who: str) -> float:
    T = _number(value, f"{who}: duration")
    if T < 0.0 or (moves and T == 0.0):
        expected = "> 0 when q0 != qf" if moves else ">= 0"
        raise ValueError(f"{who}: duration must be {expected}, got {T}")
    return T


def _limit(value, n: int, name: str):
    """A per-joint limit given as a scalar or shape (n,): positive, finite; None stays None."""
    if value is None:
        return None
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number or one per joint, shape ({n},); got {value!r}") from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {a.shape}")
    bad = np.flatnonzero(~(np.isfinite(a) & (a > 0)))
    if bad.size:
        raise ValueError(f"{name} must be positive and finite, got {_short(name)}[{bad[0]}] = {a[bad[0]]:g}")
    a.setflags(write=False)
    return a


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
        checks.append(("qdd_max", "acceleration", ka * absD / T**2, qdd_max))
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
    """``t`` as a float array of shape (N,) and whether it was a scalar."""
    try:
        a = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"t must be a number or a 1-D array of times, got {t!r}") from None
    if a.ndim > 1:
        raise ValueError(f"t must be a number or a 1-D array of times, shape (N,); got shape {a.shape}")
    if np.isnan(a).any():
        raise ValueError("t must not be NaN")
    return a.reshape(-1), a.ndim == 0


def _symbolic_time(t):
    """``t`` as a 1 x 1 CasADi expression (SX/MX kept, numbers become DM)."""
    if not isinstance(t, (casadi.SX, casadi.MX, casadi.DM)):
        t = casadi.DM(_number(t, "t"))
    if t.shape != (1, 1):
        raise ValueError(f"t must be a CasADi scalar (1 x 1), got shape {t.shape[0]} x {t.shape[1]}")
    return t


def _column(t, values):
    """A constant column vector of the same CasADi type as ``t``."""
    return type(t)(casadi.DM(np.asarray(values, dtype=float)))


# -- point-to-point trajectories ----------------------------------------------
class _Profiled:
    """Shared evaluation for moves q = q0 + (qf - q0) s(t - t0) with one normalised profile s.

    Subclasses provide ``_profile(u)`` (NumPy, u of shape (N,), returning s,
    ds/dt, d2s/dt2) and ``_profile_casadi(u)`` for ``u = t - t0``.
    """

    def _init_common(self, who):
        q0, qf = _endpoints(self.q0, self.qf, who)
        object.__setattr__(self, "q0", q0)
        object.__setattr__(self, "qf", qf)
        object.__setattr__(self, "t0", _number(self.t0, f"{who}: t0"))
        delta = qf - q0
        delta.setflags(write=False)
        object.__setattr__(self, "_delta", delta)
        object.__setattr__(self, "_moves", bool(np.any(delta != 0.0)))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q0.shape[0]

    def evaluate(self, t):
        """Position, velocity and acceleration at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in s; any real value (before the start and after the end
            the trajectory holds still).

        Returns
        -------
        q, qd, qdd : ndarray, shape (n,) for a scalar ``t``, else (N, n)
        """
        ts, scalar = _times(t)
        if self._moves:
            s, sd, sdd = self._profile(ts - self.t0)
            D = self._delta
            # s == 1 gives qf itself: q0 + (qf - q0) can be an ulp off
            q = np.where(s[:, None] >= 1.0, self.qf, self.q0 + s[:, None] * D)
            qd = sd[:, None] * D
            qdd = sdd[:, None] * D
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
        s, sd, sdd = self._profile_casadi(t - self.t0)
        D = _column(t, self._delta)
        q = casadi.if_else(s >= 1.0, _column(t, self.qf), _column(t, self.q0) + D * s)
        return q, D * sd, D * sdd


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
        Different lengths, non-finite values or a non-positive duration for a move.
    """

    q0: np.ndarray
    qf: np.ndarray
    duration: float
    t0: float = 0.0

    def __post_init__(self):
        self._init_common("Quintic")
        object.__setattr__(self, "duration", _duration(self.duration, self._moves, "Quintic"))

    def _profile(self, u):
        T = self.duration
        tau = np.clip(u / T, 0.0, 1.0)
        # At the clamped ends every derivative of this s vanishes: the hold needs no branch.
        s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        sd = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2
        return s, sd, sdd

    def _profile_casadi(self, u):
        T = self.duration
        tau = casadi.fmin(casadi.fmax(u / T, 0.0), 1.0)
        s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        sd = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2
        return s, sd, sdd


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
    duration : float
        > 0, or >= 0 when ``q0 == qf``.
    t0 : float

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
        self._init_common("Cubic")
        object.__setattr__(self, "duration", _duration(self.duration, self._moves, "Cubic"))

    def _profile(self, u):
        T = self.duration
        tau = np.clip(u / T, 0.0, 1.0)
        inside = (u >= 0.0) & (u <= T)
        s = tau**2 * (3.0 - 2.0 * tau)
        sd = 6.0 * tau * (1.0 - tau) / T
        sdd = np.where(inside, (6.0 - 12.0 * tau) / T**2, 0.0)
        return s, sd, sdd

    def _profile_casadi(self, u):
        T = self.duration
        tau = casadi.fmin(casadi.fmax(u / T, 0.0), 1.0)
        inside = casadi.logic_and(u >= 0.0, u <= T)
        s = tau**2 * (3.0 - 2.0 * tau)
        sd = 6.0 * tau * (1.0 - tau) / T
        sdd = casadi.if_else(inside, (6.0 - 12.0 * tau) / T**2, 0.0)
        return s, sd, sdd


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
    duration : float, optional
        > 0 (>= 0 when ``q0 == qf``).  Omit it to get the minimum-time move.
    qd_max, qdd_max : float or array_like, shape (n,), optional
        Velocity and acceleration limit magnitudes, per joint or one for all;
        positive.  Both are needed when ``duration`` is omitted.
    t0 : float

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
        object.__setattr__(self, "duration", T)
        object.__setattr__(self, "blend_time", tb)
        cruise = v * D
        accel = (v / tb if tb > 0 else 0.0) * D
        cruise.setflags(write=False)
        accel.setflags(write=False)
        object.__setattr__(self, "cruise_velocity", cruise)
        object.__setattr__(self, "acceleration", accel)
        # The normalised profile: ds/dt = v while cruising, d2s/dt2 = +-a in the blends.
        object.__setattr__(self, "_v", v)
        object.__setattr__(self, "_a", v / tb if tb > 0 else 0.0)

    def _profile(self, u):
        T, tb, v, a = self.duration, self.blend_time, self._v, self._a
        uc = np.clip(u, 0.0, T)
        r = T - uc
        rising, falling = uc < tb, uc > T - tb
        s = np.where(rising, 0.5 * a * uc**2, np.where(falling, 1.0 - 0.5 * a * r**2, v * (uc - 0.5 * tb)))
        sd = np.where(rising, a * uc, np.where(falling, a * r, v))
        inside = (u >= 0.0) & (u <= T)
        sdd = np.where(inside, np.where(rising, a, np.where(falling, -a, 0.0)), 0.0)
        return s, sd, sdd

    def _profile_casadi(self, u):
        T, tb, v, a = self.duration, self.blend_time, self._v, self._a
        uc = casadi.fmin(casadi.fmax(u, 0.0), T)
        r = T - uc
        rising, falling = uc < tb, uc > T - tb
        s = casadi.if_else(rising, 0.5 * a * uc**2, casadi.if_else(falling, 1.0 - 0.5 * a * r**2, v * (uc - 0.5 * tb)))
        sd = casadi.if_else(rising, a * uc, casadi.if_else(falling, a * r, v))
        inside = casadi.logic_and(u >= 0.0, u <= T)
        sdd = casadi.if_else(inside, casadi.if_else(rising, a, casadi.if_else(falling, -a, 0.0)), 0.0)
        return s, sd, sdd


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
        try:
            P = np.array(self.points, dtype=float)
            ts = np.array(self.times, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{who}: points (shape (K, n)) and times (shape (K,)) must be numbers") from None
        if P.ndim != 2 or P.shape[0] < 2 or P.shape[1] < 1:
            raise ValueError(f"{who}: points must have shape (K, n) with K >= 2 poses, got shape {P.shape}")
        if ts.shape != (P.shape[0],):
            raise ValueError(f"{who}: times must have shape ({P.shape[0]},), one per point, got shape {ts.shape}")
        if not np.isfinite(P).all():
            k, j = np.argwhere(~np.isfinite(P))[0]
            raise ValueError(f"{who}: points must be finite, got points[{k}, {j}] = {P[k, j]}")
        if not np.isfinite(ts).all():
            k = np.flatnonzero(~np.isfinite(ts))[0]
            raise ValueError(f"{who}: times must be finite, got times[{k}] = {ts[k]}")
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


def _quintic_poly(c0, c1, c3, c4, c5, tau, h):
    """q, dq/dt, d2q/dt2 of c0 + c1 tau + c3 tau^3 + c4 tau^4 + c5 tau^5, tau = (t - t_k) / h."""
    tau2 = tau * tau
    q = c0 + tau * (c1 + tau2 * (c3 + tau * (c4 + tau * c5)))
    qd = (c1 + tau2 * (3 * c3 + tau * (4 * c4 + tau * 5 * c5))) / h
    qdd = tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5)) / (h * h)
    return q, qd, qdd


def point_to_point(kind: str, q0, qf, duration=None, *, t0: float = 0.0, **limits):
    """A point-to-point move of the given kind.

    Parameters
    ----------
    kind : {"quintic", "cubic", "trapezoidal"}
    q0, qf : array_like, shape (n,)
    duration : float, optional
        Omit it (with both limits given) for the shortest move of that kind
        within the limits.
    t0 : float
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
        An unknown kind or limit name, exceeded limits, and the errors of the classes.
    """
    if kind not in KINDS:
        raise ValueError(f"point_to_point: unknown kind {kind!r}; expected one of {', '.join(KINDS)}")
    unknown = sorted(set(limits) - {"qd_max", "qdd_max"})
    if unknown:
        raise ValueError(f"point_to_point: unknown keyword {unknown[0]!r}; the limits are qd_max and qdd_max")
    if kind == "trapezoidal":
        return Trapezoidal(q0, qf, duration, limits.get("qd_max"), limits.get("qdd_max"), t0=t0)
    cls, peaks = (Quintic, _QUINTIC_PEAKS) if kind == "quintic" else (Cubic, _CUBIC_PEAKS)
    who = f"point_to_point({kind!r})"
    q0, qf = _endpoints(q0, qf, who)
    D = qf - q0
    vmax = _limit(limits.get("qd_max"), len(D), f"{who}: qd_max")
    amax = _limit(limits.get("qdd_max"), len(D), f"{who}: qdd_max")
    if duration is None:
        if vmax is None and amax is None:
            raise ValueError(f"{who}: give a duration, or qd_max and/or qdd_max for the shortest move within them")
        duration = _shortest_fixed_shape(D, peaks, vmax, amax)
        return cls(q0, qf, duration, t0)
    move = cls(q0, qf, duration, t0)
    if move._moves:
        _check_limits(who, D, move.duration, peaks, vmax, amax)
    return move


# -- task space ----------------------------------------------------------------
@dataclass(frozen=True)
class _RRRGeometry:
    d1: float
    sigma: float  # sign of alpha1: y1 = sigma * z0
    a2: float
    L: float  # a3 + tool x: the forearm to the tool point
    theta: tuple  # DH joint-angle offsets


def _rrr_geometry(model):
    """The RRR articulated-arm geometry of ``model``, or (None, what does not match)."""
    m = model.manifest
    joints = m.get("joints", [])
    name = m.get("name", "?")
    if len(joints) != 3:
        return None, f"it has {len(joints)} joints, expected 3"
    if m.get("convention") != "standard":
        return None, f"its DH convention is {m.get('convention')!r}, expected 'standard'"
    for i, joint in enumerate(joints, start=1):
        if joint.get("type") != "revolute":
            return None, f"joint {i} is {joint.get('type')!r}, expected 'revolute'"
    missing = [k for k in ("a", "alpha", "d", "theta") if k not in joints[0]]
    if missing or "tool" not in m:
        raise ValueError(
            f"rrr_ik: the manifest of {name!r} has no DH table ({', '.join(missing) or 'tool'} missing); "
            "regenerate the model folder with `make derive`"
        )
    tol = 1e-12
    (j1, j2, j3), tool = joints, m["tool"]["xyz"]
    checks = [
        ("a1", j1["a"], 0.0),
        ("|alpha1|", abs(j1["alpha"]), math.pi / 2),
        ("alpha2", j2["alpha"], 0.0),
        ("d2", j2["d"], 0.0),
        ("alpha3", j3["alpha"], 0.0),
        ("d3", j3["d"], 0.0),
        ("tool y", tool[1], 0.0),
        ("tool z", tool[2], 0.0),
    ]
    for label, value, expected in checks:
        if abs(value - expected) > tol:
            return None, f"{label} = {value:.6g}, expected {expected:.6g}"
    L = j3["a"] + tool[0]
    if abs(j2["a"]) <= tol:
        return None, "a2 = 0, expected a non-zero upper arm"
    if abs(L) <= tol:
        return None, "a3 + tool x = 0, expected a non-zero forearm"
    theta = tuple(float(j["theta"]) for j in joints)
    return _RRRGeometry(float(j1["d"]), math.copysign(1.0, j1["alpha"]), float(j2["a"]), float(L), theta), None


def _wrap(angle):
    """Angle(s) in (-pi, pi]."""
    return math.pi - np.mod(math.pi - np.asarray(angle, dtype=float), 2 * math.pi)


def _xyz(value, who: str) -> np.ndarray:
    return _joint_vector(value, f"{who}: xyz", 3)


def rrr_ik(model, xyz, shoulder: str = "front", elbow: str = "up") -> np.ndarray:
    """Closed-form inverse kinematics of the tool point of an RRR articulated arm.

    The arm: three revolute joints, standard DH, ``a1 = 0``, ``|alpha1| = pi/2``,
    ``alpha2 = alpha3 = 0``, ``d2 = d3 = 0``, the tool point on the x axis of
    frame 3 (tool y = z = 0); the geometry is read from ``model.manifest``.
    The shoulder (the origin of frame 1) is at height ``d1`` on the base z axis,
    the upper arm has length ``|a2|`` and the forearm, to the tool point,
    ``|l3'| = |a3 + tool x|``.

    Parameters
    ----------
    model : rrr_sym.Model
    xyz : array_like, shape (3,)
        Target of the tool point in the base frame (m).
    shoulder : {"front", "back"}
        ``"front"``: frame 1's x axis points towards the target,
        ``q1 + theta1 = atan2(y, x)``; ``"back"``: half a turn from there, with
        the upper arm tilted back past the vertical.  With no shoulder offset
        the two put the elbow and the tool point at the same places in space;
        the links are turned half a turn about their own lengths.
    elbow : {"up", "down"}
        ``"up"``: the elbow (the origin of frame 2, joint 3's axis) lies above
        the straight line from the shoulder to the tool point, hence higher
        than in the ``"down"`` solution.  With ``theta3`` the offset and
        ``sigma = sign(alpha1)``, "up" is ``sign(sin(q3 + theta3)) =
        -sign(sigma a2 l3' X)``, with X the target's coordinate along frame
        1's x axis: X > 0 for "front", X < 0 for "back".  For the seed arm ``rrr`` (alpha1 = +pi/2, a2, l3' > 0, no
        offsets): front/up has ``q3 <= 0``, back/up has ``q3 >= 0``, and the
        "down" solutions the opposite sign.

    Returns
    -------
    q : ndarray, shape (3,)
        Joint angles in (-pi, pi].  Joint limits are not considered (see
        `within_limits`).

    Notes
    -----
    A target on the base axis (x = y = 0) leaves q1 free: this function picks
    ``q1 = 0`` for "front" (``q1 = pi`` for "back", up to the offset theta1),
    and "up"/"down" keep the sign of ``q3`` they have near the axis (the line
    to the tool is then vertical, so the elbow is beside it, not above).  At
    the edges of the workspace (``q3 = 0`` or ``pi``) "up" and "down" coincide.

    Raises
    ------
    ValueError
        The robot has another structure (the message names the first mismatch;
        use `numeric_ik`), unknown branch names, or the target is out of reach.
    """
    if shoulder not in SHOULDERS:
        raise ValueError(f"rrr_ik: shoulder must be one of {', '.join(SHOULDERS)}, got {shoulder!r}")
    if elbow not in ELBOWS:
        raise ValueError(f"rrr_ik: elbow must be one of {', '.join(ELBOWS)}, got {elbow!r}")
    g, mismatch = _rrr_geometry(model)
    if g is None:
        raise ValueError(
            f"rrr_ik: robot {model.manifest.get('name', '?')!r} does not have the RRR articulated-arm structure: "
            f"{mismatch}; use numeric_ik for this robot"
        )
    x, y, z = _xyz(xyz, "rrr_ik")
    rho = math.hypot(x, y)
    side = 1.0 if shoulder == "front" else -1.0
    phi = math.atan2(y, x) if rho > 0.0 else 0.0
    th1 = phi if side > 0 else phi + math.pi
    # In frame 1 the arm is a planar 2R chain: tool at (X, Y) = (side * rho, sigma * (z - d1)).
    X, Y = side * rho, g.sigma * (z - g.d1)
    R = math.hypot(X, Y)
    l2, l3 = abs(g.a2), abs(g.L)
    near, far = abs(l2 - l3), l2 + l3
    slack = 1e-12 * far
    if R > far + slack or R < near - slack:
        raise ValueError(
            f"rrr_ik: target ({x:.6g}, {y:.6g}, {z:.6g}) is out of reach: its distance from the shoulder is "
            f"{R:.6g} m, the arm reaches from {near:.6g} to {far:.6g} m"
        )
    c3 = (R * R - g.a2 * g.a2 - g.L * g.L) / (2.0 * g.a2 * g.L)
    # sin from the factored form: better conditioned than sqrt(1 - c3^2) near full stretch.
    s3 = math.sqrt(max(0.0, (far - R) * (far + R)) * max(0.0, (R - near) * (R + near))) / (2.0 * l2 * l3)
    up_sign = -math.copysign(1.0, g.sigma * g.a2 * g.L * side)
    th3 = math.atan2((up_sign if elbow == "up" else -up_sign) * s3, c3)
    th2 = math.atan2(Y, X) - math.atan2(g.L * math.sin(th3), g.a2 + g.L * math.cos(th3))
    return _wrap(np.array([th1, th2, th3]) - np.array(g.theta))


def rrr_ik_all(model, xyz) -> dict:
    """All four closed-form solutions of `rrr_ik`.

    Returns
    -------
    dict
        ``{(shoulder, elbow): q}`` for shoulder in ("front", "back") and elbow
        in ("up", "down"); each ``q`` of shape (3,).
    """
    return {(s, e): rrr_ik(model, xyz, s, e) for s in SHOULDERS for e in ELBOWS}


def within_limits(model, q):
    """Whether ``q`` lies within ``model.q_limits`` (bounds included).

    Parameters
    ----------
    q : array_like, shape (n,) or (N, n)

    Returns
    -------
    bool, or ndarray of bool, shape (N,)
    """
    a = np.asarray(q, dtype=float)
    if a.shape[-1:] != (model.n,) or a.ndim > 2:
        raise ValueError(f"within_limits: q must have shape ({model.n},) or (N, {model.n}), got {a.shape}")
    lo, hi = model.q_limits[:, 0], model.q_limits[:, 1]
    ok = np.all((a >= lo) & (a <= hi), axis=-1)
    return bool(ok) if a.ndim == 1 else ok


def numeric_ik(model, xyz, q0=None, tol: float = 1e-10, max_iter: int = 200, damping: float = 1e-2) -> np.ndarray:
    """Inverse kinematics of the tool point by damped least squares, for any robot.

    Each step is ``dq = J^T (J J^T + damping^2 I)^-1 e`` with J the position
    rows of ``model.jacobian(q)`` and e the position error, halved until the
    error shrinks.  Which solution it finds depends on the start ``q0``.

    Parameters
    ----------
    model : rrr_sym.Model
    xyz : array_like, shape (3,)
        Target of the tool point in the base frame (m).
    q0 : array_like, shape (n,), optional
        Start.  Default: the middle of each joint's range nudged by 0.1 (rad or
        m) towards its upper limit, because the middle of the ranges is often
        a singular, stretched-out pose (it is for ``rrr``) from which the
        iteration cannot move radially.
    tol : float
        Accepted distance from the target (m).
    max_iter : int
    damping : float
        Damping (m); larger is more robust near singularities, slower near the solution.

    Returns
    -------
    q : ndarray, shape (n,)
        Joint limits are not enforced (see `within_limits`).

    Raises
    ------
    ValueError
        Bad arguments, or no convergence within ``max_iter`` iterations (the
        message gives the remaining residual).
    """
    target = _xyz(xyz, "numeric_ik")
    if q0 is None:
        lo, hi = model.q_limits[:, 0], model.q_limits[:, 1]
        q = np.minimum(0.5 * (lo + hi) + 0.1, hi)
    else:
        q = np.array(_joint_vector(q0, "numeric_ik: q0", model.n))
    tol = _number(tol, "numeric_ik: tol")
    damping = _number(damping, "numeric_ik: damping")
    if tol <= 0:
        raise ValueError(f"numeric_ik: tol must be > 0, got {tol}")
    if damping < 0:
        raise ValueError(f"numeric_ik: damping must be >= 0, got {damping}")
    if int(max_iter) != max_iter or max_iter < 1:
        raise ValueError(f"numeric_ik: max_iter must be a positive integer, got {max_iter!r}")
    lam2 = damping * damping
    e = target - model.tool_pose(q)[:3, 3]
    err = float(np.linalg.norm(e))
    iterations = 0
    while err > tol and iterations < max_iter:
        iterations += 1
        J = model.jacobian(q)[:3]
        dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(3), e)
        for _ in range(30):
            q_new = q + dq
            e_new = target - model.tool_pose(q_new)[:3, 3]
            err_new = float(np.linalg.norm(e_new))
            if err_new < err:
                break
            dq = 0.5 * dq
        else:
            break  # no step along this direction helps: stuck (out of reach or singular)
        q, e, err = q_new, e_new, err_new
    if err > tol:
        x, y, z = target
        raise ValueError(
            f"numeric_ik: did not converge to ({x:.6g}, {y:.6g}, {z:.6g}): residual {err:.3g} m after "
            f"{iterations} iterations (tol {tol:.3g} m); the target may be out of reach, or try another q0"
        )
    return q


def task_space_move(
    model,
    start_xyz,
    target_xyz,
    duration=None,
    kind: str = "quintic",
    shoulder: str = "front",
    elbow: str = "up",
    *,
    t0: float = 0.0,
    q_guess=None,
    **limits,
):
    """A joint-space move of the tool point from ``start_xyz`` to ``target_xyz``.

    Both points are solved by inverse kinematics and the joints move straight
    from one solution to the other with a point-to-point profile; the tool
    point starts and ends where asked, but its path in between is not a
    straight line.

    * An RRR articulated arm (see `rrr_ik`) uses the closed form, the same
      ``shoulder``/``elbow`` branch at both ends.  Each joint moves directly
      between the two angles in (-pi, pi], never the short way across +-pi
      (which would cross the seed arm's joint limits).
    * Any other robot uses `numeric_ik`: the start from ``q_guess`` (its
      default start when None), the target from the start solution, so that
      both lie on the same branch when the points are close; ``shoulder`` and
      ``elbow`` are then ignored.

    Parameters
    ----------
    model : rrr_sym.Model
    start_xyz, target_xyz : array_like, shape (3,)
        Tool-point positions in the base frame (m).
    duration : float, optional
        Omit it, with limits, for the shortest move (see `point_to_point`).
    kind : {"quintic", "cubic", "trapezoidal"}
    shoulder : {"front", "back"}
    elbow : {"up", "down"}
    t0 : float
    q_guess : array_like, shape (n,), optional
        Start of the numeric solution for ``start_xyz``.
    **limits
        ``qd_max``, ``qdd_max`` as in `point_to_point`.

    Returns
    -------
    Quintic, Cubic or Trapezoidal

    Raises
    ------
    ValueError
        Unreachable points, non-convergence, and the errors of `point_to_point`.
    """
    if kind not in KINDS:
        raise ValueError(f"task_space_move: unknown kind {kind!r}; expected one of {', '.join(KINDS)}")
    geometry, _ = _rrr_geometry(model)
    if geometry is not None:
        q_a = rrr_ik(model, start_xyz, shoulder, elbow)
        q_b = rrr_ik(model, target_xyz, shoulder, elbow)
    else:
        q_a = numeric_ik(model, start_xyz, q0=q_guess)
        q_b = numeric_ik(model, target_xyz, q0=q_a)
    return point_to_point(kind, q_a, q_b, duration, t0=t0, **limits)
