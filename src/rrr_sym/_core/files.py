"""Writing files so that a reader never sees half of them: one place for every atomic write.

* `write_text_atomically` writes one file under a temporary name in its
  folder and renames it into place (cache entries, generated sources);
  `write_bytes_atomically` does the same for bytes, and `write_atomically`
  for a writer of a binary file (NPZ files, written as NumPy streams them);
* `read_toml` reads a TOML file, its errors naming the file;
* `staged_files` yields a temporary folder inside an output folder; on
  success every file written into it is moved into the output folder (other
  files already there are kept), on any error, Ctrl-C or SIGTERM the
  temporary folder is removed and nothing is moved;
* `staged_folder` does the same for a whole folder that replaces another
  (``python -m derive`` writing ``DIR/<name>/``);
* `check_output_folder` says before any work starts whether a folder can be
  written (it may not exist yet);
* `to_json` writes valid JSON: NaN and infinity become ``null``.

While the staging helpers write, SIGTERM raises ``SystemExit(143)``, so
that their cleaning up runs; while they move the files into place, SIGINT
and SIGTERM wait until the move is done (`rrr_sym._core.signals`).

Folders and files are created with the permissions the user's umask gives,
like any other file the user creates, not the private mode of a temporary
folder.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import pathlib
import shutil
import tempfile
import tomllib

import numpy as np

from ..errors import InputError
from .signals import deferred, sigterm_as_exit

__all__ = ["write_text_atomically", "write_bytes_atomically", "write_atomically", "read_toml", "staged_files",
           "staged_folder", "check_output_folder", "to_json", "json_safe", "OutputFolderError"]


class OutputFolderError(InputError):
    """An output folder that cannot be written."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomically(path, text: str) -> None:
    """Write ``text`` (UTF-8, LF) under a temporary name in the same folder, then rename it into place."""
    write_bytes_atomically(path, text.encode("utf-8"))


def write_bytes_atomically(path, data: bytes) -> None:
    """Write ``data`` under a temporary name in the same folder, then rename it into place."""
    write_atomically(path, lambda fh: fh.write(data))


def write_atomically(path, write) -> None:
    """Call ``write(fh)`` on a binary file under a temporary name in the same folder, then rename it into place.

    The file gets the permissions the user's umask gives; on any error (or
    KeyboardInterrupt) the temporary file is removed and ``path`` is left as it was.
    """
    path = pathlib.Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def read_toml(path, what: str) -> dict:
    """A TOML file's table; ValueError naming the file (and ``what`` it was meant to be) if it cannot be read
    or parsed."""
    path = pathlib.Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")  # a byte-order mark (some Windows editors write one) is not TOML
    except OSError as exc:
        raise InputError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: the {what} is not UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None


def check_output_folder(path, what: str = "output folder") -> pathlib.Path:
    """``path`` as a folder that exists and can be written into, or whose nearest existing parent can.

    A folder is created and removed where ``path`` would be written, so that a
    folder the permission bits allow but the system refuses (a read-only mount,
    ``/proc``; root passes every permission check) is found before any work.

    Raises
    ------
    OutputFolderError
        If ``path`` is empty or a file, or neither it nor its nearest existing parent can be written.
    """
    if not str(path).strip():
        raise OutputFolderError(f"{what}: expected a folder path, got an empty string")
    path = pathlib.Path(path)
    if path.exists() and not path.is_dir():
        raise OutputFolderError(f"{what} {path}: expected a folder, but it is a file")
    probe = path
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise OutputFolderError(f"{what} {path}: cannot be created, {probe} is a file")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".rrr_sym-probe-", dir=probe))
    except OSError as exc:
        where = "" if probe == path else f", {probe} cannot be written into"
        raise OutputFolderError(f"{what} {path}: not writable{where} ({exc.strerror or exc})") from None
    return path


@contextlib.contextmanager
def staged_files(out, prefix: str = "staged"):
    """Yield a temporary folder inside ``out``; on success move its files into ``out``.

    On an exception, KeyboardInterrupt or SIGTERM the temporary folder is
    removed and ``out`` keeps what it held.
    """
    out = check_output_folder(out)
    with sigterm_as_exit():
        out.mkdir(parents=True, exist_ok=True)
        tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{prefix}-", dir=out))
        try:
            yield tmp
            mode = 0o666 & ~_umask()
            with deferred():  # all of the files are moved, or none
                for path in sorted(tmp.iterdir()):
                    if path.is_file():
                        os.chmod(path, mode)
                        path.replace(out / path.name)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def staged_folder(target):
    """Yield a temporary folder beside ``target``; on success it replaces ``target`` (renames).

    The previous ``target`` survives until the new one is in place; on an
    exception, KeyboardInterrupt or SIGTERM only the temporary folder is removed.
    """
    target = pathlib.Path(target)
    parent = check_output_folder(target.parent)
    with sigterm_as_exit():
        parent.mkdir(parents=True, exist_ok=True)
        tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=parent))
        old = parent / f".{target.name}.old"
        try:
            yield tmp
            dir_mode, file_mode = 0o777 & ~_umask(), 0o666 & ~_umask()
            for root, dirs, files in os.walk(tmp):
                os.chmod(root, dir_mode)
                for name in files:
                    os.chmod(os.path.join(root, name), file_mode)
            with deferred():  # the old folder or the new one, never neither
                if target.exists():
                    shutil.rmtree(old, ignore_errors=True)
                    target.rename(old)
                    tmp.rename(target)
                    shutil.rmtree(old, ignore_errors=True)
                else:
                    tmp.rename(target)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


def json_safe(value):
    """``value`` with NumPy types as Python ones, paths as strings, NaN and infinity as None."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        x = float(value)
        return x if math.isfinite(x) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


def to_json(value) -> str:
    """Valid JSON text (sorted keys, indent 2, final newline), NaN and infinity as ``null``."""
    return json.dumps(json_safe(value), indent=2, sort_keys=True, allow_nan=False) + "\n"
