"""Reading a study file: its base task, axes, samples, record, metrics, tolerance and figures, checked into a `Study`.

`read_study` refuses a bad study before any work starts (a `StudyError`
naming the file and the key); the `Study` it returns holds the resolved
simulate task of each structural group (one loop each), the metric columns
of the table, and the digest of everything that decides the rows (a folder
of another digest is not resumed).
"""
from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import os
import pathlib
from dataclasses import dataclass

import numpy as np

from .. import __version__, load

from .._core import files
from .. import task as tasks
from .._core.validate import describe
from .._study_table import column_names, column_units, columns_of, check_figures, metric_unit_of, split_metric
from ..model import added_payload, scaled_inertia
from ..model.units import JointUnits, joint_types
from ..simulate.metrics import STUDY_METRICS
from .axes import MAX_VALUES, checked_number, check_conflicts, read_axis
from .errors import StudyError

__all__ = ["Study", "read_study", "STUDY_FORMAT", "METRICS", "METRIC_QUANTITY", "MAX_RUNS", "MAX_LOOPS", "MAX_RECORDED",
           "STUDY_KEYS", "STRUCTURAL"]


#: The format of ``study.json`` and of the chunk files; a folder of another format is not resumed.
STUDY_FORMAT = 1
#: The metrics a study can keep per run (one column per joint, ``energy`` one column): the metric registry's.
METRICS = tuple(m.name for m in STUDY_METRICS)
#: The quantity (`rrr_sym.model.units.QUANTITIES`) of each per-joint metric, or its fixed unit.
METRIC_QUANTITY = {m.name: m.quantity for m in STUDY_METRICS}
#: The largest study (runs): more is a study to split.
MAX_RUNS = 100_000_000
#: The most loops a study builds (one per value of its structural axes together, each compiled).
MAX_LOOPS = 1000
#: Runs whose samples a study may keep.
MAX_RECORDED = 1000
#: The keys of a study file.
STUDY_KEYS = ("task", "base", "axes", "samples", "seed", "chunk_size", "metrics", "tolerance", "record", "figure",
              "out")
#: Keys of a simulate task that a study's base task does not take, and why.
_NOT_IN_BASE = {"out": "the study's output folder is the study file's out (or --out)",
                "format": "the figure format is --format",
                "animate": "a study writes no animation",
                "backend": "a study runs the compiled loop",
                "record_every": "the study's [record] every keeps samples",
                "seed": "the study's seed seeds its noise too"}
#: Axes that change the loop's structure (a loop each), and the task key each sets.
STRUCTURAL = ("controller", "move_time", "gains")
#: The keys of an axis' table (a table without any of them under ``plant``, ``kp`` ... holds axes: plant.m2).
_SPEC_KEYS = {"values", "from", "to", "num", "scale", "distribution", "low", "high", "mean", "std"}


