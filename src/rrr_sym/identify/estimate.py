"""Base parameters by least squares (OLS, or Gautier's WLS), with their standard errors: `least_squares`."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._core import validate
from ..errors import InputError, RunFailed

__all__ = ["IdentificationFailed", "Estimate", "least_squares", "check_excited", "MAX_CONDITION", "NEGLIGIBLE_SHARE",
           "WARN_RELATIVE_ERROR", "MAX_RELATIVE_ERROR"]

#: A base parameter that moves the torques by less than this share of their RMS is negligible: its relative
#: standard error is taken against that size, not against its own value (a parameter zero in the arm, such as the
#: first moment off a link's axis, would have an infinite one).
NEGLIGIBLE_SHARE = 0.01

#: A base parameter whose relative standard error is above this (%) is warned about: the data blur it.
WARN_RELATIVE_ERROR = 10.0

#: By default, an estimate with a base parameter whose relative standard error is above this (%) is refused: the
#: noise swamps the signal.
MAX_RELATIVE_ERROR = 100.0


class IdentificationFailed(RunFailed):
    """The estimate did not converge, or cannot be written back as the parameters of a robot.

    Parameters
    ----------
    message : str
        What failed and what to do instead.
    """

    def __init__(self, message: str):
        super().__init__(message)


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
        ``100 std_errors / max(|values|, negligible)`` (%), with ``negligible`` per parameter the size at which
        it moves the (weighted) torques by `NEGLIGIBLE_SHARE` of their RMS: ``0.01 RMS(y) / RMS(W_k)``.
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

    def above(self, bound: float, count: int = 3) -> str:
        """The base parameters whose relative standard error is above ``bound`` (%), worst first, in words.

        Parameters
        ----------
        bound : float
            In %.
        count : int
            At most this many are named (the text says how many more there are).

        Returns
        -------
        str
            ``"LXY_3 = 0.000974 ± 0.02 (331 %), ..."``; empty when none is above ``bound``.
        """
        worst = [k for k in np.argsort(-self.relative_std_errors, kind="stable") if
                 self.relative_std_errors[k] > bound]
        text = ", ".join(f"{self.names[k]} = {self.values[k]:.3g} ± {self.std_errors[k]:.2g} "
                         f"({self.relative_std_errors[k]:.3g} %)" for k in worst[:count])
        return text + (f" and {len(worst) - count} more" if len(worst) > count else "")


def _joint_sigma(r, nb: int) -> np.ndarray:
    """Per joint, the residual's standard deviation, ``|r_j|^2 / (N - n_b / n)`` (r of shape (N, n))."""
    N, n = r.shape
    return np.sqrt((r ** 2).sum(axis=0) / (N - nb / n))


#: A stacked regressor less well conditioned than this does not determine the base parameters.
MAX_CONDITION = 1e10


def check_excited(W, names) -> None:
    """Refuse data that do not determine the base parameters, naming the parameters they leave undetermined.

    Parameters
    ----------
    W : ndarray, shape (R, n_b)
        The stacked (for WLS weighted) base regressor.
    names : sequence of str
        The base parameters, one per column of ``W``.

    Raises
    ------
    ValueError
        A column that is zero (a parameter the data do not excite), or
        cond(W) of the column-scaled ``W`` not below `MAX_CONDITION`.
    """
    scale = np.linalg.norm(W, axis=0)
    unused = [name for name, s in zip(names, scale) if not s > 0]
    if unused:
        raise InputError(f"the data do not excite {', '.join(unused)} (their regressor columns are zero: a joint "
                         "that never moves, or never in one direction); use data in which every joint moves both "
                         "ways")
    cond = np.linalg.cond(W / scale)
    if not cond < MAX_CONDITION:
        _, _, Vt = np.linalg.svd(W / scale, full_matrices=False)
        worst = [names[k] for k in np.argsort(-np.abs(Vt[-1]))[:3]]
        raise InputError(f"the data do not determine the base parameters (condition number {cond:.3g} of the "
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
    method = validate.choice(method, ("ols", "wls"), "method")
    Yb = validate.reals(Yb, "Yb", "base regressors, shape (N, n, n_b)")
    tau = validate.reals(tau, "tau", "torques, shape (N, n)")
    if Yb.ndim != 3 or tau.shape != Yb.shape[:2]:
        raise InputError(f"Yb, tau: expected shapes (N, n, n_b) and (N, n), got {Yb.shape} and {tau.shape}")
    N, n, nb = Yb.shape
    if N * n <= nb:
        raise InputError(f"Yb: {N * n} rows cannot determine {nb} base parameters; expected more samples")
    names = tuple(names) if names is not None else tuple(f"b{k + 1}" for k in range(nb))
    W, y = Yb.reshape(N * n, nb), tau.reshape(N * n)
    check_excited(W, names)
    theta = np.linalg.lstsq(W, y, rcond=None)[0]
    sigma = _joint_sigma((y - W @ theta).reshape(N, n), nb)
    if method == "wls":
        W0, y0 = W, y
        for step in range(2):  # the OLS residual mixes the joints' noise: weigh once more by the WLS residual
            if np.any(sigma <= 0):
                k = int(np.argmax(sigma <= 0))
                raise InputError(f"tau: joint {k + 1}'s residual is exactly zero, so WLS has no weight for it; "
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
    negligible = NEGLIGIBLE_SHARE * np.sqrt(np.mean(y ** 2)) / np.sqrt(np.mean(W ** 2, axis=0))
    size = np.maximum(np.abs(theta), negligible)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(size > 0, 100.0 * std / size, np.where(std > 0, np.inf, 0.0))
    return Estimate(method, names, theta, std, rel, float(np.linalg.cond(W)), sigma, N * n)
