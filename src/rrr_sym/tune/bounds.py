"""The search box of the gains: bounds, the discrete-time stability caps, the damping floor, and the check of
the initial gains.

`stability_caps` gives each joint's largest Kd (`STABILITY_MARGIN` of its
sampled loop's bound), `damping_floors` the least ``Kd / (2 sqrt(Kp))`` of
each joint under a damping floor and `damping_ratios` the damping of given
gains, `unstable_initial_gains` checks a start with
`rrr_sym.control.stability.check_gains`, and `gains_on_bounds` reports the tuned
gains that ended on a bound (within `BOUND_RTOL`); see `rrr_sym.tune`.

The damping ratio of a joint is that of its linearised error dynamics with
the other joints' coupling left out::

    e'' + g Kd e' + g Kp e = 0,    zeta = g Kd / (2 sqrt(g Kp)) = Kd sqrt(g) / (2 sqrt(Kp))

``g`` the joint's diagonal entry of the loop gain ``G``
(`rrr_sym.control.stability.loop_gain`: ``M^-1 M^`` for ``ctc``, 1 with an
exact model, whose gains act on accelerations; ``M^-1`` for ``pdg`` and
``pid``, whose gains are torques), taken at its smallest along the reference
over every scenario's plant: the least damped the joint gets.  ``pid``'s is
that of its PD part (``Ki`` held).  ``adaptive`` (``Kp = Kd Lambda``, ``s = ed
+ Lambda e``) has ``e'' + (Lambda + g Kd) e' + g Kd Lambda e = 0``, real poles
``-Lambda`` and ``-g Kd``: ``zeta >= 1`` for every gain, so it needs no floor.
"""
from __future__ import annotations

import numpy as np

from ..control import REGRESSOR_CONTROLLERS
from ..control.stability import check_gains, loop_gain
from .result import GainOnBound

__all__ = ["BOUND_RTOL", "STABILITY_MARGIN", "ZETA_MIN", "gains_on_bounds", "stability_caps", "damping_floors",
           "damping_ratios", "diagonal_loop_gains", "least_loop_gains", "unstable_initial_gains"]

#: A tuned gain within this fraction of a bound (of the bound's magnitude, or of the range for a bound of 0)
#: ended on it: IPOPT's interior point stops a relative 1e-8 or so inside an active bound.
BOUND_RTOL = 1e-3

#: The search keeps Kd and Kp this fraction inside their discrete-time stability bounds (see `rrr_sym.tune`).
STABILITY_MARGIN = 0.5

#: The default damping floor: every joint's damping ratio (see the module docstring) at least this.
ZETA_MIN = 0.5


def gains_on_bounds(Kp, Kd, kp_bounds, kd_bounds, parametrization="gains", zeta_min=None,
                    rtol=BOUND_RTOL, kd_caps=None, Ts=None, loop_gains=None) -> tuple:
    """Every gain within ``rtol`` of a bound of `GainProblem`'s, once, in the terms the NLP bounds it.

    ``gains``: Kp against ``kp_bounds``, Kd against ``kd_bounds``, with
    ``zeta_min`` the damping ratio ``zeta = Kd sqrt(g) / (2 sqrt(Kp))`` (see
    the module docstring; ``g`` from ``loop_gains``, 1 without) against it.
    ``natural``: ``omega = sqrt(Kp)`` against ``sqrt(kp_bounds)`` (Kp is
    not reported again), ``zeta`` against ``[zeta_min, 5]`` (its lower
    bound ``0.05`` without ``zeta_min``, its upper one on ``Kd / (2
    sqrt(Kp))``) and Kd against ``kd_bounds`` (constraints there).  With
    ``kd_caps``, Kd's upper bound is ``min(kd_bounds[1], kd_caps[j])``,
    reported with reason ``stability`` where the cap is the smaller; with
    ``Ts``, Kp on ``STABILITY_MARGIN 2 Kd / Ts`` (below ``kp_bounds[1]``) is too.

    Parameters
    ----------
    Kp, Kd : array_like, shape (n,)
        The tuned gains.
    kp_bounds, kd_bounds : (float, float)
        ``(lower, upper)``.
    parametrization : {"gains", "natural"}
    zeta_min : float, optional
        The damping floor (None or 0: none).
    rtol : float
        Tolerance, relative to the bound (to the range for a bound of 0).
    kd_caps : array_like, shape (n,), optional
        The stability caps on Kd (`stability_caps`).
    Ts : float, optional
        The controller period (s), for the stability constraint on Kp.
    loop_gains : array_like, shape (n,), optional
        Per joint, the ``g`` of its damping ratio (`damping_floors`' ``least``); default 1.

    Returns
    -------
    tuple of GainOnBound
        In the order Kp, Kd, omega, zeta, and by joint within each.
    """
    Kp, Kd = np.asarray(Kp, dtype=float).ravel(), np.asarray(Kd, dtype=float).ravel()
    n = Kp.size
    omega = np.sqrt(Kp)
    scale = np.ones(n) if loop_gains is None else np.sqrt(np.asarray(loop_gains, dtype=float).ravel())
    zeta = Kd / (2 * np.where(omega > 0, omega, np.inf))       # the NLP's variable: Kd / (2 sqrt(Kp))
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
    floored = bool(zeta_min)
    # the damping ratio against the floor (as the physical ratio), and the natural variable against its upper bound
    damping = [(zeta_min, None, "bounds", "bounds")] * n
    if parametrization == "natural":
        omega_bounds = [(np.sqrt(lo), np.sqrt(hi), r_lo, r_hi) for lo, hi, r_lo, r_hi in kp_upper]
        checks = [("Kd", Kd, kd_upper), ("omega", omega, omega_bounds)]
        if floored:
            checks += [("zeta", zeta * scale, damping), ("zeta", zeta, per_joint(None, 5.0))]
        else:
            checks += [("zeta", zeta, per_joint(0.05, 5.0))]
    else:
        checks = [("Kp", Kp, kp_upper), ("Kd", Kd, kd_upper)]
        if floored:
            checks += [("zeta", zeta * scale, damping)]
    checks.sort(key=lambda c: ("Kp", "Kd", "omega", "zeta").index(c[0]))
    hits = []
    for name, values, bounds in checks:
        for j, (v, (lo, hi, r_lo, r_hi)) in enumerate(zip(values, bounds)):
            span = (hi - lo) if hi is not None and lo is not None else abs(lo if lo is not None else hi)
            for side, bound, reason in (("lower", lo, r_lo), ("upper", hi, r_hi)):
                if bound is None:
                    continue
                tol = rtol * (abs(bound) if bound else span)
                if abs(v - bound) <= tol:
                    hits.append(GainOnBound(name, j + 1, side, float(v), float(bound), reason))
                    break
    return tuple(hits)


