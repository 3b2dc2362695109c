"""Inverse dynamics by a symbolic recursive Newton–Euler pass.

The same model as `lagrange` (barycentric link parameters, reflected motor
inertia, friction), computed the way Luh, Walker and Paul's recursion does
it: velocities and accelerations outward from the base, forces and moments
inward from the tip, everything in link frames.  The expressions grow
linearly with the number of joints, while the Christoffel form of ``C qd``
grows with its cube; after CSE this is the smaller code for
``inverse_dynamics`` and ``nonlinear_effects``.  Tests check it equal to
``M qdd + C qd + G + F`` of the Lagrangian model.

Gravity enters as an upward acceleration of the base, ``vdot_0 = -g``.
"""
from __future__ import annotations

import sympy

from .kinematics import Chain, simplify_trig

__all__ = ["newton_euler"]

E_Z = sympy.Matrix([0, 0, 1])


def _cross(a, b):
    return sympy.Matrix([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def newton_euler(model, qdd, with_gravity: bool = True) -> sympy.Matrix:
    """Joint torques ``M qdd + C qd + G + F`` of ``model`` (a `lagrange.Dynamics`) by recursion.

    Parameters
    ----------
    model : Dynamics
        Supplies the robot, the joint symbols, the parameter symbols and friction.
    qdd : sequence of sympy expressions
        Joint accelerations (symbols, or zeros for the nonlinear effects).
    with_gravity : bool
        Include gravity (``G``).
    """
    robot, params = model.robot, model.params
    n = robot.n
    chain = Chain(robot, model.q)
    standard = robot.convention == "standard"
    g = sympy.Matrix(params.gravity) if with_gravity else sympy.zeros(3, 1)
    w = sympy.zeros(3, 1)  # angular velocity of the current frame, in that frame
    wd = sympy.zeros(3, 1)
    vd = -g  # linear acceleration of the current frame's origin (gravity as base acceleration)
    rotations, offsets, forces, moments = [], [], [], []
    for i in range(n):
        A = chain.A[i]
        R, p = A[:3, :3], A[:3, 3]  # frame i in frame i-1
        Rt = R.T
        revolute = robot.links[i].joint == "revolute"
        qd_i, qdd_i = model.qd[i], qdd[i]
        if standard:
            # joint i acts along z of frame i-1; r = origin i seen from origin i-1, in frame i
            r = (Rt * p).applyfunc(simplify_trig)
            if revolute:
                w_prev = w
                w = Rt * (w_prev + E_Z * qd_i)
                wd = Rt * (wd + E_Z * qdd_i + _cross(w_prev, E_Z * qd_i))
                vd = Rt * vd + _cross(wd, r) + _cross(w, _cross(w, r))
            else:
                w_prev = w
                w = Rt * w_prev
                wd = Rt * wd
                axis = (Rt * E_Z).applyfunc(simplify_trig)
                vd = (Rt * vd + _cross(wd, r) + _cross(w, _cross(w, r))
                      + axis * qdd_i + 2 * _cross(w, axis * qd_i))
        else:
            # Craig: the origin of frame i moves with frame i-1, then joint i acts along z of frame i
            vd = Rt * (vd + _cross(wd, p) + _cross(w, _cross(w, p)))
            if revolute:
                w_prev = Rt * w
                w = w_prev + E_Z * qd_i
                wd = Rt * wd + _cross(w_prev, E_Z * qd_i) + E_Z * qdd_i
            else:
                w = Rt * w
                wd = Rt * wd
                vd = vd + 2 * _cross(w, E_Z * qd_i) + E_Z * qdd_i
        bp = params.barycentric[i]
        l = sympy.Matrix(bp.first)
        L = bp.tensor()
        F = bp.mass * vd + _cross(wd, l) + _cross(w, _cross(w, l))
        N = L * wd + _cross(w, L * w) + _cross(l, vd)
        rotations.append(R)
        offsets.append(p)
        forces.append(F)
        moments.append(N)
    # (f_i, n_i): the wrench link i-1 exerts on link i, moment about origin i, in frame i
    tau = [sympy.Integer(0)] * n
    f_next = n_next = None
    for i in reversed(range(n)):
        f_i, n_i = forces[i], moments[i]
        if f_next is not None:
            R1, p1 = rotations[i + 1], offsets[i + 1]  # frame i+1 in frame i
            f_in = R1 * f_next
            f_i = f_i + f_in
            n_i = n_i + R1 * n_next + _cross(p1, f_in)
        if standard:
            # joint i's axis is z of frame i-1, through origin i-1: take the moment about that point
            axis = (rotations[i].T * E_Z).applyfunc(simplify_trig)
            r = (rotations[i].T * offsets[i]).applyfunc(simplify_trig)
            moment = n_i + _cross(r, f_i)
        else:
            axis, moment = E_Z, n_i
        generalized = moment if robot.links[i].joint == "revolute" else f_i
        tau[i] = (axis.T * generalized)[0, 0] + params.barycentric[i].armature * qdd[i] + model.friction[i]
        f_next, n_next = f_i, n_i
    return sympy.Matrix(tau)
