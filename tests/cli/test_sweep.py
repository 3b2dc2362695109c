"""The study command's refusals: bad input is one line ``error: ...`` with nothing before it."""
from __future__ import annotations

import functools
import os
import pathlib
import subprocess
import sys

import pytest

pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

from rrr_sym.cli.sweep import main  # noqa: E402

STUDY = """
[base]
move_time = 0.3
duration = 0.4

[axes]
payload = {values = [0.0, 0.5]}
"""
ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_an_unreachable_scheduler_prints_one_line(tmp_path, monkeypatch, capsys):
    pytest.importorskip("distributed")
    from rrr_sym import _cluster

    monkeypatch.setattr(_cluster, "run_chunks", functools.partial(_cluster.run_chunks, timeout=1.0))
    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    assert main([str(path), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("error: scheduler 'tcp://127.0.0.1:9': no Dask scheduler answered")
    assert len(captured.err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_a_folder_of_another_study_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    assert main([str(path), "--out", str(tmp_path / "o")]) == 0
    path.write_text(STUDY.replace("0.5]", "0.25]"))
    capsys.readouterr()
    assert main([str(path), "--out", str(tmp_path / "o")]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.splitlines()) == 1
    assert captured.err.startswith("error: ") and "holds the results of another study" in captured.err


@pytest.mark.slow
def test_an_unreachable_scheduler_is_one_error_line_from_the_process(tmp_path):
    pytest.importorskip("distributed")
    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), str(ROOT)]))
    done = subprocess.run([sys.executable, "-m", "rrr_sym.sweep", str(path), "--out", str(tmp_path / "o"),
                           "--scheduler", "tcp://127.0.0.1:9"], capture_output=True, text=True, env=env,
                          timeout=120)
    lines = (done.stdout + done.stderr).splitlines()
    assert done.returncode == 2  # a scheduler that does not answer is bad input (the module docstring's 2)
    assert len(lines) == 1 and lines[0].startswith("error: scheduler 'tcp://127.0.0.1:9'"), lines
    assert not (tmp_path / "o").exists()
