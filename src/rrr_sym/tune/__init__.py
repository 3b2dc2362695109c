"""PD-gain optimisation through the simulated closed loop, with IPOPT and exact gradients.

The problem, for the decision variables ``Kp, Kd`` (per joint; or natural
frequency ``w`` and damping ratio ``z``, ``Kp = w^2``, ``Kd = 2 z w``)::

    minimise   mean_s J_s     (or max_s J_s, in epigraph form)
    J_s = Ts sum_k [ e_k^T Q e_k + ed_k^T R ed_k + (tau_k - tau_ff,k)^T W (tau_k - tau_ff,k) ]
    (plus, with a gain schedule, its smoothness penalty: see `GainProblem`)
    subject to |tau_i(t_k)| <= tau_max_i  at every controller sample of every scenario,
               zeta_i >= zeta_min  (the damping floor, 0.5 by default),  |e_i(t_k)| <= e_max_i (optional),
               bounds on Kp and Kd,
               Kd_i <= 0.5 * 2 / (Ts max_{s,t} G_ii)  and  Kp_i Ts <= 0.5 * 2 Kd_i  (discrete-time stability)

with ``zeta_i = Kd_i sqrt(g_i) / (2 sqrt(Kp_i))`` the damping ratio of joint
``i``'s error dynamics ``e'' + g Kd e' + g Kp e = 0`` (``g_i`` its entry of
``M^-1 M^`` for ``ctc``, of ``M^-1`` for ``pdg`` and ``pid``, at its smallest
along the reference over every scenario's plant; see `rrr_sym.tune.bounds`),
imposed as ``(2 zeta_min)^2 Kp_i / g_i <= Kd_i^2``, smooth, with its exact
gradient (``adaptive``'s damping ratio is at least 1 for any gains, and it
has no floor), over scenarios ``s`` (plant variants: payloads, mass errors, initial offsets;
the controller's model stays nominal), where ``e = q_d - q``, ``ed = qd_d -
qd``, ``tau_ff`` is the controller's torque with zero gains (its
feedforward) and ``Q, R, W`` are diagonal weights.  The torque constraints
enter the NLP aggregated per joint by a Kreisselmeier-Steinhauser function,
a smooth upper bound of the maximum over all samples and scenarios, so a
feasible solution respects every sample; the tuned gains are then
re-simulated with the plain simulator (with saturation on) and checked.

The last two keep the search inside the stable region of the sampled
loop (`rrr_sym.control.stability`: one joint's loop at the rate ``1/Ts`` is stable
exactly for ``Kp Ts / 2 < Kd < 2 / (Ts g)``, ``g`` its diagonal entry of
``G = M^-1``, or ``M^-1 M^`` for ``ctc``), halved (`STABILITY_MARGIN`):
the bound is one joint's, and the coupling between the joints through
``G`` makes the loop unstable well inside it (a 10 % margin let IPOPT reach
a coupled unstable loop when tuning PD + G on the seed arm); ``G`` is taken
along the reference over every scenario's plant.  The initial gains are
clipped into the bounds (and the stability cap on Kd) and raised onto the
damping floor first, and refused if their sampled loop is unstable
(`rrr_sym.control.stability.check_gains`).  A reference that some
scenario's plant cannot follow within tau_max (its gravity, or its inverse
dynamics along the reference, beyond the limit at a controller sample) is
refused before anything is built (`ReferenceBeyondTorque`).  After the
re-simulation, every scenario and joint whose max or RMS error the tuned
gains made larger is in `TuneResult.error_growth` and a warning that names
the numbers and the weights that made the trade.

The ``adaptive`` controller is tuned the same way, its ``Kp = Kd Lambda``
and ``Kd`` (the gain on s) being the decision variables, with its
`rrr_sym.control.Adaptation` held (``GainProblem(adaptation=...)``): ``Kd``
feeds back a torque, so its cap is PD's (``G = M^-1``), and ``Kp Ts <= 2
STABILITY_MARGIN Kd`` is ``Lambda Ts <= 1``; `rrr_sym.control.stability.check_gains`
(whose linearisation is of the other laws) is not run for it.  ``smc`` is
not tuned: its switching term ``K sat(s / phi)`` makes the cost kinked in
the gains wherever a sample crosses the layer's edge, and IPOPT does not
converge on it (on the default task, with the layer following Kd, it stalls
after a few hundred iterations with the cost within 0.4 % of its start).

Single shooting: the decision variables are just 2n gains (2 n K with a
gain schedule of K segments, ``schedule=K``) and the closed loop is stable
over the gain bounds, so the simulation itself is the constraint-free
forward map.  What is compiled is one scenario's loop
(`rrr_sym.tune.scenario_loop.ScenarioLoop`): it returns ``J_s`` and the running
Kreisselmeier-Steinhauser aggregates of the torque and error ratios, with
their exact derivatives in the gains (sensitivities carried alongside the
RK4 step, or reverse mode for a schedule's many gains), every value that is
not structure (weights, plants, initial states, limits, ``e_max``) being an
input, so that changing them never recompiles; it is compiled once per
robot, controller, move, horizon, rate and schedule, cached by the hash of
its graph, and the run that compiles says so (`TuneResult.compile_note`).
IPOPT sees it through a CasADi callback that runs each scenario once per
point (on two threads) and serves the objective, the constraints and both
their derivatives from that run; the aggregation over the scenarios, the
stability and damping constraints and the epigraph are CasADi expressions of
the few decision variables, with a limited-memory Hessian.

The package: `rrr_sym.tune.result` (the scenarios and weights it takes, the
results and failures it gives back), `rrr_sym.tune.cost` (``J_s`` and its
terms in NumPy), `rrr_sym.tune.bounds` (gains on bounds, the stability caps,
the check of the initial gains), `rrr_sym.tune.problem` (`GainProblem`),
`rrr_sym.tune.callbacks` (the compiled scenario loops as a CasADi function)
and `rrr_sym.tune.solve` (`tune_gains`).
"""
from __future__ import annotations