@dataclass(frozen=True)
class Study:
    """A checked study, ready to run (`read_study`).

    Attributes
    ----------
    path : pathlib.Path
        The study file.
    robot : str
        The base task's robot.
    n : int
        Its number of joints.
    axes : tuple of Axis
    samples : int
        Random draws (the innermost index of the runs); 1 without random axes or noise.
    seed : int
    runs : int
        The number of runs: the product of the grid and value axes' sizes times ``samples``.
    chunk_size : int
    metrics : tuple of str
        The metrics kept (a subset of `METRICS`).
    record_every : int
        With ``recorded`` runs, every this many controller samples of them are kept.
    recorded : tuple of int
        The runs whose samples are written (``out/samples/run-NNNNNN.npz``).
    tolerance : dict or None
        ``{"metric", "value", "unit"}``: what the summary counts as within tolerance.
    figures : tuple of dict
        The checked figure specs (`rrr_sym._study_table.check_figures`).
    out : pathlib.Path
        The output folder.
    groups : dict
        The resolved simulate task of each structural group (a tuple of the values of the
        ``controller``, ``move_time`` and ``gains`` axes present), JSON-safe.
    base_units : dict
        ``angles`` (the unit of the offsets) and ``units`` (of the metrics).
    noise : bool
        Whether any run has measurement noise (the loops then take it as an input).
    types : tuple of str
        The joint types (``revolute``/``prismatic``).
    digest : str
        The hash of everything that decides the rows (not the figures, the tolerance or out).
    """

    path: pathlib.Path
    robot: str
    n: int
    axes: tuple
    samples: int
    seed: int
    runs: int
    chunk_size: int
    metrics: tuple
    record_every: int
    recorded: tuple
    tolerance: dict
    figures: tuple
    out: pathlib.Path
    groups: dict
    base_units: dict
    noise: bool
    types: tuple = ()
    digest: str = ""

    @property
    def chunks(self) -> int:
        """The number of chunks."""
        return -(-self.runs // self.chunk_size)

    @property
    def shape(self) -> tuple:
        """The sizes of the grid and value axes, in order, then ``samples``."""
        return tuple(axis.size for axis in self.axes if axis.kind != "random") + (self.samples,)

    def meta(self) -> dict:
        """``study.json``: what the report functions and a reader of the folder need (see the contract there)."""
        return files.json_safe({
            "format": STUDY_FORMAT, "digest": self.digest, "study": str(self.path), "robot": self.robot, "n": self.n,
            "runs": self.runs, "chunk_size": self.chunk_size, "chunks": self.chunks, "samples": self.samples,
            "seed": self.seed, "units": self.base_units["units"], "angles": self.base_units["angles"],
            "controller": next(iter(self.groups.values()))["controller"],
            "axes": [axis.describe() for axis in self.axes], "metrics": self.metric_columns(),
            "tolerance": self.tolerance, "figures": list(self.figures), "record_every": self.record_every,
            "recorded": list(self.recorded), "groups": [{"key": list(key), "task": task}
                                                         for key, task in self.groups.items()],
        })

    def metric_columns(self) -> list:
        """The metric columns of the table, with their metric, joint (1-based, None for energy) and unit."""
        units = JointUnits(self.types, angles=self.base_units["units"])
        out = []
        for metric in self.metrics:
            quantity = METRIC_QUANTITY[metric]
            if metric == "energy":
                out.append({"column": "energy", "metric": "energy", "joint": None, "unit": "J"})
                continue
            for j in range(self.n):
                unit = quantity if quantity == "s" else units.label(quantity, j)
                out.append({"column": f"{metric}_{j + 1}", "metric": metric, "joint": j + 1, "unit": unit})
        return out


#: The keys of a study's base task and their defaults: a simulate task's.
def _base_defaults() -> dict:
    return dict(tasks.SIMULATE)


_PATH_KEYS = ("gains", "controller_params", "plan")


def _base_entries(data: dict, path: pathlib.Path) -> dict:
    """The base task's entries, ``name: (value, where)``: the ``task`` file's, then the ``base`` table's."""
    allowed = set(_base_defaults())
    entries = {}
    folder = path.parent
    if "task" in data:
        value = data["task"]
        if not isinstance(value, str) or not value.strip():
            raise StudyError(f"{path}: key 'task': expected the path of a simulate task file, got {describe(value)}")
        task_path = folder / value
        if task_path.is_dir():
            raise StudyError(f"{path}: key 'task': {task_path} is a folder; expected a simulate task file")
        if not task_path.is_file():
            raise StudyError(f"{path}: key 'task': the task file {task_path} does not exist")
        for name, (v, where) in tasks.read_task_file(task_path, allowed, "python -m rrr_sym.sweep").items():
            if name in _NOT_IN_BASE:
                raise StudyError(f"{where}: a study's base task does not take {name}: {_NOT_IN_BASE[name]}")
            entries[name] = (v, where)
    base = data.get("base", {})
    if not isinstance(base, dict):
        raise StudyError(f"{path}: key 'base': expected a table of simulate task keys, got {describe(base)}")
    for name, value in _base_defaults().items():  # messages about a default name the study's base task
        if name not in _NOT_IN_BASE and name not in base and name.replace("_", "-") not in base:
            entries.setdefault(name, (value, f"{path}: base.{name} (default)"))
    for raw, v in base.items():
        name = raw.replace("-", "_")
        where = f"{path}: key 'base.{raw}'"
        if name in _NOT_IN_BASE:
            raise StudyError(f"{where}: a study's base task does not take {name}: {_NOT_IN_BASE[name]}")
        if name in STUDY_KEYS and name not in allowed:
            raise StudyError(f"{where}: {name} is a key of the study, not of its base task: put it above the "
                             "[base] table (in TOML a key after a table's header belongs to that table)")
        if name not in allowed:
            close = difflib.get_close_matches(name, sorted(allowed), n=2)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise StudyError(f"{where}: unknown key{hint}; the base task takes the keys of a simulate task file")
        if name in _PATH_KEYS and isinstance(v, str) and v.strip():
            v = str((folder / v).resolve())
        entries[name] = (v, where)
    return entries


def _resolve(entries: dict, overrides: dict) -> tuple:
    """A simulate task from the base entries and a group's ``overrides`` (``name: (value, where)``)."""
    config = dict(entries) | overrides
    try:
        return tasks.resolve(_base_defaults(), config, {}, "python -m rrr_sym.sweep")
    except tasks.TaskError as exc:
        raise StudyError(str(exc)) from None


def _chunk_size(runs: int) -> int:
    """Chunks of about a second or two of work on one core: a few per worker for a small study."""
    return int(min(1000, max(16, math.ceil(runs / 64))))


#: The axes that change the model's parameters, whose values `rrr_sym.Model.with_params` holds to the robot file's
#: rules.
_PARAMETER_TARGETS = ("plant", "model", "payload", "mass_error", "model_error")


def _axis_model(model, axis, value):
    """The model one value of a parameter axis makes of ``model`` (a ValueError for one the robot cannot have)."""
    if axis.target in ("plant", "model"):
        return model.with_params(**{axis.parameter: value})
    if axis.target == "payload":
        return added_payload(model, value)
    return scaled_inertia(model, 1.0 + value)


def read_study(path, out=None, chunk_size=None) -> Study:
    """Read and check a study file (TOML); a `StudyError` naming the file and key before any work starts.

    Parameters
    ----------
    path : str or os.PathLike
        The study file (see `rrr_sym.sweep`'s notes and the README for its keys).
    out : str or os.PathLike, optional
        The output folder, instead of the file's ``out`` (default: the study file's name without its
        suffix, in the working directory).
    chunk_size : int, optional
        Runs per chunk, instead of the file's ``chunk_size``.

    Returns
    -------
    Study
    """
    path = pathlib.Path(path)
    if path.is_dir():
        raise StudyError(f"{path}: expected a study file (TOML), got a folder")
    try:
        data = tasks.read_toml(path, "study file")
    except tasks.TaskError as exc:
        raise StudyError(str(exc)) from None
    for key in data:
        if key not in STUDY_KEYS:
            close = difflib.get_close_matches(key, STUDY_KEYS, n=2)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise StudyError(f"{path}: unknown key {key!r}{hint}; a study file takes {', '.join(STUDY_KEYS)}")
    entries = _base_entries(data, path)
    base, where = _resolve(entries, {})
    model = load(base["robot"])
    angles, units = base["angles"], base.get("units") or base["angles"]
    # axes
    raw_axes = data.get("axes")
    if not isinstance(raw_axes, dict) or not raw_axes:
        raise StudyError(f"{path}: key 'axes': expected a table of axes (such as payload = {{from = 0, to = 1, "
                         f"num = 11}}), got {describe(raw_axes)}")
    flat = {}
    for name, spec in raw_axes.items():
        if name in STUDY_KEYS:
            raise StudyError(f"{path}: axis {name!r}: {name} is a key of the study, not an axis: put it above the "
                             "[axes] table (in TOML a key after a table's header belongs to that table)")
        # `plant.m2 = {...}` (unquoted) is a nested table in TOML: read it as the axis "plant.m2"
        if name in ("plant", "model", "offset", "kp", "kd", "ki") and isinstance(spec, dict) and spec and \
                not set(spec) & _SPEC_KEYS:
            for sub, inner in spec.items():
                flat[f"{name}.{sub}"] = inner
        else:
            flat[name] = spec
    if len(flat) > 32:
        raise StudyError(f"{path}: key 'axes': at most 32 axes, got {len(flat)}")
    _check_count(flat, data.get("samples"), path)
    axes = [read_axis(name, spec, f"{path}: axis {name!r}", model, angles, path.parent) for name, spec in flat.items()]
    check_conflicts(axes, path, model)
    for axis in axes:
        if axis.target in _PARAMETER_TARGETS and axis.kind != "random":
            for v in axis.values:  # a value the robot cannot have is refused now, not run by run
                try:
                    _axis_model(model, axis, v)
                except ValueError as exc:
                    raise StudyError(f"{path}: axis {axis.name!r}: {str(exc).removeprefix('with_params: ')}") \
                        from None
        elif axis.target in _PARAMETER_TARGETS:  # a distribution none of whose values the robot can have
            ends = [end for end in axis.bounds() if math.isfinite(end)]
            refused = []
            for end in ends:
                try:
                    _axis_model(model, axis, end)
                except ValueError as exc:
                    refused.append(str(exc).removeprefix("with_params: "))
            if len(ends) == 2 and len(refused) == 2 and axis.distribution != "normal":
                raise StudyError(f"{path}: axis {axis.name!r}: every value from {ends[0]:g} to {ends[1]:g} is one "
                                 f"the robot cannot have ({refused[0]}); every run would be invalid")
    random = [axis for axis in axes if axis.kind == "random"]
    noise = bool(np.any(np.asarray(base["noise"]) > 0)) or any(a.target in ("noise_q", "noise_qd") for a in axes)
    if "samples" in data:
        samples = checked_number(data["samples"], f"{path}: key 'samples'", lo=1, hi=MAX_RUNS, integer=True)
    elif random:
        raise StudyError(f"{path}: key 'samples': the random axes ({', '.join(a.name for a in random)}) need the "
                         "number of draws, samples = N")
    else:
        samples = 1
    if samples > 1 and not random and not noise:
        raise StudyError(f"{path}: key 'samples': {samples} samples without a random axis or noise would repeat "
                         "the same runs; add a distribution or leave samples out")
    seed = checked_number(data.get("seed", 0), f"{path}: key 'seed'", lo=0, hi=2**63 - 1, integer=True)
    runs = samples
    for axis in axes:
        runs *= axis.size
    # the loops: one per value of the structural axes
    structural = [axis for axis in axes if axis.target in STRUCTURAL]
    groups, group_wheres = {}, {}
    for combination in itertools.product(*[axis.values for axis in structural]):
        overrides = {axis.target: (str((path.parent / v).resolve()) if axis.target == "gains" else v,
                                   f"{path}: axis {axis.name!r} value {v!r}")
                     for axis, v in zip(structural, combination)}
        task, group_where = _resolve(entries, overrides)
        groups[tuple(combination)] = task
        group_wheres[tuple(combination)] = group_where
    record_every, recorded = _read_record(data.get("record"), path, runs)
    for key, task in groups.items():  # the memory of one run as the study runs it: its kept rows, its noise
        steps = max(1, round(task["duration"] * task["control_rate"]))
        kept = dict(task, record_every=record_every if recorded else steps, noise=[1.0, 1.0] if noise else [0.0, 0.0])
        _check_group(kept, tasks.Where(group_wheres[key]), path, axes)
    default_out = path.stem if path.stem != path.name else f"{path.name}-results"
    out_value = out if out is not None else data.get("out", default_out)
    blame = "out" if out is not None else f"{path}: key 'out'" if "out" in data else \
        f"the default output folder {default_out} (the study file's name; give out or --out)"
    if not isinstance(out_value, (str, os.PathLike)) or not str(out_value).strip():
        raise StudyError(f"{blame}: expected a folder path, got {describe(out_value)}")
    try:
        out_path = files.check_output_folder(out_value)
    except files.OutputFolderError as exc:
        raise StudyError(f"{blame}: {exc}") from None
    # chunks, metrics, tolerance, figures
    size = chunk_size if chunk_size is not None else data.get("chunk_size")
    if size is None:  # resuming a folder: its chunks' size, whatever the default would be
        size = _folder_chunk_size(pathlib.Path(out_path))
    size = _chunk_size(runs) if size is None else checked_number(
        size, f"{path}: key 'chunk_size'" if chunk_size is None else "chunk_size", lo=1, hi=MAX_VALUES, integer=True)
    metrics = _read_metrics(data.get("metrics"), path)
    study = Study(path=path, robot=base["robot"], n=model.n, axes=tuple(axes), samples=samples, seed=seed, runs=runs,
                  chunk_size=size, metrics=metrics, record_every=record_every, recorded=recorded, tolerance=None,
                  figures=(), out=pathlib.Path(out_path),
                  groups={k: files.json_safe(dict(v)) for k, v in groups.items()},
                  base_units={"angles": angles, "units": units}, noise=noise, types=joint_types(model))
    study = dataclasses.replace(study, tolerance=_read_tolerance(data.get("tolerance"), path, study))
    study = dataclasses.replace(study, figures=_read_figures(data.get("figure"), path, study))
    return dataclasses.replace(study, digest=_digest(study, model))


def _size_of(spec) -> int:
    """The number of values an ``[axes]`` entry gives, read from its ``num`` or its list without building it
    (1 for a distribution, and for an entry `read_axis` will refuse)."""
    if isinstance(spec, dict) and "values" in spec:
        spec = spec["values"]
    if isinstance(spec, list):
        return max(1, len(spec))
    num = spec.get("num") if isinstance(spec, dict) else None
    return num if isinstance(num, int) and not isinstance(num, bool) and num >= 1 else 1


def _check_count(flat: dict, samples, path: pathlib.Path) -> None:
    """Refuse a study of more than `MAX_RUNS` runs from its axes' sizes alone, before any axis is built."""
    sizes = {name: _size_of(spec) for name, spec in flat.items()}
    runs = math.prod(sizes.values())
    if isinstance(samples, int) and not isinstance(samples, bool) and samples > 1:
        runs *= samples
        sizes["samples"] = samples
    if runs > MAX_RUNS:
        product = " x ".join(f"{name} ({size} values)" if name != "samples" else f"{size} samples"
                             for name, size in sizes.items() if size > 1)
        raise StudyError(f"{path}: {runs:.3g} runs, more than {MAX_RUNS:.0e}: {product}; split the study (fewer "
                         "values, a coarser grid or fewer samples)")
    loops = math.prod(size for name, size in sizes.items() if name in STRUCTURAL)
    if loops > MAX_LOOPS:
        product = " x ".join(f"{name} ({size} values)" for name, size in sizes.items() if name in STRUCTURAL)
        raise StudyError(f"{path}: {loops} loops to build ({product}: a compiled loop per controller, move time and "
                         f"gains file), more than {MAX_LOOPS}; give those axes fewer values")


def _folder_chunk_size(out: pathlib.Path):
    """The chunk size of the study already in ``out`` (its study.json), or None."""
    try:
        size = json.loads((out / "study.json").read_text()).get("chunk_size")
    except (OSError, ValueError, AttributeError):
        return None
    return size if isinstance(size, int) and not isinstance(size, bool) and 1 <= size <= MAX_VALUES else None


def _check_group(task: dict, where, path: pathlib.Path, axes: list) -> None:
    """A group's task, checked as simulate checks one (memory and steps of one run), and its options' axes."""
    try:
        tasks.check_work(task, where)
    except tasks.TaskError as exc:
        raise StudyError(str(exc)) from None
    for axis in axes:
        if axis.target in ("model_error", "model") and task["controller"] == "smc":
            raise StudyError(f"{path}: axis {axis.name!r}: the smc controller's reaching gain and boundary layer "
                             "follow its model of the arm, set once per loop; a study cannot vary that model under "
                             "smc (give model_error in [base], one value per study, or study another controller)")
        if axis.target == "ki" and task["controller"] not in tasks.INTEGRAL_CONTROLLERS:
            raise StudyError(f"{path}: axis {axis.name!r}: the {task['controller']} controller has no integral "
                             f"term (ki is for {', '.join(tasks.INTEGRAL_CONTROLLERS)})")


def _read_metrics(value, path) -> tuple:
    if value is None:
        return METRICS
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise StudyError(f"{path}: key 'metrics': expected a list of metric names ({', '.join(METRICS)}), got "
                         f"{describe(value)}")
    for v in value:
        if v not in METRICS:
            raise StudyError(f"{path}: key 'metrics': unknown metric {v!r}; expected {', '.join(METRICS)}")
    if len(set(value)) != len(value):
        raise StudyError(f"{path}: key 'metrics': a metric is given twice: {describe(value)}")
    return tuple(m for m in METRICS if m in value)


def _read_record(value, path, runs: int) -> tuple:
    """``[record]``: ``every`` (controller samples) and ``runs`` (indices, or "all" for a small study)."""
    if value is None:
        return 1, ()
    if not isinstance(value, dict) or not set(value) <= {"every", "runs"} or "runs" not in value:
        raise StudyError(f"{path}: key 'record': expected a table with runs = [indices] (and every = K), got "
                         f"{describe(value)}")
    every = checked_number(value.get("every", 1), f"{path}: key 'record.every'", lo=1, hi=1e9, integer=True)
    chosen = value["runs"]
    if chosen == "all":
        if runs > MAX_RECORDED:
            raise StudyError(f"{path}: key 'record.runs': \"all\" keeps the samples of every run, at most "
                             f"{MAX_RECORDED}; this study has {runs}: list the runs to keep")
        return every, tuple(range(runs))
    if not isinstance(chosen, list) or not chosen or len(chosen) > MAX_RECORDED:
        raise StudyError(f"{path}: key 'record.runs': expected a list of 1 to {MAX_RECORDED} run indices (or "
                         f"\"all\"), got {describe(chosen)}")
    out = []
    for i, r in enumerate(chosen):
        out.append(checked_number(r, f"{path}: key 'record.runs[{i}]'", lo=0, hi=runs - 1, integer=True))
    if len(set(out)) != len(out):
        raise StudyError(f"{path}: key 'record.runs': a run is listed twice")
    return every, tuple(sorted(out))


def _metric_column(name: str, study: Study, where: str) -> dict:
    """``max_error`` (over the joints, when they share a unit), ``max_error_2`` (joint 2),
    ``max_error_revolute`` (one kind of joint) or ``energy``: its metric, joint and unit (the report's names)."""
    columns = study.metric_columns()
    names, units = column_names(columns), column_units(columns)
    split = split_metric(name) if isinstance(name, str) else None
    read = columns_of(name, names, units) if split else []
    if not read or not set(read) <= set(names) or split[0] not in study.metrics:
        raise StudyError(f"{where}: unknown metric {name!r}; expected one the study keeps ({', '.join(study.metrics)}), "
                         f"a joint's, such as {study.metrics[0]}_1, or a kind of joint's, such as "
                         f"{study.metrics[0]}_revolute")
    try:
        unit = metric_unit_of(name, names, units)
    except ValueError as exc:
        raise StudyError(f"{where}: {str(exc).removeprefix('metric: ')}") from None
    joint = split[1] if isinstance(split[1], int) else None
    return {"metric": split[0], "joint": joint, "unit": unit}


def _read_tolerance(value, path, study: Study):
    if value is None:
        return None
    where = f"{path}: key 'tolerance'"
    if not isinstance(value, dict) or set(value) != {"metric", "value"}:
        raise StudyError(f"{where}: expected {{metric = \"max_error\", value = V}}, got {describe(value)}")
    if not isinstance(value["metric"], str):
        raise StudyError(f"{where}: metric: expected a metric name, got {describe(value['metric'])}")
    column = _metric_column(value["metric"], study, where)
    limit = checked_number(value["value"], f"{where}: value", lo=0.0)
    return {"metric": value["metric"], "value": limit, "unit": column["unit"]}


def _read_figures(value, path, study: Study) -> tuple:
    if value is None:
        value = []
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise StudyError(f"{path}: key 'figure': expected [[figure]] tables, got {describe(value)}")
    meta = study.meta()
    try:
        return tuple(check_figures(value, meta["axes"], meta["metrics"], study.n, tolerance=study.tolerance))
    except ValueError as exc:
        raise StudyError(f"{path}: {exc}") from None


def _digest(study: Study, model) -> str:
    """The hash of what decides the rows: the groups' tasks, the axes, the draws, the metrics kept, the model."""
    decides = {"format": STUDY_FORMAT, "groups": [[list(k), v] for k, v in study.groups.items()],
               "axes": [a.describe() for a in study.axes], "samples": study.samples, "seed": study.seed,
               "chunk_size": study.chunk_size, "metrics": list(study.metrics), "record_every": study.record_every,
               "recorded": list(study.recorded), "units": study.base_units, "noise": study.noise,
               "model": model.manifest.get("input_sha256"), "params": model.params.tolist(),
               "version": __version__}
    return hashlib.sha256(json.dumps(files.json_safe(decides), sort_keys=True).encode()).hexdigest()[:20]
