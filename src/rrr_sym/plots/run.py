"""The figures of one simulation: what the seed paper plotted (Figs 8-11) and what a control engineer adds.

`figure` draws one of `FIGURES` (position, velocity, acceleration, torque,
error, the tool path) or, for a result of the adaptive controller, of
`ADAPTIVE_FIGURES` (its parameter estimates); `save_all` writes them one per
file (`SimulationResult.plot` draws them too).
"""
from __future__ import annotations

import pathlib

import numpy as np

from .._core.validate import describe
from .geometry import equal_scales, in_plane, motion_plane
from .style import (DESIRED, DPI, controller_title, draw_bounds, draw_limits, fit_ylim, joint_axes, joint_units,
                    legend_beside, pyplot, torque_axis)
from ..errors import InputError

__all__ = ["FIGURES", "ADAPTIVE_FIGURES", "LABELLED_PARAMETERS", "figure", "save_all"]

#: The figures of every result, by name.
FIGURES = ("position", "velocity", "acceleration", "torque", "error", "path3d")

#: The figures of a result of the ``adaptive`` controller only (its ``pi_hat``): the parameter estimates.
ADAPTIVE_FIGURES = ("parameters",)

#: The parameter figure labels at most this many estimates, those that moved most.
LABELLED_PARAMETERS = 8


def _desired_vs_actual(result, actual, desired, what, quantity, units, limit=None, bounds=None):
    """Actual against desired per joint; with ``limit`` (SI, shape (n,)) its ±lines as `draw_limits` draws them,
    with ``bounds`` (SI, shape (n, 2): the position limits) each bound `draw_bounds` finds within reach."""
    plt = pyplot()
    n = actual.shape[1]
    fig, axes = joint_axes(plt, n, f"{what} — {controller_title(result)}")
    actual, desired = units.show(quantity, actual), units.show(quantity, desired)
    shown_limit = None if limit is None else units.show(quantity, limit)
    shown_bounds = None if bounds is None else units.show(quantity, np.asarray(bounds, dtype=float).T)
    labelled = False
    for j, ax in enumerate(axes):
        ax.plot(result.t, desired[:, j], label="desired", **DESIRED)
        ax.plot(result.t, actual[:, j], color=f"C{j}", lw=1.3, zorder=2, label="actual")
        unit = units.label(quantity, j)
        ax.set_ylabel(f"joint {j + 1} ({unit})")
        bound = []
        if shown_limit is not None:
            peak = float(np.nanmax(np.abs(np.concatenate([actual[:, j], desired[:, j]]))))
            if draw_limits(ax, float(shown_limit[j]), peak, unit):
                bound = [[-shown_limit[j], shown_limit[j]]]
            legend_beside(ax)
        if shown_bounds is not None:
            bound = [draw_bounds(ax, shown_bounds[:, j], actual[:, j], desired[:, j])]
            if bound[0]:
                legend_beside(ax)
                labelled = labelled or j == 0
        fit_ylim(ax, actual[:, j], desired[:, j], *bound)
    if shown_limit is None and not labelled:
        legend_beside(axes[0])
    return fig


def _torque(result, units):
    plt = pyplot()
    n = result.tau.shape[1]
    what = "Joint torque" if "prismatic" not in units.types else "Joint torque and force"
    fig, axes = joint_axes(plt, n, f"{what} — {controller_title(result)}")
    for j, ax in enumerate(axes):
        unit = units.label("effort", j)
        shown = torque_axis(ax, result.t, result.tau[:, j], result.tau_demand[:, j], result.tau_max[j], unit,
                             f"C{j}")
        peak = max(float(np.nanmax(np.abs(s))) for s in shown)
        drawn = draw_limits(ax, float(result.tau_max[j]), peak, unit)
        fit_ylim(ax, *shown, *([[-result.tau_max[j], result.tau_max[j]]] if drawn else []))
        ax.set_ylabel(f"joint {j + 1} ({unit})")
        legend_beside(ax)
    return fig


def _error(result, units):
    plt = pyplot()
    n = result.q.shape[1]
    fig, axes = joint_axes(plt, n, f"Tracking error q_des − q — {controller_title(result)}")
    error = units.show("position", result.error)
    for j, ax in enumerate(axes):
        ax.plot(result.t, error[:, j], color=f"C{j}", lw=1.3)
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_ylabel(f"joint {j + 1} ({units.label('position', j)})")
        fit_ylim(ax, error[:, j])
    return fig


