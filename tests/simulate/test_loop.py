"""The closed loop at its edges (issue 8): bounded work, kept samples, the fallback, inputs, exports.

References are independent of the compiled loop: the Python loop
(``backend="python"``, NumPy RK4 on the model's forward dynamics), the full
run's own rows for ``record_every`` (every kept row must be the same sample of
the same arithmetic), the byte size of NumPy arrays for `estimate_memory`,
and NumPy's readers for the exported files.
"""
from __future__ import annotations

import dataclasses
import json
import math
import warnings

import casadi
import numpy as np
import pytest

import rrr_sym
from rrr_sym.control import Gains, scaled_inertia
from rrr_sym.simulate import (METRIC_OUTPUTS, OUTPUTS, ClosedLoop, SimulationDiverged, SimulationResult,
                              estimate_memory, memory_limit, simulate)
from rrr_sym.trajectory import Quintic

RATE = 1000.0
DURATION = 0.3     # K = 300 periods, 301 samples: 37 blocks of 8 and one of 5
GAINS = Gains.for_joints(3, 400.0, 40.0)


@pytest.fixture(scope="module")
def model(rrr):
    """The session's seed arm (tests/conftest.py), under the name these tests give it."""
    return rrr


@pytest.fixture(scope="module")
def move():
    return Quintic([0.1, 0.3, -0.6], [0.9, 0.7, -0.2], 0.25)


@pytest.fixture(scope="module")
def full(model, move):
    """PID with limits on (saturation and the anti-windup switch are exercised), every sample kept."""
    return ClosedLoop(model.with_params(payload=0.4), model, move, "pid", DURATION, RATE)


@pytest.fixture(scope="module")
def every8(model, move):
    return ClosedLoop(model.with_params(payload=0.4), model, move, "pid", DURATION, RATE, record_every=8)


def generated_c(function: casadi.Function) -> int:
    """Characters of the C that CasADi generates for ``function`` (every nested function included)."""
    cg = casadi.CodeGenerator("size.c", {"with_header": False})
    cg.add(function)
    return len(cg.dump())


# -- 1. bounded work ---------------------------------------------------------------------------
def test_graph_does_not_grow_with_substeps_or_periods(model, move):
    """The loop's C grows by a nested loop per factor of 10 in sub-steps or periods, not with their number.

    Written out one by one (the first build), 1000 sub-steps were 1000 RK4
    steps in the graph and 30 000 periods a 30 000-column input.
    """
    sizes = {}
    for substeps, duration in ((2, 0.03), (50, 0.03), (1000, 0.03), (2, 3.0), (2, 30.0)):
        loop = ClosedLoop(model, model, move, "ctc", duration, RATE, dt=1.0 / RATE / substeps)
        assert loop.substeps == substeps
        sizes[substeps, duration] = generated_c(loop.function)
    base = sizes[2, 0.03]
    assert sizes[50, 0.03] < 1.3 * base and sizes[1000, 0.03] < 1.5 * base, sizes
    assert sizes[2, 3.0] < 1.6 * base and sizes[2, 30.0] < 2 * base, sizes
    # one period written out once: 50 sub-steps take less code than 3 inlined RK4 steps would
    one = ClosedLoop(model, model, move, "ctc", 0.03, RATE)
    assert sizes[50, 0.03] < 3 * generated_c(one.function), sizes


def test_fine_step_matches_the_python_loop(model, move):
    """dt = 1e-5 s for 50 ms (100 sub-steps per period), against NumPy RK4 on the model: to 1e-12."""
    kw = dict(Kp=400.0, Kd=40.0, duration=0.05, dt=1e-5, q0=[0.12, 0.28, -0.55], qd0=[0.1, -0.2, 0.3])
    compiled = simulate(model, move, "ctc", **kw)
    python = simulate(model, move, "ctc", **kw, backend="python")
    assert compiled.integration_step == pytest.approx(1e-5) and len(compiled.t) == 51
    for key in ("q", "qd", "qdd", "tau", "tau_demand", "tau_feedforward"):
        assert np.abs(getattr(compiled, key) - getattr(python, key)).max() < 1e-12 * (
            1 + np.abs(getattr(python, key)).max()), key


def test_substeps_and_kept_samples_together(model, move):
    """3 sub-steps per period and every 4th sample kept (51 samples: 0, 4, ..., 48 and the last, 50)."""
    kw = dict(Kp=400.0, Kd=40.0, duration=0.05, dt=1e-3 / 3, q0=[0.12, 0.28, -0.55], record_every=4)
    compiled = simulate(model, move, "ctc", **kw)
    python = simulate(model, move, "ctc", **kw, backend="python")
    assert len(compiled.t) == len(python.t) == 14 and compiled.t[-2:].tolist() == [0.048, 0.05]
    for key in ("q", "qd", "qdd", "tau", "tau_feedforward"):
        assert np.abs(getattr(compiled, key) - getattr(python, key)).max() < 1e-12 * (
            1 + np.abs(getattr(python, key)).max()), key


