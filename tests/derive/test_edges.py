"""derive at the edges: absurd robot files, the CLI's output folder, interruptions, progress, singular robots.

Every wrongly typed, non-finite or absurd value of a robot file is a
`DescriptionError` naming the file, the link and the key; angle expressions
that would hang or overflow are refused before SymPy evaluates them.
"""
from __future__ import annotations

import copy
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from derive.__main__ import StageLog
from derive.__main__ import main as derive_main
from derive.checks import mass_matrix_warnings, numeric_mass_matrix, random_configuration
from derive.description import MAX_JOINTS, DescriptionError, load_robot, parse_robot
from derive.lagrange import derive_dynamics
from references import ROBOTS, ROOT
from references.robot_files import BASE, set_link, set_top, to_toml, variant, write

BIG = 10**400
LINK = dict(BASE["links"][1])


def set_tool(key, value):
    def change(d):
        d["tool"][key] = value
    return change


def links(count):
    def change(d):
        d["links"] = [copy.deepcopy(LINK) for _ in range(count)]
    return change


# (id, change, fragments the message must hold besides the file name)
EDGES = [
    # -- top level
    ("name-bool", set_top("name", True), ["key 'name'", "the boolean true"]),
    ("name-number", set_top("name", 5), ["key 'name'", "the number 5"]),
    ("name-empty", set_top("name", ""), ["key 'name'", "an empty string"]),
    ("name-too-long", set_top("name", "a" * 300), ["key 'name'", "at most 40 characters"]),
    ("name-table", set_top("name", {"x": 1}), ["key 'name'", "a table"]),
    ("convention-number", set_top("convention", 1), ["key 'convention'", "standard, modified", "the number 1"]),
    ("convention-empty", set_top("convention", ""), ["key 'convention'", "an empty string"]),
    ("gravity-string", set_top("gravity", "down"), ["key 'gravity'", "list of 3 numbers", "'down'"]),
    ("gravity-table", set_top("gravity", {"z": -9.81}), ["key 'gravity'", "list of 3 numbers", "a table"]),
    ("gravity-nan", set_top("gravity", [0.0, 0.0, float("nan")]), ["key 'gravity[2]'", "finite"]),
    ("gravity-inf", set_top("gravity", [0.0, float("-inf"), 0.0]), ["key 'gravity[1]'", "finite"]),
    ("gravity-huge", set_top("gravity", [0.0, 0.0, -1e300]), ["key 'gravity[2]'", ">= -1000 m/s^2", "-1e+300"]),
    ("gravity-400-digits", set_top("gravity", [0, 0, BIG]), ["key 'gravity[2]'", "integer of about 401 digits"]),
    ("gravity-bool", set_top("gravity", [0.0, 0.0, False]), ["key 'gravity[2]'", "the boolean false"]),
    ("description-number", set_top("description", 5), ["key 'description'", "expected a string"]),
    ("description-huge", set_top("description", "x" * 5000), ["key 'description'", "at most 500 characters"]),
    ("description-control", set_top("description", "a\x07b"), ["key 'description'", "control character"]),
    ("links-number", set_top("links", 5), ["key 'links'", "array of tables", "the number 5"]),
    ("links-13", links(MAX_JOINTS + 1), ["key 'links'", "at most 12", "got 13"]),
    ("links-400", links(400), ["key 'links'", "at most 12", "got 400"]),
    ("tool-number", set_top("tool", 5), ["key 'tool'", "table", "the number 5"]),
    ("tool-xyz-short", set_tool("xyz", [0.0, 0.0]), ["tool: ", "key 'xyz'", "3 numbers", "2 elements"]),
    ("tool-xyz-string", set_tool("xyz", "abc"), ["tool: ", "key 'xyz'", "'abc'"]),
    ("tool-xyz-huge", set_tool("xyz", [1e300, 0.0, 0.0]), ["tool: ", "key 'xyz[0]'", "<= 1000 m"]),
    ("tool-xyz-nan", set_tool("xyz", [0.0, float("nan"), 0.0]), ["tool: ", "key 'xyz[1]'", "finite"]),
    ("tool-rpy-1e999", set_tool("rpy", ["1e999", 0, 0]), ["tool: ", "key 'rpy[0]'", "not finite"]),
    ("tool-rpy-tower", set_tool("rpy", [0, "9**9**9", 0]), ["tool: ", "key 'rpy[1]'", "exponent"]),
    ("tool-payload-inf", set_tool("payload", float("inf")), ["tool: ", "key 'payload'", "finite"]),
    ("tool-payload-huge", set_tool("payload", 1e300), ["tool: ", "key 'payload'", "<= 1e+06 kg"]),
    ("tool-payload-bool", set_tool("payload", True), ["tool: ", "key 'payload'", "the boolean true"]),
    ("tool-payload-empty", set_tool("payload", ""), ["tool: ", "key 'payload'", "an empty string"]),
    ("tool-misspelt", set_tool("paylod", 1.0), ["tool: ", "unknown key 'paylod'", "did you mean 'payload'"]),
    # -- link keys
    ("link-misspelt", set_link(2, "mas", 1.0), ["link 2", "unknown key 'mas'", "did you mean 'mass'"]),
    ("joint-number", set_link(1, "joint", 1), ["link 1", "key 'joint'", "the number 1"]),
    ("joint-bool", set_link(1, "joint", True), ["link 1", "key 'joint'", "the boolean true"]),
    ("joint-empty", set_link(1, "joint", ""), ["link 1", "key 'joint'", "an empty string"]),
    ("a-400-digits", set_link(2, "a", BIG), ["link 2", "key 'a'", "integer of about 401 digits"]),
    ("a-huge", set_link(2, "a", 1e300), ["link 2", "key 'a'", "<= 1000 m", "1e+300"]),
    ("a-nan", set_link(2, "a", float("nan")), ["link 2", "key 'a'", "finite"]),
    ("a-list", set_link(2, "a", [0.3]), ["link 2", "key 'a'", "expected a number", "a list of 1 elements"]),
    ("a-bool", set_link(2, "a", False), ["link 2", "key 'a'", "the boolean false"]),
    ("d-table", set_link(1, "d", {"value": 0.2}), ["link 1", "key 'd'", "a table"]),
    ("d-neg-huge", set_link(1, "d", -1e300), ["link 1", "key 'd'", ">= -1000 m"]),
    ("alpha-1e999", set_link(1, "alpha", "1e999"), ["link 1", "key 'alpha'", "not finite"]),
    ("alpha-overflow", set_link(1, "alpha", "1e308*10"), ["link 1", "key 'alpha'", "exceeds 1e+12"]),
    ("alpha-minus-signs", set_link(1, "alpha", "-" * 100000 + "1"), ["link 1", "key 'alpha'", "100001 characters"]),
    ("alpha-many-nodes", set_link(1, "alpha", "+".join(["1"] * 40)),
     ["link 1", "key 'alpha'", "118 syntax nodes (at most 64)"]),
    ("alpha-deep", set_link(1, "alpha", "(" * 20 + "-(" * 17 + "pi" + ")" * 37),
     ["link 1", "key 'alpha'", "nested more than 16"]),
    ("alpha-power-tower", set_link(1, "alpha", "9**9**9"), ["link 1", "key 'alpha'", "exponent 3.8742e+08"]),
    ("alpha-big-power", set_link(1, "alpha", "2**100"), ["link 1", "key 'alpha'", "exponent 100 exceeds 16"]),
    ("alpha-big-product", set_link(1, "alpha", "1e6*1e6*10/1e12"), ["link 1", "key 'alpha'", "exceeds 1e+12"]),
    ("alpha-many-digits", set_link(1, "alpha", "((1+2**-16)**16)**16"), ["link 1", "key 'alpha'", "too many digits"]),
    ("alpha-400-digits", set_link(1, "alpha", "1" + "0" * 150), ["link 1", "key 'alpha'", "exceeds 1e+12"]),
    ("alpha-empty", set_link(1, "alpha", ""), ["link 1", "key 'alpha'", "empty string"]),
    ("alpha-blank", set_link(1, "alpha", "   "), ["link 1", "key 'alpha'", "empty string"]),
    ("alpha-imaginary", set_link(1, "alpha", "sqrt(-1)"), ["link 1", "key 'alpha'", "not a real number"]),
    ("alpha-zero-power", set_link(1, "alpha", "0**-1"), ["link 1", "key 'alpha'", "division by zero"]),
    ("alpha-too-large", set_link(1, "alpha", "40*pi"), ["link 1", "key 'alpha'", "between -100 and 100 rad"]),
    ("alpha-number-huge", set_link(1, "alpha", 1e5), ["link 1", "key 'alpha'", "between -100 and 100 rad"]),
    ("alpha-nan", set_link(1, "alpha", float("nan")), ["link 1", "key 'alpha'", "finite"]),
    ("alpha-inf", set_link(1, "alpha", float("inf")), ["link 1", "key 'alpha'", "finite"]),
    ("alpha-bool", set_link(1, "alpha", True), ["link 1", "key 'alpha'", "the boolean true"]),
    ("alpha-list", set_link(1, "alpha", ["pi/2"]), ["link 1", "key 'alpha'", "a list"]),
    ("theta-name", set_link(2, "theta", "x"), ["link 2", "key 'theta'", "only numbers, pi"]),
    ("theta-call", set_link(2, "theta", "cos(1)"), ["link 2", "key 'theta'", "only numbers, pi"]),
    ("mass-huge", set_link(1, "mass", 1e300), ["link 1", "key 'mass'", "<= 1e+06 kg"]),
    ("mass-400-digits", set_link(1, "mass", BIG), ["link 1", "key 'mass'", "integer of about 401 digits"]),
    ("mass-empty", set_link(1, "mass", ""), ["link 1", "key 'mass'", "an empty string"]),
    ("mass-list", set_link(1, "mass", [1.0]), ["link 1", "key 'mass'", "a list"]),
    ("mass-table", set_link(1, "mass", {"kg": 1.0}), ["link 1", "key 'mass'", "a table"]),
    ("mass-minus-inf", set_link(1, "mass", float("-inf")), ["link 1", "key 'mass'", "finite"]),
    ("com-number", set_link(1, "com", 5), ["link 1", "key 'com'", "list of 3 numbers", "the number 5"]),
    ("com-table", set_link(1, "com", {"x": 1.0}), ["link 1", "key 'com'", "a table"]),
    ("com-nan", set_link(1, "com", [0.0, 0.0, float("nan")]), ["link 1", "key 'com[2]'", "finite"]),
    ("com-huge", set_link(1, "com", [0.0, 0.0, 1e300]), ["link 1", "key 'com[2]'", "<= 1000 m"]),
    ("com-string", set_link(1, "com", [0.0, "a", 0.0]), ["link 1", "key 'com[1]'", "'a'"]),
    ("com-bool", set_link(1, "com", [True, 0.0, 0.0]), ["link 1", "key 'com[0]'", "boolean"]),
    ("inertia-number", set_link(1, "inertia", 5), ["link 1", "key 'inertia'", "6 numbers", "the number 5"]),
    ("inertia-string", set_link(1, "inertia", "diag"), ["link 1", "key 'inertia'", "'diag'"]),
    ("inertia-nan", set_link(1, "inertia", [float("nan"), 0.1, 0.1, 0.0, 0.0, 0.0]),
     ["link 1", "key 'inertia[0]'", "finite"]),
    ("inertia-huge", set_link(1, "inertia", [1e300, 1e300, 1e300, 0.0, 0.0, 0.0]),
     ["link 1", "key 'inertia[0]'", "<= 1e+06 kg m^2"]),
    ("inertia-3x3-short-row", set_link(1, "inertia", [[0.1, 0.0, 0.0], [0.0, 0.1], [0.0, 0.0, 0.1]]),
     ["link 1", "key 'inertia[1]'", "3 numbers", "2 elements"]),
    ("inertia-2-rows", set_link(1, "inertia", [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]),
     ["link 1", "key 'inertia'", "3x3", "2 elements"]),
    ("inertia-mixed-rows", set_link(1, "inertia", [[0.1, 0.0, 0.0], 0.1, 0.1]),
     ["link 1", "key 'inertia'", "3x3", "3 elements"]),
    ("inertia-3x3-nan", set_link(1, "inertia", [[0.1, 0.0, 0.0], [0.0, float("nan"), 0.0], [0.0, 0.0, 0.1]]),
     ["link 1", "key 'inertia[1][1]'", "finite"]),
    ("inertia-3x3-table-row", set_link(1, "inertia", [[0.1, 0.0, 0.0], {"a": 1}, [0.0, 0.0, 0.1]]),
     ["link 1", "key 'inertia'", "3x3"]),
    ("motor-inertia-negative", set_link(1, "motor_inertia", -1.0), ["link 1", "key 'motor_inertia'", ">= 0"]),
    ("motor-inertia-nan", set_link(1, "motor_inertia", float("nan")), ["link 1", "key 'motor_inertia'", "finite"]),
    ("motor-inertia-huge", set_link(1, "motor_inertia", 1e300), ["link 1", "key 'motor_inertia'", "<= 1e+06"]),
    ("gear-ratio-tiny", set_link(1, "gear_ratio", 1e-300), ["link 1", "key 'gear_ratio'", "magnitude >= 1e-06"]),
    ("gear-ratio-huge", set_link(1, "gear_ratio", -1e300), ["link 1", "key 'gear_ratio'", ">= -1e+06"]),
    ("gear-ratio-string", set_link(1, "gear_ratio", "100"), ["link 1", "key 'gear_ratio'", "'100'"]),
    ("gear-ratio-bool", set_link(1, "gear_ratio", True), ["link 1", "key 'gear_ratio'", "boolean"]),
    ("viscous-negative", set_link(2, "viscous", -0.1), ["link 2", "key 'viscous'", ">= 0"]),
    ("viscous-inf", set_link(2, "viscous", float("inf")), ["link 2", "key 'viscous'", "finite"]),
    ("coulomb-number", set_link(2, "coulomb", 5), ["link 2", "key 'coulomb'", "list of 2 numbers", "the number 5"]),
    ("coulomb-short", set_link(2, "coulomb", [0.1]), ["link 2", "key 'coulomb'", "2 numbers", "1 elements"]),
    ("coulomb-table", set_link(2, "coulomb", {"plus": 0.1}), ["link 2", "key 'coulomb'", "a table"]),
    ("coulomb-nan", set_link(2, "coulomb", [float("nan"), 0.0]), ["link 2", "key 'coulomb[0]'", "finite"]),
    ("coulomb-huge", set_link(2, "coulomb", [1e300, 0.0]), ["link 2", "key 'coulomb[0]'", "<= 1e+06"]),
    ("q-limits-number", set_link(2, "q_limits", 3.0), ["link 2", "key 'q_limits'", "list of 2", "the number 3.0"]),
    ("q-limits-short", set_link(2, "q_limits", [1.0]), ["link 2", "key 'q_limits'", "1 elements"]),
    ("q-limits-equal", set_link(2, "q_limits", [1.0, 1.0]), ["link 2", "key 'q_limits'", "lower < upper"]),
    ("q-limits-nan", set_link(2, "q_limits", [float("nan"), 1.0]), ["link 2", "key 'q_limits[0]'", "finite"]),
    ("q-limits-huge", set_link(2, "q_limits", [-1e300, 1e300]), ["link 2", "key 'q_limits[0]'", ">= -1000"]),
    ("q-limits-string", set_link(2, "q_limits", "all"), ["link 2", "key 'q_limits'", "'all'"]),
    ("qd-max-zero", set_link(2, "qd_max", 0.0), ["link 2", "key 'qd_max'", "> 0", "got 0"]),
    ("qd-max-negative", set_link(2, "qd_max", -1.0), ["link 2", "key 'qd_max'", "> 0"]),
    ("qd-max-nan", set_link(2, "qd_max", float("nan")), ["link 2", "key 'qd_max'", "finite"]),
    ("qd-max-huge", set_link(2, "qd_max", 1e300), ["link 2", "key 'qd_max'", "<= 1e+06"]),
    ("qd-max-string", set_link(2, "qd_max", "fast"), ["link 2", "key 'qd_max'", "'fast'"]),
    ("tau-max-negative", set_link(1, "tau_max", -5.0), ["link 1", "key 'tau_max'", "> 0"]),
    ("tau-max-inf", set_link(1, "tau_max", float("inf")), ["link 1", "key 'tau_max'", "finite"]),
    ("tau-max-huge", set_link(1, "tau_max", 1e300), ["link 1", "key 'tau_max'", "<= 1e+09"]),
    ("tau-max-bool", set_link(1, "tau_max", True), ["link 1", "key 'tau_max'", "boolean"]),
]


