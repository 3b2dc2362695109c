"""Per-joint gains: constant (`Gains`) or piecewise constant over a run (`GainSchedule`), and their bounds."""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi
import numpy as np

from .._core import validate
from ..errors import InputError

__all__ = ["GAIN_MAX", "DEFAULT_GAINS", "Gains", "GainSchedule", "scheduled_gains", "critically_damped"]

#: Largest gain (and gain bound) a task or a tuning may use: far beyond any gain a sampled loop can use, and
#: finite in every product the tuner's cost forms (a gain of 1e308 overflows it).
GAIN_MAX = 1.0e9

#: The default gains (Kp, Kd) by controller, for the command lines and the tuner's start: 400/40 is stable at
#: 1 kHz for computed torque (a double integrator), but not for PD + gravity or PID on the seed arm
#: (Kd Ts (M^-1)_33 reaches 8.8 > 2); 100/8 is.  ``adaptive`` and ``smc``: Kd = 4 N m s/rad acts on s
#: directly (Kd Ts (M^-1)_33 = 0.88 at 1 kHz), and Lambda = Kp / Kd = 20 rad/s, the rate of the error on s = 0
#: (computed torque's 400/40 has the same natural frequency).
DEFAULT_GAINS = {"ctc": (400.0, 40.0), "pdg": (100.0, 8.0), "pid": (100.0, 8.0), "adaptive": (80.0, 4.0),
                 "smc": (80.0, 4.0)}


@dataclass(frozen=True)
class Gains:
    """Per-joint gains of a controller.

    Parameters
    ----------
    Kp : float or array_like, shape (n,)
        Proportional gains; their count sets the number of joints n (a
        single number is one joint: use `for_joints` to give one value for all).
    Kd : float or array_like, shape (n,)
        Derivative gains, one per joint or one for all.
    Ki : float or array_like, shape (n,), optional
        Integral gains (used by ``pid`` and ``ctc``; ``pdg`` refuses a
        nonzero one), one per joint or one for all; default 0.

    Attributes
    ----------
    Kp, Kd, Ki : ndarray, shape (n,)
        Finite, >= 0, float64, read-only.

    Raises
    ------
    ValueError
        A gain that is not a finite real number >= 0, or counts that do not
        match; the message names the gain and the joint.
    """

    Kp: np.ndarray
    Kd: np.ndarray
    Ki: np.ndarray = field(default=None)

    def __post_init__(self):
        kp = validate.reals(self.Kp, "Gains: Kp", "one gain per joint, shape (n,)")
        if kp.ndim > 1 or kp.size == 0:
            raise InputError(f"Gains: Kp: expected one gain per joint, shape (n,) with n >= 1, got shape {kp.shape}")
        n = kp.size
        for name in ("Kp", "Kd", "Ki"):
            value = getattr(self, name)
            value = 0.0 if value is None else value
            # a copy, so that freezing it never freezes the caller's array
            value = np.array(validate.vector(value, n, f"Gains: {name}", broadcast=True, lo=0.0))
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.Kp.shape[0]

    @classmethod
    def for_joints(cls, n: int, Kp, Kd, Ki=0.0) -> "Gains":
        """Gains for ``n`` joints; a single number applies to every joint.

        Parameters
        ----------
        n : int
            Number of joints, >= 1.
        Kp, Kd, Ki : float or array_like, shape (n,)
            Proportional, derivative and integral gains.

        Returns
        -------
        Gains
        """
        n = validate.integer(n, "Gains.for_joints: n", lo=1)
        return cls(*(validate.vector(v, n, f"Gains.for_joints: {name}", broadcast=True, lo=0.0)
                     for name, v in (("Kp", Kp), ("Kd", Kd), ("Ki", Ki))))


