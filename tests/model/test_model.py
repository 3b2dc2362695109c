"""The runtime package: loading, both backends, batches, errors, the cache, Pinocchio as reference."""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import rrr_sym
from rrr_sym.model import native as _native
from references import GENERATED, MODIFIED_RPR, ROOT, friction, pinocchio_model, read_robot

pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the independent reference")

METHODS = {  # method -> the state inputs it takes
    "mass_matrix": ("q",),
    "coriolis_matrix": ("q", "qd"),
    "gravity": ("q",),
    "friction": ("qd",),
    "nonlinear_effects": ("q", "qd"),
    "inverse_dynamics": ("q", "qd", "qdd"),
    "forward_dynamics": ("q", "qd", "tau"),
    "tool_pose": ("q",),
    "jacobian": ("q",),
    "frame_origins": ("q",),
    "kinetic_energy": ("q", "qd"),
    "potential_energy": ("q",),
}


@pytest.fixture(scope="module", params=["rrr", "puma560"])
def models(request):
    return rrr_sym.load(request.param, backend="compiled"), rrr_sym.load(request.param, backend="casadi")


def random_inputs(n, names, rng, N=None):
    shape = (n,) if N is None else (N, n)
    return [rng.uniform(-2.5, 2.5, shape) for _ in names]


def test_backends_agree_and_batches_equal_single_calls(models):
    compiled, vm = models
    assert compiled.backend == "compiled" and vm.backend == "casadi"
    rng = np.random.default_rng(31)
    for method, names in METHODS.items():
        for _ in range(5):
            args = random_inputs(compiled.n, names, rng)
            a, b = getattr(compiled, method)(*args), getattr(vm, method)(*args)
            assert np.shape(a) == np.shape(b)
            assert np.abs(np.asarray(a) - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), method
        batch = random_inputs(compiled.n, names, rng, N=6)
        for model in (compiled, vm):
            out = getattr(model, method)(*batch)
            singles = np.array([getattr(model, method)(*(x[k] for x in batch)) for k in range(6)])
            assert out.shape == singles.shape
            np.testing.assert_allclose(out, singles, rtol=0, atol=1e-13 * max(1.0, np.abs(singles).max()))


def test_output_shapes(rrr):
    q = np.full(3, 0.3)
    assert rrr.mass_matrix(q).shape == (3, 3)
    assert rrr.jacobian(q).shape == (6, 3)
    assert rrr.tool_pose(q).shape == (4, 4)
    assert rrr.gravity(q).shape == (3,)
    assert isinstance(rrr.kinetic_energy(q, q), float)
    Q = np.full((5, 3), 0.3)
    assert rrr.mass_matrix(Q).shape == (5, 3, 3)
    assert rrr.jacobian(Q).shape == (5, 6, 3)
    assert rrr.kinetic_energy(Q, Q).shape == (5,)
    assert rrr.gravity([0.0, 0.0, 0.0]).tolist() == pytest.approx([0, 4.905, 0.7848], abs=1e-12)


