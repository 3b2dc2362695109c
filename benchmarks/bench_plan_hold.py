"""Plans followed by a sampled loop: |qd| / qd_max of the seed arm's minimum-time plan re-simulated at 1 kHz.

Run: python benchmarks/bench_plan_hold.py [INTERVALS ...]   (default 100 400; 2000 takes minutes)

A loop at 1 kHz holds each sample's acceleration for a period, past the
knots where the plan's acceleration drops; a fine plan levels off at a
velocity limit in many small drops, which add up.  For each number of
intervals the default move is planned for that loop (``control_rate=1000``)
and, as the reference in the same run, for a continuous one
(``control_rate=1e6``, the hold ignored); both are re-simulated under CTC
(Kp 400, Kd 40) at 1 kHz with the exact model and saturation on, and the
largest |qd| / qd_max per joint, the minimum time and the cached solve time
(best of 3) are printed.
"""
from __future__ import annotations

import os
import shlex
import sys
import time

import numpy as np


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    counts = [int(a) for a in argv] or [100, 400]
    import rrr_sym
    from rrr_sym.plan import plan_motion
    from rrr_sym.simulate import simulate

    print("command:", shlex.join([sys.executable] + sys.argv))
    print("cores:", os.cpu_count())
    model = rrr_sym.load("rrr")
    q0, qf = np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0])
    for intervals in counts:
        for rate, what in ((1e6, "the hold ignored (reference)"), (1000.0, "planned for a 1 kHz loop")):
            plan_motion(model, q0, qf, intervals=intervals, control_rate=rate)  # compiles on the first use
            times, plan = [], None
            for _ in range(3):
                started = time.perf_counter()
                plan = plan_motion(model, q0, qf, intervals=intervals, control_rate=rate)
                times.append(time.perf_counter() - started)
            result = simulate(model, plan.trajectory, "ctc", 400.0, 40.0, duration=plan.duration + 0.5, limits=True,
                              control_rate=1000.0, backend="casadi")
            ratio = np.abs(result.qd).max(axis=0) / model.qd_max
            print(f"{intervals:5d} intervals, {what}: T = {plan.duration:.5f} s, solve best of 3 {min(times):.3f} s; "
                  f"re-simulated at 1 kHz: max |qd| / qd_max {np.round(ratio, 3).tolist()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
