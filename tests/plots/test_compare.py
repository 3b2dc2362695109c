"""``python -m rrr_sym.simulate --compare``: end to end on runs the simulate command wrote, and its error exits.

The reference for the metrics is each folder's own results.npz read back
(`SimulationResult.from_npz`, itself checked against the written result in
test_plots.py) and its summary.json, which the simulate command wrote.
"""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from rrr_sym.cli.simulate import main
from rrr_sym.simulate import SimulationResult


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """Two short runs of the seed arm (CTC, PD + G) and one of the planar arm, by the simulate command."""
    root = tmp_path_factory.mktemp("runs")
    short = ["--duration", "0.4", "--move-time", "0.3", "--control-rate", "200", "--dt", "0.005", "--quiet"]
    runs = {"ctc": [], "pdg": ["--controller", "pdg", "--kp", "300", "--kd", "30"],
            "planar": ["--robot", "planar2r", "--q0", "0", "30", "--qf", "60", "-20"]}
    for name, flags in runs.items():
        assert main(["--out", str(root / name), *short, *flags]) == 0, name
    return root


@pytest.mark.slow
def test_compare_writes_figures_and_the_metrics_side_by_side(folders, tmp_path, capsys):
    out = tmp_path / "cmp"
    a, b = folders / "ctc", folders / "pdg"
    assert main(["--compare", str(a), str(b), "--labels", "CTC", "PD+G", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["compare_error.png", "compare_torque.png", "compare_velocity.png", "compare.txt", "compare.json"])
    for name in ("compare_error.png", "compare_torque.png", "compare_velocity.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    table = (out / "compare.txt").read_text()
    assert table.strip() in printed and "wrote compare_error.png" in printed
    assert table.splitlines()[0].split() == ["CTC", "PD+G"]
    data = json.loads((out / "compare.json").read_text())
    assert data["labels"] == ["CTC", "PD+G"] and data["folders"] == [str(a), str(b)]
    for run, folder in zip(data["runs"], (a, b)):
        summary = json.loads((folder / "summary.json").read_text())
        assert run["controller"] == summary["info"]["controller"]
        # the written metrics (SI) in the shown units: degrees for the seed arm's revolute joints
        np.testing.assert_allclose(run["max_error"], np.degrees(summary["metrics"]["max_error"]), rtol=1e-12)
        np.testing.assert_allclose(run["peak_tau"], summary["metrics"]["peak_tau"], rtol=1e-12)
        assert run["energy"] == pytest.approx(summary["metrics"]["energy"], rel=1e-12)
    assert data["units"]["max_error"] == ["deg"] * 3


def test_compare_in_radians_as_pdf(folders, tmp_path):
    out = tmp_path / "cmp"
    assert main(["--compare", str(folders / "ctc"), str(folders / "pdg"), "--units", "rad", "--format", "pdf",
                 "--out", str(out), "--quiet"]) == 0
    assert (out / "compare_torque.pdf").read_bytes()[:4] == b"%PDF"
    data = json.loads((out / "compare.json").read_text())
    assert data["labels"] == [str(folders / "ctc"), str(folders / "pdg")]
    result = SimulationResult.from_npz(folders / "pdg" / "results.npz")
    np.testing.assert_allclose(data["runs"][1]["rms_error"], result.rms_error, rtol=1e-12)


@pytest.mark.parametrize("case, message", [
    ("missing", r"--compare: .*nowhere does not exist"),
    ("empty", r"--compare: .*empty/results\.npz is missing"),
    ("foreign", r"--compare: .*foreign/results\.npz: not a simulation result written by SimulationResult\.to_npz"),
    ("robot", r"--compare: .*planar is a run of planar2r \(2 joints: revolute, revolute\), not of the robot of "
              r".*ctc \(rrr, 3 joints"),
    ("one", r"--compare: expected two or more folders, got 1"),
    ("labels", r"--labels: expected 2 labels \(one per --compare folder\), got 3"),
    ("twice", r"--labels: expected a distinct label per folder, got 'x' twice"),
    ("summary", r"--compare: .*broken/summary\.json: not readable JSON"),
])
def test_compare_refuses_bad_input_with_exit_2(folders, tmp_path, capsys, case, message):
    ctc = str(folders / "ctc")
    (tmp_path / "empty").mkdir()
    (tmp_path / "foreign").mkdir()
    np.savez(tmp_path / "foreign" / "results.npz", t=np.zeros(3))
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "results.npz").write_bytes((folders / "pdg" / "results.npz").read_bytes())
    (broken / "summary.json").write_text("{ not json")
    folders_of = {"missing": [ctc, str(tmp_path / "nowhere")], "empty": [ctc, str(tmp_path / "empty")],
                  "foreign": [ctc, str(tmp_path / "foreign")], "robot": [ctc, str(folders / "planar")],
                  "one": [ctc], "labels": [ctc, ctc, "--labels", "a", "b", "c"],
                  "twice": [ctc, str(folders / "pdg"), "--labels", "x", "x"], "summary": [ctc, str(broken)]}
    out = tmp_path / "cmp"
    capsys.readouterr()
    assert main(["--compare", *folders_of[case], "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not out.exists()  # nothing written
