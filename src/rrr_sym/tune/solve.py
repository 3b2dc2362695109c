"""`tune_gains`: the gains of a task tuned by IPOPT, re-simulated and checked (see `rrr_sym.tune`)."""
from __future__ import annotations

import time
import warnings

import numpy as np

from .._core import validate
from .._core import ipopt
from ..errors import InputError
from ..model.units import JointUnits
from ..simulate import gain_segments
from .bounds import damping_ratios, unstable_initial_gains
from .cost import aggregate, aggregate_terms, cost_terms
from .problem import GainProblem
from .result import OptimizationFailed, TuneResult, error_growth, growth_message

__all__ = ["tune_gains"]


def _clip(values, bounds):
    """Gains into their bounds: IPOPT's interior point may end a rounding error outside them."""
    return np.clip(np.asarray(values, float).ravel(), bounds[0], bounds[1])


def tune_gains(model, trajectory, max_iter=100, verbose=True, **problem) -> TuneResult:
    """Optimise the gains (see `rrr_sym.tune`); keyword arguments as `GainProblem`.

    The solution is clipped into ``kp_bounds``/``kd_bounds`` (IPOPT may end
    a rounding error outside them) and re-simulated with the clipped gains.

    A schedule (``schedule`` K > 1) is a continuation: the constant gains are
    tuned first, and the K-segment problem starts from their optimum in every
    segment (a feasible schedule), IPOPT stopping once its objective stalls
    (`SCHEDULE_OBJ_CHANGE`, `SCHEDULE_ACCEPTABLE_TOL`); ``max_iter`` holds for
    each of the two solves, and ``iterations``, ``cost_history``,
    ``compile_time`` and ``evaluations`` of the result count both.  The
    schedule is never worse than the constant optimum: if its re-simulated
    cost is higher, or it exceeds a torque limit, the constant optimum is
    returned in every segment, with a warning; the schedule's iteration
    limit only warns.

    Raises
    ------
    ValueError
        Bad arguments (before anything is built): ``max_iter`` not an integer >= 1, or see `GainProblem`.
    OptimizationFailed
        If IPOPT does not return ``Solve_Succeeded`` (``Solved_To_Acceptable_Level``
        only warns), or the tuned gains violate a torque limit in re-simulation.
    KeyboardInterrupt
        Ctrl-C (SIGINT) or SIGTERM: during IPOPT it stops the optimisation at the end of the current iteration
        (`rrr_sym._core.ipopt`).
    rrr_sym.simulate.SimulationDiverged
        A scenario diverges at the initial gains.
    """
    max_iter = validate.integer(max_iter, "max_iter", lo=1, hi=2**31 - 1)
    if not isinstance(verbose, (bool, np.bool_)):
        raise InputError(f"verbose: expected True or False, got {validate.describe(verbose)}")
    start = time.perf_counter()
    prob = GainProblem(model, trajectory, **problem)
    constant = None
    if prob.segments > 1:
        # a continuation: the constant-gain problem (fast) first, the schedule started from its optimum in
        # every segment, which is a feasible schedule; the schedule is never worse than it
        constant = tune_gains(model, trajectory, max_iter=max_iter, verbose=verbose,
                              **dict(problem, schedule=1))
    solver, f0 = prob.solver(max_iter=max_iter, verbose=verbose)
    lo, hi = prob.bounds()
    x0 = prob.x_initial(prob.scale, None if constant is None else (constant.gains.Kp, constant.gains.Kd))
    earlier = constant.iterations if constant is not None else 0
    sol, stats = ipopt.solve(solver, prob.interrupt, "gain optimisation", earlier, x0=x0, p=f0, lbx=lo, ubx=hi,
                             ubg=0.0)
    status = stats.get("return_status", "unknown")
    iterations = int(stats.get("iter_count", 0)) + earlier
    x = np.array(sol["x"]).ravel()
    Kp, Kd = (np.array(v, dtype=float).ravel() for v in prob.gains_of(x))
    notes = []
    stalled = constant is not None and status == "Maximum_Iterations_Exceeded"
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and not stalled:
        raise OptimizationFailed(status, iterations, x, gains=(Kp, Kd), segments=prob.segments)
    Kp, Kd = _clip(Kp, prob.kp_bounds), _clip(Kd, (prob.kd_bounds[0], np.tile(prob.kd_caps, prob.segments)))
    after, costs = prob.resimulate(Kp, Kd)
    over = [(s.name, float(r.time_over_limit.max())) for s, r in zip(prob.scenarios, after)
            if (np.abs(r.tau_demand) > r.tau_max * (1 + 1e-9)).any()]
    if constant is not None and (over or aggregate(costs, prob.objective) > constant.cost):
        why = (f"exceeds a torque limit ({over[0][0]})" if over else
               f"costs {aggregate(costs, prob.objective):.6g}, more than the constant gains' {constant.cost:.6g}")
        notes.append(f"the schedule IPOPT ended at ({status}) {why} in re-simulation: the constant optimum is "
                     f"kept in every segment")
        Kp, Kd = np.tile(constant.gains.Kp, prob.segments), np.tile(constant.gains.Kd, prob.segments)
        (after, costs), over = prob.resimulate(Kp, Kd), []   # as a schedule: the constant loop's runs, bit for bit
    elif stalled:
        notes.append(f"IPOPT stopped at its iteration limit ({max_iter}) on the schedule, at a point better "
                     f"than the constant gains")
    tuned = prob.gains(Kp, Kd)
    before, initial_costs = prob.resimulate(prob.initial.Kp, prob.initial.Kd)
    if over:
        raise OptimizationFailed(status, iterations, x,
                                 f"the tuned gains exceed a torque limit in re-simulation ({over[0][0]})",
                                 gains=(Kp, Kd), segments=prob.segments)
    if status == "Solved_To_Acceptable_Level":
        notes.append("IPOPT stopped at an acceptable, not an optimal, point")
    # the caps hold each joint alone inside its stable region; the coupled loop is checked as well
    for j, segment in enumerate(gain_segments(tuned)):
        unstable = unstable_initial_gains(prob.controller_model, prob.trajectory, prob.controller, segment,
                                          1.0 / prob.Ts, prob.duration, [sc.plant(prob.model) for sc in prob.scenarios])
        if unstable:
            where = f" (segment {j + 1})" if prob.segments > 1 else ""
            notes.append(f"the tuned gains{where} make the coupled sampled loop unstable: {unstable[0].message}")
            break
    history = (constant.cost_history if constant is not None else []) + \
        [float(v) for v in stats.get("iterations", {}).get("obj", [])]
    terms = [cost_terms(r, prob.weights) for r in after]
    initial_terms = [cost_terms(r, prob.weights) for r in before]
    growth = error_growth(prob.scenarios, before, after)
    if growth:   # in the units the command lines show by default: degrees on revolute joints, m on prismatic
        notes.append(growth_message(growth, JointUnits(after[0], "deg"), prob.weights,
                                    aggregate_terms(terms, prob.objective),
                                    aggregate_terms(initial_terms, prob.objective)))
    warning = "; ".join(notes)
    if warning:
        warnings.warn(f"rrr_sym.tune: {warning}", RuntimeWarning, stacklevel=2)

    def least_damping(Kp, Kd):   # a schedule's least damped segment, per joint
        return np.min([damping_ratios(prob.controller, seg.Kp, seg.Kd, prob.loop_diagonal)
                       for seg in gain_segments(prob.gains(Kp, Kd))], axis=0)

    floors = prob.torque_at_perfect_tracking()
    worst = int(np.argmax(costs))
    return TuneResult(
        gains=tuned, initial=prob.initial,
        cost=aggregate(costs, prob.objective), initial_cost=aggregate(initial_costs, prob.objective),
        scenario_costs=costs, initial_scenario_costs=initial_costs, after=after, before=before,
        status=status, iterations=iterations, cost_history=history,
        wall_time=time.perf_counter() - start,
        compile_time=prob.compile_time + (constant.compile_time if constant is not None else 0.0),
        scenarios=prob.scenarios, warning=warning,
        terms=aggregate_terms(terms, prob.objective), initial_terms=aggregate_terms(initial_terms, prob.objective),
        scenario_terms=terms, initial_scenario_terms=initial_terms, scenario_torque_at_perfect_tracking=floors,
        torque_at_perfect_tracking=float(np.mean(floors)) if prob.objective == "mean" else floors[worst],
        on_bounds=prob.on_bounds(Kp, Kd), clipped=prob.clipped, kd_caps=prob.kd_caps.copy(),
        control_rate=1.0 / prob.Ts,
        compile_note="; ".join(n for n in (constant.compile_note if constant is not None else "", prob.compile_note)
                               if n),
        evaluations=prob.evaluations + (constant.evaluations if constant is not None else 0),
        smoothness=prob.smoothness if prob.segments > 1 else 0.0,
        error_growth=growth, zeta_min=prob.zeta_min, damping=least_damping(Kp, Kd),
        initial_damping=least_damping(prob.initial.Kp, prob.initial.Kd),
    )