#: A guard against a hang (an absurd value evaluated before it is checked: 9**9**9 would never finish), not a
#: measure of speed: a refusal takes milliseconds.
HANG_GUARD = 120.0


def refusal(path) -> str:
    """The message of the `DescriptionError` that `load_robot` raises for ``path``.

    The file is read in a thread of its own so that a parser that hangs fails the test after `HANG_GUARD`
    seconds instead of holding the test run.
    """
    outcome = []

    def read():
        try:
            load_robot(path)
        except BaseException as exc:  # noqa: BLE001  (the outcome, whatever it is, is judged below)
            outcome.append(exc)
        else:
            outcome.append(None)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(HANG_GUARD)
    assert outcome, f"load_robot({path}) had not returned after {HANG_GUARD:g} s: a bad value must be refused " \
                    "before it is evaluated"
    assert isinstance(outcome[0], DescriptionError), f"expected a DescriptionError, got {outcome[0]!r}"
    return str(outcome[0])


@pytest.mark.parametrize("change,fragments", [e[1:] for e in EDGES], ids=[e[0] for e in EDGES])
def test_absurd_value_is_a_description_error_naming_file_link_and_key(tmp_path, change, fragments):
    path = write(tmp_path, variant(change))
    message = refusal(path)
    assert message.startswith(str(path) + ": "), message
    assert "\n" not in message and len(message) < 400, message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"


