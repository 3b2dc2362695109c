"""Gain tuning: IPOPT with exact gradients against SciPy's Nelder-Mead on the same compiled simulation.

Run: python benchmarks/bench_tune.py

The default tuning of ``python -m rrr_sym.tune`` (the seed arm, the default
3 s quintic move, CTC, payloads 0, 0.25 and 0.5 kg, 1 kHz) is solved twice
with IPOPT, once into an empty cache (the first run compiles the NLP's C)
and once cached.  Beside it, in the same run, Nelder-Mead (derivative-free)
minimises the same objective with the torque limits as an exact penalty,
each evaluation a run of the same compiled closed loop for every scenario.
"""
from __future__ import annotations

import os
import platform
import shlex
import sys
import tempfile
import time

import numpy as np


def main() -> int:
    import casadi
    import scipy
    from scipy.optimize import minimize

    import rrr_sym
    from rrr_sym.control import Gains
    from rrr_sym.trajectory import Quintic
    from rrr_sym.tune import DEFAULT_SCENARIOS, GainProblem, Weights, scenario_cost, tune_gains

    print("command:", shlex.join([sys.executable] + sys.argv))
    print("cores:", os.cpu_count(), "| python", platform.python_version(), "| casadi", casadi.__version__,
          "| scipy", scipy.__version__)
    model = rrr_sym.load("rrr")
    deg = np.pi / 180
    traj = Quintic(np.array([0.0, 20.0, -40.0]) * deg, np.array([90.0, 60.0, -30.0]) * deg, 3.0)
    options = dict(duration=3.0, scenarios=DEFAULT_SCENARIOS, weights=Weights.for_joints(3))

    fresh = tempfile.mkdtemp(prefix="rrr_sym_bench_tune_")
    previous = os.environ.get("RRR_SYM_CACHE")
    os.environ["RRR_SYM_CACHE"] = fresh
    t0 = time.perf_counter()
    first = tune_gains(model, traj, verbose=False, **options)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    cached = tune_gains(model, traj, verbose=False, **options)
    t_cached = time.perf_counter() - t0
    if previous is None:
        del os.environ["RRR_SYM_CACHE"]
    else:
        os.environ["RRR_SYM_CACHE"] = previous

    problem = GainProblem(model, traj, **options)
    q_des0, qd_des0, _ = traj.evaluate(0.0)
    plants = [s.plant(model).params for s in problem.scenarios]
    tau_max = model.tau_max
    evaluations = [0]

    def simulate_all(Kp, Kd):
        gains = Gains(Kp, Kd)
        return [problem.loop.run(gains, q0=s.q0(q_des0), qd0=qd_des0, p_plant=p) for s, p in
                zip(problem.scenarios, plants)]

    def violation(runs):
        return max(float(np.max(np.abs(r.tau_demand) / tau_max)) - 1.0 for r in runs)

    f0 = np.mean([scenario_cost(r, problem.weights) for r in simulate_all(problem.initial.Kp, problem.initial.Kd)])

    def penalised(x):
        evaluations[0] += 1
        Kp, Kd = (np.array(v).ravel() for v in problem.gains_of(x))
        runs = simulate_all(Kp, Kd)
        cost = np.mean([scenario_cost(r, problem.weights) for r in runs]) / f0
        return cost + 10.0 * max(0.0, violation(runs))

    lo, hi = problem.bounds()
    t0 = time.perf_counter()
    nm = minimize(penalised, problem.x_initial(), method="Nelder-Mead", bounds=list(zip(lo, hi)),
                  options={"maxfev": 4000, "xatol": 1e-6, "fatol": 1e-9})
    t_nm = time.perf_counter() - t0
    Kp_nm, Kd_nm = (np.array(v).ravel() for v in problem.gains_of(nm.x))
    runs_nm = simulate_all(Kp_nm, Kd_nm)
    cost_nm = float(np.mean([scenario_cost(r, problem.weights) for r in runs_nm]))
    viol_nm = violation(runs_nm)
    viol_ip = max(float(np.max(np.abs(r.tau_demand) / r.tau_max)) - 1.0 for r in cached.after)

    print()
    print("task: rrr, 3 s quintic move, CTC, scenarios payload 0 / 0.25 / 0.5 kg, 3 s at 1 kHz each, mean objective")
    print(f"initial gains Kp = 400, Kd = 40: objective {cached.initial_cost:.6g}")
    print(f"{'method':34s} {'wall s':>8s} {'objective':>12s} {'worst |tau|/tau_max - 1':>24s} {'evaluations':>12s}")
    print(f"{'IPOPT, first run (compiles)':34s} {t_first:8.2f} {first.cost:12.6g} {'':>24s} "
          f"{first.iterations:>8d} it.   (of which compiling the NLP: {first.compile_time:.1f} s)")
    print(f"{'IPOPT, cached':34s} {t_cached:8.2f} {cached.cost:12.6g} {viol_ip:24.3e} {cached.iterations:>8d} it.   "
          f"{'PASS' if t_cached <= 30 else 'FAIL'} (<= 30 s; goal 10 s: {'met' if t_cached <= 10 else 'not met'})")
    print(f"{'Nelder-Mead, exact penalty':34s} {t_nm:8.2f} {cost_nm:12.6g} {viol_nm:24.3e} {evaluations[0]:>8d} f    "
          f"({nm.message})")
    ratio = t_nm / t_cached
    no_worse = cached.cost <= cost_nm * (1 + 1e-6)
    print(f"IPOPT is {ratio:.1f}x faster than Nelder-Mead, at a cost {'no worse' if no_worse else 'WORSE'} "
          f"({cached.cost:.6g} vs {cost_nm:.6g}); goal >= 5x at a cost no worse: "
          f"{'met' if ratio >= 5 and no_worse else 'not met'}")
    print(f"tuned gains (IPOPT): Kp = {np.round(cached.gains.Kp, 2).tolist()}, Kd = {np.round(cached.gains.Kd, 2).tolist()}")
    print(f"tuned gains (Nelder-Mead): Kp = {np.round(Kp_nm, 2).tolist()}, Kd = {np.round(Kd_nm, 2).tolist()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
