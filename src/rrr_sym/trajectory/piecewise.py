"""Trajectories through many poses: `ViaPoints` (one quintic per segment) and `PiecewisePolynomial` (given pieces).

`PiecewisePolynomial.hermite` and `hermite_coefficients` build the pieces from
values at the knots, as the planner (`rrr_sym.plan`) and the path timing
(`rrr_sym.plan.path_timing`) do.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi
import numpy as np

from .._core import validate
from .base import BaseTrajectory, column_like
from ..errors import InputError

__all__ = ["ViaPoints", "PiecewisePolynomial", "hermite_coefficients"]


@dataclass(frozen=True, eq=False)
class ViaPoints(BaseTrajectory):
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
        P = validate.reals(self.points, f"{who}: points", expected)
        if P.ndim != 2 or P.shape[0] < 2 or P.shape[1] < 1:
            raise InputError(f"{who}: points: expected {expected}, got shape {P.shape}")
        P = np.array(validate.states(P, P.shape[1], f"{who}: points")[0])
        ts = np.array(validate.vector(self.times, P.shape[0], f"{who}: times", unit="s"))
        steps = np.diff(ts)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise InputError(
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
            raise InputError(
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

    def _evaluate(self, ts):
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
        return q, qd, qdd

    def _casadi(self, t):
        K = self.times.shape[0]
        out = None
        for k in range(K - 2, -1, -1):
            t_k, h = float(self.times[k]), float(self.times[k + 1] - self.times[k])
            tau = casadi.fmin(casadi.fmax((t - t_k) / h, 0.0), 1.0)
            c = [column_like(t, self._coeffs[k, i]) for i in range(6)]
            seg = _quintic_poly(c[0], c[1], c[3], c[4], c[5], tau, h)
            if out is None:
                out = seg
            else:
                before = t < float(self.times[k + 1])
                out = tuple(casadi.if_else(before, a, b) for a, b in zip(seg, out))
        # The holds exactly, as in evaluate.
        zero = column_like(t, np.zeros(self.n))
        for hold, pose in ((t <= float(self.times[0]), self.points[0]), (t >= float(self.times[-1]), self.points[-1])):
            q, qd, qdd = out
            out = (
                casadi.if_else(hold, column_like(t, pose), q),
                casadi.if_else(hold, zero, qd),
                casadi.if_else(hold, zero, qdd),
            )
        return out


@dataclass(frozen=True, eq=False)
class PiecewisePolynomial(BaseTrajectory):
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

    Notes
    -----
    ``casadi(t)`` chooses the piece's coefficients by ``if_else`` on ``t`` (a
    graph of O(N (d + 1) n) operations), then evaluates them once.
    """

    times: np.ndarray
    coefficients: np.ndarray
    t0: float = field(init=False)
    duration: float = field(init=False)

    def __post_init__(self):
        who = "PiecewisePolynomial"
        expected = "coefficients of shape (N, d + 1, n), N >= 1"
        C = validate.reals(self.coefficients, f"{who}: coefficients", expected)
        if C.ndim != 3 or min(C.shape) < 1:
            raise InputError(f"{who}: coefficients: expected {expected}, got shape {C.shape}")
        bad = np.argwhere(~np.isfinite(C))
        if bad.size:
            raise InputError(f"{who}: coefficients: expected finite numbers, got {C[tuple(bad[0])]} at index "
                             f"{tuple(int(i) for i in bad[0])}")
        ts = np.array(validate.vector(self.times, C.shape[0] + 1, f"{who}: times", unit="s"))
        steps = np.diff(ts)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise InputError(f"{who}: times must be strictly increasing; times[{k}] = {ts[k]} is not after "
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
        ts = validate.reals(times, f"{who}: times", "knot times, shape (N + 1,)")
        if ts.ndim != 1 or ts.size < 2:
            raise InputError(f"{who}: times: expected knot times, shape (N + 1,) with N >= 1, got shape {ts.shape}")
        values = []
        for name, v in (("q", q), ("qd", qd)) + ((("qdd", qdd),) if qdd is not None else ()):
            a = validate.reals(v, f"{who}: {name}", f"values at the knots, shape ({ts.size}, n)")
            if a.ndim != 2 or a.shape[0] != ts.size or (values and a.shape != values[0].shape):
                raise InputError(f"{who}: {name}: expected values at the {ts.size} knots, shape ({ts.size}, n), "
                                 f"got shape {a.shape}")
            values.append(np.asarray(validate.states(a, a.shape[1], f"{who}: {name}")[0], dtype=float))
        h = np.diff(ts)[:, None]
        if np.any(h <= 0):
            k = int(np.flatnonzero(h.ravel() <= 0)[0]) + 1
            raise InputError(f"{who}: times must be strictly increasing; times[{k}] = {ts[k]} is not after "
                             f"times[{k - 1}] = {ts[k - 1]}")
        accelerations = (values[2][:-1], values[2][1:]) if qdd is not None else (None, None)
        return cls(ts, hermite_coefficients(h, values[0][:-1], values[0][1:], values[1][:-1], values[1][1:],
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
    def horner(c, u):
        """The polynomial ``q(u) = sum_j c[j] u^j`` and its first two derivatives in u, by Horner's rule.

        One piece's evaluation (`coefficients` ``[k]`` along its local time
        u from the piece's start), in NumPy or CasADi alike: the terms and
        ``u`` may be arrays (broadcast together) or CasADi expressions.

        Parameters
        ----------
        c : sequence of d + 1 terms
            The coefficients, the constant term first.
        u : float, array or CasADi expression
            Where to evaluate.

        Returns
        -------
        q, dq/du, d2q/du2 : the polynomial and its derivatives at ``u``, of the terms' kind.
        """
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

    def _evaluate(self, ts):
        pieces = self.coefficients.shape[0]
        k = np.clip(np.searchsorted(self.times, ts, side="right") - 1, 0, pieces - 1)
        u = np.clip(ts - self.times[k], 0.0, (self.times[k + 1] - self.times[k]))[:, None]
        c = self.coefficients[k]  # (N, d + 1, n)
        q, qd, qdd = (np.array(a, dtype=float) for a in self.horner([c[:, j] for j in range(c.shape[1])], u))
        # from times[0] on, the first piece's own rates: a planned motion may start at full acceleration
        before, after = ts < self.times[0], ts >= self.times[-1]
        last = self.horner(list(self.coefficients[-1]), self.times[-1] - self.times[-2])[0]
        q[before], q[after] = self.coefficients[0, 0], last
        qd[before | after] = 0.0
        qdd[before | after] = 0.0
        return q, qd, qdd

    def _casadi(self, t):
        pieces, terms, n = self.coefficients.shape
        chosen = None
        for k in range(pieces - 1, -1, -1):
            piece = column_like(t, np.r_[self.times[k], self.times[k + 1] - self.times[k],
                                     self.coefficients[k].ravel()])
            chosen = piece if chosen is None else casadi.if_else(t < float(self.times[k + 1]), piece, chosen)
        u = casadi.fmin(casadi.fmax(t - chosen[0], 0.0), chosen[1])
        c = [chosen[2 + j * n: 2 + (j + 1) * n] for j in range(terms)]
        q, qd, qdd = self.horner(c, u)
        zero = column_like(t, np.zeros(n))
        last = self.horner(list(self.coefficients[-1]), self.times[-1] - self.times[-2])[0]
        for hold, pose in ((t < float(self.times[0]), self.coefficients[0, 0]), (t >= float(self.times[-1]), last)):
            q = casadi.if_else(hold, column_like(t, pose), q)
            qd = casadi.if_else(hold, zero, qd)
            qdd = casadi.if_else(hold, zero, qdd)
        return q, qd, qdd


def hermite_coefficients(h, q0, q1, qd0, qd1, qdd0=None, qdd1=None):
    """Coefficients of the pieces through values at their own two ends, for `PiecewisePolynomial`.

    A quintic per piece with the accelerations, a cubic without.  The end
    values of neighbouring pieces need not agree (a motion whose acceleration
    jumps at a knot).

    Parameters
    ----------
    h : ndarray, shape (N, 1)
        The pieces' durations (s), > 0.
    q0, q1 : ndarray, shape (N, n)
        Position at the start and at the end of each piece.
    qd0, qd1 : ndarray, shape (N, n)
        Velocity at the start and at the end of each piece.
    qdd0, qdd1 : ndarray, shape (N, n), optional
        Acceleration at the start and at the end of each piece.

    Returns
    -------
    ndarray, shape (N, d + 1, n)
        The coefficients of ``(t - times[k])^0 .. ^d``, d = 5 with the accelerations, else 3.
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
