"""The command line of ``python -m rrr_sym.identify`` (console script ``rrr-identify``).

Exit codes: 0 done, 1 the run failed (an optimisation failed, a simulation
diverged), 2 bad input (nothing was run), 130 interrupted (Ctrl-C), 143
terminated (SIGTERM); in every case but 0 nothing is written to the output
folder (and a folder this run created is removed again).
"""
from __future__ import annotations

import argparse
import pathlib
import sys

import rrr_sym

from .._core.files import OutputFolderError, check_output_folder
from ..identify import identify_model, identify_recordings, write_parameters
from ..identify.estimate import MAX_RELATIVE_ERROR, WARN_RELATIVE_ERROR
from ..identify.fixed import fixed_at_zero
from ..model import added_payload, scaled_inertia
from ..model.units import JointUnits
from ..recording import MIN_SAMPLES, check_filter, check_recording, read_recording
from ..task import KEYS as TASK_KEYS
from ..task import Key, TaskError, check_value, flag_of, robot_manifest
from ._process import run_command, staged_outputs

#: The flags of this command, checked as the task keys of simulate are (type, range, finiteness).
KEYS = {k.name: k for k in (
    TASK_KEYS["robot"],
    Key("payload", "number", 0.5, "point mass at the tool of the simulated plant (default 0.5)", lo=0, hi=1e3,
        unit="kg", metavar="KG"),
    Key("model_error", "number", 0.2, "the nominal model (the controller's and the prior) has every link mass and "
        "inertia multiplied by (1 + E) (default 0.2 for the simulated run; 0 with --data: the robot file's)",
        lo=-1, lo_open=True, hi=10, metavar="E"),
    Key("noise", "numbers", [1e-4, 0.02], "standard deviation of the measurement noise on q (rad or m) and on tau "
        "(N m or N) (default 1e-4 0.02)", size=2, lo=0, hi=1e3, metavar=("SQ", "STAU")),
    Key("seed", "integer", 0, "seed of the excitation design and the noise (the validation run uses seed + 1)",
        lo=0, hi=2**32 - 1),
    Key("harmonics", "integer", 5, "harmonics of the Fourier-series excitation (default 5)", lo=1, hi=20),
    Key("period", "number", 10.0, "period of the excitation (s) (default 10)", lo=0.5, hi=500, unit="s",
        metavar="S"),
    Key("periods", "integer", 1, "periods the excitation runs (default 1)", lo=1, hi=100),
    Key("method", "choice", "physical", "physical (pseudo-inertias positive semidefinite, by IPOPT), wls or ols "
        "(base parameters, written into the nominal model)", options=("physical", "wls", "ols")),
    Key("cutoff", "number", 5.0, "cutoff of the zero-phase Butterworth low-pass on q and tau (Hz) (default 5)",
        lo=0, lo_open=True, unit="Hz", metavar="HZ"),
    Key("regularization", "number", 1e-4, "weight of the physical estimate's pull towards the nominal model "
        "(default 1e-4)", lo=0, lo_open=True, hi=1e6, metavar="RHO"),
    Key("zero_terms", "choice", "fixed", "friction and armature terms the robot file has at 0: fixed at 0 and not "
        "estimated (default; estimating them fits the noise), or estimate them too (an arm whose robot file leaves "
        "its friction out)", options=("fixed", "estimate")),
    Key("max_relative_error", "number", MAX_RELATIVE_ERROR, "refuse (exit 1) an estimate with a base parameter "
        "whose relative standard error is above PCT %% (of its value, or of a parameter moving the torques by "
        f"1 %%); above {WARN_RELATIVE_ERROR:g} %% it warns (default {MAX_RELATIVE_ERROR:g})", lo=0, lo_open=True,
        hi=1e9, unit="%", metavar="PCT"),
    Key("data", "text", None, "identify from this recording (CSV or NPZ: t, q1..qn, tau1..taun, SI) instead of "
        "designing and simulating an excitation run", metavar="FILE"),
    Key("validation", "text", None, "with --data: the validation run's recording (default: the last quarter of "
        "--data is held out)", metavar="FILE"),
    Key("out", "text", "out", "output folder (default ./out)", metavar="DIR"),
)}

#: Keys that mean nothing with --data: the plant and the excitation are the recording's.
_SIMULATED_ONLY = ("payload", "noise", "harmonics", "period", "periods", "seed")

