"""PD-gain optimisation through the simulated closed loop, with IPOPT and exact gradients.

The problem, for the decision variables ``Kp, Kd`` (per joint; or natural
frequency ``w`` and damping ratio ``z``, ``Kp = w^2``, ``Kd = 2 z w``)::

    minimise   mean_s J_s     (or max_s J_s, in epigraph form)
    J_s = Ts sum_k [ e_k^T Q e_k + ed_k^T R ed_k + (tau_k - tau_ff,k)^T W (tau_k - tau_ff,k) ]
    subject to |tau_i(t_k)| <= tau_max_i  at every controller sample of every scenario,
               Kd_i >= 2 zeta_min sqrt(Kp_i)  (optional),  |e_i(t_k)| <= e_max (optional),
               bounds on Kp and Kd

over scenarios ``s`` (plant variants: payloads, mass errors, initial offsets;
the controller's model stays nominal), where ``e = q_d - q``, ``ed = qd_d -
qd``, ``tau_ff`` is the controller's torque with zero gains (its
feedforward) and ``Q, R, W`` are diagonal weights.  The torque constraints
enter the NLP aggregated per joint by a Kreisselmeier-Steinhauser function,
a smooth upper bound of the maximum over all samples and scenarios, so a
feasible solution respects every sample; the tuned gains are then
re-simulated with the plain simulator (with saturation on) and checked.

Single shooting: the decision variables are just 2n gains and the closed
loop is stable over the gain bounds, so the simulation graph itself (the
compiled CasADi ``mapaccum`` of `rrr_sym.simulate.ClosedLoop`) is the
constraint-free forward map; IPOPT gets exact first derivatives from
CasADi's algorithmic differentiation of that graph and a limited-memory
Hessian.  The NLP's functions are generated as C and compiled once, cached
by the hash of their code.
"""
from __future__ import annotations

import hashlib
import time
import warnings
from dataclasses import dataclass, field

import casadi
import numpy as np

from . import _native
from .control import Gains, scaled_inertia
from .simulate import ClosedLoop, SimulationResult

__all__ = ["OptimizationFailed", "Scenario", "Weights", "TuneResult", "tune_gains", "DEFAULT_SCENARIOS", "main"]

#: Aggregation sharpness of the Kreisselmeier-Steinhauser constraints.
KS_RHO = 50.0


class OptimizationFailed(RuntimeError):
    """IPOPT did not solve the problem, or its solution violates a constraint when re-simulated."""

    def __init__(self, status: str, iterations: int, x, detail: str = ""):
        self.status, self.iterations, self.x = status, iterations, np.asarray(x, dtype=float)
        extra = f"; {detail}" if detail else ""
        super().__init__(f"gain optimisation failed: IPOPT status {status} after {iterations} iterations"
                         f"{extra}; last iterate {np.round(self.x, 6).tolist()}")


@dataclass(frozen=True)
class Scenario:
    """A plant variant: a payload (kg) at the tool, link masses and inertias scaled by ``1 + mass_error``,
    and an initial offset (rad) from the reference."""

    name: str
    payload: float = 0.0
    mass_error: float = 0.0
    offset: tuple = ()

    def plant(self, model):
        plant = scaled_inertia(model, 1.0 + self.mass_error) if self.mass_error else model
        return plant.with_params(payload=model.param("payload") + self.payload) if self.payload else plant

    def q0(self, q_ref0):
        offset = np.zeros(len(q_ref0)) if not len(self.offset) else np.broadcast_to(self.offset, len(q_ref0))
        return np.asarray(q_ref0, float) + offset


DEFAULT_SCENARIOS = (Scenario("payload 0 kg"), Scenario("payload 0.25 kg", payload=0.25),
                     Scenario("payload 0.5 kg", payload=0.5))


@dataclass(frozen=True)
class Weights:
    """Diagonal weights, per joint: ``Q`` on the error (1/rad^2/s), ``R`` on its rate, ``W`` on the feedback torque."""

    Q: np.ndarray
    R: np.ndarray
    W: np.ndarray

    @classmethod
    def for_joints(cls, n, Q=1.0, R=0.0, W=1e-2):
        full = lambda v, name: _nonnegative(np.broadcast_to(np.asarray(v, float).reshape(-1), (n,)), name)
        return cls(full(Q, "Q"), full(R, "R"), full(W, "W"))


