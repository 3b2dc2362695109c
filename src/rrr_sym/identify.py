"""Identifying a robot's dynamic parameters from measured motion and torque.

>>> import rrr_sym
>>> from rrr_sym import identify
>>> nominal = rrr_sym.load("rrr")
>>> plant = nominal.with_params(payload=0.5)            # the arm as it really is
>>> result = identify.identify_model(plant, nominal)    # doctest: +SKIP
>>> result.model                                        # the identified arm, a rrr_sym.Model  # doctest: +SKIP

The pipeline (`identify_model`, and ``python -m rrr_sym.identify``):

1. **Excitation**: a Fourier-series trajectory designed for a well-conditioned
   regressor (`rrr_sym.excitation.design_excitation`).
2. **Data**: the closed loop (computed torque on the nominal model) runs the
   excitation; `record` keeps, at the controller rate, the time, the joint
   positions with seeded Gaussian noise and the applied torque (optionally
   with noise): a `rrr_sym.recording.Recording`, written and read as CSV or
   NPZ (the format is in `rrr_sym.recording`).  A real robot's log in that
   format works the same way.
3. **Processing** (`rrr_sym.recording.process`): a zero-phase Butterworth
   low-pass filter (order 4, default cutoff 5 Hz) on q and tau, qd and qdd
   by central differences of the filtered q, the filter's ends dropped.
4. **Estimation** on the base parameters pi_b (``model.base_parameters``,
   tau = Y_b pi_b): `least_squares` (OLS, or Gautier's WLS with per-joint
   weights from the residual), with standard errors and relative standard
   errors; and `physical_estimate`, a physically consistent full pi (every
   link's pseudo-inertia positive semidefinite) by IPOPT.
5. **Output**: `write_parameters` (``identified.toml``: a ``[parameters]``
   table of overrides that `read_parameters` checks and
   ``rrr_sym.load(...).with_params(**read_parameters(path, model))`` applies),
   and `IdentificationResult.report` / `IdentificationResult.plot`, with the
   torque residual on a separate validation run.

Where the payload goes
----------------------
The dynamic parameters pi hold the payload inside the last link's entries.
The identified parameters are written back with ``payload = 0`` and the
last link absorbing it (mass, centre of mass and inertia of link n with the
payload in it), so a model built from ``identified.toml`` is the arm *with*
the payload it was identified with.
"""
from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass

import casadi
import numpy as np

from . import _inputs
from ._files import read_toml, write_text_atomically
from .model import Model
from .recording import MIN_SAMPLES, Recording, Samples, process, read_recording, record

__all__ = ["IdentificationFailed", "Recording", "Samples", "Estimate", "PhysicalEstimate", "IdentificationResult",
           "record", "read_recording", "process", "least_squares", "physical_estimate", "pseudo_inertia",
           "parameters_of", "write_parameters", "parameters_text", "read_parameters", "torque_residual",
           "identify_model", "identify_recordings", "MIN_SAMPLES", "MAX_CONDITION", "REGULARIZATION_SCALES", "main"]

#: The scale of each kind of dynamic parameter (`rrr_sym.Model.dynamic_parameter_names` without the joint)
#: in the regularisation of `physical_estimate`: mass (kg), first moment (kg m), inertia (kg m^2),
#: armature (kg m^2), viscous (N m s), Coulomb (N m).
REGULARIZATION_SCALES = {"M": 1.0, "MX": 0.1, "MY": 0.1, "MZ": 0.1, "LXX": 0.01, "LYY": 0.01, "LZZ": 0.01,
                         "LXY": 0.01, "LYZ": 0.01, "LXZ": 0.01, "IA": 0.01, "FV": 0.1, "FCP": 0.1, "FCN": 0.1}


# ----------------------------------------------------------------------------- least squares

@dataclass(frozen=True)
class Estimate:
    """Base parameters by least squares.

    Attributes
    ----------
    method : str
        ``"ols"`` or ``"wls"``.
    names : tuple of str
        The base parameters (``model.base_parameters.names``).
    values, std_errors : ndarray, shape (n_b,)
        The estimate and its standard errors ``sqrt(diag(s^2 (W^T W)^-1))``
        (W the stacked, for WLS weighted, base regressor).
    relative_std_errors : ndarray, shape (n_b,)
        ``100 std_errors / |values|`` (%; inf where a value is 0).
    condition_number : float
        cond(W) (2-norm).
    sigma : ndarray, shape (n,)
        Per joint, the standard deviation of the torque residual (OLS; for
        WLS the one its weights 1 / sigma come from).
    rows : int
        Rows of W (samples times joints).
    """

    method: str
    names: tuple
    values: np.ndarray
    std_errors: np.ndarray
    relative_std_errors: np.ndarray
    condition_number: float
    sigma: np.ndarray
    rows: int

    def table(self) -> list:
        """Markdown table lines: name, estimate, standard error, relative %."""
        lines = ["| parameter | estimate | std. error | rel. std. error (%) |", "|---|---:|---:|---:|"]
        for name, v, s, r in zip(self.names, self.values, self.std_errors, self.relative_std_errors):
            lines.append(f"| {name} | {v:.6g} | {s:.3g} | {r:.3g} |")
        return lines


