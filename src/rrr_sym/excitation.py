"""Excitation trajectories for identification: finite Fourier series whose coefficients IPOPT chooses.

>>> import rrr_sym
>>> from rrr_sym.excitation import design_excitation
>>> model = rrr_sym.load("rrr")
>>> design = design_excitation(model, harmonics=5, period=10.0, seed=0)     # doctest: +SKIP
>>> design.condition_number, design.start_condition_number                  # doctest: +SKIP

Each joint follows a finite Fourier series (Swevers, Ganseman, Tukel, De
Schutter and Van Brussel, "Optimal robot excitation and identification",
IEEE Trans. Robotics and Automation 13(5), 1997)::

    q_i(t) = q0_i + sum_{l=1..L} a_il / (w_f l) sin(w_f l t) - b_il / (w_f l) cos(w_f l t)

with ``w_f = 2 pi / period``, repeated ``periods`` times from t = 0.  The
coefficients satisfy ``sum_l a_il = 0`` and ``sum_l l b_il = 0``, which make
the velocity and the acceleration zero at t = 0 (and at every multiple of the
period), so that a real robot can start the trajectory at rest; before t = 0
and after the last period the trajectory holds its start pose, and position,
velocity and acceleration stay continuous.

`design_excitation` chooses ``q0``, ``a`` and ``b`` by IPOPT (CasADi's
``nlpsol``) to make the stacked base regressor ``W`` (``model.regressor_base``
at ``samples`` times of one period, stacked) well conditioned: it minimises
the smooth bound ``log tr(A) + log tr(A^-1)``, ``A = W^T W``, of
``log cond(A) = 2 log cond(W)`` (``cond(A) <= tr(A) tr(A^-1) <= n_b^2 cond(A)``),
subject to the joint position limits, ``qd_max``, an acceleration bound and
``tau_max`` (on the design model's inverse dynamics) at the sample times,
each within `LIMIT_MARGIN` of its limit.  The result is
checked on a grid ten times finer against the limits themselves, and refused
(`ExcitationFailed`) if it violates one.
"""
from __future__ import annotations

import math
import pathlib
import threading
from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi
import numpy as np

from ._core import validate
from ._core import ipopt
from ._core.files import read_toml, write_text_atomically
from .errors import InputError
from .trajectory.base import BaseTrajectory, column_like
from .tune import OptimizationFailed

__all__ = ["FourierTrajectory", "ExcitationDesign", "ExcitationFailed", "design_excitation", "condition_number",
           "read_excitation", "LIMIT_MARGIN"]

#: The design keeps every sampled position, velocity, acceleration and torque within this fraction of its limit
#: (the fine-grid check afterwards is against the limits themselves).
LIMIT_MARGIN = 0.9

#: Relative tolerance of the zero start velocity and acceleration of a `FourierTrajectory`.
_REST_TOL = 1e-9

_NUMPY = SimpleNamespace(sin=np.sin, cos=np.cos, outer=np.multiply)
_CASADI = SimpleNamespace(sin=casadi.sin, cos=casadi.cos, outer=casadi.mtimes)


def _series(ops, u, q0, a, b, omega):
    """q, qd, qdd (n x N) of the Fourier series at times ``u`` (a row, 1 x N, or a scalar).

    ``q0`` is a column (n x 1), ``a``, ``b`` are n x L (numbers or CasADi
    expressions); the one formula serves `FourierTrajectory.evaluate`,
    `FourierTrajectory.casadi` and the design's NLP.
    """
    L = a.shape[1]
    one = ops.cos(0.0 * u)
    q = ops.outer(q0, one)
    qd = ops.outer(0.0 * q0, one)
    qdd = qd
    for l in range(L):
        k = omega * (l + 1)
        s, c = ops.sin(k * u), ops.cos(k * u)
        al, bl = a[:, l:l + 1], b[:, l:l + 1]
        q = q + ops.outer(al / k, s) - ops.outer(bl / k, c)
        qd = qd + ops.outer(al, c) + ops.outer(bl, s)
        qdd = qdd - ops.outer(al * k, s) + ops.outer(bl * k, c)
    return q, qd, qdd


