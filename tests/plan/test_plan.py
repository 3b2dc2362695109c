"""Planned motions against closed forms and against the closed loop that follows them.

References: a single joint without gravity (its axis vertical) has the
bang-bang minimum time ``2 sqrt(D I / tau_max)``, with a binding velocity
limit the trapezoid's ``D / v + v / a``, and the least ``integral tau^2 dt``
over T is the cubic's ``12 I^2 D^2 / T^3``; the seed arm's plan is
re-simulated under computed torque with the exact model.
"""
from __future__ import annotations

import math
import pathlib
import re
import sys

import numpy as np
import pytest

import rrr_sym
from references import SPINNER, derive_robot
from rrr_sym.plan import PlanningFailed, plan_motion, read_plan

#: Its inertia about the axis: Izz + m lc^2 + Jm G^2.
INERTIA = 0.05 + 2.0 * 0.25**2 + 0.01 * 3.0**2
SEED = (np.radians([0.0, 20.0, -40.0]), np.radians([90.0, 60.0, -30.0]))


@pytest.fixture(scope="module")
def spinner(tmp_path_factory):
    return derive_robot(tmp_path_factory, SPINNER, "spinner")


@pytest.fixture(scope="module")
def seed_plan(rrr):
    return plan_motion(rrr, *SEED)


def test_single_joint_minimum_time_is_the_bang_bang_closed_form(spinner):
    assert float(spinner.mass_matrix([0.3])[0, 0]) == pytest.approx(INERTIA, rel=1e-12)
    assert abs(float(spinner.gravity([0.3])[0])) < 1e-12
    D = 1.2
    plan = plan_motion(spinner, [-0.2], [-0.2 + D], intervals=40, torque_margin=0.0, smoothing=0.0)
    assert plan.duration == pytest.approx(2 * math.sqrt(D * INERTIA / 20.0), rel=1e-3)
    # bang-bang: full torque one way, then the other
    assert np.abs(plan.tau).max() == pytest.approx(20.0, rel=1e-6)
    assert plan.tau[0, 0, 0] > 19.9 and plan.tau[-1, 1, 0] < -19.9
    # the default smoothing costs less than the tolerance
    smooth = plan_motion(spinner, [-0.2], [-0.2 + D], intervals=40, torque_margin=0.0)
    assert smooth.duration == pytest.approx(plan.duration, rel=1e-3)


def test_single_joint_with_a_binding_velocity_limit_is_the_trapezoid(spinner):
    D, v = 1.0, 3.0
    a = 20.0 / INERTIA
    # the switches fall between knots: the plan is longer by O(h^2) (1e-3 with 40 intervals, 2e-4 with 100);
    # the closed form is of a continuous loop (a sampled one holds the acceleration up to a period past the switch)
    plan = plan_motion(spinner, [0.0], [D], qd_max=v, velocity_margin=0.0, torque_margin=0.0, smoothing=0.0,
                       intervals=100, control_rate=1e6)
    assert plan.duration == pytest.approx(D / v + v / a, rel=1e-3)
    assert np.abs(plan.qd).max() == pytest.approx(v, abs=1.01 * a * 1e-6)  # within a Ts of the limit, Ts = 1 us


def test_single_joint_minimum_effort_is_the_cubic(spinner):
    D, T = 0.8, 1.5
    plan = plan_motion(spinner, [0.1], [0.1 + D], objective="effort", duration=T, effort_weights=1.0, intervals=40)
    assert plan.duration == pytest.approx(T, rel=1e-9)
    assert plan.value == pytest.approx(12 * INERTIA**2 * D**2 / T**3, rel=1e-3)
    # the cubic's acceleration is linear in time: 6 D / T^2 (1 - 2 t / T) at the intervals' middles
    mid = (plan.t[:-1] + plan.t[1:]) / 2
    np.testing.assert_allclose(plan.qdd[:, 0], 6 * D / T**2 * (1 - 2 * mid / T), atol=2e-2 * 6 * D / T**2)


def test_single_joint_mix_balances_time_and_the_cubic_effort(spinner):
    # J(T) = w T + 12 I^2 D^2 / T^3 (the least effort at each T, far from the torque limit) is least at
    # T* = (36 I^2 D^2 / w)^(1/4)
    D, w = 1.0, 0.1
    plan = plan_motion(spinner, [0.0], [D], objective="mix", time_weight=w, effort_weights=1.0, intervals=40)
    T = (36 * INERTIA**2 * D**2 / w) ** 0.25
    assert plan.duration == pytest.approx(T, rel=2e-3)
    assert plan.value == pytest.approx(w * T + 12 * INERTIA**2 * D**2 / T**3, rel=2e-3)


