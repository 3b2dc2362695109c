"""The task layer of the command lines: one schema for every task-file key, gains-file key and flag.

A task is read in layers, each later one winning: the command's defaults,
a ``--config`` task file (TOML, keys as the flags with ``_`` for ``-``), a
``gains`` file (what ``python -m rrr_sym.tune`` writes: ``kp``, ``kd``,
``ki``), and the flags: command line > gains file > task file > defaults,
for every key.  The gains file records the controller it was tuned for;
asking for another one (a flag or the task file) is refused.  `Where`
records where each value came from.

Every value, wherever it came from, is checked against its `Key` (type,
length — per joint, or one for all —, range, finiteness, choices) before
any work starts, and a bad one raises `TaskError` with a message naming
where it came from, what was expected and what was found::

    task.toml: key 'kp': expected 3 numbers in [0, 1e+09] (or one for all), got 'abc'
    --noise: expected 2 numbers >= 0, got 'nan 0'

Unknown keys are refused in task files and in gains files, and so is a key
of the other command (``noise`` in a tune task file), and a gain the
controller has no use for (``ki`` with ``pdg``): nothing is ignored.

Joint positions (``q0``, ``qf``) are in the units of `rrr_sym.units.JointUnits`:
revolute joints in degrees (radians with ``angles = "rad"``), prismatic
joints in metres.  Without them the move is `default_move`'s.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import pathlib
import signal
import sys
import threading
import warnings
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from .. import _files, _inputs
from .. import control as _control
from .._files import OutputFolderError, check_output_folder

__all__ = ["scenario_offsets", "DEFAULT_GAINS", "GAIN_MAX", "SCENARIO_OFFSET_M_MAX", "TaskError", "Key", "KEYS", "SIMULATE", "TUNE", "add_flags", "read_toml", "read_task_file",
           "read_gains", "format_gains", "resolve", "robot_joints", "parse_scenario", "flag_of",
           "run_command", "checkpoint", "Stop", "staged_outputs", "SIMULATE_ONLY", "robot_manifest",
           "default_move", "controller_name", "DIVERGENCE_ANGLE", "SCENARIO_OFFSET_MAX", "SEED_MOVE",
           "DEFAULT_MOVE_TIME", "CONTROLLER_NAMES", "INTEGRAL_CONTROLLERS", "outside_limits", "limits_text",
           "LIMIT_SLACK", "LAW_KEYS", "check_value", "MOVE_KEYS", "PLAN_KEYS"]

#: A reference beyond this (rad or m) is divergence by `rrr_sym.simulate.DIVERGENCE_BOUND`'s measure.
DIVERGENCE_ANGLE = 1.0e3
#: Largest initial offset (deg) a tuning scenario may start from: more than half a turn is not a disturbance.
SCENARIO_OFFSET_MAX = 180.0
#: Largest initial offset (m) of a prismatic joint in a tuning scenario.
SCENARIO_OFFSET_M_MAX = 1.0
#: Largest gain and default gains by controller: the control module's (`rrr_sym.control`).
GAIN_MAX = _control.GAIN_MAX
DEFAULT_GAINS = _control.DEFAULT_GAINS
#: Largest tool point coordinate (m) accepted for --start/--target (IK decides what is reachable).
POINT_MAX = 1.0e3


class TaskError(ValueError):
    """A task that cannot be run, with a one-line message naming the file and key, or the flag."""


@dataclass(frozen=True)
class Key:
    """One key of a task file (and its flag).

    Attributes
    ----------
    name : str
        The task-file key (``move_time``); the flag is ``--move-time``.
    kind : str
        ``number`` (one finite number), ``joints`` (one per joint, or one for
        all), ``numbers`` (exactly ``size``), ``integer``, ``choice``, ``bool``,
        ``text`` (a string: a robot name or a path), ``scenarios`` (a list of
        ``key=value,...`` strings) or ``poses`` (a list of poses, each one number per joint).
    default : object
        None for "not given" (optional keys).
    lo, hi, lo_open, hi_open : bounds of every number (strict when ``*_open``).
    size : int
        Length of a ``numbers`` key.
    options : tuple of str
        The choices of a ``choice`` key.
    unit, help, metavar : for messages and ``--help``.
    """

    name: str
    kind: str
    default: object = None
    help: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    size: int = 0
    options: tuple = ()
    unit: str = ""
    metavar: object = None

    @property
    def flag(self) -> str:
        return flag_of(self.name)

    def expected(self, n: int | None) -> str:
        """What a good value looks like, for messages."""
        bounds = _range_text(self.lo, self.hi, self.lo_open, self.hi_open)
        unit = f" ({self.unit})" if self.unit else ""
        if self.kind == "number":
            return f"a number{bounds}{unit}"
        if self.kind == "joints":
            count = f"{n} numbers" if n else "numbers (one per joint)"
            return f"{count}{bounds}{unit} (or one for all)"
        if self.kind == "numbers":
            return f"{self.size} numbers{bounds}{unit}"
        if self.kind == "integer":
            return f"an integer{bounds}"
        if self.kind == "choice":
            return f"one of {', '.join(self.options)}"
        if self.kind == "bool":
            return "true or false"
        if self.kind == "scenarios":
            return "a list of scenario strings such as 'payload=0.25,mass_error=0.1,offset=5'"
        if self.kind == "poses":
            count = f"{n} numbers" if n else "one number per joint"
            return f"a list of poses of {count}{bounds}{unit}"
        return "a string"


def flag_of(name: str) -> str:
    return "--" + name.replace("_", "-")


def _range_text(lo, hi, lo_open, hi_open) -> str:
    if lo is not None and hi is not None:
        return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f" {'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f" {'<' if hi_open else '<='} {hi:g}"
    return ""


_CONTROLLERS = tuple(_control.CONTROLLERS)
#: What each controller is, for output lines and messages.
CONTROLLER_NAMES = {"ctc": "computed torque", "pdg": "PD + gravity", "pid": "PID",
                    "adaptive": "adaptive computed torque", "smc": "sliding mode"}
#: The controllers with an integral term (``ki``, `rrr_sym.control.INTEGRAL_CONTROLLERS`); a nonzero ``ki``
#: with any other is refused.
INTEGRAL_CONTROLLERS = tuple(_control.INTEGRAL_CONTROLLERS)

#: The seed arm's default move (deg): the paper's, (0, 20, -40) -> (90, 60, -30).
SEED_MOVE = ([0.0, 20.0, -40.0], [90.0, 60.0, -30.0])
#: The default move time (s); `default_move` lengthens it when a joint's ``qd_max`` asks for it.
DEFAULT_MOVE_TIME = 3.0

_POSITION = "deg for revolute joints (rad with --rad), m for prismatic joints"

#: Every key of a task file, in the order they are checked (``angles`` before ``q0``/``qf``, which it scales).
KEYS = {k.name: k for k in (
    Key("robot", "text", "rrr", "a bundled robot (rrr, planar2r, puma560, scara) or a folder written by python -m derive"),
    Key("angles", "choice", "deg", "unit of the revolute joints' q0/qf: deg or rad (task file; --rad on the "
        "command line); prismatic joints are always in m", options=("deg", "rad")),
    Key("q0", "joints", None, f"start joint positions: {_POSITION}; default: the seed arm rrr, the paper's "
        "(0, 20, -40) deg; any other robot, from its joint limits (see below)", metavar="Q"),
    Key("qf", "joints", None, f"final joint positions: {_POSITION}; default: rrr (90, 60, -30) deg; any other "
        "robot, from its joint limits", metavar="Q"),
    Key("start", "numbers", None, "start tool point (m), by IK", size=3, lo=-POINT_MAX, hi=POINT_MAX, unit="m",
        metavar=("X", "Y", "Z")),
    Key("target", "numbers", None, "target tool point (m), by IK", size=3, lo=-POINT_MAX, hi=POINT_MAX, unit="m",
        metavar=("X", "Y", "Z")),
    Key("shoulder", "choice", "front", "IK branch for --start/--target", options=("front", "back")),
    Key("elbow", "choice", "up", "IK branch for --start/--target", options=("up", "down")),
    Key("path", "choice", "joint", "the tool's path: joint (each joint moves on its profile) or line (the tool "
        "point moves on the straight line, IK at every controller sample)", options=("joint", "line")),
    Key("trajectory", "choice", "quintic", "the move's profile", options=("quintic", "cubic", "trapezoidal")),
    Key("plan", "text", None, "follow a planned motion: a plan.npz from python -m rrr_sym.plan (of this robot) "
        "instead of the move (q0, qf, start, target, path, trajectory, move_time); the duration defaults to the "
        "plan's (simulate: + 1 s)", metavar="PLAN.npz"),
    Key("move_time", "number", DEFAULT_MOVE_TIME, "duration of the move (s); default 3, or longer when a "
        "default move would exceed half a joint's qd_max", lo=0, lo_open=True, unit="s", metavar="S"),
    Key("duration", "number", 4.0, "simulated time (s); default: the move time + 1 s "
        "(tune: the move time)", lo=0, lo_open=True,
        unit="s", metavar="S"),
    Key("dt", "number", 1e-3, "integration step (s); must divide the controller period", lo=0, lo_open=True,
        unit="s", metavar="S"),
    Key("control_rate", "number", 1000.0, "controller sample rate (Hz), zero-order hold", lo=0, lo_open=True,
        unit="Hz", metavar="HZ"),
    Key("controller", "choice", "ctc", "the control law", options=_CONTROLLERS),
    Key("kp", "joints", [400.0], "proportional gains: one, or one per joint; default 400 for ctc, 100 for pdg "
        "and pid, 80 for adaptive and smc (stable at 1 kHz on the seed arm; for adaptive and smc, Kp = Kd Lambda)",
        lo=0, hi=GAIN_MAX),
    Key("kd", "joints", [40.0], "derivative gains: one, or one per joint; default 40 for ctc, 8 for pdg and pid, 4 "
        "for adaptive and smc (PD at 1 kHz needs Kd Ts (M^-1)_jj < 2; adaptive and smc: the gain K_D on s)", lo=0,
        hi=GAIN_MAX),
    Key("ki", "joints", [0.0], "integral gains (pid and ctc; pdg has none): one, or one per joint", lo=0,
        hi=GAIN_MAX),
    Key("gains", "text", None, "gains from python -m rrr_sym.tune (a [gains] table with Kp, Kd, optionally Ki, "
        "and the controller they were tuned for); --kp/--kd/--ki win over the file, the file wins over the task "
        "file's kp/kd/ki; another controller than the file's is refused", metavar="GAINS.toml"),
    Key("payload", "number", 0.0, "point mass at the tool, on the plant only", lo=0, unit="kg", metavar="KG"),
    Key("model_error", "number", 0.0, "the controller's model has every link mass and inertia tensor multiplied "
        "by (1 + E); centres of mass, motor and friction parameters unchanged", lo=-1, lo_open=True, metavar="E"),
    Key("controller_params", "text", None, "the controller's model takes these parameters (an identified.toml "
        "from python -m rrr_sym.identify: a [parameters] table of name = value overrides of the robot file); "
        "simulate's --model-error then scales the masses and inertias of that model; the plant keeps the robot "
        "file's (and --payload)", metavar="FILE"),
    Key("noise", "numbers", [0.0, 0.0], "standard deviation of the measurement noise on q and qd, SI (rad and rad/s; m and "
        "m/s for prismatic joints)",
        size=2, lo=0, metavar=("SQ", "SQD")),
    Key("seed", "integer", 0, "seed of the noise", lo=0),
    Key("limits", "bool", True, "saturate the torque at tau_max (task file; --no-limits on the command line)"),
    Key("backend", "choice", "compiled", "how the loop runs", options=("compiled", "casadi", "python")),
    Key("record_every", "integer", 1, "keep every K-th controller sample in the result (for long runs)", lo=1,
        metavar="K"),
    Key("units", "choice", None, "unit of the revolute joints in the outputs (table, CSV, figures, summary.json): "
        "deg or rad; default: as the input (angles); prismatic joints in m, forces in N, torques in N m",
        options=("deg", "rad")),
    Key("out", "text", "out", "output folder (default ./out)", metavar="DIR"),
    Key("format", "choice", "png", "figure format", options=("png", "pdf", "svg")),
    Key("animate", "bool", False, "also write arm.gif"),
    # the options of the adaptive and sliding-mode controllers (LAW_KEYS)
    Key("gamma", "number", None, "adaptive: the adaptation gain Gamma, one for every adapted parameter (default 1)",
        lo=0, lo_open=True, hi=GAIN_MAX),
    Key("adapt", "text", None, "adaptive: the adapted parameters: all (default), inertial (every link's mass, first "
        "moment and inertia), last_link (those of the last link, where a payload goes), or names separated by "
        "commas (M_3,MX_3; see the manifest's dynamic parameters)", metavar="SUBSET"),
    Key("adapt_bounds", "text", None, "adaptive: box bounds of adapted parameters, NAME=LO:HI separated by commas "
        "(M_3=0:2,MX_3=-1:inf); default: masses, diagonal inertias, armatures and viscous frictions >= 0",
        metavar="BOUNDS"),
    Key("boundary_layer", "joints", None, "smc: the boundary layer phi on s (rad/s; m/s for prismatic joints), one "
        "or one per joint; default: (Kd + K / phi) Ts max (M^-1)_jj = 1", lo=0, lo_open=True, hi=GAIN_MAX,
        metavar="PHI"),
    Key("error_bound", "number", None, "smc: the relative error bound of the controller model's inertial "
        "parameters the reaching gain K is chosen for (default 0.2)", lo=0, hi=GAIN_MAX, metavar="E"),
    Key("payload_bound", "number", None, "smc: the largest payload at the tool (kg) the controller's model does "
        "not know of, added to the bound (default 0)", lo=0, hi=GAIN_MAX, unit="kg", metavar="KG"),
    Key("eta", "number", None, "smc: the margin of the reaching condition (N m; default 0.1)", lo=0, hi=GAIN_MAX,
        metavar="ETA"),
    # the tuner's keys
    Key("scenarios", "scenarios", ["payload=0", "payload=0.25", "payload=0.5"],
        "plant variants, each 'payload=KG,mass_error=E,offset=DEG,offset_m=M' (any subset of the keys): offset "
        "starts every revolute joint that far from the reference (deg, rad with --rad), offset_m every prismatic "
        "joint (m; refused on a robot without one); default: payload=0 payload=0.25 payload=0.5", metavar="SPEC"),
    Key("objective", "choice", "mean", "mean or worst case over the scenarios", options=("mean", "worst")),
    Key("kp_bounds", "numbers", [10.0, 2500.0], "bounds on Kp (default 10 2500); initial gains outside are "
        "clipped into them", size=2, lo=0, hi=GAIN_MAX, metavar=("LO", "HI")),
    Key("kd_bounds", "numbers", [1.0, 100.0], "bounds on Kd (default 1 100); the upper one is lowered per joint "
        "to half the discrete-time stability bound 2 / (Ts max (M^-1)_jj) where that is smaller", size=2, lo=0,
        hi=GAIN_MAX, metavar=("LO", "HI")),
    Key("zeta_min", "number", None, "minimum damping ratio Kd / (2 sqrt(Kp))", lo=0, lo_open=True),
    Key("e_max", "joints", None, f"maximum tracking error at every sample, one per joint or one for all: "
        f"{_POSITION} (one for all is refused on a robot with both kinds)", lo=0, lo_open=True, metavar="E"),
    Key("max_iter", "integer", 100, "IPOPT's iteration limit (default 100; with --schedule K > 1, of each of the "
        "two solves: constant gains, then the schedule from their optimum)", lo=1, hi=100000),
    Key("weights", "numbers", [1.0, 0.0, 1e-2], "cost weights on e, ed and the feedback torque (default 1 0 0.01)",
        size=3, lo=0, metavar=("Q", "R", "W")),
    Key("parametrization", "choice", "gains", "optimise Kp, Kd or natural frequency and damping ratio",
        options=("gains", "natural")),
    Key("schedule", "integer", 1, "tune per-joint piecewise-constant Kp, Kd over this many equal segments of the "
        "run, written to gains.toml as a schedule (default 1: constant gains; at most 64)", lo=1, hi=64, metavar="K"),
    Key("smoothness", "number", 1e-2, "weight of a schedule's smoothness penalty: a step of the initial gain "
        "between two consecutive segments costs this fraction of the initial objective (default 0.01, at most 1e6; "
        "only with --schedule K > 1)", lo=0, hi=1e6,
        metavar="W"),
)}

#: The keys of ``python -m rrr_sym.plan`` whose names the other commands use otherwise (``objective``,
#: ``duration``, ``path``, ``max_iter``, ``control_rate``), and its own; the others it shares are `KEYS`'.
PLAN_KEYS = {k.name: k for k in (
    Key("via", "poses", None, f"a pose the motion passes through ({_POSITION}): one number per joint; repeat the flag "
        "for more (task file: a list of poses)", metavar="Q"),
    Key("objective", "choice", "time", "time: the shortest motion; effort: the least integral of tau^T W tau over "
        "--duration; mix: the least time_weight T + integral tau^T W tau, T free", options=("time", "effort", "mix")),
    Key("intervals", "integer", 100, "constant-acceleration intervals of the motion, at least two per leg (default "
        "100)", lo=2, hi=2000),
    Key("duration", "number", None, "the motion's duration (s), for --objective effort only", lo=1e-3, hi=1e4,
        unit="s", metavar="S"),
    Key("effort_weights", "joints", None, "W of the effort, one or one per joint (default 1 / tau_max^2)", lo=0,
        hi=1e9, metavar="W"),
    Key("time_weight", "number", 1.0, "the weight of T in --objective mix (default 1)", lo=0, lo_open=True, hi=1e9),
    Key("torque_margin", "number", 0.05, "plan within (1 - margin) tau_max, room for the closed loop's feedback "
        "(default 0.05)", lo=0, hi=0.5, metavar="M"),
    Key("velocity_margin", "number", 0.05, "plan within (1 - margin) qd_max (default 0.05)", lo=0, hi=0.5,
        metavar="M"),
    Key("path", "choice", None, "time the fixed path instead of planning a free motion: joint (the straight line "
        "in joint space from q0 to qf) or line (the tool point on the straight line from --start to --target, or "
        "between the tool points of q0 and qf)", options=("joint", "line")),
    Key("grid", "integer", 200, "grid points of the fixed-path timing (--path; default 200)", lo=2, hi=10000),
    Key("control_rate", "number", 1000.0, "the sample rate (Hz) of the loop that will follow the plan: the velocity "
        "a loop holding each sample's acceleration for a period reaches stays within qd_max (default 1000)", lo=1,
        hi=1e6, unit="Hz", metavar="HZ"),
    Key("max_iter", "integer", 500, "IPOPT's iteration limit (default 500)", lo=1, hi=100000),
)}

_TUNE_ONLY = ("scenarios", "objective", "kp_bounds", "kd_bounds", "zeta_min", "e_max", "max_iter", "weights",
              "parametrization", "schedule", "smoothness")
#: Keys of a simulate task that the tuner has no use for: its scenarios set the plant, its NLP has no noise,
#: saturation, backend or decimation, and it writes fixed figures.
#: The keys of the adaptive and sliding-mode controllers' options, by controller: refused with another one.
LAW_KEYS = {"adaptive": ("gamma", "adapt", "adapt_bounds"),
            "smc": ("boundary_layer", "error_bound", "payload_bound", "eta")}
SIMULATE_ONLY = ("payload", "model_error", "noise", "seed", "limits", "backend", "record_every", "format",
                 "animate", "units") + LAW_KEYS["adaptive"] + LAW_KEYS["smc"]
#: The keys of a simulate task, and their defaults.
SIMULATE = {name: key.default for name, key in KEYS.items() if name not in _TUNE_ONLY}
#: The keys of a tune task, and their defaults (a simulate-only key in a tune task file is refused).
TUNE = {name: key.default for name, key in KEYS.items() if name not in SIMULATE_ONLY} | {"duration": 3.0}

#: Flags set by a constant (no value) rather than from a key's value.
_CONST_FLAGS = {"angles": ("--rad", "rad", "q0/qf are in radians"),
                "limits": ("--no-limits", False, "ignore tau_max"),
                "animate": ("--animate", True, "also write arm.gif")}


def add_flags(parser: argparse.ArgumentParser, names, keys=None) -> None:
    """Add the flags of ``names`` to ``parser``; values stay strings, checked later by `resolve`.

    ``keys`` (e.g. `PLAN_KEYS`) wins over `KEYS` for the names it holds.
    """
    for name in names:
        key = (keys or {}).get(name) or KEYS[name]
        if name in _CONST_FLAGS:
            flag, const, text = _CONST_FLAGS[name]
            parser.add_argument(flag, dest=name, action="store_const", const=const, default=None, help=text)
            continue
        kwargs = {"dest": name, "help": key.help, "default": None}
        if key.kind == "choice":
            kwargs["choices"] = key.options
        if key.kind in ("joints", "scenarios"):
            kwargs["nargs"] = "+"
        elif key.kind == "poses":
            kwargs["nargs"], kwargs["action"] = "+", "append"
        elif key.kind == "numbers":
            kwargs["nargs"] = key.size
        if key.metavar is not None:
            kwargs["metavar"] = key.metavar
        parser.add_argument(key.flag, **kwargs)


# ----------------------------------------------------------------------------- reading files

def read_toml(path, what: str) -> dict:
    """A TOML file's table; `TaskError` naming the file if it cannot be read or parsed."""
    try:
        return _files.read_toml(path, what)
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
            raise TaskError(f"{path}: key 'gains': expected a table [gains], got {_inputs.describe(table)}")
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
            out[name] = _check(gain_key, table[name], f"{path}: key {prefix + name!r}", n)
    if "controller" in table:
        out["controller"] = _check(KEYS["controller"], table["controller"], f"{path}: key {prefix}controller", n)
    return out