def test_the_base_file_of_the_table_is_valid(tmp_path):
    """The table's cases fail because of their change, not because the base is bad."""
    robot = load_robot(write(tmp_path, BASE))
    assert robot.n == 2


def test_sane_values_at_the_limits_are_accepted(tmp_path):
    def change(d):
        d["links"][0].update(alpha="-3*pi/4 + sqrt(2)**2 - 2", mass=1e6, tau_max=1e9, gear_ratio=-1e-6)
        d["links"][1].update(theta="(1/2)**16*pi", q_limits=[-1000.0, 1000.0])
        d["tool"]["rpy"] = ["2**-3", "pi**2/10", 0]
    robot = load_robot(write(tmp_path, variant(change)))
    assert float(robot.links[0].alpha) == pytest.approx(-3 * np.pi / 4)
    assert float(robot.links[1].theta) == pytest.approx(np.pi / 65536)
    assert [float(v) for v in robot.tool.rpy] == pytest.approx([0.125, np.pi**2 / 10, 0.0])


def test_integer_beyond_pythons_string_limit_is_refused_as_toml():
    with pytest.raises(DescriptionError, match=r"robot.toml: not valid TOML: .*4300 digits"):
        parse_robot("name = 1" + "0" * 5000 + "\n", "robot.toml")


