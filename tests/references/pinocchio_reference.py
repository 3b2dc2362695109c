"""A Pinocchio model built straight from a robot file, with friction in the Robotics Toolbox's meaning.

The robot file is read with tomllib, not with the project's parser, and the DH
conventions are applied as textbooks state them: nothing here shares code with
``derive/``.
"""
from __future__ import annotations

import numpy as np

from .robots import angle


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