def format_gains(controller: str, gains) -> str:
    """The text of a gains file; every gain must be a finite number (never ``inf``/``nan`` in the file).

    A `rrr_sym.control.GainSchedule` is written with ``Kp`` and ``Kd`` as one
    row per segment and ``starts`` (s), which `read_gains` refuses by name.
    """
    from rrr_sym.control import GainSchedule

    _inputs.choice(controller, _CONTROLLERS, "controller")
    if isinstance(gains, GainSchedule):
        def row(values):
            return "[" + ", ".join(repr(float(x)) for x in _inputs.vector(values, gains.n, "gains", lo=0)) + "]"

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
        values = _inputs.vector(getattr(gains, name), np.size(gains.Kp), f"gains: {name}", lo=0)
        lines.append(f"{name} = [" + ", ".join(repr(float(x)) for x in values) + "]")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- checking values

def _shown(value, from_flag: bool) -> str:
    """The value as the user wrote it: the words of a flag, or the TOML value."""
    if from_flag:
        if isinstance(value, list) and value and isinstance(value[0], list):  # a repeated flag (poses)
            return _inputs.describe(" / ".join(" ".join(v) for v in value))
        return _inputs.describe(" ".join(value) if isinstance(value, list) else value)
    return _inputs.describe(value)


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


