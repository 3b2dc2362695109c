"""The input hash of a generated model: what ``python -m derive`` records, and what loading checks it against."""
from __future__ import annotations

import hashlib
import pathlib

__all__ = ["input_hash"]

#: The `rrr_sym._core` package, whose sources (with `rrr_sym.errors`) the derivation runs on.
CORE = pathlib.Path(__file__).resolve().parent


def input_hash(robot_bytes: bytes, derive_dir: pathlib.Path) -> str:
    """sha256 over a robot file, every ``.py`` file under ``derive_dir`` and the runtime modules derive uses.

    The derivation imports only `rrr_sym._core` and `rrr_sym.errors` (tests/test_layers.py): their sources are
    inputs too (the rules table, the validators), so a change there marks what was derived as stale.

    Parameters
    ----------
    robot_bytes : bytes
        The robot file as read.
    derive_dir : pathlib.Path
        The ``derive/`` folder: its sources are hashed in the order of their paths relative to it (POSIX form,
        subpackages included), each as that path and its bytes; then those of ``rrr_sym/_core/`` and
        ``rrr_sym/errors.py``, named ``rrr_sym/...``.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    h = hashlib.sha256()
    h.update(b"robot\0" + robot_bytes + b"\0")
    for name, path in sorted((path.relative_to(derive_dir).as_posix(), path) for path in derive_dir.rglob("*.py")):
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    package = CORE.parent
    runtime = sorted([*CORE.rglob("*.py"), package / "errors.py"])
    for path in runtime:
        h.update(("rrr_sym/" + path.relative_to(package).as_posix()).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()
