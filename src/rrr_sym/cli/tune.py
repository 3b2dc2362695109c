"""The command line of ``python -m rrr_sym.tune`` (console script ``rrr-tune``).

Exit codes: 0 done, 1 the optimisation failed (or a simulation diverged),
2 bad input (nothing was run), 130 interrupted (Ctrl-C stops IPOPT within an
iteration), 143 terminated (SIGTERM); in every case but 0 nothing is written to the
output folder (and a folder this run created is removed again).
"""
from __future__ import annotations

import argparse
import pathlib

import numpy as np

from .. import plots
from .._core import files
from .._core.text import text_table
from ..simulate import estimate_memory as result_bytes
from ..simulate import memory_limit
from ..tune import (STABILITY_MARGIN, TUNED_CONTROLLERS, ReferenceBeyondTorque, Scenario, UnstableInitialGains, Weights,
                    tune_gains)
from ..task import TUNE, TaskError, flag_of, format_gains, input_units, resolve, scenario_offsets, setup
from ._flags import add_flags, in_flags
from .._core.signals import Stop
from ._process import run_command, staged_outputs

COST = ("J = Ts sum_k [e^T Q e + ed^T R ed + (tau - tau_ff)^T W (tau - tau_ff)], e = q_d - q, ed = qd_d - qd, "
        "tau_ff the controller's torque with zero gains; mean (or worst) over the scenarios; subject to "
        "|tau_i| <= tau_max_i at every sample (aggregated per joint), bounds on Kp, Kd, a damping floor (every "
        "joint's damping ratio >= --zeta-min, 0.5 by default), optional |e_i| <= e_max_i, and Kd and Kp inside half "
        "their discrete-time stability bounds (Kd Ts (M^-1)_jj < 2, Kp Ts < 2 Kd). A reference some scenario cannot "
        "follow within tau_max is refused before any work; a tuned error larger than the initial one is a warning.")

FLAGS = ("robot", "q0", "qf", "angles", "start", "target", "plan", "controller", "kp", "kd", "ki", "gains", "controller_params",
         "duration",
         "scenarios", "objective", "kp_bounds", "kd_bounds", "zeta_min", "e_max", "weights", "parametrization",
         "schedule", "smoothness", "max_iter", "out")

#: The library's arguments that the messages (errors, warnings, notes) spell as this command's flags.
ARGUMENTS = ("zeta_min", "kp_bounds", "kd_bounds", "e_max", "max_iter", "parametrization")

#: More scenarios than this is refused: the NLP holds one copy of the closed loop per scenario.
MAX_SCENARIOS = 50
#: More integration steps over all scenarios than this is refused: IPOPT simulates them all, with their
#: reverse-mode tape, at every iteration (the default task has 9000).
MAX_STEPS = 2e5
#: Bytes the NLP's reverse-mode tape holds per integration step, per joint and scenario (measured on the RRR
#: arm: about 1.1 kB per step for 3 joints), with a margin.
TAPE_BYTES_PER_STEP = 500


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rrr_sym.tune",
        description="Optimise per-joint PD gains through the simulated closed loop with IPOPT and exact "
        "gradients, over a set of plant scenarios, under the torque limits. With no arguments: the "
        "simulate command's default task (3 s) over payloads 0, 0.25 and 0.5 kg, writing out/gains.toml "
        "(for simulate --gains), out/tune_summary.json and figures. " + COST,
        epilog="A --config task file takes the keys of the options above and the move keys of simulate (q0, qf, "
        "angles, start, target, shoulder, elbow, trajectory, move_time, dt, control_rate, kp, kd, ki, gains: the "
        "initial gains); simulate's other keys (payload, model_error, noise, seed, limits, backend, record_every, "
        "format, animate) are refused, since the tuner would ignore them: its scenarios set the plant. At most "
        f"{MAX_SCENARIOS} scenarios and {MAX_STEPS:.0e} integration steps (duration / dt) over all scenarios. "
        "Exit codes: 0 done, 1 the optimisation failed, 2 bad input, 130 interrupted, 143 terminated; nothing is "
        "written unless the run succeeds.",
    )
    p.add_argument("--config", type=pathlib.Path, metavar="TASK.toml",
                   help="a task file: keys as the options (see below)")
    add_flags(p, FLAGS)
    p.add_argument("--quiet", action="store_true", help="no IPOPT log, print nothing but errors")
    return p


