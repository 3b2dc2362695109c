"""Time-optimal motion along a fixed geometric path, under torque and velocity limits.

>>> import numpy as np, rrr_sym
>>> from rrr_sym.plan import JointPath, time_optimal_path
>>> model = rrr_sym.load("rrr")
>>> path = JointPath(np.radians([0, 20, -40]), np.radians([90, 60, -30]))
>>> timing = time_optimal_path(model, path, grid=200)
>>> round(timing.duration, 3)                         # s; the default quintic takes 3 s
0.555
>>> q, qd, qdd = timing.trajectory.evaluate(0.1)      # a PiecewisePolynomial

A path is a curve ``q(s)`` in joint space, ``s`` from 0 to 1: `JointPath`
(the straight line between two poses) or `cartesian_path` (the tool point on
a straight line in task space, the joints by inverse kinematics).  Every path
object has ``n`` and ``evaluate(s) -> (q, q_s, q_ss)``.

`time_optimal_path` finds the fastest motion ``s(t)`` along the path from
rest to rest that keeps every joint's torque within ``tau_max`` and its
velocity within ``qd_max``, with the model's full inverse dynamics (inertia,
Coriolis and centrifugal terms, gravity, motor inertia, viscous and Coulomb
friction), by reachability analysis (TOPP-RA, Pham & Pham 2018) over a grid
of the path parameter, with the intervals solved exactly (see
`time_optimal_path`, Notes).  The paths are `rrr_sym.plan.paths`'.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._core import validate
from ..errors import InputError
from ..trajectory import PiecewisePolynomial
from ..trajectory.piecewise import hermite_coefficients
from ..model.units import JointUnits, joint_types
from .io import save_plan
from .result import PlanningFailed

__all__ = ["time_optimal_path", "PathTiming"]

# Grids coarser than this do not resolve a path; finer ones take many seconds for no visible gain.
_GRID_LIMITS = (2, 10_000)
# The largest torque or velocity limit accepted (SI): a motion far beyond it would take no time to float precision.
_LIMIT_MAX = 1e9
# The longest motion timed (s), as plan_motion's longest leg: beyond it limits are too small for the path.
_DURATION_MAX = 1e4
# The line in x that carries viscous friction v sqrt(x) is re-drawn at the new solution until sd^2
# changes by less than this fraction of its peak (`_viscous_terms`).
_VISCOUS_TOL = 1e-12
_VISCOUS_ITERATIONS = 60
# The first and last of the grid's equal intervals are halved this many times towards the ends (`_grid`).
_END_HALVINGS = 6
# Torque rows whose slack is within this fraction of their limit count as met (round-off of the
# interval arithmetic, not a physical margin).
_SLACK = 1e-9


# -- the dynamics along a path ------------------------------------------------------------------------
def _path_dynamics(model, q, q_s, q_ss):
    """Per grid point, tau = m sdd + c sd^2 + v sd + r along the path (each (K, n)).

    ``r`` is gravity plus Coulomb friction in the direction of motion
    (sign q_s: the path moves forward), ``v`` viscous friction per unit sd;
    all from the model's generated functions.
    """
    zero = np.zeros_like(q)
    g = model.inverse_dynamics(q, zero, zero)  # F(0) = 0
    m = model.inverse_dynamics(q, zero, q_s) - g
    F1, F2 = model.friction(q_s), model.friction(2.0 * q_s)
    v = F2 - F1
    c = model.inverse_dynamics(q, q_s, q_ss) - g - F1
    return m, c, v, g + (F1 - v)


def _pair_bounds(A, B, C):
    """The interval of x for which some u satisfies every row ``A u + B x <= C`` (the last axis holds the rows).

    Fourier-Motzkin elimination of u: each row with A > 0 bounds u from
    above, each with A < 0 from below, and every such pair gives one
    condition ``p x <= r`` without any division by A (the conditions stay
    exact at zero-inertia points, where some A vanish).  Returns ``lo, hi``
    of the leading shape (an empty interval has lo > hi).
    """
    up, down, flat = A > 0, A < 0, A == 0
    # pair (k lower, l upper): x (B_k A_l - B_l A_k) <= C_k A_l - C_l A_k
    Ak, Al = A[..., :, None], A[..., None, :]
    p = B[..., :, None] * Al - B[..., None, :] * Ak
    r = C[..., :, None] * Al - C[..., None, :] * Ak
    scale = np.abs(C[..., :, None] * Al) + np.abs(C[..., None, :] * Ak)
    pair = down[..., :, None] & up[..., None, :]
    p = np.where(pair, p, 0.0).reshape(*A.shape[:-1], -1)
    r = np.where(pair, r, 1.0).reshape(*A.shape[:-1], -1)
    scale = np.where(pair, scale, 1.0).reshape(*A.shape[:-1], -1)
    p = np.concatenate([p, np.where(flat, B, 0.0)], axis=-1)
    r = np.concatenate([r, np.where(flat, C, 1.0)], axis=-1)
    scale = np.concatenate([scale, np.where(flat, np.abs(C), 1.0)], axis=-1)
    return _interval(p, r, scale)


def _interval(p, r, scale):
    """lo, hi of ``{x : p x <= r}`` over the last axis; a condition 0 x <= r < 0 empties it."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = r / p
    hi = np.min(np.where(p > 0, ratio, np.inf), axis=-1)
    lo = np.max(np.where(p < 0, ratio, -np.inf), axis=-1)
    broken = np.any((p == 0) & (r < -_SLACK * scale), axis=-1)
    return np.where(broken, np.inf, lo), np.where(broken, -np.inf, hi)


