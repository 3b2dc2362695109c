"""Native code: compiling C once, caching it by content, loading it and calling it.

Every compiled artefact of the package goes through this module: the
generated model libraries (`rrr_sym.load`), the folded ones
(`Model.specialize`), the closed loop (`rrr_sym.simulate.ClosedLoop`), the
NLP that `rrr_sym.tune` hands to IPOPT, the per-call helper ``_fastcall.c``
and the benchmark harnesses.  So the rules are the same everywhere:

* An artefact is named by the hash of what it is built from: the sources,
  the headers it depends on, the compiler command, the flags and the
  platform.  A changed model or compiler builds anew; an unchanged one is
  loaded as it is.  It is compiled under a temporary name and renamed into
  place, so a process never sees half a file (two building at once both
  get an intact one); generated sources are written the same way.
* A cached artefact that fails to load (a truncated or foreign file) is
  removed and rebuilt once.
* The cache folder is ``$RRR_SYM_CACHE``, else ``$XDG_CACHE_HOME/rrr_sym``,
  else ``~/.cache/rrr_sym``.  When it cannot be used (a file, a folder that
  cannot be created or written), the process builds into a private
  temporary folder instead, removed at exit, with one warning naming the
  folder and why.
* When no compiler works, the build raises `CompileError` with the
  compiler's message; callers fall back to CasADi's virtual machine
  (`rrr_sym.load` with ``backend="auto"`` warns once per process and
  compiler).

`CFunction` is the one wrapper for "a compiled C function": a single call
and, where the C has one, the ``<name>_batch`` loop, split over ``threads``.
"""
from __future__ import annotations

import atexit
import contextlib
import ctypes
import functools
import hashlib
import importlib.util
import os
import pathlib
import platform
import shlex
import shutil
import signal
import subprocess
import sys
import sysconfig
import tempfile
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor

import casadi
import numpy as np

from .._core.signals import deferred, sigterm_as_exit
from .._core.files import write_text_atomically
from ..errors import InputError, RunFailed

__all__ = ["CompileError", "compiler", "cache_dir", "build", "Library", "load_library", "CFunction",
           "compile_casadi", "compiled_nlpsol", "fastcall", "warn_once", "warn_fallback"]

#: Flags of every shared library.
SHARED = ("-O3", "-std=c99", "-fPIC", "-shared")
#: Batches are split over threads only in chunks of at least this many states (a thread costs ~50 us).
MIN_PER_THREAD = 10_000
#: A compile still running after this many seconds says so on stderr (`_run`).
NOTE_AFTER = 2.0
#: Work vectors of generated CasADi code up to this many doubles live on the stack; larger ones are allocated.
STACK_WORK = 4096


class CompileError(RunFailed):
    """The C compiler is missing or failed, or what it built cannot be loaded."""


_state_lock = threading.Lock()
_private_folder: list[pathlib.Path] = []  # the process's fallback cache folder, once created
_warned: set = set()


def warn_once(key, message: str, stacklevel: int = 2) -> None:
    """Issue ``message`` as a RuntimeWarning the first time this process sees ``key``."""
    with _state_lock:
        if key in _warned:
            return
        _warned.add(key)
    warnings.warn(message, RuntimeWarning, stacklevel=stacklevel + 1)


def warn_fallback(exc: BaseException, stacklevel: int = 2) -> None:
    """Warn, once per process and compiler command, that code runs on CasADi's virtual machine.

    Every place that falls back when compiling raises `CompileError` (a
    model, the closed loop, the NLP) calls this, so a process without a
    working compiler hears it once, not once per artefact.
    """
    try:
        key = shlex.join(compiler())
    except CompileError:
        key = None
    warn_once(("casadi fallback", key),
              f"rrr_sym: no working C compiler ({exc}): running on CasADi's virtual machine, slower; the same "
              "numbers (install a C compiler, e.g. gcc, or set CC, for the fast path)", stacklevel=stacklevel + 1)


def compiler() -> list[str]:
    """The C compiler command: ``$CC`` (split like a shell would), else ``cc``, else ``gcc``.

    Raises
    ------
    CompileError
        If ``CC`` is unset and neither ``cc`` nor ``gcc`` is on PATH.
    """
    if os.environ.get("CC", "").strip():
        return shlex.split(os.environ["CC"])
    for name in ("cc", "gcc"):
        path = shutil.which(name)
        if path:
            return [path]
    raise CompileError("no C compiler found: install gcc (or set CC to a C compiler)")


