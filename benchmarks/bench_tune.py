"""Gain tuning: IPOPT with exact gradients against SciPy's Nelder-Mead on the same compiled simulation.

Run: python benchmarks/bench_tune.py

The default tuning of ``python -m rrr_sym.tune`` (the seed arm, the default
3 s quintic move, CTC, payloads 0, 0.25 and 0.5 kg, 1 kHz, mean objective):

* the first run, in a subprocess with an empty cache (it compiles the
  tuning problem's loop and the re-simulations' loop);
* cached, best of 3, in this process;
* three other sets of weights, best of 3 each (each must reuse the compiled loop: no compile);
* the two ways the compiled loop computes its derivatives (sensitivities
  carried with the RK4 step, and CasADi's forward mode of the whole loop),
  one evaluation and a whole tuning each, and the scenarios on 1 and 2 threads;
* Nelder-Mead (derivative-free) on the same NLP: the same compiled loop of
  each scenario without its derivatives (`GainProblem.derivative_free`: the
  cheapest call of that simulation), the constraints as an exact penalty,
  its result re-simulated as IPOPT's is.

Every figure is measured in this run; the targets are printed with met / not met.
"""
from __future__ import annotations

import json
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

FIRST_RUN = textwrap.dedent("""
    import json, time
    t0 = time.perf_counter()
    import numpy as np
    import rrr_sym
    from rrr_sym.trajectory import Quintic
    from rrr_sym.tune import tune_gains
    model = rrr_sym.load("rrr")
    deg = np.pi / 180
    traj = Quintic(np.array([0.0, 20.0, -40.0]) * deg, np.array([90.0, 60.0, -30.0]) * deg, 3.0)
    t1 = time.perf_counter()
    result = tune_gains(model, traj, duration=3.0, verbose=False)
    t2 = time.perf_counter()
    print(json.dumps({"tune": t2 - t1, "process": t2 - t0, "load": t1 - t0, "compile": result.compile_time,
                      "cost": result.cost, "note": result.compile_note}))
""")


def default_task(argv):
    """Print the command and the machine; returns the seed arm, the default move and the tuner's options
    of the default tuning (3 s, payloads 0 / 0.25 / 0.5 kg, the default weights)."""
    import casadi
    import scipy

    import rrr_sym
    from rrr_sym.trajectory import Quintic
    from rrr_sym.tune import DEFAULT_SCENARIOS, Weights

    print("command:", shlex.join([sys.executable, *argv]))
    print("cores:", os.cpu_count(), "| python", platform.python_version(), "| casadi", casadi.__version__,
          "| scipy", scipy.__version__)
    deg = np.pi / 180
    traj = Quintic(np.array([0.0, 20.0, -40.0]) * deg, np.array([90.0, 60.0, -30.0]) * deg, 3.0)
    return rrr_sym.load("rrr"), traj, dict(duration=3.0, scenarios=DEFAULT_SCENARIOS, weights=Weights.for_joints(3))


def nelder_mead(problem, max_evaluations):
    """SciPy's Nelder-Mead on ``problem``'s NLP through its compiled loops without derivatives
    (`GainProblem.derivative_free`), the constraints as an exact penalty, from the same start as IPOPT.

    Returns ``(Kp, Kd, seconds, evaluations, message)``.
    """
    from scipy.optimize import minimize

    from rrr_sym.tune import aggregate

    nlp = problem.derivative_free()
    f0 = aggregate(problem.costs_at(problem.x_initial()), problem.objective)
    evaluations = [0]

    def penalised(x):
        evaluations[0] += 1
        f, g = nlp(x, f0)
        return float(f) / f0 + 10.0 * max(0.0, float(np.max(np.array(g))))

    lo, hi = problem.bounds()
    t0 = time.perf_counter()
    nm = minimize(penalised, problem.x_initial(), method="Nelder-Mead", bounds=list(zip(lo, hi)),
                  options={"maxfev": max_evaluations, "xatol": 1e-6, "fatol": 1e-9})
    seconds = time.perf_counter() - t0
    Kp, Kd = (np.array(v).ravel() for v in problem.gains_of(nm.x))
    return Kp, Kd, seconds, evaluations[0], nm.message


def best_of(count, run):
    times, result = [], None
    for _ in range(count):
        t0 = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - t0)
    return min(times), times, result


