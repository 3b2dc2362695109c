"""Recordings of the seed arm for the identification tests: a fixed excitation, torques by inverse dynamics.

The torques come from the model's generated inverse dynamics (not the regressor the estimators use), with seeded
white noise, so that the estimators are checked against the arm's own parameters.
"""
from __future__ import annotations

import numpy as np

from rrr_sym.excitation import FourierTrajectory
from rrr_sym.recording import Recording

#: A fixed excitation of the seed arm (the README's): every joint moves both ways, within the limits.
MOVE = FourierTrajectory(q0=[0.0, -0.4, -0.4], a=[[0.4, -0.4], [0.5, -0.5], [0.6, -0.6]],
                         b=[[0.4, -0.2], [-0.4, 0.2], [0.6, -0.3]], period=10.0)


def excitation_recording(plant, noise_q=1e-4, noise_tau=0.02, seed=0, scale=1.0, duration=10.0) -> Recording:
    """`MOVE` (its amplitudes times ``scale``) at 1 kHz on ``plant``, with noise on q (rad) and tau (N m)."""
    move = FourierTrajectory(MOVE.q0, scale * MOVE.a, scale * MOVE.b, MOVE.period)
    t = np.arange(0.0, duration, 1e-3)
    q, qd, qdd = move.evaluate(t % move.period)
    rng = np.random.default_rng(seed)
    tau = plant.inverse_dynamics(q, qd, qdd) + noise_tau * rng.standard_normal(q.shape)
    return Recording(t, q + noise_q * rng.standard_normal(q.shape), tau)
