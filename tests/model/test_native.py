"""The native-code layer: the cache and its failures, the CasADi fallback, the C wrapper, the manifest checks.

Process-wide state (the per-call helper is built once per process, the
fallback warning is issued once per process) is tested in subprocesses.
"""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap

import casadi
import numpy as np
import pytest

import rrr_sym
from rrr_sym.model import native as _native
from references import GENERATED, PENDULUM

SRC = os.path.dirname(os.path.dirname(rrr_sym.__file__))


def run(script: str, env: dict, check=True):
    """Run ``script`` in a fresh interpreter with ``env`` added; returns the CompletedProcess."""
    full = dict(os.environ, PYTHONWARNINGS="default", **env)
    result = subprocess.run([sys.executable, "-c", textwrap.dedent(script)], env=full, capture_output=True, text=True,
                            timeout=300)
    if check:
        assert result.returncode == 0, result.stderr
    return result


REFERENCE = rrr_sym.load("rrr", backend="casadi")
STATE = ([0.1, -0.4, 0.7], [0.3, 0.2, -0.5], [1.0, -2.0, 0.5])

EVALUATE = """
    import warnings, numpy as np, rrr_sym
    m = rrr_sym.load("rrr")
    again = rrr_sym.load("planar2r")
    print(m.backend, again.backend)
    print(repr(m.forward_dynamics([0.1, -0.4, 0.7], [0.3, 0.2, -0.5], [1.0, -2.0, 0.5]).tolist()))
"""


def check_numbers(line):
    got = np.array(eval(line))
    expected = REFERENCE.forward_dynamics(*STATE)
    assert np.abs(got - expected).max() <= 1e-12 * max(1.0, np.abs(expected).max())


@pytest.mark.parametrize("env", [
    {"CC": "/bin/false"},
    {"CC": "/no/such/cc"},
    {"PATH": "EMPTY"},  # no cc or gcc on PATH, CC unset
], ids=["CC=/bin/false", "CC missing", "no compiler on PATH"])
def test_no_working_compiler_falls_back_to_casadi_with_one_warning(tmp_path, env):
    env = dict(env, RRR_SYM_CACHE=str(tmp_path / "cache"))
    if env.get("PATH") == "EMPTY":
        (tmp_path / "bin").mkdir()
        env["PATH"] = str(tmp_path / "bin")
        env["CC"] = ""
    result = run(EVALUATE, env)
    lines = result.stdout.splitlines()
    assert lines[0] == "casadi casadi"
    check_numbers(lines[1])
    assert result.stderr.count("RuntimeWarning") == 1, result.stderr  # one warning for two models
    assert "no working C compiler (" in result.stderr and "running on CasADi's virtual machine, slower; the same " \
        "numbers" in result.stderr
    assert not [p for p in (tmp_path / "cache").rglob("*") if p.suffix in (".so", ".tmp")]


def test_compiled_backend_without_a_compiler_raises_compile_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path / "cache"))
    with pytest.raises(rrr_sym.CompileError, match=r"compiling rrr failed: /bin/false exited with status 1"):
        rrr_sym.load("rrr", backend="compiled")
    with pytest.raises(rrr_sym.CompileError, match="compiling rrr-folded failed"):
        rrr_sym.load("rrr", backend="casadi").specialize()


