"""Inverse kinematics of the tool point: a closed form for RRR arms, damped least squares for any robot.

>>> import rrr_sym
>>> from rrr_sym.trajectory.ik import rrr_ik, numeric_ik
>>> model = rrr_sym.load("rrr")
>>> sol = rrr_ik(model, [0.3, 0.2, 0.4], shoulder="front", elbow="up")
>>> sol.success, sol.q.shape
(True, (3,))
>>> numeric_ik(model, [2.0, 0.0, 0.0]).success      # out of reach: not an exception
False

Every solver returns an `IKSolution` (as the Robotics Toolbox's
``roboticstoolbox.robot.IK.IKSolution``): the joint angles, whether the
target was reached, the iterations spent and the remaining distance from the
target.  A target that cannot be reached is a result (``success=False`` with
the reason), not an exception; bad arguments raise `ValueError`.  Call
`IKSolution.q_or_raise` to get the angles of a solution that must exist.

Only the tool *point* is placed; the tool's orientation is not controlled.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi
import numpy as np

from .._core import validate
from ..errors import InputError
from ..model import limits
from ..model.units import joint_types

__all__ = ["IKSolution", "rrr_ik", "rrr_ik_all", "numeric_ik", "within_limits", "is_rrr_arm", "SHOULDERS", "ELBOWS",
           "rrr_ik_continuous", "wrap_angle", "euclidean_norm"]

SHOULDERS = ("front", "back")
ELBOWS = ("up", "down")

# More iterations than this are no longer a search but a hang: the damped
# least-squares step converges in tens of iterations where it converges at all.
_MAX_ITER_LIMIT = 100_000


@dataclass(frozen=True)
class IKSolution:
    """The result of an inverse-kinematics solve.

    Attributes
    ----------
    q : ndarray, shape (n,)
        Joint values.  With ``success`` they place the tool point on the
        target; without it they are the closest pose the solver found (for
        `rrr_ik`, the arm stretched or folded towards the target), so
        ``residual`` tells how far off they are.  Read-only.
    success : bool
        Whether the tool point is within the solver's tolerance of the target.
    iterations : int
        Iterations spent (0 for the closed form).
    residual : float
        Distance from the tool point at ``q`` to the target (m), from the
        model's forward kinematics.
    reason : str
        Why the solve failed, or ``""`` on success.
    """

    q: np.ndarray
    success: bool
    iterations: int
    residual: float
    reason: str = ""

    def q_or_raise(self, what: str = "the target") -> np.ndarray:
        """The joint values of a successful solve.

        Parameters
        ----------
        what : str
            What was solved for, to start the message (e.g. ``"target_xyz"``).

        Returns
        -------
        q : ndarray, shape (n,)

        Raises
        ------
        ValueError
            The solve failed; the message gives ``what`` and the reason.
        """
        if not self.success:
            raise InputError(f"{what}: no inverse-kinematics solution: {self.reason}")
        return self.q


def _solution(model, target, q, success, iterations, reason="", residual=None):
    q = np.array(q, dtype=float)
    q.setflags(write=False)
    if residual is None:
        residual = euclidean_norm(target - model.tool_pose(q)[:3, 3])
    return IKSolution(q, bool(success), int(iterations), residual, reason)


def euclidean_norm(e) -> float:
    """The length of a vector without overflow.

    ``math.hypot`` scales, so a target 1e300 m away is 1e300 m away, not inf.

    Parameters
    ----------
    e : array_like, shape (m,)
        The vector, e.g. a position error (m).

    Returns
    -------
    float
        ``|e|``.
    """
    return math.hypot(*(float(x) for x in e))


def _point(target) -> str:
    x, y, z = target
    return f"({x:.6g}, {y:.6g}, {z:.6g})"


# -- the closed form --------------------------------------------------------------------------------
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
        raise InputError(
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


def is_rrr_arm(model) -> bool:
    """Whether `rrr_ik` applies to ``model`` (an RRR articulated arm, see there).

    Parameters
    ----------
    model : rrr_sym.Model

    Returns
    -------
    bool
    """
    return _rrr_geometry(model)[0] is not None


def wrap_angle(angle):
    """Angle(s) moved by whole turns into (-pi, pi].

    Parameters
    ----------
    angle : float or array_like
        Angle(s) (rad).

    Returns
    -------
    ndarray
        Of the shape of ``angle`` (a NumPy float for a scalar).
    """
    return math.pi - np.mod(math.pi - np.asarray(angle, dtype=float), 2 * math.pi)


def rrr_ik(model, xyz, shoulder: str = "front", elbow: str = "up") -> IKSolution:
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
        The robot.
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
        1's x axis: X > 0 for "front", X < 0 for "back".  For the seed arm
        ``rrr`` (alpha1 = +pi/2, a2, l3' > 0, no offsets): front/up has
        ``q3 <= 0``, back/up has ``q3 >= 0``, and the "down" solutions the
        opposite sign.

    Returns
    -------
    IKSolution
        ``q`` in (-pi, pi], ``iterations = 0``.  A target out of reach gives
        ``success=False``, the reason (its distance from the shoulder and the
        arm's reach) and the arm stretched (or folded) towards the target.
        Joint limits are not considered (see `within_limits`).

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
        use `numeric_ik`), unknown branch names, or ``xyz`` is not 3 finite numbers.
    """
    shoulder = validate.choice(shoulder, SHOULDERS, "rrr_ik: shoulder")
    elbow = validate.choice(elbow, ELBOWS, "rrr_ik: elbow")
    g, mismatch = _rrr_geometry(model)
    if g is None:
        raise InputError(
            f"rrr_ik: robot {model.manifest.get('name', '?')!r} does not have the RRR articulated-arm structure: "
            f"{mismatch}; use numeric_ik for this robot"
        )
    target = validate.vector(xyz, 3, "rrr_ik: xyz", unit="m")
    x, y, z = target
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
    reason = ""
    if R > far + slack or R < near - slack:
        reason = (f"target {_point(target)} is out of reach: its distance from the shoulder is {R:.6g} m, "
                  f"the arm reaches from {near:.6g} to {far:.6g} m")
        # The closest pose: the same direction, the distance clamped into the reach.
        R_reach = min(max(R, near), far)
        if R > 0.0:
            X, Y = X * R_reach / R, Y * R_reach / R
        else:
            X, Y = R_reach, 0.0
        R = R_reach
    c3 = (R * R - g.a2 * g.a2 - g.L * g.L) / (2.0 * g.a2 * g.L)
    # sin from the factored form: better conditioned than sqrt(1 - c3^2) near full stretch.
    s3 = math.sqrt(max(0.0, (far - R) * (far + R)) * max(0.0, (R - near) * (R + near))) / (2.0 * l2 * l3)
    up_sign = -math.copysign(1.0, g.sigma * g.a2 * g.L * side)
    th3 = math.atan2((up_sign if elbow == "up" else -up_sign) * s3, c3)
    th2 = math.atan2(Y, X) - math.atan2(g.L * math.sin(th3), g.a2 + g.L * math.cos(th3))
    q = wrap_angle(np.array([th1, th2, th3]) - np.array(g.theta))
    return _solution(model, target, q, not reason, 0, reason)