def _joint_sigma(r, nb: int) -> np.ndarray:
    """Per joint, the residual's standard deviation, ``|r_j|^2 / (N - n_b / n)`` (r of shape (N, n))."""
    N, n = r.shape
    return np.sqrt((r ** 2).sum(axis=0) / (N - nb / n))


#: A stacked regressor less well conditioned than this does not determine the base parameters.
MAX_CONDITION = 1e10


def _check_excited(W, names) -> None:
    """ValueError naming the base parameters the data leave undetermined (cond(W) beyond `MAX_CONDITION`)."""
    scale = np.linalg.norm(W, axis=0)
    unused = [name for name, s in zip(names, scale) if not s > 0]
    if unused:
        raise ValueError(f"the data do not excite {', '.join(unused)} (their regressor columns are zero: a joint "
                         "that never moves, or never in one direction); use data in which every joint moves both "
                         "ways")
    cond = np.linalg.cond(W / scale)
    if not cond < MAX_CONDITION:
        _, _, Vt = np.linalg.svd(W / scale, full_matrices=False)
        worst = [names[k] for k in np.argsort(-np.abs(Vt[-1]))[:3]]
        raise ValueError(f"the data do not determine the base parameters (condition number {cond:.3g} of the "
                         f"column-scaled regressor); the combination least determined involves "
                         f"{', '.join(worst)}; use a richer excitation")


def least_squares(Yb, tau, method: str = "wls", names=None) -> Estimate:
    """OLS or Gautier's WLS on stacked base regressors.

    Parameters
    ----------
    Yb : ndarray, shape (N, n, n_b)
        ``model.regressor_base`` at the samples.
    tau : ndarray, shape (N, n)
        The torques.
    method : {"ols", "wls"}
        WLS (Gautier) weights joint j's rows by ``1 / sigma_j``, sigma_j^2 the
        variance of joint j's OLS residual (``|r_j|^2 / (N - n_b / n)``), then
        once more by that of the first WLS fit's residual (the OLS residual of
        one joint holds some of the others' noise).
    names : tuple of str, optional

    Returns
    -------
    Estimate

    Notes
    -----
    With ``W`` the (weighted) stack of N n rows and ``r`` its residual,
    ``s^2 = |r|^2 / (N n - n_b)`` and the covariance is ``s^2 (W^T W)^-1``.
    """
    method = _inputs.choice(method, ("ols", "wls"), "method")
    Yb = _inputs.reals(Yb, "Yb", "base regressors, shape (N, n, n_b)")
    tau = _inputs.reals(tau, "tau", "torques, shape (N, n)")
    if Yb.ndim != 3 or tau.shape != Yb.shape[:2]:
        raise ValueError(f"Yb, tau: expected shapes (N, n, n_b) and (N, n), got {Yb.shape} and {tau.shape}")
    N, n, nb = Yb.shape
    if N * n <= nb:
        raise ValueError(f"Yb: {N * n} rows cannot determine {nb} base parameters; expected more samples")
    names = tuple(names) if names is not None else tuple(f"b{k + 1}" for k in range(nb))
    W, y = Yb.reshape(N * n, nb), tau.reshape(N * n)
    _check_excited(W, names)
    theta = np.linalg.lstsq(W, y, rcond=None)[0]
    sigma = _joint_sigma((y - W @ theta).reshape(N, n), nb)
    if method == "wls":
        W0, y0 = W, y
        for step in range(2):  # the OLS residual mixes the joints' noise: weigh once more by the WLS residual
            if np.any(sigma <= 0):
                k = int(np.argmax(sigma <= 0))
                raise ValueError(f"tau: joint {k + 1}'s residual is exactly zero, so WLS has no weight for it; "
                                 "use method 'ols'")
            w = np.tile(1.0 / sigma, N)
            W, y = W0 * w[:, None], y0 * w
            theta = np.linalg.lstsq(W, y, rcond=None)[0]
            if step == 0:
                sigma = _joint_sigma((y0 - W0 @ theta).reshape(N, n), nb)
    resid = y - W @ theta
    s2 = float(resid @ resid) / (N * n - nb)
    cov = s2 * np.linalg.inv(W.T @ W)
    std = np.sqrt(np.diag(cov))
    with np.errstate(divide="ignore"):
        rel = np.where(theta != 0, 100.0 * std / np.abs(theta), np.inf)
    return Estimate(method, names, theta, std, rel, float(np.linalg.cond(W)), sigma, N * n)


# ----------------------------------------------------------------------------- physical consistency

