"""``python -m rrr_sym.identify --data``: what it refuses in one line, what it warns about, what it writes.

The recordings are the seed arm's fixed excitation with torques from its inverse dynamics
(`references.recordings`); the references are the robot file's limits and true parameters.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from references.recordings import excitation_recording
from rrr_sym.cli.identify import main
from rrr_sym.identify import read_parameters
from rrr_sym.recording import Recording


@pytest.fixture(scope="module")
def plant(rrr):
    return rrr.with_params(payload=0.5)


def test_a_recording_in_degrees_exits_2_in_one_line_naming_the_column(plant, tmp_path, capsys):
    good = excitation_recording(plant)
    path = Recording(good.t, np.degrees(good.q), good.tau).to_csv(tmp_path / "deg.csv")
    assert main(["--data", str(path), "--method", "wls", "--out", str(tmp_path / "out")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("error: ") and err.count("\n") == 1, (out, err)
    assert "degrees?" in err and "beyond joint" in err
    assert not (tmp_path / "out").exists()


def test_a_recording_at_rest_is_refused_with_nothing_before_the_error(rrr, tmp_path, capsys):
    t = np.arange(8000) * 1e-3
    q = np.tile([0.1, 0.2, -0.3], (t.size, 1))
    tau = np.tile(rrr.gravity(q[0]), (t.size, 1))  # holding the pose
    path = Recording(t, q, tau).to_csv(tmp_path / "rest.csv")
    assert main(["--data", str(path), "--out", str(tmp_path / "out")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("error: ") and err.count("\n") == 1, (out, err)
    assert "do not excite" in err


def test_noise_that_swamps_the_signal_exits_1_printing_the_worst_parameters(plant, tmp_path, capsys):
    path = excitation_recording(plant, noise_q=0.05, noise_tau=2.0, scale=0.3).to_csv(tmp_path / "noisy.csv")
    assert main(["--data", str(path), "--method", "wls", "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "relative standard error" in err
    assert "±" in err and " %)" in err
    assert "raise --max-relative-error" in err  # the flag, not the library's argument name
    assert not (tmp_path / "out").exists()
    # a user who accepts such data says so
    assert main(["--data", str(path), "--max-relative-error", "1e5", "--quiet",
                 "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "warning: " in err and "relative standard error" in err and "±" in err


@pytest.mark.parametrize("value, expected", [
    ("nan", "--max-relative-error: expected a number"), ("-1", "--max-relative-error: expected a number"),
    ("abc", "--max-relative-error: expected a number"), ("0", "--max-relative-error: expected a number"),
    ("inf", "--max-relative-error: expected a number"),
])
def test_a_bad_bound_exits_2(tmp_path, capsys, value, expected):
    assert main(["--max-relative-error", value, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {expected}") and err.count("\n") == 1


def test_wls_on_a_frictionless_arm_succeeds_and_writes_no_friction(rrr, plant, tmp_path, capsys):
    path = excitation_recording(plant, noise_tau=0.005).to_csv(tmp_path / "run.csv")
    out = tmp_path / "out"
    assert main(["--data", str(path), "--method", "wls", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "largest relative standard error" in printed
    text = (out / "identified.toml").read_text()
    assert "friction and armature the robot file has at 0 are held at 0" in text
    values = read_parameters(out / "identified.toml", rrr)
    assert all(values[f"{k}{j}"] == 0.0 for k in ("Jm", "B", "Tcp", "Tcn") for j in (1, 2, 3))
    identified = rrr.with_params(**values)
    # the independent reference: the simulated arm's torques at states the recording never visited
    q, qd, qdd = np.random.default_rng(2).uniform(-1.5, 1.5, (3, 50, 3))
    rms = np.sqrt(((identified.inverse_dynamics(q, qd, qdd) - plant.inverse_dynamics(q, qd, qdd)) ** 2).mean())
    assert rms < 0.02
    # with --zero-terms estimate the noise gives joint 1 a friction of the wrong sign, and it says so
    assert main(["--data", str(path), "--method", "wls", "--zero-terms", "estimate", "--out",
                 str(tmp_path / "o2")]) == 1
    assert ">= 0" in capsys.readouterr().err


def test_the_summary_names_the_force_unit_of_a_prismatic_joint(scara, tmp_path, capsys):
    """The scara's quill (joint 3) is prismatic: its residual is a force in N, not a torque in N m."""
    from rrr_sym.excitation import FourierTrajectory

    move = FourierTrajectory(q0=[0.0, 0.0, 0.1, 0.0], a=[[0.5, -0.5], [0.6, -0.6], [0.03, -0.03], [0.6, -0.6]],
                             b=[[0.4, -0.2], [-0.4, 0.2], [0.02, -0.01], [0.6, -0.3]], period=10.0)
    t = np.arange(0.0, 10.0, 1e-3)
    q, qd, qdd = move.evaluate(t)
    rng = np.random.default_rng(0)
    tau = scara.inverse_dynamics(q, qd, qdd) + 0.005 * rng.standard_normal(q.shape)
    path = Recording(t, q, tau).to_csv(tmp_path / "scara.csv")
    assert main(["--robot", "scara", "--data", str(path), "--method", "wls", "--out", str(tmp_path / "out")]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("torque residual RMS"))
    assert "(N m; N on joint 3)" in line, line
    report = (tmp_path / "out" / "report.md").read_text()
    sigma = next(line for line in report.splitlines() if "Per-joint torque residual sigma" in line)
    # each value with its unit: joint 3's in N, the others' in N m
    assert re.search(r"sigma: \S+ N m, \S+ N m, \S+ N, \S+ N m\.$", sigma), sigma
