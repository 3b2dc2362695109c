"""The command line of ``python -m rrr_sym.plan`` (console script ``rrr-plan``).

Exit codes: 0 done, 1 the planning failed, 2 bad input (nothing was run),
130 interrupted (Ctrl-C stops IPOPT within an iteration), 143 terminated
(SIGTERM); in every case but 0 nothing is written to the output folder (and
a folder this run created is removed again).
"""
from __future__ import annotations

import argparse
import pathlib
from types import SimpleNamespace

import numpy as np

import rrr_sym

from .. import plan as planning
from .._core import files
from .._core.files import OutputFolderError, check_output_folder
from ..task import (DEFAULT_MOVE_TIME, KEYS, PLAN_KEYS, TaskError, Where, check_value, default_move, flag_of,
                    limits_text, outside_limits, read_task_file, robot_manifest)
from ..model.units import JointUnits
from . import _flags as flags
from ._flags import add_flags
from .._core.signals import Stop
from ._process import run_command, staged_outputs

FLAGS = ("robot", "q0", "qf", "angles", "via", "start", "target", "shoulder", "elbow", "objective", "intervals",
         "duration", "effort_weights", "time_weight", "torque_margin", "velocity_margin", "control_rate", "path", "grid",
         "max_iter", "out", "format")
#: The keys only the free motion uses, and those only the fixed-path timing (--path) uses.
FREE_ONLY = ("objective", "intervals", "duration", "effort_weights", "time_weight", "control_rate", "max_iter", "via")
PATH_ONLY = ("grid", "start", "target", "shoulder", "elbow")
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
        "(1 - --torque-margin) tau_max and (1 - --velocity-margin) qd_max, room for the closed loop that follows it "
        "(--path: the timing too), keeps the velocity of a loop at --control-rate that holds each sample's "
        "acceleration within qd_max, and checks its limits at 1 kHz afterwards with the model's inverse dynamics "
        "(plan_summary.json: ratios). --grid is for --path only; --intervals, --max-iter, --objective, --via, "
        "--effort-weights, --time-weight, --control-rate for the free motion only. "
        "A --config task file takes the keys of the options (with _ for -; via as a list of poses). Exit codes: 0 "
        "done, 1 the planning failed, 2 bad input, 130 interrupted, 143 terminated; nothing is written unless the "
        "run succeeds.",
    )
    p.add_argument("--config", "--task", dest="config", type=pathlib.Path, metavar="TASK.toml",
                   help="a task file: keys as the options")
    add_flags(p, FLAGS, PLAN_KEYS)
    p.add_argument("--quiet", action="store_true", help="no IPOPT log, print nothing but errors")
    return p


def _key(name):
    return PLAN_KEYS.get(name) or KEYS[name]