def pseudo_inertia(pi_link) -> np.ndarray:
    """One link's pseudo-inertia ``J = [[tr(L)/2 I - L, h], [h^T, m]]``.

    Parameters
    ----------
    pi_link : array_like
        The link's dynamic parameters: at least the first 10 of its 14
        (``M, MX, MY, MZ, LXX, LYY, LZZ, LXY, LYZ, LXZ``).

    Returns
    -------
    ndarray, shape (4, 4)
    """
    m, h, L6 = pi_link[0], np.asarray(pi_link[1:4], float), pi_link[4:10]
    xx, yy, zz, xy, yz, xz = L6
    L = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=float)
    J = np.zeros((4, 4))
    J[:3, :3] = np.trace(L) / 2 * np.eye(3) - L
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def _link_of_cholesky(U):
    """m, h, L (6 entries) of J = U U^T, U a CasADi 4 x 4."""
    J = casadi.mtimes(U, U.T)
    S = J[:3, :3]
    tr = S[0, 0] + S[1, 1] + S[2, 2]
    L = tr * casadi.DM.eye(3) - S
    return [J[3, 3], J[0, 3], J[1, 3], J[2, 3], L[0, 0], L[1, 1], L[2, 2], L[0, 1], L[1, 2], L[0, 2]]


def _positive_definite(J, min_mass: float) -> np.ndarray:
    """J with its eigenvalues raised to at least 1e-6 of the largest, and J[3, 3] (the mass) to ``min_mass``."""
    values, vectors = np.linalg.eigh((J + J.T) / 2)
    floor = max(1e-6 * abs(values).max(), 1e-12)
    J = (vectors * np.maximum(values, floor)) @ vectors.T
    J[3, 3] = max(J[3, 3], min_mass)
    return J + floor * 1e-3 * np.eye(4)


def _upper_cholesky(J) -> np.ndarray:
    """U upper triangular with U U^T = J (J symmetric positive definite)."""
    P = np.eye(4)[::-1]
    return P @ np.linalg.cholesky(P @ J @ P) @ P


@dataclass(frozen=True)
class PhysicalEstimate:
    """A physically consistent estimate of the full dynamic parameters.

    Attributes
    ----------
    pi : ndarray, shape (14 n,)
    params : ndarray, shape (n_p,)
        ``pi`` written back to the model's parameters (`parameters_of`).
    pseudo_inertias : ndarray, shape (n, 4, 4)
    min_eigenvalues : ndarray, shape (n,)
        The smallest eigenvalue of each pseudo-inertia (kg m^2; >= 0 up to rounding).
    residual_rms : ndarray, shape (n,)
        Per joint, the RMS torque residual on the samples it was fitted to.
    regularization : float
        The weight rho of the regularisation (see `physical_estimate`).
    status : str
        IPOPT's return status.
    iterations : int
    """

    pi: np.ndarray
    params: np.ndarray
    pseudo_inertias: np.ndarray
    min_eigenvalues: np.ndarray
    residual_rms: np.ndarray
    regularization: float
    status: str
    iterations: int


