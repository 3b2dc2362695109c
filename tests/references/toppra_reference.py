"""toppra's time-optimal parametrisation of a path, the reference for the project's path timing."""
from __future__ import annotations

import numpy as np


def toppra_timing(model, path, grid, *, qd_max=None, scheme="interpolation", coulomb=None):
    """toppra's time-optimal parametrisation of ``path`` (an object with ``n`` and ``evaluate(s)``).

    toppra sees the very same q(s), q_s(s), q_ss(s) through its own geometric-path interface, the torque
    limits ``model.tau_max`` through ``JointTorqueConstraint`` with the model's inverse dynamics (toppra
    writes tau = a sdd + b sd^2 + c + fs sign(q_s): ``model`` must have no viscous friction, and
    ``coulomb`` (n,) is its symmetric Coulomb friction, which the model passed in must not have either),
    and the velocity limits through ``JointVelocityConstraint``.  ``scheme``: ``"interpolation"``
    (the limits at both ends of each interval) or ``"collocation"`` (toppra's default, at its start).

    Returns ``(duration, seconds)``: the length of toppra's ``ParametrizeConstAccel`` trajectory and the
    wall time of toppra's solve.
    """
    import time

    import toppra
    import toppra.algorithm
    import toppra.constraint

    class GeometricPath(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, s, order=0):
            out = path.evaluate(np.atleast_1d(s))[order]
            return out[0] if np.ndim(s) == 0 else out

        @property
        def dof(self):
            return path.n

        @property
        def path_interval(self):
            return np.array([0.0, 1.0])

    kind = toppra.constraint.DiscretizationType
    qd_max = model.qd_max if qd_max is None else np.broadcast_to(np.asarray(qd_max, dtype=float), (model.n,))
    started = time.perf_counter()
    torque = toppra.constraint.JointTorqueConstraint(
        model.inverse_dynamics, np.c_[-model.tau_max, model.tau_max],
        np.zeros(model.n) if coulomb is None else np.asarray(coulomb, dtype=float),
        discretization_scheme=kind.Interpolation if scheme == "interpolation" else kind.Collocation)
    velocity = toppra.constraint.JointVelocityConstraint(np.c_[-qd_max, qd_max])
    solver = toppra.algorithm.TOPPRA([velocity, torque], GeometricPath(), gridpoints=np.linspace(0.0, 1.0, grid + 1),
                                     parametrizer="ParametrizeConstAccel")
    trajectory = solver.compute_trajectory(0.0, 0.0)
    seconds = time.perf_counter() - started
    if trajectory is None:
        raise RuntimeError("toppra found no parametrisation of the path")
    return float(trajectory.duration), seconds
