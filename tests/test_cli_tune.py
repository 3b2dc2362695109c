"""``python -m rrr_sym.tune``: outputs, the gains file round trip, failures and bad input."""
from __future__ import annotations

import json
import pathlib

import pytest

from rrr_sym.cli import simulate as simulate_cli
from rrr_sym.cli import task as tasks
from rrr_sym.tune import main

ROBOT = pathlib.Path(__file__).resolve().parents[1] / "derive" / "robots" / "rrr.toml"


def test_default_run_writes_gains_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--quiet", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["gains.toml", "tune_summary.json", "tune_error.png", "tune_torque.png", "tune_cost.png"])
    summary = json.loads((out / "tune_summary.json").read_text(), parse_constant=pytest.fail)  # no NaN/Infinity
    assert summary["ipopt_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert summary["optimal"]["cost"] < summary["initial"]["cost"]
    assert len(summary["optimal"]["scenarios"]) == 3 and summary["iterations"] > 0
    for scenario in summary["optimal"]["scenarios"]:
        assert max(scenario["time_over_limit"]) == 0.0
    assert capsys.readouterr().out == ""  # --quiet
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


def test_unreachable_limits_exit_1_with_ipopt_status(tmp_path, capsys):
    """tau_max on the shoulder far below its gravity torque (about 4.9 N m): no gains can meet it."""
    from derive.__main__ import main as derive

    text = ROBOT.read_text().replace('name = "rrr"', 'name = "rrr_weak"').replace("tau_max = 25.0", "tau_max = 0.5")
    path = tmp_path / "rrr_weak.toml"
    path.write_text(text)
    assert derive([str(path), "--out", str(tmp_path / "gen"), "--quiet"]) == 0
    out = tmp_path / "out"
    code = main(["--robot", str(tmp_path / "gen" / "rrr_weak"), "--duration", "1", "--max-iter", "30",
                 "--scenarios", "payload=0", "--quiet", "--out", str(out)])
    assert code == 1
    err = capsys.readouterr().err
    assert err.startswith("error: gain optimisation failed: IPOPT status ") and "iterations" in err
    assert "Solve_Succeeded" not in err
    assert not out.exists()


@pytest.mark.parametrize("args,message", [
    (["--scenarios", "payload"], "expected key=value"),
    (["--scenarios", "payload=-1"], "--scenarios: scenario 'payload=-1': payload: expected a number >= 0 (kg)"),
    (["--scenarios", "colour=red"], "keys payload, mass_error, offset"),
    (["--kp-bounds", "100", "10"], "--kp-bounds: expected lower < upper, got 100 >= 10"),
    (["--zeta-min", "0"], "--zeta-min: expected a number > 0, got '0'"),
    (["--max-iter", "0"], "--max-iter: expected an integer in [1, 100000], got '0'"),
    (["--robot", "nosuch"], "unknown robot"),
    (["--weights", "1", "0", "-1"], "--weights: expected 3 numbers >= 0, got '1 0 -1'"),
])
def test_bad_input_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(args + ["--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1, err
    assert not out.exists()
