"""Benchmark identification: computed-torque control with identified parameters against the nominal model.

    python benchmarks/bench_identify.py [--seeds 0 1 2] [--method physical]

The scenario: the seed arm, the default task (the paper's move, 3 s, CTC with
Kp = 400, Kd = 40 at 1 kHz, simulated for 4 s), 0.5 kg on the plant only, and
a controller whose nominal model has every link mass and inertia 20 % too
large.  For each seed the script identifies the arm from one simulated
excitation run with noise (`rrr_sym.identify.identify_model`: design,
record, estimate, validate) and simulates the task with the controller's model
replaced by the identified one.  It prints, per seed, the final error of
joint 3 with the nominal model (with the mass error, and with the exact
link masses but no payload), with the identified model, their ratio (the
target is at most 1/10), the validation torque residual and the time
each step took.
"""
from __future__ import annotations

import argparse
import os
import shlex
import sys
import time

import numpy as np

import rrr_sym
from rrr_sym.control import scaled_inertia
from rrr_sym.identify import identify_model
from rrr_sym.simulate import simulate
from rrr_sym.trajectory import point_to_point


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--method", choices=("physical", "wls", "ols"), default="physical")
    args = parser.parse_args(argv)
    print("command:", shlex.join([sys.executable] + sys.argv), "| cores:", os.cpu_count())
    model = rrr_sym.load("rrr")
    plant = model.with_params(payload=0.5)
    nominal = scaled_inertia(model, 1.2)
    move = point_to_point("quintic", np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0]), 3.0)

    def final_error(controller_model) -> float:
        result = simulate(model, move, "ctc", Kp=400.0, Kd=40.0, duration=4.0, plant=plant,
                          controller_model=controller_model)
        return float(abs(result.final_error[2]))

    exact_links = final_error(model)
    wrong = final_error(nominal)
    print(f"CTC, 0.5 kg on the plant: final error of joint 3 with the robot file's model {exact_links:.4g} rad, "
          f"with 20 % mass error {wrong:.4g} rad")
    print("seed | identified (rad) | ratio | validation residual RMS (N m) | identification time (s)")
    for seed in args.seeds:
        start = time.perf_counter()
        result = identify_model(plant, nominal, method=args.method, seed=seed)
        spent = time.perf_counter() - start
        error = final_error(result.model)
        residual = ", ".join(f"{v:.3g}" for v in result.residual["identified"])
        print(f"{seed} | {error:.3g} | {error / wrong:.2g} | {residual} | {spent:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
