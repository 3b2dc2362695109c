"""The summary of a study's run table, and the check of its figure specs.

A study (`rrr_sym.sweep`) writes one row per run: its axis values, its
``status`` (``"ok"``, ``"diverged"``, ``"invalid"``) and its metrics, one
column per joint (``max_error_2``) and ``energy``.  This module reads such a
table, never runs anything:

* `check_figures` checks the ``[[figure]]`` tables of a study file against
  the study's axes and kept metrics, and fills their defaults (or draws up
  the default figures);
* `metric_values` is one metric of every run: a joint's column, or the
  largest over the joints (``max_error``), or ``energy``;
* `summarize` gives the counts by status, every metric's spread over the
  runs that finished, the worst runs and the share of runs within the
  study's tolerance (overall and per value of each grid or values axis);
  `summary_text` prints it for a terminal.

`rrr_sym.plots.plot_study` draws the figures.

Notes
-----
A metric is named by its base name (``max_error``: the largest over the
joints; ``energy``: one column), by a joint's column (``max_error_2``,
joint 2, 1-based) or by a kind of joint (``max_error_revolute``,
``max_error_prismatic``: the largest over the joints of that kind).  An
aggregate never mixes units: on a robot with revolute and prismatic joints
``max_error`` (deg with m) and ``peak_tau`` (N m with N) name no metric, and
their kinds' do; ``settling_time`` (s) still spans every joint.  Over the
joints a run's value is the largest of its joints' values; a settling time is NaN where a joint never settled, and so
is the run's (it never settled as a whole).  A run within tolerance is an
``ok`` run whose metric is at most the tolerance's value; diverged and
invalid runs never are, and every share is over all runs.
"""
from __future__ import annotations

import math
import numbers
import re

import numpy as np

from ._files import json_safe
from ._inputs import describe
from ._text import text_table

__all__ = ["FIGURE_KINDS", "AGGREGATES", "METRICS", "JOINT_KINDS", "MAX_FACETS", "VALUE_TOLERANCE", "check_figures",
           "default_figures", "check_table", "metric_values", "metric_label", "metric_unit", "is_numeric", "summarize",
           "summary_text"]

FIGURE_KINDS = ("heatmap", "line", "histogram", "ecdf")

#: How a heat map or line combines the runs of one cell (over the axes not shown).
AGGREGATES = ("max", "mean", "min", "median")

#: The metrics a run table may hold, as (base name, per joint).
METRICS = (("rms_error", True), ("max_error", True), ("final_error", True), ("peak_tau", True),
           ("time_over_limit", True), ("settling_time", True), ("energy", False))

#: A facet axis has at most this many values (one panel or one line each).
MAX_FACETS = 12

#: The default facet is a values axis of at most this many values.
DEFAULT_FACETS = 4

#: Binning a random axis for a heat map or line: at least 2, at most this many equal-count bins.
MAX_BINS = 100

#: Two numbers are one axis value within this relative distance.
VALUE_TOLERANCE = 1e-9

#: The kinds of joint a metric may be taken over, and the kind a position or effort unit belongs to.
JOINT_KINDS = ("revolute", "prismatic")
_KIND_OF_UNIT = {"deg": "revolute", "rad": "revolute", "N m": "revolute", "m": "prismatic", "N": "prismatic"}

_KEYS = ("kind", "metric", "x", "y", "aggregate", "at", "facet", "bins")
_PER_JOINT = {name: per_joint for name, per_joint in METRICS}
_LABELS = {"rms_error": "rms error", "max_error": "max error", "final_error": "final |error|",
           "peak_tau": "peak |tau|", "time_over_limit": "time over limit", "settling_time": "settling time",
           "energy": "energy"}


# -- metrics --------------------------------------------------------------------------------------------


def _columns(metric_columns) -> list:
    """Column names from a list of names or of meta's metric dicts (``{"column": ...}``)."""
    return [m["column"] if isinstance(m, dict) else m for m in metric_columns]