@dataclass(frozen=True)
class GainSchedule:
    """Per-joint gains that change over a run: piecewise-constant Kp and Kd over K segments.

    Accepted wherever `Gains` is by `rrr_sym.simulate.ClosedLoop` (built with
    ``segments=K``) and `rrr_sym.simulate.simulate`; a `Gains` is the
    one-segment schedule.  The controller sample at ``t_k`` uses the last
    segment whose start is at or before it.

    Parameters
    ----------
    Kp, Kd : array_like, shape (K, n)
        Segment j's gains in row j, finite, >= 0.
    Ki : float or array_like, shape (n,), optional
        Integral gains, the same in every segment (default 0).
    starts : array_like, shape (K,)
        The time (s) each segment starts, increasing, the first 0.  `equal`
        makes the equal segments the tuner uses.

    Attributes
    ----------
    Kp, Kd : ndarray, shape (K, n)
    Ki : ndarray, shape (n,)
    starts : ndarray, shape (K,)
        Read-only float64 arrays.

    Notes
    -----
    K is the number of segments and n of joints.  The equal segments of a
    run of ``N`` controller periods (samples ``k = 0..N``): sample ``k`` is in
    segment ``floor(k K / (N + 1))``, so segment j starts at sample
    ``ceil(j (N + 1) / K)``.
    """

    Kp: np.ndarray
    Kd: np.ndarray
    Ki: np.ndarray = field(default=None)
    starts: np.ndarray = field(default=None)

    def __post_init__(self):
        kp = validate.reals(self.Kp, "GainSchedule: Kp", "one row of gains per segment, shape (K, n)")
        if kp.ndim != 2 or kp.size == 0:
            raise InputError(f"GainSchedule: Kp: expected one row of gains per segment, shape (K, n), got shape "
                             f"{kp.shape}")
        K, n = kp.shape
        for name in ("Kp", "Kd"):
            value = validate.reals(getattr(self, name), f"GainSchedule: {name}", "shape (K, n)")
            if value.shape != (K, n):
                raise InputError(f"GainSchedule: {name}: expected shape ({K}, {n}) (as Kp), got shape {value.shape}")
            rows = np.array([validate.vector(row, n, f"GainSchedule: {name}[{j}]", lo=0.0) for j, row in
                             enumerate(value)])
            rows.setflags(write=False)
            object.__setattr__(self, name, rows)
        ki = np.array(validate.vector(0.0 if self.Ki is None else self.Ki, n, "GainSchedule: Ki", broadcast=True,
                                     lo=0.0))
        ki.setflags(write=False)
        object.__setattr__(self, "Ki", ki)
        if self.starts is None:
            raise InputError("GainSchedule: starts: expected the start time of each segment (s), got none "
                             "(GainSchedule.equal makes equal segments)")
        starts = np.array(validate.vector(self.starts, K, "GainSchedule: starts", lo=0.0))
        if starts[0] != 0.0 or (np.diff(starts) <= 0).any():
            raise InputError(f"GainSchedule: starts: expected increasing times from 0, got {starts.tolist()}")
        starts.setflags(write=False)
        object.__setattr__(self, "starts", starts)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.Kp.shape[1]

    @property
    def segments(self) -> int:
        """Number of segments K."""
        return self.Kp.shape[0]

    @staticmethod
    def equal_starts(segments: int, periods: int, Ts: float) -> np.ndarray:
        """The start times of ``segments`` equal segments of the ``periods + 1`` samples (see the Notes).

        Parameters
        ----------
        segments : int
            K, >= 1.
        periods : int
            N, the controller periods of the run.
        Ts : float
            The controller period (s).

        Returns
        -------
        ndarray, shape (K,)
            ``ceil(j (N + 1) / K) Ts`` for ``j = 0..K-1``.
        """
        return np.array([-(-j * (periods + 1) // segments) for j in range(segments)], dtype=float) * Ts

    @classmethod
    def equal(cls, Kp, Kd, Ki=None, *, duration: float, control_rate: float) -> "GainSchedule":
        """The schedule of equal segments over a run of ``duration`` s at ``control_rate`` Hz (see the Notes).

        Parameters
        ----------
        Kp, Kd : array_like, shape (K, n)
        Ki : float or array_like, shape (n,), optional
        duration : float
            The run (s), > 0.
        control_rate : float
            Hz, > 0.

        Returns
        -------
        GainSchedule
        """
        Ts = 1.0 / validate.number(control_rate, "control_rate", lo=0, lo_open=True, unit="Hz")
        periods = round(validate.number(duration, "duration", lo=0, lo_open=True, unit="s") / Ts)
        K = np.shape(Kp)[0] if np.ndim(Kp) == 2 else 1
        return cls(Kp, Kd, Ki, cls.equal_starts(K, periods, Ts))

    def at(self, segment: int) -> Gains:
        """One segment's gains as `Gains`.

        Parameters
        ----------
        segment : int
            Counted from 0.

        Returns
        -------
        Gains
        """
        return Gains(self.Kp[segment], self.Kd[segment], self.Ki)

    def to_dict(self) -> dict:
        """``{"Kp": [[...]], "Kd": [[...]], "Ki": [...], "starts": [...]}`` as plain lists."""
        return {"Kp": self.Kp.tolist(), "Kd": self.Kd.tolist(), "Ki": self.Ki.tolist(), "starts": self.starts.tolist()}


def scheduled_gains(Kp, Kd, k, starts, n: int):
    """The gains of sample ``k`` of a schedule, as CasADi expressions: segment j's where ``starts[j] <= k < starts[j + 1]``.

    Parameters
    ----------
    Kp, Kd : casadi column vectors, n K x 1
        Segment by segment (segment 0's n gains first).
    k : casadi scalar
        The sample.
    starts : casadi column vector or sequence of numbers, K
        The first sample of each segment, increasing, the first 0.
    n : int
        Joints.

    Returns
    -------
    Kp_k, Kd_k : casadi column vectors, n x 1
        A sum over the segments weighted by 0 or 1, so exactly the segment's gains.
    """
    K = Kp.numel() // n
    out = []
    for gains in (Kp, Kd):
        total = 0
        for j in range(K):
            inside = k >= starts[j]
            if j + 1 < K:
                inside = casadi.logic_and(inside, k < starts[j + 1])
            total = total + inside * gains[j * n:(j + 1) * n]
        out.append(total)
    return tuple(out)


def critically_damped(n: int, omega: float) -> Gains:
    """CTC gains giving every joint's error the dynamics ``e'' + 2 w e' + w^2 e = 0``.

    Parameters
    ----------
    n : int
        Number of joints, >= 1.
    omega : float
        Natural frequency w (rad/s), > 0.

    Returns
    -------
    Gains
        ``Kp = w^2``, ``Kd = 2 w``, ``Ki = 0`` for every joint.
    """
    omega = validate.number(omega, "critically_damped: omega", lo=0.0, lo_open=True, unit="rad/s")
    return Gains.for_joints(n, omega**2, 2.0 * omega)