def _eliminate(rows, k):
    """Fourier-Motzkin: the rows ``coefficients . z <= rhs`` without variable k (each row: coefficients, rhs, size).

    ``rows`` has shape (R, V + 2): V coefficients, the right-hand side and the
    size of the terms it was formed from (for the round-off tolerance).  Every
    pair of a row with a positive and one with a negative coefficient of z_k
    gives one row free of it, combined with positive weights (no division by a
    coefficient that may vanish at a zero-inertia point).  The bounds the rows
    give are ratios, so the rows need no scaling.
    """
    a = rows[:, k]
    keep = [j for j in range(rows.shape[1]) if j != k]
    up, down = rows[a > 0][:, keep], rows[a < 0][:, keep]
    weight_up, weight_down = -a[a < 0][None, :, None], a[a > 0][:, None, None]  # both positive
    combined = up[:, None, :] * weight_up + down[None, :, :] * weight_down
    coefficients = combined[..., :-2]
    size = np.abs(up[:, None, :-2]) * weight_up + np.abs(down[None, :, :-2]) * weight_down
    # a coefficient that cancels to round-off is 0: it would bound z by round-off over round-off
    coefficients[np.abs(coefficients) <= 1e-12 * size] = 0.0
    return np.concatenate([rows[a == 0][:, keep], combined.reshape(-1, len(keep))])


def _bounds_of(rows):
    """lo, hi of the one variable left in ``rows`` (shape (R, 3)); lo > hi when a row cannot hold."""
    p, r = rows[:, 0], rows[:, 1]
    flat = p == 0
    if np.any(r[flat] < -_SLACK * rows[flat, 2]):
        return math.inf, -math.inf
    up, down = p > 0, p < 0
    return (float(np.max(r[down] / p[down], initial=-math.inf)), float(np.min(r[up] / p[up], initial=math.inf)))


def _row_block(coefficients, rhs):
    """Rows (R, V + 2) from coefficient columns (each (R,)) and the right-hand side."""
    rhs = np.asarray(rhs, dtype=float)
    return np.column_stack(list(coefficients) + [rhs, np.abs(rhs) + 1e-300])