def scenarios_of(task: dict, units):
    """The checked ``scenarios`` of a task as `rrr_sym.tune.Scenario` objects.

    The offsets per joint in SI (`rrr_sym.task.scenario_offsets`): ``offset`` on the revolute joints in
    the task's ``angles``, ``offset_m`` on the prismatic joints in m; ``units`` is the robot's `JointUnits`.
    """
    out = []
    for spec, v in task["scenarios"]:
        offset = scenario_offsets(v, units)
        out.append(Scenario(spec, payload=v["payload"], mass_error=v["mass_error"],
                            offset=tuple(offset) if offset.any() else ()))
    return out


def build_task(args: argparse.Namespace) -> tuple[dict, dict]:
    task, where = resolve(TUNE, args.config, {name: getattr(args, name) for name in FLAGS},
                                "python -m rrr_sym.tune")
    if task["controller"] not in TUNED_CONTROLLERS:  # smc: the only built-in controller the tuner leaves alone
        tuned = ", ".join(TUNED_CONTROLLERS[:-1]) + f" or {TUNED_CONTROLLERS[-1]}"
        raise TaskError(f"{where['controller']}: smc is not tuned (its switching term K sat(s / phi) makes the cost "
                        f"kinked in the gains, and IPOPT does not converge on it); tune {tuned}, or "
                        "give smc's --kp/--kd to python -m rrr_sym.simulate")
    check_work(task, where)
    return task, where


def estimate_memory(n: int, scenarios: int, duration: float, control_rate: float, dt: float) -> int:
    """Bytes a tuning run holds at its peak: the NLP's tape over every integration step of every scenario,
    and the results of the two re-simulations (initial and tuned gains) of each scenario."""
    steps = duration / dt
    per_scenario = steps * TAPE_BYTES_PER_STEP * n + 2 * result_bytes(n, duration, control_rate, noise=False)
    return int(scenarios * per_scenario)


def check_work(task: dict, where) -> None:
    """Refuse, before anything is built, a tuning task beyond the limits on scenarios, steps and memory, or a
    schedule with segments that hold no controller sample, or a smoothness without a schedule."""
    K = task["schedule"]
    samples = int(round(task["duration"] * task["control_rate"])) + 1
    if K > samples:
        raise TaskError(f"{where.blame('schedule', 'duration')}: a schedule of {K} segments over "
                              f"{samples} controller samples ({task['duration']:g} s at {task['control_rate']:g} Hz) "
                              f"leaves segments without a sample; give at most {samples} segments, or a longer "
                              f"duration")
    if K == 1 and not where.is_default("smoothness"):
        raise TaskError(f"{where['smoothness']}: a smoothness weight penalises steps between the segments of "
                              f"a schedule, and {where['schedule']} gives constant gains (one segment); give "
                              f"--schedule K with K > 1 (task key schedule), or drop the smoothness")
    S = len(task["scenarios"])
    if S > MAX_SCENARIOS:
        raise TaskError(f"{where['scenarios']}: {S} scenarios, more than the limit of {MAX_SCENARIOS} "
                              f"(the optimisation holds a copy of the closed loop for each); give fewer")
    steps = task["duration"] / task["dt"]
    way_out = "use a shorter duration, fewer scenarios, or a larger dt (task-file keys dt and control_rate)"
    if S * steps > MAX_STEPS:
        raise TaskError(f"{where.blame('duration', 'dt', 'scenarios')}: {S} scenario(s) x {steps:.3g} "
                              f"integration steps (duration / dt) = {S * steps:.3g} steps to simulate at every "
                              f"IPOPT iteration, more than the limit of {MAX_STEPS:.0e}; {way_out}")
    need = estimate_memory(task["n"], S, task["duration"], task["control_rate"], task["dt"])
    limit = memory_limit()
    if need > limit:
        raise TaskError(f"{where.blame('duration', 'dt', 'scenarios')}: the optimisation would take about "
                              f"{need / 2**30:.3g} GiB ({S} scenario(s) x {steps:.3g} integration steps), more "
                              f"than the limit of {limit / 2**30:.3g} GiB; {way_out}")


def figures(result, out: pathlib.Path, units="deg"):
    """`rrr_sym.plots.tune_figures`: the before/after figures and the cost history; returns the file names."""
    return plots.tune_figures(result, out, units=units)


