"""The built-in control laws on CasADi expressions, the checks of their gains, and the model terms they use.

What each law computes is in the `rrr_sym.control` docstring; `CONTROLLER_NAMES` is the one table of the
built-in controllers and what they are called.
"""
from __future__ import annotations

from typing import NamedTuple

import casadi
import numpy as np

from .._core import validate
from ..errors import InputError
from ..model.folded import folded_functions

__all__ = ["ControllerName", "CONTROLLER_NAMES", "CONTROLLERS", "REGRESSOR_CONTROLLERS", "INTEGRAL_CONTROLLERS",
           "CONTROL_TERMS", "control_law", "sliding_variables", "saturation", "adapt_parameters", "regressor_law",
           "integrate_error", "check_integral", "check_sliding_gains", "controller_terms"]

#: The model terms of the laws other than ``adaptive`` and ``smc`` (`controller_terms`).
CONTROL_TERMS = ("mass_matrix", "nonlinear_effects", "gravity")


class ControllerName(NamedTuple):
    """What a built-in controller is called, in words.

    Attributes
    ----------
    title : str
        In figure titles (``"PD + gravity compensation"``).
    short : str
        In output lines and messages (``"PD + gravity"``).
    """

    title: str
    short: str


#: The built-in controllers and what they are called, in the order they are listed: the one table of them, which
#: `CONTROLLERS`, the figures' titles and the command lines' output lines read.
CONTROLLER_NAMES = {"ctc": ControllerName("computed torque", "computed torque"),
                    "pdg": ControllerName("PD + gravity compensation", "PD + gravity"),
                    "pid": ControllerName("PID", "PID"),
                    "adaptive": ControllerName("adaptive computed torque", "adaptive computed torque"),
                    "smc": ControllerName("sliding mode", "sliding mode")}

#: The built-in controllers by name.
CONTROLLERS = tuple(CONTROLLER_NAMES)

#: The built-in controllers written on the Slotine-Li regressor (``Lambda = Kp / Kd``, the sliding variable s).
REGRESSOR_CONTROLLERS = ("adaptive", "smc")

#: The built-in controllers with an integral term (``Ki z``).
INTEGRAL_CONTROLLERS = ("ctc", "pid")


def control_law(controller: str, functions: dict, q, qd, ref, z, gains, pi=None, switching=None):
    """The unsaturated torque of a built-in controller, on CasADi expressions.

    Parameters
    ----------
    controller : {"ctc", "pdg", "pid", "adaptive", "smc"}
        Which control law.
    functions : dict
        The controller model's terms by name, as callables on CasADi
        expressions: ``mass_matrix(q)``, ``nonlinear_effects(q, qd)``,
        ``gravity(q)``, and for ``adaptive`` and ``smc``
        ``regressor_sl(q, qd, qr_d, qr_dd)`` (their parameters already bound,
        or folded in).
    q, qd : casadi column vectors (n x 1)
        The measured state.
    ref : tuple of three casadi column vectors
        ``(q_d, qd_d, qdd_d)``.
    z : casadi column vector
        The integral of the error (used by ``pid`` and ``ctc``; see `integrate_error`).
    gains : tuple ``(Kp, Kd, Ki)`` of column vectors
        The gains as CasADi expressions (symbols, so one compiled loop serves any gains).
    pi : casadi column vector (14 n x 1), optional
        The parameter estimate ``pi^`` of ``adaptive`` and ``smc`` (required by them).
    switching : tuple ``(K, phi)`` of column vectors, optional
        The reaching gain and the boundary layer of ``smc`` (its
        ``-K sat(s / phi)``); None leaves that term out (the feedforward).

    Returns
    -------
    tau : casadi column vector (n x 1)

    Raises
    ------
    ValueError
        An unknown controller, or ``adaptive``/``smc`` without ``pi``.
    """
    if not isinstance(controller, str) or controller not in CONTROLLERS:
        raise InputError(f"control_law: controller: unknown controller {validate.describe(controller)}: "
                         f"expected one of {', '.join(CONTROLLERS)}")
    q_d, qd_d, qdd_d = ref
    Kp, Kd, Ki = gains
    e, ed = q_d - q, qd_d - qd
    if controller == "ctc":
        v = qdd_d + Kd * ed + Kp * e + Ki * z
        return casadi.mtimes(functions["mass_matrix"](q), v) + functions["nonlinear_effects"](q, qd)
    if controller == "pdg":
        return Kp * e + Kd * ed + functions["gravity"](q)
    if controller in REGRESSOR_CONTROLLERS:
        if pi is None:
            raise InputError(f"control_law: pi: {controller} needs the parameter estimate pi (14 n x 1)")
        s, qr_d, qr_dd = sliding_variables(q, qd, ref, Kp, Kd)
        tau = casadi.mtimes(functions["regressor_sl"](q, qd, qr_d, qr_dd), pi) - Kd * s
        if switching is not None:
            K, phi = switching
            tau = tau - K * saturation(s / phi)
        return tau
    return Kp * e + Kd * ed + Ki * z  # pid


