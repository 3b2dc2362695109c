"""``python -m rrr_sym.simulate``: the joint position limits in the table, summary.json, --compare and the flag."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from rrr_sym.cli.simulate import main
from rrr_sym.model.limits import LIMIT_SLACK

ISSUE = ["--robot", "scara", "--q0", "0", "30", "0.15", "0", "--qf", "60", "-30", "0.2", "90", "--payload", "2"]


@pytest.fixture(scope="module")
def issue_folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("limits")
    out = {}
    for mode in ("warn", "stop"):
        out[mode] = root / mode
        assert main(ISSUE + ["--out", str(out[mode]), "--position-limits", mode, "--quiet"]) == 0
    return out


def test_the_issue_run_warns_and_its_summary_carries_the_metric(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "rrr_sym.simulate", *ISSUE, "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    warned = [line for line in proc.stderr.splitlines() if "position limits" in line]
    assert len(warned) == 1 and warned[0].startswith(
        "warning: joint 3 (prismatic) went beyond its position limits [0, 0.2] m at t = "), proc.stderr
    rows = {line.split("  ")[0]: line.split()[-4:] for line in proc.stdout.splitlines()}
    assert "beyond q limits by" in rows
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    q = np.load(tmp_path / "out" / "results.npz")["q"]
    count = (q[:, 2] > 0.2 + LIMIT_SLACK).sum()
    assert count > 1000
    assert rows["time beyond q limits (s)"] == ["0.000", "0.000", f"{count * 1e-3:.3f}", "0.000"]
    assert summary["metrics"]["time_beyond_position_limit"] == pytest.approx([0.0, 0.0, count * 1e-3, 0.0])
    assert summary["metrics"]["position_overshoot"][2] == pytest.approx(q[:, 2].max() - 0.2)
    assert summary["units"]["metrics"]["time_beyond_position_limit"] == "s"
    assert summary["units"]["metrics"]["position_overshoot"] == ["rad", "rad", "m", "rad"]
    assert summary["task"]["position_limits"] == "warn" and summary["info"]["position_limits"] == "warn"
    assert summary["info"]["q_limits"][2] == [0.0, 0.2]


def test_stop_keeps_the_joint_within_and_compare_shows_both(issue_folders, tmp_path, capsys):
    q = np.load(issue_folders["stop"] / "results.npz")["q"]
    assert q[:, 2].max() == 0.2
    summary = json.loads((issue_folders["stop"] / "summary.json").read_text())
    assert summary["metrics"]["time_beyond_position_limit"] == [0.0] * 4
    capsys.readouterr()
    assert main(["--compare", str(issue_folders["warn"]), str(issue_folders["stop"]), "--out",
                 str(tmp_path / "cmp")]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines()
            if line.startswith("time beyond q limits, joint 3")]
    assert len(rows) == 1 and rows[0].split()[-2:] == [f"{(np.load(issue_folders['warn'] / 'results.npz')['q'][:, 2] > 0.2 + LIMIT_SLACK).sum() * 1e-3:.3f}", "0.000"]
    compared = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert compared["runs"][1]["time_beyond_position_limit"] == [0.0] * 4


@pytest.mark.parametrize("args, message", [
    (["--position-limits", "bogus"], "invalid choice: 'bogus'"),
    (["--position-limits"], "expected one argument"),
])
def test_a_bad_flag_exits_2(tmp_path, capsys, args, message):
    assert main(ISSUE + ["--out", str(tmp_path / "out")] + args) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("value, message", [
    ("3", "position_limits"), ('"STOP"', "position_limits"), ('["stop"]', "position_limits"), ("nan", "position_limits"),
])
def test_a_bad_task_file_value_is_one_line_exit_2(tmp_path, capsys, value, message):
    task = tmp_path / "task.toml"
    task.write_text(f"position_limits = {value}\n")
    assert main(["--config", str(task), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and "warn, stop, ignore" in err and err.count("\n") == 1


def test_the_task_file_key_gives_the_stop(tmp_path):
    task = tmp_path / "task.toml"
    task.write_text('position_limits = "stop"\n')
    assert main(ISSUE + ["--config", str(task), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["info"]["position_limits"] == "stop" and "task.toml" in summary["sources"]["position_limits"]
