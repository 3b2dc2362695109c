"""The command line of ``python -m rrr_sym.simulate`` (console script ``rrr-simulate``).

Exit codes: 0 done, 1 the run failed (the simulation diverged), 2 bad input
(nothing was run), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM); in every
case but 0 nothing is written to the output folder (and a folder this run
created is removed again).
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys

import numpy as np

from .. import _files
from ..simulate import memory_limit
from . import task as tasks
from .task import TaskError

#: More integration steps than this (duration / dt) is refused before the run.
MAX_STEPS = 1e8

FLAGS = ("robot", "q0", "qf", "angles", "start", "target", "shoulder", "elbow", "trajectory", "move_time",
         "duration", "dt", "control_rate", "controller", "kp", "kd", "ki", "gains", "payload", "model_error",
         "noise", "seed", "limits", "backend", "record_every", "out", "format", "animate")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rrr_sym.simulate",
        description="Simulate a robot arm tracking a planned move under computed-torque control (or PD + gravity "
        "compensation, or PID), and write the figures of the motion, the samples and the metrics. With no "
        "arguments: the seed RRR arm, a 3 s quintic move from (0, 20, -40) deg to (90, 60, -30) deg, "
        "CTC with Kp = 400, Kd = 40, simulated for 4 s at 1 kHz, into ./out/.",
        epilog="Every option has a key of the same name (with _ for -) in a --config task file; options on the "
        "command line win over the task file. A --gains file sets Kp, Kd (Ki, controller): --kp, --kd, --ki, "
        "--controller (or their keys) may be given with it only with the same values. The tuner's keys in a "
        "task file are refused. The move is q0 -> qf, or start -> target (tool points), not both. Controller: ctc tau = M^(qdd_d + Kd e' + Kp e) + h^; pdg tau = Kp e + Kd e' + G^; "
        "pid tau = Kp e + Kd e' + Ki integral(e), e = q_d - q, ^ = the controller's model. Exit codes: 0 done, "
        "1 the run failed, 2 bad input, 130 interrupted, 143 terminated; nothing is written unless the run succeeds.",
    )
    p.add_argument("--config", type=pathlib.Path, metavar="TASK.toml", help="a task file (keys as the options)")
    tasks.add_flags(p, FLAGS)
    p.add_argument("--show", action="store_true", help="show the figures")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def _flags(args: argparse.Namespace) -> dict:
    return {name: getattr(args, name) for name in FLAGS}


def build_task(args: argparse.Namespace) -> tuple[dict, dict]:
    """The checked task (defaults, then the task file, then the flags, then the gains file) and where each
    value came from."""
    task, where = tasks.resolve(tasks.SIMULATE, args.config, _flags(args), "python -m rrr_sym.simulate")
    check_work(task, where)
    return task, where


def _estimate_memory(n: int, duration: float, control_rate: float, record_every: int = 1,
                     noise: bool = True) -> int:
    from rrr_sym.simulate import estimate_memory

    return int(estimate_memory(n, duration, control_rate, record_every=record_every, noise=noise))


def check_work(task: dict, where: dict, runs: int = 1) -> None:
    """Refuse a task whose integration steps or memory are beyond the limits, before it starts."""
    steps = task["duration"] / task["dt"]
    if steps * runs > MAX_STEPS:
        per = f" for each of {runs} runs" if runs > 1 else ""
        raise TaskError(f"{where.blame('duration', 'dt')}: duration / dt = {steps:.3g} integration steps{per}, "
                        f"more than the limit of {MAX_STEPS:.0e} in all; use a shorter duration or a larger dt")
    n, duration, rate = task["n"], task["duration"], task["control_rate"]
    record_every = task.get("record_every", 1)
    noise = bool(np.any(task.get("noise", 0.0)))  # the loop holds a noise input only when there is noise
    need = runs * _estimate_memory(n, duration, rate, record_every, noise)
    limit = memory_limit()
    if need > limit:
        samples = duration * rate
        way_out = "use a shorter duration or a lower control rate"
        if "record_every" in task:
            k = _smallest_record_every(lambda k: runs * _estimate_memory(n, duration, rate, k, noise) <= limit,
                                       samples)
            if k is not None:
                way_out = f"keep every K-th sample with --record-every K (K >= {k}), or {way_out}"
        raise TaskError(f"{where.blame('duration', 'control_rate', 'record_every' if 'record_every' in task else 'duration')}: "
                        f"the run would take about {need / 2**30:.3g} GiB ({samples:.3g} controller samples), "
                        f"more than the limit of {limit / 2**30:.3g} GiB; {way_out}")


def _smallest_record_every(fits, samples: float):
    """The smallest K with ``fits(K)``, or None if even keeping one sample in all does not fit."""
    hi = max(1, int(samples) + 1)
    if not fits(hi):
        return None
    lo = 1  # fits(lo) is False: the caller only asks when the current K does not fit
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


def setup(task: dict, where=None):
    """The models and the trajectory of a checked task.

    Raises `TaskError` naming the key (``where``, from `build_task`) when a
    tool point ``start``/``target`` has no inverse-kinematics solution.
    """
    import rrr_sym
    from rrr_sym.control import Gains, scaled_inertia
    from rrr_sym.trajectory import point_to_point, task_space_move

    model = rrr_sym.load(task["robot"])
    gains = Gains(task["kp"], task["kd"], task["ki"])
    if task.get("start") is not None:
        try:
            trajectory = task_space_move(model, task["start"], task["target"], task["move_time"],
                                         profile=task["trajectory"], shoulder=task["shoulder"], elbow=task["elbow"])
        except ValueError as exc:
            raise _point_error(exc, where) from None
    else:
        scale = math.pi / 180.0 if task["angles"] == "deg" else 1.0
        trajectory = point_to_point(task["trajectory"], task["q0"] * scale, task["qf"] * scale, task["move_time"])
    payload = task.get("payload", 0.0)
    model_error = task.get("model_error", 0.0)
    plant = model.with_params(payload=model.param("payload") + payload) if payload else model
    controller_model = scaled_inertia(model, 1.0 + model_error) if model_error else model
    return model, plant, controller_model, trajectory, gains


def _point_error(exc: ValueError, where) -> ValueError:
    """`task_space_move`'s message about ``start_xyz``/``target_xyz`` as one about the key that gave the point."""
    text = str(exc)
    if where is None:
        return exc
    text = text.removeprefix("task_space_move: ")
    found = {name: text.find(f"{name}_xyz") for name in ("start", "target")}
    found = {name: at for name, at in found.items() if at >= 0}
    if not found:
        return TaskError(f"{where.blame('start', 'target')}: {text}")
    name = min(found, key=found.get)
    return TaskError(f"{where[name]}: {text.removeprefix(f'{name}_xyz: ')}")


