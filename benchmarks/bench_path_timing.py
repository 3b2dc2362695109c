"""Time-optimal timing along a fixed path against toppra, on the seed arm's default move.

    python benchmarks/bench_path_timing.py [--grids 50 100 200 400 1000] [--reference-grid 4000] [--repeat 3]

The seed arm ``rrr`` moves from [0, 20, -40] deg to [90, 60, -30] deg along
two paths: the straight line in joint space and the tool point's straight
line in task space (`rrr_sym.plan.cartesian_path`), each under the
model's ``tau_max`` with its own ``qd_max`` (3 rad/s) and with torque limits
alone (``qd_max`` = 100 rad/s).  For every grid size the script prints our
duration and toppra's (its default ``Collocation``: the torque limits at the
start of each interval) on the same grid and the gap in %, the gap to toppra
on a grid of ``--reference-grid`` intervals (toppra's two discretisations
there bracket the continuous optimum), toppra's ``Interpolation`` (limits at
both ends of each interval) on the same grid, the wall times (best of
``--repeat``, ours and toppra's one after the other in the same run, toppra
with its own calls of the model's inverse dynamics; ``t/ours`` is toppra's
time over ours) and the worst
|tau| / tau_max and |qd| / qd_max of our returned trajectory, evaluated at
1 kHz with the model's own inverse dynamics.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import shlex
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

import rrr_sym  # noqa: E402
from references import toppra_timing  # noqa: E402  (tests/references/)
from rrr_sym.plan import JointPath, cartesian_path, time_optimal_path  # noqa: E402

Q0, QF = np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0])


def best(repeat, run):
    """The result of the fastest of ``repeat`` calls and its wall time (s)."""
    out, seconds = None, np.inf
    for _ in range(repeat):
        started = time.perf_counter()
        value = run()
        elapsed = time.perf_counter() - started
        if elapsed < seconds:
            out, seconds = value, elapsed
    return out, seconds


def worst_ratios(model, timing):
    t = np.arange(0.0, timing.duration, 1e-3)
    q, qd, qdd = timing.trajectory.evaluate(t)
    tau = model.inverse_dynamics(q, qd, qdd)
    return float(np.max(np.abs(tau) / timing.tau_max)), float(np.max(np.abs(qd) / timing.qd_max))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", nargs="+", type=int, default=[50, 100, 200, 400, 1000])
    parser.add_argument("--reference-grid", type=int, default=4000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    print("command:", shlex.join([sys.executable] + sys.argv), "| cores:", os.cpu_count())
    model = rrr_sym.load("rrr")
    started = time.perf_counter()
    line = cartesian_path(model, model.tool_pose(Q0)[:3, 3], model.tool_pose(QF)[:3, 3])
    print(f"Cartesian line built in {1e3 * (time.perf_counter() - started):.1f} ms; the default quintic takes 3 s")
    for name, path in (("joint", JointPath(Q0, QF)), ("line", line)):
        for qd_max in (None, 100.0):
            limit = "the model's qd_max" if qd_max is None else f"qd_max = {qd_max:g} rad/s (torque limits alone)"
            fine = [toppra_timing(model, path, args.reference_grid, qd_max=qd_max, scheme=scheme)[0]
                    for scheme in ("collocation", "interpolation")]
            print(f"\n{name} path, {limit}: toppra on {args.reference_grid} intervals: {fine[0]:.6f} s "
                  f"(collocation), {fine[1]:.6f} s (interpolation); they bracket the continuous optimum")
            print(f"{'grid':>5} {'ours s':>10} {'toppra s':>10} {'gap %':>7} {'vs fine %':>9} {'toppra(int.)':>12} "
                  f"{'ours ms':>8} {'toppra ms':>9} {'t/ours':>6} {'tau/max':>9} {'qd/max':>9}")
            for grid in args.grids:
                timing, ours = best(args.repeat, lambda: time_optimal_path(model, path, grid=grid, qd_max=qd_max))
                runs = [toppra_timing(model, path, grid, qd_max=qd_max, scheme="collocation")
                        for _ in range(args.repeat)]
                theirs_s, theirs = runs[0][0], min(seconds for _, seconds in runs)
                interp = toppra_timing(model, path, grid, qd_max=qd_max)[0]
                torque, velocity = worst_ratios(model, timing)
                print(f"{grid:5d} {timing.duration:10.6f} {theirs_s:10.6f} "
                      f"{100 * (timing.duration / theirs_s - 1):7.3f} {100 * (timing.duration / fine[0] - 1):9.4f} "
                      f"{interp:12.6f} {1e3 * ours:8.1f} {1e3 * theirs:9.1f} {theirs / ours:6.2f} "
                      f"{torque:9.6f} {velocity:9.6f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
