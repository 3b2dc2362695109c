"""The figures of a study's run table: heat maps, lines, histograms and empirical CDFs of a metric over its axes.

`study_figure` draws one checked figure spec (`rrr_sym._study_table.check_figures`);
`plot_study` writes every figure of a study, each file atomically.  Runs that
diverged, could not start or never settled are drawn in their own colours
(`STUDY_FAILURES`), never left out silently.
"""
from __future__ import annotations

import io
import pathlib
import re
import textwrap

import numpy as np

from .._core.files import check_output_folder, write_bytes_atomically
from .._core.validate import describe
from .._study_table import VALUE_TOLERANCE, check_figures, check_table, is_numeric, metric_label, metric_values
from .style import DPI, fit_ylim, pyplot
from ..errors import InputError

__all__ = ["STUDY_FAILURES", "CELL_LABELS", "STUDY_DECADES", "ECDF_POINTS", "MAX_TICKS", "STUDY_BINS", "study_figure",
           "plot_study"]

#: How the cells (heat maps) and points (lines) of runs without a value are drawn: a run diverged, could not
#: start, or (a settling time) never settled; a cell shows the first of these that one of its runs had.
STUDY_FAILURES = (("diverged", "#d62728"), ("invalid", "0.78"), ("never settled", "#f4a3a8"))

#: A heat map writes its values into its cells when a panel has at most this many.
CELL_LABELS = 36


def _halo():
    from matplotlib import patheffects

    return [patheffects.withStroke(linewidth=3.2, foreground="black")]


#: A heat map's colour scale is logarithmic when its largest value is more than this many times its smallest (> 0).
STUDY_DECADES = 100.0

#: An ECDF is drawn through at most this many of its runs' values (evenly spaced in rank, the last included).
ECDF_POINTS = 5000

#: A numeric axis of a study's figure has at most this many ticks (on grid values).
MAX_TICKS = 12

#: The histogram of a study has at most this many bins.
STUDY_BINS = 60


def _study_axis(meta, name):
    for axis in meta["axes"]:
        if axis["name"] == name:
            return axis
    raise InputError(f"figure: axis {name!r} is not an axis of the study")


def _axis_label(axis) -> str:
    return f"{axis['name']} ({axis['unit']})" if axis.get("unit") else axis["name"]


def _shown_value(axis, value) -> str:
    text = f"{value:g}" if isinstance(value, (float, int, np.floating, np.integer)) else str(value)
    return f"{axis['name']} = {text}" + (f" {axis['unit']}" if axis.get("unit") else "")


def _rows_at(column, value) -> np.ndarray:
    """The rows of a table column that hold the axis value ``value`` (numbers within `VALUE_TOLERANCE`)."""
    column = np.asarray(column)
    if is_numeric([value]):
        return np.abs(column.astype(float) - float(value)) <= VALUE_TOLERANCE * max(abs(float(value)), 1e-300)
    return column.astype(str) == str(value)


def _geometric(values) -> bool:
    """Positive values spaced by a constant ratio (a log-spaced grid of at least 3 values): drawn on a log axis."""
    v = np.asarray(values, dtype=float)
    if v.size < 3 or np.any(v <= 0):
        return False
    ratios = v[1:] / v[:-1]
    return bool(np.allclose(ratios, ratios[0], rtol=1e-6) and not np.allclose(np.diff(v), v[1] - v[0], rtol=1e-6))


