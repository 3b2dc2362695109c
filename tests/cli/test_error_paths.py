"""The remaining error paths of the runtime, simulation and plots: each message names what was wrong."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

import rrr_sym
from references import GENERATED
from rrr_sym import plots
from rrr_sym.control import Gains, control_law, scaled_inertia
from rrr_sym.simulate import ClosedLoop, simulate
from rrr_sym.trajectory import Quintic


@pytest.fixture(scope="module")
def model(rrr):
    """The session's seed arm (tests/conftest.py), under the name these tests give it."""
    return rrr


@pytest.fixture(scope="module")
def move():
    return Quintic([0.0, 0.3, -0.6], [0.5, 0.6, -0.3], 0.2)


@pytest.fixture(scope="module")
def loop(model, move):
    return ClosedLoop(model, model, move, "ctc", duration=0.3)


def test_closed_loop_arguments(model, move):
    with pytest.raises(ValueError, match="fold must be True, False or 'controller'"):
        ClosedLoop(model, model, move, fold="plant")
    with pytest.raises(ValueError, match="controller_model: expected a model of the plant's robot 'rrr' "
                                         r"\(3 joints\), got 'planar2r' \(2 joints\)"):
        ClosedLoop(model, rrr_sym.load("planar2r"), move)
    with pytest.raises(ValueError, match="duration: 0.0001 s is shorter than one controller period"):
        ClosedLoop(model, model, move, duration=1e-4)


def test_run_arguments(loop):
    gains = Gains.for_joints(3, 100.0, 20.0)
    with pytest.raises(ValueError, match="p_plant was given, but this loop has those parameters folded in"):
        loop.run(gains, p_plant=np.zeros(49))
    with pytest.raises(ValueError, match="run_many needs a loop built with fold=False or 'controller'"):
        loop.run_many(gains, np.zeros((2, 49)))
    with pytest.raises(ValueError, match=r"q0: expected 3 numbers, got 2 values"):
        loop.run(gains, q0=[0.0, 1.0])
    with pytest.raises(ValueError, match=r"noise: expected shape \(301, 6\) \(a row per controller sample, q then "
                                         r"qd\), got shape \(10, 6\)"):
        loop.run(gains, noise=np.zeros((10, 6)))


def test_simulate_arguments(model, move):
    with pytest.raises(ValueError, match=r"noise_std\[0\]: expected a value >= 0, got -1"):
        simulate(model, move, noise_std=(-1.0, 0.0), duration=0.3)
    with pytest.raises(ValueError, match="backend: expected one of compiled, casadi, python, got 'gpu'"):
        simulate(model, move, backend="gpu", duration=0.3)
    with pytest.raises(ValueError, match="integrator: expected one of rk4, adaptive, got 'euler'"):
        simulate(model, move, integrator="euler", duration=0.3)


def test_controller_arguments(model):
    with pytest.raises(ValueError, match="scaled_inertia: factor: expected a value > 0, got 0"):
        scaled_inertia(model, 0.0)
    with pytest.raises(ValueError, match=r"Gains: Kd: expected 3 numbers \(or one for all\), got 2 values"):
        Gains(np.ones(3), np.ones(2))
    with pytest.raises(ValueError, match="unknown controller 'lqr'"):
        control_law("lqr", {}, None, None, (None, None, None), None, (None, None, None))


def test_plot_errors(model, move):
    result = simulate(model, move, duration=0.05, backend="python")
    with pytest.raises(ValueError, match="unknown figure 'speed'"):
        plots.figure("speed", result, model)
    with pytest.raises(ValueError, match="the path3d figure needs the model"):
        plots.figure("path3d", result)


def test_model_folder_errors(tmp_path, model):
    with pytest.raises(ValueError, match="unknown parameter 'm9'"):
        model.param("m9")
    folder = tmp_path / "rrr"
    shutil.copytree(GENERATED / "rrr", folder)
    (folder / "casadi" / "gravity.casadi").unlink()
    with pytest.raises(rrr_sym.ModelFolderError, match=r"casadi/gravity.casadi is missing.*make derive"):
        rrr_sym.load(folder)
    (folder / "manifest.json").write_text("{ not json")
    with pytest.raises(rrr_sym.ModelFolderError, match="cannot read manifest.json"):
        rrr_sym.load(folder)


def test_failing_compiler_message(tmp_path, monkeypatch):
    script = tmp_path / "cc"
    script.write_text("#!/bin/sh\necho 'cc: fatal error: out of luck' >&2\nexit 1\n")
    script.chmod(0o755)
    monkeypatch.setenv("CC", str(script))
    monkeypatch.setenv("RRR_SYM_CACHE", str(tmp_path / "cache"))
    with pytest.raises(rrr_sym.CompileError, match="compiling rrr failed: cc: fatal error: out of luck"):
        rrr_sym.load("rrr", backend="compiled")
    assert not [p for p in (tmp_path / "cache").iterdir() if p.suffix in (".so", ".tmp")]
