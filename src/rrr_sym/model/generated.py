"""Finding and checking the folders that ``python -m derive`` writes.

A model folder holds ``manifest.json``, ``<name>.c``/``<name>.h`` and
``casadi/*.casadi``.  Bundled robots live in ``generated/`` of a source
checkout, or in the installed package (``rrr_sym/generated``).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import pathlib
import re

import casadi

from .._core.hashing import input_hash
from .._core.rules import LIMITS
from ..errors import InputError

__all__ = ["ModelFolderError", "find_model", "read_manifest", "bundled_robots", "dynamic_parameter_names"]

REGENERATE = "run `make derive` (or `python -m derive ROBOT.toml --out DIR`) to regenerate it"
_C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

#: The functions ``derive`` generates: their joint inputs (``p`` follows) and the output's shape for n joints
#: and n_b base parameters.  The runtime sizes its C buffers from these, so a manifest must agree with them
#: exactly.
FUNCTIONS = {
    "mass_matrix": (("q",), lambda n, nb: [n, n]),
    "coriolis_matrix": (("q", "qd"), lambda n, nb: [n, n]),
    "gravity": (("q",), lambda n, nb: [n, 1]),
    "friction": (("qd",), lambda n, nb: [n, 1]),
    "nonlinear_effects": (("q", "qd"), lambda n, nb: [n, 1]),
    "inverse_dynamics": (("q", "qd", "qdd"), lambda n, nb: [n, 1]),
    "forward_dynamics": (("q", "qd", "tau"), lambda n, nb: [n, 1]),
    "tool_pose": (("q",), lambda n, nb: [4, 4]),
    "jacobian": (("q",), lambda n, nb: [6, n]),
    "frame_origins": (("q",), lambda n, nb: [n + 2, 3]),
    "kinetic_energy": (("q", "qd"), lambda n, nb: [1, 1]),
    "potential_energy": (("q",), lambda n, nb: [1, 1]),
    "regressor": (("q", "qd", "qdd"), lambda n, nb: [n, PER_JOINT * n]),
    "regressor_sl": (("q", "qd", "qr_d", "qr_dd"), lambda n, nb: [n, PER_JOINT * n]),
    "dynamic_parameters": ((), lambda n, nb: [PER_JOINT * n, 1]),
    "regressor_base": (("q", "qd", "qdd"), lambda n, nb: [n, nb]),
}
#: Dynamic parameters per joint, in this order (``M_1, MX_1, ..., FCN_1, M_2, ...``).
DYNAMIC_PARAMETERS = ("M", "MX", "MY", "MZ", "LXX", "LYY", "LZZ", "LXY", "LYZ", "LXZ", "IA", "FV", "FCP", "FCN")
PER_JOINT = len(DYNAMIC_PARAMETERS)
#: Ranges of the joints' entries: the robot file's (`rrr_sym._core.rules.LIMITS`, which derive/description.py
#: checks), as (lowest, highest, lowest excluded).
JOINT_LIMITS = {key: (*LIMITS[kind][:2], key in ("qd_max", "tau_max")) for key, kind in (
    ("a", "length"), ("d", "length"), ("alpha", "angle"), ("theta", "angle"),
    ("q_limits", "q_limits"), ("qd_max", "qd_max"), ("tau_max", "tau_max"))}
JOINT_TYPES = ("revolute", "prismatic")

#: The rrr_sym package folder (this module is rrr_sym/model/generated.py).
_PACKAGE = pathlib.Path(__file__).resolve().parents[1]
_CHECKOUT = _PACKAGE.parents[1]
#: Running from a source checkout (src layout), where generated/ sits beside derive/.
_IN_CHECKOUT = _PACKAGE == _CHECKOUT / "src" / "rrr_sym" and (_CHECKOUT / "generated").is_dir()


class ModelFolderError(InputError):
    """A model folder that is missing, incomplete, edited by hand or stale."""


def _bundled_roots() -> list[pathlib.Path]:
    roots = []
    if _IN_CHECKOUT:
        roots.append(_CHECKOUT / "generated")
    if (_PACKAGE / "generated").is_dir():
        roots.append(_PACKAGE / "generated")
    return roots


def bundled_robots() -> list[str]:
    """Names of the robots that ship with the package."""
    names = set()
    for root in _bundled_roots():
        names |= {p.parent.name for p in root.glob("*/manifest.json")}
    return sorted(names)


def find_model(name_or_path) -> pathlib.Path:
    """The folder of a bundled robot name, or the given folder itself.

    A model folder (one with a manifest.json) of that name wins over a
    bundled robot; a folder without a manifest (an output folder named like
    a robot) does not hide the bundled robot of its name.
    """
    text = os.fspath(name_or_path)
    path = pathlib.Path(text)
    if (path / "manifest.json").is_file():
        return path
    bundled = [root / text for root in _bundled_roots() if (root / text / "manifest.json").is_file()]
    bare = not any(sep and sep in text for sep in (os.sep, os.altsep))
    if bundled and bare:
        return bundled[0]
    if path.is_dir():
        hidden = f" (for the bundled robot {path.name!r}, give its bare name)" if bundled else ""
        raise ModelFolderError(f"{path}: no manifest.json; expected a folder written by `python -m derive`{hidden}")
    known = ", ".join(bundled_robots()) or "none"
    raise ModelFolderError(
        f"unknown robot {text!r}: expected a bundled robot ({known}) or a folder written by `python -m derive`"
    )


def read_manifest(folder: pathlib.Path) -> dict:
    """Read a model folder's manifest and check it against the files it describes.

    Raises
    ------
    ModelFolderError
        If the manifest is unreadable or lacks a key (or has one of the wrong
        type); a generated file (``<name>.c``, ``<name>.h``, a function's
        ``casadi/*.casadi``) is not listed in ``files``, is missing or
        differs from the hash recorded there; ``n``, the parameters or their
        defaults disagree with the C (``<NAME>_NQ``, ``<NAME>_NP``,
        ``<name>_default_params``); the CasADi version differs from the one
        that wrote the functions; or (in a source checkout) the robot file or
        ``derive/`` changed since the folder was generated.  The message
        names the folder and the key, and says to run ``make derive``.
    """
    folder = pathlib.Path(folder)

    def fail(message):
        raise ModelFolderError(f"{folder}: {message}; {REGENERATE}")

    try:
        manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ModelFolderError(f"{folder}: cannot read manifest.json ({exc}); {REGENERATE}") from None
    if not isinstance(manifest, dict):
        fail("manifest.json: expected a JSON object")
    versions = manifest.get("versions")
    written = versions.get("casadi") if isinstance(versions, dict) else None
    if written != casadi.__version__:
        fail(f"generated with CasADi {written}, but CasADi {casadi.__version__} is installed")
    _check_structure(manifest, fail)
    name = manifest["name"]
    files = manifest["files"]
    needed = [f"{name}.c", f"{name}.h", *(f["casadi_file"] for f in manifest["functions"])]
    for rel in needed:
        if rel not in files:
            fail(f"manifest.json: key 'files' does not list {rel}, so it cannot be checked")
    for rel, digest in sorted(files.items()):
        path = folder / rel
        if pathlib.PurePosixPath(rel).is_absolute() or ".." in pathlib.PurePosixPath(rel).parts:
            fail(f"manifest.json: key 'files' lists {rel!r}, outside the folder")
        if not path.is_file():
            fail(f"{rel} is missing")
        if not isinstance(digest, str) or hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            fail(f"{rel} differs from what derive wrote (edited?)")
    _check_against_c(folder, manifest, fail)
    robot_file = _CHECKOUT / "derive" / "robots" / str(manifest.get("robot_file", ""))
    if _IN_CHECKOUT and folder.parent == _CHECKOUT / "generated" and robot_file.is_file():
        if input_hash(robot_file.read_bytes(), _CHECKOUT / "derive") != manifest.get("input_sha256"):
            fail(f"stale, derive/robots/{robot_file.name}, derive/ or rrr_sym/_core/ changed since it was "
                 "generated")
    return manifest


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check_structure(m: dict, fail) -> None:
    """Every key the runtime reads, present with the right type."""
    def need(key, ok, expected, where="manifest.json: "):
        value = m.get(key) if isinstance(m, dict) else None
        if key not in m or not ok(value):
            found = "nothing" if key not in m else f"{json.dumps(value)[:60]}"
            fail(f"{where}key {key!r}: expected {expected}, got {found}")
        return value

    name = need("name", lambda v: isinstance(v, str) and _C_NAME.match(v), "a C identifier (it prefixes C symbols)")
    n = need("n", lambda v: _is_int(v) and v >= 1, "an integer >= 1 (the number of joints)")
    need("files", lambda v: isinstance(v, dict) and v, "the generated files and their sha256 (a non-empty object)")
    params = need("parameters", lambda v: isinstance(v, list) and v, "a non-empty list of parameters")
    for k, p in enumerate(params):
        if not (isinstance(p, dict) and isinstance(p.get("name"), str) and _C_NAME.match(p["name"])
                and _is_number(p.get("default"))):
            fail(f"manifest.json: key 'parameters', entry {k}: expected a name (a C identifier) and a finite "
                 f"default, got {json.dumps(p)[:80]}")
    joints = need("joints", lambda v: isinstance(v, list) and len(v) == n, f"a list of {n} joints (n = {n})")
    for k, j in enumerate(joints):
        _check_joint(k, j, fail)
    base = m.get("base_parameters")
    nb = len(base["names"]) if isinstance(base, dict) and isinstance(base.get("names"), list) else None
    functions = need("functions", lambda v: isinstance(v, list) and v, "a non-empty list of functions")
    seen = set()
    for k, f in enumerate(functions):
        where = f"manifest.json: key 'functions', entry {k}"
        if not isinstance(f, dict):
            fail(f"{where}: expected an object, got {json.dumps(f)[:60]}")
        fname = f.get("name")
        if not (isinstance(fname, str) and _C_NAME.match(fname)) or fname in seen:
            fail(f"{where}: key 'name': expected a unique C identifier, got {json.dumps(fname)}")
        seen.add(fname)
        if f.get("c_function") != f"{name}_{fname}":
            fail(f"{where} ({fname}): key 'c_function': expected {name}_{fname}, got {json.dumps(f.get('c_function'))}")
        if f.get("casadi_file") != f"casadi/{fname}.casadi":
            fail(f"{where} ({fname}): key 'casadi_file': expected casadi/{fname}.casadi, "
                 f"got {json.dumps(f.get('casadi_file'))}")
        if fname not in FUNCTIONS:
            fail(f"{where}: key 'name': {fname!r} is not a function derive generates (expected one of "
                 f"{', '.join(FUNCTIONS)})")
        joint_inputs, shape_of = FUNCTIONS[fname]
        expected = [{"name": a, "size": n} for a in joint_inputs] + [{"name": "p", "size": len(params)}]
        inputs = f.get("inputs")
        if not (isinstance(inputs, list) and [
                {"name": a.get("name"), "size": a.get("size")} if isinstance(a, dict) else a for a in inputs
        ] == expected and all(_is_int(a["size"]) for a in inputs)):
            fail(f"{where} ({fname}): key 'inputs': expected {json.dumps(expected)} (n = {n}, "
                 f"{len(params)} parameters), got {json.dumps(inputs)[:120]}")
        shape = f.get("output", {}).get("shape") if isinstance(f.get("output"), dict) else None
        if nb is None and fname == "regressor_base":
            continue  # its width is the number of base parameters, whose key is reported below
        if not (isinstance(shape, list) and all(_is_int(x) for x in shape) and shape == shape_of(n, nb)):
            sizes = f"n = {n}, {nb} base parameters" if fname == "regressor_base" else f"n = {n}"
            fail(f"{where} ({fname}): key 'output': expected the shape {shape_of(n, nb)} ({sizes}), "
                 f"got {json.dumps(shape)[:60]}")
    missing = [f for f in FUNCTIONS if f not in seen]
    if missing:
        fail(f"manifest.json: key 'functions' lacks {', '.join(missing)} (expected exactly the functions derive "
             f"generates: {', '.join(FUNCTIONS)})")
    _check_dynamic_parameters(m, n, fail)


def dynamic_parameter_names(n: int) -> tuple:
    """``M_1, MX_1, ..., FCN_1, M_2, ..., FCN_n``: the 14 n dynamic parameters in order."""
    return tuple(f"{stem}_{i}" for i in range(1, n + 1) for stem in DYNAMIC_PARAMETERS)


def _check_dynamic_parameters(m: dict, n: int, fail) -> None:
    """``dynamic_parameters`` (the 14 n names in order, each with a unit and a description) and
    ``base_parameters`` (names, kept columns, ``K`` with a 1 at each kept column, expressions)."""
    names = dynamic_parameter_names(n)
    entries = m.get("dynamic_parameters")
    if not (isinstance(entries, list) and all(isinstance(e, dict) for e in entries)
            and [e.get("name") for e in entries] == list(names) and all(isinstance(e.get("unit"), str) and isinstance(e.get("description"), str) for e in entries)):
        found = "nothing" if "dynamic_parameters" not in m else json.dumps(entries)[:80]
        fail(f"manifest.json: key 'dynamic_parameters': expected {len(names)} entries named {names[0]}, "
             f"{names[1]}, ..., {names[-1]}, each with a unit and a description, got {found}")
    base = m.get("base_parameters")
    where = "manifest.json: key 'base_parameters'"
    if not isinstance(base, dict):
        fail(f"{where}: expected an object with names, columns, K and expressions, got "
             f"{'nothing' if 'base_parameters' not in m else json.dumps(base)[:60]}")
    nb = len(base.get("names")) if isinstance(base.get("names"), list) else 0
    checks = {
        "names": lambda v: isinstance(v, list) and v and all(isinstance(x, str) and _C_NAME.match(x) for x in v)
        and len(set(v)) == len(v),
        "columns": lambda v: isinstance(v, list) and len(v) == nb and all(_is_int(x) and 0 <= x < len(names) for x in v)
        and v == sorted(set(v)),
        "K": lambda v: isinstance(v, list) and len(v) == nb and all(
            isinstance(row, list) and len(row) == len(names) and all(_is_number(x) for x in row) for row in v),
        "expressions": lambda v: isinstance(v, list) and len(v) == nb and all(isinstance(x, str) for x in v),
    }
    expected = {"names": "a non-empty list of unique identifiers",
                "columns": f"{nb} increasing column indices in [0, {len(names)})",
                "K": f"{nb} rows of {len(names)} finite numbers", "expressions": f"{nb} strings"}
    for key, ok in checks.items():
        if not ok(base.get(key)):
            found = "nothing" if key not in base else json.dumps(base.get(key))[:60]
            fail(f"{where}: key {key!r}: expected {expected[key]}, got {found}")
    for r, c in enumerate(base["columns"]):
        if base["K"][r][c] != 1:
            fail(f"{where}: key 'K': row {r} ({base['names'][r]}) should hold 1 at its column {c}, "
                 f"got {base['K'][r][c]!r}")


def _check_joint(k: int, j, fail) -> None:
    """One entry of ``joints``: the type, the DH constants and the limits, in the robot file's ranges."""
    where = f"manifest.json: key 'joints', joint {k + 1}"
    if not isinstance(j, dict):
        fail(f"{where}: expected an object, got {json.dumps(j)[:60]}")
    if j.get("type") not in JOINT_TYPES:
        fail(f"{where}: key 'type': expected one of {', '.join(JOINT_TYPES)}, got "
             f"{'nothing' if 'type' not in j else json.dumps(j['type'])[:40]}")
    for key, (lo, hi, lo_open) in JOINT_LIMITS.items():
        value = j.get(key)
        values = value if key == "q_limits" else [value]
        shape_ok = isinstance(value, list) and len(value) == 2 if key == "q_limits" else True
        ok = shape_ok and all(_is_number(x) and (lo < x if lo_open else lo <= x) and x <= hi for x in values)
        if not ok:
            what = "[lower, upper], 2 finite numbers" if key == "q_limits" else "a finite number"
            bound = f"{'>' if lo_open else '>='} {lo:g} and <= {hi:g}"
            found = "nothing" if key not in j else json.dumps(value)[:60]
            fail(f"{where}: key {key!r}: expected {what} {bound}, got {found}")
    if not j["q_limits"][0] < j["q_limits"][1]:
        fail(f"{where}: key 'q_limits': expected [lower, upper] with lower < upper, got {j['q_limits']}")


def _check_against_c(folder: pathlib.Path, m: dict, fail) -> None:
    """n, the parameter count and the defaults, as the C (which the compiled backend runs) has them."""
    name, n, params = m["name"], m["n"], m["parameters"]
    NAME = name.upper()
    header = (folder / f"{name}.h").read_text(encoding="utf-8", errors="replace")
    for macro, expected, key in ((f"{NAME}_NQ", n, "n"), (f"{NAME}_NP", len(params), "parameters")):
        found = re.search(rf"^#define {macro} (\d+)\s*$", header, re.M)
        if found is None:
            fail(f"{name}.h does not define {macro}")
        if int(found.group(1)) != expected:
            fail(f"manifest.json: key {key!r} says {expected}{'' if key == 'n' else ' parameters'}, "
                 f"but {name}.h has {macro} {found.group(1)}")
    source = (folder / f"{name}.c").read_text(encoding="utf-8", errors="replace")
    block = re.search(rf"{name}_default_params\[{NAME}_NP\] = \{{(.*?)\}};", source, re.S)
    if block is None:
        fail(f"{name}.c does not define {name}_default_params")
    values = re.findall(r"^\s*([-+0-9.eE]+|NAN|INFINITY|-INFINITY),\s*/\* (\w+) \*/", block.group(1), re.M)
    if [v[1] for v in values] != [p["name"] for p in params]:
        fail(f"manifest.json: key 'parameters': the names differ from {name}.c's {name}_default_params")
    for (text, pname), p in zip(values, params):
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if value != float(p["default"]):
            fail(f"manifest.json: key 'parameters': the default of {pname} is {p['default']!r}, but {name}.c "
                 f"has {text} (edited?)")