class _Coordinate:
    """Where the runs of one shown axis go: a cell index per row, the cells' edges and centres, tick labels.

    A numeric grid or values axis has one cell per value, centred on it (edges half way between values,
    geometric half way on a log-spaced grid); a text axis one cell per value at 0, 1, ...; a random axis with
    ``bins`` K cells of equal counts, their edges the quantiles of the drawn values.
    """

    def __init__(self, axis, column, bins=None):
        self.axis, self.label, self.log, self.ticks = axis, _axis_label(axis), False, None
        column = np.asarray(column)
        if bins is not None:
            x = column.astype(float)
            edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, bins + 1)))
            if edges.size < 2:
                edges = np.array([edges[0] - 0.5, edges[0] + 0.5])
            self.index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
            self.edges = edges
            self.centres = np.array([np.median(x[self.index == k]) if np.any(self.index == k)
                                     else (edges[k] + edges[k + 1]) / 2 for k in range(edges.size - 1)])
            self.note = f"{axis['name']} in {edges.size - 1} bins of equal counts"
            return
        self.note = None
        values = list(axis["values"])
        if is_numeric(values):
            v = np.asarray(values, dtype=float)
            order = np.argsort(v, kind="stable")
            v = v[order]
            x = column.astype(float)
            nearest = np.clip(np.searchsorted(v, x), 0, v.size - 1)
            below = np.clip(nearest - 1, 0, v.size - 1)
            nearest = np.where(np.abs(v[below] - x) < np.abs(v[nearest] - x), below, nearest)
            off = np.abs(v[nearest] - x) > VALUE_TOLERANCE * np.maximum(np.abs(v[nearest]), 1e-300)
            if np.any(off):
                raise InputError(f"table: column {axis['name']} holds {x[np.argmax(off)]:g}, expected one of the "
                                 f"axis values")
            self.index, self.centres = nearest, v
            self.log = _geometric(v)
            if v.size == 1:
                half = 0.5 * abs(v[0]) if v[0] != 0 else 0.5
                self.edges = np.array([v[0] - half, v[0] + half])
            elif self.log:
                mid = np.sqrt(v[1:] * v[:-1])
                self.edges = np.concatenate([[v[0] ** 2 / mid[0]], mid, [v[-1] ** 2 / mid[-1]]])
            else:
                mid = (v[1:] + v[:-1]) / 2
                self.edges = np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])
        else:
            text = [str(value) for value in values]
            position = {t: k for k, t in enumerate(text)}
            found = column.astype(str)
            unknown = [t for t in found if t not in position]
            if unknown:
                raise InputError(f"table: column {axis['name']} holds {unknown[0]!r}, expected one of "
                                 f"{', '.join(text)}")
            self.index = np.array([position[t] for t in found], dtype=np.int64)
            self.centres = np.arange(len(text), dtype=float)
            self.edges = np.arange(len(text) + 1, dtype=float) - 0.5
            self.ticks = text

    @property
    def size(self) -> int:
        return self.edges.size - 1

    def style(self, ax, which: str, cells: bool = True):
        """Label the axis, its scale and its ticks.

        ``cells``: the axis shows cells (a heat map): its limits are the outer cells' edges and its ticks the
        grid values only, so no tick names a value beyond the grid (a half-cell margin below a payload of 0).
        """
        (ax.set_xlabel if which == "x" else ax.set_ylabel)(self.label)
        if self.log:
            (ax.set_xscale if which == "x" else ax.set_yscale)("log")
        ticks = self.ticks
        if ticks is None and self.note is None:  # a numeric grid: its values, at most MAX_TICKS of them
            keep = np.unique(np.linspace(0, self.centres.size - 1, min(self.centres.size, MAX_TICKS)).round()
                             .astype(np.int64))
            positions, ticks = self.centres[keep], [f"{v:g}" for v in self.centres[keep]]
        else:
            positions = self.centres
        if ticks is not None:
            rotate = max(len(t) for t in ticks) * len(ticks) > (40 if which == "x" else 10**9)
            (ax.set_xticks if which == "x" else ax.set_yticks)(positions, ticks,
                                                             **(dict(rotation=30, ha="right") if rotate else {}))
            (ax.set_xticks if which == "x" else ax.set_yticks)([], minor=True)
        if cells:
            (ax.set_xlim if which == "x" else ax.set_ylim)(self.edges[0], self.edges[-1])