@pytest.mark.slow
def test_seed_arm_plan_followed_by_the_closed_loop_respects_every_limit(rrr, seed_plan):
    from rrr_sym.simulate import simulate

    plan = seed_plan
    assert plan.status == "Solve_Succeeded"
    assert plan.duration < 3.0 / 2  # far shorter than the quintic's 3 s
    assert plan.ratios.worst <= 1.0
    # the trajectory is the NLP's motion: its knots are the knot values, and its torque the model's
    q, qd, _ = plan.trajectory.evaluate(plan.t)
    np.testing.assert_allclose(q, plan.q, atol=1e-9)
    np.testing.assert_allclose(qd[:-1], plan.qd[:-1], atol=1e-9)
    tau = rrr.inverse_dynamics(plan.q[:-1], plan.qd[:-1], plan.qdd)
    np.testing.assert_allclose(tau, plan.tau[:, 0], atol=1e-9)
    # it starts at full acceleration: the reference's acceleration at t0 is the first interval's, in NumPy and CasADi
    import casadi

    np.testing.assert_allclose(plan.trajectory.evaluate(0.0)[2], plan.qdd[0], atol=1e-12)
    np.testing.assert_allclose(np.array(plan.trajectory.casadi(casadi.DM(0.0))[2]).ravel(), plan.qdd[0], atol=1e-12)
    # CasADi's virtual machine: the compiled loop would compile this trajectory's graph first (6 s)
    result = simulate(rrr, plan.trajectory, "ctc", 400.0, 40.0, duration=plan.duration + 0.1, limits=True,
                      backend="casadi")
    assert (np.abs(result.tau_demand) <= rrr.tau_max).all()  # the demand, not the saturated torque
    assert (np.abs(result.qd) <= rrr.qd_max).all()
    assert ((result.q >= rrr.q_limits[:, 0]) & (result.q <= rrr.q_limits[:, 1])).all()
    assert np.abs(result.q[-1] - SEED[1]).max() < 1e-2


def test_via_poses_are_passed_and_a_new_move_does_not_compile(spinner, capsys):
    direct = plan_motion(spinner, [0.0], [0.5], intervals=40, torque_margin=0.0, smoothing=0.0)
    plan = plan_motion(spinner, [0.0], [0.5], via=[[1.0]], intervals=40, torque_margin=0.0, smoothing=0.0)
    k = plan.via_knots[0]
    assert plan.q[k, 0] == pytest.approx(1.0, abs=1e-12)
    assert plan.trajectory.evaluate(plan.t[k])[0][0] == pytest.approx(1.0, abs=1e-12)
    # out to the via pose and back: from rest through it, bang-bang on each leg (its speed there is free)
    a = 20.0 / INERTIA
    assert plan.duration > direct.duration
    assert np.abs(plan.tau).max() == pytest.approx(20.0, rel=1e-6)
    assert plan.q[:, 0].max() == pytest.approx(1.0, abs=1e-9)  # it turns at the via pose, at rest
    assert plan.qd[k, 0] == pytest.approx(0.0, abs=1e-6)
    assert plan.duration == pytest.approx(2 * math.sqrt(1.0 / a) + 2 * math.sqrt(0.5 / a), rel=1e-3)
    capsys.readouterr()
    again = plan_motion(spinner, [0.2], [-0.5], via=[[-1.0]], intervals=40, tau_max=15.0, torque_margin=0.1)
    assert again.compile_time == 0.0 and "compiling" not in capsys.readouterr().err
    assert again.tau_max.tolist() == [15.0]  # the ratios are of the limits planned for
    assert again.ratios.tau.max() <= 1 - again.torque_margin + 1e-3


def test_infeasible_motions_raise_planning_failed(rrr, spinner):
    with pytest.raises(PlanningFailed, match=r"q0: holding the pose against gravity takes 4.9\d* N m on joint 2"):
        plan_motion(rrr, [0.0, 0.0, 0.0], SEED[1], tau_max=[10.0, 4.0, 10.0])
    with pytest.raises(PlanningFailed, match="max_iter") as info:
        plan_motion(spinner, [0.0], [1.0], max_iter=2)
    assert info.value.status == "Maximum_Iterations_Exceeded"


