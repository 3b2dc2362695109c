"""The runtime parameter vector ``p`` of a robot.

Every generated function takes ``p``.  Its layout, for links ``i = 1..n``:

=================  =======  ====================================================
name               unit     meaning
=================  =======  ====================================================
``m{i}``           kg       link mass
``c{i}x/y/z``      m        centre of mass in link frame i
``I{i}xx`` ...     kg m^2   inertia about the centre of mass, link-frame axes, in
                            the order ``xx, yy, zz, xy, yz, xz`` (tensor elements)
``Jm{i}``          kg m^2   motor (rotor) inertia, motor side
``G{i}``           1        gear ratio (motor turns per joint turn)
``B{i}``           N m s    viscous friction, motor side
``Tcp{i}``         N m      Coulomb friction for qd > 0, motor side
``Tcn{i}``         N m      Coulomb friction for qd < 0, motor side (<= 0)
=================  =======  ====================================================

then ``payload`` (kg, a point mass at the tool point) and ``g_x, g_y, g_z``
(m/s^2, gravitational acceleration in the base frame).  That is ``15 n + 4``
entries.  For a prismatic joint the units read N for N m and kg for kg m^2 in
the motor and friction rows.

The dynamics are derived in the barycentric parameters of each link (mass,
first moment ``m c`` and inertia about the link-frame origin), in which they
are linear; the emitted functions map ``p`` to them first (`barycentric`).
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy

from .description import Robot

__all__ = ["Parameter", "ParameterSet", "parameter_set", "INERTIA_AXES"]

INERTIA_AXES = ("xx", "yy", "zz", "xy", "yz", "xz")


@dataclass(frozen=True)
class Parameter:
    """One entry of ``p``."""

    name: str
    unit: str
    default: float
    description: str
    symbol: sympy.Symbol


@dataclass(frozen=True)
class LinkParameters:
    """The symbols of one link's entries of ``p``."""

    m: sympy.Symbol
    c: tuple[sympy.Symbol, sympy.Symbol, sympy.Symbol]
    inertia: tuple[sympy.Symbol, ...]  # xx, yy, zz, xy, yz, xz
    Jm: sympy.Symbol
    G: sympy.Symbol
    B: sympy.Symbol
    Tcp: sympy.Symbol
    Tcn: sympy.Symbol


@dataclass(frozen=True)
class Barycentric:
    """Symbols of one link's barycentric parameters, the ones the dynamics are linear in.

    ``mass`` (kg), ``first`` = mass times centre of mass (kg m, link frame),
    ``inertia`` about the link-frame origin (kg m^2, xx yy zz xy yz xz), and
    ``armature`` = Jm G^2 (reflected motor inertia).
    """

    mass: sympy.Symbol
    first: tuple[sympy.Symbol, sympy.Symbol, sympy.Symbol]
    inertia: tuple[sympy.Symbol, ...]
    armature: sympy.Symbol

    def tensor(self) -> sympy.Matrix:
        xx, yy, zz, xy, yz, xz = self.inertia
        return sympy.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])

    def symbols(self) -> tuple[sympy.Symbol, ...]:
        return (self.mass, *self.first, *self.inertia, self.armature)


@dataclass(frozen=True)
class ParameterSet:
    """The ordered parameters of a robot and the symbols the derivation uses."""

    parameters: tuple[Parameter, ...]
    links: tuple[LinkParameters, ...]
    payload: sympy.Symbol
    gravity: tuple[sympy.Symbol, sympy.Symbol, sympy.Symbol]
    barycentric: tuple[Barycentric, ...]

    @property
    def symbols(self) -> tuple[sympy.Symbol, ...]:
        return tuple(p.symbol for p in self.parameters)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def defaults(self) -> tuple[float, ...]:
        return tuple(p.default for p in self.parameters)

    def barycentric_values(self, tool_xyz) -> list[tuple[sympy.Symbol, sympy.Expr]]:
        """The barycentric symbols as expressions of ``p``, in a fixed order.

        The payload is a point mass at ``tool_xyz`` in the last link frame and
        is added to the last link.
        """
        out = []
        last = len(self.links) - 1
        for i, (lp, bp) in enumerate(zip(self.links, self.barycentric)):
            m = lp.m
            c = sympy.Matrix(lp.c)
            xx, yy, zz, xy, yz, xz = lp.inertia
            Ic = sympy.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
            # parallel-axis theorem: inertia about the link origin
            L = Ic + m * ((c.T * c)[0, 0] * sympy.eye(3) - c * c.T)
            first = m * c
            if i == last:
                t = sympy.Matrix(tool_xyz)
                mp = self.payload
                m = m + mp
                first = first + mp * t
                L = L + mp * ((t.T * t)[0, 0] * sympy.eye(3) - t * t.T)
            values = [m, *first, L[0, 0], L[1, 1], L[2, 2], L[0, 1], L[1, 2], L[0, 2], lp.Jm * lp.G**2]
            out.extend(zip(bp.symbols(), values))
        return out


def parameter_set(robot: Robot) -> ParameterSet:
    """Build the ordered parameter list of ``robot`` (see the module docstring for the layout)."""
    params: list[Parameter] = []
    links: list[LinkParameters] = []
    bary: list[Barycentric] = []

    def add(name, unit, default, description):
        sym = sympy.Symbol(name, real=True)
        params.append(Parameter(name, unit, float(default), description, sym))
        return sym

    for i, link in enumerate(robot.links, start=1):
        prismatic = link.joint == "prismatic"
        force = "N" if prismatic else "N m"
        rot = "kg" if prismatic else "kg m^2"
        m = add(f"m{i}", "kg", link.mass, f"mass of link {i}")
        c = tuple(
            add(f"c{i}{ax}", "m", link.com[k], f"centre of mass of link {i}, {ax} in frame {i}")
            for k, ax in enumerate("xyz")
        )
        inertia = tuple(
            add(f"I{i}{ax}", "kg m^2", link.inertia[k], f"inertia of link {i} about its centre of mass, {ax}")
            for k, ax in enumerate(INERTIA_AXES)
        )
        Jm = add(f"Jm{i}", rot, link.motor_inertia, f"motor inertia of joint {i} (motor side)")
        G = add(f"G{i}", "1", link.gear_ratio, f"gear ratio of joint {i}")
        B = add(f"B{i}", force + " s", link.viscous, f"viscous friction of joint {i} (motor side)")
        Tcp = add(f"Tcp{i}", force, link.coulomb[0], f"Coulomb friction of joint {i} for qd > 0 (motor side)")
        Tcn = add(f"Tcn{i}", force, link.coulomb[1], f"Coulomb friction of joint {i} for qd < 0 (motor side)")
        links.append(LinkParameters(m, c, inertia, Jm, G, B, Tcp, Tcn))
        bary.append(
            Barycentric(
                mass=sympy.Symbol(f"M_{i}", real=True),
                first=tuple(sympy.Symbol(f"{ax}_{i}", real=True) for ax in ("MX", "MY", "MZ")),
                inertia=tuple(sympy.Symbol(f"L{ax.upper()}_{i}", real=True) for ax in INERTIA_AXES),
                armature=sympy.Symbol(f"IA_{i}", real=True),
            )
        )
    payload = add("payload", "kg", robot.tool.payload, "point mass at the tool point")
    gravity = tuple(
        add(f"g_{ax}", "m/s^2", robot.gravity[k], f"gravitational acceleration, {ax} in the base frame")
        for k, ax in enumerate("xyz")
    )
    return ParameterSet(tuple(params), tuple(links), payload, gravity, tuple(bary))