#: The controller rate (Hz) of the simulated excitation and validation runs, and so their sample rate.
CONTROL_RATE = 1000.0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rrr_sym.identify",
        description="Identify a robot's dynamic parameters. With no arguments, the whole pipeline on the seed RRR "
        "arm: design a Fourier-series excitation (IPOPT, minimising the condition number of the stacked base "
        "regressor under the joint, velocity, acceleration and torque limits), run it in closed loop (computed "
        "torque on the nominal model, 20 % mass error) on a plant carrying 0.5 kg, record q and tau with seeded "
        "noise, filter and differentiate, estimate the base parameters (OLS/WLS with standard errors) and a "
        "physically consistent parameter set, check it on a separate validation run, and write identified.toml "
        "(for simulate --controller-params), report.md, validation_torque.png, the excitations and the "
        "recordings to --out.",
        epilog="With --data FILE the recording is a robot's (or another simulation's) and the design and the "
        "simulated runs are skipped: --payload, --noise, --harmonics, --period, --periods and --seed are refused then. "
        "A recording with a joint position beyond the robot file's limits by more than 5 % of the range, or a "
        "torque beyond 1.5 x tau_max, is refused before any work (a column in degrees, in mN m). "
        "identified.toml holds the parameters of every link with payload = 0: the last link absorbs the payload "
        "it was identified with. Exit codes: 0 done, 1 the run failed, 2 bad input, 130 interrupted, "
        "143 terminated; nothing is written unless the run succeeds.")
    for key in KEYS.values():
        kwargs = {"dest": key.name, "default": None, "help": key.help}
        if key.kind == "choice":
            kwargs["choices"] = key.options
        if key.kind == "numbers":
            kwargs["nargs"] = key.size
        if key.metavar is not None:
            kwargs["metavar"] = key.metavar
        p.add_argument(key.flag, **kwargs)
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def build_task(args: argparse.Namespace) -> dict:
    """The checked flags (defaults where not given); `TaskError` naming the flag."""
    task = {}
    for name, key in KEYS.items():
        value = getattr(args, name)
        task[name] = key.default if value is None else check_value(key, value, key.flag, None, from_flag=True)
    if task["data"] is not None and args.model_error is None:
        task["model_error"] = 0.0  # a robot's data: the prior is the robot file's model
    if task["data"] is None:
        if task["validation"] is not None:
            raise TaskError("--validation: needs --data (a simulated run makes its own validation run)")
    else:
        given = [flag_of(name) for name in _SIMULATED_ONLY if getattr(args, name) is not None]
        if given:
            raise TaskError(f"{given[0]}: the recording of --data sets the plant and the excitation; leave it out")
    manifest = robot_manifest(task["robot"], "--robot")
    task["n"] = int(manifest["n"])
    try:
        check_output_folder(task["out"])
    except OutputFolderError as exc:
        raise TaskError(f"--out: {exc}") from None
    return task


def _recordings(task: dict, model):
    """The recordings of --data (and --validation), read and checked against the robot before any work."""
    data = read_recording(task["data"], task["n"])
    check_recording(data, model, task["data"])
    if task["validation"] is not None:
        validation = read_recording(task["validation"], task["n"])
        check_recording(validation, model, task["validation"])
        return data, validation
    if data.t.size - int(round(0.75 * data.t.size)) < MIN_SAMPLES:
        raise TaskError(f"--data: {task['data']}: {data.t.size} samples are too few to hold out its last quarter for "
                        f"validation (at least {MIN_SAMPLES} samples each); give --validation FILE, or a longer "
                        "recording")
    return data.split(0.75)


def _check_cutoff(task: dict, recordings) -> None:
    """--cutoff against the sample rate and length of the data, or of the runs about to be simulated."""
    if recordings is not None:
        runs = [(1.0 / r.dt, r.t.size, "the recording" if k == 0 else "the validation recording")
                for k, r in enumerate(recordings)]
    else:
        fs = CONTROL_RATE
        runs = [(fs, int(round(task["period"] * task["periods"] * fs)) + 1, "the excitation run")]
    for fs, samples, what in runs:
        try:
            check_filter(fs, task["cutoff"], samples)
        except ValueError as exc:
            raise TaskError(f"--cutoff: {task['cutoff']:g} Hz for {what}: "
                            f"{str(exc).removeprefix('cutoff: ').removeprefix('recording: ')}") from None