@pytest.mark.parametrize("kwargs, message", [
    ({"objective": "speed"}, "objective: expected one of time, effort, mix"),
    ({"objective": "effort"}, "duration: the effort objective needs"),
    ({"duration": 2.0}, "duration: only the effort objective"),
    ({"intervals": 0}, "intervals: expected an integer >= 1"),
    ({"intervals": 1}, r"intervals: expected at least two per leg \(2 for 1 leg"),
    ({"intervals": 3, "via": [[0.1, 0.2, 0.3]]}, r"intervals: expected at least two per leg \(4 for 2 legs"),
    ({"control_rate": 0.0}, r"control_rate: expected a value >= 1"),
    ({"control_rate": np.inf}, "control_rate: expected a finite number, got inf"),
    ({"tau_max": [1.0, np.nan, 1.0]}, "tau_max: expected finite"),
    ({"qd_max": -1.0}, r"qd_max\[0\]: expected a value > 0"),
    ({"torque_margin": 0.9}, "torque_margin: expected a value <= 0.5"),
    ({"via": [[0.0, 0.0]]}, r"via: expected via poses of shape \(m, 3\)"),
    ({"via": [[0.0, 9.0, 0.0]]}, r"via\[0\]: joint 2 at 9 is outside its limits"),
    ({"q_limits": [[0, 1]] * 3}, r"q0: joint 3 at -0.698132 is outside its limits \[0, 1\]"),
    ({"effort_weights": [0, 0, 0], "objective": "mix"}, "effort_weights: expected at least one weight > 0"),
])
def test_bad_arguments_are_refused_before_any_work(rrr, kwargs, message):
    with pytest.raises(ValueError, match=message):
        plan_motion(rrr, *SEED, **kwargs)


def test_plan_file_round_trip_and_refusals(rrr, planar2r, seed_plan, tmp_path):
    path = seed_plan.save(tmp_path / "plan.npz")
    plan = read_plan(path, rrr)
    assert plan.robot == "rrr" and plan.objective == "time" and plan.duration == seed_plan.duration
    np.testing.assert_array_equal(plan.trajectory.coefficients, seed_plan.trajectory.coefficients)
    np.testing.assert_array_equal(plan.trajectory.times, seed_plan.trajectory.times)
    assert plan.limits["tau_max"] == rrr.tau_max.tolist()
    with pytest.raises(ValueError, match=r"plan.npz: plan file: planned for the robot 'rrr', not 'planar2r'"):
        read_plan(path, planar2r)
    with pytest.raises(ValueError, match="missing.npz: plan file: no such file"):
        read_plan(tmp_path / "missing.npz")
    (tmp_path / "bad.npz").write_bytes(path.read_bytes()[:200])
    with pytest.raises(ValueError, match="bad.npz: plan file: not a plan file"):
        read_plan(tmp_path / "bad.npz")
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(ValueError, match="empty.npz: plan file: the file is empty"):
        read_plan(tmp_path / "empty.npz")
    np.savez(tmp_path / "other.npz", times=[0.0, 1.0])
    with pytest.raises(ValueError, match="other.npz: plan file: key 'format' is missing"):
        read_plan(tmp_path / "other.npz")


def _plan_arrays() -> dict:
    """The arrays of a plan file of the rrr arm: one cubic piece at rest, 1 s."""
    from rrr_sym.plan import PLAN_FORMAT

    C = np.zeros((1, 4, 3))
    C[0, 0] = [0.1, 0.2, 0.3]
    return dict(format=np.array(PLAN_FORMAT), robot=np.array("rrr"), objective=np.array("time"),
                times=np.array([0.0, 1.0]), coefficients=C, duration=np.array(1.0), limits=np.array("{}"))


