"""The task: what one run of simulate or tune does, read from files and flags, checked, and built into models.

A task is read in layers, each later one winning: the command's defaults
(`SIMULATE`, `TUNE`), a task file (TOML, keys as the flags with ``_`` for
``-``), a gains file (what ``python -m rrr_sym.tune`` writes) and the flags
(`resolve`).  Every value is checked against its `Key` before any work
starts; a bad one raises `TaskError` (a ValueError) naming where it came
from, what was expected and what was found::

    task.toml: key 'kp': expected 3 numbers in [0, 1e+09] (or one for all), got 'abc'
    --noise: expected 2 numbers >= 0, got 'nan 0'

The result is a read-only `Task` (a Mapping whose keys are also
attributes) and a `Where` (the source of each value).  `setup` builds the
model, the plant, the controller's model, the trajectory and the gains of
a task; the command lines (`rrr_sym.cli`) and the studies
(`rrr_sym.sweep`) share all of it.

>>> from rrr_sym.task import SIMULATE, resolve, setup
>>> task, where = resolve(SIMULATE, None, {"kp": ["300"]})      # doctest: +SKIP
>>> task.kp, where["kp"]                                          # doctest: +SKIP
(array([300., 300., 300.]), '--kp')
>>> model, plant, controller_model, trajectory, gains = setup(task, where)   # doctest: +SKIP
"""
from .build import (controller_params_model, endpoints, input_units, law_options, output_units, setup,
                    task_as_run)
from .moves import LIMIT_SLACK, default_move, joint_units, limits_text, outside_limits
from .read import format_gains, read_gains, read_task_file, read_toml, robot_manifest
from .resolve import resolve
from .schema import (CONST_FLAGS, CONTROLLER_NAMES, DEFAULT_MOVE_TIME, DIVERGENCE_ANGLE, GAIN_MAX,
                     INTEGRAL_CONTROLLERS, KEYS, LAW_KEYS, MOVE_KEYS, PLAN_KEYS, POINT_MAX, SCENARIO_OFFSET_M_MAX,
                     SCENARIO_OFFSET_MAX, SEED_MOVE, SIMULATE, SIMULATE_ONLY, TUNE, Key, Task, TaskError, Where,
                     controller_name, flag_of)
from .values import as_written, check_value, parse_scenario, scenario_offsets
from .work import MAX_STEPS, check_work

__all__ = ["Task", "Where", "TaskError", "Key", "KEYS", "PLAN_KEYS", "SIMULATE", "TUNE", "SIMULATE_ONLY", "LAW_KEYS",
           "MOVE_KEYS", "CONST_FLAGS", "CONTROLLER_NAMES", "INTEGRAL_CONTROLLERS", "GAIN_MAX",
           "DEFAULT_MOVE_TIME", "SEED_MOVE", "DIVERGENCE_ANGLE", "SCENARIO_OFFSET_MAX", "SCENARIO_OFFSET_M_MAX",
           "POINT_MAX", "LIMIT_SLACK", "MAX_STEPS", "flag_of", "controller_name", "check_value", "as_written",
           "parse_scenario", "scenario_offsets", "read_toml", "read_task_file", "read_gains", "format_gains",
           "robot_manifest", "default_move", "joint_units", "outside_limits", "limits_text",
           "resolve", "check_work", "setup", "controller_params_model", "law_options", "input_units",
           "output_units", "endpoints", "task_as_run"]
