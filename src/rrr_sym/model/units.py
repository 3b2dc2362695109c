"""Units of joint quantities by joint type: one place for what users read and type.

Inside the library every joint quantity is SI: rad, rad/s, rad/s², N m for a
revolute joint; m, m/s, m/s², N for a prismatic one.  What users read
(figures, tables, CSV headers, summaries) and type (``--q0``) is in
`JointUnits`: revolute joints in degrees (``angles="deg"``, the default) or
radians, prismatic joints always in metres.

>>> units = JointUnits(("revolute", "revolute", "prismatic", "revolute"))
>>> units.label("position", 2), units.label("effort", 2), units.label("velocity", 0)
('m', 'N', 'deg/s')
>>> units.to_si("position", [90.0, 0.0, 0.05, 0.0]).round(4).tolist()
[1.5708, 0.0, 0.05, 0.0]
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._core import validate
from ..errors import InputError

__all__ = ["JOINT_TYPES", "QUANTITIES", "ANGLES", "JointUnits", "joint_types", "as_joint_units"]

JOINT_TYPES = ("revolute", "prismatic")

#: The joint quantities with a unit, in the order of `_SI`'s tuples.
QUANTITIES = ("position", "velocity", "acceleration", "effort")

#: How revolute joint angles are shown: degrees or radians.
ANGLES = ("deg", "rad")

_SI = {"revolute": ("rad", "rad/s", "rad/s²", "N m"), "prismatic": ("m", "m/s", "m/s²", "N")}
_DEGREES = ("deg", "deg/s", "deg/s²", "N m")


def joint_types(source) -> tuple:
    """The joint types (``"revolute"``/``"prismatic"``) of a model, a result, or a sequence of types.

    Parameters
    ----------
    source : rrr_sym.Model, SimulationResult or sequence of str
        A model's manifest, or a result's ``joint_types`` (a result
        without them has revolute joints).

    Returns
    -------
    tuple of str, one per joint

    Raises
    ------
    ValueError
        An unknown joint type, or a result whose types do not match its joints.
    """
    manifest = getattr(source, "manifest", None)
    if isinstance(manifest, dict):
        types = [j.get("type", "revolute") for j in manifest.get("joints", [])]
    elif hasattr(source, "q") and hasattr(source, "joint_types"):
        n = np.shape(source.q)[1]
        types = list(source.joint_types or ["revolute"] * n)
        if len(types) != n:
            raise InputError(f"joint types: the result has {n} joints but joint_types lists {len(types)}")
    elif isinstance(source, str):
        raise InputError(f"joint types: expected a model, a result or a sequence of types, got {source!r}")
    else:
        types = list(source)
    for t in types:
        if not isinstance(t, str) or t not in JOINT_TYPES:
            raise InputError(f"joint type: expected one of {', '.join(JOINT_TYPES)}, got {t!r}")
    return tuple(types)


@dataclass(frozen=True)
class JointUnits:
    """How each joint's quantities are shown: revolute in degrees or radians, prismatic in metres.

    Parameters
    ----------
    types : sequence of {"revolute", "prismatic"}, or a model or result (see `joint_types`)
    angles : {"deg", "rad"}
        The unit of revolute positions (and their rates).

    Notes
    -----
    ``quantity`` is one of `QUANTITIES`: position (rad or m), velocity,
    acceleration, effort (N m or N).  `scale` is the factor from SI to the
    shown unit (180/pi for revolute position, velocity and acceleration in
    degrees; 1 otherwise).
    """

    types: tuple
    angles: str = "deg"

    def __post_init__(self):
        object.__setattr__(self, "types", joint_types(self.types))
        object.__setattr__(self, "angles", validate.choice(self.angles, ANGLES, "angles"))

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.types)

    def _index(self, quantity) -> int:
        return QUANTITIES.index(validate.choice(quantity, QUANTITIES, "quantity"))

    def label(self, quantity: str, joint: int) -> str:
        """The unit of ``quantity`` of one joint: ``deg``, ``rad/s``, ``m``, ``N m``, ``N``.

        Parameters
        ----------
        quantity : str
            One of `QUANTITIES`.
        joint : int
            The joint, counted from 0.
        """
        k = self._index(quantity)
        kind = self.types[joint]
        if kind == "revolute" and self.angles == "deg":
            return _DEGREES[k]
        return _SI[kind][k]

    def labels(self, quantity: str) -> list:
        """`label` of every joint.

        Parameters
        ----------
        quantity : str
            One of `QUANTITIES`.
        """
        return [self.label(quantity, j) for j in range(self.n)]

    def scale(self, quantity: str) -> np.ndarray:
        """Per joint, the factor from SI to the shown unit, shape (n,).

        Parameters
        ----------
        quantity : str
            One of `QUANTITIES`.
        """
        k = self._index(quantity)
        degrees = self.angles == "deg" and k < 3
        return np.array([180.0 / math.pi if degrees and t == "revolute" else 1.0 for t in self.types])

    def show(self, quantity: str, values) -> np.ndarray:
        """SI values in the shown units.

        Parameters
        ----------
        quantity : str
            One of `QUANTITIES`.
        values : array_like, shape (..., n)
        """
        return np.asarray(values, dtype=float) * self.scale(quantity)

    def to_si(self, quantity: str, values) -> np.ndarray:
        """Values given in the shown units, in SI (degrees to radians for revolute joints).

        Parameters
        ----------
        quantity : str
            One of `QUANTITIES`.
        values : array_like, shape (..., n)
        """
        return np.asarray(values, dtype=float) / self.scale(quantity)

    def column(self, name: str, quantity: str, joint: int) -> str:
        """A CSV column header such as ``q1 [deg]`` or ``tau3 [N]``.

        Parameters
        ----------
        name : str
            The quantity's symbol (``q``, ``tau``).
        quantity : str
            One of `QUANTITIES`.
        joint : int
            The joint, counted from 0.
        """
        return f"{name}{joint + 1} [{self.label(quantity, joint)}]"

    def describe(self) -> str:
        """One phrase for messages and ``--help``: ``revolute joints in deg, prismatic joints in m``."""
        kinds = [t for t in JOINT_TYPES if t in self.types]
        shown = {"revolute": self.angles, "prismatic": "m"}
        return ", ".join(f"{t} joints in {shown[t]}" for t in kinds)


def as_joint_units(units, source, n: int) -> JointUnits:
    """``units`` as a `JointUnits` for ``n`` joints: given as one, or as ``"deg"``/``"rad"``.

    Parameters
    ----------
    units : JointUnits or {"deg", "rad"}
        The units; a string takes the joint types of ``source``.
    source : rrr_sym.Model, SimulationResult or sequence of str
        Where the joint types come from (see `joint_types`).
    n : int
        The number of joints the units are for.

    Returns
    -------
    JointUnits

    Raises
    ------
    ValueError
        ``units`` neither a `JointUnits` nor "deg"/"rad", or one for another number of joints.
    """
    if isinstance(units, str):
        units = JointUnits(source, angles=validate.choice(units, ANGLES, "units"))
    elif not isinstance(units, JointUnits):
        raise InputError(f"units: expected a JointUnits or one of {', '.join(ANGLES)}, got {validate.describe(units)}")
    if units.n != n:
        raise InputError(f"units: expected JointUnits for the result's {n} joints, got one for {units.n}")
    return units
