"""Independent references for the tests.

The Pinocchio model here is built straight from the robot file (read with
tomllib, not with the project's parser) and the DH conventions as textbooks
state them; it shares no code with ``derive/``.
"""
from __future__ import annotations

import math
import pathlib
import tomllib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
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


def read_robot(name_or_path):
    path = pathlib.Path(name_or_path)
    if not path.suffix:
        path = ROBOTS / f"{name_or_path}.toml"
    return tomllib.loads(path.read_text())


def angle(value) -> float:
    if isinstance(value, str):
        return float(eval(value, {"__builtins__": {}}, {"pi": math.pi, "sqrt": math.sqrt}))
    return float(value)


def friction(data, qd):
    """Viscous B G^2 qd plus Coulomb |G| Tc(sign qd), motor-side parameters (the Robotics Toolbox's meaning)."""
    out = np.zeros(len(data["links"]))
    for i, link in enumerate(data["links"]):
        G = link.get("gear_ratio", 1.0)
        B = link.get("viscous", 0.0)
        tcp, tcn = link.get("coulomb", [0.0, 0.0])
        out[i] = B * G * G * qd[i]
        if qd[i] > 0:
            out[i] += abs(G) * tcp
        elif qd[i] < 0:
            out[i] += abs(G) * tcn
    return out


def pinocchio_model(data, payload=None):
    """A Pinocchio model of the robot described by ``data`` (a parsed robot file).

    Returns ``(model, tool)`` where ``tool`` is the SE3 placement of the tool
    frame in the last joint's frame.
    """
    import pinocchio as pin

    def rx(t):
        return pin.SE3(pin.utils.rotate("x", t), np.zeros(3))

    def rz(t):
        return pin.SE3(pin.utils.rotate("z", t), np.zeros(3))

    def tr(x, y, z):
        return pin.SE3(np.eye(3), np.array([x, y, z], dtype=float))

    model = pin.Model()
    model.gravity.linear = np.array(data.get("gravity", [0.0, 0.0, -9.81]), dtype=float)
    standard = data["convention"] == "standard"
    parent = 0
    placement = pin.SE3.Identity()  # of the next joint in its parent joint's frame
    links = data["links"]
    armature = []
    for i, link in enumerate(links):
        a, alpha, d, theta = float(link["a"]), angle(link["alpha"]), float(link["d"]), angle(link["theta"])
        revolute = link["joint"] == "revolute"
        if standard:
            # joint i moves frame i-1 about/along its z axis; link i's frame is
            # Rz(theta) Tz(d) Tx(a) Rx(alpha) after the joint
            joint_placement = placement
            body = rz(theta) * tr(0, 0, d) * tr(a, 0, 0) * rx(alpha)
        else:
            # Craig: Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta) Tz(d), then the joint about/along z
            joint_placement = placement * rx(alpha) * tr(a, 0, 0) * rz(theta) * tr(0, 0, d)
            body = pin.SE3.Identity()
        jmodel = pin.JointModelRZ() if revolute else pin.JointModelPZ()
        jid = model.addJoint(parent, jmodel, joint_placement, f"joint{i + 1}")
        ixx, iyy, izz, ixy, iyz, ixz = link["inertia"]
        I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)
        inertia = pin.Inertia(float(link["mass"]), np.array(link["com"], dtype=float), I)
        model.appendBodyToJoint(jid, body.act(inertia), pin.SE3.Identity())
        G = link.get("gear_ratio", 1.0)
        armature.append(link.get("motor_inertia", 0.0) * G * G)
        parent = jid
        placement = body
    tool_data = data.get("tool", {})
    roll, pitch, yaw = (angle(v) for v in tool_data.get("rpy", [0, 0, 0]))
    xyz = [float(v) for v in tool_data.get("xyz", [0, 0, 0])]
    R = pin.utils.rotate("z", yaw) @ pin.utils.rotate("y", pitch) @ pin.utils.rotate("x", roll)
    tool = placement * pin.SE3(R, np.array(xyz))
    mass = tool_data.get("payload", 0.0) if payload is None else payload
    if mass:
        model.appendBodyToJoint(parent, pin.Inertia(mass, tool.translation, np.zeros((3, 3))), pin.SE3.Identity())
    model.armature = np.array(armature)
    return model, tool


def toppra_timing(model, path, grid, *, qd_max=None, scheme="interpolation", coulomb=None):
    """toppra's time-optimal parametrisation of ``path`` (an object with ``n`` and ``evaluate(s)``).

    toppra sees the very same q(s), q_s(s), q_ss(s) through its own geometric-path interface, the torque
    limits ``model.tau_max`` through ``JointTorqueConstraint`` with the model's inverse dynamics (toppra
    writes tau = a sdd + b sd^2 + c + fs sign(q_s): ``model`` must have no viscous friction, and
    ``coulomb`` (n,) is its symmetric Coulomb friction, which the model passed in must not have either),
    and the velocity limits through ``JointVelocityConstraint``.  ``scheme``: ``"interpolation"``
    (the limits at both ends of each interval) or ``"collocation"`` (toppra's default, at its start).

    Returns ``(duration, seconds)``: the length of toppra's ``ParametrizeConstAccel`` trajectory and the
    wall time of toppra's solve.
    """
    import time

    import toppra
    import toppra.algorithm
    import toppra.constraint

    class GeometricPath(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, s, order=0):
            out = path.evaluate(np.atleast_1d(s))[order]
            return out[0] if np.ndim(s) == 0 else out

        @property
        def dof(self):
            return path.n

        @property
        def path_interval(self):
            return np.array([0.0, 1.0])

    kind = toppra.constraint.DiscretizationType
    qd_max = model.qd_max if qd_max is None else np.broadcast_to(np.asarray(qd_max, dtype=float), (model.n,))
    started = time.perf_counter()
    torque = toppra.constraint.JointTorqueConstraint(
        model.inverse_dynamics, np.c_[-model.tau_max, model.tau_max],
        np.zeros(model.n) if coulomb is None else np.asarray(coulomb, dtype=float),
        discretization_scheme=kind.Interpolation if scheme == "interpolation" else kind.Collocation)
    velocity = toppra.constraint.JointVelocityConstraint(np.c_[-qd_max, qd_max])
    solver = toppra.algorithm.TOPPRA([velocity, torque], GeometricPath(), gridpoints=np.linspace(0.0, 1.0, grid + 1),
                                     parametrizer="ParametrizeConstAccel")
    trajectory = solver.compute_trajectory(0.0, 0.0)
    seconds = time.perf_counter() - started
    if trajectory is None:
        raise RuntimeError("toppra found no parametrisation of the path")
    return float(trajectory.duration), seconds


def load_casadi(name, function):
    import casadi

    return casadi.Function.load(str(GENERATED / name / "casadi" / f"{function}.casadi"))


def evaluate(f, *args):
    """Call a CasADi function with NumPy arrays; returns a NumPy array (squeezed vectors)."""
    out = np.array(f(*args))
    if out.ndim == 2 and 1 in out.shape and f.size2_out(0) == 1:
        return out.ravel()
    return out


def derive_robot(tmp_path_factory, text: str, name: str):
    """The robot file ``text`` derived into a temporary folder (in-process) and loaded."""
    import rrr_sym
    from derive.__main__ import main as derive_main

    out = tmp_path_factory.mktemp(name)
    path = out / f"{name}.toml"
    path.write_text(text)
    assert derive_main([str(path), "--out", str(out), "--quiet"]) == 0
    return rrr_sym.load(out / name)