def _preferred_cache() -> pathlib.Path:
    if os.environ.get("RRR_SYM_CACHE"):
        return pathlib.Path(os.environ["RRR_SYM_CACHE"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "rrr_sym"


def _unusable(folder: pathlib.Path):
    """Why ``folder`` cannot hold the cache, or None."""
    if folder.exists() and not folder.is_dir():
        return "it is not a folder"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"it cannot be created: {exc.strerror or exc}"
    if not os.access(folder, os.W_OK | os.X_OK):
        return "it is not writable"
    return None


def cache_dir() -> pathlib.Path:
    """The folder compiled artefacts are cached in (created if needed).

    ``$RRR_SYM_CACHE``, else ``$XDG_CACHE_HOME/rrr_sym``, else
    ``~/.cache/rrr_sym``; if that cannot be used, a private temporary folder
    of this process (removed at exit), with one warning.
    """
    folder = _preferred_cache()
    why = _unusable(folder)
    if why is None:
        return folder
    return _private(f"cannot use the cache folder {folder} ({why})")


def _private(why: str) -> pathlib.Path:
    """The process's private cache folder (made once, removed at exit), with one warning per ``why``."""
    with _state_lock:
        if not _private_folder:
            private = pathlib.Path(tempfile.mkdtemp(prefix="rrr_sym-cache-"))
            atexit.register(shutil.rmtree, private, ignore_errors=True)
            _private_folder.append(private)
        private = _private_folder[0]
    warn_once(("cache", why), f"rrr_sym: {why}; compiling into the temporary folder {private} for this process "
              "instead (set RRR_SYM_CACHE to a writable folder to keep what is compiled)", stacklevel=4)
    return private


def _room(folder: pathlib.Path, *paths: pathlib.Path) -> pathlib.Path:
    """``folder``, or the private one if something other than a file is where one of ``paths`` must go.

    A folder (or a socket, ...) the user made there is never removed; the
    build goes elsewhere instead.
    """
    if _private_folder and folder == _private_folder[0]:
        return folder
    for path in paths:
        if (path.exists() or path.is_symlink()) and not path.is_file():
            return _private(f"cannot use the cache folder {folder}: {path.name} there is not a file (a folder?), "
                            "so nothing can be written in its place; remove it to use the cache again")
    return folder


def _key(cmd, extra: bytes, files) -> str:
    h = hashlib.sha256()
    h.update(shlex.join(cmd).encode() + b"\0" + sys.platform.encode() + b"\0" + platform.machine().encode() + b"\0")
    h.update(extra + b"\0")
    for path in files:  # contents, not paths: a copied model folder is the same model
        h.update(pathlib.Path(path).read_bytes() + b"\0")
    return h.hexdigest()[:20]


def build(sources, stem: str, *, include_dirs=(), flags=SHARED, libs=("-lm",), depends=None, cc=None,
          extra_key: bytes = b"", suffix: str = ".so", executable: bool = False, force: bool = False) -> pathlib.Path:
    """Compile ``sources`` into a cached artefact; returns its path.

    Parameters
    ----------
    sources : list of path-like
        The C (or C++) files.
    stem : str
        Names the artefact (``lib<stem>-<hash>.so``, or ``<stem>-<hash>`` for an executable).
    include_dirs : list of path-like
    flags, libs : sequence of str
        Compiler flags (before the sources) and libraries (after them).
    depends : list of path-like, optional
        Files the artefact depends on besides ``sources``; default the
        headers (``*.h``) in ``include_dirs``.
    cc : list of str, optional
        The compiler command (default `compiler`).
    extra_key : bytes
        Anything else the artefact depends on (e.g. a compiler's version).
    executable : bool
        Build a program (made executable) rather than a shared library.
    force : bool
        Rebuild even if the artefact is cached (used when it fails to load).

    Raises
    ------
    CompileError
        If no compiler is found, it cannot be run or it fails (with its message).
    """
    return _build(sources, stem, include_dirs=include_dirs, flags=flags, libs=libs, depends=depends, cc=cc,
                  extra_key=extra_key, suffix=suffix, executable=executable, force=force)[0]


def _build(sources, stem, *, include_dirs, flags, libs, depends, cc, extra_key, suffix, executable, force,
           note=None):
    """`build`, returning ``(path, seconds spent compiling)``."""
    cmd = list(cc) if cc is not None else compiler()
    sources = [pathlib.Path(s) for s in sources]
    if depends is None:
        depends = sorted(p for d in include_dirs for p in pathlib.Path(d).glob("*.h"))
    args = [*flags, *(f"-I{d}" for d in include_dirs)]
    key = _key([*cmd, *args, "--", *libs], extra_key, [*sources, *depends])
    name = f"{stem}-{key}" if executable else f"lib{stem}-{key}{suffix}"
    folder = cache_dir()
    folder = _room(folder, folder / name)
    target = folder / name
    if target.is_file() and not force:
        return target, 0.0
    start = time.perf_counter()
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    try:  # the temporary goes on any exit but success, Ctrl-C and SIGTERM included
        with sigterm_as_exit():
            returncode, output = _run([*cmd, *args, *(str(s) for s in sources), "-o", tmp, *libs], note=note)
        if returncode != 0:
            lines = output.strip().splitlines()
            why = " / ".join(lines[:5]) if lines else f"{cmd[0]} exited with status {returncode} and no message"
            raise CompileError(f"compiling {stem} failed: {why}")
        if executable:
            os.chmod(tmp, 0o755)
        try:
            os.replace(tmp, target)
        except OSError as exc:  # e.g. something put there since _room looked
            raise CompileError(f"cannot put the compiled {stem} at {target}: {exc.strerror or exc}") from None
        tmp = None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return target, time.perf_counter() - start


def _run(cmd, note: str | None = None) -> tuple[int, str]:
    """Run the compiler; returns its status and its messages (stderr, else stdout).

    ``note`` is printed on stderr (one line) if the compiler is still running
    after `NOTE_AFTER` seconds, so that a long first compile is not taken for
    a hang.

    It runs in its own process group, so that on Ctrl-C or SIGTERM the
    whole of it (the driver, cc1, the assembler, the linker) is stopped
    before the temporary output is removed, and none writes it afterwards.
    """
    process = None
    try:
        # a signal while Popen returns (the compiler already running) is delivered once `process` is known,
        # so that the handler's exception below stops the compiler's group too
        with deferred():
            try:
                process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                           errors="replace", start_new_session=True)
            except OSError as exc:
                raise CompileError(f"cannot run the C compiler {cmd[0]}: {exc.strerror or exc}") from None
        try:
            stdout, stderr = process.communicate(timeout=NOTE_AFTER if note else None)
        except subprocess.TimeoutExpired:
            print(note, file=sys.stderr, flush=True)
            stdout, stderr = process.communicate()
    except BaseException:
        if process is not None:
            with contextlib.suppress(OSError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()
        raise
    return process.returncode, stderr or stdout


class Library:
    """A loaded shared library and where it came from.

    Attributes
    ----------
    path : pathlib.Path
    cdll : ctypes.CDLL
    compile_time : float
        Seconds spent compiling it in this call (0 when it was cached).
    """

    def __init__(self, path: pathlib.Path, cdll: ctypes.CDLL, compile_time: float = 0.0):
        self.path, self.cdll, self.compile_time = pathlib.Path(path), cdll, compile_time

    def function(self, name: str, inputs, outputs, shared=()) -> "CFunction":
        """The C function ``name`` (see `CFunction`)."""
        return CFunction(self, name, inputs, outputs, shared)

    def __repr__(self):
        return f"<rrr_sym native library {str(self.path)!r}>"


def _built(make):
    """Load ``make(force) -> (path, seconds)``; a cached artefact that fails to load is rebuilt once."""
    path, seconds = make(False)
    try:
        return ctypes.CDLL(str(path)), path, seconds
    except OSError as first:
        if path.is_file():  # a file _build wrote or found (never a folder someone made)
            with contextlib.suppress(OSError):
                os.unlink(path)
        path, seconds = make(True)
        try:
            return ctypes.CDLL(str(path)), path, seconds
        except OSError as exc:
            raise CompileError(f"the compiled library {path} cannot be loaded: {exc} (after {first})") from None


def load_library(sources, stem: str, **options) -> Library:
    """`build` and load a shared library, rebuilding a cached one that fails to load.

    ``options`` are `build`'s, and ``note``: a line printed on stderr if
    compiling takes longer than `NOTE_AFTER` seconds.

    Raises
    ------
    CompileError
        As `build`, or if even a fresh build cannot be loaded.
    """
    options = {"include_dirs": (), "flags": SHARED, "libs": ("-lm",), "depends": None, "cc": None, "extra_key": b"",
               "suffix": ".so", "executable": False, **options}
    cdll, path, seconds = _built(lambda force: _build(sources, stem, force=force, **options))
    return Library(path, cdll, seconds)


def load_generated(stem: str, code, *, flags=SHARED, extra_key: bytes = b"", note: str | None = None) -> Library:
    """Compile generated C (text, or a callable returning it) into a cached shared library.

    ``code`` may be a callable, called only when the library is not cached:
    then ``extra_key`` must identify the code it returns (e.g. the hash of
    the graph it is generated from), because the code itself is not at hand
    to hash.  The source is written (atomically) beside the libraries, in
    ``sources/``.  ``note`` is printed on stderr when compiling takes longer
    than `NOTE_AFTER` seconds (see `load_library`).
    """
    cmd = compiler()
    text = None if callable(code) else code
    identity = hashlib.sha256(extra_key + b"\0" + (text.encode() if text is not None else b"<generated>") + b"\0"
                              + shlex.join([*cmd, *flags]).encode()).hexdigest()[:20]

    def make(force):
        nonlocal text
        folder = cache_dir()
        if (folder / "sources").exists() and not (folder / "sources").is_dir():
            folder = _private(f"cannot use the cache folder {folder}: sources there is not a folder")
        folder = _room(folder, *(folder / "sources" / f"{stem}-{identity}{ext}" for ext in (".library", ".c")))
        index = folder / "sources" / f"{stem}-{identity}.library"
        if not force and index.is_file():
            with contextlib.suppress(OSError, ValueError):  # an unreadable index is rebuilt
                path = pathlib.Path(index.read_text(encoding="utf-8").strip())
                if path.is_file() and path.parent == folder:
                    return path, 0.0
        if text is None:
            text = code()
        source = folder / "sources" / f"{stem}-{identity}.c"
        try:
            source.parent.mkdir(exist_ok=True)
            write_text_atomically(source, text)
        except OSError as exc:  # e.g. a read-only sources/ in a writable cache
            folder = _private(f"cannot write {source.parent} ({exc.strerror or exc})")
            index, source = folder / "sources" / index.name, folder / "sources" / source.name
            source.parent.mkdir(exist_ok=True)
            write_text_atomically(source, text)
        path, seconds = _build([source], stem, include_dirs=(), flags=flags, libs=("-lm",), depends=[], cc=cmd,
                               extra_key=extra_key, suffix=".so", executable=False, force=force,
                               note=note)
        with contextlib.suppress(OSError):  # without the index, the next process generates the code again
            write_text_atomically(index, str(path))
        return path, seconds

    cdll, path, seconds = _built(make)
    return Library(path, cdll, seconds)


def compiled_nlpsol(stem: str, nlp: dict, opts: dict, *, extra: str = "", note: str | None = None,
                    flags=(*SHARED, "-O1")):
    """IPOPT on an NLP whose functions (and their derivatives) are generated as C, compiled once and cached.

    The library is looked up by the hash of the NLP's graph (``f`` and ``g``
    of ``x`` and ``p``), ``extra`` (what else shapes the code, e.g. the
    Hessian approximation) and the CasADi version, before the derivatives
    and the C are generated, which is the slow part.  Everything the graph
    takes as ``p`` or as bounds changes without compiling.

    Parameters
    ----------
    stem : str
        The library's name in the cache (and IPOPT's solver name).
    nlp : dict
        ``{"x", "p", "f", "g"}`` of MX or SX.
    opts : dict
        `casadi.nlpsol`'s options (``ipopt.hessian_approximation`` decides
        whether the Hessian is generated).
    extra : str
        Mixed into the key.
    note : str, optional
        A line printed on stderr when the library is not cached and is being built, saying why.

    Returns
    -------
    solver : casadi.Function
        The nlpsol; CasADi's own (uncompiled) one when there is no working
        C compiler, with `warn_fallback`'s warning.
    compile_time : float
        Seconds spent generating and compiling (0 when cached).
    """
    oracle = casadi.Function(f"{stem}_key", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).serialize()
    key = hashlib.sha256((oracle + "\0" + extra + "\0" + casadi.__version__).encode()).hexdigest()
    symbolic = []
    started = time.perf_counter()

    def code():
        if note:
            print(note, file=sys.stderr, flush=True)
        symbolic.append(casadi.nlpsol(stem, "ipopt", nlp, opts))
        cg = casadi.CodeGenerator(f"{stem}_nlp.c", {"with_header": False})
        cg.add(symbolic[0].oracle())
        for name in symbolic[0].get_function():
            cg.add(symbolic[0].get_function(name))
        return cg.dump()

    try:
        library = load_generated(stem, code, flags=flags, extra_key=key.encode())
    except CompileError as exc:
        warn_fallback(exc, stacklevel=3)
        return (symbolic[0] if symbolic else casadi.nlpsol(stem, "ipopt", nlp, opts)), 0.0
    seconds = time.perf_counter() - started if symbolic else 0.0
    return casadi.nlpsol(stem, "ipopt", casadi.Importer(str(library.path), "dll"), opts), seconds


class CFunction:
    """One compiled C function, called with NumPy arrays.

    The C takes its inputs, then its outputs, as ``double *`` (every one
    dense; matrices as the generator lays them out).  If the library has
    ``<name>_batch(long N, ...)``, `batch` evaluates N states at once: every
    input and output is N blocks one after another, except the ``shared``
    inputs (e.g. the parameter vector ``p``), passed once.

    Parameters
    ----------
    library : Library
    name : str
    inputs, outputs : sequence of int
        The number of doubles of each input and output (of one state).
    shared : sequence of int
        Indices of inputs that a batch passes once rather than per state.
    """

    def __init__(self, library: Library, name: str, inputs, outputs, shared=()):
        self.library, self.name = library, name
        self.inputs, self.outputs, self.shared = tuple(inputs), tuple(outputs), frozenset(shared)
        try:
            self.cfunc = getattr(library.cdll, name)
        except AttributeError:
            raise CompileError(f"{library.path} has no function {name}") from None
        self.cfunc.restype = None
        self.address = ctypes.cast(self.cfunc, ctypes.c_void_p).value
        self._batch = None

    def __call__(self, *args):
        """Call once: the inputs, then the outputs (float64 C-contiguous arrays, or ctypes pointers)."""
        sizes = self.inputs + self.outputs
        if len(args) != len(sizes):
            raise TypeError(f"{self.name} takes {len(self.inputs)} inputs and {len(self.outputs)} outputs, "
                            f"got {len(args)} arrays")
        self.cfunc(*(_pointer(a, size, self.name) for a, size in zip(args, sizes)))

    def batch(self, N: int, inputs, outputs, threads: int = 1) -> None:
        """Evaluate N states: ``inputs`` of shape (N, size) (or (size,) when shared) into ``outputs`` (N, size).

        Batches of at least ``2 * MIN_PER_THREAD`` states are split over up
        to ``threads`` threads (the C releases the GIL).
        """
        if self._batch is None:
            self._batch = getattr(self.library.cdll, self.name + "_batch")
            self._batch.restype = None
        arrays = list(inputs) + list(outputs)
        sizes = self.inputs + self.outputs
        strides = [0 if k in self.shared else size for k, size in enumerate(sizes)]
        for k, (a, size) in enumerate(zip(arrays, sizes)):
            _pointer(a, size if k in self.shared else size * N, self.name)
        bases = [a.ctypes.data for a in arrays]

        def run(start, stop):
            self._batch(ctypes.c_long(stop - start),
                        *(ctypes.c_void_p(b + 8 * start * s) for b, s in zip(bases, strides)))

        chunks = max(1, min(int(threads), N // MIN_PER_THREAD))
        if chunks == 1:
            run(0, N)
            return
        edges = [N * k // chunks for k in range(chunks + 1)]
        with ThreadPoolExecutor(max_workers=chunks) as pool:
            for future in [pool.submit(run, a, b) for a, b in zip(edges[:-1], edges[1:])]:
                future.result()


def _pointer(a, size: int, name: str):
    if isinstance(a, np.ndarray):
        if a.dtype != np.float64 or not a.flags.c_contiguous or a.size != size:
            raise InputError(f"{name}: expected a C-contiguous float64 array of {size} values, got "
                             f"{a.dtype} of shape {a.shape}{'' if a.flags.c_contiguous else ' (not contiguous)'}")
        return ctypes.c_void_p(a.ctypes.data)
    return a  # a ctypes pointer the caller vouches for


def _wrapper(export: str, f, shared) -> str:
    """C wrappers ``export(in..., out...)`` and ``export_batch(N, in..., out...)`` around CasADi's API."""
    name = f.name()
    ins = [f"const double *i{k}" for k in range(f.n_in())]
    outs = [f"double *o{k}" for k in range(f.n_out())]
    heap = f.sz_w() > STACK_WORK
    lines = [f"void {export}({', '.join(ins + outs)})", "{",
             f"    const casadi_real *arg[{f.sz_arg()}] = {{0}};",
             f"    casadi_real *res[{f.sz_res()}] = {{0}};",
             f"    casadi_int iw[{max(1, f.sz_iw())}];"]
    if heap:  # a large work vector would overflow a thread's stack
        lines.append(f"    casadi_real *w = (casadi_real *)malloc(sizeof(casadi_real) * {f.sz_w()});")
    else:
        lines.append(f"    casadi_real w[{max(1, f.sz_w())}];")
    lines += [f"    arg[{k}] = i{k};" for k in range(f.n_in())]
    lines += [f"    res[{k}] = o{k};" for k in range(f.n_out())]
    lines.append(f"    {name}(arg, res, iw, w, 0);")
    if heap:
        lines.append("    free(w);")
    lines += ["}", ""]
    call = [f"i{k}" if k in shared else f"i{k} + k * {f.nnz_in(k)}" for k in range(f.n_in())]
    call += [f"o{k} + k * {f.nnz_out(k)}" for k in range(f.n_out())]
    lines += [f"void {export}_batch({', '.join(['long N'] + ins + outs)})", "{", "    long k;",
              "    for (k = 0; k < N; ++k) {", f"        {export}({', '.join(call)});", "    }", "}", ""]
    return "\n".join(lines)


def compile_casadi(functions, stem: str, shared=(), *, flags=SHARED, note: str | None = None,
                   key: bytes | None = None) -> dict:
    """Compile CasADi functions to C, with a plain C API, into one cached library.

    Parameters
    ----------
    functions : list of (str, casadi.Function) or (str, casadi.Function, shared)
        The exported C name of each function and the function (outputs dense,
        ``casadi.densify``; names valid C identifiers, unique in the list),
        optionally with its own ``shared``.
    stem : str
        Names the library in the cache.
    shared : sequence of int
        Indices of inputs that the batch variants pass once (not per state).
    flags : sequence of str
        The compiler flags (default `SHARED`).
    note : str, optional
        Printed on stderr if compiling takes longer than `NOTE_AFTER` seconds.
    key : bytes, optional
        Identifies the functions (e.g. the hash of their serialization): the
        C is then generated only when the library is not cached (`load_generated`).

    Returns
    -------
    dict of str to CFunction
        By exported name: ``f(in..., out...)`` (and ``f_batch(N, in..., out...)``).

    Raises
    ------
    CompileError
        If there is no working C compiler or compilation fails.
    """
    entries = [(item[0], item[1], frozenset(item[2] if len(item) > 2 else shared)) for item in functions]

    def code():
        cg = casadi.CodeGenerator(stem.replace("-", "_") + ".c", {"with_header": False})
        for _, f, _ in entries:
            cg.add(f)
        return "#include <stdlib.h>\n" + cg.dump() + "\n" + "\n".join(_wrapper(name, f, sh) for name, f, sh in entries)

    if key is None:
        library = load_generated(stem, code(), flags=flags, note=note)
    else:
        exports = "\0".join(f"{name}:{sorted(sh)}" for name, _, sh in entries).encode()
        library = load_generated(stem, code, flags=flags, note=note, extra_key=key + b"\0" + exports)
    return {name: library.function(name, [f.nnz_in(k) for k in range(f.n_in())],
                                   [f.nnz_out(k) for k in range(f.n_out())], sh)
            for name, f, sh in entries}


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
    stem = f"fastcall-{sys.implementation.cache_tag}"
    depends = [include / "Python.h", include / "patchlevel.h"]
    for force in (False, True):  # a cached helper that fails to import is rebuilt once
        try:
            path = build([source], stem, include_dirs=[include], depends=depends, libs=(), force=force)
        except CompileError:
            return None
        try:
            spec = importlib.util.spec_from_file_location("_rrr_sym_fastcall", path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            return module
        except ImportError:
            with contextlib.suppress(OSError):
                os.unlink(path)
    return None
