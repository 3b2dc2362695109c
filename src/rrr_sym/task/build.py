"""A task into what a run needs: the model, the plant, the controller's model, the trajectory and the gains.

`setup` is the common step of every command and of a study's groups; the
controller options of the adaptive and sliding-mode laws come from
`law_options`.  A task's ``q0``/``qf`` are in the input units
(`input_units`) and become SI here; a move given by tool points is solved
by inverse kinematics, and a bad point raises `TaskError` naming its key.
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Mapping

import numpy as np

import rrr_sym

from ..control import ADAPT_SUBSETS, Adaptation, Gains, SlidingMode, default_gains
from ..control.adaptation_stability import ADAPTATION_FINDING
from ..simulate import gains_text, refused_defaults, stability_findings, stable_default_gamma
from ..identify import read_parameters
from ..trajectory.ik import is_rrr_arm, rrr_ik_all, wrap_angle
from ..plan import read_plan
from ..trajectory import point_to_point, task_space_move
from ..model import added_payload, scaled_inertia
from ..model.units import JointUnits
from .moves import limits_text, outside_limits
from .schema import Task, TaskError, Where, controller_name, flag_of


def input_units(task: Mapping, model) -> JointUnits:
    """The units q0/qf are given in: `rrr_sym.model.units.JointUnits` of the model, revolute joints in ``angles``.

    Parameters
    ----------
    task : Task or Mapping
        A checked task.
    model : rrr_sym.Model
        Its robot.
    """
    return JointUnits(model, angles=task["angles"])


def output_units(task: Mapping, model) -> JointUnits:
    """The units of the outputs: revolute joints in ``units``, or in ``angles`` when it is not given.

    Parameters
    ----------
    task : Task or Mapping
        A checked task.
    model : rrr_sym.Model
        Its robot.
    """
    return JointUnits(model, angles=task.get("units") or task["angles"])


def setup(task: Mapping, where: Where | None = None) -> tuple:
    """The models, the trajectory and the gains of a checked task.

    ``q0``/``qf`` are converted from the input units (`input_units`) to SI.
    With ``plan``, the trajectory is the plan file's motion.
    With ``path = "line"`` the tool point moves on the straight line from
    ``start`` to ``target``, or between the tool points of q0 and qf.

    Parameters
    ----------
    task : Task or Mapping
        A checked task (`resolve`'s, or a study's group as JSON values).
    where : Where, optional
        Where its values came from; a `TaskError` names the key (without
        it, the flag).

    Returns
    -------
    model : rrr_sym.Model
        The robot as its file describes it.
    plant : rrr_sym.Model
        The simulated arm: ``model`` with the task's ``payload``.
    controller_model : rrr_sym.Model
        The controller's model: ``controller_params``, then ``model_error``.
    trajectory : object
        The reference (`rrr_sym.trajectory`'s, or the plan's).
    gains : rrr_sym.control.Gains
        ``kp``, ``kd``, ``ki``.

    Raises
    ------
    TaskError
        A tool point ``start``/``target`` without an inverse-kinematics
        solution within the joint limits, an IK branch given where none is
        chosen, a bad ``controller_params`` file, or a ``payload`` or
        ``model_error`` that makes parameters the robot file's rules refuse.
    """
    path = task.get("path", "joint")
    line = {}
    if path != "joint":
        line = {"path": path, "control_rate": task["control_rate"]}
    model = rrr_sym.load(task["robot"])
    closed_form = is_rrr_arm(model)
    for name in ("shoulder", "elbow"):
        if where is not None and not where.is_default(name) and not (closed_form and task.get("start") is not None):
            why = (f"{model.name} has no closed-form inverse kinematics (its branch follows the numeric solution)"
                   if not closed_form else "the move is given by joint positions (q0, qf), whose branch it is")
            raise TaskError(f"{where[name]}: the IK branch is chosen only for the RRR arm's tool points "
                            f"(--start/--target), and {why}; leave out --{name}")
    if task.get("plan") is not None:  # checked by the task layer: a plan of this robot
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
    plant = _keyed_model(lambda: added_payload(model, payload), "payload", where)
    controller_base = controller_params_model(model, task, where)
    controller_model = _keyed_model(lambda: scaled_inertia(controller_base, 1.0 + model_error), "model_error",
                                    where) if model_error else controller_base
    gains = task_gains(task, where, plant, controller_model, trajectory, design_model=controller_base)
    return model, plant, controller_model, trajectory, gains


def _keyed_model(make, key: str, where: Where | None):
    """``make()``, the model a task key's value makes; parameters the robot cannot have (the robot file's rules,
    `rrr_sym.Model.with_params`) are a TaskError naming the key (without ``where``, its flag)."""
    try:
        return make()
    except ValueError as exc:
        source = where[key] if where is not None else flag_of(key)
        raise TaskError(f"{source}: {str(exc).removeprefix('with_params: ')}") from None


def task_gains(task: Mapping, where: Where | None, plant, controller_model, trajectory,
               design_model=None) -> Gains:
    """The task's gains: ``kp``, ``kd``, ``ki``, with those no layer gave (None) from the robot.

    The defaults are `rrr_sym.control.default_gains` of ``design_model``
    (`setup` gives the controller's model before ``model_error``, which a
    run or a study varies against fixed gains, as it varies the payload)
    along the reference.  When their sampled loop is unstable on the
    plant (`rrr_sym.simulate.stability_findings`: a low control rate, a
    plant far from the model), the task is refused with the flags of gains
    that are stable (`rrr_sym.simulate.refused_defaults`): gains the
    user did not choose never run unstable.  The same for the ``adaptive``
    law's default ``gamma`` (`rrr_sym.control.default_gamma` of the gains):
    refused, when its sampled adaptation is unstable, with ``--gamma`` to
    give (`rrr_sym.simulate.stable_default_gamma`).  Gains and a gamma the
    user gave are checked by the run, which warns.

    Parameters
    ----------
    task : Task or Mapping
        A checked task.
    where : Where or None
        Where its values came from (None: messages name the flags).
    plant, controller_model : rrr_sym.Model
        `setup`'s.
    design_model : rrr_sym.Model, optional
        The model the defaults are designed from (default ``controller_model``).
    trajectory : object
        The reference.

    Raises
    ------
    TaskError
        Default gains (or a default gamma) whose sampled loop is unstable, with stable ones to give.
    """
    names = (("kp", "Kp"), ("kd", "Kd"), ("ki", "Ki"))
    missing = [name for name, _ in names if task.get(name) is None]
    controller, Ts = task["controller"], 1.0 / task["control_rate"]
    adaptation = law_options(task, where, controller_model, trajectory)["adaptation"] \
        if controller == "adaptive" else None
    gamma_default = adaptation is not None and adaptation.gamma is None
    if not missing and not gamma_default:
        return Gains(task["kp"], task["kd"], task["ki"])
    duration = round(task["duration"] / Ts) * Ts
    design_model = controller_model if design_model is None else design_model
    base = default_gains(controller, design_model, trajectory, duration) if missing else None
    gains = Gains(*(getattr(base, label) if task.get(name) is None else task[name] for name, label in names))
    sliding_mode = _sliding_mode(task) if controller == "smc" else None
    if "kd" not in missing:  # the sliding mode's layer refuses the user's Kd in its own words
        law_options(task, where, controller_model, trajectory, gains)
    try:
        findings, _ = stability_findings(plant, controller_model, trajectory, controller, gains, Ts, duration,
                                         sliding_mode, adaptation)
    except ValueError as exc:  # smc's default boundary layer has no room at these gains
        findings = (str(exc).removeprefix("sliding_mode: "),)
    adapting = [f for f in findings if f.startswith(ADAPTATION_FINDING)]
    held = {label: getattr(gains, label) for name, label in names if name not in missing}
    refuse, stable = refused_defaults(plant, controller_model, trajectory, controller, findings, held, Ts, duration,
                                      sliding_mode, adaptation, design_model) if missing else (False, None)
    if refuse:
        blame = where.blame(*missing) if where is not None else " / ".join(flag_of(name) for name in missing)
        shown = gains_text(gains).replace("--kp", "Kp").replace("--kd", "Kd").replace("--ki", "Ki")
        advice = (f"give {gains_text(stable, only={label for name, label in names if name in missing})} (the "
                  "defaults' design, slowed down until stable along this move), or gains of your own"
                  if stable is not None else
                  "no slower version of the defaults' design is stable: give --kp and --kd of your own")
        raise TaskError(f"{blame}: the default gains of {controller_name(controller)} for {controller_model.name} "
                        f"({shown}) make the sampled loop unstable: "
                        f"{[f for f in findings if f not in adapting][0]}; {advice}")
    if gamma_default and adapting:
        resolved = adaptation.for_gains(controller_model, trajectory, gains.Kd, task["control_rate"], duration)
        stable = stable_default_gamma(plant, controller_model, trajectory, gains, resolved, Ts, duration)
        if stable is not None:  # else the loop on s alone is unstable at the user's gains: the run warns
            blame = where.blame("gamma") if where is not None else flag_of("gamma")
            raise TaskError(f"{blame}: the default Gamma of {controller_name(controller)} for "
                            f"{controller_model.name} ({resolved.gamma[0]:.4g}, from Kd and the move) makes the "
                            f"sampled loop unstable: {adapting[0]}; give --gamma {stable:.4g} (half the largest "
                            "stable), or a gamma of your own")
    return gains


#: The task keys of `rrr_sym.control.SlidingMode`'s options (the same names).
_SLIDING_KEYS = ("boundary_layer", "error_bound", "payload_bound", "eta")


def _sliding_mode(task: Mapping) -> SlidingMode:
    """The ``smc`` options the task gives (the others at their defaults)."""
    return SlidingMode(**{name: task[name] for name in _SLIDING_KEYS if task.get(name) is not None})


def controller_params_model(model, task: Mapping, where: Where | None = None):
    """``model`` with the parameters of the task's ``controller_params`` file (``model`` itself without one).

    Parameters
    ----------
    model : rrr_sym.Model
        The robot.
    task : Task or Mapping
        A checked task.
    where : Where, optional
        Where its values came from, named by the `TaskError` of a file that
        is not a valid parameter set (without it, the flag).
    """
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
    for (shoulder, elbow), solution in rrr_ik_all(model, xyz).items():
        if solution.success and np.allclose(wrap_angle(solution.q - q), 0.0, atol=1e-6):
            return {"shoulder": shoulder, "elbow": elbow}
    return {}


def _warn_other_end(model, qf, trajectory, units, where) -> None:
    """Warn when a line between the tool points of q0 and qf ends at other joint positions than qf."""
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


def _check_solution(model, task: Mapping, where, trajectory) -> None:
    """Joint positions inverse kinematics chose for ``start``/``target`` must be within the joint limits."""
    units = input_units(task, model)
    for name, q in zip(("start", "target"), endpoints(trajectory)):
        found = outside_limits(q, model.manifest)
        if found is not None:
            j = found[0]
            shown = units.show("position", q)
            source = where[name] if where is not None else flag_of(name)
            raise TaskError(f"{source}: inverse kinematics reached the point with joint {j + 1} at "
                            f"{shown[j]:.6g} {units.label('position', j)}, outside its limits "
                            f"{limits_text(*found, units)}; give the move as joint positions (--q0, --qf) "
                            f"or another point")


def endpoints(trajectory) -> tuple:
    """The joint positions (SI) a trajectory starts and ends at: ``trajectory.q0``/``qf``, else evaluated.

    Parameters
    ----------
    trajectory : object
        A reference with ``evaluate(t)`` (and perhaps ``q0``/``qf``).

    Returns
    -------
    q0, qf : ndarray, shape (n,)
    """
    q0, qf = getattr(trajectory, "q0", None), getattr(trajectory, "qf", None)
    if q0 is None or qf is None:
        q0, qf = trajectory.evaluate(-math.inf)[0], trajectory.evaluate(math.inf)[0]
    return np.asarray(q0, dtype=float), np.asarray(qf, dtype=float)


def task_as_run(task: Mapping, where: Where, model, trajectory, gains=None) -> tuple[Task, Where]:
    """The task and its sources with q0/qf as run: after inverse kinematics, the joint positions it chose
    (in the input units), said to come from it; ``units`` set (the output unit of the revolute joints); the
    default gains (None in the task) as run, from ``gains``.

    Parameters
    ----------
    task : Task or Mapping
        A checked task.
    where : Where
        Where its values came from.
    model : rrr_sym.Model
        Its robot.
    trajectory : object
        The reference `setup` built.
    gains : rrr_sym.control.Gains, optional
        The gains `setup` built.
    """
    task, where = dict(task), Where(where)
    for name, label in (("kp", "Kp"), ("kd", "Kd"), ("ki", "Ki")):
        if task.get(name) is None and gains is not None:
            task[name] = np.asarray(getattr(gains, label), dtype=float)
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
        branch = f"shoulder {task['shoulder']}, elbow {task['elbow']}" if is_rrr_arm(model) else "numeric"
        where["q0"] = f"inverse kinematics of {where['start']} ({branch})"
        where["qf"] = f"inverse kinematics of {where['target']} ({branch})"
    task["units"] = task.get("units") or task["angles"]
    return Task(task), where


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


def _subset(text: str):
    """``--adapt``'s value: a named subset, or the names it lists (separated by commas)."""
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


