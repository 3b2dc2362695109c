"""The tuning cost ``J_s`` of a simulation and its terms, in NumPy (a check on the NLP's compiled cost).

``J_s = Ts sum_k [e_k^T Q e_k + ed_k^T R ed_k + u_k^T W u_k]``, ``u = tau -
tau_ff`` (see `rrr_sym.tune`): `cost_terms` splits it, `aggregate` and
`aggregate_terms` take the mean or the worst over the scenarios, and
`torque_at_perfect_tracking` is the torque term of a loop that followed the
reference exactly.
"""
from __future__ import annotations

import numpy as np

from .._core import validate
from ..simulate import SimulationResult
from .result import TUNED_CONTROLLERS, CostTerms, Weights

__all__ = ["cost_terms", "scenario_cost", "aggregate", "aggregate_terms", "torque_at_perfect_tracking"]


def cost_terms(result: SimulationResult, weights: Weights) -> CostTerms:
    """``J_s`` of a simulation split into its terms, computed in NumPy from its samples.

    Parameters
    ----------
    result : SimulationResult
        A run recorded at every controller sample (``record_every = 1``).
    weights : Weights
        For the result's joints.

    Returns
    -------
    CostTerms
    """
    e, ed = result.error, result.qd_des - result.qd
    u = result.tau - result.tau_feedforward
    return CostTerms(error=float(result.dt * np.sum(e**2 * weights.Q)),
                     rate=float(result.dt * np.sum(ed**2 * weights.R)),
                     torque=float(result.dt * np.sum(u**2 * weights.W)))


def scenario_cost(result: SimulationResult, weights: Weights) -> float:
    """``J_s`` of a simulation, computed in NumPy from its samples (a check on the NLP's cost).

    Parameters
    ----------
    result : SimulationResult
        A run recorded at every controller sample.
    weights : Weights
        For the result's joints.
    """
    return cost_terms(result, weights).total


def aggregate_terms(terms, objective) -> CostTerms:
    """The terms of the aggregated cost: the mean of each over the scenarios, or the worst scenario's.

    Parameters
    ----------
    terms : sequence of CostTerms
        One per scenario, at least one.
    objective : {"mean", "worst"}
    """
    terms = list(terms)
    if objective == "worst":
        return max(terms, key=lambda c: c.total)
    return CostTerms(*(float(np.mean([getattr(c, k) for c in terms])) for k in ("error", "rate", "torque")))


def aggregate(costs, objective) -> float:
    """The objective over the scenarios: the mean of the costs, or the worst (largest) one.

    Parameters
    ----------
    costs : sequence of float
        One ``J_s`` per scenario, at least one.
    objective : {"mean", "worst"}
    """
    return float(np.mean(costs) if objective == "mean" else np.max(costs))


def torque_at_perfect_tracking(model, plant, trajectory, controller, t, weights) -> float:
    """The feedback-torque term of ``J_s`` if the arm followed the reference exactly.

    Tracking the reference exactly, the controller's torque is its zero-gain
    torque ``tau_ff`` at the reference, and the plant needs its own inverse
    dynamics there; the feedback ``u`` must supply the difference::

        u_k = ID_plant(q_d, qd_d, qdd_d)(t_k) - tau_ff(q_d, qd_d, qdd_d)(t_k)
        T = Ts sum_k u_k^T W u_k

    with ``tau_ff = ID_model`` for ``ctc`` (``u`` is what the model lacks:
    0 for an exact model, a payload's weight otherwise), ``G_model(q_d)`` for
    ``pdg`` (the inertial and Coriolis torque of the move, nonzero with no
    payload) and 0 for ``pid`` (the whole inverse dynamics).  It is a
    reference point, not a lower bound: the tuned torque term can end below
    it, by tracking a little worse where that costs less in the error term.

    Parameters
    ----------
    model : rrr_sym.Model
        The controller's model of the arm.
    plant : rrr_sym.Model
        The simulated arm (a scenario's `Scenario.plant`).
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : {"ctc", "pdg", "pid", "adaptive"}
        (``adaptive``'s torque at the reference, ``Y_sl(q_d, qd_d, qd_d, qdd_d) pi^``, is ``ID_model``, as ``ctc``'s.)
    t : ndarray, shape (K + 1,)
        The controller's sample times, evenly spaced.
    weights : Weights

    Returns
    -------
    float
    """
    validate.choice(controller, TUNED_CONTROLLERS, "controller")
    t = np.asarray(t, dtype=float)
    q, qd, qdd = (np.atleast_2d(a) for a in trajectory.evaluate(t))
    need = np.atleast_2d(plant.inverse_dynamics(q, qd, qdd))
    if controller in ("ctc", "adaptive"):
        need = need - np.atleast_2d(model.inverse_dynamics(q, qd, qdd))
    elif controller == "pdg":
        need = need - np.atleast_2d(model.gravity(q))
    Ts = float(t[1] - t[0]) if t.size > 1 else 0.0
    return float(Ts * np.sum(need**2 * weights.W))
