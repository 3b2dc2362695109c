"""Several runs of one robot side by side: overlaid figures, their metrics as JSON and as a text table.

`compare` overlays the runs' error, torque and velocity (`COMPARISONS`),
`compare_metrics` gives their metrics in the shown units, and
`compare_table` prints them, one column per run.
"""
from __future__ import annotations

import numpy as np

from .._core.files import json_safe
from .._core.validate import describe
from .._core.text import text_table
from ..errors import InputError
from ..model.units import JointUnits
from ..simulate.metrics import METRICS
from .style import DESIRED, draw_limits, fit_ylim, joint_axes, joint_units, legend_beside, pyplot, torque_axis

__all__ = ["COMPARISONS", "compare", "compare_metrics", "compare_table"]

#: The figures of `compare`, each one axis per joint with one colour per run.
COMPARISONS = ("error", "torque", "velocity")


def _check_runs(results, labels):
    """The runs and their labels checked: results of one robot (joint count and types), one label each."""
    if isinstance(results, (str, bytes)) or not hasattr(results, "__len__") or len(results) == 0:
        raise InputError(f"results: expected a non-empty list of SimulationResult, got {describe(results)}")
    results = list(results)
    for i, r in enumerate(results):
        if not (hasattr(r, "q") and hasattr(r, "tau") and hasattr(r, "joint_types")):
            raise InputError(f"results[{i}]: expected a SimulationResult, got {describe(r)}")
    labels = [f"run {i + 1}" for i in range(len(results))] if labels is None else list(labels)
    if len(labels) != len(results):
        raise InputError(f"labels: expected {len(results)} labels (one per result), got {len(labels)}")
    labels = [str(label) for label in labels]
    first = JointUnits(results[0]).types
    for i, r in enumerate(results[1:], start=1):
        types = JointUnits(r).types
        if types != first:
            raise InputError(f"results[{i}] ({labels[i]}): expected a run of the same robot as {labels[0]} "
                             f"({len(first)} joints: {', '.join(first)}), got {len(types)} joints: "
                             f"{', '.join(types)}")
    return results, labels


def compare(results, labels=None, model=None, units="deg") -> dict:
    """Several runs overlaid: position error, torque and velocity, one colour per run, one axis per joint.

    Parameters
    ----------
    results : sequence of SimulationResult
        Runs of one robot (same joint count and types).
    labels : sequence of str, optional
        One per run (default ``run 1``, ``run 2``, ...).
    model : rrr_sym.Model, optional
        Gives the joint types (else the results' ``joint_types``).
    units : JointUnits or {"deg", "rad"}
        How each joint is shown.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        Keyed by `COMPARISONS`. Each row of axes is one joint, sharing its
        y-scale across the runs; the torque figure draws each run's limits
        when within reach (`LIMIT_REACH`) and its demand where saturated.

    See Also
    --------
    compare_table : the metrics side by side.
    """
    results, labels = _check_runs(results, labels)
    units = joint_units(units, results[0], model)
    plt = pyplot()
    n = units.n
    figures = {}
    what = {"error": ("Tracking error q_des − q", "position"), "torque": ("Joint torque", "effort"),
            "velocity": ("Joint velocity", "velocity")}
    for key in COMPARISONS:
        title, quantity = what[key]
        fig, axes = joint_axes(plt, n, f"{title}: {len(results)} runs compared", width=8.4)
        for j, ax in enumerate(axes):
            unit = units.label(quantity, j)
            shown, limits = [], set()
            for r, (result, label) in enumerate(zip(results, labels)):
                color = f"C{r}"
                if key == "error":
                    y = units.show("position", result.error)[:, j]
                    ax.plot(result.t, y, color=color, lw=1.3, label=label)
                    shown.append(y)
                elif key == "velocity":
                    y = units.show("velocity", result.qd)[:, j]
                    ax.plot(result.t, y, color=color, lw=1.3, label=label)
                    shown.append(y)
                else:
                    shown += torque_axis(ax, result.t, result.tau[:, j], result.tau_demand[:, j],
                                          result.tau_max[j], unit, color, label=label)
                    limits.add(float(result.tau_max[j]))
            if key == "velocity":  # one reference per robot move: draw each distinct one under the runs
                drawn = []
                for result in results:
                    ref = units.show("velocity", result.qd_des)[:, j]
                    if not any(len(d) == len(ref) and np.allclose(d, ref) for d in drawn):
                        ax.plot(result.t, ref, label="desired" if not drawn else None, **DESIRED)
                        drawn.append(ref)
                        shown.append(ref)
            if key == "error":
                ax.axhline(0.0, color="0.5", lw=0.6)
            if key == "torque":
                peak = max(float(np.nanmax(np.abs(s))) for s in shown)
                drawn = [tm for tm in sorted(limits) if draw_limits(ax, tm, peak, unit, label=len(limits) == 1)]
                if len(limits) > 1:
                    for tm in sorted(limits):
                        ax.plot([], [], ls="none", label=f"limit ±{tm:.3g} {unit}"
                                + ("" if tm in drawn else ", off scale"))
                shown += [[-tm, tm] for tm in drawn]
            fit_ylim(ax, *shown)
            ax.set_ylabel(f"joint {j + 1} ({unit})")
            legend_beside(ax)
        figures[key] = fig
    return figures


