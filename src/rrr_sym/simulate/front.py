"""`simulate`: one closed-loop run, its arguments checked and its gains checked for stability first."""
from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from .._core.validate import choice, describe, integer, vector
from ..control import (CONTROLLERS, DEFAULT_BANDWIDTH, REGRESSOR_CONTROLLERS, Gains, GainSchedule, check_integral,
                       check_sliding_gains, default_gains)
from ..control.adaptation_stability import ADAPTATION_FINDING, check_adaptation_rate, largest_stable_gamma
from ..control.stability import StabilityWarning, check_gains, check_sliding_rate
from ..errors import InputError
from ..model import Model
from ..trajectory import check_trajectory
from .checks import check_memory, check_models, law_options
from .graph import controller_periods, gain_segments
from .loop import ClosedLoop
from .position_limits import check_reference, position_limits_mode, warn_beyond
from .reference_loop import python_loop
from .result import joint_types

__all__ = ["simulate", "check_schedule", "stability_findings", "stable_default_gains", "stable_default_gamma",
           "gains_text"]


def simulate(model, trajectory, controller="ctc", Kp=None, Kd=None, Ki=None, duration=None,
             control_rate=1000.0, dt=None, plant=None, controller_model=None, limits=True,
             noise_std=(0.0, 0.0), seed=0, q0=None, qd0=None, integrator="rk4", backend="compiled",
             record_every=1, max_memory=None, adaptation=None, sliding_mode=None, gains=None,
             position_limits="warn"):
    """Simulate the closed loop and return a `SimulationResult`.

    Parameters
    ----------
    model : rrr_sym.Model
        The nominal arm; it is the plant and the controller's model unless
        ``plant`` or ``controller_model`` replace them.
    trajectory : a trajectory of `rrr_sym.trajectory` (``evaluate``, ``casadi``, ``duration``).
    controller : {"ctc", "pdg", "pid", "adaptive", "smc"} or callable
        A built-in law (see `rrr_sym.control`), or
        ``f(t, q, qd, q_d, qd_d, qdd_d) -> tau`` of the user's own (runs the
        Python loop).
    Kp, Kd, Ki : float or array of shape (n,), optional
        Gains (>= 0).  Kp or Kd (or pid's Ki) None, the default: the robot's defaults of
        the built-in controller, `rrr_sym.control.default_gains` of the
        controller's model along the reference (400 and 40 for a controller
        of the user's own); a run whose sampled loop is unstable with them is
        refused, with stable gains to give.  Ki None is otherwise 0; it is for
        ``"pid"`` and ``"ctc"`` (``"pdg"`` refuses a nonzero one).
    duration : float, optional
        Simulated time (s); default the trajectory's duration plus 1 s.
    control_rate : float
        Controller sample rate (Hz); the torque is held between samples.
    dt : float, optional
        Integration step, dividing 1/control_rate (default: equal to it).
    plant, controller_model : rrr_sym.Model, optional
        Replace the plant (e.g. ``model.with_params(payload=0.5)``) or the
        controller's model (e.g. ``control.scaled_inertia(model, 1.2)``).
    limits : bool
        Saturate at the plant's ``tau_max``.
    noise_std : (float, float)
        Standard deviation of the measurement noise on q and on qd (>= 0).
    seed : int
        Seed of the noise (>= 0).
    q0, qd0 : array, optional
        Initial state (default: the reference at t = 0).
    integrator : {"rk4", "adaptive"}
        Fixed-step RK4, or SciPy's DOP853 per period (rtol 1e-10) as a reference.
    backend : {"compiled", "casadi", "python"}
        Compiled C closed loop, the same graph in CasADi's virtual machine, or a Python loop.
    record_every : int
        Keep every this many samples, and the last (see `SimulationResult`;
        the metrics are of every step all the same).
    max_memory : float, optional
        Refuse (ValueError, before any work) a run whose `estimate_memory`
        is more bytes than this; default `memory_limit()` (2 GiB or half the
        machine's memory).
    adaptation : rrr_sym.control.Adaptation, optional
        The options of ``"adaptive"`` (default ``Adaptation()``); refused with another controller.  Its
        gamma None (the default) is `rrr_sym.control.default_gamma` of the
        gains; a run whose sampled adaptation is unstable with it is
        refused, with a gamma to give (`stable_default_gamma`).
    sliding_mode : rrr_sym.control.SlidingMode, optional
        The options of ``"smc"`` (default ``SlidingMode()``); refused with another controller.
    gains : rrr_sym.control.Gains or rrr_sym.control.GainSchedule, optional
        The gains, in place of ``Kp, Kd, Ki`` (which must then not be
        given): a schedule's segments must start on controller
        samples; not with ``smc`` or a controller of the user's own.
    position_limits : {"warn", "stop", "ignore"}
        The plant's joint position limits (``q_limits``; see
        `rrr_sym.simulate.position_limits`): ``"warn"`` (default) refuses a
        reference outside them at a controller sample (ValueError, before
        any work) and warns after the run for each joint that went beyond
        them; ``"stop"`` refuses such a reference too, and the plant meets
        rigid inelastic end stops at its limits (with ``integrator="rk4"``);
        ``"ignore"`` checks and warns of nothing.  The metrics
        ``time_beyond_position_limit`` and ``position_overshoot`` are of
        every run.

    Returns
    -------
    SimulationResult
        Its ``stability`` lists the messages of the stability check
        (empty if none, and for a controller of the user's own; for
        ``adaptive`` and ``smc``, `rrr_sym.control.stability.check_sliding_rate`'s
        and for ``adaptive`` `rrr_sym.control.adaptation_stability.check_adaptation_rate`'s).

    Warns
    -----
    rrr_sym.simulate.position_limits.PositionLimitWarning
        After the run, one per joint that went beyond its position limits
        (naming the time it first did, the largest overshoot and the time
        beyond), or with ``"stop"`` met its end stop.
    rrr_sym.control.stability.StabilityWarning
        One per joint whose sampled loop, linearised along the reference, is
        unstable at these gains and this rate (`rrr_sym.control.stability.check_gains`,
        or for ``adaptive`` and ``smc`` `rrr_sym.control.stability.check_sliding_rate`,
        run before the loop for the built-in controllers; `ClosedLoop.run`
        does not run it, so the tuner's many runs do not pay for it).

    Raises
    ------
    ValueError
        A bad argument (named), ``"pdg"`` with a nonzero ``Ki``, or default
        gains (Kp or Kd not given) whose sampled loop is unstable: the
        message gives gains that are stable (`stable_default_gains`).
    SingularMassMatrix
        The plant's M (or, for ``"ctc"``, the controller model's) is singular
        at the initial state, or at the last finite state of a run that
        became non-finite.
    SimulationDiverged
        The state became non-finite or left `DIVERGENCE_BOUND`.
    """
    if not isinstance(model, Model):
        raise InputError(f"model: expected a rrr_sym.Model (rrr_sym.load), got {describe(model)}")
    plant = model if plant is None else plant
    controller_model = model if controller_model is None else controller_model
    if not isinstance(plant, Model) or plant.name != model.name or plant.n != model.n:
        got = f"{plant.name!r} ({plant.n} joints)" if isinstance(plant, Model) else describe(plant)
        raise InputError(f"plant: expected a model of {model.name!r} ({model.n} joints), got {got}")
    check_models(plant, controller_model)
    n = model.n
    check_trajectory(trajectory, n)
    if not callable(controller):
        controller = choice(controller, CONTROLLERS, "controller")
    adaptation, sliding_mode = law_options(controller, adaptation, sliding_mode)
    backend = choice(backend, ("compiled", "casadi", "python"), "backend")
    integrator = choice(integrator, ("rk4", "adaptive"), "integrator")
    position_limits = position_limits_mode(position_limits)
    if position_limits == "stop" and integrator == "adaptive":
        raise InputError("position_limits: the end stops act after every RK4 step; with integrator='adaptive' "
                         "(one DOP853 solve per period) they cannot: use integrator='rk4' (and a small dt)")
    if duration is None:
        duration = float(trajectory.t0 + trajectory.duration) + 1.0 if hasattr(trajectory, "t0") \
            else float(trajectory.duration) + 1.0
    defaulted = gains is None and (Kp is None or Kd is None or (Ki is None and controller == "pid"))
    if gains is None:
        base = Gains.for_joints(n, 400.0, 40.0) if callable(controller) or not defaulted else \
            default_gains(controller, controller_model, trajectory, duration)
        gains = Gains(*(vector(default if v is None else v, n, name, broadcast=True, lo=0)
                        for v, default, name in ((Kp, base.Kp, "Kp"), (Kd, base.Kd, "Kd"), (Ki, base.Ki, "Ki"))))
    elif not isinstance(gains, (Gains, GainSchedule)):
        raise InputError(f"gains: expected a rrr_sym.control.Gains or GainSchedule, got {describe(gains)}")
    elif any(v is not None for v in (Kp, Kd, Ki)):
        raise InputError("gains: given together with Kp, Kd or Ki; give the gains one way")
    elif gains.Kp.shape[-1] != n:
        raise InputError(f"gains: expected gains for {n} joints, got {gains.Kp.shape[-1]}")
    if isinstance(gains, GainSchedule) and (callable(controller) or controller == "smc"):
        raise InputError("gains: a GainSchedule is for the built-in ctc, pdg, pid and adaptive controllers, got "
                         f"{'a controller of your own' if callable(controller) else 'smc'}")
    check_integral(controller, gains.Ki)
    if isinstance(gains, Gains):
        check_sliding_gains(controller, gains)
    Ts, substeps, K = controller_periods(duration, control_rate, dt)
    record_every = integer(record_every, "record_every", lo=1)
    sigma_q, sigma_qd = vector(noise_std, 2, "noise_std", lo=0)
    seed = integer(seed, "seed", lo=0)
    q0 = None if q0 is None else vector(q0, n, "q0")
    qd0 = None if qd0 is None else vector(qd0, n, "qd0")
    adapted = 0 if adaptation is None else len(adaptation.resolve(controller_model)["columns"])
    check_memory(n, duration, control_rate, record_every, bool(sigma_q or sigma_qd), max_memory, adapted)
    if position_limits != "ignore":
        check_reference(trajectory, plant.q_limits, K, Ts, joint_types(plant))
    noise = None
    if sigma_q or sigma_qd:
        rng = np.random.default_rng(seed)
        noise = rng.standard_normal((K + 1, 2 * n)) * np.repeat([sigma_q, sigma_qd], n)
    switching = None  # smc's (K, phi), resolved once for the stability check and the Python loop
    chosen = adaptation  # gamma None: the default, from these gains
    if adaptation is not None:
        adaptation = adaptation.for_gains(controller_model, trajectory, gains.Kd, control_rate, K * Ts)
    if callable(controller):
        findings = ()
    else:
        findings, switching = stability_findings(plant, controller_model, trajectory, controller, gains, Ts, K * Ts,
                                                 sliding_mode, adaptation)
    adapting = [f for f in findings if f.startswith(ADAPTATION_FINDING)]
    given = (("Kp", Kp), ("Kd", Kd), ("Ki", Ki))
    held = {label: getattr(gains, label) for label, v in given if v is not None} if defaulted else {}
    missing = {label for label, v in given if v is None}
    refuse, stable = refused_defaults(plant, controller_model, trajectory, controller, findings, held, Ts, K * Ts,
                                      sliding_mode, chosen) if defaulted and not callable(controller) else (False, None)
    if refuse:
        raise InputError(f"{'Kd' if Kp is not None else 'Kp' if Kd is not None else 'Kp, Kd'}: the default gains of "
                         f"{controller} for {model.name} ({gains_text(gains, '=')}) make the sampled loop unstable "
                         f"here: {[f for f in findings if f not in adapting][0]}; "
                         + (f"give {gains_text(stable, '=', missing)} (the defaults' design, slowed down until "
                            "stable "
                            "along this reference), or gains of your own" if stable is not None else
                            "no slower version of the defaults' design is stable: give gains of your own"))
    if chosen is not None and chosen.gamma is None and adapting:
        stable = stable_default_gamma(plant, controller_model, trajectory, gains, adaptation, Ts, K * Ts)
        raise InputError(f"adaptation: gamma: the default Gamma of adaptive for {model.name} "
                         f"({adaptation.gamma[0]:.4g}) makes the sampled loop unstable here: {adapting[0]}; "
                         + (f"give Adaptation(gamma={stable:.4g}) (half the largest stable), or a gamma of your own"
                            if stable is not None else "no smaller Gamma is stable: give other gains"))
    for finding in findings:
        warnings.warn(StabilityWarning(finding), stacklevel=2)
    if callable(controller) or backend == "python" or integrator == "adaptive":
        result = python_loop(plant, controller_model, trajectory, controller, gains, Ts, substeps, K, limits,
                             noise, q0, qd0, integrator, record_every, adaptation, switching, position_limits)
    else:
        loop = ClosedLoop(plant, controller_model, trajectory, controller, duration, control_rate, dt, limits,
                          record_every=record_every, noise=noise is not None, max_memory=max_memory,
                          adaptation=adaptation, sliding_mode=sliding_mode,
                          segments=gains.segments if isinstance(gains, GainSchedule) else 1,
                          position_limits=position_limits)
        result = loop.run(gains, q0, qd0, noise, compiled=backend == "compiled")
    result = dataclasses.replace(result, stability=findings)
    warn_beyond(result, position_limits, stacklevel=2)
    return result


