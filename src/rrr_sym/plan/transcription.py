"""The NLP of `rrr_sym.plan.plan_motion` for one structure (robot, intervals, legs), compiled and cached.

`Transcription` builds the exact constant-acceleration transcription of
`rrr_sym.plan` and its IPOPT (generated as C, compiled once per structure
and cached by the hash of its graph); `transcription` builds it once per
process.
"""
from __future__ import annotations

import threading

import casadi
import numpy as np

from ..model import native

__all__ = ["Transcription", "transcription", "split_intervals"]

#: The compiler flags of the NLP's library: -O0 compiles the seed arm's in a third of -O1's time, and its
#: solves take about as long (most of a solve is IPOPT's own linear algebra).
_FLAGS = (*native.SHARED, "-O0")


def split_intervals(intervals: int, legs: int) -> list:
    """Intervals per leg: as equal as they can be, the first legs one longer.

    Parameters
    ----------
    intervals : int
        N, at least ``legs``.
    legs : int
        S, the motion's legs (one more than its via poses).

    Returns
    -------
    list of int
        S counts that add up to N.
    """
    base, extra = divmod(intervals, legs)
    return [base + (1 if s < extra else 0) for s in range(legs)]


class Transcription:
    """The NLP of one structure: a robot's inverse dynamics, N intervals, and their split into legs.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot (its generated ``inverse_dynamics``).
    counts : sequence of int
        The intervals of each leg (`split_intervals`).

    Notes
    -----
    With n joints, N intervals and S legs (``counts[s]`` intervals each),
    the decision vector is::

        x = [vec Q (n (N+1)), vec QD (n (N+1)), vec A (n N), T (S)]

    columns of Q, QD the knots, columns of A the intervals' accelerations
    divided by ``a_scale``, T the legs' durations; an interval of leg s lasts
    ``h = T[s] / counts[s]``.  The parameter vector is::

        p = [p_model (n_p), W (n), tau_scale (n), a_scale (n), w_time, w_effort, T_fixed, Ts]

    and the constraints, in order: the position and velocity defects
    (n N each), the torques at the start and at the end of each interval
    divided by ``tau_scale`` (n N each), the velocity one controller period
    ``Ts`` past the end of each interval with that interval's acceleration,
    ``qd_{k+1} + a_k Ts`` (n N), and ``sum T - T_fixed`` (one).  The
    objective is ``w_time sum T + w_effort E``, ``E = sum h (tau_a^T W tau_a
    + tau_b^T W tau_b) / 2``.
    """

    def __init__(self, model, counts):
        n, N, S = model.n, int(sum(counts)), len(counts)
        self.n, self.N, self.S, self.counts, self.n_p = n, N, S, tuple(counts), len(model.params)
        x = casadi.MX.sym("x", 2 * n * (N + 1) + n * N + S)
        p = casadi.MX.sym("p", self.n_p + 3 * n + 4)
        Q = casadi.reshape(x[: n * (N + 1)], n, N + 1)
        QD = casadi.reshape(x[n * (N + 1): 2 * n * (N + 1)], n, N + 1)
        offset = 2 * n * (N + 1)
        T = x[offset + n * N:]
        pm = p[: self.n_p]
        W, tau_scale, a_scale = (p[self.n_p + k * n: self.n_p + (k + 1) * n] for k in range(3))
        w_time, w_effort, T_fixed, Ts = p[-4], p[-3], p[-2], p[-1]
        A = casadi.reshape(x[offset: offset + n * N], n, N) * casadi.repmat(a_scale, 1, N)
        select = np.zeros((S, N))
        start = 0
        for s, count in enumerate(counts):
            select[s, start: start + count] = 1.0 / count
            start += count
        h = casadi.mtimes(T.T, casadi.DM(select))  # (1, N)
        H = casadi.repmat(h, n, 1)
        q0, q1, v0, v1 = Q[:, :N], Q[:, 1:], QD[:, :N], QD[:, 1:]
        defect_q = q1 - q0 - H * v0 - 0.5 * H * H * A
        defect_qd = v1 - v0 - H * A
        inverse = model.casadi("inverse_dynamics").map("inverse_dynamics_map", "serial", 2 * N, [3], [])  # p shared
        tau = inverse(casadi.horzcat(q0, q1), casadi.horzcat(v0, v1), casadi.horzcat(A, A), pm)
        tau_a, tau_b = tau[:, :N], tau[:, N:]
        scale = casadi.repmat(tau_scale, 1, 2 * N)
        effort = 0.5 * casadi.sum2(h * casadi.mtimes(W.T, tau_a * tau_a + tau_b * tau_b))
        f = w_time * casadi.sum1(T) + w_effort * effort
        # a sampled loop holds a period's torque: an interval's acceleration carries on up to Ts past its end
        held = casadi.vec(v1 + Ts * A)
        g = casadi.vertcat(casadi.vec(defect_q), casadi.vec(defect_qd), casadi.vec(tau / scale), held,
                           casadi.sum1(T) - T_fixed)
        self.nlp = {"x": x, "p": p, "f": f, "g": g}
        self.nx, self.ng, self.np = x.numel(), g.numel(), p.numel()
        self.parts = casadi.Function("plan_parts", [x, p], [tau_a, tau_b, effort], ["x", "p"],
                                     ["tau_a", "tau_b", "effort"])
        self.robot = model.name

    def options(self, max_iter: int, verbose: bool, stop, hessian: str, warm: bool = False) -> dict:
        """IPOPT's options.

        Parameters
        ----------
        max_iter : int
            IPOPT's iteration limit.
        verbose : bool
            Print IPOPT's log.
        stop : rrr_sym._core.ipopt.StopWhenInterrupted
            The iteration callback that stops IPOPT on a signal.
        hessian : {"exact", "limited-memory"}
        warm : bool
            Start from the given x and multipliers, near the solution.
        """
        opts = {"ipopt.hessian_approximation": hessian, "ipopt.max_iter": int(max_iter),
                "ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": 1e-8, "ipopt.acceptable_tol": 1e-6, "iteration_callback": stop}
        if warm:
            opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                         "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6})
        return opts

    def solver(self, opts: dict, hessian: str):
        """IPOPT on the compiled NLP (compiled on first use of this structure, then cached by its graph's hash),
        and the seconds spent compiling.

        Parameters
        ----------
        opts : dict
            IPOPT's options (`options`).
        hessian : {"exact", "limited-memory"}
            Mixed into the cache key (an exact Hessian is generated, a limited-memory one is not).
        """
        why = (f"rrr_sym.plan: compiling the NLP of {self.robot} with {self.N} intervals in {self.S} "
               f"leg{'s' if self.S > 1 else ''} ({hessian} Hessian): the first plan of this structure (cached "
               "afterwards)...")
        return native.compiled_nlpsol("plan", self.nlp, opts, extra=hessian, note=why, flags=_FLAGS)

    def split(self, x):
        """``(Q, QD, A, T)`` of a decision vector: shapes (N + 1, n), (N + 1, n), (N, n) and (S,).

        Parameters
        ----------
        x : ndarray, shape (nx,)
            A decision vector (or bounds of one); A is the scaled acceleration.
        """
        n, N = self.n, self.N
        Q = x[: n * (N + 1)].reshape(N + 1, n)
        QD = x[n * (N + 1): 2 * n * (N + 1)].reshape(N + 1, n)
        A = x[2 * n * (N + 1): 2 * n * (N + 1) + n * N].reshape(N, n)
        T = x[2 * n * (N + 1) + n * N:]
        return Q, QD, A, T

    def join(self, Q, QD, A, T):
        """The decision vector of its parts, the inverse of `split`.

        Parameters
        ----------
        Q, QD : array_like, shape (N + 1, n)
            Position and velocity at the knots.
        A : array_like, shape (N, n)
            The intervals' accelerations divided by ``a_scale``.
        T : array_like, shape (S,)
            The legs' durations (s).
        """
        return np.concatenate([np.ravel(Q), np.ravel(QD), np.ravel(A), np.ravel(T)])


_TRANSCRIPTIONS = {}
_TRANSCRIPTIONS_LOCK = threading.Lock()


def transcription(model, counts) -> Transcription:
    """The NLP of a structure, built once per process (the compiled library is cached on disk as well).

    Parameters
    ----------
    model : rrr_sym.Model
    counts : sequence of int
        The intervals of each leg.
    """
    key = (str(model.folder), model.name, tuple(counts))
    with _TRANSCRIPTIONS_LOCK:
        if key not in _TRANSCRIPTIONS:
            _TRANSCRIPTIONS[key] = Transcription(model, counts)
        return _TRANSCRIPTIONS[key]