@dataclass(frozen=True, eq=False)
class FourierTrajectory(BaseTrajectory):
    """A finite Fourier series per joint, started and ended at rest (see the module docstring).

    Parameters
    ----------
    q0 : array_like, shape (n,)
        The offsets (rad or m); the start pose is ``q0 - sum_l b_l / (w_f l)``.
    a, b : array_like, shape (n, L)
        The sine and cosine coefficients of the velocity (rad/s or m/s), with
        ``sum_l a_il = 0`` and ``sum_l l b_il = 0``.
    period : float
        The base period ``2 pi / w_f`` (s), > 0.
    periods : int
        How many periods the trajectory lasts, >= 1.

    Attributes
    ----------
    t0 : float
        0.
    duration : float
        ``periods * period``.
    start : ndarray, shape (n,)
        The pose held before t = 0 and after ``duration``.

    Raises
    ------
    ValueError
        Shapes that do not match, non-finite values, a period that is not
        > 0, or coefficients that do not start at rest (the message gives the
        joint and the sums).
    """

    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    period: float
    periods: int = 1
    t0: float = field(init=False, default=0.0)
    duration: float = field(init=False)
    start: np.ndarray = field(init=False)

    def __post_init__(self):
        who = "FourierTrajectory"
        q0 = validate.reals(self.q0, f"{who}: q0", "offsets, shape (n,)")
        if q0.ndim != 1 or q0.size < 1:
            raise InputError(f"{who}: q0: expected offsets of shape (n,), got shape {q0.shape}")
        n = q0.size
        q0 = validate.vector(q0, n, f"{who}: q0")
        coeffs = {}
        for name in ("a", "b"):
            c = validate.reals(getattr(self, name), f"{who}: {name}", f"coefficients of shape ({n}, L)")
            if c.ndim != 2 or c.shape[0] != n or c.shape[1] < 1:
                raise InputError(f"{who}: {name}: expected coefficients of shape ({n}, L) with L >= 1, "
                                 f"got shape {c.shape}")
            validate.states(c.T, n, f"{who}: {name}")  # finite
            coeffs[name] = np.array(c)
        a, b = coeffs["a"], coeffs["b"]
        if a.shape != b.shape:
            raise InputError(f"{who}: b: expected the shape of a {a.shape}, got {b.shape}")
        period = validate.number(self.period, f"{who}: period", lo=0, lo_open=True, unit="s")
        periods = validate.integer(self.periods, f"{who}: periods", lo=1)
        harmonics = np.arange(1, a.shape[1] + 1)
        for i in range(n):
            sa, sb = a[i].sum(), (harmonics * b[i]).sum()
            scale = max(1.0, np.abs(a[i]).sum(), np.abs(harmonics * b[i]).sum())
            if abs(sa) > _REST_TOL * scale or abs(sb) > _REST_TOL * scale:
                raise InputError(f"{who}: joint {i + 1}: expected coefficients that start at rest (sum_l a_l = 0 "
                                 f"and sum_l l b_l = 0), got sum a = {sa:.3g}, sum l b = {sb:.3g}")
        omega = 2.0 * math.pi / period
        start = q0 - (b / (omega * harmonics)).sum(axis=1)
        for value in (q0, a, b, start):
            value.setflags(write=False)
        for name, value in (("q0", q0), ("a", a), ("b", b), ("period", period), ("periods", periods),
                            ("duration", period * periods), ("start", start)):
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q0.size

    @property
    def harmonics(self) -> int:
        """L, the number of harmonics."""
        return self.a.shape[1]

    @property
    def omega(self) -> float:
        """w_f = 2 pi / period (rad/s)."""
        return 2.0 * math.pi / self.period

    def _evaluate(self, ts):
        u = np.clip(ts, 0.0, self.duration)[None, :]
        q, qd, qdd = (x.T.copy() for x in _series(_NUMPY, u, self.q0[:, None], self.a, self.b, self.omega))
        held = (ts <= 0.0) | (ts >= self.duration)  # exactly at rest, not to rounding
        q[held], qd[held], qdd[held] = self.start, 0.0, 0.0
        return q, qd, qdd

    def _casadi(self, t):
        u = casadi.fmin(casadi.fmax(t, 0.0), self.duration)
        q, qd, qdd = _series(_CASADI, u, column_like(t, self.q0), column_like(t, self.a), column_like(t, self.b),
                             self.omega)
        held = casadi.logic_or(t <= 0.0, t >= self.duration)
        zero = column_like(t, np.zeros(self.n))
        return (casadi.if_else(held, column_like(t, self.start), q), casadi.if_else(held, zero, qd),
                casadi.if_else(held, zero, qdd))

    def to_toml(self) -> str:
        """The trajectory as TOML text (`read_excitation` reads it back)."""
        def row(values):
            return "[" + ", ".join(repr(float(x)) for x in values) + "]"

        lines = ["# a finite Fourier series per joint: q_i(t) = q0_i + sum_l a_il / (w l) sin(w l t) "
                 "- b_il / (w l) cos(w l t), w = 2 pi / period",
                 "[excitation]", f"period = {float(self.period)!r}", f"periods = {int(self.periods)}",
                 f"q0 = {row(self.q0)}", "a = [" + ", ".join(row(r) for r in self.a) + "]",
                 "b = [" + ", ".join(row(r) for r in self.b) + "]"]
        return "\n".join(lines) + "\n"

    def save(self, path) -> pathlib.Path:
        """Write `to_toml` to a file, atomically.

        Parameters
        ----------
        path : str or os.PathLike
            The file; its folder must exist.

        Returns
        -------
        pathlib.Path
        """
        path = pathlib.Path(path)
        write_text_atomically(path, self.to_toml())
        return path


