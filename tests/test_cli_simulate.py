"""``python -m rrr_sym.simulate``: outputs, task files, gains files, and bad input."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from rrr_sym.cli import simulate as cli
from rrr_sym.cli import task as tasks
from rrr_sym.simulate import main

EXPECTED = ["position.png", "velocity.png", "acceleration.png", "torque.png", "error.png", "path3d.png",
            "results.csv", "results.npz", "summary.json"]


def test_default_run_writes_every_figure_and_file(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "out")]) == 0
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert written == sorted(EXPECTED)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["task"]["controller"] == "ctc" and summary["task"]["robot"] == "rrr"
    assert len(summary["metrics"]["rms_error"]) == 3
    assert max(summary["metrics"]["max_error"]) < np.degrees(1e-3)  # the exact model tracks closely (deg shown)
    assert summary["units"]["metrics"]["max_error"] == ["deg"] * 3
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


def test_task_file_reproduces_the_python_api(tmp_path):
    task = tmp_path / "task.toml"
    task.write_text(
        'q0 = [10.0, 30.0, -50.0]\nqf = [-20.0, 45.0, -20.0]\nmove_time = 1.0\nduration = 1.5\n'
        'controller = "pdg"\nkp = [300.0, 350.0, 250.0]\nkd = 30.0\npayload = 0.3\nmodel_error = 0.1\n'
        'trajectory = "cubic"\ncontrol_rate = 500.0\ndt = 0.001\n'
    )
    out = tmp_path / "out"
    assert main(["--config", str(task), "--out", str(out), "--quiet"]) == 0
    saved = np.load(out / "results.npz")

    import rrr_sym
    from rrr_sym.control import scaled_inertia
    from rrr_sym.simulate import simulate
    from rrr_sym.trajectory import Cubic

    model = rrr_sym.load("rrr")
    deg = np.pi / 180
    traj = Cubic(np.array([10.0, 30.0, -50.0]) * deg, np.array([-20.0, 45.0, -20.0]) * deg, 1.0)
    result = simulate(model, traj, "pdg", Kp=[300, 350, 250], Kd=30, duration=1.5, control_rate=500, dt=1e-3,
                      plant=model.with_params(payload=0.3), controller_model=scaled_inertia(model, 1.1))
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
    (["--kp", "1", "2"], "--kp: expected 3 numbers >= 0 (or one for all), got '1 2'"),
    (["--start", "0.3", "0.1", "0.3", "--target", "2", "0", "0"], "out of reach"),
    (["--kp", "-5"], "--kp: expected 3 numbers >= 0 (or one for all), got '-5'"),
    (["--dt", "0"], "--dt: expected a number > 0 (s), got '0'"),
    (["--dt", "0.0007"], "divides the controller period 1/control_rate = 0.001 s into whole steps"),
    (["--duration", "-1"], "--duration: expected a number > 0 (s), got '-1'"),
    (["--payload", "-1"], "--payload: expected a number >= 0 (kg), got '-1'"),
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
