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

from .. import plots
from .._core import files
from .._core.text import text_table
from ..control import Gains
from ..simulate import simulate
from ..model.units import QUANTITIES, JointUnits
from ..simulate.metrics import METRICS
from ..task import (INTEGRAL_CONTROLLERS, LAW_KEYS, SIMULATE, Task, Where, check_work, controller_name, endpoints,
                    law_options, output_units, resolve, setup, task_as_run)
from . import compare
from ._flags import add_flags
from .._core.signals import Stop
from ._process import run_command, staged_outputs

FLAGS = ("robot", "q0", "qf", "angles", "start", "target", "shoulder", "elbow", "path", "trajectory", "move_time", "plan",
         "duration", "dt", "control_rate", "controller", "kp", "kd", "ki", "gains", "payload", "model_error",
         "controller_params", "noise", "seed", "limits", "position_limits", "backend", "record_every", "units", "out", "format",
         "animate") + LAW_KEYS["adaptive"] + LAW_KEYS["smc"]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rrr_sym.simulate",
        description="Simulate a robot arm tracking a planned move under computed-torque control (or PD + gravity "
        "compensation, or PID), and write the figures of the motion, the samples and the metrics. With no "
        "arguments: the seed RRR arm, a 3 s quintic move from (0, 20, -40) deg to (90, 60, -30) deg, "
        "CTC with Kp = 400, Kd = 40, simulated for 4 s at 1 kHz, into ./out/.",
        epilog="Units: joint positions (--q0, --qf) are in deg for revolute joints (rad with --rad) and in m for "
        "prismatic joints; the outputs show revolute joints in --units (default: as the input), prismatic joints "
        "in m and N. Default move: the seed arm rrr, the paper's (0, 20, -40) -> (90, 60, -30) deg; any other "
        "robot, from its joint limits [lo, hi] (a revolute range clipped to +-180 deg): q0 = mid - r/4, qf = mid "
        "+ r/4 per joint (mid, r the middle and half-range), in 3 s or longer if a joint's qd_max asks for it. "
        "Precedence, for every option: the command line > the --gains file > the --config task file (keys of "
        "the same names, with _ for -) > the defaults. A gains file records the controller it was tuned for: "
        "asking for another one is refused; --ki (nonzero) needs a controller with an integral term (pid, ctc). "
        "The tuner's keys in a task file are refused. The controller's model: the robot file's parameters, "
        "overridden by --controller-params FILE (an identified.toml), then masses and inertias scaled by "
        "(1 + --model-error); the plant: the robot file's, plus --payload. The move is q0 -> qf, or start -> target (tool points), "
        "not both; --path line moves the tool point on the straight line between them; --plan PLAN.npz (from "
        "python -m rrr_sym.plan) replaces the move, and the duration is then the plan's + 1 s. Controller: ctc "
        "tau = M^(qdd_d + Kd e' + Kp e + Ki integral(e)) + h^; pdg tau = Kp e + Kd e' + G^; "
        "pid tau = Kp e + Kd e' + Ki integral(e); adaptive tau = Y_sl(q, qd, qr_d, qr_dd) pi^ - Kd s with "
        "pi^' = -Gamma Y_sl^T s (Slotine-Li), smc the same with pi^ held and - K sat(s / phi), where Lambda = "
        "Kp / Kd, s = qd - qr_d, qr_d = qd_d + Lambda e; e = q_d - q, ^ = the controller's model. summary.json holds "
        "the task as run (q0/qf in the input units, also those inverse kinematics chose), where each value came "
        "from (sources), and the metrics in SI, every unit named in its units entry (results.csv, the table and "
        "the figures are in the shown units). Exit codes: 0 done, "
        "1 the run failed, 2 bad input, 130 interrupted, 143 terminated; nothing is written unless the run "
        "succeeds.",
    )
    p.add_argument("--config", type=pathlib.Path, metavar="TASK.toml", help="a task file (keys as the options)")
    add_flags(p, FLAGS)
    p.add_argument("--show", action="store_true", help="show the figures")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def _flags(args: argparse.Namespace) -> dict:
    return {name: getattr(args, name) for name in FLAGS}


def build_task(args: argparse.Namespace) -> tuple[Task, Where]:
    """The checked task (defaults, then the task file, then the flags, then the gains file) and where each
    value came from."""
    task, where = resolve(SIMULATE, args.config, _flags(args), "python -m rrr_sym.simulate")
    check_work(task, where)
    return task, where


