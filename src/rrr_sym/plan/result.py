"""What `rrr_sym.plan.plan_motion` gives back: `PlanResult` (with its figure), or `PlanningFailed`."""
from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field

import numpy as np

from ..errors import RunFailed
from ..trajectory import PiecewisePolynomial
from ..model.units import as_joint_units
from .io import save_plan
from .limits import CHECK_RATE, LimitRatios

__all__ = ["PlanningFailed", "PlanResult", "OBJECTIVES", "OBJECTIVE_TITLES", "DEFAULT_VELOCITY_MARGIN",
           "CONTROL_RATE"]

#: The objectives of `plan_motion`.
OBJECTIVES = ("time", "effort", "mix")
#: What each objective is, in words.
OBJECTIVE_TITLES = {"time": "minimum-time", "effort": "minimum-effort", "mix": "time + effort"}
#: The fraction of qd_max the NLP keeps free by default: a sampled loop overshoots a velocity that an
#: acceleration step between two samples levels off.
DEFAULT_VELOCITY_MARGIN = 0.05
#: The sample rate (Hz) of the loop a plan is made for by default (simulate's default control_rate).
CONTROL_RATE = 1000.0


class PlanningFailed(RunFailed):
    """A motion that cannot be planned: IPOPT failed, or the limits cannot hold (e.g. gravity alone exceeds a
    torque limit at a pose the motion must reach).

    Attributes
    ----------
    status : str
        IPOPT's return status, or ``"infeasible"`` when it was found before solving.
    reason : str
        What went wrong, in words.
    iterations : int
    """

    def __init__(self, status: str, reason: str, iterations: int = 0):
        self.status, self.reason, self.iterations = status, reason, int(iterations)
        after = f" after {iterations} IPOPT iterations" if iterations else ""
        super().__init__(f"planning failed ({status}{after}): {reason}")