def rrr_ik_all(model, xyz) -> dict:
    """All four closed-form solutions of `rrr_ik`.

    Parameters
    ----------
    model : rrr_sym.Model
        An RRR articulated arm (see `rrr_ik`).
    xyz : array_like, shape (3,)
        Target of the tool point in the base frame (m).

    Returns
    -------
    dict
        ``{(shoulder, elbow): IKSolution}`` for shoulder in ("front", "back")
        and elbow in ("up", "down").
    """
    return {(s, e): rrr_ik(model, xyz, s, e) for s in SHOULDERS for e in ELBOWS}


# -- any robot --------------------------------------------------------------------------------------
def within_limits(model, q):
    """Whether ``q`` lies within ``model.q_limits`` (bounds included, with `rrr_sym.model.limits.LIMIT_SLACK`).

    Parameters
    ----------
    model : rrr_sym.Model
        The robot whose joint limits apply.
    q : array_like, shape (n,) or (N, n)
        One pose or a batch.

    Returns
    -------
    bool, or ndarray of bool, shape (N,)
    """
    a, N = validate.states(q, model.n, "within_limits: q")
    ok = np.all(limits.within_limits(a, model.q_limits), axis=-1)
    return bool(ok) if N is None else ok


def _whole_turns(model, q, start) -> np.ndarray:
    """``q`` with each revolute angle moved by whole turns into its joint limits where it fits (nearest
    ``start``), else nearest ``start``."""
    q = np.array(q, dtype=float)
    for j, kind in enumerate(joint_types(model)):
        if kind != "revolute":
            continue
        turns = np.round((start[j] - q[j]) / (2 * math.pi)) + np.arange(-3, 4)
        candidates = q[j] + 2 * math.pi * turns
        inside = candidates[limits.within_limits(candidates[:, None], model.q_limits[j:j + 1])[:, 0]]
        pool = inside if inside.size else candidates
        q[j] = pool[np.argmin(np.abs(pool - start[j]))]
    return q