def _units(metric_columns) -> dict:
    """Column -> unit from meta's metric dicts (names without a unit are left out)."""
    return {m["column"]: str(m.get("unit") or "") for m in metric_columns or [] if isinstance(m, dict) and "column" in m}


def _split(metric: str):
    """``(base, which)``: which is None (every joint), a joint (int, 1-based) or a kind (``"revolute"``); None if
    unknown.  ``("max_error", None)``, ``("max_error", 2)``, ``("max_error", "prismatic")``, ``("energy", None)``."""
    if metric in _PER_JOINT:
        return metric, None
    match = re.fullmatch(r"([a-z_]+?)_([0-9]+|revolute|prismatic)", metric)
    if match and _PER_JOINT.get(match.group(1)):
        which = match.group(2)
        return match.group(1), int(which) if which.isdigit() else which
    return None


def _metric_columns(metric: str, columns, units=None) -> list:
    """The columns a metric reads: one joint's, every joint's of a base name, those of a kind, or ``energy``.

    A kind's columns are known from their units (``units``: column -> unit); without them a kind reads none.
    """
    base, which = _split(metric)
    if isinstance(which, int) or not _PER_JOINT[base]:
        return [metric]
    joints = sorted((c for c in columns if isinstance(c, str) and (_split(c) or (None, None))[0] == base
                     and isinstance(_split(c)[1], int)), key=lambda c: _split(c)[1])
    if which is None:
        return joints
    return [c for c in joints if _KIND_OF_UNIT.get((units or {}).get(c)) == which]


def _mixed(metric: str, columns, units) -> str | None:
    """None if the columns of ``metric`` share a unit, else the one-line reason naming the metrics that do not mix."""
    read = _metric_columns(metric, columns, units)
    found = {}
    for c in read:
        found.setdefault(units.get(c, ""), []).append(_split(c)[1])
    if len(found) < 2:
        return None
    base = _split(metric)[0]
    parts = "; ".join(f"{u or 'no unit'} for joint{'s' if len(j) > 1 else ''} {', '.join(map(str, j))}"
                      for u, j in found.items())
    kinds = [k for k in JOINT_KINDS if _metric_columns(f"{base}_{k}", columns, units)]
    single = {u: j for u, j in found.items() if len(j) == 1}
    example = f"{base}_{next(iter(single.values()))[0] if single else read[0].rsplit('_', 1)[1]}"
    options = ", ".join(f"{base}_{k} ({metric_unit_of(f'{base}_{k}', columns, units)})" for k in kinds)
    return (f"{metric} would mix units ({parts}): expected "
            + (f"{options} or one joint's column such as {example}" if kinds else f"one joint's column such as {example}")
            + f" ({metric} spans every joint only when they share a unit)")


def metric_unit_of(metric: str, columns, units) -> str:
    """The one unit of a metric's columns ("" if not known); ValueError if they mix units."""
    reason = _mixed(metric, columns, units)
    if reason:
        raise ValueError(f"metric: {reason}")
    read = _metric_columns(metric, columns, units)
    return units.get(read[0], "") if read else ""


def metric_groups(base: str, metric_columns) -> list:
    """The metrics that cover a base metric's joints without mixing units: ``[base]`` when the joints share one
    (or the units are not known), else one per kind (``max_error_revolute``, ``max_error_prismatic``, in the order
    of their first joint), else one per joint."""
    columns, units = _columns(metric_columns), _units(metric_columns)
    if not _PER_JOINT.get(base) or not _mixed(base, columns, units):
        return [base]
    read = _metric_columns(base, columns, units)
    kinds = [_KIND_OF_UNIT.get(units.get(c)) for c in read]
    if None in kinds:
        return read
    return list(dict.fromkeys(f"{base}_{k}" for k in kinds))


