"""The command line of ``python -m rrr_sym.simulate`` (console script ``rrr-simulate``)."""
from __future__ import annotations

import argparse
import csv
import json
import math
import pathlib
import shutil
import sys
import tempfile
import tomllib

import numpy as np

#: The default task, which the README names.
DEFAULTS = {
    "robot": "rrr",
    "q0": [0.0, 20.0, -40.0],
    "qf": [90.0, 60.0, -30.0],
    "angles": "deg",
    "trajectory": "quintic",
    "move_time": 3.0,
    "duration": 4.0,
    "dt": 1e-3,
    "control_rate": 1000.0,
    "controller": "ctc",
    "kp": [400.0],
    "kd": [40.0],
    "ki": [0.0],
    "payload": 0.0,
    "model_error": 0.0,
    "noise": [0.0, 0.0],
    "seed": 0,
    "limits": True,
    "shoulder": "front",
    "elbow": "up",
    "out": "out",
    "format": "png",
    "backend": "compiled",
}

TASK_KEYS = set(DEFAULTS) | {"start", "target", "gains", "animate"}


class TaskError(ValueError):
    """A task that cannot be run, with a one-line message."""


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rrr_sym.simulate",
        description="Simulate a robot arm tracking a planned move under computed-torque control (or PD + gravity "
        "compensation, or PID), and write the figures of the motion, the samples and the metrics. With no "
        "arguments: the seed RRR arm, a 3 s quintic move from (0, 20, -40) deg to (90, 60, -30) deg, "
        "CTC with Kp = 400, Kd = 40, simulated for 4 s at 1 kHz, into ./out/.",
        epilog="Every option has a key of the same name (with _ for -) in a --config task file; options on the "
        "command line win. Controller: ctc tau = M^(qdd_d + Kd e' + Kp e) + h^; pdg tau = Kp e + Kd e' + G^; "
        "pid tau = Kp e + Kd e' + Ki integral(e), e = q_d - q, ^ = the controller's model.",
    )
    p.add_argument("--robot", help="a bundled robot (rrr, planar2r, puma560) or a folder written by python -m derive")
    p.add_argument("--config", type=pathlib.Path, metavar="TASK.toml", help="a task file (keys as the options)")
    p.add_argument("--q0", type=float, nargs="+", metavar="Q", help="start joint positions (deg; rad with --rad)")
    p.add_argument("--qf", type=float, nargs="+", metavar="Q", help="final joint positions (deg; rad with --rad)")
    p.add_argument("--rad", dest="angles", action="store_const", const="rad", help="--q0/--qf are in radians")
    p.add_argument("--start", type=float, nargs=3, metavar=("X", "Y", "Z"), help="start tool point (m), by IK")
    p.add_argument("--target", type=float, nargs=3, metavar=("X", "Y", "Z"), help="target tool point (m), by IK")
    p.add_argument("--shoulder", choices=("front", "back"), help="IK branch for --start/--target")
    p.add_argument("--elbow", choices=("up", "down"), help="IK branch for --start/--target")
    p.add_argument("--trajectory", choices=("quintic", "cubic", "trapezoidal"), help="the move's profile")
    p.add_argument("--move-time", type=float, metavar="S", help="duration of the move (s)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time (s)")
    p.add_argument("--dt", type=float, metavar="S", help="integration step (s); must divide the controller period")
    p.add_argument("--control-rate", type=float, metavar="HZ", help="controller sample rate (Hz), zero-order hold")
    p.add_argument("--controller", choices=("ctc", "pdg", "pid"))
    p.add_argument("--kp", type=float, nargs="+", help="proportional gains: one, or one per joint")
    p.add_argument("--kd", type=float, nargs="+", help="derivative gains: one, or one per joint")
    p.add_argument("--ki", type=float, nargs="+", help="integral gains (pid): one, or one per joint")
    p.add_argument("--gains", type=pathlib.Path, metavar="GAINS.toml", help="gains from python -m rrr_sym.tune")
    p.add_argument("--payload", type=float, metavar="KG", help="point mass at the tool, on the plant only")
    p.add_argument("--model-error", type=float, metavar="E",
                   help="the controller's model has every link mass and inertia tensor multiplied by (1 + E); "
                        "centres of mass, motor and friction parameters unchanged")
    p.add_argument("--noise", type=float, nargs=2, metavar=("SQ", "SQD"),
                   help="standard deviation of the measurement noise on q (rad) and qd (rad/s)")
    p.add_argument("--seed", type=int, help="seed of the noise")
    p.add_argument("--no-limits", dest="limits", action="store_const", const=False, help="ignore tau_max")
    p.add_argument("--backend", choices=("compiled", "casadi", "python"), help="how the loop runs")
    p.add_argument("--out", type=pathlib.Path, metavar="DIR", help="output folder (default ./out)")
    p.add_argument("--format", choices=("png", "pdf", "svg"), help="figure format")
    p.add_argument("--animate", action="store_true", default=None, help="also write arm.gif")
    p.add_argument("--show", action="store_true", help="show the figures")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def read_task(path: pathlib.Path) -> dict:
    return read_task_with(path, set())


