"""The checks of a task's values: each value against its `Key`, and the scenarios of a tuning task.

A bad value raises `TaskError` naming where it came from, what was expected
and what was found::

    task.toml: key 'kp': expected 3 numbers in [0, 1e+09] (or one for all), got 'abc'
    --noise: expected 2 numbers >= 0, got 'nan 0'
"""
from __future__ import annotations

import math

import numpy as np

from .._core import validate
from .schema import PAYLOAD_MAX, SCENARIO_OFFSET_M_MAX, SCENARIO_OFFSET_MAX, Key, TaskError
from ..errors import InputError

def as_written(value, from_flag: bool) -> str:
    """The value as the user wrote it, for messages: the words of a flag, or the TOML value.

    Parameters
    ----------
    value : object
        A flag's words (a string, a list of them, or a list of lists for a repeated flag) or a TOML value.
    from_flag : bool
        Whether ``value`` came from the command line.
    """
    if from_flag:
        if isinstance(value, list) and value and isinstance(value[0], list):  # a repeated flag (poses)
            return validate.describe(" / ".join(" ".join(v) for v in value))
        return validate.describe(" ".join(value) if isinstance(value, list) else value)
    return validate.describe(value)


def _contains_bool(value) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, list) and any(_contains_bool(v) for v in value)


def _from_words(key: Key, value):
    """A flag's words as the TOML value they stand for (numbers parsed); ValueError if they are not numbers."""
    if key.kind in ("number", "joints", "numbers"):
        return float(value) if isinstance(value, str) else [float(v) for v in value]
    if key.kind == "integer":
        return int(value)
    return value


def check_value(key: Key, value, where: str, n: int | None, from_flag: bool = False):
    """``value`` checked and converted by ``key``; `TaskError` naming ``where`` otherwise.

    Parameters
    ----------
    key : Key
        What the value must be.
    value : object
        A TOML value, or a flag's words (strings) with ``from_flag``.
    where : str
        Where the value came from, for the message (``--kp``, ``task.toml: key 'kp'``).
    n : int or None
        The robot's number of joints (None: not known yet, for keys that do not depend on it).
    from_flag : bool
        Whether ``value`` holds a flag's words, parsed here.

    Returns
    -------
    object
        The value: a float, an int, a string, a bool, an ndarray (shape (n,) or (size,)) or a list.
    """
    try:
        if from_flag:
            value_in = _from_words(key, value)
        else:
            value_in = value
            if key.kind in ("number", "joints", "numbers", "integer") and _contains_bool(value):
                raise InputError("booleans")
        bounds = dict(lo=key.lo, hi=key.hi, lo_open=key.lo_open, hi_open=key.hi_open)
        if key.kind == "number":
            return validate.number(value_in, where, **bounds)
        if key.kind == "joints":
            return validate.vector(value_in, n, where, broadcast=True, **bounds)
        if key.kind == "numbers":
            return validate.vector(value_in, key.size, where, **bounds)
        if key.kind == "integer":
            if isinstance(value_in, float):   # a task file's 4.0, refused as the flag's "4.0" is
                raise InputError("a float")
            return validate.integer(value_in, where, lo=key.lo, hi=key.hi)
        if key.kind == "choice":
            return validate.choice(value_in, key.options, where)
        if key.kind == "bool":
            if not isinstance(value_in, bool):
                raise InputError("not a bool")
            return value_in
        if key.kind == "poses":
            poses = value_in
            if not isinstance(poses, list) or not poses:
                raise InputError("not a list")
            if not isinstance(poses[0], list):  # one pose written as a flat list
                poses = [poses]
            if from_flag:
                poses = [[float(v) for v in pose] for pose in poses]
            elif _contains_bool(poses):
                raise InputError("booleans")
            return [validate.vector(pose, n, where, **bounds) for pose in poses]
        if key.kind == "scenarios":
            items = [value_in] if from_flag and isinstance(value_in, str) else value_in
            if not isinstance(items, list) or not items or not all(isinstance(s, str) for s in items):
                raise InputError("not a list of strings")
            return list(items)
        if not isinstance(value_in, str) or not value_in:
            raise InputError("not a string")
        return value_in
    except (ValueError, TypeError, OverflowError):
        raise TaskError(f"{where}: expected {key.expected(n)}, got {as_written(value, from_flag)}") from None


def parse_scenario(spec: str, where: str, angles: str = "deg") -> dict:
    """``'payload=KG,mass_error=E,offset=DEG,offset_m=M'`` (any subset) as a dict of finite numbers in range.

    ``offset`` is for the revolute joints, in ``angles`` (deg, or rad), at most
    `SCENARIO_OFFSET_MAX` deg; ``offset_m`` for the prismatic joints, in m, at
    most `SCENARIO_OFFSET_M_MAX`.  Both default to 0.

    Parameters
    ----------
    spec : str
        The scenario as written.
    where : str
        Where it came from, for messages.
    angles : {"deg", "rad"}
        The unit of ``offset``.
    """
    limit = SCENARIO_OFFSET_MAX if angles == "deg" else math.radians(SCENARIO_OFFSET_MAX)
    keys = {"payload": Key("payload", "number", lo=0, hi=PAYLOAD_MAX, unit="kg"),
            "mass_error": Key("mass_error", "number", lo=-1, lo_open=True),
            "offset": Key("offset", "number", lo=-limit, hi=limit, unit=angles),
            "offset_m": Key("offset_m", "number", lo=-SCENARIO_OFFSET_M_MAX, hi=SCENARIO_OFFSET_M_MAX, unit="m")}
    names = "payload, mass_error, offset, offset_m"
    values = {"payload": 0.0, "mass_error": 0.0, "offset": 0.0, "offset_m": 0.0}
    items = [item for item in spec.split(",") if item.strip()]
    if not items:
        raise TaskError(f"{where}: scenario {spec!r}: expected key=value with keys {names}")
    seen = set()
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or name not in keys:
            raise TaskError(f"{where}: scenario {spec!r}: expected key=value with keys {names}, "
                            f"got {item.strip()!r}")
        if name in seen:
            raise TaskError(f"{where}: scenario {spec!r}: {name} given twice")
        seen.add(name)
        values[name] = check_value(keys[name], text.strip(), f"{where}: scenario {spec!r}: {name}", None,
                                   from_flag=True)
    return values


def scenario_offsets(values: dict, units) -> np.ndarray:
    """A parsed scenario's initial offset per joint in SI: ``offset`` on revolute joints, ``offset_m`` on prismatic.

    Parameters
    ----------
    values : dict
        `parse_scenario`'s result.
    units : rrr_sym.model.units.JointUnits
        The robot's joint units (the revolute unit is the task's ``angles``).

    Returns
    -------
    ndarray, shape (n,)
        rad or m per joint.
    """
    shown = np.array([values["offset_m"] if kind == "prismatic" else values["offset"] for kind in units.types])
    return units.to_si("position", shown)