def _check(key: Key, value, where: str, n: int | None, from_flag: bool = False):
    """``value`` checked and converted by ``key``; `TaskError` naming ``where`` otherwise."""
    try:
        if from_flag:
            value_in = _from_words(key, value)
        else:
            value_in = value
            if key.kind in ("number", "joints", "numbers", "integer") and _contains_bool(value):
                raise ValueError("booleans")
        bounds = dict(lo=key.lo, hi=key.hi, lo_open=key.lo_open, hi_open=key.hi_open)
        if key.kind == "number":
            return _inputs.number(value_in, where, **bounds)
        if key.kind == "joints":
            return _inputs.vector(value_in, n, where, broadcast=True, **bounds)
        if key.kind == "numbers":
            return _inputs.vector(value_in, key.size, where, **bounds)
        if key.kind == "integer":
            if isinstance(value_in, float):   # a task file's 4.0, refused as the flag's "4.0" is
                raise ValueError("a float")
            return _inputs.integer(value_in, where, lo=key.lo, hi=key.hi)
        if key.kind == "choice":
            return _inputs.choice(value_in, key.options, where)
        if key.kind == "bool":
            if not isinstance(value_in, bool):
                raise ValueError("not a bool")
            return value_in
        if key.kind == "poses":
            poses = value_in
            if not isinstance(poses, list) or not poses:
                raise ValueError("not a list")
            if not isinstance(poses[0], list):  # one pose written as a flat list
                poses = [poses]
            if from_flag:
                poses = [[float(v) for v in pose] for pose in poses]
            elif _contains_bool(poses):
                raise ValueError("booleans")
            return [_inputs.vector(pose, n, where, **bounds) for pose in poses]
        if key.kind == "scenarios":
            items = [value_in] if from_flag and isinstance(value_in, str) else value_in
            if not isinstance(items, list) or not items or not all(isinstance(s, str) for s in items):
                raise ValueError("not a list of strings")
            return list(items)
        if not isinstance(value_in, str) or not value_in:
            raise ValueError("not a string")
        return value_in
    except (ValueError, TypeError, OverflowError):
        raise TaskError(f"{where}: expected {key.expected(n)}, got {_shown(value, from_flag)}") from None