def read_excitation(path, n: int | None = None) -> FourierTrajectory:
    """A `FourierTrajectory` from a file `FourierTrajectory.save` wrote.

    Parameters
    ----------
    path : str or os.PathLike
    n : int, optional
        The robot's number of joints: a trajectory for another count is refused.

    Returns
    -------
    FourierTrajectory

    Raises
    ------
    ValueError
        A file that cannot be read or is not TOML, a missing ``[excitation]``
        table or key, an unknown key, values of the wrong shape or not finite,
        or (with ``n``) a trajectory for another number of joints; the
        message names the file and the key.
    """
    path = pathlib.Path(path)
    data = read_toml(path, "excitation file")
    table = data.get("excitation")
    if not isinstance(table, dict) or set(data) != {"excitation"}:
        raise InputError(f"{path}: expected one [excitation] table (period, periods, q0, a, b), got keys "
                         f"{sorted(data)}")
    keys = ("period", "periods", "q0", "a", "b")
    unknown = sorted(set(table) - set(keys))
    missing = [k for k in keys if k not in table]
    if unknown or missing:
        raise InputError(f"{path}: excitation: " + (f"unknown key {unknown[0]!r}" if unknown else
                                                    f"key {missing[0]!r} is missing") + f" (keys: {', '.join(keys)})")
    try:
        trajectory = FourierTrajectory(table["q0"], table["a"], table["b"], table["period"], table["periods"])
    except ValueError as exc:
        raise InputError(f"{path}: {str(exc).removeprefix('FourierTrajectory: ')}") from None
    if n is not None and trajectory.n != n:
        raise InputError(f"{path}: expected an excitation for {n} joints, got one for {trajectory.n}")
    return trajectory


class ExcitationFailed(OptimizationFailed):
    """IPOPT did not find an excitation, or the one it found violates a limit on the fine grid.

    Parameters
    ----------
    status : str
        IPOPT's return status.
    iterations : int
    x : array_like
        The last iterate.
    detail : str
        What went wrong, and what to change.
    """

    def __init__(self, status: str, iterations: int, x, detail: str = ""):
        super().__init__(status, iterations, x, detail)
        self.args = (f"excitation design failed: IPOPT status {status} after {iterations} iterations"
                     + (f"; {detail}" if detail else ""),)

    def __str__(self):
        return self.args[0]


@dataclass(frozen=True)
class ExcitationDesign:
    """What `design_excitation` found.

    Attributes
    ----------
    trajectory : FourierTrajectory
        The optimised excitation.
    start : FourierTrajectory
        The seeded start IPOPT began from.
    condition_number, start_condition_number : float
        cond(W) of the stacked base regressor at the design's sample times, for
        each (2-norm, unscaled).
    status : str
        IPOPT's return status.
    iterations : int
    peaks : dict
        On the fine grid: ``"q_low"``, ``"q_high"`` (the range, shape (n,)),
        ``"qd"``, ``"qdd"``, ``"tau"`` (peak |.| per joint).
    """

    trajectory: FourierTrajectory
    start: FourierTrajectory
    condition_number: float
    start_condition_number: float
    status: str
    iterations: int
    peaks: dict