def _cell_grid(value, status, codes, shape, aggregate):
    """Per cell the aggregate of its ok runs' values and its failure (0: none, 1.. `STUDY_FAILURES`'s index + 1).

    Returns ``(Z, failure, runs)``: Z a masked array of ``shape`` (masked where a run failed or no run fell),
    failure and runs (the count of runs per cell) integer arrays of ``shape``.
    """
    import pandas as pd

    cells = int(np.prod(shape))
    runs = np.bincount(codes, minlength=cells)
    failure = np.zeros(cells, dtype=np.int64)
    for k, name in reversed(list(enumerate(("diverged", "invalid"), start=1))):
        hit = np.bincount(codes, weights=(status == name).astype(float), minlength=cells) > 0
        failure[hit] = k
    unsettled = np.bincount(codes, weights=((status == "ok") & ~np.isfinite(value)).astype(float),
                            minlength=cells) > 0
    failure[(failure == 0) & unsettled] = 3
    good = (status == "ok") & np.isfinite(value)
    z = np.full(cells, np.nan)
    if good.any():
        combined = pd.Series(value[good]).groupby(codes[good]).agg(aggregate)
        z[combined.index.to_numpy()] = combined.to_numpy()
    z[failure > 0] = np.nan
    return (np.ma.masked_invalid(z.reshape(shape)), failure.reshape(shape), runs.reshape(shape))


def _study_selection(table, meta, spec):
    """The rows at the spec's ``at`` values, their metric values and status, and the facet's panels."""
    rows = np.ones(len(table), dtype=bool)
    for name, value in spec["at"].items():
        rows &= _rows_at(table[name].to_numpy(), value)
    part = table[rows]
    value = metric_values(part, spec["metric"], meta)
    status = np.asarray(part["status"], dtype=object).astype(str)
    panels = [(None, np.ones(len(part), dtype=bool))]
    if spec["facet"] is not None:
        axis = _study_axis(meta, spec["facet"])
        panels = [(_shown_value(axis, v), _rows_at(part[spec["facet"]].to_numpy(), v)) for v in axis["values"]]
    return part, value, status, panels


def _aggregated_over(meta, spec, part) -> str:
    """``max over move_time (3 values) and 20 random draws``; ``payload = 0.5 kg``; for a title."""
    shown = {spec["x"], spec["y"], spec["facet"], *spec["at"]}
    over = [f"{a['name']} ({len(a['values'])} values)" for a in meta["axes"]
            if a["kind"] != "random" and a["name"] not in shown and len(a["values"]) > 1]
    random = [a["name"] for a in meta["axes"] if a["kind"] == "random" and a["name"] not in shown]
    samples = int(meta.get("samples", 1))
    if random and samples > 1:
        over.append(f"{samples} random draws of {', '.join(random)}")
    listed = ", ".join(over[:-1]) + " and " + over[-1] if len(over) > 1 else "".join(over)
    text = f"{spec['aggregate']} over {listed}" if over else \
        f"one run per {'cell' if spec['kind'] == 'heatmap' else 'point'}"
    fixed = [_shown_value(_study_axis(meta, name), value) for name, value in spec["at"].items()]
    return text + (f"; at {', '.join(fixed)}" if fixed else "")


def _tolerance_of(meta, spec):
    """The study's tolerance value when the figure draws its metric, else None."""
    tolerance = meta.get("tolerance") or {}
    return float(tolerance["value"]) if tolerance.get("metric") == spec["metric"] else None


def _wrapped(fig, text: str) -> str:
    """``text`` broken into lines that fit the figure's width (a title's second line)."""
    return "\n".join(textwrap.wrap(text, width=max(40, int(fig.get_figwidth() * 12))))


def _legend_below(fig, handles):
    """A legend under the axes, in columns, so the axes keep the figure's width."""
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 2), fontsize="small",
               frameon=False)


def _failure_handles(present):
    from matplotlib.patches import Patch

    return [Patch(facecolor=colour, edgecolor="0.3", label=name)
            for k, (name, colour) in enumerate(STUDY_FAILURES, start=1) if k in present]


def _nothing_to_show(status, value) -> str:
    """Why a figure has no value to draw: no run finished, or the ok runs have none (never settled)."""
    ok = int(np.sum(status == "ok"))
    counts = ", ".join(f"{int(np.sum(status == name))} {name}" for name in ("diverged", "invalid")
                       if np.any(status == name))
    if ok:
        return f"the {ok} ok run{'s' if ok > 1 else ''} never settled" + (f"\n({counts})" if counts else "")
    return "no finished run to show" + (f"\n({counts})" if counts else "")


