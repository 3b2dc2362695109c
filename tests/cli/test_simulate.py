"""``python -m rrr_sym.simulate``: outputs, task files, gains files, and bad input."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from rrr_sym.cli import simulate as cli
from rrr_sym import task as tasks
from rrr_sym.cli.simulate import main

EXPECTED = ["position.png", "velocity.png", "acceleration.png", "torque.png", "error.png", "path3d.png",
            "results.csv", "results.npz", "summary.json"]


def test_default_run_writes_every_figure_and_file(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "out")]) == 0
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert written == sorted(EXPECTED)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["task"]["controller"] == "ctc" and summary["task"]["robot"] == "rrr"
    assert len(summary["metrics"]["rms_error"]) == 3
    assert max(summary["metrics"]["max_error"]) < 1e-3  # the exact model tracks closely (SI, named)
    assert summary["units"]["metrics"]["max_error"] == ["rad"] * 3
    assert summary["units"]["task_positions"] == ["deg"] * 3 and summary["units"]["outputs"][0]["position"] == "deg"
    header = (tmp_path / "out" / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t [s]", "q1 [deg]", "q2 [deg]", "q3 [deg]"] and "tau3 [N m]" in header
    assert "error1 [deg]" in header and "tau_demand1 [N m]" in header
    out = capsys.readouterr().out
    assert out.startswith("rrr: ctc (computed torque) over 4 s") and "wrote" in out
    assert "rms error" in out and " deg " in out and " N m" in out
    # the seed arm's move is the paper's, in 3 s, whatever else changed
    assert summary["task"]["q0"] == [0.0, 20.0, -40.0] and summary["task"]["qf"] == [90.0, 60.0, -30.0]
    np.testing.assert_allclose(summary["trajectory"]["qf"], np.radians([90.0, 60.0, -30.0]), rtol=0, atol=1e-15)
    assert summary["task"]["move_time"] == 3.0 and summary["task"]["duration"] == 4.0
    for name in EXPECTED[:6]:
        assert (tmp_path / "out" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_task_file_reproduces_the_python_api(tmp_path, rrr):
    task = tmp_path / "task.toml"
    task.write_text(
        'q0 = [10.0, 30.0, -50.0]\nqf = [-20.0, 45.0, -20.0]\nmove_time = 1.0\nduration = 1.5\n'
        'controller = "pdg"\nkp = [300.0, 350.0, 250.0]\nkd = 30.0\npayload = 0.3\nmodel_error = 0.1\n'
        'trajectory = "cubic"\ncontrol_rate = 500.0\ndt = 0.001\n'
    )
    out = tmp_path / "out"
    assert main(["--config", str(task), "--out", str(out), "--quiet"]) == 0
    saved = np.load(out / "results.npz")

    from rrr_sym.control import scaled_inertia
    from rrr_sym.simulate import simulate
    from rrr_sym.trajectory import Cubic

    deg = np.pi / 180
    traj = Cubic(np.array([10.0, 30.0, -50.0]) * deg, np.array([-20.0, 45.0, -20.0]) * deg, 1.0)
    result = simulate(rrr, traj, "pdg", Kp=[300, 350, 250], Kd=30, duration=1.5, control_rate=500, dt=1e-3,
                      plant=rrr.with_params(payload=0.3), controller_model=scaled_inertia(rrr, 1.1))
    np.testing.assert_array_equal(saved["q"], result.q)
    np.testing.assert_array_equal(saved["tau"], result.tau)


def test_every_option_has_a_task_file_key():
    dests = {a.dest for a in cli.parser()._actions if a.dest not in ("help", "config", "show", "quiet")}
    assert dests <= set(tasks.SIMULATE), dests - set(tasks.SIMULATE)


def test_gains_file(tmp_path):
    gains = tmp_path / "gains.toml"
    gains.write_text('[gains]\ncontroller = "ctc"\nKp = [100.0, 200.0, 300.0]\nKd = [20.0, 28.0, 35.0]\n')
    out = tmp_path / "out"
    assert main(["--gains", str(gains), "--duration", "0.5", "--move-time", "0.4", "--out", str(out), "--quiet"]) == 0
    info = json.loads((out / "summary.json").read_text())["info"]
    assert info["Kp"] == [100.0, 200.0, 300.0] and info["Kd"] == [20.0, 28.0, 35.0]


@pytest.mark.parametrize("args,message", [
    (["--robot", "nosuch"], "unknown robot 'nosuch'"),
    (["--q0", "1", "2"], "--q0: expected 3 numbers (or one for all), got '1 2'"),
    (["--kp", "1", "2"], "--kp: expected 3 numbers in [0, 1e+09] (or one for all), got '1 2'"),
    (["--start", "0.3", "0.1", "0.3", "--target", "2", "0", "0"], "out of reach"),
    (["--kp", "-5"], "--kp: expected 3 numbers in [0, 1e+09] (or one for all), got '-5'"),
    (["--dt", "0"], "--dt: expected a number > 0 (s), got '0'"),
    (["--dt", "0.0007"], "divides the controller period 1/control_rate = 0.001 s into whole steps"),
    (["--duration", "-1"], "--duration: expected a number > 0 (s), got '-1'"),
    (["--payload", "-1"], "--payload: expected a number in [0, 1e+06] (kg), got '-1'"),
    (["--start", "0.3", "0.1", "0.3"], "give both --start and --target"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(args + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1, err
    assert not out.exists()


def test_bad_task_file(tmp_path, capsys):
    task = tmp_path / "task.toml"
    task.write_text("colour = 'red'\n")
    assert main(["--config", str(task), "--out", str(tmp_path / "out")]) == 2
    assert "unknown key 'colour'" in capsys.readouterr().err
    task.write_text("q0 = [\n")
    assert main(["--config", str(task), "--out", str(tmp_path / "out")]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_divergence_exits_1_with_the_message(tmp_path, capsys):
    assert main(["--kp", "1e9", "--kd", "0", "--no-limits", "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "diverged at t =" in err and "joint" in err and "smaller step" in err
    assert not (tmp_path / "out").exists()


def test_argparse_errors_exit_2_without_traceback(tmp_path):
    result = subprocess.run([sys.executable, "-m", "rrr_sym.simulate", "--controller", "lqr"],
                            capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 2 and "invalid choice" in result.stderr and "Traceback" not in result.stderr


def test_animation(tmp_path):
    out = tmp_path / "out"
    assert main(["--duration", "0.3", "--move-time", "0.2", "--animate", "--out", str(out), "--quiet"]) == 0
    assert (out / "arm.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


# -- units by joint type -------------------------------------------------------------------------------------
def test_prismatic_positions_are_metres_and_outputs_name_their_units(tmp_path, capsys):
    """``--q0 0 30 0.05 0`` on the SCARA: joint 3 (prismatic) starts at 0.05 m, not 0.05 deg."""
    out = tmp_path / "out"
    assert main(["--robot", "scara", "--q0", "0", "30", "0.05", "0", "--qf", "10", "40", "0.1", "-10",
                 "--move-time", "0.2", "--duration", "0.3", "--out", str(out)]) == 0
    with np.load(out / "results.npz") as data:
        q_des, error = data["q_des"], data["error"]
    np.testing.assert_allclose(q_des[0], [0.0, np.radians(30.0), 0.05, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(q_des[-1], [np.radians(10.0), np.radians(40.0), 0.1, np.radians(-10.0)],
                               rtol=0, atol=1e-15)
    lines = (out / "results.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[1:5] == ["q1 [deg]", "q2 [deg]", "q3 [m]", "q4 [deg]"]
    assert "tau3 [N]" in header and "tau4 [N m]" in header and "tau_demand3 [N]" in header
    assert "qd3 [m/s]" in header and "qdd2 [deg/s²]" in header
    last = dict(zip(header, map(float, lines[-1].split(","))))
    assert last["q_des3 [m]"] == pytest.approx(0.1, abs=1e-15) and last["q_des2 [deg]"] == pytest.approx(40.0)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"]["q0"] == [0.0, 30.0, 0.05, 0.0]  # as given: deg, deg, m, deg
    assert summary["units"]["task_positions"] == ["deg", "deg", "m", "deg"]
    assert summary["units"]["metrics"]["max_error"] == ["rad", "rad", "m", "rad"]  # SI, named
    assert summary["units"]["metrics"]["peak_tau"] == ["N m", "N m", "N", "N m"]
    assert summary["units"]["outputs"][2] == {"type": "prismatic", "position": "m", "velocity": "m/s",
                                              "acceleration": "m/s²", "effort": "N"}
    # the metrics (SI) against the samples (every step is kept)
    np.testing.assert_allclose(summary["metrics"]["max_error"], np.abs(error).max(axis=0), rtol=1e-12)
    table = capsys.readouterr().out
    assert "prismatic" in table and " m " in table + " " and " N " in table + " " and "0.001 m" in table


def test_units_rad_for_the_outputs(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--units", "rad", "--move-time", "0.2", "--duration", "0.3", "--out", str(out)]) == 0
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[1:4] == ["q1 [rad]", "q2 [rad]", "q3 [rad]"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"]["q0"] == [0.0, 20.0, -40.0] and summary["task"]["angles"] == "deg"  # input kept as given
    assert summary["task"]["units"] == "rad" and summary["units"]["outputs"][0]["position"] == "rad"
    table = capsys.readouterr().out
    assert " rad" in table and " deg" not in table


# -- the default task of any robot ---------------------------------------------------------------------------
#: The rule q0 = mid - r/4, qf = mid + r/4 worked by hand from derive/robots/*.toml's joint limits.
DEFAULT_MOVES = {
    "planar2r": ([-45.0, -45.0], [45.0, 45.0]),                                     # +-180 deg
    "scara": ([-np.degrees(0.625), -np.degrees(0.625), 0.075, -np.degrees(3.14159 / 4)],  # +-2.5 rad, [0, 0.2] m,
              [np.degrees(0.625), np.degrees(0.625), 0.125, np.degrees(3.14159 / 4)]),   # +-3.14159 rad
    "puma560": ([-40.0, 39.375, -95.625, -5.0, -25.0, -45.0],                       # +-160, [-45, 225], [-225, 45],
                [40.0, 95.625, -39.375, 65.0, 25.0, 45.0]),                         # [-110, 170], +-100, +-266 (clip)
}


@pytest.mark.parametrize("robot", sorted(DEFAULT_MOVES))
def test_any_robot_alone_runs_its_default_move(tmp_path, robot):
    out = tmp_path / "out"
    assert main(["--robot", robot, "--duration", "0.2", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    q0, qf = DEFAULT_MOVES[robot]
    np.testing.assert_allclose(summary["task"]["q0"], q0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(summary["task"]["qf"], qf, rtol=1e-12, atol=1e-12)
    assert summary["sources"]["q0"] == "--q0 (default)" and summary["task"]["move_time"] == 3.0


def test_a_real_default_run_of_another_robot(tmp_path, capsys):
    """``--robot planar2r`` and nothing else: 3 s move, 4 s simulated, tracked closely by CTC."""
    out = tmp_path / "out"
    assert main(["--robot", "planar2r", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"]["duration"] == 4.0 and summary["info"]["controller"] == "ctc"
    with np.load(out / "results.npz") as data:
        np.testing.assert_allclose(data["q"][-1], np.radians([45.0, 45.0]), atol=np.radians(0.05))
    assert "planar2r: ctc (computed torque) over 4 s" in capsys.readouterr().out


def test_the_move_time_respects_qd_max():
    """A robot whose joints are slow gets a longer default move: peak quintic speed <= qd_max / 2."""
    manifest = {"n": 2, "joints": [{"type": "revolute", "q_limits": [-3.0, 3.0], "qd_max": 0.5},
                                   {"type": "prismatic", "q_limits": [0.0, 0.4], "qd_max": 1.0}]}
    q0, qf, move_time = tasks.default_move(manifest, "slow", "rad")
    np.testing.assert_allclose(q0, [-0.75, 0.15]) and np.testing.assert_allclose(qf, [0.75, 0.25])
    assert 1.875 * 1.5 / move_time <= 0.25 and move_time == pytest.approx(11.3)  # 11.25 s up to tenths
    manifest["joints"][0]["q_limits"] = [1.0, float("nan")]
    with pytest.raises(ValueError, match=r"joint 1: q_limits \[1, nan\]"):
        tasks.default_move(manifest, "slow")


# -- the task as run ------------------------------------------------------------------------------------------
def test_summary_records_the_joints_inverse_kinematics_chose(tmp_path, rrr):
    out = tmp_path / "out"
    start, target = [0.3, 0.1, 0.35], [0.2, -0.2, 0.3]
    assert main(["--start", *map(str, start), "--target", *map(str, target), "--move-time", "0.2",
                 "--duration", "0.3", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key, point in (("q0", start), ("qf", target)):
        q = np.radians(summary["task"][key])  # recorded in the input units (deg)
        np.testing.assert_allclose(rrr.tool_pose(q)[:3, 3], point, atol=1e-9)  # forward kinematics, independent
        np.testing.assert_allclose(summary["trajectory"][key], q, rtol=1e-12)
        assert summary["sources"][key].startswith("inverse kinematics of --")
    assert summary["task"]["q0"] != [0.0, 20.0, -40.0]


# -- the table: settling, chattering, stability warnings, the controller's name --------------------------------
def _result(**extra):
    from rrr_sym.simulate import SimulationResult

    t = np.arange(5) * 0.5
    q = np.zeros((5, 2))
    q_des = np.column_stack([np.full(5, 1e-4), [0.0, 0.0, 0.01, 0.0, 0.01]])  # joint 1 in the band throughout
    zero = np.zeros((5, 2))
    return SimulationResult(t=t, q=q, qd=zero, qdd=zero, tau=zero, tau_demand=zero, q_des=q_des, qd_des=zero,
                            qdd_des=zero, tau_max=np.array([10.0, 20.0]),
                            joint_types=["revolute", "prismatic"], **extra)


def test_table_says_always_never_and_prints_stability_warnings():
    from rrr_sym.model.units import JointUnits

    result = _result(stability=["joint 2: Kd Ts (M^-1)_22 = 2.03 > 2 at t = 1.47 s", {"message": "as a dict"}])
    table = cli.metrics_table(result, JointUnits(result, angles="deg"))
    settling = next(line for line in table.splitlines() if line.startswith("settling time"))
    assert settling.split()[-2:] == ["always", "never"] and "0.000" not in settling
    assert "the error stayed within the band from the start" in table
    assert "1.000e-02 m" in table and f"{np.degrees(1e-4):.3e} deg" in table
    last = table.splitlines()[-1]
    assert last.startswith("stability: 2 warnings before the run (joint 2)") and "info.stability" in last


def test_table_has_the_peak_velocity_against_qd_max_when_given():
    from rrr_sym.model.units import JointUnits

    import dataclasses

    result = dataclasses.replace(_result(), qd=np.tile([0.5, -0.2], (5, 1)))  # rad/s and m/s
    table = cli.metrics_table(result, JointUnits(result, angles="deg"), qd_max=[2.0, 0.25]).splitlines()
    peak = next(line for line in table if line.startswith("peak |qd|"))
    limit = next(line for line in table if line.startswith("qd_max"))
    assert f"{np.degrees(0.5):.4g} deg/s" in peak and "0.2 m/s" in peak
    assert f"{np.degrees(2.0):.4g} deg/s" in limit and "0.25 m/s" in limit
    assert not any(line.startswith("peak |qd|") for line in cli.metrics_table(result).splitlines())


def test_table_has_a_chattering_row_when_the_result_has_onsets():
    from rrr_sym.simulate import SimulationResult
    from rrr_sym.model.units import JointUnits

    class Chattering(SimulationResult):
        @property
        def chattering_onset(self):
            return np.array([np.nan, 1.5])

    base = _result()
    result = Chattering(**{f: getattr(base, f) for f in SimulationResult.__dataclass_fields__})
    row = next(line for line in cli.metrics_table(result, JointUnits(result)).splitlines()
               if line.startswith("chattering from (s)"))
    assert row.split()[-2:] == ["none", "1.500"]


def test_the_controller_is_named(tmp_path, capsys):
    assert main(["--controller", "pdg", "--kp", "100", "--kd", "5", "--move-time", "0.2", "--duration", "0.2",
                 "--out", str(tmp_path / "out")]) == 0
    first, gains = capsys.readouterr().out.splitlines()[:2]
    assert first.startswith("rrr: pdg (PD + gravity) over 0.2 s")
    assert gains == "gains: Kp = 100 (--kp), Kd = 5 (--kd)"  # pdg has no Ki to show


# -- warnings: one line on every path -------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("entry", [["-m", "rrr_sym.simulate"],
                                   ["-c", "import sys; from rrr_sym.cli.simulate import main; sys.exit(main())"]],
                         ids=["python -m", "console script"])
def test_warnings_print_as_one_line(tmp_path, entry):
    """No C compiler: the fallback warning from rrr_sym.load is one line, without a source path."""
    import os

    env = dict(os.environ, CC=str(tmp_path / "no-cc"), RRR_SYM_CACHE=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, *entry, "--duration", "0.05", "--move-time", "0.05", "--quiet",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, env=env, cwd=tmp_path,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert lines and all(line.startswith("warning: ") for line in lines), proc.stderr
    assert "no working C compiler" in proc.stderr and ".py:" not in proc.stderr


# -- --path line ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("move", [["--start", "0.3", "0.1", "0.35", "--target", "0.2", "-0.2", "0.3"],
                                  ["--q0", "10", "30", "-60", "--qf", "-20", "40", "-50"]], ids=["points", "joints"])
def test_path_line_keeps_the_tool_point_on_the_straight_line(tmp_path, move, rrr):
    out = tmp_path / "out"
    assert main(move + ["--path", "line", "--move-time", "0.3", "--duration", "0.4", "--out", str(out),
                        "--quiet"]) == 0
    with np.load(out / "results.npz") as data:
        q_des = data["q_des"]
    points = np.array([rrr.tool_pose(q)[:3, 3] for q in q_des[::10]])
    a, b = points[0], points[-1]
    u = (b - a) / np.linalg.norm(b - a)
    off_line = np.linalg.norm((points - a) - np.outer((points - a) @ u, u), axis=1)
    assert off_line.max() < 1e-6 and np.linalg.norm(b - a) > 0.05
    if move[0] == "--start":
        np.testing.assert_allclose(a, [0.3, 0.1, 0.35], atol=1e-9)


def test_an_inverse_kinematics_solution_outside_the_joint_limits_is_refused(tmp_path, capsys):
    """The numeric solution for this PUMA point has joint 1 beyond its +-160 deg: refused, not run."""
    out = tmp_path / "out"
    assert main(["--robot", "puma560", "--start", "0.4", "0.1", "0.3", "--target", "0.4", "-0.1", "0.3",
                 "--duration", "0.2", "--out", str(out)]) == 2
    # the first use of the robot says it compiles, when that takes long; then the one-line error
    err = "".join(line for line in capsys.readouterr().err.splitlines(keepends=True)
                  if not line.startswith("rrr_sym: compiling "))
    assert err.startswith("error: --start: inverse kinematics reached the point with joint 1 at ") and \
        "outside its limits [-160, 160] deg" in err and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.slow
def test_stability_warning_prints_once_before_the_run(tmp_path):
    """The README's unstable PD + G gains: the warning is printed once, as one line on stderr (by the stability
    check, before the simulation), the table ends with a note naming the joint, summary.json records it."""
    import json
    import subprocess
    import sys

    def main(args):  # a process of its own: pytest would record the warning instead of letting it print
        done = subprocess.run([sys.executable, "-m", "rrr_sym.simulate", *args], capture_output=True, text=True)
        captured.out, captured.err = done.stdout, done.stderr
        return done.returncode

    class captured:
        out = err = ""

    args = ["--controller", "pdg", "--kp", "100", "--kd", "10", "--duration", "1.0", "--out", str(tmp_path / "out")]
    assert main(args) == 0
    warned = [line for line in captured.err.splitlines() if line.startswith("warning: joint 3: Kd = 10")]
    assert len(warned) == 1 and "largest stable Kd" in warned[0], captured.err
    assert "stability.py" not in captured.err and "warnings.warn" not in captured.err  # one line, no source
    assert "warning: joint 3" not in captured.out
    note = [line for line in captured.out.splitlines() if line.startswith("stability: ")]
    assert len(note) == 1 and "(joint 3)" in note[0]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["info"]["stability"] == [warned[0].removeprefix("warning: ")]
    assert main(args + ["--quiet"]) == 0
    assert captured.out == "" and captured.err.count("warning: joint 3: Kd = 10") == 1



@pytest.mark.parametrize("table,message", [
    ("m3 = 1e300", "[parameters] m3 = 1e+300: expected a mass >= 0 and <= 1e+06 kg for link 3"),
    ("I2zz = 5e6", "[parameters] I2zz = 5000000: expected an inertia entry >= -1e+06 and <= 1e+06 kg m^2 for link 2"),
    ("B1 = 1e7", "[parameters] B1 = 10000000: expected viscous friction >= 0 and <= 1e+06 for joint 1"),
    ("payload = 1e300", "[parameters] payload = 1e+300: expected a payload mass >= 0 and <= 1e+06 kg"),
    ("c1x = -2e3", "[parameters] c1x = -2000: expected a centre of mass coordinate >= -1000 and <= 1000 m"),
    ("m3 = nan", "parameters.m3: expected a finite number, got nan"),
    ("m3 = inf", "parameters.m3: expected a finite number, got inf"),
    ("m3 = \"1\"", "parameters.m3: expected a number, got '1'"),
])
def test_controller_params_beyond_the_robot_file_ranges_exit_2(tmp_path, capsys, table, message):
    """A parameters file is held to the robot file's rules: one line naming the flag, the file, the parameter,
    the value and the range, before any run."""
    path = tmp_path / "p.toml"
    path.write_text(f'robot = "rrr"\n[parameters]\n{table}\n')
    out = tmp_path / "out"
    assert main(["--controller-params", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --controller-params: {path}: ") and message in err and err.count("\n") == 1, err
    assert not out.exists()


def test_controller_params_missing_file_exit_2(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--controller-params", str(tmp_path / "absent.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "absent.toml" in err and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.parametrize("args,message", [
    (["--payload", "1e300"], "--payload: expected a number in [0, 1e+06] (kg), got '1e300'"),
    (["--model-error", "1e300"], "--model-error: m1 = 1.5e+300: expected a mass >= 0 and <= 1e+06 kg for link 1"),
    (["--model-error", "2e6"], "--model-error: m1 = 3000001.5: expected a mass >= 0 and <= 1e+06 kg for link 1"),
])
def test_task_keys_that_set_parameters_keep_the_robot_file_ranges(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(args + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1, err
    assert not out.exists()