@pytest.mark.parametrize("name, content, message", [
    ("plan.csv", b"t,q1,q2\n0,1,2\n", r"^\S*plan.csv: not a plan file written by rrr_sym.plan "
                                    r"\(an .npz archive\): it starts with 't,q1,q2\\n0,1,2\\n'$"),
    ("task.toml", b"robot = 'rrr'\n", r"task.toml: not a plan file written by rrr_sym.plan \(an .npz archive\): "
                                      r"it starts with \"robot = 'rrr'\\n\"$"),
    ("array.npy", None, r"array.npy: not a plan file written by rrr_sym.plan \(an .npz archive\): a single NumPy "
                        r"array \(.npy\)$"),
    ("pickled.npz", None, r"pickled.npz: plan file: key 'format' holds Python objects, which a plan written by "
                          r"python -m rrr_sym.plan never does; it is not read$"),
    ("nan.npz", dict(times=np.array([0.0, np.nan])), r"nan.npz: plan file: corrupt: PiecewisePolynomial: times: "
                                                     r"expected finite values, got nan at index 1$"),
    ("nanq.npz", dict(coefficients=np.full((1, 4, 3), np.nan)), r"corrupt: PiecewisePolynomial: coefficients: "
                                                                r"expected finite numbers, got nan"),
    ("inf.npz", dict(duration=np.array(np.inf)), r"corrupt: its duration inf s is not its trajectory's 1 s$"),
    ("limits.npz", dict(limits=np.array('{"tau_max": [NaN, 1.0, 1.0]}')),
     r"limits.npz: plan file: corrupt: limits: NaN is not a limit \(expected finite numbers\)$"),
    ("zip.npz", b"PK\x03\x04 not really", r"zip.npz: plan file: not a plan file written by rrr_sym.plan \(an .npz "
                                         r"archive\): "),
])
def test_a_file_that_is_not_a_plan_is_named_for_what_it_is(tmp_path, name, content, message):
    # NumPy's own message advises loading the file with allow_pickle: never passed on, never done
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif name.endswith(".npy"):
        np.save(path, np.zeros(3))
    elif name == "pickled.npz":
        np.savez(path, **(_plan_arrays() | {"format": np.array([{"format": 1}], dtype=object)}))
    else:
        with open(path, "wb") as f:  # np.savez(path) would append .npz to a name without it
            np.savez(f, **(_plan_arrays() | content))
    with pytest.raises(ValueError, match=message) as info:
        read_plan(path)
    assert "pickle" not in str(info.value) or "never does" in str(info.value)
    assert "\n" not in str(info.value)


def test_a_plan_file_of_plain_arrays_is_read(tmp_path):
    path = tmp_path / "plan.npz"
    np.savez(path, **_plan_arrays())
    plan = read_plan(path)
    assert plan.duration == 1.0 and plan.trajectory.evaluate(0.5)[0].tolist() == [0.1, 0.2, 0.3]


