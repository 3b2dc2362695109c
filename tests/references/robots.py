"""The robots of the tests: the bundled robot files' folders, and every robot file the tests write themselves.

A robot the tests need beyond the bundled ones is a TOML string here, named
after what it is for, so that a test file takes it from one place (as PyDy's
``tests/models.py`` does for its test systems); the closed forms a test
checks it against stay in that test.  `read_robot` reads a robot file with
tomllib, not with the project's parser.
"""
from __future__ import annotations

import math
import pathlib
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "derive" / "robots"
GENERATED = ROOT / "generated"

#: A 3-joint arm in Craig's convention with a prismatic joint, angle offsets, off-diagonal inertias, motor
#: inertia, friction, a tool offset with a payload and a tilted gravity: general values that hide no term.
MODIFIED_RPR = """
name = "mdh_rpr"
convention = "modified"
gravity = [0.3, -0.2, -9.81]
[[links]]
joint = "revolute"
a = 0.0
alpha = 0.0
d = 0.25
theta = 0.1
mass = 2.0
com = [0.01, 0.02, -0.1]
inertia = [0.02, 0.025, 0.01, 0.001, -0.002, 0.0015]
motor_inertia = 1e-4
gear_ratio = 50.0
[[links]]
joint = "prismatic"
a = 0.1
alpha = "-pi/2"
d = 0.05
theta = "pi/6"
mass = 1.2
com = [0.0, 0.03, -0.15]
inertia = [0.012, 0.011, 0.003, 0.0, 0.0005, 0.0]
viscous = 2.0
coulomb = [1.5, -1.0]
[[links]]
joint = "revolute"
a = 0.05
alpha = "pi/3"
d = 0.0
theta = 0.0
mass = 0.7
com = [0.04, 0.0, 0.02]
inertia = [0.002, 0.003, 0.0025, 0.0002, 0.0, -0.0001]
[tool]
xyz = [0.1, 0.02, 0.03]
rpy = [0.2, -0.1, 0.3]
payload = 0.4
"""


#: A pendulum: one revolute link of length 0.5 m, 2 kg at 0.25 m from the joint, Izz = 0.05 kg m^2 about its
#: centre of mass, swinging in the vertical x-y plane (gravity -y), motor inertia 0.01 behind a gear of 3.
PENDULUM = """
name = "pendulum"
convention = "standard"
gravity = [0.0, -9.81, 0.0]
description = "one-link pendulum for the n = 1 tests"

[[links]]
joint = "revolute"
a = 0.5
alpha = 0.0
d = 0.0
theta = 0.0
mass = 2.0
com = [-0.25, 0.0, 0.0]
inertia = [0.01, 0.05, 0.05, 0.0, 0.0, 0.0]
motor_inertia = 0.01
gear_ratio = 3.0
tau_max = 20.0
"""

#: A light pendulum (1 kg at 0.25 m, Izz = 0.02 kg m^2, no motor) in the vertical x-y plane, whose optimal PD
#: gains the tuning tests know in closed form.
LIGHT_PENDULUM = """\
name = "pendulum"
convention = "standard"
gravity = [0.0, -9.81, 0.0]
description = "one revolute link in the vertical x-y plane"

[[links]]
joint = "revolute"
a = 0.5
alpha = 0.0
d = 0.0
theta = 0.0
mass = 1.0
com = [-0.25, 0.0, 0.0]
inertia = [0.001, 0.02, 0.02, 0.0, 0.0, 0.0]
tau_max = 1000.0
"""

#: A compound pendulum of 0.7 m (2.5 kg at 0.3 m, Izz = 0.04 kg m^2) in the vertical x-y plane, for the
#: textbook closed form of its symbolic model.
COMPOUND_PENDULUM = """
name = "pendulum"
convention = "standard"
gravity = [0.0, -9.81, 0.0]
[[links]]
joint = "revolute"
a = 0.7
alpha = 0.0
d = 0.0
theta = 0.0
mass = 2.5
com = [-0.3, 0.0, 0.0]
inertia = [0.001, 0.04, 0.04, 0.0, 0.0, 0.0]
"""

#: One revolute joint about the vertical (gravity along its axis, so G = 0), no friction: 2 kg at 0.25 m from
#: the axis, Izz = 0.05 kg m^2 about its centre of mass, motor inertia 0.01 behind a gear of 3.
SPINNER = """
name = "spinner"
convention = "standard"
gravity = [0.0, 0.0, -9.81]
description = "one joint about the vertical for the planner's closed forms"

[[links]]
joint = "revolute"
a = 0.5
alpha = 0.0
d = 0.0
theta = 0.0
mass = 2.0
com = [-0.25, 0.0, 0.0]
inertia = [0.01, 0.05, 0.05, 0.0, 0.0, 0.0]
motor_inertia = 0.01
gear_ratio = 3.0
tau_max = 20.0
qd_max = 100.0
"""

#: Angles whose sine and cosine have no closed form in radicals (pi/7, pi/9): they reach the emitted code as doubles.
SEVENTHS = """
name = "sevenths"
convention = "standard"
gravity = [0.4, -0.3, -9.7]
[[links]]
joint = "revolute"
a = 0.2
alpha = "pi/7"
d = 0.1
theta = "pi/7"
mass = 1.3
com = [0.01, 0.02, 0.03]
inertia = [0.01, 0.012, 0.013, 0.001, 0.002, 0.0015]
[[links]]
joint = "prismatic"
a = 0.15
alpha = "2*pi/9"
d = 0.05
theta = "-pi/9"
mass = 0.8
com = [-0.02, 0.01, 0.05]
inertia = [0.004, 0.005, 0.003, 0.0002, -0.0001, 0.0003]
[[links]]
joint = "revolute"
a = 0.1
alpha = 0.4
d = 0.0
theta = "pi/7 + 0.2"
mass = 0.6
com = [0.03, -0.01, 0.02]
inertia = [0.002, 0.0025, 0.0015, 0.0001, 0.0, -0.0002]
"""

def read_robot(name_or_path):
    path = pathlib.Path(name_or_path)
    if not path.suffix:
        path = ROBOTS / f"{name_or_path}.toml"
    return tomllib.loads(path.read_text())


def angle(value) -> float:
    if isinstance(value, str):
        return float(eval(value, {"__builtins__": {}}, {"pi": math.pi, "sqrt": math.sqrt}))
    return float(value)


def derive_robot(tmp_path_factory, text: str, name: str):
    """The robot file ``text`` derived into a temporary folder (in-process) and loaded."""
    import rrr_sym
    from derive.__main__ import main as derive_main

    out = tmp_path_factory.mktemp(name)
    path = out / f"{name}.toml"
    path.write_text(text)
    assert derive_main([str(path), "--out", str(out), "--quiet"]) == 0
    return rrr_sym.load(out / name)
