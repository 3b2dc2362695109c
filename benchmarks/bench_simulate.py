"""Closed-loop simulation speed: the compiled CTC loop against a Python loop on Pinocchio.

Run: python benchmarks/bench_simulate.py [--quick]

The task is the simulate command's default (the seed arm, a 3 s quintic
move, CTC with Kp = 400, Kd = 40, RK4 at 1 kHz), simulated for 10 s.  The
reference is what a Python roboticist would write: a plain loop with
Pinocchio, ``pin.rnea`` for the computed torque and ``pin.aba`` for the plant,
the same RK4 and the same zero-order hold.  Both runs are checked to agree
before their times are compared, in the same process.

Then the edges of issue 8: a fine integration step (``dt = 1e-5`` s for
50 ms, 100 RK4 sub-steps per period: the first build wrote each sub-step
into the graph and took 14 s before it ran), and the memory a long run
needs, by `rrr_sym.simulate.estimate_memory`, with and without
``record_every``.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import platform
import shlex
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def pinocchio_loop(pmodel, pdata, traj_t, ref, Kp, Kd, tau_max, Ts, q0, qd0):
    import pinocchio as pin

    q_des, qd_des, qdd_des = ref
    q, qd = q0.copy(), qd0.copy()
    h = Ts
    out = np.empty((len(traj_t), len(q0)))
    for k in range(len(traj_t)):
        out[k] = q
        v = qdd_des[k] + Kd * (qd_des[k] - qd) + Kp * (q_des[k] - q)
        tau = np.clip(pin.rnea(pmodel, pdata, q, qd, v), -tau_max, tau_max)
        a1 = pin.aba(pmodel, pdata, q, qd, tau).copy()
        v2 = qd + 0.5 * h * a1
        a2 = pin.aba(pmodel, pdata, q + 0.5 * h * qd, v2, tau).copy()
        v3 = qd + 0.5 * h * a2
        a3 = pin.aba(pmodel, pdata, q + 0.5 * h * v2, v3, tau).copy()
        v4 = qd + h * a3
        a4 = pin.aba(pmodel, pdata, q + h * v3, v4, tau).copy()
        q, qd = q + h / 6 * (qd + 2 * v2 + 2 * v3 + v4), qd + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and scenarios")
    args = ap.parse_args(argv)

    import casadi
    import pinocchio as pin

    import rrr_sym
    from rrr_sym.control import Gains
    from rrr_sym.simulate import ClosedLoop, estimate_memory
    from rrr_sym.trajectory import Quintic
    from references import pinocchio_model, read_robot

    print("command:", shlex.join([sys.executable] + sys.argv))
    print("cores:", os.cpu_count(), "|", platform.processor() or platform.machine(),
          "| python", platform.python_version(), "| casadi", casadi.__version__, "| pinocchio", pin.__version__)

    model = rrr_sym.load("rrr")
    deg = np.pi / 180
    traj = Quintic(np.array([0.0, 20.0, -40.0]) * deg, np.array([90.0, 60.0, -30.0]) * deg, 3.0)
    gains = Gains.for_joints(3, 400.0, 40.0)
    duration, rate = 10.0, 1000.0

    t0 = time.perf_counter()
    loop = ClosedLoop(model, model, traj, controller="ctc", duration=duration, control_rate=rate)
    t_graph = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = loop.run(gains)
    t_first = time.perf_counter() - t0
    runs = []
    for _ in range(5 if args.quick else 30):
        t0 = time.perf_counter()
        result = loop.run(gains)
        runs.append(time.perf_counter() - t0)
    t_ours = min(runs)

    pmodel, _ = pinocchio_model(read_robot("rrr"))
    pdata = pmodel.createData()
    ref = traj.evaluate(loop.t)
    t0 = time.perf_counter()
    q_pin = pinocchio_loop(pmodel, pdata, loop.t, ref, gains.Kp, gains.Kd, model.tau_max, loop.Ts,
                           ref[0][0], ref[1][0])
    t_pin = time.perf_counter() - t0
    agreement = np.abs(q_pin - result.q).max()
    if agreement > 1e-9:
        print(f"FAIL: the Pinocchio loop and ours disagree by {agreement:.3g} rad")
        return 1

    print()
    print(f"task: rrr, quintic 3 s move, CTC Kp=400 Kd=40, RK4, {duration:g} s at {rate:g} Hz "
          f"({loop.K + 1} controller steps, 4 plant evaluations each)")
    print(f"both loops agree: max |q_ours - q_pinocchio| = {agreement:.2e} rad")
    print(f"{'contender':44s} {'wall time':>12s}")
    print(f"{'ours: building the CasADi graph':44s} {t_graph * 1e3:10.1f} ms")
    print(f"{'ours: first run (codegen + compile, or cache)':44s} {t_first * 1e3:10.1f} ms")
    print(f"{'ours: compiled loop, min of repeats':44s} {t_ours * 1e3:10.2f} ms   "
          f"{'PASS' if t_ours <= 0.010 else 'FAIL'} (<= 10 ms; goal 5 ms: {'met' if t_ours <= 0.005 else 'not met'})")
    print(f"{'Python loop, pin.rnea + pin.aba':44s} {t_pin * 1e3:10.1f} ms")
    ratio = t_pin / t_ours
    print(f"speed-up over the Pinocchio loop: {ratio:.0f}x   {'PASS' if ratio >= 50 else 'FAIL'} (>= 50x)")

    scenarios = 100 if args.quick else 1000
    sweep = ClosedLoop(model, model, traj, controller="ctc", duration=3.0, control_rate=rate, fold="controller")
    payloads = np.linspace(0.0, 1.0, scenarios)
    index = model.param_names.index("payload")
    p = np.tile(model.params, (scenarios, 1))
    p[:, index] = payloads
    sweep.run(gains, p_plant=p[0])  # compile
    t0 = time.perf_counter()
    errors = np.array(sweep.run_many(gains, p, reduce=lambda r: r.max_error, threads=2))
    t_sweep = time.perf_counter() - t0
    print()
    print(f"scenarios: {scenarios} payloads from 0 to 1 kg on the plant, 3 s at 1 kHz each, parameters as inputs, "
          f"2 threads")
    print(f"  wall time {t_sweep:.3f} s = {t_sweep / scenarios * 1e3:.2f} ms per scenario; "
          f"max tracking error grows from {errors[0].max():.2e} rad (0 kg) to {errors[-1].max():.2e} rad (1 kg)")

    t0 = time.perf_counter()
    fine = ClosedLoop(model, model, traj, controller="ctc", duration=0.05, control_rate=rate, dt=1e-5)
    t_fine_graph = time.perf_counter() - t0
    t0 = time.perf_counter()
    fine.run(gains)
    t_fine_first = time.perf_counter() - t0
    print()
    print(f"fine step: dt = 1e-5 s for 50 ms ({fine.substeps} RK4 sub-steps per period): graph "
          f"{t_fine_graph * 1e3:.1f} ms, first run (codegen + compile, or cache) {t_fine_first:.2f} s")
    for every in (1, 100):
        print(f"memory of a 1e4 s run at 1 kHz, record_every={every}: "
              f"{estimate_memory(3, 1e4, rate, record_every=every, noise=False) / 1e9:.2f} GB without noise, "
              f"{estimate_memory(3, 1e4, rate, record_every=every) / 1e9:.2f} GB with (estimates)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
