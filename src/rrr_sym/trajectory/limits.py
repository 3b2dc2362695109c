"""The argument and limit checks of the moves: joint vectors, durations, finite rates, velocity and acceleration limits.

Every message starts with ``who``, the class or function being built, and
names the joint and the limit at fault.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from .._core import validate
from ..errors import InputError

__all__ = ["RATE_SLACK", "readonly", "joint_vector", "joint_endpoints", "move_duration", "check_scale",
           "fixed_shape_rates", "joint_limit", "ceil_significant", "shortest_fixed_shape", "check_limits"]

#: Velocity/acceleration checks allow this relative slack, so that the shortest
#: feasible duration a message reports is itself accepted.
RATE_SLACK = 1e-9


def readonly(a: np.ndarray) -> np.ndarray:
    """``a`` itself, made read-only (the arrays a frozen trajectory holds).

    Parameters
    ----------
    a : ndarray

    Returns
    -------
    ndarray
    """
    a.setflags(write=False)
    return a


def joint_vector(value, name: str) -> np.ndarray:
    """Joint values of shape (n,), n taken from ``value`` itself: finite float64, read-only.

    Parameters
    ----------
    value : array_like, shape (n,)
        The joint values, n >= 1.
    name : str
        What they are, to start a message.

    Returns
    -------
    ndarray, shape (n,)
        A read-only copy (the caller's array is never frozen).

    Raises
    ------
    ValueError
        A scalar, an empty or multi-dimensional array, or values that are not finite real numbers.
    """
    expected = "joint values, shape (n,) with n >= 1"
    a = validate.reals(value, name, expected)
    if np.ndim(value) == 0 or a.ndim != 1 or a.size == 0:
        found = f"a scalar {validate.describe(value)}" if np.ndim(value) == 0 else f"shape {a.shape}"
        raise InputError(f"{name}: expected {expected}, got {found}")
    return readonly(np.array(validate.vector(a, a.shape[0], name)))


def joint_endpoints(q0, qf, who: str):
    """The start and final joint positions of a move, checked, and the move ``qf - q0``.

    Parameters
    ----------
    q0, qf : array_like, shape (n,)
        Start and final joint positions.
    who : str
        The class or function checking them, to start a message.

    Returns
    -------
    q0, qf, delta : ndarray, shape (n,)
        Read-only.

    Raises
    ------
    ValueError
        Values that are not finite real numbers, different lengths, or a ``qf - q0`` that overflows.
    """
    q0 = joint_vector(q0, f"{who}: q0")
    qf = joint_vector(qf, f"{who}: qf")
    if q0.shape != qf.shape:
        raise InputError(
            f"{who}: q0 and qf must have the same length (one value per joint), got {q0.shape[0]} and {qf.shape[0]}"
        )
    with np.errstate(over="ignore"):
        delta = qf - q0
    bad = np.flatnonzero(~np.isfinite(delta))
    if bad.size:
        j = int(bad[0])
        raise InputError(f"{who}: qf - q0 overflows at joint {j} ({q0[j]:g} to {qf[j]:g}); expected joint values "
                         "of a physical size")
    return q0, qf, readonly(delta)


def move_duration(value, moves: bool, who: str) -> float:
    """The duration of a move (s): > 0 when it moves, >= 0 when it stands still.

    Parameters
    ----------
    value : float
        The duration given.
    moves : bool
        Whether ``q0 != qf``.
    who : str
        The class or function checking it, to start a message.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        Not a finite number, or out of range.
    """
    T = validate.number(value, f"{who}: duration", lo=None if moves else 0.0, unit="s")
    if moves and T <= 0.0:
        raise InputError(f"{who}: duration: expected a value > 0 s when q0 != qf, got {T:g}")
    return T


def check_scale(who: str, D, T: float, v: float, a: float, from_limits: bool = False) -> None:
    """Refuse a move whose duration or peak rates are not finite numbers.

    A duration of 1e-200 s gives a = 1e400: inf, and NaN at the ends.
    The profiles divide by T * T, which must not be a subnormal number either.

    Parameters
    ----------
    who : str
        The class or function checking it, to start a message.
    D : ndarray, shape (n,) or (3,)
        The move (joints, or the tool point for a line).
    T : float
        Its duration (s).
    v, a : float
        The peaks of ds/dt and d2s/dt2 of the normalised profile.
    from_limits : bool
        The duration was computed from qd_max and qdd_max, so the message blames them.

    Raises
    ------
    ValueError
        The duration, ``T * T`` or a peak rate is not a finite, normal number.
    """
    peak = float(np.max(np.abs(D)))
    if math.isfinite(T) and math.isfinite(v * peak) and math.isfinite(a * peak) and T * T >= sys.float_info.min:
        return
    rates = f"a peak velocity of {v * peak:g} and a peak acceleration of {a * peak:g}"
    if from_limits:
        raise InputError(f"{who}: qd_max, qdd_max: the shortest move of {peak:g} within them lasts {T:g} s, with "
                         f"{rates}; expected limits for which all three are finite numbers")
    raise InputError(f"{who}: duration: {T:g} s for a move of {peak:g} gives {rates}; expected a duration for "
                     "which both are finite numbers")


def fixed_shape_rates(T: float, peaks) -> tuple:
    """Peak ds/dt and d2s/dt2 of a fixed-shape profile of duration T > 0 (inf when T underflows to 0).

    Parameters
    ----------
    T : float
        Duration (s).
    peaks : tuple of float
        The profile's (k_v, k_a), as `rrr_sym.trajectory.profiles.QUINTIC_PEAKS`.

    Returns
    -------
    tuple of float
    """
    if T <= 0.0:
        return math.inf, math.inf
    return peaks[0] / T, peaks[1] / T / T


def joint_limit(value, n: int, name: str):
    """A per-joint limit given as a scalar or shape (n,): positive, finite; None stays None.

    Parameters
    ----------
    value : float or array_like, shape (n,), or None
        The limit.
    n : int
        Number of joints.
    name : str
        What it is, to start a message.

    Returns
    -------
    ndarray, shape (n,), read-only, or None

    Raises
    ------
    ValueError
        Values that are not positive finite numbers, or of the wrong shape.
    """
    if value is None:
        return None
    return readonly(np.array(validate.vector(value, n, name, broadcast=True, lo=0.0, lo_open=True)))


def ceil_significant(x: float, digits: int = 6) -> float:
    """``x`` rounded *up* to ``digits`` significant digits, so a reported minimum is itself feasible.

    Parameters
    ----------
    x : float
        The value; not positive returns it unchanged.
    digits : int
        Significant digits kept.

    Returns
    -------
    float
    """
    if x <= 0.0:
        return x
    scale = 10.0 ** (digits - 1 - math.floor(math.log10(x)))
    return math.ceil(x * scale * (1 - 1e-15)) / scale


def shortest_fixed_shape(D, peaks, qd_max, qdd_max) -> float:
    """Shortest duration at which a fixed-shape profile keeps every joint within the given limits.

    Parameters
    ----------
    D : ndarray, shape (n,)
        The move ``qf - q0``.
    peaks : tuple of float
        The profile's (k_v, k_a).
    qd_max, qdd_max : ndarray, shape (n,), or None
        The limits (`joint_limit`); None is no limit.

    Returns
    -------
    float
        The duration (s); inf for absurd limits, which the callers refuse with a message.
    """
    kv, ka = peaks
    absD = np.abs(D)
    T = 0.0
    with np.errstate(over="ignore"):
        if qd_max is not None:
            T = max(T, float(np.max(kv * absD / qd_max)))
        if qdd_max is not None:
            T = max(T, float(np.sqrt(np.max(ka * absD / qdd_max))))
    return T


def check_limits(who, D, T, peaks, qd_max, qdd_max, hint=""):
    """Raise ValueError naming the joint and limit exceeded the most (by ratio), if any.

    Parameters
    ----------
    who : str
        The class or function checking it, to start the message.
    D : ndarray, shape (n,)
        The move ``qf - q0``.
    T : float
        Its duration (s), > 0.
    peaks : tuple of float
        The profile's (k_v, k_a).
    qd_max, qdd_max : ndarray, shape (n,), or None
        The limits (`joint_limit`); None is no limit.
    hint : str
        Appended to the message.

    Raises
    ------
    ValueError
        A peak velocity or acceleration above its limit by more than `RATE_SLACK`: the message names the
        joint, says by how much, and gives the shortest feasible duration.
    """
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
        if ratio > 1 + RATE_SLACK and (worst is None or ratio > worst[0]):
            worst = (ratio, j, limit_name, quantity, peak[j], limit[j])
    if worst is not None:
        _, j, limit_name, quantity, peak, limit = worst
        excess = peak - limit
        shortest = ceil_significant(shortest_fixed_shape(D, peaks, qd_max, qdd_max))
        raise InputError(
            f"{who}: q[{j}] exceeds {limit_name}[{j}] = {limit:.6g}: its peak {quantity} {peak:.6g} is "
            f"{excess:.3g} ({100 * excess / limit:.3g}%) above the limit with duration {T:.6g} s; "
            f"the shortest feasible duration for this profile is {shortest:.6g} s{hint}"
        )