def physical_estimate(model, samples: Samples, prior=None, sigma=None, regularization: float = 1e-4,
                      min_mass: float = 1e-4, max_iter: int = 3000) -> PhysicalEstimate:
    """The full pi with every link's pseudo-inertia positive semidefinite, by IPOPT.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot (its regressor; gear ratios and gravity of its parameters are kept).
    samples : Samples
    prior : rrr_sym.Model, optional
        The model the estimate is drawn towards where the data say nothing
        (default ``model``).
    sigma : array of shape (n,), optional
        Per-joint torque noise (default the OLS residual's, as WLS).
    regularization : float
        rho > 0 (see Notes): it also fixes what the data cannot tell apart.
    min_mass : float
        Every link's mass is at least this (kg), > 0, so that its centre of
        mass is defined.
    max_iter : int

    Returns
    -------
    PhysicalEstimate

    Raises
    ------
    ValueError
        A bad argument, or data that do not determine the base parameters.
    IdentificationFailed
        IPOPT did not converge.

    Notes
    -----
    Each link's pseudo-inertia ``J_i = [[tr(L_i)/2 I - L_i, h_i], [h_i^T, m_i]]``
    (Wensing, Kim and Slotine 2017) is ``U_i U_i^T`` with ``U_i`` upper
    triangular (its diagonal >= 0, ``U_i[3, 3] >= sqrt(min_mass)``), so J_i is
    positive semidefinite by construction; armature, viscous friction and
    Tcp are bounded >= 0, Tcn <= 0.  IPOPT minimises
    ``|W K pi - y|^2 / R + rho sum_j ((pi_j - pi0_j) / s_j)^2`` with W, y the
    weighted (rows / sigma_j) stacked base regressor and torques, R their rows,
    pi0 the prior's pi and s_j `REGULARIZATION_SCALES`.
    """
    if not isinstance(model, Model):
        raise ValueError(f"model: expected a rrr_sym.Model, got {_inputs.describe(model)}")
    if not isinstance(samples, Samples):
        raise ValueError(f"samples: expected a rrr_sym.recording.Samples (process), got {_inputs.describe(samples)}")
    prior = model if prior is None else prior
    if not isinstance(prior, Model) or prior.name != model.name:
        raise ValueError(f"prior: expected a model of {model.name!r}, got {_inputs.describe(prior)}")
    n = model.n
    rho = _inputs.number(regularization, "regularization", lo=0, lo_open=True)
    min_mass = _inputs.number(min_mass, "min_mass", lo=0, lo_open=True, unit="kg")
    base = model.base_parameters
    Yb = model.regressor_base(samples.q, samples.qd, samples.qdd)
    N = Yb.shape[0]
    if sigma is None:
        sigma = least_squares(Yb, samples.tau, "ols").sigma
    sigma = _inputs.vector(sigma, n, "sigma", lo=0, lo_open=True)
    w = np.tile(1.0 / sigma, N)
    W = Yb.reshape(N * n, -1) * w[:, None]
    _check_excited(W, base.names)
    y = samples.tau.reshape(N * n) * w
    # |W K pi - y|^2 = |R K pi - Q^T y|^2 + const (W = Q R): no cancellation of large terms, whatever the rows
    Qw, Rw = np.linalg.qr(W)
    RK, z, rows = Rw @ base.K, Qw.T @ y, N * n
    pi0 = prior.dynamic_parameters()
    scales = np.array([REGULARIZATION_SCALES[name.rsplit("_", 1)[0]] for name in model.dynamic_parameter_names])

    # IPOPT starts from the unconstrained regularised fit, each pseudo-inertia projected onto the
    # positive definite matrices: near the optimum when few constraints are active
    D = rho / scales ** 2
    start = np.linalg.solve(RK.T @ RK / rows + np.diag(D), RK.T @ z / rows + D * pi0)
    x, lbx, ubx, x0, pis = [], [], [], [], []
    tri = [(r, k) for r in range(4) for k in range(r, 4)]
    for i in range(n):
        link = start[14 * i:14 * i + 14]
        U0 = _upper_cholesky(_positive_definite(pseudo_inertia(link), min_mass))
        u = casadi.SX.sym(f"U{i + 1}", len(tri))
        U = casadi.SX.zeros(4, 4)
        for k, (r, col) in enumerate(tri):
            U[r, col] = u[k]
            lo = (math.sqrt(min_mass) if (r, col) == (3, 3) else 0.0) if r == col else -np.inf
            lbx.append(lo)
            ubx.append(np.inf)
            x0.append(max(U0[r, col], lo))
        rest = casadi.SX.sym(f"f{i + 1}", 4)
        lbx += [0.0, 0.0, 0.0, -np.inf]
        ubx += [np.inf, np.inf, np.inf, 0.0]
        x0 += [max(link[10], 0.0), max(link[11], 0.0), max(link[12], 0.0), min(link[13], 0.0)]
        x += [u, rest]
        pis += _link_of_cholesky(U) + [rest[k] for k in range(4)]
    X = casadi.vertcat(*x)
    pi = casadi.vertcat(*pis)
    fit = casadi.sumsqr(casadi.mtimes(casadi.DM(RK), pi) - casadi.DM(z)) / rows
    reg = casadi.sumsqr((pi - casadi.DM(pi0)) / casadi.DM(scales))
    solver = casadi.nlpsol("physical", "ipopt", {"x": X, "f": fit + rho * reg}, {
        "ipopt.max_iter": _inputs.integer(max_iter, "max_iter", lo=1), "ipopt.print_level": 0,
        "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
        # where the fit wants a pseudo-inertia on the boundary (singular), U U^T converges slowly: stop once the
        # objective stops changing
        "ipopt.acceptable_tol": 1e-2, "ipopt.acceptable_obj_change_tol": 1e-10, "ipopt.acceptable_iter": 10})
    sol = solver(x0=x0, lbx=lbx, ubx=ubx)
    stats = solver.stats()
    status, iterations = str(stats.get("return_status", "unknown")), int(stats.get("iter_count", 0))
    # IPOPT relaxes bounds by 1e-8: the signs of the friction terms must hold exactly
    xs = np.clip(np.array(sol["x"], dtype=float).ravel(), lbx, ubx)
    if not stats.get("success", False):
        raise IdentificationFailed(f"the physically consistent estimate did not converge: IPOPT status {status} "
                                   f"after {iterations} iterations; a larger regularization may help")
    pi_hat = np.array(casadi.Function("pi", [X], [pi])(xs), dtype=float).ravel()
    Js = np.array([pseudo_inertia(pi_hat[14 * i:14 * i + 14]) for i in range(n)])
    params = parameters_of(model, pi_hat)
    tau_fit = Yb @ (base.K @ pi_hat)
    rms = np.sqrt(((samples.tau - tau_fit) ** 2).mean(axis=0))
    return PhysicalEstimate(pi_hat, params, Js, np.array([np.linalg.eigvalsh(J).min() for J in Js]), rms, rho,
                            status, iterations)


