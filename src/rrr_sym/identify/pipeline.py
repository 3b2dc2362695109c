"""The identification pipelines: from recordings (`identify_recordings`) and on a simulated plant (`identify_model`)."""
from __future__ import annotations

import numpy as np

from .._core import validate
from ..errors import InputError
from ..model import Model
from ..recording import Recording, Samples, check_recording, process, record
from .estimate import MAX_RELATIVE_ERROR, IdentificationFailed, least_squares
from .fixed import estimated_base, fixed_at_zero
from .physical import REGULARIZATION_SCALES, parameters_of, physical_estimate
from .result import IdentificationResult

__all__ = ["torque_residual", "identify_recordings", "identify_model"]


def torque_residual(model, samples: Samples) -> np.ndarray:
    """The RMS torque residual per joint of a model on samples.

    Parameters
    ----------
    model : rrr_sym.Model
    samples : Samples

    Returns
    -------
    ndarray, shape (n,)
        ``sqrt(mean((samples.tau - model.inverse_dynamics(q, qd, qdd))^2))`` per joint.
    """
    tau = model.inverse_dynamics(samples.q, samples.qd, samples.qdd)
    return np.sqrt(((samples.tau - tau) ** 2).mean(axis=0))


def _model_of_base(nominal, theta, method, keep, fixed):
    """The nominal model moved as little as it can be to have the base parameters ``theta``, with ``fixed`` at 0.

    ``theta`` holds the base parameters ``keep`` (indices into ``nominal.base_parameters``).  The move d of pi
    solves K d = theta - K pi with the least ``sum((d_j / s_j)^2)``, s_j `REGULARIZATION_SCALES` (0 for the fixed
    entries): a regrouped parameter's change is shared by the entries it holds in their own scales (the mass a
    payload adds goes to the masses, not all into the one inertia the base parameter is named after).
    """
    base = nominal.base_parameters
    names = nominal.dynamic_parameter_names
    pi = nominal.dynamic_parameters()
    held = np.isin(names, fixed)
    pi[held] = 0.0
    scales = np.where(held, 0.0, [REGULARIZATION_SCALES[name.rsplit("_", 1)[0]] for name in names])
    K = base.K[keep]
    KS = K * scales
    pi += scales * (KS.T @ np.linalg.solve(KS @ KS.T, theta - K @ pi))
    try:
        return nominal.with_params(parameters_of(nominal, pi))
    except ValueError as exc:
        raise IdentificationFailed(
            f"the {method.upper()} base parameters written into the nominal model are not a robot's: "
            f"{str(exc).removeprefix('with_params: ').removeprefix('pi: ')}; use method 'physical', which keeps "
            "every link physically valid") from None


def identify_recordings(nominal, recording, validation_recording, method="physical", cutoff=5.0,
                        regularization=1e-4, plant=None, design=None, source="a recording", fixed=None,
                        max_relative_error=MAX_RELATIVE_ERROR, progress=None) -> IdentificationResult:
    """Identify from a recording and validate on another (what `identify_model` does after its runs).

    Parameters
    ----------
    nominal : rrr_sym.Model
        The robot's model: its regressor, and the prior of the physical estimate.
    recording, validation_recording : Recording
        The data to estimate from and the data to check the estimate on.
    method : {"physical", "wls", "ols"}
        As `identify_model`.
    cutoff : float
        The low-pass cutoff (Hz) of `process`.
    regularization : float
        rho of `physical_estimate`.
    plant : rrr_sym.Model, optional
        The true arm when it is known (a simulation): the report lists its base parameters.
    design : rrr_sym.excitation.ExcitationDesign, optional
        The excitation the recording ran, for the report.
    source : str
        Where the data came from, in words.
    fixed : sequence of str, optional
        Friction and armature dynamic parameters (``"FV_1"``, ``"IA_3"``) held at 0 and not estimated; default
        `rrr_sym.identify.fixed.fixed_at_zero` of ``nominal``, those it has at 0 (the robot file's); ``()``
        estimates them all.
    max_relative_error : float
        Refuse an estimate with a base parameter whose relative standard error (`Estimate`) is above this (%);
        above `rrr_sym.identify.estimate.WARN_RELATIVE_ERROR` the result warns.
    progress : callable, optional
        Called with a line of text once the data are checked, before the estimate.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ValueError
        A bad argument; recordings too short for the filter, beyond the robot's joint limits or its tau_max
        (`rrr_sym.recording.check_recording`), or that do not determine the base parameters.
    IdentificationFailed
        A base parameter's relative standard error above ``max_relative_error`` (the noise swamps the signal),
        the physical estimate did not converge, or a base estimate is not a robot's parameter set.
    """
    method = validate.choice(method, ("ols", "wls", "physical"), "method")
    if not isinstance(nominal, Model):
        raise InputError(f"nominal: expected a rrr_sym.Model (rrr_sym.load), got {validate.describe(nominal)}")
    for name, value in (("recording", recording), ("validation_recording", validation_recording)):
        if not isinstance(value, Recording) or value.n != nominal.n:
            raise InputError(f"{name}: expected a Recording of {nominal.n} joints, got {validate.describe(value)}")
    for name, value in (("recording", recording), ("validation_recording", validation_recording)):
        check_recording(value, nominal, name)
    bound = validate.number(max_relative_error, "max_relative_error", lo=0, lo_open=True, unit="%")
    fixed = fixed_at_zero(nominal) if fixed is None else fixed
    keep = estimated_base(nominal, fixed)
    fixed = tuple(fixed)
    samples = process(recording, cutoff)
    validation = process(validation_recording, cutoff)
    Yb = nominal.regressor_base(samples.q, samples.qd, samples.qdd)[:, :, keep]
    base = nominal.base_parameters
    estimate = least_squares(Yb, samples.tau, "ols" if method == "ols" else "wls", [base.names[k] for k in keep])
    swamped = estimate.above(bound)
    if swamped:
        raise IdentificationFailed(f"the noise swamps the signal: relative standard error above {bound:g} % "
                                   f"(of the value, or of a parameter moving the torques by 1 %): {swamped}; use "
                                   "data with less noise or a richer, longer excitation, or raise "
                                   "max_relative_error to accept them")
    if progress is not None:
        progress(f"estimating ({method}) from {recording.t.size} samples (validation {validation_recording.t.size})")
    physical = None
    if method == "physical":
        physical = physical_estimate(nominal, samples, sigma=estimate.sigma, regularization=regularization,
                                     fixed=fixed)
        model = nominal.with_params(physical.params)
    else:
        model = _model_of_base(nominal, estimate.values, method, keep, fixed)
    Yv = nominal.regressor_base(validation.q, validation.qd, validation.qdd)[:, :, keep]
    residual = {"nominal": torque_residual(nominal, validation), "identified": torque_residual(model, validation),
                "base": np.sqrt(((validation.tau - Yv @ estimate.values) ** 2).mean(axis=0))}
    true_base = None if plant is None else base.of(plant.dynamic_parameters())[keep]
    return IdentificationResult(model, nominal, method, estimate, physical, recording, validation_recording,
                                samples, validation, residual, design, true_base, source, fixed)


