"""The look every figure of the project shares: matplotlib on demand, joint axes, legends, limits and titles.

`pyplot` imports matplotlib's pyplot only when a figure is drawn (importing
`rrr_sym` never loads matplotlib); the figures of `rrr_sym.plots`, of a plan
(`rrr_sym.plan.PlanResult`) and of a path timing draw with it.  The other
helpers give the simulation, comparison and tuning figures one style: the
desired motion as a wide light band (`DESIRED`), one axis per joint
(`joint_axes`), the legend beside the data (`legend_beside`), y-limits on the
data (`fit_ylim`), torque limits drawn when within `LIMIT_REACH` of the peak
(`draw_limits`) and titles that name the controller (`controller_title`).
"""
from __future__ import annotations

import numpy as np

from .. import control
from ..model.units import JointUnits, as_joint_units

__all__ = ["CONTROLLER_NAMES", "LIMIT_REACH", "DESIRED", "DPI", "pyplot", "joint_units", "controller_title",
           "joint_axes", "legend_beside", "fit_ylim", "limit_note", "torque_axis", "draw_limits",
           "BOUND_REACH", "draw_bounds"]

#: How titles name a controller (a result's ``controller``): `rrr_sym.control.CONTROLLER_NAMES`' titles, and
#: ``custom`` for a law of the user's own.
CONTROLLER_NAMES = {name: words.title for name, words in control.CONTROLLER_NAMES.items()} | {
    "custom": "a controller of the user's own"}

#: A torque limit is drawn when it is at most this many times the joint's peak |torque| (else noted as off scale).
LIMIT_REACH = 3.0

#: How the desired motion is drawn: a wide light band under the thin line of the actual one.
DESIRED = dict(color="0.72", lw=4.0, solid_capstyle="butt", zorder=1)

#: The resolution (dots per inch) of the figures a simulation and a study write.
DPI = 120


def pyplot():
    """``matplotlib.pyplot``, imported when a figure is first drawn (the backend is the caller's choice)."""
    import matplotlib.pyplot as plt

    return plt


def joint_units(units, result, model=None) -> JointUnits:
    """``units`` as a `JointUnits` for the result's joints (types from the model, else the result).

    Parameters
    ----------
    units : JointUnits or {"deg", "rad"}
    result : SimulationResult
    model : rrr_sym.Model, optional
        Used for the joint types when it has the result's joint count.
    """
    n = np.shape(result.q)[1]
    source = model if model is not None and len(model.manifest.get("joints", [])) == n else result
    return as_joint_units(units, source, n)


def controller_title(result) -> str:
    """``ctc (computed torque)`` for titles, from the result's info.

    Parameters
    ----------
    result : SimulationResult
        Its ``controller`` (``custom`` without one) is named by `CONTROLLER_NAMES`.
    """
    name = str(getattr(result, "controller", None) or "custom")
    long = CONTROLLER_NAMES.get(name)
    return f"{name} ({long})" if long and name != "custom" else (long or name)


def joint_axes(plt, n, title, width=7.6):
    """A figure of ``n`` stacked axes (one per joint) sharing the time axis; returns ``(fig, axes)``.

    Parameters
    ----------
    plt : module
        `pyplot`'s module.
    n : int
        The number of joints.
    title : str
        The figure's title.
    width : float
        The figure's width (inches).
    """
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(width, 1.7 * n + 0.9), squeeze=False,
                             layout="constrained")
    fig.suptitle(title)
    axes = axes[:, 0]
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    return fig, axes


def legend_beside(ax, **kw):
    """A legend beside the axis, where it never covers the data.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    **kw
        More arguments of ``ax.legend``.
    """
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", borderaxespad=0.0, **kw)


def fit_ylim(ax, *arrays, floor=0.0):
    """y-limits around the data (and nothing else), with a margin; a flat line gets a visible band.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    *arrays : array_like
        What the axis must show (non-finite values are left out).
    floor : float
        The smallest magnitude the band of a flat line is scaled by.
    """
    values = np.concatenate([np.ravel(a) for a in arrays])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    lo, hi = float(values.min()), float(values.max())
    span = hi - lo
    pad = 0.08 * span if span > 1e-9 * max(abs(lo), abs(hi), floor) else 0.05 * max(abs(lo), abs(hi), floor, 1e-9)
    ax.set_ylim(lo - pad, hi + pad)


def limit_note(tau_max: float, unit: str) -> str:
    """The legend's note for a limit too far from the data to draw: ``limit ±10 N m, off scale``.

    Parameters
    ----------
    tau_max : float
        The limit in the shown unit.
    unit : str
        The shown unit.
    """
    return f"limit ±{tau_max:.3g} {unit}, off scale"


def torque_axis(ax, t, applied, demanded, tau_max, unit, color, label=None, ls="-"):
    """One joint's applied torque (a step: it is held over the period) and its demand where saturated.

    Returns the arrays drawn, which the axis must show (for `fit_ylim`).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    t : ndarray, shape (N,)
        Time (s).
    applied, demanded : ndarray, shape (N,)
        The applied and the demanded torque of the joint (``demanded`` may be None).
    tau_max : float
        The joint's limit (inf: none).
    unit : str
        The axis' effort unit (not used in the drawing).
    color : str
        The line's colour.
    label : str, optional
        A run's label (several runs on one axis), else ``applied``.
    ls : str
        The line style.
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


def draw_limits(ax, tau_max: float, peak: float, unit: str, label: bool = True) -> bool:
    """Draw ±tau_max if within `LIMIT_REACH` of the peak, else put the note in the legend; True if drawn.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    tau_max : float
        The limit in the shown unit (inf: none, which the legend says).
    peak : float
        The largest magnitude the axis shows.
    unit : str
        The shown unit, for the note.
    label : bool
        Whether the limit (or its note) gets a legend entry.
    """
    if not np.isfinite(tau_max):
        if label:
            ax.plot([], [], ls="none", label="no limit")
        return False
    if peak > 0 and tau_max <= LIMIT_REACH * peak:
        for sign in (1, -1):
            ax.axhline(sign * tau_max, color="r", lw=0.9, ls="--", label="limit" if sign > 0 and label else None)
        return True
    if label:
        ax.plot([], [], ls="none", label=limit_note(tau_max, unit))
    return False


#: `draw_bounds` draws a bound within this fraction of the data's span beyond the data (a far one would squash it).
BOUND_REACH = 0.25


def draw_bounds(ax, bounds, *arrays) -> list:
    """Draw each of a joint's lower and upper bound (a position limit) that lies within `BOUND_REACH` of the
    data's span beyond the data; returns the bounds drawn (for `fit_ylim`).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    bounds : (float, float)
        Lower and upper bound in the shown unit; a non-finite one is not drawn.
    *arrays : array_like
        The data the axis shows.
    """
    values = np.concatenate([np.ravel(a) for a in arrays])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return []
    lo, hi = float(values.min()), float(values.max())
    reach = BOUND_REACH * max(hi - lo, 1e-9 * max(1.0, abs(lo), abs(hi)))
    drawn = [float(b) for b in bounds if np.isfinite(b) and lo - reach <= b <= hi + reach]
    for k, bound in enumerate(drawn):
        ax.axhline(bound, color="r", lw=0.9, ls="--", label="limit" if k == 0 else None)
    return drawn

