"""Adaptive computed torque (Slotine-Li) and sliding-mode control in the closed loop.

The references are independent of the loop's code: the Lyapunov function
V = 1/2 s^T M s + 1/2 pi~^T Gamma^-1 pi~ of Slotine and Li (its derivative is
-s^T Kd s along the continuous loop), the control law recomputed from the
rows with the model's public regressor, the order of the sampling error, and
the reaching condition of the sliding mode with its stated bound.
"""
from __future__ import annotations

import numpy as np
import pytest

from rrr_sym import simulate as sim
from rrr_sym.cli.simulate import main
from rrr_sym.simulate.graph import RESULT_ARRAYS
from rrr_sym.control import StabilityWarning
from rrr_sym.control import Adaptation, Gains, SlidingMode, scaled_inertia
from rrr_sym.trajectory import Quintic

Q0, QF = np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0])


@pytest.fixture(scope="module")
def move():
    return Quintic(Q0, QF, duration=1.0)


@pytest.fixture(scope="module")
def wrong(rrr):
    """The plant with 0.5 kg at the tool, the controller's model with +20 % mass (the README's case)."""
    return rrr.with_params(payload=0.5), scaled_inertia(rrr, 1.2)


def lyapunov(result, plant, gamma):
    """V_k = 1/2 s^T M s + 1/2 pi~^T Gamma^-1 pi~ at the rows, and the dissipation integral of s^T Kd s."""
    s = result.sliding_variable
    M = plant.mass_matrix(result.q)
    columns = [plant.dynamic_parameter_names.index(name) for name in result.pi_hat_names]
    error = result.pi_hat - plant.dynamic_parameters()[columns]
    V = 0.5 * np.einsum("ki,kij,kj->k", s, M, s) + 0.5 * np.sum(error**2 / gamma, axis=1)
    Kd = np.asarray(result.Kd)
    dissipated = np.concatenate([[0.0], np.cumsum(np.sum(Kd * s[:-1]**2, axis=1)) * result.dt])
    return V, dissipated


def test_without_model_error_the_estimate_stays_put_to_the_sampling_error(rrr, move):
    # the plant is the controller's model: the continuous loop keeps s = 0 and pi^ constant; the sampled one
    # holds the torque over Ts, so s and the drift of pi^ are of order Ts: halving Ts halves the drift
    drift = {}
    for rate in (1000.0, 2000.0):
        r = sim.simulate(rrr, move, "adaptive", Kp=80, Kd=4, duration=1.5, control_rate=rate, backend="casadi")
        start = rrr.dynamic_parameters()
        assert np.array_equal(r.pi_hat[0], start)
        drift[rate] = np.abs(r.pi_hat - start).max()
        assert np.abs(r.error).max() < 1e-4
    assert drift[1000.0] < 1e-3 * np.abs(start).max()
    assert 1.6 < drift[1000.0] / drift[2000.0] < 2.5


def test_lyapunov_function_is_non_increasing_and_balances_the_dissipation(rrr, move, wrong):
    plant, model = wrong
    gamma = 1.0
    balance, rise = {}, {}
    for rate in (2000.0, 10000.0):
        r = sim.simulate(rrr, move, "adaptive", Kp=80, Kd=4, duration=1.5, control_rate=rate, plant=plant,
                         controller_model=model, limits=False, backend="casadi",
                         adaptation=Adaptation(gamma=gamma, subset="inertial"))
        V, dissipated = lyapunov(r, plant, gamma)
        steps = np.diff(V)
        # V' = -s^T Kd s <= 0: a step's rise is the integration error, O(Ts^2), against falls of O(Ts)
        rise[rate] = steps.max()
        assert V[-1] < V[0]
        # V + integral of s^T Kd s is constant along the loop, to first order in Ts
        balance[rate] = np.abs(V + dissipated - V[0]).max()
        assert balance[rate] < 2e-3 * V[0]
        assert np.abs(r.final_error).max() < 1e-5
    assert 3.5 < balance[2000.0] / balance[10000.0] < 7.0
    assert rise[10000.0] <= 0.05 * -steps.min()  # at the fine step, non-increasing to integration accuracy
    assert rise[2000.0] / rise[10000.0] > 10.0


