"""What an identification found: `IdentificationResult`, with its report and its validation figure."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import Model
from ..recording import Recording, Samples
from .estimate import NEGLIGIBLE_SHARE, WARN_RELATIVE_ERROR, Estimate
from .physical import PhysicalEstimate

__all__ = ["IdentificationResult"]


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
    fixed : tuple of str
        The friction and armature dynamic parameters held at 0, not estimated (`rrr_sym.identify.fixed`).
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
    fixed: tuple = ()

    @property
    def warnings(self) -> list:
        """What the result should not be trusted for: blurred base parameters, joints the identification did not help.

        A line naming the base parameters whose relative standard error is
        above `rrr_sym.identify.estimate.WARN_RELATIVE_ERROR` (worst first),
        and one line per joint whose validation torques the identified model
        predicts no better than the nominal model (data that do not excite
        the joint, friction the filter smears, a model structure that does
        not fit); empty when neither.
        """
        nominal, identified = self.residual["nominal"], self.residual["identified"]
        blurred = self.estimate.above(WARN_RELATIVE_ERROR) if self.estimate is not None else ""
        lines = [f"the data blur some base parameters, relative standard error above {WARN_RELATIVE_ERROR:g} %: "
                 f"{blurred}; the report has them all"] if blurred else []
        return lines + [f"joint {j + 1}: the identified model predicts the validation torques no better than the "
                        f"nominal model (residual RMS {identified[j]:.3g} against {nominal[j]:.3g}); check the "
                        "excitation, the filter's cutoff and the friction"
                        for j in range(len(nominal)) if not identified[j] < nominal[j]]

    def _efforts(self, values) -> str:
        """``0.1, 0.2 N m``, or with a prismatic joint each value's unit: ``0.1 N m, 0.02 N``."""
        prismatic = [joint["type"] == "prismatic" for joint in self.model.manifest["joints"]]
        if not any(prismatic):
            return ", ".join(f"{v:.3g}" for v in values) + " N m"
        return ", ".join(f"{v:.3g} {'N' if p else 'N m'}" for v, p in zip(values, prismatic))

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
                  + self._efforts(e.sigma) + ".", ""]
        table = e.table()
        if self.true_base is not None:
            table[0] = table[0] + " true |"
            table[1] = table[1] + "---:|"
            table[2:] = [row + f" {v:.6g} |" for row, v in zip(table[2:], self.true_base)]
        lines += table + ["", f"Relative standard error: of the value, or of a parameter that moves the torques by "
                          f"{100 * NEGLIGIBLE_SHARE:g} % of their RMS when the value is smaller (a parameter zero "
                          "in the arm has no relative error of its own).", ""]
        if self.fixed:
            lines += [f"Held at 0, not estimated (the nominal model has no such friction or armature): "
                      f"{', '.join(self.fixed)}.", ""]
        if self.physical is not None:
            ph = self.physical
            lines += ["## Physically consistent estimate", "",
                      f"IPOPT {ph.status} in {ph.iterations} iterations; regularisation rho = {ph.regularization:g} "
                      "towards the nominal model; smallest eigenvalue of each pseudo-inertia: "
                      + ", ".join(f"{v:.3g}" for v in ph.min_eigenvalues) + " kg m^2; fit residual RMS: "
                      + self._efforts(ph.residual_rms) + ".", ""]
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