def _no_data_panel(ax, status, value):
    """An axes that says there is nothing to draw, without ticks that would read as data."""
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.text(0.5, 0.5, _nothing_to_show(status, value), transform=ax.transAxes, ha="center", va="center",
            fontsize="large", bbox=dict(facecolor="white", edgecolor="0.3"))


def _study_heatmap(table, meta, spec):
    from matplotlib.colors import ListedColormap, LogNorm, Normalize
    from matplotlib.lines import Line2D

    plt = pyplot()
    part, value, status, panels = _study_selection(table, meta, spec)
    xs = _Coordinate(_study_axis(meta, spec["x"]), part[spec["x"]].to_numpy(), spec["bins"]
                     if _study_axis(meta, spec["x"])["kind"] == "random" else None)
    ys = _Coordinate(_study_axis(meta, spec["y"]), part[spec["y"]].to_numpy(), spec["bins"]
                     if _study_axis(meta, spec["y"])["kind"] == "random" else None)
    shape = (ys.size, xs.size)
    codes = ys.index * xs.size + xs.index
    grids = [(title, *_cell_grid(value[rows], status[rows], codes[rows], shape, spec["aggregate"]))
             for title, rows in panels]
    finite = np.concatenate([g[1].compressed() for g in grids])
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if lo > 0 and hi > STUDY_DECADES * lo:  # values over decades: a linear scale would hide all but the largest
        norm = LogNorm(lo, hi)
    else:
        norm = Normalize(lo, hi if hi > lo else lo + max(abs(lo), 1.0) * 1e-6)
    count = len(panels)
    cols = min(count, 3)
    rows_ = -(-count // cols)
    fig, axes = plt.subplots(rows_, cols, figsize=(4.4 * cols + 1.6, 3.8 * rows_ + 1.3), squeeze=False,
                             sharex=True, sharey=True, layout="constrained")
    tolerance = _tolerance_of(meta, spec)
    unit = metric_label(spec["metric"], meta)
    present, contoured = set(), False
    halo = _halo()  # the tolerance's white line outlined in black: seen on dark and light cells
    for k, (title, z, failure, runs) in enumerate(grids):
        ax = axes.flat[k]
        mesh = ax.pcolormesh(xs.edges, ys.edges, z, cmap="viridis", norm=norm, shading="flat")
        for code, (name, colour) in enumerate(STUDY_FAILURES, start=1):
            if np.any(failure == code):
                present.add(code)
                ax.pcolormesh(xs.edges, ys.edges, np.ma.masked_where(failure != code, np.ones(shape)),
                              cmap=ListedColormap([colour]), vmin=0, vmax=1, shading="flat")
        empty = runs == 0
        if np.any(empty):
            ax.pcolormesh(xs.edges, ys.edges, np.ma.masked_where(~empty, np.ones(shape)),
                          cmap=ListedColormap(["white"]), vmin=0, vmax=1, shading="flat", hatch="//")
        numeric = xs.ticks is None and ys.ticks is None  # a contour between text values would mean nothing
        if tolerance is not None and numeric and min(shape) >= 2 and z.count() and z.min() < tolerance < z.max():
            ax.contour(xs.centres, ys.centres, z, levels=[tolerance], colors="white", linewidths=1.6,
                       linestyles="--").set(path_effects=halo)
            contoured = True
        if z.size <= CELL_LABELS and xs.note is None and ys.note is None:  # binned cells can be too narrow
            for (i, j), v in np.ndenumerate(z.filled(np.nan)):
                if np.isfinite(v):
                    ax.text(xs.centres[j], ys.centres[i], f"{v:.3g}", ha="center", va="center",
                            fontsize="x-small", color="black" if norm(v) > 0.6 else "white")
        if title:
            ax.set_title(title, fontsize="medium")
        xs.style(ax, "x")
        if k + cols < count:  # a panel below shows the x axis' ticks and label
            ax.set_xlabel("")
        if k % cols == 0:
            ys.style(ax, "y")
        elif ys.ticks is not None:
            ys.style(ax, "y")
            ax.set_ylabel("")
    for ax in axes.flat[count:]:
        ax.set_visible(False)
    if finite.size:
        fig.colorbar(mesh, ax=list(axes.flat[:count]), label=unit + (", log scale" if isinstance(norm, LogNorm) else ""),
                     shrink=0.9)
    else:
        axes.flat[0].text(0.5, 0.5, _nothing_to_show(status, value), transform=axes.flat[0].transAxes, ha="center",
                          va="center", bbox=dict(facecolor="white", edgecolor="0.3"))
    handles = _failure_handles(present)
    if contoured:
        handles.append(Line2D([], [], color="white", lw=1.6, ls="--", path_effects=halo,
                              label=f"tolerance {tolerance:g} {meta['tolerance'].get('unit', '')}".rstrip()))
    if np.any([np.any(g[3] == 0) for g in grids]):
        from matplotlib.patches import Patch

        handles.append(Patch(facecolor="white", edgecolor="0.3", hatch="//", label="no run"))
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize="small", frameon=False)
    notes = [n for n in (xs.note, ys.note) if n]
    fig.suptitle(f"{metric_label(spec['metric'], meta, unit=False)} over {spec['x']} and {spec['y']}\n"
                 + _wrapped(fig, _aggregated_over(meta, spec, part) + (f"; {'; '.join(notes)}" if notes else "")
                            + ("; a cell with a failed run is drawn as failed" if present else "")),
                 fontsize="medium")
    fig.study_arrays = {title: z for title, z, _, _ in grids}
    return fig


