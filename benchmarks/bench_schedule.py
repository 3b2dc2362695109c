"""Gain schedules: what K segments of piecewise-constant gains buy over constant gains, IPOPT against Nelder-Mead.

Run: python benchmarks/bench_schedule.py [K ...]   (default K = 1 4 16)

The default tuning of ``python -m rrr_sym.tune`` (the seed arm, the default
3 s quintic move, CTC, payloads 0, 0.25 and 0.5 kg, 1 kHz, mean objective),
with ``schedule=K`` and the default smoothness weight.  For each K, in this
run: IPOPT (exact derivatives of the compiled loop; for K > 1 started from
the constant optimum, itself tuned first and counted in its time and
iterations; at most `IPOPT_CAP` iterations per solve) and SciPy's Nelder-Mead on the same NLP and the same compiled
loops without their derivatives (`GainProblem.derivative_free`, the
constraints as an exact penalty; at most `NM_CAP` evaluations).  Both
results are re-simulated with saturation on; J is the mean cost of the
re-simulations, the objective IPOPT's (J plus the smoothness penalty).
Compiling happens before the clocks start.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from bench_tune import default_task, nelder_mead   # the same task and Nelder-Mead as the constant-gain benchmark

IPOPT_CAP = 100   # the command's default max_iter
NM_CAP = 20000


def main(argv=None) -> int:
    from rrr_sym.tune import SMOOTHNESS, GainProblem, OptimizationFailed, aggregate, tune_gains

    argv = sys.argv[1:] if argv is None else argv
    segments = [int(k) for k in argv] or [1, 4, 16]
    model, traj, options = default_task([sys.argv[0], *argv])
    GainProblem(model, traj, schedule=1, **options)._compile(False)   # the constant start of every K > 1
    rows = []
    for K in segments:
        problem = GainProblem(model, traj, schedule=K, **options)
        problem._compile(False)                       # the loops of this K, before any clock
        nlp = problem.derivative_free()
        f0 = aggregate(problem.costs_at(problem.x_initial()), "mean")

        def objective(Kp, Kd):
            x = np.concatenate([Kp, Kd]) / problem._scale()
            return float(nlp(x, f0)[0])

        t0 = time.perf_counter()
        try:
            r = tune_gains(model, traj, verbose=False, schedule=K, max_iter=IPOPT_CAP, **options)
            t_ip, status, iterations, Kp, Kd = time.perf_counter() - t0, r.status, r.iterations, \
                r.gains.Kp.ravel(), r.gains.Kd.ravel()
        except OptimizationFailed as exc:   # the iteration cap: the last iterate stands
            t_ip, status, iterations = time.perf_counter() - t0, exc.status, exc.iterations
            Kp, Kd = exc.gains
        J_ip = float(np.mean(problem.resimulate(Kp, Kd)[1]))
        f_ip = objective(Kp, Kd)

        Kp_nm, Kd_nm, t_nm, evaluations, _ = nelder_mead(problem, NM_CAP)
        J_nm = float(np.mean(problem.resimulate(Kp_nm, Kd_nm)[1]))
        rows.append((K, problem.scenario_loop.method, t_ip, iterations, status, J_ip, f_ip, t_nm, evaluations,
                     evaluations >= NM_CAP, J_nm, objective(Kp_nm, Kd_nm)))
        print(f"K = {K}: done (IPOPT {t_ip:.1f} s, Nelder-Mead {t_nm:.1f} s)", flush=True)

    print()
    print(f"task: rrr, 3 s quintic move, CTC, payloads 0 / 0.25 / 0.5 kg, 1 kHz, mean objective; smoothness weight "
          f"{SMOOTHNESS:g}; IPOPT at most {IPOPT_CAP} iterations, Nelder-Mead at most {NM_CAP} evaluations")
    head = (f"{'K':>3s} {'gains':>6s} {'derivs':>12s} | {'IPOPT s':>8s} {'it.':>5s} {'status':>28s} {'J':>11s} "
            f"{'objective':>11s} | {'N-M s':>8s} {'evals':>6s} {'J':>11s} {'objective':>11s} | {'J vs K=1':>9s}")
    print(head)
    J1 = next((row[5] for row in rows if row[0] == 1), None)
    for K, method, t_ip, it, status, J_ip, f_ip, t_nm, ev, capped, J_nm, f_nm in rows:
        gain = "" if J1 is None else f"{100 * (J_ip / J1 - 1):+.3f} %"
        print(f"{K:3d} {6 * K:6d} {method:>12s} | {t_ip:8.2f} {it:5d} {status:>28s} {J_ip:11.7g} {f_ip:11.7g} | "
              f"{t_nm:8.2f} {ev:6d}{'*' if capped else ' '}{J_nm:11.7g} {f_nm:11.7g} | {gain:>9s}")
    print("* Nelder-Mead hit its evaluation cap; J vs K=1: IPOPT's re-simulated J against constant gains'")
    for K, *_rest, J_nm, f_nm in rows:
        t_ip, t_nm, f_ip = _rest[1], _rest[6], _rest[5]
        print(f"K = {K}: IPOPT {t_nm / t_ip:.1f}x faster than Nelder-Mead, objective "
              f"{'no worse' if f_ip <= f_nm * (1 + 1e-6) else 'WORSE'} ({f_ip:.7g} vs {f_nm:.7g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
