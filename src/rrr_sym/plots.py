"""Figures of a simulation: what the seed paper plotted (Figs 8-11) and what a control engineer adds.

Each function takes a `SimulationResult` and returns a matplotlib Figure;
`save_all` writes them one per file (`SimulationResult.plot` draws them too),
`compare` overlays several runs, `tune_figures` draws a tuning's before and
after, `plot_study` a study's run table (heat maps, lines, histograms and
empirical CDFs of a metric over the study's axes). The command line selects the Agg backend unless asked to ``--show``
the figures.

Every figure shows each joint in its own unit (`rrr_sym.units.JointUnits`):
deg (or rad), deg/s, N m for a revolute joint; m, m/s, N for a prismatic one.
``units`` is a `JointUnits`, or ``"deg"``/``"rad"`` with the joint types of
the model (or of the result's ``info["joint_types"]``).

How the figures are drawn, so that a reader sees what happened:

- the desired motion is a wide light band under a thin line of the actual one
  (both stay visible when they coincide);
- axes are scaled to the data; a torque limit is drawn (and in the legend)
  when it is within `LIMIT_REACH` times the joint's peak torque, otherwise the
  legend says ``limit ±10 N m, off scale``; ``demanded`` appears where the
  demand was saturated;
- titles name the controller (``Joint torque — ctc (computed torque)``);
- the tool path is drawn in 3D with equal axis scales, with top (x-y) and side
  (x-z) views; an arm whose frame origins stay in one plane over the whole run
  (`motion_plane`) is drawn in 2D, in that plane. So is its animation.
"""
from __future__ import annotations

import pathlib
import re

import numpy as np

from ._inputs import describe
from .units import JointUnits, as_joint_units

__all__ = ["FIGURES", "ADAPTIVE_FIGURES", "COMPARISONS", "CONTROLLER_NAMES", "LIMIT_REACH", "text_table", "figure", "save_all", "animate",
           "motion_plane", "compare", "compare_metrics", "compare_table", "tune_figures", "study_figure", "plot_study"]

FIGURES = ("position", "velocity", "acceleration", "torque", "error", "path3d")

#: The figures of a result of the ``adaptive`` controller only (its ``pi_hat``): the parameter estimates.
ADAPTIVE_FIGURES = ("parameters",)

#: The parameter figure labels at most this many estimates, those that moved most.
LABELLED_PARAMETERS = 8

#: The figures of `compare`, each one axis per joint with one colour per run.
COMPARISONS = ("error", "torque", "velocity")

#: How titles name a controller (``info["controller"]`` of a result).
CONTROLLER_NAMES = {"ctc": "computed torque", "pdg": "PD + gravity compensation", "pid": "PID",
                    "adaptive": "adaptive computed torque", "smc": "sliding mode",
                    "custom": "a controller of the user's own"}

#: A torque limit is drawn when it is at most this many times the joint's peak |torque| (else noted as off scale).
LIMIT_REACH = 3.0

#: Frame origins within this fraction of the motion's extent of one plane make a planar arm (`motion_plane`).
PLANAR_TOLERANCE = 1e-6

_DESIRED = dict(color="0.72", lw=4.0, solid_capstyle="butt", zorder=1)
_DPI = 120


def _pyplot():
    import matplotlib.pyplot as plt

    return plt


def _joint_units(units, result, model=None) -> JointUnits:
    """``units`` as a `JointUnits` for the result's joints (types from the model, else the result)."""
    n = np.shape(result.q)[1]
    source = model if model is not None and len(model.manifest.get("joints", [])) == n else result
    return as_joint_units(units, source, n)


def _controller(result) -> str:
    """``ctc (computed torque)`` for titles, from the result's info."""
    name = str((result.info or {}).get("controller", "custom"))
    long = CONTROLLER_NAMES.get(name)
    return f"{name} ({long})" if long and name != "custom" else (long or name)


def _joint_axes(plt, n, title, width=7.6):
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(width, 1.7 * n + 0.9), squeeze=False,
                             layout="constrained")
    fig.suptitle(title)
    axes = axes[:, 0]
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    return fig, axes


