"""Figures of a simulation: what the seed paper plotted (Figs 8-11) and what a control engineer adds.

Each function takes a `SimulationResult` and returns a matplotlib Figure;
`save_all` writes them one per file (`SimulationResult.plot` draws them too),
`compare` overlays several runs, `tune_figures` draws a tuning's before and
after. The command line selects the Agg backend unless asked to ``--show``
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

import numpy as np

from ._inputs import describe
from .units import JointUnits, as_joint_units

__all__ = ["FIGURES", "ADAPTIVE_FIGURES", "COMPARISONS", "CONTROLLER_NAMES", "LIMIT_REACH", "text_table", "figure", "save_all", "animate",
           "motion_plane", "compare", "compare_metrics", "compare_table", "tune_figures"]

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
