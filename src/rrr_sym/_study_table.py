"""What a study's run table holds: its metric columns (names, units, values over the joints) and its figure specs.

A study (`rrr_sym.sweep`) writes one row per run: its axis values, its
``status`` (``"ok"``, ``"diverged"``, ``"invalid"``) and its metrics, one
column per joint (``max_error_2``) and ``energy``.  This module reads such a
table, never runs anything, and imports neither the study nor the plotting
package, which both use it:

* `metric_values` is one metric of every run: a joint's column, or the
  largest over the joints (``max_error``), or ``energy``; `metric_unit` and
  `metric_label` say what it is;
* `check_figures` checks the ``[[figure]]`` tables of a study file against
  the study's axes and kept metrics, and fills their defaults (or draws up
  the default figures); `rrr_sym.plots.plot_study` draws them;
* `check_table` checks that a table is a run table of a study's meta.

`rrr_sym.sweep.report` summarizes the table.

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
is the run's (it never settled as a whole).
"""
from __future__ import annotations

import math
import numbers
import re

import numpy as np

from ._core.validate import describe
from .errors import InputError
from .simulate.metrics import STUDY_METRICS

__all__ = ["FIGURE_KINDS", "AGGREGATES", "METRICS", "PER_JOINT", "JOINT_KINDS", "MAX_FACETS", "VALUE_TOLERANCE",
           "column_names", "column_units", "split_metric", "columns_of", "metric_unit_of", "metric_groups",
           "metric_values", "metric_unit", "metric_label", "axis_values", "is_numeric", "is_discrete", "check_figures",
           "default_figures", "check_table"]


FIGURE_KINDS = ("heatmap", "line", "histogram", "ecdf")

#: How a heat map or line combines the runs of one cell (over the axes not shown).
AGGREGATES = ("max", "mean", "min", "median")

#: The metrics a run table may hold, as (base name, per joint): the metric registry's.
METRICS = tuple((m.name, m.per_joint) for m in STUDY_METRICS)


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
#: Base metric -> whether it has a column per joint (`METRICS` as a dict).
PER_JOINT = {name: per_joint for name, per_joint in METRICS}
#: The registry's labels; a study keeps the final error's magnitude (`rrr_sym.sweep.runner`).
_LABELS = {m.name: m.label for m in STUDY_METRICS} | {"final_error": "final |error|"}


# -- metrics --------------------------------------------------------------------------------------------


def column_names(metric_columns) -> list:
    """Column names from a list of names or of meta's metric dicts (``{"column": ...}``).

    Parameters
    ----------
    metric_columns : list of str or list of dict
    """
    return [m["column"] if isinstance(m, dict) else m for m in metric_columns]


def column_units(metric_columns) -> dict:
    """Column -> unit from meta's metric dicts (names without a unit are left out).

    Parameters
    ----------
    metric_columns : list of dict, or None
        Meta's ``metrics`` (``{"column": ..., "unit": ...}``); names (str) are skipped.
    """
    return {m["column"]: str(m.get("unit") or "") for m in metric_columns or [] if isinstance(m, dict) and "column" in m}


def split_metric(metric: str):
    """``(base, which)``: which is None (every joint), a joint (int, 1-based) or a kind (``"revolute"``); None if
    unknown.  ``("max_error", None)``, ``("max_error", 2)``, ``("max_error", "prismatic")``, ``("energy", None)``.

    Parameters
    ----------
    metric : str
        A base name, a joint's column or a kind's (see the module's notes).
    """
    if metric in PER_JOINT:
        return metric, None
    match = re.fullmatch(r"([a-z_]+?)_([0-9]+|revolute|prismatic)", metric)
    if match and PER_JOINT.get(match.group(1)):
        which = match.group(2)
        return match.group(1), int(which) if which.isdigit() else which
    return None


def columns_of(metric: str, columns, units=None) -> list:
    """The columns a metric reads: one joint's, every joint's of a base name, those of a kind, or ``energy``.

    A kind's columns are known from their units (``units``: column -> unit); without them a kind reads none.

    Parameters
    ----------
    metric : str
        A metric `split_metric` knows.
    columns : list of str
        The table's columns.
    units : dict, optional
        Column -> unit (`column_units`).
    """
    base, which = split_metric(metric)
    if isinstance(which, int) or not PER_JOINT[base]:
        return [metric]
    joints = sorted((c for c in columns if isinstance(c, str) and (split_metric(c) or (None, None))[0] == base
                     and isinstance(split_metric(c)[1], int)), key=lambda c: split_metric(c)[1])
    if which is None:
        return joints
    return [c for c in joints if _KIND_OF_UNIT.get((units or {}).get(c)) == which]


