"""``python -m derive ROBOT.toml [ROBOT.toml ...] --out DIR``: derive robots into ``DIR/<name>/``.

Every robot file and ``DIR`` are checked before any derivation starts.  Each
robot is derived and emitted into a temporary folder beside its target, which
then replaces ``DIR/<name>/`` in one rename (`rrr_sym._core.files.staged_folder`):
a failed or interrupted run leaves the previous output as it was, and robots
of a batch derived before the interruption are complete.

Exit status: 0 done, 2 bad input (a robot file, ``--out``), 1 a derivation
that failed, 130 Ctrl-C, 143 SIGTERM; one line on stderr, no traceback.
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import pathlib
import sys
import time

import casadi
import numpy as np
import sympy

from rrr_sym._core import hashing
from rrr_sym._core.signals import recorded
from rrr_sym._core.files import OutputFolderError, check_output_folder, staged_folder

from . import codegen
from .checks import mass_matrix_warnings
from .description import DescriptionError, load_robot
from .documents.numeric import numeric_model
from .emit_c import emit_c
from .emit_casadi import build_function, emit_casadi, folded_instructions
from .emit_latex import emit_latex
from .lagrange import derive_dynamics
from .regressor import base_parameters

DERIVE_DIR = pathlib.Path(__file__).resolve().parent


def input_hash(robot_bytes: bytes) -> str:
    """sha256 over the robot file and every source file under ``derive/`` (`rrr_sym._core.hashing.input_hash`)."""
    return hashing.input_hash(robot_bytes, DERIVE_DIR)


def _sha256(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class StageLog:
    """Prints ``<robot>: <stage> (<elapsed> s)`` lines; steps inside a stage at most once per ``interval``.

    Called as ``progress(message, step=None)`` (see `derive_dynamics`);
    ``check()`` runs first (`rrr_sym._core.signals.Stop.check`: a signal that arrived since
    raises here).  A stage line is always printed, a step line ``mass matrix 7/21`` only when
    ``interval`` seconds have passed since the last line, so that a long
    stage shows it is alive without flooding the log.
    """

    def __init__(self, name: str, log=print, interval: float = 1.0, clock=time.perf_counter, check=None):
        self.name, self.log, self.interval, self.clock = name, log, interval, clock
        self.check = check or (lambda: None)
        self.start = self.last = clock()

    def __call__(self, message: str, step=None):
        self.check()
        now = self.clock()
        if step is not None:
            if now - self.last < self.interval:
                return
            message = f"{message} {step[0]}/{step[1]}"
        self.last = now
        self.log(f"{self.name}: {message} ({now - self.start:.1f} s)")


def derive_robot(path: pathlib.Path, out_root: pathlib.Path, log=print, check=None) -> pathlib.Path:
    """Derive one robot file into ``out_root/<name>/``; returns that folder.

    ``check`` (optional) is called at every stage (`rrr_sym._core.signals.Stop.check`).

    Raises
    ------
    DescriptionError
        If the robot file is invalid (nothing is written).
    OutputFolderError
        If ``out_root`` is a file or cannot be written (nothing is written).
    """
    path = pathlib.Path(path)
    robot = load_robot(path)
    target = pathlib.Path(out_root) / robot.name
    check_output_folder(target)
    for warning in robot.warnings:
        log(f"warning: {warning}")
    digest = input_hash(path.read_bytes())
    stage = StageLog(robot.name, log, check=check)

    model = derive_dynamics(robot, progress=stage)
    stage("checking the mass matrix")
    # warnings about the model, as the robot file's: the full path when printed, the file name in the manifest
    model_warnings = [f"{path}: {w}" for w in mass_matrix_warnings(model)]
    for warning in model_warnings:
        log(f"warning: {warning}")
    stage("common subexpressions")
    specs = codegen.function_specs(model)
    lowered, folded, built = [], {}, {}
    for forms in specs:
        # of the recursive and the closed form, the one with fewer CasADi instructions with p as an input
        # plus three times those with the robot file's parameters folded in (what Model.specialize builds and
        # what simulations run, call after call)
        def size(low):
            f = built[low] = build_function(low)
            folded[low] = folded_instructions(f, model.params.defaults)
            return f.n_instructions() + 3 * folded[low]

        lowered.append(codegen.choose(model, forms, size))
        stage("common subexpressions", step=(len(lowered), len(specs)))
    stage("base parameters")
    regressor = [low.spec.name for low in lowered].index("regressor")
    base = base_parameters(robot, model.regressor.names, _evaluator(built[lowered[regressor]], model.params.defaults))
    lowered.append(codegen.choose(model, codegen.regressor_base_forms(specs[regressor], base.columns), size))
    # the same model with the robot file's numbers, for the numeric equations document
    stage("equations with the robot file's numbers")
    numeric = numeric_model(model, progress=lambda k, total: stage("equations with the robot file's numbers", step=(k, total)))

    banner = [
        f"generated by `make derive` from {path.name}, do not edit.",
        "regenerate: make derive (or python -m derive with this robot file)",
        f"input sha256: {digest}",
        f"sympy {sympy.__version__}, casadi {casadi.__version__}",
    ]
    with staged_folder(target) as tmp:
        stage("CasADi functions")
        casadi_files, instructions = emit_casadi(lowered, tmp, built)
        stage("C source")
        c_files = emit_c(robot.name, robot.n, model.params.names, model.params.defaults, lowered, tmp, banner)
        stage("LaTeX and Markdown")
        tex_files = emit_latex(model, numeric, tmp, banner, base)
        files = sorted(casadi_files + c_files + tex_files)
        manifest = {
            "generated_by": banner[0],
            "regenerate": banner[1],
            "input_sha256": digest,
            "robot_file": path.name,
            "versions": {"sympy": sympy.__version__, "casadi": casadi.__version__},
            "name": robot.name,
            "description": robot.description,
            "convention": robot.convention,
            "n": robot.n,
            "joints": [
                {
                    "type": link.joint,
                    "a": float(link.a),
                    "alpha": float(link.alpha),
                    "d": float(link.d),
                    "theta": float(link.theta),
                    "q_limits": list(link.q_limits),
                    "qd_max": link.qd_max,
                    "tau_max": link.tau_max,
                }
                for link in robot.links
            ],
            "tool": {"xyz": [float(v) for v in robot.tool.xyz], "rpy": [float(v) for v in robot.tool.rpy]},
            "parameters": [
                {"name": p.name, "unit": p.unit, "default": p.default, "description": p.description}
                for p in model.params.parameters
            ],
            "functions": [
                {
                    "name": low.spec.name,
                    "doc": low.spec.doc,
                    "inputs": [{"name": arg.name, "size": arg.size} for arg, _ in low.spec.inputs],
                    "output": {"name": low.spec.output.name, "shape": list(low.spec.output.shape)},
                    "casadi_file": f"casadi/{low.spec.name}.casadi",
                    "c_function": f"{robot.name}_{low.spec.name}",
                    "form": low.spec.form,
                    "ops": {
                        "sympy_after_cse": low.ops,
                        "cse_temporaries": len(low.assignments),
                        "casadi_instructions": instructions[low.spec.name],
                        "casadi_instructions_folded": folded[low],
                    },
                }
                for low in lowered
            ],
            "dynamic_parameters": [
                {"name": d.name, "unit": d.unit, "description": d.description} for d in model.regressor.parameters
            ],
            "base_parameters": {
                "names": list(base.names),
                "columns": list(base.columns),
                "K": [[float(x) for x in row] for row in base.K],
                "expressions": list(base.expressions),
                "rank_tolerance": base.rank_tolerance,
                "states": base.states,
            },
            "warnings": [w.replace(str(path), path.name) for w in (*robot.warnings, *model_warnings)],
            "files": {f.relative_to(tmp).as_posix(): _sha256(f) for f in files},
        }
        # allow_nan=False: the description checks keep every number finite; if one ever is not, fail here
        # rather than write "Infinity", which is not JSON
        text = json.dumps(manifest, sort_keys=True, indent=2, allow_nan=False) + "\n"
        (tmp / "manifest.json").write_text(text, encoding="utf-8", newline="\n")
        stage.check()  # a signal that CasADi swallowed stops here, before the output replaces the old one
    for low in lowered:
        if low.spec.name in ("inverse_dynamics", "forward_dynamics"):
            stage(f"{low.spec.name}: {low.ops} operations after CSE, "
                  f"{instructions[low.spec.name]} CasADi instructions")
    stage(f"wrote {target}")
    return target


def _evaluator(f: casadi.Function, p):
    """``evaluate(q, qd, qdd)`` -> ``f`` (a regressor: n x m) at N states, shape (N, n, m)."""
    def evaluate(q, qd, qdd):
        N = len(q)
        out = np.array(f.map(N)(q.T, qd.T, qdd.T, casadi.DM(p)), dtype=float)  # n x (N m)
        n, m = f.size1_out(0), f.size2_out(0)
        return out.reshape(n, N, m).transpose(1, 0, 2)
    return evaluate


def _folder_path(text: str) -> pathlib.Path:
    """An --out value: a path, not an empty string (which pathlib would read as the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder path, got an empty string")
    return pathlib.Path(text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m derive",
        description="Derive closed-form robot dynamics from robot description files and emit "
        "CasADi functions, C source, LaTeX/Markdown equations and a manifest into DIR/<name>/.",
    )
    parser.add_argument("robots", nargs="+", type=pathlib.Path, metavar="ROBOT.toml", help="robot description files")
    parser.add_argument("--out", type=_folder_path, default=pathlib.Path("generated"), metavar="DIR",
                        help="output folder (default: generated)")
    parser.add_argument("--quiet", action="store_true", help="print warnings and errors only")
    args = parser.parse_args(argv)

    def log(message):
        if not args.quiet or message.startswith("warning:"):
            print(message, file=sys.stderr, flush=True)

    created = not args.out.exists()
    try:
        with recorded() as stop:  # SIGTERM raises SystemExit(143) where the derivation is: the staged output goes
            return _run(args, log, stop.check)
    except (KeyboardInterrupt, SystemExit) as exc:
        if isinstance(exc, SystemExit) and exc.code != 143:
            raise
        _remove_if_empty(args.out, created)
        print("interrupted", file=sys.stderr)
        return 130 if isinstance(exc, KeyboardInterrupt) else 143
    except (DescriptionError, OutputFolderError) as exc:  # a file changed or a folder vanished since the check
        _remove_if_empty(args.out, created)
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug or a full disk: one line, exit 1, the previous output kept
        _remove_if_empty(args.out, created)
        first = (str(exc).splitlines() or [""])[0]
        print(f"error: derivation failed: {type(exc).__name__}: {first}", file=sys.stderr)
        return 1


def _run(args, log, check=None) -> int:
    # validate every file and the output folders before deriving any, so that bad input writes nothing
    robots = []
    for path in args.robots:
        try:
            robots.append(load_robot(path))
        except DescriptionError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    names = [r.name for r in robots]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        print(f"error: two robot files have the name {duplicates[0]!r}; names must be unique", file=sys.stderr)
        return 2
    try:
        check_output_folder(args.out, "--out")
        for name in names:  # a file, or a folder derive did not write, where a robot's folder goes is the user's
            target = args.out / name
            check_output_folder(target, "--out")
            if target.is_dir() and any(target.iterdir()) and not (target / "manifest.json").is_file():
                raise OutputFolderError(
                    f"--out: {target} exists and was not written by python -m derive (no manifest.json); "
                    "it would be replaced: move it away or choose another --out")
    except OutputFolderError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for path in args.robots:
        derive_robot(path, args.out, log=log, check=check)
    return 0


def _remove_if_empty(folder: pathlib.Path, created: bool) -> None:
    """Remove ``folder`` if this run created it and left it empty (a run that failed writes nothing)."""
    if created:
        with contextlib.suppress(OSError):
            folder.rmdir()


if __name__ == "__main__":
    sys.exit(main())
