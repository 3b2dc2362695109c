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


# -- angles: radians, or a string with a unit; a bare angle beyond a turn is warned about -----------------------

@pytest.mark.parametrize("change,key,shown", [
    (set_link(1, "alpha", 90), "key 'alpha'", "90"),
    (set_link(2, "theta", -20.0), "key 'theta'", "-20.0"),
    (set_link(2, "alpha", "4*pi"), "key 'alpha'", "4*pi"),
    (lambda d: d["tool"].update(rpy=[0.0, 0.0, 45]), "tool: key 'rpy[2]'", "45"),
    (set_link(1, "q_limits", [-170, 170]), "key 'q_limits[0]'", "-170"),
])
def test_an_angle_without_unit_beyond_a_turn_warns(tmp_path, change, key, shown):
    path = write(tmp_path, variant(change))
    robot = load_robot(path)
    warning = robot.warnings[0]  # q_limits: one per end
    assert len(robot.warnings) == (2 if "q_limits" in key else 1)
    assert warning.startswith(f"{path}: ") and key in warning, warning
    assert f"{shown} has no unit and is beyond one turn" in warning
    assert f'write "{shown} deg" if it is in degrees' in warning and "rad" in warning


@pytest.mark.parametrize("change", [
    set_link(1, "alpha", "90 deg"), set_link(1, "alpha", 6.2832), set_link(1, "alpha", -6.2832),
    set_link(2, "theta", "720 deg"), set_link(2, "alpha", "4*pi rad"), set_link(1, "q_limits", ["-2 * pi rad", 6.0]),
    lambda d: d["links"][1].update(joint="prismatic", q_limits=[0.0, 50.0]),  # metres, not an angle
])
def test_an_angle_with_a_unit_or_within_a_turn_does_not_warn(tmp_path, change):
    warnings = load_robot(write(tmp_path, variant(change))).warnings
    assert not [w for w in warnings if "beyond one turn" in w], warnings


def test_angles_in_degrees_are_exact(tmp_path):
    import math

    import sympy

    assert parse_angle("90 deg") == sympy.pi / 2 and parse_angle("90deg") == sympy.pi / 2
    assert parse_angle("-22.5 deg") == -sympy.pi / 8 and parse_angle("pi/2 rad") == sympy.pi / 2
    assert parse_angle("1.57 rad") == sympy.Rational(157, 100)
    assert sympy.cos(parse_angle("90 deg")) == 0 and sympy.sin(parse_angle("180 deg")) == 0
    data = variant(lambda d: (d["links"][0].update(alpha="90 deg", q_limits=["-170 deg", "170 deg"]),
                              d["tool"].update(rpy=["0 deg", "-90 deg", 0.0])))
    robot = load_robot(write(tmp_path, data))
    assert robot.links[0].alpha == sympy.pi / 2 and robot.tool.rpy[1] == -sympy.pi / 2
    assert robot.links[0].q_limits == (math.radians(-170), math.radians(170))
    assert robot.warnings == ()