def test_estimate_memory_covers_the_arrays_of_a_run(model, move, full, every8):
    for loop, R in ((full, 1), (every8, 8)):
        result = loop.run(GAINS)
        held = sum(getattr(result, key).nbytes for key in ("t", "q", "qd", "qdd", "tau", "tau_demand",
                                                           "tau_feedforward", "q_des", "qd_des", "qdd_des"))
        held += result.error.nbytes + (loop.K + 1) * 6 * 8          # the error and the noise input
        held += 8 * loop.function.sz_w()                            # what the compiled loop allocates
        estimate = estimate_memory(3, DURATION, RATE, record_every=R)
        assert isinstance(estimate, int)
        assert held <= estimate <= 1.5 * held, (R, held, estimate)
    # a long run: less with record_every=100 (the noise input and its copies stay whole)
    assert estimate_memory(6, 1e4, 1000.0) > 3 * estimate_memory(6, 1e4, 1000.0, record_every=100)
    assert estimate_memory(6, 1e4, 1000.0) > 8 * 1e7 * 6 * 20


def test_a_loop_without_noise_holds_nothing_per_period(model, move, full):
    """``noise=False``: the same numbers as a zero noise input, and memory for the kept rows only."""
    quiet = ClosedLoop(model.with_params(payload=0.4), model, move, "pid", DURATION, RATE, noise=False)
    assert "noise" not in quiet.function.name_in()
    a, b = quiet.run(GAINS), full.run(GAINS)
    for key in ("q", "qd", "tau", "tau_demand", "tau_feedforward"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    with pytest.raises(ValueError, match="noise was given, but this loop was built without a noise input"):
        quiet.run(GAINS, noise=np.zeros((301, 6)))
    with pytest.raises(ValueError, match="noise was given, but this loop was built without a noise input"):
        quiet.symbolic(*a.q[:1], *a.qd[:1], GAINS.Kp, GAINS.Kd, GAINS.Ki, noise=np.zeros((6, 301)))
    with pytest.raises(ValueError, match="noise: expected True or False, got 0"):
        ClosedLoop(model, model, move, noise=0)
    # 10 times the periods, every 10th kept: the same work vector, within the few calls of one more nested loop
    short = ClosedLoop(model, model, move, "ctc", 3.0, RATE, noise=False)
    long = ClosedLoop(model, model, move, "ctc", 30.0, RATE, noise=False, record_every=10)
    assert long.function.sz_w() < 1.1 * short.function.sz_w()
    held = 8 * long.function.sz_w() + 8 * long.rows * (1 + 10 * 3)       # work, and the result's arrays
    estimate = estimate_memory(3, 30.0, RATE, record_every=10, noise=False)
    assert held <= estimate <= 1.5 * held, (held, estimate)
    assert estimate < estimate_memory(3, 30.0, RATE, record_every=10) / 4


@pytest.mark.parametrize("kwargs, message", [
    (dict(n=0), "n: expected an integer >= 1, got 0"),
    (dict(duration=-1.0), "duration: expected a value > 0 s, got -1"),
    (dict(control_rate=math.nan), "control_rate: expected a finite number, got nan"),
    (dict(record_every=0), "record_every: expected an integer >= 1, got 0"),
])
def test_estimate_memory_arguments(kwargs, message):
    args = dict(n=3, duration=1.0, control_rate=1000.0) | kwargs
    with pytest.raises(ValueError, match=message):
        estimate_memory(**args)


# -- 2. record_every ----------------------------------------------------------------------------
def test_record_every_keeps_every_kth_row_of_the_full_run(model, move, full, every8):
    rng = np.random.default_rng(3)
    noise = rng.standard_normal((full.K + 1, 6)) * 1e-3
    q0 = np.array([0.3, 0.2, -0.4])
    a = full.run(Gains.for_joints(3, 300.0, 30.0, 100.0), q0=q0, noise=noise)
    b = every8.run(Gains.for_joints(3, 300.0, 30.0, 100.0), q0=q0, noise=noise)
    kept = list(range(0, full.K, 8)) + [full.K]       # every 8th step and always the last
    rows = math.ceil(full.K / 8) + 1
    assert len(b.t) == rows == len(kept) == 39 and b.q.shape == (rows, 3)
    assert np.array_equal(b.t, a.t[kept])
    assert np.any(a.tau != a.tau_demand)          # saturated somewhere: the switch of the integrator is used
    for key in ("q", "qd", "qdd", "tau", "tau_demand", "tau_feedforward", "q_des", "qd_des", "qdd_des"):
        assert np.abs(getattr(b, key) - getattr(a, key)[kept]).max() <= 1e-12, key
    # the metrics are those of every step, not of the kept rows (test_metrics_of_every_step_* checks them)
    assert np.abs(b.max_error - np.abs(a.error).max(axis=0)).max() <= 1e-12
    assert b.dt == pytest.approx(8e-3) and b.record_every == 8
    # the Python loop keeps the same rows of its own full run (saturated PID is too sensitive to compare the
    # two loops sample by sample: a 1e-16 difference in the dynamics grows to 1e-4 where a joint switches)
    kw = dict(Kp=300.0, Kd=30.0, Ki=100.0, duration=DURATION, q0=q0, noise_std=(1e-3, 1e-3), backend="python")
    py1 = simulate(model.with_params(payload=0.4), move, "pid", **kw, controller_model=model)
    py8 = simulate(model.with_params(payload=0.4), move, "pid", **kw, controller_model=model, record_every=8)
    assert len(py8.t) == rows
    for key in ("q", "qd", "qdd", "tau", "tau_demand", "tau_feedforward", "q_des"):
        assert np.array_equal(getattr(py8, key), getattr(py1, key)[kept]), key


def test_record_every_longer_than_the_run(model, move):
    result = simulate(model, move, duration=0.01, record_every=50, backend="casadi")
    assert result.t.tolist() == [0.0, 0.01]                 # the first step and the last


def test_divergence_between_kept_samples_is_reported_at_its_step(model, move):
    q_des0, qd_des0, _ = move.evaluate(0.0)
    wild = Gains.for_joints(3, 1e9, 0.0)
    errors = []
    for R in (1, 7):
        loop = ClosedLoop(model, model, move, "ctc", 0.05, RATE, limits=False, record_every=R)
        with pytest.raises(SimulationDiverged) as info:
            loop.run(wild, q0=q_des0 + 0.01, qd0=qd_des0)
        errors.append(info.value)
    a, b = errors
    assert (a.step, a.joint, a.time) == (b.step, b.joint, b.time)
    assert b.step % 7 != 0                           # not a kept sample: found all the same
    assert f"controller step {b.step}" in str(b) and "(dt)" in str(b) and "(control_rate)" in str(b)
    assert "--" not in str(b)                       # the library speaks of arguments, not flags


def test_run_many_names_the_scenario_that_diverged(model, move):
    loop = ClosedLoop(model, model, move, "pdg", 0.2, RATE, limits=False, fold="controller")
    p = np.tile(model.params, (3, 1))
    p[1] = scaled_inertia(model, 0.01).params       # links 100 times lighter: these gains make it diverge
    gains = Gains.for_joints(3, 100.0, 2.0)
    with pytest.raises(SimulationDiverged, match="^scenario 1: the simulation diverged") as info:
        loop.run_many(gains, p)
    assert info.value.scenario == 1
    kept = loop.run_many(gains, p, reduce=lambda r: r.max_error, diverged="return")
    assert isinstance(kept[1], SimulationDiverged) and kept[1].scenario == 1
    assert np.allclose(kept[0], kept[2]) and kept[0].shape == (3,)
    with pytest.raises(ValueError, match="diverged: expected one of raise, return, got 'skip'"):
        loop.run_many(gains, p, diverged="skip")
    with pytest.raises(ValueError, match=r"p_plants: expected shape \(49,\) or \(N, 49\), got shape \(3, 2\)"):
        loop.run_many(gains, np.zeros((3, 2)))


# -- 3. named outputs -----------------------------------------------------------------------------
def test_function_has_named_inputs_and_outputs(model, move):
    loop = ClosedLoop(model, model, move, "ctc", 0.05, RATE, fold="controller", record_every=5)
    f = loop.function
    assert f.name_in() == ["q0", "qd0", "noise", "Kp", "Kd", "Ki", "p_plant"]
    assert f.name_out() == [*OUTPUTS, "diverged_step", "diverged_state", *METRIC_OUTPUTS]
    # keeping every sample, the metrics come from the samples: the loop does not accumulate them
    every = ClosedLoop(model, model, move, "ctc", 0.05, RATE, fold="controller")
    assert every.function.name_out() == [*OUTPUTS, "diverged_step", "diverged_state"]
    assert all(f.size_out(i) == (3, 11) for i in range(len(OUTPUTS)))
    q0, qd0, _ = move.evaluate(0.0)
    out = loop.symbolic(q0, qd0, GAINS.Kp, GAINS.Kd, GAINS.Ki, p_plant=model.params)
    result = loop.run(GAINS)
    for key in OUTPUTS:
        if key != "z":
            assert np.abs(np.array(out[key]).T - getattr(result, key)).max() < 1e-12, key
    assert float(out["diverged_step"]) == -1.0
    # symbolic, as the tuner uses it: gains as expressions, a derivative through every period
    Kp = casadi.MX.sym("Kp", 3)
    sym = loop.symbolic(q0 + 0.01, qd0, Kp, GAINS.Kd, GAINS.Ki, p_plant=model.params)
    grad = casadi.Function("g", [Kp], [casadi.gradient(casadi.sumsqr(sym["q"] - 1.0), Kp)])
    assert np.isfinite(np.array(grad(GAINS.Kp))).all()
    with pytest.raises(ValueError, match="p_plant: this loop takes it as an input"):
        loop.symbolic(q0, qd0, Kp, GAINS.Kd, GAINS.Ki)
    with pytest.raises(ValueError, match="p_controller was given, but this loop has those parameters folded in"):
        loop.symbolic(q0, qd0, Kp, GAINS.Kd, GAINS.Ki, p_plant=model.params, p_controller=model.params)


# -- 4. the fallback ---------------------------------------------------------------------------------
def test_no_compiler_runs_in_the_virtual_machine_with_one_warning(model, move, full, monkeypatch, tmp_path):
    compiled = full.run(GAINS)
    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path))
    monkeypatch.setattr(rrr_sym.model.native, "_warned", set())  # a fresh process, as far as warnings go
    loop = ClosedLoop(model.with_params(payload=0.4), model, move, "pid", DURATION, RATE)
    with pytest.warns(RuntimeWarning, match=r"no working C compiler \(compiling rrr-loop failed.*running on "
                                            "CasADi's virtual machine, slower; the same numbers"):
        vm = loop.run(GAINS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = loop.run(GAINS)                   # warned once: not again, and not recompiling
    assert vm.backend == "casadi" and compiled.backend == "compiled"
    assert full.run(GAINS, compiled=False).backend == "casadi"
    for key in ("q", "qd", "tau", "tau_demand", "qdd"):
        assert np.abs(getattr(vm, key) - getattr(compiled, key)).max() < 1e-12, key
    assert np.array_equal(again.q, vm.q)
    with warnings.catch_warnings():  # one warning per process and compiler, however many loops fall back
        warnings.simplefilter("error")
        short = simulate(model, move, duration=0.05)
    assert len(short.t) == 51 and short.backend == "casadi"


# -- 5. one vocabulary, inputs checked at the door ----------------------------------------------------
def test_controller_is_the_only_name(model, move):
    loop = ClosedLoop(model, model, move, controller="pdg", duration=0.05)
    assert loop.controller == "pdg"
    with pytest.raises(TypeError, match="kind"):
        ClosedLoop(model, model, move, kind="pdg", duration=0.05)
    with pytest.raises(ValueError, match="controller: expected one of ctc, pdg, pid, adaptive, smc, got 'lqr'"):
        ClosedLoop(model, model, move, controller="lqr")


@pytest.mark.parametrize("kwargs, message", [
    (dict(duration=math.nan), "duration: expected a finite number, got nan"),
    (dict(duration=math.inf), "duration: expected a finite number, got inf"),
    (dict(duration="3"), "duration: expected a number, got '3'"),
    (dict(duration=True), "duration: expected a number, got True"),
    (dict(control_rate=math.inf), "control_rate: expected a finite number, got inf"),
    (dict(dt=math.nan), "dt: expected a finite number, got nan"),
    (dict(noise_std=(math.nan, 0.0)), r"noise_std: expected finite values, got nan at index 0"),
    (dict(noise_std=(0.1,)), "noise_std: expected 2 numbers, got 1 values"),
    (dict(seed=1.5), "seed: expected an integer, got 1.5"),
    (dict(seed="x"), "seed: expected an integer, got 'x'"),
    (dict(Kp=math.nan), "Kp: expected finite values"),
    (dict(Kd=[1.0, 2.0]), "Kd: expected 3 numbers"),
    (dict(Ki=-1.0), r"Ki\[0\]: expected a value >= 0, got -1"),
    (dict(q0=[0.0, math.inf, 0.0]), "q0: expected finite values, got inf at index 1"),
    (dict(qd0=[[0.0], [0.0], [0.0]]), r"qd0: expected 3 numbers, got shape \(3, 1\)"),
    (dict(q0=[0.0, 1j, 0.0]), "q0: expected real numbers"),
    (dict(record_every=0), "record_every: expected an integer >= 1, got 0"),
    (dict(record_every=2.5), "record_every: expected an integer, got 2.5"),
    (dict(controller=3), "controller: expected one of ctc, pdg, pid, adaptive, smc, got 3"),
    (dict(duration=1e300), "duration: 1e[+]300 s at control_rate = 1000 Hz is 1e[+]303 controller periods, more than"),
])
def test_simulate_refuses_bad_arguments(model, move, kwargs, message):
    args = dict(duration=0.05) | kwargs
    with pytest.raises(ValueError, match=message):
        simulate(model, move, **args)


def test_run_refuses_bad_arguments(full):
    with pytest.raises(ValueError, match=r"noise: expected finite values, got nan at state 4, joint 2"):
        noise = np.zeros((full.K + 1, 6))
        noise[4, 2] = math.nan
        full.run(GAINS, noise=noise)
    with pytest.raises(ValueError, match=r"noise: expected shape \(301, 6\)"):
        full.run(GAINS, noise=np.zeros(6))
    with pytest.raises(ValueError, match="gains: expected a rrr_sym.control.Gains, got dict"):
        full.run({"Kp": 1.0})
    with pytest.raises(ValueError, match="gains: expected gains for 3 joints, got 2"):
        full.run(Gains.for_joints(2, 1.0, 1.0))
    # a non-contiguous q0 (a column of a history) is read right
    history = np.array([[0.3, 0.1], [0.2, 0.1], [-0.4, 0.1]])
    a, b = full.run(GAINS, q0=history[:, 0]), full.run(GAINS, q0=[0.3, 0.2, -0.4])
    assert np.array_equal(a.q, b.q)


def test_closed_loop_refuses_bad_arguments(model, move):
    with pytest.raises(ValueError, match="limits: expected True or False, got 'no'"):
        ClosedLoop(model, model, move, limits="no")
    with pytest.raises(ValueError, match="fold must be True, False or 'controller', got 1"):
        ClosedLoop(model, model, move, fold=1)
    with pytest.raises(ValueError, match="record_every: expected an integer >= 1, got -3"):
        ClosedLoop(model, model, move, record_every=-3)


# -- 6. results that export and plot themselves --------------------------------------------------------
def _hand_result(types=None):
    t = np.array([0.0, 0.5, 1.0])
    q = np.array([[0.1, 0.2], [0.15, 0.25], [0.2, 0.3]])
    tau = np.array([[1.0, np.inf], [2.0, 1.0], [3.0, 0.5]])
    return SimulationResult(t=t, q=q, qd=q * 2, qdd=q * 3, tau=tau, tau_demand=tau, q_des=q + 0.01,
                            qd_des=q * 2, qdd_des=q * 3, tau_max=np.array([5.0, np.inf]),
                            tau_feedforward=np.zeros((3, 2)), joint_types=types or ["revolute"] * 2)


def test_metrics_are_valid_json():
    metrics = _hand_result().metrics()
    text = json.dumps(metrics, allow_nan=False)         # raises on NaN or infinity
    assert json.loads(text)["peak_tau"] == [3.0, None]  # the infinite torque is null, not Infinity
    assert metrics["settling_time"] == [None, None]     # never within 1e-3 of the 0.01 offset


def test_to_csv_and_to_npz_round_trip(tmp_path, full):
    result = full.run(GAINS)
    path = result.to_csv(tmp_path / "results.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[:5] == ["t [s]", "q1 [rad]", "q2 [rad]", "q3 [rad]", "qd1 [rad/s]"]  # SI by default, named
    assert header[-1] == "error3 [rad]" and len(header) == 1 + 9 * 3
    assert header[10:16] == ["tau1 [N m]", "tau2 [N m]", "tau3 [N m]"] + [f"tau_demand{j} [N m]" for j in (1, 2, 3)]
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (301, 28)
    assert np.array_equal(table[:, 0], result.t) and np.array_equal(table[:, 1:4], result.q)
    assert np.array_equal(table[:, 10:13], result.tau) and np.array_equal(table[:, 13:16], result.tau_demand)
    assert np.array_equal(table[:, -3:], result.error)
    # in degrees: positions, rates and errors times 180/pi, torques unchanged
    table = np.loadtxt(result.to_csv(tmp_path / "results.csv", units="deg"), delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 1:4], result.q * 180 / np.pi, rtol=1e-15)
    np.testing.assert_allclose(table[:, 7:10], result.qdd * 180 / np.pi, rtol=1e-15)
    assert np.array_equal(table[:, 10:13], result.tau)
    for bad, message in ((5, "units: expected a JointUnits or one of deg, rad, got 5"),
                         ("grad", "units: expected one of deg, rad, got 'grad'")):
        with pytest.raises(ValueError, match=message):
            result.to_csv(tmp_path / "results.csv", units=bad)
    from rrr_sym.model.units import JointUnits
    with pytest.raises(ValueError, match="units: expected JointUnits for the result's 3 joints, got one for 2"):
        result.to_csv(tmp_path / "results.csv", units=JointUnits(("revolute", "prismatic")))
    npz = result.to_npz(tmp_path / "results.npz")
    with np.load(npz) as data:
        assert set(SimulationResult.NPZ_KEYS) <= set(data.files)  # and what from_npz needs (tests/plots/test_plots.py)
        assert np.array_equal(data["tau_demand"], result.tau_demand) and np.array_equal(data["t"], result.t)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.csv", "results.npz"]   # no temporary left
    with pytest.raises(FileNotFoundError):
        result.to_npz(tmp_path / "missing" / "results.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.csv", "results.npz"]


def test_plot_labels_units_by_joint_type(model):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    result = _hand_result(["prismatic", "revolute"])
    assert [ax.get_ylabel() for ax in result.plot("position").axes] == ["joint 1 (m)", "joint 2 (deg)"]
    figures = result.plot(units="rad")
    assert sorted(figures) == sorted(["position", "velocity", "acceleration", "torque", "error"])
    labels = {name: [ax.get_ylabel() for ax in fig.axes] for name, fig in figures.items()}
    assert labels["position"] == ["joint 1 (m)", "joint 2 (rad)"]
    assert labels["velocity"] == ["joint 1 (m/s)", "joint 2 (rad/s)"]
    assert labels["torque"] == ["joint 1 (N)", "joint 2 (N m)"]
    assert labels["error"] == ["joint 1 (m)", "joint 2 (rad)"]
    plt.close("all")
    one = simulate(model, Quintic([0, 0.3, -0.6], [0.2, 0.4, -0.5], 0.05), duration=0.05, backend="python")
    fig = one.plot("torque", model)
    assert [ax.get_ylabel() for ax in fig.axes] == ["joint 1 (N m)", "joint 2 (N m)", "joint 3 (N m)"]
    assert "path3d" in one.plot(model=model)
    plt.close("all")
    with pytest.raises(ValueError, match="unknown figure 'speed': expected one of position"):
        result.plot("speed")
    with pytest.raises(ValueError, match="joint type: expected one of revolute, prismatic, got 'ball'"):
        _hand_result(["ball", "revolute"]).plot("position")


# -- 7. documented ---------------------------------------------------------------------------------------
def test_every_parameter_of_simulate_and_plots_is_documented():
    """The check of ``test_docstrings.py`` (numpydoc Parameters name the signature) on these two modules."""
    import inspect

    from docstring_check import documented, expected, public_callables, sections

    import rrr_sym.plots
    import rrr_sym.simulate

    found = public_callables((rrr_sym.simulate, rrr_sym.plots))
    labels = {label for label, _, _ in found}
    assert {"rrr_sym.simulate.ClosedLoop.symbolic", "rrr_sym.simulate.SimulationResult.to_csv",
            "rrr_sym.plots.figure"} <= labels
    for label, obj, titles in found:
        want = expected(inspect.signature(obj))
        parts = sections(obj.__doc__)
        have = set().union(*(documented(parts.get(t, "")) for t in titles))
        assert not want - have, f"{label}: parameters not documented: {', '.join(sorted(want - have))}"


# -- round 2: the metrics of every step, the memory bound, singular M, the trajectory -----------------
METRICS = ("rms_error", "max_error", "final_error", "peak_tau", "time_over_limit", "settling_time", "energy")


@pytest.fixture(scope="module")
def saturated():
    """A PID run that saturates (time over the limit) and settles on joint 1: every metric is at work."""
    return dict(Kp=3000.0, Kd=60.0, Ki=50.0, duration=1.5, q0=[0.3, -0.2, 0.2])


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_metrics_are_of_every_step_whatever_record_every(model, saturated, backend):
    """The metrics of a run keeping every R-th row equal those the full run's rows give (K = 1500)."""
    move = Quintic(np.zeros(3), [1.0, 0.5, -0.5], 1.0)
    full = simulate(model, move, "pid", **saturated, backend=backend)
    rows_only = dataclasses.replace(full, accumulated=None)      # the metrics from the rows, by NumPy
    reference = {key: np.asarray(getattr(rows_only, key)) for key in METRICS}
    assert reference["time_over_limit"].min() > 0.1 and np.isfinite(reference["settling_time"][0])
    for R in ((1, 7, 100, 4001) if backend == "compiled" else (7, 4001)):
        kept = simulate(model, move, "pid", **saturated, backend=backend, record_every=R)
        assert kept.t[-1] == full.t[-1] and np.array_equal(kept.q[-1], full.q[-1])   # the last row: step K
        for key in METRICS:
            got = np.asarray(getattr(kept, key))
            assert np.allclose(got, reference[key], rtol=1e-12, atol=1e-12, equal_nan=True), (R, key, got)
        summary = kept.metrics()
        assert summary["settling_time"][1] is None and summary["energy"] == pytest.approx(reference["energy"])


def test_rows_without_every_step_refuse_metrics(model, move):
    kept = simulate(model, move, duration=0.1, record_every=7, backend="casadi")
    bare = dataclasses.replace(kept, accumulated=None)
    with pytest.raises(ValueError, match="record_every = 7: the rows kept are not every step and the loop's "
                                         "accumulated metrics are missing"):
        bare.metrics()
    other = dataclasses.replace(kept, settling_tolerance=0.01)
    with pytest.raises(ValueError, match="accumulated by the loop are for settling_tolerance = 0.001"):
        other.settling_time
    assert np.array_equal(other.max_error, kept.max_error)         # the other metrics do not depend on it
    # every row kept: another tolerance is computed from the rows
    full = simulate(model, move, duration=0.1, backend="casadi")
    wide = dataclasses.replace(full, settling_tolerance=0.5)
    assert np.array_equal(wide.settling_time, np.zeros(3))


def test_memory_is_bounded_in_the_library(model):
    move = Quintic(np.zeros(3), [1.0, 0.5, -0.5], 1.0)
    limit = memory_limit()
    assert isinstance(limit, int) and 0 < limit <= 2 << 30
    with pytest.raises(ValueError, match=r"duration: the run of 1e\+08 controller samples would hold about "
                                         r"[0-9.]+ GiB \(estimate_memory\), more than max_memory = .*; keep fewer "
                                         r"samples with record_every >= \d+, or use a shorter duration"):
        simulate(model, move, "ctc", duration=1e5)
    with pytest.raises(ValueError, match=r"more than max_memory = 1000 bytes; use a shorter duration or a lower "
                                         "control_rate, or raise max_memory"):
        ClosedLoop(model, model, move, "ctc", 1.0, max_memory=1000)
    with pytest.raises(ValueError, match="max_memory: expected a value > 0 bytes, got -1"):
        simulate(model, move, max_memory=-1)
    # the record_every offered fits
    need = estimate_memory(3, 100.0, 1000.0, noise=False)      # no noise_std: the loop takes no noise
    with pytest.raises(ValueError, match=r"record_every >= (\d+)") as info:
        simulate(model, move, duration=100.0, max_memory=need // 3)
    R = int(info.value.args[0].split("record_every >= ")[1].split(",")[0])
    assert estimate_memory(3, 100.0, 1000.0, R, noise=False) <= need // 3 < estimate_memory(3, 100.0, 1000.0, R - 1,
                                                                                            noise=False)


@pytest.fixture(scope="module")
def singular(planar2r):
    """planar2r with a massless link 2 (no inertia, no motor): M's second row is zero at every q."""
    return planar2r, planar2r.with_params(m2=0, I2xx=0, I2yy=0, I2zz=0, Jm2=0, payload=0)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_singular_plant_is_refused_before_the_run(singular, backend):
    arm, bad = singular
    move = Quintic(np.zeros(2), [1.0, 1.0], 1.0)   # within the limits (+-pi)
    with pytest.raises(rrr_sym.SingularMassMatrix, match=r"plant: the mass matrix M of 'planar2r' is singular or "
                                                         r"not positive definite at the initial state, q = \[0.0, "
                                                         r"0.0\] \(joint 2 with a zero diagonal entry\)"):
        simulate(bad, move, backend=backend)
    # computed torque multiplies by the controller's M: a singular one is refused too (PD + gravity does not use it)
    with pytest.raises(rrr_sym.SingularMassMatrix, match="controller_model: the mass matrix M"):
        simulate(arm, move, "ctc", controller_model=bad, duration=0.05, backend=backend)
    simulate(arm, move, "pdg", Kp=100.0, Kd=8.0, controller_model=bad, duration=0.05, backend=backend)
    # its default gains come from the controller's M, which gives none
    with pytest.raises(ValueError, match="the mass matrix of planar2r is not positive definite along the reference"):
        simulate(arm, move, "pdg", controller_model=bad, duration=0.05, backend=backend)


def test_a_run_many_scenario_with_a_singular_plant_is_named(singular):
    arm, bad = singular
    loop = ClosedLoop(arm, arm, Quintic(np.zeros(2), [1.0, 1.0], 1.0), "pdg", 0.05, fold="controller")
    with pytest.raises(rrr_sym.SingularMassMatrix, match="plant: the mass matrix M"):
        loop.run(Gains.for_joints(2, 100.0, 10.0), p_plant=bad.params)


def test_a_non_finite_state_where_m_is_singular_says_so(singular):
    """Divergence to NaN checks M at the last finite state rather than blaming the step."""
    from rrr_sym.simulate.checks import check_divergence as _check_divergence

    arm, bad = singular
    nan_state = np.array([[np.nan, 0.0]])
    with pytest.raises(rrr_sym.SingularMassMatrix, match=r"the simulation became non-finite at t = 0.25 s; at the "
                                                         r"last finite state kept, q = \[0.1, 0.2\]"):
        _check_divergence(np.array([0.25]), nan_state, nan_state, plant=bad, p_plant=bad.params, last_q=[0.1, 0.2])
    with pytest.raises(SimulationDiverged, match=r"not finite\); try a smaller step \(dt\)"):
        _check_divergence(np.array([0.25]), nan_state, nan_state, plant=arm, p_plant=arm.params, last_q=[0.1, 0.2])


@pytest.mark.parametrize("trajectory, message", [
    ("quintic", r"trajectory: expected a trajectory of rrr_sym.trajectory for 3 joints \(with evaluate, casadi and "
                r"duration\), got 'quintic' \(no evaluate, casadi, duration\)"),
    (Quintic(np.zeros(2), np.ones(2), 1.0), "trajectory: expected a trajectory for the model's 3 joints, got one for 2"),
])
def test_trajectory_is_checked_at_the_door(model, trajectory, message):
    with pytest.raises(ValueError, match=message):
        simulate(model, trajectory, "ctc")
    with pytest.raises(ValueError, match=message):
        ClosedLoop(model, model, trajectory)


def test_models_are_checked_at_the_door(model, move):
    with pytest.raises(ValueError, match="model: expected a rrr_sym.Model \\(rrr_sym.load\\), got 'rrr'"):
        simulate("rrr", move)
    with pytest.raises(ValueError, match="controller_model: expected a rrr_sym.Model"):
        ClosedLoop(model, 3, move)
    with pytest.raises(ValueError, match="plant: expected a model of 'rrr' \\(3 joints\\), got 'planar2r'"):
        simulate(model, move, plant=rrr_sym.load("planar2r"))


def test_parameter_maps_take_the_place_of_the_parameter_vectors(rrr):
    """A loop whose plant and controller parameters are affine in a few inputs (`ParameterMap`) gives the
    loop with the whole vectors as inputs at every value, to rounding; wrong uses are refused by name."""
    from rrr_sym.control import Gains, scaled_inertia
    from rrr_sym.simulate import ClosedLoop, ParameterMap
    from rrr_sym.trajectory import point_to_point

    names = rrr.param_names
    traj = point_to_point("quintic", np.radians([0, 20, -40]), np.radians([90, 60, -30]), 0.3)
    payload = ParameterMap(rrr.params, np.eye(len(names))[:, [names.index("payload")]], ("payload",))
    scale = np.zeros(len(names))
    for i in range(1, 4):
        for name in [f"m{i}"] + [f"I{i}{a}" for a in ("xx", "yy", "zz", "xy", "yz", "xz")]:
            scale[names.index(name)] = rrr.param(name)
    error = ParameterMap(rrr.params, scale[:, None], ("model_error",))
    mapped = ClosedLoop(rrr, rrr, traj, "ctc", duration=0.4, plant_map=payload, controller_map=error)
    whole = ClosedLoop(rrr, rrr, traj, "ctc", duration=0.4, fold=False)
    gains = Gains([400.0] * 3, [40.0] * 3, [0.0] * 3)
    for kg, e in ((0.0, 0.0), (0.7, -0.25), (0.2, 0.4)):
        a = mapped.run(gains, u_plant=[kg], u_controller=[e])
        b = whole.run(gains, p_plant=rrr.with_params(payload=kg).params, p_controller=scaled_inertia(rrr, 1 + e).params)
        assert np.allclose(a.q, b.q, rtol=0, atol=1e-12) and np.allclose(a.tau, b.tau, rtol=1e-12, atol=1e-10)
    with pytest.raises(ValueError, match="maps those parameters"):
        mapped.run(gains, p_plant=rrr.params)
    with pytest.raises(ValueError, match="u_plant .payload=-1.: payload = -1: expected a payload mass >= 0"):
        mapped.run(gains, u_plant=[-1.0])
    with pytest.raises(ValueError, match="no ParameterMap"):
        whole.run(gains, u_plant=[0.1])
    with pytest.raises(ValueError, match="call run.u_plant"):
        mapped.run_many(gains, [rrr.params])
    with pytest.raises(ValueError, match="a column per name"):
        ParameterMap(rrr.params, np.ones((len(names), 2)), ("a",))
    with pytest.raises(ValueError, match="finite"):
        ParameterMap(rrr.params, np.full((len(names), 1), np.nan), ("a",))
    with pytest.raises(ValueError, match="expected a map of the"):
        ClosedLoop(rrr, rrr, traj, "ctc", duration=0.4, plant_map=ParameterMap(np.ones(3), np.ones((3, 1)), ("a",)))


def test_check_many_finds_the_runs_run_would_refuse(rrr):
    """`ClosedLoop.check_many` flags exactly the runs whose mapped parameters break the robot file's rules or
    whose mass matrix at the start is singular, with `run`'s own messages; the others then run unchecked."""
    from rrr_sym.control import Gains
    from rrr_sym.simulate import ClosedLoop, ParameterMap
    from rrr_sym.trajectory import point_to_point

    names = rrr.param_names
    traj = point_to_point("quintic", np.radians([0, 20, -40]), np.radians([90, 60, -30]), 0.2)
    columns = [names.index(name) for name in ("m3", "I3xx", "payload")]
    base = rrr.params.copy()
    base[columns] = 0.0
    mapped = ParameterMap(base, np.eye(len(names))[:, columns], ("m3", "I3xx", "payload"))
    loop = ClosedLoop(rrr, rrr, traj, "ctc", duration=0.2, plant_map=mapped)
    good = [rrr.param(n) for n in ("m3", "I3xx", "payload")]
    u = np.array([good, [-0.5, good[1], 0.0], [good[0], -1.0, 0.0], [good[0], good[1], 0.3]])
    q0 = np.tile(traj.evaluate(0.0)[0], (4, 1))
    messages = loop.check_many(q0, u_plants=u)
    assert messages[0] is None and messages[3] is None
    assert "m3 = -0.5: expected a mass >= 0" in messages[1]
    assert "positive semidefinite" in messages[2]
    gains = Gains([400.0] * 3, [40.0] * 3, [0.0] * 3)
    for k in (1, 2):
        with pytest.raises(ValueError) as error:
            loop.run(gains, q0=q0[k], u_plant=u[k])
        assert str(error.value) == messages[k]
    loop.run(gains, q0=q0[3], u_plant=u[3])
    with pytest.raises(ValueError, match="expected 4 rows"):
        loop.check_many(q0, u_plants=u[:2])


@pytest.mark.parametrize("name, value, expected", [
    ("m3", 1e300, "p_plant: m3 = 1e[+]300: expected a mass >= 0 and <= 1e[+]06 kg for link 3"),
    ("B1", -0.5, "p_plant: B1 = -0.5: expected viscous friction >= 0"),        # friction that feeds energy in
    ("Tcn2", 0.3, "p_plant: Tcn2 = 0.3: expected Coulomb friction Tc- <= 0"),
    ("m3", -1e-3, "p_controller: m3 = -0.001: expected a mass >= 0"),         # M stays regular: it would run
])
def test_run_holds_a_whole_parameter_vector_to_the_robot_files_rules(rrr, name, value, expected):
    """A vector given whole (``p_plant``, ``p_controller`` of a loop built with ``fold=False``) is a parameter
    vector entering the loop as much as a mapped one or ``with_params``': the same rules, before the run."""
    traj = Quintic([0.1, 0.3, -0.6], [0.9, 0.7, -0.2], 0.1)
    loop = ClosedLoop(rrr, rrr, traj, "ctc", duration=0.1, fold=False)
    p = rrr.params.copy()
    p[rrr.param_names.index(name)] = value
    which = expected.split(":")[0]
    with pytest.raises(ValueError, match=expected):
        loop.run(GAINS, **{which: p})
    if which == "p_plant":  # run_many's scenarios are whole vectors too
        with pytest.raises(ValueError, match=expected):
            loop.run_many(GAINS, [rrr.params, p])
