"""The adaptive law's default Gamma comes from the robot, the move and Kd, and the stability check sees the adaptation.

The references: the final point of the reference (a quintic's end, given here), and the adaptation's rate
``lambda_max(Gamma Y^T Kd^-1 Y)`` computed here from the model's public regressor (`Model.regressor_sl`) along the
reference, one sample at a time, by NumPy's eigenvalues of the m-square matrix (not the n-square one the code uses).
"""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import rrr_sym
from rrr_sym import simulate as sim
from rrr_sym.cli.simulate import main
from rrr_sym.control import Adaptation, StabilityWarning, default_gains
from rrr_sym.task import SIMULATE, resolve, setup
from rrr_sym.trajectory import Quintic

#: The scara's 1 s move of issue 24 (the default Gamma = 1 chattered on the wrist and ended 6 rad off, exit 0).
Q0, QF = [0.0, 0.5, 0.05, 0.0], [0.6, -0.5, 0.15, 1.5]


@pytest.fixture(scope="module")
def scara_move():
    return Quintic(Q0, QF, duration=1.0)


def fastest_rate(model, trajectory, Kd, gamma, duration, samples=401) -> float:
    """max_t lambda_max(Gamma Y^T Kd^-1 Y), Y the regressor of every entry along the reference, per sample."""
    t = np.linspace(0.0, duration, samples)
    q, qd, qdd = trajectory.evaluate(t)
    worst = 0.0
    for k in range(samples):
        Y = model.regressor_sl(q[k], qd[k], qd[k], qdd[k])
        worst = max(worst, float(np.linalg.eigvals(gamma * Y.T @ np.diag(1.0 / Kd) @ Y).real.max()))
    return worst


def test_the_scara_one_second_move_tracks_with_the_default_gamma(scara, scara_move):
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        result = sim.simulate(scara, scara_move, "adaptive", duration=2.0)
    assert np.abs(result.q[-1] - np.array(QF)).max() < 1e-4
    assert np.isnan(result.chattering_onset).all()


def test_a_gamma_the_user_chose_beyond_the_bound_warns(scara, scara_move):
    with pytest.warns(StabilityWarning, match=r"^the adaptation: Gamma = 1000 at 1000 Hz is beyond the sampled "
                                              r"loop's bound .* the largest stable Gamma along the move is "):
        sim.simulate(scara, scara_move, "adaptive", duration=1.2, adaptation=Adaptation(gamma=1000.0),
                     position_limits="ignore")


def test_the_largest_stable_gamma_in_the_warning_runs(scara, scara_move):
    with pytest.warns(StabilityWarning) as caught:
        sim.simulate(scara, scara_move, "adaptive", duration=1.2, adaptation=Adaptation(gamma=1.0),
                     position_limits="ignore")
    found = re.search(r"the largest stable Gamma along the move is ([0-9.e+-]+)", str(caught[0].message))
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        result = sim.simulate(scara, scara_move, "adaptive", duration=2.0,
                              adaptation=Adaptation(gamma=0.9 * float(found.group(1))))
    assert np.isnan(result.chattering_onset).all() and np.abs(result.q[-1] - np.array(QF)).max() < 1e-3


@pytest.mark.parametrize("robot", ["rrr", "planar2r", "scara", "puma560", "panda"])
def test_the_default_gamma_is_within_the_sampled_bound_on_every_robot(robot):
    task, where = resolve(SIMULATE, None, {"robot": robot, "controller": "adaptive"})
    model, plant, controller_model, trajectory, gains = setup(task, where)
    Ts = 1.0 / task["control_rate"]
    gamma = float(Adaptation().for_gains(controller_model, trajectory, gains.Kd, task["control_rate"],
                                         task["duration"]).gamma[0])
    rate = fastest_rate(controller_model, trajectory, gains.Kd, gamma, task["duration"])
    # the rule: the fastest rate at min(25 w, 0.5 / Ts), w = 20 rad/s; so Ts a <= 0.5, half the bound 1
    assert rate == pytest.approx(min(25 * 20.0, 0.5 / Ts), rel=2e-2)
    assert Ts * rate < 1.0


def test_the_default_gamma_scales_as_the_square_of_the_parameters(scara, scara_move):
    # Gamma is in the unit of pi squared per joule: every mass and inertia times 10 (pi times 10, torques and Kd
    # times 10) keeps the adaptation's rate Gamma Y^T Kd^-1 Y with Gamma times 10 (100 / 10)
    heavy = rrr_sym.control.scaled_inertia(scara, 10.0)
    Kd = default_gains("adaptive", scara, scara_move).Kd
    light = Adaptation().for_gains(scara, scara_move, Kd, 1000.0, 2.0).gamma[0]
    scaled = Adaptation().for_gains(heavy, scara_move, 10.0 * Kd, 1000.0, 2.0).gamma[0]
    assert scaled == pytest.approx(10.0 * light, rel=1e-9)


