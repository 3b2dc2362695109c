"""Identification: excitation design, recordings, estimators, identified.toml, and the command line.

The references are independent of the estimators: torques from the model's
generated inverse dynamics (not from the regressor), the statistics of
least squares over seeded noise, closed-form derivatives of a sine, and the
limits of the robot file checked on a grid of its own.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import rrr_sym
from rrr_sym import identify
from rrr_sym.control import scaled_inertia
from rrr_sym.excitation import FourierTrajectory, design_excitation, read_excitation
from rrr_sym.recording import Recording, Samples, process, read_recording

#: Per-joint torque noise (N m) of the synthetic data: different per joint, as WLS assumes.
SIGMA = np.array([0.05, 0.02, 0.01])


@pytest.fixture(scope="module")
def plant(rrr):
    """The seed arm with every kind of parameter nonzero (so every base parameter is), and a payload."""
    return rrr.with_params(payload=0.5, c1x=0.01, c1z=0.02, c2y=0.015, c2z=-0.01, c3y=0.012, c3z=0.008,
                           I1xy=1e-4, I2xz=2e-4, I3yz=-1e-4, Jm1=2e-5, Jm2=3e-5, Jm3=1e-5, G1=50.0, G2=80.0,
                           G3=40.0, B1=1e-4, B2=2e-4, B3=5e-5, Tcp1=2e-3, Tcn1=-3e-3, Tcp2=1e-3, Tcn2=-1.5e-3,
                           Tcp3=1e-3, Tcn3=-5e-4)


@pytest.fixture(scope="module")
def states():
    """Seeded general states, every velocity away from zero in both directions."""
    rng = np.random.default_rng(7)
    N = 200
    q = rng.uniform(-np.pi, np.pi, (N, 3))
    qd = rng.uniform(0.2, 2.0, (N, 3)) * rng.choice([-1.0, 1.0], (N, 3))
    qdd = rng.uniform(-5.0, 5.0, (N, 3))
    return q, qd, qdd


def test_noise_free_data_give_the_base_parameters_to_1e_8(rrr, plant, states):
    q, qd, qdd = states
    tau = plant.inverse_dynamics(q, qd, qdd)  # the generated dynamics, not Y pi
    Yb = rrr.regressor_base(q, qd, qdd)
    truth = rrr.base_parameters.of(plant.dynamic_parameters())
    assert np.all(np.abs(truth) > 1e-6)  # a test of every parameter, none hidden by a zero
    for method in ("ols", "wls"):
        noisy_free = tau + 1e-13 * np.random.default_rng(0).standard_normal(tau.shape)  # WLS needs a residual
        est = identify.least_squares(Yb, noisy_free if method == "wls" else tau, method, rrr.base_parameters.names)
        np.testing.assert_allclose(est.values, truth, rtol=1e-8, atol=0)
        assert est.names == rrr.base_parameters.names and est.rows == 3 * len(q)


def test_true_values_lie_within_three_standard_errors_in_95_percent(rrr, plant, states):
    q, qd, qdd = states
    tau = plant.inverse_dynamics(q, qd, qdd)
    Yb = rrr.regressor_base(q, qd, qdd)
    truth = rrr.base_parameters.of(plant.dynamic_parameters())
    inside = {"ols": [], "wls": []}
    ratios, values, reported = [], [], []
    for run in range(50):
        rng = np.random.default_rng(1000 + run)
        noise = rng.standard_normal(tau.shape)
        for method, sigma in (("ols", np.full(3, 0.02)), ("wls", SIGMA)):  # OLS assumes one variance
            est = identify.least_squares(Yb, tau + noise * sigma, method)
            inside[method].append(np.abs(est.values - truth) <= 3 * est.std_errors)
            if method == "wls":
                ratios.append(est.sigma / SIGMA)
                values.append(est.values)
                reported.append(est.std_errors)
                assert est.condition_number > 1 and np.all(est.relative_std_errors > 0)
    for method, hits in inside.items():
        share = np.mean(hits)
        assert share >= 0.95, f"{method}: {share:.3f} of the estimates within 3 standard errors"
    # the per-joint noise WLS weighs by is the noise that was added
    np.testing.assert_allclose(np.mean(ratios, axis=0), 1.0, atol=0.03)
    # and the standard errors are the spread of the estimates over the runs, not just an upper bound on it (50
    # runs estimate a standard deviation to about 10 %): too small by 1.5 would still pass the 95 % above
    spread = np.std(values, axis=0, ddof=1) / np.mean(reported, axis=0)
    assert 0.7 < spread.min() and spread.max() < 1.3, spread


def test_wls_beats_ols_when_the_joints_are_unequally_noisy(rrr, plant, states):
    q, qd, qdd = states
    tau = plant.inverse_dynamics(q, qd, qdd)
    Yb = rrr.regressor_base(q, qd, qdd)
    truth = rrr.base_parameters.of(plant.dynamic_parameters())
    # the parameters of links 2 and 3 appear in the rows of every joint, joint 1's noisy ones too
    outer = np.array([not name.rstrip("R").endswith("_1") for name in rrr.base_parameters.names])
    err = {"ols": 0.0, "wls": 0.0}
    for run in range(20):
        noisy = tau + np.random.default_rng(run).standard_normal(tau.shape) * np.array([0.5, 0.02, 0.01])
        for method in err:
            err[method] += np.sum((identify.least_squares(Yb, noisy, method).values - truth)[outer] ** 2)
    assert err["wls"] < 0.5 * err["ols"]


def _samples(plant, states, seed=3):
    q, qd, qdd = states
    tau = plant.inverse_dynamics(q, qd, qdd) + np.random.default_rng(seed).standard_normal(q.shape) * SIGMA
    return Samples(np.arange(len(q)) * 0.01, q, qd, qdd, tau)


def test_physical_estimate_is_consistent_and_fits_to_the_noise(rrr, plant, states, tmp_path):
    nominal = scaled_inertia(rrr, 1.2)
    samples = _samples(plant, states)
    est = identify.physical_estimate(nominal, samples)
    for J in est.pseudo_inertias:
        assert np.linalg.eigvalsh(J).min() >= -1e-12
    np.testing.assert_allclose(est.residual_rms / SIGMA, 1.0, atol=0.15)  # within the noise, not below it
    # the written parameters load, and the model reproduces the plant's torques at other states
    path = identify.write_parameters(tmp_path / "identified.toml", rrr, est.params, ["a test"])
    text = path.read_text()
    assert text.startswith("# a test\n") and "[parameters]" in text and "payload = 0.0" in text
    model = rrr.with_params(**identify.read_parameters(path, rrr))
    for i in range(3):  # the loaded model's own pseudo-inertias, from its p
        assert np.linalg.eigvalsh(identify.pseudo_inertia(model.dynamic_parameters()[14 * i:])).min() >= -1e-12
    rng = np.random.default_rng(11)
    q, qd, qdd = rng.uniform(-2, 2, (3, 100, 3))
    residual = model.inverse_dynamics(q, qd, qdd) - plant.inverse_dynamics(q, qd, qdd)
    assert np.all(np.sqrt((residual ** 2).mean(axis=0)) < 0.6 * SIGMA)
    assert est.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def test_physical_estimate_keeps_the_sign_of_friction_and_armature(rrr, states):
    # a plant without friction or armature: an unconstrained fit would give some of them the wrong sign
    samples = _samples(rrr.with_params(payload=0.5), states, seed=5)
    est = identify.physical_estimate(rrr, samples)
    pi = est.pi.reshape(3, 14)
    assert np.all(pi[:, 10:13] >= 0) and np.all(pi[:, 13] <= 0)
    rrr.with_params(est.params)  # a robot's parameters


def test_parameters_written_back_hold_the_payload_in_the_last_link(rrr, plant, states):
    p = identify.parameters_of(rrr, plant.dynamic_parameters())
    model = rrr.with_params(p)
    assert model.param("payload") == 0.0 and model.param("m3") == pytest.approx(plant.param("m3") + 0.5)
    q, qd, qdd = states
    np.testing.assert_allclose(model.inverse_dynamics(q, qd, qdd), plant.inverse_dynamics(q, qd, qdd),
                               rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("text, expected", [
    ("", "an empty file"),
    ("m1 = 1.0\n", "expected a key robot = \"rrr\""),
    ('robot = "planar2r"\n[parameters]\nm1 = 1.0\n', "the parameters are for 'planar2r', not 'rrr'"),
    ('robot = 3\n[parameters]\nm1 = 1.0\n', "the parameters are for 3, not 'rrr'"),
    ('robot = "rrr"\nm1 = 1.0\n', "expected a [parameters] table"),
    ('robot = "rrr"\n' "[parameters]\nmass1 = 1.0\n", "parameters.mass1: unknown parameter of rrr"),
    ('robot = "rrr"\n' "[parameters]\nm1 = nan\n", "parameters.m1: expected a finite number"),
    ('robot = "rrr"\n' "[parameters]\nm1 = inf\n", "parameters.m1: expected a finite number"),
    ('robot = "rrr"\n' "[parameters]\nm1 = true\n", "parameters.m1: expected a number"),
    ('robot = "rrr"\n' "[parameters]\nm1 = \"1\"\n", "parameters.m1: expected a number"),
    ('robot = "rrr"\n' "[parameters]\nm1 = -1.0\n", "m1 = -1: expected a mass >= 0"),
    ('robot = "rrr"\n' "[parameters]\n", "the [parameters] table is empty"),
    ('robot = "rrr"\n' "[parameters]\nm1 = 1.0\n[other]\nx = 1\n", "unknown key 'other'"),
    ("[parameters\n", "not valid TOML"),
])
def test_bad_parameter_files_are_refused_naming_the_key(rrr, tmp_path, text, expected):
    path = tmp_path / "identified.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        identify.read_parameters(path, rrr)
    assert expected in str(info.value) and str(path) in str(info.value) and "\n" not in str(info.value)


def test_excitation_design_improves_the_condition_number_within_every_limit(rrr):
    design = design_excitation(rrr, harmonics=3, period=6.0, samples=60, seed=2, max_iter=40)
    assert design.condition_number < design.start_condition_number
    traj = design.trajectory
    t = np.linspace(0.0, traj.duration, 6001)
    q, qd, qdd = traj.evaluate(t)
    assert np.all(q >= np.maximum(rrr.q_limits[:, 0], -np.pi)) and np.all(q <= np.minimum(rrr.q_limits[:, 1], np.pi))
    assert np.all(np.abs(qd) <= rrr.qd_max) and np.all(np.abs(qdd) <= 5.0)
    assert np.all(np.abs(rrr.inverse_dynamics(q, qd, qdd)) <= rrr.tau_max)
    # the reported number is cond of the stacked base regressor (an independent stack here)
    ts = np.arange(60) * (traj.period / 60)
    W = np.vstack(rrr.regressor(*traj.evaluate(ts))[..., rrr.base_parameters.columns])
    assert design.condition_number == pytest.approx(np.linalg.cond(W), rel=1e-9)


@pytest.fixture
def ctrl_c_at_iteration_2(monkeypatch):
    """Ctrl-C arrives while IPOPT's iteration callback runs at its third call (iteration 2), as in a terminal."""
    import signal

    from rrr_sym._core.ipopt import StopWhenInterrupted

    calls = []

    def eval_pressed(self, arg):
        calls.append(1)
        if len(calls) == 3:
            signal.raise_signal(signal.SIGINT)  # the handler in place runs here
        return original(self, arg)

    original = StopWhenInterrupted.eval
    monkeypatch.setattr(StopWhenInterrupted, "eval", eval_pressed)
    return calls