#: The rows of `compare_metrics`: (key, label, quantity of the unit or None, per joint), from the metric registry.
_METRICS = tuple((m.name, m.label, m.quantity, m.per_joint) for m in METRICS)


def compare_metrics(results, labels=None, units="deg") -> dict:
    """The metrics of several runs side by side, in the shown units, as valid JSON.

    Parameters
    ----------
    results : sequence of SimulationResult
        Runs of one robot.
    labels : sequence of str, optional
        One per run (default ``run 1``, ...).
    units : JointUnits or {"deg", "rad"}
        The units of the errors (and torques).

    Returns
    -------
    dict
        ``labels``, ``units`` (per metric, a list per joint), ``runs``: per
        run its ``label``, ``controller``, ``robot`` and each metric of
        `SimulationResult.metrics` in the shown units (a list per joint;
        ``energy`` in J; a settling time that never came is None, and so is
        ``chattering_onset`` where there was none or it was not looked for).
    """
    results, labels = _check_runs(results, labels)
    units = joint_units(units, results[0])
    shown_units = {key: (units.labels(q) if q in ("position", "effort") else [q] * units.n) if per_joint else q
                   for key, _, q, per_joint in _METRICS}
    runs = []
    for result, label in zip(results, labels):
        checked = int(result.record_every or 1) <= 1
        row = {"label": label, "controller": result.controller,
               "robot": result.robot, "chattering_checked": checked}
        for key, _, quantity, _ in _METRICS:
            try:
                value = getattr(result, key)
            except ValueError:  # chattering needs every sample: not looked for with record_every > 1
                value = np.full(units.n, np.nan)
            row[key] = units.show(quantity, value) if quantity in ("position", "effort") else value
        runs.append(row)
    return json_safe({"labels": labels, "units": shown_units,
                      "settling_tolerance": [float(r.settling_tolerance) for r in results], "runs": runs})


def compare_table(results, labels=None, units="deg") -> str:
    """`compare_metrics` as a text table: one row per metric and joint, one column per run.

    Parameters
    ----------
    results : sequence of SimulationResult
        Runs of one robot.
    labels : sequence of str, optional
        One per run.
    units : JointUnits or {"deg", "rad"}
        The units of the errors (and torques).

    Returns
    -------
    str
        Lines without a final newline; a settling time is ``always`` where the
        error stayed within the band from the start and ``never`` where it
        was outside it at the end; ``none`` where no chattering was found and
        ``not checked`` where the run kept every R-th sample only; ``n/a``
        for a value that is not a number.
    """
    results, labels = _check_runs(results, labels)
    table = compare_metrics(results, labels, units)
    units = joint_units(units, results[0])
    n = units.n
    rows = [("", *table["labels"]), ("controller", *(str(r["controller"]) for r in table["runs"]))]
    formats = {"rms_error": "{:.3e}", "max_error": "{:.3e}", "final_error": "{:+.3e}", "peak_tau": "{:.4g}",
               "time_over_limit": "{:.3f}", "settling_time": "{:.3f}", "chattering_onset": "{:.3f}",
               "time_beyond_position_limit": "{:.3f}", "position_overshoot": "{:.4g}", "time_on_end_stop": "{:.3f}", "energy": "{:.4g}"}
    for key, label, _, per_joint in _METRICS:
        for j in range(n if per_joint else 1):
            unit = table["units"][key][j] if per_joint else table["units"][key]
            name = f"{label}, joint {j + 1} ({unit})" if per_joint else f"{label} ({unit})"
            cells = []
            for run in table["runs"]:
                value = run[key][j] if per_joint else run[key]
                if key == "chattering_onset" and not run["chattering_checked"]:
                    cells.append("not checked")  # it needs every controller sample (record_every = 1)
                elif key == "settling_time" and value is not None:
                    cells.append("always" if value == 0 else formats[key].format(value))
                elif value is None:  # not a number: a settling time that never came, no chattering, a NaN
                    cells.append({"settling_time": "never", "chattering_onset": "none"}.get(key, "n/a"))
                else:
                    cells.append(formats[key].format(value))
            rows.append((name, *cells))
    lines = text_table(rows)
    bands = []
    for tol in sorted(set(table["settling_tolerance"])):
        shown = units.show("position", np.full(units.n, tol))
        bands += sorted({f"{v:.3g} {u}" for v, u in zip(shown, units.labels("position"))})
    lines.append(f"settling: |e| <= {', '.join(bands)} to the end")
    return "\n".join(lines)