from ..control import GAIN_MAX
from .bounds import (BOUND_RTOL, STABILITY_MARGIN, ZETA_MIN, damping_floors, damping_ratios, gains_on_bounds,
                     stability_caps, unstable_initial_gains)
from .cost import aggregate, aggregate_terms, cost_terms, scenario_cost, torque_at_perfect_tracking
from .problem import (KS_RHO, MAX_SEGMENTS, MAX_SMOOTHNESS, SCHEDULE_ACCEPTABLE_TOL,
                      SCHEDULE_OBJ_CHANGE, SMOOTHNESS, GainProblem)
from .result import (DEFAULT_SCENARIOS, TUNED_CONTROLLERS, ClippedGain, CostTerms, ErrorGrowth, GainOnBound,
                     OptimizationFailed, ReferenceBeyondTorque, Scenario, TuneResult, UnstableInitialGains, Weights)
from .solve import tune_gains

__all__ = ["UnstableInitialGains", "OptimizationFailed", "ReferenceBeyondTorque", "ErrorGrowth", "ZETA_MIN",
           "damping_floors", "damping_ratios", "Scenario", "Weights", "CostTerms", "GainOnBound", "ClippedGain",
           "TuneResult", "tune_gains", "cost_terms", "scenario_cost", "aggregate_terms", "torque_at_perfect_tracking",
           "gains_on_bounds", "stability_caps", "unstable_initial_gains", "DEFAULT_SCENARIOS",
           "BOUND_RTOL", "STABILITY_MARGIN", "GAIN_MAX", "GainProblem", "aggregate", "KS_RHO", "SMOOTHNESS",
           "MAX_SEGMENTS", "MAX_SMOOTHNESS", "SCHEDULE_OBJ_CHANGE", "SCHEDULE_ACCEPTABLE_TOL", "TUNED_CONTROLLERS"]