def diagonal_loop_gains(model, trajectory, controller, t, plants=None) -> np.ndarray:
    """The diagonal of the linearised loop's gain ``G`` (`rrr_sym.control.stability.loop_gain`) along the
    reference, for every plant: what the stability caps and the damping ratios are of.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model.
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : {"ctc", "pdg", "pid", "adaptive"}
    t : ndarray, shape (N,)
        The reference times to look at (s).
    plants : sequence of rrr_sym.Model, optional
        The simulated arms (default: the model itself).

    Returns
    -------
    ndarray, shape (P N, n)
        ``G_jj`` plant by plant; NaN where a mass matrix is singular.
    """
    q = np.atleast_2d(np.asarray(trajectory.evaluate(np.asarray(t, dtype=float))[0], dtype=float))
    return np.concatenate([np.diagonal(loop_gain(plant, model, controller, q), axis1=1, axis2=2)
                           for plant in plants or (model,)])


def stability_caps(model, trajectory, controller, control_rate, t, plants=None) -> np.ndarray:
    """Per joint, the largest Kd the search may use: `STABILITY_MARGIN` of the discrete-time bound.

    One joint's sampled loop is stable only for ``Kd Ts g < 2`` (see
    `rrr_sym.control.stability`), ``g`` the joint's diagonal entry of the loop gain
    ``G`` (`diagonal_loop_gains`: ``M^-1``, or ``M^-1 M^`` for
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
    g = diagonal_loop_gains(model, trajectory, controller, t, plants)
    worst = np.maximum(0.0, np.nanmax(np.where(np.isfinite(g), g, 0.0), axis=0))
    with np.errstate(divide="ignore"):
        return np.where(worst > 0, STABILITY_MARGIN * 2.0 * control_rate / np.where(worst > 0, worst, 1.0), np.inf)


def least_loop_gains(g) -> np.ndarray:
    """Per joint, the smallest positive finite entry of `diagonal_loop_gains`' ``g`` (1 where there is none)."""
    g = np.where(np.isfinite(g) & (g > 0), g, np.inf)
    least = g.min(axis=0)
    return np.where(np.isfinite(least), least, 1.0)


def damping_floors(controller, zeta_min, g) -> np.ndarray:
    """Per joint, the least ``Kd / (2 sqrt(Kp))`` under the damping floor ``zeta >= zeta_min``.

    ``zeta = Kd sqrt(g) / (2 sqrt(Kp))`` (the module docstring) at the
    smallest ``g``, so the floor is ``Kd >= 2 (zeta_min / sqrt(g_min))
    sqrt(Kp)``; 0 with no floor (``zeta_min`` 0) and for ``adaptive``, whose
    damping ratio is at least 1 for every gain.

    Parameters
    ----------
    controller : {"ctc", "pdg", "pid", "adaptive"}
    zeta_min : float
        >= 0.
    g : ndarray, shape (N, n)
        `diagonal_loop_gains`.

    Returns
    -------
    ndarray, shape (n,)
    """
    least = least_loop_gains(g)
    if not zeta_min or controller in REGRESSOR_CONTROLLERS:
        return np.zeros(least.size)
    return zeta_min / np.sqrt(least)


def damping_ratios(controller, Kp, Kd, g) -> np.ndarray:
    """Per joint, the damping ratio of gains ``Kp, Kd`` at its least damped sample (the module docstring).

    Parameters
    ----------
    controller : {"ctc", "pdg", "pid", "adaptive"}
    Kp, Kd : array_like, shape (n,)
    g : ndarray, shape (N, n)
        `diagonal_loop_gains`.

    Returns
    -------
    ndarray, shape (n,)
        inf for a joint with Kp = 0.
    """
    Kp, Kd = np.asarray(Kp, dtype=float).ravel(), np.asarray(Kd, dtype=float).ravel()
    g = np.where(np.isfinite(g) & (g > 0), g, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        if controller in REGRESSOR_CONTROLLERS:    # e'' + (Lambda + g Kd) e' + g Kd Lambda e = 0
            lam = np.where(Kd > 0, Kp / np.where(Kd > 0, Kd, 1.0), 0.0)
            zeta = (lam + g * Kd) / (2 * np.sqrt(g * Kd * lam))
        else:
            zeta = Kd * np.sqrt(g) / (2 * np.sqrt(Kp))
    zeta = np.where(np.isnan(zeta), np.inf, zeta)
    return zeta.min(axis=0)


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