def _legend(ax, **kw):
    """A legend beside the axis, where it never covers the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", borderaxespad=0.0, **kw)


def _fit(ax, *arrays, floor=0.0):
    """y-limits around the data (and nothing else), with a margin; a flat line gets a visible band."""
    values = np.concatenate([np.ravel(a) for a in arrays])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    lo, hi = float(values.min()), float(values.max())
    span = hi - lo
    pad = 0.08 * span if span > 1e-9 * max(abs(lo), abs(hi), floor) else 0.05 * max(abs(lo), abs(hi), floor, 1e-9)
    ax.set_ylim(lo - pad, hi + pad)


def _desired_vs_actual(result, actual, desired, what, quantity, units, limit=None):
    """Actual against desired per joint; with ``limit`` (SI, shape (n,)) its ±lines as `_limits` draws them."""
    plt = _pyplot()
    n = actual.shape[1]
    fig, axes = _joint_axes(plt, n, f"{what} — {_controller(result)}")
    actual, desired = units.show(quantity, actual), units.show(quantity, desired)
    shown_limit = None if limit is None else units.show(quantity, limit)
    for j, ax in enumerate(axes):
        ax.plot(result.t, desired[:, j], label="desired", **_DESIRED)
        ax.plot(result.t, actual[:, j], color=f"C{j}", lw=1.3, zorder=2, label="actual")
        unit = units.label(quantity, j)
        ax.set_ylabel(f"joint {j + 1} ({unit})")
        bound = []
        if shown_limit is not None:
            peak = float(np.nanmax(np.abs(np.concatenate([actual[:, j], desired[:, j]]))))
            if _limits(ax, float(shown_limit[j]), peak, unit):
                bound = [[-shown_limit[j], shown_limit[j]]]
            _legend(ax)
        _fit(ax, actual[:, j], desired[:, j], *bound)
    if shown_limit is None:
        _legend(axes[0])
    return fig


def _limit_note(tau_max: float, unit: str) -> str:
    return f"limit ±{tau_max:.3g} {unit}, off scale"


def _torque_axis(ax, t, applied, demanded, tau_max, unit, color, label=None, ls="-"):
    """One joint's applied torque (a step: it is held over the period) and its demand where saturated.

    Returns the arrays drawn, which the axis must show (for `_fit`).
    """
    ax.step(t, applied, where="post", color=color, lw=1.3, ls=ls, zorder=2, label=label or "applied")
    shown = [applied]
    if demanded is not None and np.isfinite(tau_max) and np.any(np.abs(demanded) > tau_max):
        if label is None:
            ax.plot(t, demanded, ":", color="0.45", lw=1.0, zorder=1, label="demanded")
        else:  # one of several runs: its own colour, lighter
            ax.plot(t, demanded, ":", color=color, alpha=0.5, lw=1.0, zorder=1, label=f"{label}: demanded")
        shown.append(demanded)
    return shown


def _limits(ax, tau_max: float, peak: float, unit: str, label: bool = True) -> bool:
    """Draw ±tau_max if within `LIMIT_REACH` of the peak, else put the note in the legend; True if drawn."""
    if not np.isfinite(tau_max):
        if label:
            ax.plot([], [], ls="none", label="no limit")
        return False
    if peak > 0 and tau_max <= LIMIT_REACH * peak:
        for sign in (1, -1):
            ax.axhline(sign * tau_max, color="r", lw=0.9, ls="--", label="limit" if sign > 0 and label else None)
        return True
    if label:
        ax.plot([], [], ls="none", label=_limit_note(tau_max, unit))
    return False


def _torque(result, units):
    plt = _pyplot()
    n = result.tau.shape[1]
    what = "Joint torque" if "prismatic" not in units.types else "Joint torque and force"
    fig, axes = _joint_axes(plt, n, f"{what} — {_controller(result)}")
    for j, ax in enumerate(axes):
        unit = units.label("effort", j)
        shown = _torque_axis(ax, result.t, result.tau[:, j], result.tau_demand[:, j], result.tau_max[j], unit,
                             f"C{j}")
        peak = max(float(np.nanmax(np.abs(s))) for s in shown)
        drawn = _limits(ax, float(result.tau_max[j]), peak, unit)
        _fit(ax, *shown, *([[-result.tau_max[j], result.tau_max[j]]] if drawn else []))
        ax.set_ylabel(f"joint {j + 1} ({unit})")
        _legend(ax)
    return fig


def _error(result, units):
    plt = _pyplot()
    n = result.q.shape[1]
    fig, axes = _joint_axes(plt, n, f"Tracking error q_des − q — {_controller(result)}")
    error = units.show("position", result.error)
    for j, ax in enumerate(axes):
        ax.plot(result.t, error[:, j], color=f"C{j}", lw=1.3)
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_ylabel(f"joint {j + 1} ({units.label('position', j)})")
        _fit(ax, error[:, j])
    return fig


def _parameters(result):
    """The adapted parameters' estimates over time, each relative to its start (or, starting at 0, in SI).

    An entry that starts at ``pi0 != 0`` is drawn as ``(pi^ - pi0) / |pi0|``
    (top), one that starts at 0 as ``pi^`` itself (bottom); the plant's
    values (``info["pi_plant"]``, where the result has them) are dashed in
    the same scale.  The `LABELLED_PARAMETERS` estimates that moved most are
    named in the legend; the others are drawn thin and grey.
    """
    plt = _pyplot()
    pi, names = np.asarray(result.pi_hat, dtype=float), list(result.pi_hat_names)
    start = pi[0]
    target = result.info.get("pi_plant")
    target = None if target is None else np.asarray(target, dtype=float)
    relative = np.abs(start) > 0
    fig, axes = plt.subplots(2, 1, figsize=(7.6, 6.4), sharex=True)
    fig.suptitle(f"Parameter estimates — {_controller(result)}")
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
            _legend(ax)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def motion_plane(points, tolerance: float = PLANAR_TOLERANCE):
    """The plane the points stay in, or None: ``(origin, u, v, names)`` for drawing a planar arm in 2D.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Positions (m), e.g. every frame origin at every sample (``model.frame_origins(result.q)``).
    tolerance : float
        Largest distance from the plane, as a fraction of the points' extent.

    Returns
    -------
    tuple or None
        None if the points span 3D. Otherwise ``origin`` (3,), ``u``, ``v``
        (orthonormal, (3,)) with a point p drawn at ``((p - origin) u, (p - origin) v)``,
        and ``names`` of the two axes: ``("x", "y")``, ``("x", "z")``,
        ``("y", "z")`` for a plane parallel to a coordinate plane (``origin``
        is then 0, so the coordinates are the base frame's), else ``("u", "v")``.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) == 0:
        return None
    extent = float(np.ptp(p, axis=0).max())
    tol = tolerance * extent
    eye = np.eye(3)
    for k, names in ((2, ("x", "y")), (1, ("x", "z")), (0, ("y", "z"))):
        if np.ptp(p[:, k]) <= tol:  # a plane of constant x, y or z: draw in the base frame's coordinates
            u, v = (eye[i] for i in range(3) if i != k)
            return np.zeros(3), u, v, names
    centre = p.mean(axis=0)
    vt = np.linalg.svd(p - centre, full_matrices=False)[2]
    if np.abs((p - centre) @ vt[2]).max() <= tol:
        return centre, vt[0], vt[1], ("u", "v")
    return None


def _in_plane(points, plane):
    origin, u, v, _ = plane
    d = np.asarray(points, dtype=float) - origin
    return d @ u, d @ v


def _cube(ax, points):
    """Equal x, y, z scales: limits of one span around the points, and a cubic box."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2 * 1.08, 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))


def _path(result, model):
    plt = _pyplot()
    actual = model.tool_pose(result.q)[:, :3, 3]
    desired = model.tool_pose(result.q_des)[:, :3, 3]
    origins = model.frame_origins(result.q)
    arm = origins[-1]
    plane = motion_plane(np.concatenate([origins.reshape(-1, 3), desired]))
    title = f"Tool path — {_controller(result)}"

    def draw2d(ax, x, y, names, legend):
        ax.plot(x(desired), y(desired), label="desired", **_DESIRED)
        ax.plot(x(actual), y(actual), color="C0", lw=1.3, zorder=2, label="actual")
        ax.plot(x(arm), y(arm), "-o", color="0.2", lw=2, ms=3, zorder=3, label=f"arm at t = {result.t[-1]:g} s")
        ax.plot(x(actual[:1]), y(actual[:1]), "o", color="g", zorder=4, label="start")
        ax.plot(x(actual[-1:]), y(actual[-1:]), "o", color="r", zorder=4, label="end")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{names[0]} (m)")
        ax.set_ylabel(f"{names[1]} (m)")
        ax.grid(alpha=0.3)
        if legend:
            _legend(ax)

    if plane is not None:
        fig, ax = plt.subplots(figsize=(6.8, 5), layout="constrained")
        coords = lambda pts: _in_plane(pts, plane)  # noqa: E731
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
    _cube(ax, np.concatenate([actual, desired, arm]))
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
        Needed by ``path3d`` (tool positions); gives the joint types of the axis labels, and the velocity
        figure's ±qd_max lines.
    units : JointUnits or {"deg", "rad"}
        How each joint is shown (see the module docstring).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if isinstance(name, str) and name in ADAPTIVE_FIGURES:
        if getattr(result, "pi_hat", None) is None:
            raise ValueError(f"the {name} figure needs a result of the adaptive controller (its pi_hat)")
        return _parameters(result)
    if not isinstance(name, str) or name not in FIGURES:
        raise ValueError(f"unknown figure {name!r}: expected one of {', '.join(FIGURES + ADAPTIVE_FIGURES)}")
    if name == "path3d" and model is None:
        raise ValueError("the path3d figure needs the model (for the tool positions)")
    if model is not None and getattr(model, "n", None) != np.shape(result.q)[1]:
        raise ValueError(f"model: expected a model of the result's {np.shape(result.q)[1]} joints, "
                         f"got {describe(model)}")
    units = _joint_units(units, result, model)
    if name == "position":
        return _desired_vs_actual(result, result.q, result.q_des, "Joint position", "position", units)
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
    plt = _pyplot()
    units = _joint_units(units, result, model)
    paths = []
    for name in FIGURES + (ADAPTIVE_FIGURES if getattr(result, "pi_hat", None) is not None else ()):
        fig = figure(name, result, model, units)
        path = pathlib.Path(out_dir) / f"{name}.{fmt}"
        fig.savefig(path, dpi=_DPI)
        plt.close(fig)
        paths.append(path)
    return paths


def animate(result, model, path: pathlib.Path, fps: int = 25) -> pathlib.Path:
    """A GIF of the arm following the motion (matplotlib's PillowWriter); returns ``path``.

    Every frame has labelled axes (m, equal scales) and the time; an arm
    moving in one plane (`motion_plane`) is drawn in 2D in that plane.

    Parameters
    ----------
    result : SimulationResult
    model : rrr_sym.Model
        For the arm's frames and tool positions.
    path : pathlib.Path
        The GIF to write.
    fps : int
        Frames per second (the samples are thinned to match).
    """
    plt = _pyplot()
    step = max(1, int(round(1.0 / (fps * result.dt)))) if result.dt else 1
    frames = np.arange(0, len(result.t), step)
    if frames[-1] != len(result.t) - 1:
        frames = np.append(frames, len(result.t) - 1)
    origins = model.frame_origins(result.q)
    arms = origins[frames]
    tool = origins[:, -1]
    plane = motion_plane(origins)
    title = f"{model.name} — {_controller(result)}"
    if plane is not None:
        fig, ax = plt.subplots(figsize=(5, 5))
        x, y = _in_plane(arms, plane)
        tx, ty = _in_plane(tool, plane)
        ax_, ay_ = _in_plane(origins, plane)
        centre = ((ax_.min() + ax_.max()) / 2, (ay_.min() + ay_.max()) / 2)
        half = max(float(np.ptp(ax_)), float(np.ptp(ay_)), 1e-3) / 2 * 1.1
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{plane[3][0]} (m)")
        ax.set_ylabel(f"{plane[3][1]} (m)")
        ax.grid(alpha=0.3)
        (line,) = ax.plot([], [], "-o", color="0.2", lw=3, ms=4)
        (trace,) = ax.plot([], [], color="C0", lw=1)

        def put(k, upto):
            line.set_data(x[k], y[k])
            trace.set_data(tx[:upto], ty[:upto])
    else:
        fig = plt.figure(figsize=(5.4, 5.4))
        ax = fig.add_subplot(projection="3d")
        _cube(ax, origins)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        (line,) = ax.plot([], [], [], "-o", color="0.2", lw=3, ms=4)
        (trace,) = ax.plot([], [], [], color="C0", lw=1)

        def put(k, upto):
            line.set_data_3d(*arms[k].T)
            trace.set_data_3d(tool[:upto, 0], tool[:upto, 1], tool[:upto, 2])
    fig.suptitle(title, fontsize="medium")
    clock = ax.set_title("t = 0.00 s")
    fig.tight_layout()
    _write_gif(fig, (line, trace, clock), len(frames), lambda k: (put(k, frames[k] + 1),
               clock.set_text(f"t = {result.t[frames[k]]:.2f} s")), path, fps)
    plt.close(fig)
    return path


def _write_gif(fig, moving, count, update, path, fps):
    """Draw the still parts of ``fig`` once, then per frame only the ``moving`` artists, into a GIF.

    matplotlib's animation writers redraw the whole figure (axes, ticks,
    labels) for every frame, most of the time of a GIF; here the background
    is kept as pixels and restored under each frame.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    canvas = FigureCanvasAgg(fig)
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for k in range(count):
        canvas.restore_region(background)
        update(k)
        for artist in moving:
            fig.draw_artist(artist)
        frames.append(Image.fromarray(np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[..., :3])))
    # one palette, from the last frame (the whole trace drawn), for every frame: quantizing each is slow
    palette = frames[-1].quantize(colors=64, dither=Image.Dither.NONE)
    images = [frame.quantize(palette=palette, dither=Image.Dither.NONE) for frame in frames]
    images[0].save(str(path), format="GIF", save_all=True, append_images=images[1:],
                   duration=int(round(1000 / fps)), loop=0)


