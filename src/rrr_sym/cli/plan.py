"""The command line of ``python -m rrr_sym.plan`` (console script ``rrr-plan``).

Exit codes: 0 done, 1 the planning failed, 2 bad input (nothing was run),
130 interrupted (Ctrl-C stops IPOPT within an iteration), 143 terminated
(SIGTERM); in every case but 0 nothing is written to the output folder (and
a folder this run created is removed again).
"""
from __future__ import annotations

import argparse
import pathlib

import numpy as np

from .. import _files
from . import task as tasks
from .task import KEYS, PLAN_KEYS, TaskError, Where

FLAGS = ("robot", "q0", "qf", "angles", "via", "start", "target", "shoulder", "elbow", "objective", "intervals",
         "duration", "effort_weights", "time_weight", "torque_margin", "velocity_margin", "path", "grid", "max_iter",
         "out", "format")
#: The keys of a plan task, and their defaults.
PLAN = {name: (PLAN_KEYS.get(name) or KEYS[name]).default for name in FLAGS}
COMMAND = "python -m rrr_sym.plan"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=COMMAND,
        description="Plan a rest-to-rest motion of a robot arm within its joint position, velocity and torque "
        "limits, with its generated dynamics: the shortest (--objective time), the least effort over a given "
        "--duration, or a mix; or, with --path, time a fixed path (the joint-space line or the tool's straight "
        "line) as fast as the torque limits allow. With no arguments: the seed arm rrr from (0, 20, -40) deg to "
        "(90, 60, -30) deg in minimum time, 100 intervals, writing out/plan.npz (for simulate --plan and tune "
        "--plan), out/plan.png and out/plan_summary.json.",
        epilog="Units: joint positions (--q0, --qf, --via) are in deg for revolute joints (rad with --rad) and in m "
        "for prismatic joints; --start/--target (tool points, m) only with --path line. The plan keeps "
        "(1 - --torque-margin) tau_max and (1 - --velocity-margin) qd_max, room for the closed loop that follows it, "
        "and checks its limits at 1 kHz afterwards with the model's inverse dynamics (plan_summary.json: ratios). "
        "A --config task file takes the keys of the options (with _ for -; via as a list of poses). Exit codes: 0 "
        "done, 1 the planning failed, 2 bad input, 130 interrupted, 143 terminated; nothing is written unless the "
        "run succeeds.",
    )
    p.add_argument("--config", "--task", dest="config", type=pathlib.Path, metavar="TASK.toml",
                   help="a task file: keys as the options")
    tasks.add_flags(p, FLAGS, PLAN_KEYS)
    p.add_argument("--quiet", action="store_true", help="no IPOPT log, print nothing but errors")
    return p


def _key(name):
    return PLAN_KEYS.get(name) or KEYS[name]