@pytest.mark.slow
def test_unusable_cache_folders_fall_back_to_a_private_one(tmp_path):
    afile = tmp_path / "a-file"
    afile.write_text("not a folder")
    script = EVALUATE + """
    import rrr_sym.model.native as native, sys
    print(native.cache_dir())
    """
    for cache, why in ((afile, "it is not a folder"), (afile / "sub", "it cannot be created: Not a directory"),
                       ("/proc/rrr_sym_cache", "it cannot be created: No such file or directory")):
        result = run(script, {"RRR_SYM_CACHE": str(cache)})
        lines = result.stdout.splitlines()
        assert lines[0] == "compiled compiled", result.stderr
        check_numbers(lines[1])
        private = lines[2]
        assert result.stderr.count("RuntimeWarning") == 1, result.stderr
        assert f"cannot use the cache folder {cache} ({why}); compiling into the temporary folder {private}" \
            in result.stderr
        assert not os.path.exists(private), "the private cache folder must be removed at exit"
    assert afile.read_text() == "not a folder"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_cache_falls_back_to_a_private_one(tmp_path):
    cache = tmp_path / "ro"
    cache.mkdir()
    cache.chmod(0o500)
    try:
        result = run(EVALUATE, {"RRR_SYM_CACHE": str(cache)})
    finally:
        cache.chmod(0o700)
    assert result.stdout.splitlines()[0] == "compiled compiled"
    assert f"cannot use the cache folder {cache} (it is not writable)" in result.stderr
    assert list(cache.iterdir()) == []


def test_truncated_cached_libraries_are_rebuilt(tmp_path):
    cache = tmp_path / "cache"
    run(EVALUATE, {"RRR_SYM_CACHE": str(cache)})
    libraries = sorted(cache.glob("librrr-*.so")) + sorted(cache.glob("libfastcall-*.so"))
    assert len(libraries) == 2
    for path in libraries:
        os.truncate(path, 100)
    result = run(EVALUATE + """
    import rrr_sym.model.native as native
    print(native.fastcall() is not None)
    """, {"RRR_SYM_CACHE": str(cache)})
    lines = result.stdout.splitlines()
    assert lines[0] == "compiled compiled" and lines[2] == "True"
    check_numbers(lines[1])
    for path in libraries:
        assert path.stat().st_size > 100, f"{path.name} was not rebuilt"


def test_a_library_that_cannot_be_loaded_even_when_rebuilt_is_a_compile_error(tmp_path, monkeypatch):
    script = tmp_path / "cc"  # a "compiler" that writes garbage where the library should be
    script.write_text('#!/bin/sh\nwhile [ "$1" != "-o" ]; do shift; done\necho garbage > "$2"\n')
    script.chmod(0o755)
    monkeypatch.setenv("CC", str(script))
    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path / "cache"))
    with pytest.raises(rrr_sym.CompileError, match=r"the compiled library .*librrr-.*\.so cannot be loaded"):
        rrr_sym.load("rrr", backend="compiled")


def test_artefacts_are_named_by_content_and_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path / "cache"))
    source = tmp_path / "f.c"
    source.write_text("double f(double x) { return 2 * x; }\n")
    first = _native.build([source], "f")
    assert _native.build([source], "f") == first  # cached
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(source, copy / "f.c")
    assert _native.build([copy / "f.c"], "f") == first, "the same content elsewhere is the same artefact"
    assert _native.build([source], "f", flags=(*_native.SHARED, "-O1")) != first
    cc = _native.compiler()
    assert _native.build([source], "f", cc=[*cc, "-DX=1"]) != first
    source.write_text("double f(double x) { return 3 * x; }\n")
    second = _native.build([source], "f")
    assert second != first and first.is_file()
    assert not list((tmp_path / "cache").glob("*.tmp"))


