"""Files and flags into a task: the layers, each value checked, then the checks that involve several keys.

A task is read in layers, each later one winning: the command's defaults,
a ``--config`` task file (TOML, keys as the flags with ``_`` for ``-``), a
``gains`` file (what ``python -m rrr_sym.tune`` writes: ``kp``, ``kd``,
``ki``), and the flags: command line > gains file > task file > defaults,
for every key.  The gains file records the controller it was tuned for;
asking for another one (a flag or the task file) is refused.  `Where`
records where each value came from.

Every value, wherever it came from, is checked against its `Key` (type,
length — per joint, or one for all —, range, finiteness, choices) before
any work starts (`check_value`), and a bad one raises `TaskError` naming
where it came from.  A gain the controller has no use for (``ki`` with
``pdg``) is refused too: nothing is ignored.
"""
from __future__ import annotations

import numpy as np

from .._core.files import OutputFolderError, check_output_folder
from ..plan import read_plan
from .moves import default_move, joint_units, limits_text, outside_limits
from .read import read_gains, read_task_file, robot_manifest
from .schema import (CONST_FLAGS, DEFAULT_MOVE_TIME, DIVERGENCE_ANGLE, INTEGRAL_CONTROLLERS, KEYS,
                     LAW_KEYS, MOVE_KEYS, Task, TaskError, Where, controller_name, flag_of)
from .values import as_written, check_value, parse_scenario

def resolve(defaults: dict, config, flags: dict, command: str = "") -> tuple[Task, Where]:
    """Defaults, then the task file ``config`` (or None), then a gains file, then ``flags``: a checked `Task`.

    ``config`` is a task file's path, or its entries already read (a dict of
    ``name: (value, where)``, as `read_task_file` returns: a study's base task).

    ``flags`` is a dict of strings (None = not given).  Returns ``(task,
    where)``: the checked and converted values by key, and where each came
    from (``"--kp"``, ``"task.toml: key 'kp'"``, ``"G.toml: Kp"`` or
    ``"--kp (default)"``), a `Where`, for the messages of later checks.
    ``command`` (``python -m rrr_sym.tune``) names the command in messages.

    ``q0``/``qf`` are not used (None) when ``start``/``target`` are given,
    and are `default_move`'s when neither is given; they stay in the input
    units (``angles``; prismatic joints in m).  A ``gains`` file's ``Kp``,
    ``Kd``, ``Ki`` win over the task file's ``kp``, ``kd``, ``ki`` and lose to
    the flags; its ``controller`` must be the task's controller if one is
    given.  A nonzero ``ki`` with a controller without an integral term is
    refused.
    """
    # a key set by a constant flag (--rad, --no-limits) has no flag of its own name to blame
    raw = {name: (value, f"{CONST_FLAGS[name][0]} not given (default)" if name in CONST_FLAGS
                  else f"{flag_of(name)} (default)", False) for name, value in defaults.items()}
    if config is not None:
        entries = config if isinstance(config, dict) else read_task_file(config, set(defaults), command)
        for name, (value, where) in entries.items():
            raw[name] = (value, where, False)
    for name, value in flags.items():
        if value is not None and name in defaults:
            const = name in CONST_FLAGS
            raw[name] = (value, KEYS[name].flag if not const else CONST_FLAGS[name][0], not const)
    where = Where((name, w) for name, (_, w, _) in raw.items())
    task = {}
    robot_value, robot_where, robot_flag = raw["robot"]
    task["robot"] = check_value(KEYS["robot"], robot_value, robot_where, None, robot_flag)
    manifest = robot_manifest(task["robot"], robot_where)
    n = int(manifest["n"])
    for name in defaults:
        if name in ("robot", "q0", "qf"):
            continue
        value, w, from_flag = raw[name]
        task[name] = None if value is None else check_value(KEYS[name], value, w, n, from_flag)
    units = joint_units(manifest, task["angles"], robot_where)
    _check_moves(task, raw, where, n, manifest)
    if task.get("plan") is not None:
        _apply_plan(task, where, manifest, units)
    if where.is_default("duration"):
        # "the move time + 1 s" (tune: the move time), whether the user or the default move set the move time
        task["duration"] = task["move_time"] + (defaults["duration"] - DEFAULT_MOVE_TIME)
    _check_relations(task, where, n, units)
    _check_joint_limits(task, where, manifest, units)
    if task.get("gains") is not None:
        _apply_gains(task, where, n, command or "python -m rrr_sym.simulate")
    _default_gains(task, where)
    _check_controller_uses(task, where)
    if task.get("e_max") is not None:
        _check_e_max(raw["e_max"], where, units, task["robot"])
    try:
        check_output_folder(task["out"])
    except OutputFolderError as exc:
        raise TaskError(f"{where['out']}: {exc}") from None
    task["n"] = n
    return Task(task), where



