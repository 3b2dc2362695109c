"""The command lines at their edges: bad input refused before any work, nothing half-written, valid JSON,
Ctrl-C and SIGTERM.

Every bad input is a case of one table: exit 2, one line naming the flag or the
file and key, no traceback, nothing written, and no model loaded (so no compile):
`rrr_sym.load` is replaced by a function that fails the test.
"""
from __future__ import annotations

import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest

import rrr_sym
from references import ROOT
from rrr_sym.cli import simulate as simulate_cli
from rrr_sym import task as tasks
from rrr_sym.cli._process import run_command, staged_outputs
from rrr_sym.cli import tune as tune_cli
from rrr_sym.control import Gains



def strict_json(text: str):
    """json.loads that refuses NaN and Infinity (which Python's json writes by default, and JSON forbids)."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if a model is loaded (the first step of any work, and of any compile)."""
    def refuse(*args, **kwargs):
        raise AssertionError("a model was loaded: the bad input was not refused before the work")
    monkeypatch.setattr(rrr_sym, "load", refuse)


def run_bad(main, args, tmp_path, capsys, message):
    out = tmp_path / "out"
    assert main(args + ["--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert message in err, err
    assert "Traceback" not in err
    assert not out.exists()
    return err


# -- bad flags ---------------------------------------------------------------------------------------------
SIMULATE_FLAGS = [
    (["--kp", "abc"], "--kp: expected 3 numbers in [0, 1e+09] (or one for all), got 'abc'"),
    (["--kp", "1e400"], "--kp: expected 3 numbers in [0, 1e+09] (or one for all), got '1e400'"),
    (["--noise", "nan", "0"], "--noise: expected 2 numbers >= 0, got 'nan 0'"),
    (["--noise", "0", "-1"], "--noise: expected 2 numbers >= 0, got '0 -1'"),
    (["--qf", "1e300", "0", "0"], "--qf: expected 3 numbers with |q| <= 57295.8 deg"),
    (["--q0", "2000", "--rad"], "--q0: expected 3 numbers with |q| <= 1000 rad"),
    (["--q0", "1", "2"], "--q0: expected 3 numbers (or one for all), got '1 2'"),
    (["--duration", "1e4"], "--duration: the run would take about"),
    (["--duration", "inf"], "--duration: expected a number > 0 (s), got 'inf'"),
    (["--dt", "1e-8"], "--dt: duration / dt = 4e+08 integration steps, more than the limit of 1e+08"),
    (["--dt", "0.0007"], "--dt: expected an integration step dt that divides the controller period"),
    (["--control-rate", "0"], "--control-rate: expected a number > 0 (Hz), got '0'"),
    (["--control-rate", "1e-9"], "--control-rate: expected a duration of at least one controller period"),
    (["--move-time", "nan"], "--move-time: expected a number > 0 (s), got 'nan'"),
    (["--seed", "1.5"], "--seed: expected an integer >= 0, got '1.5'"),
    (["--seed", "-1"], "--seed: expected an integer >= 0, got '-1'"),
    (["--record-every", "0"], "--record-every: expected an integer >= 1, got '0'"),
    (["--payload", "nan"], "--payload: expected a number in [0, 1e+06] (kg), got 'nan'"),
    (["--model-error", "-1"], "--model-error: expected a number > -1, got '-1'"),
    (["--start", "0.3", "0.1", "nan", "--target", "0.3", "0.2", "0.4"], "--start: expected 3 numbers in [-1000, 1000]"),
    (["--target", "0.3", "0.2", "0.4"], "--target: give both --start and --target"),
    (["--robot", "nosuch"], "--robot: unknown robot 'nosuch'"),
    (["--robot", "scara", "--q0", "0", "0", "2000", "0", "--qf", "0"],
     "--q0: expected 4 numbers with |q| <= 1000 m (where a simulation counts as diverged), got 2000 for joint 3"),
    (["--robot", "scara", "--q0", "0", "0", "0.5", "0"], "--q0: joint 3 at 0.5 m is outside its limits [0, 0.2] m "
                                                         "(q_limits of scara)"),
    (["--qf", "0", "0", "-181"], "--qf: joint 3 at -181 deg is outside its limits [-180, 180] deg (q_limits of rrr)"),
    (["--controller", "pdg", "--ki", "5"], "--ki: pdg (PD + gravity) has no integral term, so ki [5.0, 5.0, 5.0] "
                                           "would be ignored; use the controller ctc or pid (--controller), or ki = 0"),
    (["--qf", "0", "0", "0", "--start", "0.3", "0", "0.3", "--target", "0.4", "0", "0.3"],
     "--qf: give the move either as joint positions (q0, qf) or as tool points (start, target), not both"),
]

TUNE_FLAGS = [
    (["--zeta-min", "nan"], "--zeta-min: expected a number >= 0, got 'nan'"),
    (["--e-max", "inf"], "--e-max: expected 3 numbers > 0 (or one for all), got 'inf'"),
    (["--weights", "0", "0", "0"], "--weights: expected at least one weight > 0"),
    (["--weights", "1", "abc", "0"], "--weights: expected 3 numbers >= 0, got '1 abc 0'"),
    (["--max-iter", "0"], "--max-iter: expected an integer in [1, 100000], got '0'"),
    (["--max-iter", "1e9"], "--max-iter: expected an integer in [1, 100000], got '1e9'"),
    (["--kp-bounds", "10", "nan"], "--kp-bounds: expected 2 numbers in [0, 1e+09], got '10 nan'"),
    (["--kd-bounds", "5", "5"], "--kd-bounds: expected lower < upper, got 5 >= 5"),
    (["--scenarios", "offset=60000"], "--scenarios: scenario 'offset=60000': offset: expected a number in "
                                      "[-180, 180] (deg), got '60000'"),
    (["--scenarios", "payload=abc"], "--scenarios: scenario 'payload=abc': payload: expected a number in [0, 1e+06] (kg), "
                                     "got 'abc'"),
    (["--scenarios", "mass_error=nan"], "scenario 'mass_error=nan': mass_error: expected a number > -1"),
    (["--scenarios", "payload=1,payload=2"], "scenario 'payload=1,payload=2': payload given twice"),
    (["--scenarios", ","], "scenario ',': expected key=value"),
    (["--duration", "1e4"], "--duration: 3 scenario(s) x 1e+07 integration steps (duration / dt) = 3e+07 steps "
                            "to simulate at every IPOPT iteration, more than the limit of 2e+05; use a shorter"),
    (["--duration", "0.3", "--scenarios"] + [f"payload={k / 100}" for k in range(2000)],
     "--scenarios: 2000 scenarios, more than the limit of 50"),
    (["--duration", "20", "--scenarios"] + [f"payload={k / 10}" for k in range(11)],
     "--duration / --scenarios: 11 scenario(s) x 2e+04 integration steps (duration / dt) = 2.2e+05 steps"),
    (["--zeta-min", "5", "--parametrization", "natural"], "--zeta-min: expected a damping ratio < 5"),
    (["--q0", "0", "0", "0", "--start", "0.3", "0", "0.3", "--target", "0.4", "0", "0.3"],
     "--q0: give the move either as joint positions (q0, qf) or as tool points (start, target), not both; "
     "--start / --target given too"),
]


@pytest.mark.parametrize("args, message", SIMULATE_FLAGS, ids=[" ".join(a) for a, _ in SIMULATE_FLAGS])
def test_simulate_bad_flags(tmp_path, capsys, no_work, args, message):
    run_bad(simulate_cli.main, args, tmp_path, capsys, message)


@pytest.mark.parametrize("args, message", TUNE_FLAGS, ids=[" ".join(a) for a, _ in TUNE_FLAGS])
def test_tune_bad_flags(tmp_path, capsys, no_work, args, message):
    run_bad(tune_cli.main, args, tmp_path, capsys, message)


# -- bad task-file keys ------------------------------------------------------------------------------------
SIMULATE_KEYS = [
    ('kp = "abc"', "key 'kp': expected 3 numbers in [0, 1e+09] (or one for all), got 'abc'"),
    ("kp = {a = 1}", "key 'kp': expected 3 numbers in [0, 1e+09] (or one for all), got {'a': 1}"),
    ("kp = [1, true, 2]", "key 'kp': expected 3 numbers in [0, 1e+09] (or one for all), got [1, True, 2]"),
    ('format = "xyz"', "key 'format': expected one of png, pdf, svg, got 'xyz'"),
    ("noise = [nan, 0]", "key 'noise': expected 2 numbers >= 0, got [nan, 0]"),
    ("seed = 1.5", "key 'seed': expected an integer >= 0, got 1.5"),
    ("seed = true", "key 'seed': expected an integer >= 0, got True"),
    ("limits = 1", "key 'limits': expected true or false, got 1"),
    ('animate = "yes"', "key 'animate': expected true or false, got 'yes'"),
    ("duration = 1e400", "key 'duration': expected a number > 0 (s), got inf"),
    ("duration = " + "9" * 400, "key 'duration': expected a number > 0 (s), got 99999"),
    ("qf = [1e300, 0, 0]", "key 'qf': expected 3 numbers with |q| <= 57295.8 deg"),
    ("q0 = [[1, 2, 3]]", "key 'q0': expected 3 numbers (or one for all), got [[1, 2, 3]]"),
    ("robot = 5", "key 'robot': expected a string, got 5"),
    ("gains = 5", "key 'gains': expected a string, got 5"),
    ('angles = "grad"', "key 'angles': expected one of deg, rad, got 'grad'"),
    ("record_every = 0", "key 'record_every': expected an integer >= 1, got 0"),
    ('start = [0.3, 0.1, "x"]', "key 'start': expected 3 numbers in [-1000, 1000] (m), got [0.3, 0.1, 'x']"),
    ("colour = 1", "unknown key 'colour' (allowed: adapt, adapt_bounds, angles, animate,"),
    ("zeta_min = 0.5", "key 'zeta_min': python -m rrr_sym.simulate does not use this key; the keys it uses: "
                       "adapt, adapt_bounds, angles, animate, backend,"),  # a tune key is not a simulate key
    ("move-time = 1\nmove_time = 2", "key 'move_time' given twice"),
    ("q0 = [", "not valid TOML"),
    ("units = 5", "key 'units': expected one of deg, rad, got 5"),
    ('path = "curve"', "key 'path': expected one of joint, line, got 'curve'"),
    ('robot = "scara"\nq0 = [0, 0, 0.05, 0]\nqf = [0, 0, 20, 0]', "key 'qf': joint 3 at 20 m is outside its limits"),
]

TUNE_KEYS = [
    ('scenarios = "payload=0"', "key 'scenarios': expected a list of scenario strings"),
    ("scenarios = [1]", "key 'scenarios': expected a list of scenario strings"),
    ("scenarios = []", "key 'scenarios': expected a list of scenario strings"),
    ('scenarios = ["offset=60000"]', "key 'scenarios': scenario 'offset=60000': offset: expected a number in [-180"),
    ("max_iter = true", "key 'max_iter': expected an integer in [1, 100000], got True"),
    ("max_iter = 2.5", "key 'max_iter': expected an integer in [1, 100000], got 2.5"),
    ("kp_bounds = [10]", "key 'kp_bounds': expected 2 numbers in [0, 1e+09], got [10]"),
    ("weights = [0, 0, 0]", "key 'weights': expected at least one weight > 0"),
    ("zeta_min = nan", "key 'zeta_min': expected a number >= 0, got nan"),
    ('objective = "median"', "key 'objective': expected one of mean, worst, got 'median'"),
    ("colour = 1", "unknown key 'colour'"),
    # simulate's keys that the tuner would ignore are refused, not dropped
    ("record_every = 40\nduration = 1e4", "key 'record_every': python -m rrr_sym.tune does not use this key; "
                                          "the keys it uses: angles, control_rate, controller, controller_params, dt, duration, e_max,"),
    ("noise = [0.01, 0]", "key 'noise': python -m rrr_sym.tune does not use this key"),
    ("payload = 1.0", "key 'payload': python -m rrr_sym.tune does not use this key"),
    ("model_error = 0.1", "key 'model_error': python -m rrr_sym.tune does not use this key"),
    ('format = "pdf"', "key 'format': python -m rrr_sym.tune does not use this key"),
    ("animate = true", "key 'animate': python -m rrr_sym.tune does not use this key"),
    ('backend = "python"', "key 'backend': python -m rrr_sym.tune does not use this key"),
    ("duration = 1e4", "key 'duration': 3 scenario(s) x 1e+07 integration steps"),
    ('q0 = [0, 0, 0]\nstart = [0.3, 0, 0.3]\ntarget = [0.4, 0, 0.3]', "key 'q0': give the move either"),
    ('controller = "pdg"\nki = 1.0', "key 'ki': pdg (PD + gravity) has no integral term"),
]


def task_file(tmp_path, text):
    path = tmp_path / "task.toml"
    path.write_text(text + "\n")
    return path


@pytest.mark.parametrize("text, message", SIMULATE_KEYS, ids=[t[:30] for t, _ in SIMULATE_KEYS])
def test_simulate_bad_task_keys(tmp_path, capsys, no_work, text, message):
    path = task_file(tmp_path, text)
    err = run_bad(simulate_cli.main, ["--config", str(path)], tmp_path, capsys, message)
    assert err.startswith(f"error: {path}: "), err


@pytest.mark.parametrize("text, message", TUNE_KEYS, ids=[t[:30] for t, _ in TUNE_KEYS])
def test_tune_bad_task_keys(tmp_path, capsys, no_work, text, message):
    path = task_file(tmp_path, text)
    err = run_bad(tune_cli.main, ["--config", str(path)], tmp_path, capsys, message)
    assert err.startswith(f"error: {path}: "), err


def test_out_key_of_the_task_file(tmp_path, capsys, monkeypatch, no_work):
    monkeypatch.chdir(tmp_path)
    path = task_file(tmp_path, "out = 5")
    assert simulate_cli.main(["--config", str(path), "--quiet"]) == 2
    assert capsys.readouterr().err == f"error: {path}: key 'out': expected a string, got 5\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["task.toml"]


def test_flags_win_over_the_task_file_and_are_checked_as_flags(tmp_path, capsys, no_work):
    path = task_file(tmp_path, "kp = 100.0")
    run_bad(simulate_cli.main, ["--config", str(path), "--kp", "-1"], tmp_path, capsys, "--kp: expected")


# -- gains files -------------------------------------------------------------------------------------------
GAINS = [
    ("", "key 'Kp' is missing; expected a [gains] table with Kp and Kd"),
    ("[gains]\nKp = [1.0, 2.0, 3.0]\n", "key 'gains.Kd' is missing; expected a [gains] table with Kp and Kd"),
    ("[gains]\nKp = 1.0\nKd = 1.0\nKdd = 3.0\n", "unknown key 'gains.Kdd' (allowed: controller, Kp, Kd, Ki)"),
    ("[gains]\nKp = 1.0\nKd = 1.0\n[other]\nx = 1\n", "unknown key 'other' beside the [gains] table"),
    ("gains = 3\n", "key 'gains': expected a table [gains], got 3"),
    ("[gains]\nKp = [inf, 1, 1]\nKd = 1.0\n", "key 'gains.Kp': expected 3 numbers in [0, 1e+09] (or one for all), got [inf"),
    ('[gains]\nKp = "abc"\nKd = 1.0\n', "key 'gains.Kp': expected 3 numbers in [0, 1e+09] (or one for all), got 'abc'"),
    ("[gains]\nKp = [1, 2]\nKd = 1.0\n", "key 'gains.Kp': expected 3 numbers in [0, 1e+09] (or one for all), got [1, 2]"),
    ('[gains]\nKp = 1.0\nKd = 1.0\ncontroller = "lqr"\n', "key gains.controller: expected one of ctc, pdg, pid, adaptive, smc"),
    ("[gains\n", "not valid TOML"),
]


@pytest.mark.parametrize("text, message", GAINS, ids=[t[:30] for t, _ in GAINS])
def test_bad_gains_files(tmp_path, capsys, no_work, text, message):
    path = tmp_path / "gains.toml"
    path.write_text(text)
    err = run_bad(simulate_cli.main, ["--gains", str(path)], tmp_path, capsys, message)
    assert err.startswith(f"error: --gains: {path}: "), err


def test_missing_gains_file_and_task_file(tmp_path, capsys, no_work):
    run_bad(simulate_cli.main, ["--gains", str(tmp_path / "none.toml")], tmp_path, capsys,
            f"error: --gains: {tmp_path / 'none.toml'}: cannot read the gains file (No such file or directory)")
    path = task_file(tmp_path, 'gains = "nosuch.toml"')
    run_bad(simulate_cli.main, ["--config", str(path)], tmp_path, capsys,
            f"error: {path}: key 'gains': nosuch.toml: cannot read the gains file (No such file or directory)")
    run_bad(simulate_cli.main, ["--config", str(tmp_path)], tmp_path, capsys,
            f"{tmp_path}: cannot read the task file (Is a directory)")


def test_gains_writer_round_trip_and_never_non_finite(tmp_path):
    path = tmp_path / "gains.toml"
    path.write_text(tasks.format_gains("pdg", Gains([1.5, 2.0, 3.0], [4.0, 5.0, 6.0], [0.1, 0.2, 0.3])))
    gains = tasks.read_gains(path, 3)
    assert gains["controller"] == "pdg"
    np.testing.assert_array_equal(gains["Kp"], [1.5, 2.0, 3.0])
    np.testing.assert_array_equal(gains["Ki"], [0.1, 0.2, 0.3])
    # Gains refuses inf itself; the writer does not rely on it
    bad = SimpleNamespace(Kp=np.array([1.0, np.inf, 1.0]), Kd=np.ones(3), Ki=np.zeros(3))
    with pytest.raises(ValueError, match=r"gains: Kp: expected finite values, got inf at index 1"):
        tasks.format_gains("ctc", bad)
    with pytest.raises(ValueError, match="controller: expected one of ctc, pdg, pid, adaptive, smc"):
        tasks.format_gains("lqr", Gains([1.0], [1.0]))


# -- the output folder -------------------------------------------------------------------------------------
def test_out_that_is_a_file(tmp_path, capsys, no_work):
    out = tmp_path / "file"
    out.write_text("keep me")
    for main in (simulate_cli.main, tune_cli.main):
        assert main(["--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err == f"error: --out: output folder {out}: expected a folder, but it is a file\n"
        assert out.read_text() == "keep me"


def test_out_that_cannot_be_written(tmp_path, capsys, no_work):
    if os.geteuid() == 0:  # root writes through permission bits: a folder the system refuses instead
        out, refused = pathlib.Path("/proc/rrr_sym_out"), "/proc"
    else:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        out, refused = locked / "out", str(locked)
    for main in (simulate_cli.main, tune_cli.main):
        assert main(["--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: --out: output folder {out}: ") and refused in err, err
        assert not out.exists()


# -- valid JSON, and what a run writes ---------------------------------------------------------------------
def test_summary_json_is_valid_json_with_nan_as_null(tmp_path):
    """A controller that never settles has settling time NaN: written as null, never as NaN."""
    out = tmp_path / "out"
    assert simulate_cli.main(["--controller", "pdg", "--kp", "1", "--kd", "1", "--duration", "0.3",
                              "--move-time", "0.2", "--out", str(out), "--quiet"]) == 0
    summary = strict_json((out / "summary.json").read_text())
    assert summary["metrics"]["settling_time"] == [None, None, None]
    assert summary["task"]["kp"] == [1.0, 1.0, 1.0]
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


def test_initial_gains_that_diverge_are_refused_before_tuning(tmp_path, capsys):
    """Initial gains whose sampled loop is unstable (they would diverge): exit 2 before anything is built, the
    message naming the key, the finding and the largest stable gain; nothing written."""
    path = task_file(tmp_path, "kp = 1e9\nkd = 0.0\n")
    out = tmp_path / "out"
    code = tune_cli.main(["--config", str(path), "--duration", "0.2", "--scenarios", "payload=0", "--quiet",
                          "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith(f"error: {path}: key 'k") and "unstable" in err and err.count("\n") == 1, err
    assert not out.exists()


# -- signals (subprocesses) --------------------------------------------------------------------------------
def env():
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), str(ROOT)]))


def test_ctrl_c_during_ipopt_stops_it_exit_130_nothing_written(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "rrr_sym.tune", "--duration", "1.5", "--scenarios", "payload=0",
                             "payload=0.5", "--max-iter", "500", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(), cwd=tmp_path)
    lines = []
    for line in proc.stdout:  # IPOPT's log: interrupt as soon as its iterations start
        lines.append(line)
        if line.lstrip().startswith("iter") and "objective" in line:
            break
    else:
        proc.wait()
        pytest.fail("IPOPT never started:\n" + "".join(lines) + proc.stderr.read())
    proc.send_signal(signal.SIGINT)
    rest, err = proc.communicate(timeout=120)  # a guard against a hang only
    assert proc.returncode == 130, err
    assert [line for line in err.splitlines() if "compiling the tuning problem" not in line] == ["interrupted"]
    assert "requested by user" in rest and "Optimal Solution Found" not in rest, rest
    iterations_after = [ln for ln in rest.splitlines() if ln.strip()[:1].isdigit() and len(ln.split()) > 8]
    assert len(iterations_after) <= 3, rest            # stopped at the end of the iteration under way
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("signum, code, word", [(signal.SIGINT, 130, "interrupted"),
                                                (signal.SIGTERM, 143, "terminated")])
def test_a_signal_during_the_excitation_design_stops_ipopt_nothing_written(tmp_path, signum, code, word):
    """The design's IPOPT (some 100 iterations, seconds) stops at the end of the iteration under way: one word on
    stderr (a KeyboardInterrupt raised inside IPOPT would add CasADi's WARNING("KeyboardInterruptException"))."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "rrr_sym.identify", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(env(), MPLBACKEND="Agg"), cwd=tmp_path)
    try:
        line = proc.stdout.readline()
        if not line.startswith("designing the excitation"):
            proc.wait()
            pytest.fail("the design never started:\n" + line + proc.stdout.read() + proc.stderr.read())
        time.sleep(1.0)  # building the NLP takes a fraction of a second; then IPOPT iterates
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=120)  # a guard against a hang; that IPOPT stops within the iteration
        # under way is tests/identify/test_identify.py's (the iteration count in the KeyboardInterrupt)
    finally:
        proc.kill()
    assert proc.returncode == code and err.splitlines() == [word], (proc.returncode, err)
    assert not out.exists()


def test_ctrl_c_during_simulation_exit_130_nothing_written(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", "import sys, rrr_sym.cli.simulate as s; print('ready', flush=True); "
                             "sys.exit(s.main(sys.argv[1:]))", "--backend", "python", "--duration", "60",
                             "--quiet", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(), cwd=tmp_path)
    assert proc.stdout.readline() == "ready\n"
    time.sleep(1.5)  # checking the task and building the loop take well under a second; then it simulates
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err == "interrupted\n", err
    assert not out.exists()


@pytest.mark.slow
def test_sigterm_during_animation_leaves_no_staged_folder(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "rrr_sym.simulate", "--duration", "3", "--move-time", "2",
                             "--animate", "--quiet", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(), cwd=tmp_path)
    deadline = time.monotonic() + 120
    staged = []
    while time.monotonic() < deadline and proc.poll() is None:
        staged = list(out.glob(".simulate-*/summary.json")) if out.exists() else []
        if staged:  # the figures and data are written; the animation is under way
            break
        time.sleep(0.02)
    assert staged, "the run ended before the animation: " + proc.communicate()[1]
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert err == "terminated\n"
    assert not out.exists()  # no hidden staging folder, nothing moved into place, and the folder it made removed


def test_tuned_gains_file_within_the_bounds_exactly(tmp_path):
    """The gains file and the summary hold the clipped gains; a bound may be active, never exceeded."""
    out = tmp_path / "out"
    assert tune_cli.main(["--duration", "1", "--scenarios", "payload=0", "--kp-bounds", "10", "900",
                          "--kd-bounds", "1", "30", "--quiet", "--out", str(out)]) == 0
    gains = tasks.read_gains(out / "gains.toml", 3)
    assert (gains["Kp"] >= 10).all() and (gains["Kp"] <= 900).all(), gains
    assert (gains["Kd"] >= 1).all() and (gains["Kd"] <= 30).all(), gains
    summary = strict_json((out / "tune_summary.json").read_text())
    assert summary["optimal"]["Kp"] == gains["Kp"].tolist() and summary["optimal"]["Kd"] == gains["Kd"].tolist()
    assert math.isfinite(summary["optimal"]["cost"])


# -- precedence: command line > gains file > task file > defaults, key by key ------------------------------
def build(cli, args, tmp_path):
    return cli.build_task(cli.parser().parse_args(args + ["--out", str(tmp_path / "out")]))


# every key of simulate: a task-file value, and a different flag that must win over it (and its value)
G1 = '[gains]\ncontroller = "ctc"\nKp = [1.0, 2.0, 3.0]\nKd = [4.0, 5.0, 6.0]\n'
G2 = '[gains]\ncontroller = "ctc"\nKp = [7.0, 8.0, 9.0]\nKd = [4.0, 5.0, 6.0]\n'
FLAG_OVER_TASK_FILE = {
    "robot": ('"planar2r"', ["--robot", "rrr"], "rrr"),
    "angles": ('"deg"', ["--rad"], "rad"),
    "q0": ("[1.0, 2.0, 3.0]", ["--q0", "4", "5", "6"], [4.0, 5.0, 6.0]),
    "qf": ("[1.0, 2.0, 3.0]", ["--qf", "4", "5", "6"], [4.0, 5.0, 6.0]),
    "start": ("[0.3, 0.0, 0.3]\ntarget = [0.4, 0.0, 0.3]", ["--start", "0.3", "0.1", "0.3"], [0.3, 0.1, 0.3]),
    "plan": ('"{P1}"', ["--plan", "{P2}"], "{P2}"),
    "target": ("[0.4, 0.0, 0.3]\nstart = [0.3, 0.0, 0.3]", ["--target", "0.4", "0.1", "0.3"], [0.4, 0.1, 0.3]),
    "shoulder": ('"front"', ["--shoulder", "back"], "back"),
    "elbow": ('"up"', ["--elbow", "down"], "down"),
    "path": ('"joint"', ["--path", "line"], "line"),
    "trajectory": ('"cubic"', ["--trajectory", "trapezoidal"], "trapezoidal"),
    "move_time": ("1.0", ["--move-time", "2"], 2.0),
    "duration": ("1.0", ["--duration", "2"], 2.0),
    "dt": ("0.001", ["--dt", "0.0005"], 0.0005),
    "control_rate": ("1000.0", ["--control-rate", "500"], 500.0),
    "controller": ('"pdg"', ["--controller", "pid"], "pid"),
    "kp": ("100.0", ["--kp", "1", "2", "3"], [1.0, 2.0, 3.0]),
    "kd": ("10.0", ["--kd", "1", "2", "3"], [1.0, 2.0, 3.0]),
    "ki": ("10.0", ["--ki", "1", "2", "3"], [1.0, 2.0, 3.0]),
    "gains": ('"{G1}"', ["--gains", "{G2}"], "{G2}"),
    "payload": ("0.1", ["--payload", "0.2"], 0.2),
    "model_error": ("0.1", ["--model-error", "-0.2"], -0.2),
    "controller_params": ('"{tmp}/p1.toml"', ["--controller-params", "{tmp}/p2.toml"], "{tmp}/p2.toml"),
    "noise": ("[0.1, 0.2]", ["--noise", "0.3", "0.4"], [0.3, 0.4]),
    "seed": ("1", ["--seed", "2"], 2),
    "limits": ("true", ["--no-limits"], False),
    "position_limits": ('"stop"', ["--position-limits", "ignore"], "ignore"),
    "backend": ('"casadi"', ["--backend", "python"], "python"),
    "record_every": ("2", ["--record-every", "3"], 3),
    "units": ('"deg"', ["--units", "rad"], "rad"),
    "out": ('"{tmp}/a"', ["--out", "{tmp}/b"], "{tmp}/b"),
    "format": ('"pdf"', ["--format", "svg"], "svg"),
    "animate": ("false", ["--animate"], True),
    "gamma": ('1.0\ncontroller = "adaptive"', ["--gamma", "2"], 2.0),
    "adapt": ('"all"\ncontroller = "adaptive"', ["--adapt", "last_link"], "last_link"),
    "adapt_bounds": ('"M_3=0:2"\ncontroller = "adaptive"', ["--adapt-bounds", "M_3=0:3"], "M_3=0:3"),
    "boundary_layer": ('0.1\ncontroller = "smc"', ["--boundary-layer", "0.2"], [0.2, 0.2, 0.2]),
    "error_bound": ('0.1\ncontroller = "smc"', ["--error-bound", "0.3"], 0.3),
    "payload_bound": ('0.1\ncontroller = "smc"', ["--payload-bound", "0.3"], 0.3),
    "eta": ('0.1\ncontroller = "smc"', ["--eta", "0.3"], 0.3),
}


def test_the_flag_table_covers_every_simulate_key():
    assert set(FLAG_OVER_TASK_FILE) == set(tasks.SIMULATE)


@pytest.mark.parametrize("name", sorted(FLAG_OVER_TASK_FILE))
def test_a_flag_wins_over_the_task_file(tmp_path, no_work, name):
    (tmp_path / "G1.toml").write_text(G1)
    (tmp_path / "G2.toml").write_text(G2)
    fill = {"G1": tmp_path / "G1.toml", "G2": tmp_path / "G2.toml", "tmp": tmp_path}
    if name == "plan":  # two plan files of the seed arm, written without planning
        from rrr_sym.plan import save_plan
        from rrr_sym.trajectory import PiecewisePolynomial

        for k, T in ((1, 1.0), (2, 2.0)):
            move = PiecewisePolynomial([0.0, T], [[[0.0, 0.1, 0.2], [0.1, 0.1, 0.1], [0.0, 0.0, 0.0]]])
            fill[f"P{k}"] = save_plan(tmp_path / f"P{k}.npz", move, robot="rrr", objective="time", limits={},
                                      duration=T)
    text, flag, expected = FLAG_OVER_TASK_FILE[name]
    config = task_file(tmp_path, f"{name} = {text.format(**fill)}")
    args = [word.format(**fill) for word in flag]
    if name != "out":
        args += ["--out", str(tmp_path / "out")]
    task, where = simulate_cli.build_task(simulate_cli.parser().parse_args(["--config", str(config)] + args))
    expected = expected.format(**fill) if isinstance(expected, str) else expected
    value = task[name].tolist() if isinstance(task[name], np.ndarray) else task[name]
    if name in ("q0", "qf", "kp", "kd", "ki") and isinstance(expected, list):
        assert value == expected
    else:
        assert value == expected, (value, expected)
    assert where[name] == args[0] or where[name] == flag[0], where[name]
    if name == "gains":  # the flag's gains file is the one read
        assert task["kp"].tolist() == [7.0, 8.0, 9.0] and where["kp"] == f"{fill['G2']}: Kp"


def gains_file(tmp_path, text='[gains]\ncontroller = "pdg"\nKp = [100.0, 200.0, 300.0]\nKd = [20.0, 28.0, 35.0]\n'):
    path = tmp_path / "G.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name, file_key", [("kp", "Kp"), ("kd", "Kd"), ("ki", "Ki")])
def test_gains_file_layer_between_task_file_and_flags(tmp_path, no_work, name, file_key):
    """task file < gains file < flag, gain by gain; the other gains keep the file's values."""
    path = gains_file(tmp_path, '[gains]\ncontroller = "pid"\nKp = [100.0, 200.0, 300.0]\nKd = [20.0, 28.0, 35.0]\n'
                                'Ki = [1.0, 2.0, 3.0]\n')
    from_file = {"kp": [100.0, 200.0, 300.0], "kd": [20.0, 28.0, 35.0], "ki": [1.0, 2.0, 3.0]}
    config = task_file(tmp_path, f'gains = "{path}"\n{name} = 7.0')
    task, where = build(simulate_cli, ["--config", str(config)], tmp_path)
    assert task[name].tolist() == from_file[name] and where[name] == f"{path}: {file_key}"  # the file over the task file
    task, where = build(simulate_cli, ["--config", str(config), tasks.flag_of(name), "9"], tmp_path)
    assert task[name].tolist() == [9.0] * 3 and where[name] == tasks.flag_of(name)  # the flag over the file
    for other in set(from_file) - {name}:
        assert task[other].tolist() == from_file[other] and where[other] == f"{path}: {other.capitalize()}"
    assert task["controller"] == "pid" and where["controller"] == f"{path}: controller"


def test_a_gains_file_without_ki_leaves_the_task_files_ki(tmp_path, no_work):
    path = gains_file(tmp_path, '[gains]\ncontroller = "pid"\nKp = 100.0\nKd = 20.0\n')
    config = task_file(tmp_path, f'gains = "{path}"\nki = 4.0')
    task, where = build(simulate_cli, ["--config", str(config)], tmp_path)
    assert task["ki"].tolist() == [4.0] * 3 and where["ki"] == f"{config}: key 'ki'"


@pytest.mark.parametrize("config_text, args, message", [
    ("", ["--controller", "ctc"], "error: --controller: ctc asked for, but the gains file {G} (--gains) was tuned "
                                  "for pdg (PD + gravity): drop the controller or give gains tuned for ctc"),
    ('controller = "pid"', [], "error: {C}: key 'controller': pid asked for, but the gains file {G} (--gains) was "
                               "tuned for pdg (PD + gravity)"),
    ("", ["--ki", "3"], "error: --ki: pdg (PD + gravity) has no integral term, so ki [3.0, 3.0, 3.0] would be "
                        "ignored; use the controller ctc or pid ({G}: controller), or ki = 0"),
])
def test_another_controller_than_the_gains_files_is_refused(tmp_path, capsys, no_work, config_text, args, message):
    path = gains_file(tmp_path)
    config = task_file(tmp_path, config_text)
    run_bad(simulate_cli.main, ["--config", str(config), "--gains", str(path)] + args, tmp_path, capsys,
            message.format(G=path, C=config))


def test_ki_in_a_gains_file_for_pdg_is_refused(tmp_path, capsys, no_work):
    path = gains_file(tmp_path, '[gains]\ncontroller = "pdg"\nKp = 100.0\nKd = 20.0\nKi = [0.0, 0.5, 0.0]\n')
    run_bad(simulate_cli.main, ["--gains", str(path)], tmp_path, capsys,
            f"error: {path}: Ki: pdg (PD + gravity) has no integral term, so ki [0.0, 0.5, 0.0] would be ignored")
    for controller in ("ctc", "pid"):  # an integral term: Ki is used
        path.write_text(f'[gains]\ncontroller = "{controller}"\nKp = 100.0\nKd = 20.0\nKi = [0.0, 0.5, 0.0]\n')
        task, _ = build(simulate_cli, ["--gains", str(path)], tmp_path)
        assert task["ki"].tolist() == [0.0, 0.5, 0.0] and task["controller"] == controller


def test_the_same_controller_as_the_gains_file_and_the_tuner_shares_the_rules(tmp_path, no_work):
    path = gains_file(tmp_path)
    task, where = build(simulate_cli, ["--gains", str(path), "--controller", "pdg", "--kd", "9"], tmp_path)
    assert task["controller"] == "pdg" and task["kp"].tolist() == [100.0, 200.0, 300.0]
    assert task["kd"].tolist() == [9.0] * 3 and where["kd"] == "--kd" and where["kp"] == f"{path}: Kp"
    config = task_file(tmp_path, f'gains = "{path}"\nkp = 50.0')
    task, where = build(tune_cli, ["--config", str(config)], tmp_path)
    assert task["kp"].tolist() == [100.0, 200.0, 300.0] and task["controller"] == "pdg"  # the file over the task file
    with pytest.raises(tasks.TaskError, match=r"^--controller: ctc asked for, but the gains file"):
        build(tune_cli, ["--config", str(config), "--controller", "ctc"], tmp_path)


def test_gains_file_and_flag_as_run_and_recorded(tmp_path):
    """--gains G --kp 100 runs with Kp 100 (the loop's own record), and summary.json says where each gain came from."""
    path = gains_file(tmp_path)
    out = tmp_path / "out"
    assert simulate_cli.main(["--gains", str(path), "--kp", "100", "--duration", "0.2", "--move-time", "0.2",
                              "--out", str(out), "--quiet"]) == 0
    summary = strict_json((out / "summary.json").read_text())
    assert summary["info"]["Kp"] == [100.0] * 3 and summary["info"]["Kd"] == [20.0, 28.0, 35.0]
    assert summary["info"]["controller"] == "pdg"
    assert summary["task"]["kp"] == [100.0] * 3 and summary["sources"]["kp"] == "--kp"
    assert summary["sources"]["kd"] == f"{path}: Kd" and summary["sources"]["controller"] == f"{path}: controller"


def test_tool_points_replace_q0_qf_for_any_robot(tmp_path, no_work):
    """With start/target, the (3-joint) default q0/qf are not used, so not checked against puma560's 6 joints."""
    for cli in (simulate_cli, tune_cli):
        args = cli.parser().parse_args(["--robot", "puma560", "--start", "0.3", "0", "0.3", "--target", "0.4", "0",
                                        "0.3", "--out", str(tmp_path / "out")])
        task, _ = cli.build_task(args)
        assert task["n"] == 6 and task["q0"] is None and task["qf"] is None
        assert task["start"].tolist() == [0.3, 0.0, 0.3]


def test_unreachable_tool_point_names_the_key(tmp_path, capsys):
    path = task_file(tmp_path, "start = [0.3, 0, 0.3]\ntarget = [5, 5, 5]")
    err = run_bad(simulate_cli.main, ["--config", str(path)], tmp_path, capsys, f"error: {path}: key 'target': ")
    assert "target_xyz" not in err and "task_space_move" not in err and "(5, 5, 5)" in err.replace(".0", ""), err


# -- round 2: signals whatever exception they turn into, folders this run created, one-line warnings --------
@pytest.mark.parametrize("signum, code, line", [(signal.SIGTERM, 143, "terminated\n"),
                                                (signal.SIGINT, 130, "interrupted\n")])
def test_a_signal_replaced_by_another_exception_still_exits_with_its_code(capsys, signum, code, line):
    """matplotlib's PillowWriter raises IndexError from finish() while SIGTERM's SystemExit unwinds it."""
    def command(stop):
        try:
            os.kill(os.getpid(), signum)
            time.sleep(5)  # the handler raises here
        finally:
            [][0]  # cleanup code that fails, replacing the signal's exception
    assert run_command(command) == code
    assert capsys.readouterr().err == line


@pytest.mark.parametrize("how", ["sigterm", "sigint", "error"])
def test_a_failed_write_removes_the_folders_this_run_created(tmp_path, capsys, how):
    out = tmp_path / "new" / "out"
    kept = tmp_path / "kept"
    kept.mkdir()

    def command(stop):
        for folder in (out, kept):
            with staged_outputs(folder, "simulate", stop) as tmp:
                (tmp / "summary.json").write_text("{}")
                if how == "error":
                    raise OSError(28, "No space left on device")
                os.kill(os.getpid(), signal.SIGTERM if how == "sigterm" else signal.SIGINT)
                time.sleep(5)

    assert run_command(command) == {"sigterm": 143, "sigint": 130, "error": 1}[how]
    assert capsys.readouterr().err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept"]  # "new" and "new/out" removed, "kept" kept
    assert list(kept.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handlers are restored


def test_warnings_are_one_line():
    """Python's default format adds the file, line and source line; the commands print one line."""
    script = ("import warnings, sys\n"
              "from rrr_sym.cli import _process as task\n"
              "before = warnings.formatwarning\n"
              "code = task.run_command(lambda stop: warnings.warn('no C compiler: running CasADi', RuntimeWarning))\n"
              "assert warnings.formatwarning is before\n"
              "warnings.warn('outside', RuntimeWarning)\n"
              "sys.exit(code)\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env(), timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert lines[0] == "warning: no C compiler: running CasADi", proc.stderr
    assert "RuntimeWarning: outside" in proc.stderr  # the default format again, after the command


def test_the_tuner_takes_the_same_default_move(tmp_path, no_work):
    """The task layer is shared: tune --robot planar2r moves from its joint limits' rule too, in its units."""
    task, where = build(tune_cli, ["--robot", "planar2r"], tmp_path)
    assert task["q0"].tolist() == [-45.0, -45.0] and task["qf"].tolist() == [45.0, 45.0]
    assert task["duration"] == 3.0 and where.is_default("q0")
    task, _ = build(tune_cli, ["--robot", "planar2r", "--rad"], tmp_path)
    np.testing.assert_allclose(task["q0"], [-np.pi / 4] * 2, rtol=1e-15)


@pytest.mark.parametrize("delay", [0.25, 0.7])
def test_ctrl_c_while_a_command_imports_exits_130_without_a_traceback(tmp_path, delay):
    """Ctrl-C in the first second, while the package, NumPy, CasADi and SciPy are imported."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "rrr_sym.plan", "--quiet", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(), cwd=tmp_path)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    # after main's SystemExit(130) CPython sometimes ends a `-m` run by SIGINT itself: a shell sees 130 either way;
    # on a fast machine the imports are over by 0.7 s and the run has said it compiles: the word still ends it
    assert proc.returncode in (130, -signal.SIGINT) and err.endswith("interrupted\n"), (proc.returncode, err)
    assert "Traceback" not in err and err.count("\n") <= 2, err
    assert not out.exists()


def test_the_library_arguments_in_warnings_and_errors_read_as_flags():
    """`run_command(command, arguments)`: a library message naming one of ``arguments`` prints its flag (a
    subprocess, where warnings are printed rather than recorded by pytest)."""
    script = ("import warnings\n"
              "from rrr_sym.cli._process import run_command\n"
              "def command(stop):\n"
              "    warnings.warn('plan with a larger torque_margin; position_limits=\\'stop\\' stops it')\n"
              "    raise ValueError(\"max_iter: 0 is too few; key 'max_iter' stays\")\n"
              "raise SystemExit(run_command(command, ('torque_margin', 'position_limits', 'max_iter')))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr == ("warning: plan with a larger --torque-margin; --position-limits stop stops it\n"
                           "error: --max-iter: 0 is too few; key 'max_iter' stays\n"), done.stderr
