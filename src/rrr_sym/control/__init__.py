"""Joint-space controllers: computed torque (with integral action), PD with gravity compensation, PID,
adaptive computed torque and sliding mode.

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
* ``pid``: ``tau = Kp e + Kd ed + Ki z``;
* ``adaptive``: adaptive computed torque (Slotine and Li 1987),
  ``tau = Y_sl(q, qd, qr_d, qr_dd) pi^ - Kd s``, with the adaptation law
  ``pi^' = -Gamma Y_sl^T s`` on the adapted entries of ``pi^`` (see `Adaptation`;
  the default Gamma from the arm, the move and Kd, `default_gamma`);
* ``smc``: sliding-mode control with a boundary layer,
  ``tau = Y_sl(q, qd, qr_d, qr_dd) pi^ - Kd s - K sat(s / phi)``, ``pi^`` the
  controller model's parameters, held (see `SlidingMode`).

For the last two, ``Lambda = Kp / Kd`` per joint (0 where ``Kd = 0``),
``qr_d = qd_d + Lambda e``, ``qr_dd = qdd_d + Lambda ed`` and
``s = qd - qr_d = -(ed + Lambda e)`` (the sliding variable of Slotine and Li,
whose error is ``q - q_d = -e``), so ``-Kd s = Kd ed + Kp e``: the feedback
is PD with ``Kd`` and ``Kp = Kd Lambda``, and the gain machinery (`Gains`,
the tuner, the task files' kp/kd) serves them unchanged.  ``Y_sl`` is the
controller model's Slotine-Li regressor (`rrr_sym.Model.regressor_sl`:
``Y_sl pi = M qr_dd + C(q, qd) qr_d + G + F(qd)``) and ``pi^`` its
dynamic parameters (`rrr_sym.Model.dynamic_parameter_names`).  The adapted
entries move once per controller sample, with the measured state, by the
rectangle rule, projected onto box bounds (`adapt_parameters`); the estimate
keeps adapting while the torque is saturated.  Neither law has an integral
term (``Ki`` must be 0), and ``Kd`` must be > 0 where ``Kp`` is
(`check_sliding_gains`).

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

from .gains import (ADAPTATION_RATE, ADAPTATION_SAMPLED, DEFAULT_BANDWIDTH, GAIN_MAX, Gains, GainSchedule,
                    adaptation_rate, critically_damped, default_gains, default_gamma, effective_inertia,
                    reference_regressor, scheduled_gains)
from .laws import (CONTROL_TERMS, CONTROLLER_NAMES, CONTROLLERS, INTEGRAL_CONTROLLERS, REGRESSOR_CONTROLLERS,
                   ControllerName, adapt_parameters, check_integral, check_sliding_gains, control_law,
                   controller_terms, integrate_error, regressor_law, saturation, sliding_variables)
from .options import ADAPT_SUBSETS, Adaptation, SlidingMode, subset_columns
from .stability import (MAX_SAMPLES, StabilityFinding, StabilityWarning, characteristic_polynomial, check_gains,
                        check_sliding_rate, closed_loop_matrix, continuous_matrix, jury_stable, largest_stable_gains,
                        loop_gain, spectral_radius)
from .adaptation_stability import check_adaptation_rate, largest_stable_gamma
from ..model.variants import scaled_inertia

__all__ = ["CONTROLLERS", "INTEGRAL_CONTROLLERS", "REGRESSOR_CONTROLLERS", "ADAPT_SUBSETS", "Adaptation",
           "SlidingMode", "sliding_variables", "regressor_law", "subset_columns", "check_sliding_gains",
           "adapt_parameters", "saturation", "GAIN_MAX", "DEFAULT_BANDWIDTH", "default_gains", "default_gamma",
           "ADAPTATION_RATE", "ADAPTATION_SAMPLED", "reference_regressor", "adaptation_rate",
           "effective_inertia", "Gains", "GainSchedule", "scheduled_gains",
           "control_law", "controller_terms", "check_integral", "integrate_error", "scaled_inertia",
           "critically_damped", "ControllerName", "CONTROLLER_NAMES", "CONTROL_TERMS",
           # the sampled-loop stability check (`rrr_sym.control.stability`)
           "StabilityWarning", "StabilityFinding", "characteristic_polynomial", "jury_stable", "largest_stable_gains",
           "loop_gain", "closed_loop_matrix", "continuous_matrix", "spectral_radius", "check_gains",
           "check_sliding_rate", "check_adaptation_rate", "largest_stable_gamma", "MAX_SAMPLES"]
