"""Loading a generated robot model and evaluating its dynamics from NumPy.

>>> import rrr_sym
>>> model = rrr_sym.load("rrr")
>>> model.inverse_dynamics([0.1, 0.2, 0.3], [0, 0, 0], [0, 0, 0])   # doctest: +SKIP
array([...])

Every method takes one state (arrays of shape ``(n,)``) or a batch (arrays of
shape ``(N, n)``, all with the same N) and returns float64 arrays: one state
gives the output's own shape, a batch puts N in front.  Batches are evaluated
in one call into compiled C (a loop in C, split over ``threads`` threads for
large N) or by CasADi's ``map``.  A batch of one, shape ``(1, n)``, keeps its
leading axis; an empty batch ``(0, n)`` gives empty arrays.  The shapes are
the same on both backends and for every n (a one-joint robot's mass matrix is
``(1, 1)``); only the energies are floats.
"""
from __future__ import annotations

import difflib
import math
import pathlib
import threading
from dataclasses import dataclass

import casadi
import numpy as np

from .._core import validate
from ..errors import InputError
from .equations import Equations, read_equations
from .folded import folded_functions
from .generated import FUNCTIONS, find_model, read_manifest
from .native import CFunction, CompileError, compile_casadi, fastcall, load_library, warn_fallback
from .rules import INERTIA_TOL, check_physical

__all__ = ["Model", "load", "BACKENDS", "SingularMassMatrix", "BaseParameters"]

BACKENDS = ("auto", "compiled", "casadi")

