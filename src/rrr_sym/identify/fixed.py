"""The parameters an identification holds at zero: friction and armature the robot file leaves out.

A robot file without friction or motor inertia (every bundled one) states that the arm has none; estimating
them anyway fits the noise, and gives a friction of either sign (negative viscous friction is not a robot's).
So the friction (``FV_j``, ``FCP_j``, ``FCN_j``) and armature (``IA_j``) dynamic parameters that the nominal model
has at 0 are held at 0: the base parameters made of them alone are not estimated, and a base parameter that
holds one among others (``LYY_1R = LYY_1 + IA_1 + ...``) is estimated with it at 0.
"""
from __future__ import annotations

import numpy as np

from .._core import validate
from ..errors import InputError

__all__ = ["FIXABLE_KINDS", "fixed_at_zero", "estimated_base"]

#: The kinds of dynamic parameter an identification may hold at zero: armature, viscous and Coulomb friction.
FIXABLE_KINDS = ("IA", "FV", "FCP", "FCN")


def fixed_at_zero(model) -> tuple:
    """The friction and armature dynamic parameters the model has at 0 (the robot file's, unless changed).

    Parameters
    ----------
    model : rrr_sym.Model

    Returns
    -------
    tuple of str
        Names from ``model.dynamic_parameter_names`` (``"FV_1"``), in their order.
    """
    pi = model.dynamic_parameters()
    return tuple(name for name, value in zip(model.dynamic_parameter_names, pi)
                 if name.rsplit("_", 1)[0] in FIXABLE_KINDS and value == 0.0)


def estimated_base(model, fixed) -> np.ndarray:
    """The base parameters estimated when ``fixed`` are held at 0: indices into ``model.base_parameters.names``.

    Parameters
    ----------
    model : rrr_sym.Model
    fixed : sequence of str
        Friction and armature dynamic parameters (`FIXABLE_KINDS`) held at 0.

    Returns
    -------
    ndarray of int
        Every base parameter that holds a dynamic parameter not in ``fixed``.

    Raises
    ------
    ValueError
        A name that is not one of the model's friction or armature parameters.
    """
    if isinstance(fixed, str) or not all(isinstance(name, str) for name in fixed):
        raise InputError(f"fixed: expected a sequence of parameter names such as 'FV_1', got "
                         f"{validate.describe(fixed)}")
    names = model.dynamic_parameter_names
    for name in fixed:
        if name not in names or name.rsplit("_", 1)[0] not in FIXABLE_KINDS:
            raise InputError(f"fixed: {name!r} is not a friction or armature parameter of {model.name}; expected "
                             f"names of kinds {', '.join(FIXABLE_KINDS)} with a joint, such as 'FV_1'")
    free = np.array([name not in fixed for name in names])
    K = model.base_parameters.K
    return np.flatnonzero((K[:, free] != 0).any(axis=1))