def condition_number(model, trajectory, samples: int = 200) -> float:
    """cond(W) of the base regressor stacked at equally spaced times of the first period.

    Parameters
    ----------
    model : rrr_sym.Model
    trajectory : FourierTrajectory
    samples : int
        How many times (``k period / samples``, k = 0..samples - 1).

    Returns
    -------
    float
        The 2-norm condition number of W, shape (samples n, n_b), unscaled.
    """
    t = np.arange(samples) * (trajectory.period / samples)
    q, qd, qdd = trajectory.evaluate(t)
    W = model.regressor_base(q, qd, qdd).reshape(-1, len(model.base_parameters.names))
    return float(np.linalg.cond(W))


def _start(rng, n, L, omega, centre, half_range, qd_max, qdd_max):
    """Seeded coefficients at rest at t = 0, well inside the limits."""
    l = np.arange(1, L + 1)
    a = rng.uniform(-1.0, 1.0, (n, L))
    b = rng.uniform(-1.0, 1.0, (n, L))
    a[:, 0] -= a.sum(axis=1)
    b[:, 0] -= (l * b).sum(axis=1)
    # the series' bounds: |q - q0| <= sum (|a| + |b|) / (w l), |qd| <= sum |a| + |b|, |qdd| <= sum w l (|a| + |b|)
    s = np.abs(a) + np.abs(b)
    scale = np.min(np.stack([0.3 * half_range / (s / (omega * l)).sum(axis=1), 0.3 * qd_max / s.sum(axis=1),
                             0.3 * qdd_max / (s * omega * l).sum(axis=1)]), axis=0)
    a, b = a * scale[:, None], b * scale[:, None]
    q0 = centre + (b / (omega * l)).sum(axis=1)  # start at the centre of the range
    return q0, a, b