def run(task: dict, where=None):
    from rrr_sym.simulate import simulate

    model, plant, controller_model, trajectory, gains = setup(task, where)
    result = simulate(model, trajectory, task["controller"], gains.Kp, gains.Kd, gains.Ki,
                      duration=task["duration"], control_rate=task["control_rate"], dt=task["dt"],
                      plant=plant, controller_model=controller_model, limits=task["limits"],
                      noise_std=tuple(task["noise"]), seed=task["seed"], backend=task["backend"], record_every=task["record_every"])
    return model, result


def summary(task: dict, result) -> dict:
    """What summary.json holds: the task as run, the metrics and the result's info (valid JSON by `to_json`)."""
    return {"task": {k: v for k, v in sorted(task.items()) if k != "n"}, "metrics": result.metrics(),
            "info": result.info}


def write_outputs(task: dict, model, result, stop: tasks.Stop) -> tuple[pathlib.Path, list[str]]:
    """Write every output into a temporary folder inside ``out``, then move the files into place
    (`tasks.staged_outputs`: nothing is moved after a signal or an error)."""
    from rrr_sym import plots

    out = pathlib.Path(task["out"])
    with tasks.staged_outputs(out, "simulate", stop) as tmp:
        written = [p.name for p in plots.save_all(result, model, tmp, task["format"])]
        result.to_csv(tmp / "results.csv")
        result.to_npz(tmp / "results.npz")
        (tmp / "summary.json").write_text(_files.to_json(summary(task, result)), encoding="utf-8")
        written += ["results.csv", "results.npz", "summary.json"]
        if task.get("animate"):
            plots.animate(result, model, tmp / "arm.gif")
            written.append("arm.gif")
    return out, written


def show(result, model) -> None:
    import matplotlib.pyplot as plt

    result.plot(model=model)
    plt.show()


def metrics_table(result) -> str:
    n = result.q.shape[1]
    rows = [("joint",) + tuple(str(j + 1) for j in range(n))]
    for label, values, fmt in (
        ("rms error (rad)", result.rms_error, "{:.3e}"),
        ("max error (rad)", result.max_error, "{:.3e}"),
        ("final error (rad)", result.final_error, "{:+.3e}"),
        ("peak |tau| (N m)", result.peak_tau, "{:.3f}"),
        ("tau_max (N m)", result.tau_max, "{:.3f}"),
        ("time over limit (s)", result.time_over_limit, "{:.3f}"),
        (f"settling time (s, |e| <= {result.settling_tolerance:g})", result.settling_time, "{:.3f}"),
    ):
        rows.append((label,) + tuple("never" if isinstance(v, float) and math.isnan(v) else fmt.format(v)
                                     for v in values))
    width = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) if k == 0 else c.rjust(w) for k, (c, w) in enumerate(zip(r, width))) for r in rows]
    lines.append(f"energy used: {result.energy:.3f} J")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Run the command line; returns the exit code (0, 1, 2, 130 or 143; see the module docstring)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--compare" in argv:  # several runs' folders side by side: cli/compare.py
        from .compare import main as compare
        return compare(argv)

    def command(stop):
        args = parser().parse_args(argv)
        if not args.show:
            import matplotlib

            matplotlib.use("Agg")
        task, where = build_task(args)
        model, result = run(task, where)
        stop.check()
        out, written = write_outputs(task, model, result, stop)
        if args.show:
            show(result, model)
        if not args.quiet:
            print(f"{model.name}: {task['controller']} over {result.t[-1]:g} s "
                  f"({int(round(task['duration'] * task['control_rate']))} controller steps at "
                  f"{task['control_rate']:g} Hz)")
            print(metrics_table(result))
            print(f"wrote {', '.join(written)} to {out}/")

    return tasks.run_command(command)