#: `Key`'s check of a value (``check_value(key, value, where, n, from_flag=False)``), for commands with keys of
#: their own.
check_value = _check


def parse_scenario(spec: str, where: str, angles: str = "deg") -> dict:
    """``'payload=KG,mass_error=E,offset=DEG,offset_m=M'`` (any subset) as a dict of finite numbers in range.

    ``offset`` is for the revolute joints, in ``angles`` (deg, or rad), at most
    `SCENARIO_OFFSET_MAX` deg; ``offset_m`` for the prismatic joints, in m, at
    most `SCENARIO_OFFSET_M_MAX`.  Both default to 0.
    """
    limit = SCENARIO_OFFSET_MAX if angles == "deg" else math.radians(SCENARIO_OFFSET_MAX)
    keys = {"payload": Key("payload", "number", lo=0, unit="kg"),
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
        values[name] = _check(keys[name], text.strip(), f"{where}: scenario {spec!r}: {name}", None, from_flag=True)
    return values


def scenario_offsets(values: dict, units) -> np.ndarray:
    """A parsed scenario's initial offset per joint in SI: ``offset`` on revolute joints, ``offset_m`` on prismatic.

    Parameters
    ----------
    values : dict
        `parse_scenario`'s result.
    units : rrr_sym.units.JointUnits
        The robot's joint units (the revolute unit is the task's ``angles``).

    Returns
    -------
    ndarray, shape (n,)
        rad or m per joint.
    """
    shown = np.array([values["offset_m"] if kind == "prismatic" else values["offset"] for kind in units.types])
    return units.to_si("position", shown)


# ----------------------------------------------------------------------------- the whole task

def robot_manifest(robot: str, where: str) -> dict:
    """A robot's manifest (no compiling), its ``n`` checked; `TaskError` naming ``where``."""
    from .._generated import ModelFolderError, find_model, read_manifest

    try:
        manifest = read_manifest(find_model(robot))
        _inputs.integer(manifest.get("n"), "manifest.json: n", lo=1)
        return manifest
    except (ModelFolderError, ValueError) as exc:
        raise TaskError(f"{where}: {exc}") from None


def robot_joints(robot: str, where: str) -> int:
    """The number of joints of a robot, from its manifest (no compiling); `TaskError` naming ``where``."""
    return int(robot_manifest(robot, where)["n"])


def _joint_units(manifest: dict, angles: str, where: str):
    from ..units import JointUnits

    try:
        return JointUnits(SimpleNamespace(manifest=manifest), angles=angles)
    except ValueError as exc:
        raise TaskError(f"{where}: manifest.json: {exc}") from None


def default_move(manifest: dict, robot: str, angles: str = "deg") -> tuple:
    """The default move of a robot: ``(q0, qf, move_time)``, q0/qf in the input units (see `JointUnits`).

    * The seed arm (the bundled ``rrr``): the paper's move `SEED_MOVE`,
      (0, 20, -40) -> (90, 60, -30) deg, in `DEFAULT_MOVE_TIME`.
    * Any other robot, from each joint's ``q_limits`` [lo, hi] (SI) in its
      manifest, a revolute range first clipped to [-180, 180] deg: with the
      middle ``mid = (lo + hi) / 2`` and the half-range ``r = (hi - lo) / 2``,
      ``q0 = mid - r / 4`` and ``qf = mid + r / 4`` (a move over a quarter of
      the range, centred, a quarter of the range away from either limit).
      The move time is `DEFAULT_MOVE_TIME`, or longer where a quintic's peak
      speed ``1.875 r / 2 / T`` would exceed half a joint's ``qd_max``.

    Parameters
    ----------
    manifest : dict
        The robot's ``manifest.json``.
    robot : str
        The robot as the task names it (``rrr`` is the seed arm).
    angles : {"deg", "rad"}
        The unit of revolute positions in the returned q0/qf.

    Returns
    -------
    q0, qf : ndarray, shape (n,)
    move_time : float

    Raises
    ------
    ValueError
        A joint without finite ``q_limits`` lo < hi.
    """
    units = _joint_units(manifest, angles, "default move")
    if robot == "rrr" and units.n == 3:
        q0, qf = (np.array(q) if angles == "deg" else np.radians(q) for q in SEED_MOVE)  # all revolute
        return q0, qf, DEFAULT_MOVE_TIME
    lo, hi, qd_max = [], [], []
    for j, (joint, kind) in enumerate(zip(manifest["joints"], units.types)):
        try:
            a, b = (float(x) for x in joint["q_limits"])
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"joint {j + 1} has no q_limits [lo, hi] in manifest.json to derive a default move "
                             f"from") from None
        if kind == "revolute":
            a, b = max(a, -math.pi), min(b, math.pi)
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise ValueError(f"joint {j + 1}: q_limits [{a:g}, {b:g}] in manifest.json: expected finite lo < hi "
                             f"to derive a default move from")
        lo.append(a)
        hi.append(b)
        qd_max.append(float(joint.get("qd_max") or math.inf))
    lo, hi, qd_max = np.array(lo), np.array(hi), np.array(qd_max)
    mid, r = (lo + hi) / 2, (hi - lo) / 2
    q0, qf = mid - r / 4, mid + r / 4
    peak = 1.875 * (qf - q0)  # a quintic's peak speed times its duration
    move_time = max(DEFAULT_MOVE_TIME, float(np.max(peak / (0.5 * qd_max))))
    move_time = math.ceil(move_time * 10) / 10  # a round number of tenths
    return units.show("position", q0), units.show("position", qf), move_time