def _check_moves(task: dict, raw: dict, where: Where, n: int, manifest: dict) -> None:
    """``q0``/``qf``, unless the move is given by tool points (``start``/``target``), which replace them.

    Each of q0/qf not given is `default_move`'s; without both, its move time
    too where the task keeps the default move time (`resolve` sets the default duration after it).
    """
    given = [name for name in ("q0", "qf") if not where.is_default(name)]
    if task.get("start") is not None or task.get("target") is not None:
        if given:
            points = where.blame("start", "target")
            raise TaskError(f"{where[given[0]]}: give the move either as joint positions (q0, qf) or as tool "
                            f"points (start, target), not both; {points} given too")
        task["q0"] = task["qf"] = None
        return
    for name in given:
        value, w, from_flag = raw[name]
        task[name] = check_value(KEYS[name], value, w, n, from_flag)
    if len(given) < 2:
        try:
            default = dict(zip(("q0", "qf", "move_time"), default_move(manifest, task["robot"], task["angles"])))
        except ValueError as exc:
            missing = [name for name in ("q0", "qf") if name not in given]
            raise TaskError(f"{where[missing[0]]}: {task['robot']}: {exc}; give --q0 and --qf (keys q0 and qf in "
                            f"a task file), or --start and --target") from None
        for name in ("q0", "qf"):
            if name not in given:
                task[name] = default[name]
        if not given and where.is_default("move_time"):
            task["move_time"] = default["move_time"]



def _apply_plan(task: dict, where: Where, manifest: dict, units) -> None:
    """The ``plan`` file's motion in place of the move: refused beside a move key, or when it is not a plan of
    this robot; its endpoints become q0/qf (input units) and its duration the move time."""
    given = [name for name in MOVE_KEYS if name in where and not where.is_default(name)]
    if given:
        raise TaskError(f"{where['plan']}: a plan file gives the whole motion, so {where[given[0]]} cannot be given "
                        f"with it; leave out {', '.join(flag_of(name) for name in given)} (or the plan)")
    try:
        plan = read_plan(task["plan"])
    except ValueError as exc:
        raise TaskError(f"{where['plan']}: {exc}") from None
    if plan.robot != manifest["name"] or plan.trajectory.n != int(manifest["n"]):
        raise TaskError(f"{where['plan']}: {task['plan']} was planned for the robot {plan.robot!r} "
                        f"({plan.trajectory.n} joints), not {manifest['name']!r} ({where['robot']}); plan the motion "
                        f"for {manifest['name']}")
    q0, _, _ = plan.trajectory.evaluate(plan.trajectory.t0)
    qf, _, _ = plan.trajectory.evaluate(plan.trajectory.t0 + plan.duration)
    task["q0"], task["qf"] = units.show("position", q0), units.show("position", qf)
    where["q0"] = where["qf"] = f"the plan {task['plan']} ({where['plan']})"
    task["move_time"] = plan.duration
    where["move_time"] = f"the plan {task['plan']}"



def _check_joint_limits(task: dict, where: Where, manifest: dict, units) -> None:
    """q0/qf within each joint's ``q_limits`` (SI, in the manifest), where the manifest gives them."""
    for name in ("q0", "qf"):
        if task[name] is None:
            continue
        found = outside_limits(units.to_si("position", task[name]), manifest)
        if found is not None:
            j = found[0]
            raise TaskError(f"{where[name]}: joint {j + 1} at {task[name][j]:g} {units.label('position', j)} is "
                            f"outside its limits {limits_text(*found, units)} (q_limits of {task['robot']})")



def _apply_gains(task: dict, where: Where, n: int, command: str = "python -m rrr_sym.simulate") -> None:
    """The gains file's layer: its Kp, Kd, Ki over the task file's, under the flags; its controller must be the task's."""
    path = task["gains"]
    try:
        gains = read_gains(path, n, command)
    except TaskError as exc:
        raise TaskError(f"{where['gains']}: {exc}") from None
    if "controller" in gains:
        tuned_for = gains["controller"]
        if not where.is_default("controller") and task["controller"] != tuned_for:
            raise TaskError(f"{where['controller']}: {task['controller']} asked for, but the gains file {path} "
                            f"({where['gains']}) was tuned for {controller_name(tuned_for)}: drop the controller "
                            f"or give gains tuned for {task['controller']}")
        task["controller"] = tuned_for
        where["controller"] = f"{path}: controller"
    for name, file_key in (("kp", "Kp"), ("kd", "Kd"), ("ki", "Ki")):
        if file_key not in gains or where.is_flag(name):
            continue
        task[name] = gains[file_key]
        where[name] = f"{path}: {file_key}"



def _default_gains(task: dict, where: Where) -> None:
    """Kp and Kd (and pid's Ki) that no layer gave are None: `setup` takes them from the robot
    (`rrr_sym.control.default_gains`)."""
    if "controller" not in task:
        return
    for name in ("kp", "kd") + (("ki",) if task["controller"] == "pid" else ()):
        if where.is_default(name):
            task[name] = None



