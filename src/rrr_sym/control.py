"""Joint-space controllers: computed torque, PD with gravity compensation, PID with anti-windup.

The built-in control laws are written once, on CasADi expressions, so the
compiled closed loop (`rrr_sym.simulate`) and the plain Python loop evaluate
the same arithmetic.  With ``e = q_d - q`` and ``ed = qd_d - qd``:

* ``ctc``: ``tau = M^(q) (qdd_d + Kd ed + Kp e) + h^(q, qd)``, with
  ``h^ = C^ qd + G^ + F^``, the hatted terms from the controller's own
  parameter set (its model of the arm);
* ``pdg``: ``tau = Kp e + Kd ed + G^(q)``;
* ``pid``: ``tau = Kp e + Kd ed + Ki z``, ``z`` the integral of ``e``, which
  stops integrating a joint while its torque is saturated in the direction
  of its error (conditional integration).

Gains are per joint.  A controller of a user's own is any callable
``controller(t, q, qd, q_d, qd_d, qdd_d) -> tau`` (see `simulate`, which then
runs the Python loop).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi
import numpy as np

__all__ = ["CONTROLLERS", "Gains", "control_law", "controller_terms", "scaled_inertia", "critically_damped"]

CONTROL_TERMS = ("mass_matrix", "nonlinear_effects", "gravity")

CONTROLLERS = ("ctc", "pdg", "pid")


@dataclass(frozen=True)
class Gains:
    """Per-joint gains, each an ndarray of shape (n,), all >= 0."""

    Kp: np.ndarray
    Kd: np.ndarray
    Ki: np.ndarray = field(default=None)

    def __post_init__(self):
        n = np.size(self.Kp)
        for name in ("Kp", "Kd", "Ki"):
            value = getattr(self, name)
            value = np.zeros(n) if value is None else np.array(value, dtype=float).reshape(-1)
            if value.shape == (1,):
                value = np.full(n, value[0])
            if value.shape != (n,):
                raise ValueError(f"gains: {name} must have {n} values (one per joint) or one, got {value.shape[0]}")
            if not np.isfinite(value).all() or (value < 0).any():
                raise ValueError(f"gains: {name} must be finite and >= 0, got {value.tolist()}")
            object.__setattr__(self, name, value)

    @classmethod
    def for_joints(cls, n: int, Kp, Kd, Ki=0.0) -> "Gains":
        """Gains for n joints; scalars apply to every joint."""
        full = lambda v: np.broadcast_to(np.array(v, dtype=float).reshape(-1), (n,)).copy() \
            if np.size(v) == 1 else np.array(v, dtype=float)
        return cls(full(Kp), full(Kd), full(Ki))


def critically_damped(n: int, omega: float) -> Gains:
    """CTC gains giving every joint's error the dynamics ``e'' + 2 w e' + w^2 e = 0``."""
    return Gains.for_joints(n, omega**2, 2.0 * omega)


def control_law(kind: str, functions: dict, q, qd, ref, z, gains):
    """The unsaturated torque of a built-in controller, on CasADi expressions.

    Parameters
    ----------
    kind : {"ctc", "pdg", "pid"}
    functions : dict
        The controller model's terms by name, as callables on CasADi
        expressions: ``mass_matrix(q)``, ``nonlinear_effects(q, qd)``,
        ``gravity(q)`` (its parameters already bound, or folded in).
    q, qd : casadi column vectors (n x 1)
        The measured state.
    ref : tuple of three casadi column vectors
        ``(q_d, qd_d, qdd_d)``.
    z : casadi column vector
        The integral of the error (used by ``pid``).
    gains : tuple ``(Kp, Kd, Ki)`` of column vectors.
    """
    if kind not in CONTROLLERS:
        raise ValueError(f"unknown controller {kind!r}: expected one of {', '.join(CONTROLLERS)}")
    q_d, qd_d, qdd_d = ref
    Kp, Kd, Ki = gains
    e, ed = q_d - q, qd_d - qd
    if kind == "ctc":
        v = qdd_d + Kd * ed + Kp * e
        return casadi.mtimes(functions["mass_matrix"](q), v) + functions["nonlinear_effects"](q, qd)
    if kind == "pdg":
        return Kp * e + Kd * ed + functions["gravity"](q)
    return Kp * e + Kd * ed + Ki * z  # pid


def controller_terms(model, fold: bool = True, p=None) -> dict:
    """The model terms `control_law` uses, as callables on CasADi expressions.

    With ``fold`` the model's parameters are folded in (see `rrr_sym.Model.specialize`);
    otherwise each term is called with ``p`` (a CasADi expression, default the model's values).
    """
    if fold:
        from ._fold import folded_functions

        folded = folded_functions(model)
        return {name: folded[name] for name in CONTROL_TERMS}
    p = casadi.DM(model.params) if p is None else p
    return {name: (lambda f: lambda *args: f(*args, p))(model.casadi(name)) for name in CONTROL_TERMS}


def scaled_inertia(model, factor: float):
    """``model`` with every link's mass and inertia tensor multiplied by ``factor``.

    Centres of mass, motor inertia, friction, payload and gravity are kept.
    ``--model-error e`` gives the controller ``scaled_inertia(model, 1 + e)``.
    """
    if not np.isfinite(factor) or factor <= 0:
        raise ValueError(f"the inertia scale factor must be positive, got {factor}")
    changes = {}
    for i in range(1, model.n + 1):
        for name in [f"m{i}"] + [f"I{i}{ax}" for ax in ("xx", "yy", "zz", "xy", "yz", "xz")]:
            changes[name] = model.param(name) * factor
    return model.with_params(**changes)