# -- the command lines ----------------------------------------------------------------------------------------
def _cli(main, argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_plan_cli_writes_the_plan_and_simulate_follows_it(spinner, tmp_path, capsys):
    import json

    from rrr_sym.cli.plan import main as plan_main
    from rrr_sym.cli.simulate import main as simulate_main

    robot = str(spinner.folder)
    out = tmp_path / "plan"
    code, text, err = _cli(plan_main, ["--robot", robot, "--q0", "-30", "--qf", "40", "--intervals", "40",
                                       "--quiet", "--out", str(out)], capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["plan.npz", "plan.png", "plan_summary.json"]
    summary = json.loads((out / "plan_summary.json").read_text())
    T = summary["plan"]["duration"]
    D = math.radians(70)  # bang-bang within (1 - 0.05) tau_max
    assert T == pytest.approx(2 * math.sqrt(D * INERTIA / (0.95 * 20.0)), rel=2e-3)
    assert summary["against_the_quintic"]["speedup"] == pytest.approx(summary["against_the_quintic"]
                                                                      ["quintic_duration"] / T)
    assert summary["plan"]["ratios"]["worst"] <= 1.0
    assert not {"grid", "path", "duration", "time_weight", "effort_weights", "start"} & set(summary["task"])
    assert summary["task"]["control_rate"] == 1000.0 and summary["plan"]["limits"]["control_rate"] == 1000.0
    sim = tmp_path / "sim"
    code, text, err = _cli(simulate_main, ["--robot", robot, "--plan", str(out / "plan.npz"), "--out", str(sim),
                                           "--quiet"], capsys)
    assert code == 0, err
    run = json.loads((sim / "summary.json").read_text())
    assert run["task"]["duration"] == pytest.approx(T + 1.0)
    assert run["task"]["q0"] == pytest.approx([-30.0]) and run["task"]["qf"] == pytest.approx([40.0])
    assert run["metrics"]["time_over_limit"] == [0.0]
    # another robot's plan, a plan beside a move key, a corrupt plan: refused before any work
    code, _, err = _cli(simulate_main, ["--plan", str(out / "plan.npz"), "--out", str(tmp_path / "x")], capsys)
    assert code == 2 and "--plan: " in err and "planned for the robot 'spinner'" in err
    code, _, err = _cli(simulate_main, ["--robot", robot, "--plan", str(out / "plan.npz"), "--q0", "0", "--out",
                                        str(tmp_path / "x")], capsys)
    assert code == 2 and "--plan: a plan file gives the whole motion, so --q0 cannot be given" in err
    (tmp_path / "bad.npz").write_text("not a plan")
    code, _, err = _cli(simulate_main, ["--robot", robot, "--plan", str(tmp_path / "bad.npz"), "--out",
                                        str(tmp_path / "x")], capsys)
    assert code == 2 and "bad.npz: not a plan file written by rrr_sym.plan" in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv, message", [
    (["--objective", "effort"], "--objective: the effort objective needs the motion's duration"),
    (["--duration", "2"], "--duration: only --objective effort takes a fixed duration"),
    (["--via", "10", "20"], "--via: expected a list of poses of 3 numbers"),
    (["--via", "10", "20", "30", "--via", "0", "200", "0"], "--via (pose 2): joint 2 at 200 deg is outside"),
    (["--intervals", "abc"], "--intervals: expected an integer in [2, 2000], got 'abc'"),
    (["--intervals", "1"], "--intervals: expected an integer in [2, 2000], got '1'"),
    (["--intervals", "3", "--via", "45", "40", "-35"], "--intervals: expected at least two intervals per leg (4 for 2 "
                                                       "legs"),
    (["--q0", "0", "20", "-40", "--qf", "0", "20", "-40"], "--q0 / --qf: the motion does not move (q0 and qf are "
                                                           "the same: (0 deg, 20 deg, -40 deg))"),
    (["--path", "joint", "--q0", "1", "2", "3", "--qf", "1", "2", "3"], "--q0 / --qf: the motion does not move"),
    (["--grid", "50"], "--grid: the grid is the fixed-path timing's (with --path joint|line)"),
    (["--path", "joint", "--grid", "10001"], "--grid: expected an integer in [2, 10000], got '10001'"),
    (["--path", "joint", "--intervals", "50"], "--intervals: only the free motion (without --path) uses --intervals"),
    (["--path", "line", "--max-iter", "5"], "--max-iter: only the free motion (without --path) uses --max-iter"),
    (["--path", "joint", "--effort-weights", "1"], "--effort-weights: only the free motion (without --path) uses"),
    (["--path", "joint", "--control-rate", "500"], "--control-rate: only the free motion (without --path) uses"),
    (["--path", "joint", "--objective", "time"], "--objective: a fixed path (--path joint) is timed for minimum time "
                                                 "only; leave out --objective"),
    (["--effort-weights", "1"], "--effort-weights: the weights of the effort are for --objective effort or mix"),
    (["--time-weight", "2", "--objective", "effort", "--duration", "2"], "--time-weight: the weight of T is for "
                                                                         "--objective mix; effort does not use it"),
    (["--control-rate", "0"], "--control-rate: expected a number in [1, 1e+06] (Hz), got '0'"),
    (["--path", "line", "--start", "3", "0.1", "0.3", "--target", "0.3", "0.1", "0.3"],
     "--start: no inverse-kinematics solution"),
    (["--torque-margin", "nan"], "--torque-margin: expected a number in [0, 0.5]"),
    (["--start", "0.3", "0", "0.3", "--target", "0.3", "0.1", "0.3"], "--start: tool points are for --path line"),
    (["--path", "joint", "--objective", "mix"], "--objective: a fixed path (--path joint) is timed for minimum"),
    (["--effort-weights", "0", "--objective", "mix"], "--effort-weights: expected at least one weight > 0"),
])
def test_plan_cli_refuses_bad_input_naming_the_flag(argv, message, tmp_path, capsys):
    from rrr_sym.cli.plan import main

    code, _, err = _cli(main, argv + ["--out", str(tmp_path / "out")], capsys)
    assert code == 2 and message in err, err
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()


def test_plan_cli_task_file_errors_and_a_failed_plan(spinner, tmp_path, capsys):
    from rrr_sym.cli.plan import main

    task = tmp_path / "plan.toml"
    task.write_text('intervals = "many"\n')
    code, _, err = _cli(main, ["--config", str(task)], capsys)
    assert code == 2 and f"{task}: key 'intervals': expected an integer" in err
    task.write_text("noise = [0.1, 0.1]\n")
    code, _, err = _cli(main, ["--task", str(task)], capsys)
    assert code == 2 and "key 'noise': python -m rrr_sym.plan does not use this key" in err
    task.write_text("via = [[10, 20, true]]\n")
    code, _, err = _cli(main, ["--task", str(task)], capsys)
    assert code == 2 and "key 'via': expected a list of poses" in err
    code, _, err = _cli(main, ["--task", str(tmp_path / "missing.toml")], capsys)
    assert code == 2 and "missing.toml: cannot read the task file" in err
    out = tmp_path / "out"
    code, _, err = _cli(main, ["--robot", str(spinner.folder), "--q0", "0", "--qf", "60", "--intervals", "40",
                               "--max-iter", "2", "--quiet", "--out", str(out)], capsys)
    assert code == 1 and "planning failed (Maximum_Iterations_Exceeded" in err and not out.exists()
    assert err.endswith("IPOPT reached --max-iter before converging: raise --max-iter\n"), err


