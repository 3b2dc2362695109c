"""The absolute angle of each revolute joint about the chain of parallel axes it ends.

`absolute_angles` gives the angles over which `derive.documents.trig.shortest`
builds its product forms: for two parallel axes the second link turns by
``q2 + q3``, and ``sin(q2 + q3)`` reads shorter than its expansion.
`constant_phase` is the part of a constant offset that the model's sines and
cosines keep.
"""
from __future__ import annotations

import sympy

from ..description import Robot

__all__ = ["absolute_angles", "constant_phase"]


def _rot_x(t) -> sympy.Matrix:
    c, s = sympy.cos(t), sympy.sin(t)
    return sympy.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_z(t) -> sympy.Matrix:
    c, s = sympy.cos(t), sympy.sin(t)
    return sympy.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _z_rotation(R: sympy.Matrix):
    """``(beta, flip)`` with ``R = Rz(beta) Rx(pi)**flip``, or None if ``R`` does not keep the z axis."""
    zz = sympy.nsimplify(sympy.simplify(R[2, 2]))
    if zz not in (1, -1):
        return None
    flip = int(zz == -1)
    Rz = R * _rot_x(sympy.pi) if flip else R
    beta = sympy.simplify(sympy.atan2(sympy.simplify(Rz[1, 0]), sympy.simplify(Rz[0, 0])))
    return beta, flip


def constant_phase(c):
    """The part of the constant ``c`` that the model's sines and cosines keep: ``c`` less its multiples of pi.

    The closed form is reduced with ``expand_trig`` (`derive.lagrange.reduce_trig`), which turns
    ``sin(q + pi/3)`` into ``sin(q)/2 + sqrt(3) cos(q)/2``: an offset that is a rational multiple of pi ends up
    in the numbers, while ``sin(q + 1/10)`` is folded back as it was.

    Parameters
    ----------
    c : sympy.Expr or number
        A constant angle (a DH offset, or the constant part of an absolute angle).

    Returns
    -------
    sympy.Expr
        ``c`` expanded, less ``k pi`` where its coefficient ``k`` of pi is rational.
    """
    c = sympy.expand(sympy.sympify(c))
    k = c.coeff(sympy.pi)
    if k.is_Rational:
        c = sympy.expand(c - k * sympy.pi)
    return c


def absolute_angles(robot: Robot, q) -> tuple[sympy.Expr | None, ...]:
    """The absolute angle of each revolute joint about the chain of parallel axes it ends.

    Consecutive revolute joints whose axes are parallel turn their links about
    one direction; the angle of link i about it is the signed sum of the joint
    angles (and constant offsets ``theta``) of the chain up to joint i: for the
    seed arm ``(q1, q2, q2 + q3)``, for an axis that is anti-parallel to the
    previous one ``q2 - q3``.  A prismatic joint does not turn its link: the
    chain runs through it when the revolute axes on either side are parallel
    (its constant rotation ``theta`` is part of the angle).

    Parameters
    ----------
    robot : Robot
        The description (either DH convention).
    q : sequence of sympy.Symbol, length n
        The joint variables.

    Returns
    -------
    tuple of sympy.Expr or None, length n
        Entry i is the angle of joint i, or None for a prismatic joint.  The
        constant part keeps only what the model's expressions contain: the
        offsets other than rational multiples of pi (`constant_phase`).

    Notes
    -----
    In the standard convention ``A_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i)
    Rx(alpha_i)``, so the twist ``alpha_i`` of row i lies between the axes of
    joints i and i + 1; in the modified convention ``A_i = Rx(alpha_{i-1})
    Tx(a_{i-1}) Rz(theta_i + q_i) Tz(d_i)`` and row i's twist lies between
    joints i - 1 and i.  The constant rotation between two revolute joints'
    ``Rz`` factors is the product of those twists and of the ``Rz(theta)`` of
    the prismatic joints in between; when it keeps the z axis it is ``Rz(beta)
    Rx(pi)**f``, and ``Rz(phi) Rx(pi) Rz(psi) = Rz(phi - psi) Rx(pi)`` gives
    the signs.
    """
    links = robot.links
    q = tuple(q)
    if len(q) != len(links):
        raise ValueError(f"absolute_angles: {len(q)} joint variables for a robot of {len(links)} joints")
    standard = robot.convention == "standard"
    angles: list[sympy.Expr | None] = []
    state = None  # (angle, flip) of the last revolute joint's Rz, or None before the first one
    between = sympy.eye(3)  # the constant rotation since that Rz
    for i, link in enumerate(links):
        if not standard:
            between = between * _rot_x(link.alpha)
        if link.joint == "revolute":
            own = link.theta + q[i]
            z = _z_rotation(between) if state is not None else None
            if z is None:
                angle, flip = own, 0
            else:
                beta, f = z
                prev, prev_flip = state
                flip = (prev_flip + f) % 2
                angle = prev + (-1) ** prev_flip * beta + (-1) ** flip * own
            state = (angle, flip)
            between = sympy.eye(3)
            angles.append(angle)
        else:
            between = between * _rot_z(link.theta)
            angles.append(None)
        if standard:
            between = between * _rot_x(link.alpha)
    out = []
    for angle in angles:
        if angle is None:
            out.append(None)
            continue
        angle = sympy.expand(angle)
        constant = angle.as_independent(*q, as_Add=True)[0]
        out.append(sympy.expand(angle - constant + constant_phase(constant)))
    return tuple(out)