def sliding_variables(q, qd, ref, Kp, Kd):
    """The sliding variable and the reference velocity and acceleration of ``adaptive`` and ``smc``.

    With ``e = q_d - q``, ``ed = qd_d - qd`` and ``Lambda = Kp / Kd`` per
    joint (0 where ``Kd = 0``): ``qr_d = qd_d + Lambda e``,
    ``qr_dd = qdd_d + Lambda ed`` and ``s = qd - qr_d``.

    Parameters
    ----------
    q, qd : casadi column vectors (n x 1)
        The measured state.
    ref : tuple of three casadi column vectors
        ``(q_d, qd_d, qdd_d)``.
    Kp, Kd : casadi column vectors (n x 1)
        The gains.

    Returns
    -------
    s, qr_d, qr_dd : casadi column vectors (n x 1)
    """
    q_d, qd_d, qdd_d = ref
    positive = Kd > 0
    lam = casadi.if_else(positive, Kp / casadi.if_else(positive, Kd, 1), 0)
    qr_d = qd_d + lam * (q_d - q)
    qr_dd = qdd_d + lam * (qd_d - qd)
    return qd - qr_d, qr_d, qr_dd


def saturation(x):
    """``sat(x) = min(max(x, -1), 1)``, elementwise, on CasADi expressions.

    Parameters
    ----------
    x : casadi expression

    Returns
    -------
    casadi expression, the shape of ``x``
    """
    return casadi.fmin(casadi.fmax(x, -1), 1)


def adapt_parameters(pi_adapted, Y_sl, s, columns, gamma, Ts, lo, hi):
    """The next estimate of the adapted parameters: the adaptation law by the rectangle rule, projected.

    ``pi_a,k+1 = min(max(pi_a,k - Ts Gamma Y_sl[:, columns]^T s, lo), hi)``,
    the adaptation law ``pi^' = -Gamma Y_sl^T s`` of Slotine and Li over one
    controller period, then the projection onto the box ``[lo, hi]`` (the
    nearest point of the box in the metric of ``Gamma^-1``, for a diagonal
    ``Gamma``: the projection keeps ``V`` non-increasing).

    Parameters
    ----------
    pi_adapted : casadi column vector (m x 1)
        The adapted entries of ``pi^`` at this sample.
    Y_sl : casadi matrix (n x 14 n)
        The Slotine-Li regressor at this sample.
    s : casadi column vector (n x 1)
        The sliding variable at this sample (`sliding_variables`).
    columns : sequence of int
        The m adapted entries of ``pi`` (indices into it).
    gamma : casadi column vector (m x 1)
        The diagonal of ``Gamma``.
    Ts : float
        The controller period (s).
    lo, hi : array_like, shape (m,)
        The bounds (``-inf``/``inf`` for none).

    Returns
    -------
    casadi column vector (m x 1)
    """
    step = pi_adapted - Ts * gamma * casadi.mtimes(Y_sl[:, list(columns)].T, s)
    return casadi.fmin(casadi.fmax(step, casadi.DM(lo)), casadi.DM(hi))


def regressor_law(controller: str, functions: dict, q, qd, ref, gains, pi0, adapted=None, switching=None,
                  Ts=None):
    """The torque, the feedforward and the next estimate of ``adaptive`` or ``smc``, on CasADi expressions.

    One formula for the compiled loop and the Python loop.

    Parameters
    ----------
    controller : {"adaptive", "smc"}
    functions : dict
        As `control_law` (``regressor_sl`` is used).
    q, qd : casadi column vectors (n x 1)
        The measured state.
    ref : tuple of three casadi column vectors
        ``(q_d, qd_d, qdd_d)``.
    gains : tuple ``(Kp, Kd, Ki)`` of column vectors
    pi0 : casadi column vector (14 n x 1)
        The controller model's parameters (the entries not adapted).
    adapted : dict, optional
        For ``adaptive``: ``pi`` (the m adapted entries now, a column), and
        ``columns``, ``gamma``, ``lo``, ``hi`` as `Adaptation.resolve` gives them.
    switching : tuple ``(K, phi)``, optional
        For ``smc``.
    Ts : float, optional
        The controller period (s), for ``adaptive``.

    Returns
    -------
    demand, feedforward : casadi column vectors (n x 1)
        The torque, and the torque with zero gains (``Y_sl(q, qd, qd_d, qdd_d) pi^``).
    pi_next : casadi column vector (m x 1) or None
        The adapted entries at the next sample (`adapt_parameters`); None for ``smc``.
    """
    pi = pi0
    if adapted is not None:
        where = {k: j for j, k in enumerate(adapted["columns"])}
        pi = casadi.vertcat(*[adapted["pi"][where[k]] if k in where else pi0[k] for k in range(pi0.shape[0])])
    n = q.shape[0]
    zero = casadi.DM.zeros(n)
    demand = control_law(controller, functions, q, qd, ref, None, gains, pi=pi, switching=switching)
    feedforward = control_law(controller, functions, q, qd, ref, None, (zero, zero, zero), pi=pi)
    outputs = [demand, feedforward]
    if adapted is not None:
        s, qr_d, qr_dd = sliding_variables(q, qd, ref, gains[0], gains[1])
        Y = functions["regressor_sl"](q, qd, qr_d, qr_dd)
        outputs.append(adapt_parameters(adapted["pi"], Y, s, adapted["columns"], adapted["gamma"], Ts,
                                        adapted["lo"], adapted["hi"]))
    if isinstance(demand, casadi.SX):
        # the torque and the adaptation build the regressor over the same arguments: share it, which changes
        # no operation, only how often it is done (a third fewer instructions per period)
        sizes = np.cumsum([0] + [v.shape[0] for v in outputs]).tolist()
        outputs = casadi.vertsplit(casadi.cse(casadi.vertcat(*outputs)), sizes)
    return outputs[0], outputs[1], outputs[2] if adapted is not None else None