def numeric_ik(model, xyz, q0=None, tol: float = 1e-10, max_iter: int = 200, damping: float = 1e-2) -> IKSolution:
    """Inverse kinematics of the tool point by damped least squares, for any robot.

    Each step is ``dq = J^T (J J^T + damping^2 I)^-1 e`` with J the position
    rows of ``model.jacobian(q)`` and e the position error, halved until the
    error shrinks.  Which solution it finds depends on the start ``q0``.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot.
    xyz : array_like, shape (3,)
        Target of the tool point in the base frame (m).
    q0 : array_like, shape (n,), optional
        Start.  Default: the middle of each joint's range nudged by 0.1 (rad or
        m) towards its upper limit, because the middle of the ranges is often
        a singular, stretched-out pose (it is for ``rrr``) from which the
        iteration cannot move radially.
    tol : float
        Accepted distance from the target (m), > 0.
    max_iter : int
        Most iterations, from 1 to 100 000.
    damping : float
        Damping (m), >= 0; larger is more robust near singularities, slower
        near the solution.

    Returns
    -------
    IKSolution
        Joint limits are not enforced (see `within_limits`), but each
        revolute angle of a solution is shifted by whole turns (which leave
        the tool point where it is) into its joint's limits where it fits,
        nearest the start; the iteration itself can wander several turns.  Without
        convergence (the target out of reach, a singular pose, or too few
        iterations) ``success`` is False, ``q`` is the last iterate and
        ``reason`` says which.

    Raises
    ------
    ValueError
        Bad arguments only.
    """
    target = validate.vector(xyz, 3, "numeric_ik: xyz", unit="m")
    if q0 is None:
        lo, hi = model.q_limits[:, 0], model.q_limits[:, 1]
        q = np.minimum(0.5 * (lo + hi) + 0.1, hi)
    else:
        q = validate.vector(q0, model.n, "numeric_ik: q0")
    tol = validate.number(tol, "numeric_ik: tol", lo=0.0, lo_open=True, unit="m")
    max_iter = validate.integer(max_iter, "numeric_ik: max_iter", lo=1, hi=_MAX_ITER_LIMIT)
    damping = validate.number(damping, "numeric_ik: damping", lo=0.0, unit="m")
    lam2 = damping * damping
    start = q.copy()
    e = target - model.tool_pose(q)[:3, 3]
    err = euclidean_norm(e)
    iterations = 0
    stuck = False
    while err > tol and iterations < max_iter:
        iterations += 1
        J = model.jacobian(q)[:3]
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # an absurdly far target: caught below
                dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(3), e)
        except np.linalg.LinAlgError:  # damping = 0 at a singular pose
            stuck = True
            break
        for _ in range(30):
            q_new = q + dq
            if np.all(np.isfinite(q_new)):
                e_new = target - model.tool_pose(q_new)[:3, 3]
                err_new = euclidean_norm(e_new)
                if err_new < err:
                    break
            dq = 0.5 * dq
        else:
            stuck = True  # no step along this direction helps: out of reach or singular
            break
        q, e, err = q_new, e_new, err_new
    if err <= tol:
        return _solution(model, target, _whole_turns(model, q, start), True, iterations, residual=err)
    if stuck:
        why = "no step reduces the distance any more: the target may be out of reach, or try another q0"
    else:
        why = (f"max_iter = {max_iter} iterations were not enough: the target may be out of reach, or raise "
               "max_iter or try another q0")
    reason = (f"did not converge to {_point(target)}: residual {err:.3g} m after {iterations} iterations "
              f"(tol {tol:.3g} m); {why}")
    return _solution(model, target, q, False, iterations, reason, residual=err)


