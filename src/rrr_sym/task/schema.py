"""The task's schema: every key of a task file, its flag, its check, and the `Task` that holds the values.

A task is what one run of ``simulate`` or ``tune`` (or one group of a
study) does: the robot, the move, the controller and its gains, the
timing, the plant's variant and the outputs.  Each key is a `Key` (kind,
default, range, unit, help text), in `KEYS` (and `PLAN_KEYS` for the
planner's own); `SIMULATE` and `TUNE` are the keys of each command with
their defaults.  `rrr_sym.task.resolve` reads the layers into a `Task` and
a `Where`.
"""
from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

from .. import control as _control
from .._core.rules import LIMITS
from ..errors import InputError
from ..model.generated import bundled_robots

#: The largest payload a robot file may hold (kg): a task's payload adds to it, and the sum keeps the rule.
PAYLOAD_MAX = LIMITS["payload"][1]

#: A reference beyond this (rad or m) is divergence by `rrr_sym.simulate.DIVERGENCE_BOUND`'s measure.
DIVERGENCE_ANGLE = 1.0e3
#: Largest initial offset (deg) a tuning scenario may start from: more than half a turn is not a disturbance.
SCENARIO_OFFSET_MAX = 180.0
#: Largest initial offset (m) of a prismatic joint in a tuning scenario.
SCENARIO_OFFSET_M_MAX = 1.0
#: Largest gain: the control module's (`rrr_sym.control`).
GAIN_MAX = _control.GAIN_MAX
#: Largest tool point coordinate (m) accepted for --start/--target (IK decides what is reachable).
POINT_MAX = 1.0e3


