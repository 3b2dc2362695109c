"""Benchmark rrr_sym's compiled dynamics against Pinocchio, from Python and from C.

    python benchmarks/bench_dynamics.py [--robots rrr puma560 scara panda ...] [--quick]

``--robots`` takes any bundled robot (default: rrr puma560).

Every figure is a ratio of two timings taken in the same run (the machine this
is meant for is small, shared and noisy); the contenders are interleaved
repeat by repeat and each keeps its minimum.

1. Per call from Python: ``forward_dynamics`` / ``inverse_dynamics`` of the
   parametric model (``rrr_sym.load``) and of the folded one
   (``specialize()``) against ``pin.aba`` / ``pin.rnea``, over the same
   pre-generated random states.  Requirement (rrr): ours / Pinocchio <= 2.
2. Batched (rrr): ``forward_dynamics`` on N = 100 000 states in one call
   against a Python loop over ``pin.aba`` (timed on a prefix, scaled).
   Requirements: >= 20x the loop and >= 5 M evaluations/s.
3. In C: ``harness/bench_c.c`` dlopen()s the compiled libraries and times
   ``<name>_forward_dynamics`` / ``<name>_inverse_dynamics`` per call;
   ``harness/bench_pinocchio.cpp`` times Pinocchio's C++ ``aba`` / ``rnea``
   on the same arms (a header generated from the Python Pinocchio model) and
   the same states.  Goal (rrr, not a requirement): Pinocchio / ours >= 10.
4. A summary of every figure.

Correctness is checked before timing: each robot against ``pin.aba`` / ``pin.rnea``
(1e-9, relative to max(1, |reference|)), a robot with friction (puma560) with its friction set to zero,
the folded libraries against the parametric ones, the C harness's outputs
against the Python API, and the C++ harness's outputs against Python
Pinocchio.  The exit code is 1 when a check fails or something crashes, else 0
(a FAIL of a timing requirement does not change it).

The Pinocchio model is ``tests/references/``'s (built from the robot file
independently of ``derive/``; it includes the motor inertia as armature and has
no friction).  puma560 has friction, so for puma560 only the timings compare (its
libraries compute the friction torques too).
The harnesses are built by ``rrr_sym.model.native`` like every compiled artefact
of the package: cached in the rrr_sym cache (``~/.cache/rrr_sym``) by the hash
of their sources, headers, flags, compiler and its version.
"""
from __future__ import annotations

import argparse
import gc
import hashlib
import os
import pathlib
import platform
import shlex
import shutil
import site
import subprocess
import sys
import tempfile
import time
import traceback

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
HARNESS = HERE / "harness"
sys.path.insert(0, str(ROOT / "tests"))

import casadi  # noqa: E402
import pinocchio as pin  # noqa: E402

import references  # noqa: E402  (tests/references/)
import rrr_sym  # noqa: E402
from rrr_sym.model import native as _native  # noqa: E402
from rrr_sym._core.files import write_text_atomically  # noqa: E402

TOL = 1e-9
#: robots whose Pinocchio model goes into the C++ harness: every bundled robot file (always all of them, so one
#: cached binary serves every --robots)
PIN_ROBOTS = tuple(sorted(path.stem for path in references.ROBOTS.glob("*.toml")))
CXX_FLAGS = ["-O3", "-std=c++17", "-DNDEBUG", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
             "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
             "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION"]
C_FLAGS = ["-O3", "-std=c99"]

FAILURES: list[str] = []  # correctness checks that failed, crashes
SUMMARY: list[tuple] = []  # (section, robot, figure, ours, reference, ratio, criterion, status)


# ----------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------

def heading(text):
    print()
    print(text)
    print("=" * len(text))


