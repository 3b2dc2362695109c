"""The parameter file ``identified.toml``: `write_parameters` writes it, `read_parameters` reads and checks it."""
from __future__ import annotations

import difflib
import json
import pathlib
import re

from .._core import validate
from .._core.files import read_toml, write_text_atomically
from ..errors import InputError
from ..model import check_physical

__all__ = ["parameters_text", "write_parameters", "read_parameters", "ROUNDING"]

#: A written value below this share of the largest value of its kind is the solver's rounding: written as 0.
ROUNDING = 1e-12


def _written_names(model) -> list:
    """The parameters `parameters_text` writes: every link's, and the payload (not gear ratios, not gravity)."""
    return [name for name in model.param_names if not (name.startswith("G") or name.startswith("g_"))]


def _rounded(values: dict) -> dict:
    """``values`` with each below `ROUNDING` of the largest of its kind (mass, centre of mass, ...) set to 0."""
    def kind(name):  # m1 -> m, c2x -> c, I3xy -> I, Jm1 -> Jm, B1 -> B, Tcp1 and Tcn1 -> Tc
        return re.sub(r"^(Tc)[pn]", r"\1", re.sub(r"\d+[xyz]*$", "", name))

    largest = {}
    for name, value in values.items():
        largest[kind(name)] = max(largest.get(kind(name), 0.0), abs(value))
    return {name: 0.0 if abs(value) <= ROUNDING * largest[kind(name)] else value for name, value in values.items()}


def parameters_text(model, params, header=()) -> str:
    """The text of ``identified.toml``: comment lines, then a ``[parameters]`` table.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot (its parameter names).
    params : array_like, shape (n_p,)
        The parameter vector; every link's entries and the payload are
        written (not the gear ratios and gravity, which identification keeps);
        a value below `ROUNDING` of the largest of its kind (the masses, the
        centre-of-mass coordinates, the inertia entries, the motor inertias,
        the viscous and the Coulomb frictions) is written as 0, as the
        file's comment says: it is an optimiser's rounding (``-1.4e-322``),
        zero within any standard error.
    header : sequence of str
        Comment lines (without ``#``).

    Returns
    -------
    str
    """
    params = validate.vector(params, len(model.param_names), "params")
    values = _rounded({name: value for name, value in zip(model.param_names, params.tolist())
                       if name in _written_names(model)})
    lines = [f"# {line}" for line in header]
    lines += [f"# values below {ROUNDING:g} of the largest of their kind (mass, centre of mass, inertia, motor "
              "inertia, viscous or Coulomb friction) are written as 0: an optimiser's rounding, not a value",
              "# read by rrr_sym.identify.read_parameters and python -m rrr_sym.simulate --controller-params",
              f"robot = {json.dumps(model.name)}", "[parameters]"]
    lines += [f"{name} = {float(values[name])!r}" for name in _written_names(model)]
    return "\n".join(lines) + "\n"


def write_parameters(path, model, params, header=()) -> pathlib.Path:
    """Write `parameters_text` to a file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
    model, params, header
        As `parameters_text`.

    Returns
    -------
    pathlib.Path
    """
    text = parameters_text(model, params, header)
    path = pathlib.Path(path)
    write_text_atomically(path, text)
    return path


def read_parameters(path, model) -> dict:
    """The overrides of an ``identified.toml``, checked against ``model``: ``{name: value}``.

    ``rrr_sym.load(...).with_params(**read_parameters(path, model))`` applies them.

    Parameters
    ----------
    path : str or os.PathLike
    model : rrr_sym.Model
        The robot the file is for.

    Returns
    -------
    dict
        Parameter name -> float.

    Raises
    ------
    ValueError
        A file that cannot be read, is not TOML, has no ``robot`` key naming
        ``model``'s robot, no ``[parameters]`` table or anything beside them, an unknown parameter name, a value that
        is not a finite number, or values a robot file could not hold
        (`rrr_sym.model.check_physical`: a mass beyond 0 to 1e6 kg, an
        inertia that is not positive semidefinite, ...); the message names
        the file, the key, the value and the range.
    """
    path = pathlib.Path(path)
    data = read_toml(path, "parameter file")
    if not data:
        raise InputError(f"{path}: expected robot = \"{model.name}\" and a [parameters] table of name = value, got "
                         "an empty file")
    robot = data.get("robot")
    if "robot" not in data:
        raise InputError(f"{path}: expected a key robot = \"{model.name}\" naming the robot the parameters are for "
                         "(python -m rrr_sym.identify writes it)")
    if robot != model.name:
        raise InputError(f"{path}: robot: the parameters are for {validate.describe(robot)}, not {model.name!r}; "
                         f"expected a file identified on {model.name}")
    table = data.get("parameters")
    if not isinstance(table, dict):
        raise InputError(f"{path}: expected a [parameters] table of name = value, got "
                         + (f"keys {', '.join(sorted(data))}" if data else "an empty file"))
    extra = sorted(set(data) - {"parameters", "robot"})
    if extra:
        raise InputError(f"{path}: unknown key {extra[0]!r} beside the [parameters] table")
    if not table:
        raise InputError(f"{path}: the [parameters] table is empty; expected name = value lines")
    out = {}
    for name, value in table.items():
        if name not in model.param_names:
            close = difflib.get_close_matches(name, model.param_names, n=3)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise InputError(f"{path}: parameters.{name}: unknown parameter of {model.name}{hint}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{path}: parameters.{name}: expected a number, got {validate.describe(value)}")
        out[name] = validate.number(value, f"{path}: parameters.{name}")
    check_physical(out, model.n, where=f"{path}: [parameters] ")
    try:
        model.with_params(**out)
    except ValueError as exc:
        raise InputError(f"{path}: {str(exc).removeprefix('with_params: ')}") from None
    return out