def test_compile_casadi_single_call_and_threaded_batch_with_a_shared_input(tmp_path, monkeypatch):
    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path / "cache"))
    x, a = casadi.SX.sym("x", 2), casadi.SX.sym("a", 3)
    f = casadi.Function("f", [x, a], [casadi.vertcat(a[0] * x[0] + a[1] * casadi.sin(x[1]), a[2] * x[0] * x[1])])
    fn = _native.compile_casadi([("demo_f", f)], "demo", shared=(1,))["demo_f"]
    params = np.array([2.0, -1.0, 0.5])
    out = np.empty(2)
    fn(np.array([0.3, 1.1]), params, out)
    np.testing.assert_allclose(out, [2 * 0.3 - np.sin(1.1), 0.5 * 0.3 * 1.1], rtol=0, atol=1e-15)
    N = 3 * _native.MIN_PER_THREAD + 7
    X = np.random.default_rng(51).uniform(-2, 2, (N, 2))
    expected = np.column_stack([2 * X[:, 0] - np.sin(X[:, 1]), 0.5 * X[:, 0] * X[:, 1]])
    for threads in (1, 3):
        Y = np.full((N, 2), np.nan)
        fn.batch(N, [X, params], [Y], threads=threads)
        np.testing.assert_allclose(Y, expected, rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match=r"demo_f: expected a C-contiguous float64 array of 2 values, got float64 of "
                                         r"shape \(3,\)"):
        fn(np.zeros(3), params, out)
    with pytest.raises(ValueError, match="not contiguous"):
        fn.batch(N // 2, [X[::2], params], [np.empty((N // 2, 2))])


def copy_model(tmp_path, name="rrr"):
    folder = tmp_path / name
    shutil.copytree(GENERATED / name, folder)
    return folder


def edit_manifest(folder, change):
    path = folder / "manifest.json"
    manifest = json.loads(path.read_text())
    change(manifest)
    path.write_text(json.dumps(manifest))


def _drop(key):
    return lambda m: m.pop(key)


@pytest.mark.parametrize("change,match", [
    (lambda m: m.update(files={}), r"key 'files': expected the generated files and their sha256 \(a non-empty "),
    (lambda m: m["files"].pop("rrr.h"), r"key 'files' does not list rrr.h, so it cannot be checked"),
    (lambda m: m["files"].pop("casadi/gravity.casadi"), r"key 'files' does not list casadi/gravity.casadi"),
    (lambda m: m.update(n=2), r"key 'joints': expected a list of 2 joints"),
    (lambda m: (m.update(n=2), m["joints"].pop()), r"key 'functions', entry 0 \(mass_matrix\): key 'inputs': expected "
                                                   r'\[\{"name": "q", "size": 2\}, \{"name": "p", "size": 49\}\]'),
    (lambda m: m["parameters"][0].update(default=99.0), r"the default of m1 is 99.0, but rrr.c has 1.5 \(edited\?\)"),
    (lambda m: m.update(name="rrr; rm -rf"), r"key 'name': expected a C identifier"),
    (lambda m: m.update(name="puma560"), r"key 'c_function': expected puma560_mass_matrix"),
    (_drop("parameters"), r"key 'parameters': expected a non-empty list of parameters, got nothing"),
    (lambda m: m.update(n="3"), r"key 'n': expected an integer >= 1 \(the number of joints\), got \"3\""),
    (lambda m: m.update(n=True), r"key 'n': expected an integer >= 1"),
    (lambda m: m["joints"][1].update(tau_max="big"), r"key 'joints', joint 2: key 'tau_max': expected a finite "
                                                     r"number > 0 and <= 1e\+09, got \"big\""),
    (lambda m: m["functions"][2].update(casadi_file="../../x.casadi"), r"key 'casadi_file': expected "
                                                                       r"casadi/gravity.casadi"),
    (lambda m: m["files"].update({"../outside": "0"}), r"key 'files' lists '../outside', outside the folder"),
    (lambda m: m["functions"][0]["output"].update(shape=[3]), r"\(mass_matrix\): key 'output': expected the shape "
                                                             r"\[3, 3\] \(n = 3\), got \[3\]"),
])
def test_manifest_is_checked_against_the_files(tmp_path, change, match):
    folder = copy_model(tmp_path)
    edit_manifest(folder, change)
    for backend in ("casadi", "compiled"):
        with pytest.raises(rrr_sym.ModelFolderError, match=match) as info:
            rrr_sym.load(folder, backend=backend)
        assert str(folder) in str(info.value) and "run `make derive`" in str(info.value)


def test_header_that_disagrees_with_the_manifest_is_refused(tmp_path):
    folder = copy_model(tmp_path)
    header = (folder / "rrr.h").read_text().replace("#define RRR_NQ 3", "#define RRR_NQ 2")
    (folder / "rrr.h").write_text(header)
    import hashlib
    edit_manifest(folder, lambda m: m["files"].update({"rrr.h": hashlib.sha256(header.encode()).hexdigest()}))
    with pytest.raises(rrr_sym.ModelFolderError, match=r"key 'n' says 3, but rrr.h has RRR_NQ 2.*make derive"):
        rrr_sym.load(folder)


def test_fast_path_refuses_a_batch_of_one_and_non_finite_output():
    """The helper's contract: (1, n) is not one state; a NaN output is not returned as a result."""
    helper = _native.fastcall()
    assert helper is not None
    m = rrr_sym.load("rrr", backend="compiled")
    address = m._cfunction("gravity").address
    out = np.empty(3)
    assert helper.call(address, m._params, out, 3, np.array([0.1, 0.2, 0.3])) is True
    assert helper.call(address, m._params, out, 3, np.array([[0.1, 0.2, 0.3]])) is False
    assert helper.call(address, m._params, out, 3, np.array([0.1, np.nan, 0.3])) is False
    energy = m._cfunction("kinetic_energy").address  # qd^2 overflows to inf
    assert helper.call(energy, m._params, out[:1], 3, np.zeros(3), np.full(3, 1e200)) is None
    masked = np.ma.array([0.1, 0.2, 0.3], mask=[0, 1, 0])  # its buffer holds the masked value too
    assert helper.call(address, m._params, out, 3, masked) is False


def test_nlp_falls_back_to_casadi_when_it_cannot_be_compiled(tmp_path, monkeypatch):
    """GainProblem.solver: CompileError from the NLP's library gives IPOPT on CasADi's VM, same numbers."""
    from rrr_sym.trajectory import Quintic
    from rrr_sym.tune import GainProblem, Scenario

    (tmp_path / "pendulum.toml").write_text(PENDULUM)
    assert subprocess.run([sys.executable, "-m", "derive", str(tmp_path / "pendulum.toml"), "--out", str(tmp_path),
                           "--quiet"], capture_output=True).returncode == 0
    model = rrr_sym.load(tmp_path / "pendulum")
    prob = GainProblem(model, Quintic([0.3], [0.3], 1.0), duration=0.1, control_rate=200.0,
                       scenarios=(Scenario("offset", offset=(0.05,)),))
    compiled, f0 = prob.solver(max_iter=0, verbose=False)
    x0, (lo, hi) = prob.x_initial(prob.scale), prob.bounds()
    expected = float(compiled(x0=x0, lbx=lo, ubx=hi, ubg=0.0)["f"])

    def no_compiler(*args, **kwargs):
        raise rrr_sym.CompileError("compiling tune failed: /bin/false exited with status 1 and no message")

    monkeypatch.setattr(_native, "load_generated", no_compiler)
    monkeypatch.setattr(_native, "_warned", set())  # a fresh process as far as the once-only warning goes
    # a problem of its own: a problem's compiled loop, once loaded, is not compiled again
    prob = GainProblem(model, Quintic([0.3], [0.3], 1.0), duration=0.1, control_rate=200.0,
                       scenarios=(Scenario("offset", offset=(0.05,)),))
    with pytest.warns(RuntimeWarning, match=r"no working C compiler \(compiling tune failed: /bin/false exited "
                                            r"with status 1 and no message\): running on CasADi's virtual machine"):
        vm, f0_vm = prob.solver(max_iter=0, verbose=False)
    assert f0_vm == f0
    got = float(vm(x0=x0, lbx=lo, ubx=hi, ubg=0.0)["f"])
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-15)


