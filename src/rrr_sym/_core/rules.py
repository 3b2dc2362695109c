"""The rules on a robot's numbers: one table for the robot file and for every parameter vector the runtime takes.

`LIMITS` bounds every number of a robot file (``derive/description.py``
checks the file against it); `parameter_rule` tells, for a name of the
runtime parameter vector ``p`` (``m3``, ``c1z``, ``I2xy``, ``Jm1``, ``G1``,
``B2``, ``Tcp1``, ``Tcn1``, ``payload``, ``g_z``: the names ``derive`` gives
them), which of the robot file's keys it comes from and so which range it
must keep (``rrr_sym.model.rules`` checks a vector against it).  A value a
robot file refuses is refused in a parameter vector too, wherever it comes
from: ``Model.with_params``, a parameters file, a study's axis.

>>> parameter_rule("m3").expected()
'a mass >= 0 and <= 1e+06 kg for link 3'
>>> parameter_rule("Tcn2").lo, parameter_rule("Tcn2").hi
(-1000000.0, 0.0)
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

__all__ = ["LIMITS", "MIN_GEAR_RATIO", "INERTIA_TOL", "ANGLE_TURN", "ParameterRule", "parameter_rule"]

#: ``key: (lowest, highest, unit)`` for every number of a robot file (magnitudes beyond these are typing
#: errors, and would overflow the generated code).  An empty unit depends on the joint type.
LIMITS = {
    "gravity": (-1e3, 1e3, "m/s^2"),
    "length": (-1e3, 1e3, "m"),
    "angle": (-100.0, 100.0, "rad"),
    "mass": (0.0, 1e6, "kg"),
    "com": (-1e3, 1e3, "m"),
    "inertia": (-1e6, 1e6, "kg m^2"),
    "motor_inertia": (0.0, 1e6, ""),
    "gear_ratio": (-1e6, 1e6, ""),
    "viscous": (0.0, 1e6, ""),
    "coulomb": (-1e6, 1e6, ""),
    "q_limits": (-1e3, 1e3, ""),
    "qd_max": (0.0, 1e6, ""),
    "tau_max": (0.0, 1e9, ""),
    "payload": (0.0, 1e6, "kg"),
}
#: Smallest magnitude of a gear ratio.
MIN_GEAR_RATIO = 1e-6
#: Relative tolerance of the inertia checks (symmetry, positive semidefiniteness, triangle inequality).
INERTIA_TOL = 1e-9
#: A bare angle of a robot file beyond one turn in magnitude (2 pi rad) is likely degrees: it is warned about.
ANGLE_TURN = 2.0 * math.pi


@dataclass(frozen=True)
class ParameterRule:
    """The range one entry of the parameter vector must keep: the range of the robot file's key it comes from.

    Attributes
    ----------
    kind : str
        The key of `LIMITS` (``"mass"``, ``"inertia"``, ...).
    noun : str
        What the entry is, for messages (``"a mass"``).
    lo, hi : float
        The closed range.
    unit : str
        Its unit ('' where it depends on the joint type).
    owner : str
        ``"link 3"``, ``"joint 1"`` or '' (payload, gravity).
    min_magnitude : float
        The smallest magnitude allowed (a gear ratio's `MIN_GEAR_RATIO`; 0 for the others).
    """

    kind: str
    noun: str
    lo: float
    hi: float
    unit: str
    owner: str
    min_magnitude: float = 0.0

    def allows(self, x):
        """Whether ``x`` (a float or a NumPy array) keeps the rule (elementwise for an array)."""
        inside = (x >= self.lo) & (x <= self.hi)
        return inside & (abs(x) >= self.min_magnitude) if self.min_magnitude else inside

    def expected(self) -> str:
        """``a mass >= 0 and <= 1e+06 kg for link 3``: what a value must be, for messages."""
        unit = f" {self.unit}" if self.unit else ""
        owner = f" for {self.owner}" if self.owner else ""
        if self.min_magnitude:
            return (f"{self.noun} of magnitude >= {self.min_magnitude:g} and <= {self.hi:g}{unit}{owner} "
                    "(a nonzero ratio)")
        if self.hi == 0.0:  # a bound of 0 names the sign first
            return f"{self.noun} <= 0 and >= {self.lo:g}{unit}{owner}"
        return f"{self.noun} >= {self.lo:g} and <= {self.hi:g}{unit}{owner}"


#: ``(pattern of the name, LIMITS key, noun, owner ("link", "joint" or None), lo, hi)``: lo/hi None are the
#: key's; the names are those of derive/parameters.py.
_PATTERNS = tuple((re.compile(pattern), kind, noun, owner, lo, hi) for pattern, kind, noun, owner, lo, hi in (
    (r"m(\d+)", "mass", "a mass", "link", None, None),
    (r"c(\d+)[xyz]", "com", "a centre of mass coordinate", "link", None, None),
    (r"I(\d+)(?:xx|yy|zz|xy|yz|xz)", "inertia", "an inertia entry", "link", None, None),
    (r"Jm(\d+)", "motor_inertia", "a motor inertia", "joint", None, None),
    (r"G(\d+)", "gear_ratio", "a gear ratio", "joint", None, None),
    (r"B(\d+)", "viscous", "viscous friction", "joint", None, None),
    (r"Tcp(\d+)", "coulomb", "Coulomb friction Tc+", "joint", 0.0, None),
    (r"Tcn(\d+)", "coulomb", "Coulomb friction Tc-", "joint", None, 0.0),
    (r"payload", "payload", "a payload mass", None, None, None),
    (r"g_[xyz]", "gravity", "a gravity component", None, None, None),
))


def parameter_rule(name: str) -> ParameterRule | None:
    """The rule on the parameter ``name`` of ``p``, or None for a name ``derive`` does not give.

    Parameters
    ----------
    name : str
        A parameter's name (``m3``, ``I2xy``, ``payload``, ...).

    Returns
    -------
    ParameterRule or None
    """
    for pattern, kind, noun, owner, lo, hi in _PATTERNS:
        match = pattern.fullmatch(name) if isinstance(name, str) else None
        if match:
            low, high, unit = LIMITS[kind]
            return ParameterRule(kind, noun, low if lo is None else lo, high if hi is None else hi, unit,
                                 f"{owner} {match.group(1)}" if owner else "",
                                 MIN_GEAR_RATIO if kind == "gear_ratio" else 0.0)
    return None