def test_entries_the_move_does_not_excite_need_no_division(planar2r):
    # a move of joint 1 alone, held at rest in the plane: the regressor's columns of link 2's LXX (and many more)
    # are zero along it
    move = Quintic([0.0, 0.3], [0.5, 0.3], duration=1.0)
    Kd = default_gains("adaptive", planar2r, move).Kd
    lone = Adaptation(subset=["LXX_2"]).for_gains(planar2r, move, Kd, 1000.0, 2.0)
    assert lone.gamma.tolist() == [1.0]  # nothing excited: the estimate does not move along the reference
    mixed = Adaptation(subset=["LXX_2", "LZZ_1"]).for_gains(planar2r, move, Kd, 1000.0, 2.0)
    assert np.isfinite(mixed.gamma).all() and mixed.gamma[0] > 0
    result = sim.simulate(planar2r, move, "adaptive", duration=1.5, adaptation=Adaptation(subset=["LXX_2"]))
    assert np.allclose(result.pi_hat[:, 0], result.pi_hat[0, 0])


def test_the_default_needs_kd_on_every_joint(scara, scara_move):
    Kd = default_gains("adaptive", scara, scara_move).Kd.copy()
    Kd[1] = 0.0
    with pytest.raises(ValueError, match=r"^default gamma: Kd of joint 2 is 0: .* give gamma$"):
        Adaptation().for_gains(scara, scara_move, Kd, 1000.0)


@pytest.fixture
def eager_rule(monkeypatch):
    """A default rule 40 times faster than the sampled update allows (the refusal's path; the real rule stays
    within the bound on every bundled robot)."""
    from rrr_sym.control import gains
    monkeypatch.setattr(gains, "ADAPTATION_RATE", 1e6)
    monkeypatch.setattr(gains, "ADAPTATION_SAMPLED", 20.0)


def test_an_unstable_default_gamma_is_refused_by_the_library_with_one_that_runs(scara, scara_move, eager_rule):
    with pytest.raises(ValueError, match=r"^adaptation: gamma: the default Gamma of adaptive for scara \(.*\) "
                                         r"makes the sampled loop unstable here: the adaptation: .*; give "
                                         r"Adaptation\(gamma=") as info:
        sim.simulate(scara, scara_move, "adaptive", duration=1.5)
    found = re.search(r"give Adaptation\(gamma=([0-9.e+-]+)\)", str(info.value))
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        result = sim.simulate(scara, scara_move, "adaptive", duration=2.0,
                              adaptation=Adaptation(gamma=float(found.group(1))))
    assert np.isnan(result.chattering_onset).all() and np.abs(result.q[-1] - np.array(QF)).max() < 1e-3


def test_an_unstable_default_gamma_is_refused_by_the_cli_with_a_flag_to_paste(tmp_path, capsys, eager_rule):
    argv = ["--robot", "scara", "--controller", "adaptive", "--q0", "0", "28.6479", "0.05", "0", "--qf", "34.3775",
            "-28.6479", "0.15", "85.9437", "--move-time", "1", "--duration", "1.5", "--quiet"]
    code = main(argv + ["--out", str(tmp_path / "a")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: --gamma (default): the default Gamma of adaptive"), err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "a").exists()
    found = re.search(r"give --gamma ([0-9.e+-]+) ", err)
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        assert main(argv + ["--gamma", found.group(1), "--out", str(tmp_path / "b")]) == 0


@pytest.mark.parametrize("value, message", [
    ("nan", r"^error: --gamma: expected a number in \(0, 1e\+09\], got 'nan'$"),
    ("inf", r"^error: --gamma: expected a number in \(0, 1e\+09\], got 'inf'$"),
    ("0", r"^error: --gamma: expected a number in \(0, 1e\+09\], got '0'$"),
    ("1e300", r"^error: --gamma: expected a number in \(0, 1e\+09\], got '1e300'$"),
])
def test_bad_gammas_are_refused_at_the_door(tmp_path, capsys, value, message):
    code = main(["--robot", "scara", "--controller", "adaptive", "--gamma", value, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and re.match(message, err) and not (tmp_path / "x").exists()


def test_the_library_keeps_a_gamma_the_user_gave(scara, scara_move):
    options = Adaptation(gamma=[2.0])
    assert options.for_gains(scara, scara_move, np.ones(4), 1000.0) is options
    assert Adaptation().gamma is None
