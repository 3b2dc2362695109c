"""The axes of a study: what each ``[axes]`` entry sets, its grid, values or distribution, and its random draws.

`read_axis` checks one entry of a study file against the robot (a
`StudyError` naming the file and the axis), `check_conflicts` refuses two
axes that set the same thing, and `Axis.draw` gives the random values of a
sample from the study's seed alone (common random numbers, whatever the
chunk size or the machine that runs it).
"""
from __future__ import annotations

import difflib
import math
import pathlib
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

from .._core import validate
from .. import task as tasks
from .._core.validate import describe
from ..control import CONTROLLERS
from ..model.units import joint_types
from ..task.schema import PAYLOAD_MAX
from .errors import StudyError

__all__ = ["Axis", "read_axis", "check_conflicts", "checked_number", "inertial_names", "MAX_VALUES", "DRAW_BLOCK",
           "OFFSET_MAX_DEG", "OFFSET_MAX_M"]


#: Largest number of values of one axis.
MAX_VALUES = 1_000_000
#: Random draws are made in blocks of this many samples, each from its own seeded generator, so that a
#: chunk draws only its own blocks and the values do not depend on the chunk size or on where it ran.
DRAW_BLOCK = 4096
#: Largest initial offset of a revolute joint (deg), and of a prismatic joint (m), as the tuner's scenarios.
OFFSET_MAX_DEG, OFFSET_MAX_M = 180.0, 1.0
_DISTRIBUTIONS = ("uniform", "normal", "log-uniform")


