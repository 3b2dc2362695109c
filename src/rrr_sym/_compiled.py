"""Compiling generated C once, caching the shared library, and calling it through ctypes.

The cache folder is ``$RRR_SYM_CACHE``, else ``$XDG_CACHE_HOME/rrr_sym``, else
``~/.cache/rrr_sym``.  A library is named by the hash of its source, header,
compiler command and flags, so a changed model or compiler builds anew and an
unchanged one is loaded as it is.  It is compiled under a temporary name and
renamed into place, so two processes building at once never see a partial file.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib.util
import os
import pathlib
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile

__all__ = ["CompileError", "compiler", "cache_dir", "build_library", "load_library", "write_atomically"]

FLAGS = ("-O3", "-std=c99", "-fPIC", "-shared")


class CompileError(RuntimeError):
    """The C compiler is missing or failed."""


def compiler() -> list[str]:
    """The C compiler command: ``$CC``, else ``cc``, else ``gcc``."""
    if os.environ.get("CC"):
        return shlex.split(os.environ["CC"])
    for name in ("cc", "gcc"):
        path = shutil.which(name)
        if path:
            return [path]
    raise CompileError("no C compiler found: install gcc (or set CC to a C compiler)")


def cache_dir() -> pathlib.Path:
    if os.environ.get("RRR_SYM_CACHE"):
        return pathlib.Path(os.environ["RRR_SYM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "rrr_sym"


def build_library(sources, include_dirs, stem: str, extra_flags=(), depends=None) -> pathlib.Path:
    """Compile C ``sources`` into a cached shared library; returns its path.

    The cache key covers the sources, ``depends`` (default: the headers in
    ``include_dirs``), the compiler command and the flags.

    Raises
    ------
    CompileError
        If no compiler is found or compilation fails (with the compiler's message).
    """
    cc = compiler()
    flags = [*FLAGS, *extra_flags]
    key = hashlib.sha256()
    key.update(" ".join(cc + flags).encode() + b"\0" + sys.platform.encode() + b"\0")
    if depends is None:
        depends = sorted(p for d in include_dirs for p in pathlib.Path(d).glob("*.h"))
    for path in [*sources, *depends]:
        key.update(pathlib.Path(path).read_bytes() + b"\0")
    folder = cache_dir()
    target = folder / f"lib{stem}-{key.hexdigest()[:20]}.so"
    if target.is_file():
        return target
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CompileError(f"cannot create the cache folder {folder}: {exc.strerror} (set RRR_SYM_CACHE)") from None
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    cmd = [*cc, *flags, *(str(s) for s in sources)]
    for d in include_dirs:
        cmd += ["-I", str(d)]
    cmd += ["-o", tmp, "-lm"]
    try:
        result = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        os.unlink(tmp)
        raise CompileError(f"cannot run the C compiler {cc[0]}: {exc.strerror}") from None
    if result.returncode != 0:
        os.unlink(tmp)
        message = (result.stderr or result.stdout).strip().splitlines()
        raise CompileError(f"compiling {stem} failed: " + " / ".join(message[:5]))
    os.replace(tmp, target)
    return target


def write_atomically(path: pathlib.Path, text: str) -> None:
    """Write ``text`` under a temporary name in the same folder, then rename it into place."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)


def load_library(path: pathlib.Path) -> ctypes.CDLL:
    return ctypes.CDLL(str(path))


@functools.lru_cache(maxsize=None)
def fastcall():
    """The compiled per-call helper (``_fastcall.c``), or None where it cannot be built.

    Without it the compiled backend still works, through ctypes, at a few
    microseconds more per call.
    """
    include = pathlib.Path(sysconfig.get_paths()["include"])
    source = pathlib.Path(__file__).with_name("_fastcall.c")
    if not (include / "Python.h").is_file():
        return None
    try:
        path = build_library([source], [include], f"fastcall-{sys.implementation.cache_tag}",
                             depends=[include / "Python.h", include / "patchlevel.h"])
    except CompileError:
        return None
    spec = importlib.util.spec_from_file_location("_rrr_sym_fastcall", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
