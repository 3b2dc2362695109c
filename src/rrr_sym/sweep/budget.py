"""The size of a study: the time, disk and memory it will take, estimated before it runs, and the refusal of one
this machine cannot finish.

`estimate_size` counts what the study writes and holds from its columns and runs alone (nothing is built or
run); `rrr_sym.sweep.estimate` adds the time, from a few pilot runs timed on this machine.  `Estimate.check`
refuses (a `StudyError`, before any work) a study whose disk estimate is more than the output folder's free
disk, whose final table needs more memory than the machine has available, whose time is more than
`MAX_STUDY_SECONDS`, or more than `LONG_STUDY_SECONDS` unless asked for.

Notes
-----
A row of the table holds C columns: ``run``, the axes, ``status``, ``reason``, ``diverged_time``,
``diverged_joint`` and the metric columns (a per-joint metric is n columns).  A number is 8 bytes; a text
column 8 bytes (its offset) and its text (``status``: at most 8 characters, ``reason``: 8 on average, a text
axis: its longest value).  With B bytes a row, R runs (P of them not yet in the folder, in Q chunks):

* disk: the chunk files, P B plus ``PARQUET_FILE_BYTES + PARQUET_COLUMN_BYTES * C`` per file (the footer and
  the schema), ``table.parquet`` as much for R runs, ``table.csv`` up to `MAX_CSV_RUNS` runs
  (``CSV_NUMBER_BYTES`` a number, a text's length and a comma), and the kept samples of the recorded runs
  (`rrr_sym.simulate.estimate_memory` each).  Parquet compresses: the files are usually smaller than this;
* memory: 2 R B, the chunks' frames and the joined table held at once while the final table is put
  together (the table files are written from the chunks, a chunk at a time).
"""
from __future__ import annotations

import dataclasses
import os
import pathlib
import shutil

from ..simulate import available_memory, estimate_memory
from .errors import StudyError
from .spec import Study

__all__ = ["Size", "Estimate", "estimate_size", "free_disk", "LONG_STUDY_SECONDS", "MAX_STUDY_SECONDS", "MAX_CSV_RUNS"]

#: The largest table also written as CSV: Parquet only beyond.
MAX_CSV_RUNS = 1_000_000
#: A study estimated to take longer than this (s) on this machine runs only when asked for (``--long``).
LONG_STUDY_SECONDS = 86_400.0
#: A study estimated to take longer than this (s) on the workers it would have is refused: split it.
MAX_STUDY_SECONDS = 30 * 86_400.0
#: A Parquet file's bytes beyond its cells: per file, and per column (its schema and pandas' metadata), measured
#: on the study tables of 27 and 60 columns (about 600 bytes a column) and rounded up.
PARQUET_FILE_BYTES, PARQUET_COLUMN_BYTES = 1024, 640
#: The most characters of a number in the CSV (the shortest text that reads back the same float64: at most
#: 24) and its comma.
CSV_NUMBER_BYTES = 25
#: The text of a row's ``status`` (at most ``"diverged"``) and of its ``reason`` (empty unless invalid or diverged:
#: a sentence for those few), as bytes a row.
_STATUS_BYTES, _REASON_BYTES = 8, 8


def _bytes(n) -> str:
    """``n`` bytes for a person: ``1000 B``, ``1 KiB``, ``44.7 GiB``."""
    for k, unit in ((4, "TiB"), (3, "GiB"), (2, "MiB"), (1, "KiB")):
        if n >= 1024 ** k:
            return f"{n / 1024 ** k:.3g} {unit}"
    return f"{n:.0f} B"


def _duration(seconds: float) -> str:
    """A duration for a person: ``12 s``, ``3.5 min``, ``7.2 h``, ``2.6 days``."""
    for size, unit in ((86_400, "days"), (3600, "h"), (60, "min")):
        if seconds >= 2 * size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.2g} s"


def free_disk(folder: pathlib.Path) -> int:
    """The bytes free for files in ``folder`` (an existing folder; `shutil.disk_usage`)."""
    return shutil.disk_usage(folder).free