def controller_name(controller: str) -> str:
    """``ctc (computed torque)``, ``pdg (PD + gravity)``, ``pid (PID)``: for output lines and messages."""
    return f"{controller} ({CONTROLLER_NAMES[controller]})"


def resolve(defaults: dict, config, flags: dict, command: str = "") -> tuple[dict, dict]:
    """Defaults, then the task file ``config`` (or None), then a gains file, then ``flags``.

    ``config`` is a task file's path, or its entries already read (a dict of
    ``name: (value, where)``, as `read_task_file` returns: a study's base task).

    ``flags`` is a dict of strings (None = not given).  Returns ``(task,
    where)``: the checked and converted values by key, and where each came
    from (``"--kp"``, ``"task.toml: key 'kp'"``, ``"G.toml: Kp"`` or
    ``"--kp (default)"``), a `Where`, for the messages of later checks.
    ``command`` (``python -m rrr_sym.tune``) names the command in messages.

    ``q0``/``qf`` are not used (None) when ``start``/``target`` are given,
    and are `default_move`'s when neither is given; they stay in the input
    units (``angles``; prismatic joints in m).  A ``gains`` file's ``Kp``,
    ``Kd``, ``Ki`` win over the task file's ``kp``, ``kd``, ``ki`` and lose to
    the flags; its ``controller`` must be the task's controller if one is
    given.  A nonzero ``ki`` with a controller without an integral term is
    refused.
    """
    # a key set by a constant flag (--rad, --no-limits) has no flag of its own name to blame
    raw = {name: (value, f"{_CONST_FLAGS[name][0]} not given (default)" if name in _CONST_FLAGS
                  else f"{flag_of(name)} (default)", False) for name, value in defaults.items()}
    if config is not None:
        entries = config if isinstance(config, dict) else read_task_file(config, set(defaults), command)
        for name, (value, where) in entries.items():
            raw[name] = (value, where, False)
    for name, value in flags.items():
        if value is not None and name in defaults:
            const = name in _CONST_FLAGS
            raw[name] = (value, KEYS[name].flag if not const else _CONST_FLAGS[name][0], not const)
    where = Where((name, w) for name, (_, w, _) in raw.items())
    task = {}
    robot_value, robot_where, robot_flag = raw["robot"]
    task["robot"] = _check(KEYS["robot"], robot_value, robot_where, None, robot_flag)
    manifest = robot_manifest(task["robot"], robot_where)
    n = int(manifest["n"])
    for name in defaults:
        if name in ("robot", "q0", "qf"):
            continue
        value, w, from_flag = raw[name]
        task[name] = None if value is None else _check(KEYS[name], value, w, n, from_flag)
    units = _joint_units(manifest, task["angles"], robot_where)
    _check_moves(task, raw, where, n, manifest)
    if task.get("plan") is not None:
        _apply_plan(task, where, manifest, units)
    if where.is_default("duration"):
        # "the move time + 1 s" (tune: the move time), whether the user or the default move set the move time
        task["duration"] = task["move_time"] + (defaults["duration"] - DEFAULT_MOVE_TIME)
    _check_relations(task, where, n, units)
    _check_joint_limits(task, where, manifest, units)
    if task.get("gains") is not None:
        _apply_gains(task, where, n, command or "python -m rrr_sym.simulate")
    _default_gains(task, where, n)
    _check_controller_uses(task, where)
    if task.get("e_max") is not None:
        _check_e_max(raw["e_max"], where, units, task["robot"])
    try:
        check_output_folder(task["out"])
    except OutputFolderError as exc:
        raise TaskError(f"{where['out']}: {exc}") from None
    task["n"] = n
    return task, where


