"""Point-to-point moves in joint space: `Quintic`, `Cubic`, `Trapezoidal` (LSPB), and `point_to_point` to pick one.

Each moves every joint along the straight line from ``q0`` to ``qf`` in joint
space with one normalised profile ``s(t)`` from 0 to 1 (`profiles`), so all
joints start and stop together: ``q = q0 + (qf - q0) s``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._core import validate
from .base import BaseTrajectory, column_like
from .limits import (check_limits, check_scale, ceil_significant, fixed_shape_rates, joint_endpoints, joint_limit,
                     move_duration, readonly, shortest_fixed_shape)
from .profiles import (CASADI, CUBIC_PEAKS, LSPB_PEAKS, NUMPY, PROFILES, QUINTIC_PEAKS, cubic_profile, lspb_profile,
                       quintic_profile)
from ..errors import InputError

__all__ = ["Quintic", "Cubic", "Trapezoidal", "point_to_point"]


class _Profiled(BaseTrajectory):
    """Shared evaluation for moves q = q0 + (qf - q0) s(t - t0) with one normalised profile s.

    Subclasses provide ``_profile(ops, u)``: s, ds/dt and d2s/dt2 at
    ``u = t - t0``, written once over the namespace ``ops`` (`NUMPY` or `CASADI`).
    """

    def _init_common(self, who):
        q0, qf, delta = joint_endpoints(self.q0, self.qf, who)
        object.__setattr__(self, "q0", q0)
        object.__setattr__(self, "qf", qf)
        object.__setattr__(self, "t0", validate.number(self.t0, f"{who}: t0", unit="s"))
        object.__setattr__(self, "_delta", delta)
        object.__setattr__(self, "_moves", bool(np.any(delta != 0.0)))

    def _init_fixed_shape(self, who, peaks):
        """`_init_common` and the duration of a profile whose peak rates are ``peaks`` (k_v, k_a) times D / T^k."""
        self._init_common(who)
        T = move_duration(self.duration, self._moves, who)
        object.__setattr__(self, "duration", T)
        if self._moves:
            check_scale(who, self._delta, T, *fixed_shape_rates(T, peaks))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q0.shape[0]

    def _lift(self, ops, u, q0, qf, D):
        """The joints' q, qd, qdd from the profile at ``u``; constants in the namespace's own type."""
        s, sd, sdd = self._profile(ops, u)
        # s == 1 gives qf itself: q0 + (qf - q0) can be an ulp off
        return ops.where(s >= 1.0, qf, q0 + s * D), sd * D, sdd * D

    def _evaluate(self, ts):
        if self._moves:
            return self._lift(NUMPY, (ts - self.t0)[:, None], self.q0, self.qf, self._delta)
        q = np.broadcast_to(self.q0, (ts.size, self.n)).copy()
        return q, np.zeros_like(q), np.zeros_like(q)

    def _casadi(self, t):
        if not self._moves:
            zero = column_like(t, np.zeros(self.n))
            return column_like(t, self.q0), zero, zero
        return self._lift(CASADI, t - self.t0, column_like(t, self.q0), column_like(t, self.qf),
                          column_like(t, self._delta))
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
        self._init_fixed_shape("Quintic", QUINTIC_PEAKS)

    def _profile(self, ops, u):
        return quintic_profile(ops, u, self.duration)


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
        self._init_fixed_shape("Cubic", CUBIC_PEAKS)

    def _profile(self, ops, u):
        return cubic_profile(ops, u, self.duration)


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
        vmax = joint_limit(self.qd_max, n, f"{who}: qd_max")
        amax = joint_limit(self.qdd_max, n, f"{who}: qdd_max")
        object.__setattr__(self, "qd_max", vmax)
        object.__setattr__(self, "qdd_max", amax)
        D = self._delta
        if self.duration is not None:
            T = move_duration(self.duration, self._moves, who)
            if self._moves:
                hint = ""
                if vmax is not None and amax is not None:
                    fastest = ceil_significant(_lspb_min_time(D, vmax, amax)[0])
                    hint = f" (leave duration out for the minimum-time profile: {fastest:.6g} s)"
                check_limits(who, D, T, LSPB_PEAKS, vmax, amax, hint)
                v, tb = 1.5 / T, T / 3.0
            else:
                v, tb = 0.0, T / 3.0
        elif vmax is None or amax is None:
            missing = " and ".join(name for name, x in (("qd_max", vmax), ("qdd_max", amax)) if x is None)
            raise InputError(
                f"{who}: give a duration, or both qd_max and qdd_max for the minimum-time move; {missing} missing"
            )
        elif self._moves:
            T, v, tb = _lspb_min_time(D, vmax, amax)
        else:
            T, v, tb = 0.0, 0.0, 0.0
        a = v / tb if tb > 0 else 0.0
        if self._moves:
            check_scale(who, D, T, v, a, from_limits=self.duration is None)
        object.__setattr__(self, "duration", T)
        object.__setattr__(self, "blend_time", tb)
        object.__setattr__(self, "cruise_velocity", readonly(v * D))
        object.__setattr__(self, "acceleration", readonly(a * D))
        # The normalised profile: ds/dt = v while cruising, d2s/dt2 = +-a in the blends.
        object.__setattr__(self, "_v", v)
        object.__setattr__(self, "_a", a)

    def _profile(self, ops, u):
        return lspb_profile(ops, u, self.duration, self.blend_time, self._v, self._a)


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
    profile = validate.choice(profile, PROFILES, "point_to_point: profile")
    unknown = sorted(set(limits) - {"qd_max", "qdd_max"})
    if unknown:
        raise InputError(f"point_to_point: unknown keyword {unknown[0]!r}; the limits are qd_max and qdd_max")
    if profile == "trapezoidal":
        return Trapezoidal(q0, qf, duration, limits.get("qd_max"), limits.get("qdd_max"), t0=t0)
    cls, peaks = (Quintic, QUINTIC_PEAKS) if profile == "quintic" else (Cubic, CUBIC_PEAKS)
    who = f"point_to_point({profile!r})"
    q0, qf, D = joint_endpoints(q0, qf, who)
    vmax = joint_limit(limits.get("qd_max"), len(D), f"{who}: qd_max")
    amax = joint_limit(limits.get("qdd_max"), len(D), f"{who}: qdd_max")
    if duration is None:
        if vmax is None and amax is None:
            raise InputError(f"{who}: give a duration, or qd_max and/or qdd_max for the shortest move within them")
        duration = shortest_fixed_shape(D, peaks, vmax, amax)
        if D.any():
            check_scale(who, D, duration, *fixed_shape_rates(duration, peaks), from_limits=True)
        return cls(q0, qf, duration, t0)
    move = cls(q0, qf, duration, t0)
    if move._moves:
        check_limits(who, D, move.duration, peaks, vmax, amax)
    return move