def _parameters(result):
    """The adapted parameters' estimates over time, each relative to its start (or, starting at 0, in SI).

    An entry that starts at ``pi0 != 0`` is drawn as ``(pi^ - pi0) / |pi0|``
    (top), one that starts at 0 as ``pi^`` itself (bottom); the plant's
    values (``result.pi_plant``, where the result has them) are dashed in
    the same scale.  The `LABELLED_PARAMETERS` estimates that moved most are
    named in the legend; the others are drawn thin and grey.
    """
    plt = pyplot()
    pi, names = np.asarray(result.pi_hat, dtype=float), list(result.pi_hat_names)
    start = pi[0]
    target = result.pi_plant
    target = None if target is None else np.asarray(target, dtype=float)
    relative = np.abs(start) > 0
    fig, axes = plt.subplots(2, 1, figsize=(7.6, 6.4), sharex=True)
    fig.suptitle(f"Parameter estimates — {controller_title(result)}")
    for ax, group, label in ((axes[0], relative, "(pi^ − pi^(0)) / |pi^(0)|"),
                             (axes[1], ~relative, "pi^ (entries starting at 0, SI)")):
        columns = np.flatnonzero(group)
        scale = np.where(relative, np.abs(start), 1.0)
        shown = (pi - np.where(relative, start, 0.0)) / scale
        moved = np.abs(shown[:, columns] - shown[0, columns]).max(axis=0) if columns.size else np.zeros(0)
        order = np.argsort(-moved)[:LABELLED_PARAMETERS]
        named = {int(columns[i]) for i in order if moved[i] > 0}
        colour = 0
        for k in columns:
            if k in named:
                line, = ax.plot(result.t, shown[:, k], color=f"C{colour % 10}", lw=1.4, label=names[k])
                colour += 1
                if target is not None:
                    ax.axhline((target[k] - (start[k] if relative[k] else 0.0)) / scale[k], color=line.get_color(),
                               ls="--", lw=0.9)
            else:
                ax.plot(result.t, shown[:, k], color="0.75", lw=0.7)
        ax.set_ylabel(label)
        if not columns.size:
            ax.text(0.5, 0.5, "none", transform=ax.transAxes, ha="center", va="center", color="0.5")
        if ax is axes[0] and target is not None:
            ax.plot([], [], color="0.3", ls="--", lw=0.9, label="the plant's value")
        if named or (ax is axes[0] and target is not None):
            legend_beside(ax)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def _path(result, model):
    plt = pyplot()
    actual = model.tool_pose(result.q)[:, :3, 3]
    desired = model.tool_pose(result.q_des)[:, :3, 3]
    origins = model.frame_origins(result.q)
    arm = origins[-1]
    plane = motion_plane(np.concatenate([origins.reshape(-1, 3), desired]))
    title = f"Tool path — {controller_title(result)}"

    def draw2d(ax, x, y, names, legend):
        ax.plot(x(desired), y(desired), label="desired", **DESIRED)
        ax.plot(x(actual), y(actual), color="C0", lw=1.3, zorder=2, label="actual")
        ax.plot(x(arm), y(arm), "-o", color="0.2", lw=2, ms=3, zorder=3, label=f"arm at t = {result.t[-1]:g} s")
        ax.plot(x(actual[:1]), y(actual[:1]), "o", color="g", zorder=4, label="start")
        ax.plot(x(actual[-1:]), y(actual[-1:]), "o", color="r", zorder=4, label="end")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{names[0]} (m)")
        ax.set_ylabel(f"{names[1]} (m)")
        ax.grid(alpha=0.3)
        if legend:
            legend_beside(ax)

    if plane is not None:
        fig, ax = plt.subplots(figsize=(6.8, 5), layout="constrained")
        coords = lambda pts: in_plane(pts, plane)  # noqa: E731
        draw2d(ax, lambda pts: coords(pts)[0], lambda pts: coords(pts)[1], plane[3], True)
        where = "" if plane[3] != ("u", "v") else " (u, v: axes in the plane of the motion)"
        ax.set_title(f"{title}\nplanar motion, drawn in the {plane[3][0]}-{plane[3][1]} plane{where}", fontsize="medium")
        return fig
    fig = plt.figure(figsize=(11, 5.6), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.35, 1))
    ax = fig.add_subplot(grid[:, 0], projection="3d")
    ax.plot(*desired.T, color="0.6", lw=3.0, label="desired")
    ax.plot(*actual.T, color="C0", lw=1.3, label="actual")
    ax.plot(*arm.T, "-o", color="0.2", lw=2, ms=3, label=f"arm at t = {result.t[-1]:g} s")
    ax.scatter(*actual[0], color="g", label="start")
    ax.scatter(*actual[-1], color="r", label="end")
    equal_scales(ax, np.concatenate([actual, desired, arm]))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title("3D (equal scales)", fontsize="medium")
    for row, (i, k, names) in enumerate(((0, 1, ("x", "y")), (0, 2, ("x", "z")))):
        side = fig.add_subplot(grid[row, 1])
        draw2d(side, lambda pts, i=i: np.asarray(pts)[..., i], lambda pts, k=k: np.asarray(pts)[..., k], names, False)
        side.set_title("top view (x-y)" if row == 0 else "side view (x-z)", fontsize="medium")
    fig.suptitle(title)
    return fig


