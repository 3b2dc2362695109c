"""`ParameterMap`: a model's parameters as an affine function of a few loop inputs, and the checks of a mapped vector."""
from __future__ import annotations

from dataclasses import dataclass

import casadi
import numpy as np

from .._core.validate import describe, vector
from ..errors import InputError
from ..model import check_physical

__all__ = ["ParameterMap", "moved_parameters", "check_parameters"]


@dataclass(frozen=True)
class ParameterMap:
    """A model's parameter vector as an affine function of a few loop inputs: ``p = base + matrix @ u``.

    A `ClosedLoop` given a map for its plant or its controller's model takes
    ``u`` as an input (``u_plant``, ``u_controller``) instead of the whole
    vector ``p``, and folds every constant of the map into its code: a study
    that varies the payload and a mass scale runs nearly as fast as a loop
    with every parameter folded, without a compile per value.

    Parameters
    ----------
    base : array-like, shape (P,)
        The parameters at ``u = 0``.
    matrix : array-like, shape (P, m)
        How each parameter moves with each input.
    names : sequence of str, length m
        The inputs' names (for messages).

    Notes
    -----
    A payload ``u_0`` added to the tool's point mass is a column with a 1
    in the ``payload`` row; a relative mass error ``u_1`` of the links is a
    column holding the base values of every link mass and inertia; setting
    a parameter ``k`` to ``u_2`` is ``base[k] = 0`` and a 1 in row ``k``.
    """

    base: np.ndarray
    matrix: np.ndarray
    names: tuple

    def __post_init__(self):
        base = np.array(vector(self.base, np.size(self.base), "ParameterMap: base"), dtype=float)
        names = tuple(self.names) if not isinstance(self.names, str) else (self.names,)
        if not all(isinstance(name, str) and name for name in names):
            raise InputError(f"ParameterMap: names: expected non-empty strings, got {describe(self.names)}")
        matrix = np.array(self.matrix, dtype=float).reshape(len(base), -1) if np.size(self.matrix) or not names \
            else np.zeros((len(base), 0))
        if matrix.shape != (len(base), len(names)) or not np.all(np.isfinite(matrix)):
            raise InputError(f"ParameterMap: matrix: expected finite numbers of shape ({len(base)}, {len(names)}) "
                             f"(a column per name), got shape {np.shape(self.matrix)}")
        for attribute, value in (("base", base), ("matrix", matrix), ("names", names)):
            object.__setattr__(self, attribute, value)
        base.flags.writeable = matrix.flags.writeable = False

    def __call__(self, u) -> np.ndarray:
        """The parameter vector at ``u``, shape (P,).

        Parameters
        ----------
        u : array-like, shape (m,)
        """
        return self.base + self.matrix @ vector(u, len(self.names), "u")

    def expression(self, u):
        """The parameter vector at a CasADi ``u``, the map's constants folded in.

        Parameters
        ----------
        u : casadi.SX or casadi.MX, shape (m, 1)
        """
        return casadi.DM(self.base) + casadi.mtimes(casadi.DM(self.matrix), u)


def moved_parameters(model, mapped: ParameterMap) -> list:
    """The indices of the parameters a map moves, with every inertia component of a link one of them moves (the
    rule on a link's inertia is on its whole tensor)."""
    moved = set(np.flatnonzero(np.any(mapped.matrix != 0, axis=1)).tolist())
    names = model.param_names
    for i in range(1, model.n + 1):
        tensor = [names.index(f"I{i}{ax}") for ax in ("xx", "yy", "zz", "xy", "yz", "xz") if f"I{i}{ax}" in names]
        if moved & set(tensor):
            moved |= set(tensor)
    return sorted(moved)


def check_parameters(model, p: np.ndarray, what: str, names, u: np.ndarray, moved) -> None:
    """Refuse a mapped parameter vector a robot cannot have (`rrr_sym.model`'s rules on the parameters the map
    moves, ``moved``), naming the inputs."""
    try:
        check_physical({model.param_names[k]: float(p[k]) for k in moved}, model.n)
    except ValueError as exc:
        shown = ", ".join(f"{name}={value:g}" for name, value in zip(names, u))
        raise InputError(f"{what} ({shown}): {str(exc).removeprefix('with_params: ')}") from None
