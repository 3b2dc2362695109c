"""The one joint-position limit check: whether joint positions lie within a robot's limits, with one slack;
and `first_beyond`, the torque needed at poses against tau_max (a plan's poses, a tuned reference).

Every place that checks positions against the limits (a task's q0/qf, the
poses inverse kinematics finds, a straight line's samples, a plan's poses,
a study's starts) asks this module, so that a pose on a limit is inside
everywhere or nowhere.
"""
from __future__ import annotations

import numpy as np

__all__ = ["LIMIT_SLACK", "within_limits", "first_outside", "first_beyond"]

#: Slack (rad or m) of every joint-position limit check: the robot files write pi as 3.14159, so a pose at
#: +-180 deg (3.1415927 rad) is 2.7e-6 rad "outside" limits of [-3.14159, 3.14159] that mean the full turn.
LIMIT_SLACK = 1e-5


def within_limits(q, q_limits, slack: float = LIMIT_SLACK):
    """Whether joint positions lie within their limits (each bound widened by ``slack``).

    Parameters
    ----------
    q : ndarray, shape (n,) or (N, n)
        Joint positions (rad or m); checked values (finite, of the right shape).
    q_limits : ndarray, shape (n, 2)
        Lower and upper limit per joint (`rrr_sym.Model.q_limits`).
    slack : float
        How far beyond a bound still counts as on it.

    Returns
    -------
    ndarray of bool, shape (n,) or (N, n)
        Per joint (and per row).
    """
    lo, hi = np.asarray(q_limits, dtype=float).T
    q = np.asarray(q, dtype=float)
    return (q >= lo - slack) & (q <= hi + slack)


def first_outside(q, q_limits, slack: float = LIMIT_SLACK):
    """The first joint of one pose outside its limits: ``(j, lo, hi)`` (j from 0), or None.

    Parameters
    ----------
    q : ndarray, shape (n,)
        Joint positions (rad or m).
    q_limits : ndarray, shape (n, 2)
        Lower and upper limit per joint; a row of NaN is a joint without limits (not checked).
    slack : float
        How far beyond a bound still counts as on it.
    """
    limits = np.asarray(q_limits, dtype=float)
    inside = within_limits(q, limits, slack) | np.isnan(limits).any(axis=1)
    if inside.all():
        return None
    j = int(np.argmin(inside))
    return j, float(limits[j, 0]), float(limits[j, 1])


def first_beyond(tau, tau_limit):
    """The first sample and joint whose torque magnitude exceeds its limit: ``(k, j)`` (from 0), or None.

    Parameters
    ----------
    tau : ndarray, shape (n,) or (N, n)
        Torques (N m or N), e.g. the gravity or the inverse dynamics at poses.
    tau_limit : ndarray, shape (n,)
        The limit per joint (> 0).
    """
    over = np.abs(np.atleast_2d(np.asarray(tau, dtype=float))) > np.asarray(tau_limit, dtype=float)
    if not over.any():
        return None
    k, j = np.argwhere(over)[0]
    return int(k), int(j)
