"""What identification refuses to trust: data beyond the robot's limits, noise that swamps the signal, parameters
the robot file fixes at zero, and the solver's rounding in identified.toml.

The references are the robot file's own values (its limits, its true parameters) and torques from the model's
generated inverse dynamics, never the estimator's earlier output.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from references.recordings import excitation_recording as recording
from rrr_sym import identify
from rrr_sym.recording import Recording, check_recording


@pytest.fixture(scope="module")
def plant(rrr):
    """The seed arm carrying 0.5 kg: no friction, no armature, as its robot file."""
    return rrr.with_params(payload=0.5)


#: Torque noise (N m) at which the base estimate, written into the nominal model, keeps the thin links' axial
#: inertias (0.0012 and 0.000375 kg m^2) positive: at 0.02 N m their standard errors are about that size.
QUIET = 0.005


# ----------------------------------------------------------------------------- data beyond the limits

def test_a_recording_in_degrees_is_refused_naming_the_joint_the_time_and_the_limit(rrr, plant):
    good = recording(plant)
    deg = Recording(good.t, np.degrees(good.q), good.tau)
    with pytest.raises(ValueError) as info:
        identify.identify_recordings(rrr, *deg.split(0.75), method="wls")
    text = str(info.value)
    j = int(np.argmax(np.any(np.abs(deg.q) > np.pi * 1.1, axis=0)))  # the first joint beyond, by the file's limits
    assert f"q{j + 1}" in text and "degrees?" in text and "3.14159" in text and " at t = " in text, text
    assert "\n" not in text


def test_a_prismatic_joint_in_millimetres_is_refused_with_the_hint(scara):
    """The scara's quill (joint 3, limits [0, 0.2] m) logged in mm: 1000 times too long, and within the limits
    read as millimetres; the hint names that unit, never degrees (a prismatic joint has none)."""
    t = np.arange(0.0, 1.0, 1e-3)
    q = np.column_stack([0.3 * np.sin(t), 0.2 * np.cos(t), 0.1 + 0.05 * np.sin(3 * t), 0.1 * t])
    mm = q.copy()
    mm[:, 2] *= 1000.0
    with pytest.raises(ValueError) as info:
        check_recording(Recording(t, mm, np.zeros_like(q)), scara)
    text = str(info.value)
    assert "q3 = 100 m" in text and "millimetres?" in text and "degrees?" not in text, text
    check_recording(Recording(t, q, np.zeros_like(q)), scara)  # the same motion in m is the robot's


def test_torques_far_beyond_tau_max_are_refused_naming_the_column(rrr, plant):
    good = recording(plant)
    milli = Recording(good.t, good.q, 1000.0 * good.tau)  # N m written as mN m
    with pytest.raises(ValueError, match=r"tau2 = -?[0-9.e+]+ N m at t = .* beyond 1\.5 x tau_max = 37\.5 N m"):
        identify.identify_recordings(rrr, *milli.split(0.75), method="wls")


def test_a_force_in_millinewtons_is_refused_naming_its_unit(scara):
    t = np.arange(0.0, 1.0, 1e-3)
    q = np.column_stack([0.3 * np.sin(t), 0.2 * np.cos(t), 0.1 + 0.05 * np.sin(3 * t), 0.1 * t])
    tau = np.zeros_like(q)
    tau[:, 2] = 1000.0 * 9.81 * 2.0  # the quill's weight of about 2 kg, in mN
    with pytest.raises(ValueError, match=r"tau3 = 19620 N at .* in N \(not mN, not the motor side\)"):
        check_recording(Recording(t, q, tau), scara)


def test_data_within_the_limits_and_their_margins_are_accepted(rrr, plant):
    good = recording(plant)
    q, tau = good.q.copy(), good.tau.copy()
    q[100, 0] = np.pi + 0.3  # beyond the limit by less than 5 % of the range (0.314 rad)
    tau[200, 1] = -1.49 * 25.0  # a peak within 1.5 tau_max
    check_recording(Recording(good.t, q, tau), rrr)
    q[100, 0] = np.pi + 0.32
    with pytest.raises(ValueError, match=r"recording: q1 = 3.46159 rad at t = 0.1 s \(row 101\) is beyond joint 1's "
                                         r"limits \[-3.14159, 3.14159\] rad by more than 5 % of the range; expected"):
        check_recording(Recording(good.t, q, tau), rrr)


# ----------------------------------------------------------------------------- noise that swamps the signal

def test_noise_that_swamps_the_signal_is_refused_naming_the_worst_parameters(rrr, plant):
    noisy = recording(plant, noise_q=0.05, noise_tau=2.0, scale=0.3)
    with pytest.raises(identify.IdentificationFailed) as info:
        identify.identify_recordings(rrr, *noisy.split(0.75), method="wls")
    text = str(info.value)
    assert "relative standard error" in text and "above 100 %" in text and "\n" not in text
    worst = re.search(r"%\): (\w+) = (\S+) ± (\S+) \((\S+) %\)", text)
    assert worst and worst[1] in rrr.base_parameters.names and float(worst[4]) > 100, text


def test_noise_that_blurs_the_estimate_is_warned_about_with_the_worst_parameters(rrr, plant):
    noisy = recording(plant, noise_q=0.05, noise_tau=2.0)
    result = identify.identify_recordings(rrr, *noisy.split(0.75), method="physical")
    uncertain = [w for w in result.warnings if "relative standard error" in w]
    assert len(uncertain) == 1 and "above 10 %" in uncertain[0]
    # the bound can be raised (or lowered) by the caller
    with pytest.raises(identify.IdentificationFailed, match="above 5 %"):
        identify.identify_recordings(rrr, *noisy.split(0.75), method="wls", max_relative_error=5.0)


def test_quiet_data_give_no_uncertainty_warning(rrr, plant):
    result = identify.identify_recordings(rrr, *recording(plant, noise_tau=QUIET).split(0.75), method="wls")
    assert not [w for w in result.warnings if "relative standard error" in w]
    assert np.all(result.estimate.relative_std_errors < 10.0)
    assert np.all(np.isfinite(result.estimate.relative_std_errors))  # a parameter zero in the arm too


# ----------------------------------------------------------------------------- parameters fixed at zero

def test_wls_on_a_frictionless_arm_estimates_no_friction_and_matches_the_true_parameters(rrr, plant):
    result = identify.identify_recordings(rrr, *recording(plant, noise_tau=QUIET).split(0.75), method="wls",
                                          plant=plant)
    names = result.estimate.names
    assert not [name for name in names if name.startswith(("FV_", "FCP_", "FCN_", "IA_"))], names
    assert set(result.fixed) == {f"{kind}_{j}" for kind in ("IA", "FV", "FCP", "FCN") for j in (1, 2, 3)}
    for k in ("Jm", "B", "Tcp", "Tcn"):
        for j in (1, 2, 3):
            assert result.model.param(f"{k}{j}") == 0.0
    # the independent reference: the base parameters of the simulated arm's own dynamic parameters
    base = rrr.base_parameters
    truth = {name: value for name, value in zip(base.names, base.of(plant.dynamic_parameters()))}
    for name, value, std in zip(names, result.estimate.values, result.estimate.std_errors):
        assert abs(value - truth[name]) < max(5 * std, 2e-3 * abs(truth[name])), (name, value, truth[name], std)


def test_friction_is_estimated_when_the_caller_frees_it(rrr, plant):
    # estimated, the noise gives some of them the wrong sign, which no robot has
    with pytest.raises(identify.IdentificationFailed, match="(friction|motor inertia) >= 0"):
        identify.identify_recordings(rrr, *recording(plant, noise_tau=QUIET).split(0.75), method="wls", fixed=())


def test_only_friction_and_armature_can_be_fixed(rrr, plant):
    with pytest.raises(ValueError, match="fixed: 'M_1' is not a friction or armature parameter"):
        identify.identify_recordings(rrr, *recording(plant).split(0.75), method="wls", fixed=("M_1",))


def test_the_physical_estimate_holds_the_fixed_parameters_at_zero(rrr, plant):
    result = identify.identify_recordings(rrr, *recording(plant).split(0.75), method="physical")
    pi = result.physical.pi.reshape(3, 14)
    assert np.all(pi[:, 10:] == 0.0)


# ----------------------------------------------------------------------------- identified.toml

def test_the_solvers_rounding_is_written_as_zero_and_said_so(rrr):
    params = rrr.with_params(c1z=-1.43e-322, I1yz=3.7e-322, I2xy=-2e-17, c2y=-1.6e-5, I3xy=1.4e-4).params
    text = identify.parameters_text(rrr, params, ["a test"])
    lines = dict(line.split(" = ") for line in text.splitlines() if " = " in line and not line.startswith("#"))
    assert lines["c1z"] == "0.0" and lines["I1yz"] == "0.0" and lines["I2xy"] == "0.0"
    assert float(lines["c2y"]) == -1.6e-5 and float(lines["I3xy"]) == 1.4e-4  # small, and not rounding
    assert "below 1e-12 of the largest of their kind" in text