def test_large_batch_split_over_threads_equals_single_calls():
    from rrr_sym.model.native import MIN_PER_THREAD

    model = rrr_sym.load("rrr", threads=3)
    assert model.threads == 3
    rng = np.random.default_rng(32)
    N = 3 * MIN_PER_THREAD + 11  # three chunks, split at N // 3 and 2 N // 3
    q, qd, tau = (rng.uniform(-2, 2, (N, 3)) for _ in range(3))
    out = model.forward_dynamics(q, qd, tau)
    for k in (0, N // 3 - 1, N // 3, 2 * N // 3 - 1, 2 * N // 3, N - 1):
        np.testing.assert_array_equal(out[k], model.forward_dynamics(q[k], qd[k], tau[k]))
    np.testing.assert_array_equal(rrr_sym.load("rrr", threads=1).forward_dynamics(q, qd, tau), out)


def test_against_pinocchio(models):
    compiled, _ = models
    data = read_robot(compiled.name)
    pmodel, tool = pinocchio_model(data)
    pdata = pmodel.createData()
    rng = np.random.default_rng(33)
    n = compiled.n
    for _ in range(10):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
        M = pin.crba(pmodel, pdata, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(compiled.mass_matrix(q), M, rtol=0, atol=1e-9)
        G = pin.computeGeneralizedGravity(pmodel, pdata, q)
        np.testing.assert_allclose(compiled.gravity(q), G, rtol=0, atol=1e-9)
        np.testing.assert_allclose(compiled.coriolis_matrix(q, qd) @ qd, pin.nonLinearEffects(pmodel, pdata, q, qd) - G,
                                   rtol=0, atol=1e-9)
        tau = pin.rnea(pmodel, pdata, q, qd, qdd) + friction(data, qd)
        np.testing.assert_allclose(compiled.inverse_dynamics(q, qd, qdd), tau, rtol=0, atol=1e-9)
        tau = rng.uniform(-5, 5, n)
        expected = pin.aba(pmodel, pdata, q, qd, tau - friction(data, qd))
        np.testing.assert_allclose(compiled.forward_dynamics(q, qd, tau), expected, rtol=1e-9, atol=1e-9)
        pin.forwardKinematics(pmodel, pdata, q)
        np.testing.assert_allclose(compiled.tool_pose(q), (pdata.oMi[n] * tool).homogeneous, rtol=0, atol=1e-9)
        origins = compiled.frame_origins(q)  # DH frames 0..n-1 are the frames of Pinocchio's joints 1..n
        np.testing.assert_allclose(origins[:n], [pdata.oMi[j].translation for j in range(1, n + 1)], atol=1e-9)
        np.testing.assert_allclose(origins[n + 1], (pdata.oMi[n] * tool).translation, atol=1e-9)
        # Pinocchio's LOCAL_WORLD_ALIGNED Jacobian of a frame at the tool point: linear rows first, base axes
        fid = pmodel.addFrame(pin.Frame("tool", n, 0, tool, pin.FrameType.OP_FRAME)) if not pmodel.existFrame("tool") \
            else pmodel.getFrameId("tool")
        pdata = pmodel.createData()
        J = pin.computeFrameJacobian(pmodel, pdata, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(compiled.jacobian(q), J, rtol=0, atol=1e-9)


def test_with_params_payload_equals_pinocchio_point_mass():
    model = rrr_sym.load("rrr").with_params(payload=0.5, m2=1.4)
    data = read_robot("rrr")
    data["links"][1]["mass"] = 1.4
    pmodel, _ = pinocchio_model(data, payload=0.5)
    pdata = pmodel.createData()
    rng = np.random.default_rng(34)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)
        np.testing.assert_allclose(model.inverse_dynamics(q, qd, qdd), pin.rnea(pmodel, pdata, q, qd, qdd),
                                   rtol=0, atol=1e-9)
    assert model.param("payload") == 0.5 and rrr_sym.load("rrr").param("payload") == 0.0



def test_added_payload_adds_to_the_tool_point_mass():
    from rrr_sym.model import added_payload

    base = rrr_sym.load("rrr").with_params(payload=0.25)
    heavier = added_payload(base, 0.5)
    assert heavier.param("payload") == 0.75
    assert np.array_equal(np.delete(heavier.params, heavier.param_names.index("payload")),
                          np.delete(base.params, base.param_names.index("payload")))
    assert added_payload(base, 0) is base
    with pytest.raises(ValueError, match=r"^added_payload: mass: expected a finite number, got nan$"):
        added_payload(base, float("nan"))
    with pytest.raises(ValueError, match=r"^with_params: payload = -0.75: expected a payload mass >= 0 and <= 1e\+06 kg$"):
        added_payload(base, -1.0)


def test_parameter_names_and_defaults(rrr):
    assert rrr.param_names[:4] == ("m1", "c1x", "c1y", "c1z")
    assert {"I2xx", "Jm3", "G1", "B2", "Tcp1", "Tcn3", "payload", "g_z"} <= set(rrr.param_names)
    assert rrr.param("g_z") == -9.81 and rrr.param("m1") == 1.5
    assert rrr.tau_max.shape == (3,) and rrr.q_limits.shape == (3, 2)
    p = rrr.params
    p[0] = 99.0
    assert rrr.param("m1") == 1.5, "params must be a copy"


@pytest.mark.parametrize("call,match", [
    (lambda m: m.mass_matrix([0.1, 0.2]), r"mass_matrix: q: expected shape \(3,\) or \(N, 3\), got shape \(2,\)"),
    (lambda m: m.mass_matrix(np.zeros((4, 2))), r"got shape \(4, 2\)"),
    (lambda m: m.mass_matrix(np.zeros((2, 2, 3))), r"got shape \(2, 2, 3\)"),
    (lambda m: m.gravity([0.1, float("nan"), 0.3]), r"gravity: q: expected finite values, got nan at index 1"),
    (lambda m: m.gravity(np.array([[0, 0, 0], [0, 0, np.inf]])), r"state 1, joint 2"),
    (lambda m: m.forward_dynamics(np.zeros(3), np.zeros((2, 3)), np.zeros(3)), r"qd has 2 states but q has one"),
    (lambda m: m.gravity("abc"), r"gravity: q: expected shape \(3,\) or \(N, 3\), got the string 'abc'"),
    (lambda m: m.with_params(pyload=1.0), r"unknown parameter 'pyload' \(did you mean payload\?\)"),
    (lambda m: m.with_params(m1=float("nan")), r"with_params: m1: expected a finite number, got nan"),
    (lambda m: m.with_params(m1="heavy"), r"with_params: m1: expected a number, got 'heavy'"),
    (lambda m: m.with_params(np.zeros(3)), r"with_params: values: expected 49 numbers, got 3 values"),
    (lambda m: m.casadi("mass"), r"unknown function 'mass'"),
])
def test_bad_input_raises_value_error_naming_it(call, match):
    with pytest.raises(ValueError, match=match):
        call(rrr_sym.load("rrr"))


def test_load_errors(tmp_path):
    with pytest.raises(ValueError, match=r"unknown robot 'nosuch': expected a bundled robot \(panda, planar2r, puma560, rrr, scara\)"):
        rrr_sym.load("nosuch")
    with pytest.raises(ValueError, match="backend must be one of auto, compiled, casadi"):
        rrr_sym.load("rrr", backend="gpu")
    with pytest.raises(ValueError, match="no manifest.json"):
        rrr_sym.load(tmp_path)


def test_a_folder_named_like_a_bundled_robot_does_not_hide_it(tmp_path, monkeypatch):
    """An output folder ``scara/`` (say, of ``plan --out scara``) in the working folder, without a manifest."""
    from rrr_sym.model.generated import bundled_robots, find_model

    monkeypatch.chdir(tmp_path)
    (tmp_path / "scara").mkdir()
    (tmp_path / "scara" / "plan.npz").write_bytes(b"")
    assert "scara" in bundled_robots()
    found = find_model("scara")
    assert found != pathlib.Path("scara") and (found / "manifest.json").is_file()
    with pytest.raises(ValueError, match=r"scara: no manifest.json; .* \(for the bundled robot 'scara', give its bare "
                                         r"name\)"):
        find_model("./scara")


def copy_model(tmp_path, name="rrr"):
    folder = tmp_path / name
    shutil.copytree(GENERATED / name, folder)
    return folder


def test_manifest_casadi_version_mismatch_says_run_make_derive(tmp_path):
    folder = copy_model(tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["versions"]["casadi"] = "0.0.1"
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(rrr_sym.ModelFolderError, match=r"generated with CasADi 0.0.1.*run `make derive`"):
        rrr_sym.load(folder)


def test_edited_file_says_run_make_derive(tmp_path):
    folder = copy_model(tmp_path)
    with open(folder / "rrr.c", "a") as fh:
        fh.write("/* edited */\n")
    with pytest.raises(rrr_sym.ModelFolderError, match=r"rrr.c differs from what derive wrote.*make derive"):
        rrr_sym.load(folder)


def test_runtime_input_hash_matches_derive():
    from derive.__main__ import input_hash as derive_hash
    from rrr_sym.model.generated import input_hash as runtime_hash

    data = (ROOT / "derive" / "robots" / "rrr.toml").read_bytes()
    assert runtime_hash(data, ROOT / "derive") == derive_hash(data)
    manifest = json.loads((GENERATED / "rrr" / "manifest.json").read_text())
    assert manifest["input_sha256"] == derive_hash(data)


def test_no_compiler_falls_back_to_casadi_with_a_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(_native, "_warned", set())  # a fresh process as far as the once-only warning goes
    with pytest.warns(RuntimeWarning, match=r"no working C compiler \(cannot run the C compiler .*\): running on "
                                            r"CasADi's virtual machine, slower; the same numbers"):
        model = rrr_sym.load("rrr")
    assert model.backend == "casadi"
    assert model.gravity([0.0, 0.0, 0.0]) == pytest.approx([0, 4.905, 0.7848])
    with pytest.raises(rrr_sym.CompileError, match="cannot run the C compiler"):
        rrr_sym.load("rrr", backend="compiled")


@pytest.mark.slow
def test_concurrent_first_use_builds_one_intact_library(tmp_path):
    """Two processes compiling into an empty cache at once both load a working library."""
    script = textwrap.dedent("""
        import rrr_sym
        m = rrr_sym.load("rrr", backend="compiled")
        print(m.gravity([0.0, 0.0, 0.0])[1])
    """)
    env = dict(os.environ, RRR_SYM_CACHE=str(tmp_path / "cache"))
    procs = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    for proc in procs:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        assert float(out) == pytest.approx(4.905)
    libraries = [p.name for p in (tmp_path / "cache").iterdir()]
    assert not [name for name in libraries if name.endswith(".tmp")], libraries
    assert len([name for name in libraries if name.startswith("librrr-")]) == 1


@pytest.mark.slow
def test_modified_prismatic_robot_loads_and_matches_pinocchio(tmp_path):
    from derive.__main__ import main as derive_main

    path = tmp_path / "mdh_rpr.toml"
    path.write_text(MODIFIED_RPR)
    assert derive_main([str(path), "--out", str(tmp_path), "--quiet"]) == 0
    model = rrr_sym.load(tmp_path / "mdh_rpr")
    import tomllib
    data = tomllib.loads(MODIFIED_RPR)
    pmodel, tool = pinocchio_model(data)
    pdata = pmodel.createData()
    rng = np.random.default_rng(35)
    for _ in range(5):
        q, qd, tau = rng.uniform(-1.5, 1.5, 3), rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)
        expected = pin.aba(pmodel, pdata, q, qd, tau - friction(data, qd))
        np.testing.assert_allclose(model.forward_dynamics(q, qd, tau), expected, rtol=1e-9, atol=1e-9)
        pin.forwardKinematics(pmodel, pdata, q)
        np.testing.assert_allclose(model.tool_pose(q), (pdata.oMi[3] * tool).homogeneous, atol=1e-9)


def test_runtime_does_not_import_sympy():
    code = "import sys, rrr_sym; m = rrr_sym.load('rrr'); m.mass_matrix([0.1, 0.2, 0.3]); print('sympy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rrr", "planar2r"])