def check_schedule(plant, controller_model, trajectory, controller, gains, control_rate, duration,
                   explain: bool = True) -> list:
    """The messages of `check_gains` of every segment of the gains along the whole reference, the segment
    named where there are several.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : str
        A built-in controller without a sliding variable (ctc, pdg, pid).
    gains : Gains or GainSchedule
    control_rate : float
        Hz.
    duration : float
        The run's length (s).
    explain : bool
        As `rrr_sym.control.stability.check_gains`: False for a verdict alone.

    Returns
    -------
    list of str
    """
    segments = gain_segments(gains)
    return [f"segment {j + 1}: {finding.message}" if len(segments) > 1 else finding.message
            for j, g in enumerate(segments)
            for finding in check_gains(plant, controller_model, trajectory, controller, g, control_rate,
                                       duration=duration, explain=explain)]


def stability_findings(plant, controller_model, trajectory, controller: str, gains, Ts: float, duration: float,
                       sliding_mode=None, adaptation=None, explain: bool = True) -> tuple:
    """The stability check of a built-in controller's gains before a run, and smc's switching terms.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : str
        A built-in controller.
    gains : Gains or GainSchedule
    Ts, duration : float
        The controller period and the run's length (s).
    sliding_mode : rrr_sym.control.SlidingMode, optional
        The options of ``smc``.
    adaptation : rrr_sym.control.Adaptation, optional
        The options of ``adaptive`` (its default gamma resolved for ``gains``).
    explain : bool
        False for a verdict alone: the findings of ctc, pdg and pid leave out the largest stable gains and
        the stable control rate (`rrr_sym.control.stability.check_gains`), the searches that cost most.

    Returns
    -------
    findings : tuple of str
        `check_schedule`'s messages, or for ``adaptive`` and ``smc``
        `rrr_sym.control.stability.check_sliding_rate`'s, and for
        ``adaptive`` with ``adaptation``
        `rrr_sym.control.adaptation_stability.check_adaptation_rate`'s (starting with
        `rrr_sym.control.adaptation_stability.ADAPTATION_FINDING`); empty when stable.
    switching : tuple ``(K, phi)`` or None
        ``smc``'s reaching gain and boundary layer.
    """
    if controller not in REGRESSOR_CONTROLLERS:
        return tuple(check_schedule(plant, controller_model, trajectory, controller, gains, 1.0 / Ts, duration,
                                    explain)), None
    switching = None if sliding_mode is None else \
        sliding_mode.resolve(controller_model, trajectory, duration, Ts, gains.Kd)
    findings = [check_sliding_rate(plant, trajectory, g, 1.0 / Ts, duration=duration, switching=switching)
                for g in gain_segments(gains)]
    if adaptation is not None and controller == "adaptive":
        adaptation = adaptation.for_gains(controller_model, trajectory, gains.Kd, 1.0 / Ts, duration)
        columns = adaptation.resolve(controller_model)["columns"]
        findings += [check_adaptation_rate(plant, controller_model, trajectory, g, columns, adaptation.gamma,
                                           1.0 / Ts, duration) for g in gain_segments(gains)]
    return tuple(dict.fromkeys(f for group in findings for f in group)), switching