def integrate_error(z, e, demand, tau, Ts):
    """The next integral of the error, with conditional integration (anti-windup).

    ``z + Ts e`` for the joints that are not saturated (``tau == demand``)
    or whose error pulls out of saturation (``sign(e) != sign(demand)``);
    ``z`` unchanged for the others.  One formula for both loops, on NumPy
    arrays or CasADi expressions.

    Parameters
    ----------
    z, e, demand, tau : ndarray, shape (n,), or casadi column vectors (n x 1)
        The integral so far, the measured error ``q_d - q_m``, the torque
        demanded and the torque applied (saturated) at this sample.
    Ts : float
        The controller period (s).

    Returns
    -------
    ndarray, shape (n,), or casadi column vector
    """
    if isinstance(z, (casadi.SX, casadi.MX, casadi.DM)):
        free = casadi.logic_or(demand == tau, casadi.sign(e) != casadi.sign(demand))
    else:
        free = (demand == tau) | (np.sign(e) != np.sign(demand))
    return z + Ts * e * free


def check_integral(controller, Ki, where: str = "Ki") -> None:
    """Refuse a nonzero integral gain for a controller without an integral term (``pdg``).

    Parameters
    ----------
    controller : str or callable
        The controller (a callable, a controller of the user's own, is not checked).
    Ki : array_like, shape (n,)
        The integral gains.
    where : str
        What to call ``Ki`` in the message.

    Raises
    ------
    ValueError
        ``controller`` is ``"pdg"`` and some ``Ki`` is not 0.
    """
    if isinstance(controller, str) and controller not in INTEGRAL_CONTROLLERS:
        Ki = np.asarray(Ki, dtype=float)
        if np.any(Ki != 0):
            j = int(np.flatnonzero(Ki)[0])
            raise InputError(f"{where}: {controller} has no integral term, so Ki must be 0 (got {Ki[j]:g} for joint "
                             f"{j + 1}); for integral action use {' or '.join(INTEGRAL_CONTROLLERS[::-1])}")


def check_sliding_gains(controller, gains, where: str = "gains") -> None:
    """Refuse ``Kd = 0`` where ``Kp > 0`` for ``adaptive`` and ``smc`` (``Lambda = Kp / Kd``).

    Parameters
    ----------
    controller : str or callable
        The controller (others are not checked).
    gains : Gains
    where : str
        What to call the gains in the message.

    Raises
    ------
    ValueError
        ``Kd_j = 0 < Kp_j`` for some joint j.
    """
    if isinstance(controller, str) and controller in REGRESSOR_CONTROLLERS:
        bad = np.flatnonzero((gains.Kd == 0) & (gains.Kp > 0))
        if bad.size:
            j = int(bad[0])
            raise InputError(f"{where}: Kd: {controller} uses Lambda = Kp / Kd, so Kd must be > 0 where Kp > 0 "
                             f"(joint {j + 1}: Kp {gains.Kp[j]:g}, Kd 0)")


def controller_terms(model, fold: bool = True, p=None) -> dict:
    """The model terms `control_law` uses, as callables on CasADi expressions.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model of the arm.
    fold : bool
        Fold the model's parameter values into the expressions (see
        `rrr_sym.Model.specialize`); otherwise each term is called with ``p``.
    p : casadi expression, shape (P, 1), optional
        The parameters when not folded; default the model's values.

    Returns
    -------
    dict
        ``{"mass_matrix": f(q), "nonlinear_effects": f(q, qd), "gravity": f(q),
        "regressor_sl": f(q, qd, qr_d, qr_dd)}``.
    """
    if not isinstance(fold, bool):
        raise InputError(f"controller_terms: fold: expected True or False, got {validate.describe(fold)}")
    bound = casadi.DM(model.params) if fold or p is None else p
    # the regressor depends on the parameters through gravity only: bound as they are, also when folded
    regressor = {"regressor_sl": lambda *args: model.casadi("regressor_sl")(*args, bound)}
    if fold:
        folded = folded_functions(model)
        return {name: folded[name] for name in CONTROL_TERMS} | regressor
    return {name: (lambda f: lambda *args: f(*args, bound))(model.casadi(name)) for name in CONTROL_TERMS} | regressor
