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

FLAGS = ("robot", "q0", "qf", "angles", "start", "target", "shoulder", "elbow", "path", "trajectory", "move_time", "plan",
         "duration", "dt", "control_rate", "controller", "kp", "kd", "ki", "gains", "payload", "model_error",
         "controller_params", "noise", "seed", "limits", "backend", "record_every", "units", "out", "format",
         "animate") + tasks.LAW_KEYS["adaptive"] + tasks.LAW_KEYS["smc"]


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
                     noise: bool = True, adapted: int = 0) -> int:
    from rrr_sym.simulate import estimate_memory

    return int(estimate_memory(n, duration, control_rate, record_every=record_every, noise=noise, adapted=adapted))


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
    # the adaptive controller keeps its estimate per row: at most every parameter (14 per joint)
    adapted = 14 * n if task.get("controller") == "adaptive" else 0
    need = runs * _estimate_memory(n, duration, rate, record_every, noise, adapted)
    limit = memory_limit()
    if need > limit:
        samples = duration * rate
        way_out = "use a shorter duration or a lower control rate"
        if "record_every" in task:
            k = _smallest_record_every(lambda k: runs * _estimate_memory(n, duration, rate, k, noise, adapted) <= limit,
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


def input_units(task: dict, model):
    """The units q0/qf are given in: `rrr_sym.units.JointUnits` of the model, revolute joints in ``angles``."""
    from rrr_sym.units import JointUnits

    return JointUnits(model, angles=task["angles"])


def output_units(task: dict, model):
    """The units of the outputs: revolute joints in ``units``, or in ``angles`` when it is not given."""
    from rrr_sym.units import JointUnits

    return JointUnits(model, angles=task.get("units") or task["angles"])


def setup(task: dict, where=None):
    """The models and the trajectory of a checked task.

    ``q0``/``qf`` are converted from the input units (`input_units`) to SI.
    With ``plan``, the trajectory is the plan file's motion.
    With ``path = "line"`` the tool point moves on the straight line from
    ``start`` to ``target``, or between the tool points of q0 and qf.

    Raises `TaskError` naming the key (``where``, from `build_task`) when a
    tool point ``start``/``target`` has no inverse-kinematics solution.
    """
    import rrr_sym
    from rrr_sym.control import Gains, scaled_inertia
    from rrr_sym.trajectory import point_to_point, task_space_move

    path = task.get("path", "joint")
    line = {}
    if path != "joint":
        line = {"path": path, "control_rate": task["control_rate"]}
    from rrr_sym.trajectory.ik import is_rrr_arm

    model = rrr_sym.load(task["robot"])
    gains = Gains(task["kp"], task["kd"], task["ki"])
    closed_form = is_rrr_arm(model)
    for name in ("shoulder", "elbow"):
        if where is not None and not where.is_default(name) and not (closed_form and task.get("start") is not None):
            why = (f"{model.name} has no closed-form inverse kinematics (its branch follows the numeric solution)"
                   if not closed_form else "the move is given by joint positions (q0, qf), whose branch it is")
            raise TaskError(f"{where[name]}: the IK branch is chosen only for the RRR arm's tool points "
                            f"(--start/--target), and {why}; leave out --{name}")
    if task.get("plan") is not None:  # checked by the task layer: a plan of this robot
        from rrr_sym.plan import read_plan

        trajectory = read_plan(task["plan"], model).trajectory
    elif task.get("start") is not None:
        try:
            trajectory = task_space_move(model, task["start"], task["target"], task["move_time"],
                                         profile=task["trajectory"], shoulder=task["shoulder"], elbow=task["elbow"],
                                         **line)
        except ValueError as exc:
            raise _point_error(exc, where) from None
        _check_solution(model, task, where, trajectory)
    else:
        units = input_units(task, model)
        q0, qf = units.to_si("position", task["q0"]), units.to_si("position", task["qf"])
        if line:
            start, target = (model.tool_pose(q)[:3, 3] for q in (q0, qf))
            branch = _rrr_branch(model, start, q0) if closed_form else {}
            try:
                trajectory = task_space_move(model, start, target, task["move_time"], profile=task["trajectory"],
                                             q_guess=q0, **branch, **line)
            except ValueError as exc:
                blame = where.blame("q0", "qf", "path") if where else "--q0 / --qf / --path"
                text = str(exc).removeprefix("task_space_move: ")
                raise TaskError(f"{blame}: the straight line between the tool points of q0 and qf cannot be "
                                f"followed: {text}") from None
            _warn_other_end(model, qf, trajectory, units, where)
        else:
            trajectory = point_to_point(task["trajectory"], q0, qf, task["move_time"])
    payload = task.get("payload", 0.0)
    model_error = task.get("model_error", 0.0)
    plant = model.with_params(payload=model.param("payload") + payload) if payload else model
    controller_base = controller_params_model(model, task, where)
    controller_model = scaled_inertia(controller_base, 1.0 + model_error) if model_error else controller_base
    return model, plant, controller_model, trajectory, gains


def controller_params_model(model, task: dict, where=None):
    """``model`` with the parameters of the task's ``controller_params`` file (``model`` itself without one);
    `TaskError` naming the flag or key and the file when the file is not a valid parameter set."""
    from rrr_sym.identify import read_parameters

    path = task.get("controller_params")
    if path is None:
        return model
    try:
        return model.with_params(**read_parameters(path, model))
    except ValueError as exc:
        source = where["controller_params"] if where is not None else "--controller-params"
        raise TaskError(f"{source}: {exc}") from None


def _rrr_branch(model, xyz, q) -> dict:
    """The closed form's ``shoulder``/``elbow`` whose solution at ``xyz`` is ``q`` (up to whole turns)."""
    from rrr_sym.trajectory.ik import rrr_ik_all, wrap_angle

    for (shoulder, elbow), solution in rrr_ik_all(model, xyz).items():
        if solution.success and np.allclose(wrap_angle(solution.q - q), 0.0, atol=1e-6):
            return {"shoulder": shoulder, "elbow": elbow}
    return {}


def _warn_other_end(model, qf, trajectory, units, where) -> None:
    """Warn when a line between the tool points of q0 and qf ends at other joint positions than qf."""
    import warnings

    from rrr_sym.trajectory.ik import wrap_angle

    end = endpoints(trajectory)[1]
    turns = np.array([t == "revolute" for t in units.types])
    gap = np.where(turns, wrap_angle(end - qf), end - qf)
    if np.all(np.abs(gap) <= 1e-6):
        return
    shown = ", ".join(f"{v:.6g}" for v in units.show("position", end))
    source = where["qf"] if where is not None else "--qf"
    warnings.warn(f"{source}: the straight line reaches the tool point of qf with the joints at ({shown}) "
                  f"({units.describe()}), not at qf: inverse kinematics along the line keeps the branch of q0 "
                  "and fixes the tool point only; summary.json records the joints reached", RuntimeWarning,
                  stacklevel=2)


def _check_solution(model, task: dict, where, trajectory) -> None:
    """Joint positions inverse kinematics chose for ``start``/``target`` must be within the joint limits."""
    units = input_units(task, model)
    for name, q in zip(("start", "target"), endpoints(trajectory)):
        found = tasks.outside_limits(q, model.manifest)
        if found is not None:
            j = found[0]
            shown = units.show("position", q)
            source = where[name] if where is not None else tasks.flag_of(name)
            raise TaskError(f"{source}: inverse kinematics reached the point with joint {j + 1} at "
                            f"{shown[j]:.6g} {units.label('position', j)}, outside its limits "
                            f"{tasks.limits_text(*found, units)}; give the move as joint positions (--q0, --qf) "
                            f"or another point")


def endpoints(trajectory) -> tuple:
    """The joint positions (SI) a trajectory starts and ends at: ``trajectory.q0``/``qf``, else evaluated."""
    q0, qf = getattr(trajectory, "q0", None), getattr(trajectory, "qf", None)
    if q0 is None or qf is None:
        q0, qf = trajectory.evaluate(-math.inf)[0], trajectory.evaluate(math.inf)[0]
    return np.asarray(q0, dtype=float), np.asarray(qf, dtype=float)


def task_as_run(task: dict, where, model, trajectory) -> tuple[dict, dict]:
    """The task and its sources with q0/qf as run: after inverse kinematics, the joint positions it chose
    (in the input units), said to come from it."""
    task, where = dict(task), tasks.Where(where)
    if task.get("start") is None and task.get("path") == "line":
        # the line fixes the tool point: its joints are those inverse kinematics found along it
        units = input_units(task, model)
        q0, qf = endpoints(trajectory)
        task["q0"], task["qf"] = units.show("position", q0), units.show("position", qf)
        where["qf"] = f"the end of the straight line from q0 to the tool point of {where['qf']}"
    if task.get("start") is not None:
        units = input_units(task, model)
        q0, qf = endpoints(trajectory)
        task["q0"], task["qf"] = units.show("position", q0), units.show("position", qf)
        from rrr_sym.trajectory.ik import is_rrr_arm

        branch = f"shoulder {task['shoulder']}, elbow {task['elbow']}" if is_rrr_arm(model) else "numeric"
        where["q0"] = f"inverse kinematics of {where['start']} ({branch})"
        where["qf"] = f"inverse kinematics of {where['target']} ({branch})"
    task["units"] = task.get("units") or task["angles"]
    return task, where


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
    """Simulate a checked task; returns ``(model, result, trajectory)``.

    The stability check runs before the simulation, and its warnings are
    printed then (one ``warning:`` line each, on stderr), so a long run says
    at once that its gains are beyond the bound; the result records them
    (``info["stability"]``) for the table's note and summary.json.
    """
    from rrr_sym.simulate import simulate

    model, plant, controller_model, trajectory, gains = setup(task, where)
    options = law_options(task, where, controller_model, trajectory)
    result = simulate(model, trajectory, task["controller"], gains.Kp, gains.Kd, gains.Ki,
                      duration=task["duration"], control_rate=task["control_rate"], dt=task["dt"],
                      plant=plant, controller_model=controller_model, limits=task["limits"],
                      noise_std=tuple(task["noise"]), seed=task["seed"], backend=task["backend"],
                      record_every=task["record_every"], **options)
    return model, result, trajectory


def _subset(text: str):
    """``--adapt``'s value: a named subset, or the names it lists (separated by commas)."""
    from rrr_sym.control import ADAPT_SUBSETS

    if text.strip() in ADAPT_SUBSETS:
        return text.strip()
    names = [name.strip() for name in text.split(",")]
    if "" in names:
        raise TaskError(f"--adapt: {text!r} has an empty name; expected one of {', '.join(ADAPT_SUBSETS)} or "
                        "parameter names separated by commas, such as M_3,MX_3")
    return names


def _bounds(text: str, source: str) -> dict:
    """``--adapt-bounds``' value ``NAME=LO:HI,...`` as ``{name: (lo, hi)}``; `TaskError` naming ``source``."""
    out = {}
    for item in (part.strip() for part in text.split(",")):
        name, sep, pair = item.partition("=")
        lo, colon, hi = pair.partition(":")
        try:
            if not (sep and colon and name.strip()):
                raise ValueError
            values = (float(lo), float(hi))
        except ValueError:
            raise TaskError(f"{source}: expected NAME=LO:HI separated by commas (M_3=0:2,MX_3=-1:inf), got "
                            f"{item!r}") from None
        if name.strip() in out:
            raise TaskError(f"{source}: {name.strip()} given twice")
        out[name.strip()] = values
    return out


def law_options(task: dict, where, controller_model, trajectory) -> dict:
    """The ``adaptation`` or ``sliding_mode`` argument of `simulate` from the task's keys (`tasks.LAW_KEYS`).

    Each is checked against the controller's model before the run (the
    names of ``adapt``, the bounds, the default boundary layer), and a bad
    one raises `TaskError` naming its key.
    """
    from rrr_sym.control import Adaptation, SlidingMode

    blame = (lambda name: where[name]) if where is not None else tasks.flag_of
    given = lambda name: task.get(name) is not None  # noqa: E731
    if task["controller"] == "adaptive":
        kwargs = {}
        if given("gamma"):
            kwargs["gamma"] = task["gamma"]
        if given("adapt"):
            kwargs["subset"] = _subset(task["adapt"])
        if given("adapt_bounds"):
            kwargs["bounds"] = _bounds(task["adapt_bounds"], blame("adapt_bounds"))
        try:
            options = Adaptation(**kwargs)
            options.resolve(controller_model)
        except ValueError as exc:
            text = str(exc).removeprefix("adaptation: ")
            key = "adapt_bounds" if text.startswith("bounds") else "adapt" if text.startswith("subset") else "gamma"
            raise TaskError(f"{blame(key)}: {text.partition(': ')[2]}") from None
        return {"adaptation": options}
    if task["controller"] == "smc":
        names = {"boundary_layer": "boundary_layer", "error_bound": "error_bound", "payload_bound": "payload_bound",
                 "eta": "eta"}
        options = SlidingMode(**{names[name]: task[name] for name in names if given(name)})
        Ts = 1.0 / task["control_rate"]
        try:
            options.resolve(controller_model, trajectory, task["duration"], Ts, task["kd"])
        except ValueError as exc:
            key, _, text = str(exc).removeprefix("sliding_mode: ").partition(": ")
            if key == "boundary_layer" and not given("boundary_layer"):  # the default layer, from Kd and the rate
                text = text.replace("give boundary_layer", "give --boundary-layer")
                raise TaskError(f"{where.blame('kd', 'control_rate') if where is not None else '--kd'}: {text}") \
                    from None
            if key not in names:  # a message without a key of its own: keep all of it
                key, text = "kd", str(exc)
            raise TaskError(f"{blame(key)}: {text}") from None
        return {"sliding_mode": options}
    return {}


#: The metrics of summary.json and the table, and their quantities (`rrr_sym.units.QUANTITIES`) or units.
METRIC_UNITS = {"rms_error": "position", "max_error": "position", "final_error": "position", "peak_tau": "effort",
                "tau_max": "effort", "time_over_limit": "s", "settling_tolerance": "position",
                "settling_time": "s", "chattering_onset": "s", "energy": "J", "peak_qd": "velocity",
                "qd_max": "velocity"}


def shown_metrics(result, units, qd_max=None) -> tuple[dict, dict]:
    """The result's metrics in ``units`` (a `rrr_sym.units.JointUnits`), and the unit of each.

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
              "settling_time": result.settling_time}
    if qd_max is not None:
        values["peak_qd"] = np.abs(result.qd).max(axis=0)
        values["qd_max"] = np.asarray(qd_max, dtype=float)
    # chattering needs every controller sample: with record_every > 1 it is not looked for
    if int(result.info.get("record_every", 1)) <= 1:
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
    from rrr_sym.units import QUANTITIES, JointUnits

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
    out["info"] = result.info
    if result.pi_hat is not None:
        plant = result.info.get("pi_plant")
        out["parameters"] = {name: {"start": float(result.pi_hat[0, k]), "final": float(result.pi_hat[-1, k]),
                                    **({"plant": float(plant[k])} if plant is not None else {})}
                             for k, name in enumerate(result.pi_hat_names)}
    return out


def write_outputs(task: dict, model, result, stop: tasks.Stop, where=None, trajectory=None
                  ) -> tuple[pathlib.Path, list[str]]:
    """Write every output into a temporary folder inside ``out``, then move the files into place
    (`tasks.staged_outputs`: nothing is moved after a signal or an error)."""
    from rrr_sym import plots

    out = pathlib.Path(task["out"])
    units = output_units(task, model)
    with tasks.staged_outputs(out, "simulate", stop) as tmp:
        written = [p.name for p in plots.save_all(result, model, tmp, task["format"], units=units)]
        result.to_csv(tmp / "results.csv", units=units)
        result.to_npz(tmp / "results.npz")
        (tmp / "summary.json").write_text(_files.to_json(summary(task, result, where, model, trajectory)),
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
    """The metrics per joint, each cell in its joint's unit (``units``, a `rrr_sym.units.JointUnits`;
    default SI), then the energy, what the cells' words mean, and the stability warnings the run recorded;
    with ``qd_max`` (SI, shape (n,): the model's velocity limits) the peak |qd| against it as well."""
    from rrr_sym.units import JointUnits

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
    from rrr_sym.plots import text_table

    lines = text_table(rows)
    lines.append(f"energy used: {result.energy:.3f} J")
    lines += notes
    lines += law_lines(result)
    lines += stability_lines(result)
    return "\n".join(lines)


def law_lines(result) -> list[str]:
    """The table's note on the adaptive controller's estimate or the sliding mode's gains, or nothing."""
    info = result.info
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
    """The table's note on the stability check's findings (``info["stability"]``, printed as warnings before
    the run): one line naming the joints, or nothing."""
    findings = [item.get("message", item) if isinstance(item, dict) else item
                for item in result.info.get("stability", []) or []]
    if not findings:
        return []
    joints = sorted({m.split(":")[0] for m in findings if m.startswith("joint ")})
    which = f" ({', '.join(joints)})" if joints else ""
    return [f"stability: {len(findings)} warning{'s' if len(findings) > 1 else ''} before the run{which}: the "
            "linearised loop is unstable with these gains at this control rate (summary.json: info.stability)"]


def _gains_line(task: dict, where) -> str:
    parts = []
    for name, label in (("kp", "Kp"), ("kd", "Kd"), ("ki", "Ki")):
        if name == "ki" and task["controller"] not in tasks.INTEGRAL_CONTROLLERS:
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
        from .compare import main as compare
        return compare(argv)

    def command(stop):
        args = parser().parse_args(argv)
        if not args.show:
            import matplotlib

            matplotlib.use("Agg")
        task, where = build_task(args)
        model, result, trajectory = run(task, where)
        stop.check()
        task, where = task_as_run(task, where, model, trajectory)
        out, written = write_outputs(task, model, result, stop, where, trajectory)
        if args.show:
            show(result, model)
        if not args.quiet:
            print(f"{model.name}: {tasks.controller_name(task['controller'])} over {result.t[-1]:g} s "
                  f"({int(round(task['duration'] * task['control_rate']))} controller steps at "
                  f"{task['control_rate']:g} Hz)")
            print(_gains_line(task, where))
            print(metrics_table(result, output_units(task, model), qd_max=model.qd_max))
            print(f"wrote {', '.join(written)} to {out}/")

    return tasks.run_command(command)