#: The units of Kp, Kd, Ki by controller: computed torque's outer loop is on accelerations; PD + gravity and
#: PID feed back torques (N m per rad on revolute joints, N per m on prismatic ones).
GAIN_UNITS = {"ctc": ("1/s^2", "1/s", "1/s^3"), "pdg": ("N m/rad or N/m", "N m s/rad or N s/m", ""),
              "pid": ("N m/rad or N/m", "N m s/rad or N s/m", "N m/(rad s) or N/(m s)"),
              "adaptive": ("N m/rad or N/m", "N m s/rad or N s/m", "")}

#: Per gain of `rrr_sym.tune.GainOnBound`, the flag that sets its bounds.
BOUND_FLAGS = {"Kp": "--kp-bounds", "Kd": "--kd-bounds", "omega": "--kp-bounds", "zeta": "--zeta-min"}


def bound_message(hit, task) -> str:
    """What a gain on its bound means and which flag (task key) moves the bound, in one sentence."""
    where = "beyond" if hit.side == "upper" else "below"
    segment = f" (segment {hit.segment})" if getattr(hit, "segment", 0) else ""
    name = {"Kp": "Kp", "Kd": "Kd", "omega": "omega = sqrt(Kp)",
            "zeta": "the damping ratio" if task.get("zeta_min") else "Kd / (2 sqrt(Kp))"}
    if getattr(hit, "reason", "bounds") == "stability":
        m = STABILITY_MARGIN
        rule = f"Kd Ts (M^-1)_jj <= {m:g} x 2" if hit.gain == "Kd" else f"Kp Ts <= {m:g} x 2 Kd"
        return (f"{name[hit.gain]} of joint {hit.joint}{segment} ended on its discrete-time stability cap {hit.bound:.4g} "
                f"({rule}): widening the bounds does not move it; a higher control rate (task key control_rate) "
                f"does")
    head = f"{name[hit.gain]} of joint {hit.joint}{segment} ended on its {hit.side} bound {hit.bound:g}"
    if hit.gain in ("Kp", "Kd", "omega"):
        flag = BOUND_FLAGS[hit.gain]
        return f"{head}: the optimum may lie {where}; widen {flag} (task key {flag[2:].replace('-', '_')})"
    if hit.side == "upper":     # the natural parametrization's fixed upper bound on zeta
        return f"{head}, fixed in --parametrization natural: the optimum may be more damped; use --parametrization gains"
    if task.get("zeta_min"):
        return f"{head}: the optimum may be less damped; lower --zeta-min (task key zeta_min; 0: no floor)"
    return (f"{head}, fixed in --parametrization natural: the optimum may be less damped; use --parametrization "
            f"gains")


def _ratio(before: float, after: float) -> str:
    if before == after:
        return "unchanged"
    if after > 0 and before > 0:
        return f"{before / after:.3g}x lower" if after < before else f"{after / before:.3g}x higher"
    return ""