def law_options(task: Mapping, where: Where | None, controller_model, trajectory, gains=None) -> dict:
    """The ``adaptation`` or ``sliding_mode`` argument of `rrr_sym.simulate.simulate` from the task's keys
    (`rrr_sym.task.LAW_KEYS`); empty for the other controllers.

    Each is checked against the controller's model before the run (the
    names of ``adapt``, the bounds, the default boundary layer), and a bad
    one raises `TaskError` naming its key.

    Parameters
    ----------
    task : Task or Mapping
        A checked task.
    where : Where or None
        Where its values came from (None: messages name the flags).
    controller_model : rrr_sym.Model
        The controller's model (`setup`'s).
    trajectory : object
        The reference (`setup`'s), for the sliding mode's default boundary layer.
    gains : rrr_sym.control.Gains, optional
        `setup`'s gains (default the task's ``kd``), for that layer.
    """
    blame = (lambda name: where[name]) if where is not None else flag_of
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
        options = _sliding_mode(task)
        Ts = 1.0 / task["control_rate"]
        try:
            options.resolve(controller_model, trajectory, task["duration"], Ts,
                            task["kd"] if gains is None else gains.Kd)
        except ValueError as exc:
            key, _, text = str(exc).removeprefix("sliding_mode: ").partition(": ")
            if key == "boundary_layer" and not given("boundary_layer"):  # the default layer, from Kd and the rate
                text = text.replace("give boundary_layer", "give --boundary-layer")
                raise TaskError(f"{where.blame('kd', 'control_rate') if where is not None else '--kd'}: {text}") \
                    from None
            if key not in _SLIDING_KEYS:  # a message without a key of its own: keep all of it
                key, text = "kd", str(exc)
            raise TaskError(f"{blame(key)}: {text}") from None
        return {"sliding_mode": options}
    return {}
