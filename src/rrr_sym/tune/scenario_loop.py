"""The tuner's compiled closed loop: one scenario's cost and aggregated constraints, and their derivatives.

`ScenarioLoop` wraps a `rrr_sym.simulate.ClosedLoop` (built without
saturation or noise, every sample kept) into one compiled function of a
scenario and the gains::

    (q0, qd0, Kp, Kd, Ki, p_plant[, gamma], Q, R, W, inv_tau_max, inv_e_max) -> (y, dy/d(Kp, Kd), diverged_step)
    y = (J, L_tau (n), L_e (n))

with ``J = Ts sum_k [e_k^T Q e_k + ed_k^T R ed_k + u_k^T W u_k]`` and the
running Kreisselmeier-Steinhauser aggregates, per joint,
``L = log(sum_k exp(rho r_k)) / rho`` of ``r_k = (tau_k / tau_max)^2 - 1`` and
``r_k = (e_k / e_max)^2 - 1`` (``inv_e_max = 0``: no error limit, ``r = -1``).
The loop carries ``J`` and ``L`` in its state (``L`` by a running
log-sum-exp), so it keeps no samples, and every value that is not
structure (the weights, the limits, the plant, the initial state, the
integral gains, the adaptation gain) is an input: changing them never
recompiles.

The derivatives come from one of three forms, measured in
``benchmarks/bench_tune.py`` and ``benchmarks/bench_schedule.py``:

* ``"sensitivity"`` (the default for up to 2 (2 n + 1) gains where the
  period is one RK4 step): the derivative of the differentiable part of
  the state (q, qd, z, the adapted parameters, J, L) with respect to the
  gains is carried alongside it, each period advancing it by one forward
  sweep with 2 n K directions of the period's own expression;
* ``"forward"``: CasADi's forward mode with 2 n K directions of the whole
  compiled loop (the default when a period has RK4 sub-steps);
* ``"reverse"`` (the default for more gains: schedules): CasADi's reverse
  mode of the whole loop, one adjoint sweep per output (2 n + 1), so its
  cost does not grow with the number of gains;
* ``"values"``: no derivatives (zeros), for derivative-free methods.

With a gain schedule of ``segments`` pieces, ``Kp`` and ``Kd`` are n K
values (segment by segment, each the n joints' gains), sample ``k`` of the
``N + 1`` using segment ``floor(k K / (N + 1))`` (`segment_starts`).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import casadi
import numpy as np

from ..control import scheduled_gains
from ..errors import InputError
from ..model import native
from ..simulate import LoopState, repeat, rk4_step

#: Aggregation sharpness of the Kreisselmeier-Steinhauser constraints.
KS_RHO = 50.0
#: The running aggregates start here, below any ratio (every ratio is >= -1): exp(rho (L0 + 1)) is 1e-196.
_L_START = -10.0
#: The derivative forms of `ScenarioLoop`.
METHODS = ("sensitivity", "forward", "reverse", "values")
#: Compiler flags of the loop: -O1 builds it in a third of -O2's time and runs it as fast (measured on the seed arm).
FLAGS = (*native.SHARED[1:], "-O1")


def segment_starts(samples: int, segments: int) -> np.ndarray:
    """The first sample of each segment of a schedule: sample ``k`` of ``samples`` is in segment ``floor(k K / samples)``.

    Returns
    -------
    ndarray of int, shape (segments + 1,)
        ``starts[j] = ceil(j samples / K)``; the last is ``samples``.
    """
    return np.array([-(-j * samples // segments) for j in range(segments + 1)], dtype=int)


@dataclass(frozen=True)
class ScenarioState:
    """The layout of the scenario loop's state ``a = (s, J, L_tau, L_e[, S])``.

    Parameters
    ----------
    loop : rrr_sym.simulate.LoopState
        The layout of ``s``, the closed loop's state.
    gains : int
        The number P of gains the derivatives are taken with respect to (2 n K).

    Notes
    -----
    ``J`` is the cost so far, ``L_tau`` and ``L_e`` (n each) the running
    aggregates; together they are the output ``y`` (`cost`).  With
    sensitivities, ``S`` (nd x P, column by column) follows: the derivative
    of the differentiable entries (`differentiable`: q, qd, z and pi_hat of
    ``s``, then ``y``) with respect to the gains.
    """

    loop: LoopState
    gains: int

    @property
    def n(self) -> int:
        return self.loop.n

    @property
    def s(self) -> slice:
        return slice(0, self.loop.size)

    @property
    def J(self) -> int:
        return self.loop.size

    @property
    def L_tau(self) -> slice:
        return slice(self.loop.size + 1, self.loop.size + 1 + self.n)

    @property
    def L_e(self) -> slice:
        return slice(self.loop.size + 1 + self.n, self.head)

    @property
    def cost(self) -> slice:
        """``y = (J, L_tau, L_e)``."""
        return slice(self.loop.size, self.head)

    @property
    def head(self) -> int:
        """Entries before ``S``."""
        return self.loop.size + 1 + 2 * self.n

    @property
    def differentiable(self) -> list:
        """The indices into ``s`` of the entries with derivatives: q, qd, z, pi_hat."""
        index = np.arange(self.loop.size)
        return np.concatenate([index[self.loop.q], index[self.loop.qd], index[self.loop.z],
                               index[self.loop.pi_hat]]).tolist()

    @property
    def nd(self) -> int:
        """Rows of ``S``: the differentiable entries of ``s``, then ``y``."""
        return len(self.differentiable) + 1 + 2 * self.n

    @property
    def sensitivity(self) -> slice:
        """``S``, column by column."""
        return slice(self.head, self.head + self.nd * self.gains)

    @property
    def rows_q(self) -> slice:
        """The rows of ``S`` of q."""
        return slice(0, self.n)

    @property
    def rows_qd(self) -> slice:
        """The rows of ``S`` of qd."""
        return slice(self.n, 2 * self.n)

    @property
    def rows_cost(self) -> slice:
        """The rows of ``S`` of ``y``."""
        return slice(self.nd - 1 - 2 * self.n, self.nd)


def _blocks(names, sizes) -> dict:
    """Each name's slice of a vector made of the named blocks, one under the other."""
    edges = np.cumsum([0, *sizes]).tolist()
    return {name: slice(edges[i], edges[i + 1]) for i, name in enumerate(names)}


