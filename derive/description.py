"""Robot description files: parse and validate a TOML file into a frozen `Robot`.

A robot file lists the links base to tip in Denavit–Hartenberg form together
with their inertial, motor and friction parameters (SI units).  Everything is
checked before any derivation starts, and every error names the file, the link
(1-based) and the key, and says what was expected.

The DH geometry (``a``, ``alpha``, ``d``, ``theta``, the tool offset) becomes
exact SymPy numbers: decimal literals are read as the rational number they
print as (``0.3`` -> ``3/10``) and angle strings such as ``"pi/2"`` or
``"90 deg"`` stay exact, so ``cos(pi/2)`` is exactly zero in the algebra.
The inertial, motor and friction values are floats: they are the defaults of
runtime parameters.

Angles
------
A number is radians.  An angle may be a string with a unit (`parse_angle`:
``"90 deg"``, ``"1.5708 rad"``, ``"pi/2"`` without one is radians): the twists
``alpha``, the offsets ``theta``, the tool's ``rpy`` and a revolute joint's
``q_limits``.  An angle without a unit beyond one turn (``|angle| > 2 pi``,
``TURN_SLACK`` allowed for a rounded 2 pi) is derived as radians with a
warning (``alpha = 90`` is likely degrees); a unit says what is meant and
silences it.  The warnings go to `Robot.warnings`, which ``python -m derive``
prints (``warning: ...``) and keeps in the manifest.

Limits
------
Every number must be finite and of a magnitude a real arm can have
(`LIMITS`, from `rrr_sym._core.rules`, the table the runtime holds its
parameter vectors to as well: lengths up to 1 km, angles up to 100 rad,
masses, inertias, friction and speeds up to 1e6 in SI units, torques up to 1e9, gravity up to
1000 m/s^2, gear ratios between 1e-6 and 1e6 in magnitude), so that no value
overflows a double in the generated code.  A robot has at most `MAX_JOINTS`
joints (the generated code grows with n^2; a 7-joint arm derives in
seconds).  Angle expressions are bounded before SymPy sees them (`MAX_ANGLE_SOURCE` characters,
`MAX_ANGLE_NODES` syntax nodes, `MAX_ANGLE_DEPTH` levels, literals up to
``1e12``, exponents up to 16 in magnitude) and every intermediate value is
checked to be a finite real of magnitude at most ``1e12``.
"""
from __future__ import annotations

import ast
import difflib
import math
import re
import tomllib
from dataclasses import dataclass, field

import sympy

from rrr_sym._core import validate
from rrr_sym._core.rules import ANGLE_TURN, INERTIA_TOL, LIMITS, MIN_GEAR_RATIO
from rrr_sym.errors import InputError

__all__ = ["DescriptionError", "Link", "Tool", "Robot", "load_robot", "parse_robot", "parse_angle"]

NAME_RE = re.compile(r"[a-z][a-z0-9_]*\Z")
CONVENTIONS = ("standard", "modified")
JOINTS = ("revolute", "prismatic")

TOP_REQUIRED = ("name", "convention", "links")
TOP_OPTIONAL = ("gravity", "tool", "description")
LINK_REQUIRED = ("joint", "a", "alpha", "d", "theta", "mass", "com", "inertia")
LINK_OPTIONAL = ("motor_inertia", "gear_ratio", "viscous", "coulomb", "q_limits", "qd_max", "tau_max")
TOOL_KEYS = ("xyz", "rpy", "payload")

#: Defaults of the optional link keys, as the robot file documents them.
LINK_DEFAULTS = {
    "motor_inertia": 0.0,
    "gear_ratio": 1.0,
    "viscous": 0.0,
    "coulomb": (0.0, 0.0),
    "q_limits": (-math.pi, math.pi),
    "qd_max": 3.0,
    "tau_max": 20.0,
}

