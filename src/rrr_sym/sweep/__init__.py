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

`estimate` says what a study will take (its time from pilot runs timed on
this machine, its disk and the memory of its final table), and `run`
refuses, before any work, a study whose files would not fit on the output
folder's disk or whose final table would not fit in the memory available
(`rrr_sym.sweep.budget`).
"""
from __future__ import annotations

from .budget import LONG_STUDY_SECONDS, MAX_STUDY_SECONDS, Estimate
from .axes import DRAW_BLOCK, MAX_VALUES, OFFSET_MAX_DEG, OFFSET_MAX_M, Axis
from .errors import StudyError, StudyFailed
from .runner import MAX_CSV_RUNS, PILOT_RUNS, PROCESS_STEPS, StudyResult, estimate, run, wants_processes
from .spec import MAX_RECORDED, MAX_RUNS, METRICS, STUDY_FORMAT, STUDY_KEYS, Study, read_study
from .store import folder_state, read_table

__all__ = ["Axis", "Study", "StudyResult", "StudyError", "StudyFailed", "Estimate", "read_study", "run", "estimate",
           "read_table", "folder_state", "wants_processes", "METRICS", "MAX_RUNS", "MAX_CSV_RUNS", "PROCESS_STEPS",
           "PILOT_RUNS", "STUDY_FORMAT", "LONG_STUDY_SECONDS", "MAX_STUDY_SECONDS"]