def _logaddexp(a, b, rho=KS_RHO):
    """``log(exp(rho a) + exp(rho b)) / rho``, without overflow, elementwise."""
    return casadi.fmax(a, b) + casadi.log1p(casadi.exp(-rho * casadi.fabs(a - b))) / rho


def aggregate_ks(values, rho=KS_RHO):
    """The Kreisselmeier-Steinhauser aggregate of running aggregates ``L`` (a CasADi row or column vector)."""
    top = casadi.mmax(values)
    return top + casadi.log(casadi.sum1(casadi.vec(casadi.exp(rho * (values - top))))) / rho


class ScenarioLoop:
    """The compiled function of the module docstring for one loop, schedule and derivative form.

    Parameters
    ----------
    loop : rrr_sym.simulate.ClosedLoop
        Built with ``limits=False``, ``noise=False``, ``record_every=1`` and the plant not folded.
    segments : int
        Pieces of the gain schedule (1: constant gains).
    method : {"sensitivity", "forward"}, optional
        Default ``"sensitivity"`` where a period is one RK4 step, else ``"forward"``.

    Attributes
    ----------
    function : casadi.Function
        Named inputs as in the module docstring, outputs ``y`` (2 n + 1), ``dy`` (2 n + 1 x 2 n K), ``diverged_step``.
    compile_time : float
        Seconds spent compiling in `compiled` (0 when it was cached).
    """

    def __init__(self, loop, segments: int = 1, method=None):
        if loop.limits or loop.noise or loop.record_every != 1 or loop.fold_plant:
            raise InputError("ScenarioLoop: expected a loop without limits or noise, every sample kept, the plant "
                             "not folded")
        P = 2 * loop.n * int(segments)
        if method is None:   # measured on the seed arm: 17 ms a run for 6 gains, 65 ms for reverse whatever the count
            method = "reverse" if P > 2 * (1 + 2 * loop.n) else "sensitivity" if loop.substeps == 1 else "forward"
        if method not in METHODS:
            raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if method == "sensitivity" and loop.substeps != 1:
            raise InputError("method: 'sensitivity' needs one RK4 step per period (dt = 1 / control_rate)")
        self.loop, self.segments, self.method = loop, int(segments), method
        self.n = loop.n
        self.starts = segment_starts(loop.K + 1, self.segments)
        self.law_names = [name for name, _ in loop.law_inputs()]
        self.law_sizes = [size for _, size in loop.law_inputs()]
        self.n_plant = len(loop.plant.params)
        self.layout = ScenarioState(loop.state, 2 * loop.n * self.segments)
        n = loop.n
        self.input_names = ["q0", "qd0", "Kp", "Kd", "Ki", "p_plant", *self.law_names, "Q", "R", "W", "inv_tau_max",
                            "inv_e_max"]
        self.input_sizes = [n, n, n * self.segments, n * self.segments, n, self.n_plant, *self.law_sizes,
                            n, n, n, n, n]
        # the inputs after q0, qd0, one under the other: the constants c of a period
        self.constants = _blocks(self.input_names[2:], self.input_sizes[2:])
        self.gain_block = slice(self.constants["Kp"].start, self.constants["Kd"].stop)   # the P gains: Kp, Kd
        self.function = self._function()
        self.compile_time = 0.0
        self._compiled = None

    # -- the period ----------------------------------------------------------------------------------------
    def _law(self, symbolic):
        """The controller's half of a period and the cost of its sample, on symbols ``(a, c)`` (``a`` without ``S``).

        Returns the symbols, ``theta`` (the scheduled gains: Kp then Kd of ``c``), and the expressions
        ``tau`` (held over the period), the cost and aggregates after the sample, ``y = (J, L_tau, L_e)``
        (their previous values are ``a``'s), and the loop's state after the period ``s_next``, of which
        the controller's half (``tau``, everything after q, qd) is what the caller keeps.
        """
        loop, n, K, layout, blocks = self.loop, self.n, self.segments, self.layout, self.constants
        a, c = symbolic.sym("a", layout.head), symbolic.sym("c", self.constants["inv_e_max"].stop)
        s, J, L_tau, L_e = a[layout.s], a[layout.J], a[layout.L_tau], a[layout.L_e]
        theta = c[self.gain_block]
        Kp, Kd, Ki = theta[blocks["Kp"]], theta[blocks["Kd"]], c[blocks["Ki"]]   # the gain block leads c
        inner = c[blocks["p_plant"].start:blocks["p_plant"].stop + sum(self.law_sizes)]   # p_plant and the law's
        Q, R, W, inv_tau_max, inv_e_max = casadi.vertsplit(c[blocks["Q"].start:], n)   # the weights and limits
        k = loop.state.split(s).k
        Kp_now, Kd_now = (Kp, Kd) if K == 1 else scheduled_gains(Kp, Kd, k, [int(v) for v in self.starts[:-1]], n)
        # the loop's own period, of which only the controller's half (tau, what follows q, qd) is kept here
        out = dict(zip(loop.period.name_out(), loop.period(s, casadi.vertcat(Kp_now, Kd_now, Ki, inner))))
        q, qd, tau = out["q"], out["qd"], out["tau"]
        ref = loop.trajectory.casadi(k * loop.Ts)
        e, ed, u = ref[0] - q, ref[1] - qd, tau - out["tau_feedforward"]
        J_next = J + loop.Ts * (casadi.dot(Q, e**2) + casadi.dot(R, ed**2) + casadi.dot(W, u**2))
        L_tau_next = _logaddexp(L_tau, (tau * inv_tau_max) ** 2 - 1)
        L_e_next = _logaddexp(L_e, (e * inv_e_max) ** 2 - 1)
        return a, c, theta, tau, casadi.vertcat(J_next, L_tau_next, L_e_next), out["s_next"]

    def _step(self, with_sensitivity: bool) -> casadi.Function:
        """One period ``(a, c) -> a_next`` of the extended state (see the module docstring).

        With sensitivities: the controller's half and the cost (one SX function, with one forward sweep of P
        directions), then RK4 over the plant on the state and its P derivative columns at once (RK4 is
        linear in its stages, so the columns advance by the same combinations), each stage one call of
        the forward dynamics and its P directional derivatives: the code holds the dynamics once.
        """
        loop, n, layout, state = self.loop, self.n, self.layout, self.loop.state
        nd, P = layout.nd, layout.gains
        if not with_sensitivity:
            symbolic = casadi.SX if loop.period.is_a("SXFunction") else casadi.MX
            a, c, _, _, acc, s_next = self._law(symbolic)
            return casadi.Function("tune_period", [a, c], [casadi.densify(casadi.vertcat(s_next, acc))], ["a", "c"],
                                   ["a_next"])
        a, c, theta, tau, acc, s_next = self._law(casadi.SX)
        rest = s_next[state.rest]
        s = a[layout.s]
        d = casadi.vertcat(*[s[i] for i in layout.differentiable], a[layout.cost])
        S = casadi.SX.sym("S", nd, P)
        seeds = casadi.vertcat(S, casadi.DM.eye(P))
        after = state.split(s_next)
        rest_d = casadi.vertcat(after.z, after.pi_hat, acc)   # z, pi_hat, J, L after the period
        law = casadi.Function("tune_law", [a, c, S], [casadi.densify(v) for v in (
            tau, casadi.jtimes(tau, casadi.vertcat(d, theta), seeds), rest, acc, rest_d,
            casadi.jtimes(rest_d, casadi.vertcat(d, theta), seeds))])
        # the forward dynamics and its P directional derivatives, one function
        fd = loop.plant.casadi("forward_dynamics")
        qs, qds, taus = casadi.SX.sym("q", n), casadi.SX.sym("qd", n), casadi.SX.sym("tau", n)
        ps = casadi.SX.sym("p", self.n_plant)
        Sx = casadi.SX.sym("Sx", 3 * n, P)
        qdd = fd(qs, qds, taus, ps)
        fd_sens = casadi.Function("tune_fd", [qs, qds, taus, ps, Sx], [casadi.densify(v) for v in (
            qdd, casadi.jtimes(qdd, casadi.vertcat(qs, qds, taus), Sx))])
        A, C = casadi.MX.sym("a", layout.sensitivity.stop), casadi.MX.sym("c", c.numel())
        a_mx, S_mx = A[:layout.head], casadi.reshape(A[layout.sensitivity], nd, P)
        tau_v, S_tau, rest_v, acc_v, _, S_rest = law(a_mx, C, S_mx)
        p_v = C[self.constants["p_plant"]]

        def augmented(q_, qd_, tau_):   # columns: the value, then its P derivatives
            out = fd_sens(q_[:, 0], qd_[:, 0], tau_[:, 0], p_v, casadi.vertcat(q_[:, 1:], qd_[:, 1:], tau_[:, 1:]))
            return casadi.horzcat(out[0], out[1])

        q_aug = casadi.horzcat(a_mx[state.q], S_mx[layout.rows_q, :])
        qd_aug = casadi.horzcat(a_mx[state.qd], S_mx[layout.rows_qd, :])
        tau_aug = casadi.horzcat(tau_v, S_tau)
        q1, qd1 = rk4_step(augmented, q_aug, qd_aug, tau_aug, loop.Ts)
        S_next = casadi.vertcat(q1[:, 1:], qd1[:, 1:], S_rest)
        a_next = casadi.vertcat(state.join(casadi.vertcat(q1[:, 0], qd1[:, 0]), rest_v), acc_v, casadi.vec(S_next))
        return casadi.Function("tune_period_sens", [A, C], [a_next], ["a", "c"], ["a_next"])

    def _function(self) -> casadi.Function:
        loop, n, layout = self.loop, self.n, self.layout
        P, nd, names = layout.gains, layout.nd, self.input_names
        args = [casadi.MX.sym(name, size) for name, size in zip(names, self.input_sizes)]
        q0, qd0 = args[0], args[1]
        c = casadi.vertcat(*args[2:])
        pi_start = None
        if loop.adapted is not None:
            pi_start = loop.controller_model.casadi("dynamic_parameters")(
                casadi.DM(loop.controller_model.params))[loop.adapted["columns"]]
        s0 = loop.state.start(q0, qd0, None, pi_start)
        periods = loop.K + 1
        head = casadi.vertcat(s0, 0, casadi.DM.ones(2 * n) * _L_START)
        if self.method == "sensitivity":
            step = self._step(True)
            a = repeat(step, periods, "tune_periods")(casadi.vertcat(head, casadi.DM.zeros(nd * P)), c)
            y = a[layout.cost]
            S = casadi.reshape(a[layout.sensitivity], nd, P)
            dy = S[layout.rows_cost, :]
        else:
            step = self._step(False)
            repeated = repeat(step, periods, "tune_periods")
            theta = casadi.MX.sym("theta", P)
            c_theta = casadi.vertcat(theta, c[self.gain_block.stop:])
            nominal = casadi.Function("tune_nominal", [theta, *args], [repeated(head, c_theta)])
            a = nominal(c[self.gain_block], *args)
            y = a[layout.cost]
            if self.method == "values":   # for methods without derivatives (the benchmarks' Nelder-Mead)
                dy = casadi.DM.zeros(1 + 2 * n, P)
            elif self.method == "forward":
                fwd = nominal.forward(P)
                seeds = [casadi.DM.eye(P)] + [casadi.DM.zeros(v.numel(), P) for v in args]
                dy = fwd(c[self.gain_block], *args, a, *seeds)[layout.cost, :]
            else:   # one adjoint sweep per output (2 n + 1 of them), whatever the number of gains
                rev = nominal.reverse(1 + 2 * n)
                seeds = casadi.DM.zeros(a.numel(), 1 + 2 * n)
                seeds[layout.cost, :] = casadi.DM.eye(1 + 2 * n)
                dy = rev(c[self.gain_block], *args, a, seeds)[0].T
        diverged_step = a[loop.state.diverged_step]   # s leads a
        return casadi.Function("tune_scenario", args, [casadi.densify(y), casadi.densify(dy), diverged_step], names,
                               ["y", "dy", "diverged_step"])

    # -- compiled ------------------------------------------------------------------------------------------
    def compiled(self, note: str | None = None):
        """The compiled `function` (a `rrr_sym.model.native.CFunction`), built once per content and cached.

        Raises
        ------
        rrr_sym.model.native.CompileError
            Without a working C compiler (callers fall back to `function` in CasADi's virtual machine).
        """
        if self._compiled is None:
            digest = hashlib.sha256(self.function.serialize().encode() + casadi.__version__.encode()).hexdigest()
            export = f"{self.loop.plant.name}_tune_scenario_{digest[:16]}"
            functions = native.compile_casadi([(export, self.function)], f"{self.loop.plant.name}-tune",
                                              note=note, flags=FLAGS, key=digest.encode())
            self._compiled = functions[export]
            self.compile_time = self._compiled.library.compile_time
        return self._compiled

    def evaluate(self, values: list, function=None):
        """``(y, dy, diverged_step)`` as arrays for the inputs ``values`` (in `function`'s order).

        Parameters
        ----------
        values : list of ndarray
        function : CFunction, optional
            The compiled function (default: CasADi's virtual machine).
        """
        f = self.function
        if function is None:
            y, dy, step = f(*values)
            return np.array(y).ravel(), np.array(dy), float(step)
        outs = [np.empty(f.nnz_out(i)) for i in range(f.n_out())]
        function(*[np.ascontiguousarray(v, dtype=float).ravel() for v in values], *outs)
        rows, cols = f.size_out(1)
        return outs[0], outs[1].reshape(cols, rows).T, float(outs[2][0])