def _check_moves(task: dict, raw: dict, where: "Where", n: int, manifest: dict) -> None:
    """``q0``/``qf``, unless the move is given by tool points (``start``/``target``), which replace them.

    Each of q0/qf not given is `default_move`'s; without both, its move time
    too where the task keeps the default move time (`resolve` sets the default duration after it).
    """
    given = [name for name in ("q0", "qf") if not where.is_default(name)]
    if task.get("start") is not None or task.get("target") is not None:
        if given:
            points = where.blame("start", "target")
            raise TaskError(f"{where[given[0]]}: give the move either as joint positions (q0, qf) or as tool "
                            f"points (start, target), not both; {points} given too")
        task["q0"] = task["qf"] = None
        return
    for name in given:
        value, w, from_flag = raw[name]
        task[name] = _check(KEYS[name], value, w, n, from_flag)
    if len(given) < 2:
        try:
            default = dict(zip(("q0", "qf", "move_time"), default_move(manifest, task["robot"], task["angles"])))
        except ValueError as exc:
            missing = [name for name in ("q0", "qf") if name not in given]
            raise TaskError(f"{where[missing[0]]}: {task['robot']}: {exc}; give --q0 and --qf (keys q0 and qf in "
                            f"a task file), or --start and --target") from None
        for name in ("q0", "qf"):
            if name not in given:
                task[name] = default[name]
        if not given and where.is_default("move_time"):
            task["move_time"] = default["move_time"]


#: The keys that give the move, which a ``plan`` replaces.
MOVE_KEYS = ("q0", "qf", "start", "target", "path", "trajectory", "move_time")


def _apply_plan(task: dict, where: "Where", manifest: dict, units) -> None:
    """The ``plan`` file's motion in place of the move: refused beside a move key, or when it is not a plan of
    this robot; its endpoints become q0/qf (input units) and its duration the move time."""
    from ..plan import read_plan

    given = [name for name in MOVE_KEYS if name in where and not where.is_default(name)]
    if given:
        raise TaskError(f"{where['plan']}: a plan file gives the whole motion, so {where[given[0]]} cannot be given "
                        f"with it; leave out {', '.join(flag_of(name) for name in given)} (or the plan)")
    try:
        plan = read_plan(task["plan"])
    except ValueError as exc:
        raise TaskError(f"{where['plan']}: {exc}") from None
    if plan.robot != manifest["name"] or plan.trajectory.n != int(manifest["n"]):
        raise TaskError(f"{where['plan']}: {task['plan']} was planned for the robot {plan.robot!r} "
                        f"({plan.trajectory.n} joints), not {manifest['name']!r} ({where['robot']}); plan the motion "
                        f"for {manifest['name']}")
    q0, _, _ = plan.trajectory.evaluate(plan.trajectory.t0)
    qf, _, _ = plan.trajectory.evaluate(plan.trajectory.t0 + plan.duration)
    task["q0"], task["qf"] = units.show("position", q0), units.show("position", qf)
    where["q0"] = where["qf"] = f"the plan {task['plan']} ({where['plan']})"
    task["move_time"] = plan.duration
    where["move_time"] = f"the plan {task['plan']}"


#: Slack (rad or m) of the joint-limit check of q0/qf: the manifests round pi to 3.14159.
LIMIT_SLACK = 1e-5


def outside_limits(q, manifest: dict):
    """The first joint of ``q`` (SI, shape (n,)) outside its manifest ``q_limits``: ``(j, lo, hi)``, or None.

    Parameters
    ----------
    q : ndarray, shape (n,)
        Joint positions (rad or m).
    manifest : dict
        The robot's ``manifest.json``; a joint without ``q_limits`` is not checked.
    """
    for j, joint in enumerate(manifest.get("joints", [])):
        limits = joint.get("q_limits")
        if not isinstance(limits, (list, tuple)) or len(limits) != 2:
            continue
        lo, hi = float(limits[0]), float(limits[1])
        if not lo - LIMIT_SLACK <= q[j] <= hi + LIMIT_SLACK:
            return j, lo, hi
    return None


def limits_text(j: int, lo: float, hi: float, units) -> str:
    """``[-180, 180] deg``: joint ``j``'s limits (SI) in ``units`` (a `JointUnits`)."""
    scale, unit = units.scale("position")[j], units.label("position", j)
    return f"[{lo * scale:.6g}, {hi * scale:.6g}] {unit}"


