"""The size of a study (`rrr_sym.sweep.budget`): its count bounded before its axes are built, its time, disk and
memory estimated in ``--dry-run`` and before the run, and a study this machine cannot finish refused before any
work."""
from __future__ import annotations

import math
import os

import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

from rrr_sym import sweep  # noqa: E402
from rrr_sym.cli.sweep import main  # noqa: E402
from rrr_sym.sweep import budget, runner, spec  # noqa: E402

#: A short base task (0.3 s of the seed arm's default move): cheap runs.
BASE = """
[base]
move_time = 0.3
duration = 0.4
"""
#: 1e4 x 1e4 = 1e8 runs: the most a study may have.
RUNS_1E8 = "[axes]\npayload = {from = 0, to = 1, num = 10000}\nmodel_error = {from = -0.3, to = 0.3, num = 10000}\n"
#: 1e6 x 1e6 = 1e12 runs: two axes of the most values each.
RUNS_1E12 = "[axes]\npayload = {from = 0, to = 1, num = 1000000}\nmodel_error = {from = -0.3, to = 0.3, num = 1000000}\n"


def write(tmp_path, text: str, name: str = "study.toml"):
    path = tmp_path / name
    path.write_text(text + BASE)
    return path


def one_line_error(captured) -> str:
    """The command's only output: one line ``error: ...`` on stderr, nothing on stdout."""
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    return lines[0]


def test_a_study_of_1e12_runs_is_refused_before_its_axes_are_built(tmp_path, monkeypatch):
    def build(*args, **kwargs):
        raise AssertionError("an axis of the study was built")

    monkeypatch.setattr(spec, "read_axis", build)
    with pytest.raises(sweep.StudyError, match=r"1e\+12 runs, more than 1e\+08") as error:
        sweep.read_study(write(tmp_path, RUNS_1E12), out=tmp_path / "out")
    assert "payload (1000000 values) x model_error (1000000 values)" in str(error.value)
    assert "\n" not in str(error.value)


def test_a_bad_axis_still_gets_its_own_message_before_the_count(tmp_path):
    text = RUNS_1E12.replace("num = 1000000}\nmodel", "num = 1000000.5}\nmodel")
    with pytest.raises(sweep.StudyError, match="axis 'payload': num: expected an integer"):
        sweep.read_study(write(tmp_path, text), out=tmp_path / "out")


