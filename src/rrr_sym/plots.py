"""Figures of a simulation: what the seed paper plotted (Figs 8-11) and what a control engineer adds.

Each function takes a `SimulationResult` and returns a matplotlib Figure;
`save_all` writes them one per file (`SimulationResult.plot` draws them too).
The command line selects the Agg backend unless asked to ``--show`` the figures.
Each joint's axis is labelled in its own unit: rad, rad/s, N m for a revolute
joint, m, m/s, N for a prismatic one (from the model's joint types, or the
result's ``info["joint_types"]``).
"""
from __future__ import annotations

import pathlib

import numpy as np

__all__ = ["FIGURES", "UNITS", "joint_units", "figure", "save_all", "animate"]

FIGURES = ("position", "velocity", "acceleration", "torque", "error", "path3d")

#: Units of (position, velocity, acceleration, effort) by joint type.
UNITS = {"revolute": ("rad", "rad/s", "rad/s²", "N m"), "prismatic": ("m", "m/s", "m/s²", "N")}


def joint_units(result, model=None) -> list[tuple]:
    """Per joint, the units of position, velocity, acceleration and effort (see `UNITS`).

    Parameters
    ----------
    result : SimulationResult
        Its ``info["joint_types"]`` is used without a model.
    model : rrr_sym.Model, optional
        Its manifest's joint types come first.
    """
    n = result.q.shape[1]
    if model is not None:
        types = [j.get("type", "revolute") for j in model.manifest.get("joints", [])]
    else:
        types = list((result.info or {}).get("joint_types") or [])
    if len(types) != n:
        types = ["revolute"] * n
    for t in types:
        if t not in UNITS:
            raise ValueError(f"joint type: expected one of {', '.join(UNITS)}, got {t!r}")
    return [UNITS[t] for t in types]


def _pyplot():
    import matplotlib.pyplot as plt

    return plt


def _joint_axes(plt, n, title):
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7, 1.9 * n + 0.8), squeeze=False)
    fig.suptitle(title)
    axes = axes[:, 0]
    axes[-1].set_xlabel("time (s)")
    return fig, axes


def _desired_vs_actual(result, actual, desired, title, units):
    plt = _pyplot()
    n = actual.shape[1]
    fig, axes = _joint_axes(plt, n, title)
    for j, ax in enumerate(axes):
        ax.plot(result.t, desired[:, j], "--", color="0.4", label="desired")
        ax.plot(result.t, actual[:, j], color=f"C{j}", label="actual")
        ax.set_ylabel(f"joint {j + 1} ({units[j]})")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    fig.tight_layout()
    return fig


def figure(name: str, result, model=None):
    """One figure by name.

    Parameters
    ----------
    name : str
        One of `FIGURES`.
    result : SimulationResult
    model : rrr_sym.Model, optional
        Needed by ``path3d`` (tool positions); gives the joint types of the axis labels.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(name, str) or name not in FIGURES:
        raise ValueError(f"unknown figure {name!r}: expected one of {', '.join(FIGURES)}")
    if name == "path3d" and model is None:
        raise ValueError("the path3d figure needs the model (for the tool positions)")
    units = joint_units(result, model)
    if name == "position":
        return _desired_vs_actual(result, result.q, result.q_des, "Joint position", [u[0] for u in units])
    if name == "velocity":
        return _desired_vs_actual(result, result.qd, result.qd_des, "Joint velocity", [u[1] for u in units])
    if name == "acceleration":
        return _desired_vs_actual(result, result.qdd, result.qdd_des, "Joint acceleration", [u[2] for u in units])
    plt = _pyplot()
    if name == "torque":
        n = result.tau.shape[1]
        fig, axes = _joint_axes(plt, n, "Computed torque")
        for j, ax in enumerate(axes):
            ax.step(result.t, result.tau[:, j], where="post", color=f"C{j}", label="applied")
            if not np.allclose(result.tau_demand[:, j], result.tau[:, j]):
                ax.plot(result.t, result.tau_demand[:, j], ":", color="0.3", label="demanded")
            if np.isfinite(result.tau_max[j]):
                for sign in (1, -1):
                    ax.axhline(sign * result.tau_max[j], color="r", lw=0.8, ls="--",
                               label="limit" if sign > 0 else None)
            ax.set_ylabel(f"joint {j + 1} ({units[j][3]})")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="best", fontsize="small")
        fig.tight_layout()
        return fig
    if name == "error":
        n = result.q.shape[1]
        fig, axes = _joint_axes(plt, n, "Tracking error q_des - q")
        for j, ax in enumerate(axes):
            ax.plot(result.t, result.error[:, j], color=f"C{j}")
            ax.set_ylabel(f"joint {j + 1} ({units[j][0]})")
            ax.grid(alpha=0.3)
        fig.tight_layout()
        return fig
    if name == "path3d":
        actual = model.tool_pose(result.q)[:, :3, 3]
        desired = model.tool_pose(result.q_des)[:, :3, 3]
        fig = plt.figure(figsize=(6, 5))
        ax = fig.add_subplot(projection="3d")
        ax.plot(*desired.T, "--", color="0.4", label="desired")
        ax.plot(*actual.T, color="C0", label="actual")
        ax.scatter(*actual[0], color="g", label="start")
        ax.scatter(*actual[-1], color="r", label="end")
        arm = model.frame_origins(result.q[-1])
        ax.plot(*arm.T, "-o", color="0.2", lw=2, ms=3, label="arm at the end")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.set_title("End-effector path")
        ax.legend(loc="best", fontsize="small")
        fig.tight_layout()
        return fig
    raise ValueError(f"unknown figure {name!r}: expected one of {', '.join(FIGURES)}")


def save_all(result, model, out_dir: pathlib.Path, fmt: str = "png") -> list[pathlib.Path]:
    """Write every figure of `FIGURES` as ``out_dir/<name>.<fmt>``; returns the paths.

    Parameters
    ----------
    result : SimulationResult
    model : rrr_sym.Model
    out_dir : pathlib.Path
        An existing folder.
    fmt : str
        A matplotlib format ("png", "pdf", "svg").
    """
    plt = _pyplot()
    paths = []
    for name in FIGURES:
        fig = figure(name, result, model)
        path = out_dir / f"{name}.{fmt}"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


def animate(result, model, path: pathlib.Path, fps: int = 25) -> pathlib.Path:
    """A GIF of the arm following the motion (matplotlib's PillowWriter); returns ``path``.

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
    from matplotlib.animation import FuncAnimation, PillowWriter

    step = max(1, int(round(1.0 / (fps * result.dt)))) if result.dt else 1
    frames = np.arange(0, len(result.t), step)
    arms = model.frame_origins(result.q[frames])
    tool = model.tool_pose(result.q)[:, :3, 3]
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")
    reach = np.abs(arms).max() * 1.1 + 1e-9
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_zlim(0 if arms[..., 2].min() >= 0 else -reach, reach)
    (line,) = ax.plot([], [], [], "-o", color="0.2", lw=3, ms=4)
    (trace,) = ax.plot([], [], [], color="C0", lw=1)
    title = ax.set_title("")

    def draw(k):
        line.set_data_3d(*arms[k].T)
        upto = frames[k] + 1
        trace.set_data_3d(tool[:upto, 0], tool[:upto, 1], tool[:upto, 2])
        title.set_text(f"t = {result.t[frames[k]]:.2f} s")
        return line, trace, title

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