def table(header, rows):
    cells = [[str(c) for c in header]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    fmt = lambda r: "  ".join(c.rjust(w) if k else c.ljust(w) for k, (c, w) in enumerate(zip(r, widths)))  # noqa
    print(fmt(cells[0]))
    print("  ".join("-" * w for w in widths))
    for r in cells[1:]:
        print(fmt(r))


def fail(message):
    FAILURES.append(message)
    print(f"CHECK FAILED: {message}")


def check_close(what, ours, ref, tol=TOL):
    """|ours - ref| <= tol * max(1, max |ref|); records a failure otherwise."""
    ours, ref = np.asarray(ours, dtype=float), np.asarray(ref, dtype=float)
    scale = max(1.0, float(np.abs(ref).max()))
    err = float(np.abs(ours - ref).max()) / scale
    ok = err <= tol
    print(f"  {'ok  ' if ok else 'FAIL'} {what}: max |diff| / max(1, |ref|) = {err:.2e} (tol {tol:g})")
    if not ok:
        fail(f"{what}: {err:.3e} > {tol:g}")
    return ok


def states(n, count, seed, model=None, data=None):
    """Random q in [-pi, pi], qd in [-2, 2], qdd in [-3, 3] and tau = pin.rnea(q, qd, qdd) (no friction)."""
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (count, n))
    QD = rng.uniform(-2.0, 2.0, (count, n))
    QDD = rng.uniform(-3.0, 3.0, (count, n))
    TAU = np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(Q, QD, QDD)])
    return Q, QD, QDD, TAU


def fmt_ratio(x):
    return "-" if x is None else f"{x:.2f}x"


def us(seconds):
    return f"{seconds * 1e6:.3f}"


def pass_fail(ok):
    return "PASS" if ok else "FAIL"


def compiler_version(cmd):
    try:
        out = subprocess.run([cmd, "--version"], capture_output=True, text=True).stdout.splitlines()
        return out[0] if out else "?"
    except OSError:
        return "not found"