def test_dry_run_of_1e8_runs_estimates_time_disk_and_memory_without_building_the_runs(tmp_path, monkeypatch,
                                                                                         capsys):
    computed = []
    axis_values = runner._axis_values

    def counted(study, runs):
        computed.append(len(runs))
        return axis_values(study, runs)

    monkeypatch.setattr(runner, "_axis_values", counted)
    monkeypatch.setattr(budget, "available_memory", lambda: 8 << 30)
    monkeypatch.setattr(budget, "free_disk", lambda path: 100 << 30)
    path = write(tmp_path, RUNS_1E8)
    assert main([str(path), "--out", str(tmp_path / "o"), "--dry-run", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert computed and max(computed) <= runner.PILOT_RUNS  # the pilot's runs, never the study's
    assert not (tmp_path / "o").exists()
    assert "100000000 runs" in out
    assert "pilot runs on this machine" in out and "on 2 workers" in out
    study = sweep.read_study(path, out=tmp_path / "o")
    size = budget.estimate_size(study, study.runs)
    # the table's columns: run, the 2 axes, status, reason, diverged_time, diverged_joint, 9 metrics x 3 joints
    # (rms, max and final error, peak torque, time over the torque limit, settling time, time beyond the position
    # limits, position overshoot, time on an end stop) + energy
    assert len(study.metric_columns()) == 28 and size.columns == 2 + 2 + 2 + 1 + 28
    assert f"memory: about {size.memory_bytes / 2**30:.3g} GiB" in out
    assert f"disk: about {size.disk_bytes / 2**30:.3g} GiB" in out
    assert "available: 8 GiB" in out and "free" in out
    assert "the run would be refused: the final table needs about" in out


def test_the_estimates_bound_what_a_study_writes_and_holds(tmp_path):
    text = "[axes]\npayload = {from = 0, to = 1, num = 5}\ncontroller = [\"ctc\", \"pdg\"]\n"
    study = sweep.read_study(write(tmp_path, text), out=tmp_path / "o", chunk_size=3)
    size = budget.estimate_size(study, study.runs)
    result = sweep.run(study, workers=1)
    written = sum(p.stat().st_size for p in (study.out / "chunks").iterdir()) + \
        (study.out / "table.parquet").stat().st_size + (study.out / "table.csv").stat().st_size
    assert written <= size.disk_bytes <= 4 * written
    held = result.table.memory_usage(deep=True).sum()
    assert held <= size.table_bytes <= 2 * held
    assert size.memory_bytes >= 2 * held  # the chunks' frames and the joined table, at once


def test_a_study_beyond_the_memory_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(budget, "available_memory", lambda: 100)
    path = write(tmp_path, "[axes]\npayload = {values = [0.0, 0.5]}\n")
    assert main([str(path), "--out", str(tmp_path / "o")]) == 2
    line = one_line_error(capsys.readouterr())
    assert "the final table needs about" in line and "of memory, more than the 100 B available" in line
    assert "fewer axis values" in line and "metrics" in line
    assert not (tmp_path / "o").exists()
    with pytest.raises(sweep.StudyError, match="more than the 100 B available"):
        sweep.run(sweep.read_study(path, out=tmp_path / "o"))
    assert not (tmp_path / "o").exists()


def test_a_study_beyond_the_free_disk_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(budget, "free_disk", lambda folder: seen.append(folder) or 1000)
    path = write(tmp_path, "[axes]\npayload = {values = [0.0, 0.5]}\n")
    assert main([str(path), "--out", str(tmp_path / "a" / "b")]) == 2
    line = one_line_error(capsys.readouterr())
    assert "of disk, more than the 1000 B free in" in line and str(tmp_path) in line
    assert seen and seen[0] == tmp_path  # the nearest folder that exists
    assert not (tmp_path / "a").exists()


def test_a_long_study_needs_long_and_an_absurd_one_is_refused(tmp_path, monkeypatch, capsys):
    path = write(tmp_path, "[axes]\npayload = {values = [0.0, 0.5]}\n")
    monkeypatch.setattr(budget, "LONG_STUDY_SECONDS", 1e-9)
    assert main([str(path), "--out", str(tmp_path / "o")]) == 2
    line = one_line_error(capsys.readouterr())
    assert "estimated" in line and "more than a day" not in line and "--long" in line
    assert not (tmp_path / "o").exists()
    assert main([str(path), "--out", str(tmp_path / "o"), "--long"]) == 0
    assert (tmp_path / "o" / "table.parquet").is_file()
    capsys.readouterr()
    monkeypatch.setattr(budget, "MAX_STUDY_SECONDS", 2e-9)
    assert main([str(path), "--out", str(tmp_path / "p"), "--long"]) == 2
    line = one_line_error(capsys.readouterr())
    assert "split the study or run it on a cluster" in line


def test_the_estimate_before_a_run_comes_once_the_run_can_start(tmp_path, capsys):
    path = write(tmp_path, "[axes]\npayload = {values = [0.0, 0.5]}\n")
    assert main([str(path), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f"{path}: 2 runs")
    assert out[1].startswith("estimate: ") and "on 1 worker " in out[1]
    assert out[2].startswith("disk: about") and out[3].startswith("memory: about")


def test_the_estimate_of_time_scales_a_measured_run(tmp_path):
    path = write(tmp_path, "[axes]\npayload = {from = 0, to = 1, num = 400}\n")
    study = sweep.read_study(path, out=tmp_path / "o")
    found = sweep.estimate(study, workers=2)
    assert found.pilot_runs == runner.PILOT_RUNS and math.isfinite(found.run_seconds) and found.run_seconds > 0
    # R runs at t s each on W workers, plus the loops' builds
    assert found.workers == min(2, os.cpu_count())  # no more workers than cores share the runs
    assert found.seconds == pytest.approx(found.build_seconds * found.loops + found.run_seconds * 400 / found.workers)


def test_the_table_files_are_written_chunk_by_chunk(tmp_path, monkeypatch):
    text = "[axes]\npayload = {from = 0, to = 1, num = 5}\n"
    study = sweep.read_study(write(tmp_path, text), out=tmp_path / "o", chunk_size=2)
    sweep.run(study, workers=1)
    joined = sweep.read_table(study)
    written = pd.read_parquet(study.out / "table.parquet")
    pd.testing.assert_frame_equal(written, joined)
    assert (study.out / "table.csv").read_text() == joined.to_csv(index=False)
    import pyarrow.parquet as pq

    assert pq.read_metadata(study.out / "table.parquet").metadata[b"rrr_sym.digest"] == study.digest.encode()


def test_a_study_of_too_many_loops_is_refused_before_any_is_resolved(tmp_path, monkeypatch):
    calls = []
    resolve = spec._resolve

    def counted(entries, overrides):
        if overrides:
            raise AssertionError("a loop's task was resolved")
        calls.append(1)  # the base task's
        return resolve(entries, overrides)

    monkeypatch.setattr(spec, "_resolve", counted)
    text = "[axes]\nmove_time = {from = 1, to = 2, num = 2000}\ncontroller = [\"ctc\", \"pdg\"]\n"
    with pytest.raises(sweep.StudyError, match=r"4000 loops to build \(move_time \(2000 values\) x controller "
                                               r"\(2 values\): a compiled loop per controller"):
        sweep.read_study(write(tmp_path, text), out=tmp_path / "out")
    assert calls == [1]


def test_a_huge_num_is_refused_in_a_short_message(tmp_path):
    text = RUNS_1E12.replace("num = 1000000}\nmodel", "num = 1e300}\nmodel")
    with pytest.raises(sweep.StudyError, match=r"num: expected an integer .*got 1e\+300") as error:
        sweep.read_study(write(tmp_path, text), out=tmp_path / "out")
    assert len(str(error.value)) < 200, str(error.value)