def test_the_tracking_error_converges(rrr, move, wrong):
    plant, model = wrong
    ctc = sim.simulate(rrr, move, "ctc", Kp=400, Kd=40, duration=3.0, plant=plant, controller_model=model,
                       backend="casadi")
    r = sim.simulate(rrr, move, "adaptive", Kp=80, Kd=4, duration=3.0, plant=plant, controller_model=model,
                     backend="casadi")
    late = np.abs(r.error[r.t >= 1.0]).max(axis=0)
    assert np.all(late < 1e-3)
    assert np.abs(r.final_error).max() < 1e-5
    assert np.abs(r.error[r.t >= 2.0]).max() < np.abs(r.error[(r.t >= 1.0) & (r.t < 2.0)]).max()
    assert np.abs(ctc.final_error)[2] > 0.1  # the same model error leaves computed torque far off


def test_the_torque_is_the_slotine_li_law_with_the_others_held(rrr, move, wrong):
    plant, model = wrong
    subset = ["M_3", "MX_3", "LZZ_3"]
    r = sim.simulate(rrr, move, "adaptive", Kp=[80, 60, 40], Kd=[4, 3, 2], duration=1.2, plant=plant,
                     controller_model=model, backend="casadi", adaptation=Adaptation(gamma=[2.0, 1.0, 0.5],
                                                                                       subset=subset))
    assert r.pi_hat_names == tuple(subset) and r.pi_hat.shape == (len(r.t), 3)
    names = model.dynamic_parameter_names
    lam = np.array([20.0, 20.0, 20.0])
    rows = np.arange(0, len(r.t), 97)
    pi = np.tile(model.dynamic_parameters(), (rows.size, 1))
    pi[:, [names.index(x) for x in subset]] = r.pi_hat[rows]
    e, ed = r.error[rows], r.qd_des[rows] - r.qd[rows]
    qr_d, qr_dd = r.qd_des[rows] + lam * e, r.qdd_des[rows] + lam * ed
    s = r.qd[rows] - qr_d
    Y = model.regressor_sl(r.q[rows], r.qd[rows], qr_d, qr_dd)
    expected = np.einsum("kij,kj->ki", Y, pi) - np.array([4.0, 3.0, 2.0]) * s
    np.testing.assert_allclose(r.tau_demand[rows], expected, rtol=1e-10, atol=1e-12)
    # the adaptation law, rectangle rule: pi_a,k+1 - pi_a,k = -Ts Gamma Y_a^T s_k (no bound is reached here)
    k = rows[3]
    Yk = model.regressor_sl(r.q[k], r.qd[k], r.qd_des[k] + lam * r.error[k],
                            r.qdd_des[k] + lam * (r.qd_des[k] - r.qd[k]))
    step = -1e-3 * np.array([2.0, 1.0, 0.5]) * (Yk[:, [names.index(x) for x in subset]].T @ r.sliding_variable[k])
    np.testing.assert_allclose(r.pi_hat[k + 1] - r.pi_hat[k], step, rtol=1e-9, atol=1e-15)


def test_projection_keeps_the_estimate_in_its_bounds(rrr, move, wrong):
    plant, model = wrong
    free = sim.simulate(rrr, move, "adaptive", Kp=80, Kd=4, duration=1.5, plant=plant, controller_model=model,
                        backend="casadi", adaptation=Adaptation(gamma=50.0, subset="last_link"))
    column = free.pi_hat_names.index("M_3")
    assert free.pi_hat[:, column].max() > 1.0  # unbounded, the payload drives M_3 up, beyond 1 kg
    bounds = {"M_3": (0.9, 1.0), "MX_3": (-0.1, -0.09)}
    r = sim.simulate(rrr, move, "adaptive", Kp=80, Kd=4, duration=1.5, plant=plant, controller_model=model,
                     backend="casadi", adaptation=Adaptation(gamma=50.0, subset="last_link", bounds=bounds))
    for name, (lo, hi) in bounds.items():
        values = r.pi_hat[:, r.pi_hat_names.index(name)]
        assert values.min() >= lo and values.max() <= hi
        assert np.isclose(values, lo).any() or np.isclose(values, hi).any()  # the bound was reached
    assert r.pi_hat[:, r.pi_hat_names.index("LXX_3")].min() >= 0.0  # a default bound: inertias >= 0


