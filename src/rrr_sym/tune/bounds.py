"""The search box of the gains: bounds, the discrete-time stability caps, and the check of the initial gains.

`stability_caps` gives each joint's largest Kd (`STABILITY_MARGIN` of its
sampled loop's bound), `unstable_initial_gains` checks a start with
`rrr_sym.control.stability.check_gains`, and `gains_on_bounds` reports the tuned
gains that ended on a bound (within `BOUND_RTOL`); see `rrr_sym.tune`.
"""
from __future__ import annotations

import numpy as np

from ..control import REGRESSOR_CONTROLLERS
from ..control.stability import check_gains, loop_gain
from .result import GainOnBound

__all__ = ["BOUND_RTOL", "STABILITY_MARGIN", "gains_on_bounds", "stability_caps", "unstable_initial_gains"]

#: A tuned gain within this fraction of a bound (of the bound's magnitude, or of the range for a bound of 0)
#: ended on it: IPOPT's interior point stops a relative 1e-8 or so inside an active bound.
BOUND_RTOL = 1e-3

#: The search keeps Kd and Kp this fraction inside their discrete-time stability bounds (see `rrr_sym.tune`).
STABILITY_MARGIN = 0.5


def gains_on_bounds(Kp, Kd, kp_bounds, kd_bounds, parametrization="gains", zeta_min=None,
                    rtol=BOUND_RTOL, kd_caps=None, Ts=None) -> tuple:
    """Every gain within ``rtol`` of a bound of `GainProblem`'s, once, in the terms the NLP bounds it.

    ``gains``: Kp against ``kp_bounds``, Kd against ``kd_bounds``, with
    ``zeta_min`` the damping ratio ``zeta = Kd / (2 sqrt(Kp))`` against it.
    ``natural``: ``omega = sqrt(Kp)`` against ``sqrt(kp_bounds)`` (Kp is
    not reported again), ``zeta`` against ``[zeta_min or 0.05, 5]`` and Kd
    against ``kd_bounds`` (constraints there).  With ``kd_caps``, Kd's upper
    bound is ``min(kd_bounds[1], kd_caps[j])``, reported with reason
    ``stability`` where the cap is the smaller; with ``Ts``, Kp on
    ``STABILITY_MARGIN 2 Kd / Ts`` (below ``kp_bounds[1]``) is too.

    Parameters
    ----------
    Kp, Kd : array_like, shape (n,)
        The tuned gains.
    kp_bounds, kd_bounds : (float, float)
        ``(lower, upper)``.
    parametrization : {"gains", "natural"}
    zeta_min : float, optional
    rtol : float
        Tolerance, relative to the bound (to the range for a bound of 0).
    kd_caps : array_like, shape (n,), optional
        The stability caps on Kd (`stability_caps`).
    Ts : float, optional
        The controller period (s), for the stability constraint on Kp.

    Returns
    -------
    tuple of GainOnBound
        In the order Kp, Kd, omega, zeta, and by joint within each.
    """
    Kp, Kd = np.asarray(Kp, dtype=float).ravel(), np.asarray(Kd, dtype=float).ravel()
    n = Kp.size
    omega = np.sqrt(Kp)
    zeta = Kd / (2 * np.where(omega > 0, omega, np.inf))
    caps = np.full(n, np.inf) if kd_caps is None else np.asarray(kd_caps, dtype=float).ravel()

    def per_joint(lo, hi, reason_hi="bounds"):
        return [(lo, hi, "bounds", reason_hi)] * n

    kd_upper = [(kd_bounds[0], min(kd_bounds[1], c), "bounds", "stability" if c < kd_bounds[1] else "bounds")
                for c in caps]
    kp_upper = per_joint(*kp_bounds)
    if Ts is not None:
        stable = STABILITY_MARGIN * 2 * Kd / Ts
        kp_upper = [(kp_bounds[0], min(kp_bounds[1], c), "bounds", "stability" if c < kp_bounds[1] else "bounds")
                    for c in stable]
    if parametrization == "natural":
        omega_bounds = [(np.sqrt(lo), np.sqrt(hi), r_lo, r_hi) for lo, hi, r_lo, r_hi in kp_upper]
        checks = [("Kd", Kd, kd_upper), ("omega", omega, omega_bounds),
                  ("zeta", zeta, per_joint(zeta_min or 0.05, 5.0))]
    else:
        checks = [("Kp", Kp, kp_upper), ("Kd", Kd, kd_upper)]
        if zeta_min is not None:
            checks += [("zeta", zeta, per_joint(zeta_min, None))]
    checks.sort(key=lambda c: ("Kp", "Kd", "omega", "zeta").index(c[0]))
    hits = []
    for name, values, bounds in checks:
        for j, (v, (lo, hi, r_lo, r_hi)) in enumerate(zip(values, bounds)):
            span = (hi - lo) if hi is not None else abs(lo)
            for side, bound, reason in (("lower", lo, r_lo), ("upper", hi, r_hi)):
                if bound is None:
                    continue
                tol = rtol * (abs(bound) if bound else span)
                if abs(v - bound) <= tol:
                    hits.append(GainOnBound(name, j + 1, side, float(v), float(bound), reason))
                    break
    return tuple(hits)


