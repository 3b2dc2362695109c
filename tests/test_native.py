"""The native-code layer: the cache and its failures, the CasADi fallback, the C wrapper, the manifest checks.

Process-wide state (the per-call helper is built once per process, the
fallback warning is issued once per process) is tested in subprocesses.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import casadi
import numpy as np
import pytest

import rrr_sym
from rrr_sym import _native
from references import GENERATED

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
    assert "using CasADi's virtual machine for 'rrr'" in result.stderr and "Install a C compiler" in result.stderr
    assert not [p for p in (tmp_path / "cache").rglob("*") if p.suffix in (".so", ".tmp")]


def test_compiled_backend_without_a_compiler_raises_compile_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path / "cache"))
    with pytest.raises(rrr_sym.CompileError, match=r"compiling rrr failed: /bin/false exited with status 1"):
        rrr_sym.load("rrr", backend="compiled")
    with pytest.raises(rrr_sym.CompileError, match="compiling rrr-folded failed"):
        rrr_sym.load("rrr", backend="casadi").specialize()


def test_unusable_cache_folders_fall_back_to_a_private_one(tmp_path):
    afile = tmp_path / "a-file"
    afile.write_text("not a folder")
    script = EVALUATE + """
    import rrr_sym._native as native, sys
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
    import rrr_sym._native as native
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
                                                   r"joint inputs of size n = 2"),
    (lambda m: m["parameters"][0].update(default=99.0), r"the default of m1 is 99.0, but rrr.c has 1.5 \(edited\?\)"),
    (lambda m: m.update(name="rrr; rm -rf"), r"key 'name': expected a C identifier"),
    (lambda m: m.update(name="puma560"), r"key 'c_function': expected puma560_mass_matrix"),
    (_drop("parameters"), r"key 'parameters': expected a non-empty list of parameters, got nothing"),
    (lambda m: m.update(n="3"), r"key 'n': expected an integer >= 1 \(the number of joints\), got \"3\""),
    (lambda m: m.update(n=True), r"key 'n': expected an integer >= 1"),
    (lambda m: m["joints"][1].update(tau_max="big"), r"key 'joints', joint 2: expected tau_max"),
    (lambda m: m["functions"][2].update(casadi_file="../../x.casadi"), r"key 'casadi_file': expected "
                                                                       r"casadi/gravity.casadi"),
    (lambda m: m["files"].update({"../outside": "0"}), r"key 'files' lists '../outside', outside the folder"),
    (lambda m: m["functions"][0]["output"].update(shape=[3]), r"\(mass_matrix\): key 'output': expected a shape"),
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
    assert m.kinetic_energy(np.zeros(3), np.full(3, 1e200)) == np.inf  # the IEEE answer, not a refusal


def test_nlp_falls_back_to_casadi_when_it_cannot_be_compiled(tmp_path, monkeypatch):
    """GainProblem.solver: CompileError from the NLP's library gives IPOPT on CasADi's VM, same numbers."""
    from test_inputs import PENDULUM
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
    with pytest.warns(RuntimeWarning, match=r"rrr_sym.tune: evaluating the NLP in CasADi's virtual machine \(slow\): "
                                            r"compiling tune failed"):
        vm, f0_vm = prob.solver(max_iter=0, verbose=False)
    assert f0_vm == f0
    got = float(vm(x0=x0, lbx=lo, ubx=hi, ubg=0.0)["f"])
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-15)
