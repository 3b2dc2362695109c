"""Joint-space controllers: computed torque (with integral action), PD with gravity compensation, PID.

The built-in control laws are written once, on CasADi expressions, so the
compiled closed loop (`rrr_sym.simulate`) and the plain Python loop evaluate
the same arithmetic.  With ``e = q_d - q`` and ``ed = qd_d - qd``:

* ``ctc``: ``tau = M^(q) (qdd_d + Kd ed + Kp e + Ki z) + h^(q, qd)``, with
  ``h^ = C^ qd + G^ + F^``, the hatted terms from the controller's own
  parameter set (its model of the arm); ``Ki = 0`` (the default) is plain
  computed torque, and ``Ki > 0`` removes the steady offset a model error
  leaves (a payload the model does not know about);
* ``pdg``: ``tau = Kp e + Kd ed + G^(q)``; it has no integral term, and a
  nonzero ``Ki`` with it is refused (`check_integral`);
* ``pid``: ``tau = Kp e + Kd ed + Ki z``.

``z`` is the integral of ``e`` (the rectangle rule at the controller rate:
``z_{k+1} = z_k + Ts e_k``, ``z_0 = 0``), for ``pid`` and ``ctc`` alike, and
it stops integrating a joint while that joint's torque is saturated in the
direction of its error (conditional integration, the anti-windup):
``z_{k+1} = z_k + Ts e_k`` unless ``tau_k != demand_k`` and
``sign(e_k) = sign(demand_k)`` (`integrate_error`).

Gains are per joint.  A controller of a user's own is any callable
``controller(t, q, qd, q_d, qd_d, qdd_d) -> tau`` (see `simulate`, which then
runs the Python loop).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi
import numpy as np

from . import _inputs

__all__ = ["CONTROLLERS", "INTEGRAL_CONTROLLERS", "GAIN_MAX", "DEFAULT_GAINS", "Gains", "control_law", "controller_terms", "check_integral",
           "integrate_error", "scaled_inertia", "critically_damped"]

CONTROL_TERMS = ("mass_matrix", "nonlinear_effects", "gravity")

CONTROLLERS = ("ctc", "pdg", "pid")

#: The built-in controllers with an integral term (``Ki z``).
INTEGRAL_CONTROLLERS = ("ctc", "pid")

#: Largest gain (and gain bound) a task or a tuning may use: far beyond any gain a sampled loop can use, and
#: finite in every product the tuner's cost forms (a gain of 1e308 overflows it).
GAIN_MAX = 1.0e9

#: The default gains (Kp, Kd) by controller, for the command lines and the tuner's start: 400/40 is stable at
#: 1 kHz for computed torque (a double integrator), but not for PD + gravity or PID on the seed arm
#: (Kd Ts (M^-1)_33 reaches 8.8 > 2); 100/8 is.
DEFAULT_GAINS = {"ctc": (400.0, 40.0), "pdg": (100.0, 8.0), "pid": (100.0, 8.0)}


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
        kp = _inputs.reals(self.Kp, "Gains: Kp", "one gain per joint, shape (n,)")
        if kp.ndim > 1 or kp.size == 0:
            raise ValueError(f"Gains: Kp: expected one gain per joint, shape (n,) with n >= 1, got shape {kp.shape}")
        n = kp.size
        for name in ("Kp", "Kd", "Ki"):
            value = getattr(self, name)
            value = 0.0 if value is None else value
            # a copy, so that freezing it never freezes the caller's array
            value = np.array(_inputs.vector(value, n, f"Gains: {name}", broadcast=True, lo=0.0))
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
        n = _inputs.integer(n, "Gains.for_joints: n", lo=1)
        return cls(*(_inputs.vector(v, n, f"Gains.for_joints: {name}", broadcast=True, lo=0.0)
                     for name, v in (("Kp", Kp), ("Kd", Kd), ("Ki", Ki))))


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
    omega = _inputs.number(omega, "critically_damped: omega", lo=0.0, lo_open=True, unit="rad/s")
    return Gains.for_joints(n, omega**2, 2.0 * omega)


def control_law(controller: str, functions: dict, q, qd, ref, z, gains):
    """The unsaturated torque of a built-in controller, on CasADi expressions.

    Parameters
    ----------
    controller : {"ctc", "pdg", "pid"}
        Which control law.
    functions : dict
        The controller model's terms by name, as callables on CasADi
        expressions: ``mass_matrix(q)``, ``nonlinear_effects(q, qd)``,
        ``gravity(q)`` (its parameters already bound, or folded in).
    q, qd : casadi column vectors (n x 1)
        The measured state.
    ref : tuple of three casadi column vectors
        ``(q_d, qd_d, qdd_d)``.
    z : casadi column vector
        The integral of the error (used by ``pid`` and ``ctc``; see `integrate_error`).
    gains : tuple ``(Kp, Kd, Ki)`` of column vectors
        The gains as CasADi expressions (symbols, so one compiled loop serves any gains).

    Returns
    -------
    tau : casadi column vector (n x 1)

    Raises
    ------
    ValueError
        An unknown controller.
    """
    if not isinstance(controller, str) or controller not in CONTROLLERS:
        raise ValueError(f"control_law: controller: unknown controller {_inputs.describe(controller)}: "
                         f"expected one of {', '.join(CONTROLLERS)}")
    q_d, qd_d, qdd_d = ref
    Kp, Kd, Ki = gains
    e, ed = q_d - q, qd_d - qd
    if controller == "ctc":
        v = qdd_d + Kd * ed + Kp * e + Ki * z
        return casadi.mtimes(functions["mass_matrix"](q), v) + functions["nonlinear_effects"](q, qd)
    if controller == "pdg":
        return Kp * e + Kd * ed + functions["gravity"](q)
    return Kp * e + Kd * ed + Ki * z  # pid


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
            raise ValueError(f"{where}: {controller} has no integral term, so Ki must be 0 (got {Ki[j]:g} for joint "
                             f"{j + 1}); for integral action use {' or '.join(INTEGRAL_CONTROLLERS[::-1])}")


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
        ``{"mass_matrix": f(q), "nonlinear_effects": f(q, qd), "gravity": f(q)}``.
    """
    if not isinstance(fold, bool):
        raise ValueError(f"controller_terms: fold: expected True or False, got {_inputs.describe(fold)}")
    if fold:
        from ._fold import folded_functions

        folded = folded_functions(model)
        return {name: folded[name] for name in CONTROL_TERMS}
    p = casadi.DM(model.params) if p is None else p
    return {name: (lambda f: lambda *args: f(*args, p))(model.casadi(name)) for name in CONTROL_TERMS}


