"""``--plan`` of simulate and tune: a file that is not a plan is one line naming what it is, exit 2, nothing run."""
from __future__ import annotations

import numpy as np
import pytest

from rrr_sym.cli import simulate, tune


def _write(tmp_path, kind):
    path = tmp_path / {"csv": "plan.csv", "toml": "plan.toml", "empty": "empty.npz", "dir": "folder.npz",
                       "keys": "keys.npz", "missing": "missing.npz"}[kind]
    if kind == "csv":
        path.write_text("t,q1,q2,q3\n0,0,0,0\n")
    elif kind == "toml":
        path.write_text('robot = "rrr"\n')
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "dir":
        path.mkdir()
    elif kind == "keys":
        np.savez(path, times=np.array([0.0, 1.0]))
    return path


@pytest.mark.parametrize("command", [simulate, tune])
@pytest.mark.parametrize("kind, said", [
    ("csv", "plan.csv: not a plan file written by rrr_sym.plan (an .npz archive): it starts with 't,q1,q2,q3\\n"),
    ("toml", "plan.toml: not a plan file written by rrr_sym.plan (an .npz archive): it starts with 'robot = "),
    ("empty", "plan file: the file is empty (expected a plan written by python -m rrr_sym.plan, an .npz archive)"),
    ("dir", "plan file: not a file (a directory?)"),
    ("keys", "plan file: key 'format' is missing (expected a plan written by python -m rrr_sym.plan)"),
    ("missing", "plan file: no such file"),
])
def test_a_plan_flag_naming_no_plan_is_one_line(tmp_path, capsys, command, kind, said):
    path = _write(tmp_path, kind)
    out = tmp_path / "out"
    assert command.main(["--plan", str(path), "--out", str(out)]) == 2
    printed = capsys.readouterr()
    assert printed.out == "" and not out.exists()
    assert printed.err.count("\n") == 1 and printed.err.startswith(f"error: --plan: {path}: ")
    assert said in printed.err and "allow_pickle" not in printed.err