def build_task(args: argparse.Namespace) -> tuple[dict, Where]:
    """The checked task (defaults, then the task file, then the flags) and where each value came from."""
    flags = {name: getattr(args, name) for name in FLAGS}
    raw = {name: (value, f"{tasks.flag_of(name)} (default)", False) for name, value in PLAN.items()}
    raw["angles"] = (PLAN["angles"], "--rad not given (default)", False)
    if args.config is not None:
        for name, (value, where) in tasks.read_task_file(args.config, set(PLAN), COMMAND).items():
            raw[name] = (value, where, False)
    for name, value in flags.items():
        if value is not None:
            const = name == "angles"
            raw[name] = (value, "--rad" if const else tasks.flag_of(name), not const)
    where = Where((name, w) for name, (_, w, _) in raw.items())
    task = {}
    value, w, from_flag = raw["robot"]
    task["robot"] = tasks.check_value(KEYS["robot"], value, w, None, from_flag)
    manifest = tasks.robot_manifest(task["robot"], w)
    n = int(manifest["n"])
    for name in FLAGS:
        if name in ("robot", "q0", "qf", "via"):
            continue
        value, w, from_flag = raw[name]
        task[name] = None if value is None else tasks.check_value(_key(name), value, w, n, from_flag)
    from ..units import JointUnits
    from types import SimpleNamespace

    units = JointUnits(SimpleNamespace(manifest=manifest), angles=task["angles"])
    points = [name for name in ("start", "target") if task[name] is not None]
    if points and task["path"] != "line":
        raise TaskError(f"{where[points[0]]}: tool points are for --path line (the tool's straight line); give the "
                        "free motion's poses as --q0/--qf")
    if len(points) == 1:
        raise TaskError(f"{where[points[0]]}: give both --start and --target (tool points in m), or neither")
    for name in ("shoulder", "elbow"):
        if not where.is_default(name) and not points:
            raise TaskError(f"{where[name]}: the IK branch is for --start/--target with --path line; leave out "
                            f"--{name}")
    given = [name for name in ("q0", "qf") if not where.is_default(name)]
    if points and given:
        raise TaskError(f"{where[given[0]]}: give the line either as tool points (start, target) or as poses "
                        f"(q0, qf), not both; {where.blame('start', 'target')} given too")
    default = None
    if len(given) < 2 and not points:
        try:
            default = tasks.default_move(manifest, task["robot"], task["angles"])
        except ValueError as exc:
            raise TaskError(f"{where['q0']}: {task['robot']}: {exc}; give --q0 and --qf") from None
    for k, name in enumerate(("q0", "qf")):
        value, w, from_flag = raw[name]
        if points:
            task[name] = None
        elif name in given:
            task[name] = tasks.check_value(KEYS[name], value, w, n, from_flag)
        else:
            task[name] = default[k]
    # the quintic the plan is set against: the default move's time (3 s on the seed arm)
    task["quintic_time"] = default[2] if default is not None else tasks.DEFAULT_MOVE_TIME
    value, w, from_flag = raw["via"]
    task["via"] = [] if value is None else tasks.check_value(PLAN_KEYS["via"], value, w, n, from_flag)
    for name, poses in (("q0", [task["q0"]]), ("qf", [task["qf"]]), ("via", task["via"])):
        for k, pose in enumerate(poses):
            if pose is None:
                continue
            found = tasks.outside_limits(units.to_si("position", pose), manifest)
            if found is not None:
                j = found[0]
                which = f" (pose {k + 1})" if name == "via" else ""
                raise TaskError(f"{where[name]}{which}: joint {j + 1} at {pose[j]:g} {units.label('position', j)} is "
                                f"outside its limits {tasks.limits_text(*found, units)} (q_limits of "
                                f"{task['robot']})")
    if task["objective"] == "effort" and task["duration"] is None:
        raise TaskError(f"{where['objective']}: the effort objective needs the motion's duration: give --duration S")
    if task["objective"] != "effort" and task["duration"] is not None:
        raise TaskError(f"{where['duration']}: only --objective effort takes a fixed duration; the objective "
                        f"{task['objective']} ({where['objective']}) chooses it")
    if task["path"] is not None:
        if task["objective"] != "time":
            raise TaskError(f"{where['objective']}: a fixed path (--path {task['path']}) is timed for minimum time "
                            f"only, got {task['objective']}")
        if task["via"]:
            raise TaskError(f"{where['via']}: via poses are for the free motion; a fixed path (--path "
                            f"{task['path']}) runs from q0 to qf")
    legs = len(task["via"]) + 1
    if task["path"] is None and task["intervals"] < legs:
        raise TaskError(f"{where['intervals']}: expected at least one interval per leg ({legs} with "
                        f"{len(task['via'])} via poses), got {task['intervals']}")
    if task["effort_weights"] is not None and task["objective"] != "time" and not np.any(task["effort_weights"]):
        raise TaskError(f"{where['effort_weights']}: expected at least one weight > 0 for the effort, got all zero")
    try:
        tasks.check_output_folder(task["out"])
    except tasks.OutputFolderError as exc:
        raise TaskError(f"{where['out']}: {exc}") from None
    task["n"] = n
    return task, where


