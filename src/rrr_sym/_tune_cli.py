"""The command line of ``python -m rrr_sym.tune`` (console script ``rrr-tune``)."""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import shutil
import sys
import tempfile

import numpy as np

from . import _simulate_cli as sim_cli

TUNE_DEFAULTS = {
    "duration": 3.0,
    "move_time": 3.0,
    "scenarios": ["payload=0", "payload=0.25", "payload=0.5"],
    "objective": "mean",
    "kp_bounds": [10.0, 2500.0],
    "kd_bounds": [1.0, 100.0],
    "zeta_min": None,
    "e_max": None,
    "max_iter": 100,
    "weights": [1.0, 0.0, 1e-2],
    "parametrization": "gains",
}

COST = ("J = Ts sum_k [e^T Q e + ed^T R ed + (tau - tau_ff)^T W (tau - tau_ff)], e = q_d - q, ed = qd_d - qd, "
        "tau_ff the controller's torque with zero gains; mean (or worst) over the scenarios; subject to "
        "|tau_i| <= tau_max_i at every sample (aggregated per joint), bounds on Kp, Kd, optional Kd >= 2 zeta_min "
        "sqrt(Kp) and |e_i| <= e_max.")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rrr_sym.tune",
        description="Optimise per-joint PD gains through the simulated closed loop with IPOPT and exact "
        "gradients, over a set of plant scenarios, under the torque limits. With no arguments: the "
        "simulate command's default task (3 s) over payloads 0, 0.25 and 0.5 kg, writing out/gains.toml "
        "(for simulate --gains), out/tune_summary.json and figures. " + COST,
    )
    p.add_argument("--robot")
    p.add_argument("--config", type=pathlib.Path, metavar="TASK.toml",
                   help="a task file: the simulate keys plus the options below")
    p.add_argument("--controller", choices=("ctc", "pdg", "pid"))
    p.add_argument("--duration", type=float, metavar="S", help="simulated time per scenario (s), default 3")
    p.add_argument("--scenarios", nargs="+", metavar="SPEC",
                   help="plant variants, each 'payload=KG,mass_error=E,offset=DEG' (any subset of the keys); "
                        "default: payload=0 payload=0.25 payload=0.5")
    p.add_argument("--objective", choices=("mean", "worst"), help="mean or worst case over the scenarios")
    p.add_argument("--kp-bounds", type=float, nargs=2, metavar=("LO", "HI"), help="bounds on Kp (default 10 2500)")
    p.add_argument("--kd-bounds", type=float, nargs=2, metavar=("LO", "HI"), help="bounds on Kd (default 1 100)")
    p.add_argument("--zeta-min", type=float, help="minimum damping ratio Kd / (2 sqrt(Kp))")
    p.add_argument("--e-max", type=float, metavar="RAD", help="maximum tracking error at every sample")
    p.add_argument("--weights", type=float, nargs=3, metavar=("Q", "R", "W"),
                   help="cost weights on e, ed and the feedback torque (default 1 0 0.01)")
    p.add_argument("--parametrization", choices=("gains", "natural"),
                   help="optimise Kp, Kd or natural frequency and damping ratio")
    p.add_argument("--max-iter", type=int, help="IPOPT's iteration limit (default 100)")
    p.add_argument("--out", type=pathlib.Path, metavar="DIR", help="output folder (default ./out)")
    p.add_argument("--quiet", action="store_true", help="no IPOPT log, print nothing but errors")
    return p


def parse_scenario(spec: str, n: int):
    from .tune import Scenario

    values = {"payload": 0.0, "mass_error": 0.0, "offset": 0.0}
    for item in filter(None, spec.split(",")):
        key, sep, value = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or key not in values:
            raise sim_cli.TaskError(f"scenario {spec!r}: expected key=value with keys payload, mass_error, offset")
        try:
            values[key] = float(value)
        except ValueError:
            raise sim_cli.TaskError(f"scenario {spec!r}: {key} must be a number, got {value!r}") from None
    if values["payload"] < 0 or values["mass_error"] <= -1:
        raise sim_cli.TaskError(f"scenario {spec!r}: expected payload >= 0 and mass_error > -1")
    offset = (math.radians(values["offset"]),) * n if values["offset"] else ()
    return Scenario(spec, payload=values["payload"], mass_error=values["mass_error"], offset=offset)


def build_task(args):
    task = dict(sim_cli.DEFAULTS)
    task.update(TUNE_DEFAULTS)
    if args.config is not None:
        data = sim_cli.read_task_with(args.config, set(TUNE_DEFAULTS))
        task.update(data)
    for key, value in vars(args).items():
        if key in ("config", "quiet") or value is None:
            continue
        task[key] = value
    return task


def write_gains(path: pathlib.Path, kind: str, gains) -> None:
    fmt = lambda v: "[" + ", ".join(repr(float(x)) for x in v) + "]"  # noqa: E731
    path.write_text(
        "# written by python -m rrr_sym.tune; read by python -m rrr_sym.simulate --gains\n"
        f'[gains]\ncontroller = "{kind}"\nKp = {fmt(gains.Kp)}\nKd = {fmt(gains.Kd)}\nKi = {fmt(gains.Ki)}\n',
        encoding="utf-8",
    )