# -- round 2: what the adversarial pass found ------------------------------------------------------------
def _set_function(name, key, value):
    def change(m):
        [f for f in m["functions"] if f["name"] == name][0][key] = value
    return change


def _set_shape(name, shape):
    def change(m):
        [f for f in m["functions"] if f["name"] == name][0]["output"]["shape"] = shape
    return change


@pytest.mark.parametrize("change,match", [
    # the C writes 9 values of M whatever the manifest says: a smaller buffer was heap corruption
    (_set_shape("mass_matrix", [2, 2]), r"entry 0 \(mass_matrix\): key 'output': expected the shape \[3, 3\] "
                                        r"\(n = 3\), got \[2, 2\]"),
    (_set_shape("coriolis_matrix", [3, 1]), r"\(coriolis_matrix\): key 'output': expected the shape \[3, 3\]"),
    (_set_shape("gravity", [1, 3]), r"\(gravity\): key 'output': expected the shape \[3, 1\]"),
    (_set_shape("tool_pose", [3, 4]), r"\(tool_pose\): key 'output': expected the shape \[4, 4\]"),
    (_set_shape("jacobian", [6, 2]), r"\(jacobian\): key 'output': expected the shape \[6, 3\]"),
    (_set_shape("frame_origins", [4, 3]), r"\(frame_origins\): key 'output': expected the shape \[5, 3\]"),
    (_set_shape("kinetic_energy", [1, 2]), r"\(kinetic_energy\): key 'output': expected the shape \[1, 1\]"),
    (_set_shape("potential_energy", [True, True]), r"\(potential_energy\): key 'output': expected the shape"),
    (_set_shape("friction", [3.0, 1.0]), r"\(friction\): key 'output': expected the shape \[3, 1\]"),
    (_set_shape("regressor", [3, 41]), r"\(regressor\): key 'output': expected the shape \[3, 42\] \(n = 3\)"),
    (_set_shape("regressor_base", [3, 24]), r"\(regressor_base\): key 'output': expected the shape \[3, 25\] "
                                            r"\(n = 3, 25 base parameters\), got \[3, 24\]"),
    (_set_shape("dynamic_parameters", [42]), r"\(dynamic_parameters\): key 'output': expected the shape \[42, 1\]"),
    (_set_function("regressor_sl", "inputs", [{"name": "q", "size": 3}, {"name": "qd", "size": 3},
                                              {"name": "qdd", "size": 3}, {"name": "p", "size": 49}]),
     r"\(regressor_sl\): key 'inputs': expected .*\"qr_d\""),
    (_set_function("inverse_dynamics", "inputs", [{"name": "q", "size": 3}, {"name": "qd", "size": 3},
                                                  {"name": "qdd", "size": 2}, {"name": "p", "size": 49}]),
     r"\(inverse_dynamics\): key 'inputs': expected .*\"qdd\", \"size\": 3"),
    (_set_function("gravity", "inputs", [{"name": "q", "size": 3}]), r"\(gravity\): key 'inputs': expected"),
    (_set_function("friction", "inputs", [{"name": "q", "size": 3}, {"name": "p", "size": 49}]),
     r"\(friction\): key 'inputs': expected \[\{\"name\": \"qd\""),
    # every function the runtime calls is there, and nothing else
    (lambda m: m["functions"].pop(0), r"key 'functions' lacks mass_matrix \(expected exactly the functions derive "
                                      r"generates: mass_matrix, coriolis_matrix,"),
    (lambda m: m.update(functions=[f for f in m["functions"] if f["name"] not in
                                   ("frame_origins", "kinetic_energy", "potential_energy")]),
     r"key 'functions' lacks frame_origins, kinetic_energy, potential_energy"),
    (lambda m: m["functions"].append(dict(m["functions"][0], name="spare", c_function="rrr_spare",
                                          casadi_file="casadi/spare.casadi")),
     r"key 'name': 'spare' is not a function derive generates"),
    # joints, in the robot file's ranges (derive/description.py's LIMITS)
    (lambda m: m["joints"][0].update(tau_max=-1), r"joint 1: key 'tau_max': expected a finite number > 0 and "
                                                  r"<= 1e\+09, got -1"),
    (lambda m: m["joints"][0].update(tau_max=1e10), r"joint 1: key 'tau_max': .* got 10000000000.0"),
    (lambda m: m["joints"][0].update(tau_max=None), r"joint 1: key 'tau_max': .* got null"),
    (lambda m: m["joints"][2].pop("tau_max"), r"joint 3: key 'tau_max': .* got nothing"),
    (lambda m: m["joints"][1].update(qd_max=0), r"joint 2: key 'qd_max': expected a finite number > 0 and "
                                                r"<= 1e\+06, got 0"),
    (lambda m: m["joints"][0].update(q_limits=[1.0, -1.0]), r"joint 1: key 'q_limits': expected \[lower, upper\] "
                                                            r"with lower < upper, got \[1.0, -1.0\]"),
    (lambda m: m["joints"][0].update(q_limits=[None, 1.0]), r"joint 1: key 'q_limits': expected \[lower, upper\], "
                                                            r"2 finite numbers >= -1000"),
    (lambda m: m["joints"][0].update(q_limits=[-1.0, 2e3]), r"joint 1: key 'q_limits': .*<= 1000, got \[-1.0, 2000"),
    (lambda m: m["joints"][0].update(type="spherical"), r"joint 1: key 'type': expected one of revolute, prismatic, "
                                                        r"got \"spherical\""),
    (lambda m: m["joints"][0].update(alpha=1e9), r"joint 1: key 'alpha': expected a finite number >= -100 and "
                                                 r"<= 100, got 1000000000.0"),
    (lambda m: m["joints"][0].update(a="0.3"), r"joint 1: key 'a': expected a finite number >= -1000"),
    (lambda m: m["joints"][0].update(d=True), r"joint 1: key 'd': expected a finite number"),
    (lambda m: m["joints"][0].pop("theta"), r"joint 1: key 'theta': .* got nothing"),
    (lambda m: m["joints"].__setitem__(0, [1, 2]), r"joint 1: expected an object, got \[1, 2\]"),
])
def test_manifest_functions_and_joints_must_be_what_derive_writes(tmp_path, change, match):
    folder = copy_model(tmp_path)
    edit_manifest(folder, change)
    with pytest.raises(rrr_sym.ModelFolderError, match=match) as info:
        rrr_sym.load(folder, backend="compiled")
    assert str(folder) in str(info.value) and "run `make derive`" in str(info.value)


