"""Plant variants the controllers are tried against: the arm with a payload added, or its masses and inertias scaled."""
from __future__ import annotations

import numpy as np

from .._core import validate
from ..errors import InputError

__all__ = ["added_payload", "scaled_inertia"]


def added_payload(model, mass: float):
    """``model`` with ``mass`` (kg) added to the point mass at its tool (the ``payload`` parameter).

    A task's or a scenario's ``payload`` is ``added_payload(model, payload)``.

    Parameters
    ----------
    model : rrr_sym.Model
        The model to load.
    mass : float
        The mass added, kg; 0 gives ``model`` itself.

    Returns
    -------
    rrr_sym.Model

    Raises
    ------
    ValueError
        ``mass`` is not a finite number, or the payload it makes is negative
        (see `rrr_sym.Model.with_params`).
    """
    mass = validate.number(mass, "added_payload: mass", unit="kg")
    return model.with_params(payload=model.param("payload") + mass) if mass else model


def scaled_inertia(model, factor: float):
    """``model`` with every link's mass and inertia tensor multiplied by ``factor``.

    Centres of mass, motor inertia, friction, payload and gravity are kept.
    A relative model error ``e`` (as the simulate task's ``model_error``) is
    ``scaled_inertia(model, 1 + e)``.

    Parameters
    ----------
    model : rrr_sym.Model
        The model to scale.
    factor : float
        The scale, > 0.

    Returns
    -------
    rrr_sym.Model

    Raises
    ------
    ValueError
        ``factor`` is not a finite number > 0, or a scaled value is out of
        the parameters' range (see `rrr_sym.Model.with_params`).
    """
    factor = validate.number(factor, "scaled_inertia: factor", lo=0.0, lo_open=True)
    changes = {}
    for i in range(1, model.n + 1):
        for name in [f"m{i}"] + [f"I{i}{ax}" for ax in ("xx", "yy", "zz", "xy", "yz", "xz")]:
            changes[name] = model.param(name) * factor
    bad = [name for name, value in changes.items() if not np.isfinite(value)]
    if bad:
        raise InputError(f"scaled_inertia: factor: {factor:g} makes {bad[0]} = {changes[bad[0]]:g}; expected a factor "
                         "that keeps every mass and inertia finite")
    return model.with_params(**changes)
