"""The robot file's rules on parameter values (`rrr_sym._core.rules`, which derive/description.py checks a robot
file against), checked at run time.

`check_physical` refuses one parameter vector a robot cannot have (what
`rrr_sym.Model.with_params` checks, and so every parameters file and study
axis); `physical_rows` tells which rows of a batch of vectors keep the rules
(what a closed loop with mapped parameters checks).

Each entry keeps the range of the robot-file key it comes from
(`rrr_sym._core.rules.parameter_rule`: a mass from 0 to 1e6 kg, an inertia
entry from -1e6 to 1e6 kg m^2, a gear ratio of magnitude from 1e-6 to 1e6,
Coulomb friction ``Tcp >= 0`` and ``Tcn <= 0``, ...), and each link's inertia
tensor about its centre of mass is positive semidefinite.  The triangle
inequality on its principal moments, which a robot file is only warned
about, is not checked.
"""
from __future__ import annotations

import numpy as np

from .._core.rules import INERTIA_TOL, parameter_rule
from ..errors import InputError

__all__ = ["INERTIA_TOL", "check_physical", "physical_rows"]


def _inertia_keys(i: int) -> list:
    return [f"I{i}{s}" for s in ("xx", "yy", "zz", "xy", "yz", "xz")]


def _inertia_ok(values: np.ndarray) -> np.ndarray:
    """Whether each row's link inertia ``(Ixx, Iyy, Izz, Ixy, Iyz, Ixz)`` is positive semidefinite; and the
    principal moments (rows of 3)."""
    ixx, iyy, izz, ixy, iyz, ixz = np.moveaxis(np.atleast_2d(values), -1, 0)
    tensors = np.stack([np.stack([ixx, ixy, ixz], -1), np.stack([ixy, iyy, iyz], -1),
                        np.stack([ixz, iyz, izz], -1)], -2)
    eig = np.linalg.eigvalsh(tensors)
    scale = np.maximum(1e-300, np.abs(eig).max(axis=-1))
    return eig.min(axis=-1) >= -INERTIA_TOL * scale, eig


def check_physical(p: dict, n: int, where: str = "with_params: ") -> None:
    """The robot file's rules on a parameter vector, by name (the rules whose parameters ``p`` holds).

    Parameters
    ----------
    p : dict
        Parameter name -> float.
    n : int
        The number of joints.
    where : str
        What the message starts with (the caller, or the file the values came from).

    Raises
    ------
    rrr_sym.errors.InputError
        ``with_params: NAME = VALUE: expected ...`` naming the first value out of its range and the range, or a
        link's inertia that is not positive semidefinite.
    """
    for name, value in p.items():
        rule = parameter_rule(name)
        if rule is not None and not rule.allows(np.float64(value)):
            raise InputError(f"{where}{name} = {value:.12g}: expected {rule.expected()}")
    for i in range(1, n + 1):
        keys = _inertia_keys(i)
        if all(k in p for k in keys):
            ok, eig = _inertia_ok(np.array([p[k] for k in keys], dtype=float))
            if not ok[0]:
                raise InputError(
                    f"{where}{', '.join(f'{k} = {p[k]:g}' for k in keys)}: expected the inertia of link {i} "
                    "about its centre of mass to be positive semidefinite, got principal moments "
                    + ", ".join(f"{e:.6g}" for e in eig[0]))


def physical_rows(P: np.ndarray, names, n: int, columns=None) -> np.ndarray:
    """Whether each row of ``P`` keeps the rules `check_physical` applies.

    Parameters
    ----------
    P : ndarray, shape (N, n_p)
        Parameter vectors, in the order of ``names``.
    names : sequence of str
        The parameters' names.
    n : int
        The number of joints.
    columns : collection of int, optional
        The parameters checked (indices; default all).

    Returns
    -------
    ndarray of bool, shape (N,)
        The message of a failing row is `check_physical`'s on that row.
    """
    P = np.atleast_2d(np.asarray(P, dtype=float))
    index = {name: k for k, name in enumerate(names)}
    chosen = set(range(len(names)) if columns is None else columns)
    ok = np.ones(len(P), dtype=bool)
    for k, name in enumerate(names):
        rule = parameter_rule(name)
        if rule is not None and k in chosen:
            ok &= rule.allows(P[:, k])
    for i in range(1, n + 1):
        ks = [index.get(key) for key in _inertia_keys(i)]
        if None not in ks and all(k in chosen for k in ks):
            ok &= _inertia_ok(P[:, ks])[0]
    return ok