def test_plan_cli_path_times_the_fixed_path(rrr, tmp_path, capsys):
    """--path joint|line: the plan file holds time_optimal_path's timing of that very path."""
    import json

    from rrr_sym.cli.plan import main
    from rrr_sym.plan import JointPath, cartesian_path, time_optimal_path

    code, out, err = _cli(main, ["--path", "joint", "--grid", "50", "--quiet", "--out", str(tmp_path / "a")], capsys)
    assert code == 0, err
    # within the default margins, as a free motion
    limits = {"tau_max": 0.95 * rrr.tau_max, "qd_max": 0.95 * rrr.qd_max}
    direct = time_optimal_path(rrr, JointPath(*SEED), grid=50, **limits)
    plan = read_plan(tmp_path / "a" / "plan.npz", rrr)
    assert plan.duration == pytest.approx(direct.duration, rel=1e-12)
    t = np.linspace(0.0, direct.duration, 37)
    for ours, theirs in zip(plan.trajectory.evaluate(t), direct.trajectory.evaluate(t)):
        np.testing.assert_allclose(ours, theirs, atol=1e-12)
    summary = json.loads((tmp_path / "a" / "plan_summary.json").read_text())
    assert summary["against_the_quintic"]["speedup"] == pytest.approx(3.0 / direct.duration)
    # only what the timing used is recorded
    assert not {"intervals", "max_iter", "objective", "via", "control_rate", "start"} & set(summary["task"])
    assert summary["task"]["grid"] == 50 and summary["task"]["torque_margin"] == 0.05
    assert summary["plan"]["limits"]["tau_max"] == pytest.approx(limits["tau_max"].tolist())
    code, out, err = _cli(main, ["--path", "joint", "--grid", "50", "--torque-margin", "0.3", "--velocity-margin", "0",
                                 "--quiet", "--out", str(tmp_path / "m")], capsys)
    assert code == 0, err
    margins = time_optimal_path(rrr, JointPath(*SEED), grid=50, tau_max=0.7 * rrr.tau_max)
    assert read_plan(tmp_path / "m" / "plan.npz", rrr).duration == pytest.approx(margins.duration, rel=1e-12)
    assert margins.duration != pytest.approx(direct.duration, rel=1e-3)
    start, goal = [0.3, 0.1, 0.3], [0.2, 0.3, 0.2]
    code, out, err = _cli(main, ["--path", "line", "--start", *map(str, start), "--target", *map(str, goal),
                                 "--elbow", "down", "--grid", "50", "--quiet", "--out", str(tmp_path / "b")], capsys)
    assert code == 0, err
    line = time_optimal_path(rrr, cartesian_path(rrr, start, goal, elbow="down"), grid=50, **limits)
    plan = read_plan(tmp_path / "b" / "plan.npz", rrr)
    assert plan.duration == pytest.approx(line.duration, rel=1e-12)
    tool = [rrr.tool_pose(q)[:3, 3] for q in plan.trajectory.evaluate(np.linspace(0, line.duration, 9))[0]]
    direction = np.subtract(goal, start) / np.linalg.norm(np.subtract(goal, start))
    for x in tool:  # on the line from start to goal
        offset = x - start
        assert np.linalg.norm(offset - offset.dot(direction) * direction) < 1e-6


def test_the_free_motion_is_no_slower_than_the_fixed_path_timing(rrr):
    """The straight joint line is one motion the free planner may choose: its optimum cannot take longer."""
    from rrr_sym.plan import JointPath, time_optimal_path

    fixed = time_optimal_path(rrr, JointPath(*SEED), grid=400)
    # both continuous: a loop sampled at 1 MHz
    free = plan_motion(rrr, *SEED, torque_margin=0.0, velocity_margin=0.0, smoothing=0.0, control_rate=1e6)
    assert free.duration <= fixed.duration * (1 + 1e-3), (free.duration, fixed.duration)