def stable_default_gamma(plant, controller_model, trajectory, gains, adaptation, Ts: float, duration: float):
    """Half the largest stable Gamma (`rrr_sym.control.adaptation_stability.largest_stable_gamma`) for these gains.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
    trajectory : a trajectory of `rrr_sym.trajectory`
    gains : Gains or GainSchedule
    adaptation : rrr_sym.control.Adaptation
        With its gamma resolved (`rrr_sym.control.Adaptation.for_gains`), one number.
    Ts, duration : float
        The controller period and the run's length (s).

    Returns
    -------
    float or None
        None when no Gamma down to 1e-12 of it is stable (the loop on s alone is not).
    """
    columns = adaptation.resolve(controller_model)["columns"]
    f = min(largest_stable_gamma(plant, controller_model, trajectory, g, columns, adaptation.gamma, 1.0 / Ts,
                                 duration) for g in gain_segments(gains))
    return None if not np.isfinite(f) else 0.5 * f * float(adaptation.gamma[0])


def refused_defaults(plant, controller_model, trajectory, controller: str, findings, held: dict, Ts: float,
                     duration: float, sliding_mode=None, adaptation=None, design_model=None) -> tuple:
    """Whether default gains with these `stability_findings` are refused, and the stable gains to give instead.

    Refused when the defaults make the loop unstable (a finding that is not the adaptation's).  When no
    defaults beside the gains the user holds are stable, those are what makes it so: not refused, and the run
    warns as for gains the user chose.

    Parameters
    ----------
    findings : sequence of str
        `stability_findings` of the gains (the defaults with ``held``).
    held : dict
        The gains the user gave (`stable_default_gains`).
    plant, controller_model, trajectory, controller, Ts, duration, sliding_mode, adaptation, design_model
        As `stable_default_gains`.

    Returns
    -------
    tuple ``(refused, stable)``
        ``stable``: `stable_default_gains`, or None (also when no finding is the gains').
    """
    if all(f.startswith(ADAPTATION_FINDING) for f in findings):
        return False, None
    stable = stable_default_gains(plant, controller_model, trajectory, controller, Ts, duration, sliding_mode,
                                  adaptation, held, design_model)
    return stable is not None or not held, stable