def scaled_inertia(model, factor: float):
    """``model`` with every link's mass and inertia tensor multiplied by ``factor``.

    Centres of mass, motor inertia, friction, payload and gravity are kept.
    A relative model error ``e`` (as the simulate task's ``model_error``) is
    ``scaled_inertia(model, 1 + e)``.

    Parameters
    ----------
    model : rrr_sym.Model
        The model to scale.
    factor : float
        The scale, > 0.

    Returns
    -------
    rrr_sym.Model

    Raises
    ------
    ValueError
        ``factor`` is not a finite number > 0, or a scaled value is out of
        the parameters' range (see `rrr_sym.Model.with_params`).
    """
    factor = _inputs.number(factor, "scaled_inertia: factor", lo=0.0, lo_open=True)
    changes = {}
    for i in range(1, model.n + 1):
        for name in [f"m{i}"] + [f"I{i}{ax}" for ax in ("xx", "yy", "zz", "xy", "yz", "xz")]:
            changes[name] = model.param(name) * factor
    bad = [name for name, value in changes.items() if not np.isfinite(value)]
    if bad:
        raise ValueError(f"scaled_inertia: factor: {factor:g} makes {bad[0]} = {changes[bad[0]]:g}; expected a factor "
                         "that keeps every mass and inertia finite")
    return model.with_params(**changes)