def figure(name: str, result, model=None, units="deg"):
    """One figure by name.

    Parameters
    ----------
    name : str
        One of `FIGURES`, or of `ADAPTIVE_FIGURES` for a result with ``pi_hat``.
    result : SimulationResult
    model : rrr_sym.Model, optional
        Needed by ``path3d`` (tool positions); gives the joint types of the axis labels, the velocity
        figure's ±qd_max lines, and the position figure's limits where the result does not record them.
    units : JointUnits or {"deg", "rad"}
        How each joint is shown (see the module docstring).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if isinstance(name, str) and name in ADAPTIVE_FIGURES:
        if getattr(result, "pi_hat", None) is None:
            raise InputError(f"the {name} figure needs a result of the adaptive controller (its pi_hat)")
        return _parameters(result)
    if not isinstance(name, str) or name not in FIGURES:
        raise InputError(f"unknown figure {name!r}: expected one of {', '.join(FIGURES + ADAPTIVE_FIGURES)}")
    if name == "path3d" and model is None:
        raise InputError("the path3d figure needs the model (for the tool positions)")
    if model is not None and getattr(model, "n", None) != np.shape(result.q)[1]:
        raise InputError(f"model: expected a model of the result's {np.shape(result.q)[1]} joints, "
                         f"got {describe(model)}")
    units = joint_units(units, result, model)
    if name == "position":  # against the position limits the run recorded (else the model's)
        bounds = getattr(result, "q_limits", None)
        bounds = bounds if bounds is not None else None if model is None else model.q_limits
        return _desired_vs_actual(result, result.q, result.q_des, "Joint position", "position", units,
                                  bounds=bounds)
    if name == "velocity":  # against the model's qd_max
        limit = None if model is None else np.asarray(model.qd_max, dtype=float)
        return _desired_vs_actual(result, result.qd, result.qd_des, "Joint velocity", "velocity", units, limit)
    if name == "acceleration":
        return _desired_vs_actual(result, result.qdd, result.qdd_des, "Joint acceleration", "acceleration", units)
    if name == "torque":
        return _torque(result, units)
    if name == "error":
        return _error(result, units)
    return _path(result, model)


def save_all(result, model, out_dir: pathlib.Path, fmt: str = "png", units="deg") -> list[pathlib.Path]:
    """Write every figure of `FIGURES` (and `ADAPTIVE_FIGURES` for a result with ``pi_hat``) as
    ``out_dir/<name>.<fmt>``; returns the paths.

    Parameters
    ----------
    result : SimulationResult
    model : rrr_sym.Model
    out_dir : pathlib.Path
        An existing folder.
    fmt : str
        A matplotlib format ("png", "pdf", "svg").
    units : JointUnits or {"deg", "rad"}
        How each joint is shown.
    """
    plt = pyplot()
    units = joint_units(units, result, model)
    paths = []
    for name in FIGURES + (ADAPTIVE_FIGURES if getattr(result, "pi_hat", None) is not None else ()):
        fig = figure(name, result, model, units)
        path = pathlib.Path(out_dir) / f"{name}.{fmt}"
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        paths.append(path)
    return paths