class TaskError(InputError):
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
        """The key's flag: ``--move-time`` for ``move_time``."""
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
    """The flag of a task-file key: ``--move-time`` for ``move_time``."""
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
#: What each controller is, for output lines and messages (`rrr_sym.control.CONTROLLER_NAMES`' short names).
CONTROLLER_NAMES = {name: words.short for name, words in _control.CONTROLLER_NAMES.items()}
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
    Key("robot", "text", "rrr", f"a bundled robot ({', '.join(bundled_robots())}) or a folder written by python -m "
        "derive"),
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
    Key("kp", "joints", [400.0], "proportional gains: one, or one per joint; default from the robot: the error "
        "dynamics e'' + 2w e' + w^2 e = 0, w = 20 rad/s (pdg, pid: 40): 400 for ctc, w^2 m_j for the others "
        "(m_j the joint's smallest inertia along the move; adaptive and smc: Kp = Kd Lambda, Lambda = w); "
        "defaults whose sampled loop is unstable are refused, with stable gains to give", lo=0, hi=GAIN_MAX),
    Key("kd", "joints", [40.0], "derivative gains: one, or one per joint; default from the robot: 40 for ctc, "
        "2w m_j for pdg and pid, w m_j for adaptive and smc (their gain K_D on s); see --kp", lo=0,
        hi=GAIN_MAX),
    Key("ki", "joints", [0.0], "integral gains (pid and ctc; pdg has none): one, or one per joint", lo=0,
        hi=GAIN_MAX),
    Key("gains", "text", None, "gains from python -m rrr_sym.tune (a [gains] table with Kp, Kd, optionally Ki, "
        "and the controller they were tuned for); --kp/--kd/--ki win over the file, the file wins over the task "
        "file's kp/kd/ki; another controller than the file's is refused", metavar="GAINS.toml"),
    Key("payload", "number", 0.0, "point mass at the tool, on the plant only (added to the robot file's "
        "payload; at most a robot file's 1e6 kg)", lo=0, hi=PAYLOAD_MAX, unit="kg", metavar="KG"),
    Key("model_error", "number", 0.0, "the controller's model has every link mass and inertia tensor multiplied "
        "by (1 + E); centres of mass, motor and friction parameters unchanged", lo=-1, lo_open=True, metavar="E"),
    Key("controller_params", "text", None, "the controller's model takes these parameters (an identified.toml "
        "from python -m rrr_sym.identify: a [parameters] table of name = value overrides of the robot file, each "
        "held to the robot file's range, such as a mass from 0 to 1e6 kg); "
        "simulate's --model-error then scales the masses and inertias of that model; the plant keeps the robot "
        "file's (and --payload)", metavar="FILE"),
    Key("noise", "numbers", [0.0, 0.0], "standard deviation of the measurement noise on q and qd, SI (rad and rad/s; m and "
        "m/s for prismatic joints)",
        size=2, lo=0, metavar=("SQ", "SQD")),
    Key("seed", "integer", 0, "seed of the noise", lo=0),
    Key("limits", "bool", True, "saturate the torque at tau_max (task file; --no-limits on the command line)"),
    Key("position_limits", "choice", "warn", "the joint position limits (q_limits): warn (a reference outside them "
        "is refused, a joint that goes beyond them is warned of), stop (the same, and the plant meets rigid "
        "inelastic end stops at its limits) or ignore (neither)", options=("warn", "stop", "ignore")),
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
    Key("gamma", "number", None, "adaptive: the adaptation gain Gamma, one for every adapted parameter; default from the robot, "
        "the move and Kd: the adaptation's fastest rate along the move, Gamma lambda_max(Y^T Kd^-1 Y), at "
        "min(25 w, 0.5 control_rate) with w = 20 rad/s",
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
    Key("zeta_min", "number", 0.5, "the damping floor: every joint's damping ratio zeta = Kd sqrt(g) / (2 sqrt(Kp)) "
        "of its error dynamics e'' + g Kd e' + g Kp e = 0 at least this, g its entry of M^-1 M^ (ctc: 1 with an "
        "exact model) or M^-1 (pdg, pid) at its smallest over the move and the scenarios (default 0.5; 0: no "
        "floor; adaptive needs none, its zeta >= 1)", lo=0, metavar="ZETA"),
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
SIMULATE_ONLY = ("payload", "model_error", "noise", "seed", "limits", "position_limits", "backend", "record_every",
                 "format", "animate", "units") + LAW_KEYS["adaptive"] + LAW_KEYS["smc"]
#: The keys of a simulate task, and their defaults.
SIMULATE = {name: key.default for name, key in KEYS.items() if name not in _TUNE_ONLY}
#: The keys of a tune task, and their defaults (a simulate-only key in a tune task file is refused).
TUNE = {name: key.default for name, key in KEYS.items() if name not in SIMULATE_ONLY} | {"duration": 3.0}

#: Flags set by a constant (no value) rather than from a key's value: ``name: (flag, value, help)``.
CONST_FLAGS = {"angles": ("--rad", "rad", "q0/qf are in radians"),
               "limits": ("--no-limits", False, "ignore tau_max"),
               "animate": ("--animate", True, "also write arm.gif")}
#: The keys that give the move, which a ``plan`` replaces.
MOVE_KEYS = ("q0", "qf", "start", "target", "path", "trajectory", "move_time")


def controller_name(controller: str) -> str:
    """``ctc (computed torque)``, ``pdg (PD + gravity)``, ``pid (PID)``: for output lines and messages."""
    return f"{controller} ({CONTROLLER_NAMES[controller]})"


class Where(dict):
    """Where each value of a task came from, by key: ``"--kp"``, ``"task.toml: key 'kp'"``, ``"G.toml: Kp"``
    or ``"--kp (default)"``; for the messages of the checks that follow the reading."""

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


class Task(Mapping):
    """A checked task: its values by key, read-only, each also an attribute (``task.kp`` is ``task["kp"]``).

    `rrr_sym.task.resolve` returns one, beside the `Where` of its values.
    Its keys are those of the command's defaults (`SIMULATE` for simulate and
    a study's runs, `TUNE` for the tuner) and ``n``, the robot's number of
    joints; a key the command has no use for is absent (``"noise" in task``
    is False for a tune task), an optional key not given is None.  It is a
    `collections.abc.Mapping`: ``task["kp"]``, ``task.get("noise")``,
    ``dict(task)`` and ``**task`` work as on the dict it holds.

    Parameters
    ----------
    values : Mapping
        The values by key, as `resolve` checked them.
    **changes
        Values that replace (or add to) those of ``values``.

    Attributes
    ----------
    robot : str
        A bundled robot's name or a model folder.
    n : int
        The robot's number of joints.
    angles : {"deg", "rad"}
        The unit of the revolute joints' ``q0``/``qf``.
    q0, qf : ndarray, shape (n,), or None
        The move's joint positions in the input units (``angles``; prismatic
        joints in m); None when the move is given by tool points.
    start, target : ndarray, shape (3,), or None
        The move's tool points (m).
    controller : str
        One of `rrr_sym.control.CONTROLLERS`.
    kp, kd, ki : ndarray, shape (n,)
        The gains.
    duration, dt, control_rate, move_time : float
        Simulated time (s), integration step (s), controller rate (Hz), the move's duration (s).

    Notes
    -----
    `KEYS` describes every key (kind, unit, range); values are as
    `rrr_sym.task.check_value` returns them (a ``joints`` key an ndarray of
    shape (n,), a ``scenarios`` key a list of ``(spec, values)``).
    """

    __slots__ = ("_values",)

    def __init__(self, values: Mapping = (), **changes):
        object.__setattr__(self, "_values", dict(values, **changes))

    def __getitem__(self, name: str):
        return self._values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._values[name]
        except KeyError:
            raise AttributeError(f"this task has no key {name!r}") from None

    def __setattr__(self, name: str, value) -> None:
        raise AttributeError("a Task is read-only; Task.replace(...) gives one with other values")

    def __reduce__(self):
        return Task, (self._values,)

    def __repr__(self) -> str:
        return f"Task({self._values!r})"

    def replace(self, **changes) -> Task:
        """A copy with ``changes`` (``name=value``) replacing or adding values.

        Parameters
        ----------
        **changes
            The new values by key.
        """
        return Task(self._values, **changes)
