"""Robustness studies (`rrr_sym.sweep`): the study file, the table's rows against independent simulations, random
draws against their distributions, divergence as a row, resuming an interrupted study, and bad study files."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

from rrr_sym import sweep  # noqa: E402
from rrr_sym.cli import simulate as cli_simulate  # noqa: E402

#: A short base task: 0.4 s of the seed arm's default move shortened to 0.3 s, so each run is cheap.
BASE = """
[base]
move_time = 0.3
duration = 0.4
"""


def write(tmp_path, text: str, name: str = "study.toml"):
    path = tmp_path / name
    path.write_text(text + BASE if "[base]" not in text and "task =" not in text else text)
    return path


def study_of(tmp_path, text: str, **kwargs):
    path = write(tmp_path, text)
    return sweep.read_study(path, out=kwargs.pop("out", tmp_path / "out"), **kwargs)


GRID = """
[axes]
payload = {from = 0, to = 1, num = 3}
model_error = {values = [-0.2, 0.3]}
controller = {values = ["ctc", "pdg"]}
"""


@pytest.fixture(scope="module")
def grid_result(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("grid")
    study = study_of(tmp, GRID, chunk_size=5)
    return study, sweep.run(study, workers=2)


@pytest.mark.slow
def test_grid_rows_are_the_product_in_file_order(grid_result):
    study, result = grid_result
    table = result.table
    assert study.runs == 12 and len(table) == 12 and study.chunks == 3
    assert table["run"].tolist() == list(range(12))
    expected = [(p, e, c) for p in (0.0, 0.5, 1.0) for e in (-0.2, 0.3) for c in ("ctc", "pdg")]
    got = list(zip(table["payload"], table["model_error"], table["controller"]))
    assert got == expected
    assert set(table["status"]) == {"ok"}


@pytest.mark.slow
def test_grid_metrics_agree_with_simulate(grid_result):
    """Each row against `simulate` of the same task with its payload and model error (a folded loop, metrics
    from the rows): the study's loop takes them as inputs and accumulates its metrics step by step."""
    study, result = grid_result
    for row in result.table.itertuples():
        task = dict(study.groups[(row.controller,)])
        task.update(payload=row.payload, model_error=row.model_error, record_every=1)
        _, reference, _ = cli_simulate.run(task)
        deg = 180 / math.pi
        for j in range(3):
            assert getattr(row, f"max_error_{j + 1}") == pytest.approx(reference.max_error[j] * deg, rel=1e-9,
                                                                         abs=1e-12)
            assert getattr(row, f"rms_error_{j + 1}") == pytest.approx(reference.rms_error[j] * deg, rel=1e-9,
                                                                         abs=1e-12)
            assert getattr(row, f"final_error_{j + 1}") == pytest.approx(abs(reference.final_error[j]) * deg,
                                                                           rel=1e-9, abs=1e-12)
            assert getattr(row, f"peak_tau_{j + 1}") == pytest.approx(reference.peak_tau[j], rel=1e-9)
        assert row.energy == pytest.approx(reference.energy, rel=1e-9)


def test_grid_folder_holds_the_table_and_summary(grid_result):
    study, result = grid_result
    folder = result.folder
    meta = json.loads((folder / "study.json").read_text())
    assert meta["digest"] == study.digest and meta["runs"] == 12
    assert pd.read_parquet(folder / "table.parquet").equals(result.table)
    csv = pd.read_csv(folder / "table.csv")
    assert len(csv) == 12 and np.allclose(csv["max_error_3"], result.table["max_error_3"], rtol=1e-12)
    assert len(list((folder / "chunks").glob("chunk-*.parquet"))) == 3


@pytest.mark.slow
def test_offsets_gains_and_named_parameters_agree_with_simulate(tmp_path, rrr):
    from rrr_sym.simulate import simulate

    study = study_of(tmp_path, """
[axes]
"offset.2" = {values = [-2.0, 3.0]}
kp = {values = [300.0, 500.0]}
plant.m3 = {values = [0.5, 1.5]}
""")
    result = sweep.run(study)
    task = study.groups[()]
    _, _, _, trajectory, _ = cli_simulate.setup(task)
    for row in result.table.itertuples():
        q0 = trajectory.evaluate(0.0)[0] + np.radians([0.0, getattr(row, "_2"), 0.0])
        plant = rrr.with_params(m3=getattr(row, "_4"))
        reference = simulate(rrr, trajectory, "ctc", Kp=row.kp, Kd=40.0, duration=0.4, plant=plant, q0=q0)
        assert row.max_error_2 == pytest.approx(np.degrees(reference.max_error[1]), rel=1e-9)
        assert row.peak_tau_3 == pytest.approx(reference.peak_tau[2], rel=1e-9)


