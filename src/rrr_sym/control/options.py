"""The options of the ``adaptive`` and ``smc`` controllers: `Adaptation` and `SlidingMode`."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._core import validate
from .gains import GAIN_MAX, default_gamma
from ..errors import InputError

__all__ = ["ADAPT_SUBSETS", "subset_columns", "Adaptation", "SlidingMode"]

#: The named subsets of `Adaptation`: every entry, the 10 inertial entries of every link (mass, first
#: moment, inertia), or those of the last link, where a payload at the tool point goes.
ADAPT_SUBSETS = ("all", "inertial", "last_link")

#: The entries of every link's 14 (`rrr_sym.Model.dynamic_parameter_names`) that are inertial.
_INERTIAL = ("M", "MX", "MY", "MZ", "LXX", "LYY", "LZZ", "LXY", "LYZ", "LXZ")
#: The entries bounded below by 0 by default: a mass, an inertia about an axis, an armature, a viscous friction.
_NONNEGATIVE = ("M", "LXX", "LYY", "LZZ", "IA", "FV")


def _entry(name: str) -> tuple:
    """``("LXX", 3)`` of ``"LXX_3"``."""
    kind, _, joint = name.rpartition("_")
    return kind, int(joint)


def subset_columns(subset, names) -> list:
    """The indices into ``names`` (a model's `dynamic_parameter_names`) of an `Adaptation` subset, in order.

    Parameters
    ----------
    subset : str or sequence of str
        One of `ADAPT_SUBSETS`, or entries of ``names``.
    names : tuple of str
        The dynamic parameter names, 14 per joint.

    Returns
    -------
    list of int

    Raises
    ------
    ValueError
        An unknown name, a name given twice, or an empty subset.
    """
    n = len(names) // 14
    if isinstance(subset, str) and subset in ADAPT_SUBSETS:
        if subset == "all":
            return list(range(len(names)))
        links = range(1, n + 1) if subset == "inertial" else (n,)
        return [k for k, name in enumerate(names) if _entry(name)[0] in _INERTIAL and _entry(name)[1] in links]
    items = [subset] if isinstance(subset, str) else subset
    try:
        items = list(items)
    except TypeError:
        items = None
    if not items or not all(isinstance(x, str) for x in items):
        raise InputError(f"adaptation: subset: expected one of {', '.join(ADAPT_SUBSETS)} or a list of parameter "
                         f"names such as M_{n}, MX_{n}, got {validate.describe(subset)}")
    out = []
    for name in items:
        if name in ADAPT_SUBSETS:
            raise InputError(f"adaptation: subset: {name!r} is a subset of its own: give it alone, not in a list "
                             f"with other names")
        if name not in names:
            raise InputError(f"adaptation: subset: unknown parameter {name!r}: expected one of "
                             f"{', '.join(ADAPT_SUBSETS)} or names of the model's dynamic parameters "
                             f"({names[0]} ... {names[-1]})")
        if names.index(name) in out:
            raise InputError(f"adaptation: subset: {name!r} given twice")
        out.append(names.index(name))
    return sorted(out)


@dataclass(frozen=True)
class Adaptation:
    """The options of the ``adaptive`` controller: what is adapted, how fast, within which bounds.

    Parameters
    ----------
    gamma : float or array_like, shape (m,), optional
        The diagonal of the adaptation gain ``Gamma`` (> 0, finite), one
        for every adapted entry or one per entry in the subset's order
        (kept as an array of shape (1,) or (m,)): an entry ``pi_j`` moves
        at ``-Gamma_j (Y_sl^T s)_j`` per second, so ``Gamma_j`` is in the
        unit of ``pi_j`` squared per joule.  None (the default): from the
        robot, the move and Kd (`rrr_sym.control.default_gamma`, resolved
        by `for_gains`).
    subset : str or sequence of str
        The adapted entries of ``pi`` (`rrr_sym.Model.dynamic_parameter_names`):
        ``"all"`` (default), ``"inertial"`` (every link's 10 inertial
        entries), ``"last_link"`` (the last link's 10, where a payload goes),
        or a list of names (``["M_3", "MX_3"]``).  The others are held at
        the controller model's values.
    bounds : dict, optional
        ``{name: (lo, hi)}`` box bounds of adapted entries (``lo <= hi``,
        not NaN; ``-inf``/``inf`` for none).  By default every mass, the
        diagonal inertias ``LXX, LYY, LZZ``, the armatures ``IA`` and the
        viscous frictions ``FV`` are bounded below by 0, and nothing else
        is bounded; a given bound replaces the default of its entry.

    Notes
    -----
    Every controller sample ``k`` (period ``Ts``), with the measured state,
    the adapted entries ``pi_a`` (m of them) move by the rectangle rule and
    are projected onto their box (`adapt_parameters`):
    ``pi_a,k+1 = clip(pi_a,k - Ts Gamma Y_sl[:, a]^T s_k, lo, hi)``.  The
    controller's model gives the start ``pi^_0`` (and the entries not
    adapted); a start outside the bounds is refused.
    """

    gamma: object = None
    subset: object = "all"
    bounds: object = None

    def __post_init__(self):
        if self.gamma is not None:
            gamma = validate.reals(self.gamma, "adaptation: gamma", "a number > 0 or one per adapted entry")
            if gamma.ndim > 1 or gamma.size == 0 or not np.all(np.isfinite(gamma)) or np.any(gamma <= 0) \
                    or np.any(gamma > GAIN_MAX):
                raise InputError(f"adaptation: gamma: expected finite numbers in (0, {GAIN_MAX:g}] (one, or one per "
                                 f"adapted entry), got {validate.describe(self.gamma)}")
            gamma = np.array(gamma, dtype=float).reshape(-1)  # one for all is kept as shape (1,)
            gamma.setflags(write=False)
            object.__setattr__(self, "gamma", gamma)
        if not (isinstance(self.subset, str) or isinstance(self.subset, (list, tuple))):
            raise InputError(f"adaptation: subset: expected one of {', '.join(ADAPT_SUBSETS)} or a list of "
                             f"parameter names, got {validate.describe(self.subset)}")
        object.__setattr__(self, "subset", self.subset if isinstance(self.subset, str) else tuple(self.subset))
        bounds = {} if self.bounds is None else self.bounds
        if not isinstance(bounds, dict):
            raise InputError(f"adaptation: bounds: expected a dict of name: (lo, hi), got {validate.describe(bounds)}")
        checked = {}
        for name, pair in bounds.items():
            where = f"adaptation: bounds: {name}"
            if not isinstance(name, str):
                raise InputError(f"adaptation: bounds: expected parameter names as keys, got {validate.describe(name)}")
            try:
                lo, hi = (float(x) for x in pair)
                if any(isinstance(x, (bool, str)) for x in pair):
                    raise TypeError
            except (TypeError, ValueError):
                raise InputError(f"{where}: expected two numbers (lo, hi), got {validate.describe(pair)}") from None
            if np.isnan(lo) or np.isnan(hi) or lo > hi or lo == np.inf or hi == -np.inf:
                raise InputError(f"{where}: expected lo <= hi, not NaN (inf for none), got ({lo:g}, {hi:g})")
            checked[name] = (lo, hi)
        object.__setattr__(self, "bounds", checked)

    def resolve(self, model) -> dict:
        """The options for ``model`` (the controller's): columns, names, gamma, bounds and the start.

        Parameters
        ----------
        model : rrr_sym.Model
            The controller's model (its names and its pi, the start).

        Returns
        -------
        dict
            ``columns`` (m indices into pi), ``names`` (m), ``gamma``, ``lo``,
            ``hi`` (m each), ``pi0`` (14 n: the controller model's pi);
            ``gamma`` None while it is the default (`for_gains` gives it).

        Raises
        ------
        ValueError
            An unknown name, a gamma of another length than the subset, a
            bound on an entry not adapted, or a start outside its bounds.
        """
        names = model.dynamic_parameter_names
        columns = subset_columns(self.subset, names)
        m = len(columns)
        adapted = [names[k] for k in columns]
        if self.gamma is not None and self.gamma.size not in (1, m):
            raise InputError(f"adaptation: gamma: expected one number or {m} (one per adapted entry: "
                             f"{', '.join(adapted[:4])}{' ...' if m > 4 else ''}), got {self.gamma.size}")
        gamma = None if self.gamma is None else np.broadcast_to(self.gamma.ravel(), (m,)).copy()
        lo = np.array([0.0 if _entry(name)[0] in _NONNEGATIVE else -np.inf for name in adapted])
        hi = np.full(m, np.inf)
        for name, (a, b) in self.bounds.items():
            if name not in adapted:
                raise InputError(f"adaptation: bounds: {name!r} is not an adapted entry (the subset: "
                                 f"{', '.join(adapted[:6])}{' ...' if m > 6 else ''})")
            lo[adapted.index(name)], hi[adapted.index(name)] = a, b
        pi0 = np.asarray(model.dynamic_parameters(), dtype=float)
        for j, k in enumerate(columns):
            if not lo[j] <= pi0[k] <= hi[j]:
                raise InputError(f"adaptation: bounds: {adapted[j]}: the controller model's value {pi0[k]:g} is "
                                 f"outside [{lo[j]:g}, {hi[j]:g}]; widen the bounds or correct the model")
        return {"columns": columns, "names": tuple(adapted), "gamma": gamma, "lo": lo, "hi": hi, "pi0": pi0}

    def for_gains(self, model, trajectory, Kd, control_rate, duration=None, regressor=None) -> "Adaptation":
        """These options with the default gamma resolved for these gains (itself when gamma is given).

        Parameters
        ----------
        model : rrr_sym.Model
            The controller's model.
        trajectory : a trajectory of `rrr_sym.trajectory`
        Kd : array_like, shape (n,) or (K, n)
            The derivative gains of the run (of a schedule, each joint's smallest is used).
        control_rate : float
            Hz.
        duration : float, optional
            The run (s); default the trajectory's end plus 1 s.
        regressor : ndarray, optional
            `rrr_sym.control.reference_regressor` of the adapted columns, if already computed.

        Returns
        -------
        Adaptation
            With ``gamma`` one number, `rrr_sym.control.default_gamma`.
        """
        if self.gamma is not None:
            return self
        columns = subset_columns(self.subset, model.dynamic_parameter_names)
        return replace(self, gamma=default_gamma(model, trajectory, Kd, columns, control_rate, duration,
                                                 regressor=regressor))


@dataclass(frozen=True)
class SlidingMode:
    """The options of the ``smc`` controller: the model-error bound its reaching gain is chosen from.

    Parameters
    ----------
    error_bound : float
        The relative error ``epsilon`` (>= 0) bounding every inertial entry
        of the controller's model: ``|pi_j - pi^_j| <= epsilon |pi^_j|`` for
        the 10 inertial entries of every link; default 0.2.
    payload_bound : float
        The largest payload (kg, >= 0) at the tool point the model does not
        know of, beyond ``epsilon``: it adds up to ``P |phi_j|`` to entry j,
        ``phi`` the parameters of 1 kg at the tool point; default 0.
    eta : float
        The margin (N m or N, >= 0) of the reaching condition; default 0.1.
    boundary_layer : float or array_like, shape (n,), optional
        ``phi`` (rad/s or m/s, > 0), one or per joint; default from the
        sampled loop (see Notes).
    gain : float or array_like, shape (n,), optional
        The reaching gain K (>= 0) itself, instead of the bound's.

    Notes
    -----
    With ``d = Y_sl (pi - pi^)`` the model error's torque, and the stated
    bound ``|pi_j - pi^_j| <= delta_j = epsilon |pi^_j| + P |phi_j|``
    (inertial entries; the others are taken as known),
    ``K_i = max_t sum_j |Y_sl,ij| delta_j + eta`` over the reference
    (``q = q_d``, ``qr_d = qd_d``, ``qr_dd = qdd_d``, at most 2001 times
    evenly over the run), so ``|d_i| <= K_i - eta`` while the arm tracks
    and, outside the layer, ``s_i d_i - K_i |s_i| <= -eta |s_i|``: the
    reaching condition.  Inside the layer the feedback on s is
    ``(Kd + K / phi) s``; the default ``phi_i = K_i Ts m_i / (1 - Kd_i Ts m_i)``,
    ``m_i`` the largest ``(M^-1)_ii`` of the controller's model over the
    reference, makes ``(Kd_i + K_i / phi_i) Ts m_i = 1``, half the bound 2 of
    the sampled loop (and needs ``Kd_i Ts m_i < 1``).  There the error
    settles to ``|s_i| ~ phi_i |d_i| / (K_i + Kd_i phi_i) < phi_i``.
    """

    error_bound: float = 0.2
    payload_bound: float = 0.0
    eta: float = 0.1
    boundary_layer: object = None
    gain: object = None

    #: Reference samples the reaching gain is computed over, at most.
    SAMPLES = 2001

    def __post_init__(self):
        object.__setattr__(self, "error_bound", validate.number(self.error_bound, "sliding_mode: error_bound", lo=0))
        object.__setattr__(self, "payload_bound", validate.number(self.payload_bound, "sliding_mode: payload_bound",
                                                                 lo=0, unit="kg"))
        object.__setattr__(self, "eta", validate.number(self.eta, "sliding_mode: eta", lo=0))
        for name, lo_open in (("boundary_layer", True), ("gain", False)):
            value = getattr(self, name)
            if value is not None:
                value = validate.reals(value, f"sliding_mode: {name}", "a number or one per joint")
                if value.ndim > 1 or value.size == 0 or not np.all(np.isfinite(value)) \
                        or np.any(value <= 0 if lo_open else value < 0):
                    raise InputError(f"sliding_mode: {name}: expected finite numbers {'>' if lo_open else '>='} 0 "
                                     f"(one, or one per joint), got {validate.describe(getattr(self, name))}")
                value = np.array(value, dtype=float)
                value.setflags(write=False)
                object.__setattr__(self, name, value)

    def _per_joint(self, value, n, name):
        if value.size not in (1, n):
            raise InputError(f"sliding_mode: {name}: expected one number or {n} (one per joint), got {value.size}")
        return np.broadcast_to(value.ravel(), (n,)).copy()

    def reference_terms(self, model, trajectory, duration: float) -> tuple:
        """``(bound, m)``: ``max_t sum_j |Y_sl,ij| delta_j`` and the largest ``(M^-1)_ii`` over the reference.

        Parameters
        ----------
        model : rrr_sym.Model
            The controller's model.
        trajectory : a trajectory of `rrr_sym.trajectory`
        duration : float
            The run's length (s): the reference is sampled over ``[0, duration]``.

        Returns
        -------
        bound, m : ndarray, shape (n,)
        """
        t = np.linspace(0.0, float(duration), self.SAMPLES)
        q, qd, qdd = (np.atleast_2d(np.asarray(v, dtype=float)) for v in trajectory.evaluate(t))
        Y = np.asarray(model.regressor_sl(q, qd, qd, qdd))                      # (N, n, 14 n)
        pi_hat = np.asarray(model.dynamic_parameters(), dtype=float)
        names = model.dynamic_parameter_names
        inertial = np.array([_entry(name)[0] in _INERTIAL for name in names])
        one_kg = model.with_params(payload=model.param("payload") + 1.0).dynamic_parameters() - pi_hat
        delta = np.where(inertial, self.error_bound * np.abs(pi_hat) + self.payload_bound * np.abs(one_kg), 0.0)
        with np.errstate(over="ignore", invalid="ignore"):  # a bound too large for a double: `resolve` says so
            bound = (np.abs(Y) @ delta).max(axis=0)
        M = np.asarray(model.mass_matrix(q))
        m = np.diagonal(np.linalg.inv(M), axis1=1, axis2=2).max(axis=0)
        return bound, m

    def resolve(self, model, trajectory, duration: float, Ts: float, Kd, terms=None) -> tuple:
        """``(K, phi)``, the reaching gain and the boundary layer per joint (see Notes).

        Parameters
        ----------
        model : rrr_sym.Model
            The controller's model.
        trajectory : a trajectory of `rrr_sym.trajectory`
        duration, Ts : float
            The run's length and the controller period (s).
        Kd : array_like, shape (n,)
            The derivative gains.
        terms : tuple, optional
            `reference_terms`' result, if already computed.

        Returns
        -------
        K, phi : ndarray, shape (n,)

        Raises
        ------
        ValueError
            A gain or boundary layer of another length than n, or (the
            default boundary layer) ``Kd_i Ts m_i >= 1``.
        """
        n = model.n
        bound, m = terms if terms is not None else self.reference_terms(model, trajectory, duration)
        K = bound + self.eta if self.gain is None else self._per_joint(self.gain, n, "gain")
        if not np.all(np.isfinite(K)):
            j = int(np.argmax(~np.isfinite(K)))
            raise InputError(f"sliding_mode: error_bound: the bound makes joint {j + 1}'s reaching gain K "
                             f"{K[j]:g}; expected a bound whose K is finite")
        Kd = np.asarray(Kd, dtype=float)
        if self.boundary_layer is not None:
            return K, self._per_joint(self.boundary_layer, n, "boundary_layer")
        room = 1.0 - Kd * Ts * m
        if np.any(room <= 0):
            j = int(np.argmax(room <= 0))
            raise InputError(f"sliding_mode: boundary_layer: no default for joint {j + 1}: Kd Ts (M^-1)_jj = "
                             f"{Kd[j] * Ts * m[j]:.3g} >= 1 leaves no room for the switching gain; lower Kd, raise "
                             "the control rate, or give boundary_layer")
        return K, np.maximum(K * Ts * m / room, 1e-12)