def report(task, result) -> list:
    """The lines the command prints after IPOPT's log: what improved, by how much, and what the gains cannot do."""
    S, objective = len(result.scenarios), task["objective"]
    over = f"{objective} over {S} scenario{'s' if S > 1 else ''}"
    change = (result.cost - result.initial_cost) / result.initial_cost * 100
    # enough digits that a small change does not read as 0 (-0.02 %, not -0.0 %)
    shown = f"{change:+.1f}" if abs(change) >= 1 or change == 0 else f"{change:+.2g}"
    ipopt = ("IPOPT's objective is J plus the schedule's smoothness penalty" if result.smoothness > 0
             else "IPOPT's objective")
    lines = [f"objective J ({over}; {ipopt}): {result.initial_cost:.6g} (initial) -> {result.cost:.6g} "
             f"(tuned), {shown} %"]

    def arrow(a, b):
        return f"{a:.4g} -> {b:.4g}"

    units = task.get("units") or task.get("angles", "deg")
    comparison = result.comparison(units)
    lines += headline(comparison, result)

    rows = [["J split into its terms", "error Q e^2", "rate R ed^2", "torque W (tau-tau_ff)^2", "total",
             "torque at perfect tracking"]]
    for sc, b, a, floor in zip(result.scenarios, result.initial_scenario_terms, result.scenario_terms,
                               result.scenario_torque_at_perfect_tracking):
        rows.append([sc.name, arrow(b.error, a.error), arrow(b.rate, a.rate), arrow(b.torque, a.torque),
                     arrow(b.total, a.total), f"{floor:.4g}"])
    if S > 1:
        b, a = result.initial_terms, result.terms
        rows.append([objective, arrow(b.error, a.error), arrow(b.rate, a.rate), arrow(b.torque, a.torque),
                     arrow(b.total, a.total), f"{result.torque_at_perfect_tracking:.4g}"])
    lines += text_table(rows, indent="  ")
    b, a = result.initial_terms, result.terms
    said = f"the error term fell {_ratio(b.error, a.error)} ({arrow(b.error, a.error)})" \
        if a.error < b.error else f"the error term went {arrow(b.error, a.error)}"
    what = {"ctc": "the torque the controller's model lacks (payload, mass error)",
            "pdg": "the arm's inertial and Coriolis torque along the move, and what the model's gravity lacks",
            "pid": "the arm's whole inverse dynamics along the move (PID has no model)",
            "adaptive": "the torque the controller's starting model lacks (payload, mass error), until the "
                        "adaptation has learnt it"}[task["controller"]]
    T = result.torque_at_perfect_tracking
    if T > 0:
        share = T / result.cost * 100 if result.cost > 0 else 0.0
        lines.append(f"torque at perfect tracking = the torque term if the arm followed the reference exactly: the "
                     f"feedback would supply {what}. Here {T:.4g} ({share:.0f} % of the tuned J), a reference "
                     f"point, not a lower bound: tracking a little worse can cost less torque; {said}.")
        if share > 50 and task["controller"] != "adaptive":  # adaptation learns that torque: J ends far below
            lines.append("  most of J is this torque: to weigh tracking more, lower W (the third value "
                         "of --weights Q R W, task key weights)")
    else:
        lines.append(f"torque at perfect tracking 0: the plant is the controller's model in every scenario; {said}.")
    lines += [f"{in_flags(c.message, ARGUMENTS)} (the search started there)" for c in result.clipped]
    lines += [f"Kd of joint {j} capped at {cap:.4g} by the discrete-time stability bound at "
              f"{result.control_rate:.4g} Hz ({STABILITY_MARGIN:g} x 2 / (Ts max (M^-1)_jj))"
              for j, cap in result.stability_capped(task["kd_bounds"])]
    if result.on_bounds:
        lines.append("gains on a bound:")
        lines += [f"  {bound_message(hit, task)}" for hit in result.on_bounds]
    else:
        lines.append("no gain ended on a bound")
    n = len(comparison[0]["units"]["error"])
    cells = [["initial -> tuned gains"] + [f"joint {j + 1}" for j in range(n)]]
    for row in comparison:
        cells.append([row["scenario"]] + [""] * n)
        for key, label, unit in (("rms_error", "rms error", "error"), ("max_error", "max |error|", "error"),
                                 ("peak_tau", "peak |tau|", "torque")):
            cells.append([f"  {label}"] + [f"{arrow(row[key]['before'][j], row[key]['after'][j])} "
                                            f"{row['units'][unit][j]}" for j in range(n)])
    lines += text_table(cells, indent="  ")
    return lines


def headline(comparison, result) -> list:
    """The max |error| of every scenario and joint, initial -> tuned with the change, rows marked where it grew;
    and the damping ratios against their floor."""
    n = len(comparison[0]["units"]["error"])
    grew = {(g.scenario, g.joint) for g in result.error_growth if g.metric == "max_error"}
    cells = [["max |error|, initial -> tuned"] + [f"joint {j + 1}" for j in range(n)]]
    for row in comparison:
        before, after, unit = row["max_error"]["before"], row["max_error"]["after"], row["units"]["error"]
        cells.append([f"  {row['scenario']}"] + [
            f"{before[j]:.4g} -> {after[j]:.4g} {unit[j]} ({(after[j] / before[j] - 1) * 100:+.0f} %"
            f"{', grew' if (row['scenario'], j + 1) in grew else ''})" if before[j] > 0 else
            f"{before[j]:.4g} -> {after[j]:.4g} {unit[j]}" for j in range(n)])
    lines = text_table(cells)
    if result.damping is not None:
        floor = (f"floor {result.zeta_min:g} (--zeta-min)" if result.zeta_min else "no floor (--zeta-min 0)")
        lines.append("damping ratio per joint (least damped scenario), initial -> tuned: " + ", ".join(
            f"joint {j + 1} {a:.3g} -> {b:.3g}" for j, (a, b) in enumerate(zip(result.initial_damping,
                                                                                  result.damping)))
            + f"; {floor}")
    return lines