def run(task: dict, say):
    """The identification of a checked task: an `rrr_sym.identify.IdentificationResult`."""
    model = rrr_sym.load(task["robot"])
    recordings = _recordings(task, model) if task["data"] is not None else None
    _check_cutoff(task, recordings)
    nominal = scaled_inertia(model, 1.0 + task["model_error"]) if task["model_error"] else model
    fixed = fixed_at_zero(model) if task["zero_terms"] == "fixed" else ()
    if recordings is not None:
        source = f"{task['data']}" + (f", validated on {task['validation']}" if task["validation"] else
                                      " (its last quarter held out for validation)")
        # the first line comes once the data are checked: bad data print one line, the error
        return identify_recordings(nominal, *recordings, method=task["method"], cutoff=task["cutoff"],
                                   regularization=task["regularization"], source=source, fixed=fixed,
                                   max_relative_error=task["max_relative_error"], progress=say)
    plant = added_payload(model, task["payload"])
    return identify_model(plant, nominal, method=task["method"], harmonics=task["harmonics"],
                          period=task["period"], periods=task["periods"], noise_q=task["noise"][0],
                          noise_tau=task["noise"][1], seed=task["seed"], cutoff=task["cutoff"],
                          regularization=task["regularization"], control_rate=CONTROL_RATE, progress=say,
                          fixed=fixed, max_relative_error=task["max_relative_error"])


def header(task: dict, result) -> list:
    """The comment lines of identified.toml: robot, data, method (no dates: the file is reproducible)."""
    lines = [f"identified parameters of {result.model.name} (python -m rrr_sym.identify)",
             f"data: {result.source}", f"method: {task['method']}; nominal model: the robot file's"
             + (f" with masses and inertias x {1 + task['model_error']:g}" if task["model_error"] else ""),
             "payload = 0: the last link's entries hold the payload it was identified with"]
    if result.fixed:
        lines.append("friction and armature the robot file has at 0 are held at 0, not estimated: "
                     + ", ".join(result.fixed))
    if task["data"] is None:
        lines.insert(2, f"plant: payload {task['payload']:g} kg; excitation: {task['harmonics']} harmonics, "
                     f"period {task['period']:g} s x {task['periods']}")
    return lines


def write_outputs(task: dict, result, stop) -> tuple[pathlib.Path, list]:
    """Every output into a temporary folder inside --out, moved into place at the end."""
    out = pathlib.Path(task["out"])
    with staged_outputs(out, "identify", stop) as tmp:
        write_parameters(tmp / "identified.toml", result.model, result.model.params, header(task, result))
        (tmp / "report.md").write_text(result.report(), encoding="utf-8")
        result.plot(tmp / "validation_torque.png")
        written = ["identified.toml", "report.md", "validation_torque.png"]
        if result.design is not None:
            result.design.trajectory.save(tmp / "excitation.toml")
            result.recording.to_csv(tmp / "recording.csv")
            result.recording.to_npz(tmp / "recording.npz")
            result.validation_recording.to_csv(tmp / "validation_recording.csv")
            written += ["excitation.toml", "recording.csv", "recording.npz", "validation_recording.csv"]
    return out, written


def effort_units(model) -> str:
    """The unit of the joints' torques for a summary line: ``N m``, ``N``, or ``N m; N on joint 3`` for a robot with
    both kinds of joint."""
    labels = JointUnits(model).labels("effort")
    forces = [f"{j + 1}" for j, label in enumerate(labels) if label == "N"]
    if not forces or len(forces) == len(labels):
        return labels[0]
    return f"N m; N on joint{'s' if len(forces) > 1 else ''} {', '.join(forces)}"


def main(argv=None) -> int:
    """Run the command line; returns the exit code (0, 1, 2, 130 or 143; see the module docstring)."""
    def identify(stop):
        args = parser().parse_args(argv)
        import matplotlib

        matplotlib.use("Agg")
        task = build_task(args)
        def say(text):  # every progress line is a point where Ctrl-C, perhaps swallowed by IPOPT, stops the run
            stop.check()
            if not args.quiet:
                print(text, flush=True)

        result = run(task, say)
        stop.check()
        out, written = write_outputs(task, result, stop)
        if not args.quiet:
            names = [f"joint {j + 1}" for j in range(result.model.n)]
            print(f"torque residual RMS on the validation run ({effort_units(result.model)}): "
                  + "; ".join(f"{label}: " + ", ".join(f"{v:.3g}" for v in result.residual[key])
                              for key, label in (("nominal", "nominal"), ("identified", "identified"))
                              if key in result.residual) + f" ({', '.join(names)})")
            e = result.estimate
            worst = int(e.relative_std_errors.argmax())
            print(f"base parameters ({e.method}): {len(e.names)} estimated"
                  + (", the robot file's zero friction and armature held at 0" if result.fixed else "")
                  + f", cond(W) {e.condition_number:.4g}; largest relative standard error "
                  f"{e.relative_std_errors[worst]:.2g} % ({e.names[worst]}); the report has them all")
            print(f"wrote {', '.join(written)} to {out}/")
        for warning in result.warnings:
            print(f"warning: {warning}", file=sys.stderr)

    return run_command(identify, ("max_relative_error",))  # IdentificationFailed is a RunFailed: exit 1
