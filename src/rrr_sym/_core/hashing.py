"""The input hash of a generated model: what ``python -m derive`` records, and what loading checks it against."""
from __future__ import annotations

import hashlib
import pathlib

__all__ = ["input_hash"]


def input_hash(robot_bytes: bytes, derive_dir: pathlib.Path) -> str:
    """sha256 over a robot file and every ``.py`` file under ``derive_dir``.

    Parameters
    ----------
    robot_bytes : bytes
        The robot file as read.
    derive_dir : pathlib.Path
        The ``derive/`` folder: its sources are hashed in the order of their paths relative to it (POSIX form,
        subpackages included), each as that path and its bytes.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    h = hashlib.sha256()
    h.update(b"robot\0" + robot_bytes + b"\0")
    for name, path in sorted((path.relative_to(derive_dir).as_posix(), path) for path in derive_dir.rglob("*.py")):
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()