def _study_line(table, meta, spec):
    from matplotlib.transforms import blended_transform_factory

    plt = pyplot()
    part, value, status, panels = _study_selection(table, meta, spec)
    axis = _study_axis(meta, spec["x"])
    xs = _Coordinate(axis, part[spec["x"]].to_numpy(), spec["bins"] if axis["kind"] == "random" else None)
    fig, ax = plt.subplots(figsize=(7.6, 4.4), layout="constrained")
    top = blended_transform_factory(ax.transData, ax.transAxes)
    present, arrays = set(), {}
    for k, (title, rows) in enumerate(panels):
        z, failure, runs = _cell_grid(value[rows], status[rows], xs.index[rows], (xs.size,), spec["aggregate"])
        arrays[title] = z
        colour = f"C{k % 10}"
        ax.plot(xs.centres, z, "o-", ms=3.5, lw=1.4, color=colour, label=title or "_")
        for code, (name, failed) in enumerate(STUDY_FAILURES, start=1):
            where = failure == code
            if np.any(where):
                present.add(code)
                ax.plot(xs.centres[where], np.full(where.sum(), 0.97), "X", ms=8, color=failed, mec="0.3",
                        transform=top, clip_on=False, zorder=4)
    tolerance = _tolerance_of(meta, spec)
    if tolerance is not None:
        unit = meta["tolerance"].get("unit", "")
        ax.axhline(tolerance, color="r", lw=1.0, ls="--", label=f"tolerance {tolerance:g} {unit}".rstrip())
    from matplotlib.lines import Line2D

    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], ls="none", marker="X", ms=8, color=STUDY_FAILURES[c - 1][1], mec="0.3",
                       label=f"{STUDY_FAILURES[c - 1][0]} (at the top)") for c in sorted(present)]
    if handles:
        _legend_below(fig, handles)
    xs.style(ax, "x", cells=False)
    ax.set_ylabel(metric_label(spec["metric"], meta))
    if any(a.count() for a in arrays.values()):
        fit_ylim(ax, *[a.compressed() for a in arrays.values()], *([[tolerance]] if tolerance is not None else []))
    else:  # the failure marks alone: no y scale to read them against
        ax.set_yticks([])
        ax.text(0.5, 0.5, _nothing_to_show(status, value), transform=ax.transAxes, ha="center", va="center",
                fontsize="large", bbox=dict(facecolor="white", edgecolor="0.3"))
    ax.grid(alpha=0.3)
    ax.set_title(f"{metric_label(spec['metric'], meta, unit=False)} against {spec['x']}\n"
                 + _wrapped(fig, _aggregated_over(meta, spec, part) + (f"; {xs.note}" if xs.note else "")),
                 fontsize="medium")
    fig.study_arrays = arrays
    return fig