def test_specialized_model_agrees_with_parametric(name):
    model = rrr_sym.load(name).with_params(payload=0.2)
    folded = model.specialize()
    assert folded.backend == "compiled (parameters folded)"
    rng = np.random.default_rng(36)
    for method, names in METHODS.items():
        args = random_inputs(model.n, names, rng)
        expected = np.asarray(getattr(model, method)(*args))
        got = np.asarray(getattr(folded, method)(*args))
        assert got.shape == expected.shape
        assert np.abs(got - expected).max() <= 1e-12 * max(1.0, np.abs(expected).max()), method
        batch = random_inputs(model.n, names, rng, N=4)
        np.testing.assert_allclose(getattr(folded, method)(*batch), getattr(model, method)(*batch),
                                   rtol=1e-12, atol=1e-12)
    again = folded.with_params(payload=0.0)
    assert again.backend == "compiled"
    assert again.gravity(np.zeros(model.n)) == pytest.approx(rrr_sym.load(name).gravity(np.zeros(model.n)))


def test_stale_model_in_a_checkout_says_run_make_derive(tmp_path, monkeypatch):
    """A checkout whose derive/ changed after generated/ was written refuses the model."""
    import rrr_sym.model.generated as folders

    shutil.copytree(ROOT / "derive", tmp_path / "derive", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(GENERATED / "rrr", tmp_path / "generated" / "rrr")
    monkeypatch.setattr(folders, "_CHECKOUT", tmp_path)
    monkeypatch.setattr(folders, "_IN_CHECKOUT", True)
    assert rrr_sym.load(tmp_path / "generated" / "rrr", backend="casadi").n == 3  # fresh: loads
    with open(tmp_path / "derive" / "lagrange.py", "a") as fh:
        fh.write("# a change\n")
    with pytest.raises(rrr_sym.ModelFolderError, match=r"stale, derive/robots/rrr.toml, derive/ or rrr_sym/_core/ changed.*make derive"):
        rrr_sym.load(tmp_path / "generated" / "rrr")