#: Functions whose value is a number (a float for one state, shape (N,) for a batch).
_SCALARS = frozenset({"kinetic_energy", "potential_energy"})
#: Functions whose value is a matrix even when a dimension is 1 (a one-joint robot's M is (1, 1)).
_MATRICES = frozenset({"mass_matrix", "coriolis_matrix", "tool_pose", "jacobian", "frame_origins", "regressor",
                       "regressor_sl", "regressor_base"})


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of a robot: the identifiable combinations of the dynamic parameters.

    Attributes
    ----------
    names : tuple of str
        One per base parameter (n_b); a regrouped one ends in ``R``.
    columns : ndarray of int, shape (n_b,)
        The columns of Y (indices into pi) that form Y_b.
    K : ndarray, shape (n_b, 14 n)
        ``pi_b = K pi``.
    expressions : tuple of str
        ``"name = ..."`` for each base parameter, in the dynamic parameters.
    """

    names: tuple
    columns: np.ndarray
    K: np.ndarray
    expressions: tuple

    def of(self, pi) -> np.ndarray:
        """pi_b = K pi, shape (n_b,), for pi of shape (14 n,) (finite numbers)."""
        return self.K @ validate.vector(pi, self.K.shape[1], "BaseParameters.of: pi")


class SingularMassMatrix(InputError):
    """``forward_dynamics`` at a state whose mass matrix M is singular or not positive definite.

    Attributes
    ----------
    rows : list of int or None
        The states of a batch where M is singular (None for one state).
    """

    def __init__(self, message: str, rows=None):
        super().__init__(message)
        self.rows = rows


def load(name_or_path="rrr", backend: str = "auto", threads: int = 2) -> "Model":
    """Load a generated robot model.

    Parameters
    ----------
    name_or_path : str or os.PathLike
        A bundled robot (``"rrr"``, ``"planar2r"``, ``"puma560"``) or a folder
        written by ``python -m derive`` (the one holding ``manifest.json``).
    backend : {"auto", "compiled", "casadi"}
        ``"compiled"`` compiles the generated C once (cached) and calls it;
        ``"casadi"`` evaluates the serialized CasADi functions; ``"auto"``
        compiles and falls back to CasADi, with one warning per process,
        when there is no working C compiler.
    threads : int
        Large batches (at least 20 000 states) are split over up to this
        many threads (an integer >= 1).

    Raises
    ------
    ValueError
        Unknown robot or backend, a bad ``threads``, or a model folder that
        is incomplete, edited or stale (`ModelFolderError`, which says to
        run ``make derive``).
    rrr_sym.CompileError
        ``backend="compiled"`` and the C code cannot be compiled.
    """
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise InputError(f"backend must be one of {', '.join(BACKENDS)}, got {validate.describe(backend)}")
    threads = validate.integer(threads, "threads", lo=1)
    folder = find_model(name_or_path)
    manifest = read_manifest(folder)
    library = None
    if backend in ("auto", "compiled"):
        name = manifest["name"]
        try:
            library = load_library([folder / f"{name}.c"], name, include_dirs=[folder],
                                           note=f"rrr_sym: compiling {name} for its first use (cached afterwards)...")
        except CompileError as exc:
            if backend == "compiled":
                raise
            warn_fallback(exc, stacklevel=2)
    params = np.array([p["default"] for p in manifest["parameters"]], dtype=float)
    return Model(folder, manifest, params, library, threads=threads)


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
        ``"compiled"``, ``"compiled (parameters folded)"`` or ``"casadi"``.
    threads : int
        Large batches are split over up to this many threads.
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

    def __init__(self, folder: pathlib.Path, manifest: dict, params: np.ndarray, native=None, threads: int = 2):
        self.folder = pathlib.Path(folder)
        self._manifest = manifest
        self.name = manifest["name"]
        self.n = int(manifest["n"])
        self.threads = int(threads)
        self.param_names = tuple(p["name"] for p in manifest["parameters"])
        self._params = np.array(params, dtype=float)
        self._params.setflags(write=False)
        joints = manifest["joints"]
        self.tau_max = np.array([j["tau_max"] for j in joints], dtype=float)
        self.qd_max = np.array([j["qd_max"] for j in joints], dtype=float)
        self.q_limits = np.array([j["q_limits"] for j in joints], dtype=float)
        self._functions = {f["name"]: f for f in manifest["functions"]}
        # the C writes exactly these many values: sized from what derive generates, not from the file
        nb = len(manifest["base_parameters"]["names"])
        self._dims = {name: FUNCTIONS[name][1](self.n, nb) for name in self._functions}
        self._shapes = {name: _shape(name, *dims) for name, dims in self._dims.items()}
        # a native.Library of the generated C, or a dict of native.CFunction by C name (specialize)
        self._native = native
        self._parametric = native  # the library with p as an input (specialize() folds it)
        self.backend = "compiled" if native is not None else "casadi"
        self._cfunctions = {}
        self._fast = {}  # per-call fast paths, by function name, made on first use
        self._casadi = {}
        self._lock = threading.Lock()
        self._base = None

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
        The result must satisfy the rules the robot file does (see Raises).

        Raises
        ------
        ValueError
            Unknown names, values that are not finite numbers, a vector of the
            wrong length, or parameters a robot cannot have: a negative mass,
            motor inertia, viscous friction or payload, a zero gear ratio,
            Coulomb friction ``Tcp < 0`` or ``Tcn > 0``, or a link inertia
            (about its centre of mass) that is not positive semidefinite.
        """
        p = self.params if values is None else validate.vector(values, len(self.param_names), "with_params: values")
        for key, value in changes.items():
            if key not in self.param_names:
                close = difflib.get_close_matches(key, self.param_names, n=3)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise InputError(
                    f"with_params: unknown parameter {key!r}{hint}; expected one of the manifest's names "
                    f"({', '.join(self.param_names[:6])}, ..., payload, g_x, g_y, g_z)"
                )
            p[self.param_names.index(key)] = validate.number(value, f"with_params: {key}")
        check_physical(dict(zip(self.param_names, p.tolist())), self.n)
        return Model(self.folder, self._manifest, p, self._parametric, threads=self.threads)

    def equations(self, numeric: bool = False) -> "Equations":
        """The model's equations as a document (shows itself in Jupyter).

        Parameters
        ----------
        numeric : bool
            False: in symbols, every parameter kept (``equations.md``).  True:
            with the robot file's numbers substituted (``equations_numeric.md``).

        Returns
        -------
        rrr_sym.model.Equations
            ``.markdown``, ``.latex``, the paths, and ``_repr_markdown_``.

        Raises
        ------
        TypeError
            ``numeric`` is not a bool (Python's or NumPy's).
        ValueError
            ``numeric=True`` on a model whose
            parameters differ from the robot file's (``with_params``): the
            numeric document holds the robot file's numbers, and the message
            names the parameters that differ.
        FileNotFoundError
            The model folder has no such document.
        """
        if isinstance(numeric, np.bool_):
            numeric = bool(numeric)
        if numeric is True:
            defaults = [p["default"] for p in self._manifest["parameters"]]
            changed = [name for name, a, b in zip(self.param_names, self._params, defaults) if float(a) != float(b)]
            if changed:
                verb = "differs" if len(changed) == 1 else "differ"
                raise InputError(
                    f"equations: the numeric document holds the robot file's values, and this model's "
                    f"{', '.join(changed)} {verb} from them; use equations(numeric=False), or change the robot "
                    f"file and derive it again"
                )
        return read_equations(self.folder, numeric)

    def param(self, name: str) -> float:
        """The value of one parameter, by name."""
        if name not in self.param_names:
            raise InputError(f"unknown parameter {name!r}")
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
        """qdd solving M qdd = tau - h, shape (n,) (or (N, n)).

        Raises
        ------
        SingularMassMatrix
            Where M is singular or not positive definite (e.g. a robot whose
            links have no mass, or no inertia about a joint axis), which would
            give NaN or infinity; for a batch, ``rows`` lists the states.
        ValueError
            Where the result is not finite for another reason (inputs so large
            that it overflows).
        """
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

    # -- the regressor ----------------------------------------------------------
    @property
    def dynamic_parameter_names(self) -> tuple:
        """Names of the dynamic parameters pi (14 per joint), in order (see `regressor`)."""
        return tuple(d["name"] for d in self._manifest["dynamic_parameters"])

    def dynamic_parameters(self) -> np.ndarray:
        """pi, shape (14 n,), from this model's p (the payload folded into the last link).

        See `regressor` for the order.
        """
        return self._call("dynamic_parameters")

    def regressor(self, q, qd, qdd):
        """Y with tau = Y pi exactly: shape (n, 14 n) (or (N, n, 14 n)).

        Notes
        -----
        ``pi`` (`dynamic_parameters`, names in `dynamic_parameter_names`,
        units in the manifest) holds for each joint i, in order: ``M_i`` the
        mass, ``MX_i, MY_i, MZ_i`` the first moment ``m c`` in link frame i,
        ``LXX_i, LYY_i, LZZ_i, LXY_i, LYZ_i, LXZ_i`` the inertia about the
        origin of frame i (frame-i axes), ``IA_i = Jm G^2`` the armature,
        ``FV_i = B G^2`` viscous friction and ``FCP_i = |G| Tcp``,
        ``FCN_i = |G| Tcn`` Coulomb friction, whose columns are ``qd_i``,
        ``[qd_i > 0]`` and ``[qd_i < 0]``.  The payload is part of the last
        link's entries.  ``Y`` depends on the gravity entries of p only.
        """
        return self._call("regressor", q, qd, qdd)

    def regressor_sl(self, q, qd, qr_d, qr_dd):
        """Y_sl with Y_sl pi = M(q) qr_dd + C(q, qd) qr_d + G(q) + F(qd): shape (n, 14 n) (or (N, n, 14 n)).

        The Slotine–Li regressor: ``C`` in Christoffel form, the friction at
        the real ``qd``; with ``qr_d = qd`` and ``qr_dd = qdd`` it is `regressor`.
        """
        return self._call("regressor_sl", q, qd, qr_d, qr_dd)

    @property
    def base_parameters(self) -> "BaseParameters":
        """The base (identifiable) parameters: pi_b = K pi (see `BaseParameters`).

        They are found when the model is derived, with the robot file's
        gravity: which combinations the torques determine depends on it (a
        gravity along a joint axis leaves that link's first moments out).

        Raises
        ------
        ValueError
            This model's gravity (``g_x, g_y, g_z``) differs from the robot
            file's.
        """
        self._check_base_gravity()
        if self._base is None:
            base = self._manifest["base_parameters"]
            K = np.array(base["K"], dtype=float)
            K.setflags(write=False)
            columns = np.array(base["columns"], dtype=int)
            columns.setflags(write=False)
            self._base = BaseParameters(tuple(base["names"]), columns, K, tuple(base["expressions"]))
        return self._base

    def regressor_base(self, q, qd, qdd):
        """Y_b with tau = Y_b pi_b: shape (n, n_b) (or (N, n, n_b)); the columns ``base_parameters.columns`` of Y.

        Raises
        ------
        ValueError
            This model's gravity differs from the robot file's (see `base_parameters`).
        """
        self._check_base_gravity()
        return self._call("regressor_base", q, qd, qdd)

    def _check_base_gravity(self):
        defaults = {p["name"]: p["default"] for p in self._manifest["parameters"]}
        changed = [g for g in ("g_x", "g_y", "g_z") if self.param(g) != float(defaults[g])]
        if changed:
            now = ", ".join(f"{g} = {self.param(g):g}" for g in ("g_x", "g_y", "g_z"))
            file = ", ".join(f"{g} = {float(defaults[g]):g}" for g in ("g_x", "g_y", "g_z"))
            raise InputError(
                f"base parameters: they were found for the robot file's gravity ({file}), and this model has "
                f"{now}; use regressor (all dynamic parameters), or change the gravity in the robot file and "
                "derive it again")

    def specialize(self) -> "Model":
        """A model whose compiled code has this model's parameter values folded in.

        The parameters become constants, so every term that a zero parameter
        multiplies disappears: for the seed arm that is most of them, and the
        functions run about twice as fast (see `rrr_sym.model.folded` for how ``h`` is chosen).  The code is generated with
        CasADi, compiled once and cached by its hash; `with_params` on the
        result returns an ordinary (parametric) model.

        Raises
        ------
        rrr_sym.CompileError
            If there is no working C compiler.
        """
        folded = folded_functions(self)
        functions = []
        for fname, spec in self._functions.items():
            inputs = [casadi.SX.sym(a["name"], a["size"]) for a in spec["inputs"]]  # p stays, unused
            out = casadi.SX(folded[fname].call(inputs[:-1])[0])  # a list also for dynamic_parameters (p only)
            flat = casadi.densify(casadi.reshape(out.T, out.numel(), 1))  # row-major, as the C API
            # p, the last input, is passed once to a batch, as to the generated C
            functions.append((spec["c_function"], casadi.Function(f"folded_{fname}", inputs, [flat]),
                              (len(inputs) - 1,)))
        cfunctions = compile_casadi(functions, f"{self.name}-folded")
        model = Model(self.folder, self._manifest, self._params, cfunctions, threads=self.threads)
        model.backend = "compiled (parameters folded)"
        model._parametric = self._parametric
        return model

    def casadi(self, name: str) -> casadi.Function:
        """The serialized CasADi function ``name`` (inputs as in the manifest, ``p`` last)."""
        if name not in self._functions:
            raise InputError(f"unknown function {name!r}; expected one of {', '.join(self._functions)}")
        if name not in self._casadi:
            self._casadi[name] = casadi.Function.load(str(self.folder / self._functions[name]["casadi_file"]))
        return self._casadi[name]

    def __repr__(self):
        return f"<rrr_sym.Model {self.name!r}: n={self.n}, backend={self.backend!r}, folder={str(self.folder)!r}>"

    # -- evaluation -----------------------------------------------------------
    def _call(self, fname: str, *args):
        fast = self._fast.get(fname)
        if fast is not None:
            out = fast(args)
            if out is not None:
                return out
        return self._evaluate(fname, args)

    def _cfunction(self, fname: str) -> CFunction:
        cf = self._cfunctions.get(fname)
        if cf is None:
            spec = self._functions[fname]
            if isinstance(self._native, dict):
                cf = self._native[spec["c_function"]]
            else:
                sizes = [self.n] * len(FUNCTIONS[fname][0]) + [len(self._params)]
                cf = self._native.function(spec["c_function"], sizes, [math.prod(self._dims[fname])],
                                           shared=(len(sizes) - 1,))
            self._cfunctions[fname] = cf
        return cf

    def _make_fast(self, fname: str):
        """The per-call path: one state of finite C-contiguous float64 (n,) arrays straight into C.

        It returns None for anything else (a batch, a list, another dtype, a
        non-finite input or output), and the general path then converts,
        evaluates and reports.  It is what a call costs from Python, so it
        does as little as it can.
        """
        helper = fastcall()
        count = len(FUNCTIONS[fname][0])
        if helper is None or not 1 <= count <= 3:  # the helper takes one to three joint inputs
            return None
        call, address, params, n = helper.call, self._cfunction(fname).address, self._params, self.n
        shape, empty = self._shapes[fname], np.empty
        if shape == ():
            def fast(args):
                out = empty(1)
                if len(args) == count and call(address, params, out, n, *args) is True:
                    return float(out[0])
                return None
        else:
            def fast(args):
                out = empty(shape)
                if len(args) == count and call(address, params, out, n, *args) is True:
                    return out
                return None
        return fast

    def _evaluate(self, fname: str, args):
        names = FUNCTIONS[fname][0]
        if len(args) != len(names):  # _call's callers are the methods above; a guard, not a user error
            raise TypeError(f"{fname} takes {len(names)} arrays ({', '.join(names)}), got {len(args)}")
        arrays, batch = [], None
        for k, (argname, value) in enumerate(zip(names, args)):
            a, N = validate.states(value, self.n, f"{fname}: {argname}")
            if k == 0:
                batch = N
            elif N != batch:
                raise InputError(
                    f"{fname}: {argname} has {_count(N)} but {names[0]} has {_count(batch)}; "
                    "give all inputs the same batch size"
                )
            arrays.append(a)
        shape = self._shapes[fname]
        rows, cols = self._dims[fname]
        size = rows * cols
        compiled = self._native is not None
        if batch is None:
            if compiled:
                out = np.empty(size)
                self._cfunction(fname)(*arrays, self._params, out)
                if fname not in self._fast:
                    self._fast[fname] = self._make_fast(fname)
            else:
                out = np.array(self.casadi(fname)(*arrays, self._params), dtype=float).ravel()  # row-major
        elif batch == 0:
            out = np.empty((0, size))
        elif compiled:
            out = np.empty((batch, size))
            self._cfunction(fname).batch(batch, [*arrays, self._params], [out], threads=self.threads)
        else:
            mapped = self.casadi(fname).map(batch, "thread", self.threads)
            res = np.array(mapped(*[a.T for a in arrays], self._params), dtype=float)
            out = res.reshape(rows, batch, cols).transpose(1, 0, 2).reshape(batch, size)
        with np.errstate(over="ignore", invalid="ignore"):  # large finite values may overflow the sum
            total = float(out.sum())
        if not math.isfinite(total) and not np.isfinite(out).all():  # one reduction when all is well
            if fname == "forward_dynamics":
                self._refuse_forward(out, arrays, batch)
            self._refuse_overflow(fname, out, arrays, names, batch)
        if batch is None:
            return float(out[0]) if shape == () else out.reshape(shape)
        return out.reshape((batch,) + shape)

    def _refuse_overflow(self, fname, out, arrays, names, batch):
        """Raise for a result that is not finite although the inputs are (they checked that)."""
        bad = np.flatnonzero(~np.isfinite(out.reshape(1 if batch is None else batch, -1)).all(axis=1))
        where = "" if batch is None else (f" in {len(bad)} of {batch} states (rows "
                                          + ", ".join(map(str, bad[:10].tolist()))
                                          + (", ..." if len(bad) > 10 else "") + ")")
        sizes = ", ".join(f"|{a}| up to {float(np.abs(x).max()):.3g}" for a, x in zip(names, arrays))
        raise InputError(f"{fname}: the result overflowed (it is not finite){where} for finite inputs ({sizes}); "
                         "the inputs are too large for this robot")

    def _refuse_forward(self, out, arrays, batch):
        """Raise where forward dynamics gave NaN or infinity because M is singular (else return)."""
        q = arrays[0] if batch is not None else arrays[0][None, :]
        bad = np.flatnonzero(~np.isfinite(out.reshape(len(q), -1)).all(axis=1))
        singular = []
        for row in bad.tolist():
            M = self.mass_matrix(q[row])
            eig = np.linalg.eigvalsh((M + M.T) / 2) if np.isfinite(M).all() else np.array([np.nan])
            if not (eig.min() > INERTIA_TOL * max(1.0, float(np.abs(eig).max()))):
                singular.append((row, float(eig.min())))
        if singular:
            row, smallest = singular[0]
            if batch is None:
                raise SingularMassMatrix(
                    f"forward_dynamics: the mass matrix M is singular or not positive definite at "
                    f"q = {np.round(q[0], 6).tolist()} (smallest eigenvalue {smallest:.3g}), so M qdd = tau - h "
                    "has no unique solution; check the masses and inertias (with_params, the robot file)")
            rows = [r for r, _ in singular]
            listed = ", ".join(map(str, rows[:10])) + (f", ... ({len(rows)} in all)" if len(rows) > 10 else "")
            raise SingularMassMatrix(
                f"forward_dynamics: the mass matrix M is singular or not positive definite in {len(rows)} of "
                f"{batch} states (rows {listed}; at row {row}, q = {np.round(q[row], 6).tolist()}, smallest "
                f"eigenvalue {smallest:.3g}), so M qdd = tau - h has no unique solution there; check the masses "
                "and inertias (with_params, the robot file)", rows=rows)
        # M is positive definite where it failed: the inputs overflowed, which _refuse_overflow reports


def _shape(fname: str, rows: int, cols: int) -> tuple:
    """The shape of one state's output, the same on both backends and for every n."""
    if fname in _SCALARS:
        return ()
    if fname in _MATRICES or cols != 1:
        return (rows, cols)
    return (rows,)


def _count(N) -> str:
    return "one state" if N is None else f"{N} states"
