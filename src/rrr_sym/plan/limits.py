"""How much of each limit a planned motion uses: `LimitRatios`, `limit_ratios` and `held_velocity`.

A plan's limits hold at the points its NLP checks (`rrr_sym.plan`); these
check the motion between them, at `CHECK_RATE` with the model's inverse
dynamics, and the velocity of a sampled loop that holds each sample's
acceleration for a period.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..trajectory import PiecewisePolynomial

__all__ = ["LimitRatios", "limit_ratios", "held_velocity", "CHECK_RATE"]

#: The rate (Hz) at which a plan's limits are checked after the solve.
CHECK_RATE = 1000.0


@dataclass(frozen=True)
class LimitRatios:
    """The largest use of each limit along a motion, as a fraction of the limit (1 = on it).

    Attributes
    ----------
    tau, qd, q : ndarray, shape (n,)
        ``max |tau| / tau_max``, ``max |qd| / qd_max`` and, for the position,
        ``max |q - mid| / half`` with ``mid, half`` the middle and half-width
        of ``q_limits`` (1 on a limit).
    rate : float
        The sample rate (Hz) they were measured at.
    qd_held : ndarray, shape (n,)
        ``max |qd| / qd_max`` of a loop at ``control_rate`` that holds each
        sample's acceleration for a period (`held_velocity`); NaN when not measured.
    control_rate : float
        The rate (Hz) of that loop (NaN when not measured).
    """

    tau: np.ndarray
    qd: np.ndarray
    q: np.ndarray
    rate: float
    qd_held: np.ndarray = None
    control_rate: float = math.nan

    @property
    def worst(self) -> float:
        """The largest ratio of all."""
        held = self.qd_held.max() if self.qd_held is not None else -math.inf
        return float(max(self.tau.max(), self.qd.max(), self.q.max(), held))

    def to_dict(self) -> dict:
        out = {"tau": self.tau.tolist(), "qd": self.qd.tolist(), "q": self.q.tolist(), "rate": self.rate,
               "worst": self.worst}
        if self.qd_held is not None:
            out.update(qd_held=self.qd_held.tolist(), control_rate=self.control_rate)
        return out


def held_velocity(trajectory, control_rate: float = 1000.0) -> np.ndarray:
    """The largest |qd| of a loop that applies, over each period ``1 / control_rate`` from ``t0``, the
    trajectory's acceleration at the period's start (a zero-order hold, feedforward alone), per joint.

    Parameters
    ----------
    trajectory : rrr_sym.trajectory.PiecewisePolynomial
        Starting at rest.
    control_rate : float
        Samples per second (Hz).

    Returns
    -------
    ndarray, shape (n,)

    Notes
    -----
    Between samples the held velocity is linear, so its largest value is at
    a sample.  Where the acceleration drops at a knot inside a period, the
    held acceleration carries on to the period's end: the drops add up, so a
    reference that levels off at a limit in many small steps is passed by
    up to ``Ts`` times the whole drop (a closed loop's feedback removes the
    excess only over its own time constant, tens of ms for Kp 400, Kd 40).
    """
    Ts = 1.0 / control_rate
    count = int(math.ceil(trajectory.duration / Ts))
    t = trajectory.t0 + np.minimum(np.arange(count) * Ts, trajectory.duration)
    _, _, qdd = trajectory.evaluate(t)
    steps = qdd * np.minimum(Ts, trajectory.duration - np.arange(count) * Ts)[:, None]
    return np.abs(np.cumsum(steps, axis=0)).max(axis=0) if count else np.zeros(trajectory.n)


def limit_ratios(model, trajectory, tau_max, qd_max, q_limits, rate: float = CHECK_RATE,
                 control_rate: float | None = None) -> LimitRatios:
    """`LimitRatios` of a trajectory sampled at ``rate``, torques by the model's inverse dynamics.

    Parameters
    ----------
    model : rrr_sym.Model
    trajectory : rrr_sym.trajectory.PiecewisePolynomial
        Sampled from ``t0`` to its end, and at its inner knots with the
        acceleration of the piece that ends there as well.
    tau_max, qd_max : ndarray, shape (n,)
    q_limits : ndarray, shape (n, 2)
    rate : float
        Samples per second (Hz).
    control_rate : float, optional
        If given, ``qd_held`` as well: `held_velocity` at this rate (Hz).
    """
    count = max(2, int(math.ceil(trajectory.duration * rate)) + 1)
    q, qd, qdd = trajectory.evaluate(trajectory.t0 + np.linspace(0.0, trajectory.duration, count))
    # and both ends of every piece with its own rates (a sample at a knot takes the next piece's acceleration)
    C = trajectory.coefficients
    h = np.diff(trajectory.times)[:, None]
    ends = [np.asarray(a, dtype=float) for a in PiecewisePolynomial.horner([C[:, j] for j in range(C.shape[1])], h)]
    starts = [np.asarray(a, dtype=float) for a in PiecewisePolynomial.horner([C[:, j] for j in range(C.shape[1])],
                                                                             0.0 * h)]
    q, qd, qdd = (np.concatenate([a, b, c]) for a, b, c in zip((q, qd, qdd), starts, ends))
    tau = model.inverse_dynamics(q, qd, qdd)
    mid, half = q_limits.mean(axis=1), np.diff(q_limits, axis=1).ravel() / 2
    return LimitRatios(tau=np.abs(tau).max(axis=0) / tau_max, qd=np.abs(qd).max(axis=0) / qd_max,
                       q=np.abs(q - mid).max(axis=0) / half, rate=float(rate),
                       qd_held=None if control_rate is None else held_velocity(trajectory, control_rate) / qd_max,
                       control_rate=math.nan if control_rate is None else float(control_rate))