def test_joint_limits_agree_with_the_robot_file_rules():
    """The runtime reads the joints' ranges from the table derive checks robot files against (rrr_sym._core.rules)."""
    from derive import description
    from rrr_sym.model import generated as _generated
    for key, (lo, hi, lo_open) in _generated.JOINT_LIMITS.items():
        kind = {"a": "length", "d": "length", "alpha": "angle", "theta": "angle"}.get(key, key)
        assert (lo, hi) == description.LIMITS[kind][:2], key
        assert lo_open == (key in ("qd_max", "tau_max")), key  # description.py: positive=True for these
    assert _generated.JOINT_TYPES == description.JOINTS
    for name in ("rrr", "planar2r", "puma560"):  # derive's own output satisfies the table
        manifest = json.loads((GENERATED / name / "manifest.json").read_text())
        n = manifest["n"]
        assert [f["name"] for f in manifest["functions"]] == list(_generated.FUNCTIONS)
        for f in manifest["functions"]:
            joint_inputs, shape = _generated.FUNCTIONS[f["name"]]
            assert [a["name"] for a in f["inputs"]] == [*joint_inputs, "p"]
            assert f["output"]["shape"] == shape(n, len(manifest["base_parameters"]["names"]))


def _artefact_name(tmp_path):
    """The name of rrr's library in the cache (it does not depend on the cache folder)."""
    cache = tmp_path / "first"
    run("import rrr_sym; rrr_sym.load('rrr', backend='compiled')", {"RRR_SYM_CACHE": str(cache)})
    (library,) = cache.glob("librrr-*.so")
    return library.name


