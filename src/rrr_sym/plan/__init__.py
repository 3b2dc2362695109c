"""Trajectory optimisation: motions the arm can follow, planned with its generated dynamics.

`plan_motion` finds a rest-to-rest motion from ``q0`` to ``qf`` (through
optional via poses) that respects the joint position, velocity and torque
limits, minimising its duration (``objective="time"``), its effort
``integral tau^T W tau dt`` over a given duration (``"effort"``), or
``time_weight T + integral tau^T W tau dt`` with the duration free
(``"mix"``).

The transcription is exact for a fully actuated arm: the acceleration is
constant on each of N intervals, so the double integrator gives q piecewise
quadratic and qd piecewise linear with no integration error, and the
torque is the robot's generated inverse dynamics
(``model.casadi("inverse_dynamics")``) at both ends of every interval with
that interval's acceleration.  The returned trajectory is that motion
itself, a `rrr_sym.trajectory.PiecewisePolynomial` of degree 2.  Between the
points the NLP checks, |qd| is at most its value at an end (it is linear),
and q and the torque are checked afterwards at the controller rate with the
model's own inverse dynamics (`PlanResult.ratios`); the torque limits of the
NLP are ``(1 - torque_margin) tau_max``, room for what a closed loop adds
to the planned torque.  A loop sampled at ``control_rate`` holds each
sample's acceleration for a period, past the knots where the plan's
acceleration drops: the NLP keeps the velocity one period past every
interval within the limit, and where the held accelerations of a finer
plan add up past qd_max (`held_velocity`) that joint is planned slower.

With via poses the motion has one segment per leg, each with its own
duration (its share of the intervals is fixed, its length is free), so a
via pose is passed at the end of its leg with whatever velocity suits.

Every value that is not structure (the poses, the limits, the weights, the
fixed duration, the model's parameters) is a parameter or a bound of the
NLP, which is generated as C, compiled once and cached by the hash of its
graph: a new move on the same robot with the same intervals and number of
legs never compiles again.  IPOPT runs with the exact Hessian of the

A fixed geometric path is timed instead by `time_optimal_path` (TOPP-RA,
`rrr_sym.plan.path_timing`) along a `JointPath` or a `cartesian_path`.

The package: `rrr_sym.plan.solve` (`plan_motion`),
`rrr_sym.plan.transcription` (the NLP and its cache), `rrr_sym.plan.result`
(`PlanResult`, `PlanningFailed`), `rrr_sym.plan.limits` (the limits' use
along a motion), `rrr_sym.plan.io` (the plan file), `rrr_sym.plan.paths`
(geometric paths) and `rrr_sym.plan.path_timing` (`time_optimal_path`).
"""
from __future__ import annotations

from .io import PLAN_FORMAT, Plan, read_plan, save_plan
from .limits import CHECK_RATE, LimitRatios, held_velocity, limit_ratios
from .path_timing import PathTiming, time_optimal_path
from .paths import CartesianPath, JointPath, cartesian_path
from .result import CONTROL_RATE, DEFAULT_VELOCITY_MARGIN, OBJECTIVE_TITLES, OBJECTIVES, PlanningFailed, PlanResult
from .solve import DEFAULT_SMOOTHING, DEFAULT_TORQUE_MARGIN, plan_motion

__all__ = ["PlanningFailed", "PlanResult", "LimitRatios", "Plan", "plan_motion", "limit_ratios", "save_plan",
           "read_plan", "OBJECTIVES", "OBJECTIVE_TITLES", "PLAN_FORMAT", "DEFAULT_TORQUE_MARGIN",
           "DEFAULT_VELOCITY_MARGIN", "DEFAULT_SMOOTHING", "CHECK_RATE", "held_velocity", "CONTROL_RATE", "JointPath",
           "CartesianPath", "cartesian_path", "time_optimal_path", "PathTiming"]