def parameters_of(model, pi) -> np.ndarray:
    """The model's parameter vector p with these dynamic parameters pi, payload 0 (the last link holds it).

    Parameters
    ----------
    model : rrr_sym.Model
        Its gear ratios and gravity are kept.
    pi : array_like, shape (14 n,)

    Returns
    -------
    ndarray, shape (n_p,)

    Notes
    -----
    Gear ratios and gravity are the model's; ``c = h / m``, the inertia about
    the centre of mass ``I = L - (|h|^2 I3 - h h^T) / m``, ``Jm = IA / G^2``,
    ``B = FV / G^2``, ``Tcp = FCP / |G|``, ``Tcn = FCN / |G|``.

    Raises
    ------
    ValueError
        A link mass that is not > 0, unless mass and first moment are both
        0 (a massless link with inertia: its centre of mass is written 0).
    """
    pi = _inputs.vector(pi, 14 * model.n, "pi")
    p = dict(zip(model.param_names, model.params.tolist()))
    for i in range(model.n):
        link = pi[14 * i:14 * i + 14]
        m, h = link[0], link[1:4]
        massless = m == 0 and not np.any(h)  # a body with inertia and no mass (the Puma's first link): c = 0
        if not (m > 0 or massless):
            raise ValueError(f"pi: link {i + 1} has mass {m:g} and first moment {h.tolist()}; expected a mass > 0, "
                             "or a mass and first moment both 0")
        J = pseudo_inertia(link)
        L = np.trace(J[:3, :3]) * np.eye(3) - J[:3, :3]
        c = np.zeros(3) if massless else h / m
        Ic = L if massless else L - (h @ h * np.eye(3) - np.outer(h, h)) / m
        G = p[f"G{i + 1}"]
        k = i + 1
        p.update({f"m{k}": m, f"c{k}x": c[0], f"c{k}y": c[1], f"c{k}z": c[2],
                  f"I{k}xx": Ic[0, 0], f"I{k}yy": Ic[1, 1], f"I{k}zz": Ic[2, 2], f"I{k}xy": Ic[0, 1],
                  f"I{k}yz": Ic[1, 2], f"I{k}xz": Ic[0, 2], f"Jm{k}": link[10] / G ** 2, f"B{k}": link[11] / G ** 2,
                  f"Tcp{k}": link[12] / abs(G), f"Tcn{k}": link[13] / abs(G)})
    p["payload"] = 0.0
    return np.array([p[name] for name in model.param_names])


# ----------------------------------------------------------------------------- identified.toml

#: The parameters `parameters_text` writes: every link's, and the payload (not gear ratios, not gravity).
def _written_names(model) -> list:
    return [name for name in model.param_names if not (name.startswith("G") or name.startswith("g_"))]


def parameters_text(model, params, header=()) -> str:
    """The text of ``identified.toml``: comment lines, then a ``[parameters]`` table.

    Parameters
    ----------
    model : rrr_sym.Model
        The robot (its parameter names).
    params : array_like, shape (n_p,)
        The parameter vector; every link's entries and the payload are
        written (not the gear ratios and gravity, which identification keeps).
    header : sequence of str
        Comment lines (without ``#``).

    Returns
    -------
    str
    """
    params = _inputs.vector(params, len(model.param_names), "params")
    values = dict(zip(model.param_names, params.tolist()))
    lines = [f"# {line}" for line in header]
    lines += ["# read by rrr_sym.identify.read_parameters and python -m rrr_sym.simulate --controller-params",
              f"robot = {json.dumps(model.name)}", "[parameters]"]
    lines += [f"{name} = {float(values[name])!r}" for name in _written_names(model)]
    return "\n".join(lines) + "\n"


def write_parameters(path, model, params, header=()) -> pathlib.Path:
    """Write `parameters_text` to a file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
    model, params, header
        As `parameters_text`.

    Returns
    -------
    pathlib.Path
    """
    text = parameters_text(model, params, header)
    path = pathlib.Path(path)
    write_text_atomically(path, text)
    return path


def read_parameters(path, model) -> dict:
    """The overrides of an ``identified.toml``, checked against ``model``: ``{name: value}``.

    ``rrr_sym.load(...).with_params(**read_parameters(path, model))`` applies them.

    Parameters
    ----------
    path : str or os.PathLike
    model : rrr_sym.Model
        The robot the file is for.

    Returns
    -------
    dict
        Parameter name -> float.

    Raises
    ------
    ValueError
        A file that cannot be read, is not TOML, has no ``robot`` key naming
        ``model``'s robot, no ``[parameters]`` table or anything beside them, an unknown parameter name, a value that
        is not a finite number, or values the robot cannot have (a negative
        mass, an inertia that is not positive semidefinite, ...); the message
        names the file and the key.
    """
    path = pathlib.Path(path)
    data = read_toml(path, "parameter file")
    if not data:
        raise ValueError(f"{path}: expected robot = \"{model.name}\" and a [parameters] table of name = value, got "
                         "an empty file")
    robot = data.get("robot")
    if "robot" not in data:
        raise ValueError(f"{path}: expected a key robot = \"{model.name}\" naming the robot the parameters are for "
                         "(python -m rrr_sym.identify writes it)")
    if robot != model.name:
        raise ValueError(f"{path}: robot: the parameters are for {_inputs.describe(robot)}, not {model.name!r}; "
                         f"expected a file identified on {model.name}")
    table = data.get("parameters")
    if not isinstance(table, dict):
        raise ValueError(f"{path}: expected a [parameters] table of name = value, got "
                         + (f"keys {', '.join(sorted(data))}" if data else "an empty file"))
    extra = sorted(set(data) - {"parameters", "robot"})
    if extra:
        raise ValueError(f"{path}: unknown key {extra[0]!r} beside the [parameters] table")
    if not table:
        raise ValueError(f"{path}: the [parameters] table is empty; expected name = value lines")
    out = {}
    for name, value in table.items():
        if name not in model.param_names:
            import difflib

            close = difflib.get_close_matches(name, model.param_names, n=3)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise ValueError(f"{path}: parameters.{name}: unknown parameter of {model.name}{hint}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{path}: parameters.{name}: expected a number, got {_inputs.describe(value)}")
        out[name] = _inputs.number(value, f"{path}: parameters.{name}")
    try:
        model.with_params(**out)
    except ValueError as exc:
        raise ValueError(f"{path}: {str(exc).removeprefix('with_params: ')}") from None
    return out