def _mixed(metric: str, columns, units) -> str | None:
    """None if the columns of ``metric`` share a unit, else the one-line reason naming the metrics that do not mix."""
    read = columns_of(metric, columns, units)
    found = {}
    for c in read:
        found.setdefault(units.get(c, ""), []).append(split_metric(c)[1])
    if len(found) < 2:
        return None
    base = split_metric(metric)[0]
    parts = "; ".join(f"{u or 'no unit'} for joint{'s' if len(j) > 1 else ''} {', '.join(map(str, j))}"
                      for u, j in found.items())
    kinds = [k for k in JOINT_KINDS if columns_of(f"{base}_{k}", columns, units)]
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
        raise InputError(f"metric: {reason}")
    read = columns_of(metric, columns, units)
    return units.get(read[0], "") if read else ""


def metric_groups(base: str, metric_columns) -> list:
    """The metrics that cover a base metric's joints without mixing units: ``[base]`` when the joints share one
    (or the units are not known), else one per kind (``max_error_revolute``, ``max_error_prismatic``, in the order
    of their first joint), else one per joint."""
    columns, units = column_names(metric_columns), column_units(metric_columns)
    if not PER_JOINT.get(base) or not _mixed(base, columns, units):
        return [base]
    read = columns_of(base, columns, units)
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
    found = split_metric(metric) if isinstance(metric, str) else None
    if found is None:
        raise InputError(f"metric: expected one of {', '.join(PER_JOINT)} or a joint's column such as "
                         f"max_error_2, got {describe(metric)}")
    units = column_units((meta or {}).get("metrics", []))
    columns = columns_of(metric, list(table.columns), units)
    missing = [c for c in columns if c not in table.columns]
    if not columns or missing:
        kept = sorted({split_metric(c)[0] for c in table.columns if isinstance(c, str) and split_metric(c)})
        raise InputError(f"metric {metric}: the run table has no column {(missing or [metric + '_1'])[0]} "
                         f"(its metrics: {', '.join(kept) or 'none'})")
    reason = _mixed(metric, columns, units)
    if reason:
        raise InputError(f"metric: {reason}")
    values = np.column_stack([np.asarray(table[c], dtype=float) for c in columns])
    with np.errstate(invalid="ignore"):
        # np.max propagates NaN: a joint that never settled is a run that never settled
        return values.max(axis=1) if values.shape[0] else np.zeros(0)


def metric_unit(metric: str, meta) -> str:
    """The unit of a metric from meta's ``metrics``, "" if meta does not say; ValueError if its columns mix units."""
    metrics = meta.get("metrics", [])
    return metric_unit_of(metric, column_names(metrics), column_units(metrics))


def metric_label(metric: str, meta=None, unit: bool = True) -> str:
    """``max error (deg)``, ``max error, joint 2 (deg)``, ``max error, max over prismatic joints (m)``,
    ``energy (J)``: a metric as a reader sees it."""
    base, which = split_metric(metric)
    label = _LABELS[base]
    if isinstance(which, int):
        label += f", joint {which}"
    elif which is not None:
        metrics = (meta or {}).get("metrics", [])
        read = columns_of(metric, column_names(metrics), column_units(metrics))
        label += f", {which} joint {split_metric(read[0])[1]}" if len(read) == 1 else f", max over {which} joints"
    shown = metric_unit(metric, meta) if unit and meta is not None else ""
    return f"{label} ({shown})" if shown else label


# -- figure specs ---------------------------------------------------------------------------------------


def axis_values(axis) -> list:
    """The values of a grid or values axis of meta's ``axes`` (a random axis has none: ``[]``).

    Parameters
    ----------
    axis : dict
    """
    return list(axis.get("values") or [])


def is_numeric(values) -> bool:
    """True if ``values`` is not empty and holds numbers only (no bools): an axis compared within `VALUE_TOLERANCE`.

    Parameters
    ----------
    values : sequence
        An axis' values (or one value in a list).
    """
    return bool(values) and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in values)


def is_discrete(axis) -> bool:
    """True for a grid or values axis of meta's ``axes``, False for a random one.

    Parameters
    ----------
    axis : dict
    """
    return axis.get("kind") in ("grid", "values")


def _match_value(axis, value, where: str):
    """The axis value ``value`` stands for (numbers within `VALUE_TOLERANCE`), else ValueError."""
    values = axis_values(axis)
    shown = ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values[:8]) + \
        (f", ... ({len(values)} values)" if len(values) > 8 else "")
    if is_numeric(values):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
            raise InputError(f"{where}: expected one of the values of axis {axis['name']} ({shown}), "
                             f"got {describe(value)}")
        for v in values:
            if abs(float(value) - float(v)) <= VALUE_TOLERANCE * max(abs(float(v)), abs(float(value)), 1e-300):
                return v
    elif value in values and not isinstance(value, bool):
        return value
    raise InputError(f"{where}: expected one of the values of axis {axis['name']} ({shown}), got {describe(value)}")