def identify_model(plant, nominal, method="physical", harmonics=5, period=10.0, periods=1, noise_q=1e-4,
                   noise_tau=0.02, seed=0, cutoff=5.0, regularization=1e-4, Kp=400.0, Kd=40.0,
                   control_rate=1000.0, progress=None, fixed=None,
                   max_relative_error=MAX_RELATIVE_ERROR) -> IdentificationResult:
    """The whole pipeline on a simulated plant: design, record, estimate, validate.

    Parameters
    ----------
    plant : rrr_sym.Model
        The arm as it is (e.g. ``nominal.with_params(payload=0.5)``).
    nominal : rrr_sym.Model
        The model the controller runs and the estimate is drawn towards; also the design model.
    method : {"physical", "wls", "ols"}
        ``"physical"``: `physical_estimate` written back; ``"wls"``/``"ols"``:
        the base estimate, written into the nominal pi along the independent
        columns of K (the other entries, which the data cannot tell apart,
        kept), which may not be a physically valid set (then
        `IdentificationFailed`).
    harmonics, period, periods : the excitation (`rrr_sym.excitation.design_excitation`).
    noise_q, noise_tau : float
        Measurement noise on q (rad or m) and tau (N m or N).
    seed : int
        Seeds the design (``seed``), the noise of the identification run
        (``seed``) and of the validation run (``seed + 1``), whose excitation
        is designed from ``seed + 1``.
    cutoff : float
        The low-pass cutoff (Hz) of `process`.
    regularization : float
        rho of `physical_estimate`.
    Kp, Kd, control_rate : the closed loop of the runs.
    progress : callable, optional
        Called with a line of text before each long step.
    fixed, max_relative_error
        As `identify_recordings`.

    Returns
    -------
    IdentificationResult
    """
    # the excitation design brings in the tuner and the simulator (+0.6 s on import rrr_sym.identify), which
    # reading a parameter file does not need
    from ..excitation import design_excitation

    say = progress or (lambda text: None)
    for name, value in (("plant", plant), ("nominal", nominal)):
        if not isinstance(value, Model):
            raise InputError(f"{name}: expected a rrr_sym.Model (rrr_sym.load), got {validate.describe(value)}")
    if plant.name != nominal.name or plant.n != nominal.n:
        raise InputError(f"nominal: expected a model of the plant's robot {plant.name!r}, got {nominal.name!r}")
    # every argument checked before the first step, which takes seconds
    validate.choice(method, ("ols", "wls", "physical"), "method")
    seed = validate.integer(seed, "seed", lo=0)
    validate.number(noise_q, "noise_q", lo=0)
    validate.number(noise_tau, "noise_tau", lo=0)
    validate.number(cutoff, "cutoff", lo=0, lo_open=True, hi=control_rate / 2, hi_open=True, unit="Hz")
    validate.number(regularization, "regularization", lo=0, lo_open=True)
    validate.number(max_relative_error, "max_relative_error", lo=0, lo_open=True, unit="%")
    if fixed is not None:
        estimated_base(nominal, fixed)
    say(f"designing the excitation ({harmonics} harmonics, period {period:g} s)")
    design = design_excitation(nominal, harmonics=harmonics, period=period, periods=periods, seed=seed)
    say(f"  cond(W) {design.condition_number:.4g} (start {design.start_condition_number:.4g})")
    say("designing the validation run's excitation")
    other = design_excitation(nominal, harmonics=harmonics, period=period, periods=periods, seed=seed + 1)
    say("recording the excitation run and the validation run")
    rec = record(plant, design.trajectory, nominal, noise_q, noise_tau, seed, Kp, Kd, control_rate)
    val = record(plant, other.trajectory, nominal, noise_q, noise_tau, seed + 1, Kp, Kd, control_rate)
    prismatic = any(joint["type"] == "prismatic" for joint in nominal.manifest["joints"])
    position, effort = ("rad or m", "N m or N") if prismatic else ("rad", "N m")
    return identify_recordings(nominal, rec, val, method, cutoff, regularization, plant, design,
                               f"a simulated excitation run (noise {noise_q:g} {position} on q, {noise_tau:g} "
                               f"{effort} on tau, seed {seed})", fixed, max_relative_error, say)
