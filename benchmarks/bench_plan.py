"""Trajectory optimisation: the seed arm's default move planned for minimum time and minimum effort.

Run: python benchmarks/bench_plan.py

The move of ``python -m rrr_sym.plan`` with no arguments (the seed arm,
(0, 20, -40) -> (90, 60, -30) deg, at rest at both ends) is planned for
minimum time under the arm's tau_max and qd_max with 100 intervals: first
in a fresh process with an empty compile cache (the model's C and the
NLP's are compiled: the time a user waits the first time), then cached,
best of 3, in this process.  The minimum time is set against the quintic's
3 s, and the plan's limits are checked at 1 kHz with the model's inverse
dynamics and in a re-simulation under CTC (Kp 400, Kd 40, the demanded
torque).  The same problem with IPOPT's limited-memory Hessian is run
beside the exact one.  Then the minimum-effort plan over the quintic's 3 s
(W = 1 / tau_max^2), its effort against the quintic's, both integrated the
same way at 1 kHz.
"""
from __future__ import annotations

import json
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time

import numpy as np

FIRST_RUN = """
import json, time
t0 = time.perf_counter()
import numpy as np, rrr_sym
from rrr_sym.plan import plan_motion
model = rrr_sym.load("rrr")
plan = plan_motion(model, np.radians([0, 20, -40]), np.radians([90, 60, -30]), intervals=100)
print(json.dumps({"process": time.perf_counter() - t0, "wall_time": plan.wall_time,
                  "compile_time": plan.compile_time, "duration": plan.duration}))
"""


def effort(model, trajectory, W, rate=1000.0):
    """integral tau^T W tau dt at ``rate`` (trapezoidal), torques by the model's inverse dynamics."""
    t = trajectory.t0 + np.linspace(0.0, trajectory.duration, int(round(trajectory.duration * rate)) + 1)
    tau = model.inverse_dynamics(*trajectory.evaluate(t))
    return float(np.trapezoid((tau**2 * W).sum(axis=1), t))


def main() -> int:
    import casadi

    print("command:", shlex.join([sys.executable] + sys.argv))
    print("cores:", os.cpu_count(), "| python", platform.python_version(), "| casadi", casadi.__version__)
    fresh = tempfile.mkdtemp(prefix="rrr_sym_bench_plan_")
    env = dict(os.environ, RRR_SYM_CACHE=fresh)
    out = subprocess.run([sys.executable, "-c", FIRST_RUN], env=env, capture_output=True, text=True, check=True)
    first = json.loads(out.stdout.strip().splitlines()[-1])
    os.environ["RRR_SYM_CACHE"] = fresh  # the cached runs use what the first one compiled

    import rrr_sym
    from rrr_sym.plan import PlanningFailed, plan_motion
    from rrr_sym.simulate import simulate
    from rrr_sym.trajectory import Quintic

    model = rrr_sym.load("rrr")
    q0, qf = np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0])
    times, plan = [], None
    for _ in range(3):
        t0 = time.perf_counter()
        plan = plan_motion(model, q0, qf, intervals=100)
        times.append(time.perf_counter() - t0)
    assert plan.compile_time == 0.0, "the cached runs compiled"
    print("\nminimum time, seed arm, default move, 100 intervals (exact Hessian):")
    print(f"  first run, empty cache: {first['process']:.2f} s for the whole process (import, model C, NLP), "
          f"of it {first['compile_time']:.2f} s compiling the NLP; plan_motion {first['wall_time']:.2f} s")
    print(f"  cached: best of 3 {min(times):.3f} s (runs {', '.join(f'{t:.3f}' for t in times)}), "
          f"{plan.iterations} IPOPT iterations, {plan.status}")
    print(f"  minimum time {plan.duration:.4f} s against the quintic's 3 s: {3.0 / plan.duration:.2f}x faster "
          f"(torque margin {plan.torque_margin:g}, velocity margin 0.05 of the limits)")
    r = plan.ratios
    print(f"  limit ratios at {r.rate:g} Hz (model inverse dynamics): tau {np.round(r.tau, 4).tolist()}, "
          f"qd {np.round(r.qd, 4).tolist()}, q {np.round(r.q, 4).tolist()}")
    sim = simulate(model, plan.trajectory, "ctc", 400.0, 40.0, duration=plan.duration + 0.2, limits=True,
                   backend="casadi")
    print(f"  re-simulated under CTC (Kp 400, Kd 40, 1 kHz): demanded |tau| / tau_max "
          f"{np.round(np.abs(sim.tau_demand).max(axis=0) / model.tau_max, 4).tolist()}, |qd| / qd_max "
          f"{np.round(np.abs(sim.qd).max(axis=0) / model.qd_max, 4).tolist()}, max |e| "
          f"{np.abs(sim.q - sim.q_des).max():.2e} rad")

    t0 = time.perf_counter()
    try:
        lbfgs = plan_motion(model, q0, qf, intervals=100, hessian="limited-memory", max_iter=1000)
        line = (f"{lbfgs.duration:.4f} s in {lbfgs.iterations} iterations, {lbfgs.status}, "
                f"{lbfgs.wall_time - lbfgs.compile_time:.2f} s solving")
    except PlanningFailed as exc:
        line = f"failed: {exc}"
    print(f"  limited-memory Hessian instead (its own compile included, {time.perf_counter() - t0:.2f} s): {line}")

    W = 1.0 / model.tau_max**2
    t0 = time.perf_counter()
    least = plan_motion(model, q0, qf, objective="effort", duration=3.0, intervals=100)
    t_effort = time.perf_counter() - t0
    quintic = Quintic(q0, qf, 3.0)
    e_quintic, e_plan = effort(model, quintic, W), effort(model, least.trajectory, W)
    print("\nminimum effort over 3 s, W = 1 / tau_max^2, 100 intervals:")
    print(f"  {t_effort:.3f} s ({least.iterations} iterations, {least.status}); effort at 1 kHz: plan "
          f"{e_plan:.5f} s, quintic {e_quintic:.5f} s: {100 * (1 - e_plan / e_quintic):.1f} % less "
          f"(the NLP's own value {least.value:.5f})")
    print(f"  limit ratios at 1 kHz: tau {np.round(least.ratios.tau, 4).tolist()}, qd "
          f"{np.round(least.ratios.qd, 4).tolist()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