@dataclass(frozen=True)
class Axis:
    """One axis of a study.

    Attributes
    ----------
    name : str
        As in the study file (``payload``, ``plant.m2``, ``kp.3``).
    kind : {"grid", "values", "random"}
    values : tuple or None
        The grid's or the list's values (numbers, or strings for ``controller`` and ``gains``).
    distribution : str or None
        ``uniform`` (``low``, ``high``), ``normal`` (``mean``, ``std``, optionally ``low``/``high``:
        truncated), ``log-uniform`` (``low``, ``high`` > 0).
    parameters : dict
        The distribution's parameters.
    unit : str
        The unit of its values (``kg``, ``deg``, ``m``, ``s``, ``rad``, or ``""``).
    target : str
        What it sets: ``payload``, ``mass_error``, ``model_error``, ``plant``, ``model``, ``offset``,
        ``noise_q``, ``noise_qd``, ``kp``, ``kd``, ``ki``, ``controller``, ``move_time``, ``gains``.
    joint : int or None
        The joint (0-based) of ``offset.J``, ``kp.J`` ...; None for all joints.
    parameter : str or None
        The parameter of ``plant.NAME`` / ``model.NAME``.
    """

    name: str
    kind: str
    values: tuple = None
    distribution: str = None
    parameters: dict = None
    unit: str = ""
    target: str = ""
    joint: int = None
    parameter: str = None

    @property
    def size(self) -> int:
        """The number of values (grid and values axes); 1 for a random axis (it varies with the sample)."""
        return len(self.values) if self.kind != "random" else 1

    def describe(self) -> dict:
        """The axis as JSON (``study.json``)."""
        out = {"name": self.name, "kind": self.kind, "unit": self.unit, "target": self.target}
        if self.kind == "random":
            out |= {"distribution": self.distribution, "parameters": dict(self.parameters)}
        else:
            out["values"] = list(self.values)
        return out

    def draw(self, seed: int, index: int, samples: np.ndarray) -> np.ndarray:
        """The random values of the samples ``samples`` (indices), from the axis' ``index`` in the study."""
        out = np.empty(len(samples))
        for block in np.unique(samples // DRAW_BLOCK):
            rng = np.random.default_rng([seed, index, int(block)])
            values = self._distribution(rng, DRAW_BLOCK)
            here = samples // DRAW_BLOCK == block
            out[here] = values[samples[here] % DRAW_BLOCK]
        return out

    def _distribution(self, rng, size: int) -> np.ndarray:
        p = self.parameters
        if self.distribution == "uniform":
            return rng.uniform(p["low"], p["high"], size)
        if self.distribution == "log-uniform":
            return np.exp(rng.uniform(math.log(p["low"]), math.log(p["high"]), size))
        # truncated by the inverse CDF: one uniform per value, whatever the bounds
        a = ndtr((p.get("low", -math.inf) - p["mean"]) / p["std"]) if p["std"] > 0 else 0.0
        b = ndtr((p.get("high", math.inf) - p["mean"]) / p["std"]) if p["std"] > 0 else 1.0
        u = rng.uniform(size=size)
        values = p["mean"] + p["std"] * ndtri(a + (b - a) * u)
        return np.clip(values, p.get("low", -math.inf), p.get("high", math.inf))

    def bounds(self) -> tuple:
        """The smallest and largest value it can take (numeric axes)."""
        if self.kind != "random":
            return min(self.values), max(self.values)
        p = self.parameters
        if self.distribution == "normal":
            return p.get("low", -math.inf if p["std"] > 0 else p["mean"]), \
                p.get("high", math.inf if p["std"] > 0 else p["mean"])
        return p["low"], p["high"]


def checked_number(value, where: str, lo=None, hi=None, lo_open=False, hi_open=False, integer=False):
    """One finite number (bool refused), in range: `rrr_sym._core.validate`' checks, as a StudyError naming ``where``.

    Parameters
    ----------
    value : object
        What the study file gives.
    where : str
        The file and key, first in the message.
    lo, hi : float or int, optional
        The range (inclusive, unless ``lo_open``/``hi_open``).
    lo_open, hi_open : bool
        Whether the range excludes ``lo``/``hi``.
    integer : bool
        An integer (``lo``/``hi`` inclusive) instead of a float.

    Returns
    -------
    float or int
    """
    try:
        if integer:
            return validate.integer(value, where, lo=lo, hi=hi)
        return validate.number(value, where, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open)
    except ValueError as exc:
        raise StudyError(str(exc)) from None


_AXIS_HELP = ("payload, mass_error, model_error, plant.NAME, model.NAME, offset, offset_m, offset.J, noise_q, "
              "noise_qd, move_time, controller, gains, kp, kd, ki, kp.J, kd.J, ki.J")


def _target(name: str, where: str, model, angles: str) -> dict:
    """What axis ``name`` sets, its unit and its range, or StudyError naming it."""
    n = model.n
    kinds = list(joint_types(model))
    head, dot, tail = name.partition(".")
    if name in ("payload",):
        return {"target": "payload", "unit": "kg", "lo": 0.0, "hi": PAYLOAD_MAX}
    if name in ("mass_error", "model_error"):
        return {"target": name, "unit": "", "lo": -1.0, "lo_open": True}
    if head in ("plant", "model") and dot:
        if tail not in model.param_names:
            close = difflib.get_close_matches(tail, model.param_names, n=3)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise StudyError(f"{where}: {model.name} has no parameter {tail!r}{hint}; the names are the "
                             f"manifest's ({', '.join(model.param_names[:4])}, ..., payload)")
        return {"target": head, "unit": "", "parameter": tail}
    if name in ("offset", "offset_m"):
        wanted = "revolute" if name == "offset" else "prismatic"
        if wanted not in kinds:
            raise StudyError(f"{where}: {model.name} has no {wanted} joint; "
                             f"{'offset_m' if name == 'offset' else 'offset'} is for its joints, or offset.J")
        limit = OFFSET_MAX_DEG if name == "offset" else OFFSET_MAX_M
        unit = angles if name == "offset" else "m"
        if name == "offset" and angles == "rad":
            limit = math.radians(limit)
        return {"target": "offset", "unit": unit, "lo": -limit, "hi": limit, "kinds": wanted}
    if head in ("offset", "kp", "kd", "ki") and dot:
        try:
            joint = int(tail)
        except ValueError:
            joint = 0
        if not 1 <= joint <= n or str(joint) != tail:
            raise StudyError(f"{where}: expected {head}.J with a joint J from 1 to {n}, got {name!r}")
        if head == "offset":
            revolute = kinds[joint - 1] == "revolute"
            limit = (OFFSET_MAX_DEG if angles == "deg" else math.radians(OFFSET_MAX_DEG)) if revolute \
                else OFFSET_MAX_M
            return {"target": "offset", "unit": angles if revolute else "m", "lo": -limit, "hi": limit,
                    "joint": joint - 1}
        return {"target": head, "unit": "", "lo": 0.0, "hi": tasks.GAIN_MAX, "joint": joint - 1}
    if name in ("kp", "kd", "ki"):
        return {"target": name, "unit": "", "lo": 0.0, "hi": tasks.GAIN_MAX}
    if name in ("noise_q", "noise_qd"):  # SI, as the simulate task's noise
        rate = "/s" if name == "noise_qd" else ""
        unit = " or ".join(u + rate for u, kind in (("rad", "revolute"), ("m", "prismatic")) if kind in kinds)
        return {"target": name, "unit": unit, "lo": 0.0}
    if name == "move_time":
        return {"target": "move_time", "unit": "s", "lo": 0.0, "lo_open": True, "structural": True}
    if name in ("controller", "gains"):
        return {"target": name, "unit": "", "text": True, "structural": True}
    close = difflib.get_close_matches(name, _AXIS_HELP.split(", "), n=2)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    raise StudyError(f"{where}: unknown axis {name!r}{hint}; the axes: {_AXIS_HELP}")


def read_axis(name: str, spec, where: str, model, angles: str, folder: pathlib.Path) -> Axis:
    """One ``[axes]`` entry checked: a grid, a list of values or a distribution.

    Parameters
    ----------
    name : str
        The axis as in the study file (``payload``, ``plant.m2``, ``kp.3``).
    spec : dict or list
        Its value in the file (a list is a list of values).
    where : str
        The file and axis, first in a message.
    model : rrr_sym.Model
        The base task's robot.
    angles : {"deg", "rad"}
        The unit of the base task's angles (of the offsets).
    folder : pathlib.Path
        The study file's folder (``gains`` files are relative to it).

    Returns
    -------
    Axis
    """
    info = _target(name, where, model, angles)
    if isinstance(spec, list):
        spec = {"values": spec}
    if not isinstance(spec, dict):
        raise StudyError(f"{where}: expected a grid {{from = A, to = B, num = N}}, a list of values {{values = "
                         f"[...]}} or a distribution {{distribution = \"uniform\", low = A, high = B}}, got "
                         f"{describe(spec)}")
    keys = set(spec)
    bounds = {k: info[k] for k in ("lo", "hi", "lo_open", "hi_open") if k in info}

    def value(v, at):
        return checked_number(v, f"{where}: {at}", **bounds)

    if "values" in keys:
        if keys != {"values"}:
            raise StudyError(f"{where}: a list of values takes the key values only, got {', '.join(sorted(keys))}")
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise StudyError(f"{where}: values: expected a non-empty list, got {describe(values)}")
        if len(values) > MAX_VALUES:
            raise StudyError(f"{where}: values: at most {MAX_VALUES} values, got {len(values)}")
        if info.get("text"):
            if not all(isinstance(v, str) and v.strip() for v in values):
                raise StudyError(f"{where}: values: expected strings, got {describe(values)}")
            if name == "controller":
                for v in values:
                    if v not in CONTROLLERS:
                        raise StudyError(f"{where}: values: unknown controller {v!r}; expected "
                                         f"{', '.join(CONTROLLERS)}")
            else:
                for v in values:
                    if not (folder / v).is_file():
                        raise StudyError(f"{where}: values: gains file {folder / v} does not exist")
            checked = tuple(values)
        else:
            checked = tuple(value(v, f"values[{i}]") for i, v in enumerate(values))
        if len(set(checked)) != len(checked):
            raise StudyError(f"{where}: values: a value is given twice ({describe(list(values))}); each run "
                             "would be computed twice")
        return Axis(name, "values", values=checked, unit=info["unit"], target=info["target"],
                    joint=info.get("joint"), parameter=info.get("parameter"))
    if info.get("text"):
        raise StudyError(f"{where}: {name} takes a list of values (values = [...]), got {describe(spec)}")
    if "from" in keys or "to" in keys or "num" in keys:
        allowed = {"from", "to", "num", "scale"}
        if not keys <= allowed or not {"from", "to", "num"} <= keys:
            raise StudyError(f"{where}: a grid takes from, to, num (and scale = \"linear\" or \"log\"), got "
                             f"{', '.join(sorted(keys))}")
        a, b = value(spec["from"], "from"), value(spec["to"], "to")
        num = checked_number(spec["num"], f"{where}: num", lo=1, hi=MAX_VALUES, integer=True)
        scale = spec.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise StudyError(f"{where}: scale: expected \"linear\" or \"log\", got {describe(scale)}")
        if num == 1 and a != b:
            raise StudyError(f"{where}: a grid of num = 1 from {a:g} to {b:g}: expected from = to, or num >= 2")
        if num > 1 and a == b:
            raise StudyError(f"{where}: a grid of {num} values from {a:g} to {b:g} repeats one value; give "
                             "values = [...] or another range")
        if scale == "log":
            if a <= 0 or b <= 0:
                raise StudyError(f"{where}: a log grid needs from and to > 0, got {a:g} and {b:g}")
            grid = np.geomspace(a, b, num)
        else:
            grid = np.linspace(a, b, num)
        # the values a user would type: 0.05, not 0.04999999999999999; 0 in a grid through zero, not 5.6e-17
        grid[np.abs(grid) <= 1e-12 * max(abs(a), abs(b))] = 0.0
        grid = np.array([float(f"{v:.12g}") for v in grid])
        grid[0], grid[-1] = a, b
        return Axis(name, "grid", values=tuple(float(v) for v in grid), unit=info["unit"], target=info["target"],
                    joint=info.get("joint"), parameter=info.get("parameter"))
    if "distribution" in keys:
        if info.get("structural"):
            raise StudyError(f"{where}: {name} changes the loop (one compiled loop per value): give a grid or "
                             "a list of values, not a distribution")
        kind = spec["distribution"]
        kind = kind.replace("_", "-") if isinstance(kind, str) else kind
        if kind == "loguniform":
            kind = "log-uniform"
        if kind not in _DISTRIBUTIONS:
            raise StudyError(f"{where}: distribution: expected one of {', '.join(_DISTRIBUTIONS)}, got "
                             f"{describe(spec['distribution'])}")
        needed = {"uniform": {"low", "high"}, "log-uniform": {"low", "high"}, "normal": {"mean", "std"}}[kind]
        optional = {"low", "high"} if kind == "normal" else set()
        given = keys - {"distribution"}
        if not needed <= given or not given <= needed | optional:
            raise StudyError(f"{where}: a {kind} distribution takes {', '.join(sorted(needed | optional))}, got "
                             f"{', '.join(sorted(given)) or 'none'}")
        p = {}
        for k in sorted(given):
            p[k] = checked_number(spec[k], f"{where}: {k}", lo=0.0 if k == "std" else None)
        if kind == "normal":
            if p["std"] == 0:
                raise StudyError(f"{where}: std = 0 draws one value: give values = [{p['mean']:g}]")
            lo, hi = p.get("low", -math.inf), p.get("high", math.inf)
            if lo >= hi or not lo <= p["mean"] + 8 * p["std"] or not hi >= p["mean"] - 8 * p["std"]:
                raise StudyError(f"{where}: expected low < high around the mean, got low = {lo:g}, high = {hi:g} "
                                 f"for mean {p['mean']:g}, std {p['std']:g}")
        elif p["low"] >= p["high"]:
            raise StudyError(f"{where}: expected low < high, got {p['low']:g} and {p['high']:g}")
        if kind == "log-uniform" and p["low"] <= 0:
            raise StudyError(f"{where}: a log-uniform distribution needs low > 0, got {p['low']:g}")
        axis = Axis(name, "random", distribution=kind, parameters=p, unit=info["unit"], target=info["target"],
                    joint=info.get("joint"), parameter=info.get("parameter"))
        lo, hi = axis.bounds()
        for end, text, limit in ((lo, "low", "lo"), (hi, "high", "hi")):
            if limit not in bounds:
                continue
            try:
                value(end, text)
            except StudyError:
                need = ", ".join(f"{'>' if bounds.get(k + '_open') else '>='} {v:g}" if k == "lo" else
                                 f"{'<' if bounds.get(k + '_open') else '<='} {v:g}"
                                 for k, v in (("lo", bounds.get("lo")), ("hi", bounds.get("hi"))) if v is not None)
                raise StudyError(f"{where}: a {kind} distribution can draw values out of {name}'s range ({need}): "
                                 f"bound it with low/high inside it") from None
        return axis
    raise StudyError(f"{where}: expected a grid {{from, to, num}}, values = [...] or distribution = ..., got the keys "
                     f"{', '.join(sorted(keys)) or 'none'}")


def check_conflicts(axes: list, path: pathlib.Path, model) -> None:
    """Refuse two axes that set the same thing (a `StudyError` naming both).

    Parameters
    ----------
    axes : list of Axis
    path : pathlib.Path
        The study file.
    model : rrr_sym.Model
        The base task's robot.
    """
    inertial = set(inertial_names(model))
    seen = {}
    for axis in axes:
        keys = []
        if axis.target in ("kp", "kd", "ki", "offset"):
            joints = [axis.joint] if axis.joint is not None else list(range(model.n))
            if axis.target == "offset" and axis.joint is None:
                kind = "revolute" if axis.name == "offset" else "prismatic"
                joints = [j for j, t in enumerate(joint_types(model)) if t == kind]
            keys = [(axis.target, j) for j in joints]
        elif axis.target == "payload":
            keys = [("plant", "payload")]
        elif axis.target == "mass_error":
            keys = [("plant", name) for name in inertial]
        elif axis.target == "model_error":
            keys = [("model", name) for name in inertial]
        elif axis.target in ("plant", "model"):
            keys = [(axis.target, axis.parameter)]
        elif axis.target in ("controller", "gains"):
            keys = [("controller",)]
        else:
            keys = [(axis.target,)]
        for key in keys:
            if key in seen:
                raise StudyError(f"{path}: axes {seen[key]!r} and {axis.name!r} both set "
                                 f"{'.'.join(str(k) for k in key)}; keep one")
            seen[key] = axis.name


def inertial_names(model) -> list:
    """The parameters a mass error scales (`rrr_sym.control.scaled_inertia`): every link's mass and inertia.

    Parameters
    ----------
    model : rrr_sym.Model
    """
    return [name for i in range(1, model.n + 1)
            for name in [f"m{i}"] + [f"I{i}{ax}" for ax in ("xx", "yy", "zz", "xy", "yz", "xz")]]
