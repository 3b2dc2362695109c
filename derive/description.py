"""Robot description files: parse and validate a TOML file into a frozen `Robot`.

A robot file lists the links base to tip in Denavit–Hartenberg form together
with their inertial, motor and friction parameters (SI units).  Everything is
checked before any derivation starts, and every error names the file, the link
(1-based) and the key, and says what was expected.

The DH geometry (``a``, ``alpha``, ``d``, ``theta``, the tool offset) becomes
exact SymPy numbers: decimal literals are read as the rational number they
print as (``0.3`` -> ``3/10``) and angle strings such as ``"pi/2"`` stay exact,
so ``cos(pi/2)`` is exactly zero in the algebra.  The inertial, motor and
friction values are floats: they are the defaults of runtime parameters.
"""
from __future__ import annotations

import ast
import math
import re
import tomllib
from dataclasses import dataclass, field

import sympy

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

#: Relative tolerance used for the symmetry and positive-semidefiniteness checks.
INERTIA_TOL = 1e-9


class DescriptionError(ValueError):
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
            data = fh.read()
    except OSError as exc:
        raise DescriptionError(f"{source}: cannot read the robot file ({exc.strerror})") from None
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
    return _Parser(source).robot(data)


def parse_angle(text: str) -> sympy.Expr:
    """Parse an exact angle expression such as ``"pi/2"`` or ``"-3*pi/4"``.

    Only numbers, ``pi``, ``+ - * / **``, parentheses and ``sqrt(...)`` are
    accepted; nothing is evaluated by Python.

    Raises
    ------
    ValueError
        If the text is not such an expression.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        raise ValueError(f"cannot parse {text!r}") from None
    return _angle_node(tree.body, text)


_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


def _angle_node(node, text):
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return exact_number(node.value)
    if isinstance(node, ast.Name) and node.id == "pi":
        return sympy.pi
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = _angle_node(node.operand, text)
        return -inner if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        left, right = _angle_node(node.left, text), _angle_node(node.right, text)
        if isinstance(node.op, ast.Div) and right == 0:
            raise ValueError(f"division by zero in {text!r}")
        return _BINOPS[type(node.op)](left, right)
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "sqrt"
        and len(node.args) == 1
        and not node.keywords
    ):
        return sympy.sqrt(_angle_node(node.args[0], text))
    raise ValueError(f"cannot parse {text!r}: only numbers, pi, + - * / ** and sqrt() are allowed")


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
            allowed = ", ".join(list(required) + list(optional))
            self.fail(where, f"unknown key '{unknown[0]}' (allowed keys: {allowed})")
        for key in required:
            if key not in table:
                self.fail(where, f"missing key '{key}'")

    def number(self, value, where: str, key: str, *, minimum=None, positive=False, nonzero=False) -> float:
        if not _is_number(value):
            self.fail(where, f"key '{key}': expected a number, got {_describe(value)}")
        x = float(value)
        if not math.isfinite(x):
            self.fail(where, f"key '{key}': expected a finite number, got {value}")
        if minimum is not None and x < minimum:
            self.fail(where, f"key '{key}': expected a number >= {minimum:g}, got {value}")
        if positive and x <= 0:
            self.fail(where, f"key '{key}': expected a positive number, got {value}")
        if nonzero and x == 0:
            self.fail(where, f"key '{key}': expected a non-zero number, got {value}")
        return x

    def vector(self, value, length: int, where: str, key: str) -> tuple[float, ...]:
        if not isinstance(value, list):
            self.fail(where, f"key '{key}': expected a list of {length} numbers, got {_describe(value)}")
        if len(value) != length:
            self.fail(where, f"key '{key}': expected a list of {length} numbers, got {len(value)} elements")
        return tuple(self.number(v, where, f"{key}[{k}]") for k, v in enumerate(value))

    def exact(self, value, where: str, key: str, *, angle: bool) -> sympy.Expr:
        if isinstance(value, str) and angle:
            try:
                expr = parse_angle(value)
            except ValueError as exc:
                self.fail(where, f"key '{key}': expected a number or an angle expression like \"pi/2\", {exc}")
            if expr.free_symbols or not expr.is_real or not expr.is_finite:
                self.fail(where, f"key '{key}': expected a finite real angle, got {value!r}")
            return expr
        if not _is_number(value):
            kind = "a number or an angle expression string like \"pi/2\"" if angle else "a number"
            self.fail(where, f"key '{key}': expected {kind}, got {_describe(value)}")
        self.number(value, where, key)
        return exact_number(value)

    # -- the tables -----------------------------------------------------------
    def robot(self, data: dict) -> Robot:
        self.keys(data, TOP_REQUIRED, TOP_OPTIONAL, "")
        name = data["name"]
        if not isinstance(name, str) or not NAME_RE.match(name):
            self.fail("", f"key 'name': expected a name matching [a-z][a-z0-9_]* (it prefixes C symbols), got {name!r}")
        convention = data["convention"]
        if convention not in CONVENTIONS:
            self.fail("", f"key 'convention': expected one of {', '.join(CONVENTIONS)}, got {convention!r}")
        gravity = self.vector(data.get("gravity", [0.0, 0.0, -9.81]), 3, "", "gravity")
        description = data.get("description", "")
        if not isinstance(description, str):
            self.fail("", f"key 'description': expected a string, got {_describe(description)}")
        links_data = data["links"]
        if not isinstance(links_data, list) or not all(isinstance(t, dict) for t in links_data):
            self.fail("", "key 'links': expected an array of tables ([[links]])")
        if not links_data:
            self.fail("", "key 'links': expected at least one [[links]] table, got none")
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
            self.fail(where, f"key 'joint': expected one of {', '.join(JOINTS)}, got {joint!r}")
        geometry = {
            key: self.exact(table[key], where, key, angle=key in ("alpha", "theta"))
            for key in ("a", "alpha", "d", "theta")
        }
        mass = self.number(table["mass"], where, "mass", minimum=0.0)
        com = self.vector(table["com"], 3, where, "com")
        inertia = self.inertia(table["inertia"], where)
        opt = {key: table.get(key, LINK_DEFAULTS[key]) for key in LINK_OPTIONAL}
        motor_inertia = self.number(opt["motor_inertia"], where, "motor_inertia", minimum=0.0)
        gear_ratio = self.number(opt["gear_ratio"], where, "gear_ratio", nonzero=True)
        viscous = self.number(opt["viscous"], where, "viscous", minimum=0.0)
        coulomb = self.vector(list(opt["coulomb"]), 2, where, "coulomb")
        if coulomb[0] < 0 or coulomb[1] > 0:
            self.fail(where, f"key 'coulomb': expected [Tc+ >= 0, Tc- <= 0], got {list(coulomb)}")
        q_limits = self.vector(list(opt["q_limits"]), 2, where, "q_limits")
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
            rows = [self.vector(r, 3, where, f"inertia[{k}]") for k, r in enumerate(value)]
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
        payload = self.number(table.get("payload", 0.0), where, "payload", minimum=0.0)
        return Tool(xyz=xyz, rpy=rpy, payload=payload)

    def exact_vector(self, value, where, key, *, angle):
        if not isinstance(value, list) or len(value) != 3:
            got = f"{len(value)} elements" if isinstance(value, list) else _describe(value)
            self.fail(where, f"key '{key}': expected a list of 3 numbers, got {got}")
        return tuple(self.exact(v, where, f"{key}[{k}]", angle=angle) for k, v in enumerate(value))


def _describe(value) -> str:
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a table"
    return f"{type(value).__name__} {value!r}"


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
