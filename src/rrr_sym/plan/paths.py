"""Geometric paths in joint space for `rrr_sym.plan.time_optimal_path`: `JointPath` and `cartesian_path`.

A path is a curve ``q(s)`` in joint space, ``s`` from 0 to 1: `JointPath`
(the straight line between two poses) or `cartesian_path` (the tool point on
a straight line in task space, the joints by inverse kinematics).  Every path
object has ``n`` and ``evaluate(s) -> (q, q_s, q_ss)``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import casadi
import numpy as np

from .._core import validate
from ..errors import InputError
from ..trajectory import CartesianLine
from ..trajectory.cartesian import joint_rates
from ..trajectory.ik import ELBOWS, SHOULDERS, is_rrr_arm, numeric_ik, rrr_ik, rrr_ik_continuous
from ..trajectory.limits import joint_endpoints

__all__ = ["JointPath", "CartesianPath", "cartesian_path"]


def _path_parameter(s, who: str):
    """``s`` as a float array of shape (N,) in [0, 1] and whether it was a scalar."""
    expected = "a number or a 1-D array of path parameters in [0, 1], shape (N,)"
    a = validate.reals(s, f"{who}: s", expected)
    if a.ndim > 1:
        raise InputError(f"{who}: s: expected {expected}, got shape {a.shape}")
    flat = a.reshape(-1)
    bad = np.flatnonzero(~(np.isfinite(flat) & (flat >= 0.0) & (flat <= 1.0)))
    if bad.size:
        raise InputError(f"{who}: s: expected {expected}, got {flat[bad[0]]!r} at index {bad[0]}")
    return np.array(flat, dtype=float), np.ndim(s) == 0


class _Path:
    """What every path does with s: check it, evaluate the subclass's ``_evaluate`` on shape (N,)."""

    def evaluate(self, s):
        """The pose and its first two derivatives in ``s``.

        Parameters
        ----------
        s : float or array_like, shape (N,)
            Path parameter(s) in [0, 1].

        Returns
        -------
        q, q_s, q_ss : ndarray, shape (n,) for a scalar ``s``, else (N, n)
        """
        ss, scalar = _path_parameter(s, f"{type(self).__name__}.evaluate")
        if ss.size == 0:
            return tuple(np.zeros((0, self.n)) for _ in range(3))
        values = self._evaluate(ss)
        return tuple(v[0] for v in values) if scalar else tuple(values)


@dataclass(frozen=True, eq=False)
class JointPath(_Path):
    """The straight line in joint space, ``q(s) = q0 + s (qf - q0)``, s in [0, 1].

    Parameters
    ----------
    q0, qf : array_like, shape (n,)
        The poses at ``s = 0`` and ``s = 1`` (rad or m).

    Raises
    ------
    ValueError
        Different lengths or values that are not finite real numbers.
    """

    q0: np.ndarray
    qf: np.ndarray

    def __post_init__(self):
        q0, qf, delta = joint_endpoints(self.q0, self.qf, "JointPath")
        object.__setattr__(self, "q0", q0)
        object.__setattr__(self, "qf", qf)
        object.__setattr__(self, "_delta", delta)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q0.shape[0]

    def _evaluate(self, ss):
        q = np.where(ss[:, None] >= 1.0, self.qf, self.q0 + ss[:, None] * self._delta)
        return q, np.broadcast_to(self._delta, q.shape).copy(), np.zeros_like(q)


