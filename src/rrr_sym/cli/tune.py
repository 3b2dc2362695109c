"""The command line of ``python -m rrr_sym.tune`` (console script ``rrr-tune``).

Exit codes: 0 done, 1 the optimisation failed (or a simulation diverged),
2 bad input (nothing was run), 130 interrupted (Ctrl-C stops IPOPT within an
iteration); in every case but 0 nothing is written to the output folder.
"""
from __future__ import annotations

import argparse
import math
import pathlib

import numpy as np

from .. import _files
from . import simulate as sim_cli
from . import task as tasks

COST = ("J = Ts sum_k [e^T Q e + ed^T R ed + (tau - tau_ff)^T W (tau - tau_ff)], e = q_d - q, ed = qd_d - qd, "
        "tau_ff the controller's torque with zero gains; mean (or worst) over the scenarios; subject to "
        "|tau_i| <= tau_max_i at every sample (aggregated per joint), bounds on Kp, Kd, optional Kd >= 2 zeta_min "
        "sqrt(Kp) and |e_i| <= e_max.")

FLAGS = ("robot", "controller", "duration", "scenarios", "objective", "kp_bounds", "kd_bounds", "zeta_min",
         "e_max", "weights", "parametrization", "max_iter", "out")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rrr_sym.tune",
        description="Optimise per-joint PD gains through the simulated closed loop with IPOPT and exact "
        "gradients, over a set of plant scenarios, under the torque limits. With no arguments: the "
        "simulate command's default task (3 s) over payloads 0, 0.25 and 0.5 kg, writing out/gains.toml "
        "(for simulate --gains), out/tune_summary.json and figures. " + COST,
        epilog="Exit codes: 0 done, 1 the optimisation failed, 2 bad input, 130 interrupted; nothing is written "
        "unless the run succeeds.",
    )
    p.add_argument("--config", type=pathlib.Path, metavar="TASK.toml",
                   help="a task file: the simulate keys plus the options below")
    tasks.add_flags(p, FLAGS)
    p.add_argument("--quiet", action="store_true", help="no IPOPT log, print nothing but errors")
    return p


def scenarios_of(task: dict):
    """The checked ``scenarios`` of a task as `rrr_sym.tune.Scenario` objects (offsets in rad, every joint)."""
    from rrr_sym.tune import Scenario

    n = task["n"]
    return [Scenario(spec, payload=v["payload"], mass_error=v["mass_error"],
                     offset=(math.radians(v["offset"]),) * n if v["offset"] else ())
            for spec, v in task["scenarios"]]


def build_task(args: argparse.Namespace) -> tuple[dict, dict]:
    task, where = tasks.resolve(tasks.TUNE, args.config, {name: getattr(args, name) for name in FLAGS})
    # the NLP's graph, its reverse-mode tape and the re-simulations hold a few runs per scenario
    sim_cli.check_work(task, where, runs=3 * len(task["scenarios"]))
    return task, where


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

    shown = {k: v for k, v in sorted(task.items()) if k != "n"}
    shown["scenarios"] = [spec for spec, _ in task["scenarios"]]
    return {
        "task": shown,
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


def run(task: dict, verbose: bool):
    from rrr_sym.tune import Weights, tune_gains

    model, _, _, trajectory, initial = sim_cli.setup(task)
    Q, R, W = task["weights"]
    result = tune_gains(
        model, trajectory, max_iter=task["max_iter"], verbose=verbose, controller=task["controller"],
        duration=task["duration"], control_rate=task["control_rate"], dt=task["dt"], scenarios=scenarios_of(task),
        weights=Weights.for_joints(model.n, Q, R, W), objective=task["objective"],
        kp_bounds=tuple(task["kp_bounds"]), kd_bounds=tuple(task["kd_bounds"]), zeta_min=task["zeta_min"],
        e_max=task["e_max"], parametrization=task["parametrization"], initial=initial, Ki=initial.Ki,
    )
    return model, result


def write_outputs(task: dict, result, interrupted=None) -> tuple[pathlib.Path, list[str]]:
    out = pathlib.Path(task["out"])
    with _files.staged_files(out, "tune") as tmp:
        (tmp / "gains.toml").write_text(tasks.format_gains(task["controller"], result.gains), encoding="utf-8")
        (tmp / "tune_summary.json").write_text(_files.to_json(summary(task, result)), encoding="utf-8")
        written = ["gains.toml", "tune_summary.json"] + figures(result, tmp)
        if interrupted is not None:
            tasks.checkpoint(interrupted)  # nothing is moved into place after a Ctrl-C
    return out, written


def main(argv=None) -> int:
    """Run the command line; returns the exit code (0, 1, 2 or 130; see the module docstring)."""
    def command(interrupted):
        args = parser().parse_args(argv)
        import matplotlib

        matplotlib.use("Agg")
        task, _ = build_task(args)
        model, result = run(task, verbose=not args.quiet)
        tasks.checkpoint(interrupted)
        out, written = write_outputs(task, result, interrupted)
        if not args.quiet:
            print(f"{model.name}: {task['controller']} gains tuned over {len(task['scenarios'])} scenarios "
                  f"({task['objective']} objective): IPOPT {result.status} in {result.iterations} iterations, "
                  f"{result.wall_time:.1f} s (compiling {result.compile_time:.1f} s)")
            print(f"objective: {result.initial_cost:.6g} (initial) -> {result.cost:.6g} (tuned)")
            print("Kp:", np.round(result.gains.Kp, 3).tolist(), " Kd:", np.round(result.gains.Kd, 3).tolist())
            print(f"wrote {', '.join(written)} to {out}/")

    return tasks.run_command(command)