#: Most joints a robot file may have (see the module docstring).
MAX_JOINTS = 12
#: Largest robot file read, in bytes (a 12-joint file is a few kB).
MAX_FILE_BYTES = 1 << 20
#: Longest robot name (it prefixes C symbols and names files).
MAX_NAME = 40
#: Longest description (it is printed in the equations' heading).
MAX_DESCRIPTION = 500
#: Bounds on an angle expression, checked before anything is evaluated.
MAX_ANGLE_SOURCE = 200
MAX_ANGLE_NODES = 64
MAX_ANGLE_DEPTH = 16
MAX_ANGLE_LITERAL = 1e12
MAX_ANGLE_EXPONENT = 16
#: Largest magnitude of an intermediate value of an angle expression.
MAX_ANGLE_INTERMEDIATE = 1e12
#: The units an angle string may end with, and each one's factor to radians (exact).
ANGLE_UNITS = {"deg": sympy.pi / 180, "rad": sympy.Integer(1)}
#: How far beyond one turn (rad) an angle without a unit may go unwarned: a rounded 2 pi (6.2832) is one turn.
TURN_SLACK = 1e-3

class DescriptionError(InputError):
    """A robot description file that cannot be used, with a message naming where and why."""


@dataclass(frozen=True)
class Link:
    """One joint and the link it moves.

    Geometry is exact (SymPy numbers); inertial and motor values are floats.
    ``inertia`` is the tensor about the centre of mass in link-frame axes, in
    the order ``(Ixx, Iyy, Izz, Ixy, Iyz, Ixz)``.
    """

    joint: str
    a: sympy.Expr
    alpha: sympy.Expr
    d: sympy.Expr
    theta: sympy.Expr
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]
    motor_inertia: float = 0.0
    gear_ratio: float = 1.0
    viscous: float = 0.0
    coulomb: tuple[float, float] = (0.0, 0.0)
    q_limits: tuple[float, float] = (-math.pi, math.pi)
    qd_max: float = 3.0
    tau_max: float = 20.0


@dataclass(frozen=True)
class Tool:
    """The tool point (and orientation) in the last link frame, and a payload point mass there."""

    xyz: tuple[sympy.Expr, sympy.Expr, sympy.Expr] = (sympy.Integer(0),) * 3
    rpy: tuple[sympy.Expr, sympy.Expr, sympy.Expr] = (sympy.Integer(0),) * 3
    payload: float = 0.0


@dataclass(frozen=True)
class Robot:
    """A validated robot description.

    ``warnings`` holds the messages about values that are legal but
    physically doubtful (for example an inertia that violates the triangle
    inequality, as some published models do).
    """

    name: str
    convention: str
    gravity: tuple[float, float, float]
    links: tuple[Link, ...]
    tool: Tool = field(default_factory=Tool)
    description: str = ""
    warnings: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.links)