def _check_joint_limits(task: dict, where: "Where", manifest: dict, units) -> None:
    """q0/qf within each joint's ``q_limits`` (SI, in the manifest), where the manifest gives them."""
    for name in ("q0", "qf"):
        if task[name] is None:
            continue
        found = outside_limits(units.to_si("position", task[name]), manifest)
        if found is not None:
            j = found[0]
            raise TaskError(f"{where[name]}: joint {j + 1} at {task[name][j]:g} {units.label('position', j)} is "
                            f"outside its limits {limits_text(*found, units)} (q_limits of {task['robot']})")


def _numbers(values) -> str:
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"


def _apply_gains(task: dict, where: "Where", n: int, command: str = "python -m rrr_sym.simulate") -> None:
    """The gains file's layer: its Kp, Kd, Ki over the task file's, under the flags; its controller must be the task's."""
    path = task["gains"]
    try:
        gains = read_gains(path, n, command)
    except TaskError as exc:
        raise TaskError(f"{where['gains']}: {exc}") from None
    if "controller" in gains:
        tuned_for = gains["controller"]
        if not where.is_default("controller") and task["controller"] != tuned_for:
            raise TaskError(f"{where['controller']}: {task['controller']} asked for, but the gains file {path} "
                            f"({where['gains']}) was tuned for {controller_name(tuned_for)}: drop the controller "
                            f"or give gains tuned for {task['controller']}")
        task["controller"] = tuned_for
        where["controller"] = f"{path}: controller"
    for name, file_key in (("kp", "Kp"), ("kd", "Kd"), ("ki", "Ki")):
        if file_key not in gains or where.is_flag(name):
            continue
        task[name] = gains[file_key]
        where[name] = f"{path}: {file_key}"


def _default_gains(task: dict, where: "Where", n: int) -> None:
    """Kp and Kd that no layer gave: `DEFAULT_GAINS` of the task's controller."""
    if "controller" not in task:
        return
    for name, value in zip(("kp", "kd"), DEFAULT_GAINS[task["controller"]]):
        if where.is_default(name):
            task[name] = np.full(n, value)


def _check_e_max(raw, where: "Where", units, robot: str) -> None:
    """One ``e_max`` for every joint is refused on a robot with both revolute and prismatic joints (deg and m)."""
    value, _, from_flag = raw
    single = np.ndim(value) == 0 or len(value) == 1
    if single and len(set(units.types)) > 1 and units.n > 1:
        labels = ", ".join(f"joint {j + 1} in {units.label('position', j)}" for j in range(units.n))
        raise TaskError(f"{where['e_max']}: {robot} has revolute and prismatic joints, so one e_max cannot be in "
                        f"both units; give one per joint ({labels}), got {_shown(value, from_flag)}")


def _check_controller_uses(task: dict, where: "Where") -> None:
    """A gain or option the controller has no use for is refused: a nonzero ``ki`` needs an integral term, the
    options of adaptive and smc (`LAW_KEYS`) need that controller."""
    if "controller" not in task:
        return
    controller = task["controller"]
    for owner, names in LAW_KEYS.items():
        for name in names:
            if task.get(name) is not None and controller != owner:
                raise TaskError(f"{where[name]}: an option of the controller {controller_name(owner)}, but the "
                                f"controller is {controller_name(controller)} ({where['controller']}); leave it "
                                f"out or use {owner}")
    if controller in LAW_KEYS and task.get("kd") is not None:
        bad = np.flatnonzero((task["kd"] == 0) & (task["kp"] > 0))
        if bad.size:
            raise TaskError(f"{where['kd']}: {controller_name(controller)} uses Lambda = kp / kd, so kd must be > 0 "
                            f"where kp > 0 (joint {bad[0] + 1}: kp {task['kp'][bad[0]]:g}, kd 0)")
    if task.get("ki") is None:
        return
    if controller not in INTEGRAL_CONTROLLERS and np.any(task["ki"] != 0):
        others = " or ".join(INTEGRAL_CONTROLLERS)
        raise TaskError(f"{where['ki']}: {controller_name(controller)} has no integral term, so ki "
                        f"{task['ki'].tolist()} would be ignored; use the controller {others} "
                        f"({where['controller']}), or ki = 0")


class Where(dict):
    """Where each value of a task came from, by key."""

    def is_default(self, name) -> bool:
        """Whether ``name`` kept the command's default (neither the task file nor a flag gave it)."""
        return self[name].endswith("(default)")

    def is_flag(self, name) -> bool:
        """Whether ``name`` came from the command line."""
        return self[name].startswith("--") and not self.is_default(name)

    def blame(self, *names) -> str:
        """The sources of ``names`` for a message about them together: the ones the user gave, else all."""
        given = [self[name] for name in names if not self.is_default(name)]
        return " / ".join(given or [self[name] for name in names])


def _check_relations(task: dict, where: dict, n: int, units) -> None:
    """The checks that involve more than one key."""
    limit = DIVERGENCE_ANGLE * units.scale("position")
    for name in ("q0", "qf"):
        if task[name] is None:  # the move is given by tool points
            continue
        big = np.abs(task[name]) > limit
        if big.any():
            j = int(np.argmax(big))
            unit = units.label("position", j)
            si = f"{DIVERGENCE_ANGLE:g} rad, " if unit == "deg" else ""
            raise TaskError(f"{where[name]}: expected {n} numbers with |q| <= {limit[j]:g} {unit} "
                            f"({si}where a simulation counts as diverged), got {task[name][j]:g} for joint {j + 1}")
    if (task.get("start") is None) != (task.get("target") is None):
        given = "start" if task.get("start") is not None else "target"
        raise TaskError(f"{where[given]}: give both --start and --target (tool points in m), or neither")
    for name in ("kp_bounds", "kd_bounds"):
        if name in task and not task[name][0] < task[name][1]:
            raise TaskError(f"{where[name]}: expected lower < upper, got {task[name][0]:g} >= {task[name][1]:g}")
    if "weights" in task and not np.any(task["weights"]):
        raise TaskError(f"{where['weights']}: expected at least one weight > 0 (all zero makes every gain optimal), "
                        f"got {task['weights'].tolist()}")
    if "scenarios" in task:
        task["scenarios"] = [(spec, parse_scenario(spec, where["scenarios"], task["angles"]))
                             for spec in task["scenarios"]]
        for spec, values in task["scenarios"]:
            for name, kind in (("offset", "revolute"), ("offset_m", "prismatic")):
                if values[name] and kind not in units.types:
                    other = "offset_m (m)" if name == "offset" else "offset (deg, or rad with --rad)"
                    raise TaskError(f"{where['scenarios']}: scenario {spec!r}: {name}: {task['robot']} has no "
                                    f"{kind} joint to offset; use {other}")
    if task.get("zeta_min") is not None and task.get("parametrization") == "natural" and task["zeta_min"] >= 5.0:
        raise TaskError(f"{where['zeta_min']}: expected a damping ratio < 5 with parametrization natural "
                        f"(its upper bound), got {task['zeta_min']:g}")
    # the controller period and the integration step: whole steps, at least one period
    Ts = 1.0 / task["control_rate"]
    substeps = Ts / task["dt"]
    if task["dt"] > Ts * (1 + 1e-9) or abs(substeps - round(substeps)) > 1e-6 * substeps:
        raise TaskError(f"{where.blame('dt', 'control_rate')}: expected an integration step dt that divides the "
                        f"controller period 1/control_rate = {Ts:g} s into whole steps, got dt = {task['dt']:g}")
    if task["duration"] * task["control_rate"] < 0.5:
        raise TaskError(f"{where.blame('duration', 'control_rate')}: expected a duration of at least one "
                        f"controller period (1/control_rate = {Ts:g} s), got {task['duration']:g} s")