def metric_values(table, metric: str, meta=None) -> np.ndarray:
    """One metric of every run of ``table``: shape (N,), float64, NaN for a run without a value.

    Parameters
    ----------
    table : pandas.DataFrame
        The run table.
    metric : str
        A base name (``"max_error"``: the largest over the joints' columns,
        NaN if one of them is NaN), a joint's column (``"max_error_2"``), a
        kind's (``"max_error_prismatic"``) or ``"energy"``.
    meta : dict, optional
        The study's meta: its ``metrics`` give the columns' units, which a
        kind needs and which an aggregate over joints must share (else
        ValueError naming the metrics that do not mix).

    Returns
    -------
    ndarray, shape (N,)
    """
    found = _split(metric) if isinstance(metric, str) else None
    if found is None:
        raise ValueError(f"metric: expected one of {', '.join(_PER_JOINT)} or a joint's column such as "
                         f"max_error_2, got {describe(metric)}")
    units = _units((meta or {}).get("metrics", []))
    columns = _metric_columns(metric, list(table.columns), units)
    missing = [c for c in columns if c not in table.columns]
    if not columns or missing:
        kept = sorted({_split(c)[0] for c in table.columns if isinstance(c, str) and _split(c)})
        raise ValueError(f"metric {metric}: the run table has no column {(missing or [metric + '_1'])[0]} "
                         f"(its metrics: {', '.join(kept) or 'none'})")
    reason = _mixed(metric, columns, units)
    if reason:
        raise ValueError(f"metric: {reason}")
    values = np.column_stack([np.asarray(table[c], dtype=float) for c in columns])
    with np.errstate(invalid="ignore"):
        # np.max propagates NaN: a joint that never settled is a run that never settled
        return values.max(axis=1) if values.shape[0] else np.zeros(0)


def metric_unit(metric: str, meta) -> str:
    """The unit of a metric from meta's ``metrics``, "" if meta does not say; ValueError if its columns mix units."""
    metrics = meta.get("metrics", [])
    return metric_unit_of(metric, _columns(metrics), _units(metrics))


def metric_label(metric: str, meta=None, unit: bool = True) -> str:
    """``max error (deg)``, ``max error, joint 2 (deg)``, ``max error, max over prismatic joints (m)``,
    ``energy (J)``: a metric as a reader sees it."""
    base, which = _split(metric)
    label = _LABELS[base]
    if isinstance(which, int):
        label += f", joint {which}"
    elif which is not None:
        read = _metric_columns(metric, _columns((meta or {}).get("metrics", [])), _units((meta or {}).get("metrics", [])))
        label += f", {which} joint {_split(read[0])[1]}" if len(read) == 1 else f", max over {which} joints"
    shown = metric_unit(metric, meta) if unit and meta is not None else ""
    return f"{label} ({shown})" if shown else label


# -- figure specs ---------------------------------------------------------------------------------------


def _axis_values(axis) -> list:
    return list(axis.get("values") or [])


def is_numeric(values) -> bool:
    """True if ``values`` is not empty and holds numbers only (no bools): an axis compared within `VALUE_TOLERANCE`.

    Parameters
    ----------
    values : sequence
        An axis' values (or one value in a list).
    """
    return bool(values) and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in values)


def _discrete(axis) -> bool:
    return axis.get("kind") in ("grid", "values")


def _match_value(axis, value, where: str):
    """The axis value ``value`` stands for (numbers within `VALUE_TOLERANCE`), else ValueError."""
    values = _axis_values(axis)
    shown = ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values[:8]) + \
        (f", ... ({len(values)} values)" if len(values) > 8 else "")
    if is_numeric(values):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
            raise ValueError(f"{where}: expected one of the values of axis {axis['name']} ({shown}), "
                             f"got {describe(value)}")
        for v in values:
            if abs(float(value) - float(v)) <= VALUE_TOLERANCE * max(abs(float(v)), abs(float(value)), 1e-300):
                return v
    elif value in values and not isinstance(value, bool):
        return value
    raise ValueError(f"{where}: expected one of the values of axis {axis['name']} ({shown}), got {describe(value)}")


