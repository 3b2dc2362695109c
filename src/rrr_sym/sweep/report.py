"""The summary of a study's run table: counts, the metrics' spread, the worst runs, the share within tolerance.

A study writes one row per run (`rrr_sym._study_table` says what its
columns hold).  This module reads such a table, never runs anything:
`summarize` gives the counts by status, every metric's spread over the runs
that finished, the worst runs and the share of runs within the study's
tolerance (overall and per value of each grid or values axis);
`summary_text` prints it for a terminal.

Notes
-----
A run within tolerance is an ``ok`` run whose metric is at most the
tolerance's value; diverged and invalid runs never are, and every share is
over all runs.
"""
from __future__ import annotations

import numbers

import numpy as np

from .._core.files import json_safe
from .._core.validate import integer
from .._study_table import (MAX_FACETS, METRICS, PER_JOINT, VALUE_TOLERANCE, axis_values, check_table, columns_of,
                            is_discrete, is_numeric, metric_groups, metric_label, metric_unit, metric_values)
from .._core.text import text_table

__all__ = ["summarize", "summary_text"]


def _base_metrics(columns) -> list:
    return [name for name, _ in METRICS if columns_of(name, columns)
            and set(columns_of(name, columns)) <= set(columns)]


def _value(v):
    """An axis value as JSON: a float for numbers, the text otherwise."""
    if isinstance(v, (numbers.Real, np.floating, np.integer)) and not isinstance(v, (bool, np.bool_)):
        return float(v)
    return str(v)