def load_robot(path) -> Robot:
    """Read and validate a robot file.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file.

    Raises
    ------
    DescriptionError
        If the file cannot be read, is not TOML, or any value is invalid.
    """
    source = str(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise DescriptionError(f"{source}: cannot read the robot file ({exc.strerror or exc})") from None
    if len(data) > MAX_FILE_BYTES:
        raise DescriptionError(f"{source}: expected a robot file of at most {MAX_FILE_BYTES // 1024} kB, "
                               "got a larger one")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise DescriptionError(f"{source}: expected a UTF-8 text file") from None
    return parse_robot(text, source)


def parse_robot(text: str, source: str = "<robot>") -> Robot:
    """Validate the TOML text of a robot file; ``source`` names it in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(f"{source}: not valid TOML: {exc}") from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise DescriptionError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise DescriptionError(f"{source}: not valid TOML: arrays or tables nested too deeply") from None
    return _Parser(source).robot(data)


def parse_angle(text: str) -> sympy.Expr:
    """Parse an exact angle such as ``"pi/2"``, ``"-3*pi/4"``, ``"90 deg"`` or ``"1.5 rad"``, in radians.

    An expression of numbers, ``pi``, ``+ - * / **``, parentheses and
    ``sqrt(...)``, optionally followed by a unit of `ANGLE_UNITS` (``deg`` or
    ``rad``; without one it is radians).  Degrees are converted exactly
    (``"90 deg"`` is ``pi/2``, so ``cos`` of it is exactly zero).  Nothing is
    evaluated by Python.  The size of the expression is bounded before
    anything is evaluated, and every intermediate value must be a finite real
    number of moderate size (see the module docstring), so that ``"9**9**9"``
    or ``"1e308*10"`` are refused at once instead of hanging or overflowing.

    Raises
    ------
    ValueError
        If the text is not such an expression.
    """
    if not isinstance(text, str):
        raise ValueError(f"expected a string, got {_describe(text)}")
    source, unit = _split_unit(text.strip())
    if not source:
        raise ValueError("got an empty string" if unit is None else f"got the unit {unit!r} without a value")
    if len(source) > MAX_ANGLE_SOURCE:
        raise ValueError(f"got an expression of {len(source)} characters (at most {MAX_ANGLE_SOURCE})")
    shown = _short(source)
    try:
        tree = ast.parse(source, mode="eval")
    except (SyntaxError, ValueError, MemoryError, RecursionError):
        raise ValueError(f"cannot parse {shown} (expected an expression such as pi/2, optionally followed by "
                         f"{' or '.join(ANGLE_UNITS)})") from None
    nodes = sum(1 for _ in ast.walk(tree.body))
    if nodes > MAX_ANGLE_NODES:
        raise ValueError(f"cannot parse {shown}: {nodes} syntax nodes (at most {MAX_ANGLE_NODES})")
    if _depth(tree.body) > MAX_ANGLE_DEPTH:
        raise ValueError(f"cannot parse {shown}: nested more than {MAX_ANGLE_DEPTH} levels deep")
    value = _angle_node(tree.body, shown)
    return value if unit is None else _checked(value * ANGLE_UNITS[unit], shown)


def _split_unit(text: str) -> tuple[str, str | None]:
    """``("90", "deg")`` for ``"90 deg"``; ``(text, None)`` for an angle string without a unit."""
    match = re.fullmatch(r"(.*?)\s*(" + "|".join(ANGLE_UNITS) + r")", text, flags=re.DOTALL)
    return (match.group(1), match.group(2)) if match else (text, None)


def _depth(node) -> int:
    children = list(ast.iter_child_nodes(node))
    return 1 + max((_depth(c) for c in children), default=0)


def _short(text: str, limit: int = 40) -> str:
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}

#: Most bits in the numerator plus denominator of an exact intermediate value.
_MAX_RATIONAL_BITS = 4096


def _checked(value: sympy.Expr, shown: str) -> sympy.Expr:
    """``value`` if it is a finite real number of moderate size, else a ValueError."""
    if value.is_Rational:
        if value.p.bit_length() + value.q.bit_length() > _MAX_RATIONAL_BITS:
            raise ValueError(f"cannot use {shown}: an intermediate value has too many digits")
        x = complex(float(value))
    else:
        if value.has(sympy.zoo, sympy.oo, sympy.nan, -sympy.oo) or value.free_symbols:
            raise ValueError(f"cannot use {shown}: it is not a finite number")
        x = complex(value.evalf(30))
    if x.imag != 0:
        raise ValueError(f"cannot use {shown}: it is not a real number")
    if not math.isfinite(x.real) or abs(x.real) > MAX_ANGLE_INTERMEDIATE:
        raise ValueError(f"cannot use {shown}: an intermediate value exceeds {MAX_ANGLE_INTERMEDIATE:g} in "
                         "magnitude")
    return value


def _angle_node(node, shown):
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        if not math.isfinite(node.value) or abs(node.value) > MAX_ANGLE_LITERAL:
            raise ValueError(f"cannot use {shown}: the number {_short(str(node.value))[1:-1]} is not finite or "
                             f"exceeds {MAX_ANGLE_LITERAL:g} in magnitude")
        return exact_number(node.value)
    if isinstance(node, ast.Name) and node.id == "pi":
        return sympy.pi
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = _angle_node(node.operand, shown)
        return -inner if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        left, right = _angle_node(node.left, shown), _angle_node(node.right, shown)
        if isinstance(node.op, ast.Div) and right == 0:
            raise ValueError(f"division by zero in {shown}")
        if isinstance(node.op, ast.Pow):
            # the exponent is bounded before the power is formed: 9**9**9 would never finish
            e = float(right.evalf(30))
            if abs(e) > MAX_ANGLE_EXPONENT:
                raise ValueError(f"cannot use {shown}: the exponent {e:g} exceeds {MAX_ANGLE_EXPONENT} in magnitude")
            if left == 0 and e < 0:
                raise ValueError(f"division by zero in {shown}")
        return _checked(_BINOPS[type(node.op)](left, right), shown)
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "sqrt"
        and len(node.args) == 1
        and not node.keywords
    ):
        return _checked(sympy.sqrt(_angle_node(node.args[0], shown)), shown)
    raise ValueError(f"cannot parse {shown}: only numbers, pi, + - * / ** and sqrt() are allowed")


def exact_number(value) -> sympy.Expr:
    """The exact rational a TOML number stands for (``0.3`` -> ``3/10``)."""
    if isinstance(value, int):
        return sympy.Integer(value)
    return sympy.Rational(repr(float(value)))


def _is_number(value) -> bool:
    return type(value) in (int, float)


class _Parser:
    """Walks the TOML tree, with the file name at hand for every message."""

    def __init__(self, source: str):
        self.source = source
        self.warnings: list[str] = []

    def fail(self, where: str, message: str):
        raise DescriptionError(f"{self.source}: {where}{message}")

    # -- generic value checks -------------------------------------------------
    def keys(self, table: dict, required, optional, where: str):
        unknown = sorted(set(table) - set(required) - set(optional))
        if unknown:
            allowed = list(required) + list(optional)
            close = difflib.get_close_matches(unknown[0], allowed, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            more = f" and {len(unknown) - 1} more" if len(unknown) > 1 else ""
            self.fail(where, f"unknown key {_short(unknown[0])}{more}{hint}; allowed keys: {', '.join(allowed)}")
        for key in required:
            if key not in table:
                self.fail(where, f"missing key '{key}'")

    def number(self, value, where: str, key: str, *, kind=None, positive=False, nonzero=False) -> float:
        """A finite number within ``LIMITS[kind]`` (``kind`` defaults to ``key``)."""
        if not _is_number(value):
            self.fail(where, f"key '{key}': expected a number, got {_describe(value)}")
        lo, hi, unit = LIMITS[kind or key]
        if isinstance(value, int) and abs(value) >= 10**15:
            # no limit is this large; and str() of a huge integer is itself refused by Python
            self.fail(where, f"key '{key}': expected a number between {lo:g} and {hi:g}{' ' + unit if unit else ''}, "
                             f"got {_describe(value)}")
        try:
            x = validate.number(value, f"key '{key}'", lo=lo, hi=hi, lo_open=positive, unit=unit)
        except ValueError as exc:
            self.fail(where, str(exc))
        if nonzero and abs(x) < MIN_GEAR_RATIO:
            self.fail(where, f"key '{key}': expected a non-zero number of magnitude >= {MIN_GEAR_RATIO:g}, "
                             f"got {x:g}")
        return x

    def check_list(self, value, length: int, where: str, key: str) -> None:
        if not isinstance(value, list):
            self.fail(where, f"key '{key}': expected a list of {length} numbers, got {_describe(value)}")
        if len(value) != length:
            self.fail(where, f"key '{key}': expected a list of {length} numbers, got {len(value)} elements")

    def vector(self, value, length: int, where: str, key: str, *, kind=None) -> tuple[float, ...]:
        self.check_list(value, length, where, key)
        return tuple(self.number(v, where, f"{key}[{k}]", kind=kind or key) for k, v in enumerate(value))

    def exact(self, value, where: str, key: str, *, angle: bool) -> sympy.Expr:
        if angle:
            return self.angle(value, where, key)
        if not _is_number(value):
            self.fail(where, f"key '{key}': expected a number, got {_describe(value)}")
        self.number(value, where, key, kind="length")
        return exact_number(value)

    def angle(self, value, where: str, key: str, *, kind: str = "angle") -> sympy.Expr:
        """An angle in radians, exact: a number (radians) or a string `parse_angle` reads (a unit optional).

        A value without a unit beyond one turn is warned about (`check_turn`): it is likely in degrees.
        """
        lo, hi, unit = LIMITS[kind]
        unit = unit or "rad"
        if isinstance(value, str):
            try:
                expr = parse_angle(value)
            except ValueError as exc:
                self.fail(where, f"key '{key}': expected a number or an angle expression such as \"pi/2\" or "
                                 f"\"90 deg\", {exc}")
            x = float(expr)
            if not lo <= x <= hi:
                self.fail(where, f"key '{key}': expected an angle between {lo:g} and {hi:g} {unit}, got "
                                 f"{_short(value.strip())} = {x:g} {unit}")
            if _split_unit(value.strip())[1] is None:
                self.check_turn(x, where, key, value.strip())
            return expr
        if not _is_number(value):
            self.fail(where, f"key '{key}': expected a number (radians) or an angle string such as \"pi/2\" or "
                             f"\"90 deg\", got {_describe(value)}")
        if not isinstance(value, bool) and abs(value) < 10**15 and math.isfinite(value) and not lo <= value <= hi:
            hint = (f"; a number is radians: write \"{value!r} deg\" if it is in degrees"
                    if lo <= math.radians(value) <= hi else "")
            self.fail(where, f"key '{key}': expected an angle between {lo:g} and {hi:g} {unit}, got {value!r}{hint}")
        self.check_turn(self.number(value, where, key, kind=kind), where, key, repr(value))
        return exact_number(value)

    def check_turn(self, x: float, where: str, key: str, shown: str) -> None:
        """Warn about an angle given without a unit that is beyond one turn: a robot file is in radians, and
        ``alpha = 90`` is far more likely 90 degrees than 90 radians."""
        if abs(x) > ANGLE_TURN + TURN_SLACK:
            self.warnings.append(
                f"{self.source}: {where}key '{key}': {shown} has no unit and is beyond one turn (2 pi rad), so it is "
                f"read as {x:g} rad = {math.degrees(x):g} deg; write \"{shown} deg\" if it is in degrees, or "
                f"\"{shown} rad\" to keep radians (and this warning away)")

    def joint_limits(self, value, where: str, revolute: bool) -> tuple[float, float]:
        """``q_limits``: two numbers, metres for a prismatic joint; radians or angle strings for a revolute one."""
        if not revolute:
            return self.vector(value, 2, where, "q_limits")
        self.check_list(value, 2, where, "q_limits")
        limits = []
        for k, v in enumerate(value):
            if isinstance(v, str):
                limits.append(float(self.angle(v, where, f"q_limits[{k}]", kind="q_limits")))
            else:
                limits.append(self.number(v, where, f"q_limits[{k}]", kind="q_limits"))
                self.check_turn(limits[-1], where, f"q_limits[{k}]", repr(v))
        return tuple(limits)

    # -- the tables -----------------------------------------------------------
    def robot(self, data: dict) -> Robot:
        self.keys(data, TOP_REQUIRED, TOP_OPTIONAL, "")
        name = data["name"]
        if not isinstance(name, str) or not NAME_RE.match(name) or len(name) > MAX_NAME:
            self.fail("", f"key 'name': expected a name matching [a-z][a-z0-9_]* of at most {MAX_NAME} characters "
                          f"(it prefixes C symbols and names files), got {_describe(name)}")
        convention = data["convention"]
        if convention not in CONVENTIONS:
            self.fail("", f"key 'convention': expected one of {', '.join(CONVENTIONS)}, got {_describe(convention)}")
        gravity = self.vector(data.get("gravity", [0.0, 0.0, -9.81]), 3, "", "gravity")
        description = data.get("description", "")
        if not isinstance(description, str):
            self.fail("", f"key 'description': expected a string, got {_describe(description)}")
        if len(description) > MAX_DESCRIPTION:
            self.fail("", f"key 'description': expected at most {MAX_DESCRIPTION} characters, "
                          f"got {len(description)}")
        if any(ord(c) < 32 and c not in "\n\t" or ord(c) == 127 for c in description):
            self.fail("", "key 'description': expected printable text, got a control character")
        links_data = data["links"]
        if not isinstance(links_data, list) or not all(isinstance(t, dict) for t in links_data):
            self.fail("", f"key 'links': expected an array of tables ([[links]]), got {_describe(links_data)}")
        if not links_data:
            self.fail("", "key 'links': expected at least one [[links]] table, got none")
        if len(links_data) > MAX_JOINTS:
            self.fail("", f"key 'links': expected at most {MAX_JOINTS} [[links]] tables (the closed form grows "
                          f"too large beyond that), got {len(links_data)}")
        links = tuple(self.link(table, i + 1) for i, table in enumerate(links_data))
        tool = self.tool(data.get("tool", {}))
        return Robot(
            name=name,
            convention=convention,
            gravity=gravity,
            links=links,
            tool=tool,
            description=description,
            warnings=tuple(self.warnings),
        )

    def link(self, table: dict, index: int) -> Link:
        where = f"link {index}: "
        self.keys(table, LINK_REQUIRED, LINK_OPTIONAL, where)
        joint = table["joint"]
        if joint not in JOINTS:
            self.fail(where, f"key 'joint': expected one of {', '.join(JOINTS)}, got {_describe(joint)}")
        geometry = {
            key: self.exact(table[key], where, key, angle=key in ("alpha", "theta"))
            for key in ("a", "alpha", "d", "theta")
        }
        mass = self.number(table["mass"], where, "mass")
        com = self.vector(table["com"], 3, where, "com")
        inertia = self.inertia(table["inertia"], where)
        opt = {key: table.get(key, LINK_DEFAULTS[key]) for key in LINK_OPTIONAL}
        motor_inertia = self.number(opt["motor_inertia"], where, "motor_inertia")
        gear_ratio = self.number(opt["gear_ratio"], where, "gear_ratio", nonzero=True)
        viscous = self.number(opt["viscous"], where, "viscous")
        # the defaults are tuples, the file's values lists (or anything else, refused by vector)
        coulomb = self.vector(_as_list(opt["coulomb"]), 2, where, "coulomb")
        if coulomb[0] < 0 or coulomb[1] > 0:
            self.fail(where, f"key 'coulomb': expected [Tc+ >= 0, Tc- <= 0], got {list(coulomb)}")
        q_limits = self.joint_limits(_as_list(opt["q_limits"]), where, revolute=joint == "revolute")
        if not q_limits[0] < q_limits[1]:
            self.fail(where, f"key 'q_limits': expected [lower, upper] with lower < upper, got {list(q_limits)}")
        qd_max = self.number(opt["qd_max"], where, "qd_max", positive=True)
        tau_max = self.number(opt["tau_max"], where, "tau_max", positive=True)
        return Link(
            joint=joint,
            mass=mass,
            com=com,
            inertia=inertia,
            motor_inertia=motor_inertia,
            gear_ratio=gear_ratio,
            viscous=viscous,
            coulomb=coulomb,
            q_limits=q_limits,
            qd_max=qd_max,
            tau_max=tau_max,
            **geometry,
        )

    def inertia(self, value, where: str) -> tuple[float, ...]:
        """Accept [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] or a 3x3 tensor; check symmetry and PSD."""
        if isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) for r in value):
            rows = [self.vector(r, 3, where, f"inertia[{k}]", kind="inertia") for k, r in enumerate(value)]
            scale = max(1.0, max(abs(x) for r in rows for x in r))
            for i, j in ((0, 1), (1, 2), (0, 2)):
                if abs(rows[i][j] - rows[j][i]) > INERTIA_TOL * scale:
                    self.fail(
                        where,
                        f"key 'inertia': expected a symmetric tensor, got inertia[{i}][{j}] = {rows[i][j]}"
                        f" but inertia[{j}][{i}] = {rows[j][i]}",
                    )
            ixx, iyy, izz = rows[0][0], rows[1][1], rows[2][2]
            ixy, iyz, ixz = rows[0][1], rows[1][2], rows[0][2]
        else:
            if not isinstance(value, list) or len(value) != 6:
                self.fail(
                    where,
                    "key 'inertia': expected [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] (6 numbers) or a 3x3 tensor, got "
                    + (f"{len(value)} elements" if isinstance(value, list) else _describe(value)),
                )
            ixx, iyy, izz, ixy, iyz, ixz = self.vector(value, 6, where, "inertia")
        tensor = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
        eig = _symmetric_eigenvalues(tensor)
        scale = max(1e-300, max(abs(e) for e in eig))
        if min(eig) < -INERTIA_TOL * scale:
            self.fail(
                where,
                "key 'inertia': expected a positive-semidefinite tensor, got principal moments "
                + ", ".join(f"{e:.6g}" for e in eig),
            )
        a, b, c = sorted(eig)
        if a + b < c - INERTIA_TOL * scale:
            self.warnings.append(
                f"{self.source}: {where}key 'inertia': principal moments {a:.6g}, {b:.6g}, {c:.6g} violate the "
                "triangle inequality (no rigid body has them); deriving anyway, as published models do"
            )
        return (ixx, iyy, izz, ixy, iyz, ixz)

    def tool(self, table) -> Tool:
        where = "tool: "
        if not isinstance(table, dict):
            self.fail("", f"key 'tool': expected a table, got {_describe(table)}")
        self.keys(table, (), TOOL_KEYS, where)
        xyz = self.exact_vector(table.get("xyz", [0, 0, 0]), where, "xyz", angle=False)
        rpy = self.exact_vector(table.get("rpy", [0, 0, 0]), where, "rpy", angle=True)
        payload = self.number(table.get("payload", 0.0), where, "payload")
        return Tool(xyz=xyz, rpy=rpy, payload=payload)

    def exact_vector(self, value, where, key, *, angle):
        if not isinstance(value, list) or len(value) != 3:
            got = f"{len(value)} elements" if isinstance(value, list) else _describe(value)
            self.fail(where, f"key '{key}': expected a list of 3 numbers, got {got}")
        return tuple(self.exact(v, where, f"{key}[{k}]", angle=angle) for k, v in enumerate(value))


def _as_list(value):
    return list(value) if isinstance(value, tuple) else value


def _describe(value) -> str:
    """What a TOML value is, in the file's words, short enough for one line."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {_short(value)}" if value else "an empty string"
    if isinstance(value, list):
        return f"a list of {len(value)} elements"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, int) and abs(value) >= 10**15:
        return f"an integer of about {int(abs(value).bit_length() * math.log10(2)) + 1} digits"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    return f"the TOML {type(value).__name__} {_short(str(value))[1:-1]}"


def _symmetric_eigenvalues(tensor) -> list[float]:
    """Eigenvalues of a symmetric 3x3 matrix (closed form; avoids a NumPy dependency here)."""
    (a, d, f), (_, b, e), (_, _, c) = tensor
    p1 = d * d + e * e + f * f
    if p1 == 0.0:
        return sorted([a, b, c])
    q = (a + b + c) / 3.0
    p2 = (a - q) ** 2 + (b - q) ** 2 + (c - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    B = [[(tensor[i][j] - (q if i == j else 0.0)) / p for j in range(3)] for i in range(3)]
    det = (
        B[0][0] * (B[1][1] * B[2][2] - B[1][2] * B[2][1])
        - B[0][1] * (B[1][0] * B[2][2] - B[1][2] * B[2][0])
        + B[0][2] * (B[1][0] * B[2][1] - B[1][1] * B[2][0])
    )
    r = max(-1.0, min(1.0, det / 2.0))
    phi = math.acos(r) / 3.0
    e1 = q + 2.0 * p * math.cos(phi)
    e3 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return sorted([e1, 3.0 * q - e1 - e3, e3])
