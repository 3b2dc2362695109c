"""Robot files: valid ones load, bad ones fail with a message naming file, link, key and expectation."""
from __future__ import annotations

import pytest

from derive.__main__ import main as derive_main
from derive.description import DescriptionError, load_robot, parse_angle
from references import ROBOTS
from references.robot_files import BASE, del_link, set_link, set_top, variant, write


# (id, change, expected fragments of the message besides the file name)
BAD = [
    ("unknown-top-key", set_top("colour", "red"), ["unknown key 'colour'"]),
    ("missing-name", lambda d: d.pop("name"), ["missing key 'name'"]),
    ("bad-name", set_top("name", "2arm"), ["key 'name'", "[a-z][a-z0-9_]*", "'2arm'"]),
    ("unknown-convention", set_top("convention", "craig"), ["key 'convention'", "standard, modified", "'craig'"]),
    ("gravity-length", set_top("gravity", [0.0, -9.81]), ["key 'gravity'", "3 numbers", "2 elements"]),
    ("empty-links", set_top("links", []), ["key 'links'", "at least one"]),
    ("unknown-link-key", set_link(2, "colour", "red"), ["link 2", "unknown key 'colour'"]),
    ("missing-link-key", del_link(1, "mass"), ["link 1", "missing key 'mass'"]),
    ("unknown-joint", set_link(2, "joint", "spherical"), ["link 2", "key 'joint'", "revolute, prismatic", "'spherical'"]),
    ("negative-mass", set_link(2, "mass", -1.0), ["link 2", "key 'mass'", ">= 0", "got -1"]),
    ("mass-string", set_link(1, "mass", "heavy"), ["link 1", "key 'mass'", "expected a number", "'heavy'"]),
    ("mass-bool", set_link(1, "mass", True), ["link 1", "key 'mass'", "expected a number", "boolean"]),
    ("nan-mass", set_link(1, "mass", float("nan")), ["link 1", "key 'mass'", "finite"]),
    ("inf-d", set_link(2, "d", float("inf")), ["link 2", "key 'd'", "finite"]),
    ("com-length", set_link(1, "com", [0.0, 0.1]), ["link 1", "key 'com'", "3 numbers", "2 elements"]),
    ("inertia-length", set_link(2, "inertia", [0.1, 0.1, 0.1]), ["link 2", "key 'inertia'", "6 numbers"]),
    ("inertia-not-symmetric", set_link(2, "inertia", [[0.1, 0.01, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]]),
     ["link 2", "key 'inertia'", "symmetric"]),
    ("inertia-not-psd", set_link(1, "inertia", [0.01, 0.01, 0.01, 0.05, 0.0, 0.0]),
     ["link 1", "key 'inertia'", "positive-semidefinite"]),
    ("inertia-negative", set_link(1, "inertia", [-0.01, 0.01, 0.01, 0.0, 0.0, 0.0]),
     ["link 1", "key 'inertia'", "positive-semidefinite"]),
    ("bad-angle-expression", set_link(1, "alpha", "pi/"), ["link 1", "key 'alpha'", "angle expression"]),
    ("angle-with-name", set_link(1, "alpha", "__import__('os')"), ["link 1", "key 'alpha'", "only numbers, pi"]),
    ("angle-division-by-zero", set_link(2, "theta", "pi/0"), ["link 2", "key 'theta'", "division by zero"]),
    ("a-as-string", set_link(2, "a", "0.3"), ["link 2", "key 'a'", "expected a number"]),
    ("gear-ratio-zero", set_link(1, "gear_ratio", 0.0), ["link 1", "key 'gear_ratio'", "non-zero"]),
    ("coulomb-signs", set_link(1, "coulomb", [-0.1, 0.1]), ["link 1", "key 'coulomb'", "Tc+ >= 0"]),
    ("q-limits-order", set_link(2, "q_limits", [1.0, -1.0]), ["link 2", "key 'q_limits'", "lower < upper"]),
    ("tau-max-zero", set_link(2, "tau_max", 0.0), ["link 2", "key 'tau_max'", "> 0", "got 0"]),
    ("tool-unknown-key", lambda d: d["tool"].update(mass=1.0), ["tool", "unknown key 'mass'"]),
    ("tool-negative-payload", lambda d: d["tool"].update(payload=-0.5), ["tool", "key 'payload'", ">= 0"]),
]


@pytest.mark.parametrize("change,fragments", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_file_names_file_link_key_and_expectation(tmp_path, change, fragments):
    path = write(tmp_path, variant(change))
    with pytest.raises(DescriptionError) as info:
        load_robot(path)
    message = str(info.value)
    assert message.startswith(str(path) + ": "), message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"


def test_not_toml(tmp_path):
    path = write(tmp_path, "name = \n")
    with pytest.raises(DescriptionError, match="not valid TOML"):
        load_robot(path)


def test_missing_file(tmp_path):
    with pytest.raises(DescriptionError, match="cannot read the robot file"):
        load_robot(tmp_path / "absent.toml")


def test_at_least_fifteen_bad_files():
    assert len(BAD) >= 15


def test_cli_bad_file_exits_2_without_traceback_and_writes_nothing(tmp_path, capsys):
    good = write(tmp_path, BASE, "good.toml")
    bad = write(tmp_path, variant(set_link(2, "mass", -1.0)), "bad.toml")
    out = tmp_path / "out"
    assert derive_main([str(good), str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.startswith("error: ") and "bad.toml: link 2: key 'mass'" in err
    assert not out.exists(), "a failed run must write nothing"


def test_cli_duplicate_names(tmp_path, capsys):
    a = write(tmp_path, BASE, "a.toml")
    b = write(tmp_path, BASE, "b.toml")
    assert derive_main([str(a), str(b), "--out", str(tmp_path / "out")]) == 2
    assert "'arm'" in capsys.readouterr().err


def test_seed_arm_file():
    robot = load_robot(ROBOTS / "rrr.toml")
    assert robot.name == "rrr" and robot.n == 3 and robot.convention == "standard"
    assert [link.a for link in robot.links] == [0, parse_angle("3/10"), parse_angle("1/5")]
    assert robot.links[0].alpha == parse_angle("pi/2")
    assert robot.warnings == ()


def test_puma_inertia_warns_but_loads():
    robot = load_robot(ROBOTS / "puma560.toml")
    assert robot.n == 6
    assert any("link 1" in w and "triangle inequality" in w for w in robot.warnings)


def test_exact_angles():
    import sympy

    assert parse_angle("pi/2") == sympy.pi / 2
    assert parse_angle("-3*pi/4") == -3 * sympy.pi / 4
    assert parse_angle("0.5") == sympy.Rational(1, 2)
    assert sympy.cos(parse_angle("pi/2")) == 0


def test_python_m_derive_reports_bad_file_without_traceback(tmp_path):
    import subprocess
    import sys

    from references import ROOT

    bad = write(tmp_path, variant(set_link(1, "alpha", "pi/")), "bad.toml")
    result = subprocess.run([sys.executable, "-m", "derive", str(bad), "--out", str(tmp_path / "out")],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "bad.toml: link 1: key 'alpha'" in result.stderr
    assert not (tmp_path / "out").exists()