def test_random_draws_follow_their_distributions():
    from scipy import stats

    samples = np.arange(20000)
    cases = [
        (sweep.Axis("a", "random", distribution="uniform", parameters={"low": -1.0, "high": 2.0}),
         stats.uniform(-1.0, 3.0).cdf),
        (sweep.Axis("b", "random", distribution="normal", parameters={"mean": 1.0, "std": 0.2}),
         stats.norm(1.0, 0.2).cdf),
        (sweep.Axis("c", "random", distribution="normal", parameters={"mean": 0.0, "std": 1.0, "low": 0.0}),
         stats.halfnorm().cdf),
        (sweep.Axis("d", "random", distribution="log-uniform", parameters={"low": 1e-2, "high": 10.0}),
         stats.loguniform(1e-2, 10.0).cdf),
    ]
    for i, (axis, cdf) in enumerate(cases):
        values = axis.draw(7, i, samples)
        assert stats.kstest(values, cdf).pvalue > 1e-3, axis.distribution
        # the same draws whatever block of samples is asked for (chunks of any size, anywhere)
        part = axis.draw(7, i, samples[4090:4110])
        assert np.array_equal(part, values[4090:4110])
        assert not np.array_equal(axis.draw(8, i, samples[:10]), values[:10])


@pytest.mark.slow
def test_random_study_uses_common_draws_and_does_not_depend_on_chunks(tmp_path):
    text = """
samples = 6
seed = 3
[axes]
controller = {values = ["ctc", "pdg"]}
payload = {distribution = "uniform", low = 0, high = 0.5}
noise_q = {values = [0.0, 1e-4]}
"""
    a = sweep.run(study_of(tmp_path, text, chunk_size=4, out=tmp_path / "a")).table
    b = sweep.run(study_of(tmp_path, text, chunk_size=7, out=tmp_path / "b")).table
    pd.testing.assert_frame_equal(a, b)
    assert len(a) == 24
    draws = a.pivot_table(index=a["run"] % 6, columns=a["run"] // 6, values="payload")
    assert np.all(draws.to_numpy() == draws.to_numpy()[:, :1])  # every grid point sees the same draws
    assert 0 <= a["payload"].min() and a["payload"].max() <= 0.5 and a["payload"].nunique() == 6
    noisy, quiet = a[a["noise_q"] > 0], a[a["noise_q"] == 0]
    assert not np.allclose(noisy["max_error_1"].to_numpy(), quiet["max_error_1"].to_numpy())


def test_divergent_runs_are_rows(tmp_path):
    """Kd Ts > 2 is beyond the discrete-time stability bound of computed torque at 1 kHz: without torque limits
    those runs diverge, the others are computed."""
    result = sweep.run(study_of(tmp_path, """
[axes]
kd = {values = [40.0, 5000.0]}
payload = {values = [0.0, 0.5]}
[base]
move_time = 0.3
duration = 0.4
limits = false
"""))
    table = result.table
    bad = table[table["kd"] == 5000.0]
    assert set(bad["status"]) == {"diverged"}
    assert bad["diverged_time"].between(0.0, 0.4).all() and bad["diverged_joint"].between(1, 3).all()
    assert bad["max_error_1"].isna().all() and bad["reason"].str.contains("diverged").all()
    good = table[table["kd"] == 40.0]
    assert set(good["status"]) == {"ok"} and good["diverged_time"].isna().all()


def test_invalid_draws_are_rows(tmp_path):
    """A normal distribution of a mass without bounds draws negative masses: those runs cannot start."""
    result = sweep.run(study_of(tmp_path, """
samples = 40
[axes]
plant.m3 = {distribution = "normal", mean = 0.1, std = 0.2}
"""))
    table = result.table
    negative = table["plant.m3"] < 0
    assert negative.any() and (~negative).any()
    assert set(table.loc[negative, "status"]) == {"invalid"}
    assert table.loc[negative, "reason"].str.contains("m3").all()
    assert set(table.loc[~negative, "status"]) == {"ok"}


def test_interrupted_study_resumes_without_recomputing(tmp_path):
    text = """
[axes]
payload = {from = 0, to = 1, num = 6}
model_error = {values = [-0.1, 0.1]}
"""
    whole = sweep.run(study_of(tmp_path, text, chunk_size=2, out=tmp_path / "whole")).table
    study = study_of(tmp_path, text, chunk_size=2, out=tmp_path / "part")
    calls = []

    def stop_after_two(done, total, elapsed):
        calls.append(done)
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep.run(study, workers=1, progress=stop_after_two)
    written = sorted((study.out / "chunks").glob("chunk-*.parquet"))
    assert 2 <= len(written) < study.chunks
    times = {p.name: p.stat().st_mtime_ns for p in written}
    assert not (study.out / "table.parquet").exists()
    again = sweep.run(study, workers=1)
    assert again.computed == study.chunks - len(written)
    assert {p.name: p.stat().st_mtime_ns for p in written} == times  # not rewritten
    pd.testing.assert_frame_equal(again.table, whole)


@pytest.mark.slow
def test_folder_of_another_study_is_refused(tmp_path):
    sweep.run(study_of(tmp_path, "[axes]\npayload = {values = [0.0, 0.5]}\n"))
    other = study_of(tmp_path, "[axes]\npayload = {values = [0.0, 0.7]}\n")
    with pytest.raises(sweep.StudyError, match="another study"):
        sweep.run(other)
    result = sweep.run(other, restart=True)
    assert result.table["payload"].tolist() == [0.0, 0.7]


BAD = [
    ("[axes]\npayload = {from = 0, to = 1}\n", "a grid takes from, to, num"),
    ("[axes]\npayload = {from = -1, to = 1, num = 3}\n", "expected a value >= 0, got -1"),
    ("[axes]\npayload = {from = 0, to = nan, num = 3}\n", "finite"),
    ("[axes]\npayload = {from = 0, to = 1, num = 2.5}\n", "num: expected an integer"),
    ("[axes]\npayload = {from = 0, to = 1, num = 0}\n", "num: expected an integer >= 1 and <= 1000000, got 0"),
    ("[axes]\npayload = {from = 0, to = 1, num = 1e12}\n", "expected an integer >= 1 and <= 1000000"),
    ("[axes]\npayload = {from = 0, to = 1, num = true}\n", "num: expected an integer, got True"),
    ("[axes]\npayload = {from = 0, to = 1, num = 100000000}\n", "<= 1000000, got 100000000"),
    ("[axes]\npayload = {values = []}\n", "non-empty list"),
    ("[axes]\npayload = {values = [0.1, 0.1]}\n", "given twice"),
    ("[axes]\npayload = {values = [\"a\"]}\n", "expected a number, got 'a'"),
    ("[axes]\npayload = 3\n", "expected a grid"),
    ("samples = 3\n[axes]\npayload = {distribution = \"normal\", mean = 0.2, std = 0.1}\n", "bound it with low"),
    ("[axes]\npayload = {distribution = \"uniform\", low = 0, high = 1}\n", "samples = N"),
    ("samples = 3\n[axes]\npayload = {distribution = \"gamma\", low = 0, high = 1}\n", "expected one of uniform"),
    ("samples = 3\n[axes]\npayload = {distribution = \"uniform\", low = 1, high = 0}\n", "low < high"),
    ("samples = 3\n[axes]\nmodel_error = {distribution = \"log-uniform\", low = 0, high = 1}\n", "low > 0"),
    ("samples = 3\n[axes]\nmove_time = {distribution = \"uniform\", low = 1, high = 2}\n", "changes the loop"),
    ("[axes]\npaylod = {values = [0.0]}\n", "did you mean payload"),
    ("[axes]\nplant.mass3 = {values = [1.0]}\n", "has no parameter 'mass3'"),
    ("[axes]\nplant.m3 = {values = [-1.0]}\n", "m3 = -1: expected a mass >= 0"),
    ("[axes]\n\"kp.4\" = {values = [1.0]}\n", "joint J from 1 to 3"),
    ("[axes]\noffset_m = {values = [0.1]}\n", "has no prismatic joint"),
    ("[axes]\nkp = {values = [1.0]}\n\"kp.2\" = {values = [2.0]}\n", "both set kp.1"),
    ("[axes]\nmass_error = {values = [0.1]}\nplant.m2 = {values = [1.0]}\n", "both set plant.m2"),
    ("[axes]\ncontroller = {values = [\"ctc\", \"lqr\"]}\n", "unknown controller 'lqr'"),
    ("[axes]\ncontroller = {values = [\"pdg\"]}\nki = {values = [1.0]}\n", "no integral term"),
    ("[axes]\ngains = {values = [\"missing.toml\"]}\n", "does not exist"),
    ("samples = 4\n[axes]\npayload = {values = [0.0]}\n", "would repeat the same runs"),
    ("metrics = [\"max_eror\"]\n[axes]\npayload = {values = [0.0]}\n", "unknown metric 'max_eror'"),
    ("tolerance = {metric = \"max_error\"}\n[axes]\npayload = {values = [0.0]}\n", "expected {metric"),
    ("tolerance = {metric = \"max_error\", value = -1}\n[axes]\npayload = {values = [0.0]}\n", "value: expected a value >= 0"),
    ("record = {runs = [5]}\n[axes]\npayload = {values = [0.0]}\n", "expected an integer >= 0 and <= 0, got 5"),
    ("seed = -1\n[axes]\npayload = {values = [0.0]}\n", "seed': expected an integer >= 0"),
    ("sampels = 3\n[axes]\npayload = {values = [0.0]}\n", "did you mean samples"),
    ("[axes]\n", "expected a table of axes"),
    ("[axes]\npayload = {values = [0.0]}\nsamples = 3\n", "put it above the [axes] table"),
    ("", "expected a table of axes"),
    ("[base]\nout = \"x\"\n[axes]\npayload = {values = [0.0]}\n", "does not take out"),
    ("[base]\nseed = 1\n[axes]\npayload = {values = [0.0]}\n", "does not take seed"),
    ("[base]\nkp = \"abc\"\n[axes]\npayload = {values = [0.0]}\n", "key 'base.kp'"),
    ("[base]\nduraton = 1\n[axes]\npayload = {values = [0.0]}\n", "did you mean duration"),
    ("task = \"nowhere.toml\"\n[axes]\npayload = {values = [0.0]}\n", "does not exist"),
    ("[axes\n", "not valid TOML"),
    ("samples = 3\n[axes]\nplant.m3 = {distribution = \"uniform\", low = -2, high = -1}\n", "every run would be invalid"),
    ("task = \".\"\n[axes]\npayload = [0.0]\n", "is a folder; expected a simulate task file"),
    ("[base]\ncontroller = \"smc\"\n[axes]\nmodel_error = [0.0, 0.2]\n", "cannot vary that model under smc"),
    ("[base]\nmove_time = 1e6\n[axes]\npayload = [0.0]\n", "base.duration (default)"),
    ("[axes]\nplant.m2 = 1.5\n", "axis 'plant.m2': expected a grid"),
    ("[base]\nmove_time = 0.3\nsamples = 3\n[axes]\npayload = {values = [0.0]}\n", "put it above the [base]"),
]


@pytest.mark.parametrize("text, expected", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_study_files_get_one_line_errors(tmp_path, text, expected):
    path = tmp_path / "study.toml"
    path.write_text(text if "[base]" in text or "task =" in text else text + BASE)
    with pytest.raises(sweep.StudyError) as error:
        sweep.read_study(path, out=tmp_path / "out")
    message = str(error.value)
    assert expected in message and "\n" not in message
    assert not (tmp_path / "out").exists()


def test_command_line(tmp_path, capsys):
    from rrr_sym.cli.sweep import main

    path = write(tmp_path, "[axes]\npayload = {values = [0.0, 0.5]}\n")
    assert main([str(path), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    assert not (tmp_path / "o").exists()
    assert main([str(path), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "table.parquet").is_file()
    out = capsys.readouterr()
    assert "2 runs" in out.out and "Traceback" not in out.err
    assert main([str(path), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert main([str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err
    assert "--workers: expected an integer from 1 to 1024, got 0" in err and "Traceback" not in err


@pytest.mark.slow
def test_ctrl_c_stops_the_command_and_a_rerun_finishes_the_study(tmp_path):
    """Ctrl-C (SIGINT) during a study: exit 130, the chunks done stay and are not recomputed by the rerun, whose
    table equals the one of a run that was not interrupted."""
    import os
    import signal
    import subprocess
    import sys
    import time

    text = """
[axes]
payload = {from = 0, to = 1, num = 40}
model_error = {from = -0.2, to = 0.2, num = 30}
[base]
duration = 2.0
move_time = 1.5
"""
    path = tmp_path / "study.toml"
    path.write_text(text)
    command = [sys.executable, "-m", "rrr_sym.sweep", str(path), "--workers", "1", "--chunk-size", "20", "--quiet"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = tmp_path / "stopped"
    process = subprocess.Popen(command + ["--out", str(out)], env=env, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((out / "chunks").glob("chunk-*.parquet"))) < 2:
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    done = {p.name: p.stat().st_mtime_ns for p in (out / "chunks").glob("chunk-*.parquet")}
    assert 2 <= len(done) < 60 and not (out / "table.parquet").exists()
    again = subprocess.run(command + ["--out", str(out)], env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert {name: (out / "chunks" / name).stat().st_mtime_ns for name in done} == done
    whole = sweep.run(sweep.read_study(path, out=tmp_path / "whole", chunk_size=20), workers=2).table
    pd.testing.assert_frame_equal(pd.read_parquet(out / "table.parquet"), whole)


def test_starts_outside_the_joint_limits_are_invalid_rows(tmp_path):
    """An offset that puts a joint beyond its limits is refused as simulate refuses such a q0, run by run."""
    result = sweep.run(study_of(tmp_path, "[axes]\n\"offset.2\" = [0.0, 170.0]\n"))
    table = result.table
    assert table["status"].tolist() == ["ok", "invalid"]
    assert "joint 2 at 190 deg, outside its limits" in table["reason"][1]


def test_a_chunk_file_of_another_index_is_recomputed_and_restart_recomputes_all(tmp_path, capsys):
    import shutil

    from rrr_sym.cli.sweep import main

    study = study_of(tmp_path, "[axes]\npayload = {from = 0, to = 1, num = 6}\n", chunk_size=2)
    first = sweep.run(study).table
    chunks = study.out / "chunks"
    shutil.copyfile(chunks / "chunk-000001.parquet", chunks / "chunk-000002.parquet")
    again = sweep.run(study)
    assert again.computed == 1
    pd.testing.assert_frame_equal(again.table, first)
    assert sweep.run(study, restart=True).computed == study.chunks
    path = study.path
    assert main([str(path), "--out", str(study.out), "--dry-run"]) == 0
    assert f"holds this study: {study.chunks} of {study.chunks} chunks done" in capsys.readouterr().out
    assert main([str(path), "--out", str(study.out), "--chunk-size", "3", "--dry-run"]) == 0  # with another size
    assert "another chunk size (2 there, 3 now; --chunk-size 2 resumes it)" in capsys.readouterr().out


def test_an_unreachable_scheduler_leaves_nothing_behind(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    import functools

    from rrr_sym import _cluster

    monkeypatch.setattr(_cluster, "run_chunks", functools.partial(_cluster.run_chunks, timeout=2.0))
    study = study_of(tmp_path, "[axes]\npayload = [0.0, 0.5]\n")
    with pytest.raises(_cluster.ClusterUnavailable, match="tcp://127.0.0.1:1"):
        sweep.run(study, scheduler="tcp://127.0.0.1:1")
    assert not study.out.exists()
    with pytest.raises(sweep.StudyError, match="workers: for a run on this machine"):
        sweep.run(study, scheduler="local:2", workers=2)
    with pytest.raises(sweep.StudyError, match="expected a callable"):
        sweep.run(study, progress=3)
    with pytest.raises(sweep.StudyError, match="expected a rrr_sym.sweep.Study"):
        sweep.run(3)


@pytest.mark.slow
def test_worker_processes_give_the_threads_table_and_stop_on_ctrl_c(tmp_path):
    """A local run on spawned worker processes: the same table as on threads; Ctrl-C (here from the progress
    callback) keeps the chunks done, and the rerun on threads finishes the same table."""
    text = "[axes]\npayload = {from = 0, to = 1, num = 8}\nmodel_error = [-0.1, 0.1]\n"
    threads = sweep.run(study_of(tmp_path, text, chunk_size=2, out=tmp_path / "threads"), workers=2).table
    study = study_of(tmp_path, text, chunk_size=2, out=tmp_path / "processes")
    assert sweep.run(study, workers=2, processes=True).timing["scheduler"] == "local processes"
    pd.testing.assert_frame_equal(sweep.read_table(study), threads)

    stopped = study_of(tmp_path, text, chunk_size=2, out=tmp_path / "stopped")

    def stop(done, total, elapsed):
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep.run(stopped, workers=2, processes=True, progress=stop)
    kept = len(list((stopped.out / "chunks").glob("chunk-*.parquet")))
    assert 2 <= kept < stopped.chunks
    again = sweep.run(stopped, workers=2)
    assert again.computed == stopped.chunks - kept
    pd.testing.assert_frame_equal(again.table, threads)
    assert sweep.wants_processes(study, workers=2) is False   # 16 short runs: threads


def test_grid_values_are_the_decimals_a_user_types(tmp_path):
    study = study_of(tmp_path, "[axes]\npayload = {from = 0, to = 1, num = 11}\nmodel_error = {from = -0.3, to = 0.3, "
                               "num = 13}\nkp = {from = 10, to = 1000, num = 3, scale = \"log\"}\n")
    payload, error, kp = (axis.values for axis in study.axes)
    assert payload == tuple(k / 10 for k in range(11))
    assert error == tuple(round(-0.3 + 0.05 * k, 12) for k in range(13)) and error[6] == 0.0
    assert kp == (10.0, 100.0, 1000.0)


def test_a_study_file_with_a_byte_order_mark_reads(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes("\ufeff[axes]\npayload = [0.0, 0.5]\n[base]\nmove_time = 0.3\nduration = 0.4\n".encode("utf-8"))
    assert sweep.read_study(path, out=tmp_path / "out").runs == 2


@pytest.mark.parametrize("axes, expected", [
    ("plant.m3 = {values = [0.5, 1e300]}", "axis 'plant.m3': m3 = 1e+300: expected a mass >= 0 and <= 1e+06 kg for link 3"),
    ("\"model.I2zz\" = {from = 0.01, to = 2e6, num = 3}", "axis 'model.I2zz': I2zz = 1000000.005: expected an inertia entry "
     ">= -1e+06 and <= 1e+06 kg m^2 for link 2"),
    ("plant.G1 = {values = [1e-9]}", "G1 = 1e-09: expected a gear ratio of magnitude >= 1e-06"),
    ("plant.g_z = {values = [-9.81, -1e4]}", "g_z = -10000: expected a gravity component >= -1000 and <= 1000"),
    ("payload = {values = [0.0, 1e300]}", "axis 'payload': values[1]: expected a value <= 1e+06, got 1e+300"),
    ("mass_error = {values = [0.0, 1e300]}", "axis 'mass_error': m1 = 1.5e+300: expected a mass >= 0 and <= 1e+06 kg"),
    ("model_error = {values = [1e7]}", "axis 'model_error': m1 = 15000001.5: expected a mass >= 0 and <= 1e+06 kg"),
])
def test_an_axis_beyond_the_robot_file_ranges_is_refused(tmp_path, axes, expected):
    """A study axis that sets parameters keeps the robot file's rules: refused before any run, naming the axis,
    the parameter, the value and the range."""
    path = tmp_path / "study.toml"
    path.write_text("[axes]\n" + axes + "\n" + BASE)
    with pytest.raises(sweep.StudyError) as error:
        sweep.read_study(path, out=tmp_path / "out")
    message = str(error.value)
    assert message.startswith(f"{path}: ") and expected in message and "\n" not in message, message
    assert not (tmp_path / "out").exists()
