"""The sampled-loop check of the ``adaptive`` law's estimate: the loop of the error and the torque error.

`check_adaptation_rate` linearises the loop with the adaptation along the
reference (its Notes give the loop) and says when ``Gamma`` makes it
unstable, with the largest stable Gamma (`largest_stable_gamma`).  The
loop without the adaptation is `rrr_sym.control.stability`'s to check.
"""
from __future__ import annotations

import math

import numpy as np

from .._core import validate
from .gains import Gains, adaptation_rate, reference_regressor
from .stability import loop_gain, reference_times

__all__ = ["ADAPTATION_FINDING", "check_adaptation_rate", "largest_stable_gamma"]

#: How `check_adaptation_rate`'s message begins, so that a caller tells it from the gains' findings.
ADAPTATION_FINDING = "the adaptation: "

#: A spectral radius up to 1 + this is marginal, not unstable (the torque error's modes that no adapted entry
#: moves stay at 1).
_MARGINAL = 1e-9

#: The factor of Gamma a bisection stops within, relative.
_BISECTION_TOLERANCE = 1e-4


def _adaptation_radius(loop: dict, gamma) -> np.ndarray:
    """Per sample, the spectral radius of the sampled loop of ``(x, v, r)`` (`check_adaptation_rate`)."""
    inverse, Y, Kd, lam, Ts = (loop[key] for key in ("inverse", "Y", "Kd", "lam", "Ts"))
    eye, zero = np.broadcast_to(np.eye(Kd.shape[0]), inverse.shape), np.zeros(inverse.shape)
    spring = np.einsum("tij,j,tkj->tik", Y, np.broadcast_to(gamma, (Y.shape[-1],)), Y)   # Y Gamma Y^T
    damper = inverse * Kd[None, None, :]                                                  # M^-1 Kd
    ux, uv = -damper * lam[None, None, :], -eye * lam[None, None, :] - damper             # u = ux x + uv v + M^-1 r
    rows = [np.concatenate([eye + Ts**2 / 2 * ux, Ts * eye + Ts**2 / 2 * uv, Ts**2 / 2 * inverse], axis=2),
            np.concatenate([Ts * ux, eye + Ts * uv, Ts * inverse], axis=2),
            np.concatenate([-Ts * spring * lam[None, None, :], -Ts * spring, eye + zero], axis=2)]
    with np.errstate(over="ignore", invalid="ignore"):
        matrix = np.concatenate(rows, axis=1)
        finite = np.isfinite(matrix).all(axis=(1, 2))
        out = np.full(len(matrix), np.inf)
        out[finite] = np.abs(np.linalg.eigvals(matrix[finite])).max(axis=1)
    return out


def _adaptation_loop(plant, controller_model, trajectory, gains: Gains, columns, control_rate, duration) -> dict:
    """The terms of `check_adaptation_rate`'s loop along the reference, and where the loop without adaptation
    is stable (``usable``)."""
    Ts = 1.0 / validate.number(control_rate, "control_rate", lo=0, lo_open=True, unit="Hz")
    times = reference_times(trajectory, control_rate, duration)
    q = np.atleast_2d(np.asarray(trajectory.evaluate(times)[0], dtype=float))
    loop = {"times": times, "Ts": Ts, "Kd": np.asarray(gains.Kd, dtype=float),
            "lam": np.divide(gains.Kp, gains.Kd, out=np.zeros(gains.Kp.shape), where=gains.Kd > 0),
            "inverse": loop_gain(plant, controller_model, "pdg", q),
            "Y": reference_regressor(controller_model, trajectory, columns, times[-1], len(times))}
    finite = np.isfinite(loop["inverse"]).all(axis=(1, 2))
    loop.update({key: loop[key][finite] for key in ("times", "inverse", "Y")})
    loop["usable"] = _adaptation_radius(loop, 0.0) <= 1.0 + _MARGINAL
    return loop


