"""The robot file's rules on parameter values (derive/description.py's), checked at run time.

`check_physical` refuses one parameter vector a robot cannot have (what
`rrr_sym.Model.with_params` checks); `physical_rows` tells which rows of a
batch of vectors keep the rules (what a closed loop with mapped parameters
checks).
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["INERTIA_TOL", "check_physical", "physical_rows"]

#: Relative tolerance of the inertia checks, as in derive/description.py.
INERTIA_TOL = 1e-9


def _physical_rules(n: int) -> list:
    """The robot file's rules (derive/description.py) on single parameters: ``(name, test, expected)``, the
    test taking a NumPy array (one value or many)."""
    rules = []
    for i in range(1, n + 1):
        rules += [(f"m{i}", lambda x: x >= 0, f"a mass >= 0 (kg) for link {i}"),
                  (f"Jm{i}", lambda x: x >= 0, f"a motor inertia >= 0 (kg m^2) for joint {i}"),
                  (f"G{i}", lambda x: x != 0, f"a nonzero gear ratio for joint {i}"),
                  (f"B{i}", lambda x: x >= 0, f"viscous friction >= 0 for joint {i}"),
                  (f"Tcp{i}", lambda x: x >= 0, f"Coulomb friction Tc+ >= 0 for joint {i} (the robot file's "
                   "coulomb[0])"),
                  (f"Tcn{i}", lambda x: x <= 0, f"Coulomb friction Tc- <= 0 for joint {i} (the robot file's "
                   "coulomb[1])")]
    return rules + [("payload", lambda x: x >= 0, "a payload mass >= 0 (kg)")]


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


def check_physical(p: dict, n: int) -> None:
    """The robot file's rules (derive/description.py) on a parameter vector, by name (the rules whose
    parameters ``p`` holds)."""
    for name, test, expected in _physical_rules(n):
        if name in p and not test(np.float64(p[name])):
            raise InputError(f"with_params: {name} = {p[name]:g}: expected {expected}")
    for i in range(1, n + 1):
        keys = _inertia_keys(i)
        if all(k in p for k in keys):
            ok, eig = _inertia_ok(np.array([p[k] for k in keys], dtype=float))
            if not ok[0]:
                raise InputError(
                    f"with_params: {', '.join(f'{k} = {p[k]:g}' for k in keys)}: expected the inertia of link {i} "
                    "about its centre of mass to be positive semidefinite, got principal moments "
                    + ", ".join(f"{e:.6g}" for e in eig[0]))


def physical_rows(P: np.ndarray, names, n: int, columns=None) -> np.ndarray:
    """Whether each row of ``P`` (parameter vectors, shape (N, n_p), in the order of ``names``) keeps the
    rules `check_physical` applies, on the parameters of ``columns`` (indices; default all), shape (N,).

    The message of a failing row is `check_physical`'s on that row.
    """
    P = np.atleast_2d(np.asarray(P, dtype=float))
    index = {name: k for k, name in enumerate(names)}
    chosen = set(range(len(names)) if columns is None else columns)
    ok = np.ones(len(P), dtype=bool)
    for name, test, _ in _physical_rules(n):
        k = index.get(name)
        if k is not None and k in chosen:
            ok &= test(P[:, k])
    for i in range(1, n + 1):
        ks = [index.get(key) for key in _inertia_keys(i)]
        if None not in ks and all(k in chosen for k in ks):
            ok &= _inertia_ok(P[:, ks])[0]
    return ok