def summary(task, result) -> dict:
    def per_scenario(runs, costs, terms):
        return [{"scenario": s.name, "cost": c, "terms": t.to_dict(), "torque_at_perfect_tracking": floor,
                 **r.metrics()}
                for s, r, c, t, floor in zip(result.scenarios, runs, costs, terms,
                                             result.scenario_torque_at_perfect_tracking)]

    shown = {k: v for k, v in sorted(task.items()) if k != "n"}
    shown["scenarios"] = [spec for spec, _ in task["scenarios"]]
    return {
        "task": shown,
        "ipopt_status": result.status,
        "iterations": result.iterations,
        "wall_time_s": result.wall_time,
        "compile_time_s": result.compile_time,
        "compile_note": result.compile_note,
        "loop_runs": result.evaluations,
        "objective": task["objective"],
        "initial": {"Kp": result.initial.Kp.tolist(), "Kd": result.initial.Kd.tolist(),
                    "Ki": result.initial.Ki.tolist(), "cost": result.initial_cost,
                    "terms": result.initial_terms.to_dict(),
                    "scenarios": per_scenario(result.before, result.initial_scenario_costs,
                                              result.initial_scenario_terms)},
        "optimal": {"Kp": result.gains.Kp.tolist(), "Kd": result.gains.Kd.tolist(), "Ki": result.gains.Ki.tolist(),
                    **({"starts": result.gains.starts.tolist()} if hasattr(result.gains, "starts") else {}),
                    "cost": result.cost, "terms": result.terms.to_dict(),
                    "scenarios": per_scenario(result.after, result.scenario_costs, result.scenario_terms)},
        "torque_at_perfect_tracking": result.torque_at_perfect_tracking,
        "initial_clipped": [c.to_dict() for c in result.clipped],
        "kd_stability_caps": [{"joint": j, "Kd_max": cap, "control_rate": result.control_rate,
                               "message": f"Kd of joint {j} capped at {cap:.4g} by the discrete-time stability "
                                          f"bound at {result.control_rate:.4g} Hz"}
                              for j, cap in result.stability_capped(task["kd_bounds"])],
        "on_bounds": [dict(hit.to_dict(), message=bound_message(hit, task)) for hit in result.on_bounds],
        "comparison": result.comparison(task.get("units") or task.get("angles", "deg")),
        "error_growth": [g.to_dict() for g in result.error_growth],
        "damping": {"zeta_min": result.zeta_min, "initial": result.initial_damping.tolist(),
                    "tuned": result.damping.tolist()},
        "cost_history": result.cost_history,
        "notes": {
            "cost": "J = error + rate + torque (terms); mean or worst over the scenarios, from re-simulation with "
                    "saturation on; metrics per scenario in SI (rad or m, N m or N)",
            "cost_history": "IPOPT's objective per iteration: the same J, in the NLP's loop without saturation",
            "torque_at_perfect_tracking": "the torque term if the arm followed the reference exactly (ctc: the "
                                          "torque the model lacks; pdg: inertial and Coriolis torque too; pid: "
                                          "the whole inverse dynamics); a reference point, not a lower bound",
            "initial": "the start of the search: the initial gains clipped into the bounds (initial_clipped)",
            "comparison": "rms_error, max_error, peak_tau per joint in the units listed (before: initial gains, "
                          "after: tuned)",
            "error_growth": "every scenario, joint and error metric the tuned gains made larger (SI: rad or m)",
            "damping": "per joint, the damping ratio Kd sqrt(g) / (2 sqrt(Kp)) at the least damped sample of every "
                       "scenario (g: the joint's entry of M^-1 M^ for ctc, M^-1 for pdg and pid; adaptive: "
                       "(Lambda + g Kd) / (2 sqrt(g Kp)))",
        },
        "warning": result.warning,
    }


def run(task: dict, verbose: bool, where=None):
    model, _, controller_model, trajectory, initial = setup(task, where)
    units = input_units(task, model)
    Q, R, W = task["weights"]
    e_max = None if task["e_max"] is None else units.to_si("position", task["e_max"])
    try:
        result = tune_gains(
            model, trajectory, max_iter=task["max_iter"], verbose=verbose, controller=task["controller"],
            duration=task["duration"], control_rate=task["control_rate"], dt=task["dt"],
            scenarios=scenarios_of(task, units), weights=Weights.for_joints(model.n, Q, R, W),
            objective=task["objective"], kp_bounds=tuple(task["kp_bounds"]), kd_bounds=tuple(task["kd_bounds"]),
            zeta_min=task["zeta_min"], e_max=e_max, parametrization=task["parametrization"], initial=initial,
            Ki=initial.Ki, controller_model=controller_model, schedule=task["schedule"],
            smoothness=task["smoothness"],
        )
    except UnstableInitialGains as exc:
        raise TaskError(unstable_message(exc, task, where)) from None
    except ReferenceBeyondTorque as exc:
        raise TaskError(torque_message(exc, task)) from None
    return model, result