def summarize(table, meta, worst: int = 5) -> dict:
    """The summary of a study: counts by status, the metrics' spread, the worst runs, the share within tolerance.

    Parameters
    ----------
    table : pandas.DataFrame
        The run table (``run``, the axes, ``status``, ``diverged_time``,
        ``diverged_joint``, the metric columns).
    meta : dict
        The study's meta (``axes``, ``metrics``, ``tolerance``).
    worst : int
        How many of the worst runs to list.

    Returns
    -------
    dict
        JSON-safe: ``runs``; ``status`` (count per status, ``ok``,
        ``diverged`` and ``invalid`` always present); ``metrics``: per base
        metric (the largest over the joints; where the joints' units differ,
        one entry per kind instead: ``max_error_revolute``,
        ``max_error_prismatic``) its ``unit``, ``count`` (ok runs with a
        value), ``missing`` (ok runs without: never settled), ``min``,
        ``median``, ``p95``, ``max`` over the ok runs (None without any);
        ``worst``: ``metric``, ``unit`` and ``runs`` (diverged runs first,
        earliest divergence first, then ok runs by the metric, largest
        first; each with ``run``, ``status``, ``value``, ``axes``,
        ``diverged_time``, ``diverged_joint``); ``invalid``: ``count`` and
        ``runs`` (the first ``worst`` invalid runs, which never started, with
        ``run``, ``reason``, ``axes``); ``tolerance``: None
        or ``metric``, ``value``, ``unit``, ``within``, ``runs``, ``share``
        and ``by_axis`` (per grid or values axis, a list per value of
        ``value``, ``within``, ``runs``, ``share``).

    Notes
    -----
    The ranking metric is the tolerance's, else ``max_error`` (of the kind of
    joint 1 where the kinds' units differ), else the first kept metric.  Ties keep run order.  A share is within / runs, where runs
    counts every status.
    """
    worst = integer(worst, "worst", lo=0)
    check_table(table, meta)
    columns = list(table.columns)
    status = np.asarray(table["status"], dtype=object).astype(str)
    runs_index = np.asarray(table["run"], dtype=np.int64) if "run" in table.columns else np.arange(len(table))
    ok = status == "ok"
    counts = {"ok": 0, "diverged": 0, "invalid": 0}
    for name, count in zip(*np.unique(status, return_counts=True)):
        counts[str(name)] = int(count)
    metrics = {}
    groups = [g for name in _base_metrics(columns) for g in metric_groups(name, meta.get("metrics") or columns)]
    for name in groups:
        v = metric_values(table, name, meta)[ok]
        finite = v[np.isfinite(v)]
        stats = {"unit": metric_unit(name, meta), "count": int(finite.size), "missing": int(v.size - finite.size)}
        for key, q in (("min", 0), ("median", 50), ("p95", 95), ("max", 100)):
            stats[key] = float(np.percentile(finite, q)) if finite.size else None
        metrics[name] = stats
    tolerance = meta.get("tolerance") or None
    rank = (tolerance or {}).get("metric") or next(
        (g for g in metric_groups("max_error", meta.get("metrics") or columns) if g in metrics),
        next(iter(metrics)) if metrics else None)
    axes = [a for a in meta.get("axes", []) if a["name"] in table.columns]
    out = {"runs": int(len(table)), "status": counts, "metrics": metrics, "worst": None, "invalid": None,
           "tolerance": None}
    invalid = np.flatnonzero(status == "invalid")
    reasons = table["reason"].to_numpy() if "reason" in table.columns else np.full(len(table), None)
    out["invalid"] = {"count": int(invalid.size), "runs": [
        {"run": int(runs_index[i]), "reason": None if reasons[i] is None or reasons[i] != reasons[i] else str(reasons[i]),
         "axes": {a["name"]: _value(table.iloc[int(i)][a["name"]]) for a in axes}} for i in invalid[:worst]]}
    if rank is not None:
        value = metric_values(table, rank, meta)
        diverged_time = np.asarray(table["diverged_time"], dtype=float) if "diverged_time" in table.columns \
            else np.full(len(table), np.nan)
        # diverged (earliest first), then ok by the metric (largest first; no value = never settled first); an
        # invalid run never started, so it is no measure of the controller: listed apart (out["invalid"])
        group = np.where(status == "diverged", 0, np.where(status == "ok", 1, 2))
        within_group = np.where(group == 0, np.nan_to_num(diverged_time, nan=np.inf),
                                np.where(group == 1, -np.nan_to_num(value, nan=np.inf), 0.0))
        order = np.lexsort((runs_index, within_group, group))
        order = order[group[order] < 2][:worst]
        listed = []
        for i in order:
            row = table.iloc[int(i)]
            listed.append({"run": int(runs_index[i]), "status": status[i], "value": value[i],
                           "axes": {a["name"]: _value(row[a["name"]]) for a in axes},
                           "diverged_time": row.get("diverged_time", np.nan),
                           "diverged_joint": row.get("diverged_joint", np.nan)})
        out["worst"] = {"metric": rank, "unit": metric_unit(rank, meta), "runs": listed}
    if tolerance:
        value = metric_values(table, tolerance["metric"], meta)
        limit = float(tolerance["value"])
        with np.errstate(invalid="ignore"):
            inside = ok & np.isfinite(value) & (value <= limit)
        by_axis = {}
        for axis in axes:
            if not is_discrete(axis):
                continue
            numeric = is_numeric(axis_values(axis))
            column = table[axis["name"]].to_numpy().astype(float if numeric else str)
            entries = []
            for v in axis_values(axis):
                if numeric:
                    rows = np.abs(column - float(v)) <= VALUE_TOLERANCE * max(abs(float(v)), 1e-300)
                else:
                    rows = column == str(v)
                total = int(rows.sum())
                entries.append({"value": _value(v), "within": int(inside[rows].sum()), "runs": total,
                                "share": inside[rows].sum() / total if total else None})
            by_axis[axis["name"]] = entries
        out["tolerance"] = {"metric": tolerance["metric"], "value": limit,
                            "unit": tolerance.get("unit", metric_unit(tolerance["metric"], meta)),
                            "within": int(inside.sum()), "runs": int(len(table)),
                            "share": inside.sum() / len(table) if len(table) else None, "by_axis": by_axis}
    return json_safe(out)


def _short(text: str, width: int = 90) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= width else text[:width - 3] + "..."


def _number(x, digits: int = 4) -> str:
    if x is None:
        return "n/a"
    return f"{x:.{digits}g}"


def _percent(share) -> str:
    return "n/a" if share is None else f"{100 * share:.1f} %"


def _axis_heading(axis) -> str:
    return f"{axis['name']} ({axis['unit']})" if axis.get("unit") else axis["name"]


