"""Identifying a robot's dynamic parameters from measured motion and torque.

>>> import rrr_sym
>>> from rrr_sym import identify
>>> nominal = rrr_sym.load("rrr")
>>> plant = nominal.with_params(payload=0.5)            # the arm as it really is
>>> result = identify.identify_model(plant, nominal)    # doctest: +SKIP
>>> result.model                                        # the identified arm, a rrr_sym.Model  # doctest: +SKIP

The pipeline (`identify_model`, and ``python -m rrr_sym.identify``):

1. **Excitation**: a Fourier-series trajectory designed for a well-conditioned
   regressor (`rrr_sym.excitation.design_excitation`).
2. **Data**: the closed loop (computed torque on the nominal model) runs the
   excitation; `record` keeps, at the controller rate, the time, the joint
   positions with seeded Gaussian noise and the applied torque (optionally
   with noise): a `rrr_sym.recording.Recording`, written and read as CSV or
   NPZ (the format is in `rrr_sym.recording`).  A real robot's log in that
   format works the same way.
3. **Processing** (`rrr_sym.recording.process`): a zero-phase Butterworth
   low-pass filter (order 4, default cutoff 5 Hz) on q and tau, qd and qdd
   by central differences of the filtered q, the filter's ends dropped.
4. **Estimation** on the base parameters pi_b (``model.base_parameters``,
   tau = Y_b pi_b), after `rrr_sym.recording.check_recording` has held the
   data to the robot's joint limits and tau_max, with the friction and
   armature the nominal model has at 0 held at 0 (`fixed_at_zero`, the
   module `rrr_sym.identify.fixed`): `least_squares` (OLS, or Gautier's WLS
   with per-joint weights from the residual), with standard errors and
   relative standard errors (refused above ``max_relative_error``, default
   `MAX_RELATIVE_ERROR` %, warned about above `WARN_RELATIVE_ERROR` %); and
   `physical_estimate`, a physically consistent full pi (every
   link's pseudo-inertia positive semidefinite) by IPOPT.
5. **Output**: `write_parameters` (``identified.toml``: a ``[parameters]``
   table of overrides that `read_parameters` checks and
   ``rrr_sym.load(...).with_params(**read_parameters(path, model))`` applies),
   and `IdentificationResult.report` / `IdentificationResult.plot`, with the
   torque residual on a separate validation run.

Where the payload goes
----------------------
The dynamic parameters pi hold the payload inside the last link's entries.
The identified parameters are written back with ``payload = 0`` and the
last link absorbing it (mass, centre of mass and inertia of link n with the
payload in it), so a model built from ``identified.toml`` is the arm *with*
the payload it was identified with.
"""
from __future__ import annotations

from ..recording import MIN_SAMPLES, Recording, Samples, process, read_recording, record
from .estimate import (MAX_CONDITION, MAX_RELATIVE_ERROR, WARN_RELATIVE_ERROR, Estimate, IdentificationFailed,
                       least_squares)
from .fixed import fixed_at_zero
from .parameters_file import parameters_text, read_parameters, write_parameters
from .physical import REGULARIZATION_SCALES, PhysicalEstimate, parameters_of, physical_estimate, pseudo_inertia
from .pipeline import identify_model, identify_recordings, torque_residual
from .result import IdentificationResult

__all__ = ["IdentificationFailed", "Recording", "Samples", "Estimate", "PhysicalEstimate", "IdentificationResult",
           "record", "read_recording", "process", "least_squares", "physical_estimate", "pseudo_inertia",
           "parameters_of", "write_parameters", "parameters_text", "read_parameters", "torque_residual",
           "identify_model", "identify_recordings", "fixed_at_zero", "MIN_SAMPLES", "MAX_CONDITION",
           "MAX_RELATIVE_ERROR", "WARN_RELATIVE_ERROR", "REGULARIZATION_SCALES"]
