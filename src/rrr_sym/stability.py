"""Discrete-time stability of the sampled joint loops, checked along the reference before a run.

A controller sampled at ``1/Ts`` with a zero-order hold is not the
continuous loop its gains were chosen for: above a gain that depends on
``Ts`` and on the arm's inertia, the loop is unstable, and the torque
alternates sign at every sample (chattering).  `check_gains` linearises the
closed loop at the reference samples and reports every joint whose loop
leaves the stable region, with the gain that is too high and the largest
stable value at this rate.

Notes
-----
The linearised loop.  Around the reference, with ``x = q - q_d`` the
position error (``e = -x``), the arm is the double integrator
``x'' = G u``, ``G`` an n x n matrix held constant over a period:
``G = M(q_d)^-1`` for ``pdg`` and ``pid`` (``u`` the feedback torque,
``M`` the plant's mass matrix) and ``G = M(q_d)^-1 M^(q_d)`` for ``ctc``
(``u`` the outer-loop acceleration, ``M^`` the controller model's; ``G = I``
for an exact model: computed torque leaves a double integrator).  The
control ``u_k = -Kp x_k - Kd v_k - Ki z_k``, ``z_{k+1} = z_k + Ts x_k``
(``Ki`` for ``pid`` and ``ctc``), is held over the period; the exact ZOH
discretisation of the double integrator is::

    x_{k+1} = x_k + Ts v_k + Ts^2 / 2 G u_k,    v_{k+1} = v_k + Ts G u_k.

One joint alone (``G`` a number ``g``, the decoupled loop), with
``a = Kp Ts^2 g``, ``b = Kd Ts g``, ``c = Ki Ts^3 g``, the characteristic
polynomial (`characteristic_polynomial`) is::

    Ki = 0:  z^2 + (a/2 + b - 2) z + (1 - b + a/2)
    Ki > 0:  z^3 + (a/2 + b - 3) z^2 + (3 - 2b + c/2) z + (b - a/2 + c/2 - 1)

and the Jury conditions (`jury_stable`) give the stable region exactly:

* ``Ki = 0``: ``a > 0`` (P(1) > 0), ``b < 2`` (P(-1) > 0) and
  ``a/2 < b`` (``|P(0)| < 1``; ``b < 2 + a/2`` follows from ``b < 2``).
  So the largest stable ``Kd`` is ``2 / (Ts g)`` whatever Kp, and the
  largest stable ``Kp`` is ``2 Kd / Ts`` whatever g: ``Kd Ts g < 2`` and
  ``Kp Ts < 2 Kd`` (`largest_stable_gains`).
* ``Ki > 0``: ``c > 0``, ``b < 2`` (P(1) = c, P(-1) = 4b - 8), ``|a0| < 1``
  and ``|a0^2 - 1| > |a0 a2 - a1|`` with ``a2, a1, a0`` the coefficients
  of ``z^2, z, 1``.

An arm is not n separate joints: ``M^-1`` couples them, and its largest
eigenvalue is above its largest diagonal entry (on the rrr arm's default
move, ``Kd Ts (M^-1)_33`` reaches 2.20 at Kd = 10, 1 kHz, while
``Kd Ts lambda_max(M^-1)`` reaches 2.28: Kd = 9 is stable decoupled and
chatters in the simulation).  `check_gains` therefore judges the coupled
loop, the (2n or 3n)-square matrix of the equations above, by its spectral
radius ``rho`` (stable when ``rho < 1``), names each joint that dominates
an unstable mode somewhere (the largest entry of its eigenvector), blames
the gain whose decoupled Jury condition fails first (``b >= 2``: Kd;
``a/2 >= b``: Kp; otherwise Ki with the integral, and for a loop unstable
only through the coupling, Kd if the mode alternates), and finds the
largest stable values: the blamed gains lowered by one common factor,
the others as given, found by bisection along the move.  There is no
warning close to the bound: a loop with ``rho`` just below 1 is stable, if
slowly damped.  The loop becomes unstable at ``time``; chattering shows
later (`rrr_sym.simulate.SimulationResult.chattering_onset`), once the
mode has grown from rounding errors to a visible size.  The
linearisation freezes ``M`` over a period and leaves out the velocity
terms (Coriolis, friction), which are small at the rates where this matters.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _inputs
from .control import CONTROLLERS, INTEGRAL_CONTROLLERS, Gains

__all__ = ["StabilityWarning", "StabilityFinding", "characteristic_polynomial", "jury_stable",
           "largest_stable_gains", "loop_gain", "closed_loop_matrix", "spectral_radius", "check_gains",
           "MAX_SAMPLES"]

#: `check_gains` looks at the reference at most at this many evenly spaced times by default.
MAX_SAMPLES = 4001

#: Gains a bisection stops within, relative.
_BISECTION_TOLERANCE = 1e-4

#: A spectral radius up to 1 + this is marginal, not unstable (zero gains leave the double integrator's poles at 1).
_MARGINAL = 1e-9


class StabilityWarning(UserWarning):
    """The gains make a sampled joint loop unstable somewhere along the reference (see `check_gains`)."""


@dataclass(frozen=True)
class StabilityFinding:
    """One joint whose linearised sampled loop is unstable somewhere along the reference.

    Attributes
    ----------
    joint : int
        The joint (0-based; `message` counts from 1).
    time : float
        The first reference time (s) at which the loop is unstable.
    gain : {"Kd", "Kp", "Ki"}
        The gain that is too high.
    value : float
        Its value on this joint.
    largest : float
        The largest stable value of that gain on this joint along the whole
        move: every finding's gain lowered by one common factor, the other
        gains as given (nan if lowering them cannot make the loop stable).
    control_rate : float
        The controller rate (Hz).
    spectral_radius : float
        The largest spectral radius of the coupled loop along the move (> 1).
    decoupled : float
        The joint's decoupled margin at its worst along the move: ``Kd Ts
        g_jj / 2`` (the loop alone is unstable above 1; for ``Kp``,
        ``Kp Ts / (2 Kd)``; for ``Ki``, the spectral radius of the joint
        alone).
    controller : str
        The controller.
    """

    joint: int
    time: float
    gain: str
    value: float
    largest: float
    control_rate: float
    spectral_radius: float
    decoupled: float
    controller: str

    @property
    def message(self) -> str:
        """One line: the joint (from 1), the gain, the rate, the time, the margin and the largest stable gain."""
        j = self.joint + 1
        term = "(M^-1)" if self.controller != "ctc" else "(M^-1 M^)"
        if self.gain == "Kd":
            detail = f"Kd Ts {term}_{j}{j} up to {2 * self.decoupled:.3g}, stable below 2; "
        elif self.gain == "Kp":
            detail = f"Kp Ts / Kd = {2 * self.decoupled:.3g}, stable below 2; "
        else:
            detail = ""
        largest = (f"the largest stable {self.gain} of joint {j} along the move is {self.largest:.4g}"
                   if math.isfinite(self.largest) else f"lowering {self.gain} of joint {j} does not make it "
                   "stable: raise the control rate (rrr_sym.stability describes the stable region)")
        return (f"joint {j}: {self.gain} = {self.value:.4g} at {self.control_rate:.4g} Hz is beyond the "
                f"discrete-time stability bound from t = {self.time:.3g} s ({detail}spectral radius of the "
                f"sampled loop {self.spectral_radius:.4f} > 1); {largest}")


def characteristic_polynomial(a, b, c=0.0) -> np.ndarray:
    """Coefficients of the decoupled sampled loop's characteristic polynomial, highest power first.

    Parameters
    ----------
    a, b, c : float or ndarray
        ``Kp Ts^2 g``, ``Kd Ts g`` and ``Ki Ts^3 g`` (see the module Notes).

    Returns
    -------
    ndarray, shape (3,) + shape of a, b, c, or (4,) + ... with ``c`` not all 0
        ``[1, a/2 + b - 2, 1 - b + a/2]``, or with the integral
        ``[1, a/2 + b - 3, 3 - 2b + c/2, b - a/2 + c/2 - 1]``.
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a, b, c)))
    one = np.ones_like(a)
    if not np.any(c):
        return np.array([one, a / 2 + b - 2, 1 - b + a / 2])
    return np.array([one, a / 2 + b - 3, 3 - 2 * b + c / 2, b - a / 2 + c / 2 - 1])