def _read_toml(path: pathlib.Path, what: str) -> dict:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise TaskError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise TaskError(f"{path}: not valid TOML: {exc}") from None


def read_task_with(path: pathlib.Path, extra_keys: set) -> dict:
    """A task file's keys (``-`` read as ``_``); ``extra_keys`` are allowed beside the simulate keys."""
    data = _read_toml(path, "task file")
    data = {k.replace("-", "_"): v for k, v in data.items()}
    allowed = TASK_KEYS | set(extra_keys)
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise TaskError(f"{path}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")
    return data


def read_gains(path: pathlib.Path) -> dict:
    """The gains of a file that ``python -m rrr_sym.tune`` wrote (a ``[gains]`` table)."""
    data = _read_toml(path, "gains file")
    gains = data.get("gains", data)
    out = {}
    for key in ("controller", "Kp", "Kd", "Ki"):
        if key in gains:
            out[key] = gains[key]
    if "Kp" not in out or "Kd" not in out:
        raise TaskError(f"{path}: expected a [gains] table with Kp and Kd")
    return out


def _vector(value, n: int, name: str) -> np.ndarray:
    a = np.array(value, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.full(n, a[0])
    if a.shape != (n,):
        raise TaskError(f"{name}: expected {n} values (one per joint), got {a.size}")
    if not np.isfinite(a).all():
        raise TaskError(f"{name}: expected finite values, got {a.tolist()}")
    return a


def build_task(args: argparse.Namespace) -> dict:
    """Defaults, then the task file, then the command line."""
    task = dict(DEFAULTS)
    if args.config is not None:
        task.update(read_task(args.config))
    for key, value in vars(args).items():
        if key in ("config", "show", "quiet") or value is None:
            continue
        task[key] = value
    if task.get("gains"):
        gains = read_gains(pathlib.Path(task["gains"]))
        task.update({"kp": gains["Kp"], "kd": gains["Kd"], "ki": gains.get("Ki", 0.0)})
        task["controller"] = gains.get("controller", task["controller"])
    return task


def setup(task: dict):
    """Load the models and the trajectory; raises TaskError / ValueError for bad input."""
    import rrr_sym
    from rrr_sym.control import Gains, scaled_inertia
    from rrr_sym.trajectory import point_to_point, task_space_move

    model = rrr_sym.load(task["robot"])
    n = model.n
    for key in ("move_time", "duration", "dt", "control_rate"):
        value = task[key]
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise TaskError(f"{key.replace('_', '-')} must be a positive number, got {value!r}")
    if task["angles"] not in ("deg", "rad"):
        raise TaskError(f"angles must be 'deg' or 'rad', got {task['angles']!r}")
    if task["payload"] < 0:
        raise TaskError(f"payload must be >= 0 kg, got {task['payload']}")
    if task["model_error"] <= -1:
        raise TaskError(f"model-error must be > -1 (the masses are scaled by 1 + E), got {task['model_error']}")
    gains = Gains(_vector(task["kp"], n, "kp"), _vector(task["kd"], n, "kd"), _vector(task["ki"], n, "ki"))
    if task.get("start") is not None or task.get("target") is not None:
        if task.get("start") is None or task.get("target") is None:
            raise TaskError("give both --start and --target (tool points in m)")
        trajectory = task_space_move(model, task["start"], task["target"], task["move_time"],
                                     kind=task["trajectory"], shoulder=task["shoulder"], elbow=task["elbow"])
    else:
        scale = math.pi / 180.0 if task["angles"] == "deg" else 1.0
        q0 = _vector(task["q0"], n, "q0") * scale
        qf = _vector(task["qf"], n, "qf") * scale
        trajectory = point_to_point(task["trajectory"], q0, qf, task["move_time"])
    plant = model.with_params(payload=model.param("payload") + task["payload"]) if task["payload"] else model
    controller_model = scaled_inertia(model, 1.0 + task["model_error"]) if task["model_error"] else model
    sigma = task["noise"]
    if len(sigma) != 2 or min(sigma) < 0:
        raise TaskError(f"noise: expected two standard deviations >= 0, got {sigma}")
    return model, plant, controller_model, trajectory, gains


def run(task: dict):
    from rrr_sym.simulate import simulate

    model, plant, controller_model, trajectory, gains = setup(task)
    result = simulate(model, trajectory, task["controller"], gains.Kp, gains.Kd, gains.Ki,
                      duration=task["duration"], control_rate=task["control_rate"], dt=task["dt"],
                      plant=plant, controller_model=controller_model, limits=task["limits"],
                      noise_std=tuple(task["noise"]), seed=task["seed"], backend=task["backend"])
    return model, result


def write_csv(path: pathlib.Path, result) -> None:
    n = result.q.shape[1]
    columns = {"t": result.t[:, None]}
    for key in ("q", "qd", "qdd", "tau", "q_des", "qd_des", "qdd_des", "error"):
        columns[key] = getattr(result, key)
    header = ["t"] + [f"{key}{j + 1}" for key in list(columns)[1:] for j in range(n)]
    table = np.hstack(list(columns.values()))
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(header)
        for row in table:
            writer.writerow([repr(float(x)) for x in row])


def summary(task: dict, result) -> dict:
    return {"task": {k: (str(v) if isinstance(v, pathlib.Path) else v) for k, v in sorted(task.items())},
            "metrics": result.metrics(), "info": result.info}


def write_outputs(task: dict, model, result, show: bool) -> tuple[pathlib.Path, list[str]]:
    """Write every output into a temporary folder, then move the files into place."""
    from rrr_sym import plots

    out = pathlib.Path(task["out"])
    out.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=".simulate-", dir=out))
    try:
        written = [p.name for p in plots.save_all(result, model, tmp, task["format"])]
        write_csv(tmp / "results.csv", result)
        np.savez(tmp / "results.npz", t=result.t, q=result.q, qd=result.qd, qdd=result.qdd, tau=result.tau,
                 tau_demand=result.tau_demand, q_des=result.q_des, qd_des=result.qd_des, qdd_des=result.qdd_des,
                 error=result.error)
        (tmp / "summary.json").write_text(json.dumps(summary(task, result), indent=2, sort_keys=True) + "\n")
        written += ["results.csv", "results.npz", "summary.json"]
        if task.get("animate"):
            plots.animate(result, model, tmp / "arm.gif")
            written.append("arm.gif")
        for name in written:
            (tmp / name).replace(out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if show:
        import matplotlib.pyplot as plt

        for name in plots.FIGURES:
            plots.figure(name, result, model)
        plt.show()
    return out, written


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
    args = parser().parse_args(argv)
    if not args.show:
        import matplotlib

        matplotlib.use("Agg")
    from rrr_sym.simulate import SimulationDiverged

    try:
        task = build_task(args)
        model, result = run(task)
    except SimulationDiverged as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except (TaskError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out, written = write_outputs(task, model, result, args.show)
    if not args.quiet:
        print(f"{model.name}: {task['controller']} over {result.t[-1]:g} s "
              f"({len(result.t) - 1} controller steps at {task['control_rate']:g} Hz)")
        print(metrics_table(result))
        print(f"wrote {', '.join(written)} to {out}/")
    return 0
