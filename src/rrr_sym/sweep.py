"""Robustness studies: parameter sweeps and Monte-Carlo runs of a closed loop, on this machine or a Dask cluster.

>>> from rrr_sym import sweep
>>> study = sweep.read_study("study.toml")            # doctest: +SKIP
>>> result = sweep.run(study)                          # doctest: +SKIP
>>> result.table.groupby("controller").max_error_3.max()   # doctest: +SKIP

A study is a simulate task (the base) and axes over which it varies: grids
(``payload = {from = 0, to = 1, num = 50}``), lists of values, and seeded
random distributions (uniform, normal, log-uniform) over the plant's
parameters (``payload``, ``mass_error``, ``plant.NAME``), the controller's
model (``model_error``, ``model.NAME``), the initial offset from the
reference (``offset``, ``offset_m``, ``offset.J``), measurement noise
(``noise_q``, ``noise_qd``), the move time, the controller, and the gains
(``kp``, ``kd``, ``ki``, ``kp.J``, ..., or ``gains`` files from
``python -m rrr_sym.tune``).  Every run keeps its metrics (those of
`rrr_sym.simulate.SimulationResult`); a run that diverges is a row with
``status = "diverged"``, not the end of the study.

The table has one row per run: the grid and value axes vary in the order of
the study file (the first slowest), and the ``samples`` random draws
innermost.  The random draws depend on the sample's index only, not on the
grid point: every grid point sees the same draws (common random numbers),
so a difference between two grid points is not sampling noise.

Runs are computed in chunks (`Study.chunk_size` runs each), each written to
``out/chunks/`` as Parquet as soon as it is done, so an interrupted study
loses only the chunks in flight: a rerun skips the chunks already written.
The loops take the varied parameters as inputs (`rrr_sym.simulate.ParameterMap`),
so one compiled loop serves every value; only the controller, the move time
and a gains file (which sets the controller) build another loop.
"""
from __future__ import annotations

import dataclasses
import difflib
import hashlib
import io
import itertools
import json
import math
import os
import pathlib
import shutil
import threading
import time
from dataclasses import dataclass

import numpy as np

from . import _files, _inputs, _native
from . import task as tasks
from ._inputs import choice, describe
from .task import TaskError
from .units import JointUnits, joint_types

__all__ = ["Axis", "Study", "StudyResult", "StudyError", "StudyFailed", "read_study", "run", "read_table",
           "folder_state", "wants_processes", "METRICS", "MAX_RUNS", "MAX_CSV_RUNS", "PROCESS_STEPS", "STUDY_FORMAT",
           "main"]

#: The format of ``study.json`` and of the chunk files; a folder of another format is not resumed.
STUDY_FORMAT = 1
#: The metrics a study can keep per run (one column per joint, ``energy`` one column).
METRICS = ("rms_error", "max_error", "final_error", "peak_tau", "time_over_limit", "settling_time", "energy")
#: The quantity (`rrr_sym.units.QUANTITIES`) of each per-joint metric, or its fixed unit.
_METRIC_QUANTITY = {"rms_error": "position", "max_error": "position", "final_error": "position",
                    "peak_tau": "effort", "time_over_limit": "s", "settling_time": "s", "energy": "J"}
#: The largest study (runs): more is a study to split.
MAX_RUNS = 100_000_000
#: Largest number of values of one axis.
MAX_VALUES = 1_000_000
#: A local study of more integration steps than this (all its runs together) is worth worker processes (`wants_processes`).
PROCESS_STEPS = 1e8
#: The largest table also written as CSV (a row is about 300 bytes of text): Parquet only beyond.
MAX_CSV_RUNS = 1_000_000
#: Runs whose samples a study may keep.
MAX_RECORDED = 1000
#: Random draws are made in blocks of this many samples, each from its own seeded generator, so that a
#: chunk draws only its own blocks and the values do not depend on the chunk size or on where it ran.
DRAW_BLOCK = 4096
#: Largest initial offset of a revolute joint (deg), and of a prismatic joint (m), as the tuner's scenarios.
OFFSET_MAX_DEG, OFFSET_MAX_M = 180.0, 1.0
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
_STRUCTURAL = ("controller", "move_time", "gains")
_DISTRIBUTIONS = ("uniform", "normal", "log-uniform")
#: The keys of an axis' table (a table without any of them under ``plant``, ``kp`` ... holds axes: plant.m2).
_SPEC_KEYS = {"values", "from", "to", "num", "scale", "distribution", "low", "high", "mean", "std"}


class StudyError(TaskError):
    """A study that cannot be run: a one-line message naming the file, the key and what was expected
    (a `rrr_sym.task.TaskError`, as a bad task file's)."""


class StudyFailed(RuntimeError):
    """A study stopped by a fault (not by its runs: a diverged run is a row)."""


