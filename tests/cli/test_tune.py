"""``python -m rrr_sym.tune``: outputs, the gains file round trip, failures and bad input."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rrr_sym.cli import simulate as simulate_cli
from rrr_sym import task as tasks
from rrr_sym.cli.tune import main
from references import ROBOTS

ROBOT = ROBOTS / "rrr.toml"


@pytest.mark.slow
def test_default_run_writes_gains_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["gains.toml", "tune_summary.json", "tune_error.png", "tune_torque.png", "tune_cost.png"])
    summary = json.loads((out / "tune_summary.json").read_text(), parse_constant=pytest.fail)  # no NaN/Infinity
    assert summary["ipopt_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert summary["optimal"]["cost"] < summary["initial"]["cost"]
    assert len(summary["optimal"]["scenarios"]) == 3 and summary["iterations"] > 0
    for scenario in summary["optimal"]["scenarios"]:
        assert max(scenario["time_over_limit"]) == 0.0
    # the objective split: each scenario's terms sum to its cost, and the totals to the objective
    for key in ("initial", "optimal"):
        part = summary[key]
        for scenario in part["scenarios"]:
            t = scenario["terms"]
            assert t["error"] + t["rate"] + t["torque"] == pytest.approx(scenario["cost"], rel=1e-12)
            assert t["total"] == pytest.approx(scenario["cost"], rel=1e-12)
        assert part["terms"]["total"] == pytest.approx(part["cost"], rel=1e-12)
        assert part["Ki"] == [0.0, 0.0, 0.0]
    assert summary["cost_history"][0] == pytest.approx(summary["initial"]["cost"], rel=1e-9)
    assert summary["cost_history"][-1] == pytest.approx(summary["optimal"]["cost"], rel=1e-6)
    floors = [s["torque_at_perfect_tracking"] for s in summary["optimal"]["scenarios"]]
    assert floors[0] == 0.0 and 0 < floors[1] < floors[2]        # payloads 0, 0.25, 0.5 kg
    assert summary["torque_at_perfect_tracking"] == pytest.approx(sum(floors) / 3, rel=1e-12)
    # Kp = 2500, the upper bound, on joint 1, and joint 3 on the damping floor: named, with what to do
    hits = {(h["gain"], h["joint"], h["side"]): h for h in summary["on_bounds"]}
    assert {("Kp", 1, "upper"), ("zeta", 3, "lower")} <= set(hits)
    assert "lower --zeta-min (task key zeta_min; 0: no floor)" in hits[("zeta", 3, "lower")]["message"]
    message = ("Kp of joint 1 ended on its upper bound 2500: the optimum may lie beyond; widen --kp-bounds "
               "(task key kp_bounds)")
    assert hits[("Kp", 1, "upper")]["message"] == message and hits[("Kp", 1, "upper")]["bound"] == 2500.0
    assert message in printed
    # the before/after table, in degrees and N m, the same numbers as the metrics (SI) of each scenario
    for row, before, after in zip(summary["comparison"], summary["initial"]["scenarios"],
                                  summary["optimal"]["scenarios"]):
        assert row["units"] == {"error": ["deg"] * 3, "torque": ["N m"] * 3}
        assert row["rms_error"]["after"] == pytest.approx([math.degrees(v) for v in after["rms_error"]], rel=1e-12)
        assert row["max_error"]["before"] == pytest.approx([math.degrees(v) for v in before["max_error"]], rel=1e-12)
        assert row["peak_tau"]["after"] == pytest.approx(after["peak_tau"], rel=1e-12)
        line = next(x for x in printed.splitlines() if x.strip().startswith("max |error|")
                    and f"{row['max_error']['before'][2]:.4g} -> {row['max_error']['after'][2]:.4g} deg" in x)
        assert line.rstrip().endswith("deg")
    for text in ("objective J (mean over 3 scenarios; IPOPT's objective): ", "error Q e^2", "torque at perfect tracking",
                 "peak |tau|", " N m"):
        assert text in printed, text
    assert all(10 <= k <= 2500 for k in summary["optimal"]["Kp"])      # clipped into the bounds, exactly
    assert all(1 <= k <= 100 for k in summary["optimal"]["Kd"])
    # the gains file is what simulate --gains reads
    gains = tasks.read_gains(out / "gains.toml", 3)
    assert gains["Kp"] == pytest.approx(summary["optimal"]["Kp"]) and gains["controller"] == "ctc"
    sim = tmp_path / "sim"
    assert simulate_cli.main(["--gains", str(out / "gains.toml"), "--duration", "3", "--out", str(sim),
                               "--quiet"]) == 0
    info = json.loads((sim / "summary.json").read_text())["info"]
    assert info["Kp"] == pytest.approx(summary["optimal"]["Kp"])


@pytest.mark.slow
def test_unreachable_limits_exit_2_naming_the_joint_and_the_torque(tmp_path, capsys):
    """tau_max on the shoulder far below its gravity torque (about 4.6 N m): no gains can meet it, and the tuner
    says so before any work, as plan does, naming the joint and the torque (it ended with IPOPT's status)."""
    import rrr_sym
    from derive.__main__ import main as derive

    text = ROBOT.read_text().replace('name = "rrr"', 'name = "rrr_weak"').replace("tau_max = 25.0", "tau_max = 0.5")
    path = tmp_path / "rrr_weak.toml"
    path.write_text(text)
    assert derive([str(path), "--out", str(tmp_path / "gen"), "--quiet"]) == 0
    out = tmp_path / "out"
    code = main(["--robot", str(tmp_path / "gen" / "rrr_weak"), "--q0", "0", "20", "-40", "--qf", "90", "60", "-30",
                 "--duration", "1", "--max-iter", "30",
                 "--scenarios", "payload=0", "--quiet", "--out", str(out)])
    assert code == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # --quiet
    # the robot's first load may say it compiles, when that takes long; then the one-line error
    lines = [line for line in captured.err.splitlines() if not line.startswith("rrr_sym: compiling ")]
    err = "\n".join(lines)
    weak = rrr_sym.load(tmp_path / "gen" / "rrr_weak")
    G = weak.gravity(np.deg2rad([0.0, 20.0, -40.0]))           # the default move's start
    assert abs(G[1]) > 5 * weak.tau_max[1] == 2.5
    assert len(lines) == 1 and err.startswith("error: scenario 'payload=0': holding the pose at t = 0 s against "
                                              f"gravity takes {abs(G[1]):.4g} N m on joint 2, more than its limit "
                                              "0.5 N m"), err
    assert "IPOPT" not in err and "--scenarios" in err
    assert not out.exists()


@pytest.mark.parametrize("args,message", [
    (["--scenarios", "payload"], "expected key=value"),
    (["--scenarios", "payload=-1"], "--scenarios: scenario 'payload=-1': payload: expected a number in [0, 1e+06] (kg)"),
    (["--scenarios", "colour=red"], "keys payload, mass_error, offset"),
    (["--scenarios", "mass_error=1e300"], "Scenario 'mass_error=1e300': m1 = 1.5e+300: expected a mass >= 0 and "
                                          "<= 1e+06 kg for link 1"),
    (["--kp-bounds", "100", "10"], "--kp-bounds: expected lower < upper, got 100 >= 10"),
    (["--zeta-min", "-1"], "--zeta-min: expected a number >= 0, got '-1'"),
    (["--zeta-min", "inf"], "--zeta-min: expected a number >= 0, got 'inf'"),
    (["--zeta-min", "1e300"], "--zeta-min: a damping ratio of 1e+300 on joint 1 needs Kd >= "),
    (["--zeta-min", "5"], "(--kp-bounds), above its upper bound (--kd-bounds) 100 at 1000 Hz; lower --zeta-min or "),
    (["--max-iter", "0"], "--max-iter: expected an integer in [1, 100000], got '0'"),
    (["--robot", "nosuch"], "unknown robot"),
    (["--weights", "1", "0", "-1"], "--weights: expected 3 numbers >= 0, got '1 0 -1'"),
    (["--schedule", "0"], "--schedule: expected an integer in [1, 64], got '0'"),
    (["--schedule", "2.5"], "--schedule: expected an integer in [1, 64], got '2.5'"),
    (["--schedule", "1000"], "--schedule: expected an integer in [1, 64], got '1000'"),
    (["--schedule", "20", "--duration", "0.01"], "--schedule / --duration: a schedule of 20 segments over 11 "
                                                 "controller samples (0.01 s at 1000 Hz) leaves segments without "
                                                 "a sample; give at most 11 segments"),
    (["--smoothness", "-1"], "--smoothness: expected a number in [0, 1e+06], got '-1'"),
    (["--smoothness", "nan"], "--smoothness: expected a number in [0, 1e+06], got 'nan'"),
    (["--schedule", "4", "--smoothness", "1e300"], "--smoothness: expected a number in [0, 1e+06], got '1e300'"),
    (["--smoothness", "0.1"], "--smoothness: a smoothness weight penalises steps between the segments of a "
                              "schedule, and --schedule (default) gives constant gains"),
])
def test_bad_input_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(args + ["--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.parametrize("hit, task, message", [
    (("Kd", 2, "lower", 1.0, 1.0), {}, "Kd of joint 2 ended on its lower bound 1: the optimum may lie below; "
                                       "widen --kd-bounds (task key kd_bounds)"),
    (("omega", 1, "upper", 50.0, 50.0), {}, "omega = sqrt(Kp) of joint 1 ended on its upper bound 50: the optimum "
                                            "may lie beyond; widen --kp-bounds (task key kp_bounds)"),
    (("zeta", 3, "lower", 0.7, 0.7), {"zeta_min": 0.7}, "the damping ratio of joint 3 ended on its lower bound 0.7: "
                                                        "the optimum may be less damped; lower --zeta-min (task key "
                                                        "zeta_min; 0: no floor)"),
    (("zeta", 1, "lower", 0.05, 0.05), {"zeta_min": 0.0}, "Kd / (2 sqrt(Kp)) of joint 1 ended on its lower bound "
                                                          "0.05, fixed in --parametrization natural: the optimum may "
                                                          "be less damped; use --parametrization gains"),
    (("zeta", 1, "upper", 5.0, 5.0), {}, "ended on its upper bound 5, fixed in --parametrization natural: the "
                                         "optimum may be more damped; use --parametrization gains"),
])
def test_bound_messages_name_the_flag(hit, task, message):
    from rrr_sym.cli.tune import bound_message
    from rrr_sym.tune import GainOnBound

    assert message in bound_message(GainOnBound(*hit), task)


# -- units by joint type, stable default gains, schema caps --------------------------------------------------

def _resolve(flags):
    full = {name: None for name in tasks.KEYS}
    full.update(flags)
    return tasks.resolve(tasks.TUNE, None, {k: v for k, v in full.items() if k in tasks.TUNE}, "tune")


def test_scenario_offsets_are_degrees_on_revolute_and_metres_on_prismatic_joints():
    from rrr_sym.cli.tune import scenarios_of
    from rrr_sym.model.units import JointUnits

    task, _ = _resolve({"robot": "scara", "scenarios": ["offset=5,offset_m=0.01"]})
    units = JointUnits(("revolute", "revolute", "prismatic", "revolute"))
    (scenario,) = scenarios_of(task, units)
    assert scenario.offset == pytest.approx((math.radians(5), math.radians(5), 0.01, math.radians(5)), rel=1e-15)
    task, _ = _resolve({"robot": "scara", "scenarios": ["offset=0.1"], "angles": "rad"})
    assert scenarios_of(task, JointUnits(units.types, "rad"))[0].offset == pytest.approx((0.1, 0.1, 0.0, 0.1))


@pytest.mark.parametrize("flags, message", [
    ({"robot": "rrr", "scenarios": ["offset_m=0.01"]}, "rrr has no prismatic joint to offset; use offset"),
    ({"robot": "scara", "e_max": ["1"]}, "--e-max: scara has revolute and prismatic joints, so one e_max cannot "
                                         "be in both units; give one per joint (joint 1 in deg, joint 2 in deg, "
                                         "joint 3 in m, joint 4 in deg), got '1'"),
    ({"kp": ["1e308"]}, "--kp: expected 3 numbers in [0, 1e+09] (or one for all), got '1e308'"),
    ({"kd_bounds": ["1", "1e12"]}, "--kd-bounds: expected 2 numbers in [0, 1e+09], got '1 1e12'"),
    ({"scenarios": ["offset=200"]}, "offset: expected a number in [-180, 180] (deg), got '200'"),
])
def test_refused_task_values(flags, message):
    with pytest.raises(tasks.TaskError) as info:
        _resolve(flags)
    assert message in str(info.value)


def test_e_max_per_joint_in_the_input_units():
    task, _ = _resolve({"robot": "scara", "e_max": ["2", "2", "0.005", "3"]})
    assert task["e_max"].tolist() == [2, 2, 0.005, 3]
    task, _ = _resolve({"robot": "rrr", "e_max": ["2"]})          # all revolute: one for all is fine
    assert task["e_max"].tolist() == [2, 2, 2]


@pytest.mark.parametrize("controller", ["ctc", "pdg", "pid", "adaptive"])
def test_default_gains_by_controller_and_flags_win(controller):
    from rrr_sym.control import default_gains

    for defaults in (tasks.SIMULATE, tasks.TUNE):
        task, _ = tasks.resolve(defaults, None, {"controller": controller}, "x")
        assert task["kp"] is None and task["kd"] is None       # no layer gave them: setup takes the robot's
        _, _, controller_model, trajectory, gains = tasks.setup(task)
        # the command lines' defaults are the library's (the tuner's start when none is given)
        expected = default_gains(controller, controller_model, trajectory, task["duration"])
        assert gains.Kp.tolist() == pytest.approx(expected.Kp.tolist()) and \
            gains.Kd.tolist() == pytest.approx(expected.Kd.tolist())
    task, _ = tasks.resolve(tasks.SIMULATE, None, {"controller": controller, "kd": ["5"]}, "x")
    assert task["kd"].tolist() == [5] * 3 and task["kp"] is None
    assert tasks.setup(task)[4].Kd.tolist() == [5] * 3


def test_unstable_initial_gains_exit_2_naming_the_flag(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--controller", "pdg", "--kp", "400", "--kd", "40", "--duration", "0.5", "--scenarios",
                 "payload=0", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --kd: the initial gains Kp [400, 400, 400], Kd [40, 40, 40] of pdg make the "
                          "sampled loop unstable") and "give --kp/--kd" in err and err.count("\n") == 1, err
    assert not out.exists()


def test_stability_cap_messages_do_not_say_widen():
    from rrr_sym.cli.tune import bound_message
    from rrr_sym.tune import GainOnBound

    text = bound_message(GainOnBound("Kd", 3, "upper", 7.8, 7.8, "stability"), {})
    assert "discrete-time stability cap 7.8" in text and "widen --kd-bounds" not in text and "control_rate" in text


@pytest.mark.slow
def test_schedule_run_writes_a_schedule_that_simulate_refuses_by_name(tmp_path, capsys):
    """--schedule 2 on a short move: gains.toml holds two rows of Kp and Kd and their starts, the summary
    too; simulate --gains, which takes constant gains, refuses the file naming it, instead of using a row."""
    task = tmp_path / "task.toml"
    task.write_text('move_time = 0.4\nduration = 0.4\nscenarios = ["mass_error=0.2"]\nschedule = 2\n'
                    'smoothness = 0.1\nq0 = [0.0, 20.0, -40.0]\nqf = [30.0, 40.0, -30.0]\n')
    out = tmp_path / "out"
    assert main(["--config", str(task), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "a schedule of 2 segments" in printed
    summary = json.loads((out / "tune_summary.json").read_text())
    assert len(summary["optimal"]["Kp"]) == 2 and len(summary["optimal"]["Kp"][0]) == 3
    assert summary["optimal"]["starts"] == [0.0, 0.201]          # ceil(401 / 2) samples at 1 kHz
    assert summary["task"]["schedule"] == 2 and summary["task"]["smoothness"] == 0.1
    text = (out / "gains.toml").read_text()
    assert "starts = [0.0, 0.201]" in text and text.count("], [") == 2
    with pytest.raises(tasks.TaskError, match=r"holds a gain schedule \(2 rows of Kp, one per segment, and their "
                                              r"starts\); python -m rrr_sym.simulate --gains takes constant gains"):
        tasks.read_gains(out / "gains.toml", 3)
    assert simulate_cli.main(["--gains", str(out / "gains.toml"), "--out", str(tmp_path / "sim"), "--quiet"]) == 2
    assert "holds a gain schedule" in capsys.readouterr().err
    # the tuner refusing it as its initial gains names itself, not simulate
    assert main(["--gains", str(out / "gains.toml"), "--out", str(tmp_path / "again"), "--quiet"]) == 2
    assert "python -m rrr_sym.tune --gains takes constant gains" in capsys.readouterr().err


@pytest.mark.parametrize("text, message", [
    ('Kp = [[100.0, 100.0, 100.0]]\nKd = [[20.0, 20.0, 20.0]]\nstarts = [0.0]\n', r"\(1 row of Kp, one per segment"),
    ('Kp = [100.0, 100.0, 100.0]\nKd = [20.0, 20.0, 20.0]\nstarts = [0.0]\n',
     r"key 'starts' belongs to a gain schedule, but Kp and Kd are constant gains \(one row\); drop starts"),
])
def test_gains_files_of_one_row_or_a_stray_starts(tmp_path, text, message):
    path = tmp_path / "gains.toml"
    path.write_text(text)
    with pytest.raises(tasks.TaskError, match=message):
        tasks.read_gains(path, 3)


def test_a_task_file_schedule_of_4_point_0_is_refused_as_the_flag_is(tmp_path, capsys):
    task = tmp_path / "task.toml"
    task.write_text("schedule = 4.0\n")
    assert main(["--config", str(task), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "key 'schedule': expected an integer in [1, 64], got 4.0" in err and err.count("\n") == 1, err