def _study_distribution(table, meta, spec):
    """A histogram or an ECDF of the ok runs' metric, one per facet value overlaid."""
    plt = pyplot()
    part, value, status, panels = _study_selection(table, meta, spec)
    tolerance = _tolerance_of(meta, spec)
    unit = (meta.get("tolerance") or {}).get("unit", "")
    good = (status == "ok") & np.isfinite(value)
    finite = value[good]
    fig, ax = plt.subplots(figsize=(7.6, 4.4), layout="constrained")
    edges = None
    if spec["kind"] == "histogram" and finite.size:
        edges = np.histogram_bin_edges(finite, bins="auto")
        if edges.size - 1 > STUDY_BINS:
            edges = np.linspace(finite.min(), finite.max(), STUDY_BINS + 1)
        if edges[-1] <= edges[0]:  # one value: a narrow bar around it
            half = 0.01 * abs(edges[0]) if edges[0] != 0 else 0.01
            edges = np.array([edges[0] - half, edges[0] + half])
    arrays, curves = {}, []
    for k, (title, rows) in enumerate(panels):
        v = np.sort(value[rows & good])
        total = int(rows.sum())
        arrays[title] = v
        label = title or "all runs"
        if tolerance is not None:
            within = int(np.sum(v <= tolerance))
            label += f": {100 * within / total:.1f} % within ({within}/{total})" if total else ": no runs"
        else:
            label += f": {v.size} of {total} runs"
        failed = int(np.sum(rows & (status != "ok")))
        if failed:
            label += f", {failed} diverged or invalid"
        colour = f"C{k % 10}"
        if spec["kind"] == "histogram":
            if v.size:
                ax.hist(v, bins=edges, histtype="stepfilled", alpha=0.25 if len(panels) > 1 else 0.5, color=colour)
                ax.hist(v, bins=edges, histtype="step", lw=1.4, color=colour, label=label)
            else:
                ax.plot([], [], color=colour, label=label)
        elif v.size:
            # the share of all of the panel's runs at or below x: failed runs never count, so the curve ends below 1;
            # a million runs are drawn through `ECDF_POINTS` of them (every step is shorter than a pixel)
            keep = np.unique(np.linspace(0, v.size - 1, min(v.size, ECDF_POINTS)).round().astype(np.int64))
            curves += ax.step(np.concatenate([[v[0]], v[keep]]), np.concatenate([[0.0], (keep + 1) / max(total, 1)]),
                              where="post", lw=1.5, color=colour, label=label)
        else:
            ax.plot([], [], color=colour, label=label)
    if tolerance is not None and finite.size:
        ax.axvline(tolerance, color="r", lw=1.0, ls="--", label=f"tolerance {tolerance:g} {unit}".rstrip())
    ax.set_xlabel(metric_label(spec["metric"], meta))
    if not finite.size:
        _no_data_panel(ax, status, value)
    else:
        if spec["kind"] == "histogram":
            ax.set_ylabel("runs")
            ax.set_ylim(bottom=0.0)
        else:
            ax.set_ylabel("share of runs at or below\n(of all runs: failed ones never count)")
            ax.set_ylim(0.0, 1.02)
        lo, hi = float(finite.min()), float(finite.max())
        if hi <= lo:  # one value: ticks at it only, and no negative values around a value that cannot be
            half = 0.05 * abs(lo) if lo != 0 else 1.0
            ax.set_xlim(lo - half, max([lo + half] + ([tolerance * 1.05] if tolerance is not None else [])))
            ax.set_xticks([lo] + ([tolerance] if tolerance is not None and tolerance != lo else []))
        elif lo >= 0 and ax.get_xlim()[0] < 0:  # the metrics are magnitudes and times: none is negative
            ax.set_xlim(left=0.0)
        right = ax.get_xlim()[1]
        for line in curves:  # an ECDF runs on at its last height to the right edge
            x, y = line.get_data()
            line.set_data(np.append(x, max(right, x[-1])), np.append(y, y[-1]))
    ax.grid(alpha=0.3)
    _legend_below(fig, ax.get_legend_handles_labels()[0])
    counts = {name: int(np.sum(status == name)) for name in ("diverged", "invalid")}
    unsettled = int(np.sum((status == "ok") & ~np.isfinite(value)))
    what = "Histogram" if spec["kind"] == "histogram" else "Empirical CDF"
    fixed = [_shown_value(_study_axis(meta, name), v) for name, v in spec["at"].items()]
    ax.set_title(f"{what} of {metric_label(spec['metric'], meta, unit=False)}, {int(good.sum())} of {len(part)} "
                 f"runs shown\n{int(np.sum(status == 'ok'))} ok" + (f" ({unsettled} never settled)" if unsettled else "")
                 + f", {counts['diverged']} diverged, {counts['invalid']} invalid"
                 + (f"; at {', '.join(fixed)}" if fixed else ""), fontsize="medium")
    fig.study_arrays = arrays
    return fig