def _interval_rows(m, c_eff, r, tau_max, x_velocity, delta):
    """Per interval, its torque and velocity rows in z = (x_i, a_i, b_i), and those of its end in (x_{i+1}, b_i).

    Returns ``(stage, end)``: ``stage[i]`` rows (R, 5) of the torque limits at s_i with (x_i, a_i), at the
    midpoint with x(mid) = x_i + delta (3 a_i + b_i) / 4 and u = (a_i + b_i) / 2, at s_{i+1} with
    x_{i+1} = x_i + delta (a_i + b_i) and b_i, and 0 <= x(mid) q_s^2 <= qd_max^2 there.  Grid points are
    the even entries of the inputs (2 grid + 1 points), midpoints the odd ones.
    """
    node = slice(0, None, 2)
    delta = delta[:, None]
    mn, cn, rn = m[node], c_eff[node], r[node]
    mm, cm, rm = m[1::2], c_eff[1::2], r[1::2]
    zero = np.zeros_like(mm)
    stages = []
    for sign in (1.0, -1.0):
        upper = tau_max - sign * rn
        mid = tau_max - sign * rm
        stages += [
            (sign * cn[:-1], sign * mn[:-1], zero, upper[:-1]),
            (sign * cm, sign * (0.75 * delta * cm + 0.5 * mm), sign * (0.25 * delta * cm + 0.5 * mm), mid),
            (sign * cn[1:], sign * delta * cn[1:], sign * (mn[1:] + delta * cn[1:]), upper[1:]),
        ]
    one = np.ones((mm.shape[0], 1))
    xv = np.where(np.isfinite(x_velocity[1::2]), x_velocity[1::2], 1e300)[:, None]
    stages += [(one, 0.75 * delta * one, 0.25 * delta * one, xv), (-one, -0.75 * delta * one, -0.25 * delta * one,
                                                                     0.0 * one)]
    columns = [np.concatenate([np.broadcast_to(block[k], block[3].shape) for block in stages], axis=1)
               for k in range(4)]
    rows = np.stack(columns[:3] + [columns[3], np.abs(columns[3]) + 1e-300], axis=2)  # (N, R, 5)
    return rows


def _reachability(m, c_eff, r, tau_max, x_velocity, delta):
    """x = sd^2 at the grid points of the fastest motion from rest to rest, and sdd at both ends of each interval.

    Returns ``(x (K,), a (K - 1,), b (K - 1,), None)``, or ``(None, None, None, i)`` where the backward pass
    finds no way on from grid point i.  The inputs hold the grid points and the midpoints (2 grid + 1 rows).
    See `time_optimal_path`, Notes.
    """
    rows = _interval_rows(m, c_eff, r, tau_max, x_velocity, delta)
    N = rows.shape[0]
    xv = x_velocity[::2]
    k_lo, k_hi = np.zeros(N + 1), np.zeros(N + 1)  # controllable sets; the last one is rest
    for i in range(N - 1, -1, -1):
        d = delta[i]
        extra = _row_block([[1.0, -1.0, 1.0, -1.0], [d, -d, 0.0, 0.0], [d, -d, 0.0, 0.0]],
                           [k_hi[i + 1], -k_lo[i + 1], min(xv[i], 1e300), 0.0])
        lo, hi = _bounds_of(_eliminate(_eliminate(np.concatenate([rows[i], extra]), 2), 1))
        lo, hi = max(float(lo), 0.0), float(hi)
        if lo > hi * (1 + _SLACK) + _SLACK * max(k_hi[i + 1], 1e-300):
            return None, None, None, i
        k_lo[i], k_hi[i] = lo, max(hi, lo)
    if k_lo[0] > 0.0:
        return None, None, None, 0
    x = np.zeros(N + 1)
    a, b = np.zeros(N), np.zeros(N)
    for i in range(N):
        d = delta[i]
        stage = np.concatenate([rows[i], _row_block([[1.0, -1.0], [d, -d], [d, -d]],
                                                    [k_hi[i + 1], -k_lo[i + 1]])])
        # x_i fixed: rows in (a, t) with t = a + b, then in t alone
        fixed = stage[:, 1:].copy()
        fixed[:, -2] -= stage[:, 0] * x[i]
        fixed[:, -1] += np.abs(stage[:, 0] * x[i])
        in_t = fixed.copy()
        in_t[:, 0] = fixed[:, 0] - fixed[:, 1]
        t = float(_bounds_of(_eliminate(in_t, 0))[1])
        t = min(max(t, (k_lo[i + 1] - x[i]) / d, -x[i] / d), (k_hi[i + 1] - x[i]) / d)
        # t fixed: the interval of a, and in it the a nearest to t / 2.  A larger a would raise x inside
        # the interval (x = x_i + t sigma^2 / d + 2 a (sigma - sigma^2 / d)) and save a little time, but
        # push it over the velocity limit between the points where the limit is checked
        in_a = np.column_stack([in_t[:, 0], in_t[:, 2] - in_t[:, 1] * t, in_t[:, 3] + np.abs(in_t[:, 1] * t)])
        lo, hi = _bounds_of(in_a)
        a[i] = float(np.clip(0.5 * t, lo, hi)) if lo <= hi else float(np.clip(0.5 * t, hi, lo))
        b[i] = t - a[i]
        x[i + 1] = min(max(x[i] + d * t, k_lo[i + 1], 0.0), k_hi[i + 1])
    return x, a, b, None