def rrr_ik_continuous(model, xyz, q_ref, shoulder: str, elbow: str):
    """The closed form of `rrr_ik` as a CasADi expression of a symbolic point, continuous around ``q_ref``.

    Every angle of the closed form is the angle of a plane vector (the
    target's azimuth, its direction from the shoulder in the arm's plane, the
    elbow angle and the forearm's angle from the upper arm); here each is
    measured from the same vector at ``q_ref``'s point, so the joints do not
    wrap at +-pi while the point moves, and ``q_ref + (change of each
    angle)`` is returned.  That is the solution on the ``shoulder``/``elbow``
    branch as long as no angle turns by half a turn or more, which holds on
    a path that stays off the base axis and off the workspace's boundary (the
    caller checks that).  Out of reach, the elbow angle's sine is clamped at
    0, as in `rrr_ik` (the caller sees the point missed).

    Parameters
    ----------
    model : rrr_sym.Model
        An RRR articulated arm (`is_rrr_arm`).
    xyz : casadi.SX or casadi.MX, shape (3, 1)
        The point (m).
    q_ref : ndarray, shape (3,)
        ``rrr_ik(model, xyz_ref, shoulder, elbow).q`` for some point ``xyz_ref`` on the path.
    shoulder, elbow : str
        The branch, as in `rrr_ik`.

    Returns
    -------
    q : casadi column vector, shape (3, 1), of the type of ``xyz``
    """
    g, mismatch = _rrr_geometry(model)
    if g is None:
        raise InputError(f"rrr_ik: robot {model.manifest.get('name', '?')!r} is not an RRR arm: {mismatch}")
    side = 1.0 if shoulder == "front" else -1.0
    up_sign = -math.copysign(1.0, g.sigma * g.a2 * g.L * side)
    e = up_sign if elbow == "up" else -up_sign
    l2, l3 = abs(g.a2), abs(g.L)
    near2, far2 = (l2 - l3) ** 2, (l2 + l3) ** 2

    def vectors(x, y, z, sqrt, fmax):
        """The four plane vectors (u, v) whose angles are theta1, atan2(Y, X), the forearm's and theta3."""
        rho = sqrt(x * x + y * y)
        X, Y = side * rho, g.sigma * (z - g.d1)
        R2 = X * X + Y * Y
        c3 = (R2 - g.a2 * g.a2 - g.L * g.L) / (2.0 * g.a2 * g.L)
        s3 = e * sqrt(fmax(0.0, far2 - R2) * fmax(0.0, R2 - near2)) / (2.0 * l2 * l3)
        return [(side * x, side * y), (X, Y), (g.a2 + g.L * c3, g.L * s3), (c3, s3)]

    x_ref = model.tool_pose(np.asarray(q_ref, dtype=float))[:3, 3]
    ref = vectors(*(float(c) for c in x_ref), math.sqrt, max)
    now = vectors(xyz[0], xyz[1], xyz[2], casadi.sqrt, casadi.fmax)
    turn = [casadi.atan2(u0 * v - v0 * u, u0 * u + v0 * v) for (u0, v0), (u, v) in zip(ref, now)]
    return casadi.vertcat(q_ref[0] + turn[0], q_ref[1] + turn[1] - turn[2], q_ref[2] + turn[3])