def stable_default_gains(plant, controller_model, trajectory, controller: str, Ts: float, duration: float,
                         sliding_mode=None, adaptation=None, held=None, design_model=None):
    """The default gains' design (`rrr_sym.control.default_gains`) at a bandwidth low enough to be stable.

    A gamma the user gave is not the defaults' to answer for: the check
    leaves the adaptation out then (its finding warns).  The bandwidth is
    lowered from `rrr_sym.control.DEFAULT_BANDWIDTH` to the largest (halved
    down to 1e-4 of it, then bisected within 5 %) whose sampled loop passes
    `stability_findings` along the reference, and halved (a margin, as the tuner's
    `rrr_sym.tune.STABILITY_MARGIN`: a loop just inside the bound is stable
    but rings).  When no bandwidth is (the integral of ``pid`` breaks the
    continuous-time bound ``Ki < Kp Kd g``, which the bandwidth does not
    move), the default Kp and Kd with Ki lowered the same way.

    Parameters
    ----------
    plant, controller_model : rrr_sym.Model
    trajectory : a trajectory of `rrr_sym.trajectory`
    controller : str
        A built-in controller.
    Ts, duration : float
        The controller period and the run's length (s).
    sliding_mode : rrr_sym.control.SlidingMode, optional
        The options of ``smc``.
    adaptation : rrr_sym.control.Adaptation, optional
        The options of ``adaptive``; a default gamma follows each trial's gains.
    held : dict, optional
        The gains the user gave (``{"Ki": array}``): every trial keeps them, so the gains returned are stable
        with them; None when no trial is (then the user's gains are what makes the loop unstable).
    design_model : rrr_sym.Model, optional
        The model the defaults are designed from (default ``controller_model``; the task layer's is the
        controller's model before ``model_error``).

    Returns
    -------
    Gains or None
        None when no bandwidth down to 1e-4 of the default is stable.
    """
    if adaptation is not None and adaptation.gamma is not None:
        adaptation = None

    held = {label: value for label, value in (held or {}).items() if value is not None}
    design_model = controller_model if design_model is None else design_model

    def keep(gains) -> Gains:
        return Gains(*(held.get(label, getattr(gains, label)) for label in ("Kp", "Kd", "Ki")))

    def stable(gains) -> bool:
        try:
            return not stability_findings(plant, controller_model, trajectory, controller, keep(gains), Ts,
                                          duration, sliding_mode, adaptation, explain=False)[0]
        except InputError:  # smc: no room for the boundary layer at this Kd
            return False

    def design(w):
        return default_gains(controller, design_model, trajectory, duration, bandwidth=w)

    w = _largest_stable(lambda w: stable(design(w)), DEFAULT_BANDWIDTH[controller])
    if w is not None:
        slower = keep(design(0.5 * w))
        return slower if stable(slower) else None
    # the integral alone (Ki < Kp Kd g in continuous time, whatever the bandwidth): lower Ki at the default's Kp, Kd
    base = design(None)
    if np.any(base.Ki) and "Ki" not in held:
        share = _largest_stable(lambda s: stable(Gains(base.Kp, base.Kd, base.Ki * s)), 1.0)
        if share is not None:
            return keep(Gains(base.Kp, base.Kd, base.Ki * 0.5 * share))
    return None