def design_excitation(model, harmonics: int = 5, period: float = 10.0, periods: int = 1, qdd_max=5.0,
                      q_limits=None, samples: int = 200, seed: int = 0, max_iter: int = 100,
                      inertia_floor: float = 0.1, verbose: bool = False) -> ExcitationDesign:
    """A Fourier-series excitation whose stacked base regressor is well conditioned.

    Parameters
    ----------
    model : rrr_sym.Model
        The design model (its limits, inverse dynamics and base parameters).
    harmonics : int
        L, harmonics per joint (1..20).
    period : float
        The base period (s), in (0, 1000].
    periods : int
        How many times the trajectory repeats (1..100).
    qdd_max : float or array of shape (n,)
        Acceleration bound per joint (rad/s^2 or m/s^2), > 0.
    q_limits : array of shape (n, 2), optional
        The position range (default the model's joint limits, revolute ones
        clipped to +-pi).
    samples : int
        Sample times per period of the NLP (20..5000); the check afterwards
        uses ten times as many.
    seed : int
        Seed of the start (>= 0).
    max_iter : int
        IPOPT's iteration limit.
    inertia_floor : float
        Each joint's diagonal entry of the mass matrix stays at least this
        fraction (in [0, 1)) of its value at the centre of the range: away
        from the poses where a joint's inertia nearly vanishes (the RRR arm
        pointing up, for joint 1), whose accelerations under a wrong model
        are too fast for the low-pass filter of `rrr_sym.recording.process`.
    verbose : bool
        Print IPOPT's log.

    Returns
    -------
    ExcitationDesign

    Raises
    ------
    ValueError
        A bad argument (named).
    ExcitationFailed
        IPOPT failed, or the result violates a limit on the fine grid.
    KeyboardInterrupt
        Ctrl-C (or SIGTERM, once the solve has returned; `rrr_sym._core.ipopt.solve`): IPOPT stops at the end
        of its current iteration, ``"excitation design interrupted after <k> IPOPT iterations"``.

    Notes
    -----
    The decision vector is ``x = (q0, vec(a), vec(b))``, ``n (1 + 2 L)``
    entries, with the rest conditions as equality constraints; the sampled
    limits, scaled by `LIMIT_MARGIN`, are inequality constraints; IPOPT uses a
    limited-memory Hessian.
    """
    n = model.n
    L = validate.integer(harmonics, "harmonics", lo=1, hi=20)
    period = validate.number(period, "period", lo=0, lo_open=True, hi=1000, unit="s")
    periods = validate.integer(periods, "periods", lo=1, hi=100)
    qdd_max = validate.vector(qdd_max, n, "qdd_max", broadcast=True, lo=0, lo_open=True)
    N = validate.integer(samples, "samples", lo=20, hi=5000)
    seed = validate.integer(seed, "seed", lo=0)
    max_iter = validate.integer(max_iter, "max_iter", lo=1, hi=100000)
    inertia_floor = validate.number(inertia_floor, "inertia_floor", lo=0, hi=1, hi_open=True)
    if q_limits is None:
        lims = model.q_limits.copy()
        revolute = [j.get("type", "revolute") == "revolute" for j in model.manifest["joints"]]
        for i, rev in enumerate(revolute):
            if rev:
                lims[i] = np.clip(lims[i], -math.pi, math.pi)
    else:
        lims = validate.reals(q_limits, "q_limits", f"shape ({n}, 2)")
        if lims.shape != (n, 2):
            raise InputError(f"q_limits: expected shape ({n}, 2), got {lims.shape}")
        validate.states(lims.T, n, "q_limits")
        if np.any(lims[:, 0] >= lims[:, 1]):
            j = int(np.argmax(lims[:, 0] >= lims[:, 1]))
            raise InputError(f"q_limits: joint {j + 1}: expected lower < upper, got {lims[j].tolist()}")
    centre, half = lims.mean(axis=1), (lims[:, 1] - lims[:, 0]) / 2
    omega = 2.0 * math.pi / period
    rng = np.random.default_rng(seed)
    q0s, a0, b0 = _start(rng, n, L, omega, centre, half, model.qd_max, qdd_max)
    start = FourierTrajectory(q0s, a0, b0, period, periods)

    x = casadi.MX.sym("x", n * (1 + 2 * L))
    q0 = x[:n]
    a = casadi.reshape(x[n:n + n * L], n, L)
    b = casadi.reshape(x[n + n * L:], n, L)
    t = np.arange(N) * (period / N)
    Q, Qd, Qdd = _series(_CASADI, casadi.DM(t[None, :]), q0, a, b, omega)
    columns = [int(c) for c in model.base_parameters.columns]
    qs, qds, qdds = (casadi.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    Yb = model.casadi("regressor")(qs, qds, qdds, model.params)[:, columns]
    gram = casadi.Function("gram", [qs, qds, qdds], [casadi.mtimes(Yb.T, Yb)])
    A = gram.map("gram_sum", "serial", N, [], [0])(Q, Qd, Qdd)
    scale = float(np.trace(_numeric_gram(model, start, N, columns)))  # keeps the objective of order one
    A = A / scale
    objective = casadi.log(casadi.trace(A)) + casadi.log(casadi.trace(casadi.solve(A, casadi.DM.eye(len(columns)))))
    tau = model.casadi("inverse_dynamics").map(N)(Q, Qd, Qdd, model.params)
    harm = casadi.DM(np.arange(1, L + 1))
    rest = casadi.vertcat(casadi.sum2(a), casadi.mtimes(b, harm))
    m = LIMIT_MARGIN
    qs = casadi.SX.sym("q", n)
    diagonal = casadi.Function("diagonal", [qs], [casadi.diag(model.casadi("mass_matrix")(qs, model.params))])
    inertia = diagonal.map(N)(Q)
    floor = inertia_floor * model.mass_matrix(centre).diagonal()
    g = casadi.vertcat(rest, casadi.vec(Q), casadi.vec(Qd), casadi.vec(Qdd), casadi.vec(tau), casadi.vec(inertia))
    lbg = np.concatenate([np.zeros(2 * n), np.tile(centre - m * half, N), np.tile(-m * model.qd_max, N),
                          np.tile(-m * qdd_max, N), np.tile(-m * model.tau_max, N), np.tile(floor, N)])
    ubg = np.concatenate([np.zeros(2 * n), np.tile(centre + m * half, N), np.tile(m * model.qd_max, N),
                          np.tile(m * qdd_max, N), np.tile(m * model.tau_max, N), np.full(n * N, np.inf)])
    interrupt = threading.Event()
    stop = ipopt.StopWhenInterrupted(interrupt, x.numel(), g.numel())  # alive as long as the solver
    solver = casadi.nlpsol("excitation", "ipopt", {"x": x, "f": objective, "g": g}, {
        "ipopt.max_iter": max_iter, "ipopt.hessian_approximation": "limited-memory", "ipopt.tol": 1e-6,
        "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5,
        "ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.sb": "yes", "iteration_callback": stop})
    x0 = np.concatenate([q0s, a0.ravel(order="F"), b0.ravel(order="F")])
    sol, stats = ipopt.solve(solver, interrupt, "excitation design", x0=x0, lbg=lbg, ubg=ubg)
    status, iterations = str(stats.get("return_status", "unknown")), int(stats.get("iter_count", 0))
    xs = np.array(sol["x"], dtype=float).ravel()
    # a limited-memory Hessian converges slowly near the optimum: the last iterate is kept when the iterations
    # run out if it passes what a solution must (the limits on the fine grid, a better condition number; below)
    if not (stats.get("success", False) or status == "Maximum_Iterations_Exceeded"):
        raise ExcitationFailed(status, iterations, xs, "no excitation within the limits was found; use fewer "
                               "harmonics, a longer period or wider limits")
    a_s = xs[n:n + n * L].reshape(n, L, order="F")
    b_s = xs[n + n * L:].reshape(n, L, order="F")
    # the rest conditions hold to IPOPT's tolerance: make them exact
    l = np.arange(1, L + 1)
    a_s[:, 0] -= a_s.sum(axis=1)
    b_s[:, 0] -= (l * b_s).sum(axis=1)
    trajectory = FourierTrajectory(xs[:n], a_s, b_s, period, periods)
    peaks = _check_limits(model, trajectory, 10 * N, lims, qdd_max, status, iterations, xs)
    found, began = condition_number(model, trajectory, N), condition_number(model, start, N)
    if not found < began:
        raise ExcitationFailed(status, iterations, xs, f"the condition number {found:.4g} is not below the "
                               f"start's {began:.4g}; try another seed or more iterations")
    return ExcitationDesign(trajectory, start, found, began, status, iterations, peaks)


def _numeric_gram(model, trajectory, N, columns):
    t = np.arange(N) * (trajectory.period / N)
    Y = model.regressor(*trajectory.evaluate(t))[..., columns].reshape(-1, len(columns))
    return Y.T @ Y


def _check_limits(model, trajectory, N, lims, qdd_max, status, iterations, x) -> dict:
    """The peaks on a grid of N times per period; `ExcitationFailed` naming the first limit violated."""
    t = np.arange(N + 1) * (trajectory.period / N)
    q, qd, qdd = trajectory.evaluate(t)
    tau = model.inverse_dynamics(q, qd, qdd)
    peaks = {"q_low": q.min(axis=0), "q_high": q.max(axis=0), "qd": np.abs(qd).max(axis=0),
             "qdd": np.abs(qdd).max(axis=0), "tau": np.abs(tau).max(axis=0)}
    checks = [("position below its lower limit", peaks["q_low"] < lims[:, 0], peaks["q_low"], lims[:, 0]),
              ("position above its upper limit", peaks["q_high"] > lims[:, 1], peaks["q_high"], lims[:, 1]),
              ("velocity beyond qd_max", peaks["qd"] > model.qd_max, peaks["qd"], model.qd_max),
              ("acceleration beyond qdd_max", peaks["qdd"] > qdd_max, peaks["qdd"], qdd_max),
              ("torque beyond tau_max", peaks["tau"] > model.tau_max, peaks["tau"], model.tau_max)]
    for what, bad, value, limit in checks:
        if bad.any():
            j = int(np.argmax(bad))
            raise ExcitationFailed(status, iterations, x, f"on the fine grid joint {j + 1} has its {what} "
                                   f"({value[j]:.6g} against {limit[j]:.6g}); use more samples")
    return peaks