def torque_message(exc, task) -> str:
    """The refusal of a reference beyond tau_max, with what to change on the command line."""
    scenarios = "--scenarios, task key scenarios"
    if exc.gravity:
        return (f"{exc.finding}; tune over lighter scenarios ({scenarios}), or use a robot with a larger tau_max")
    worst = max(float(u.max()) for _, u in exc.used)
    if task.get("plan"):
        slower = (f"a slower plan: python -m rrr_sym.plan with a larger --torque-margin (the fraction of tau_max "
                  f"it keeps free, 0.05 by default; the heaviest scenario needs up to {worst:.3g} times tau_max) or "
                  f"--objective effort with a longer --duration")
    else:
        slower = "a slower move (a longer --move-time)"
    return f"{exc.finding}; give {slower}, or fewer or lighter scenarios ({scenarios})"


def unstable_message(exc, task, where=None) -> str:
    """The refusal of unstable initial gains, naming where they came from and what to give instead."""
    finding = exc.findings[0]
    name = finding.gain.lower()
    source = where[name] if where is not None else flag_of(name)
    gains = exc.gains
    largest = (f"{finding.gain} below {finding.largest:.4g} for joint {finding.joint + 1}"
               if np.isfinite(finding.largest) else "smaller gains or a higher control rate")
    return (f"{source}: the initial gains Kp {_values(gains.Kp)}, Kd {_values(gains.Kd)} of {task['controller']} "
            f"make the sampled loop unstable, so the tuning would start from a chattering loop: "
            f"{finding.message}; give --kp/--kd (task keys kp, kd) with {largest}")


def _values(values) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"


def write_outputs(task: dict, result, stop: Stop) -> tuple[pathlib.Path, list[str]]:
    out = pathlib.Path(task["out"])
    with staged_outputs(out, "tune", stop) as tmp:
        (tmp / "gains.toml").write_text(format_gains(task["controller"], result.gains), encoding="utf-8")
        (tmp / "tune_summary.json").write_text(files.to_json(summary(task, result)), encoding="utf-8")
        shown = task.get("units") or task.get("angles", "deg")  # the revolute unit of the input (--rad)
        written = ["gains.toml", "tune_summary.json"] + figures(result, tmp, shown)
    return out, written


def main(argv=None) -> int:
    """Run the command line; returns the exit code (0, 1, 2, 130 or 143; see the module docstring)."""
    def command(stop):
        args = parser().parse_args(argv)
        import matplotlib

        matplotlib.use("Agg")
        task, where = build_task(args)
        model, result = run(task, verbose=not args.quiet, where=where)
        stop.check()
        out, written = write_outputs(task, result, stop)
        if not args.quiet:
            print(f"{model.name}: {task['controller']} gains tuned over {len(task['scenarios'])} scenarios "
                  f"({task['objective']} objective): IPOPT {result.status} in {result.iterations} iterations, "
                  f"{result.wall_time:.1f} s ("
                  + (f"of which {result.compile_note}" if result.compile_note else "the tuning problem was compiled "
                     "before: nothing compiled") + ")")
            print("\n".join(report(task, result)))
            gains = result.gains
            kp, kd, ki = GAIN_UNITS[task["controller"]]
            print(f"tuned Kp [{kp}]:", np.round(gains.Kp, 3).tolist(), f" Kd [{kd}]:", np.round(gains.Kd, 3).tolist(),
                  *((f"  Ki (held) [{ki}]:", np.round(gains.Ki, 3).tolist()) if gains.Ki.any() else ()))
            if hasattr(gains, "starts"):
                print(f"a schedule of {len(gains.starts)} segments (a row of Kp and Kd each) starting at",
                      np.round(gains.starts, 4).tolist(), "s; smoothness weight", result.smoothness)
            print(f"wrote {', '.join(written)} to {out}/")

    return run_command(command, ARGUMENTS)