def _resolve_metric(metric, columns, n, where: str, units=None) -> str:
    found = split_metric(metric) if isinstance(metric, str) else None
    if found is None:
        raise InputError(f"{where}: expected one of {', '.join(PER_JOINT)}, a joint's column such as "
                         f"max_error_2 or a kind's such as max_error_revolute, got {describe(metric)}")
    base, which = found
    units = units or {}
    if isinstance(which, int) and not 1 <= which <= n:
        raise InputError(f"{where}: expected a joint 1..{n} of the study's robot, got {metric} (joint {which})")
    read = columns_of(metric, columns, units)
    if isinstance(which, str) and not read and columns_of(base, columns, units):
        raise InputError(f"{where}: the study's robot has no {which} joint (by its metrics' units), got {metric}")
    if not read or not set(read) <= set(columns):
        kept = sorted({(split_metric(c) or (c, None))[0] for c in columns})
        raise InputError(f"{where}: expected a metric the study keeps ({', '.join(kept) or 'none'}), got {metric}")
    reason = _mixed(metric, columns, units)
    if reason:
        raise InputError(f"{where}: {reason}")
    return metric


def _default_metric(tolerance, columns, n, units=None) -> str:
    """The tolerance's metric, else the largest error (of the first joint's kind where the kinds' units differ)."""
    if tolerance and tolerance.get("metric"):
        return _resolve_metric(tolerance["metric"], columns, n, "tolerance: metric", units)
    with_units = [{"column": c, "unit": (units or {}).get(c, "")} for c in columns]
    for name in ["max_error"] + [name for name, _ in METRICS]:
        if columns_of(name, columns) and set(columns_of(name, columns)) <= set(columns):
            return metric_groups(name, with_units)[0]
    raise InputError("metrics: the study keeps no metric to draw")


def _default_facet(axes, shown) -> str | None:
    for axis in axes:
        if axis.get("kind") == "values" and axis["name"] not in shown and len(axis_values(axis)) <= DEFAULT_FACETS:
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
    columns, units = column_names(metric_columns), column_units(metric_columns)
    axes = list(axes)
    by_name = {a["name"]: a for a in axes}
    if specs is None or (isinstance(specs, (list, tuple)) and len(specs) == 0):
        metric = _default_metric(tolerance, columns, n, units)
        numeric = [a["name"] for a in axes if is_discrete(a) and is_numeric(axis_values(a))
                   and len(axis_values(a)) > 1]
        specs = []
        if len(numeric) >= 2:
            specs.append({"kind": "heatmap", "metric": metric, "x": numeric[0], "y": numeric[1]})
        elif numeric:
            specs.append({"kind": "line", "metric": metric, "x": numeric[0]})
        if any(a.get("kind") == "random" for a in axes):
            specs += [{"kind": "histogram", "metric": metric}, {"kind": "ecdf", "metric": metric}]
    if not isinstance(specs, (list, tuple)):
        raise InputError(f"figure: expected a list of [[figure]] tables, got {describe(specs)}")
    checked = []
    for k, spec in enumerate(specs, start=1):
        checked.append(_check_figure(spec, f"figure {k}", by_name, columns, n, units))
    return checked