def test_ctrl_c_stops_the_excitation_design_at_the_end_of_the_iteration(rrr, ctrl_c_at_iteration_2):
    with pytest.raises(KeyboardInterrupt, match="^excitation design interrupted after 2 IPOPT iterations$"):
        design_excitation(rrr, harmonics=3, period=6.0, samples=60, seed=2, max_iter=40)
    assert len(ctrl_c_at_iteration_2) == 3  # IPOPT asked no more


def test_ctrl_c_stops_the_physical_estimate_at_the_end_of_the_iteration(rrr, states, ctrl_c_at_iteration_2):
    samples = _samples(rrr.with_params(payload=0.5), states, seed=5)
    with pytest.raises(KeyboardInterrupt, match="^the physically consistent estimate interrupted after 2 IPOPT "
                                                "iterations$"):
        identify.physical_estimate(rrr, samples)
    assert len(ctrl_c_at_iteration_2) == 3


def test_fourier_trajectory_starts_at_rest_and_its_rates_are_its_derivatives():
    rng = np.random.default_rng(4)
    a, b = rng.uniform(-1, 1, (2, 2, 4))
    l = np.arange(1, 5)
    a[:, 0] -= a.sum(axis=1)
    b[:, 0] -= (l * b).sum(axis=1)
    traj = FourierTrajectory([0.1, -0.2], a, b, period=3.0, periods=2)
    for t in (-1.0, 0.0, 6.0, 7.5):  # at rest before, at and after
        q, qd, qdd = traj.evaluate(t)
        np.testing.assert_allclose(q, traj.start, atol=1e-12)
        assert np.all(qd == 0) and np.all(qdd == 0)
    h = 1e-5
    t = np.linspace(0.1, 5.9, 50)
    q_p, q_m = traj.evaluate(t + h)[0], traj.evaluate(t - h)[0]
    qd_p, qd_m = traj.evaluate(t + h)[1], traj.evaluate(t - h)[1]
    _, qd, qdd = traj.evaluate(t)
    np.testing.assert_allclose((q_p - q_m) / (2 * h), qd, atol=1e-7)
    np.testing.assert_allclose((qd_p - qd_m) / (2 * h), qdd, atol=1e-6)
    import casadi

    T = casadi.SX.sym("t")
    f = casadi.Function("f", [T], list(traj.casadi(T)))
    for tk in (-0.5, 0.7, 3.3, 6.0, 9.0):
        for sym, num in zip(f(tk), traj.evaluate(tk)):
            np.testing.assert_allclose(np.array(sym).ravel(), num, atol=1e-14)
    with pytest.raises(ValueError, match="joint 1: expected coefficients that start at rest"):
        FourierTrajectory([0.0, 0.0], a + 0.1, b, period=3.0)