# Gauss-Legendre nodes for the time through an interval, in phi with sigma = delta sin^2(phi): the
# integrand stays smooth where the motion starts or stops at an end (x = 0 there).
_GAUSS = np.polynomial.legendre.leggauss(16)


def _interval_times(x0, u0, u1, delta):
    """Time through each interval, the integral of ds / sqrt(x(s)) with x quadratic in s (see Notes above)."""
    phi = 0.25 * np.pi * (_GAUSS[0] + 1.0)
    weight = 0.25 * np.pi * _GAUSS[1]
    delta = delta[:, None]
    sigma = delta * np.sin(phi) ** 2
    x = x0[:, None] + 2.0 * u0[:, None] * sigma + (u1 - u0)[:, None] / delta * sigma**2
    with np.errstate(divide="ignore"):
        return np.sum(weight * 2.0 * delta * np.sin(phi) * np.cos(phi) / np.sqrt(np.maximum(x, 0.0)), axis=1)


def _check_grid_point_static(model, s, m, r, tau_max):
    """Name the first grid point where the torque a joint needs at rest with no acceleration to spare exceeds its limit."""
    ratio = np.abs(r) / tau_max
    # a joint whose torque does not depend on the acceleration there (m = 0) cannot be helped by it
    stuck = ratio > 1.0 + _SLACK
    if not np.any(stuck):
        return None
    i, j = np.unravel_index(int(np.argmax(stuck)), stuck.shape)
    unit = JointUnits(model, angles="rad").label("effort", j)
    return (f"at s = {s[i]:.6g} holding the path's pose needs {r[i, j]:.6g} {unit} on joint {j + 1} (gravity "
            f"and friction), beyond its tau_max {tau_max[j]:.6g} {unit}")