#: How far `stable_default_gains` lowers a bandwidth or an integral gain (a factor of the default's), and how
#: closely it finds the largest stable one (a relative step).
_SEARCH_FLOOR, _SEARCH_STEP = 1e-4, 0.05


def _largest_stable(stable, top: float):
    """The largest ``x`` below ``top`` (which is not stable) with ``stable(x)``: halved until stable, down to
    ``_SEARCH_FLOOR top``, then bisected in ``log x`` within `_SEARCH_STEP`; None when none is stable.

    Stability need not be monotone in ``x`` (beside gains the user holds, a low bandwidth breaks ``Kp Ts < 2 Kd``),
    so the search walks down from ``top`` to the first stable ``x`` and refines that edge.
    """
    high = top
    while high > _SEARCH_FLOOR * top:
        low = 0.5 * high
        if stable(low):
            while high / low > 1.0 + _SEARCH_STEP:
                mid = math.sqrt(low * high)
                low, high = (mid, high) if stable(mid) else (low, mid)
            return low
        high = low
    return None


def gains_text(gains, sep: str = " ", only=None) -> str:
    """``Kp=[1.5, 2.25], Kd=[0.3, 0.45]`` (``sep`` "="), or ``--kp 1.5 2.25 --kd 0.3 0.45`` (``sep`` " "): 4
    digits, and Ki where it is not all zero.

    Parameters
    ----------
    gains : Gains
    sep : {"=", " "}
        The library's arguments, or the command lines' flags.
    only : collection of str, optional
        The gains to show (``{"Kp", "Kd"}``: those the user did not give); all by default.
    """
    def values(v):
        return [float(f"{x:.4g}") for x in v]
    names = (("kp", "Kp"), ("kd", "Kd")) + ((("ki", "Ki"),) if np.any(gains.Ki) else ())
    names = tuple((name, label) for name, label in names if only is None or label in only)
    if sep == "=":
        return ", ".join(f"{label}={values(getattr(gains, label))}" for _, label in names)
    return " ".join(f"--{name} " + " ".join(f"{x:g}" for x in values(getattr(gains, label))) for name, label in names)