@dataclass(frozen=True, eq=False)
class CartesianPath(_Path):
    """The tool point on the straight segment from ``start`` to ``goal``, the joints by inverse kinematics.

    Build it with `cartesian_path`.  ``x(s) = start + s (goal - start)``; the
    joints are the closed form of `rrr_sym.trajectory.ik.rrr_ik` on one branch (an RRR
    arm), else damped least squares (`rrr_sym.trajectory.ik.numeric_ik`) from the
    nearest of a table of poses along the line, so the branch is the one
    `rrr_sym.trajectory.CartesianLine` follows.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot.
    start, goal : array_like, shape (3,)
        The segment's ends, tool-point positions in the base frame (m).
    shoulder : {"front", "back"}
        The closed form's shoulder branch.
    elbow : {"up", "down"}
        The closed form's elbow branch.
    q_guess : array_like, shape (n,), optional
        Start of the numeric solution for ``start``.

    Attributes
    ----------
    q0, qf : ndarray, shape (n,)
        The joints at the two ends.
    method : str
        ``"closed form"`` or ``"numeric"``.

    Notes
    -----
    With J the 3 x n position Jacobian and ``x_s = goal - start`` (``x_ss = 0``):
    ``q_s = J^+ x_s`` and ``q_ss = J^+ (-J_s q_s)`` (plus the null-space term
    of `CartesianLine` for n > 3), ``J_s = dJ/dq q_s`` by CasADi's forward AD
    of the generated Jacobian.
    """

    model: object = field(repr=False)
    start: np.ndarray
    goal: np.ndarray
    shoulder: str = "front"
    elbow: str = "up"
    q_guess: np.ndarray | None = field(default=None, repr=False)
    q0: np.ndarray = field(init=False)
    qf: np.ndarray = field(init=False)
    method: str = field(init=False)

    def __post_init__(self):
        who = "cartesian_path"
        model = self.model
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        # CartesianLine checks the whole line once (reach, singular poses, branch jumps, joint limits)
        # and, for numeric inverse kinematics, tabulates the branch; its time is our s (duration 1).
        try:
            line = CartesianLine(model, self.start, self.goal, 1.0, "cubic", self.shoulder, self.elbow,
                                 control_rate=None if is_rrr_arm(model) else 1000.0, q_guess=self.q_guess)
        except ValueError as exc:
            raise InputError(_in_path_terms(str(exc), who)) from None
        set_("shoulder", line.shoulder)
        set_("elbow", line.elbow)
        set_("start", line.start_xyz)
        set_("goal", line.target_xyz)
        set_("method", line.method)
        set_("_line", line)
        n = model.n
        s = casadi.SX.sym("s")
        q = casadi.SX.sym("q", n)
        D = casadi.DM(self.goal - self.start)
        params = casadi.DM(model.params)
        J = model.casadi("jacobian")(q, params)[:3, :]
        vecJ = casadi.reshape(J, 3 * n, 1)
        J_s = lambda q_s: casadi.reshape(casadi.jtimes(vecJ, q, q_s), 3, n)  # noqa: E731
        q_s, q_ss = joint_rates(J, J_s, D, casadi.DM.zeros(3), n)
        rates = casadi.Function("path_rates", [q], [q_s, q_ss], ["q"], ["q_s", "q_ss"])
        set_("_rates", rates)
        if self.method == "closed form":
            q_start = rrr_ik(model, self.start, self.shoulder, self.elbow).q_or_raise(f"{who}: start")
            q_of_s = rrr_ik_continuous(model, casadi.DM(self.start) + s * D, q_start, self.shoulder, self.elbow)
            set_("_pose", casadi.Function("path_pose", [s], [q_of_s], ["s"], ["q"]))
        else:
            # the table's samples are at t = k / 1000 of a cubic time scaling: their s
            tau = line.times - line.t0
            set_("_table_s", np.clip(tau * tau * (3.0 - 2.0 * tau), 0.0, 1.0))
        set_("q0", line.q0)
        set_("qf", line.qf)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.model.n

    def _poses(self, ss):
        if self.method == "closed form":
            return np.array(self._pose.map(ss.size)(ss[None, :])).T.reshape(ss.size, self.n)
        out = np.empty((ss.size, self.n))
        D = self.goal - self.start
        for k, sk in enumerate(ss):
            seed = self._line.q[int(np.argmin(np.abs(self._table_s - sk)))]
            out[k] = numeric_ik(self.model, self.start + sk * D, q0=seed, tol=1e-12).q_or_raise(
                f"cartesian_path: the point at s = {sk:.6g}")
        return out

    def _evaluate(self, ss):
        q = self._poses(ss)
        q_s, q_ss = (np.array(v).T.reshape(ss.size, self.n) for v in self._rates.map(ss.size)(q.T))
        return q, q_s, q_ss


def _in_path_terms(message: str, who: str) -> str:
    """A `CartesianLine` message about the line, in this module's terms: its names, s for its time."""
    message = re.sub(r"^CartesianLine: ", f"{who}: ", message)
    message = message.replace("start_xyz", "start").replace("target_xyz", "goal")

    def s_of(match):
        t = min(max(float(match.group(1)), 0.0), 1.0)
        return f"at s = {t * t * (3.0 - 2.0 * t):.6g}"  # the cubic time scaling of duration 1 the line was built with

    return re.sub(r"at t = ([-+0-9.eE]+) s", s_of, message)


def cartesian_path(model, start, goal, *, shoulder: str = "front", elbow: str = "up", q_guess=None) -> CartesianPath:
    """The tool point on the straight line from ``start`` to ``goal``, the joints by inverse kinematics.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot.
    start, goal : array_like, shape (3,)
        Tool-point positions in the base frame (m).
    shoulder : {"front", "back"}
        The closed form's shoulder branch (an RRR arm).
    elbow : {"up", "down"}
        The closed form's elbow branch (an RRR arm).
    q_guess : array_like, shape (n,), optional
        Start of the numeric solution for ``start`` (other robots).

    Returns
    -------
    CartesianPath

    Raises
    ------
    ValueError
        Bad arguments, or a line that leaves the workspace or the joint
        limits, passes a singular pose or changes branch (as
        `rrr_sym.trajectory.CartesianLine`, which checks it).
    """
    return CartesianPath(model, start, goal, validate.choice(shoulder, SHOULDERS, "cartesian_path: shoulder"),
                         validate.choice(elbow, ELBOWS, "cartesian_path: elbow"), q_guess)