@pytest.mark.slow
def test_a_plan_over_a_limit_between_its_points_is_warned_about(rrr):
    # without a margin, the torque between the ends of an interval (q and qd move, gravity changes) passes the
    # limit a little where the limit binds: joint 2 lifting the arm through the horizontal
    move = np.radians([0.0, -30.0, 0.0]), np.radians([0.0, 150.0, 0.0])
    with pytest.warns(RuntimeWarning) as record:
        plan = plan_motion(rrr, *move, tau_max=[10.0, 8.0, 10.0], qd_max=20.0, torque_margin=0.0,
                           velocity_margin=0.0, smoothing=0.0, control_rate=1e6)  # a continuous loop: one solve
    messages = [str(w.message) for w in record]
    assert any(re.search(r"exceeds the tau limit of joint 2 by [\d.]+ % between the points the NLP checks "
                         r"\(sampled at 1000 Hz\); plan with a larger torque_margin or more intervals", m)
               for m in messages), messages
    assert 1.0 < plan.ratios.tau[1] < 1.01
    # joint 3 turns inside an interval next to its limit: the parabola's vertex passes it (by 0.03 %)
    assert any("exceeds the q limit of joint 3" in m for m in messages) and 1.0 < plan.ratios.q[2] < 1.001


def test_an_interrupt_stops_ipopt_at_its_next_iteration(spinner, monkeypatch):
    """Ctrl-C's handler (rrr_sym._core.signals.polled, tested with the tuner) sets the event the iteration
    callback reads: here it is set as the solve starts."""
    import contextlib

    import rrr_sym._core.ipopt

    @contextlib.contextmanager
    def pressed(event):
        event.set()
        yield

    monkeypatch.setattr(rrr_sym._core.ipopt, "polled", pressed)
    with pytest.raises(KeyboardInterrupt, match="planning interrupted after 0 IPOPT iterations"):
        plan_motion(spinner, [0.0], [1.0], intervals=40)


# -- a sampled loop, the figure's units, the file's knots -----------------------------------------------------
def test_held_velocity_is_the_sum_of_the_held_accelerations():
    """A zero-order hold at 1 kHz of a = 100 on [0, 10.5 ms), then rest: the sample at 10 ms still sees a, so the
    held velocity reaches 11 a Ts, past the reference's 10.5 a Ts."""
    from rrr_sym.plan import held_velocity
    from rrr_sym.trajectory import PiecewisePolynomial

    a, T1 = 100.0, 0.0105
    v1 = a * T1
    trajectory = PiecewisePolynomial([0.0, T1, 0.05], [[[0.0], [0.0], [a / 2]], [[a * T1**2 / 2], [v1], [0.0]]])
    assert held_velocity(trajectory, 1000.0)[0] == pytest.approx(11 * a * 1e-3, rel=1e-12)
    assert held_velocity(trajectory, 1e6)[0] == pytest.approx(v1, abs=1.01 * a * 1e-6)  # within one sample's a Ts


@pytest.mark.slow
@pytest.mark.parametrize("intervals", [100, 400])
def test_a_plan_followed_at_the_control_rate_stays_within_qd_max(rrr, seed_plan, intervals):
    """Finer plans reach the velocity limit in many small drops of the acceleration, which a loop holding each
    sample's acceleration for 1 ms adds up: re-simulated with the exact model, |qd| stays within qd_max."""
    from rrr_sym.simulate import simulate

    plan = seed_plan if intervals == 100 else plan_motion(rrr, *SEED, intervals=intervals)
    assert plan.status == "Solve_Succeeded" and plan.control_rate == 1000.0
    assert plan.ratios.qd_held.max() <= 1.0 + 1e-3
    assert plan.duration < 0.5815 * 1.002  # the plan without the hold took 0.5815 s (100) and 0.5811 s (400)
    result = simulate(rrr, plan.trajectory, "ctc", 400.0, 40.0, duration=plan.duration + 0.1, limits=True,
                      control_rate=1000.0, backend="casadi")
    assert (np.abs(result.qd) / rrr.qd_max).max() <= 1.0, (np.abs(result.qd) / rrr.qd_max).max(axis=0)