def summary_text(summary, meta) -> str:
    """`summarize`'s result as a short report for a terminal: counts, the metrics, the worst runs, the shares.

    Parameters
    ----------
    summary : dict
        What `summarize` returned.
    meta : dict
        The study's meta (robot, axes, units).

    Returns
    -------
    str
        Lines without a final newline; tables aligned, units in the headings.
    """
    status = summary["status"]
    extra = "".join(f", {k} {v}" for k, v in status.items() if k not in ("ok", "diverged", "invalid"))
    lines = [f"study of {meta.get('robot', 'the robot')}: {summary['runs']} runs — ok {status['ok']}, diverged "
             f"{status['diverged']}, invalid {status['invalid']}{extra}"]
    if summary["metrics"]:
        rows = [("metric, over the ok runs", "min", "median", "95 %", "max", "")]
        for name, s in summary["metrics"].items():
            note = f"{s['missing']} never settled" if s["missing"] and name == "settling_time" else \
                (f"{s['missing']} without a value" if s["missing"] else "")
            unit = metric_unit(name, meta)
            rows.append((metric_label(name, meta, unit=False) + (", max over joints" if name in PER_JOINT and
                                                                   PER_JOINT[name] else "")
                         + (f" ({unit})" if unit else ""),
                         *(_number(s[k]) for k in ("min", "median", "p95", "max")), note))
        lines += [""] + text_table(rows)
    worst = summary.get("worst")
    if worst and worst["runs"]:
        axes = [a for a in meta.get("axes", []) if any(a["name"] in r["axes"] for r in worst["runs"])]
        rows = [("run", "status", *(_axis_heading(a) for a in axes), metric_label(worst["metric"], meta))]
        for r in worst["runs"]:
            if r["status"] == "diverged":
                joint = r.get("diverged_joint")
                cell = "diverged" + (f" at {r['diverged_time']:.3g} s" if r.get("diverged_time") is not None else "") \
                    + (f", joint {int(joint)}" if joint is not None else "")
            elif r["status"] == "ok":
                cell = _number(r["value"]) if r["value"] is not None else "never settled"
            else:
                cell = r["status"]
            rows.append((str(r["run"]), r["status"],
                         *(_number(r["axes"][a["name"]]) if isinstance(r["axes"][a["name"]], float)
                           else str(r["axes"][a["name"]]) for a in axes), cell))
        lines += ["", f"the {len(worst['runs'])} worst runs by {metric_label(worst['metric'], meta, unit=False)}:"]
        lines += text_table(rows, indent="  ")
    invalid = summary.get("invalid") or {}
    if invalid.get("count"):
        more = invalid["count"] - len(invalid["runs"])
        lines += ["", f"{invalid['count']} invalid run{'s' if invalid['count'] > 1 else ''} (never started, not "
                      f"ranked with the worst)" + (":" if invalid["runs"] else "")]
        lines += [f"  run {r['run']}: {_short(r['reason']) if r.get('reason') else 'invalid'}" for r in invalid["runs"]]
        if more > 0:
            lines.append(f"  and {more} more (status and reason in the table)")
    tol = summary.get("tolerance")
    if tol:
        unit = f" {tol['unit']}" if tol.get("unit") else ""
        lines += ["", f"within tolerance ({metric_label(tol['metric'], meta, unit=False)} <= {tol['value']:g}{unit}): "
                      f"{tol['within']} of {tol['runs']} runs ({_percent(tol['share'])}; diverged and invalid runs "
                      f"are not within)"]
        units = {a["name"]: a.get("unit", "") for a in meta.get("axes", [])}
        for name, entries in tol["by_axis"].items():
            if len(entries) > MAX_FACETS:
                lines.append(f"  per {name}: {len(entries)} values (in the summary file)")
                continue
            unit = f" {units.get(name)}" if units.get(name) else ""
            cells = [f"{_number(e['value']) if isinstance(e['value'], float) else e['value']}{unit}: "
                     f"{_percent(e['share'])} ({e['within']}/{e['runs']})" for e in entries]
            lines.append(f"  per {name}: " + ", ".join(cells))
    return "\n".join(lines)