# -- the result ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PathTiming:
    """The time-optimal motion along a path (`time_optimal_path`).

    Attributes
    ----------
    trajectory : rrr_sym.trajectory.PiecewisePolynomial
        The motion q(t), one quintic piece per grid interval (see Notes), from ``t = 0``.
    duration : float
        Its length in time (s).
    s : ndarray, shape (K,)
        The grid of the path parameter, K = grid + 1 points from 0 to 1.
    sd : ndarray, shape (K,)
        ds/dt at the grid points (1/s); 0 at both ends.
    sdd : ndarray, shape (K - 1, 2)
        d2s/dt2 at the start and at the end of each interval (1/s^2),
        linear in s in between.
    times : ndarray, shape (K,)
        The times at which the motion passes the grid points (s).
    tau : ndarray, shape (K, n)
        The joint torques at the grid points with the interval that starts
        there (the last point with the last interval); Coulomb friction
        counts in the direction of motion at the ends too (the torque to
        break away), where the model's friction at rest is 0.
    tau_max, qd_max : ndarray, shape (n,)
        The limits the motion keeps.
    mvc : ndarray, shape (K,)
        The maximum velocity curve: the largest sd at each grid point for
        which some acceleration keeps every limit there (inf where nothing limits it).
    status : str
        ``"optimal"``.
    iterations : int
        Passes of the reachability analysis (more than one with viscous friction).
    wall_time : float
        Seconds the timing took.
    robot : str
        The model's name.
    joint_types : tuple of str
        ``"revolute"`` or ``"prismatic"`` per joint (the figures' units).

    Notes
    -----
    ``x = sd^2`` is piecewise quadratic in s (sdd linear per interval, see
    `time_optimal_path`).  The trajectory's piece on interval i is the
    quintic in t with the path's exact q, ``qd = q_s sd`` and
    ``qdd = q_ss sd^2 + q_s sdd`` at both of its ends (the acceleration may
    jump at a knot, as sdd does); on a joint-space line every piece stays
    on the line.  The limits are kept exactly at the grid points and the
    midpoints; in between, the torques and velocities of the trajectory may
    exceed them by a fraction of order delta^2 (on the seed arm's default
    move with 200 intervals, checked at 1 kHz with the model's inverse
    dynamics: at most 5e-5 of a limit).  It is larger where sdd swings
    within one interval (at a switch between braking and accelerating:
    up to about 1e-3) and with strong viscous friction, whose sqrt(x)
    changes fastest near rest (2.5e-4 with B = 0.5 N m s/rad on every joint
    of the seed arm, 2.5 % on its Cartesian line with B = 2, where friction
    alone would reach the torque limits at 5 rad/s); a finer grid brings it
    down.
    """

    trajectory: PiecewisePolynomial
    duration: float
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    times: np.ndarray
    tau: np.ndarray
    tau_max: np.ndarray
    qd_max: np.ndarray
    mvc: np.ndarray
    status: str
    iterations: int
    wall_time: float
    robot: str
    joint_types: tuple = ()

    def plot(self):
        """The phase plane (sd against s, with the maximum velocity curve) and the torques against their limits.

        Returns
        -------
        matplotlib.figure.Figure
        """
        # figures only: plots brings in the simulator and SciPy (+0.5 s on import rrr_sym.plan)
        from ..plots.style import pyplot

        plt = pyplot()
        n = self.tau.shape[1]
        fig, axes = plt.subplots(n + 1, 1, figsize=(7.6, 2.0 + 1.7 * n), sharex=True, constrained_layout=True)
        ax = axes[0]
        finite = np.isfinite(self.mvc)
        top = 1.15 * max(float(np.max(self.sd)), 1e-12)
        # the limit as a wide light band under the motion: both stay visible where the motion rides it
        ax.plot(self.s, np.where(finite, self.mvc, np.nan), color="0.55", lw=5.0, alpha=0.4,
                solid_capstyle="butt", label="maximum velocity curve")
        ax.plot(self.s, self.sd, color="C0", lw=1.4, label=f"time-optimal, {self.duration:.4g} s")
        ax.set_ylim(0.0, min(top * 1.6, max(top, float(np.max(self.mvc[finite], initial=0.0)) * 1.05)))
        ax.set_ylabel("ds/dt (1/s)")
        ax.set_title(f"Time-optimal motion along the path — {self.robot}")
        ax.legend(loc="lower center", fontsize="small")
        units = JointUnits(self.joint_types or ("revolute",) * n)
        for j in range(n):
            ax = axes[j + 1]
            ax.plot(self.s, self.tau[:, j], color=f"C{j % 10}", lw=1.3, label=f"joint {j + 1}")
            for sign in (1.0, -1.0):
                ax.axhline(sign * self.tau_max[j], color="0.3", lw=0.9, ls=":",
                           label=f"limit ±{self.tau_max[j]:.4g}" if sign > 0 else None)
            ax.set_ylabel(f"tau {j + 1} ({units.label('effort', j)})")
            ax.legend(loc="upper right", fontsize="small")
        axes[-1].set_xlabel("path parameter s")
        return fig

    def save(self, path):
        """Write the motion as a plan file (`rrr_sym.plan.save_plan`), objective ``"time along a path"``.

        Parameters
        ----------
        path : str or pathlib.Path

        Returns
        -------
        pathlib.Path
        """
        return save_plan(path, self.trajectory, robot=self.robot, objective="time along a path",
                         limits={"tau_max": self.tau_max.tolist(), "qd_max": self.qd_max.tolist()},
                         duration=self.duration)


# -- timing -----------------------------------------------------------------------------------------
def _limits_of(model, value, default, name):
    if value is None:
        return np.array(default, dtype=float)
    # beyond _LIMIT_MAX the motion's time and rates are no longer numbers of a physical size (they overflow)
    return np.array(validate.vector(value, model.n, f"time_optimal_path: {name}", broadcast=True, lo=0.0,
                                   lo_open=True, hi=_LIMIT_MAX))