def test_the_plan_figure_shows_each_joint_in_its_unit(seed_plan):
    from rrr_sym.model.units import JointUnits

    fig = seed_plan.plot()
    assert [ax.get_ylabel() for ax in fig.axes[:3]] == ["q (deg)"] * 3
    assert fig.axes[3].get_ylabel() == "qd (deg/s)" and fig.axes[6].get_ylabel() == "tau (N m)"
    # a middle joint shown as prismatic: metres, its force in N
    fig = seed_plan.plot(units=JointUnits(("revolute", "prismatic", "revolute")))
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels[1] == "q (m)" and labels[4] == "qd (m/s)" and labels[7] == "force (N)" and labels[6] == "tau (N m)"
    line = fig.axes[0].get_lines()[0].get_ydata()
    np.testing.assert_allclose(line[0], np.degrees(SEED[0][0]), atol=1e-9)
    assert fig.axes[1].get_lines()[0].get_ydata()[-1] == pytest.approx(SEED[1][1], abs=1e-9)  # rad as m: unscaled
    with pytest.raises(ValueError, match="units: expected one of deg, rad, got 'furlongs'"):
        seed_plan.plot(units="furlongs")
    import matplotlib.pyplot as plt

    plt.close("all")


def test_moves_that_do_not_move_and_models_that_are_not_are_refused(rrr):
    with pytest.raises(ValueError, match=r"qf: the motion does not move \(q0 and qf are the same pose\)"):
        plan_motion(rrr, SEED[0], SEED[0])
    with pytest.raises(ValueError, match=r"via\[0\]: the motion does not move \(via\[0\] is the same pose as q0\)"):
        plan_motion(rrr, SEED[0], SEED[1], via=[SEED[0]])
    with pytest.raises(ValueError, match=r"model: expected a loaded robot \(rrr_sym.load\(name\)\), got 'rrr'"):
        plan_motion("rrr", *SEED)


def test_a_plan_file_whose_pieces_do_not_join_is_refused(rrr, seed_plan, tmp_path):
    from rrr_sym.plan import save_plan
    from rrr_sym.trajectory import PiecewisePolynomial

    C = seed_plan.trajectory.coefficients.copy()
    C[37, 0, 1] += 0.01  # joint 2's position on piece 38 moved by 0.01 rad
    broken = PiecewisePolynomial(seed_plan.trajectory.times, C)
    path = save_plan(tmp_path / "plan.npz", broken, robot="rrr", objective="time", limits=seed_plan.limits(),
                     duration=seed_plan.duration)
    with pytest.raises(ValueError, match=r"plan.npz: plan file: corrupt: its pieces do not join: q of joint 2 jumps "
                                         r"by 0.01 \(SI\) at knot 37 "):
        read_plan(path, rrr)
    C = seed_plan.trajectory.coefficients.copy()
    h = np.diff(seed_plan.trajectory.times)[5]
    C[5, 1, 0] -= 0.5  # piece 6 starts 0.5 rad/s slower, and reaches the same end pose
    C[5, 2, 0] += 0.5 / h
    save_plan(path, PiecewisePolynomial(seed_plan.trajectory.times, C), robot="rrr", objective="time",
              limits=seed_plan.limits(), duration=seed_plan.duration)
    with pytest.raises(ValueError, match=r"qd of joint 1 jumps by 0.5 \(SI\) at knot 5 "):
        read_plan(path, rrr)


def test_sigterm_during_a_solve_waits_for_the_iteration_then_is_handled_as_before():
    """Inside the solve SIGTERM only sets the event IPOPT's callback reads (an exception raised there would be
    caught by CasADi); once the solve returns the handler in place before gets it."""
    import os
    import signal
    import threading

    from rrr_sym._core.signals import polled as _sigterm_after_the_iteration

    seen = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        event = threading.Event()
        with _sigterm_after_the_iteration(event):
            os.kill(os.getpid(), signal.SIGTERM)
            assert event.is_set() and seen == []
        assert seen == [signal.SIGTERM]
        with _sigterm_after_the_iteration(threading.Event()):
            pass
        assert seen == [signal.SIGTERM]  # nothing received, nothing passed on
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_a_start_on_the_limit_within_its_slack_is_planned_without_a_warning(rrr):
    """A pose within LIMIT_SLACK beyond a limit is on it for the check of the poses and for the warning alike."""
    import warnings

    from rrr_sym.model.limits import LIMIT_SLACK

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        plan = plan_motion(rrr, q0=[3.14159 + 0.9 * LIMIT_SLACK, 0.3, -0.5], qf=[1.0, 0.8, -0.2])
    assert plan.duration > 0
    with pytest.raises(ValueError, match=r"^q0: joint 1 at 3\.14161 is outside its limits \[-3\.14159, 3\.14159\]"):
        plan_motion(rrr, q0=[3.14159 + 2 * LIMIT_SLACK, 0.3, -0.5], qf=[1.0, 0.8, -0.2])