class Stop:
    """How a run was asked to stop: Ctrl-C (``interrupted``) or SIGTERM (``terminated``).

    `run_command`'s signal handlers set the event before they raise, so that
    the exit code says what happened whatever exception then unwinds the run:
    a library may catch the KeyboardInterrupt and drop it (CasADi's function
    calls do), or replace it while cleaning up (matplotlib's animation writer
    raises IndexError from its ``finish`` when the SystemExit of SIGTERM
    arrives before the first frame).
    """

    def __init__(self):
        self.interrupted = threading.Event()
        self.terminated = threading.Event()

    def check(self) -> None:
        """Raise (KeyboardInterrupt, or SystemExit(143)) if a signal arrived, perhaps dropped on the way."""
        if self.terminated.is_set():
            raise SystemExit(128 + signal.SIGTERM)
        if self.interrupted.is_set():
            raise KeyboardInterrupt


def checkpoint(stop: Stop) -> None:
    """``stop.check()``: the last step before outputs are moved into place."""
    stop.check()


@contextlib.contextmanager
def _signals_recorded(stop: Stop):
    """Inside the block, SIGINT sets ``stop.interrupted`` and raises KeyboardInterrupt; SIGTERM sets
    ``stop.terminated`` and raises SystemExit(143) (so ``finally`` clauses clean up)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_sigint(signum, frame):
        stop.interrupted.set()
        raise KeyboardInterrupt

    def on_sigterm(signum, frame):
        stop.terminated.set()
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGINT, on_sigint), signal.signal(signal.SIGTERM, on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous[0])
        signal.signal(signal.SIGTERM, previous[1])


def _missing_folders(path: pathlib.Path) -> list[pathlib.Path]:
    """``path`` and its parents that do not exist yet, deepest first."""
    missing = []
    while not path.exists() and path.parent != path:
        missing.append(path)
        path = path.parent
    return missing


@contextlib.contextmanager
def staged_outputs(out, prefix: str, stop: Stop):
    """`rrr_sym._files.staged_files` for a command: yields the temporary folder inside ``out``.

    Nothing is moved into ``out`` after a signal (``stop.check()`` before the
    move, and the signals are recorded while writing, in place of
    ``staged_files``' own SIGTERM handler); on any failure the folders this
    run created for ``out`` are removed again if they are empty.
    """
    out = pathlib.Path(out)
    created = _missing_folders(out.absolute())
    try:
        with _files.staged_files(out, prefix) as tmp:
            with _signals_recorded(stop):
                yield tmp
                stop.check()
    except BaseException:
        for folder in created:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty: a file someone else wrote there stays
        raise


def _caused_by(exc: BaseException | None, kind, code=None) -> bool:
    """Whether ``exc`` is, or arose while handling, an exception of ``kind`` (a SystemExit with ``code``)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, kind) and (code is None or getattr(exc, "code", None) == code):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def _warning_line(message, category, filename, lineno, line=None) -> str:
    return f"warning: {message}\n"


def run_command(command) -> int:
    """Run ``command(stop)`` and turn how it ends into an exit code, with a one-line message and no traceback.

    0 done; 1 the run failed (a simulation diverged, the optimisation or the planning failed,
    no C compiler where one was required, the outputs could not be written);
    2 bad input (`TaskError`, ValueError, argparse's errors); 130 Ctrl-C
    (``interrupted``); 143 SIGTERM (``terminated``) — these two whatever
    exception the signal turned into on its way out; argparse's SystemExit
    keeps its code. ``stop`` is a `Stop`: the command writes its outputs with
    `staged_outputs`, which refuses to move them into place after a signal.
    Warnings are printed as one line ``warning: <message>``.
    """
    stop = Stop()
    sigterm = 128 + signal.SIGTERM
    previous_format = warnings.formatwarning
    warnings.formatwarning = _warning_line
    try:
        with _signals_recorded(stop):  # before the imports below: they take a second, and Ctrl-C may come then
            from .. import CompileError
            from ..plan import PlanningFailed
            from ..simulate import SimulationDiverged
            from ..sweep import StudyFailed
            from ..tune import OptimizationFailed

            command(stop)
            stop.check()
    except BaseException as exc:
        if stop.terminated.is_set() or _caused_by(exc, SystemExit, sigterm):
            print("terminated", file=sys.stderr)
            return sigterm
        if stop.interrupted.is_set() or _caused_by(exc, KeyboardInterrupt):
            print("interrupted", file=sys.stderr)
            return 130
        if isinstance(exc, SystemExit):  # argparse: --help (0) or a usage error (2), already printed
            return 0 if exc.code is None else exc.code
        from .. import CompileError
        from ..plan import PlanningFailed
        from ..simulate import SimulationDiverged
        from ..sweep import StudyFailed
        from ..tune import OptimizationFailed

        if isinstance(exc, (SimulationDiverged, OptimizationFailed, PlanningFailed, CompileError, StudyFailed)):
            print(f"error: {exc}", file=sys.stderr)
            return 1
        if isinstance(exc, ValueError):  # TaskError, and the library's own checks of the task's values
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, OSError):  # the output folder became unwritable during the run (it was checked before)
            print(f"error: cannot write the outputs: {exc}", file=sys.stderr)
            return 1
        raise  # a bug: its traceback is what a report needs
    finally:
        warnings.formatwarning = previous_format
    return 0
