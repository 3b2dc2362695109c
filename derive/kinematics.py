"""Denavit–Hartenberg kinematics: link transforms, forward kinematics, Jacobians.

Conventions
-----------
standard (Spong, Corke)
    ``A_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; joint i turns (or
    slides) about the z axis of frame i-1.
modified (Craig)
    ``A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i + q_i) Tz(d_i)``, the row of
    link i holding ``alpha_{i-1}, a_{i-1}``; joint i moves about z of frame i.

For a prismatic joint ``q_i`` is added to ``d_i`` instead of ``theta_i``.
Frame 0 is the base frame; link i's centre of mass and inertia are given in
frame i; the tool frame is ``T_0n Tx/y/z(xyz) Rz(yaw) Ry(pitch) Rx(roll)``.

Every product is expanded and its sums of angle products folded back into
compound angles (``cos q2 cos q3 - sin q2 sin q3 -> cos(q2 + q3)``), which
keeps the transforms as small as the hand-derived ones.
"""
from __future__ import annotations

from functools import lru_cache

import sympy
from sympy.simplify.fu import TR10i

from .description import Link, Robot

__all__ = ["rot_x", "rot_y", "rot_z", "translation", "link_transform", "Chain", "simplify_trig"]


def rot_x(t) -> sympy.Matrix:
    c, s = sympy.cos(t), sympy.sin(t)
    return sympy.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def rot_y(t) -> sympy.Matrix:
    c, s = sympy.cos(t), sympy.sin(t)
    return sympy.Matrix([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]])


def rot_z(t) -> sympy.Matrix:
    c, s = sympy.cos(t), sympy.sin(t)
    return sympy.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def translation(x, y, z) -> sympy.Matrix:
    return sympy.Matrix([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


def simplify_trig(expr):
    """Expand, then fold products of sines and cosines into compound angles."""
    return TR10i(sympy.expand(expr))


def _product(*matrices) -> sympy.Matrix:
    out = matrices[0]
    for m in matrices[1:]:
        out = (out * m).applyfunc(simplify_trig)
    return out


def link_transform(link: Link, q, convention: str) -> sympy.Matrix:
    """The homogeneous transform from frame i-1 to frame i for joint variable ``q``."""
    theta, d = link.theta, link.d
    if link.joint == "revolute":
        theta = theta + q
    else:
        d = d + q
    if convention == "standard":
        return _product(rot_z(theta), translation(0, 0, d), translation(link.a, 0, 0), rot_x(link.alpha))
    return _product(rot_x(link.alpha), translation(link.a, 0, 0), rot_z(theta), translation(0, 0, d))


def _cross(a: sympy.Matrix, b: sympy.Matrix) -> sympy.Matrix:
    return sympy.Matrix([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


E_Z = sympy.Matrix([0, 0, 1])


class Chain:
    """The kinematic chain of a robot at symbolic joint variables ``q``.

    Frames are numbered 0 (base) to n (last link); ``transform(k, i)`` is the
    pose of frame i in frame k.
    """

    def __init__(self, robot: Robot, q):
        self.robot = robot
        self.q = tuple(q)
        self.n = robot.n
        self.A = tuple(link_transform(link, qi, robot.convention) for link, qi in zip(robot.links, self.q))
        self.transform = lru_cache(maxsize=None)(self._transform)

    def _transform(self, k: int, i: int) -> sympy.Matrix:
        if i == k:
            return sympy.eye(4)
        if i == k + 1:
            return self.A[k]
        return _product(self.transform(k, i - 1), self.A[i - 1])

    def axis_frame(self, j: int) -> int:
        """Index of the frame whose z axis (through its origin) is joint j's axis (j is 1-based)."""
        return j - 1 if self.robot.convention == "standard" else j

    def tool_offset(self) -> sympy.Matrix:
        t = self.robot.tool
        roll, pitch, yaw = t.rpy
        return _product(translation(*t.xyz), rot_z(yaw), rot_y(pitch), rot_x(roll))

    def tool_pose(self) -> sympy.Matrix:
        """The 4x4 pose of the tool frame in the base frame."""
        return _product(self.transform(0, self.n), self.tool_offset())

    def local_jacobian(self, i: int) -> tuple[sympy.Matrix, sympy.Matrix]:
        """Jacobians ``(Jv, Jw)``, 3 x n, of frame i's origin and angular velocity, in frame i.

        Column j is zero for j > i.  Built from relative transforms only, which
        keeps each entry small.
        """
        Jv = sympy.zeros(3, self.n)
        Jw = sympy.zeros(3, self.n)
        for j in range(1, i + 1):
            T = self.transform(self.axis_frame(j), i)
            R, p = T[:3, :3], T[:3, 3]
            axis = (R.T * E_Z).applyfunc(simplify_trig)
            if self.robot.links[j - 1].joint == "revolute":
                Jw[:, j - 1] = axis
                Jv[:, j - 1] = (R.T * _cross(E_Z, p)).applyfunc(simplify_trig)
            else:
                Jv[:, j - 1] = axis
        return Jv, Jw

    def geometric_jacobian(self) -> sympy.Matrix:
        """The 6 x n geometric Jacobian of the tool point in the base frame, linear rows first."""
        p_tool = self.tool_pose()[:3, 3]
        J = sympy.zeros(6, self.n)
        for j in range(1, self.n + 1):
            T = self.transform(0, self.axis_frame(j))
            z, o = T[:3, 2], T[:3, 3]
            if self.robot.links[j - 1].joint == "revolute":
                J[:3, j - 1] = _cross(z, p_tool - o).applyfunc(simplify_trig)
                J[3:, j - 1] = z
            else:
                J[:3, j - 1] = z
        return J
