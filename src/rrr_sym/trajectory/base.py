"""What a trajectory is: the `Trajectory` protocol, the `BaseTrajectory` the trajectories here share, and its checks.

A trajectory is what the simulator, the tuner, the stability checks and the
planner follow: an object with

* ``evaluate(t)`` -> ``(q, qd, qdd)``: shape ``(n,)`` each for a scalar ``t``,
  ``(N, n)`` for a 1-D array of N times;
* ``casadi(t)`` -> ``(q, qd, qdd)``: the same trajectory as CasADi column
  vectors (n x 1) of a symbolic scalar ``t`` (SX or MX);
* ``duration`` (s), and optionally ``t0`` (s, the start; 0 without it) and
  ``n`` (the number of joints; without it, the length of ``evaluate(0.0)[0]``).

`Trajectory` writes that contract down (a `typing.Protocol`, so any object
that has these members is one, as `check_trajectory` checks).  Every
trajectory of `rrr_sym.trajectory` and `rrr_sym.excitation.FourierTrajectory`
derive from `BaseTrajectory`, which checks the times once for all of them.
"""
from __future__ import annotations

import abc
from typing import Protocol, runtime_checkable

import casadi
import numpy as np

from .._core import validate
from ..errors import InputError

__all__ = ["Trajectory", "BaseTrajectory", "check_trajectory", "numeric_times", "symbolic_time", "column_like"]


@runtime_checkable
class Trajectory(Protocol):
    """A reference for the joints: positions, velocities and accelerations as functions of time.

    Attributes
    ----------
    duration : float
        Length of the motion (s); before its start and after its end the
        trajectory holds still.
    """

    duration: float

    def evaluate(self, t):
        """Position, velocity and acceleration at time(s) ``t``, as NumPy arrays.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in s.

        Returns
        -------
        q, qd, qdd : ndarray, shape (n,) for a scalar ``t``, else (N, n)
        """

    def casadi(self, t):
        """Position, velocity and acceleration as CasADi expressions of the scalar time ``t``.

        Parameters
        ----------
        t : casadi.SX or casadi.MX, shape (1, 1)
            Symbolic time.

        Returns
        -------
        q, qd, qdd : casadi column vectors, shape (n, 1)
        """


class BaseTrajectory(abc.ABC):
    """The front every trajectory here shares: ``evaluate`` and ``casadi`` check the time, then ask the subclass.

    A subclass provides ``n``, ``duration`` and

    * ``_evaluate(ts)``: ``q, qd, qdd``, each an ndarray of shape (N, n), at
      the times ``ts`` (an ndarray of shape (N,), checked by `numeric_times`);
    * ``_casadi(t)``: ``q, qd, qdd`` as CasADi column vectors (n x 1) of the
      type of ``t``, a 1 x 1 SX, MX or DM checked by `symbolic_time`.

    Both are written once per trajectory (usually over one namespace of
    operations for NumPy and CasADi), so the two cannot drift apart.
    """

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
        ts, scalar = numeric_times(t)
        q, qd, qdd = self._evaluate(ts)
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
        return self._casadi(symbolic_time(t))

    @abc.abstractmethod
    def _evaluate(self, ts):
        """q, qd, qdd of shape (N, n) at the checked times ``ts`` of shape (N,)."""

    @abc.abstractmethod
    def _casadi(self, t):
        """q, qd, qdd, CasADi column vectors (n x 1), at the checked 1 x 1 time ``t``."""


def check_trajectory(trajectory, n: int) -> None:
    """Refuse what is not a `Trajectory` for ``n`` joints.

    Parameters
    ----------
    trajectory : object
        The candidate: it needs callable ``evaluate`` and ``casadi`` and a
        ``duration``; its size is ``trajectory.n``, or the length of
        ``evaluate(0.0)[0]`` without one.
    n : int
        The model's number of joints.

    Raises
    ------
    ValueError
        A member missing (the message names each), or a trajectory for
        another number of joints.
    """
    missing = [a for a in ("evaluate", "casadi") if not callable(getattr(trajectory, a, None))]
    missing += [] if hasattr(trajectory, "duration") else ["duration"]
    if missing:
        raise InputError(f"trajectory: expected a trajectory of rrr_sym.trajectory for {n} joints (with evaluate, "
                         f"casadi and duration), got {validate.describe(trajectory)} (no {', '.join(missing)})")
    size = getattr(trajectory, "n", None)
    if size is None:
        size = np.size(trajectory.evaluate(0.0)[0])
    if size != n:
        raise InputError(f"trajectory: expected a trajectory for the model's {n} joints, got one for {size}")


def numeric_times(t):
    """The times of an ``evaluate`` call, checked.

    Parameters
    ----------
    t : float or array_like, shape (N,)
        Time(s) in s; +-inf are allowed (the holds), NaN is not.

    Returns
    -------
    ts : ndarray, shape (N,)
        The times as float64 (N = 1 for a scalar).
    scalar : bool
        Whether ``t`` was a scalar.

    Raises
    ------
    ValueError
        ``t`` has more than one dimension, is not real numbers, or holds a NaN.
    """
    expected = "a number or a 1-D array of times, shape (N,)"
    a = validate.reals(t, "t", expected)
    if a.ndim > 1:
        raise InputError(f"t: expected {expected}, got shape {a.shape}")
    nan = np.flatnonzero(np.isnan(a))
    if nan.size:
        raise InputError(f"t: expected times that are not NaN, got NaN at index {nan[0]}")
    return a.reshape(-1), np.ndim(t) == 0


def symbolic_time(t):
    """The time of a ``casadi`` call, checked.

    Parameters
    ----------
    t : casadi.SX, casadi.MX, casadi.DM or float
        The time (s), 1 x 1.

    Returns
    -------
    casadi.SX, casadi.MX or casadi.DM, shape (1, 1)
        SX and MX as they are; a number or a DM as a checked (finite) DM.

    Raises
    ------
    ValueError
        A CasADi value that is not 1 x 1, or a number that is not finite.
    """
    if isinstance(t, casadi.DM):
        if t.shape != (1, 1):
            raise InputError(f"t: expected a CasADi scalar (1 x 1), got shape {t.shape[0]} x {t.shape[1]}")
        t = float(t)
    if not isinstance(t, (casadi.SX, casadi.MX)):
        return casadi.DM(validate.number(t, "t", unit="s"))
    if t.shape != (1, 1):
        raise InputError(f"t: expected a CasADi scalar (1 x 1), got shape {t.shape[0]} x {t.shape[1]}")
    return t


def column_like(t, values):
    """A constant column vector of the same CasADi type as ``t``.

    Parameters
    ----------
    t : casadi.SX, casadi.MX or casadi.DM
        An expression of the type wanted (the time of a ``casadi`` call).
    values : array_like, shape (m,)
        The constants.

    Returns
    -------
    casadi.SX, casadi.MX or casadi.DM, shape (m, 1)
    """
    return type(t)(casadi.DM(np.asarray(values, dtype=float)))