def time_optimal_path(model, path, *, grid: int = 200, tau_max=None, qd_max=None, verbose: bool = False) -> PathTiming:
    """The minimum-time motion along ``path`` from rest to rest within the torque and velocity limits.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot; its full inverse dynamics, friction included, is used.
    path : JointPath, CartesianPath or any object with ``n`` and ``evaluate(s) -> (q, q_s, q_ss)``
        The geometric path, s from 0 to 1, moving forward (a joint's
        direction of motion, and so its Coulomb friction, is the sign of its
        q_s).
    grid : int
        Number of intervals of s (the grid has ``grid + 1`` points), 2 to
        10 000 (about 0.6 ms each on the seed arm): equal ones, except that the first and the last equal step
        are halved towards the ends, up to 6 times (see Notes).
    tau_max : float or array_like, shape (n,), optional
        Torque limits, ``|tau_j| <= tau_max[j]``, each in (0, 1e9]; the model's by default.
    qd_max : float or array_like, shape (n,), optional
        Velocity limits, ``|qd_j| <= qd_max[j]``, each in (0, 1e9]; the model's by default.
    verbose : bool
        Print a line per pass of the analysis and the result.

    Returns
    -------
    PathTiming

    Raises
    ------
    ValueError
        Bad arguments (before any work): a path of another number of joints,
        one that does not move (q_s = 0 everywhere), values that are not
        finite, limits that are not positive.
    rrr_sym.plan.PlanningFailed
        The path cannot be followed within the limits: the message names the
        path parameter s and the joint (e.g. gravity alone needs more than a
        joint's limit to hold a pose on the path).

    Notes
    -----
    With ``x = sd^2`` and ``u = sdd`` the torques along the path are
    ``tau = m(s) u + c(s) x + v(s) sqrt(x) + r(s)``: ``m = M q_s``,
    ``c = M q_ss + C(q, q_s) q_s``, ``v`` viscous friction per unit sd, ``r``
    gravity plus Coulomb friction, each from the generated inverse dynamics
    at the grid points s_i and the midpoints, delta_i = s_{i+1} - s_i.  The
    steps are equal but for the first and last one, which are halved
    towards the ends (a motion with torque to spare at rest reaches a
    velocity limit almost at once, and the time lost in an end interval is
    of the order of its length).  On interval i, u
    runs linearly from ``a_i`` at s_i to ``b_i`` at s_{i+1} (it may jump at a
    grid point), so x is quadratic in s there and
    ``x_{i+1} = x_i + delta_i (a_i + b_i)``; the torque limits hold at s_i with
    (x_i, a_i), at the midpoint with ``x_i + delta_i (3 a_i + b_i) / 4`` and
    ``(a_i + b_i) / 2``, and at s_{i+1} with (x_{i+1}, b_i), on both sides of
    every grid point; the velocity limits ``x q_s^2 <= qd_max^2`` at the
    grid points and the midpoints.  Along a torque-limited arc u follows the
    limit at both ends of each interval, so the duration converges as
    delta^2 (a constant u per interval, limited at both ends, converges as
    delta).  Reachability analysis (TOPP-RA): a backward pass computes for
    each point the interval of x from which rest at s = 1 can still be
    reached, each from the next by eliminating b_i and then a_i exactly
    (Fourier-Motzkin over the 6n + 8 rows of each step, no LP solver); a
    forward pass then takes the largest x_{i+1} that stays in them, with
    the pair (a_i, b_i) nearest to a constant u.  This gives the largest x
    at every grid point at once, hence the minimum time of the discretised
    problem; the time through an interval is the integral of ds / sqrt(x)
    (16-point Gauss-Legendre in ``s - s_i = delta_i sin^2(phi)``, smooth
    where x = 0 at an end).  Viscous
    friction enters through a line in x for sqrt(x), drawn at the last
    solution xbar and exact there (the tangent: Newton's iteration; the
    secant through rest for a pass in which the tangent leaves no motion),
    re-drawn until the solution no longer changes, so the fixed point keeps
    the true constraints at the grid points and midpoints.  Strong viscous
    friction makes the torque change fast near rest, where sqrt(x) does:
    the excess between grid points grows with it (see `PathTiming`).
    """
    started = time.perf_counter()
    who = "time_optimal_path"
    grid = validate.integer(grid, f"{who}: grid", lo=_GRID_LIMITS[0], hi=_GRID_LIMITS[1])
    if not isinstance(verbose, (bool, np.bool_)):
        raise InputError(f"{who}: verbose: expected True or False, got {validate.describe(verbose)}")
    n = model.n
    if getattr(path, "n", None) != n or not callable(getattr(path, "evaluate", None)):
        raise InputError(f"{who}: path: expected a path of robot {model.name!r}'s {n} joints with evaluate(s), "
                         f"got {validate.describe(path)}")
    tau_max = _limits_of(model, tau_max, model.tau_max, "tau_max")
    qd_max = _limits_of(model, qd_max, model.qd_max, "qd_max")
    s = _grid(grid)
    fine = np.empty(2 * s.size - 1)  # the grid points and the intervals' midpoints
    fine[::2], fine[1::2] = s, 0.5 * (s[:-1] + s[1:])
    q_all, q_s_all, q_ss_all = (np.asarray(v, dtype=float) for v in path.evaluate(fine))
    for name, value in (("q", q_all), ("q_s", q_s_all), ("q_ss", q_ss_all)):
        if value.shape != (fine.size, n) or not np.all(np.isfinite(value)):
            raise InputError(f"{who}: path: evaluate(s) gave {name} that is not a finite array of shape "
                             f"({fine.size}, {n})")
    q, q_s, q_ss = q_all[::2], q_s_all[::2], q_ss_all[::2]
    if not np.any(q_s != 0.0):
        raise InputError(f"{who}: path: it does not move (q_s = 0 at every point); expected a path between two "
                         "different poses")
    delta = np.diff(s)
    m_all, c_all, v_all, r_all = _path_dynamics(model, q_all, q_s_all, q_ss_all)
    m, c, v, r = m_all[::2], c_all[::2], v_all[::2], r_all[::2]
    with np.errstate(divide="ignore"):
        x_velocity_all = np.min(np.where(q_s_all != 0.0, (qd_max / np.abs(q_s_all)) ** 2, np.inf), axis=1)
    x_velocity = x_velocity_all[::2]
    static = _check_grid_point_static(model, fine, m_all, r_all, tau_max)
    if static is not None:
        raise PlanningFailed("infeasible",
                             f"{who}: the path cannot be followed within the torque limits: {static}")

    viscous = bool(np.any(v != 0.0))
    x, iterations, x_bar, tangent = None, 0, None, False
    while True:
        iterations += 1
        c_eff, r_eff = _viscous_terms(c_all, r_all, v_all, x_bar, tangent)
        x_new, u_start, u_end, failed_at = _reachability(m_all, c_eff, r_eff, tau_max, x_velocity_all, delta)
        if x_new is None and tangent:
            # far from the solution the tangent's constant term can overstate the friction at low speed
            # so much that no motion is left: this pass with the secant, which is exact at rest
            tangent = False
            continue
        if x_new is None:
            raise PlanningFailed("infeasible", f"{who}: the path cannot be followed within the limits: "
                                 f"{_diagnose(s, failed_at, m, c_eff[::2], r, tau_max, JointUnits(model, angles='rad'))}")
        change = 0.0 if x is None else float(np.max(np.abs(x_new - x)))
        x = x_new
        if verbose:
            print(f"{who}: pass {iterations}: duration {np.sum(_interval_times(x[:-1], u_start, u_end, delta)):.9g} s"
                  + (f" (sd^2 changed by {change:.3g})" if iterations > 1 else ""), flush=True)
        if not viscous or (iterations > 1 and change <= _VISCOUS_TOL * float(np.max(x))):
            break
        if iterations >= _VISCOUS_ITERATIONS:
            raise PlanningFailed("infeasible", f"{who}: viscous friction: the timing did not settle in {iterations} "
                                 f"passes (sd^2 still changes by {change:.3g}); expected friction small enough for "
                                 "the path's torques to be dominated by the dynamics")
        tangent = True
        x_bar = np.empty(fine.size)  # sqrt(x) re-drawn at the grid points and at the midpoints
        x_bar[::2] = x
        x_bar[1::2] = x[:-1] + delta * (0.75 * u_start + 0.25 * u_end)
    dt = _interval_times(x[:-1], u_start, u_end, delta)
    if not np.all(np.isfinite(dt)):
        i = int(np.flatnonzero(~np.isfinite(dt))[0])
        raise PlanningFailed("infeasible", f"{who}: the path cannot be followed within the limits: the motion "
                             f"cannot leave s = {s[i]:.6g}: the torque and velocity limits allow it no speed along "
                             f"the path there (sd = {math.sqrt(max(x[i], 0.0)):.3g} and "
                             f"{math.sqrt(max(x[i + 1], 0.0)):.3g} at s = {s[i]:.6g} and {s[i + 1]:.6g})")
    total = float(np.sum(dt))
    if total > _DURATION_MAX:
        raise PlanningFailed("infeasible", f"{who}: the limits allow the path no motion of a physical duration: it "
                             f"would take {total:.4g} s, more than {_DURATION_MAX:g} s (expected tau_max and qd_max "
                             "of the path's scale)")
    sd = np.sqrt(x)
    sdd = np.stack([u_start, u_end], axis=1)
    times = np.concatenate([[0.0], np.cumsum(dt)])
    coefficients = hermite_coefficients(dt[:, None], q[:-1], q[1:], q_s[:-1] * sd[:-1, None], q_s[1:] * sd[1:, None],
                                         q_ss[:-1] * x[:-1, None] + q_s[:-1] * u_start[:, None],
                                         q_ss[1:] * x[1:, None] + q_s[1:] * u_end[:, None])
    trajectory = PiecewisePolynomial(times, coefficients)
    u_at = np.concatenate([u_start, u_end[-1:]])
    tau = m * u_at[:, None] + c * x[:, None] + v * sd[:, None] + r
    mvc = np.sqrt(np.maximum(_maximum_velocity_curve(m, c, v, r, tau_max, x_velocity), 0.0))
    result = PathTiming(trajectory, float(times[-1]), _frozen(s), _frozen(sd), _frozen(sdd), _frozen(times),
                        _frozen(tau), _frozen(tau_max), _frozen(qd_max), _frozen(mvc), "optimal", iterations,
                        time.perf_counter() - started, model.name, joint_types(model))
    if verbose:
        print(f"{who}: {grid} intervals, duration {result.duration:.9g} s, {iterations} pass(es), "
              f"{result.wall_time * 1e3:.1f} ms", flush=True)
    return result