def run(task: dict, where=None):
    """Simulate a checked task; returns ``(model, result, trajectory)``.

    The stability check runs before the simulation, and its warnings are
    printed then (one ``warning:`` line each, on stderr), so a long run says
    at once that its gains are beyond the bound; the result records them
    (``result.stability``) for the table's note and summary.json.
    """
    model, plant, controller_model, trajectory, gains = setup(task, where)
    options = law_options(task, where, controller_model, trajectory, gains)
    result = simulate(model, trajectory, task["controller"], gains.Kp, gains.Kd, gains.Ki,
                      duration=task["duration"], control_rate=task["control_rate"], dt=task["dt"],
                      plant=plant, controller_model=controller_model, limits=task["limits"],
                      noise_std=tuple(task["noise"]), seed=task["seed"], backend=task["backend"],
                      record_every=task["record_every"], position_limits=task["position_limits"], **options)
    return model, result, trajectory


#: The metrics of summary.json and the table, and their quantities (`rrr_sym.model.units.QUANTITIES`) or units.
METRIC_UNITS = {m.name: m.quantity for m in METRICS} | {"tau_max": "effort", "settling_tolerance": "position",
                                                       "peak_qd": "velocity", "qd_max": "velocity"}


def shown_metrics(result, units, qd_max=None) -> tuple[dict, dict]:
    """The result's metrics in ``units`` (a `rrr_sym.model.units.JointUnits`), and the unit of each.

    Returns ``(metrics, metric_units)``: arrays of shape (n,) (``energy`` a
    float), and per metric a list of units per joint or one unit.
    ``chattering_onset`` (nan: no chattering) is there when the result
    has it and kept every controller sample (``record_every`` = 1);
    ``peak_qd`` (the largest |qd|) and ``qd_max`` when ``qd_max`` (SI, shape (n,)) is given.
    """
    n = units.n
    values = {"rms_error": result.rms_error, "max_error": result.max_error, "final_error": result.final_error,
              "peak_tau": result.peak_tau, "tau_max": result.tau_max, "time_over_limit": result.time_over_limit,
              "settling_tolerance": np.full(n, float(result.settling_tolerance)),
              "settling_time": result.settling_time,
              "time_beyond_position_limit": result.time_beyond_position_limit,
              "position_overshoot": result.position_overshoot, "time_on_end_stop": result.time_on_end_stop}
    if qd_max is not None:
        values["peak_qd"] = np.abs(result.qd).max(axis=0)
        values["qd_max"] = np.asarray(qd_max, dtype=float)
    # chattering needs every controller sample: with record_every > 1 it is not looked for
    if int(result.record_every or 1) <= 1:
        values["chattering_onset"] = np.asarray(result.chattering_onset, dtype=float)
    metrics, named = {}, {}
    for key, value in values.items():
        quantity = METRIC_UNITS[key]
        if quantity in ("s", "J"):
            metrics[key], named[key] = np.asarray(value, dtype=float), quantity
        else:
            metrics[key], named[key] = units.show(quantity, value), units.labels(quantity)
    metrics["energy"], named["energy"] = float(result.energy), "J"
    return metrics, named


def summary(task: dict, result, where=None, model=None, trajectory=None) -> dict:
    """What summary.json holds (valid JSON by `to_json`); every number's unit is named in ``units``.

    * ``task``: the task as run (`task_as_run`), q0/qf in the input units
      (``units["task_positions"]``: revolute joints in ``angles``, prismatic in m);
    * ``sources``: where each value came from (``--kp``, ``G.toml: Kp``, ``--kp (default)``);
    * ``trajectory``: the move's joint endpoints, SI;
    * ``metrics``: `SimulationResult.metrics`, SI (rad or m, N m or N, s, J),
      each named per joint in ``units["metrics"]``;
    * ``units["outputs"]``: per joint, the units of results.csv, the table and the figures;
    * ``info``: what the library recorded (SI);
    * ``parameters`` (the adaptive controller): per adapted parameter, its
      estimate at the start and at the end, and the plant's value (SI).
    """
    source = model if model is not None else result
    shown = output_units(task, model) if model is not None else JointUnits(result, angles=task.get("units") or "rad")
    given, si = JointUnits(source, angles=task["angles"]), JointUnits(source, angles="rad")
    metrics = result.metrics()
    named = {}
    for key in metrics:
        quantity = METRIC_UNITS.get(key)
        if quantity in ("position", "effort"):
            named[key] = si.labels(quantity)
        elif quantity is not None:
            named[key] = quantity
    out = {"task": {k: v for k, v in sorted(task.items()) if k != "n"}}
    if where is not None:
        out["sources"] = dict(sorted(where.items()))
    if trajectory is not None:
        q0, qf = endpoints(trajectory)
        out["trajectory"] = {"type": type(trajectory).__name__, "q0": q0, "qf": qf}
    out["units"] = {"task_positions": given.labels("position"),
                    "trajectory": si.labels("position"),
                    "metrics": named,
                    "outputs": [{"type": kind, **{q: shown.label(q, j) for q in QUANTITIES}}
                                for j, kind in enumerate(shown.types)]}
    out["metrics"] = metrics
    out["info"] = result.run_info()
    if result.pi_hat is not None:
        plant = result.pi_plant
        out["parameters"] = {name: {"start": float(result.pi_hat[0, k]), "final": float(result.pi_hat[-1, k]),
                                    **({"plant": float(plant[k])} if plant is not None else {})}
                             for k, name in enumerate(result.pi_hat_names)}
    return out


