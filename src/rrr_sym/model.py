"""Loading a generated robot model and evaluating its dynamics from NumPy.

>>> import rrr_sym
>>> model = rrr_sym.load("rrr")
>>> model.inverse_dynamics([0.1, 0.2, 0.3], [0, 0, 0], [0, 0, 0])   # doctest: +SKIP
array([...])

Every method takes one state (arrays of shape ``(n,)``) or a batch (arrays of
shape ``(N, n)``, all with the same N) and returns float64 arrays: one state
gives the output's own shape, a batch puts N in front.  Batches are evaluated
in one call into compiled C (a loop in C, split over two threads for large N)
or by CasADi's ``map``.
"""
from __future__ import annotations

import ctypes
import difflib
import math
import pathlib
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor

import casadi
import numpy as np

from . import _cgen, _compiled, _fold
from ._generated import find_model, read_manifest

__all__ = ["Model", "load", "BACKENDS"]

BACKENDS = ("auto", "compiled", "casadi")

#: Batches at least this long are split over two threads in the compiled backend.
PARALLEL_BATCH = 20_000


def load(name_or_path="rrr", backend: str = "auto") -> "Model":
    """Load a generated robot model.

    Parameters
    ----------
    name_or_path : str or os.PathLike
        A bundled robot (``"rrr"``, ``"planar2r"``, ``"puma560"``) or a folder
        written by ``python -m derive`` (the one holding ``manifest.json``).
    backend : {"auto", "compiled", "casadi"}
        ``"compiled"`` compiles the generated C once (cached) and calls it;
        ``"casadi"`` evaluates the serialized CasADi functions; ``"auto"``
        compiles and falls back to CasADi, with a warning, when there is no
        working C compiler.

    Raises
    ------
    ValueError
        Unknown robot or backend, or a model folder that is incomplete, edited
        or stale (`ModelFolderError`, which says to run ``make derive``).
    rrr_sym.CompileError
        ``backend="compiled"`` and the C code cannot be compiled.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    folder = find_model(name_or_path)
    manifest = read_manifest(folder)
    lib = None
    if backend in ("auto", "compiled"):
        try:
            lib = _compiled.load_library(
                _compiled.build_library([folder / f"{manifest['name']}.c"], [folder], manifest["name"])
            )
        except _compiled.CompileError as exc:
            if backend == "compiled":
                raise
            warnings.warn(
                f"rrr_sym: using CasADi's virtual machine for {manifest['name']!r}, which is slower, because "
                f"the C code could not be compiled ({exc}). Install a C compiler (gcc) or set CC for the fast path.",
                RuntimeWarning,
                stacklevel=2,
            )
    return Model(folder, manifest, np.array([p["default"] for p in manifest["parameters"]]), lib)


class Model:
    """A robot's dynamics, evaluated by compiled C or by CasADi.

    Attributes
    ----------
    name : str
    n : int
        Number of joints.
    param_names : tuple of str
        Names of the parameter vector's entries, in order (see Notes).
    params : ndarray, shape (n_p,)
        The parameter values this model evaluates with (a copy).
    tau_max, qd_max : ndarray, shape (n,)
        Torque (force) and velocity limits from the robot file.
    q_limits : ndarray, shape (n, 2)
        Joint position limits, lower and upper.
    backend : str
        ``"compiled"`` or ``"casadi"``.
    folder : pathlib.Path
        The model folder.

    Notes
    -----
    For each link i: ``m{i}`` mass (kg); ``c{i}x, c{i}y, c{i}z`` centre of
    mass in frame i (m); ``I{i}xx, I{i}yy, I{i}zz, I{i}xy, I{i}yz, I{i}xz``
    inertia about the centre of mass (kg m^2); ``Jm{i}`` motor inertia,
    ``G{i}`` gear ratio, ``B{i}`` viscous and ``Tcp{i}, Tcn{i}`` Coulomb
    friction (motor side).  Then ``payload`` (kg at the tool point) and
    ``g_x, g_y, g_z`` (m/s^2).  The manifest gives units and descriptions.
    """

    def __init__(self, folder: pathlib.Path, manifest: dict, params: np.ndarray, lib=None):
        self.folder = pathlib.Path(folder)
        self._manifest = manifest
        self.name = manifest["name"]
        self.n = int(manifest["n"])
        self.param_names = tuple(p["name"] for p in manifest["parameters"])
        self._params = np.array(params, dtype=float)
        self._params.setflags(write=False)
        joints = manifest["joints"]
        self.tau_max = np.array([j["tau_max"] for j in joints], dtype=float)
        self.qd_max = np.array([j["qd_max"] for j in joints], dtype=float)
        self.q_limits = np.array([j["q_limits"] for j in joints], dtype=float)
        self._functions = {f["name"]: f for f in manifest["functions"]}
        self._lib = lib
        self._parametric = lib  # the library with p as an input (specialize() folds it)
        self.backend = "compiled" if lib is not None else "casadi"
        self._bound = {}
        self._casadi = {}
        self._lock = threading.Lock()

    # -- parameters -----------------------------------------------------------
    @property
    def params(self) -> np.ndarray:
        return self._params.copy()

    @property
    def manifest(self) -> dict:
        return self._manifest

    def with_params(self, values=None, /, **changes) -> "Model":
        """A new model with some parameters changed, by name (``payload=0.5, m2=1.4``).

        ``values``, if given, replaces the whole vector first (shape ``(n_p,)``).

        Raises
        ------
        ValueError
            Unknown names, non-finite values or a vector of the wrong length.
        """
        p = self.params if values is None else _vector(values, len(self.param_names), "with_params: values")
        for key, value in changes.items():
            if key not in self.param_names:
                close = difflib.get_close_matches(key, self.param_names, n=3)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise ValueError(
                    f"with_params: unknown parameter {key!r}{hint}; expected one of the manifest's names "
                    f"({', '.join(self.param_names[:6])}, ..., payload, g_x, g_y, g_z)"
                )
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"with_params: {key} must be a number, got {value!r}") from None
            if not math.isfinite(number):
                raise ValueError(f"with_params: {key} must be finite, got {value!r}")
            p[self.param_names.index(key)] = number
        return Model(self.folder, self._manifest, p, self._parametric)

    def param(self, name: str) -> float:
        """The value of one parameter, by name."""
        if name not in self.param_names:
            raise ValueError(f"unknown parameter {name!r}")
        return float(self._params[self.param_names.index(name)])

    # -- the dynamics ---------------------------------------------------------
    def mass_matrix(self, q):
        """M(q), shape (n, n) (or (N, n, n)); motor inertia included."""
        return self._call("mass_matrix", q)

    def coriolis_matrix(self, q, qd):
        """C(q, qd) in Christoffel form, shape (n, n) (or (N, n, n))."""
        return self._call("coriolis_matrix", q, qd)

    def gravity(self, q):
        """G(q), shape (n,) (or (N, n))."""
        return self._call("gravity", q)

    def friction(self, qd):
        """F(qd) = B G^2 qd + |G| Tc(sign qd), shape (n,) (or (N, n))."""
        return self._call("friction", qd)

    def nonlinear_effects(self, q, qd):
        """h = C(q, qd) qd + G(q) + F(qd), shape (n,) (or (N, n))."""
        return self._call("nonlinear_effects", q, qd)

    def inverse_dynamics(self, q, qd, qdd):
        """tau = M qdd + C qd + G + F, shape (n,) (or (N, n))."""
        return self._call("inverse_dynamics", q, qd, qdd)

    def forward_dynamics(self, q, qd, tau):
        """qdd solving M qdd = tau - h, shape (n,) (or (N, n))."""
        return self._call("forward_dynamics", q, qd, tau)

    def tool_pose(self, q):
        """Homogeneous pose of the tool frame in the base frame, shape (4, 4) (or (N, 4, 4))."""
        return self._call("tool_pose", q)

    def jacobian(self, q):
        """Geometric Jacobian of the tool point, base frame, linear rows first: shape (6, n) (or (N, 6, n))."""
        return self._call("jacobian", q)

    def frame_origins(self, q):
        """Origins of the base frame, link frames 1..n and the tool point: shape (n + 2, 3) (or (N, n + 2, 3))."""
        return self._call("frame_origins", q)

    def kinetic_energy(self, q, qd):
        """qd^T M qd / 2: a float (or shape (N,))."""
        return self._call("kinetic_energy", q, qd)

    def potential_energy(self, q):
        """Gravitational potential energy: a float (or shape (N,))."""
        return self._call("potential_energy", q)

    def specialize(self) -> "Model":
        """A model whose compiled code has this model's parameter values folded in.

        The parameters become constants, so every term that a zero parameter
        multiplies disappears: for the seed arm that is most of them, and the
        functions run about twice as fast (see `_fold` for how ``h`` is chosen).  The code is generated with
        CasADi, compiled once and cached by its hash; `with_params` on the
        result returns an ordinary (parametric) model.

        Raises
        ------
        rrr_sym.CompileError
            If there is no working C compiler.
        """
        folded = _fold.folded_functions(self)
        functions = []
        for fname, spec in self._functions.items():
            inputs = [casadi.SX.sym(a["name"], a["size"]) for a in spec["inputs"]]  # p stays, unused
            out = folded[fname](*inputs[:-1])
            flat = casadi.densify(casadi.reshape(out.T, out.numel(), 1))  # row-major, as the C API
            functions.append((spec["c_function"], casadi.Function(f"folded_{fname}", inputs, [flat])))
        lib = _cgen.compile_functions(functions, f"{self.name}-folded")
        model = Model(self.folder, self._manifest, self._params, lib)
        model.backend = "compiled (parameters folded)"
        model._parametric = self._parametric
        return model

    def casadi(self, name: str) -> casadi.Function:
        """The serialized CasADi function ``name`` (inputs as in the manifest, ``p`` last)."""
        if name not in self._functions:
            raise ValueError(f"unknown function {name!r}; expected one of {', '.join(self._functions)}")
        if name not in self._casadi:
            self._casadi[name] = casadi.Function.load(str(self.folder / self._functions[name]["casadi_file"]))
        return self._casadi[name]

    def __repr__(self):
        return f"<rrr_sym.Model {self.name!r}: n={self.n}, backend={self.backend!r}, folder={str(self.folder)!r}>"

    # -- evaluation -----------------------------------------------------------
    def _call(self, fname: str, *args):
        if self._lib is not None:
            bound = self._bound.get(fname)
            if bound is None:
                bound = self._bound[fname] = _Bound(self._lib, self._functions[fname], self._params, self.n)
            out = bound.fast(args)
            if out is not None:
                return out
        spec = self._functions[fname]
        names = [a["name"] for a in spec["inputs"][:-1]]
        arrays, batch = [], None
        for k, (argname, value) in enumerate(zip(names, args)):
            a, N = _state(value, self.n, f"{fname}: {argname}")
            if k == 0:
                batch = N
            elif N != batch:
                raise ValueError(
                    f"{fname}: {argname} has {_count(N)} but {names[0]} has {_count(batch)}; "
                    "give all inputs the same batch size"
                )
            arrays.append(a)
        rows, cols = spec["output"]["shape"]
        if batch is None:
            if self._lib is not None:
                return self._bound[fname].fast(arrays)
            out = np.array(self.casadi(fname)(*arrays, self._params), dtype=float).ravel()
            if rows == cols == 1:
                return float(out[0])
            return out if cols == 1 else out.reshape(rows, cols)
        out = self._batch(fname, arrays, batch)
        if rows == cols == 1:
            return out.reshape(batch)
        return out if cols == 1 else out.reshape(batch, rows, cols)

    def _batch(self, fname, arrays, N):
        spec = self._functions[fname]
        rows, cols = spec["output"]["shape"]
        if self._lib is None:
            mapped = self.casadi(fname).map(N, "thread", 2)
            res = np.array(mapped(*[a.T for a in arrays], self._params), dtype=float)
            return res.reshape(rows, N, cols).transpose(1, 0, 2).reshape(N, rows * cols)
        cfunc = getattr(self._lib, spec["c_function"] + "_batch")
        cfunc.restype = None
        out = np.empty((N, rows * cols))
        sizes = [a.shape[1] for a in arrays] + [rows * cols]
        buffers = arrays + [out]

        def run(start, stop):
            ptrs = [ctypes.c_void_p(b.ctypes.data + 8 * start * s) for b, s in zip(buffers[:-1], sizes[:-1])]
            ptrs.insert(len(arrays), ctypes.c_void_p(self._params.ctypes.data))
            ptrs.append(ctypes.c_void_p(out.ctypes.data + 8 * start * sizes[-1]))
            cfunc(ctypes.c_long(stop - start), *ptrs)

        if N >= PARALLEL_BATCH:
            half = N // 2
            with ThreadPoolExecutor(max_workers=2) as pool:
                for future in [pool.submit(run, 0, half), pool.submit(run, half, N)]:
                    future.result()
        else:
            run(0, N)
        return out


class _Bound:
    """One C function and its per-call fast path.

    With the compiled helper (`_compiled.fastcall`) a call passes the arrays'
    buffers straight to C; without it, the inputs go through Python lists into
    ctypes arrays bound once, which costs a few microseconds more.
    """

    def __init__(self, lib, spec, params, n):
        self.cfunc = getattr(lib, spec["c_function"])
        self.cfunc.restype = None
        self.address = ctypes.cast(self.cfunc, ctypes.c_void_p).value
        self.n = n
        rows, cols = spec["output"]["shape"]
        self.shape = (rows,) if cols == 1 else (rows, cols)
        self.scalar = rows == cols == 1
        self.params = params  # keeps the parameter buffer alive
        self.helper = _compiled.fastcall()
        self.inputs = [(ctypes.c_double * a["size"])() for a in spec["inputs"][:-1]]
        self.out = (ctypes.c_double * (rows * cols))()
        self.out_np = np.frombuffer(self.out, dtype=float).reshape(self.shape)
        self.args = [*self.inputs, ctypes.c_void_p(params.ctypes.data), self.out]
        self.lock = threading.Lock()

    def fast(self, args):
        """Evaluate one state given as finite float64 arrays of shape (n,); None when ``args`` are anything else.

        The general path then converts and validates, and either evaluates or
        raises the error that names what is wrong.
        """
        if self.helper is not None:
            out = np.empty(self.shape)
            if len(args) == len(self.inputs) and self.helper.call(self.address, self.params, out, self.n, *args):
                return out[0] if self.scalar else out
            return None
        try:
            seqs = [a.tolist() for a in args]
            total = 0.0
            for seq in seqs:
                total += sum(seq)  # TypeError for nested lists (batches) and non-numbers
        except (AttributeError, TypeError):
            return None
        if not math.isfinite(total) or len(seqs) != len(self.inputs):
            return None
        with self.lock:
            try:
                for buf, seq in zip(self.inputs, seqs):
                    buf[:] = seq  # ValueError for a wrong length
            except (TypeError, ValueError):
                return None
            self.cfunc(*self.args)
            out = self.out_np.copy()
        return out[0] if self.scalar else out


def _state(value, n: int, what: str):
    """``value`` as a float64 array of shape (n,) or (N, n), checked; returns (array, N or None)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected numbers, shape ({n},) or (N, {n}); got {value!r}") from None
    if a.ndim == 1 and a.shape[0] == n:
        N = None
    elif a.ndim == 2 and a.shape[1] == n:
        N = a.shape[0]
        a = np.ascontiguousarray(a)
    else:
        raise ValueError(f"{what}: expected shape ({n},) or (N, {n}), got {a.shape}")
    total = a.sum()  # one reduction catches NaN and inf anywhere
    if not math.isfinite(total):
        bad = np.argwhere(~np.isfinite(a))
        if len(bad):
            where = f"index {bad[0][0]}" if N is None else f"state {bad[0][0]}, joint {bad[0][1]}"
            raise ValueError(f"{what}: expected finite values, got {a[tuple(bad[0])]} at {where}")
    return a, N


def _count(N) -> str:
    return "one state" if N is None else f"{N} states"


def _vector(value, size: int, what: str) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.shape != (size,):
        raise ValueError(f"{what}: expected shape ({size},), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{what}: expected finite values")
    return a