def build_task(args: argparse.Namespace) -> tuple[dict, Where]:
    """The checked task (defaults, then the task file, then the flags) and where each value came from."""
    flags = {name: getattr(args, name) for name in FLAGS}
    raw = {name: (value, f"{flag_of(name)} (default)", False) for name, value in PLAN.items()}
    raw["angles"] = (PLAN["angles"], "--rad not given (default)", False)
    if args.config is not None:
        for name, (value, where) in read_task_file(args.config, set(PLAN), COMMAND).items():
            raw[name] = (value, where, False)
    for name, value in flags.items():
        if value is not None:
            const = name == "angles"
            raw[name] = (value, "--rad" if const else flag_of(name), not const)
    where = Where((name, w) for name, (_, w, _) in raw.items())
    task = {}
    value, w, from_flag = raw["robot"]
    task["robot"] = check_value(KEYS["robot"], value, w, None, from_flag)
    manifest = robot_manifest(task["robot"], w)
    n = int(manifest["n"])
    for name in FLAGS:
        if name in ("robot", "q0", "qf", "via"):
            continue
        value, w, from_flag = raw[name]
        task[name] = None if value is None else check_value(_key(name), value, w, n, from_flag)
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
            default = default_move(manifest, task["robot"], task["angles"])
        except ValueError as exc:
            raise TaskError(f"{where['q0']}: {task['robot']}: {exc}; give --q0 and --qf") from None
    for k, name in enumerate(("q0", "qf")):
        value, w, from_flag = raw[name]
        if points:
            task[name] = None
        elif name in given:
            task[name] = check_value(KEYS[name], value, w, n, from_flag)
        else:
            task[name] = default[k]
    # the quintic the plan is set against: the default move's time (3 s on the seed arm)
    task["quintic_time"] = default[2] if default is not None else DEFAULT_MOVE_TIME
    value, w, from_flag = raw["via"]
    task["via"] = [] if value is None else check_value(PLAN_KEYS["via"], value, w, n, from_flag)
    for name, poses in (("q0", [task["q0"]]), ("qf", [task["qf"]]), ("via", task["via"])):
        for k, pose in enumerate(poses):
            if pose is None:
                continue
            found = outside_limits(units.to_si("position", pose), manifest)
            if found is not None:
                j = found[0]
                which = f" (pose {k + 1})" if name == "via" else ""
                raise TaskError(f"{where[name]}{which}: joint {j + 1} at {pose[j]:g} {units.label('position', j)} is "
                                f"outside its limits {limits_text(*found, units)} (q_limits of "
                                f"{task['robot']})")
    if task["objective"] == "effort" and task["duration"] is None:
        raise TaskError(f"{where['objective']}: the effort objective needs the motion's duration: give --duration S")
    if task["objective"] != "effort" and task["duration"] is not None:
        raise TaskError(f"{where['duration']}: only --objective effort takes a fixed duration; the objective "
                        f"{task['objective']} ({where['objective']}) chooses it")
    if task["path"] is not None:
        if not where.is_default("objective"):
            raise TaskError(f"{where['objective']}: a fixed path (--path {task['path']}) is timed for minimum time "
                            f"only; leave out --objective (got {task['objective']})")
        if task["via"]:
            raise TaskError(f"{where['via']}: via poses are for the free motion; a fixed path (--path "
                            f"{task['path']}) runs from q0 to qf")
        for name in FREE_ONLY:
            if not where.is_default(name):
                raise TaskError(f"{where[name]}: only the free motion (without --path) uses "
                                f"{flag_of(name)}; the fixed-path timing (--path {task['path']}) does not: "
                                "leave it out")
    else:
        if not where.is_default("grid"):
            raise TaskError(f"{where['grid']}: the grid is the fixed-path timing's (with --path joint|line); the "
                            "free motion has --intervals")
        if task["objective"] == "time" and not where.is_default("effort_weights"):
            raise TaskError(f"{where['effort_weights']}: the weights of the effort are for --objective effort or "
                            "mix; a minimum-time plan does not use them")
        if task["objective"] != "mix" and not where.is_default("time_weight"):
            raise TaskError(f"{where['time_weight']}: the weight of T is for --objective mix; "
                            f"{task['objective']} does not use it")
    if not points:
        poses = [task["q0"], *task["via"], task["qf"]]
        names = ["q0", *(["via"] * len(task["via"])), "qf"]
        for k in range(len(poses) - 1):
            if np.array_equal(poses[k], poses[k + 1]):
                what = "a pose and the next" if task["via"] else "q0 and qf"
                raise TaskError(f"{where.blame(names[k], names[k + 1])}: the motion does not move ({what} are the "
                                f"same: {_pose_text(poses[k], units)}); give poses that differ")
    legs = len(task["via"]) + 1
    if task["path"] is None and task["intervals"] < 2 * legs:
        raise TaskError(f"{where['intervals']}: expected at least two intervals per leg ({2 * legs} for {legs} "
                        f"leg{'s' if legs > 1 else ''}: a leg from or to rest needs one to speed up and one to slow "
                        f"down), got {task['intervals']}")
    if task["effort_weights"] is not None and task["objective"] != "time" and not np.any(task["effort_weights"]):
        raise TaskError(f"{where['effort_weights']}: expected at least one weight > 0 for the effort, got all zero")
    try:
        check_output_folder(task["out"])
    except OutputFolderError as exc:
        raise TaskError(f"{where['out']}: {exc}") from None
    task["n"] = n
    return task, where


#: The library's argument names in its messages, which the command line spells as flags.
_ARGUMENTS = ("max_iter", "torque_margin", "velocity_margin", "effort_weights", "time_weight", "control_rate")


def in_flags(text: str) -> str:
    """A library message with its argument names (``max_iter``) as the flags that set them (``--max-iter``)."""
    return flags.in_flags(text, _ARGUMENTS)


def _path_error(exc: ValueError, task: dict, where: Where) -> TaskError:
    """A refusal of `cartesian_path` or `time_optimal_path`, naming the flags its argument came from."""
    text = str(exc)
    for who in ("cartesian_path: ", "time_optimal_path: "):
        text = text.removeprefix(who)
    key, _, rest = text.partition(": ")
    given_as_points = task["start"] is not None
    keys = {"start": "start" if given_as_points else "q0", "goal": "target" if given_as_points else "qf"}
    if key in keys:
        return TaskError(f"{where[keys[key]]}: {in_flags(rest)}")
    blame = where.blame("start", "target") if given_as_points else where.blame("q0", "qf", "path")
    return TaskError(f"{blame}: {in_flags(text)}")


def _pose_text(pose, units) -> str:
    return "(" + ", ".join(f"{v:g} {units.label('position', j)}" for j, v in enumerate(pose)) + ")"


def run(task: dict, verbose: bool, where: Where | None = None):
    """Plan (or time the path of) a checked task; returns ``(model, result)``.

    Library errors speak of the flags: ``max_iter`` is ``--max-iter`` (`main` prints the library's warnings so
    too, through `rrr_sym.cli._process.run_command`).
    """
    try:
        return _run(task, verbose, where)
    except planning.PlanningFailed as exc:
        reason = in_flags(exc.reason.removeprefix("time_optimal_path: "))
        raise planning.PlanningFailed(exc.status, reason, exc.iterations) from None
    except TaskError:
        raise
    except ValueError as exc:
        raise TaskError(in_flags(str(exc))) from None