def _nonnegative(v, name):
    if not np.isfinite(v).all() or (v < 0).any():
        raise ValueError(f"weights: {name} must be finite and >= 0, got {v.tolist()}")
    return np.array(v)


@dataclass
class TuneResult:
    """What `tune_gains` found.

    Attributes
    ----------
    gains, initial : Gains
    cost, initial_cost : float
        The objective (mean or worst over the scenarios) of the two, from re-simulation.
    scenario_costs, initial_scenario_costs : list of float
    after, before : list of SimulationResult
        Re-simulations (saturation on) of every scenario.
    status : str
        IPOPT's return status; ``iterations`` its iteration count.
    cost_history : list of float
        The NLP objective (scaled to 1 at the initial gains) per IPOPT iteration.
    wall_time, compile_time : float
        Seconds for the whole tuning, and of it for compiling (0 when cached).
    """

    gains: Gains
    initial: Gains
    cost: float
    initial_cost: float
    scenario_costs: list
    initial_scenario_costs: list
    after: list
    before: list
    status: str
    iterations: int
    cost_history: list = field(default_factory=list)
    wall_time: float = 0.0
    compile_time: float = 0.0
    scenarios: tuple = ()
    warning: str = ""


def _ks(values, rho=KS_RHO):
    """Kreisselmeier-Steinhauser aggregate of a row vector: a smooth upper bound of its maximum."""
    top = casadi.mmax(values)
    return top + casadi.log(casadi.sum2(casadi.exp(rho * (values - top)))) / rho


def scenario_cost(result: SimulationResult, weights: Weights) -> float:
    """``J_s`` of a simulation, computed in NumPy from its samples (a check on the NLP's cost)."""
    e, ed = result.error, result.qd_des - result.qd
    u = result.tau - result.tau_feedforward
    return float(result.dt * np.sum(e**2 * weights.Q + ed**2 * weights.R + u**2 * weights.W))