def largest_stable_gamma(plant, controller_model, trajectory, gains: Gains, columns, gamma, control_rate: float,
                         duration=None) -> float:
    """The largest factor ``f <= 1`` for which ``f Gamma`` keeps the sampled loop of s and the estimate stable.

    Parameters
    ----------
    plant, controller_model, trajectory, gains, columns, gamma, control_rate, duration
        As `check_adaptation_rate`.

    Returns
    -------
    float
        1 when ``Gamma`` itself is stable (at every sample where the loop on
        s alone is); found by bisection to 1e-4 relative on 200 of the
        samples and the worst; nan when no factor down to 1e-12 is.
    """
    loop = _adaptation_loop(plant, controller_model, trajectory, gains, columns, control_rate, duration)
    gamma = np.asarray(gamma, dtype=float).ravel()
    usable = loop.pop("usable")
    if not usable.any():
        return math.nan
    loop.update({key: loop[key][usable] for key in ("times", "inverse", "Y")})
    rho = _adaptation_radius(loop, gamma)
    if rho.max() <= 1.0 + _MARGINAL:
        return 1.0
    pick = np.unique(np.append(np.linspace(0, len(rho) - 1, min(len(rho), 200)).astype(int), np.argmax(rho)))
    loop.update({key: loop[key][pick] for key in ("times", "inverse", "Y")})

    def stable(f):
        return _adaptation_radius(loop, f * gamma).max() <= 1.0 + _MARGINAL

    if not stable(1e-12):
        return math.nan
    low, high = 1e-12, 1.0
    while high / low > 1.0 + _BISECTION_TOLERANCE:
        mid = math.sqrt(low * high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return float(low)


def check_adaptation_rate(plant, controller_model, trajectory, gains: Gains, columns, gamma, control_rate: float,
                          duration=None) -> tuple:
    """The sampled-loop bound of the ``adaptive`` law's estimate that ``Gamma`` breaks along the reference, as a message.

    With ``x = q - q_d`` the error, ``v = x'``, ``s = v + Lambda x``,
    ``pi~`` the estimate's error and ``r = Y pi~`` the torque error it makes
    (``Y = Y_sl(q_d, qd_d, qd_d, qdd_d)[:, columns]`` of the controller's
    model), the law held over a period ``Ts`` (the module Notes' ZOH double
    integrator) gives::

        x'' = u_k = -Lambda v_k - M^-1 Kd s_k + M^-1 r_k,    r_{k+1} = r_k - Ts Y Gamma Y^T s_k

    (``M`` the plant's; every model error is in ``r``, as in Slotine and
    Li's ``M s' + (C + Kd) s = Y pi~``), a 3n-square loop, stable while its
    spectral radius is below 1.  For one joint with an exact model and the
    error settled (``s ~ r / Kd``), the estimate moves at the rate
    ``a = Gamma Y^T Kd^-1 Y`` (`rrr_sym.control.adaptation_rate`) and the
    roots stay inside the unit circle while ``Ts a < 1``.  Samples where the
    loop is unstable without the adaptation (``Gamma = 0``) are the gains'
    to answer for, and are left out here.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
        The arm simulated and the controller's model of it.
    trajectory : a trajectory of `rrr_sym.trajectory`
    gains : rrr_sym.control.Gains
    columns : sequence of int
        The adapted entries of pi.
    gamma : array_like, shape (m,) or (1,)
        The diagonal of Gamma.
    control_rate : float
        The controller rate (Hz).
    duration : float, optional
        The simulated time (s); default the trajectory's end plus 1 s.

    Returns
    -------
    tuple of str
        One message (empty if stable): when it becomes unstable, the largest
        ``Ts lambda_max(Gamma Y^T Kd^-1 Y)`` and spectral radius, and the
        largest stable Gamma (`largest_stable_gamma`).
    """
    loop = _adaptation_loop(plant, controller_model, trajectory, gains, columns, control_rate, duration)
    gamma = np.broadcast_to(np.asarray(gamma, dtype=float).ravel(), (loop["Y"].shape[-1],))
    rho = np.where(loop["usable"], _adaptation_radius(loop, gamma), 0.0)
    bad = rho > 1.0 + _MARGINAL
    if not bad.any():
        return ()
    times = loop["times"]
    rate = loop["Ts"] * adaptation_rate(loop["Y"][loop["usable"]], loop["Kd"], gamma).max()
    f = largest_stable_gamma(plant, controller_model, trajectory, gains, columns, gamma, control_rate, duration)
    one = bool(np.all(gamma == gamma[0]))
    given = f"Gamma = {gamma[0]:.4g}" if one else f"Gamma (per entry, {gamma.min():.4g} to {gamma.max():.4g})"
    if not math.isfinite(f):
        largest = "no smaller Gamma is stable"
    elif one:
        largest = f"the largest stable Gamma along the move is {f * gamma[0]:.4g}"
    else:
        largest = f"the largest stable Gamma along the move is {f:.4g} times the given"
    return (f"{ADAPTATION_FINDING}{given} at {control_rate:.4g} Hz is beyond the sampled loop's bound on s and the "
            f"estimate from t = {times[int(np.argmax(bad))]:.3g} s (Ts lambda_max(Gamma Y^T Kd^-1 Y) up to "
            f"{rate:.3g}, stable below about 1; spectral radius {rho.max():.5g} > 1); {largest}; lower gamma or "
            "raise the control rate",)