@dataclass(frozen=True)
class Axis:
    """One axis of a study.

    Attributes
    ----------
    name : str
        As in the study file (``payload``, ``plant.m2``, ``kp.3``).
    kind : {"grid", "values", "random"}
    values : tuple or None
        The grid's or the list's values (numbers, or strings for ``controller`` and ``gains``).
    distribution : str or None
        ``uniform`` (``low``, ``high``), ``normal`` (``mean``, ``std``, optionally ``low``/``high``:
        truncated), ``log-uniform`` (``low``, ``high`` > 0).
    parameters : dict
        The distribution's parameters.
    unit : str
        The unit of its values (``kg``, ``deg``, ``m``, ``s``, ``rad``, or ``""``).
    target : str
        What it sets: ``payload``, ``mass_error``, ``model_error``, ``plant``, ``model``, ``offset``,
        ``noise_q``, ``noise_qd``, ``kp``, ``kd``, ``ki``, ``controller``, ``move_time``, ``gains``.
    joint : int or None
        The joint (0-based) of ``offset.J``, ``kp.J`` ...; None for all joints.
    parameter : str or None
        The parameter of ``plant.NAME`` / ``model.NAME``.
    """

    name: str
    kind: str
    values: tuple = None
    distribution: str = None
    parameters: dict = None
    unit: str = ""
    target: str = ""
    joint: int = None
    parameter: str = None

    @property
    def size(self) -> int:
        """The number of values (grid and values axes); 1 for a random axis (it varies with the sample)."""
        return len(self.values) if self.kind != "random" else 1

    def describe(self) -> dict:
        """The axis as JSON (``study.json``)."""
        out = {"name": self.name, "kind": self.kind, "unit": self.unit, "target": self.target}
        if self.kind == "random":
            out |= {"distribution": self.distribution, "parameters": dict(self.parameters)}
        else:
            out["values"] = list(self.values)
        return out

    def draw(self, seed: int, index: int, samples: np.ndarray) -> np.ndarray:
        """The random values of the samples ``samples`` (indices), from the axis' ``index`` in the study."""
        out = np.empty(len(samples))
        for block in np.unique(samples // DRAW_BLOCK):
            rng = np.random.default_rng([seed, index, int(block)])
            values = self._distribution(rng, DRAW_BLOCK)
            here = samples // DRAW_BLOCK == block
            out[here] = values[samples[here] % DRAW_BLOCK]
        return out

    def _distribution(self, rng, size: int) -> np.ndarray:
        p = self.parameters
        if self.distribution == "uniform":
            return rng.uniform(p["low"], p["high"], size)
        if self.distribution == "log-uniform":
            return np.exp(rng.uniform(math.log(p["low"]), math.log(p["high"]), size))
        from scipy.special import ndtr, ndtri

        # truncated by the inverse CDF: one uniform per value, whatever the bounds
        a = ndtr((p.get("low", -math.inf) - p["mean"]) / p["std"]) if p["std"] > 0 else 0.0
        b = ndtr((p.get("high", math.inf) - p["mean"]) / p["std"]) if p["std"] > 0 else 1.0
        u = rng.uniform(size=size)
        values = p["mean"] + p["std"] * ndtri(a + (b - a) * u)
        return np.clip(values, p.get("low", -math.inf), p.get("high", math.inf))

    def bounds(self) -> tuple:
        """The smallest and largest value it can take (numeric axes)."""
        if self.kind != "random":
            return min(self.values), max(self.values)
        p = self.parameters
        if self.distribution == "normal":
            return p.get("low", -math.inf if p["std"] > 0 else p["mean"]), \
                p.get("high", math.inf if p["std"] > 0 else p["mean"])
        return p["low"], p["high"]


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
        The checked figure specs (`rrr_sym._study_report.check_figures`).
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
        return _files.json_safe({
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
            quantity = _METRIC_QUANTITY[metric]
            if metric == "energy":
                out.append({"column": "energy", "metric": "energy", "joint": None, "unit": "J"})
                continue
            for j in range(self.n):
                unit = quantity if quantity == "s" else units.label(quantity, j)
                out.append({"column": f"{metric}_{j + 1}", "metric": metric, "joint": j + 1, "unit": unit})
        return out


@dataclass
class StudyResult:
    """A finished study: its table, its summary and where it was written.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per run (see the module's notes), in run order.
    meta : dict
        ``study.json``.
    summary : dict
        ``summary.json``: counts, the metrics' spread, the worst runs, the share within tolerance.
    folder : pathlib.Path
    figures : list of pathlib.Path
    computed : int
        Chunks computed in this call (the others were in the folder already).
    timing : dict
        ``chunks_computed``, ``runs_computed``, ``wall_s`` (this call), ``workers``, ``seconds_per_chunk`` and
        ``seconds_per_run`` (on one worker, building the loops not counted: for sizing a cluster),
        ``build_seconds`` (building and compiling the loops, summed over the workers), ``runs_per_chunk``,
        ``scheduler``.
    """

    table: object
    meta: dict
    summary: dict
    folder: pathlib.Path
    figures: list
    computed: int
    timing: dict

    def to_csv(self, path) -> pathlib.Path:
        """The table as CSV, atomically."""
        path = pathlib.Path(path)
        _files.write_text_atomically(path, self.table.to_csv(index=False))
        return path


# ----------------------------------------------------------------------------- reading a study

def _need_pandas(what: str = "a study"):
    try:
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError:
        raise StudyError(f"{what} writes its table as Parquet, which needs pandas and pyarrow: "
                         "pip install \"rrr_sym[sweep]\"") from None


def _number(value, where: str, lo=None, hi=None, lo_open=False, hi_open=False, integer=False):
    """One finite number (bool refused), in range: `rrr_sym._inputs`' checks, as a StudyError naming ``where``."""
    try:
        if integer:
            return _inputs.integer(value, where, lo=lo, hi=hi)
        return _inputs.number(value, where, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open)
    except ValueError as exc:
        raise StudyError(str(exc)) from None


_AXIS_HELP = ("payload, mass_error, model_error, plant.NAME, model.NAME, offset, offset_m, offset.J, noise_q, "
              "noise_qd, move_time, controller, gains, kp, kd, ki, kp.J, kd.J, ki.J")


def _target(name: str, where: str, model, angles: str) -> dict:
    """What axis ``name`` sets, its unit and its range, or StudyError naming it."""
    n = model.n
    kinds = list(joint_types(model))
    head, dot, tail = name.partition(".")
    if name in ("payload",):
        return {"target": "payload", "unit": "kg", "lo": 0.0}
    if name in ("mass_error", "model_error"):
        return {"target": name, "unit": "", "lo": -1.0, "lo_open": True}
    if head in ("plant", "model") and dot:
        if tail not in model.param_names:
            close = difflib.get_close_matches(tail, model.param_names, n=3)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise StudyError(f"{where}: {model.name} has no parameter {tail!r}{hint}; the names are the "
                             f"manifest's ({', '.join(model.param_names[:4])}, ..., payload)")
        return {"target": head, "unit": "", "parameter": tail}
    if name in ("offset", "offset_m"):
        wanted = "revolute" if name == "offset" else "prismatic"
        if wanted not in kinds:
            raise StudyError(f"{where}: {model.name} has no {wanted} joint; "
                             f"{'offset_m' if name == 'offset' else 'offset'} is for its joints, or offset.J")
        limit = OFFSET_MAX_DEG if name == "offset" else OFFSET_MAX_M
        unit = angles if name == "offset" else "m"
        if name == "offset" and angles == "rad":
            limit = math.radians(limit)
        return {"target": "offset", "unit": unit, "lo": -limit, "hi": limit, "kinds": wanted}
    if head in ("offset", "kp", "kd", "ki") and dot:
        try:
            joint = int(tail)
        except ValueError:
            joint = 0
        if not 1 <= joint <= n or str(joint) != tail:
            raise StudyError(f"{where}: expected {head}.J with a joint J from 1 to {n}, got {name!r}")
        if head == "offset":
            revolute = kinds[joint - 1] == "revolute"
            limit = (OFFSET_MAX_DEG if angles == "deg" else math.radians(OFFSET_MAX_DEG)) if revolute \
                else OFFSET_MAX_M
            return {"target": "offset", "unit": angles if revolute else "m", "lo": -limit, "hi": limit,
                    "joint": joint - 1}
        return {"target": head, "unit": "", "lo": 0.0, "hi": tasks.GAIN_MAX, "joint": joint - 1}
    if name in ("kp", "kd", "ki"):
        return {"target": name, "unit": "", "lo": 0.0, "hi": tasks.GAIN_MAX}
    if name in ("noise_q", "noise_qd"):  # SI, as the simulate task's noise
        rate = "/s" if name == "noise_qd" else ""
        unit = " or ".join(u + rate for u, kind in (("rad", "revolute"), ("m", "prismatic")) if kind in kinds)
        return {"target": name, "unit": unit, "lo": 0.0}
    if name == "move_time":
        return {"target": "move_time", "unit": "s", "lo": 0.0, "lo_open": True, "structural": True}
    if name in ("controller", "gains"):
        return {"target": name, "unit": "", "text": True, "structural": True}
    close = difflib.get_close_matches(name, _AXIS_HELP.split(", "), n=2)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    raise StudyError(f"{where}: unknown axis {name!r}{hint}; the axes: {_AXIS_HELP}")


def _read_axis(name: str, spec, where: str, model, angles: str, folder: pathlib.Path) -> Axis:
    """One ``[axes]`` entry checked: a grid, a list of values or a distribution."""
    from .control import CONTROLLERS

    info = _target(name, where, model, angles)
    if isinstance(spec, list):
        spec = {"values": spec}
    if not isinstance(spec, dict):
        raise StudyError(f"{where}: expected a grid {{from = A, to = B, num = N}}, a list of values {{values = "
                         f"[...]}} or a distribution {{distribution = \"uniform\", low = A, high = B}}, got "
                         f"{describe(spec)}")
    keys = set(spec)
    bounds = {k: info[k] for k in ("lo", "hi", "lo_open", "hi_open") if k in info}

    def value(v, at):
        return _number(v, f"{where}: {at}", **bounds)

    if "values" in keys:
        if keys != {"values"}:
            raise StudyError(f"{where}: a list of values takes the key values only, got {', '.join(sorted(keys))}")
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise StudyError(f"{where}: values: expected a non-empty list, got {describe(values)}")
        if len(values) > MAX_VALUES:
            raise StudyError(f"{where}: values: at most {MAX_VALUES} values, got {len(values)}")
        if info.get("text"):
            if not all(isinstance(v, str) and v.strip() for v in values):
                raise StudyError(f"{where}: values: expected strings, got {describe(values)}")
            if name == "controller":
                for v in values:
                    if v not in CONTROLLERS:
                        raise StudyError(f"{where}: values: unknown controller {v!r}; expected "
                                         f"{', '.join(CONTROLLERS)}")
            else:
                for v in values:
                    if not (folder / v).is_file():
                        raise StudyError(f"{where}: values: gains file {folder / v} does not exist")
            checked = tuple(values)
        else:
            checked = tuple(value(v, f"values[{i}]") for i, v in enumerate(values))
        if len(set(checked)) != len(checked):
            raise StudyError(f"{where}: values: a value is given twice ({describe(list(values))}); each run "
                             "would be computed twice")
        return Axis(name, "values", values=checked, unit=info["unit"], target=info["target"],
                    joint=info.get("joint"), parameter=info.get("parameter"))
    if info.get("text"):
        raise StudyError(f"{where}: {name} takes a list of values (values = [...]), got {describe(spec)}")
    if "from" in keys or "to" in keys or "num" in keys:
        allowed = {"from", "to", "num", "scale"}
        if not keys <= allowed or not {"from", "to", "num"} <= keys:
            raise StudyError(f"{where}: a grid takes from, to, num (and scale = \"linear\" or \"log\"), got "
                             f"{', '.join(sorted(keys))}")
        a, b = value(spec["from"], "from"), value(spec["to"], "to")
        num = _number(spec["num"], f"{where}: num", lo=1, hi=MAX_VALUES, integer=True)
        scale = spec.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise StudyError(f"{where}: scale: expected \"linear\" or \"log\", got {describe(scale)}")
        if num == 1 and a != b:
            raise StudyError(f"{where}: a grid of num = 1 from {a:g} to {b:g}: expected from = to, or num >= 2")
        if num > 1 and a == b:
            raise StudyError(f"{where}: a grid of {num} values from {a:g} to {b:g} repeats one value; give "
                             "values = [...] or another range")
        if scale == "log":
            if a <= 0 or b <= 0:
                raise StudyError(f"{where}: a log grid needs from and to > 0, got {a:g} and {b:g}")
            grid = np.geomspace(a, b, num)
        else:
            grid = np.linspace(a, b, num)
        # the values a user would type: 0.05, not 0.04999999999999999; 0 in a grid through zero, not 5.6e-17
        grid[np.abs(grid) <= 1e-12 * max(abs(a), abs(b))] = 0.0
        grid = np.array([float(f"{v:.12g}") for v in grid])
        grid[0], grid[-1] = a, b
        return Axis(name, "grid", values=tuple(float(v) for v in grid), unit=info["unit"], target=info["target"],
                    joint=info.get("joint"), parameter=info.get("parameter"))
    if "distribution" in keys:
        if info.get("structural"):
            raise StudyError(f"{where}: {name} changes the loop (one compiled loop per value): give a grid or "
                             "a list of values, not a distribution")
        kind = spec["distribution"]
        kind = kind.replace("_", "-") if isinstance(kind, str) else kind
        if kind == "loguniform":
            kind = "log-uniform"
        if kind not in _DISTRIBUTIONS:
            raise StudyError(f"{where}: distribution: expected one of {', '.join(_DISTRIBUTIONS)}, got "
                             f"{describe(spec['distribution'])}")
        needed = {"uniform": {"low", "high"}, "log-uniform": {"low", "high"}, "normal": {"mean", "std"}}[kind]
        optional = {"low", "high"} if kind == "normal" else set()
        given = keys - {"distribution"}
        if not needed <= given or not given <= needed | optional:
            raise StudyError(f"{where}: a {kind} distribution takes {', '.join(sorted(needed | optional))}, got "
                             f"{', '.join(sorted(given)) or 'none'}")
        p = {}
        for k in sorted(given):
            p[k] = _number(spec[k], f"{where}: {k}", lo=0.0 if k == "std" else None)
        if kind == "normal":
            if p["std"] == 0:
                raise StudyError(f"{where}: std = 0 draws one value: give values = [{p['mean']:g}]")
            lo, hi = p.get("low", -math.inf), p.get("high", math.inf)
            if lo >= hi or not lo <= p["mean"] + 8 * p["std"] or not hi >= p["mean"] - 8 * p["std"]:
                raise StudyError(f"{where}: expected low < high around the mean, got low = {lo:g}, high = {hi:g} "
                                 f"for mean {p['mean']:g}, std {p['std']:g}")
        elif p["low"] >= p["high"]:
            raise StudyError(f"{where}: expected low < high, got {p['low']:g} and {p['high']:g}")
        if kind == "log-uniform" and p["low"] <= 0:
            raise StudyError(f"{where}: a log-uniform distribution needs low > 0, got {p['low']:g}")
        axis = Axis(name, "random", distribution=kind, parameters=p, unit=info["unit"], target=info["target"],
                    joint=info.get("joint"), parameter=info.get("parameter"))
        lo, hi = axis.bounds()
        for end, text, limit in ((lo, "low", "lo"), (hi, "high", "hi")):
            if limit not in bounds:
                continue
            try:
                value(end, text)
            except StudyError:
                need = ", ".join(f"{'>' if bounds.get(k + '_open') else '>='} {v:g}" if k == "lo" else
                                 f"{'<' if bounds.get(k + '_open') else '<='} {v:g}"
                                 for k, v in (("lo", bounds.get("lo")), ("hi", bounds.get("hi"))) if v is not None)
                raise StudyError(f"{where}: a {kind} distribution can draw values out of {name}'s range ({need}): "
                                 f"bound it with low/high inside it") from None
        return axis
    raise StudyError(f"{where}: expected a grid {{from, to, num}}, values = [...] or distribution = ..., got the keys "
                     f"{', '.join(sorted(keys)) or 'none'}")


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


def _conflicts(axes: list, path: pathlib.Path, model) -> None:
    """Refuse two axes that set the same thing."""
    inertial = set(_inertial_names(model))
    seen = {}
    for axis in axes:
        keys = []
        if axis.target in ("kp", "kd", "ki", "offset"):
            joints = [axis.joint] if axis.joint is not None else list(range(model.n))
            if axis.target == "offset" and axis.joint is None:
                kind = "revolute" if axis.name == "offset" else "prismatic"
                joints = [j for j, t in enumerate(joint_types(model)) if t == kind]
            keys = [(axis.target, j) for j in joints]
        elif axis.target == "payload":
            keys = [("plant", "payload")]
        elif axis.target == "mass_error":
            keys = [("plant", name) for name in inertial]
        elif axis.target == "model_error":
            keys = [("model", name) for name in inertial]
        elif axis.target in ("plant", "model"):
            keys = [(axis.target, axis.parameter)]
        elif axis.target in ("controller", "gains"):
            keys = [("controller",)]
        else:
            keys = [(axis.target,)]
        for key in keys:
            if key in seen:
                raise StudyError(f"{path}: axes {seen[key]!r} and {axis.name!r} both set "
                                 f"{'.'.join(str(k) for k in key)}; keep one")
            seen[key] = axis.name


def _inertial_names(model) -> list:
    """The parameters a mass error scales (`rrr_sym.control.scaled_inertia`): every link's mass and inertia."""
    return [name for i in range(1, model.n + 1)
            for name in [f"m{i}"] + [f"I{i}{ax}" for ax in ("xx", "yy", "zz", "xy", "yz", "xz")]]


def _chunk_size(runs: int) -> int:
    """Chunks of about a second or two of work on one core: a few per worker for a small study."""
    return int(min(1000, max(16, math.ceil(runs / 64))))


def read_study(path, out=None, chunk_size=None) -> Study:
    """Read and check a study file (TOML); a `StudyError` naming the file and key before any work starts.

    Parameters
    ----------
    path : str or os.PathLike
        The study file (see the module's notes and the README for its keys).
    out : str or os.PathLike, optional
        The output folder, instead of the file's ``out`` (default: the study file's name without its
        suffix, in the working directory).
    chunk_size : int, optional
        Runs per chunk, instead of the file's ``chunk_size``.

    Returns
    -------
    Study
    """
    from . import load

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
    axes = [_read_axis(name, spec, f"{path}: axis {name!r}", model, angles, path.parent) for name, spec in flat.items()]
    _conflicts(axes, path, model)
    for axis in axes:
        if axis.target in ("plant", "model") and axis.kind != "random":
            for v in axis.values:  # a value the robot cannot have is refused now, not run by run
                try:
                    model.with_params(**{axis.parameter: v})
                except ValueError as exc:
                    raise StudyError(f"{path}: axis {axis.name!r}: {str(exc).removeprefix('with_params: ')}") \
                        from None
        elif axis.target in ("plant", "model"):  # a distribution none of whose values the robot can have
            ends = [end for end in axis.bounds() if math.isfinite(end)]
            refused = []
            for end in ends:
                try:
                    model.with_params(**{axis.parameter: end})
                except ValueError as exc:
                    refused.append(str(exc).removeprefix("with_params: "))
            if len(ends) == 2 and len(refused) == 2 and axis.distribution != "normal":
                raise StudyError(f"{path}: axis {axis.name!r}: every value from {ends[0]:g} to {ends[1]:g} is one "
                                 f"the robot cannot have ({refused[0]}); every run would be invalid")
    random = [axis for axis in axes if axis.kind == "random"]
    noise = bool(np.any(np.asarray(base["noise"]) > 0)) or any(a.target in ("noise_q", "noise_qd") for a in axes)
    if "samples" in data:
        samples = _number(data["samples"], f"{path}: key 'samples'", lo=1, hi=MAX_RUNS, integer=True)
    elif random:
        raise StudyError(f"{path}: key 'samples': the random axes ({', '.join(a.name for a in random)}) need the "
                         "number of draws, samples = N")
    else:
        samples = 1
    if samples > 1 and not random and not noise:
        raise StudyError(f"{path}: key 'samples': {samples} samples without a random axis or noise would repeat "
                         "the same runs; add a distribution or leave samples out")
    seed = _number(data.get("seed", 0), f"{path}: key 'seed'", lo=0, hi=2**63 - 1, integer=True)
    runs = samples
    for axis in axes:
        runs *= axis.size
    if runs > MAX_RUNS:
        raise StudyError(f"{path}: {runs:.3g} runs, more than {MAX_RUNS:.0e}: split the study (fewer values or "
                         "samples)")
    # the loops: one per value of the structural axes
    structural = [axis for axis in axes if axis.target in _STRUCTURAL]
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
        out_path = _files.check_output_folder(out_value)
    except _files.OutputFolderError as exc:
        raise StudyError(f"{blame}: {exc}") from None
    # chunks, metrics, tolerance, figures
    size = chunk_size if chunk_size is not None else data.get("chunk_size")
    if size is None:  # resuming a folder: its chunks' size, whatever the default would be
        size = _folder_chunk_size(pathlib.Path(out_path))
    size = _chunk_size(runs) if size is None else _number(size, f"{path}: key 'chunk_size'" if chunk_size is None
                                                          else "chunk_size", lo=1, hi=MAX_VALUES, integer=True)
    metrics = _read_metrics(data.get("metrics"), path)
    study = Study(path=path, robot=base["robot"], n=model.n, axes=tuple(axes), samples=samples, seed=seed, runs=runs,
                  chunk_size=size, metrics=metrics, record_every=record_every, recorded=recorded, tolerance=None,
                  figures=(), out=pathlib.Path(out_path),
                  groups={k: _files.json_safe(dict(v)) for k, v in groups.items()},
                  base_units={"angles": angles, "units": units}, noise=noise, types=joint_types(model))
    study = dataclasses.replace(study, tolerance=_read_tolerance(data.get("tolerance"), path, study))
    study = dataclasses.replace(study, figures=_read_figures(data.get("figure"), path, study))
    return dataclasses.replace(study, digest=_digest(study, model))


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
    every = _number(value.get("every", 1), f"{path}: key 'record.every'", lo=1, hi=1e9, integer=True)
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
        out.append(_number(r, f"{path}: key 'record.runs[{i}]'", lo=0, hi=runs - 1, integer=True))
    if len(set(out)) != len(out):
        raise StudyError(f"{path}: key 'record.runs': a run is listed twice")
    return every, tuple(sorted(out))


def _metric_column(name: str, study: Study, where: str) -> dict:
    """``max_error`` (over the joints, when they share a unit), ``max_error_2`` (joint 2),
    ``max_error_revolute`` (one kind of joint) or ``energy``: its metric, joint and unit (the report's names)."""
    from . import _study_report as report

    columns = study.metric_columns()
    names, units = report._columns(columns), report._units(columns)
    split = report._split(name) if isinstance(name, str) else None
    read = report._metric_columns(name, names, units) if split else []
    if not read or not set(read) <= set(names) or split[0] not in study.metrics:
        raise StudyError(f"{where}: unknown metric {name!r}; expected one the study keeps ({', '.join(study.metrics)}), "
                         f"a joint's, such as {study.metrics[0]}_1, or a kind of joint's, such as "
                         f"{study.metrics[0]}_revolute")
    try:
        unit = report.metric_unit_of(name, names, units)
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
    limit = _number(value["value"], f"{where}: value", lo=0.0)
    return {"metric": value["metric"], "value": limit, "unit": column["unit"]}


def _read_figures(value, path, study: Study) -> tuple:
    from ._study_report import check_figures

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
    from . import __version__

    decides = {"format": STUDY_FORMAT, "groups": [[list(k), v] for k, v in study.groups.items()],
               "axes": [a.describe() for a in study.axes], "samples": study.samples, "seed": study.seed,
               "chunk_size": study.chunk_size, "metrics": list(study.metrics), "record_every": study.record_every,
               "recorded": list(study.recorded), "units": study.base_units, "noise": study.noise,
               "model": model.manifest.get("input_sha256"), "params": model.params.tolist(),
               "version": __version__}
    return hashlib.sha256(json.dumps(_files.json_safe(decides), sort_keys=True).encode()).hexdigest()[:20]


# ----------------------------------------------------------------------------- running the chunks

class _Group:
    """The loop of one structural group (controller, move time, gains file) and what its runs share."""

    def __init__(self, study: Study, key: tuple, record_every: int | None):
        from . import load
        from .control import Gains
        from .simulate import ClosedLoop, ParameterMap

        task = study.groups[key]
        model = load(task["robot"])
        _, plant, controller_model, trajectory, gains = tasks.setup(task)
        self.task, self.trajectory, self.n = task, trajectory, model.n
        self.gains = {"kp": gains.Kp.copy(), "kd": gains.Kd.copy(), "ki": gains.Ki.copy()}
        self.Gains = Gains
        axes = study.axes
        names = model.param_names
        inertial = [names.index(name) for name in _inertial_names(model)]
        maps = {}
        for side, columns_of in (("plant", ("payload", "mass_error", "plant")), ("model", ("model_error", "model"))):
            chosen = [a for a in axes if a.target in columns_of]
            if not chosen:
                continue
            if side == "plant":
                base = (model.with_params(payload=model.param("payload")) if any(a.target == "payload" for a in chosen)
                        else plant).params.copy()
            else:
                base = (tasks.controller_params_model(model, task) if any(a.target == "model_error" for a in chosen)
                        else controller_model).params.copy()
            matrix = np.zeros((len(names), len(chosen)))
            for c, axis in enumerate(chosen):
                if axis.target == "payload":
                    matrix[names.index("payload"), c] = 1.0
                elif axis.target in ("mass_error", "model_error"):
                    matrix[inertial, c] = base[inertial]
                else:
                    k = names.index(axis.parameter)
                    base[k] = 0.0
                    matrix[k, c] = 1.0
            maps[side] = (ParameterMap(base, matrix, tuple(a.name for a in chosen)), [axes.index(a) for a in chosen])
        self.maps = maps
        options = tasks.law_options(task, None, controller_model, trajectory)
        steps = round(task["duration"] * task["control_rate"])
        self.loop = ClosedLoop(plant, controller_model, trajectory, task["controller"], duration=task["duration"],
                               control_rate=task["control_rate"], dt=task["dt"], limits=task["limits"],
                               record_every=record_every or max(1, steps), noise=study.noise,
                               plant_map=maps["plant"][0] if "plant" in maps else None,
                               controller_map=maps["model"][0] if "model" in maps else None, **options)
        self.K = self.loop.K
        ref = trajectory.evaluate(0.0)
        self.q0, self.qd0 = np.asarray(ref[0], dtype=float), np.asarray(ref[1], dtype=float)
        self.input_units = tasks.input_units(task, model)
        self.manifest = model.manifest
        self.output_units = JointUnits(model, angles=study.base_units["units"])
        self.types = joint_types(model)
        self.noise_std = np.asarray(task["noise"], dtype=float)


_GROUPS: dict = {}
_GROUPS_LOCK = threading.Lock()


def _group(study: Study, key: tuple, recorded: bool) -> tuple:
    """This process' loop of a group (built once per process and study; the compiled code is cached on disk),
    the seconds this call spent building it (0 when it was ready or another thread built it) and the seconds
    it spent waiting for another thread to."""
    cache_key = (study.digest, key, recorded)
    entry = _GROUPS.get(cache_key)
    if entry is not None and entry["group"] is not None:
        return entry["group"], 0.0, 0.0
    start = time.perf_counter()
    built = False
    with _GROUPS_LOCK:
        if len(_GROUPS) > 64:
            _GROUPS.clear()
        entry = _GROUPS.setdefault(cache_key, {"lock": threading.Lock(), "group": None})
    with entry["lock"]:  # one thread builds a group; the others wait for it, not for every other group
        if entry["group"] is None:
            group = _Group(study, key, study.record_every if recorded else None)
            try:  # compile now, so that the time is the build's, not the first run's
                group.loop._compiled()
            except _native.CompileError:
                pass  # the loop runs in CasADi's virtual machine, and its first run says so
            entry["group"] = group
            built = True
    elapsed = time.perf_counter() - start
    return entry["group"], (elapsed if built else 0.0), (0.0 if built else elapsed)


def _axis_values(study: Study, runs: np.ndarray) -> tuple:
    """Every axis' value for the runs ``runs`` (indices): numbers, or strings for text axes; and each run's
    sample (the index of its random draws)."""
    index = np.unravel_index(runs, study.shape)
    sample = index[-1]
    out, g = [], 0
    for i, axis in enumerate(study.axes):
        if axis.kind == "random":
            out.append(axis.draw(study.seed, i, sample))
        else:
            out.append(np.asarray(axis.values, dtype=object if isinstance(axis.values[0], str) else float)[index[g]])
            g += 1
    return out, sample


@dataclass(frozen=True)
class _ChunkJob:
    """Chunk ``i`` of a study: its rows, its recorded runs' results and the time it took (picklable)."""

    study: Study

    def __call__(self, i: int) -> dict:
        import pandas as pd

        from .simulate import SimulationDiverged

        study = self.study
        start = time.perf_counter()
        runs = np.arange(i * study.chunk_size, min(study.runs, (i + 1) * study.chunk_size))
        values, sample = _axis_values(study, runs)
        columns = {"run": runs.astype(np.int64)}
        for axis, v in zip(study.axes, values):
            columns[axis.name] = v if v.dtype == object else v.astype(float)
        metric_columns = study.metric_columns()
        metrics = np.full((len(runs), len(metric_columns)), np.nan)
        status = np.empty(len(runs), dtype=object)
        reason = np.full(len(runs), "", dtype=object)
        diverged_time = np.full(len(runs), np.nan)
        diverged_joint = np.full(len(runs), np.nan)
        structural = [k for k, axis in enumerate(study.axes) if axis.target in _STRUCTURAL]
        recorded = {}
        building = waiting = 0.0
        inputs, groups = [], []
        for row, r in enumerate(runs):
            key = tuple(_plain(values[k][row]) for k in structural)
            group, built, waited = _group(study, key, int(r) in study.recorded)
            building += built
            waiting += waited
            groups.append(group)
            inputs.append(_run_inputs(study, group, [v[row] for v in values], int(sample[row])))
        for row, (group, kwargs) in enumerate(zip(groups, inputs)):  # as simulate refuses such a q0
            outside = _outside_limits(kwargs["q0"], group)
            if outside is not None:
                status[row], reason[row] = "invalid", outside
        # the runs' starts checked at once per loop (parameters, mass matrices): run() then skips them
        for group in {id(g): g for g in groups}.values():
            rows = [k for k, g in enumerate(groups) if g is group]
            messages = group.loop.check_many(
                [inputs[k]["q0"] for k in rows],
                [inputs[k]["u_plant"] for k in rows] if "plant" in group.maps else None,
                [inputs[k]["u_controller"] for k in rows] if "model" in group.maps else None)
            for k, message in zip(rows, messages):
                if message is not None and status[k] != "invalid":
                    status[k], reason[k] = "invalid", message
        gains_of = {}
        for row, r in enumerate(runs):
            if status[row] == "invalid":
                continue
            group, kwargs = groups[row], inputs[row]
            values_of = (kwargs.pop("Kp"), kwargs.pop("Kd"), kwargs.pop("Ki"))
            key = (id(group),) + tuple(v.tobytes() for v in values_of)
            if key not in gains_of:
                gains_of[key] = group.Gains(*values_of)
            try:
                result = group.loop.run(gains_of[key], **kwargs)
            except SimulationDiverged as exc:
                status[row], reason[row] = "diverged", str(exc)
                diverged_time[row], diverged_joint[row] = exc.time, exc.joint + 1
                continue
            except ValueError as exc:
                status[row], reason[row] = "invalid", str(exc)
                continue
            status[row] = "ok"
            metrics[row] = _metrics_of(result, group, metric_columns)
            if int(r) in study.recorded:
                recorded[int(r)] = result
        columns |= {"status": status, "reason": reason, "diverged_time": diverged_time,
                    "diverged_joint": diverged_joint}
        for c, spec in enumerate(metric_columns):
            columns[spec["column"]] = metrics[:, c]
        table = pd.DataFrame(columns)
        return {"table": table, "seconds": time.perf_counter() - start - building - waiting,
                "build_seconds": building, "samples": recorded}


def _outside_limits(q0: np.ndarray, group: "_Group"):
    """Why a run's start is outside the robot's joint limits (as ``simulate`` says for a q0), or None."""
    found = tasks.outside_limits(q0, group.manifest)
    if found is None:
        return None
    j, lo, hi = found
    units = group.input_units
    shown = units.show("position", q0)
    return (f"the start (the reference's plus the offset) has joint {j + 1} at {shown[j]:.6g} "
            f"{units.label('position', j)}, outside its limits {tasks.limits_text(j, lo, hi, units)}")


def _plain(value):
    return value.item() if isinstance(value, np.generic) else value


def _run_inputs(study: Study, group: _Group, values: list, sample: int) -> dict:
    """The inputs of one run's `ClosedLoop.run` from its axis values."""
    n = group.n
    gains = {name: group.gains[name].copy() for name in ("kp", "kd", "ki")}
    q0 = group.q0.copy()
    std = group.noise_std.copy()
    offsets = np.zeros(n)
    for axis, v in zip(study.axes, values):
        if axis.target in gains:
            if axis.joint is None:
                gains[axis.target][:] = v
            else:
                gains[axis.target][axis.joint] = v
        elif axis.target == "offset":
            joints = [axis.joint] if axis.joint is not None else \
                [j for j, t in enumerate(group.types) if t == ("revolute" if axis.name == "offset" else "prismatic")]
            offsets[joints] = v
        elif axis.target == "noise_q":
            std[0] = v
        elif axis.target == "noise_qd":
            std[1] = v
    q0 = q0 + group.input_units.to_si("position", offsets)
    out = {"Kp": gains["kp"], "Kd": gains["kd"], "Ki": gains["ki"], "q0": q0, "qd0": group.qd0}
    for side, name in (("plant", "u_plant"), ("model", "u_controller")):
        if side in group.maps:
            out[name] = np.array([float(values[k]) for k in group.maps[side][1]])
    if study.noise:
        if np.any(std > 0):
            rng = np.random.default_rng([study.seed, 1_000_003, sample])
            scale = np.concatenate([np.full(n, std[0]), np.full(n, std[1])])
            out["noise"] = rng.standard_normal((group.K + 1, 2 * n)) * scale
        else:
            out["noise"] = np.zeros((group.K + 1, 2 * n))
    return out


def _metrics_of(result, group: _Group, columns: list) -> np.ndarray:
    """One run's metric columns, in the table's units."""
    units = group.output_units
    got = {}
    out = np.empty(len(columns))
    for c, spec in enumerate(columns):
        metric = spec["metric"]
        if metric not in got:
            value = getattr(result, metric)
            if metric == "final_error":
                value = np.abs(value)
            quantity = _METRIC_QUANTITY[metric]
            got[metric] = units.show(quantity, value) if quantity in ("position", "effort") else value
        out[c] = got[metric] if spec["joint"] is None else got[metric][spec["joint"] - 1]
    return out


# ----------------------------------------------------------------------------- the output folder

def _chunk_path(folder: pathlib.Path, i: int) -> pathlib.Path:
    return folder / "chunks" / f"chunk-{i:06d}.parquet"


def _chunk_done(study: Study, i: int) -> bool:
    """Whether chunk ``i`` is in the folder, of this study and complete (a file that cannot be read is redone)."""
    import pyarrow.parquet as pq

    path = _chunk_path(study.out, i)
    if not path.is_file():
        return False
    try:
        meta = pq.read_metadata(path)
        tags = meta.metadata or {}
        rows = min(study.runs, (i + 1) * study.chunk_size) - i * study.chunk_size
        return tags.get(b"rrr_sym.digest") == study.digest.encode() and tags.get(b"rrr_sym.chunk") == str(i).encode() \
            and meta.num_rows == rows
    except Exception:  # noqa: BLE001  (any unreadable file is recomputed, never trusted)
        return False


def _parquet_bytes(table, tags: dict) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata((arrow.schema.metadata or {}) | {k.encode(): str(v).encode()
                                                                           for k, v in tags.items()})
    sink = io.BytesIO()
    pq.write_table(arrow, sink)
    return sink.getvalue()


def _prepare_folder(study: Study, restart: bool) -> None:
    """The output folder for this study: new, or one of the same study (resumed), or restarted; else refused."""
    folder = study.out
    marker = folder / "study.json"
    if marker.is_file():
        try:
            old = json.loads(marker.read_text())
            same = old.get("format") == STUDY_FORMAT and old.get("digest") == study.digest
        except (OSError, ValueError):
            same = False
        if not same and not restart:
            raise StudyError(f"{folder}: holds the results of another study, or of this one with settings that "
                             f"change its rows{_what_differs(old, study)} (study.json); rerun with --restart to "
                             "discard them, or give another --out")
        if restart:
            shutil.rmtree(folder / "chunks", ignore_errors=True)
            shutil.rmtree(folder / "samples", ignore_errors=True)
    elif folder.exists() and any(folder.iterdir()):
        raise StudyError(f"{folder}: the folder exists and is not a study's (no study.json); give another --out "
                         "or an empty folder")
    (folder / "chunks").mkdir(parents=True, exist_ok=True)
    if study.recorded:
        (folder / "samples").mkdir(exist_ok=True)
    _files.write_text_atomically(marker, _files.to_json(study.meta()))


def _what_differs(old: dict, study: Study) -> str:
    """A hint at what changed since the folder's study.json (the keys a user edits most), or ''."""
    new = study.meta()
    if not isinstance(old, dict):
        return ""
    for key, text in (("study", "another study file"), ("chunk_size", "another chunk size"),
                      ("axes", "other axes"), ("samples", "another number of samples"), ("seed", "another seed"),
                      ("groups", "another base task"), ("metrics", "other metrics"), ("recorded", "other [record] runs")):
        if old.get(key) != new.get(key):
            if key == "chunk_size":
                return f": {text} ({old.get(key)} there, {new.get(key)} now; --chunk-size {old.get(key)} resumes it)"
            return f": {text}"
    return ""


def folder_state(study: Study) -> str:
    """What the output folder holds for this study: a line for ``--dry-run``."""
    marker = study.out / "study.json"
    if not study.out.exists() or (not marker.is_file() and not any(study.out.iterdir())):
        return f"{study.out}/ is new"
    if not marker.is_file():
        return f"{study.out}/ exists and is not a study's: the run would refuse it"
    try:
        old = json.loads(marker.read_text())
        same = old.get("format") == STUDY_FORMAT and old.get("digest") == study.digest
    except (OSError, ValueError):
        old, same = None, False
    if not same:
        return (f"{study.out}/ holds another study{_what_differs(old, study)}: the run would refuse it "
                "(--restart discards it)")
    done = sum(_chunk_done(study, i) for i in range(study.chunks))
    return f"{study.out}/ holds this study: {done} of {study.chunks} chunks done"


def wants_processes(study: Study, workers=None) -> bool:
    """Whether a local run of ``study`` on ``workers`` (default: the cores) is long enough for worker processes
    to pay: more than `PROCESS_STEPS` integration steps in all, and more than one worker."""
    workers = (os.cpu_count() or 1) if workers is None else workers
    steps = max(task["duration"] / task["dt"] for task in study.groups.values())
    return workers > 1 and study.runs * steps >= PROCESS_STEPS


def run(study, scheduler=None, workers=None, progress=None, restart: bool = False, fmt: str = "png",
        processes: bool = False) -> StudyResult:
    """Run a study (the chunks not yet in its folder), then write its table, summary and figures.

    Parameters
    ----------
    study : Study, or a path
        A `read_study` result, or a study file to read.
    scheduler : str, optional
        None: this machine (a thread per worker); ``"local:N"``: a Dask LocalCluster of N processes;
        ``"tcp://HOST:PORT"``: a running Dask scheduler (see `rrr_sym._cluster.run_chunks`).
    workers : int, optional
        Threads of the local run (default: the machine's cores).
    progress : callable, optional
        ``progress(done_runs, total_runs, elapsed_s)`` after every chunk.
    restart : bool
        Discard what the folder holds (chunks, samples) and start again, also the results of another study (or
        of other settings), which are otherwise refused.
    fmt : {"png", "pdf", "svg"}
        The figures' format.
    processes : bool
        A local run on worker processes instead of threads (default False): they scale better over the
        cores, the Python around each run holding the GIL, and their start (a second or two) pays for a
        long study (`wants_processes`; the command decides by it). A script that asks for them needs the
        ``if __name__ == "__main__":`` guard every program that spawns processes needs.

    Returns
    -------
    StudyResult
    """
    from . import _cluster

    if isinstance(study, (str, os.PathLike)):
        study = read_study(study)
    if not isinstance(study, Study):
        raise StudyError(f"study: expected a rrr_sym.sweep.Study (read_study) or a study file's path, got "
                         f"{describe(study)}")
    if progress is not None and not callable(progress):
        raise StudyError(f"progress: expected a callable progress(done_runs, total_runs, elapsed_s), got "
                         f"{describe(progress)}")
    if scheduler is not None and workers is not None:
        raise StudyError("workers: for a run on this machine; with a scheduler, the cluster's workers run the chunks")
    _need_pandas()
    fmt = choice(fmt, ("png", "pdf", "svg"), "fmt")
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024:
        raise StudyError(f"workers: expected an integer from 1 to 1024, got {describe(workers)}")
    if scheduler is not None:
        _cluster.check_scheduler(scheduler)
    created = not study.out.exists()
    _prepare_folder(study, restart)
    pending = [i for i in range(study.chunks) if not _chunk_done(study, i)]
    done_runs = study.runs - sum(min(study.runs, (i + 1) * study.chunk_size) - i * study.chunk_size for i in pending)
    total = study.runs
    started = time.perf_counter()
    seconds, building, computed_runs = [], [], [0]

    def on_result(i, result):
        nonlocal done_runs
        for r, sampled in sorted(result["samples"].items()):
            sampled.to_npz(study.out / "samples" / f"run-{r:06d}.npz")
        _files.write_bytes_atomically(_chunk_path(study.out, i), _parquet_bytes(result["table"], {
            "rrr_sym.digest": study.digest, "rrr_sym.chunk": i}))
        seconds.append(result["seconds"])
        building.append(result.get("build_seconds", 0.0))
        computed_runs[0] += len(result["table"])
        done_runs += len(result["table"])
        if progress is not None:
            progress(done_runs, total, time.perf_counter() - started)

    if progress is not None:
        progress(done_runs, total, 0.0)
    stats = None
    if not isinstance(processes, (bool, np.bool_)):
        raise StudyError(f"processes: expected True or False, got {describe(processes)}")
    if pending:
        try:
            stats = _cluster.run_chunks(_ChunkJob(study), pending, scheduler=scheduler, workers=workers,
                                        on_result=on_result, key_prefix=f"rrr-sym-{study.digest}",
                                        processes=bool(processes) and scheduler is None)
        except _cluster.ChunkFailed as exc:  # a fault in a chunk: the chunks written stay for a rerun
            raise StudyFailed(f"the study stopped: {exc}") from exc
        except _cluster.ClusterUnavailable as exc:
            if computed_runs[0]:  # the cluster was lost on the way: the chunks written stay for a rerun
                raise StudyFailed(f"the study stopped: {exc}; the chunks done are in {study.out / 'chunks'}, "
                                  "rerun to finish") from exc
            if created:  # nothing ran: leave nothing behind for an address that did not answer
                shutil.rmtree(study.out, ignore_errors=True)
            raise
    wall = time.perf_counter() - started
    timing = {"chunks_computed": len(pending), "runs_computed": computed_runs[0], "wall_s": wall,
              "chunks_wall_s": stats.wall_seconds if stats else 0.0,
              "startup_s": stats.startup_seconds if stats else 0.0,
              "workers": stats.workers if stats else workers,
              "seconds_per_chunk": float(np.mean(seconds)) if seconds else None,
              "seconds_per_run": float(np.sum(seconds) / computed_runs[0]) if computed_runs[0] else None,
              "build_seconds": float(np.sum(building)), "runs_per_chunk": study.chunk_size,
              "scheduler": scheduler or ("local processes" if processes else "local threads")}
    return _finish(study, timing, fmt=fmt)


def read_table(study: Study):
    """The study's table from its chunk files, in run order (every chunk must be there)."""
    import pandas as pd
    import pyarrow.parquet as pq

    parts = []
    for i in range(study.chunks):
        if not _chunk_done(study, i):
            raise StudyFailed(f"{_chunk_path(study.out, i)}: missing or incomplete; rerun the study to compute it")
        parts.append(pq.read_table(_chunk_path(study.out, i)).to_pandas())
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    if not np.array_equal(table["run"].to_numpy(), np.arange(study.runs)):
        raise StudyFailed(f"{study.out}: the chunks do not hold every run once, in order; rerun with --restart")
    return table


def _finish(study: Study, timing: dict, fmt: str) -> StudyResult:
    from . import _study_report as report
    from .plots import plot_study

    table = read_table(study)
    meta = study.meta()
    _files.write_bytes_atomically(study.out / "table.parquet", _parquet_bytes(table, {"rrr_sym.digest": study.digest}))
    if len(table) <= MAX_CSV_RUNS:
        _files.write_text_atomically(study.out / "table.csv", table.to_csv(index=False))
    summary = report.summarize(table, meta)
    summary["timing"] = timing
    _files.write_text_atomically(study.out / "summary.json", _files.to_json(summary))
    previous = study.out / "summary.json"
    try:
        earlier = json.loads(previous.read_text()).get("figures", []) if previous.is_file() else []
    except (OSError, ValueError):
        earlier = []
    figures = plot_study(table, meta, study.out, fmt=fmt)
    drawn = {path.name for path in figures}
    for name in earlier if isinstance(earlier, list) else []:
        stale = study.out / str(name)
        if isinstance(name, str) and name not in drawn and stale.parent == study.out and stale.is_file():
            stale.unlink()  # a figure of other specs or another format: it no longer shows this table
    summary["figures"] = sorted(drawn)
    _files.write_text_atomically(study.out / "summary.json", _files.to_json(summary))
    return StudyResult(table=table, meta=meta, summary=summary, folder=study.out, figures=list(figures),
                       computed=timing["chunks_computed"], timing=timing)


if __name__ == "__main__":
    from .cli.sweep import main

    raise SystemExit(main())