def _existing(path: pathlib.Path) -> pathlib.Path:
    """``path``, or its nearest parent that exists (where a new output folder's files will go)."""
    path = pathlib.Path(os.path.abspath(path))
    while not path.exists() and path.parent != path:
        path = path.parent
    return path


@dataclasses.dataclass(frozen=True)
class Size:
    """What a study writes and holds (see the module's notes), and this machine's room for it.

    Attributes
    ----------
    runs : int
        The study's runs.
    pending : int
        The runs not yet in the output folder.
    columns : int
        The table's columns.
    row_bytes : int
        Bytes of a row in memory (and at most on disk).
    table_bytes : int
        The table in memory: ``runs * row_bytes``.
    disk_bytes : int
        The files still to write: chunks, ``table.parquet``, ``table.csv``, samples.
    memory_bytes : int
        The most memory the final table takes while it is put together.
    folder : pathlib.Path
        The output folder, or its nearest parent that exists.
    free_bytes : int
        Free disk there.
    available_bytes : int or None
        Memory available on this machine now (None where it cannot be read: not checked).
    """

    runs: int
    pending: int
    columns: int
    row_bytes: int
    table_bytes: int
    disk_bytes: int
    memory_bytes: int
    folder: pathlib.Path
    free_bytes: int
    available_bytes: int | None

    def refusal(self) -> str | None:
        """Why this machine cannot finish the study (disk or memory), naming the estimate and the limit; or None."""
        fewer = ("study fewer runs (fewer axis values, a coarser grid, fewer samples), keep fewer metrics (metrics = "
                 "[...]: a per-joint metric is a column per joint), or split the study")
        if self.available_bytes is not None and self.memory_bytes > self.available_bytes:
            return (f"the final table needs about {_bytes(self.memory_bytes)} of memory, more than the "
                    f"{_bytes(self.available_bytes)} available ({self.runs} runs of {self.columns} columns, about "
                    f"{self.row_bytes} B a run, held twice while the chunks are joined); {fewer}")
        if self.disk_bytes > self.free_bytes:
            return (f"the study needs about {_bytes(self.disk_bytes)} of disk, more than the {_bytes(self.free_bytes)} "
                    f"free in {self.folder} (its chunks, table.parquet and table.csv: {self.columns} columns, at most "
                    f"{self.row_bytes} B a run); free some disk, give another --out, or {fewer}")
        return None

    def lines(self) -> list:
        """The disk and memory estimates, a line each."""
        available = "not known" if self.available_bytes is None else _bytes(self.available_bytes)
        return [f"disk: about {_bytes(self.disk_bytes)} for the chunks and the table files, at most {self.row_bytes} "
                f"B a run (free in {self.folder}: {_bytes(self.free_bytes)})",
                f"memory: about {_bytes(self.memory_bytes)} to put the final table together ({self.columns} columns; "
                f"available: {available})"]