def _check_figure(spec, where, by_name, columns, n, units) -> dict:
    if not isinstance(spec, dict):
        raise InputError(f"{where}: expected a table of figure keys ({', '.join(_KEYS)}), got {describe(spec)}")
    unknown = [key for key in spec if key not in _KEYS]
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r}: expected one of {', '.join(_KEYS)}")
    kind = spec.get("kind")
    if not isinstance(kind, str) or kind not in FIGURE_KINDS:
        raise InputError(f"{where}: kind: expected one of {', '.join(FIGURE_KINDS)}, got {describe(kind)}")
    if "metric" not in spec:
        raise InputError(f"{where}: metric: missing, expected one of {', '.join(PER_JOINT)} or a joint's column")
    metric = _resolve_metric(spec["metric"], columns, n, f"{where}: metric", units)
    names = ", ".join(by_name) or "none"

    def axis_key(key):
        value = spec.get(key)
        if value is None:
            return None
        if not isinstance(value, str) or value not in by_name:
            raise InputError(f"{where}: {key}: expected an axis of the study ({names}), got {describe(value)}")
        return value

    x, y = axis_key("x"), axis_key("y")
    plotted = kind in ("heatmap", "line")
    if plotted and x is None:
        raise InputError(f"{where}: x: missing, a {kind} needs an axis of the study ({names})")
    if kind == "heatmap" and y is None:
        raise InputError(f"{where}: y: missing, a heatmap needs a second axis of the study ({names})")
    if kind != "heatmap" and y is not None:
        raise InputError(f"{where}: y: only a heatmap has a y axis, got y = {y!r} for a {kind}")
    if not plotted and x is not None:
        raise InputError(f"{where}: x: a {kind} shows the metric on its x axis, got x = {x!r} "
                         f"(use facet to split it by an axis)")
    if x is not None and x == y:
        raise InputError(f"{where}: y: expected an axis other than x ({x}), got the same")
    shown = [a for a in (x, y) if a is not None]
    random_shown = [a for a in shown if by_name[a].get("kind") == "random"]
    bins = spec.get("bins")
    if bins is not None:
        if not random_shown:
            raise InputError(f"{where}: bins: only for a random axis as x or y, got bins = {describe(bins)} "
                             f"with {'x = ' + repr(x) if x else 'no axis shown'}")
        if isinstance(bins, bool) or not isinstance(bins, numbers.Integral) or not 2 <= bins <= MAX_BINS:
            raise InputError(f"{where}: bins: expected an integer 2..{MAX_BINS}, got {describe(bins)}")
        bins = int(bins)
    elif random_shown:
        raise InputError(f"{where}: {'x' if random_shown[0] == x else 'y'}: {random_shown[0]} is a random axis "
                         f"(no grid values): show it in a histogram or ecdf, or set bins = K to bin it into K "
                         f"bins of equal counts")
    aggregate = spec.get("aggregate")
    if plotted:
        aggregate = "max" if aggregate is None else aggregate
        if not isinstance(aggregate, str) or aggregate not in AGGREGATES:
            raise InputError(f"{where}: aggregate: expected one of {', '.join(AGGREGATES)}, got {describe(aggregate)}")
    elif aggregate is not None:
        raise InputError(f"{where}: aggregate: a {kind} shows every run, got aggregate = {describe(aggregate)}")
    at = spec.get("at", {})
    if not isinstance(at, dict):
        raise InputError(f"{where}: at: expected a table of axis = value, got {describe(at)}")
    fixed = {}
    for name, value in at.items():
        if name not in by_name:
            raise InputError(f"{where}: at: expected an axis of the study ({names}), got {name!r}")
        if name in shown:
            raise InputError(f"{where}: at: {name} is shown on the figure's {'x' if name == x else 'y'} axis, "
                             f"expected an axis that is not shown")
        if not is_discrete(by_name[name]):
            raise InputError(f"{where}: at: {name} is a random axis (no values to fix it at), expected a grid or "
                             f"values axis")
        fixed[name] = _match_value(by_name[name], value, f"{where}: at: {name}")
    if "facet" in spec:
        facet = spec["facet"]
        if facet is False or facet is None:
            facet = None
        elif not isinstance(facet, str) or facet not in by_name:
            raise InputError(f"{where}: facet: expected an axis of the study ({names}) or false, got {describe(facet)}")
        elif facet in shown or facet in fixed:
            raise InputError(f"{where}: facet: {facet} is already {'shown' if facet in shown else 'fixed by at'}, "
                             f"expected another axis")
        elif not is_discrete(by_name[facet]):
            raise InputError(f"{where}: facet: {facet} is a random axis, expected a grid or values axis")
        elif len(axis_values(by_name[facet])) > MAX_FACETS:
            raise InputError(f"{where}: facet: expected an axis of at most {MAX_FACETS} values, got {facet} with "
                             f"{len(axis_values(by_name[facet]))}")
    else:
        facet = _default_facet(by_name.values(), set(shown) | set(fixed))
    return {"kind": kind, "metric": metric, "x": x, "y": y, "aggregate": aggregate, "at": fixed, "facet": facet,
            "bins": bins}


# -- run tables -----------------------------------------------------------------------------------------


def check_table(table, meta) -> None:
    """ValueError naming what is missing unless ``table`` is a run table with a status column and a column per
    axis of ``meta``."""
    columns = getattr(table, "columns", None)
    if columns is None:
        raise InputError(f"table: expected a run table (a pandas DataFrame), got {describe(table)}")
    missing = [name for name in ["status"] + [a["name"] for a in meta.get("axes", [])] if name not in columns]
    if missing:
        raise InputError(f"table: expected a column {missing[0]!r} (the status and one column per axis), got "
                         f"columns {', '.join(map(str, list(columns)[:12]))}" + (", ..." if len(columns) > 12 else ""))