def main() -> int:
    from rrr_sym.tune import GainProblem, Weights, tune_gains

    model, traj, options = default_task(sys.argv)

    # the first run: a fresh process and an empty cache
    with tempfile.TemporaryDirectory(prefix="rrr_sym_bench_tune_") as fresh:
        env = dict(os.environ, RRR_SYM_CACHE=fresh)
        out = subprocess.run([sys.executable, "-c", FIRST_RUN], env=env, capture_output=True, text=True, check=True)
        first = json.loads(out.stdout.strip().splitlines()[-1])

    tune_gains(model, traj, verbose=False, **options)   # into this process's cache, if not there yet
    t_cached, cached_times, cached = best_of(3, lambda: tune_gains(model, traj, verbose=False, **options))
    other = []   # other weights than those compiled first: each best of 3
    for Q, R, W in ((1.0, 0.0, 2e-2), (2.0, 0.1, 1e-2), (1.0, 0.0, 5e-3)):
        weights = options | {"weights": Weights.for_joints(3, Q, R, W)}
        seconds, _, r = best_of(3, lambda: tune_gains(model, traj, verbose=False, **weights))
        other.append(((Q, R, W), seconds, r))

    # the derivative forms: one evaluation of one scenario's compiled loop, and a whole tuning
    forms = {}
    for form in ("sensitivity", "forward"):
        problem = GainProblem(model, traj, derivatives=form, **options)
        t0 = time.perf_counter()
        compiled = problem.scenario_loop.compiled()
        compile_s = time.perf_counter() - t0
        inputs = problem._runtime_inputs()[2]
        q0, qd0, p, common = inputs
        values = [q0, qd0, problem.initial.Kp, problem.initial.Kd, problem.Ki, p, *common]
        t_eval, _, _ = best_of(5, lambda: problem.scenario_loop.evaluate(values, compiled))
        tune_gains(model, traj, verbose=False, derivatives=form, **options)   # compiled now
        t_tune, _, r = best_of(2, lambda: tune_gains(model, traj, verbose=False, derivatives=form, **options))
        forms[form] = (t_eval, t_tune, r, compile_s)
    t_one_thread, _, one_thread = best_of(2, lambda: tune_gains(model, traj, verbose=False, threads=1, **options))

    # Nelder-Mead on the same NLP and compiled loops (without their derivatives)
    problem = GainProblem(model, traj, **options)
    Kp_nm, Kd_nm, t_nm, evaluations, message = nelder_mead(problem, 20000)
    runs_nm, costs_nm = problem.resimulate(Kp_nm, Kd_nm)
    cost_nm = float(np.mean(costs_nm))
    viol_nm = max(float(np.max(np.abs(r.tau_demand) / r.tau_max)) - 1.0 for r in runs_nm)
    viol_ip = max(float(np.max(np.abs(r.tau_demand) / r.tau_max)) - 1.0 for r in cached.after)

    def verdict(ok):
        return "met" if ok else "NOT MET"

    print()
    print("task: rrr, 3 s quintic move, CTC, scenarios payload 0 / 0.25 / 0.5 kg, 3 s at 1 kHz each, mean objective")
    print(f"initial gains Kp = 400, Kd = 40: objective {cached.initial_cost:.6g}")
    print(f"{'method':44s} {'wall s':>8s} {'objective':>12s} {'worst |tau|/tau_max - 1':>24s} {'evaluations':>12s}")
    print(f"{'IPOPT, first run (fresh process, empty cache)':44s} {first['tune']:8.2f} {first['cost']:12.6g} "
          f"{'':>24s}   compiling {first['compile']:.2f} s; {verdict(first['tune'] <= 8)} (<= 8 s)")
    print(f"{'':44s} the process with imports and model load: {first['process']:.2f} s ({first['load']:.2f} s "
          f"before tune_gains)")
    print(f"{'':44s} it said: {first['note']}")
    print(f"{'IPOPT, cached (best of 3)':44s} {t_cached:8.2f} {cached.cost:12.6g} {viol_ip:24.3e} "
          f"{cached.iterations:>6d} it. / {cached.evaluations} runs; {verdict(t_cached <= 2)} (<= 2 s); "
          f"all: {', '.join(f'{v:.2f}' for v in cached_times)}")
    for (Q, R, W), seconds, r in other:
        print(f"{f'IPOPT, weights Q={Q:g} R={R:g} W={W:g} (best of 3)':44s} {seconds:8.2f} {r.cost:12.6g} {'':>24s} "
              f"{r.iterations:>6d} it.; compile {r.compile_time:.2f} s; "
              f"{verdict(seconds <= 2 and r.compile_time == 0 and not r.compile_note)} (<= 2 s, no compile)")
    print(f"{'Nelder-Mead, exact penalty, same loops':44s} {t_nm:8.2f} {cost_nm:12.6g} {viol_nm:24.3e} "
          f"{evaluations:>6d} f ({message})")
    ratio = t_nm / t_cached
    no_worse = cached.cost <= cost_nm * (1 + 1e-6)
    print(f"IPOPT cached is {ratio:.1f}x faster than Nelder-Mead, at a cost {'no worse' if no_worse else 'WORSE'} "
          f"({cached.cost:.6g} vs {cost_nm:.6g}); target >= 10x at a cost no worse: "
          f"{verdict(ratio >= 10 and no_worse)}")
    print()
    print("derivatives of the compiled loop (one scenario, 6 gains; a whole cached tuning):")
    for form, (t_eval, t_tune, r, compile_s) in forms.items():
        print(f"  {form:12s} one run with derivatives {1e3 * t_eval:7.1f} ms (best of 5); tuning {t_tune:6.2f} s "
              f"(best of 2), objective {r.cost:.6g}; compile or load {compile_s:.2f} s")
    print(f"  scenarios on 1 thread: tuning {t_one_thread:.2f} s (best of 2), objective {one_thread.cost:.6g}; "
          f"on 2 threads {t_cached:.2f} s")
    print(f"tuned gains (IPOPT): Kp = {np.round(cached.gains.Kp, 2).tolist()}, Kd = {np.round(cached.gains.Kd, 2).tolist()}")
    print(f"tuned gains (Nelder-Mead): Kp = {np.round(Kp_nm, 2).tolist()}, Kd = {np.round(Kd_nm, 2).tolist()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