def _check_e_max(raw, where: Where, units, robot: str) -> None:
    """One ``e_max`` for every joint is refused on a robot with both revolute and prismatic joints (deg and m)."""
    value, _, from_flag = raw
    single = np.ndim(value) == 0 or len(value) == 1
    if single and len(set(units.types)) > 1 and units.n > 1:
        labels = ", ".join(f"joint {j + 1} in {units.label('position', j)}" for j in range(units.n))
        raise TaskError(f"{where['e_max']}: {robot} has revolute and prismatic joints, so one e_max cannot be in "
                        f"both units; give one per joint ({labels}), got {as_written(value, from_flag)}")



def _check_controller_uses(task: dict, where: Where) -> None:
    """A gain or option the controller has no use for is refused: a nonzero ``ki`` needs an integral term, the
    options of adaptive and smc (`LAW_KEYS`) need that controller."""
    if "controller" not in task:
        return
    controller = task["controller"]
    for owner, names in LAW_KEYS.items():
        for name in names:
            if task.get(name) is not None and controller != owner:
                raise TaskError(f"{where[name]}: an option of the controller {controller_name(owner)}, but the "
                                f"controller is {controller_name(controller)} ({where['controller']}); leave it "
                                f"out or use {owner}")
    if controller in LAW_KEYS and task.get("kd") is not None:
        kp = task["kp"] if task.get("kp") is not None else np.ones_like(task["kd"])  # the robot's defaults are > 0
        bad = np.flatnonzero((task["kd"] == 0) & (kp > 0))
        if bad.size:
            shown = f"kp {kp[bad[0]]:g}" if task.get("kp") is not None else "kp from the robot > 0"
            raise TaskError(f"{where['kd']}: {controller_name(controller)} uses Lambda = kp / kd, so kd must be > 0 "
                            f"where kp > 0 (joint {bad[0] + 1}: {shown}, kd 0)")
    if task.get("ki") is None:
        return
    if controller not in INTEGRAL_CONTROLLERS and np.any(task["ki"] != 0):
        others = " or ".join(INTEGRAL_CONTROLLERS)
        raise TaskError(f"{where['ki']}: {controller_name(controller)} has no integral term, so ki "
                        f"{task['ki'].tolist()} would be ignored; use the controller {others} "
                        f"({where['controller']}), or ki = 0")



def _check_relations(task: dict, where: dict, n: int, units) -> None:
    """The checks that involve more than one key."""
    limit = DIVERGENCE_ANGLE * units.scale("position")
    for name in ("q0", "qf"):
        if task[name] is None:  # the move is given by tool points
            continue
        big = np.abs(task[name]) > limit
        if big.any():
            j = int(np.argmax(big))
            unit = units.label("position", j)
            si = f"{DIVERGENCE_ANGLE:g} rad, " if unit == "deg" else ""
            raise TaskError(f"{where[name]}: expected {n} numbers with |q| <= {limit[j]:g} {unit} "
                            f"({si}where a simulation counts as diverged), got {task[name][j]:g} for joint {j + 1}")
    if (task.get("start") is None) != (task.get("target") is None):
        given = "start" if task.get("start") is not None else "target"
        raise TaskError(f"{where[given]}: give both --start and --target (tool points in m), or neither")
    for name in ("kp_bounds", "kd_bounds"):
        if name in task and not task[name][0] < task[name][1]:
            raise TaskError(f"{where[name]}: expected lower < upper, got {task[name][0]:g} >= {task[name][1]:g}")
    if "weights" in task and not np.any(task["weights"]):
        raise TaskError(f"{where['weights']}: expected at least one weight > 0 (all zero makes every gain optimal), "
                        f"got {task['weights'].tolist()}")
    if "scenarios" in task:
        task["scenarios"] = [(spec, parse_scenario(spec, where["scenarios"], task["angles"]))
                             for spec in task["scenarios"]]
        for spec, values in task["scenarios"]:
            for name, kind in (("offset", "revolute"), ("offset_m", "prismatic")):
                if values[name] and kind not in units.types:
                    other = "offset_m (m)" if name == "offset" else "offset (deg, or rad with --rad)"
                    raise TaskError(f"{where['scenarios']}: scenario {spec!r}: {name}: {task['robot']} has no "
                                    f"{kind} joint to offset; use {other}")
    if task.get("zeta_min") is not None and task.get("parametrization") == "natural" and task["zeta_min"] >= 5.0:
        raise TaskError(f"{where['zeta_min']}: expected a damping ratio < 5 with parametrization natural "
                        f"(its upper bound), got {task['zeta_min']:g}")
    # the controller period and the integration step: whole steps, at least one period
    Ts = 1.0 / task["control_rate"]
    substeps = Ts / task["dt"]
    if task["dt"] > Ts * (1 + 1e-9) or abs(substeps - round(substeps)) > 1e-6 * substeps:
        raise TaskError(f"{where.blame('dt', 'control_rate')}: expected an integration step dt that divides the "
                        f"controller period 1/control_rate = {Ts:g} s into whole steps, got dt = {task['dt']:g}")
    if task["duration"] * task["control_rate"] < 0.5:
        raise TaskError(f"{where.blame('duration', 'control_rate')}: expected a duration of at least one "
                        f"controller period (1/control_rate = {Ts:g} s), got {task['duration']:g} s")