class GainProblem:
    """The NLP of the module docstring for one task, with its compiled solver.

    Build once; `solver` returns IPOPT on it (compiled, cached) for `tune_gains` to run.
    """

    def __init__(self, model, trajectory, kind="ctc", duration=3.0, control_rate=1000.0, dt=None,
                 scenarios=DEFAULT_SCENARIOS, weights=None, objective="mean", kp_bounds=(10.0, 2500.0),
                 kd_bounds=(1.0, 100.0), zeta_min=None, e_max=None, parametrization="gains", Ki=None,
                 initial=None):
        if kind not in ("ctc", "pdg", "pid"):
            raise ValueError(f"unknown controller {kind!r}: expected one of ctc, pdg, pid")
        if objective not in ("mean", "worst"):
            raise ValueError(f"objective must be 'mean' or 'worst', got {objective!r}")
        if parametrization not in ("gains", "natural"):
            raise ValueError(f"parametrization must be 'gains' or 'natural', got {parametrization!r}")
        for name, (lo, hi) in (("kp-bounds", kp_bounds), ("kd-bounds", kd_bounds)):
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
                raise ValueError(f"{name} must be 0 <= lower < upper, got [{lo}, {hi}]")
        if zeta_min is not None and zeta_min <= 0:
            raise ValueError(f"zeta-min must be positive, got {zeta_min}")
        if e_max is not None and e_max <= 0:
            raise ValueError(f"max tracking error must be positive, got {e_max}")
        if not scenarios:
            raise ValueError("at least one scenario is needed")
        self.model, self.trajectory, self.kind = model, trajectory, kind
        self.scenarios = tuple(scenarios)
        n = self.n = model.n
        self.weights = weights or Weights.for_joints(n)
        self.objective, self.parametrization = objective, parametrization
        self.kp_bounds, self.kd_bounds, self.zeta_min, self.e_max = kp_bounds, kd_bounds, zeta_min, e_max
        self.Ki = np.zeros(n) if Ki is None else np.broadcast_to(np.asarray(Ki, float), (n,)).copy()
        self.initial = initial or Gains.for_joints(n, 400.0, 40.0)
        self.loop = ClosedLoop(model, model, trajectory, kind, duration, control_rate, dt, limits=False,
                               fold="controller")
        self.check = ClosedLoop(model, model, trajectory, kind, duration, control_rate, dt, limits=True,
                                fold="controller")
        self.compile_time = 0.0
        self._build()

    # the decision vector, scaled to be of order one
    def _scale(self):
        g = self.initial
        if self.parametrization == "gains":
            return np.concatenate([g.Kp, g.Kd])
        omega = np.sqrt(g.Kp)
        return np.concatenate([omega, np.ones(self.n)])

    def gains_of(self, x) -> tuple:
        """(Kp, Kd) as expressions (or arrays) of the scaled decision vector."""
        n, s = self.n, self._scale()
        z = [s[k] * x[k] for k in range(2 * n)]
        if self.parametrization == "gains":
            return casadi.vertcat(*z[:n]), casadi.vertcat(*z[n:])
        omega, zeta = casadi.vertcat(*z[:n]), casadi.vertcat(*z[n:])
        return omega**2, 2 * zeta * omega

    def _bounds(self):
        n, s = self.n, self._scale()
        if self.parametrization == "gains":
            lo = np.r_[[self.kp_bounds[0]] * n, [self.kd_bounds[0]] * n]
            hi = np.r_[[self.kp_bounds[1]] * n, [self.kd_bounds[1]] * n]
        else:
            lo = np.r_[[np.sqrt(self.kp_bounds[0])] * n, [self.zeta_min or 0.05] * n]
            hi = np.r_[[np.sqrt(self.kp_bounds[1])] * n, [5.0] * n]
        return lo / s, hi / s

    def _build(self):
        n, loop, model = self.n, self.loop, self.model
        K1 = loop.K + 1
        t = casadi.DM(loop.t).T
        q_des, qd_des, _ = self.trajectory.evaluate(loop.t)
        ref_q, ref_qd = casadi.DM(q_des.T), casadi.DM(qd_des.T)
        S = len(self.scenarios)
        x = casadi.MX.sym("x", 2 * n + (1 if self.objective == "worst" else 0))
        Kp, Kd = self.gains_of(x)
        Q, R, W = (casadi.DM(getattr(self.weights, k)) for k in ("Q", "R", "W"))
        tau_max = casadi.DM(model.tau_max)
        costs, torque, errors = [], [[] for _ in range(n)], [[] for _ in range(n)]
        for sc in self.scenarios:
            p = sc.plant(model).params
            x0 = casadi.DM(np.concatenate([sc.q0(q_des[0]), qd_des[0], np.zeros(n)]))
            X, Y = loop.function(x0, t, casadi.DM.zeros(2 * n, K1), Kp, Kd, casadi.DM(self.Ki), casadi.DM(p))
            q = casadi.horzcat(x0[:n], X[:n, :-1])
            qd = casadi.horzcat(x0[n:2 * n], X[n:2 * n, :-1])
            e, ed = ref_q - q, ref_qd - qd
            tau, ff = Y[:n, :], Y[3 * n:4 * n, :]
            u = tau - ff
            J = loop.Ts * (casadi.sum2(casadi.sum1((e**2) * casadi.repmat(Q, 1, K1)))
                           + casadi.sum2(casadi.sum1((ed**2) * casadi.repmat(R, 1, K1)))
                           + casadi.sum2(casadi.sum1((u**2) * casadi.repmat(W, 1, K1))))
            costs.append(J)
            ratio = (tau / casadi.repmat(tau_max, 1, K1)) ** 2 - 1
            for j in range(n):
                torque[j].append(ratio[j, :])
                if self.e_max is not None:
                    errors[j].append((e[j, :] / self.e_max) ** 2 - 1)
        self.cost_function = casadi.Function("scenario_costs", [x], [casadi.vertcat(*costs)])
        g = [_ks(casadi.horzcat(*torque[j])) for j in range(n)]
        names = [f"torque limit, joint {j + 1}" for j in range(n)]
        if self.e_max is not None:
            g += [_ks(casadi.horzcat(*errors[j])) for j in range(n)]
            names += [f"max tracking error, joint {j + 1}" for j in range(n)]
        if self.parametrization == "natural":  # Kd = 2 zeta omega is bounded by constraints, not by x's bounds
            lo_kd, hi_kd = self.kd_bounds
            g += [(lo_kd - Kd[j]) / hi_kd for j in range(n)] + [(Kd[j] - hi_kd) / hi_kd for j in range(n)]
            names += [f"Kd >= {lo_kd:g}, joint {j + 1}" for j in range(n)]
            names += [f"Kd <= {hi_kd:g}, joint {j + 1}" for j in range(n)]
        if self.zeta_min is not None and self.parametrization == "gains":
            g += [2 * self.zeta_min * casadi.sqrt(Kp[j]) - Kd[j] for j in range(n)]
            names += [f"damping ratio >= {self.zeta_min:g}, joint {j + 1}" for j in range(n)]
        if self.objective == "worst":
            names += [f"epigraph, scenario {k + 1}" for k in range(S)]
        self.constraint_names = names
        self._x, self._costs, self._g_fixed = x, costs, g

    def solver(self, max_iter=100, verbose=True):
        """IPOPT on the compiled NLP; the objective is scaled by its value at the initial gains."""
        x = self._x
        f0 = aggregate(self.simulated_costs(self.initial.Kp, self.initial.Kd), self.objective)
        if not np.isfinite(f0) or f0 <= 0:
            raise OptimizationFailed("Invalid_Number_Detected", 0, self.x_initial()[: 2 * self.n],
                                     "the initial gains give a non-finite or zero cost")
        if self.objective == "worst":  # epigraph: minimise s subject to J_s / f0 <= s
            f = x[-1]
            g = self._g_fixed + [c / f0 - x[-1] for c in self._costs]
        else:
            f = sum(self._costs) / (len(self._costs) * f0)
            g = self._g_fixed
        self.scale = f0
        nlp = {"x": x, "f": f, "g": casadi.vertcat(*g)}
        opts = {"ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": int(max_iter),
                "ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": 1e-8, "ipopt.acceptable_tol": 1e-5}
        # the NLP's derivatives and C depend on its graph only: look its library up by the graph's hash
        # before building them, which is the slow part of setting up
        oracle = casadi.Function("nlp_key", [x], [nlp["f"], nlp["g"]]).serialize()
        key = hashlib.sha256((oracle + "limited-memory " + casadi.__version__).encode()).hexdigest()
        symbolic = []

        def code():
            symbolic.append(casadi.nlpsol("tune", "ipopt", nlp, opts))
            cg = casadi.CodeGenerator("tune_nlp.c", {"with_header": False})
            cg.add(symbolic[0].oracle())
            for name in symbolic[0].get_function():
                cg.add(symbolic[0].get_function(name))
            return cg.dump()

        try:
            library = _native.load_generated("tune", code, flags=(*_native.SHARED, "-O1"), extra_key=key.encode())
        except _native.CompileError as exc:
            warnings.warn(f"rrr_sym.tune: evaluating the NLP in CasADi's virtual machine (slow): {exc}",
                          RuntimeWarning, stacklevel=2)
            return (symbolic[0] if symbolic else casadi.nlpsol("tune", "ipopt", nlp, opts)), f0
        self.compile_time = library.compile_time
        return casadi.nlpsol("tune", "ipopt", casadi.Importer(str(library.path), "dll"), opts), f0

    def x_initial(self, scale=1.0):
        """The initial gains as a scaled decision vector (with the epigraph variable for ``worst``)."""
        g = self.initial
        if self.parametrization == "gains":
            z = np.concatenate([g.Kp, g.Kd])
        else:
            omega = np.sqrt(g.Kp)
            z = np.concatenate([omega, g.Kd / (2 * omega)])
        x = z / self._scale()
        if self.objective == "worst":
            x = np.append(x, self.simulated_costs(g.Kp, g.Kd).max() / scale)
        return x

    def simulated_costs(self, Kp, Kd) -> np.ndarray:
        """The scenario costs ``J_s`` by the compiled loop (no saturation, as in the NLP) and NumPy."""
        gains = Gains(np.asarray(Kp, float), np.asarray(Kd, float), self.Ki)
        q_des0, qd_des0, _ = self.trajectory.evaluate(0.0)
        return np.array([scenario_cost(self.loop.run(gains, q0=sc.q0(q_des0), qd0=qd_des0,
                                                     p_plant=sc.plant(self.model).params), self.weights)
                         for sc in self.scenarios])

    def costs_at(self, x) -> np.ndarray:
        """The scenario costs ``J_s`` at a decision vector, from the NLP's own graph."""
        return np.array(self.cost_function(x)).ravel()

    def bounds(self):
        lo, hi = self._bounds()
        if self.objective == "worst":
            lo, hi = np.append(lo, 0.0), np.append(hi, np.inf)
        return lo, hi

    def resimulate(self, Kp, Kd):
        """Every scenario re-simulated by the plain compiled simulator, saturation on."""
        gains = Gains(np.asarray(Kp, float), np.asarray(Kd, float), self.Ki)
        q_des0 = self.trajectory.evaluate(0.0)
        results, costs = [], []
        for sc in self.scenarios:
            result = self.check.run(gains, q0=sc.q0(q_des0[0]), qd0=q_des0[1], p_plant=sc.plant(self.model).params)
            results.append(result)
            costs.append(scenario_cost(result, self.weights))
        return results, costs


