"""Finding and checking the folders that ``python -m derive`` writes.

A model folder holds ``manifest.json``, ``<name>.c``/``<name>.h`` and
``casadi/*.casadi``.  Bundled robots live in ``generated/`` of a source
checkout, or in the installed package (``rrr_sym/generated``).
"""
from __future__ import annotations

import hashlib
import json
import os
import pathlib

import casadi

__all__ = ["ModelFolderError", "find_model", "read_manifest", "bundled_robots"]

_PACKAGE = pathlib.Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parents[1]
#: Running from a source checkout (src layout), where generated/ sits beside derive/.
_IN_CHECKOUT = _PACKAGE == _CHECKOUT / "src" / "rrr_sym" and (_CHECKOUT / "generated").is_dir()


class ModelFolderError(ValueError):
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
    """The folder of a bundled robot name, or the given folder itself."""
    text = os.fspath(name_or_path)
    path = pathlib.Path(text)
    if (path / "manifest.json").is_file():
        return path
    if path.is_dir():
        raise ModelFolderError(f"{path}: no manifest.json; expected a folder written by `python -m derive`")
    for root in _bundled_roots():
        if (root / text / "manifest.json").is_file():
            return root / text
    known = ", ".join(bundled_robots()) or "none"
    raise ModelFolderError(
        f"unknown robot {text!r}: expected a bundled robot ({known}) or a folder written by `python -m derive`"
    )


def input_hash(robot_bytes: bytes, derive_dir: pathlib.Path) -> str:
    """The input hash ``derive`` records: sha256 over the robot file and ``derive/*.py``.

    Keep in step with ``derive.__main__.input_hash``; a test checks they agree.
    """
    h = hashlib.sha256()
    h.update(b"robot\0" + robot_bytes + b"\0")
    for path in sorted(derive_dir.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def read_manifest(folder: pathlib.Path) -> dict:
    """Read and check a model folder's manifest.

    Raises
    ------
    ModelFolderError
        If the manifest is unreadable, a file is missing or differs from the
        hash the manifest records, the CasADi version differs from the one
        that wrote the functions, or (in a source checkout) the robot file or
        ``derive/`` changed since the folder was generated.
    """
    regenerate = "run `make derive` (or `python -m derive ROBOT.toml --out DIR`) to regenerate it"
    try:
        manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ModelFolderError(f"{folder}: cannot read manifest.json ({exc}); {regenerate}") from None
    written = manifest.get("versions", {}).get("casadi")
    if written != casadi.__version__:
        raise ModelFolderError(
            f"{folder}: generated with CasADi {written}, but CasADi {casadi.__version__} is installed; {regenerate}"
        )
    for rel, digest in sorted(manifest.get("files", {}).items()):
        path = folder / rel
        if not path.is_file():
            raise ModelFolderError(f"{folder}: {rel} is missing; {regenerate}")
        if hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            raise ModelFolderError(f"{folder}: {rel} differs from what derive wrote (edited?); {regenerate}")
    robot_file = _CHECKOUT / "derive" / "robots" / manifest.get("robot_file", "")
    if _IN_CHECKOUT and folder.parent == _CHECKOUT / "generated" and robot_file.is_file():
        if input_hash(robot_file.read_bytes(), _CHECKOUT / "derive") != manifest.get("input_sha256"):
            raise ModelFolderError(
                f"{folder}: stale, derive/robots/{robot_file.name} or derive/ changed since it was generated; "
                f"{regenerate}"
            )
    return manifest
