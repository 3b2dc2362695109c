"""The command line of ``python -m rrr_sym.sweep`` (console script ``rrr-sweep``).

Exit codes: 0 done, 1 the study stopped on a fault (the chunks written stay:
rerun to finish), 2 bad input (nothing was run), 130 interrupted (Ctrl-C;
the chunks done stay, a rerun skips them), 143 terminated (SIGTERM, likewise).
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys
import time

from .. import _cluster, sweep
from ..sweep import report
from ..task import TaskError
from ._process import run_command

COMMAND = "python -m rrr_sym.sweep"
#: The times (days) beyond which a study needs --long, and is refused.
_DAY, _MONTH = sweep.LONG_STUDY_SECONDS / 86_400, sweep.MAX_STUDY_SECONDS / 86_400


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=COMMAND,
        description="Run a robustness study: a simulate task over grids and random draws of payloads, model "
        "errors, parameters, initial offsets, noise, move times, controllers and gains, on this machine or a Dask "
        "cluster. Writes DIR/table.parquet and table.csv (a row per run: its axis values, status and metrics), "
        "summary.json, the figures, and DIR/chunks/ as it goes: an interrupted study resumes where it stopped.",
        epilog="A study file (TOML) has: task = \"TASK.toml\" and/or a [base] table (the keys of a simulate task "
        "file), an [axes] table (payload = {from = 0, to = 1, num = 11}; controller = {values = [\"ctc\", \"pdg\"]}; "
        "\"plant.m2\" = {distribution = \"normal\", mean = 1.2, std = 0.1}), samples = N (random draws), seed, "
        "metrics, tolerance = {metric = \"max_error\", value = V}, [record] (runs = [...], every = K), [[figure]] "
        "tables and out. See the README. Before it starts, the study's time (from a few pilot runs), disk and final-table "
        "memory are estimated and printed; one that does not fit on the output folder's disk or in the memory "
        f"available, or would take more than {_MONTH:g} days, is refused (exit 2), and one of more than {_DAY:g} "
        "day needs --long. Exit codes: 0 done, 1 the study stopped on a fault, 2 bad input, 130 "
        "interrupted, 143 terminated (the chunks done stay in DIR/chunks; rerun the command to finish).",
    )
    p.add_argument("study", type=pathlib.Path, metavar="STUDY.toml", help="the study file")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the study file's out, else the study "
                   "file's name in the working directory)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on Dask: local:N (a LocalCluster of N worker "
                   "processes on this machine) or the address of a running scheduler, such as tcp://HOST:8786 "
                   "(needs pip install \"rrr_sym[cluster]\"; rrr_sym on every worker)")
    p.add_argument("--workers", metavar="N", help="threads of a local run, or processes for a long study "
                   "(default: the machine's cores)")
    p.add_argument("--chunk-size", metavar="RUNS", help="runs per chunk (default: the study file's chunk_size, "
                   "else the output folder's when resuming, else about 1/64 of the runs, 16 to 1000)")
    p.add_argument("--restart", action="store_true", help="discard what DIR holds (chunks, samples) and start "
                   "again; without it a folder of another study, or of this one with settings that change its rows, "
                   "is refused")
    p.add_argument("--format", choices=("png", "pdf", "svg"), default="png", help="figure format (default png)")
    p.add_argument("--dry-run", action="store_true", help="check the study and say what it would run and take "
                   "(time, from a few pilot runs timed on this machine; disk; the memory of the final table) and "
                   "whether the run would be refused, then stop")
    p.add_argument("--long", action="store_true", help=f"run a study estimated at more than {_DAY:g} day on "
                   f"its workers (refused without it; more than {_MONTH:g} days is refused: split the study or run "
                   "it on a cluster)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def _integer(text, flag: str, lo: int, hi: int):
    if text is None:
        return None
    try:
        value = int(text)
    except ValueError:
        raise TaskError(f"{flag}: expected an integer from {lo} to {hi}, got {text!r}") from None
    if not lo <= value <= hi:
        raise TaskError(f"{flag}: expected an integer from {lo} to {hi}, got {value}")
    return value


class _Progress:
    """One line on stderr, rewritten in place on a terminal (every 5 s otherwise): runs done, rate, ETA."""

    def __init__(self, quiet: bool):
        self.quiet, self.tty = quiet, sys.stderr.isatty()
        self.last, self.first = -math.inf, None

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        if self.quiet:
            return
        if self.first is None:
            self.first = done  # runs already in the folder: not part of this run's rate
            if done:
                print(f"resuming: {done} of {total} runs are done", file=sys.stderr)
            return
        now = time.monotonic()
        if not self.tty and now - self.last < 5.0 and done < total:
            return
        self.last = now
        rate = (done - self.first) / elapsed if elapsed > 0 else 0.0
        eta = f"{(total - done) / rate:.0f} s" if rate > 0 else "?"
        width = 30
        bar = "#" * int(width * done / total) + "." * (width - int(width * done / total))
        line = f"[{bar}] {done}/{total} runs, {rate:.0f} runs/s, {elapsed:.1f} s, ETA {eta}"
        print(("\r" + line) if self.tty else line, end="" if self.tty and done < total else "\n",
              file=sys.stderr, flush=True)


def main(argv=None) -> int:
    """Run the command line; returns the exit code (0, 1, 2, 130 or 143; see the module docstring)."""
    def command(stop):
        args = parser().parse_args(argv)
        import matplotlib

        matplotlib.use("Agg")

        workers = _integer(args.workers, "--workers", 1, 1024)
        chunk_size = _integer(args.chunk_size, "--chunk-size", 1, sweep.MAX_VALUES)
        if args.scheduler is not None and workers is not None:
            raise TaskError("--workers is for a local run; with --scheduler the cluster's workers run the "
                                  "chunks")
        if args.scheduler is not None:
            _cluster.check_scheduler(args.scheduler)
        if args.out is not None and not args.out.strip():
            raise TaskError(f"--out: expected a folder path, got {args.out!r}")
        study = sweep.read_study(args.study, out=args.out, chunk_size=chunk_size)
        groups = len(study.groups)
        say = (lambda *a: None) if args.quiet else print
        header = (f"{study.path}: {study.runs} run{'s' if study.runs > 1 else ''} of {study.robot} ({' x '.join(str(s) for s in study.shape)}), "
                  f"{study.chunks} chunk{'s' if study.chunks > 1 else ''} of {min(study.chunk_size, study.runs)} runs, {groups} loop{'s' if groups > 1 else ''} to build; "
                  f"writing to {study.out}/")
        found = sweep.estimate(study, workers=workers, scheduler=args.scheduler, restart=args.restart)
        if args.dry_run:
            reason = found.refusal(args.long, "--long")
            say("\n".join([header, sweep.folder_state(study)] + found.lines()
                          + ([f"the run would be refused: {reason}"] if reason else [])))
            return
        found.check(args.long, "--long")

        def started(count):  # every check passed and the workers are there: nothing is printed before a refusal
            say("\n".join([header] + (found if found.workers else found.on(count)).lines()))

        progress = _Progress(args.quiet)
        try:
            result = sweep.run(study, scheduler=args.scheduler, workers=workers, progress=progress,
                               restart=args.restart, fmt=args.format, on_start=started,
                               processes=args.scheduler is None and sweep.wants_processes(study, workers))
        except (KeyboardInterrupt, SystemExit):  # Ctrl-C, SIGTERM
            if not args.quiet:
                print(f"\nthe chunks done are in {study.out}/chunks; rerun the same command to finish the study",
                      file=sys.stderr)
            raise
        stop.check()
        if args.quiet:
            return
        print(report.summary_text(result.summary, result.meta))
        timing = result.timing
        if result.computed:
            print(f"{timing['chunks_computed']} chunk{'s' if timing['chunks_computed'] > 1 else ''} of up to "
                  f"{study.chunk_size} runs: "
                  f"{timing['seconds_per_chunk']:.3g} s per chunk on one worker "
                  f"({timing['seconds_per_run'] * 1e3:.3g} ms per run), {timing['build_seconds']:.3g} s building "
                  f"the loops; {timing['workers']} worker{'s' if timing['workers'] > 1 else ''} "
                  f"({timing['scheduler']}){', ' + format(timing['startup_s'], '.2g') + ' s starting it' if timing['startup_s'] else ''}, {timing['wall_s']:.1f} s in all")
        else:
            print("every chunk was in the folder already: nothing computed")
        shown = [p.name for p in result.figures]
        csv = "table.csv, " if len(result.table) <= sweep.MAX_CSV_RUNS else ""
        print(f"wrote table.parquet, {csv}summary.json{', ' + ', '.join(shown) if shown else ''} to "
              f"{result.folder}/" + ("" if csv else f" (no CSV beyond {sweep.MAX_CSV_RUNS} runs: "
                                      "pandas.read_parquet reads the table)"))

    return run_command(command)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