def aggregate(costs, objective):
    return float(np.mean(costs) if objective == "mean" else np.max(costs))


def tune_gains(model, trajectory, max_iter=100, verbose=True, **problem) -> TuneResult:
    """Optimise the gains (see the module docstring); keyword arguments as `GainProblem`.

    Raises
    ------
    OptimizationFailed
        If IPOPT does not return ``Solve_Succeeded`` (``Solved_To_Acceptable_Level``
        only warns), or the tuned gains violate a torque limit in re-simulation.
    """
    start = time.perf_counter()
    prob = GainProblem(model, trajectory, **problem)
    solver, f0 = prob.solver(max_iter=max_iter, verbose=verbose)
    lo, hi = prob.bounds()
    x0 = prob.x_initial(prob.scale)
    sol = solver(x0=x0, lbx=lo, ubx=hi, ubg=0.0)
    stats = solver.stats()
    status = stats.get("return_status", "unknown")
    iterations = int(stats.get("iter_count", 0))
    x = np.array(sol["x"]).ravel()
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        raise OptimizationFailed(status, iterations, x)
    Kp, Kd = (np.array(v).ravel() for v in prob.gains_of(x))
    after, costs = prob.resimulate(Kp, Kd)
    before, initial_costs = prob.resimulate(prob.initial.Kp, prob.initial.Kd)
    over = [(s.name, float(r.time_over_limit.max())) for s, r in zip(prob.scenarios, after)
            if (np.abs(r.tau_demand) > r.tau_max * (1 + 1e-9)).any()]
    if over:
        raise OptimizationFailed(status, iterations, x,
                                 f"the tuned gains exceed a torque limit in re-simulation ({over[0][0]})")
    warning = ""
    if status == "Solved_To_Acceptable_Level":
        warning = "IPOPT stopped at an acceptable, not an optimal, point"
        warnings.warn(f"rrr_sym.tune: {warning}", RuntimeWarning, stacklevel=2)
    history = [float(v) for v in stats.get("iterations", {}).get("obj", [])]
    return TuneResult(
        gains=Gains(Kp, Kd, prob.Ki), initial=prob.initial,
        cost=aggregate(costs, prob.objective), initial_cost=aggregate(initial_costs, prob.objective),
        scenario_costs=costs, initial_scenario_costs=initial_costs, after=after, before=before,
        status=status, iterations=iterations, cost_history=history,
        wall_time=time.perf_counter() - start, compile_time=prob.compile_time,
        scenarios=prob.scenarios, warning=warning,
    )


def main(argv=None) -> int:
    """``python -m rrr_sym.tune``: see ``--help``."""
    from ._tune_cli import main as cli

    return cli(argv)


if __name__ == "__main__":
    raise SystemExit(main())