def _resolve_metric(metric, columns, n, where: str, units=None) -> str:
    found = _split(metric) if isinstance(metric, str) else None
    if found is None:
        raise ValueError(f"{where}: expected one of {', '.join(_PER_JOINT)}, a joint's column such as "
                         f"max_error_2 or a kind's such as max_error_revolute, got {describe(metric)}")
    base, which = found
    units = units or {}
    if isinstance(which, int) and not 1 <= which <= n:
        raise ValueError(f"{where}: expected a joint 1..{n} of the study's robot, got {metric} (joint {which})")
    read = _metric_columns(metric, columns, units)
    if isinstance(which, str) and not read and _metric_columns(base, columns, units):
        raise ValueError(f"{where}: the study's robot has no {which} joint (by its metrics' units), got {metric}")
    if not read or not set(read) <= set(columns):
        kept = sorted({(_split(c) or (c, None))[0] for c in columns})
        raise ValueError(f"{where}: expected a metric the study keeps ({', '.join(kept) or 'none'}), got {metric}")
    reason = _mixed(metric, columns, units)
    if reason:
        raise ValueError(f"{where}: {reason}")
    return metric


def _default_metric(tolerance, columns, n, units=None) -> str:
    """The tolerance's metric, else the largest error (of the first joint's kind where the kinds' units differ)."""
    if tolerance and tolerance.get("metric"):
        return _resolve_metric(tolerance["metric"], columns, n, "tolerance: metric", units)
    with_units = [{"column": c, "unit": (units or {}).get(c, "")} for c in columns]
    for name in ["max_error"] + [name for name, _ in METRICS]:
        if _metric_columns(name, columns) and set(_metric_columns(name, columns)) <= set(columns):
            return metric_groups(name, with_units)[0]
    raise ValueError("metrics: the study keeps no metric to draw")


def _default_facet(axes, shown) -> str | None:
    for axis in axes:
        if axis.get("kind") == "values" and axis["name"] not in shown and len(_axis_values(axis)) <= DEFAULT_FACETS:
            return axis["name"]
    return None


def default_figures(axes, metric_columns, n, tolerance=None) -> list:
    """The figures of a study without ``[[figure]]`` tables, checked (see `check_figures`)."""
    return check_figures(None, axes, metric_columns, n, tolerance=tolerance)


def check_figures(specs, axes, metric_columns, n, *, tolerance=None) -> list:
    """The study file's ``[[figure]]`` tables checked, with their defaults filled in.

    Parameters
    ----------
    specs : list of dict or None
        The ``[[figure]]`` tables as read from TOML; None or an empty list
        draws the default figures: a heat map over the first two numeric
        grid or values axes (a line over one), and a histogram and an ECDF
        when the study has random axes, of the tolerance's metric, else of
        ``max_error`` (``max_error_revolute`` or the kind of joint 1 where
        the joints' units differ).
    axes : list of dict
        The study's axes as in its meta: ``name``, ``kind`` (``"grid"``,
        ``"values"``, ``"random"``), ``unit``, ``values`` (grid and values axes).
    metric_columns : list of str or list of dict
        The metric columns of the run table, or meta's ``metrics`` (with
        their units: needed to refuse an aggregate that mixes units and to
        name a kind of joint).
    n : int
        The robot's joints.
    tolerance : dict, optional
        The study's tolerance (``{"metric": ..., "value": ...}``): its metric
        is the default metric (else ``max_error``).

    Returns
    -------
    list of dict
        Every spec with all of its keys: ``kind``, ``metric``, ``x`` and ``y``
        (None where the kind has none), ``aggregate`` (None for histograms
        and ECDFs), ``at`` (axis -> one of its values), ``facet`` (an axis or
        None), ``bins`` (None, or the equal-count bins of a random x or y).
        Checking the result again gives it back unchanged.

    Raises
    ------
    ValueError
        One line naming the figure (``figure 2``), the key, what was
        expected and what was found; for a metric over joints whose units
        differ (``max_error`` on a robot with revolute and prismatic
        joints), the kinds' metrics and a joint's to use instead.

    Notes
    -----
    ``at`` fixes an axis that is not shown at one of its values (a number
    within 1e-9 relative of a grid value); the runs of the other axes not
    shown are combined by ``aggregate``.  A ``facet`` is a grid or values
    axis of at most `MAX_FACETS` values (``facet = false``: none); without
    the key it is the first values axis of at most 4 values that is not
    shown.  A random axis has no values: a histogram or ECDF shows it, or
    a heat map or line bins it into ``bins`` bins of equal counts.
    """
    columns, units = _columns(metric_columns), _units(metric_columns)
    axes = list(axes)
    by_name = {a["name"]: a for a in axes}
    if specs is None or (isinstance(specs, (list, tuple)) and len(specs) == 0):
        metric = _default_metric(tolerance, columns, n, units)
        numeric = [a["name"] for a in axes if _discrete(a) and is_numeric(_axis_values(a))
                   and len(_axis_values(a)) > 1]
        specs = []
        if len(numeric) >= 2:
            specs.append({"kind": "heatmap", "metric": metric, "x": numeric[0], "y": numeric[1]})
        elif numeric:
            specs.append({"kind": "line", "metric": metric, "x": numeric[0]})
        if any(a.get("kind") == "random" for a in axes):
            specs += [{"kind": "histogram", "metric": metric}, {"kind": "ecdf", "metric": metric}]
    if not isinstance(specs, (list, tuple)):
        raise ValueError(f"figure: expected a list of [[figure]] tables, got {describe(specs)}")
    checked = []
    for k, spec in enumerate(specs, start=1):
        checked.append(_check_figure(spec, f"figure {k}", by_name, columns, n, units))
    return checked