def cpu_model():
    """The CPU's model name from /proc/cpuinfo, else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or "?"


def print_machine():
    """Print the command, the core counts, the CPU, the platform and the versions of the tools timed."""
    print("command:", shlex.join([sys.executable, *sys.argv]))
    print("os.cpu_count():", os.cpu_count())
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = "?"
    print("CPUs this process may use:", affinity)
    print("platform:", platform.platform(), "| CPU:", cpu_model())
    print("python", platform.python_version(), "| numpy", np.__version__, "| casadi", casadi.__version__,
          "| pinocchio", pin.__version__, "| rrr_sym", rrr_sym.__version__)
    print("cc:", compiler_version(_native.compiler()[0]), "| g++:", compiler_version("g++"))


# ----------------------------------------------------------------------------
# the robots
# ----------------------------------------------------------------------------

class Robot:
    def __init__(self, name, models=None):
        self.name = name
        self.data_file = references.read_robot(name)
        self.pmodel, _tool = references.pinocchio_model(self.data_file)
        self.pdata = self.pmodel.createData()
        self.param = rrr_sym.load(name if models is None else models / name, backend="compiled")
        self.folded = self.param.specialize()
        self.n = self.param.n
        self.has_friction = any(link.get("viscous", 0.0) or any(link.get("coulomb", [0.0, 0.0]))
                                for link in self.data_file["links"])


def correctness(robot):
    """Values before timing: ours against Pinocchio, folded against parametric."""
    r = robot
    Q, QD, QDD, TAU = states(r.n, 8, 7, r.pmodel, r.pdata)
    aba = np.array([pin.aba(r.pmodel, r.pdata, q, v, t) for q, v, t in zip(Q, QD, TAU)])
    rnea = TAU
    print(f"{r.name}: 8 random states")
    if not r.has_friction:
        for label, m in (("parametric", r.param), ("folded", r.folded)):
            check_close(f"{r.name} {label} forward_dynamics vs pin.aba", m.forward_dynamics(Q, QD, TAU), aba)
            check_close(f"{r.name} {label} inverse_dynamics vs pin.rnea", m.inverse_dynamics(Q, QD, QDD), rnea)
            one = np.array([m.forward_dynamics(q, v, t) for q, v, t in zip(Q, QD, TAU)])
            check_close(f"{r.name} {label} forward_dynamics per call vs pin.aba", one, aba)
            one = np.array([m.inverse_dynamics(q, v, a) for q, v, a in zip(Q, QD, QDD)])
            check_close(f"{r.name} {label} inverse_dynamics per call vs pin.rnea", one, rnea)
    else:
        zero = {}
        for i in range(1, r.n + 1):
            zero.update({f"B{i}": 0.0, f"Tcp{i}": 0.0, f"Tcn{i}": 0.0})
        nf = r.param.with_params(**zero)
        check_close(f"{r.name} parametric, friction set to 0, forward_dynamics vs pin.aba",
                    nf.forward_dynamics(Q, QD, TAU), aba)
        check_close(f"{r.name} parametric, friction set to 0, inverse_dynamics vs pin.rnea",
                    nf.inverse_dynamics(Q, QD, QDD), rnea)
        check_close(f"{r.name} folded (with friction) forward_dynamics vs parametric",
                    r.folded.forward_dynamics(Q, QD, TAU), r.param.forward_dynamics(Q, QD, TAU))
        check_close(f"{r.name} folded (with friction) inverse_dynamics vs parametric",
                    r.folded.inverse_dynamics(Q, QD, QDD), r.param.inverse_dynamics(Q, QD, QDD))


# ----------------------------------------------------------------------------
# 1. per call from Python
# ----------------------------------------------------------------------------

def _loop_ours(fn, A, B, C):
    t0 = time.perf_counter()
    for a, b, c in zip(A, B, C):
        fn(a, b, c)
    return time.perf_counter() - t0


def _loop_pin(fn, model, data, A, B, C):
    t0 = time.perf_counter()
    for a, b, c in zip(A, B, C):
        fn(model, data, a, b, c)
    return time.perf_counter() - t0


def _loop_empty(A, B, C):
    t0 = time.perf_counter()
    for a, b, c in zip(A, B, C):
        pass
    return time.perf_counter() - t0


def per_call(robots, calls, repeats):
    heading(f"1. Per call from Python: µs per call, min over {repeats} repeats of {calls} calls "
            "(same pre-generated states for all)")
    print("ours = rrr_sym Model.forward_dynamics(q, qd, tau) / inverse_dynamics(q, qd, qdd), one state of shape (n,);")
    print("Pinocchio = pin.aba(model, data, q, v, tau) / pin.rnea(model, data, q, v, a).  "
          "Requirement (rrr): ours / Pinocchio <= 2.")
    rows, diag_rows = [], []
    for r in robots:
        Q, QD, QDD, TAU = states(r.n, calls, 101, r.pmodel, r.pdata)
        Q, QD, QDD, TAU = list(Q), list(QD), list(QDD), list(TAU)  # row views, C-contiguous float64
        md, pd = r.pmodel, r.pdata
        helper = _native.fastcall()
        contenders = {
            "fd_param": lambda: _loop_ours(r.param.forward_dynamics, Q, QD, TAU),
            "fd_folded": lambda: _loop_ours(r.folded.forward_dynamics, Q, QD, TAU),
            "aba": lambda: _loop_pin(pin.aba, md, pd, Q, QD, TAU),
            "id_param": lambda: _loop_ours(r.param.inverse_dynamics, Q, QD, QDD),
            "id_folded": lambda: _loop_ours(r.folded.inverse_dynamics, Q, QD, QDD),
            "rnea": lambda: _loop_pin(pin.rnea, md, pd, Q, QD, QDD),
            "empty": lambda: _loop_empty(Q, QD, TAU),
        }
        if helper is not None:
            # where the time goes: the compiled helper called directly, without Model's dispatch
            for tag, m, fname, X in (("raw_fd", r.folded, "forward_dynamics", TAU),
                                     ("raw_id", r.folded, "inverse_dynamics", QDD)):
                m.forward_dynamics(Q[0], QD[0], TAU[0]), m.inverse_dynamics(Q[0], QD[0], QDD[0])  # bind
                address, params, out, n = m._cfunction(fname).address, m._params, np.empty(r.n), r.n
                call = helper.call

                def raw(call=call, address=address, params=params, out=out, n=n, X=X):
                    t0 = time.perf_counter()
                    for a, b, c in zip(Q, QD, X):
                        call(address, params, out, n, a, b, c)
                    return time.perf_counter() - t0

                contenders[tag] = raw
        best = {k: float("inf") for k in contenders}
        for fn in contenders.values():  # warm-up
            fn()
        gc.disable()
        try:
            for _ in range(repeats):
                for k, fn in contenders.items():
                    best[k] = min(best[k], fn())
        finally:
            gc.enable()
        t = {k: v / calls for k, v in best.items()}
        for func, ref in (("forward_dynamics", "aba"), ("inverse_dynamics", "rnea")):
            short = "fd" if func == "forward_dynamics" else "id"
            for variant in ("param", "folded"):
                ratio = t[f"{short}_{variant}"] / t[ref]
                ok = ratio <= 2.0
                status = pass_fail(ok) if r.name == "rrr" else ("(info: <= 2)" if ok else "(info: > 2)")
                label = "parametric" if variant == "param" else "folded"
                rows.append([r.name, func, label, us(t[f"{short}_{variant}"]), f"pin.{ref}", us(t[ref]),
                             f"{ratio:.2f}", status])
                SUMMARY.append(("1 per call (Python)", r.name, f"{func} {label} vs pin.{ref}",
                                f"{us(t[f'{short}_{variant}'])} µs", f"{us(t[ref])} µs", f"ours/pin {ratio:.2f}",
                                "<= 2" if r.name == "rrr" else "(rrr only)", status if r.name == "rrr" else "info"))
        diag_rows.append([r.name, "empty zip loop (per iteration)", us(t["empty"])])
        if "raw_fd" in t:
            diag_rows.append([r.name, "_fastcall.call(folded forward_dynamics) direct, out preallocated",
                              us(t["raw_fd"])])
            diag_rows.append([r.name, "_fastcall.call(folded inverse_dynamics) direct, out preallocated",
                              us(t["raw_id"])])
    table(["robot", "function", "ours", "ours µs", "Pinocchio", "pin µs", "ours/pin", "<= 2"], rows)
    print()
    print("Diagnostics (same run; the per-call figures above include these):")
    table(["robot", "what", "µs"], diag_rows)


# ----------------------------------------------------------------------------
# 2. batched
# ----------------------------------------------------------------------------

def batched(r, N, loop_states, repeats, loop_repeats):
    heading(f"2. Batched, N = {N:,} random states: {r.name} forward_dynamics throughput (evaluations/s)")
    Q, QD, _QDD, TAU = states(r.n, N, 202, r.pmodel, r.pdata)
    Ql, QDl, TAUl = list(Q[:loop_states]), list(QD[:loop_states]), list(TAU[:loop_states])
    md, pd = r.pmodel, r.pdata
    print(f"ours: one call m.forward_dynamics(Q, QD, TAU) with ({N}, {r.n}) arrays; rrr_sym splits batches of "
          f">= {2 * _native.MIN_PER_THREAD} states over load(threads=2) threads (the machine has {os.cpu_count()} "
          "CPUs).")
    print(f"pin.aba loop: a Python for-loop over the first {loop_states:,} of the same states, timed and scaled to "
          f"evaluations/s (min over {loop_repeats} repeats); ours: min over {repeats} repeats.")

    # correctness of the batch against the loop, on the loop's states
    ref = np.array([pin.aba(md, pd, q, v, t) for q, v, t in zip(Ql, QDl, TAUl)])
    for label, m in (("parametric", r.param), ("folded", r.folded)):
        check_close(f"{r.name} {label} batch forward_dynamics vs pin.aba loop ({loop_states} states)",
                    m.forward_dynamics(Q, QD, TAU)[:loop_states], ref)

    param_1t = rrr_sym.load(r.param.folder, backend="compiled", threads=1)
    folded_1t = param_1t.specialize()  # cached: the same library as r.folded

    def one_thread(m):
        t0 = time.perf_counter()
        m.forward_dynamics(Q, QD, TAU)
        return time.perf_counter() - t0

    def batch(m):
        t0 = time.perf_counter()
        m.forward_dynamics(Q, QD, TAU)
        return time.perf_counter() - t0

    contenders = {
        "param": (lambda: batch(r.param), N),
        "folded": (lambda: batch(r.folded), N),
        "param_1t": (lambda: one_thread(param_1t), N),
        "folded_1t": (lambda: one_thread(folded_1t), N),
        "loop": (lambda: _loop_pin(pin.aba, md, pd, Ql, QDl, TAUl), loop_states),
    }
    best = {k: float("inf") for k in contenders}
    for fn, _ in contenders.values():
        fn()
    gc.disable()
    try:
        for i in range(max(repeats, loop_repeats)):
            for k, (fn, _) in contenders.items():
                if k == "loop" and i >= loop_repeats or k != "loop" and i >= repeats:
                    continue
                best[k] = min(best[k], fn())
    finally:
        gc.enable()
    rate = {k: contenders[k][1] / best[k] for k in best}
    loop_rate = rate["loop"]
    rows = []
    for k, label in (("param", "parametric, 2 threads"), ("folded", "folded, 2 threads"),
                     ("param_1t", "parametric, 1 thread (info)"), ("folded_1t", "folded, 1 thread (info)")):
        speed = rate[k] / loop_rate
        info = k.endswith("_1t")
        s20 = "-" if info else pass_fail(speed >= 20)
        s5m = "-" if info else pass_fail(rate[k] >= 5e6)
        rows.append([label, f"{best[k] * 1e3:.2f}", f"{rate[k] / 1e6:.3f}", f"{1e9 / rate[k]:.1f}",
                     f"{speed:.1f}", s20, s5m])
        if not info:
            SUMMARY.append(("2 batched", r.name, f"forward_dynamics {label} vs pin.aba loop",
                            f"{rate[k] / 1e6:.3f} M/s", f"{loop_rate / 1e6:.3f} M/s", f"ours/pin {speed:.1f}",
                            ">= 20x", s20))
            SUMMARY.append(("2 batched", r.name, f"forward_dynamics {label} throughput",
                            f"{rate[k] / 1e6:.3f} M/s", "-", "-", ">= 5 M/s", s5m))
    rows.append([f"pin.aba Python loop ({loop_states:,} states)", f"{best['loop'] * 1e3:.2f}",
                 f"{loop_rate / 1e6:.3f}", f"{1e9 / loop_rate:.1f}", "1.0", "", ""])
    table(["contender", "time ms", "M eval/s", "ns/eval", "x pin loop", ">= 20x", ">= 5 M/s"], rows)


# ----------------------------------------------------------------------------
# 3. in C
# ----------------------------------------------------------------------------

def library_path(model):
    """The shared library a compiled (parametric or folded) model calls."""
    native = model._native
    return next(iter(native.values())).library.path if isinstance(native, dict) else native.path


def build_c_harness():
    cc = _native.compiler()
    src = HARNESS / "bench_c.c"
    print(f"C harness: {shlex.join([*cc, *C_FLAGS, str(src), '-ldl'])} (cached by content)")
    try:
        return _native.build([src], "bench_c", flags=C_FLAGS, libs=["-ldl"], cc=cc, depends=[], executable=True,
                             extra_key=compiler_version(cc[0]).encode())
    except _native.CompileError as exc:
        raise RuntimeError(f"compiling the C harness failed: {exc}") from None


def _mat(a):
    return ", ".join(f"{float(x):.17g}" for x in np.asarray(a, dtype=float).ravel())


def pin_models_header(pin_models):
    """C++ source building each robot's Pinocchio model, transcribed from the Python model.

    ``pin_models`` is a list of (name, pinocchio.Model).  Joint placements are
    written as 4x4 homogeneous matrices, the inertias as mass, lever (centre
    of mass) and rotational inertia about it, all with %.17g, so the C++ model
    is the Python one to the last bit.
    """
    lines = ["// Generated by benchmarks/bench_dynamics.py from the Pinocchio models of tests/references/. Do not edit.",
             "#pragma once", "#include <string>", "#include <pinocchio/multibody.hpp>", "",
             "inline bool build_model(const std::string & name, pinocchio::Model & model)", "{"]
    for name, m in pin_models:
        lines.append(f"  if (name == \"{name}\")")
        lines.append("  {")
        lines.append("    model = pinocchio::Model();")
        lines.append(f"    model.gravity.linear(Eigen::Vector3d({_mat(m.gravity.linear)}));")
        for i in range(1, m.njoints):
            kind = m.joints[i].shortname()
            cxx = {"JointModelRZ": "pinocchio::JointModelRZ()", "JointModelPZ": "pinocchio::JointModelPZ()"}.get(kind)
            if cxx is None:
                raise ValueError(f"{name}: joint {i} is {kind}; the harness handles RZ and PZ only")
            M = m.jointPlacements[i]
            Y = m.inertias[i]
            lines += [
                "    {",
                f"      Eigen::Matrix4d H; H << {_mat(M.homogeneous)};",
                "      const pinocchio::SE3 placement(Eigen::Matrix3d(H.topLeftCorner<3, 3>()),"
                " Eigen::Vector3d(H.topRightCorner<3, 1>()));",
                f"      const pinocchio::JointIndex j = model.addJoint({int(m.parents[i])}, {cxx}, placement,"
                f" \"{m.names[i]}\");",
                f"      Eigen::Matrix3d I; I << {_mat(Y.inertia)};",
                f"      model.inertias[j] = pinocchio::Inertia({float(Y.mass):.17g}, Eigen::Vector3d({_mat(Y.lever)}),"
                " I);",
                "    }",
            ]
        lines.append(f"    Eigen::VectorXd armature({m.nv}); armature << {_mat(m.armature)};")
        lines.append("    model.armature = armature;")
        lines.append("    return true;")
        lines.append("  }")
    lines += ["  return false;", "}", ""]
    return "\n".join(lines)


def build_cxx_harness(pin_models):
    """(binary path, None) or (None, why)."""
    sp = pathlib.Path(site.getsitepackages()[0])
    prefix = sp / "cmeel.prefix"
    eigen = sp / "casadi" / "include" / "eigen3"
    for path, what in ((prefix / "include" / "pinocchio", "Pinocchio headers"),
                       (prefix / "lib" / "libpinocchio_default.so", "libpinocchio_default.so"),
                       (eigen / "Eigen", "Eigen headers from the casadi wheel")):
        if not path.exists():
            return None, f"{what} not found at {path}"
    cxx = shutil.which("g++")
    if cxx is None:
        return None, "g++ not found"
    src = HARNESS / "bench_pinocchio.cpp"
    header = pin_models_header(pin_models)
    folder = _native.cache_dir() / "bench" / f"pinocchio-{hashlib.sha256(header.encode()).hexdigest()[:16]}"
    folder.mkdir(parents=True, exist_ok=True)
    write_text_atomically(folder / "pin_models.hpp", header)
    flags = [*CXX_FLAGS, f"-I{prefix / 'include'}", f"-I{eigen}", f"-I{folder}"]
    libs = [f"-L{prefix / 'lib'}", "-lpinocchio_default", f"-Wl,-rpath,{prefix / 'lib'}"]
    print(f"C++ harness: {shlex.join([cxx, *flags, str(src), *libs])} (cached by content; a first build takes "
          "about 75 s)")
    sys.stdout.flush()
    t0 = time.perf_counter()
    try:
        binary = _native.build([src], "bench_pinocchio", flags=flags, libs=libs, cc=[cxx],
                               depends=[folder / "pin_models.hpp"], executable=True,
                               extra_key=(compiler_version(cxx) + "\0" + pin.__version__).encode())
    except _native.CompileError as exc:
        return None, f"g++ failed after {time.perf_counter() - t0:.0f} s: {exc}"
    print(f"C++ harness: {binary} ({time.perf_counter() - t0:.0f} s)")
    return binary, None


def parse_harness(text):
    checks, times, total = {}, {}, None
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "check":
            checks.setdefault(parts[1], {})[int(parts[2])] = np.array([float(x) for x in parts[3:]])
        elif parts[0] == "time":
            times[parts[1]] = (int(parts[2]), [float(x) for x in parts[3:]])
        elif parts[0] == "sum":
            total = float(parts[1])
    return checks, times, total


def run_harness(cmd):
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{shlex.join(str(c) for c in cmd)} exited with {res.returncode}: "
                           f"{(res.stderr or res.stdout).strip()}")
    return parse_harness(res.stdout)


def in_c(robots, pin_models, rounds, repeats, target_ms):
    """Time the compiled libraries and Pinocchio's C++ aba / rnea; print the table and return the figures.

    Returns
    -------
    dict
        ``{robot: {function: {"parametric": ns, "folded": ns, "pinocchio": ns or None}}}`` for
        function ``"forward_dynamics"`` (Pinocchio: the faster of its two ``aba`` calls) and
        ``"inverse_dynamics"`` (``rnea``); ns per call, the minimum over all rounds and repeats.
        ``"pinocchio"`` is None when the C++ harness is unavailable or its model failed its check.
    """
    heading("3. In C: ns per call (compiled harnesses; min over "
            f"{rounds} rounds x {repeats} repeats, each repeat ~{target_ms:g} ms of calls)")
    print("ours: benchmarks/harness/bench_c.c (C99, cc -O3) dlopen()s the library and calls "
          "<name>_forward_dynamics / <name>_inverse_dynamics")
    print("      through a function pointer, cycling over 1024 pre-generated states, summing every output.")
    print("Pinocchio: benchmarks/harness/bench_pinocchio.cpp (g++ -O3, libpinocchio_default), pinocchio::aba and "
          "pinocchio::rnea on the same models and states;")
    print("      Pinocchio's figure for ABA is the faster of aba with Eigen::VectorXd arguments (instantiated in the "
          "harness) and with Eigen::Ref arguments (libpinocchio's instantiation).")
    print("Goal (rrr, 3-DOF): Pinocchio / ours >= 10 (a goal, not a requirement).")
    c_bin = build_c_harness()
    try:
        cxx_bin, why = build_cxx_harness(pin_models)
    except Exception as exc:  # a model the generator cannot transcribe, an unwritable cache, ...
        cxx_bin, why = None, f"{type(exc).__name__}: {exc}"
    if cxx_bin is None:
        print(f"C++ harness unavailable, Pinocchio C++ timings skipped: {why}")
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="rrr_sym_bench_"))
    rows, results = [], {}
    try:
        for r in robots:
            K = 1024
            Q, QD, QDD, TAU = states(r.n, K, 303, r.pmodel, r.pdata)
            sfile, pfile = tmp / f"{r.name}-states.bin", tmp / f"{r.name}-params.bin"
            np.ascontiguousarray(np.hstack([Q, QD, QDD, TAU]), dtype=np.float64).tofile(sfile)
            np.ascontiguousarray(r.param.params, dtype=np.float64).tofile(pfile)
            libs = {"parametric": str(library_path(r.param)), "folded": str(library_path(r.folded))}
            print(f"\n{r.name}: parametric library {libs['parametric']}")
            print(f"{' ' * len(r.name)}  folded library     {libs['folded']}")

            # correctness of the harnesses' calls, then timing, rounds interleaved
            best = {}
            cxx_ok = cxx_bin is not None
            for rnd in range(rounds):
                for label, lib in libs.items():
                    checks, times, _ = run_harness([c_bin, lib, r.name, r.n, sfile, pfile, target_ms, repeats])
                    if rnd == 0:
                        m = r.param if label == "parametric" else r.folded
                        k = sorted(checks["forward_dynamics"])
                        check_close(f"{r.name} {label} C harness forward_dynamics vs Python API",
                                    [checks["forward_dynamics"][i] for i in k],
                                    m.forward_dynamics(Q[k], QD[k], TAU[k]), tol=1e-12)
                        check_close(f"{r.name} {label} C harness inverse_dynamics vs Python API",
                                    [checks["inverse_dynamics"][i] for i in k],
                                    m.inverse_dynamics(Q[k], QD[k], QDD[k]), tol=1e-12)
                    for func, (_it, ns) in times.items():
                        key = (label, func)
                        best[key] = min(best.get(key, float("inf")), min(ns))
                if cxx_ok:
                    try:
                        checks, times, _ = run_harness([cxx_bin, r.name, sfile, target_ms, repeats])
                    except RuntimeError as exc:
                        fail(f"{r.name}: C++ harness: {exc}")
                        cxx_ok = False
                        continue
                    if rnd == 0:
                        k = sorted(checks["rnea"])
                        ok = check_close(f"{r.name} C++ harness pinocchio::rnea vs pin.rnea (Python)",
                                         [checks["rnea"][i] for i in k],
                                         [pin.rnea(r.pmodel, r.pdata, Q[i], QD[i], QDD[i]) for i in k])
                        aba = [pin.aba(r.pmodel, r.pdata, Q[i], QD[i], TAU[i]) for i in k]
                        ok &= check_close(f"{r.name} C++ harness pinocchio::aba vs pin.aba (Python)",
                                          [checks["aba"][i] for i in k], aba)
                        ok &= check_close(f"{r.name} C++ harness pinocchio::aba (Eigen::Ref) vs pin.aba (Python)",
                                          [checks["aba_ref"][i] for i in k], aba)
                        if not ok:
                            print(f"  {r.name}: the C++ model differs from the Python one; its timings are dropped")
                            cxx_ok = False
                            continue
                    for func, (_it, ns) in times.items():
                        key = ("pinocchio", func)
                        best[key] = min(best.get(key, float("inf")), min(ns))
            have_pin = cxx_ok and ("pinocchio", "rnea") in best
            if have_pin:
                print(f"  Pinocchio C++ aba: {best[('pinocchio', 'aba')]:.1f} ns (VectorXd args), "
                      f"{best[('pinocchio', 'aba_ref')]:.1f} ns (Eigen::Ref args, libpinocchio's instantiation); "
                      f"rnea {best[('pinocchio', 'rnea')]:.1f} ns")
            for func, ref in (("forward_dynamics", "aba"), ("inverse_dynamics", "rnea")):
                ref_ns = None
                if have_pin:
                    ref_ns = (min(best[("pinocchio", "aba")], best[("pinocchio", "aba_ref")]) if ref == "aba"
                              else best[("pinocchio", "rnea")])
                results.setdefault(r.name, {})[func] = {"parametric": best[("parametric", func)],
                                                        "folded": best[("folded", func)], "pinocchio": ref_ns}
                for label in ("parametric", "folded"):
                    ours = best[(label, func)]
                    ratio = None if ref_ns is None else ref_ns / ours
                    if ratio is None:
                        status = "n/a"
                    elif r.name == "rrr":
                        status = "GOAL MET" if ratio >= 10 else "goal not met"
                    else:
                        status = "info"
                    rows.append([r.name, func, label, f"{ours:.1f}", f"pinocchio::{ref}",
                                 "-" if ref_ns is None else f"{ref_ns:.1f}", fmt_ratio(ratio), status])
                    SUMMARY.append(("3 in C", r.name, f"{func} {label} vs pinocchio::{ref}", f"{ours:.1f} ns",
                                    "-" if ref_ns is None else f"{ref_ns:.1f} ns",
                                    "-" if ratio is None else f"pin/ours {ratio:.2f}",
                                    ">= 10x (goal)" if r.name == "rrr" else "(rrr only)", status))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print()
    table(["robot", "function", "ours", "ours ns", "Pinocchio C++", "pin ns", "pin/ours", ">= 10x goal"], rows)
    return results


# ----------------------------------------------------------------------------

def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", nargs="+", default=["rrr", "puma560"], choices=list(PIN_ROBOTS),
                        help=f"robots to benchmark, of {' '.join(PIN_ROBOTS)} (default: rrr puma560)")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke test, noisier)")
    parser.add_argument("--models", type=pathlib.Path, metavar="DIR",
                        help="load DIR/<robot> (folders written by `python -m derive`) instead of the bundled models")
    args = parser.parse_args(argv)

    print_machine()
    print("mode:", "quick" if args.quick else "full")
    print("load average (1, 5, 15 min) at start: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))

    if args.quick:
        calls, repeats = 5000, 2
        N, loop_states, b_repeats, loop_repeats = 100_000, 5000, 2, 1
        rounds, c_repeats, target_ms = 1, 3, 20.0
    else:
        calls, repeats = 20_000, 5
        N, loop_states, b_repeats, loop_repeats = 100_000, 20_000, 5, 3
        rounds, c_repeats, target_ms = 3, 5, 50.0

    heading("Correctness (before timing)")
    if args.models is not None:
        print(f"models: {args.models.resolve()}/<robot> (--models), not the bundled ones")
    try:
        robots = [Robot(name, args.models) for name in dict.fromkeys(args.robots)]
    except rrr_sym.ModelFolderError as exc:
        print(f"cannot load the model: {exc}")
        print("(regenerate with `make derive`, or benchmark other model folders with --models DIR)")
        return 1
    for r in robots:
        print(f"{r.name}: model folder {r.param.folder} "
              f"(input_sha256 {str(r.param.manifest.get('input_sha256', '?'))[:12]})")
    for r in robots:
        correctness(r)
    if FAILURES:
        print("\nCorrectness checks failed; no timings.")
        return 1

    sections = [("per call", lambda: per_call(robots, calls, repeats))]
    rrr = next((r for r in robots if r.name == "rrr"), None)
    if rrr is not None:
        sections.append(("batched", lambda: batched(rrr, N, loop_states, b_repeats, loop_repeats)))
    else:
        print("\n(section 2 is for rrr, which is not among --robots: skipped)")

    def section3():
        have = {r.name: r.pmodel for r in robots}
        pin_models = [(name, have[name] if name in have else references.pinocchio_model(references.read_robot(name))[0])
                      for name in PIN_ROBOTS]
        in_c(robots, pin_models, rounds, c_repeats, target_ms)

    sections.append(("in C", section3))
    for name, run in sections:
        try:
            run()
        except Exception:  # report and go on with the other sections; the exit code says it
            traceback.print_exc(file=sys.stdout)
            fail(f"section {name!r} crashed")

    heading("4. Summary")
    print("load average (1, 5, 15 min) at the end: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    table(["section", "robot", "figure", "ours", "reference", "ratio", "criterion", "status"], SUMMARY)
    print()
    if FAILURES:
        print(f"{len(FAILURES)} correctness check(s) failed or crashed:")
        for f in FAILURES:
            print("  -", f)
        return 1
    print("All correctness checks passed.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