def write_outputs(task: dict, model, result, stop: Stop, where=None, trajectory=None
                  ) -> tuple[pathlib.Path, list[str]]:
    """Write every output into a temporary folder inside ``out``, then move the files into place
    (`staged_outputs`: nothing is moved after a signal or an error)."""
    out = pathlib.Path(task["out"])
    units = output_units(task, model)
    with staged_outputs(out, "simulate", stop) as tmp:
        written = [p.name for p in plots.save_all(result, model, tmp, task["format"], units=units)]
        result.to_csv(tmp / "results.csv", units=units)
        result.to_npz(tmp / "results.npz")
        (tmp / "summary.json").write_text(files.to_json(summary(task, result, where, model, trajectory)),
                                          encoding="utf-8")
        written += ["results.csv", "results.npz", "summary.json"]
        if task.get("animate"):
            plots.animate(result, model, tmp / "arm.gif")
            written.append("arm.gif")
    return out, written


def show(result, model) -> None:
    import matplotlib.pyplot as plt

    result.plot(model=model)
    plt.show()


def _cell(value, fmt: str, unit: str = "") -> str:
    return fmt.format(value) + (f" {unit}" if unit else "")


def metrics_table(result, units=None, qd_max=None) -> str:
    """The metrics per joint, each cell in its joint's unit (``units``, a `rrr_sym.model.units.JointUnits`;
    default SI), then the energy, what the cells' words mean, and the stability warnings the run recorded;
    with ``qd_max`` (SI, shape (n,): the model's velocity limits) the peak |qd| against it as well."""
    units = units if units is not None else JointUnits(result, angles="rad")
    metrics, named = shown_metrics(result, units, qd_max)
    n = units.n
    rows = [("joint",) + tuple(str(j + 1) for j in range(n)), ("type",) + units.types]
    notes = []

    def row(label, key, fmt, nan="never", inf="inf"):
        cells = []
        for j, v in enumerate(metrics[key]):
            unit = named[key][j] if isinstance(named[key], list) else ""
            cells.append(nan if math.isnan(v) else inf if math.isinf(v) else _cell(v, fmt, unit))
        rows.append((label,) + tuple(cells))

    row("rms error", "rms_error", "{:.3e}")
    row("max error", "max_error", "{:.3e}")
    row("final error", "final_error", "{:+.3e}")
    row("peak |tau|", "peak_tau", "{:.4g}")
    row("tau_max", "tau_max", "{:.3f}", inf="off")
    row("time over limit (s)", "time_over_limit", "{:.3f}")
    if qd_max is not None:
        row("peak |qd|", "peak_qd", "{:.4g}")
        row("qd_max", "qd_max", "{:.4g}", inf="off")
    row("time beyond q limits (s)", "time_beyond_position_limit", "{:.3f}", nan="n/a")
    row("beyond q limits by", "position_overshoot", "{:.4g}", nan="n/a")
    if result.position_limits == "stop":
        row("time on end stops (s)", "time_on_end_stop", "{:.3f}", nan="n/a")
    row("settling band |e| <=", "settling_tolerance", "{:.3g}")
    settled = metrics["settling_time"]
    cells = ["never" if math.isnan(v) else "always" if v == 0.0 else f"{v:.3f}" for v in settled]
    rows.append(("settling time (s)",) + tuple(cells))
    if "always" in cells:
        notes.append("settling time 'always': the error stayed within the band from the start")
    if "never" in cells:
        notes.append("settling time 'never': the error was outside the band at the end")
    if "chattering_onset" in metrics:
        row("chattering from (s)", "chattering_onset", "{:.3f}", nan="none")
    else:
        notes.append("chattering: not checked (it needs every controller sample; record_every > 1)")
    lines = text_table(rows)
    lines.append(f"energy used: {result.energy:.3f} J")
    lines += notes
    lines += law_lines(result)
    lines += stability_lines(result)
    return "\n".join(lines)