def test_deeply_nested_toml_arrays_are_refused():
    with pytest.raises(DescriptionError, match="robot.toml: not valid TOML: .*nested too deeply"):
        parse_robot("x = " + "[" * 100000, "robot.toml")


def test_oversized_file_is_refused(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(to_toml(BASE) + "# " + "x" * (1 << 20) + "\n")
    with pytest.raises(DescriptionError, match=r"big.toml: expected a robot file of at most 1024 kB"):
        load_robot(path)


# -- the CLI ------------------------------------------------------------------------------------------------------

def test_cli_out_is_a_file_exits_2_before_deriving(tmp_path, capsys):
    robot = write(tmp_path, BASE)
    out = tmp_path / "out.txt"
    out.write_text("keep")
    assert derive_main([str(robot), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: --out ") and "it is a file" in err, err
    assert "arm: kinematics" not in err and out.read_text() == "keep"


def test_cli_out_under_a_file_exits_2(tmp_path, capsys):
    (tmp_path / "f").write_text("")
    assert derive_main([str(write(tmp_path, BASE)), "--out", str(tmp_path / "f" / "out")]) == 2
    assert "is a file" in capsys.readouterr().err


def test_cli_file_where_the_robot_folder_goes_exits_2_and_is_kept(tmp_path, capsys):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "arm").write_text("mine")
    assert derive_main([str(write(tmp_path, BASE)), "--out", str(tmp_path / "out")]) == 2
    assert f"--out {tmp_path / 'out' / 'arm'}: expected a folder, but it is a file" in capsys.readouterr().err
    assert (tmp_path / "out" / "arm").read_text() == "mine"


def test_cli_out_not_writable_exits_2(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    if os.access(locked, os.W_OK):  # root writes anywhere: refuse as the system does for an ordinary user
        import tempfile

        real = tempfile.mkdtemp

        def mkdtemp(*args, dir=None, **kw):
            if dir is not None and os.fspath(dir) == os.fspath(locked):
                raise PermissionError(13, "Permission denied")
            return real(*args, dir=dir, **kw)

        monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    try:
        assert derive_main([str(write(tmp_path, BASE)), "--out", str(locked / "out")]) == 2
    finally:
        locked.chmod(0o700)
    err = capsys.readouterr().err
    assert err == f"error: --out {locked / 'out'}: not writable, {locked} cannot be written into " \
                  "(Permission denied)\n", err


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_cli_robot_file_missing_or_a_directory_exits_2(tmp_path, capsys, kind):
    robot = tmp_path / "robot.toml"
    if kind == "directory":
        robot.mkdir()
    assert derive_main([str(robot), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {robot}: cannot read the robot file"), err
    assert ("Is a directory" if kind == "directory" else "No such file") in err
    assert not (tmp_path / "out").exists()


PENDULUM = {
    "name": "pend", "convention": "standard",
    "links": [{"joint": "revolute", "a": 0.5, "alpha": 0.0, "d": 0.0, "theta": 0.0, "mass": 1.0,
               "com": [-0.25, 0.0, 0.0], "inertia": [0.001, 0.02, 0.02, 0.0, 0.0, 0.0]}],
}


def test_cli_output_has_the_users_umask_permissions(tmp_path, capsys):
    robot = write(tmp_path, PENDULUM)
    old = os.umask(0o022)
    try:
        assert derive_main([str(robot), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    finally:
        os.umask(old)
    folder = tmp_path / "out" / "pend"
    assert folder.stat().st_mode & 0o777 == 0o755
    for path in folder.rglob("*"):
        assert path.stat().st_mode & 0o777 == (0o755 if path.is_dir() else 0o644), path
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["pend"], "no temporary folder left"


def test_cli_unexpected_failure_exits_1_in_one_line_and_keeps_the_previous_output(tmp_path, capsys, monkeypatch):
    import derive.__main__ as cli

    robot = write(tmp_path, PENDULUM)
    previous = tmp_path / "out" / "pend"
    previous.mkdir(parents=True)
    (previous / "marker").write_text("old")
    (previous / "manifest.json").write_text("{}")  # an earlier derive output, which derive may replace

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli, "emit_latex", broken)
    assert derive_main([str(robot), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err == "error: derivation failed: OSError: [Errno 28] No space left on device\n"
    assert (previous / "marker").read_text() == "old"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["pend"]


@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_cli_interrupted_exits_without_traceback_and_leaves_the_previous_output(tmp_path, signum, code):
    out = tmp_path / "out"
    previous = out / "puma560"
    previous.mkdir(parents=True)
    (previous / "marker").write_text("old")
    (previous / "manifest.json").write_text("{}")  # an earlier derive output, which derive may replace
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # SIGINT as in a terminal: a shell that starts the tests in the background makes children ignore it
    proc = subprocess.Popen([sys.executable, "-m", "derive", str(ROBOTS / "puma560.toml"), "--out", str(out)],
                            cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = []
    try:
        for line in proc.stderr:
            seen.append(line)
            if line.startswith("puma560: recursive algorithms"):
                break
        proc.send_signal(signum)
        rest = proc.stderr.read()
        assert proc.wait(timeout=60) == code, "".join(seen) + rest
    finally:
        proc.kill()
        proc.wait()
    assert rest.strip().splitlines()[-1] == "interrupted", rest
    assert "Traceback" not in rest
    assert sorted(p.name for p in out.iterdir()) == ["puma560"], "no temporary folder left"
    assert sorted(p.name for p in previous.iterdir()) == ["manifest.json", "marker"]


# -- progress -----------------------------------------------------------------------------------------------------

def test_stage_log_prints_steps_at_most_once_per_interval():
    now = [0.0]
    lines = []
    log = StageLog("arm", lines.append, interval=1.0, clock=lambda: now[0])
    for t, args in [(0.1, ("mass matrix",)), (0.5, ("mass matrix", (1, 5))), (1.2, ("mass matrix", (2, 5))),
                    (1.3, ("mass matrix", (3, 5))), (1.4, ("Coriolis matrix",)), (3.0, ("Coriolis matrix", (1, 2)))]:
        now[0] = t
        log(args[0], *args[1:])
    assert lines == ["arm: mass matrix (0.1 s)", "arm: mass matrix 2/5 (1.2 s)", "arm: Coriolis matrix (1.4 s)",
                     "arm: Coriolis matrix 1/2 (3.0 s)"]


def test_derive_dynamics_reports_every_step_of_the_long_stages():
    calls = []
    derive_dynamics(load_robot(ROBOTS / "planar2r.toml"), progress=lambda m, step=None: calls.append((m, step)))
    recursive = [s for m, s in calls if m == "recursive algorithms" and s]
    mass = [s for m, s in calls if m == "mass matrix" and s]
    coriolis = [s for m, s in calls if m == "Coriolis matrix" and s]
    # one pass per joint velocity differentiates the velocity terms for the recursive Coriolis matrix
    assert recursive == [(1, 2), (2, 2)]
    # the closed form: 2 links, then the 3 entries of the upper triangle; while an entry is reduced its
    # predecessor's step repeats
    assert sorted(set(mass)) == [(k, 5) for k in range(1, 6)] and mass == sorted(mass) and mass[-1] == (5, 5)
    assert coriolis == [(1, 2), (2, 2)]
    assert [m for m, s in calls if s is None] == ["friction", "recursive algorithms", "regressor", "kinematics",
                                                  "mass matrix", "Coriolis matrix", "gravity"]


def test_quiet_silences_progress(tmp_path, capsys):
    assert derive_main([str(write(tmp_path, PENDULUM)), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


# -- robots that derive but would break later ---------------------------------------------------------------------

def three_links(changes=None):
    """A 3R arm (shoulder, elbow, wrist roll) with general values; ``changes`` maps link index to updates."""
    data = {
        "name": "arm3", "convention": "standard",
        "links": [
            {"joint": "revolute", "a": 0.05, "alpha": "pi/2", "d": 0.3, "theta": 0.0, "mass": 2.0,
             "com": [0.01, -0.1, 0.02], "inertia": [0.02, 0.01, 0.02, 0.001, 0.0, 0.0]},
            {"joint": "revolute", "a": 0.4, "alpha": 0.0, "d": 0.0, "theta": 0.1, "mass": 1.5,
             "com": [-0.2, 0.01, 0.0], "inertia": [0.002, 0.03, 0.03, 0.0, 0.0, 0.001]},
            {"joint": "revolute", "a": 0.0, "alpha": "-pi/2", "d": 0.1, "theta": 0.0, "mass": 0.5,
             "com": [0.0, 0.02, 0.03], "inertia": [0.001, 0.001, 0.0005, 0.0, 0.0, 0.0]},
        ],
    }
    for i, update in (changes or {}).items():
        data["links"][i - 1].update(update)
    return data


def model_of(data):
    return derive_dynamics(parse_robot(to_toml(data), "arm3.toml"))


def test_regular_robot_has_no_mass_matrix_warning():
    assert mass_matrix_warnings(model_of(three_links())) == []


def test_all_masses_zero_names_every_joint():
    massless = {"mass": 0.0, "inertia": [0.0] * 6}
    warnings = mass_matrix_warnings(model_of(three_links({1: massless, 2: massless, 3: massless})))
    assert warnings == ["mass matrix is singular at a random configuration: joints 1, 2, 3 have no inertia "
                        "about their axes; forward_dynamics will fail"]


def test_wrist_without_inertia_about_its_axis_is_named():
    """Link 3 as in the Toolbox's UR models: mass on the joint axis, no inertia about it.

    Joint 3 turns about z of frame 2, which is the y axis of frame 3 (alpha3 = -pi/2, a3 = 0).
    """
    wrist = {"com": [0.0, 0.03, 0.0], "inertia": [0.001, 0.0, 0.001, 0.0, 0.0, 0.0]}
    model = model_of(three_links({3: wrist}))
    M = numeric_mass_matrix(model, random_configuration(model))
    # the independent fact the warning rests on: row and column 3 of M vanish
    assert np.max(np.abs(M[2])) < 1e-14 and np.linalg.eigvalsh(M)[-1] > 1e-2
    assert mass_matrix_warnings(model) == ["mass matrix is singular at a random configuration: joint 3 has no "
                                           "inertia about its axis; forward_dynamics will fail"]


def test_motor_inertia_makes_the_wrist_regular():
    wrist = {"com": [0.0, 0.03, 0.0], "inertia": [0.001, 0.0, 0.001, 0.0, 0.0, 0.0], "motor_inertia": 1e-5,
             "gear_ratio": 50.0}
    assert mass_matrix_warnings(model_of(three_links({3: wrist}))) == []


def test_prismatic_joint_moving_nothing_is_named():
    data = three_links({3: {"joint": "prismatic", "mass": 0.0, "inertia": [0.0] * 6, "q_limits": [0.0, 0.2]}})
    assert mass_matrix_warnings(model_of(data)) == ["mass matrix is singular at a random configuration: joint 3 "
                                                    "has no mass to move along its axis; forward_dynamics will fail"]


def test_singular_robot_derives_with_the_warning_printed_and_in_the_manifest(tmp_path, capsys):
    import json

    robot = write(tmp_path, variant(lambda d: d["links"][1].update(mass=0.0, inertia=[0.0] * 6)), "zero.toml")
    assert derive_main([str(robot), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    expected = ("mass matrix is singular at a random configuration: joint 2 has no inertia about its axis; "
                "forward_dynamics will fail")
    assert f"warning: {robot}: {expected}\n" in err
    manifest = json.loads((tmp_path / "out" / "arm" / "manifest.json").read_text())
    assert manifest["warnings"] == [f"zero.toml: {expected}"]


def test_cli_folder_not_written_by_derive_is_not_replaced(tmp_path, capsys):
    (tmp_path / "out" / "arm").mkdir(parents=True)
    (tmp_path / "out" / "arm" / "thesis.txt").write_text("mine")
    assert derive_main([str(write(tmp_path, BASE)), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "was not written by python -m derive (no manifest.json)" in err and err.count("\n") == 1, err
    assert (tmp_path / "out" / "arm" / "thesis.txt").read_text() == "mine"


@pytest.mark.skipif(not pathlib.Path("/proc/self").is_dir(), reason="needs /proc")
def test_cli_out_the_system_refuses_exits_2_before_deriving(tmp_path, capsys):
    # /proc passes every permission check for root, but nothing can be created in it
    assert derive_main([str(write(tmp_path, BASE)), "--out", "/proc/rrr_sym_out"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out /proc/rrr_sym_out: not writable") and "arm: kinematics" not in err, err


def test_cli_empty_out_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:  # argparse refuses it, with the usage
        derive_main([str(write(tmp_path, BASE)), "--out", ""])
    assert exit_.value.code == 2
    assert "--out: expected a folder path, got an empty string" in capsys.readouterr().err


# -- the closed form only where it is cheap; signals a library swallows ----------------------------------------

def general_arm(n):
    """An n-joint arm with general twists, offsets, full inertia tensors and one prismatic joint."""
    rng = np.random.default_rng(n)
    links = []
    for i in range(n):
        links.append({"joint": "prismatic" if i == 2 else "revolute", "a": 0.1 + 0.05 * i,
                      "alpha": [0.4, "pi/2", -0.7, 0.3, 1.1][i % 5], "d": 0.05 * (i + 1), "theta": 0.1 * i,
                      "mass": 1.0 + i, "com": [float(x) for x in rng.uniform(-0.05, 0.05, 3)],
                      "inertia": [0.02, 0.021, 0.019, 0.001, -0.0005, 0.0007]})
    return parse_robot(to_toml({"name": f"general{n}", "convention": "standard", "links": links}), "general.toml")


@pytest.mark.slow
def test_the_closed_form_is_built_where_it_is_cheap_and_left_out_where_reducing_it_would_take_minutes():
    from derive.lagrange import LAGRANGE_MAX_JOINTS

    for name in ("planar2r", "rrr", "scara"):  # the bundled small arms keep it
        assert derive_dynamics(load_robot(ROBOTS / f"{name}.toml")).M is not None
    stages = []
    model = derive_dynamics(general_arm(4), progress=lambda message, step=None: stages.append((message, step)))
    assert model.M is None and model.recursive.M
    # some 1000 terms before reduction, which would take minutes: no entry of the mass matrix is reduced (its
    # steps beyond the 4 links' contributions) and no later stage of the closed form is entered
    assert [step for message, step in stages if message == "mass matrix" and step and step[0] > 4] == []
    assert not {"Coriolis matrix", "gravity"} & {message for message, _ in stages}, stages
    assert derive_dynamics(general_arm(LAGRANGE_MAX_JOINTS + 1)).M is None


@pytest.mark.parametrize("signum,exception", [(signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, SystemExit)])
def test_a_signal_a_library_swallowed_is_raised_again_at_the_next_stage(signum, exception):
    """CasADi's SWIG conversions can swallow the KeyboardInterrupt a signal raises; the next stage raises it again."""
    from rrr_sym._core.signals import recorded

    lines = []
    before = signal.getsignal(signal.SIGINT)
    with recorded() as interrupts:
        log = StageLog("arm", lines.append, check=interrupts.check)
        log("mass matrix")
        try:
            os.kill(os.getpid(), signum)
            time.sleep(1)  # the handler raises here
        except (KeyboardInterrupt, SystemExit):
            pass  # what a library that clears exceptions does
        with pytest.raises(exception) as caught:
            log("CasADi functions")
    assert lines == ["arm: mass matrix (0.0 s)"]
    if exception is SystemExit:
        assert caught.value.code == 143
    assert signal.getsignal(signal.SIGINT) is before  # restored on leaving
