"""Adaptive computed torque and sliding mode against computed torque when the model is wrong.

    python benchmarks/bench_adaptive.py [--moves 10] [--gamma 1 10]

The task is the command line's default (``python -m rrr_sym.simulate --payload
0.5 --model-error 0.2``): the seed arm's 3 s quintic move from (0, 20, -40) deg
to (90, 60, -30) deg, simulated for 4 s at 1 kHz with the torque limits on,
0.5 kg at the tool on the plant only, and the controller's model with every
link mass and inertia 20 % high (`rrr_sym.control.scaled_inertia`).  The
script prints

1. the final error of computed torque with that model (Kp 400, Kd 40);
2. adaptive computed torque from the same model (the default gains, Kp 80,
   Kd 4, Lambda 20 /s; every parameter adapted, Gamma = 1): its largest error
   during the move, the error at the end of the move (t = 3 s), the largest
   after it, and the final one;
3. sliding mode with the reaching gain of the stated bound (masses 20 %,
   payload 0.5 kg) and the default boundary layer;
4. on a repeated move (the default move back and forth ``--moves`` times, 3 s
   each and 1 s held at each end) whether the estimate converges on the
   parameters the payload changes: for the base parameters
   (`rrr_sym.Model.base_parameters`) the payload changes, their error
   ``|K (pi^ - pi_plant)|`` relative to the payload's change
   ``|K (pi_plant - pi_nominal)|`` at the start and the end, adapting every
   entry and the last link's only, for each ``--gamma``.
"""
from __future__ import annotations

import argparse
import os
import shlex
import sys
import time

import numpy as np


def _task():
    """The command line's default task with the payload and the model error, as `rrr_sym.cli.simulate` builds it."""
    from rrr_sym.cli import simulate as cli

    task, where = cli.build_task(cli.parser().parse_args(["--payload", "0.5", "--model-error", "0.2"]))
    model, plant, controller_model, trajectory, _ = cli.setup(task, where)
    return task, model, plant, controller_model, trajectory


def _full(result, model):
    """Every row's whole pi^: the controller model's pi with the adapted entries replaced."""
    names = model.dynamic_parameter_names
    pi = np.tile(model.dynamic_parameters(), (len(result.t), 1))
    pi[:, [names.index(x) for x in result.pi_hat_names]] = result.pi_hat
    return pi


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=10, help="moves of the repeated task (default 10)")
    parser.add_argument("--gamma", type=float, nargs="+", default=[1.0, 10.0], help="Gamma values (default 1 10)")
    args = parser.parse_args(argv)
    print("command:", shlex.join([sys.executable] + sys.argv), "| cores:", os.cpu_count())
    from rrr_sym.control import Adaptation, SlidingMode
    from rrr_sym.simulate import simulate
    from rrr_sym.trajectory import ViaPoints

    task, model, plant, cmodel, move = _task()
    common = dict(duration=task["duration"], control_rate=task["control_rate"], plant=plant, controller_model=cmodel)
    end = float(move.duration)
    print(f"default task: {move.duration:g} s move, {task['duration']:g} s at {task['control_rate']:g} Hz, "
          f"payload 0.5 kg on the plant, controller model +20 % mass")
    t0 = time.perf_counter()
    ctc = simulate(model, move, "ctc", Kp=400, Kd=40, **common)
    print(f"ctc (Kp 400, Kd 40), nominal model: final |e| = {np.round(np.abs(ctc.final_error), 6).tolist()} rad "
          f"({time.perf_counter() - t0:.2f} s)")
    t0 = time.perf_counter()
    ada = simulate(model, move, "adaptive", Kp=80, Kd=4, adaptation=Adaptation(gamma=1.0), **common)
    after = ada.t >= end
    print(f"adaptive (Kp 80, Kd 4, Gamma 1, all entries), from the nominal model ({time.perf_counter() - t0:.2f} s):")
    print(f"  max |e| during the move {np.abs(ada.error[~after]).max(axis=0).tolist()} rad")
    print(f"  |e| at t = {end:g} s      {np.abs(ada.error[np.argmax(after)]).tolist()} rad")
    print(f"  max |e| after the move  {np.abs(ada.error[after]).max(axis=0).tolist()} rad")
    print(f"  final |e|               {np.abs(ada.final_error).tolist()} rad")
    smc = simulate(model, move, "smc", Kp=80, Kd=4, sliding_mode=SlidingMode(error_bound=0.2, payload_bound=0.5),
                   **common)
    print(f"smc (Kp 80, Kd 4; bound: masses 20 %, payload 0.5 kg): K = {np.round(smc.smc_gain, 3).tolist()} "
          f"N m, phi = {np.round(smc.boundary_layer, 4).tolist()} rad/s; final |e| = "
          f"{np.abs(smc.final_error).tolist()} rad, final |s| = {np.abs(smc.sliding_variable[-1]).tolist()}")

    # the repeated move: back and forth, held 1 s at each end
    q0, qf = move.evaluate(0.0)[0], move.evaluate(end)[0]
    points, times = [q0], [0.0]
    for k in range(args.moves):
        target = qf if k % 2 == 0 else q0
        points += [target, target]
        times += [times[-1] + end, times[-1] + end + 1.0]
    repeated = ViaPoints(np.array(points), np.array(times))
    K = model.base_parameters.K
    nominal = model.with_params(payload=0.0).dynamic_parameters() if model.param("payload") else \
        model.dynamic_parameters()
    changed = np.abs(K @ (plant.dynamic_parameters() - nominal)) > 1e-9
    names = np.array(model.base_parameters.names)[changed]
    print(f"repeated move: {args.moves} moves, {times[-1]:g} s; the base parameters the payload changes: "
          f"{', '.join(names)}")
    for subset in ("all", "last_link"):
        for gamma in args.gamma:
            t0 = time.perf_counter()
            r = simulate(model, repeated, "adaptive", Kp=80, Kd=4, duration=times[-1], plant=plant,
                         controller_model=cmodel, control_rate=task["control_rate"], record_every=100,
                         adaptation=Adaptation(gamma=gamma, subset=subset))
            pi = _full(r, cmodel)
            scale = np.abs(K @ (plant.dynamic_parameters() - nominal))[changed]
            error = np.abs((pi @ K.T)[:, changed] - (K @ plant.dynamic_parameters())[changed]) / scale
            last = r.t >= times[-2] - 1.0
            print(f"  {subset:9s} Gamma {gamma:<5g} relative error of those base parameters: start "
                  f"{np.round(error[0], 3).tolist()}, end {np.round(error[-1], 3).tolist()}; max |e| on the last "
                  f"move {np.abs(r.error[last]).max():.2e} rad ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