def test_excitation_file_round_trip_and_refusals(tmp_path):
    a = np.array([[0.3, -0.3], [0.2, -0.2]])
    b = np.array([[0.2, -0.1], [0.0, 0.0]])
    traj = FourierTrajectory([0.1, 0.2], a, b, period=4.0)
    back = read_excitation(traj.save(tmp_path / "e.toml"), n=2)
    for name in ("q0", "a", "b"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    with pytest.raises(ValueError, match="expected an excitation for 3 joints"):
        read_excitation(tmp_path / "e.toml", n=3)
    (tmp_path / "bad.toml").write_text("[excitation]\nperiod = nan\nperiods = 1\nq0 = [0.0]\na = [[0.0]]\n"
                                       "b = [[0.0]]\n")
    with pytest.raises(ValueError, match="period: expected a finite number"):
        read_excitation(tmp_path / "bad.toml")


def test_processing_recovers_the_derivatives_of_a_noisy_sine():
    fs, f = 1000.0, 0.4
    t = np.arange(0, 10, 1 / fs)
    w = 2 * np.pi * f
    q = np.column_stack([np.sin(w * t), 0.5 * np.cos(w * t)])
    noisy = q + 1e-4 * np.random.default_rng(0).standard_normal(q.shape)
    s = process(Recording(t, noisy, q.copy()), cutoff=5.0)
    np.testing.assert_allclose(s.qd[:, 0], w * np.cos(w * s.t), atol=2e-3)
    np.testing.assert_allclose(s.qdd[:, 1], -0.5 * w ** 2 * np.cos(w * s.t), atol=2e-2)
    assert s.t[0] >= 0.4 - 1e-12 and s.t[-1] <= 10 - 0.4  # the filter's ends dropped
    assert "cutoff 5 Hz" in s.filter and "order 4" in s.filter


def test_processing_keeps_a_slow_signal_at_a_high_sample_rate():
    """At 20 kHz with a 0.5 Hz cutoff a Butterworth filter in polynomial form moves a 0.05 Hz sine by 0.6 rad."""
    fs, f = 20000.0, 0.05
    t = np.arange(0, 24, 1 / fs)
    w = 2 * np.pi * f
    q = np.column_stack([np.sin(w * t)])
    s = process(Recording(t, q, q.copy()), cutoff=0.5, decimate=100)
    np.testing.assert_allclose(s.q[:, 0], np.sin(w * s.t), atol=1e-4)
    np.testing.assert_allclose(s.qdd[:, 0], -w ** 2 * np.sin(w * s.t), atol=1e-3)  # rounding / h^2


def test_recording_round_trips_through_csv_and_npz(tmp_path):
    rng = np.random.default_rng(1)
    rec = Recording(np.arange(100) * 1e-3, rng.standard_normal((100, 3)), rng.standard_normal((100, 3)))
    for name in ("r.csv", "r.npz"):
        path = getattr(rec, "to_csv" if name.endswith("csv") else "to_npz")(tmp_path / name)
        back = read_recording(path, n=3)
        for key in ("t", "q", "tau"):
            np.testing.assert_array_equal(getattr(back, key), getattr(rec, key))
    assert (tmp_path / "r.csv").read_text().splitlines()[0] == "t,q1,q2,q3,tau1,tau2,tau3"


def _csv(rows, header="t,q1,q2,tau1,tau2"):
    return header + "\n" + "\n".join(",".join(str(x) for x in row) for row in rows) + "\n"


GOOD = [[k * 0.001, 0.1, 0.2, 0.3, 0.4] for k in range(60)]


@pytest.mark.parametrize("text, expected", [
    ("", "the recording is empty"),
    (_csv(GOOD, "t,q1,q2,tau1"), "column 'tau2' is missing"),
    (_csv(GOOD, "time,q1,q2,tau1,tau2"), "column 't' is missing"),
    (_csv([r[:4] + ["nan"] for r in GOOD]), "tau2: expected finite numbers, got nan at row 1"),
    (_csv([[0.05 - r[0]] + r[1:] for r in GOOD]), "t: expected strictly increasing times"),
    (_csv([r[:1] + ["x"] + r[2:] for r in GOOD]), "line 2: expected numbers, got 'x'"),
    (_csv(GOOD[:10]), "expected at least 50 samples, got 10"),
    (_csv(GOOD[:30] + [[r[0] + 0.01] + r[1:] for r in GOOD[30:]]), "expected evenly spaced times"),
    (_csv(GOOD, "t,q1,q2,q3,tau1,tau2,tau3")[:40], "line 2: expected 7 values"),
    (_csv(GOOD, "t [s],q1 [deg],q2 [deg],tau1 [N m],tau2 [N m]"), "column 'q1 [deg]': expected SI units (rad or m)"),
])
def test_bad_recordings_are_refused_in_one_line(tmp_path, text, expected):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        read_recording(path, n=2)
    message = str(info.value)
    assert expected in message and str(path) in message and "\n" not in message


def test_a_recording_of_another_robot_and_a_bad_npz_are_refused(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text(_csv(GOOD))
    with pytest.raises(ValueError, match="expected a recording of 3 joints, got 2"):
        read_recording(path, n=3)
    np.savez(tmp_path / "r.npz", t=np.arange(60.0), q=np.zeros((60, 3)))
    with pytest.raises(ValueError, match="array 'tau' is missing"):
        read_recording(tmp_path / "r.npz", n=3)
    with pytest.raises(ValueError, match="cannot read the recording"):
        read_recording(tmp_path / "missing.csv")


def test_a_simulation_results_csv_reads_as_a_recording(rrr, tmp_path):
    from rrr_sym.simulate import simulate
    from rrr_sym.trajectory import Quintic

    result = simulate(rrr, Quintic([0, 0.3, -0.6], [0.4, 0.5, -0.4], duration=0.2), duration=0.2)
    back = read_recording(result.to_csv(tmp_path / "results.csv"), n=3)  # SI columns named with units
    np.testing.assert_array_equal(back.q, result.q)
    np.testing.assert_array_equal(back.tau, result.tau)


# ----------------------------------------------------------------------------- the command lines

def _excitation_recording(plant, seed, path):
    """A measured-like recording of a Fourier trajectory, torques from the plant's inverse dynamics."""
    a = np.array([[0.6, -0.5, -0.1], [0.5, 0.2, -0.7], [-0.8, 0.6, 0.2]])
    b = np.array([[0.4, -0.5, 0.2], [-0.6, 0.6, -0.2], [0.3, 0.3, -0.3]])
    traj = FourierTrajectory([0.0, 0.3, -0.5], a, b, period=6.0)
    t = np.arange(0, 12.0, 1e-3)
    q, qd, qdd = traj.evaluate(t % traj.period)
    rng = np.random.default_rng(seed)
    tau = plant.inverse_dynamics(q, qd, qdd) + 0.01 * rng.standard_normal(q.shape)
    return Recording(t, q + 1e-5 * rng.standard_normal(q.shape), tau).to_csv(path)


@pytest.mark.slow
def test_identify_from_data_and_simulate_with_the_identified_parameters(rrr, tmp_path, capsys):
    from rrr_sym.cli.identify import main
    from rrr_sym.cli.simulate import main as simulate

    plant = rrr.with_params(payload=0.5)
    data = _excitation_recording(plant, 0, tmp_path / "data.csv")
    out = tmp_path / "out"
    assert main(["--data", str(data), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["identified.toml", "report.md", "validation_torque.png"]
    report = (out / "report.md").read_text()
    assert "## Base parameters (WLS)" in report and "rel. std. error (%)" in report and "Condition number" in report
    toml = (out / "identified.toml").read_text()
    assert "# data: " + str(data) in toml and "# method: physical" in toml
    identified = rrr.with_params(**identify.read_parameters(out / "identified.toml", rrr))
    rng = np.random.default_rng(2)
    q, qd, qdd = rng.uniform(-1.5, 1.5, (3, 50, 3))
    rms = np.sqrt(((identified.inverse_dynamics(q, qd, qdd) - plant.inverse_dynamics(q, qd, qdd)) ** 2).mean())
    assert rms < 0.01  # the noise on tau
    capsys.readouterr()
    runs = {}
    for label, extra in (("identified", ["--controller-params", str(out / "identified.toml")]), ("nominal", [])):
        folder = tmp_path / label
        assert simulate(["--payload", "0.5", "--out", str(folder), "--quiet", *extra]) == 0
        summary = json.loads((folder / "summary.json").read_text())
        runs[label] = np.abs(summary["metrics"]["final_error"])
        assert summary["task"].get("controller_params") == (extra[1] if extra else None)
    assert runs["identified"][2] <= runs["nominal"][2] / 10


def test_controller_params_combine_with_model_error(rrr, tmp_path):
    from rrr_sym.cli import simulate as cli

    path = identify.write_parameters(tmp_path / "p.toml", rrr, rrr.with_params(m3=1.0).params)
    task, where = cli.build_task(cli.parser().parse_args(["--controller-params", str(path), "--model-error",
                                                          "0.5", "--out", str(tmp_path / "o")]))
    _, plant, controller_model, _, _ = cli.setup(task, where)
    assert controller_model.param("m3") == pytest.approx(1.5) and plant.param("m3") == pytest.approx(0.8)


@pytest.mark.parametrize("argv, expected", [
    (["--harmonics", "2.5"], "--harmonics: expected an integer in [1, 20], got '2.5'"),
    (["--period", "nan"], "--period: expected a number in [0.5, 500] (s), got 'nan'"),
    (["--noise", "inf", "0"], "--noise: expected 2 numbers in [0, 1000], got 'inf 0'"),
    (["--payload", "abc"], "--payload: expected a number in [0, 1000] (kg), got 'abc'"),
    (["--data", "MISSING"], "missing.csv: cannot read the recording"),
    (["--data", "EMPTY"], "the recording is empty"),
    (["--validation", "EMPTY"], "--validation: needs --data"),
    (["--data", "EMPTY", "--harmonics", "3"], "--harmonics: the recording of --data sets the plant"),
    (["--robot", "nobody"], "--robot: "),
    (["--data", "EMPTY", "--seed", "3"], "--seed: the recording of --data sets the plant"),
    (["--data", "TWICE"], "column 'q1' appears 2 times in the header"),
    (["--data", "BOM"], "the recording is empty"),
    (["--data", "SHORT"], "120 samples are too few to hold out its last quarter for validation"),
    (["--cutoff", "1e-9"], "--cutoff: 1e-09 Hz for the excitation run: 10001 samples at 1000 Hz are too few"),
    (["--cutoff", "600"], "--cutoff: 600 Hz for the excitation run: expected a value < 500 Hz"),
])
def test_bad_flags_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, argv, expected):
    from rrr_sym.cli.identify import main

    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "twice.csv").write_text("t,q1,q2,q3,q1,tau1,tau2,tau3\n" + "0,1,2,3,4,5,6,7\n" * 3)
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf\n")
    Recording(np.arange(120) * 1e-3, np.zeros((120, 3)), np.zeros((120, 3))).to_csv(tmp_path / "short.csv")
    files = {"MISSING": "missing.csv", "EMPTY": "empty.csv", "TWICE": "twice.csv", "BOM": "bom.csv",
             "SHORT": "short.csv"}
    argv = [str(tmp_path / files[a]) if a in files else a for a in argv]
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and expected in err and "\n" not in err
    assert not out.exists()


@pytest.mark.parametrize("command", ["simulate", "tune"])
def test_bad_controller_params_exit_2_before_any_run(tmp_path, capsys, command):
    import importlib

    main = importlib.import_module(f"rrr_sym.cli.{command}").main
    (tmp_path / "p.toml").write_text('robot = "rrr"\n[parameters]\nI3xx = -1.0\n')
    assert main(["--controller-params", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --controller-params: ") and "positive semidefinite" in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_identify_model_checks_its_arguments_before_any_work(rrr):
    for kwargs, expected in (({"noise_q": float("nan")}, "noise_q: expected a finite number"),
                             ({"method": "lsq"}, "method: expected one of ols, wls, physical"),
                             ({"cutoff": 600.0}, "cutoff: expected a value < 500 Hz"),
                             ({"harmonics": 0}, "harmonics: expected an integer >= 1")):
        with pytest.raises(ValueError, match=expected.replace("(", r"\(")):
            identify.identify_model(rrr.with_params(payload=0.5), rrr, **kwargs)
    with pytest.raises(ValueError, match="plant: expected a rrr_sym.Model"):
        identify.identify_model("rrr", rrr)


def test_ctrl_c_leaves_nothing_written(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "rrr_sym.identify", "--out", str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # the design has begun
        assert line.startswith("designing the excitation")
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130 and err.strip().splitlines()[-1] == "interrupted"
    assert not out.exists()


def test_data_that_leave_a_parameter_undetermined_are_refused(rrr, plant, states):
    q, qd, qdd = states
    qd = np.abs(qd)  # every joint always turning one way: the Coulomb columns of the other way are zero
    Yb = rrr.regressor_base(q, qd, qdd)
    with pytest.raises(ValueError, match="the data do not excite FCN_1, FCN_2, FCN_3"):
        identify.least_squares(Yb, plant.inverse_dynamics(q, qd, qdd), names=rrr.base_parameters.names)
    with pytest.raises(ValueError, match="regularization: expected a value > 0"):
        identify.physical_estimate(rrr, _samples(plant, states), regularization=0.0)


def test_a_joint_the_identification_did_not_improve_is_warned_about():
    """Each joint's validation residual against the nominal model's: a joint no better is named, with both."""
    fields = {f.name: None for f in dataclasses.fields(identify.IdentificationResult)}
    fields["residual"] = {"nominal": np.array([0.5, 0.1, 0.3]), "identified": np.array([0.01, 0.2, 0.3])}
    warnings = identify.IdentificationResult(**fields).warnings
    assert len(warnings) == 2
    assert warnings[0].startswith("joint 2: ") and "0.2 against 0.1" in warnings[0]
    assert warnings[1].startswith("joint 3: ") and "0.3 against 0.3" in warnings[1]
    fields["residual"] = {"nominal": np.array([0.5, 0.1, 0.3]), "identified": np.array([0.01, 0.02, 0.03])}
    assert identify.IdentificationResult(**fields).warnings == []


def test_a_csv_with_a_byte_order_mark_reads(tmp_path):
    rng = np.random.default_rng(2)
    rec = Recording(np.arange(60) * 1e-3, rng.standard_normal((60, 3)), rng.standard_normal((60, 3)))
    path = rec.to_csv(tmp_path / "r.csv")
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    back = read_recording(tmp_path / "bom.csv", n=3)
    np.testing.assert_array_equal(back.q, rec.q)


def test_a_massless_link_with_inertia_is_written_back(puma560):
    """The Puma's first link has no mass, only inertia about its axis: written with c = 0, the torques kept."""
    puma = puma560
    assert puma.param("m1") == 0
    back = puma.with_params(identify.parameters_of(puma, puma.dynamic_parameters()))
    q, qd, qdd = np.random.default_rng(3).normal(size=(3, 5, 6))
    tau = puma.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(back.inverse_dynamics(q, qd, qdd), tau, rtol=0, atol=1e-12 * np.abs(tau).max())
    with pytest.raises(ValueError, match="link 1 has mass 0 and first moment"):
        identify.parameters_of(puma, np.r_[0.0, 0.1, np.zeros(14 * 6 - 2)])


def test_the_scara_in_motion_is_identified_from_noise_free_data(scara):
    """A prismatic, vertical joint: its Coulomb columns regroup with gravity in motion, and the data determine them."""
    plant = scara.with_params(payload=0.3, Tcp3=0.4, Tcn3=-0.3, B2=1e-3)
    rng = np.random.default_rng(11)
    lo, hi = np.maximum(scara.q_limits[:, 0], -np.pi), np.minimum(scara.q_limits[:, 1], np.pi)
    q = rng.uniform(lo, hi, (150, 4))
    qd = rng.uniform(0.1, 1.5, (150, 4)) * rng.choice([-1.0, 1.0], (150, 4))
    qdd = rng.uniform(-3, 3, (150, 4))
    tau = plant.inverse_dynamics(q, qd, qdd)
    est = identify.least_squares(scara.regressor_base(q, qd, qdd), tau, "ols", scara.base_parameters.names)
    np.testing.assert_allclose(est.values, scara.base_parameters.of(plant.dynamic_parameters()), rtol=1e-8, atol=1e-10)