# ----------------------------------------------------------------------------- validation and the pipeline

def torque_residual(model, samples: Samples) -> np.ndarray:
    """The RMS torque residual per joint of a model on samples.

    Parameters
    ----------
    model : rrr_sym.Model
    samples : Samples

    Returns
    -------
    ndarray, shape (n,)
        ``sqrt(mean((samples.tau - model.inverse_dynamics(q, qd, qdd))^2))`` per joint.
    """
    tau = model.inverse_dynamics(samples.q, samples.qd, samples.qdd)
    return np.sqrt(((samples.tau - tau) ** 2).mean(axis=0))


@dataclass
class IdentificationResult:
    """What `identify_model` found, with its report and figure.

    Attributes
    ----------
    model : rrr_sym.Model
        The identified model (the estimate of ``method`` written back; for
        ``"ols"``/``"wls"`` the base estimate is written into the nominal
        model's pi along K's independent columns, see `identify_model`).
    nominal : rrr_sym.Model
    method : str
    estimate : Estimate
        The base parameters by ``"wls"`` (or ``"ols"`` when that is the method).
    physical : PhysicalEstimate or None
    recording, validation_recording : Recording
    samples, validation : Samples
    residual : dict
        Per model (``"nominal"``, ``"identified"``, ``"base"``), the RMS torque residual per joint on the
        validation run, shape (n,).
    design : rrr_sym.excitation.ExcitationDesign or None
    true_base : ndarray or None
        The plant's base parameters when it is known (a simulated run).
    source : str
        Where the data came from, in words (for the report and identified.toml).
    """

    model: Model
    nominal: Model
    method: str
    estimate: Estimate
    physical: PhysicalEstimate | None
    recording: Recording
    validation_recording: Recording
    samples: Samples
    validation: Samples
    residual: dict
    design: object = None
    true_base: np.ndarray | None = None
    source: str = "a simulated excitation run"

    @property
    def warnings(self) -> list:
        """The joints whose validation torques the identified model predicts no better than the nominal model.

        Such an identification has not helped there (data that do not excite
        the joint, friction the filter smears, a model structure that does
        not fit): one line per joint, empty when every joint improved.
        """
        nominal, identified = self.residual["nominal"], self.residual["identified"]
        return [f"joint {j + 1}: the identified model predicts the validation torques no better than the nominal "
                f"model (residual RMS {identified[j]:.3g} against {nominal[j]:.3g}); check the excitation, the "
                "filter's cutoff and the friction" for j in range(len(nominal)) if not identified[j] < nominal[j]]

    def report(self) -> str:
        """The report, Markdown."""
        n = self.model.n
        e = self.estimate
        lines = [f"# Identification of {self.model.name}", "",
                 f"Data: {self.source}; {self.recording.t.size} samples at {1 / self.recording.dt:.6g} Hz, "
                 f"{self.samples.t.size} used after processing.", "", f"Processing: {self.samples.filter}.", ""]
        if self.design is not None:
            d = self.design
            tr = d.trajectory
            lines += [f"Excitation: Fourier series, {tr.harmonics} harmonics, period {tr.period:g} s x "
                      f"{tr.periods}; cond(W) {d.condition_number:.4g} (seeded start {d.start_condition_number:.4g}"
                      f"; IPOPT {d.status}, {d.iterations} iterations).", ""]
        lines += [f"## Base parameters ({e.method.upper()})", "",
                  f"Condition number of the {'weighted ' if e.method == 'wls' else ''}stacked base regressor: "
                  f"{e.condition_number:.4g} ({e.rows} rows). Per-joint torque residual sigma: "
                  + ", ".join(f"{s:.3g}" for s in e.sigma) + " N m.", ""]
        table = e.table()
        if self.true_base is not None:
            table[0] = table[0] + " true |"
            table[1] = table[1] + "---:|"
            table[2:] = [row + f" {v:.6g} |" for row, v in zip(table[2:], self.true_base)]
        lines += table + [""]
        if self.physical is not None:
            ph = self.physical
            lines += ["## Physically consistent estimate", "",
                      f"IPOPT {ph.status} in {ph.iterations} iterations; regularisation rho = {ph.regularization:g} "
                      "towards the nominal model; smallest eigenvalue of each pseudo-inertia: "
                      + ", ".join(f"{v:.3g}" for v in ph.min_eigenvalues) + " kg m^2; fit residual RMS: "
                      + ", ".join(f"{v:.3g}" for v in ph.residual_rms) + " N m.", ""]
        lines += ["## Validation (a separate run)", "", "| model | " + " | ".join(f"joint {j + 1}" for j in range(n))
                  + " |", "|---|" + "---:|" * n]
        for key, label in (("nominal", "nominal model"), ("base", f"base parameters ({e.method.upper()})"),
                           ("identified", f"identified model ({self.method})")):
            if key in self.residual:
                lines.append(f"| {label} | " + " | ".join(f"{v:.4g}" for v in self.residual[key]) + " |")
        lines += ["", "Torque residual RMS (N m or N) on the validation run: measured (filtered) minus predicted.",
                  ""]
        lines += [f"Warning: {w}." for w in self.warnings] + ([""] if self.warnings else [])
        return "\n".join(lines)

    def plot(self, path=None):
        """Measured vs predicted torque on the validation run, one row per joint.

        Parameters
        ----------
        path : str or os.PathLike, optional
            Save the figure there (and close it).

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        v = self.validation
        n = self.model.n
        fig, axes = plt.subplots(n, 1, figsize=(8, 2.4 * n), sharex=True, squeeze=False)
        predicted = self.model.inverse_dynamics(v.q, v.qd, v.qdd)
        nominal = self.nominal.inverse_dynamics(v.q, v.qd, v.qdd)
        joints = self.model.manifest["joints"]
        for j, ax in enumerate(axes[:, 0]):
            ax.plot(v.t, v.tau[:, j], color="k", lw=1.6, label="measured (filtered)")
            ax.plot(v.t, predicted[:, j], color="tab:red", lw=1.0, ls="--", label=f"identified ({self.method})")
            ax.plot(v.t, nominal[:, j], color="tab:blue", lw=0.8, ls=":", label="nominal model")
            ax.set_ylabel(f"tau{j + 1} [{'N' if joints[j]['type'] == 'prismatic' else 'N m'}]")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(loc="upper right", fontsize=8)
        axes[0, 0].set_title(f"{self.model.name}: validation run, measured vs predicted torque")
        axes[-1, 0].set_xlabel("t [s]")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
            plt.close(fig)
        return fig


class IdentificationFailed(RuntimeError):
    """The estimate did not converge, or cannot be written back as the parameters of a robot.

    Parameters
    ----------
    message : str
        What failed and what to do instead.
    """

    def __init__(self, message: str):
        super().__init__(message)


def _model_of_base(nominal, theta, method):
    """The nominal model with the independent columns of pi set so that K pi = theta (the rest kept)."""
    base = nominal.base_parameters
    pi = nominal.dynamic_parameters()
    # pi_b = K pi, K[:, columns] = I: move the independent entries by the difference
    pi[base.columns] += theta - base.K @ pi
    try:
        return nominal.with_params(parameters_of(nominal, pi))
    except ValueError as exc:
        raise IdentificationFailed(
            f"the {method.upper()} base parameters written into the nominal model are not a robot's: "
            f"{str(exc).removeprefix('with_params: ').removeprefix('pi: ')}; use method 'physical', which keeps "
            "every link physically valid") from None


def identify_recordings(nominal, recording, validation_recording, method="physical", cutoff=5.0,
                        regularization=1e-4, plant=None, design=None, source="a recording") -> IdentificationResult:
    """Identify from a recording and validate on another (what `identify_model` does after its runs).

    Parameters
    ----------
    nominal : rrr_sym.Model
        The robot's model: its regressor, and the prior of the physical estimate.
    recording, validation_recording : Recording
        The data to estimate from and the data to check the estimate on.
    method : {"physical", "wls", "ols"}
        As `identify_model`.
    cutoff : float
        The low-pass cutoff (Hz) of `process`.
    regularization : float
        rho of `physical_estimate`.
    plant : rrr_sym.Model, optional
        The true arm when it is known (a simulation): the report lists its base parameters.
    design : rrr_sym.excitation.ExcitationDesign, optional
        The excitation the recording ran, for the report.
    source : str
        Where the data came from, in words.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ValueError
        A bad argument, or recordings too short for the filter.
    IdentificationFailed
        The physical estimate did not converge, or a base estimate is not a robot's parameter set.
    """
    method = _inputs.choice(method, ("ols", "wls", "physical"), "method")
    if not isinstance(nominal, Model):
        raise ValueError(f"nominal: expected a rrr_sym.Model (rrr_sym.load), got {_inputs.describe(nominal)}")
    for name, value in (("recording", recording), ("validation_recording", validation_recording)):
        if not isinstance(value, Recording) or value.n != nominal.n:
            raise ValueError(f"{name}: expected a Recording of {nominal.n} joints, got {_inputs.describe(value)}")
    samples = process(recording, cutoff)
    validation = process(validation_recording, cutoff)
    Yb = nominal.regressor_base(samples.q, samples.qd, samples.qdd)
    base = nominal.base_parameters
    estimate = least_squares(Yb, samples.tau, "ols" if method == "ols" else "wls", base.names)
    physical = None
    if method == "physical":
        physical = physical_estimate(nominal, samples, sigma=estimate.sigma, regularization=regularization)
        model = nominal.with_params(physical.params)
    else:
        model = _model_of_base(nominal, estimate.values, method)
    Yv = nominal.regressor_base(validation.q, validation.qd, validation.qdd)
    residual = {"nominal": torque_residual(nominal, validation), "identified": torque_residual(model, validation),
                "base": np.sqrt(((validation.tau - Yv @ estimate.values) ** 2).mean(axis=0))}
    true_base = None if plant is None else base.of(plant.dynamic_parameters())
    return IdentificationResult(model, nominal, method, estimate, physical, recording, validation_recording,
                                samples, validation, residual, design, true_base, source)


def identify_model(plant, nominal, method="physical", harmonics=5, period=10.0, periods=1, noise_q=1e-4,
                   noise_tau=0.02, seed=0, cutoff=5.0, regularization=1e-4, Kp=400.0, Kd=40.0,
                   control_rate=1000.0, progress=None) -> IdentificationResult:
    """The whole pipeline on a simulated plant: design, record, estimate, validate.

    Parameters
    ----------
    plant : rrr_sym.Model
        The arm as it is (e.g. ``nominal.with_params(payload=0.5)``).
    nominal : rrr_sym.Model
        The model the controller runs and the estimate is drawn towards; also the design model.
    method : {"physical", "wls", "ols"}
        ``"physical"``: `physical_estimate` written back; ``"wls"``/``"ols"``:
        the base estimate, written into the nominal pi along the independent
        columns of K (the other entries, which the data cannot tell apart,
        kept), which may not be a physically valid set (then
        `IdentificationFailed`).
    harmonics, period, periods : the excitation (`rrr_sym.excitation.design_excitation`).
    noise_q, noise_tau : float
        Measurement noise on q (rad or m) and tau (N m or N).
    seed : int
        Seeds the design (``seed``), the noise of the identification run
        (``seed``) and of the validation run (``seed + 1``), whose excitation
        is designed from ``seed + 1``.
    cutoff : float
        The low-pass cutoff (Hz) of `process`.
    regularization : float
        rho of `physical_estimate`.
    Kp, Kd, control_rate : the closed loop of the runs.
    progress : callable, optional
        Called with a line of text before each long step.

    Returns
    -------
    IdentificationResult
    """
    from .excitation import design_excitation

    say = progress or (lambda text: None)
    for name, value in (("plant", plant), ("nominal", nominal)):
        if not isinstance(value, Model):
            raise ValueError(f"{name}: expected a rrr_sym.Model (rrr_sym.load), got {_inputs.describe(value)}")
    if plant.name != nominal.name or plant.n != nominal.n:
        raise ValueError(f"nominal: expected a model of the plant's robot {plant.name!r}, got {nominal.name!r}")
    # every argument checked before the first step, which takes seconds
    _inputs.choice(method, ("ols", "wls", "physical"), "method")
    seed = _inputs.integer(seed, "seed", lo=0)
    _inputs.number(noise_q, "noise_q", lo=0)
    _inputs.number(noise_tau, "noise_tau", lo=0)
    _inputs.number(cutoff, "cutoff", lo=0, lo_open=True, hi=control_rate / 2, hi_open=True, unit="Hz")
    _inputs.number(regularization, "regularization", lo=0, lo_open=True)
    say(f"designing the excitation ({harmonics} harmonics, period {period:g} s)")
    design = design_excitation(nominal, harmonics=harmonics, period=period, periods=periods, seed=seed)
    say(f"  cond(W) {design.condition_number:.4g} (start {design.start_condition_number:.4g})")
    say("designing the validation run's excitation")
    other = design_excitation(nominal, harmonics=harmonics, period=period, periods=periods, seed=seed + 1)
    say("recording the excitation run and the validation run")
    rec = record(plant, design.trajectory, nominal, noise_q, noise_tau, seed, Kp, Kd, control_rate)
    val = record(plant, other.trajectory, nominal, noise_q, noise_tau, seed + 1, Kp, Kd, control_rate)
    say(f"estimating ({method})")
    return identify_recordings(nominal, rec, val, method, cutoff, regularization, plant, design,
                               f"a simulated excitation run (noise {noise_q:g} rad on q, {noise_tau:g} N m on tau, "
                               f"seed {seed})")


def main(argv=None) -> int:
    """``python -m rrr_sym.identify``: see ``--help``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).
    """
    from .cli.identify import main as cli

    return cli(argv)


if __name__ == "__main__":
    raise SystemExit(main())
