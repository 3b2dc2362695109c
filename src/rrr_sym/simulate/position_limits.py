"""Joint position limits in the closed loop: the reference checked against them, the motion's crossings, end stops.

The ``position_limits`` argument of `rrr_sym.simulate.simulate` and
`rrr_sym.simulate.ClosedLoop` is one of `POSITION_LIMITS`:

* ``"warn"`` (the default): a reference whose position at a controller
  sample lies outside the plant's ``q_limits`` is refused before the run
  (`check_reference`, an `rrr_sym.errors.InputError` naming the joint, the
  time, the value and the limit); the plant itself has no end stops, and
  after the run `simulate` warns (`PositionLimitWarning`, `warn_beyond`)
  for each joint that went beyond its limits.
* ``"stop"``: the same check of the reference, and the plant meets rigid,
  inelastic end stops at its limits (`end_stop`); `simulate` warns for each
  joint that met its stop.
* ``"ignore"``: neither the check nor the warning (limits the robot file
  states too narrowly, a motion studied on purpose beyond them).

In every mode the metrics ``time_beyond_position_limit`` and
``position_overshoot`` (`rrr_sym.simulate.metrics`) measure how long and how
far each joint went beyond its limits (by more than
`rrr_sym.model.limits.LIMIT_SLACK`), and ``time_on_end_stop`` how long it
rested on a stop (0 without stops); each is counted at every controller
step, kept or not, and the warnings come from them.

The end stop (``"stop"``), applied after every RK4 step of the plant:

1. a joint beyond a limit is put back on it (its position clamped);
2. a joint on a limit and moving outward is stopped by an impulse of the
   stop on that joint alone, ``lambda e_j``, with ``lambda`` chosen so
   that its velocity becomes zero: ``qd <- qd + M^-1 e_j lambda``,
   ``lambda = -qd_j / (M^-1)_jj`` (a perfectly inelastic impact,
   coefficient of restitution 0).  Through ``M^-1`` the other joints'
   velocities change as the impulse makes them; the kinetic energy falls
   by ``qd_j^2 / (2 (M^-1)_jj)``, never rises.  Joints on their stops are
   taken one after the other, each impulse on the state the one before
   left.

A joint held against its stop by the actuator or gravity is stopped again
after every step: the stop supplies whatever reaction keeps it on the
limit, and pulls never (a joint moving inward leaves the stop freely).
A joint that never reaches a stop runs exactly as without one.
"""
from __future__ import annotations

import math
import warnings

import casadi
import numpy as np

from .._core.linalg import spd_solve
from .._core.validate import choice
from ..errors import InputError
from ..model.limits import LIMIT_SLACK

__all__ = ["POSITION_LIMITS", "PositionLimitWarning", "position_limits_mode", "check_reference", "end_stop",
           "warn_beyond", "REFERENCE_BLOCK"]

#: The ways a run treats the joint position limits (see the module docstring); the first is the default.
POSITION_LIMITS = ("warn", "stop", "ignore")

#: `check_reference` evaluates the reference in blocks of this many controller samples (its memory is bounded).
REFERENCE_BLOCK = 100_000


class PositionLimitWarning(UserWarning):
    """A joint went beyond its position limits during a run (or, with end stops, met one).

    Parameters
    ----------
    message : str
        Which joint, when, how far and for how long.
    """

    def __init__(self, message: str):
        super().__init__(message)


def position_limits_mode(value) -> str:
    """The ``position_limits`` argument, checked: one of `POSITION_LIMITS`.

    Parameters
    ----------
    value : str

    Raises
    ------
    ValueError
        Anything else (named).
    """
    return choice(value, POSITION_LIMITS, "position_limits")


def _shown(value: float, kind: str) -> str:
    """A position (SI) as the project shows it: deg (and rad) for a revolute joint, m for a prismatic one."""
    if kind == "prismatic":
        return f"{value:.6g} m"
    return f"{math.degrees(value):.6g} deg ({value:.6g} rad)"


def _range(lo: float, hi: float, kind: str) -> str:
    if kind == "prismatic":
        return f"[{lo:.6g}, {hi:.6g}] m"
    return f"[{math.degrees(lo):.6g}, {math.degrees(hi):.6g}] deg"