def law_lines(result) -> list[str]:
    """The table's note on the adaptive controller's estimate or the sliding mode's gains, or nothing."""
    info = result.run_info()
    shown = lambda values: [float(f"{v:.4g}") for v in np.atleast_1d(values)]  # noqa: E731 (4 digits)
    if result.pi_hat is not None:
        change = np.abs(result.pi_hat[-1] - result.pi_hat[0])
        k = int(np.argmax(change))
        name = result.pi_hat_names[k]
        gamma = list(info.get("gamma", []))
        gamma = shown(gamma)[0] if len(set(gamma)) == 1 else shown(gamma)
        plant = f", the plant's {info['pi_plant'][k]:.4g}" if info.get("pi_plant") is not None else ""
        return [f"parameters: {len(result.pi_hat_names)} adapted (Gamma {gamma}); the "
                f"largest change {name} {result.pi_hat[0, k]:.4g} -> {result.pi_hat[-1, k]:.4g}{plant} "
                "(parameters.png; summary.json: parameters)"]
    if "smc_gain" in info:
        return [f"sliding mode: reaching gain K = {shown(info['smc_gain'])}, boundary layer phi = "
                f"{shown(info['boundary_layer'])} (summary.json: info)"]
    return []


def stability_lines(result) -> list[str]:
    """The table's note on the stability check's findings (``result.stability``, printed as warnings before
    the run): one line naming the joints, or nothing."""
    findings = [item.get("message", item) if isinstance(item, dict) else item
                for item in result.stability or ()]
    if not findings:
        return []
    joints = sorted({m.split(":")[0] for m in findings if m.startswith("joint ")})
    which = f" ({', '.join(joints)})" if joints else ""
    return [f"stability: {len(findings)} warning{'s' if len(findings) > 1 else ''} before the run{which}: the "
            "linearised loop is unstable with these gains at this control rate (summary.json: info.stability)"]


def _gains_line(task: dict, where) -> str:
    parts = []
    for name, label in (("kp", "Kp"), ("kd", "Kd"), ("ki", "Ki")):
        if name == "ki" and task["controller"] not in INTEGRAL_CONTROLLERS:
            continue
        values = np.round(task[name], 6).tolist()
        shown = f"{values[0]:g}" if len(set(values)) == 1 else "[" + ", ".join(f"{v:g}" for v in values) + "]"
        source = "" if where is None else " (default)" if where.is_default(name) else f" ({where[name]})"
        parts.append(f"{label} = {shown}{source}")
    return "gains: " + ", ".join(parts)


def main(argv=None) -> int:
    """Run the command line; returns the exit code (0, 1, 2, 130 or 143; see the module docstring)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--compare" in argv:  # several runs' folders side by side: cli/compare.py
        return compare.main(argv)

    def command(stop):
        args = parser().parse_args(argv)
        if not args.show:
            import matplotlib

            matplotlib.use("Agg")
        task, where = build_task(args)
        model, result, trajectory = run(task, where)
        stop.check()
        task, where = task_as_run(task, where, model, trajectory, Gains(result.Kp, result.Kd, result.Ki))
        out, written = write_outputs(task, model, result, stop, where, trajectory)
        if args.show:
            show(result, model)
        if not args.quiet:
            print(f"{model.name}: {controller_name(task['controller'])} over {result.t[-1]:g} s "
                  f"({int(round(task['duration'] * task['control_rate']))} controller steps at "
                  f"{task['control_rate']:g} Hz)")
            print(_gains_line(task, where))
            print(metrics_table(result, output_units(task, model), qd_max=model.qd_max))
            print(f"wrote {', '.join(written)} to {out}/")

    return run_command(command, ("position_limits",))
