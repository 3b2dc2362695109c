"""Closed-loop simulation: a trajectory, a controller at its own sample rate, and the plant.

>>> import rrr_sym
>>> from rrr_sym.trajectory import Quintic
>>> model = rrr_sym.load("rrr")
>>> traj = Quintic([0, 0.3, -0.6], [1.2, 0.8, -0.4], duration=2.0)
>>> result = rrr_sym.simulate.simulate(model, traj, "ctc", Kp=400, Kd=40, duration=3.0)   # doctest: +SKIP

The loop, every controller period ``Ts`` (``t_k = k Ts``)::

    q_m, qd_m = q + noise_q, qd + noise_qd                (measurement)
    tau_k = sat(controller(t_k, q_m, qd_m, q_d(t_k), ...)) (held for Ts: zero-order hold)
    (q, qd) <- RK4 over Ts in `substeps` steps of the plant  qdd = FD_plant(q, qd, tau_k)

The plant and the controller have separate parameter sets: a payload put on
the plant only, or a controller model whose masses are off, shows how
computed-torque control degrades when the model is wrong.

The fast path builds this whole loop (trajectory, controller, plant, RK4,
over all periods) as one CasADi function, compiles it to C once (cached by
the hash of its code) and runs it in one call; without a working C compiler
the same function runs in CasADi's virtual machine (one warning, the same
numbers).  ``backend="python"`` runs the same arithmetic as a Python loop (and
is what a controller of a user's own, a plain callable, runs in);
``integrator="adaptive"`` integrates each period with SciPy's DOP853 at tight
tolerances instead of RK4, as a reference.

The graph is built once per period and once per RK4 step, and repeated by
`repeat` (nested loops of at most `REPEAT_BASE` calls), so its size and the
time to build and compile it grow with the logarithm of the number of
periods and of sub-steps, not with the number; gains and parameters are
passed to every period as they are, not copied per period.
``record_every = R`` keeps every R-th sample, so a long run holds
``ceil((K + 1) / R)`` rows, and a loop built with ``noise=False`` holds
nothing per period (see `estimate_memory`).

The package, one job per module: `result` (`SimulationResult`, its CSV and
NPZ files), `metrics` (the metric registry, in NumPy and CasADi), `state`
(`LoopState`, the named layout of the loop's state), `graph` (RK4,
`repeat`, the periods of a run, memory), `parameters` (`ParameterMap`),
`checks` (argument checks, `SimulationDiverged`), `position_limits` (the
reference against the joint limits, their warning, the end stops), `loop` and `batch`
(`ClosedLoop`), `reference_loop` (the Python loop) and `front` (`simulate`).
"""

from __future__ import annotations

from .checks import DIVERGENCE_BOUND, SimulationDiverged
from .front import gains_text, refused_defaults, simulate, stability_findings, stable_default_gains, \
    stable_default_gamma
from .graph import MAX_PERIODS, REPEAT_BASE, available_memory, controller_periods, estimate_memory, gain_segments, \
    memory_limit, repeat, rk4_step
from .loop import MAX_SEGMENTS, ClosedLoop
from .metrics import CHATTER_FLOOR, CHATTER_SHARE, CHATTER_WINDOW, METRIC_OUTPUTS, METRICS, SETTLING_TOLERANCE, \
    STUDY_METRICS, Metric
from .parameters import ParameterMap
from .position_limits import POSITION_LIMITS, PositionLimitWarning
from .result import SimulationResult
from .state import ADAPTIVE_OUTPUT, OUTPUTS, LoopState

__all__ = ["SimulationDiverged", "SimulationResult", "ClosedLoop", "ParameterMap", "simulate", "estimate_memory",
           "memory_limit", "available_memory", "DIVERGENCE_BOUND", "OUTPUTS", "ADAPTIVE_OUTPUT", "METRIC_OUTPUTS",
           "METRICS", "STUDY_METRICS", "Metric", "SETTLING_TOLERANCE", "CHATTER_WINDOW", "CHATTER_SHARE",
           "CHATTER_FLOOR", "LoopState", "stability_findings", "stable_default_gains", "refused_defaults",
           "stable_default_gamma", "gains_text", "rk4_step", "repeat", "controller_periods", "gain_segments",
           "REPEAT_BASE", "MAX_SEGMENTS", "MAX_PERIODS", "POSITION_LIMITS", "PositionLimitWarning"]