def stability_caps(model, trajectory, controller, control_rate, t, plants=None) -> np.ndarray:
    """Per joint, the largest Kd the search may use: `STABILITY_MARGIN` of the discrete-time bound.

    One joint's sampled loop is stable only for ``Kd Ts g < 2`` (see
    `rrr_sym.control.stability`), ``g`` the joint's diagonal entry of the loop gain
    ``G`` (`rrr_sym.control.stability.loop_gain`: ``M^-1``, or ``M^-1 M^`` for
    ``ctc``), so the cap is ``STABILITY_MARGIN * 2 / (Ts max g)``, the
    maximum over the reference samples ``t`` and every plant.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model.
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : {"ctc", "pdg", "pid", "adaptive"}
    control_rate : float
        The controller rate (Hz).
    t : ndarray, shape (N,)
        The reference times to look at (s).
    plants : sequence of rrr_sym.Model, optional
        The simulated arms (default: the model itself).

    Returns
    -------
    ndarray, shape (n,)
        In the units of Kd; inf for a joint whose ``g`` is never positive.
    """
    q = np.atleast_2d(np.asarray(trajectory.evaluate(np.asarray(t, dtype=float))[0], dtype=float))
    worst = np.zeros(model.n)
    for plant in plants or (model,):
        g = np.diagonal(loop_gain(plant, model, controller, q), axis1=1, axis2=2)
        worst = np.maximum(worst, np.nanmax(np.where(np.isfinite(g), g, 0.0), axis=0))
    with np.errstate(divide="ignore"):
        return np.where(worst > 0, STABILITY_MARGIN * 2.0 * control_rate / np.where(worst > 0, worst, 1.0), np.inf)


def unstable_initial_gains(model, trajectory, controller, initial, control_rate, duration, plants=None) -> list:
    """`rrr_sym.control.stability.check_gains` of the initial gains for every plant: the findings, first plant first.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model.
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : {"ctc", "pdg", "pid", "adaptive"}
    initial : rrr_sym.control.Gains
    control_rate, duration : float
        Hz and s.
    plants : sequence of rrr_sym.Model, optional
        The simulated arms (default: the model itself).

    Returns
    -------
    list of rrr_sym.control.stability.StabilityFinding
        Empty when the sampled loop is stable along the reference for every plant; one plant's findings otherwise.
    """
    if controller in REGRESSOR_CONTROLLERS:  # the check's linearisation is of ctc, pdg and pid
        return []
    for plant in plants or (model,):
        findings = check_gains(plant, model, trajectory, controller, initial, control_rate, duration=duration)
        if findings:
            return list(findings)
    return []
