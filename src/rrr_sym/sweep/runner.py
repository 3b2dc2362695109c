"""Running a study: its chunk jobs, the chunks written as they come, and the finished folder.

`run` computes the chunks not yet in the study's folder (`rrr_sym._cluster.run_chunks`:
threads, worker processes or Dask), writes each to ``chunks/`` as soon as it is done, then
writes the table (Parquet, and CSV up to `MAX_CSV_RUNS` runs), ``summary.json`` and the figures.
"""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import time
from dataclasses import dataclass

import numpy as np

from .. import _cluster

from .._core import files
from .. import task as tasks
from .._core.validate import choice, describe
from ..plots import plot_study
from ..simulate import SimulationDiverged
from . import budget, report
from .budget import MAX_CSV_RUNS
from .errors import StudyError, StudyFailed
from .groups import Group, cached_group
from .spec import METRIC_QUANTITY, STRUCTURAL, Study, read_study
from .store import chunk_done, chunk_path, need_pandas, parquet_bytes, prepare_folder, read_table, write_csv, \
    write_parquet

__all__ = ["StudyResult", "run", "estimate", "wants_processes", "PROCESS_STEPS", "PILOT_RUNS", "MAX_CSV_RUNS"]

#: A local study of more integration steps than this (all its runs together) is worth worker processes (`wants_processes`).
PROCESS_STEPS = 1e8
#: The runs `estimate` times (the study's first, after an untimed first run that loads the loop), for its time.
PILOT_RUNS = 8
#: A first run longer than this (s) is timed again once only: a long run is measured well by one.
SLOW_RUN_SECONDS = 0.5


@dataclass
class StudyResult:
    """A finished study: its table, its summary and where it was written.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per run (see `rrr_sym.sweep`'s notes), in run order.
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
        files.write_text_atomically(path, self.table.to_csv(index=False))
        return path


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
        study = self.study
        return _compute(study, np.arange(i * study.chunk_size, min(study.runs, (i + 1) * study.chunk_size)))


def _compute(study: Study, runs: np.ndarray) -> dict:
    """The rows of the runs ``runs`` (indices), their recorded runs' results and the time they took."""
    import pandas as pd

    start = time.perf_counter()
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
    structural = [k for k, axis in enumerate(study.axes) if axis.target in STRUCTURAL]
    recorded = {}
    building = waiting = 0.0
    inputs, groups = [], []
    for row, r in enumerate(runs):
        key = tuple(_plain(values[k][row]) for k in structural)
        group, built, waited = cached_group(study, key, int(r) in study.recorded)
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


def _outside_limits(q0: np.ndarray, group: "Group"):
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


def _run_inputs(study: Study, group: Group, values: list, sample: int) -> dict:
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


def _metrics_of(result, group: Group, columns: list) -> np.ndarray:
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
            quantity = METRIC_QUANTITY[metric]
            got[metric] = units.show(quantity, value) if quantity in ("position", "effort") else value
        out[c] = got[metric] if spec["joint"] is None else got[metric][spec["joint"] - 1]
    return out


def wants_processes(study: Study, workers=None) -> bool:
    """Whether a local run of ``study`` on ``workers`` (default: the cores) is long enough for worker processes
    to pay: more than `PROCESS_STEPS` integration steps in all, and more than one worker."""
    workers = (os.cpu_count() or 1) if workers is None else workers
    steps = max(task["duration"] / task["dt"] for task in study.groups.values())
    return workers > 1 and study.runs * steps >= PROCESS_STEPS


def _pending_runs(study: Study) -> int:
    """The runs not yet in the study's folder (every run of a new folder, without looking at 1e5 chunk files)."""
    if not (study.out / "chunks").is_dir():
        return study.runs
    return sum(min(study.runs, (i + 1) * study.chunk_size) - i * study.chunk_size
               for i in range(study.chunks) if not chunk_done(study, i))


def _cores() -> int:
    return os.cpu_count() or 1