def estimate_size(study: Study, pending: int) -> Size:
    """What ``study`` will write and hold with ``pending`` of its runs still to compute (see the module's notes).

    Parameters
    ----------
    study : Study
    pending : int
        The runs not yet in its folder (`Study.runs` for a new folder).

    Returns
    -------
    Size
    """
    text = [max(len(str(v).encode()) for v in axis.values) for axis in study.axes
            if axis.kind != "random" and isinstance(axis.values[0], str)]
    columns = 1 + len(study.axes) + 4 + len(study.metric_columns())
    numbers = columns - len(text) - 2
    row = 8 * columns + _STATUS_BYTES + _REASON_BYTES + sum(text)
    csv_row = CSV_NUMBER_BYTES * numbers + _STATUS_BYTES + _REASON_BYTES + sum(text) + columns
    per_file = PARQUET_FILE_BYTES + PARQUET_COLUMN_BYTES * columns
    chunks = -(-pending // study.chunk_size)
    disk = pending * row + chunks * per_file + study.runs * row + per_file
    if study.runs <= MAX_CSV_RUNS:
        disk += study.runs * csv_row
    if study.recorded:
        disk += len(study.recorded) * max(
            estimate_memory(study.n, task["duration"], task["control_rate"], study.record_every, noise=False)
            for task in study.groups.values())
    folder = _existing(study.out)
    return Size(runs=study.runs, pending=pending, columns=columns, row_bytes=row, table_bytes=study.runs * row,
                disk_bytes=int(disk), memory_bytes=2 * study.runs * row, folder=folder, free_bytes=free_disk(folder),
                available_bytes=available_memory())


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A study's size and its time on the workers it will have, from pilot runs timed on this machine.

    Attributes
    ----------
    size : Size
    workers : int or None
        The workers that share the runs (the cores this machine gives them, or a cluster's); None: not known
        yet (a scheduler's address, before connecting).
    pilot_runs : int
        The runs timed (0: no time estimate).
    run_seconds : float or None
        One run's time on one worker (s), their mean, scaled to the study's mean integration steps a run.
    build_seconds : float
        Building (compiling) one loop, as the pilot's took (s; 0 when it was ready).
    loops : int
        The loops the study builds.

    Notes
    -----
    With P runs still to compute, t = ``run_seconds``, b = ``build_seconds``, L = ``loops`` and W =
    ``workers``, the time is ``seconds`` = b L + t P / W: an estimate, which the machine's load and the runs
    that end early (diverged, invalid) change.
    """

    size: Size
    workers: int | None
    pilot_runs: int
    run_seconds: float | None
    build_seconds: float
    loops: int

    @property
    def work_seconds(self) -> float | None:
        """The runs' time on one worker (s), without building the loops; None without pilot runs."""
        return None if self.run_seconds is None else self.run_seconds * self.size.pending

    @property
    def seconds(self) -> float | None:
        """The study's time on its workers (s; see Notes); None without pilot runs or workers."""
        if self.work_seconds is None or not self.workers:
            return None
        return self.build_seconds * self.loops + self.work_seconds / self.workers

    def on(self, workers: int) -> "Estimate":
        """The same estimate on ``workers`` workers (a cluster's, once connected)."""
        return dataclasses.replace(self, workers=workers)

    def _basis(self) -> str:
        return (f"{self.run_seconds * 1e3:.3g} ms a run from {self.pilot_runs} pilot runs on this machine, "
                f"{self.build_seconds:.2g} s building each of {self.loops} loop{'s' if self.loops > 1 else ''}")

    def lines(self) -> list:
        """The time, disk and memory estimates, a line each (the time's says what it is from)."""
        if self.work_seconds is None:
            time = "estimate: no runs to compute" if not self.size.pending else "estimate: not measured"
        elif self.seconds is None:
            time = (f"estimate: about {_duration(self.work_seconds)} of runs on one worker, shared by the cluster's "
                    f"workers ({self._basis()})")
        else:
            time = (f"estimate: about {_duration(self.seconds)} on {self.workers} worker"
                    f"{'s' if self.workers > 1 else ''} ({self._basis()}; the machine's load changes it)")
        return [time] + self.size.lines()

    def refusal(self, long: bool = False, hint: str = "long=True") -> str | None:
        """Why the study is not run (disk, memory, or its time), naming the estimate and the limit; or None.

        Parameters
        ----------
        long : bool
            Run a study estimated at more than `LONG_STUDY_SECONDS` (up to `MAX_STUDY_SECONDS`).
        hint : str
            How the caller asks for it, in the message (``--long`` on the command line).
        """
        reason = self.size.refusal()
        if reason is not None or self.seconds is None:
            return reason
        took = f"the study would take about {_duration(self.seconds)} on {self.workers} worker" \
            f"{'s' if self.workers > 1 else ''} (estimated from {self._basis()})"
        if self.seconds > MAX_STUDY_SECONDS:
            return f"{took}, more than {_duration(MAX_STUDY_SECONDS)}: split the study or run it on a cluster"
        if self.seconds > LONG_STUDY_SECONDS and not long:
            return (f"{took}, more than {_duration(LONG_STUDY_SECONDS)}: give {hint} to run it, or study fewer runs "
                    "(fewer axis values, a coarser grid, fewer samples), or run it on a cluster")
        return None

    def check(self, long: bool = False, hint: str = "long=True") -> None:
        """Raise a `StudyError` with `refusal`'s reason, if any (see `refusal`)."""
        reason = self.refusal(long, hint)
        if reason is not None:
            raise StudyError(reason)
