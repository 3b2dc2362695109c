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
largest stable values: each joint's own (the joint alone), lowered
together if the coupling needs it, then each raised as far as the others
allow (`StabilityFinding.largest` names the others' values).  The loop is
also judged in continuous time (``Ts -> 0``, `continuous_matrix`): with
the integral, ``s^3 + Kd g s^2 + Kp g s + Ki g`` is Hurwitz exactly when
``Ki < Kp Kd g`` (a joint alone; coupled, the eigenvalues decide), and a
loop unstable there is blamed on Ki, and no control rate is offered.  A
rate is named only when the loop is stable at it with the gains as given
(searched up to 10 times the rate).  There is no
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

from .._core import validate
from .gains import Gains
from .laws import CONTROLLERS, INTEGRAL_CONTROLLERS
from ..errors import InputError

__all__ = ["StabilityWarning", "StabilityFinding", "characteristic_polynomial", "jury_stable",
           "largest_stable_gains", "loop_gain", "closed_loop_matrix", "continuous_matrix", "spectral_radius",
           "check_gains", "check_sliding_rate", "reference_times", "MAX_SAMPLES"]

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
    """One gain of one joint that makes the linearised sampled loop unstable somewhere along the reference.

    Attributes
    ----------
    joint : int
        The joint (0-based; `message` counts from 1).
    time : float
        The first reference time (s) at which the loop is unstable with this gain to blame.
    gain : {"Kd", "Kp", "Ki"}
        The gain that is too high.
    value : float
        Its value on this joint.
    largest : float
        The largest stable value of that gain on this joint along the whole
        move at this rate, with every other finding's gain at its own
        ``largest`` (`together`) and every other gain as given; nan if
        lowering the findings' gains cannot make the loop stable.
    control_rate : float
        The controller rate (Hz).
    spectral_radius : float
        The largest spectral radius of the coupled sampled loop along the move (> 1).
    decoupled : float
        The joint's own margin at its worst along the move, a ratio that is
        above 1 where the joint alone (``g = G_jj``) breaks the condition
        of its gain: ``Kd Ts g / 2`` (Jury: ``Kd Ts g < 2``), ``Kp Ts / (2
        Kd)`` (``Kp Ts < 2 Kd``), for ``Ki`` in continuous time ``Ki / (Kp
        Kd g)`` (Hurwitz: ``Ki < Kp Kd g``) and otherwise ``Ki Ts^3 g``
        over its largest stable value (Jury).  At most 1 when the loop is
        unstable only through the coupling of the joints.
    controller : str
        The controller.
    continuous : bool
        The loop is unstable in continuous time too (the ``Ts -> 0`` loop,
        `continuous_matrix`, has an eigenvalue with a positive real part):
        no control rate makes it stable.
    detail : str
        The condition that fails, with its numbers (part of `message`).
    together : tuple of (str, int, float)
        ``(gain, joint, largest)`` of the other findings, the values
        `largest` assumes.
    stable_rate : float
        The lowest control rate (Hz, up to 10 times `control_rate`) at which
        the loop is stable with the gains as given; nan if none (always nan
        when `continuous_loop`).
    continuous_loop : bool
        Some finding of the loop is `continuous` (a higher rate alone
        cannot make it stable).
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
    continuous: bool = False
    detail: str = ""
    together: tuple = ()
    stable_rate: float = math.nan
    continuous_loop: bool = False

    @property
    def message(self) -> str:
        """One line: the joint (from 1), the gain, the rate, the time, the failing condition, the largest stable
        gain (with the other findings' gains it assumes) and, when it helps, the control rate that is stable."""
        j = self.joint + 1
        detail = f"{self.detail}; " if self.detail else ""
        radius = f"spectral radius of the sampled loop {self.spectral_radius:.5g} > 1"
        if self.continuous:
            head = (f"joint {j}: {self.gain} = {self.value:.4g} at {self.control_rate:.4g} Hz makes the loop unstable "
                    f"from t = {self.time:.3g} s, in continuous time too ({detail}{radius}): a higher control rate "
                    "does not help; ")
        else:
            head = (f"joint {j}: {self.gain} = {self.value:.4g} at {self.control_rate:.4g} Hz is beyond the "
                    f"discrete-time stability bound from t = {self.time:.3g} s ({detail}{radius}); ")
        if math.isfinite(self.largest):
            others = " and ".join(f"{gain} of joint {k + 1} at {v:.4g}" for gain, k, v in self.together)
            tail = f"the largest stable {self.gain} of joint {j} along the move is {self.largest:.4g}"
            tail += f", with {others}" if others else ""
        else:
            others = ", ".join(f"{gain} of joint {k + 1}" for gain, k, _ in self.together)
            tail = f"lowering {self.gain} of joint {j}" + (f" (with {others})" if others else "") + \
                " does not make it stable"
        if math.isfinite(self.stable_rate):
            tail += f"; with these gains a control rate of {self.stable_rate:.6g} Hz or more is stable"
        elif self.continuous_loop and not self.continuous:
            tail += "; a higher control rate alone does not help (the loop is unstable in continuous time)"
        elif not self.continuous:
            tail += f"; a control rate up to {10 * self.control_rate:.6g} Hz does not make it stable either"
        return head + tail


def _third_order(a, b, c) -> tuple:
    """The coefficients of ``z^2``, ``z`` and 1 of the decoupled loop with the integral (that of ``z^3`` is 1)."""
    return a / 2 + b - 3, 3 - 2 * b + c / 2, b - a / 2 + c / 2 - 1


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
    return np.array([one, *_third_order(a, b, c)])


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
    a2, a1, a0 = _third_order(a, b, c)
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


def continuous_matrix(G, Kp, Kd, Ki=None) -> np.ndarray:
    """The continuous closed loop's state matrix (the ``Ts -> 0`` limit): ``s' = A s``, ``s = (x, v)`` or ``(x, v, z)``.

    Parameters
    ----------
    G : ndarray, shape (N, n, n) or (n, n)
        The loop gain (`loop_gain`).
    Kp, Kd : ndarray, shape (n,)
    Ki : ndarray, shape (n,), optional
        With it, the integral ``z' = x`` is part of the loop.

    Returns
    -------
    ndarray, shape (N, m, m) or (m, m), m = 2n or 3n
        ``[[0, I], [-G Kp, -G Kd]]``, or with the integral
        ``[[0, I, 0], [-G Kp, -G Kd, -G Ki], [I, 0, 0]]``.
    """
    G = np.asarray(G, dtype=float)
    n = G.shape[-1]
    eye, zero = np.eye(n), np.zeros((n, n))
    blocks = [np.diag(Kp), np.diag(Kd)] + ([] if Ki is None else [np.diag(Ki)])
    middle = -G @ np.concatenate(blocks, axis=1)
    rows = [np.broadcast_to(np.hstack([zero, eye] + ([] if Ki is None else [zero])), middle.shape), middle]
    if Ki is not None:
        rows.append(np.broadcast_to(np.hstack([eye, zero, zero]), middle.shape))
    return np.concatenate(rows, axis=-2)


def _eig(A):
    """Eigenvalues and eigenvectors of a batch, inf / nan for the matrices that are not finite (huge gains)."""
    finite = np.isfinite(A).all(axis=(1, 2))
    values = np.full(A.shape[:2], np.inf, dtype=complex)
    vectors = np.full(A.shape, np.nan, dtype=complex)
    if finite.any():
        values[finite], vectors[finite] = np.linalg.eig(A[finite])
    return values, vectors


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
        inf where the matrix is not finite (gains too large for float64).
    joint : ndarray of int, shape (N,)
        The joint with the largest entry of the mode's eigenvector
        (positions and integrals over ``Ts`` and ``Ts^2`` to make them
        rates); -1 where ``rho`` is inf.
    negative : ndarray of bool, shape (N,)
        Whether the mode's eigenvalue has a negative real part (it
        alternates at the sample rate: the derivative loop).
    """
    with np.errstate(over="ignore", invalid="ignore"):
        A = closed_loop_matrix(G, Ts, Kp, Kd, Ki)
        values, vectors = _eig(A)
    largest = np.argmax(np.abs(values), axis=1)
    rows = np.arange(len(A))
    rho = np.abs(values[rows, largest])
    n = G.shape[-1]
    mode = np.abs(vectors[rows, :, largest]).reshape(len(A), -1, n)
    scale = np.array([1.0 / Ts, 1.0, 1.0 / Ts**2][:mode.shape[1]])
    weight = np.nan_to_num((mode * scale[None, :, None]).max(axis=1), nan=-1.0)
    joint = np.where(np.isfinite(rho), np.argmax(weight, axis=1), -1)
    return rho, joint, np.isfinite(rho) & (values[rows, largest].real < 0)


def _stable(G, Ts, values: dict, integral: bool) -> bool:
    """Whether the coupled sampled loop is stable at every matrix of G with the gains ``values``."""
    rho, _, _ = spectral_radius(G, Ts, values["Kp"], values["Kd"], values["Ki"] if integral else None)
    return bool(rho.max() < 1.0)


def _alone_stable(g, Ts, Kp, Kd, Ki, integral: bool) -> np.ndarray:
    """Jury for one joint alone at every g (shape (S,)); the gains may be arrays of candidates (K, 1)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return jury_stable(Kp * Ts**2 * g, Kd * Ts * g, (Ki * Ts**3 * g) if integral else 0.0)


def _bisect(stable, low: float, high: float) -> float:
    """The boundary between ``low`` (stable) and ``high`` (not), within `_BISECTION_TOLERANCE`; ``low`` side."""
    while high - low > _BISECTION_TOLERANCE * high:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return low


def _decoupled_largest(g, Ts, values: dict, name: str, j: int, integral: bool) -> float:
    """The largest value <= the given one of gain ``name`` at which joint j alone is stable at every g of the
    move (the others of its gains from ``values``); nan if none down to 1e-12 of it.  A log grid finds the top
    of the stable interval (lowering Kd also meets ``Kp Ts < 2 Kd`` from above), a bisection refines it."""
    given = float(values[name][j])
    gains = {key: float(values[key][j]) for key in ("Kp", "Kd", "Ki")}

    def stable_at(candidates):
        gains_k = dict(gains, **{name: np.asarray(candidates, dtype=float)[:, None]})
        return _alone_stable(g[None, :], Ts, gains_k["Kp"], gains_k["Kd"], gains_k["Ki"], integral).all(axis=1)

    g = g[g > 0]
    if not g.size:
        return given
    grid = given * 0.98 ** np.arange(1400)
    ok = stable_at(grid)
    if not ok.any() or given == 0:
        return math.nan
    k = int(np.argmax(ok))
    if k == 0:
        return given
    return _bisect(lambda v: bool(stable_at([v])[0]), float(grid[k]), float(grid[k - 1]))


def _suggest(G, Ts, gains: Gains, integral: bool, keys: list) -> dict:
    """The largest stable values of the ``(gain, joint)`` keys together, the other gains as given (nan if none).

    Each key starts at its joint's own largest value (the joint alone, `_decoupled_largest`, Kd before Kp
    before Ki); if the coupled loop is still unstable, they are lowered by one factor until it is stable (all
    alike, else Ki alone, else Ki by the cube of the factor); then, twice over, each is raised back as far as the coupled loop stays stable with the others
    where they are, so that every value is as high as the others allow.
    """
    values = {key: np.array(getattr(gains, key), dtype=float) for key in ("Kp", "Kd", "Ki")}
    g = np.diagonal(G, axis1=1, axis2=2)
    order = {"Kd": 0, "Kp": 1, "Ki": 2}
    for name, j in sorted(keys, key=lambda key: (key[1], order[key[0]])):
        # a joint whose Ki is to be lowered too is first judged without it (its Kd bound must not wait for it)
        alone_integral = integral and (name == "Ki" or ("Ki", j) not in keys)
        largest = _decoupled_largest(g[:, j], Ts, values, name, j, alone_integral)
        if not math.isfinite(largest):
            return {key: math.nan for key in keys}
        values[name][j] = largest
    if not _stable(G, Ts, values, integral):
        start = {key: values[key[0]][key[1]] for key in keys}

        def scaled(f, power):
            trial = {key: v.copy() for key, v in values.items()}
            for (name, j), v in start.items():
                trial[name][j] = f ** power[name] * v
            return trial

        # one factor on all; or on Ki alone (lowering Kd too keeps Ki / (Kp Kd), the continuous-time bound, where
        # it is); or f^3 on Ki and f on Kd and Kp (the loop slowed down, which the sampling hurts less)
        powers = ({"Kp": 1, "Kd": 1, "Ki": 1}, {"Kp": 0, "Kd": 0, "Ki": 1}, {"Kp": 1, "Kd": 1, "Ki": 3})

        for power in powers:
            f = 1.0
            for _ in range(60):  # down by 15 % steps to a stable factor
                f *= 0.85
                if _stable(G, Ts, scaled(f, power), integral):
                    break
            else:
                continue
            values = scaled(_bisect(lambda x: _stable(G, Ts, scaled(x, power), integral), f, f / 0.85), power)
            break
        else:
            return {key: math.nan for key in keys}
    for _ in range(2):
        for name, j in keys:
            def raised(v, name=name, j=j):
                trial = {key: x.copy() for key, x in values.items()}
                trial[name][j] = v
                return _stable(G, Ts, trial, integral)
            given = float(getattr(gains, name)[j])
            if values[name][j] < given:
                values[name][j] = given if raised(given) else _bisect(raised, float(values[name][j]), given)
    return {key: float(values[key[0]][key[1]]) for key in keys}


def _stable_rate(G, gains: Gains, integral: bool, control_rate: float) -> float:
    """The lowest control rate (Hz, 3 significant digits, rounded up) up to 10 x ``control_rate`` at which the
    loop is stable with the gains as given; nan if 10 x is not."""
    values = {key: getattr(gains, key) for key in ("Kp", "Kd", "Ki")}

    def stable(rate):
        return _stable(G, 1.0 / rate, values, integral)

    top = 10.0 * control_rate
    if not stable(top):
        return math.nan
    low, high = control_rate, top
    while high / low > 1.0 + 1e-4:
        mid = math.sqrt(low * high)
        low, high = (low, mid) if stable(mid) else (mid, high)
    digits = 2 - math.floor(math.log10(high))
    rate = math.ceil(high * 10.0**digits) / 10.0**digits
    while not stable(rate) and rate < top:
        rate = rate * 1.01
    return float(rate)


def check_gains(plant, controller_model, trajectory, controller: str, gains: Gains, control_rate: float,
                duration=None, times=None, explain: bool = True) -> tuple:
    """The gains that make the sampled loop unstable along the reference, one `StabilityFinding` each.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
        The arm simulated and the controller's model of it.
    trajectory : a trajectory of `rrr_sym.trajectory`
        The reference (its positions are where the loop is linearised).
    controller : {"ctc", "pdg", "pid"}
    gains : rrr_sym.control.Gains
        One gain per joint of ``plant``.
    control_rate : float
        The controller rate (Hz).
    duration : float, optional
        The simulated time (s); default the trajectory's end plus 1 s.
    times : array_like, shape (N,), optional
        The reference times to look at; default evenly spaced over
        ``[0, duration]`` at the controller rate, at most `MAX_SAMPLES`.
    explain : bool
        Whether the findings carry the largest stable gains and the stable control rate (the searches that
        cost most); False for a verdict alone (their ``largest`` and ``stable_rate`` are NaN).

    Returns
    -------
    tuple of StabilityFinding
        In joint order (a joint may have two: Kd and Ki); empty when the
        loop is stable at every time.

    Raises
    ------
    ValueError
        A bad argument, named (gains for another number of joints than the plant's).

    Notes
    -----
    See the module Notes for the loop and the rules.  The cost is one batch
    of mass matrices and two of eigenvalues (a few ms for 4000 samples of a
    3-joint arm), and when the loop is unstable a few hundred batches on a
    200 of the samples and the worst one (the largest stable gains and
    the stable control rate).
    """
    controller = validate.choice(controller, CONTROLLERS, "controller")
    if not isinstance(gains, Gains):
        raise InputError(f"gains: expected a rrr_sym.control.Gains, got {validate.describe(gains)}")
    n = int(getattr(plant, "n", gains.Kp.size))
    if gains.Kp.size != n:
        raise InputError(f"gains: expected gains for the plant's {n} joints, got gains for {gains.Kp.size}")
    control_rate = validate.number(control_rate, "control_rate", lo=0, lo_open=True, unit="Hz")
    Ts = 1.0 / control_rate
    if times is None:
        if duration is None:
            duration = float(getattr(trajectory, "t0", 0.0) + trajectory.duration) + 1.0
        duration = validate.number(duration, "duration", lo=0, lo_open=True, unit="s")
        count = min(MAX_SAMPLES, int(round(duration * control_rate)) + 1)
        times = np.linspace(0.0, duration, max(count, 2))
    else:
        times = validate.reals(times, "times", "times (s), shape (N,)").ravel()
        if times.size == 0 or not np.isfinite(times).all():
            raise InputError("times: expected finite times (s), shape (N,) with N >= 1")
    integral = controller in INTEGRAL_CONTROLLERS and bool(np.any(gains.Ki))
    Ki = gains.Ki if integral else None
    G = loop_gain(plant, controller_model, controller, np.asarray(trajectory.evaluate(times)[0], dtype=float))
    usable = np.isfinite(G).all(axis=(1, 2))
    times, G = times[usable], G[usable]
    if not len(times):
        return ()
    with np.errstate(over="ignore", invalid="ignore"):  # the eigenvalues alone first: most loops checked are stable
        A = closed_loop_matrix(G, Ts, gains.Kp, gains.Kd, Ki)
        finite = np.isfinite(A).all(axis=(1, 2))
        if finite.all() and np.abs(np.linalg.eigvals(A)).max() <= 1.0 + _MARGINAL:
            return ()
    rho, joint, negative = spectral_radius(G, Ts, gains.Kp, gains.Kd, Ki)
    bad = rho > 1.0 + _MARGINAL
    if not bad.any():
        return ()
    g = np.diagonal(G, axis1=1, axis2=2)
    joints = np.arange(n)
    with np.errstate(over="ignore", invalid="ignore"):
        a, b, c = gains.Kp * Ts**2 * g, gains.Kd * Ts * g, (gains.Ki * Ts**3 * g if integral else 0.0 * g)
        # the Ts -> 0 loop: unstable there, no control rate helps (only the integral can do that: PD on M^-1 is
        # stable, a Lyapunov function being the energy)
        lam, vec = _eig(continuous_matrix(G, gains.Kp, gains.Kd, Ki))
        growth = lam.real.max(axis=1)
        scale = np.maximum(1.0, np.abs(lam).max(axis=1))
        cont = bad & integral & (growth > 1e-9 * scale)
        rows = np.arange(len(G))
        right = np.argmax(lam.real, axis=1)
        cont_joint = np.argmax(np.nan_to_num(np.abs(vec[rows, :n, right]), nan=-1.0), axis=1)
        # where G_jj <= 0 (a large model error) the joint alone says nothing about its gains: the coupled modes do
        positive = g > 0
        hurwitz_alone = positive & (gains.Ki >= gains.Kp * gains.Kd * g) if integral else np.zeros_like(positive)
        alone = positive & ~jury_stable(a, b, c)
        kd_fail, kp_fail = positive & (b >= 2), positive & ~(b >= 2) & (a / 2 >= b)
    dominant = (joint[:, None] == joints) | alone
    named = {
        "Ki continuous": cont[:, None] & ((cont_joint[:, None] == joints) | hurwitz_alone),
        "Kd": bad[:, None] & dominant & kd_fail,
        "Kp": bad[:, None] & dominant & kp_fail,
    }
    rest = bad[:, None] & dominant & ~kd_fail & ~kp_fail & ~cont[:, None]
    if integral:  # the joint alone fails Jury through its Ki, or the coupling alone makes it unstable
        named["Kd"] |= rest & ~alone & negative[:, None]
        named["Ki"] = rest & ~(~alone & negative[:, None])
    else:
        named["Kd"] |= rest & negative[:, None]
        named["Kp"] |= rest & ~negative[:, None]
    found = {}
    for label, mask in named.items():
        name = label.split()[0]
        for j in np.flatnonzero(mask.any(axis=0)):
            first = int(np.flatnonzero(mask[:, j])[0])
            key = (name, int(j))
            old = found.get(key)
            found[key] = (min(first, old[0]) if old else first, label.endswith("continuous") or bool(old and old[1]))
    # the searches look at 200 of the samples and the worst one (M changes little between them)
    pick = np.unique(np.append(np.linspace(0, len(times) - 1, min(len(times), 200)).astype(int), np.argmax(rho)))
    keys = sorted(found, key=lambda key: (key[1], {"Kd": 0, "Kp": 1, "Ki": 2}[key[0]]))
    largest = _suggest(G[pick], Ts, gains, integral, keys) if explain else dict.fromkeys(keys, math.nan)
    continuous = bool(cont.any())
    rate = math.nan if continuous or not explain else _stable_rate(G[pick], gains, integral, control_rate)
    term = "(M^-1)" if controller != "ctc" else "(M^-1 M^)"
    findings = []
    for name, j in keys:
        first, kind = found[(name, j)]
        detail, margin = _condition(name, j, kind, g[:, j], G, Ts, gains, integral, growth, term)
        findings.append(StabilityFinding(
            joint=j, time=float(times[first]), gain=name, value=float(getattr(gains, name)[j]),
            largest=largest[(name, j)], control_rate=float(control_rate), spectral_radius=float(rho.max()),
            decoupled=margin, controller=controller, continuous=kind, detail=detail,
            together=tuple((other, k, largest[(other, k)]) for other, k in keys if (other, k) != (name, j)),
            stable_rate=rate, continuous_loop=continuous))
    return tuple(findings)


def _condition(name: str, j: int, continuous: bool, g, G, Ts, gains: Gains, integral: bool, growth, term: str):
    """The failing condition of gain ``name`` of joint j as text, and its margin (`StabilityFinding.decoupled`)."""
    J = j + 1
    Kp, Kd, Ki = float(gains.Kp[j]), float(gains.Kd[j]), float(gains.Ki[j])
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if name == "Kd":
            margin = float(Kd * Ts * g.max() / 2)
            text = f"Kd Ts {term}_{J}{J} up to {2 * margin:.3g}, stable below 2"
            below, above = 2.0 / (Ts * g.max()), Kp * Ts / 2
            if below <= above:  # no Kd at all: the Kp bound needs a higher one
                text += (f"; Kd alone cannot: Kd Ts g < 2 needs Kd < {below:.3g}, Kp Ts < 2 Kd needs Kd > "
                         f"{above:.3g}")
            return text, margin
        if name == "Kp":
            margin = Kp * Ts / (2 * Kd) if Kd > 0 else math.inf
            return f"Kp Ts / Kd = {2 * margin:.3g}, stable below 2", float(margin)
        if continuous:
            ratio = Ki / (Kp * Kd) if Kp * Kd > 0 else math.inf
            smallest = float(np.linalg.eigvals(G).real.min())
            margin = ratio / float(g.min())
            return (f"Hurwitz: stable when Ki < Kp Kd g; Ki / (Kp Kd) = {ratio:.3g}, {term}_{J}{J} down to "
                    f"{g.min():.3g}, the smallest eigenvalue of {term[1:-1]} down to {smallest:.3g}; the continuous "
                    f"loop has a pole with real part {growth.max():+.3g} 1/s"), float(margin)
        # the largest stable Ki Ts^3 g of the joint alone at each g, by bisection on the Jury conditions
        c = Ki * Ts**3 * g
        low, high = np.zeros_like(g), np.maximum(c, 1e-300) * 1.0
        while True:  # widen until unstable everywhere
            grow = _alone_stable(g, Ts, Kp, Kd, high / (Ts**3 * g), True)
            if not grow.any():
                break
            high = np.where(grow, high * 4.0, high)
        for _ in range(60):
            mid = 0.5 * (low + high)
            ok = _alone_stable(g, Ts, Kp, Kd, mid / (Ts**3 * g), True)
            low, high = np.where(ok, mid, low), np.where(ok, high, mid)
        worst = int(np.argmax(c / np.maximum(low, 1e-300)))
        margin = float(c[worst] / low[worst]) if low[worst] > 0 else math.inf
        return (f"Jury: Ki Ts^3 {term}_{J}{J} = {c[worst]:.3g}, stable below {low[worst]:.3g} for the joint alone"),\
            margin


def reference_times(trajectory, control_rate: float, duration=None) -> np.ndarray:
    """The reference times `check_sliding_rate` looks at (and `rrr_sym.control.adaptation_stability`'s check).

    Parameters
    ----------
    trajectory : a trajectory of `rrr_sym.trajectory`
    control_rate : float
        Hz.
    duration : float, optional
        The simulated time (s); default the trajectory's end plus 1 s.

    Returns
    -------
    ndarray, shape (N,)
        Evenly spaced over ``[0, duration]`` at the control rate, at most `MAX_SAMPLES`.
    """
    if duration is None:
        duration = float(getattr(trajectory, "t0", 0.0) + trajectory.duration) + 1.0
    return np.linspace(0.0, float(duration), max(2, min(MAX_SAMPLES, int(round(duration * control_rate)) + 1)))


def check_sliding_rate(plant, trajectory, gains: Gains, control_rate: float, duration=None, switching=None) -> tuple:
    """The sampled-loop bounds of ``adaptive`` and ``smc`` that the gains break along the reference, as messages.

    Those laws feed back ``-Kd_eff s`` (``Kd_eff = Kd``, or ``Kd + K / phi``
    inside the boundary layer of ``smc``) on the sliding variable, and the
    error follows ``e' = -Lambda e`` on ``s = 0``.  Held over ``Ts``, the
    first is stable while ``Ts eig(M^-1 Kd_eff) < 2`` (``M`` the plant's, at
    the reference), the second while ``Lambda Ts < 2``, with ``Lambda = Kp /
    Kd``; when both hold, the loop of the error and its rate, both held over
    ``Ts`` (``e'' = -(Lambda + M^-1 Kd) e' - M^-1 Kd Lambda e``), must be
    stable too (spectral radius below 1 at every sample: the two bounds
    alone miss their coupling at low rates).  A check of the loop without the adaptation
    (`rrr_sym.control.adaptation_stability.check_adaptation_rate` checks
    the loop with it), which `check_gains`
    does not cover for these laws.

    Parameters
    ----------
    plant : rrr_sym.Model
        The arm simulated.
    trajectory : a trajectory of `rrr_sym.trajectory`
    gains : rrr_sym.control.Gains
    control_rate : float
        The controller rate (Hz).
    duration : float, optional
        The simulated time (s); default the trajectory's end plus 1 s.
    switching : tuple ``(K, phi)`` of arrays of shape (n,), optional
        The reaching gain and the boundary layer of ``smc``.

    Returns
    -------
    tuple of str
        One message per joint and bound broken (empty if none).
    """
    Ts = 1.0 / validate.number(control_rate, "control_rate", lo=0, lo_open=True, unit="Hz")
    times = reference_times(trajectory, control_rate, duration)
    Kd = gains.Kd + (0.0 if switching is None else switching[0] / switching[1])
    inverse = np.linalg.inv(plant.mass_matrix(np.atleast_2d(trajectory.evaluate(times)[0])))
    scaled = Ts * inverse * Kd[None, None, :]                       # Ts M^-1 Kd_eff, Kd_eff on the columns
    radius = np.abs(np.linalg.eigvals(scaled)).max(axis=1)
    diagonal = np.diagonal(scaled, axis1=1, axis2=2)
    out = []
    if np.any(radius >= 2.0):
        k = int(np.argmax(radius >= 2.0))
        j = int(np.argmax(diagonal[k]))
        what, term = ("Kd", "Kd") if switching is None else ("Kd + K / phi", "(Kd + K / phi)")
        out.append(f"joint {j + 1}: {what} = {Kd[j]:.4g} at {control_rate:.4g} Hz is beyond the sampled loop's bound "
                   f"on s from t = {times[k]:.3g} s (Ts eig(M^-1 {term}) up to {radius.max():.3g}, stable below 2; "
                   f"Ts (M^-1)_{j + 1}{j + 1} {term} up to {diagonal[:, j].max():.3g}); lower "
                   f"{'Kd' if switching is None else 'Kd, or widen the boundary layer'}, or raise the control rate")
    lam = np.divide(gains.Kp, gains.Kd, out=np.zeros(gains.Kp.shape), where=gains.Kd > 0)
    for j in np.flatnonzero(lam * Ts >= 2.0):
        out.append(f"joint {j + 1}: Lambda = Kp / Kd = {lam[j]:.4g} 1/s at {control_rate:.4g} Hz: Lambda Ts = "
                   f"{lam[j] * Ts:.3g}, not below 2, so the error on s = 0 is not stable sampled; lower Kp or raise "
                   "Kd")
    if not out:  # each bound holds alone: the loop of the error and its rate, both held over Ts, may still not
        rho = _sliding_radius(inverse * Kd[None, None, :], lam, Ts)
        if np.any(rho >= 1.0):
            k = int(np.argmax(rho >= 1.0))
            out.append(f"the sampled loop of the error and its rate (e'' = -(Lambda + M^-1 Kd) e' - M^-1 Kd Lambda "
                       f"e, held over Ts) is unstable at {control_rate:.4g} Hz from t = {times[k]:.3g} s (spectral "
                       f"radius up to {rho.max():.5g} > 1), though Ts eig(M^-1 Kd) < 2 and Lambda Ts < 2 each hold; "
                       "lower Kp and Kd together, or raise the control rate")
    return tuple(out)


def _sliding_radius(GKd, lam, Ts) -> np.ndarray:
    """Per sample, the spectral radius of the sampled loop of ``(e, e')`` under a sliding-variable law: its
    acceleration ``-(Lambda + G Kd) e' - G Kd Lambda e`` (``G = M^-1``) held over ``Ts``, so the state moves by
    ``[[I, Ts I], [0, I]] - [[Ts^2/2 I], [Ts I]] [G Kd Lambda, Lambda + G Kd]``."""
    n = GKd.shape[-1]
    eye, zero = np.eye(n), np.zeros((n, n))
    Phi = np.block([[eye, Ts * eye], [zero, eye]])
    feedback = np.concatenate([GKd * lam[None, None, :], np.diag(lam)[None] + GKd], axis=-1)
    with np.errstate(over="ignore", invalid="ignore"):
        A = Phi[None] - np.concatenate([Ts**2 / 2 * feedback, Ts * feedback], axis=-2)
        values, _ = _eig(A)
    return np.abs(values).max(axis=1)