def check_reference(trajectory, q_limits, K: int, Ts: float, types=None) -> None:
    """Refuse a reference whose position at a controller sample ``t_k = k Ts`` (k = 0..K) is outside the limits.

    A position within `rrr_sym.model.limits.LIMIT_SLACK` of a limit is on
    it (as every other check of positions against the limits says).

    Parameters
    ----------
    trajectory : a trajectory of `rrr_sym.trajectory`
    q_limits : ndarray, shape (n, 2)
        The plant's limits (SI); a row of NaN is a joint without limits.
    K : int
        The last controller sample.
    Ts : float
        The controller period (s).
    types : sequence of str, optional
        ``"revolute"``/``"prismatic"`` per joint, for the message's units (default revolute).

    Raises
    ------
    ValueError
        The first sample outside, naming the joint (from 1), the time, the
        value and the limit it passes.
    """
    limits = np.asarray(q_limits, dtype=float)
    lo, hi = limits[:, 0], limits[:, 1]
    types = tuple(types) if types is not None else ("revolute",) * len(lo)
    for first in range(0, K + 1, REFERENCE_BLOCK):
        k = np.arange(first, min(K + 1, first + REFERENCE_BLOCK))
        q = np.asarray(trajectory.evaluate(k * Ts)[0], dtype=float).reshape(len(k), -1)
        with np.errstate(invalid="ignore"):
            outside = (q > hi + LIMIT_SLACK) | (q < lo - LIMIT_SLACK)
        if not outside.any():
            continue
        row, j = np.argwhere(outside)[0]
        value, kind = float(q[row, j]), types[j]
        side, limit = ("upper", hi[j]) if value > hi[j] else ("lower", lo[j])
        raise InputError(
            f"trajectory: the reference leaves the position limits of joint {j + 1} at t = {k[row] * Ts:.6g} s: "
            f"q_des = {_shown(value, kind)}, beyond its {side} limit {_shown(float(limit), kind)} (the plant's "
            f"q_limits {_range(lo[j], hi[j], kind)}); expected a reference within the limits at every controller "
            "sample (position_limits='ignore' runs it all the same)")


def end_stop(plant) -> casadi.Function:
    """The end stops of ``plant`` at its ``q_limits``, applied to a state: ``(q, qd, p) -> (q, qd)``.

    See the module docstring for the model (clamp, then an inelastic
    impulse per joint on a stop and moving outward).  One CasADi function,
    which the compiled loop calls on its expressions and the Python loop on
    numbers: both loops run the same arithmetic.

    Parameters
    ----------
    plant : rrr_sym.Model
        Its mass matrix ``M(q, p)`` and its ``q_limits``.

    Returns
    -------
    casadi.Function
        Inputs ``q``, ``qd`` (n) and ``p`` (the plant's parameters);
        outputs ``q``, ``qd`` after the stops.
    """
    n = plant.n
    q, qd = casadi.SX.sym("q", n), casadi.SX.sym("qd", n)
    p = casadi.SX.sym("p", len(plant.params))
    limits = np.asarray(plant.q_limits, dtype=float)
    lo, hi = casadi.DM(limits[:, 0]), casadi.DM(limits[:, 1])
    # a comparison with NaN is false: a non-finite state stays non-finite, for the divergence check to see
    q_on = casadi.if_else(q > hi, hi, casadi.if_else(q < lo, lo, q))
    M = plant.casadi("mass_matrix")(q_on, p)
    columns = [spd_solve(M, casadi.DM.eye(n)[:, j], n) for j in range(n)]   # M^-1 e_j
    v = qd
    for j, c in enumerate(columns):
        outward = (q_on[j] >= hi[j]) * (v[j] > 0) + (q_on[j] <= lo[j]) * (v[j] < 0)
        stopped = v - v[j] / c[j] * c
        stopped[j] = 0.0
        v = casadi.if_else(outward, stopped, v)
    return casadi.Function("end_stop", [q, qd, p], [casadi.cse(q_on), casadi.cse(v)], ["q", "qd", "p"],
                           ["q_stop", "qd_stop"])


def warn_beyond(result, mode: str, stacklevel: int = 2) -> None:
    """Warn (`PositionLimitWarning`) for each joint of ``result`` beyond its limits, or, with ``mode`` "stop",
    on its end stop; nothing with "ignore" or for a result without ``q_limits``.

    Parameters
    ----------
    result : SimulationResult
    mode : str
        One of `POSITION_LIMITS`.
    stacklevel : int
        Of `warnings.warn`.
    """
    if mode == "ignore" or result.q_limits is None:
        return
    limits = np.asarray(result.q_limits, dtype=float)
    types = result.joint_types or ("revolute",) * limits.shape[0]
    if mode == "stop":  # counted at every controller step (time_on_end_stop), kept or not
        time, first = result.time_on_end_stop, result.first_on_end_stop
        for j in np.flatnonzero(time > 0):
            row = np.flatnonzero(np.isclose(result.t, first[j], rtol=0, atol=1e-9 * max(1.0, first[j])))
            where = f"its end stop at {_shown(float(result.q[row[0], j]), types[j])}" if row.size and \
                result.q[row[0], j] in limits[j] else f"an end stop (its limits {_range(*limits[j], types[j])})"
            warnings.warn(PositionLimitWarning(
                f"joint {j + 1} ({types[j]}) met {where} at t = {first[j]:.6g} s and was on a stop for "
                f"{time[j]:.6g} s in all (time_on_end_stop)"), stacklevel=stacklevel)
        return
    time = result.time_beyond_position_limit
    overshoot = result.position_overshoot
    first = result.first_beyond_position_limit
    for j in np.flatnonzero(time > 0):
        kind = types[j]
        warnings.warn(PositionLimitWarning(
            f"joint {j + 1} ({kind}) went beyond its position limits {_range(*limits[j], kind)} at "
            f"t = {first[j]:.6g} s, by up to {_shown(float(overshoot[j]), kind)}, for {time[j]:.6g} s in all "
            "(time_beyond_position_limit); the plant has no end stops (position_limits='stop' gives it some)"),
            stacklevel=stacklevel)