# -- several runs ---------------------------------------------------------------------------------------


def _check_runs(results, labels):
    """The runs and their labels checked: results of one robot (joint count and types), one label each."""
    if isinstance(results, (str, bytes)) or not hasattr(results, "__len__") or len(results) == 0:
        raise ValueError(f"results: expected a non-empty list of SimulationResult, got {describe(results)}")
    results = list(results)
    for i, r in enumerate(results):
        if not (hasattr(r, "q") and hasattr(r, "tau") and hasattr(r, "info")):
            raise ValueError(f"results[{i}]: expected a SimulationResult, got {describe(r)}")
    labels = [f"run {i + 1}" for i in range(len(results))] if labels is None else list(labels)
    if len(labels) != len(results):
        raise ValueError(f"labels: expected {len(results)} labels (one per result), got {len(labels)}")
    labels = [str(label) for label in labels]
    first = JointUnits(results[0]).types
    for i, r in enumerate(results[1:], start=1):
        types = JointUnits(r).types
        if types != first:
            raise ValueError(f"results[{i}] ({labels[i]}): expected a run of the same robot as {labels[0]} "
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
        Gives the joint types (else the results' ``info["joint_types"]``).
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
    units = _joint_units(units, results[0], model)
    plt = _pyplot()
    n = units.n
    figures = {}
    what = {"error": ("Tracking error q_des − q", "position"), "torque": ("Joint torque", "effort"),
            "velocity": ("Joint velocity", "velocity")}
    for key in COMPARISONS:
        title, quantity = what[key]
        fig, axes = _joint_axes(plt, n, f"{title}: {len(results)} runs compared", width=8.4)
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
                    shown += _torque_axis(ax, result.t, result.tau[:, j], result.tau_demand[:, j],
                                          result.tau_max[j], unit, color, label=label)
                    limits.add(float(result.tau_max[j]))
            if key == "velocity":  # one reference per robot move: draw each distinct one under the runs
                drawn = []
                for result in results:
                    ref = units.show("velocity", result.qd_des)[:, j]
                    if not any(len(d) == len(ref) and np.allclose(d, ref) for d in drawn):
                        ax.plot(result.t, ref, label="desired" if not drawn else None, **_DESIRED)
                        drawn.append(ref)
                        shown.append(ref)
            if key == "error":
                ax.axhline(0.0, color="0.5", lw=0.6)
            if key == "torque":
                peak = max(float(np.nanmax(np.abs(s))) for s in shown)
                drawn = [tm for tm in sorted(limits) if _limits(ax, tm, peak, unit, label=len(limits) == 1)]
                if len(limits) > 1:
                    for tm in sorted(limits):
                        ax.plot([], [], ls="none", label=f"limit ±{tm:.3g} {unit}"
                                + ("" if tm in drawn else ", off scale"))
                shown += [[-tm, tm] for tm in drawn]
            _fit(ax, *shown)
            ax.set_ylabel(f"joint {j + 1} ({unit})")
            _legend(ax)
        figures[key] = fig
    return figures


#: The rows of `compare_metrics`: (key, label, quantity of the unit or None, per joint).
_METRICS = (("rms_error", "rms error", "position", True), ("max_error", "max error", "position", True),
            ("final_error", "final error", "position", True), ("peak_tau", "peak |tau|", "effort", True),
            ("time_over_limit", "time over limit", "s", True), ("settling_time", "settling time", "s", True),
            ("chattering_onset", "chattering from", "s", True), ("energy", "energy", "J", False))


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
    from ._files import json_safe

    results, labels = _check_runs(results, labels)
    units = _joint_units(units, results[0])
    shown_units = {key: (units.labels(q) if q in ("position", "effort") else [q] * units.n) if per_joint else q
                   for key, _, q, per_joint in _METRICS}
    runs = []
    for result, label in zip(results, labels):
        checked = int((result.info or {}).get("record_every", 1)) <= 1
        row = {"label": label, "controller": (result.info or {}).get("controller"),
               "robot": (result.info or {}).get("robot"), "chattering_checked": checked}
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
    units = _joint_units(units, results[0])
    n = units.n
    rows = [("", *table["labels"]), ("controller", *(str(r["controller"]) for r in table["runs"]))]
    formats = {"rms_error": "{:.3e}", "max_error": "{:.3e}", "final_error": "{:+.3e}", "peak_tau": "{:.4g}",
               "time_over_limit": "{:.3f}", "settling_time": "{:.3f}", "chattering_onset": "{:.3f}",
               "energy": "{:.4g}"}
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


def text_table(rows, indent: str = "") -> list[str]:
    """Rows of cells (strings) as aligned lines: the first column left-aligned, the others right-aligned.

    The one layout of the tables the commands print (metrics, comparisons, tuning results).

    Parameters
    ----------
    rows : sequence of sequence of str
        Every row with the same number of cells.
    indent : str
        Put before every line.

    Returns
    -------
    list of str
        One line per row, without trailing spaces.
    """
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    return [indent + "  ".join(cell.ljust(w) if c == 0 else cell.rjust(w)
                               for c, (cell, w) in enumerate(zip(r, widths))).rstrip() for r in rows]


# -- tuning ---------------------------------------------------------------------------------------------


def tune_figures(result, out, units="deg", fmt: str = "png") -> list[str]:
    """The figures of a gain tuning, written into ``out``: tune_error, tune_torque, tune_cost.

    tune_error and tune_torque have one row per scenario and one column per
    joint; each axis overlays the initial gains (dashed) and the tuned ones
    (solid), and every column shares its y-scale, so rows compare at a glance.
    The torque axes draw the limits (with a legend entry) when within reach
    of the torques (`LIMIT_REACH`), else name them as off scale. tune_cost is
    the objective per IPOPT iteration.

    Parameters
    ----------
    result : rrr_sym.tune.TuneResult
        Its ``scenarios``, ``before`` and ``after`` (one `SimulationResult`
        per scenario) and ``cost_history``.
    out : str or os.PathLike
        An existing folder.
    units : JointUnits or {"deg", "rad"}
        How each joint is shown.
    fmt : str
        A matplotlib format ("png", "pdf", "svg").

    Returns
    -------
    list of str
        The names of the files written, in order.
    """
    plt = _pyplot()
    out = pathlib.Path(out)
    scenarios, before, after = list(result.scenarios), list(result.before), list(result.after)
    if not before or len(before) != len(after) or len(scenarios) != len(before):
        raise ValueError(f"result: expected a TuneResult with one before and after run per scenario, got "
                         f"{len(scenarios)} scenarios, {len(before)} before, {len(after)} after")
    units = _joint_units(units, before[0])
    n, S = units.n, len(scenarios)
    names = []
    for name, quantity, title in (("tune_error", "position", "Tracking error q_des − q"),
                                  ("tune_torque", "effort", "Joint torque")):
        fig, axes = plt.subplots(S, n, figsize=(max(3.0 * n, 7.0), 2.1 * S + 1.2), sharex=True, sharey="col",
                                 squeeze=False, layout="constrained")
        controller = _controller(after[0])
        fig.suptitle(f"{title} per scenario — {controller}: initial (dashed) and tuned (solid) gains")
        for j in range(n):
            unit = units.label(quantity, j)
            shown, peak = [], 0.0
            for s in range(S):
                ax = axes[s, j]
                for label, run, ls in (("initial", before[s], "--"), ("tuned", after[s], "-")):
                    if quantity == "position":
                        y = units.show("position", run.error)[:, j]
                        ax.plot(run.t, y, color="0.45" if ls == "--" else f"C{j}", ls=ls, lw=1.3, label=label)
                        shown.append(y)
                    else:
                        y = run.tau[:, j]
                        ax.step(run.t, y, where="post", color="0.45" if ls == "--" else f"C{j}", ls=ls, lw=1.3,
                                label=label)
                        shown.append(y)
                        peak = max(peak, float(np.nanmax(np.abs(y))))
                ax.grid(alpha=0.3)
                if s == 0:
                    ax.set_title(f"joint {j + 1}", fontsize="medium")
                if j == 0:
                    ax.set_ylabel(f"{scenarios[s].name}\n({unit})", fontsize="small")
                else:
                    ax.set_ylabel(f"({unit})", fontsize="small")
                if s == S - 1:
                    ax.set_xlabel("time (s)")
            if quantity == "effort":
                tau_max = float(after[0].tau_max[j])
                for s in range(S):
                    if _limits(axes[s, j], tau_max, peak, unit):
                        shown.append([-tau_max, tau_max])
            _fit(axes[0, j], *shown)
            axes[0, j].legend(fontsize="x-small", loc="best")
        path = out / f"{name}.{fmt}"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        names.append(path.name)
    fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
    history = np.asarray(result.cost_history, dtype=float)
    ax.semilogy(np.arange(len(history)), history, "o-", ms=3)
    ax.set_xlabel("IPOPT iteration")
    ax.set_ylabel("objective J (as in the summary)")
    ax.set_title(f"Objective per iteration — {_controller(after[0])}")
    ax.grid(alpha=0.3, which="both")
    path = out / f"tune_cost.{fmt}"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    names.append(path.name)
    return names


# -- studies --------------------------------------------------------------------------------------------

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
    raise ValueError(f"figure: axis {name!r} is not an axis of the study")


def _axis_label(axis) -> str:
    return f"{axis['name']} ({axis['unit']})" if axis.get("unit") else axis["name"]


def _shown_value(axis, value) -> str:
    text = f"{value:g}" if isinstance(value, (float, int, np.floating, np.integer)) else str(value)
    return f"{axis['name']} = {text}" + (f" {axis['unit']}" if axis.get("unit") else "")


def _rows_at(column, value) -> np.ndarray:
    """The rows of a table column that hold the axis value ``value`` (numbers within `VALUE_TOLERANCE`)."""
    from ._study_report import VALUE_TOLERANCE, _is_numeric

    column = np.asarray(column)
    if _is_numeric([value]):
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
        from ._study_report import VALUE_TOLERANCE, _is_numeric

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
        if _is_numeric(values):
            v = np.asarray(values, dtype=float)
            order = np.argsort(v, kind="stable")
            v = v[order]
            x = column.astype(float)
            nearest = np.clip(np.searchsorted(v, x), 0, v.size - 1)
            below = np.clip(nearest - 1, 0, v.size - 1)
            nearest = np.where(np.abs(v[below] - x) < np.abs(v[nearest] - x), below, nearest)
            off = np.abs(v[nearest] - x) > VALUE_TOLERANCE * np.maximum(np.abs(v[nearest]), 1e-300)
            if np.any(off):
                raise ValueError(f"table: column {axis['name']} holds {x[np.argmax(off)]:g}, expected one of the "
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
                raise ValueError(f"table: column {axis['name']} holds {unknown[0]!r}, expected one of "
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
    from ._study_report import metric_values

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
    import textwrap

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

    from ._study_report import metric_label

    plt = _pyplot()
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

    from ._study_report import metric_label

    plt = _pyplot()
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
        _fit(ax, *[a.compressed() for a in arrays.values()], *([[tolerance]] if tolerance is not None else []))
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
    from ._study_report import metric_label

    plt = _pyplot()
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
        A figure spec as `rrr_sym._study_report.check_figures` returns it.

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
        figures (`rrr_sym._study_report.check_figures`).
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
    import io

    from ._files import check_output_folder, write_bytes_atomically
    from ._study_report import check_figures, check_table

    plt = _pyplot()
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    if not isinstance(fmt, str) or fmt not in formats:
        raise ValueError(f"fmt: expected one of {', '.join(sorted(formats))}, got {describe(fmt)}")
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
            fig.savefig(buffer, format=fmt, dpi=_DPI)
        finally:
            plt.close(fig)
        write_bytes_atomically(path, buffer.getvalue())
        paths.append(path)
    return paths
