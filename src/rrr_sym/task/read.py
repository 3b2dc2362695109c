"""The files of a task: TOML task files, gains files (read and written), and a robot's manifest.

A task file holds keys as the flags with ``_`` for ``-``; unknown keys are
refused, and so are the keys of the other command (``noise`` in a tune task
file).  A gains file (what ``python -m rrr_sym.tune`` writes) holds a
``[gains]`` table with ``Kp``, ``Kd``, optionally ``Ki`` and the controller
they were tuned for.
"""
from __future__ import annotations

import numpy as np

from .._core import files, validate
from ..model.generated import ModelFolderError, find_model, read_manifest
from ..control import CONTROLLERS, GainSchedule
from .schema import GAIN_MAX, KEYS, Key, TaskError
from .values import check_value


def read_toml(path, what: str) -> dict:
    """A TOML file's table; `TaskError` naming the file if it cannot be read or parsed."""
    try:
        return files.read_toml(path, what)
    except ValueError as exc:
        raise TaskError(str(exc)) from None


def read_task_file(path, allowed, command: str = "") -> dict:
    """A task file's values (keys with ``-`` read as ``_``), each as ``(value, where)``.

    Unknown keys are refused, and so are the keys of the other command
    (a ``noise`` in a tune task file): a key that would be ignored is an error,
    never silently dropped. ``command`` names this command in that message.
    """
    data = read_toml(path, "task file")
    values = {}
    for raw_key, value in data.items():
        key = raw_key.replace("-", "_")
        if key in KEYS and key not in allowed:
            raise TaskError(f"{path}: key {raw_key!r}: {command or 'this command'} does not use this key; "
                            f"the keys it uses: {', '.join(sorted(allowed))}")
        if key not in allowed:
            raise TaskError(f"{path}: unknown key {raw_key!r} (allowed: {', '.join(sorted(allowed))})")
        if key in values:
            raise TaskError(f"{path}: key {key!r} given twice (as {raw_key!r} too)")
        values[key] = (value, f"{path}: key {raw_key!r}")
    return values


_GAINS_KEYS = ("controller", "Kp", "Kd", "Ki")


def read_gains(path, n: int, command: str = "python -m rrr_sym.simulate") -> dict:
    """The gains of a file that ``python -m rrr_sym.tune`` wrote: ``{"Kp", "Kd", "Ki", "controller"?}``.

    The file holds a ``[gains]`` table (or the same keys at the top level)
    with ``Kp`` and ``Kd`` (required), ``Ki`` and ``controller``; any other key is refused.  ``command`` is
    the command that reads it, named when a schedule's file is refused (it takes constant gains).
    """
    data = read_toml(path, "gains file")
    table, prefix = data, ""
    if "gains" in data:
        extra = sorted(set(data) - {"gains"})
        if extra:
            raise TaskError(f"{path}: unknown key {extra[0]!r} beside the [gains] table (allowed: gains)")
        table, prefix = data["gains"], "gains."
        if not isinstance(table, dict):
            raise TaskError(f"{path}: key 'gains': expected a table [gains], got {validate.describe(table)}")
    nested = any(isinstance(table.get(k), list) and any(isinstance(v, list) for v in table[k]) for k in ("Kp", "Kd"))
    if nested:
        rows = len(table["Kp"]) if isinstance(table.get("Kp"), list) else "several"
        rows = f"{rows} row{'' if rows == 1 else 's'}"
        raise TaskError(f"{path}: holds a gain schedule ({rows} of Kp, one per segment, and their starts); "
                        f"{command} --gains takes constant gains: give --kp/--kd, or run the schedule from Python "
                        f"with rrr_sym.simulate.simulate(..., gains=rrr_sym.control.GainSchedule(Kp, Kd, Ki, starts))")
    if "starts" in table:
        raise TaskError(f"{path}: key {prefix + 'starts'!r} belongs to a gain schedule, but Kp and Kd are constant "
                        f"gains (one row); drop starts (allowed: {', '.join(_GAINS_KEYS)})")
    unknown = sorted(set(table) - set(_GAINS_KEYS))
    if unknown:
        raise TaskError(f"{path}: unknown key {prefix + unknown[0]!r} (allowed: {', '.join(_GAINS_KEYS)})")
    for required in ("Kp", "Kd"):
        if required not in table:
            raise TaskError(f"{path}: key {prefix + required!r} is missing; expected a [gains] table with Kp "
                            f"and Kd (and optionally Ki, controller)")
    out = {}
    gain_key = Key("K", "joints", lo=0, hi=GAIN_MAX)
    for name in ("Kp", "Kd", "Ki"):
        if name in table:
            out[name] = check_value(gain_key, table[name], f"{path}: key {prefix + name!r}", n)
    if "controller" in table:
        out["controller"] = check_value(KEYS["controller"], table["controller"], f"{path}: key {prefix}controller", n)
    return out


def format_gains(controller: str, gains) -> str:
    """The text of a gains file; every gain must be a finite number (never ``inf``/``nan`` in the file).

    A `rrr_sym.control.GainSchedule` is written with ``Kp`` and ``Kd`` as one
    row per segment and ``starts`` (s), which `read_gains` refuses by name.
    """
    validate.choice(controller, CONTROLLERS, "controller")
    if isinstance(gains, GainSchedule):
        def row(values):
            return "[" + ", ".join(repr(float(x)) for x in validate.vector(values, gains.n, "gains", lo=0)) + "]"

        lines = [f"# written by python -m rrr_sym.tune: a gain schedule of {gains.segments} segments (row j of Kp "
                 f"and Kd from starts[j] s on);", "# run it with rrr_sym.simulate.simulate(..., gains="
                 "rrr_sym.control.GainSchedule(Kp, Kd, Ki, starts))", "[gains]", f'controller = "{controller}"']
        for name in ("Kp", "Kd"):
            lines.append(f"{name} = [" + ", ".join(row(r) for r in getattr(gains, name)) + "]")
        lines.append(f"Ki = {row(gains.Ki)}")
        lines.append("starts = [" + ", ".join(repr(float(x)) for x in gains.starts) + "]")
        return "\n".join(lines) + "\n"
    lines = ["# written by python -m rrr_sym.tune; read by python -m rrr_sym.simulate --gains", "[gains]",
             f'controller = "{controller}"']
    for name in ("Kp", "Kd", "Ki"):
        values = validate.vector(getattr(gains, name), np.size(gains.Kp), f"gains: {name}", lo=0)
        lines.append(f"{name} = [" + ", ".join(repr(float(x)) for x in values) + "]")
    return "\n".join(lines) + "\n"



def robot_manifest(robot: str, where: str) -> dict:
    """A robot's manifest (no compiling), its ``n`` checked; `TaskError` naming ``where``."""
    try:
        manifest = read_manifest(find_model(robot))
        validate.integer(manifest.get("n"), "manifest.json: n", lo=1)
        return manifest
    except (ModelFolderError, ValueError) as exc:
        raise TaskError(f"{where}: {exc}") from None