def jury_stable(a, b, c=0.0) -> np.ndarray:
    """Whether the decoupled sampled loop is stable (all roots inside the unit circle), by the Jury conditions.

    Parameters
    ----------
    a, b, c : float or ndarray
        ``Kp Ts^2 g``, ``Kd Ts g`` and ``Ki Ts^3 g`` (see the module Notes).

    Returns
    -------
    ndarray of bool, the broadcast shape of a, b, c
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a, b, c)))
    second = (a > 0) & (b < 2) & (a / 2 < b)
    a2, a1, a0 = a / 2 + b - 3, 3 - 2 * b + c / 2, b - a / 2 + c / 2 - 1
    third = (c > 0) & (b < 2) & (np.abs(a0) < 1) & (np.abs(a0**2 - 1) > np.abs(a0 * a2 - a1))
    return np.where(c > 0, third, second)


def largest_stable_gains(g, Ts, Kp, Kd):
    """The largest stable Kd (Kp given) and Kp (Kd given) of one joint's loop without integral action.

    Parameters
    ----------
    g : float or ndarray
        The joint's loop gain (``(M^-1)_jj``, or 1 for exact computed torque), > 0.
    Ts : float
        The controller period (s).
    Kp, Kd : float
        The gains.

    Returns
    -------
    (Kd_max, Kp_max) : tuple of float or ndarray
        ``2 / (Ts g)`` and ``2 Kd / Ts``: the loop is stable exactly for
        ``Kp Ts / 2 < Kd < Kd_max`` and ``0 < Kp < Kp_max``.
    """
    g = np.asarray(g, dtype=float)
    return 2.0 / (Ts * g), np.broadcast_to(2.0 * float(Kd) / Ts, g.shape)[()]


def loop_gain(plant, controller_model, controller: str, q) -> np.ndarray:
    """``G`` of the linearised loop at the positions ``q``: ``M^-1`` or, for ``ctc``, ``M^-1 M^``.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
        The arm simulated and the controller's model of it.
    controller : {"ctc", "pdg", "pid"}
    q : ndarray, shape (N, n)
        Joint positions (the reference).

    Returns
    -------
    ndarray, shape (N, n, n)
        NaN at the samples where a mass matrix is singular or not positive
        definite (the simulation refuses those on its own, with its message).
    """
    M = plant.mass_matrix(q)
    right = controller_model.mass_matrix(q) if controller == "ctc" else np.broadcast_to(np.eye(M.shape[-1]), M.shape)
    regular = _regular(M) & (_regular(right) if controller == "ctc" else True)
    out = np.full(M.shape, np.nan)
    if regular.any():
        out[regular] = np.linalg.solve(M[regular], right[regular])
    return out


def _regular(M) -> np.ndarray:
    """Per matrix of the batch: finite and positive definite, the smallest eigenvalue above 1e-9 of the largest."""
    finite = np.isfinite(M).all(axis=(1, 2))
    eig = np.linalg.eigvalsh(np.where(finite[:, None, None], (M + np.swapaxes(M, 1, 2)) / 2, np.eye(M.shape[-1])))
    return finite & (eig[:, 0] > 1e-9 * np.maximum(1.0, np.abs(eig).max(axis=1)))


def closed_loop_matrix(G, Ts, Kp, Kd, Ki=None) -> np.ndarray:
    """The sampled loop's state matrix: ``s_{k+1} = A s_k``, ``s = (x, v)`` or ``(x, v, z)``.

    Parameters
    ----------
    G : ndarray, shape (N, n, n) or (n, n)
        The loop gain (`loop_gain`).
    Ts : float
        The controller period (s).
    Kp, Kd : ndarray, shape (n,)
    Ki : ndarray, shape (n,), optional
        With it, the integral state is part of the loop.

    Returns
    -------
    ndarray, shape (N, m, m) or (m, m), m = 2n or 3n
    """
    G = np.asarray(G, dtype=float)
    n = G.shape[-1]
    eye, zero = np.eye(n), np.zeros((n, n))
    blocks = [np.diag(Kp), np.diag(Kd)]
    if Ki is None:
        Phi = np.block([[eye, Ts * eye], [zero, eye]])
        Gamma = np.concatenate([Ts**2 / 2 * G, Ts * G], axis=-2)
    else:
        Phi = np.block([[eye, Ts * eye, zero], [zero, eye, zero], [Ts * eye, zero, eye]])
        Gamma = np.concatenate([Ts**2 / 2 * G, Ts * G, np.zeros_like(G)], axis=-2)
        blocks.append(np.diag(Ki))
    return Phi - Gamma @ np.concatenate(blocks, axis=1)


def spectral_radius(G, Ts, Kp, Kd, Ki=None):
    """The spectral radius of `closed_loop_matrix` and the joint that dominates its largest mode.

    Parameters
    ----------
    G : ndarray, shape (N, n, n)
    Ts : float
    Kp, Kd : ndarray, shape (n,)
    Ki : ndarray, shape (n,), optional

    Returns
    -------
    rho : ndarray, shape (N,)
    joint : ndarray of int, shape (N,)
        The joint with the largest entry of the mode's eigenvector
        (positions and integrals over ``Ts`` and ``Ts^2`` to make them rates).
    negative : ndarray of bool, shape (N,)
        Whether the mode's eigenvalue has a negative real part (it
        alternates at the sample rate: the derivative loop).
    """
    A = closed_loop_matrix(G, Ts, Kp, Kd, Ki)
    values, vectors = np.linalg.eig(A)
    largest = np.argmax(np.abs(values), axis=1)
    rows = np.arange(len(A))
    rho = np.abs(values[rows, largest])
    n = G.shape[-1]
    mode = np.abs(vectors[rows, :, largest]).reshape(len(A), -1, n)
    scale = np.array([1.0 / Ts, 1.0, 1.0 / Ts**2][:mode.shape[1]])
    weight = (mode * scale[None, :, None]).max(axis=1)
    return rho, np.argmax(weight, axis=1), values[rows, largest].real < 0


def _worst(G, Ts, gains: Gains, integral: bool) -> float:
    rho, _, _ = spectral_radius(G, Ts, gains.Kp, gains.Kd, gains.Ki if integral else None)
    return float(rho.max())


def _largest_stable_factor(G, Ts, gains: Gains, integral: bool, named: list) -> float:
    """The largest f <= 1 for which the loop is stable with every ``(gain, joint)`` of ``named`` times f (nan if none)."""
    def stable(f):
        values = {key: getattr(gains, key).copy() for key in ("Kp", "Kd", "Ki")}
        for name, j in named:
            values[name][j] *= f
        return _worst(G, Ts, Gains(**values), integral) < 1.0

    low = 1.0
    for _ in range(60):  # down by 15 % steps to a stable factor
        low *= 0.85
        if stable(low):
            break
    else:
        return math.nan
    high = low / 0.85
    while high - low > _BISECTION_TOLERANCE * high:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return low


def check_gains(plant, controller_model, trajectory, controller: str, gains: Gains, control_rate: float,
                duration=None, times=None) -> tuple:
    """The joints whose sampled loop is unstable along the reference, one `StabilityFinding` each.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
        The arm simulated and the controller's model of it.
    trajectory : a trajectory of `rrr_sym.trajectory`
        The reference (its positions are where the loop is linearised).
    controller : {"ctc", "pdg", "pid"}
    gains : rrr_sym.control.Gains
    control_rate : float
        The controller rate (Hz).
    duration : float, optional
        The simulated time (s); default the trajectory's end plus 1 s.
    times : array_like, shape (N,), optional
        The reference times to look at; default evenly spaced over
        ``[0, duration]`` at the controller rate, at most `MAX_SAMPLES`.

    Returns
    -------
    tuple of StabilityFinding
        In joint order; empty when the loop is stable at every time.

    Notes
    -----
    See the module Notes for the loop and the rules.  The cost is one batch
    of mass matrices and one batch of eigenvalues (a few ms for 4000
    samples of a 3-joint arm), and for each finding a bisection on a
    tenth of the samples and the worst one.
    """
    controller = _inputs.choice(controller, CONTROLLERS, "controller")
    if not isinstance(gains, Gains):
        raise ValueError(f"gains: expected a rrr_sym.control.Gains, got {_inputs.describe(gains)}")
    control_rate = _inputs.number(control_rate, "control_rate", lo=0, lo_open=True, unit="Hz")
    Ts = 1.0 / control_rate
    if times is None:
        if duration is None:
            duration = float(getattr(trajectory, "t0", 0.0) + trajectory.duration) + 1.0
        duration = _inputs.number(duration, "duration", lo=0, lo_open=True, unit="s")
        count = min(MAX_SAMPLES, int(round(duration * control_rate)) + 1)
        times = np.linspace(0.0, duration, max(count, 2))
    else:
        times = _inputs.reals(times, "times", "times (s), shape (N,)").ravel()
        if times.size == 0 or not np.isfinite(times).all():
            raise ValueError("times: expected finite times (s), shape (N,) with N >= 1")
    integral = controller in INTEGRAL_CONTROLLERS and bool(np.any(gains.Ki))
    G = loop_gain(plant, controller_model, controller, np.asarray(trajectory.evaluate(times)[0], dtype=float))
    usable = np.isfinite(G).all(axis=(1, 2))
    times, G = times[usable], G[usable]
    if not len(times):
        return ()
    rho, joint, negative = spectral_radius(G, Ts, gains.Kp, gains.Kd, gains.Ki if integral else None)
    bad = rho > 1.0 + _MARGINAL
    if not bad.any():
        return ()
    # a joint unstable on its own is named even where another dominates the coupled mode (with equal modes, as
    # computed torque with an exact model gives, the eigenvectors do not single one out)
    g = np.diagonal(G, axis1=1, axis2=2)
    alone = ~jury_stable(gains.Kp * Ts**2 * g, gains.Kd * Ts * g, (gains.Ki * Ts**3 * g) if integral else 0.0)
    blamed = (bad[:, None] & (joint[:, None] == np.arange(g.shape[1]))) | (alone & bad[:, None])
    findings = []
    for j in np.flatnonzero(blamed.any(axis=0)):
        first = int(np.flatnonzero(blamed[:, j])[0])
        name, decoupled = _culprit(g[:, j], Ts, gains, int(j), integral, bool(negative[first]))
        findings.append((int(j), first, name, decoupled))
    # one factor on every named gain, so that the largest stable values hold together; the bisection looks at
    # a tenth of the samples and the worst one (M changes little between them)
    pick = np.unique(np.append(np.arange(0, len(times), 10), np.argmax(rho)))
    factor = _largest_stable_factor(G[pick], Ts, gains, integral, [(name, j) for j, _, name, _ in findings])
    return tuple(StabilityFinding(
        joint=j, time=float(times[first]), gain=name, value=float(getattr(gains, name)[j]),
        largest=factor * float(getattr(gains, name)[j]), control_rate=float(control_rate),
        spectral_radius=float(rho.max()), decoupled=decoupled, controller=controller)
        for j, first, name, decoupled in findings)


def _culprit(g, Ts, gains: Gains, j: int, integral: bool, negative: bool) -> tuple:
    """The gain of joint j to blame and its decoupled margin: the first Jury condition the joint alone fails at
    its worst ``g`` (``g`` along the move), or, for a loop unstable through the coupling only, the mode's kind
    (alternating: Kd)."""
    Kp, Kd, Ki = gains.Kp[j], gains.Kd[j], gains.Ki[j]
    worst = float(g.max())
    a, b, c = Kp * Ts**2 * worst, Kd * Ts * worst, (Ki * Ts**3 * worst if integral else 0.0)
    kd_margin = b / 2
    kp_margin = Kp * Ts / (2 * Kd) if Kd > 0 else math.inf
    if b >= 2 or (negative and jury_stable(a, b, c)):
        return "Kd", float(kd_margin)
    if a / 2 >= b or not integral:
        return "Kp", float(kp_margin)
    return "Ki", float(np.abs(np.roots(characteristic_polynomial(a, b, c))).max())
