"""Joint-space trajectories and task-space moves.

>>> import rrr_sym
>>> from rrr_sym.trajectory import Quintic, task_space_move
>>> model = rrr_sym.load("rrr")
>>> move = Quintic([0.0, 0.0, 0.0], [0.5, -0.3, 1.0], duration=2.0)
>>> q, qd, qdd = move.evaluate([0.0, 0.5, 1.0])          # each of shape (3, 3)
>>> move = task_space_move(model, [0.55, 0.0, 0.21], [0.3, 0.2, 0.4], 2.0)

Every trajectory is a frozen dataclass and a `Trajectory` (`base`) with

* ``evaluate(t)`` -> ``(q, qd, qdd)``: shape ``(n,)`` each for a scalar ``t``,
  ``(N, n)`` for a 1-D array of N times.  Before the start time ``t0`` the
  trajectory holds its first pose, after ``t0 + duration`` its last one, both
  with zero velocity and acceleration;
* ``casadi(t)`` -> ``(q, qd, qdd)``: the same trajectory as CasADi column
  vectors (n x 1) of a symbolic scalar ``t`` (SX or MX), piecewise by
  ``casadi.if_else``/``fmin``/``fmax``, for optimal-control problems.  Both
  come from one formula per profile, written over a NumPy or CasADi namespace
  (`profiles`);
* ``duration`` and ``t0`` (s).

Point-to-point moves (`Quintic`, `Cubic`, `Trapezoidal`; `point_to_point`)
move every joint along the straight line from ``q0`` to ``qf`` in joint space
with one normalised profile ``s(t)`` from 0 to 1, so all joints start and stop
together: ``q = q0 + (qf - q0) s``.  `ViaPoints` passes through a sequence of
poses, `PiecewisePolynomial` follows given polynomial pieces (`piecewise`).
`CartesianLine` (``task_space_move(..., path="line")``, `cartesian`) moves the
tool point on a straight line in task space with such a profile, the joints by
inverse kinematics at every controller sample.

The inverse kinematics lives in `rrr_sym.trajectory.ik`; its solvers are
importable from here too, since `task_space_move` builds on them.
"""
from __future__ import annotations

from .base import BaseTrajectory, Trajectory, check_trajectory
from .cartesian import PATHS, CartesianLine, task_space_move
from .ik import ELBOWS, SHOULDERS, IKSolution, numeric_ik, rrr_ik, rrr_ik_all, within_limits
from .piecewise import PiecewisePolynomial, ViaPoints
from .point_to_point import Cubic, Quintic, Trapezoidal, point_to_point
from .profiles import PROFILES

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
    "Trajectory",
    "BaseTrajectory",
    "check_trajectory",
    # re-exported from rrr_sym.trajectory.ik
    "IKSolution",
    "rrr_ik",
    "rrr_ik_all",
    "numeric_ik",
    "within_limits",
    "SHOULDERS",
    "ELBOWS",
]
