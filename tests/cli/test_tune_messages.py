"""``python -m rrr_sym.tune``'s headline and refusals: the max error of every scenario and joint, before and after,
against independent simulations; a plan the scenarios cannot follow within tau_max, refused before any work."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

import rrr_sym
from rrr_sym.cli.plan import main as plan
from rrr_sym.cli.tune import main
from rrr_sym.plan import read_plan
from rrr_sym.simulate import simulate
from rrr_sym.trajectory import Quintic

MOVE = Quintic(np.deg2rad([0.0, 20.0, -40.0]), np.deg2rad([90.0, 60.0, -30.0]), 3.0)   # the default move


@pytest.mark.slow
def test_headline_shows_the_max_error_of_every_scenario_and_joint(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    summary = json.loads((out / "tune_summary.json").read_text())
    top = next(i for i, line in enumerate(printed) if line.startswith("objective J ("))
    assert printed[top + 1].startswith("max |error|, initial -> tuned")   # the headline, before the terms' table
    rrr = rrr_sym.load("rrr")
    for k, spec in enumerate(summary["task"]["scenarios"]):
        payload = float(spec.split("=")[1])
        row = printed[top + 2 + k]
        assert row.split()[0] == spec
        cells = re.findall(r"([-+0-9.e]+) -> ([-+0-9.e]+) deg", row)
        assert len(cells) == 3, row
        for key, column in (("initial", 0), ("optimal", 1)):
            gains = summary[key]
            run = simulate(rrr, MOVE, "ctc", Kp=gains["Kp"], Kd=gains["Kd"], duration=3.0,
                           plant=rrr.with_params(payload=payload))
            expected = np.degrees(np.abs(run.q_des - run.q).max(axis=0))
            shown = [float(c[column]) for c in cells]
            assert shown == pytest.approx(expected, rel=5e-4), (spec, key, shown, expected)
    assert any(line.startswith("damping ratio per joint") and "floor 0.5 (--zeta-min)" in line for line in printed)
    # joint 3's initial Kd 40 is below the floor: the note names the flag, not the library's argument
    assert any(line.startswith("initial Kd 40 of joint 3 clipped to the damping floor (--zeta-min)") for line in printed)


def test_a_plan_the_scenarios_cannot_follow_is_refused_naming_its_torque_use(tmp_path, capsys):
    """The README's minimum-time plan uses 95 % of tau_max: the payload scenarios need more than tau_max."""
    assert plan(["--out", str(tmp_path / "plan"), "--quiet"]) == 0
    capsys.readouterr()
    plan_file = tmp_path / "plan" / "plan.npz"
    rrr = rrr_sym.load("rrr")
    reference = read_plan(plan_file, rrr).trajectory
    out = tmp_path / "out"
    assert main(["--plan", str(plan_file), "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if not line.startswith("rrr_sym: compiling ")]
    assert len(lines) == 1 and lines[0].startswith("error: scenario 'payload=0.25': following the reference exactly "
                                                   "takes "), err
    # the plan's own use of tau_max: the robot file's inverse dynamics along it at the 1 kHz samples
    t = np.arange(int(np.floor(reference.duration * 1000 + 1e-9)) + 1) / 1000.0
    used = np.abs(rrr.inverse_dynamics(*reference.evaluate(t))).max(axis=0) / rrr.tau_max
    assert used.max() == pytest.approx(0.95, abs=0.005)
    assert "payload=0: " + ", ".join(f"{u:.0%}" for u in used) in lines[0]
    assert "--torque-margin" in lines[0] and "--scenarios" in lines[0] and "IPOPT" not in lines[0]
    assert not out.exists()
