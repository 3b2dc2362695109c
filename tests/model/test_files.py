"""The one file writer (`rrr_sym._core.files`): staged outputs, the signals held while they move
(`rrr_sym._core.signals.deferred`), strict JSON, output-folder checks."""
from __future__ import annotations

import json
import os
import signal

import numpy as np
import pytest

from rrr_sym._core import files
from rrr_sym._core import signals


def test_staged_files_move_everything_on_success_and_nothing_on_error(tmp_path):
    out = tmp_path / "out"
    with files.staged_files(out, "t") as tmp:
        (tmp / "a.txt").write_text("a")
        (tmp / "b.txt").write_text("b")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt"]
    with pytest.raises(RuntimeError, match="half way"):
        with files.staged_files(out, "t") as tmp:
            (tmp / "a.txt").write_text("new")
            raise RuntimeError("half way")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt"] and (out / "a.txt").read_text() == "a"


def test_signals_are_held_while_files_move_and_delivered_after(tmp_path, request):
    # Python's own Ctrl-C handler, as in a terminal (a shell starting the tests in the background ignores SIGINT)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    request.addfinalizer(lambda: signal.signal(signal.SIGINT, previous))
    reached = []
    with pytest.raises(KeyboardInterrupt):
        with signals.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # time for the handler to run, were it not held
                reached.append(1)
            reached.append("after the signal")  # not interrupted inside the block
    assert reached[-1] == "after the signal"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_to_json_is_strict_json():
    text = files.to_json({"x": float("nan"), "y": [np.inf, np.float64(1.5)], "n": np.int64(3)})
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} is not JSON"))
    assert data == {"x": None, "y": [None, 1.5], "n": 3}


def test_check_output_folder_refuses_files_empty_paths_and_system_folders(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(files.OutputFolderError, match="expected a folder, but it is a file"):
        files.check_output_folder(tmp_path / "f", "--out")
    with pytest.raises(files.OutputFolderError, match="cannot be created, .* is a file"):
        files.check_output_folder(tmp_path / "f" / "sub", "--out")
    with pytest.raises(files.OutputFolderError, match="expected a folder path, got an empty string"):
        files.check_output_folder("", "--out")
    if os.path.isdir("/proc/self"):  # root passes permission bits; the probe finds what the system refuses
        with pytest.raises(files.OutputFolderError, match="not writable"):
            files.check_output_folder("/proc/rrr_sym_out", "--out")
    assert files.check_output_folder(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists() and not list(tmp_path.glob(".rrr_sym-probe-*"))