def study_figure(table, meta, spec):
    """One figure of a study's run table.

    Parameters
    ----------
    table : pandas.DataFrame
        The run table (`rrr_sym.sweep`).
    meta : dict
        The study's meta (``axes``, ``metrics``, ``tolerance``, ``samples``).
    spec : dict
        A figure spec as `rrr_sym._study_table.check_figures` returns it.

    Returns
    -------
    matplotlib.figure.Figure
        With ``study_arrays``: per panel (its title, None without a facet)
        the values drawn: a heat map's cells, shape (y values, x values),
        masked where no value is drawn; a line's points; a histogram's or
        ECDF's sorted values.

    Notes
    -----
    Heat map: one cell per grid value, centred on it (uneven grids have
    uneven cells; a log-spaced grid is drawn on a log axis), the colour
    scale shared by the panels of a facet, cells with a diverged, invalid
    or never-settled run drawn in their own colours, the tolerance as a
    dashed contour.  Line: one line per facet value, failed points marked
    at the top, the tolerance dashed.  Histogram and ECDF: the ok runs, one
    per facet value overlaid, the share within tolerance (of all runs) in
    the legend; the ECDF's height is a share of all runs, so it meets the
    tolerance line at that share.
    """
    draw = {"heatmap": _study_heatmap, "line": _study_line, "histogram": _study_distribution,
            "ecdf": _study_distribution}
    return draw[spec["kind"]](table, meta, spec)


def _study_file_name(spec) -> str:
    parts = [spec["kind"], spec["metric"]] + [spec[k] for k in ("x", "y") if spec.get(k)]
    return "-".join(re.sub(r"[^A-Za-z0-9._]+", "_", p) for p in parts)


def plot_study(table, meta, out, fmt: str = "png") -> list[pathlib.Path]:
    """Every figure of a study written into ``out`` as ``<kind>-<metric>-<x>[-<y>].<fmt>``; returns the paths.

    Parameters
    ----------
    table : pandas.DataFrame
        The run table.
    meta : dict
        The study's meta; its ``figures`` (checked specs), else the default
        figures (`rrr_sym._study_table.check_figures`).
    out : str or os.PathLike
        A folder (created if it does not exist).
    fmt : str
        A matplotlib format ("png", "pdf", "svg").

    Returns
    -------
    list of pathlib.Path
        In the order of the specs; a name two specs share gets ``-2``,
        ``-3`` ... in order.  Each file is written atomically.

    See Also
    --------
    study_figure : one figure, and what it draws.
    """
    plt = pyplot()
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    if not isinstance(fmt, str) or fmt not in formats:
        raise InputError(f"fmt: expected one of {', '.join(sorted(formats))}, got {describe(fmt)}")
    check_table(table, meta)
    specs = check_figures(meta.get("figures") or None, meta["axes"], meta["metrics"], int(meta["n"]),
                          tolerance=meta.get("tolerance"))
    out = check_output_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    paths, used = [], {}
    for spec in specs:
        stem = _study_file_name(spec)
        used[stem] = used.get(stem, 0) + 1
        path = out / (f"{stem}.{fmt}" if used[stem] == 1 else f"{stem}-{used[stem]}.{fmt}")
        fig = study_figure(table, meta, spec)
        buffer = io.BytesIO()
        try:
            fig.savefig(buffer, format=fmt, dpi=DPI)
        finally:
            plt.close(fig)
        write_bytes_atomically(path, buffer.getvalue())
        paths.append(path)
    return paths