def run(task: dict, verbose: bool):
    """Plan (or time the path of) a checked task; returns ``(model, result)``."""
    import rrr_sym
    from rrr_sym import plan as planning
    from rrr_sym.units import JointUnits

    model = rrr_sym.load(task["robot"])
    units = JointUnits(model, angles=task["angles"])
    si = (lambda pose: None if pose is None else units.to_si("position", pose))  # noqa: E731
    q0, qf = si(task["q0"]), si(task["qf"])
    if task["path"] is None:
        via = np.array([si(v) for v in task["via"]]).reshape(-1, model.n)
        result = planning.plan_motion(model, q0, qf, via=via, objective=task["objective"],
                                      intervals=task["intervals"], duration=task["duration"],
                                      effort_weights=task["effort_weights"], time_weight=task["time_weight"],
                                      torque_margin=task["torque_margin"], velocity_margin=task["velocity_margin"],
                                      max_iter=task["max_iter"], verbose=verbose)
        return model, result
    if task["path"] == "joint":
        path = planning.JointPath(q0, qf)
    else:
        if task["start"] is not None:
            start, goal, guess, branch = task["start"], task["target"], None, {"shoulder": task["shoulder"],
                                                                               "elbow": task["elbow"]}
        else:
            start, goal, guess, branch = model.tool_pose(q0)[:3, 3], model.tool_pose(qf)[:3, 3], q0, {}
        path = planning.cartesian_path(model, start, goal, q_guess=guess, **branch)
    result = planning.time_optimal_path(model, path, grid=task["grid"], verbose=verbose)
    return model, result


def summary(task: dict, where: Where, result) -> dict:
    """What plan_summary.json holds: the task, where each value came from, and the plan's numbers (SI)."""
    shown = {k: v for k, v in sorted(task.items()) if k not in ("n", "quintic_time")}
    out = {"task": shown, "sources": dict(sorted(where.items()))}
    if hasattr(result, "summary"):
        out["plan"] = result.summary()
    else:  # a fixed path's timing
        out["plan"] = {"duration": result.duration, "status": result.status, "wall_time": result.wall_time,
                       "path": task["path"], "grid": task["grid"]}
    T = task["quintic_time"]
    out["against_the_quintic"] = {"quintic_duration": T, "planned_duration": result.duration,
                                  "speedup": T / result.duration}
    out["units"] = {"task": "q0, qf, via in the input units (angles; m for prismatic joints)",
                    "plan": "SI: s, rad or m, N m or N; ratios are fractions of the limits"}
    return out


def write_outputs(task: dict, where: Where, result, stop: tasks.Stop) -> tuple[pathlib.Path, list]:
    out = pathlib.Path(task["out"])
    with tasks.staged_outputs(out, "plan", stop) as tmp:
        result.save(tmp / "plan.npz")
        written = ["plan.npz"]
        if hasattr(result, "save_figures"):
            written += result.save_figures(tmp, task["format"], units=task["angles"])
        else:
            fig = result.plot()
            if hasattr(fig, "savefig"):
                fig.savefig(tmp / f"plan.{task['format']}", dpi=110)
                written.append(f"plan.{task['format']}")
        (tmp / "plan_summary.json").write_text(_files.to_json(summary(task, where, result)), encoding="utf-8")
        written.append("plan_summary.json")
    return out, written


def main(argv=None) -> int:
    """Run the command line; returns the exit code (0, 1, 2, 130 or 143; see the module docstring)."""
    def command(stop):
        args = parser().parse_args(argv)
        import matplotlib

        matplotlib.use("Agg")
        task, where = build_task(args)
        model, result = run(task, verbose=not args.quiet)
        stop.check()
        out, written = write_outputs(task, where, result, stop)
        if not args.quiet:
            from rrr_sym.plan import _TITLES as planning_titles

            T = task["quintic_time"]
            what = (f"{planning_titles[task['objective']]} plan, {task['intervals']} intervals" if task["path"] is None
                    else f"time-optimal timing of the {task['path']} path, {task['grid']} grid points")
            print(f"{model.name}: {what}: {result.duration:.4g} s against the quintic's {T:g} s "
                  f"({T / result.duration:.3g}x); {result.status}, {result.wall_time:.2f} s")
            ratios = getattr(result, "ratios", None)
            if ratios is not None:
                print(f"compiling the NLP: {result.compile_time:.2f} s" if result.compile_time else
                      "the NLP was compiled before (cached)")
                print(f"limits used at {ratios.rate:g} Hz (|tau| / tau_max, |qd| / qd_max, q from the middle of "
                      f"its range / half the range): tau {np.round(ratios.tau, 3).tolist()}, qd "
                      f"{np.round(ratios.qd, 3).tolist()}, q {np.round(ratios.q, 3).tolist()}")
            print(f"wrote {', '.join(written)} to {out}/")

    return tasks.run_command(command)
