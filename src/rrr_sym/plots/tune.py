"""The figures of a gain tuning: each scenario's error and torque before and after, and the cost per iteration."""
from __future__ import annotations

import pathlib

import numpy as np

from .style import controller_title, draw_limits, fit_ylim, joint_units, pyplot
from ..errors import InputError

__all__ = ["tune_figures"]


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
    plt = pyplot()
    out = pathlib.Path(out)
    scenarios, before, after = list(result.scenarios), list(result.before), list(result.after)
    if not before or len(before) != len(after) or len(scenarios) != len(before):
        raise InputError(f"result: expected a TuneResult with one before and after run per scenario, got "
                         f"{len(scenarios)} scenarios, {len(before)} before, {len(after)} after")
    units = joint_units(units, before[0])
    n, S = units.n, len(scenarios)
    names = []
    for name, quantity, title in (("tune_error", "position", "Tracking error q_des − q"),
                                  ("tune_torque", "effort", "Joint torque")):
        fig, axes = plt.subplots(S, n, figsize=(max(3.0 * n, 7.0), 2.1 * S + 1.2), sharex=True, sharey="col",
                                 squeeze=False, layout="constrained")
        controller = controller_title(after[0])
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
                    if draw_limits(axes[s, j], tau_max, peak, unit):
                        shown.append([-tau_max, tau_max])
            fit_ylim(axes[0, j], *shown)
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
    ax.set_title(f"Objective per iteration — {controller_title(after[0])}")
    ax.grid(alpha=0.3, which="both")
    path = out / f"tune_cost.{fmt}"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    names.append(path.name)
    return names