def _check_figure(spec, where, by_name, columns, n, units) -> dict:
    if not isinstance(spec, dict):
        raise ValueError(f"{where}: expected a table of figure keys ({', '.join(_KEYS)}), got {describe(spec)}")
    unknown = [key for key in spec if key not in _KEYS]
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}: expected one of {', '.join(_KEYS)}")
    kind = spec.get("kind")
    if not isinstance(kind, str) or kind not in FIGURE_KINDS:
        raise ValueError(f"{where}: kind: expected one of {', '.join(FIGURE_KINDS)}, got {describe(kind)}")
    if "metric" not in spec:
        raise ValueError(f"{where}: metric: missing, expected one of {', '.join(_PER_JOINT)} or a joint's column")
    metric = _resolve_metric(spec["metric"], columns, n, f"{where}: metric", units)
    names = ", ".join(by_name) or "none"

    def axis_key(key):
        value = spec.get(key)
        if value is None:
            return None
        if not isinstance(value, str) or value not in by_name:
            raise ValueError(f"{where}: {key}: expected an axis of the study ({names}), got {describe(value)}")
        return value

    x, y = axis_key("x"), axis_key("y")
    plotted = kind in ("heatmap", "line")
    if plotted and x is None:
        raise ValueError(f"{where}: x: missing, a {kind} needs an axis of the study ({names})")
    if kind == "heatmap" and y is None:
        raise ValueError(f"{where}: y: missing, a heatmap needs a second axis of the study ({names})")
    if kind != "heatmap" and y is not None:
        raise ValueError(f"{where}: y: only a heatmap has a y axis, got y = {y!r} for a {kind}")
    if not plotted and x is not None:
        raise ValueError(f"{where}: x: a {kind} shows the metric on its x axis, got x = {x!r} "
                         f"(use facet to split it by an axis)")
    if x is not None and x == y:
        raise ValueError(f"{where}: y: expected an axis other than x ({x}), got the same")
    shown = [a for a in (x, y) if a is not None]
    random_shown = [a for a in shown if by_name[a].get("kind") == "random"]
    bins = spec.get("bins")
    if bins is not None:
        if not random_shown:
            raise ValueError(f"{where}: bins: only for a random axis as x or y, got bins = {describe(bins)} "
                             f"with {'x = ' + repr(x) if x else 'no axis shown'}")
        if isinstance(bins, bool) or not isinstance(bins, numbers.Integral) or not 2 <= bins <= MAX_BINS:
            raise ValueError(f"{where}: bins: expected an integer 2..{MAX_BINS}, got {describe(bins)}")
        bins = int(bins)
    elif random_shown:
        raise ValueError(f"{where}: {'x' if random_shown[0] == x else 'y'}: {random_shown[0]} is a random axis "
                         f"(no grid values): show it in a histogram or ecdf, or set bins = K to bin it into K "
                         f"bins of equal counts")
    aggregate = spec.get("aggregate")
    if plotted:
        aggregate = "max" if aggregate is None else aggregate
        if not isinstance(aggregate, str) or aggregate not in AGGREGATES:
            raise ValueError(f"{where}: aggregate: expected one of {', '.join(AGGREGATES)}, got {describe(aggregate)}")
    elif aggregate is not None:
        raise ValueError(f"{where}: aggregate: a {kind} shows every run, got aggregate = {describe(aggregate)}")
    at = spec.get("at", {})
    if not isinstance(at, dict):
        raise ValueError(f"{where}: at: expected a table of axis = value, got {describe(at)}")
    fixed = {}
    for name, value in at.items():
        if name not in by_name:
            raise ValueError(f"{where}: at: expected an axis of the study ({names}), got {name!r}")
        if name in shown:
            raise ValueError(f"{where}: at: {name} is shown on the figure's {'x' if name == x else 'y'} axis, "
                             f"expected an axis that is not shown")
        if not _discrete(by_name[name]):
            raise ValueError(f"{where}: at: {name} is a random axis (no values to fix it at), expected a grid or "
                             f"values axis")
        fixed[name] = _match_value(by_name[name], value, f"{where}: at: {name}")
    if "facet" in spec:
        facet = spec["facet"]
        if facet is False or facet is None:
            facet = None
        elif not isinstance(facet, str) or facet not in by_name:
            raise ValueError(f"{where}: facet: expected an axis of the study ({names}) or false, got {describe(facet)}")
        elif facet in shown or facet in fixed:
            raise ValueError(f"{where}: facet: {facet} is already {'shown' if facet in shown else 'fixed by at'}, "
                             f"expected another axis")
        elif not _discrete(by_name[facet]):
            raise ValueError(f"{where}: facet: {facet} is a random axis, expected a grid or values axis")
        elif len(_axis_values(by_name[facet])) > MAX_FACETS:
            raise ValueError(f"{where}: facet: expected an axis of at most {MAX_FACETS} values, got {facet} with "
                             f"{len(_axis_values(by_name[facet]))}")
    else:
        facet = _default_facet(by_name.values(), set(shown) | set(fixed))
    return {"kind": kind, "metric": metric, "x": x, "y": y, "aggregate": aggregate, "at": fixed, "facet": facet,
            "bins": bins}