def test_a_folder_where_the_artefact_goes_is_left_alone_and_the_build_goes_elsewhere(tmp_path):
    name = _artefact_name(tmp_path)
    cache = tmp_path / "cache"
    (cache / name).mkdir(parents=True)
    (cache / name / "mine.txt").write_text("the user's")
    result = run(EVALUATE, {"RRR_SYM_CACHE": str(cache)})
    lines = result.stdout.splitlines()
    assert lines[0] == "compiled compiled"
    check_numbers(lines[1])
    assert result.stderr.count("RuntimeWarning") == 1, result.stderr
    assert f"cannot use the cache folder {cache}: {name} there is not a file (a folder?)" in result.stderr
    assert "compiling into the temporary folder" in result.stderr and "Traceback" not in result.stderr
    assert (cache / name / "mine.txt").read_text() == "the user's"
    assert not list(cache.glob(".*.tmp"))


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_during_a_compile_leaves_no_temporary_behind(tmp_path, sig):
    import signal
    import time
    started = tmp_path / "started"
    slow_cc = tmp_path / "slow-cc"  # a compiler that takes its time, and whose children must go too
    slow_cc.write_text(f'#!/bin/sh\ntouch "{started}"\nsleep 30\nexec cc "$@"\n')
    slow_cc.chmod(0o755)
    cache = tmp_path / "cache"
    env = dict(os.environ, CC=str(slow_cc), RRR_SYM_CACHE=str(cache))
    process = subprocess.Popen([sys.executable, "-c", "import rrr_sym; rrr_sym.load('rrr', backend='compiled')"],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not started.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert started.exists() and list(cache.glob(".librrr-*.so.*.tmp")), "the compile did not start"
    process.send_signal(getattr(signal, sig))
    _, stderr = process.communicate(timeout=20)
    # SIGTERM: SystemExit(143); SIGINT: KeyboardInterrupt, which Python ends with the signal itself
    assert process.returncode == (143 if sig == "SIGTERM" else -signal.SIGINT), stderr
    assert list(cache.iterdir()) == [], "the temporary output must be removed"
    assert sig == "SIGINT" or "Traceback" not in stderr


def test_sleeping_compiler_children_are_stopped(tmp_path):
    """The compiler's process group goes with the interrupted build (no linker writes the output afterwards)."""
    import signal
    import time
    pids = tmp_path / "pids"
    slow_cc = tmp_path / "slow-cc"
    slow_cc.write_text(f'#!/bin/sh\nsleep 30 &\necho $! > "{pids}"\nwait\n')
    slow_cc.chmod(0o755)
    env = dict(os.environ, CC=str(slow_cc), RRR_SYM_CACHE=str(tmp_path / "cache"))
    process = subprocess.Popen([sys.executable, "-c", "import rrr_sym; rrr_sym.load('rrr', backend='compiled')"],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not (pids.exists() and pids.read_text().strip()) and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGTERM)
    process.communicate(timeout=20)
    child = pids.read_text().strip()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # gone, or a zombie nobody reaps (PID 1 in a container may not)
        try:
            state = pathlib.Path(f"/proc/{child}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            break
        if state in ("Z", "X"):
            break
        time.sleep(0.05)
    else:
        raise AssertionError(f"the compiler's child {child} is still running")


@pytest.mark.parametrize("backend", ["compiled", "casadi"])
def test_every_function_refuses_a_result_that_overflowed(backend):
    m = rrr_sym.load("rrr", backend=backend)
    q, huge = np.array([0.1, -0.4, 0.7]), np.full(3, 1e200)
    for _ in range(2):  # the second call goes through the per-call fast path
        with pytest.raises(ValueError, match=r"^inverse_dynamics: the result overflowed \(it is not finite\) for "
                                             r"finite inputs \(\|q\| up to 0.7, \|qd\| up to 1e\+200, \|qdd\| up to "
                                             r"0\); the inputs are too large for this robot"):
            m.inverse_dynamics(q, huge, np.zeros(3))
        assert np.isfinite(m.inverse_dynamics(q, np.ones(3), np.zeros(3))).all()
    with pytest.raises(ValueError, match=r"^kinetic_energy: the result overflowed .*\|qd\| up to 1e\+200"):
        m.kinetic_energy(q, huge)
    with pytest.raises(ValueError, match=r"^nonlinear_effects: the result overflowed"):
        m.nonlinear_effects(q, huge)
    with pytest.raises(ValueError, match=r"^forward_dynamics: the result overflowed"):  # M is fine there
        m.forward_dynamics(q, huge, np.zeros(3))
    Q = np.tile(q, (5, 1))
    QD = np.ones((5, 3))
    QD[[1, 3]] = 1e200
    with pytest.raises(ValueError, match=r"^inverse_dynamics: the result overflowed \(it is not finite\) in 2 of 5 "
                                         r"states \(rows 1, 3\)"):
        m.inverse_dynamics(Q, QD, np.zeros((5, 3)))
    # large but finite results are results
    assert np.isfinite(m.kinetic_energy(q, np.full(3, 1e100)))


@pytest.mark.parametrize("backend", ["compiled", "casadi"])
def test_masked_arrays_are_refused_on_every_path(backend):
    m = rrr_sym.load("rrr", backend=backend)
    q = np.array([0.1, 0.4, 0.7])
    m.mass_matrix(q)  # the fast path exists now
    masked = np.ma.array(q, mask=[0, 1, 0])
    for value in (masked, np.ma.array(np.tile(q, (2, 1)))):
        with pytest.raises(ValueError, match=r"^mass_matrix: q: masked arrays are not accepted: fill them first "
                                             r"\(a.filled\(...\)\)"):
            m.mass_matrix(value)
    with pytest.raises(ValueError, match=r"with_params: m1: masked arrays are not accepted"):
        m.with_params(m1=np.ma.array(1.0, mask=True))
    assert np.array_equal(m.mass_matrix(masked.filled(0.4)), m.mass_matrix(q))


FALLBACK = "no working C compiler (compiling rrr failed: /bin/false exited with status 1 and no message): " \
           "running on CasADi's virtual machine, slower; the same numbers"


def test_no_compiler_warns_once_in_the_simulate_cli(tmp_path):
    """The model, the closed loop (and in tune the NLP) all fall back: the process hears it once."""
    env = dict(os.environ, CC="/bin/false", RRR_SYM_CACHE=str(tmp_path / "cache"), PYTHONWARNINGS="default")
    result = subprocess.run([sys.executable, "-m", "rrr_sym.simulate", "--duration", "0.2", "--quiet",
                             "--out", str(tmp_path / "out")], env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    # one line, as the CLIs print warnings: "warning: <message>"
    assert result.stderr == f"warning: rrr_sym: {FALLBACK} (install a C compiler, e.g. gcc, or set CC, " \
                            "for the fast path)\n", result.stderr


def test_no_compiler_warns_once_for_model_loop_and_nlp(tmp_path):
    script = """
    import rrr_sym
    from rrr_sym.trajectory import Quintic
    from rrr_sym.tune import GainProblem
    m = rrr_sym.load("rrr")
    prob = GainProblem(m, Quintic([0.1, 0.2, 0.3], [0.2, 0.1, 0.4], 1.0), duration=0.1, control_rate=100.0)
    prob.solver(max_iter=0, verbose=False)
    from rrr_sym.simulate import simulate
    simulate(m, Quintic([0.1, 0.2, 0.3], [0.2, 0.1, 0.4], 0.1), duration=0.05)
    print(m.backend)
    """
    result = run(script, {"CC": "/bin/false", "RRR_SYM_CACHE": str(tmp_path / "cache")})
    assert result.stdout.split() == ["casadi"]
    assert result.stderr.count("RuntimeWarning") == 1 and FALLBACK in result.stderr, result.stderr


def test_a_first_compile_that_takes_long_says_so_once_and_a_cached_load_says_nothing(tmp_path, monkeypatch, capfd):
    """rrr_sym.load notes a first compile running past NOTE_AFTER seconds (here 0) on stderr, one line."""
    import rrr_sym

    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(_native, "NOTE_AFTER", 0.0)
    rrr_sym.load("planar2r", backend="compiled")
    assert capfd.readouterr().err == "rrr_sym: compiling planar2r for its first use (cached afterwards)...\n"
    rrr_sym.load("planar2r", backend="compiled")
    assert capfd.readouterr().err == ""