@dataclass
class PlanResult:
    """What `plan_motion` found.

    Attributes
    ----------
    trajectory : rrr_sym.trajectory.PiecewisePolynomial
        The planned motion (degree 2: constant acceleration per interval),
        accepted by `rrr_sym.simulate.simulate` and `rrr_sym.tune.tune_gains`.
    duration : float
        Its duration (s).
    t : ndarray, shape (N + 1,)
        The knot times (s).
    q, qd : ndarray, shape (N + 1, n)
        Position and velocity at the knots.
    qdd : ndarray, shape (N, n)
        The acceleration on each interval.
    tau : ndarray, shape (N, 2, n)
        The torque at the start ``[:, 0]`` and the end ``[:, 1]`` of each interval.
    objective : str
        ``"time"``, ``"effort"`` or ``"mix"``.
    value : float
        The objective's value: T (s) for time, ``integral tau^T W tau dt``
        for effort, ``time_weight T + integral tau^T W tau dt`` for mix.
    effort : float
        ``integral tau^T W tau dt`` of the plan (trapezoidal over each interval's ends).
    status : str
        IPOPT's return status.
    iterations : int
        IPOPT's iteration count.
    wall_time, compile_time : float
        Seconds for the whole planning, and of it for compiling the NLP (0 when cached).
    ratios : LimitRatios
        The limits' use at the controller rate (`CHECK_RATE`), by the model's inverse dynamics.
    robot : str
    tau_max, qd_max : ndarray, shape (n,)
    q_limits : ndarray, shape (n, 2)
        The limits planned for (the NLP's torque limit is ``(1 - torque_margin) tau_max``).
    torque_margin : float
    effort_weights : ndarray, shape (n,)
        W.
    via : ndarray, shape (m, n)
        The via poses, passed at ``t[via_knots]``.
    via_knots : tuple of int
    warm_start : float
        The duration of the quintic warm start (s).
    velocity_margin : float
        The NLP's velocity limit is ``(1 - velocity_margin) qd_max``.
    control_rate : float
        The sample rate (Hz) of the loop the plan was made for.
    joint_types : tuple of str
        ``"revolute"`` or ``"prismatic"`` per joint (how `plot` shows them).
    """

    trajectory: PiecewisePolynomial
    duration: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    objective: str
    value: float
    effort: float
    status: str
    iterations: int
    wall_time: float
    compile_time: float
    ratios: LimitRatios
    robot: str
    tau_max: np.ndarray
    qd_max: np.ndarray
    q_limits: np.ndarray
    torque_margin: float
    effort_weights: np.ndarray
    via: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    via_knots: tuple = ()
    warm_start: float = math.nan
    velocity_margin: float = DEFAULT_VELOCITY_MARGIN
    control_rate: float = CONTROL_RATE
    joint_types: tuple = ()

    def limits(self) -> dict:
        """The limits planned for, as plain lists."""
        return {"tau_max": self.tau_max.tolist(), "qd_max": self.qd_max.tolist(),
                "q_limits": self.q_limits.tolist(), "torque_margin": self.torque_margin,
                "velocity_margin": self.velocity_margin, "control_rate": self.control_rate,
                "effort_weights": self.effort_weights.tolist()}

    def summary(self) -> dict:
        """The numbers of the plan (SI), for a summary file."""
        return {"robot": self.robot, "objective": self.objective, "duration": self.duration, "value": self.value,
                "effort": self.effort, "status": self.status, "iterations": self.iterations,
                "wall_time": self.wall_time, "compile_time": self.compile_time, "intervals": len(self.t) - 1,
                "limits": self.limits(), "ratios": self.ratios.to_dict(), "q0": self.q[0].tolist(),
                "qf": self.q[-1].tolist(), "via": self.via.tolist(), "via_times": self.t[list(self.via_knots)].tolist(),
                "warm_start_duration": self.warm_start}

    def save(self, path) -> pathlib.Path:
        """Write the plan file (`save_plan`); returns its path.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (``plan.npz``), replaced atomically.
        """
        return save_plan(path, self.trajectory, robot=self.robot, objective=self.objective, limits=self.limits(),
                         duration=self.duration)

    def plot(self, units="deg"):
        """A figure of q and qd against their limits and the torque (sampled at the check rate) against tau_max,
        one column per joint; returns the matplotlib Figure.

        Parameters
        ----------
        units : rrr_sym.model.units.JointUnits or {"deg", "rad"}
            Unit of the revolute joints' positions and velocities (prismatic
            joints in m, their forces in N).
        """
        n = self.q.shape[1]
        units = as_joint_units(units, self.joint_types or ("revolute",) * n, n)
        # figures only: plots brings in the simulator and SciPy (+0.5 s on import rrr_sym.plan)
        from ..plots.style import pyplot

        plt = pyplot()
        scales = units.scale("position")
        t = np.linspace(0.0, self.duration, max(2, int(math.ceil(self.duration * CHECK_RATE)) + 1))
        q, qd, _ = self.trajectory.evaluate(self.trajectory.t0 + t)
        fig, axes = plt.subplots(3, n, figsize=(3.6 * n, 7.2), sharex=True, squeeze=False)
        knots = self.t - self.t[0]
        taus = self.tau.reshape(-1, n)
        tk = np.stack([knots[:-1], knots[1:]], axis=1).ravel()
        for j in range(n):
            scale = scales[j]
            ax = axes[0, j]
            ax.plot(t, q[:, j] * scale, color="C0")
            for bound in self.q_limits[j]:
                if abs(bound * scale) < 2 * np.abs(q[:, j] * scale).max() + 1:
                    ax.axhline(bound * scale, color="k", ls="--", lw=0.8)
            ax.set_title(f"joint {j + 1} ({units.types[j]})")
            ax.set_ylabel(f"q ({units.label('position', j)})")
            ax = axes[1, j]
            ax.plot(t, qd[:, j] * scale, color="C1")
            for sign in (-1, 1):
                ax.axhline(sign * self.qd_max[j] * scale, color="k", ls="--", lw=0.8)
            ax.set_ylabel(f"qd ({units.label('velocity', j)})")
            ax = axes[2, j]
            ax.plot(tk, taus[:, j], color="C2", lw=1.0, label="tau")
            for sign in (-1, 1):
                ax.axhline(sign * self.tau_max[j], color="k", ls="--", lw=0.8,
                           label="tau_max" if sign > 0 else None)
                if self.torque_margin > 0:
                    ax.axhline(sign * self.tau_max[j] * (1 - self.torque_margin), color="0.6", ls=":", lw=0.8,
                               label="planned limit" if sign > 0 else None)
            ax.set_xlabel("t (s)")
            ax.set_ylabel(f"{'tau' if units.types[j] == 'revolute' else 'force'} ({units.label('effort', j)})")
        axes[2, 0].legend(loc="best", fontsize="small")
        fig.suptitle(f"{self.robot}: {OBJECTIVE_TITLES[self.objective]} plan, {self.duration:.4g} s (worst limit ratio "
                     f"{self.ratios.worst:.3f} at {self.ratios.rate:g} Hz)")
        fig.tight_layout()
        return fig

    def save_figures(self, out, fmt: str = "png", units="deg") -> list:
        """Write ``plan.<fmt>`` (`plot`) into a folder; returns the file names.

        Parameters
        ----------
        out : str or os.PathLike
            An existing folder.
        fmt : {"png", "pdf", "svg"}
        units : rrr_sym.model.units.JointUnits or {"deg", "rad"}
            As `plot`'s.
        """
        fig = self.plot(units=units)
        path = pathlib.Path(out) / f"plan.{fmt}"
        fig.savefig(path, dpi=110)
        # figures only: plots brings in the simulator and SciPy (+0.5 s on import rrr_sym.plan)
        from ..plots.style import pyplot

        pyplot().close(fig)
        return [path.name]
