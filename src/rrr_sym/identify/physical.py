"""A physically consistent estimate of the full dynamic parameters (every link's pseudo-inertia U U^T), by IPOPT."""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import casadi
import numpy as np

from .._core import validate
from .._core import ipopt
from ..errors import InputError
from ..model import Model
from ..recording import Samples
from .estimate import IdentificationFailed, check_excited, least_squares
from .fixed import FIXABLE_KINDS, estimated_base

__all__ = ["REGULARIZATION_SCALES", "PhysicalEstimate", "physical_estimate", "pseudo_inertia", "parameters_of"]

#: The scale of each kind of dynamic parameter (`rrr_sym.Model.dynamic_parameter_names` without the joint)
#: in the regularisation of `physical_estimate`: mass (kg), first moment (kg m), inertia (kg m^2),
#: armature (kg m^2), viscous (N m s), Coulomb (N m).
REGULARIZATION_SCALES = {"M": 1.0, "MX": 0.1, "MY": 0.1, "MZ": 0.1, "LXX": 0.01, "LYY": 0.01, "LZZ": 0.01,
                         "LXY": 0.01, "LYZ": 0.01, "LXZ": 0.01, "IA": 0.01, "FV": 0.1, "FCP": 0.1, "FCN": 0.1}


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
                      min_mass: float = 1e-4, max_iter: int = 3000, fixed=()) -> PhysicalEstimate:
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
    fixed : sequence of str
        Friction and armature dynamic parameters held at 0 (``"FV_1"``;
        `rrr_sym.identify.fixed.fixed_at_zero` lists those the model has at 0);
        the base parameters made of them alone are left out of the fit.

    Returns
    -------
    PhysicalEstimate

    Raises
    ------
    ValueError
        A bad argument, or data that do not determine the base parameters.
    IdentificationFailed
        IPOPT did not converge.
    KeyboardInterrupt
        Ctrl-C (or SIGTERM, once the solve has returned; `rrr_sym._core.ipopt.solve`): IPOPT stops at the end
        of its current iteration, ``"the physically consistent estimate interrupted after <k> IPOPT iterations"``.

    Notes
    -----
    Each link's pseudo-inertia ``J_i = [[tr(L_i)/2 I - L_i, h_i], [h_i^T, m_i]]``
    (Wensing, Kim and Slotine 2017) is ``U_i U_i^T`` with ``U_i`` upper
    triangular (its diagonal >= 0, ``U_i[3, 3] >= sqrt(min_mass)``), so J_i is
    positive semidefinite by construction; armature, viscous friction and
    Tcp are bounded >= 0, Tcn <= 0 (and those in ``fixed`` held at 0).  IPOPT minimises
    ``|W K pi - y|^2 / R + rho sum_j ((pi_j - pi0_j) / s_j)^2`` with W, y the
    weighted (rows / sigma_j) stacked base regressor and torques, R their rows,
    pi0 the prior's pi and s_j `REGULARIZATION_SCALES`.
    """
    if not isinstance(model, Model):
        raise InputError(f"model: expected a rrr_sym.Model, got {validate.describe(model)}")
    if not isinstance(samples, Samples):
        raise InputError(f"samples: expected a rrr_sym.recording.Samples (process), got {validate.describe(samples)}")
    prior = model if prior is None else prior
    if not isinstance(prior, Model) or prior.name != model.name:
        raise InputError(f"prior: expected a model of {model.name!r}, got {validate.describe(prior)}")
    n = model.n
    rho = validate.number(regularization, "regularization", lo=0, lo_open=True)
    min_mass = validate.number(min_mass, "min_mass", lo=0, lo_open=True, unit="kg")
    base = model.base_parameters
    keep = estimated_base(model, fixed)
    Yb = model.regressor_base(samples.q, samples.qd, samples.qdd)[:, :, keep]
    N = Yb.shape[0]
    if sigma is None:
        sigma = least_squares(Yb, samples.tau, "ols").sigma
    sigma = validate.vector(sigma, n, "sigma", lo=0, lo_open=True)
    w = np.tile(1.0 / sigma, N)
    W = Yb.reshape(N * n, -1) * w[:, None]
    check_excited(W, [base.names[k] for k in keep])
    y = samples.tau.reshape(N * n) * w
    # |W K pi - y|^2 = |R K pi - Q^T y|^2 + const (W = Q R): no cancellation of large terms, whatever the rows
    Qw, Rw = np.linalg.qr(W)
    RK, z, rows = Rw @ base.K[keep], Qw.T @ y, N * n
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
        held = [f"{kind}_{i + 1}" in fixed for kind in FIXABLE_KINDS]
        lbx += [0.0, 0.0, 0.0, 0.0 if held[3] else -np.inf]
        ubx += [0.0 if h else up for h, up in zip(held, (np.inf, np.inf, np.inf, 0.0))]
        x0 += [0.0 if h else v for h, v in zip(held, (max(link[10], 0.0), max(link[11], 0.0), max(link[12], 0.0),
                                                    min(link[13], 0.0)))]
        x += [u, rest]
        pis += _link_of_cholesky(U) + [rest[k] for k in range(4)]
    X = casadi.vertcat(*x)
    pi = casadi.vertcat(*pis)
    fit = casadi.sumsqr(casadi.mtimes(casadi.DM(RK), pi) - casadi.DM(z)) / rows
    reg = casadi.sumsqr((pi - casadi.DM(pi0)) / casadi.DM(scales))
    interrupt = threading.Event()
    stop = ipopt.StopWhenInterrupted(interrupt, X.numel(), 0)  # alive as long as the solver
    solver = casadi.nlpsol("physical", "ipopt", {"x": X, "f": fit + rho * reg}, {
        "ipopt.max_iter": validate.integer(max_iter, "max_iter", lo=1), "ipopt.print_level": 0,
        "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
        # where the fit wants a pseudo-inertia on the boundary (singular), U U^T converges slowly: stop once the
        # objective stops changing
        "ipopt.acceptable_tol": 1e-2, "ipopt.acceptable_obj_change_tol": 1e-10, "ipopt.acceptable_iter": 10,
        "iteration_callback": stop})
    sol, stats = ipopt.solve(solver, interrupt, "the physically consistent estimate", x0=x0, lbx=lbx, ubx=ubx)
    status, iterations = str(stats.get("return_status", "unknown")), int(stats.get("iter_count", 0))
    # IPOPT relaxes bounds by 1e-8: the signs of the friction terms must hold exactly
    xs = np.clip(np.array(sol["x"], dtype=float).ravel(), lbx, ubx)
    if not stats.get("success", False):
        raise IdentificationFailed(f"the physically consistent estimate did not converge: IPOPT status {status} "
                                   f"after {iterations} iterations; a larger regularization may help")
    pi_hat = np.array(casadi.Function("pi", [X], [pi])(xs), dtype=float).ravel()
    Js = np.array([pseudo_inertia(pi_hat[14 * i:14 * i + 14]) for i in range(n)])
    params = parameters_of(model, pi_hat)
    tau_fit = Yb @ (base.K[keep] @ pi_hat)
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
    pi = validate.vector(pi, 14 * model.n, "pi")
    p = dict(zip(model.param_names, model.params.tolist()))
    for i in range(model.n):
        link = pi[14 * i:14 * i + 14]
        m, h = link[0], link[1:4]
        massless = m == 0 and not np.any(h)  # a body with inertia and no mass (the Puma's first link): c = 0
        if not (m > 0 or massless):
            raise InputError(f"pi: link {i + 1} has mass {m:g} and first moment {h.tolist()}; expected a mass > 0, "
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