def _grid(intervals: int) -> np.ndarray:
    """``intervals + 1`` values of s from 0 to 1: equal steps, the first and the last halved again and again.

    Where the motion reaches a velocity limit almost at once (torque to
    spare at rest), the time lost in the first and last intervals is of the
    order of their length; halving them up to `_END_HALVINGS` times (taken
    from the count of equal steps) makes that loss negligible.
    """
    halvings = min(_END_HALVINGS, (intervals - 2) // 2)
    inner = np.linspace(0.0, 1.0, intervals - 2 * halvings + 1)
    first = inner[1] * 0.5 ** np.arange(halvings, 0, -1)
    return np.concatenate([[0.0], first, inner[1:-1], 1.0 - first[::-1], [1.0]])


def _viscous_terms(c, r, v, x_bar, tangent: bool):
    """c and r with viscous friction v sqrt(x) drawn as a line in x at ``x_bar`` (None: without it).

    The secant through rest, ``x / sqrt(xbar)``, is exact at 0 and at xbar;
    the tangent, ``sqrt(xbar) / 2 + x / (2 sqrt(xbar))``, exact at xbar with
    the slope of sqrt(x) there (Newton's step), converges in a few passes
    once near the solution.  Where xbar = 0 (rest), the term is 0.
    """
    if x_bar is None:
        return c, r
    moving = (x_bar > 0.0)[:, None]
    root = np.sqrt(np.where(x_bar > 0.0, x_bar, 1.0))[:, None]
    if tangent:
        return c + np.where(moving, 0.5 * v / root, 0.0), r + np.where(moving, 0.5 * v * root, 0.0)
    return c + np.where(moving, v / root, 0.0), r


def _frozen(a):
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _maximum_velocity_curve(m, c, v, r, tau_max, x_velocity):
    """The largest x = sd^2 at each point for which some u keeps every torque limit there, and qd_max."""
    A = np.concatenate([m, -m], axis=1)
    C = np.concatenate([tau_max - r, tau_max + r], axis=1)
    x = np.full(m.shape[0], np.inf)
    for _ in range(60 if np.any(v != 0.0) else 1):  # viscous friction by the secant at the last curve
        secant = np.isfinite(x) & (x > 0.0)
        c_eff = c + np.where(secant[:, None], v / np.sqrt(np.where(secant, x, 1.0))[:, None], 0.0)
        B = np.concatenate([c_eff, -c_eff], axis=1)
        x = np.minimum(_pair_bounds(A, B, C)[1], x_velocity)
    return x


def _diagnose(s, i, m, c, r, tau_max, units) -> str:
    """Where and why the backward pass found no way on: the joint nearest its limit at the point."""
    i = int(min(max(i, 0), s.size - 1))
    ratio = np.abs(r[i]) / tau_max
    j = int(np.argmax(ratio))
    unit = units.label("effort", j)
    return (f"from s = {s[i]:.6g} no speed keeps every torque within the limits up to rest at s = 1; joint "
            f"{j + 1} needs {r[i, j]:.6g} {unit} to hold the pose there (its tau_max is {tau_max[j]:.6g} {unit}), "
            f"{m[i, j]:.6g} {unit} more per unit of sdd")
