"""``python -m rrr_sym.simulate --compare DIR DIR ...``: several runs of the simulate command side by side.

Each DIR is an output folder of ``python -m rrr_sym.simulate`` (its
``results.npz``, and ``summary.json`` when there). The runs must be of one
robot (the same joint count and types). Written into ``--out`` (default
``./compare``): ``compare_error``, ``compare_torque``, ``compare_velocity``
(``.png``, or ``--format pdf|svg``), ``compare.txt`` (the metrics table,
also printed) and ``compare.json`` (the same metrics as JSON).

Exit codes as the simulate command's: 0 done, 1 the outputs could not be
written, 2 bad input (a missing folder or file, a file that is not a result,
runs of different robots; nothing is written), 130 interrupted, 143 terminated.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import warnings

from .. import plots
from .._core import files
from ..simulate import SimulationResult
from ..model.units import ANGLES, JointUnits
from ..task import TaskError
from ._process import run_command, staged_outputs

FORMATS = ("png", "pdf", "svg")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rrr_sym.simulate",
        description="Overlay several runs of python -m rrr_sym.simulate (their output folders) in one set of "
        "figures (tracking error, torque, velocity; one colour per run, one axis per joint) with their metrics "
        "side by side.",
        epilog="The runs must be of one robot (the same joint count and types). Exit codes: 0 done, 1 the "
        "outputs could not be written, 2 bad input (nothing is written), 130 interrupted, 143 terminated.",
    )
    p.add_argument("--compare", nargs="*", required=True, metavar="DIR", type=pathlib.Path,
                   help="output folders of python -m rrr_sym.simulate (each with results.npz), two or more")
    p.add_argument("--labels", nargs="+", metavar="LABEL",
                   help="one label per folder, in order (default: the folders as given)")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("compare"), metavar="DIR",
                   help="where to write the figures and tables (default: ./compare)")
    p.add_argument("--units", choices=ANGLES, default="deg",
                   help="revolute joints in deg (default) or rad; prismatic joints are in m")
    p.add_argument("--format", choices=FORMATS, default="png", help="figure format (default: png)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def read_run(folder: pathlib.Path):
    """The `SimulationResult` of one simulate output folder, and its summary (an empty dict if none).

    Raises `TaskError` naming the folder or file that is missing or unreadable.
    """
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise TaskError(f"--compare: {folder} {what} (expected an output folder of python -m rrr_sym.simulate)")
    npz = folder / "results.npz"
    if not npz.is_file():
        raise TaskError(f"--compare: {npz} is missing (expected an output folder of python -m rrr_sym.simulate)")
    try:
        result = SimulationResult.from_npz(npz)
    except ValueError as exc:
        raise TaskError(f"--compare: {exc}") from None
    summary = {}
    path = folder / "summary.json"
    if path.exists():
        try:
            summary = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise TaskError(f"--compare: {path}: not readable JSON ({exc})") from None
        if not isinstance(summary, dict):
            raise TaskError(f"--compare: {path}: expected a JSON object, got {type(summary).__name__}")
    return result, summary


def _robot(result, summary) -> str:
    return str((summary.get("info") or {}).get("robot") or result.robot or "?")


def load_runs(folders, labels):
    """The results and labels of the folders, checked: one robot, one distinct label per folder."""
    if len(folders) < 2:
        raise TaskError(f"--compare: expected two or more folders, got {len(folders)}")
    if labels is not None and len(labels) != len(folders):
        raise TaskError(f"--labels: expected {len(folders)} labels (one per --compare folder), got {len(labels)}")
    resolved = [pathlib.Path(f).resolve() for f in folders]
    for k, folder in enumerate(resolved):
        if folder in resolved[:k]:
            raise TaskError(f"--compare: {folders[k]} is given twice (as {folders[resolved.index(folder)]}); "
                            "expected distinct folders")
    given = labels is not None
    labels = [str(f) for f in folders] if labels is None else list(labels)
    seen = set()
    for label in labels:
        if given and not label.strip():
            raise TaskError(f"--labels: expected a non-empty label per folder, got {label!r}")
        if label in seen:
            raise TaskError(f"--labels: expected a distinct label per folder, got {label!r} twice")
        seen.add(label)
    runs = [read_run(folder) for folder in folders]
    first, robot = JointUnits(runs[0][0]).types, _robot(*runs[0])
    for folder, (result, summary) in zip(folders[1:], runs[1:]):
        types = JointUnits(result).types
        if types != first:
            raise TaskError(f"--compare: {folder} is a run of {_robot(result, summary)} ({len(types)} joints: "
                            f"{', '.join(types)}), not of the robot of {folders[0]} ({robot}, {len(first)} "
                            f"joints: {', '.join(first)}); compare runs of one robot")
    names = sorted({_robot(*run) for run in runs})
    if len(names) > 1:
        warnings.warn(f"the runs are of robots named {', '.join(names)} (with the same joint types)")
    return [result for result, _ in runs], labels


def write_outputs(results, labels, folders, out, fmt, units, stop) -> tuple[list[str], str]:
    """Write the figures and tables into ``out`` (staged: all of them or none); returns the names and the table."""
    import matplotlib.pyplot as plt

    with staged_outputs(out, "compare", stop) as tmp:
        written = []
        for key, fig in plots.compare(results, labels, units=units).items():
            name = f"compare_{key}.{fmt}"
            fig.savefig(tmp / name, dpi=120)
            plt.close(fig)
            written.append(name)
        table = plots.compare_table(results, labels, units)
        (tmp / "compare.txt").write_text(table + "\n", encoding="utf-8")
        metrics = plots.compare_metrics(results, labels, units)
        metrics["folders"] = [str(f) for f in folders]
        (tmp / "compare.json").write_text(files.to_json(metrics), encoding="utf-8")
        written += ["compare.txt", "compare.json"]
    return written, table


def main(argv=None) -> int:
    """Run the comparison; returns the exit code (0, 1, 2, 130 or 143; see the module docstring).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``), ``--compare`` among them.
    """
    def command(stop):
        args = parser().parse_args(argv)
        import matplotlib

        matplotlib.use("Agg")
        results, labels = load_runs(args.compare, args.labels)
        units = JointUnits(results[0], angles=args.units)
        stop.check()
        written, table = write_outputs(results, labels, args.compare, args.out, args.format, units, stop)
        if not args.quiet:
            print(table)
            print(f"wrote {', '.join(written)} to {args.out}/")

    return run_command(command)
