"""The standalone C source: compiles cleanly under strict flags and agrees with the CasADi functions."""
from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from references import GENERATED, load_casadi

STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
ROBOTS = ["planar2r", "rrr", "puma560", "scara", "panda"]


def compiler():
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.fail("no C compiler found (set CC or install gcc)")
    return cc


@pytest.fixture(scope="module", params=ROBOTS)
def clib(request, tmp_path_factory):
    name = request.param
    folder = GENERATED / name
    out = tmp_path_factory.mktemp(f"c_{name}")
    lib = out / f"lib{name}.so"
    result = subprocess.run([compiler(), *STRICT, "-fPIC", "-shared", str(folder / f"{name}.c"), "-I", str(folder),
                             "-o", str(lib), "-lm"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stderr == "", result.stderr
    manifest = json.loads((folder / "manifest.json").read_text())
    return name, ctypes.CDLL(str(lib)), manifest


def test_header_compiles_as_its_own_translation_unit(tmp_path):
    for name in ROBOTS:
        src = tmp_path / f"use_{name}.c"
        src.write_text(f'#include "{name}.h"\nint main(void) {{ double p[{name.upper()}_NP]; (void)p; '
                       f'return {name.upper()}_NQ > 0 ? 0 : 1; }}\n')
        result = subprocess.run([compiler(), *STRICT, "-c", str(src), "-I", str(GENERATED / name),
                                 "-o", str(tmp_path / f"use_{name}.o")], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr


def call(lib, cname, inputs, out_size):
    ptr = ctypes.POINTER(ctypes.c_double)
    out = np.zeros(out_size)
    args = [np.ascontiguousarray(a, dtype=float).ctypes.data_as(ptr) for a in inputs]
    getattr(lib, cname)(*args, out.ctypes.data_as(ptr))
    return out


def test_c_agrees_with_casadi(clib):
    name, lib, manifest = clib
    p = np.array([x["default"] for x in manifest["parameters"]])
    defaults = np.ctypeslib.as_array((ctypes.c_double * len(p)).in_dll(lib, f"{name}_default_params"))
    assert np.array_equal(defaults, p)
    rng = np.random.default_rng(21)
    for entry in manifest["functions"]:
        f = load_casadi(name, entry["name"])
        rows, cols = entry["output"]["shape"]
        for _ in range(5):
            inputs = []
            for arg in entry["inputs"]:
                inputs.append(p if arg["name"] == "p" else rng.uniform(-2, 2, arg["size"]))
            expected = np.array(f(*inputs)).reshape(rows, cols)  # CasADi's DM reshape is row by row here
            got = call(lib, entry["c_function"], inputs, rows * cols).reshape(rows, cols)
            scale = max(1.0, np.abs(expected).max())
            assert np.abs(got - expected).max() <= 1e-12 * scale, entry["name"]


def test_batch_equals_one_by_one(clib):
    name, lib, manifest = clib
    n = manifest["n"]
    p = np.array([x["default"] for x in manifest["parameters"]])
    rng = np.random.default_rng(22)
    N = 7
    q, qd, tau = (rng.uniform(-2, 2, (N, n)) for _ in range(3))
    ptr = ctypes.POINTER(ctypes.c_double)
    out = np.zeros((N, n))
    lib[f"{name}_forward_dynamics_batch"](ctypes.c_long(N), *(a.ctypes.data_as(ptr) for a in (q, qd, tau, p)),
                                           out.ctypes.data_as(ptr))
    for k in range(N):
        np.testing.assert_array_equal(out[k], call(lib, f"{name}_forward_dynamics", [q[k], qd[k], tau[k], p], n))