@pytest.mark.parametrize("change,fragments", [
    (set_link(1, "alpha", "90 degrees"), ["link 1", "key 'alpha'", "cannot parse '90 degrees'", "deg or rad"]),
    (set_link(1, "alpha", 180), ["link 1", "key 'alpha'", "between -100 and 100 rad, got 180", 'write "180 deg"']),
    (set_link(1, "alpha", "deg"), ["link 1", "key 'alpha'", "the unit 'deg' without a value"]),
    (set_link(2, "theta", "9000 deg"), ["link 2", "key 'theta'", "between -100 and 100 rad", "'9000 deg' = 157.08"]),
    (set_link(1, "q_limits", ["-90 deg", "-100 deg"]), ["link 1", "key 'q_limits'", "lower < upper"]),
    (lambda d: d["links"][1].update(joint="prismatic", q_limits=["0 deg", 0.1]),
     ["link 2", "key 'q_limits[0]'", "expected a number"]),
    (set_link(1, "alpha", "nan deg"), ["link 1", "key 'alpha'", "only numbers, pi"]),
    (set_link(1, "alpha", "1e300 deg"), ["link 1", "key 'alpha'", "exceeds 1e+12"]),
    (set_link(1, "alpha", [90, "deg"]), ["link 1", "key 'alpha'", "expected a number (radians) or an angle string"]),
])
def test_bad_angles_with_units_are_refused(tmp_path, change, fragments):
    path = write(tmp_path, variant(change))
    with pytest.raises(DescriptionError) as info:
        load_robot(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"


def test_python_m_derive_prints_the_degrees_warning(tmp_path, capsys):
    """The warning goes where the robot file's warnings go: a `warning:` line of `python -m derive` (also with
    --quiet), and the manifest's warnings."""
    import json

    path = write(tmp_path, variant(set_link(1, "alpha", 90)), "deg.toml")
    assert derive_main([str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    err = capsys.readouterr()
    lines = [line for line in (err.out + err.err).splitlines() if "beyond one turn" in line]
    assert len(lines) == 1 and lines[0].startswith("warning: ") and "deg.toml: link 1: key 'alpha'" in lines[0]
    manifest = json.loads((tmp_path / "out" / "arm" / "manifest.json").read_text())
    assert any("beyond one turn" in w for w in manifest["warnings"])


@pytest.mark.slow
def test_a_robot_in_degrees_derives_as_the_one_in_radians(tmp_path):
    """rrr.toml with its twist written "90 deg" derives the same equations, symbol for symbol, as the bundled
    rrr (written "pi/2"), and the same numbers as rrr with the twist in decimal radians."""
    import json
    import subprocess
    import sys

    import numpy as np

    import rrr_sym
    from references import GENERATED, ROBOTS, ROOT

    text = (ROBOTS / "rrr.toml").read_text()
    assert text.count('alpha = "pi/2"') == 1
    folders = {}
    for label, alpha in (("deg", '"90 deg"'), ("decimal", "1.5707963267948966")):
        (tmp_path / label).mkdir()
        path = tmp_path / label / "rrr.toml"
        path.write_text(text.replace('alpha = "pi/2"', f"alpha = {alpha}"))
        result = subprocess.run([sys.executable, "-m", "derive", str(path), "--out", str(tmp_path / label / "out"),
                                 "--quiet"], capture_output=True, text=True, cwd=ROOT)
        assert result.returncode == 0 and "warning" not in result.stdout + result.stderr, result.stderr
        folders[label] = tmp_path / label / "out" / "rrr"

    def without_hash(folder, name):
        return [line for line in (folder / name).read_text().splitlines() if "sha256" not in line]

    for name in ("equations.md", "equations.tex", "equations_numeric.md", "rrr.c"):
        assert without_hash(folders["deg"], name) == without_hash(GENERATED / "rrr", name), name
    # the decimal twist is not pi/2 exactly: cos(alpha) is a tiny number, not 0, and its terms stay
    assert without_hash(folders["decimal"], "equations.md") != without_hash(GENERATED / "rrr", "equations.md")
    joints = [json.loads((folders[k] / "manifest.json").read_text())["joints"] for k in folders]
    assert joints[0] == joints[1] == json.loads((GENERATED / "rrr" / "manifest.json").read_text())["joints"]
    rng = np.random.default_rng(24)
    q, qd, qdd = (rng.uniform(-2, 2, (50, 3)) for _ in range(3))
    models = [rrr_sym.load(folders["deg"], backend="casadi"), rrr_sym.load(folders["decimal"], backend="casadi")]
    for method, args in (("mass_matrix", (q,)), ("inverse_dynamics", (q, qd, qdd)), ("tool_pose", (q,))):
        a, b = (getattr(m, method)(*args) for m in models)
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), method
