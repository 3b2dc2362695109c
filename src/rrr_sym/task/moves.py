"""A robot's default move, and a task's joint positions against the limits its manifest gives (`rrr_sym.model.limits`).

Joint positions (``q0``, ``qf``) are in the units of `rrr_sym.model.units.JointUnits`:
revolute joints in degrees (radians with ``angles = "rad"``), prismatic
joints in metres.  Without them the move is `default_move`'s.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from ..errors import InputError
from ..model.limits import LIMIT_SLACK, first_outside
from ..model.units import JointUnits
from .schema import DEFAULT_MOVE_TIME, SEED_MOVE, TaskError

def joint_units(manifest: dict, angles: str, where: str) -> JointUnits:
    """The `JointUnits` of a robot's manifest (no model loaded), revolute joints in ``angles``.

    Parameters
    ----------
    manifest : dict
        The robot's ``manifest.json``.
    angles : {"deg", "rad"}
        The unit of the revolute joints.
    where : str
        Where the robot came from, named by the `TaskError` of a manifest without joint types.
    """
    try:
        return JointUnits(SimpleNamespace(manifest=manifest), angles=angles)
    except ValueError as exc:
        raise TaskError(f"{where}: manifest.json: {exc}") from None


def default_move(manifest: dict, robot: str, angles: str = "deg") -> tuple:
    """The default move of a robot: ``(q0, qf, move_time)``, q0/qf in the input units (see `JointUnits`).

    * The seed arm (the bundled ``rrr``): the paper's move `SEED_MOVE`,
      (0, 20, -40) -> (90, 60, -30) deg, in `DEFAULT_MOVE_TIME`.
    * Any other robot, from each joint's ``q_limits`` [lo, hi] (SI) in its
      manifest, a revolute range first clipped to [-180, 180] deg: with the
      middle ``mid = (lo + hi) / 2`` and the half-range ``r = (hi - lo) / 2``,
      ``q0 = mid - r / 4`` and ``qf = mid + r / 4`` (a move over a quarter of
      the range, centred, a quarter of the range away from either limit).
      The move time is `DEFAULT_MOVE_TIME`, or longer where a quintic's peak
      speed ``1.875 r / 2 / T`` would exceed half a joint's ``qd_max``.

    Parameters
    ----------
    manifest : dict
        The robot's ``manifest.json``.
    robot : str
        The robot as the task names it (``rrr`` is the seed arm).
    angles : {"deg", "rad"}
        The unit of revolute positions in the returned q0/qf.

    Returns
    -------
    q0, qf : ndarray, shape (n,)
    move_time : float

    Raises
    ------
    ValueError
        A joint without finite ``q_limits`` lo < hi.
    """
    units = joint_units(manifest, angles, "default move")
    if robot == "rrr" and units.n == 3:
        q0, qf = (np.array(q) if angles == "deg" else np.radians(q) for q in SEED_MOVE)  # all revolute
        return q0, qf, DEFAULT_MOVE_TIME
    lo, hi, qd_max = [], [], []
    for j, (joint, kind) in enumerate(zip(manifest["joints"], units.types)):
        try:
            a, b = (float(x) for x in joint["q_limits"])
        except (KeyError, TypeError, ValueError):
            raise InputError(f"joint {j + 1} has no q_limits [lo, hi] in manifest.json to derive a default move "
                             f"from") from None
        if kind == "revolute":
            a, b = max(a, -math.pi), min(b, math.pi)
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise InputError(f"joint {j + 1}: q_limits [{a:g}, {b:g}] in manifest.json: expected finite lo < hi "
                             f"to derive a default move from")
        lo.append(a)
        hi.append(b)
        qd_max.append(float(joint.get("qd_max") or math.inf))
    lo, hi, qd_max = np.array(lo), np.array(hi), np.array(qd_max)
    mid, r = (lo + hi) / 2, (hi - lo) / 2
    q0, qf = mid - r / 4, mid + r / 4
    peak = 1.875 * (qf - q0)  # a quintic's peak speed times its duration
    move_time = max(DEFAULT_MOVE_TIME, float(np.max(peak / (0.5 * qd_max))))
    move_time = math.ceil(move_time * 10) / 10  # a round number of tenths
    return units.show("position", q0), units.show("position", qf), move_time



def outside_limits(q, manifest: dict):
    """The first joint of ``q`` (SI, shape (n,)) outside its manifest ``q_limits``: ``(j, lo, hi)``, or None.

    Parameters
    ----------
    q : ndarray, shape (n,)
        Joint positions (rad or m).
    manifest : dict
        The robot's ``manifest.json``; a joint without ``q_limits`` is not checked.
    """
    joints = manifest.get("joints", [])
    limits = [joint.get("q_limits") for joint in joints]
    limits = np.array([lim if isinstance(lim, (list, tuple)) and len(lim) == 2 else (np.nan, np.nan)
                       for lim in limits], dtype=float).reshape(-1, 2)
    return first_outside(np.asarray(q, dtype=float)[:len(limits)], limits)


def limits_text(j: int, lo: float, hi: float, units) -> str:
    """``[-180, 180] deg``: joint ``j``'s limits (SI) in ``units`` (a `JointUnits`)."""
    scale, unit = units.scale("position")[j], units.label("position", j)
    return f"[{lo * scale:.6g}, {hi * scale:.6g}] {unit}"