def figures(result, out: pathlib.Path):
    import matplotlib.pyplot as plt

    S = len(result.scenarios)
    paths = []
    for name, field, unit in (("tune_error", "error", "rad"), ("tune_torque", "tau", "N m")):
        fig, axes = plt.subplots(S, 2, figsize=(10, 2.4 * S + 0.6), sharex=True, squeeze=False)
        fig.suptitle(f"{'Tracking error' if field == 'error' else 'Torque'} per scenario: initial vs tuned gains")
        for s, scenario in enumerate(result.scenarios):
            for c, (label, runs) in enumerate((("initial", result.before), ("tuned", result.after))):
                ax = axes[s, c]
                run = runs[s]
                values = getattr(run, field)
                for j in range(values.shape[1]):
                    ax.plot(run.t, values[:, j], color=f"C{j}", label=f"joint {j + 1}")
                    if field == "tau":
                        ax.axhline(run.tau_max[j], color=f"C{j}", ls="--", lw=0.7)
                        ax.axhline(-run.tau_max[j], color=f"C{j}", ls="--", lw=0.7)
                ax.set_title(f"{scenario.name}: {label}", fontsize="small")
                ax.set_ylabel(unit)
                ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize="x-small")
        for ax in axes[-1]:
            ax.set_xlabel("time (s)")
        fig.tight_layout()
        fig.savefig(out / f"{name}.png", dpi=110)
        plt.close(fig)
        paths.append(f"{name}.png")
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.semilogy(result.cost_history, "o-")
    ax.set_xlabel("IPOPT iteration")
    ax.set_ylabel("objective (1 = initial gains)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "tune_cost.png", dpi=110)
    plt.close(fig)
    paths.append("tune_cost.png")
    return paths


def summary(task, result) -> dict:
    def per_scenario(runs, costs):
        return [{"scenario": s.name, "cost": c, **r.metrics()} for s, r, c in zip(result.scenarios, runs, costs)]

    return {
        "task": {k: (str(v) if isinstance(v, pathlib.Path) else v) for k, v in sorted(task.items())},
        "ipopt_status": result.status,
        "iterations": result.iterations,
        "wall_time_s": result.wall_time,
        "compile_time_s": result.compile_time,
        "objective": task["objective"],
        "initial": {"Kp": result.initial.Kp.tolist(), "Kd": result.initial.Kd.tolist(), "cost": result.initial_cost,
                    "scenarios": per_scenario(result.before, result.initial_scenario_costs)},
        "optimal": {"Kp": result.gains.Kp.tolist(), "Kd": result.gains.Kd.tolist(), "cost": result.cost,
                    "scenarios": per_scenario(result.after, result.scenario_costs)},
        "cost_history": result.cost_history,
        "warning": result.warning,
    }


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    from .tune import OptimizationFailed, Weights, tune_gains

    try:
        task = build_task(args)
        model, _, _, trajectory, initial = sim_cli.setup(task)
        n = model.n
        scenarios = [parse_scenario(spec, n) for spec in task["scenarios"]]
        if not isinstance(task["max_iter"], int) or task["max_iter"] < 1:
            raise sim_cli.TaskError(f"max-iter must be a positive integer, got {task['max_iter']!r}")
        Q, R, W = task["weights"]
        result = tune_gains(
            model, trajectory, max_iter=task["max_iter"], verbose=not args.quiet, kind=task["controller"],
            duration=task["duration"], control_rate=task["control_rate"], dt=task["dt"], scenarios=scenarios,
            weights=Weights.for_joints(n, Q, R, W), objective=task["objective"],
            kp_bounds=tuple(task["kp_bounds"]), kd_bounds=tuple(task["kd_bounds"]), zeta_min=task["zeta_min"],
            e_max=task["e_max"], parametrization=task["parametrization"], initial=initial,
        )
    except OptimizationFailed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except (sim_cli.TaskError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = pathlib.Path(task["out"])
    out.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=".tune-", dir=out))
    try:
        write_gains(tmp / "gains.toml", task["controller"], result.gains)
        (tmp / "tune_summary.json").write_text(json.dumps(summary(task, result), indent=2, sort_keys=True) + "\n")
        written = ["gains.toml", "tune_summary.json"] + figures(result, tmp)
        for name in written:
            (tmp / name).replace(out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if not args.quiet:
        print(f"{model.name}: {task['controller']} gains tuned over {len(scenarios)} scenarios "
              f"({task['objective']} objective): IPOPT {result.status} in {result.iterations} iterations, "
              f"{result.wall_time:.1f} s (compiling {result.compile_time:.1f} s)")
        print(f"objective: {result.initial_cost:.6g} (initial) -> {result.cost:.6g} (tuned)")
        print("Kp:", np.round(result.gains.Kp, 3).tolist(), " Kd:", np.round(result.gains.Kd, 3).tolist())
        print(f"wrote {', '.join(written)} to {out}/")
    return 0