# -- summary --------------------------------------------------------------------------------------------


def _base_metrics(columns) -> list:
    return [name for name, _ in METRICS if _metric_columns(name, columns)
            and set(_metric_columns(name, columns)) <= set(columns)]


def _value(v):
    """An axis value as JSON: a float for numbers, the text otherwise."""
    if isinstance(v, (numbers.Real, np.floating, np.integer)) and not isinstance(v, (bool, np.bool_)):
        return float(v)
    return str(v)


def check_table(table, meta) -> None:
    """ValueError naming what is missing unless ``table`` is a run table with a status column and a column per
    axis of ``meta``."""
    columns = getattr(table, "columns", None)
    if columns is None:
        raise ValueError(f"table: expected a run table (a pandas DataFrame), got {describe(table)}")
    missing = [name for name in ["status"] + [a["name"] for a in meta.get("axes", [])] if name not in columns]
    if missing:
        raise ValueError(f"table: expected a column {missing[0]!r} (the status and one column per axis), got "
                         f"columns {', '.join(map(str, list(columns)[:12]))}" + (", ..." if len(columns) > 12 else ""))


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
    from ._inputs import integer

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
            if not _discrete(axis):
                continue
            numeric = is_numeric(_axis_values(axis))
            column = table[axis["name"]].to_numpy().astype(float if numeric else str)
            entries = []
            for v in _axis_values(axis):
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
            rows.append((metric_label(name, meta, unit=False) + (", max over joints" if name in _PER_JOINT and
                                                                   _PER_JOINT[name] else "")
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
