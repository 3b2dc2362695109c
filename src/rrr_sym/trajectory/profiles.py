"""The normalised profiles s(t) from 0 to 1, each written once over a NumPy or a CasADi namespace.

Each profile is written once against the few operations of `NUMPY` and
`CASADI`, so the NumPy evaluation and the CasADi expression cannot drift apart
(the Robotics Toolbox writes ``quintic_func`` once in the same spirit).  NumPy
works on ``u`` of shape (N, 1), CasADi on a 1 x 1 expression.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import casadi
import numpy as np

__all__ = ["PROFILES", "NUMPY", "CASADI", "QUINTIC_PEAKS", "CUBIC_PEAKS", "LSPB_PEAKS", "PEAKS", "quintic_profile",
           "cubic_profile", "lspb_profile", "named_profile"]

#: The point-to-point profiles `rrr_sym.trajectory.point_to_point` knows.
PROFILES = ("quintic", "cubic", "trapezoidal")

#: The operations a profile uses, for NumPy arrays.
NUMPY = SimpleNamespace(
    where=np.where,
    both=np.logical_and,
    clip=np.clip,
)
#: The operations a profile uses, for CasADi expressions.
CASADI = SimpleNamespace(
    where=casadi.if_else,
    both=casadi.logic_and,
    clip=lambda x, lo, hi: casadi.fmin(casadi.fmax(x, lo), hi),
)

# Peak |ds/dtau| and |d2s/dtau2| of each fixed-shape normalised profile on
# tau in [0, 1]: a joint moving D in T peaks at k_v |D| / T and k_a |D| / T^2.
#: (k_v, k_a) of the quintic.
QUINTIC_PEAKS = (15.0 / 8.0, 10.0 / math.sqrt(3.0))
#: (k_v, k_a) of the cubic.
CUBIC_PEAKS = (1.5, 6.0)
#: (k_v, k_a) of the LSPB with a duration: cruise at 1.5x the mean velocity, blends of T/3.
LSPB_PEAKS = (1.5, 4.5)
#: (k_v, k_a) of each profile of `PROFILES` (the LSPB with a duration).
PEAKS = {"quintic": QUINTIC_PEAKS, "cubic": CUBIC_PEAKS, "trapezoidal": LSPB_PEAKS}


def quintic_profile(ops, u, T):
    """s, ds/dt, d2s/dt2 of ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``, tau = u / T clamped to [0, 1].

    Parameters
    ----------
    ops : types.SimpleNamespace
        `NUMPY` or `CASADI`.
    u : ndarray, shape (N, 1), or casadi.SX or casadi.MX, shape (1, 1)
        Time since the start (s).
    T : float
        Duration (s), > 0.

    Returns
    -------
    s, sd, sdd : of the type and shape of ``u``
    """
    tau = ops.clip(u / T, 0.0, 1.0)
    # At the clamped ends every derivative of this s vanishes: the hold needs no branch.
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    sd = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
    sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
    return s, sd, sdd


def cubic_profile(ops, u, T):
    """s, ds/dt, d2s/dt2 of ``s(tau) = 3 tau^2 - 2 tau^3``; the acceleration is 0 only outside [0, T].

    Parameters
    ----------
    ops : types.SimpleNamespace
        `NUMPY` or `CASADI`.
    u : ndarray, shape (N, 1), or casadi.SX or casadi.MX, shape (1, 1)
        Time since the start (s).
    T : float
        Duration (s), > 0.

    Returns
    -------
    s, sd, sdd : of the type and shape of ``u``
    """
    tau = ops.clip(u / T, 0.0, 1.0)
    inside = ops.both(u >= 0.0, u <= T)
    s = tau**2 * (3.0 - 2.0 * tau)
    sd = 6.0 * tau * (1.0 - tau) / T
    sdd = ops.where(inside, (6.0 - 12.0 * tau) / (T * T), 0.0)
    return s, sd, sdd


def lspb_profile(ops, u, T, tb, v, a):
    """s, ds/dt, d2s/dt2 of the LSPB: +a for tb, cruise at v, -a for tb.

    Parameters
    ----------
    ops : types.SimpleNamespace
        `NUMPY` or `CASADI`.
    u : ndarray, shape (N, 1), or casadi.SX or casadi.MX, shape (1, 1)
        Time since the start (s).
    T : float
        Duration (s).
    tb : float
        Blend time (s).
    v : float
        Cruise rate of s (1/s).
    a : float
        Acceleration of s in the first blend (1/s^2).

    Returns
    -------
    s, sd, sdd : of the type and shape of ``u``
    """
    uc = ops.clip(u, 0.0, T)
    r = T - uc
    rising, falling = uc < tb, uc > T - tb
    s = ops.where(rising, 0.5 * a * uc**2, ops.where(falling, 1.0 - 0.5 * a * r**2, v * (uc - 0.5 * tb)))
    sd = ops.where(rising, a * uc, ops.where(falling, a * r, v))
    inside = ops.both(u >= 0.0, u <= T)
    sdd = ops.where(inside, ops.where(rising, a, ops.where(falling, -a, 0.0)), 0.0)
    return s, sd, sdd


def named_profile(ops, u, profile: str, T: float):
    """s, ds/dt, d2s/dt2 of the named profile over the duration T > 0 (the trapezoid of `Trapezoidal`).

    Parameters
    ----------
    ops : types.SimpleNamespace
        `NUMPY` or `CASADI`.
    u : ndarray, shape (N, 1), or casadi.SX or casadi.MX, shape (1, 1)
        Time since the start (s).
    profile : {"quintic", "cubic", "trapezoidal"}
        The profile; the trapezoid cruises at 1.5x the mean rate with blends of T/3.
    T : float
        Duration (s), > 0.

    Returns
    -------
    s, sd, sdd : of the type and shape of ``u``
    """
    if profile == "quintic":
        return quintic_profile(ops, u, T)
    if profile == "cubic":
        return cubic_profile(ops, u, T)
    v, tb = 1.5 / T, T / 3.0
    return lspb_profile(ops, u, T, tb, v, v / tb)