def test_compiled_vm_and_python_loops_agree(rrr, move, wrong):
    plant, model = wrong
    options = dict(duration=0.6, plant=plant, controller_model=model, noise_std=(1e-4, 1e-3), seed=3,
                   record_every=7, adaptation=Adaptation(gamma=3.0, subset="inertial"))
    runs = [sim.simulate(rrr, move, "adaptive", Kp=80, Kd=4, backend=b, **options)
            for b in ("compiled", "casadi", "python")]
    for other in runs[1:]:
        for key in ("q", "qd", "tau", "tau_demand", "tau_feedforward", "pi_hat"):
            np.testing.assert_allclose(getattr(other, key), getattr(runs[0], key), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(other.rms_error, runs[0].rms_error, rtol=1e-9)
    # sub-steps of the plant (dt < Ts) build another loop: the same numbers in both of its backends
    a, b = (sim.simulate(rrr, move, "adaptive", Kp=80, Kd=4, dt=2.5e-4, backend=backend, **options)
            for backend in ("casadi", "python"))
    np.testing.assert_allclose(a.pi_hat, b.pi_hat, rtol=1e-9, atol=1e-12)


def test_other_controllers_carry_no_estimate(rrr, move):
    loop = sim.ClosedLoop(rrr, rrr, move, "ctc", duration=0.05, noise=False)
    assert loop.outputs == sim.OUTPUTS and loop.period.size1_in(0) == sim.LoopState(3).size
    assert sim.simulate(rrr, move, "pdg", Kp=100, Kd=8, duration=0.05, backend="casadi").pi_hat is None


def test_result_round_trips_its_estimate(rrr, move, tmp_path):
    r = sim.simulate(rrr, move, "adaptive", Kp=80, Kd=4, duration=0.1, backend="casadi",
                     adaptation=Adaptation(gamma=1.0, subset=["M_2", "M_3"]))
    back = sim.SimulationResult.from_npz(r.to_npz(tmp_path / "r.npz"))
    np.testing.assert_array_equal(back.pi_hat, r.pi_hat)
    assert back.pi_hat_names == ("M_2", "M_3")
    from rrr_sym.cli.simulate import metrics_table

    assert "parameters: 2 adapted (Gamma 1.0); the largest change M_" in metrics_table(r)
    figure = r.plot("parameters")
    assert len(figure.axes) == 2
    with pytest.raises(ValueError, match="the parameters figure needs a result of the adaptive controller"):
        sim.simulate(rrr, move, "ctc", duration=0.05, backend="casadi").plot("parameters")


def test_sliding_mode_ends_inside_its_boundary_layer(rrr, move):
    # the model error: 0.3 kg at the tool and masses 10 % high, inside the stated bound (20 %, 0.5 kg)
    plant, model = rrr.with_params(payload=0.3), scaled_inertia(rrr, 1.1)
    options = SlidingMode(error_bound=0.2, payload_bound=0.5, eta=0.05)
    duration = 2.0
    r = sim.simulate(rrr, move, "smc", Kp=80, Kd=4, duration=duration, plant=plant, controller_model=model,
                     backend="casadi", sliding_mode=options)
    K, phi = np.array(r.smc_gain), np.array(r.boundary_layer)
    # the stated bound holds: the model error's torque along the reference is within K - eta
    t = np.linspace(0.0, duration, 401)
    q, qd, qdd = move.evaluate(t)
    d = model.regressor_sl(q, qd, qd, qdd) @ (plant.dynamic_parameters() - model.dynamic_parameters())
    assert np.all(np.abs(d).max(axis=0) <= K - 0.05 + 1e-12)
    # the sampled loop inside the layer: (Kd + K / phi) Ts max (M^-1)_jj = 1 by default
    m = np.diagonal(np.linalg.inv(model.mass_matrix(q)), axis1=1, axis2=2).max(axis=0)
    np.testing.assert_allclose((4.0 + K / phi) * 1e-3 * m, 1.0, rtol=1e-9)
    s = r.sliding_variable
    assert np.all(np.abs(s[r.t >= 1.5]) <= phi)
    from rrr_sym.cli.simulate import metrics_table

    assert f"sliding mode: reaching gain K = {[float(f'{k:.4g}') for k in K]}" in metrics_table(r)
    assert np.all(np.abs(r.final_error) <= phi / 20.0)  # s = -(ed + Lambda e), Lambda = 20, at rest


def test_sliding_mode_with_a_thin_layer_chatters(rrr, move):
    # the layer is what removes chattering: a hundred times thinner than the default, the sampled loop chatters
    with pytest.warns(StabilityWarning, match=r"Kd \+ K / phi .* beyond the sampled loop's bound on s"):
        r = sim.simulate(rrr, move, "smc", Kp=80, Kd=4, duration=1.0, plant=rrr.with_params(payload=0.5),
                         backend="casadi", sliding_mode=SlidingMode(boundary_layer=1e-4, payload_bound=0.5))
    assert np.isfinite(r.chattering_onset).any()


@pytest.mark.parametrize("make, message", [
    (lambda: Adaptation(gamma=float("nan")), r"^adaptation: gamma: expected finite numbers in"),
    (lambda: Adaptation(gamma=-1.0), r"^adaptation: gamma: expected finite numbers in \(0, 1e\+09\]"),
    (lambda: Adaptation(gamma=[1.0, 1e300]), r"^adaptation: gamma: expected finite numbers in \(0, 1e\+09\]"),
    (lambda: Adaptation(gamma="fast"), r"^adaptation: gamma:"),
    (lambda: Adaptation(subset=3), r"^adaptation: subset: expected one of all, inertial, last_link"),
    (lambda: Adaptation(bounds={"M_3": (2.0, 1.0)}), r"^adaptation: bounds: M_3: expected lo <= hi"),
    (lambda: Adaptation(bounds={"M_3": (float("nan"), 1.0)}), r"^adaptation: bounds: M_3: expected lo <= hi"),
    (lambda: Adaptation(bounds={"M_3": "wide"}), r"^adaptation: bounds: M_3: expected two numbers"),
    (lambda: SlidingMode(error_bound=float("inf")), r"^sliding_mode: error_bound: "),
    (lambda: SlidingMode(eta=-1.0), r"^sliding_mode: eta: "),
    (lambda: SlidingMode(boundary_layer=0.0), r"^sliding_mode: boundary_layer: expected finite numbers > 0"),
    (lambda: SlidingMode(gain=[1.0, float("nan"), 1.0]), r"^sliding_mode: gain: expected finite numbers >= 0"),
])
def test_bad_options_are_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()


@pytest.mark.parametrize("options, message", [
    (dict(adaptation=Adaptation(subset=["M_9"])), r"adaptation: subset: unknown parameter 'M_9'"),
    (dict(adaptation=Adaptation(subset=["M_3", "M_3"])), r"adaptation: subset: 'M_3' given twice"),
    (dict(adaptation=Adaptation(subset="last_link", gamma=[1.0, 2.0])),
     r"adaptation: gamma: expected one number or 10 \(one per adapted entry"),
    (dict(adaptation=Adaptation(subset="last_link", bounds={"M_1": (0, 1)})),
     r"adaptation: bounds: 'M_1' is not an adapted entry"),
    (dict(adaptation=Adaptation(bounds={"M_3": (1.0, 2.0)})),
     r"adaptation: bounds: M_3: the controller model's value 0.8 is outside \[1, 2\]"),
    (dict(controller="ctc", adaptation=Adaptation()), r"adaptation: options of the adaptive controller, but the "
                                                      r"controller is ctc"),
    (dict(controller="adaptive", sliding_mode=SlidingMode()), r"sliding_mode: options of the smc controller"),
    (dict(adaptation={"gamma": 1.0}), r"adaptation: expected a rrr_sym.control.Adaptation"),
    (dict(Kd=[4.0, 0.0, 4.0]), r"gains: Kd: adaptive uses Lambda = Kp / Kd, so Kd must be > 0 where Kp > 0 "
                               r"\(joint 2"),
    (dict(controller="smc", Kd=100.0), r"sliding_mode: boundary_layer: no default for joint 2: Kd Ts \(M\^-1\)_jj"),
    (dict(controller="smc", sliding_mode=SlidingMode(error_bound=1e308)),
     r"sliding_mode: error_bound: the bound makes joint 1's reaching gain K inf; expected a bound whose K is finite"),
    (dict(controller="smc", sliding_mode=SlidingMode(gain=[1.0, 2.0])),
     r"sliding_mode: gain: expected one number or 3"),
])
def test_bad_options_for_the_model_are_refused_before_the_run(rrr, move, options, message):
    args = dict(controller="adaptive", Kp=80.0, Kd=4.0, duration=0.05, backend="casadi") | options
    with pytest.raises(ValueError, match=message):
        sim.simulate(rrr, move, **args)


@pytest.mark.slow
def test_cli_runs_both_and_writes_the_parameter_figure(tmp_path, capsys):
    out = tmp_path / "a"
    assert main(["--controller", "adaptive", "--adapt", "last_link", "--gamma", "5", "--payload", "0.5",
                 "--move-time", "0.4", "--duration", "0.6", "--out", str(out), "--quiet"]) == 0
    assert (out / "parameters.png").is_file()
    import json
    parameters = json.loads((out / "summary.json").read_text())["parameters"]
    assert set(parameters) == {f"{kind}_3" for kind in ("M", "MX", "MY", "MZ", "LXX", "LYY", "LZZ", "LXY", "LYZ",
                                                         "LXZ")}
    assert parameters["M_3"]["start"] == 0.8 and parameters["M_3"]["plant"] == pytest.approx(1.3)
    assert parameters["M_3"]["final"] > parameters["M_3"]["start"]  # the payload's weight is learnt
    out = tmp_path / "s"
    assert main(["--controller", "smc", "--error-bound", "0.3", "--payload-bound", "0.5", "--move-time", "0.4",
                 "--duration", "0.6", "--out", str(out), "--quiet"]) == 0
    assert not (out / "parameters.png").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"]["controller"] == "smc"


@pytest.mark.parametrize("argv, message", [
    (["--controller", "adaptive", "--gamma", "nan"],
     r"^error: --gamma: expected a number in \(0, 1e\+09\], got 'nan'$"),
    (["--controller", "adaptive", "--gamma", "-2"], r"^error: --gamma: expected a number in \(0, 1e\+09\]"),
    (["--controller", "adaptive", "--adapt", "M_9"], r"^error: --adapt: unknown parameter 'M_9'"),
    (["--controller", "adaptive", "--adapt", "M_3,"], r"^error: --adapt: 'M_3,' has an empty name"),
    (["--controller", "adaptive", "--adapt", "last_link,M_1"], r"^error: --adapt: 'last_link' is a subset of its own"),
    (["--controller", "adaptive", "--adapt-bounds", "M_3=0"], r"^error: --adapt-bounds: expected NAME=LO:HI"),
    (["--controller", "adaptive", "--adapt-bounds", "M_3=1:2"],
     r"^error: --adapt-bounds: M_3: the controller model's value 0.8 is outside \[1, 2\]"),
    (["--controller", "adaptive", "--kd", "0"], r"^error: --kd: adaptive \(adaptive computed torque\) uses Lambda"),
    (["--gamma", "2"], r"^error: --gamma: an option of the controller adaptive .* but the controller is ctc"),
    (["--controller", "adaptive", "--eta", "1"], r"^error: --eta: an option of the controller smc"),
    (["--controller", "smc", "--boundary-layer", "0"], r"^error: --boundary-layer: expected 3 numbers in \(0"),
    (["--controller", "smc", "--error-bound", "inf"], r"^error: --error-bound: expected a number in \[0"),
    (["--controller", "smc", "--kd", "100"], r"^error: --kd: no default for joint 1: .* give --boundary-layer$"),
])
def test_cli_refuses_bad_options_in_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert __import__("re").match(message, err), err
    assert not out.exists()


def test_task_file_keys(tmp_path, capsys):
    from rrr_sym.cli import simulate as cli

    task = tmp_path / "task.toml"
    task.write_text('controller = "adaptive"\ngamma = 2.0\nadapt = "M_3, MX_3"\nadapt_bounds = "M_3=0:3,MX_3=-1:inf"\n'
                    'move_time = 0.3\nduration = 0.4\n')
    args = cli.parser().parse_args(["--config", str(task), "--out", str(tmp_path / "out")])
    built, where = cli.build_task(args)
    model, plant, controller_model, trajectory, _ = cli.setup(built, where)
    options = cli.law_options(built, where, controller_model, trajectory)["adaptation"]
    assert options.subset == ("M_3", "MX_3") and options.gamma.tolist() == [2.0]
    assert options.bounds == {"M_3": (0.0, 3.0), "MX_3": (-1.0, np.inf)}
    task.write_text('controller = "smc"\nerror_bound = 0.3\npayload_bound = 0.5\neta = 0.2\n'
                    'boundary_layer = [0.1, 0.2, 0.3]\n')
    built, where = cli.build_task(cli.parser().parse_args(["--config", str(task), "--out", str(tmp_path / "out")]))
    model, plant, controller_model, trajectory, _ = cli.setup(built, where)
    options = cli.law_options(built, where, controller_model, trajectory)["sliding_mode"]
    assert (options.error_bound, options.payload_bound, options.eta) == (0.3, 0.5, 0.2)
    assert options.boundary_layer.tolist() == [0.1, 0.2, 0.3]
    task.write_text('controller = "adaptive"\ngamma = [1.0, 2.0]\n')
    assert main(["--config", str(task), "--out", str(tmp_path / "out2")]) == 2
    assert f"{task}: key 'gamma': expected a number in (0, 1e+09], got [1.0, 2.0]" in capsys.readouterr().err


def test_tuner_graph_of_adaptive_is_the_simulated_loop(rrr):
    from rrr_sym.tune import STABILITY_MARGIN, GainProblem, Scenario, Weights, scenario_cost

    move = Quintic(Q0, QF, duration=0.8)
    scenario = Scenario("payload", payload=0.5)
    prob = GainProblem(rrr, move, "adaptive", duration=0.8, scenarios=(scenario,),
                       adaptation=Adaptation(gamma=2.0, subset="last_link"))
    # the cap on Kd is PD's: Kd feeds back a torque, so Kd Ts (M^-1)_jj < 2, with the margin
    q = move.evaluate(prob.loop.t)[0]
    inverse = np.diagonal(np.linalg.inv(scenario.plant(rrr).mass_matrix(q)), axis1=1, axis2=2).max(axis=0)
    np.testing.assert_allclose(prob.kd_caps, np.minimum(100.0, STABILITY_MARGIN * 2 / (1e-3 * inverse)), rtol=1e-9)
    # the NLP's cost at the start is the cost of the plain Python loop with those gains
    nlp = float(np.array(prob.cost_function(prob.x_initial())).ravel()[0])
    run = sim.simulate(rrr, move, "adaptive", Kp=prob.initial.Kp, Kd=prob.initial.Kd, duration=0.8,
                       plant=scenario.plant(rrr), limits=False, backend="python",
                       adaptation=Adaptation(gamma=2.0, subset="last_link"))
    assert nlp == pytest.approx(scenario_cost(run, Weights.for_joints(3)), rel=1e-9)


def test_smc_is_not_tuned(rrr, tmp_path, capsys):
    from rrr_sym.cli.tune import main as tune_main
    from rrr_sym.tune import GainProblem

    with pytest.raises(ValueError, match=r"^controller: smc is not tuned \(its switching term K sat\(s / phi\)"):
        GainProblem(rrr, Quintic(Q0, QF, duration=0.3), "smc", duration=0.3)
    assert tune_main(["--controller", "smc", "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.strip().startswith("error: --controller: smc is not tuned")


def test_gains_beyond_the_sampled_bounds_are_warned_of(rrr, move):
    import warnings

    # Kd Ts (M^-1)_33 = 12e-3 * 220 = 2.6 > 2 on the seed arm: the loop on s is unstable sampled, and diverges
    with pytest.warns(StabilityWarning, match=r"^joint 3: Kd = 12 at 1000 Hz is beyond the sampled loop's bound on s"):
        with pytest.raises(sim.SimulationDiverged):
            sim.simulate(rrr, move, "adaptive", Kp=240, Kd=12, duration=1.5, limits=False, backend="casadi")
    with pytest.warns(StabilityWarning, match=r"Lambda = Kp / Kd = 2500 1/s at 1000 Hz: Lambda Ts = 2.5"):
        with pytest.raises(sim.SimulationDiverged):
            sim.simulate(rrr, move, "adaptive", Kp=2500, Kd=1, duration=1.5, limits=False, backend="casadi")
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        r = sim.simulate(rrr, move, "smc", Kp=80, Kd=4, duration=0.2, backend="casadi")
    assert r.stability == ()
    # a boundary layer far thinner than the default puts K / phi beyond the bound
    with pytest.warns(StabilityWarning, match=r"^joint \d: Kd \+ K / phi = .* widen the boundary layer"):
        sim.simulate(rrr, move, "smc", Kp=80, Kd=4, duration=0.2, backend="casadi",
                     sliding_mode=SlidingMode(boundary_layer=1e-4))


def test_memory_estimate_counts_the_estimate(rrr, move):
    base = sim.estimate_memory(3, 1.0, 1000.0, noise=False)
    more = sim.estimate_memory(3, 1.0, 1000.0, noise=False, adapted=42)
    loop = sim.ClosedLoop(rrr, rrr, move, "adaptive", duration=1.0, noise=False)
    rows = len(loop.t)
    held = 8 * (loop.function.sz_w() + rows * ((len(RESULT_ARRAYS) + 1) * 3 + 42))  # work vector, result
    assert more >= held > base
    with pytest.raises(ValueError, match=r"^duration: the run of 1001 controller samples would hold about"):
        sim.ClosedLoop(rrr, rrr, move, "adaptive", duration=1.0, noise=False, max_memory=(base + more) / 2)
    sim.ClosedLoop(rrr, rrr, move, "ctc", duration=1.0, noise=False, max_memory=(base + more) / 2)


def test_the_estimate_converges_on_the_payload_first_moments_over_a_repeated_move(rrr, wrong):
    # one move needs no convergence to track; the move repeated back and forth excites gravity at many poses,
    # so the base parameters of the first moments the payload changes (MX_2R, MX_3R: the gravity torques of
    # joints 2 and 3) converge to the plant's, whatever the individual entries do
    from rrr_sym.trajectory import ViaPoints

    plant, model = wrong
    points, times = [Q0], [0.0]
    for k in range(6):
        target = QF if k % 2 == 0 else Q0
        points += [target, target]
        times += [times[-1] + 1.0, times[-1] + 1.5]
    r = sim.simulate(rrr, ViaPoints(np.array(points), np.array(times)), "adaptive", Kp=80, Kd=4,
                     duration=times[-1], plant=plant, controller_model=model, backend="casadi", record_every=50,
                     adaptation=Adaptation(gamma=10.0, subset="last_link"))
    base = rrr.base_parameters
    names = rrr.dynamic_parameter_names
    pi = np.tile(model.dynamic_parameters(), (len(r.t), 1))
    pi[:, [names.index(x) for x in r.pi_hat_names]] = r.pi_hat
    true = base.K @ plant.dynamic_parameters()
    # the base parameters of masses and first moments only (the gravity combinations) that the error changes
    moments = np.array([name.rpartition("_")[0] in ("M", "MX", "MY", "MZ") for name in names])
    rows = [i for i in range(len(base.names)) if not np.any(base.K[i, ~moments])
            and abs(base.K[i] @ (pi[0] - plant.dynamic_parameters())) > 1e-9]
    assert len(rows) >= 2  # joints 2 and 3 (MX_2R, MX_3R on the seed arm)
    for i in rows:
        start, end = (abs(base.K[i] @ pi[k] - true[i]) for k in (0, -1))
        assert end < 0.05 * start, (base.names[i], start, end)


def test_parameters_as_inputs_give_the_folded_numbers(rrr, move, wrong):
    plant, model = wrong
    gains = Gains.for_joints(3, 80.0, 4.0)
    for controller, options in (("adaptive", dict(adaptation=Adaptation(subset="inertial", gamma=2.0))),
                                ("smc", dict(sliding_mode=SlidingMode(payload_bound=0.5)))):
        folded = sim.ClosedLoop(plant, model, move, controller, duration=0.5, noise=False, **options)
        inputs = sim.ClosedLoop(rrr, model, move, controller, duration=0.5, noise=False, fold=False, **options)
        a = folded.run(gains, compiled=False)
        b = inputs.run(gains, p_plant=plant.params, p_controller=model.params, compiled=False)
        np.testing.assert_allclose(b.q, a.q, rtol=1e-12, atol=1e-14)
        if controller == "adaptive":
            np.testing.assert_allclose(b.pi_hat, a.pi_hat, rtol=1e-12, atol=1e-15)
    # a controller parameter vector whose start breaks the bounds is refused before the run
    with pytest.raises(ValueError, match=r"^p_controller: M_3 = 0.96 is outside its adaptation bounds \[1, 2\]"):
        loop = sim.ClosedLoop(rrr, rrr.with_params(m3=1.5), move, "adaptive", duration=0.1, fold=False,
                              adaptation=Adaptation(bounds={"M_3": (1.0, 2.0)}))
        loop.run(gains, p_controller=model.params, compiled=False)