def estimate(study: Study, workers=None, scheduler=None, restart: bool = False) -> budget.Estimate:
    """The time, disk and memory ``study`` will take, its time from its first runs timed on this machine.

    Runs the study's first run (building its loop, which a local run then reuses), then times its first
    `PILOT_RUNS` runs; writes nothing.

    Parameters
    ----------
    study : Study
    workers : int, optional
        The local run's workers (default: the machine's cores); at most the cores share the runs.
    scheduler : str, optional
        As for `run`: ``"local:N"`` has N workers (at most the cores), an address's are not known before it is
        reached (`rrr_sym.sweep.budget.Estimate.on` then gives the time).
    restart : bool
        The folder's chunks are to be discarded: every run is to compute.

    Returns
    -------
    rrr_sym.sweep.budget.Estimate
        ``check()`` refuses what this machine cannot finish; ``lines()`` says it.
    """
    if not isinstance(study, Study):
        raise StudyError(f"study: expected a rrr_sym.sweep.Study (read_study), got {describe(study)}")
    pending = study.runs if restart else _pending_runs(study)
    size = budget.estimate_size(study, pending)
    if scheduler is None:
        count = min(_cores(), _cores() if workers is None else workers)
    else:
        where = str(scheduler).strip()
        count = min(_cores(), int(where[6:])) if where.startswith("local:") and where[6:].isdigit() else None
    pilot = np.arange(min(PILOT_RUNS, study.runs)) if pending else np.arange(0)
    run_seconds, build = None, 0.0
    if pilot.size:
        try:
            warm = _compute(study, pilot[:1])  # builds the loop; a loop's first run is several times slower
            if warm["seconds"] > SLOW_RUN_SECONDS:
                pilot = pilot[:2]
            measured = _compute(study, pilot)
        except Exception as exc:  # noqa: BLE001  (the run's own fault, which the study would meet in its first chunk)
            raise StudyFailed(f"the pilot runs of the study failed: {type(exc).__name__}: {exc}") from exc
        values, _ = _axis_values(study, pilot)
        structural = [k for k, axis in enumerate(study.axes) if axis.target in STRUCTURAL]
        keys = [tuple(_plain(values[k][row]) for k in structural) for row in range(pilot.size)]
        steps = {key: task["duration"] / task["dt"] for key, task in study.groups.items()}
        # one run's time, scaled from the pilot's mean steps a run to the study's (its groups run as many runs each)
        scale = np.mean(list(steps.values())) / np.mean([steps[key] for key in keys])
        run_seconds = measured["seconds"] / pilot.size * scale
        build = (warm["build_seconds"] + measured["build_seconds"]) / len(set(keys))
    return budget.Estimate(size=size, workers=count, pilot_runs=int(pilot.size), run_seconds=run_seconds,
                           build_seconds=build, loops=len(study.groups))


def run(study, scheduler=None, workers=None, progress=None, restart: bool = False, fmt: str = "png",
        processes: bool = False, on_start=None) -> StudyResult:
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
    on_start : callable, optional
        ``on_start(workers)`` once the study can start: every check passed, the folder ready, the workers
        there (the LocalCluster started, the scheduler reached), before the first chunk; ``workers`` is how
        many (a cluster's worker threads).

    Returns
    -------
    StudyResult

    Raises
    ------
    StudyError
        Bad arguments, a folder of another study, or a study this machine cannot finish: more disk than the
        output folder has free, or a final table larger than the memory available
        (`rrr_sym.sweep.budget.Size.refusal`), before any work.
    """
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
    need_pandas()
    fmt = choice(fmt, ("png", "pdf", "svg"), "fmt")
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024:
        raise StudyError(f"workers: expected an integer from 1 to 1024, got {describe(workers)}")
    if scheduler is not None:
        _cluster.check_scheduler(scheduler)
    if not isinstance(processes, (bool, np.bool_)):
        raise StudyError(f"processes: expected True or False, got {describe(processes)}")
    if on_start is not None and not callable(on_start):
        raise StudyError(f"on_start: expected a callable on_start(workers), got {describe(on_start)}")
    reason = budget.estimate_size(study, study.runs if restart else _pending_runs(study)).refusal()
    if reason is not None:
        raise StudyError(reason)
    created = not study.out.exists()
    prepare_folder(study, restart)
    pending = [i for i in range(study.chunks) if not chunk_done(study, i)]
    done_runs = study.runs - sum(min(study.runs, (i + 1) * study.chunk_size) - i * study.chunk_size for i in pending)
    total = study.runs
    started = time.perf_counter()
    seconds, building, computed_runs = [], [], [0]

    def on_result(i, result):
        nonlocal done_runs
        for r, sampled in sorted(result["samples"].items()):
            sampled.to_npz(study.out / "samples" / f"run-{r:06d}.npz")
        files.write_bytes_atomically(chunk_path(study.out, i), parquet_bytes(result["table"], {
            "rrr_sym.digest": study.digest, "rrr_sym.chunk": i}))
        seconds.append(result["seconds"])
        building.append(result.get("build_seconds", 0.0))
        computed_runs[0] += len(result["table"])
        done_runs += len(result["table"])
        if progress is not None:
            progress(done_runs, total, time.perf_counter() - started)

    def begin(count):
        if on_start is not None:
            on_start(count)
        if progress is not None:
            progress(done_runs, total, 0.0)

    stats = None
    if not pending:
        begin(workers)
    else:
        try:
            stats = _cluster.run_chunks(_ChunkJob(study), pending, scheduler=scheduler, workers=workers,
                                        on_result=on_result, key_prefix=f"rrr-sym-{study.digest}",
                                        processes=bool(processes) and scheduler is None, on_start=begin)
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


def _finish(study: Study, timing: dict, fmt: str) -> StudyResult:
    table = read_table(study)
    meta = study.meta()
    write_parquet(study, study.out / "table.parquet")
    if len(table) <= MAX_CSV_RUNS:
        write_csv(study, study.out / "table.csv")
    summary = report.summarize(table, meta)
    summary["timing"] = timing
    files.write_text_atomically(study.out / "summary.json", files.to_json(summary))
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
    files.write_text_atomically(study.out / "summary.json", files.to_json(summary))
    return StudyResult(table=table, meta=meta, summary=summary, folder=study.out, figures=list(figures),
                       computed=timing["chunks_computed"], timing=timing)