def _run(task: dict, verbose: bool, where: Where | None):
    if where is None:
        where = Where((name, flag_of(name)) for name in task)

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
                                      control_rate=task["control_rate"], max_iter=task["max_iter"], verbose=verbose)
        return model, result
    if task["path"] == "joint":
        path = planning.JointPath(q0, qf)
    else:
        if task["start"] is not None:
            start, goal, guess, branch = task["start"], task["target"], None, {"shoulder": task["shoulder"],
                                                                               "elbow": task["elbow"]}
        else:
            start, goal, guess, branch = model.tool_pose(q0)[:3, 3], model.tool_pose(qf)[:3, 3], q0, {}
        try:
            path = planning.cartesian_path(model, start, goal, q_guess=guess, **branch)
        except ValueError as exc:
            raise _path_error(exc, task, where) from None
    # the margins leave the loop that follows the timing the same room as a free motion's
    tau_max = (1.0 - task["torque_margin"]) * model.tau_max
    qd_max = (1.0 - task["velocity_margin"]) * model.qd_max
    try:
        result = planning.time_optimal_path(model, path, grid=task["grid"], tau_max=tau_max, qd_max=qd_max,
                                            verbose=verbose)
    except ValueError as exc:
        raise _path_error(exc, task, where) from None
    return model, result


def unused_keys(task: dict) -> tuple:
    """The keys the task's mode does not use (the free motion, or the fixed-path timing with --path)."""
    if task["path"] is not None:
        return FREE_ONLY if task["start"] is not None else (*FREE_ONLY, *PATH_ONLY[1:])
    unused = [*PATH_ONLY, "path"]
    if task["objective"] != "effort":
        unused.append("duration")
    if task["objective"] != "mix":
        unused.append("time_weight")
    if task["objective"] == "time":
        unused.append("effort_weights")
    return tuple(unused)


def summary(task: dict, where: Where, result) -> dict:
    """What plan_summary.json holds: the task, where each value came from, and the plan's numbers (SI)."""
    unused = set(unused_keys(task)) | {"n", "quintic_time"}
    shown = {k: v for k, v in sorted(task.items()) if k not in unused}
    out = {"task": shown, "sources": {k: v for k, v in sorted(where.items()) if k not in unused}}
    if hasattr(result, "summary"):
        out["plan"] = result.summary()
    else:  # a fixed path's timing
        out["plan"] = {"duration": result.duration, "status": result.status, "wall_time": result.wall_time,
                       "path": task["path"], "grid": task["grid"],
                       "limits": {"tau_max": result.tau_max.tolist(), "qd_max": result.qd_max.tolist(),
                                  "torque_margin": task["torque_margin"],
                                  "velocity_margin": task["velocity_margin"]}}
    T = task["quintic_time"]
    out["against_the_quintic"] = {"quintic_duration": T, "planned_duration": result.duration,
                                  "speedup": T / result.duration}
    out["units"] = {"task": "q0, qf, via in the input units (angles; m for prismatic joints)",
                    "plan": "SI: s, rad or m, N m or N; ratios are fractions of the limits"}
    return out


def write_outputs(task: dict, where: Where, result, stop: Stop) -> tuple[pathlib.Path, list]:
    out = pathlib.Path(task["out"])
    with staged_outputs(out, "plan", stop) as tmp:
        result.save(tmp / "plan.npz")
        written = ["plan.npz"]
        if hasattr(result, "save_figures"):
            written += result.save_figures(tmp, task["format"], units=task["angles"])
        else:
            fig = result.plot()
            if hasattr(fig, "savefig"):
                fig.savefig(tmp / f"plan.{task['format']}", dpi=110)
                written.append(f"plan.{task['format']}")
        (tmp / "plan_summary.json").write_text(files.to_json(summary(task, where, result)), encoding="utf-8")
        written.append("plan_summary.json")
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
        out, written = write_outputs(task, where, result, stop)
        if not args.quiet:
            T = task["quintic_time"]
            title = planning.OBJECTIVE_TITLES[task["objective"]]
            what = (f"{title} plan, {task['intervals']} intervals" if task["path"] is None
                    else f"time-optimal timing of the {task['path']} path, {task['grid']} grid points")
            print(f"{model.name}: {what}: {result.duration:.4g} s against the quintic's {T:g} s "
                  f"({T / result.duration:.3g}x); {result.status}, {result.wall_time:.2f} s")
            ratios = getattr(result, "ratios", None)
            if ratios is not None:
                print(f"compiling the NLP: {result.compile_time:.2f} s" if result.compile_time else
                      "the NLP was compiled before (cached)")
                print(f"limits used at {ratios.rate:g} Hz (|tau| / tau_max, |qd| / qd_max, q from the middle of "
                      f"its range / half the range): tau {np.round(ratios.tau, 3).tolist()}, qd "
                      f"{np.round(ratios.qd, 3).tolist()}, q {np.round(ratios.q, 3).tolist()}; a loop at "
                      f"{ratios.control_rate:g} Hz holding each sample's acceleration: qd "
                      f"{np.round(ratios.qd_held, 3).tolist()}")
            print(f"wrote {', '.join(written)} to {out}/")

    return run_command(command, _ARGUMENTS)
