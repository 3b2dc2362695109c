"""Puma 560 against the Robotics Toolbox's published values at the nominal pose qn.

The reference numbers are those printed in the Robotics Toolbox for Python's
own test suite (``tests/test_SerialLink.py``: ``test_rne``, ``test_gravload``,
``test_inertia``, ``test_coriolis``, ``test_itorque``, ``test_accel``), which
come from Corke's MATLAB toolbox; they include motor inertia and friction.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from references import GENERATED, evaluate, load_casadi

QN = np.array([0, np.pi / 4, np.pi, 0, np.pi / 4, 0])
Z, O = np.zeros(6), np.ones(6)


@pytest.fixture(scope="module")
def puma():
    manifest = json.loads((GENERATED / "puma560" / "manifest.json").read_text())
    p = np.array([x["default"] for x in manifest["parameters"]])
    names = ("mass_matrix", "coriolis_matrix", "gravity", "inverse_dynamics", "forward_dynamics")
    return p, {k: load_casadi("puma560", k) for k in names}


def test_rne(puma):
    p, f = puma
    ID = f["inverse_dynamics"]
    np.testing.assert_array_almost_equal(evaluate(ID, QN, Z, Z, p), [-0.0000, 31.6399, 6.0351, 0.0000, 0.0283, 0],
                                         decimal=4)
    np.testing.assert_array_almost_equal(evaluate(ID, QN, O, Z, p),
                                         [29.1421, 56.5044, 16.3528, 1.2645, 1.1239, 0.5196], decimal=4)
    np.testing.assert_array_almost_equal(evaluate(ID, QN, O, O, p),
                                         [32.4952, 60.8670, 17.7436, 1.4545, 1.2991, 0.7138], decimal=4)


def test_gravload(puma):
    p, f = puma
    np.testing.assert_array_almost_equal(evaluate(f["gravity"], QN, p), [-0.0000, 31.6399, 6.0351, 0.0000, 0.0283, 0],
                                         decimal=4)


def test_inertia(puma):
    p, f = puma
    Ir = [
        [3.6594, -0.4044, 0.1006, -0.0025, 0.0000, -0.0000],
        [-0.4044, 4.4137, 0.3509, 0.0000, 0.0024, 0.0000],
        [0.1006, 0.3509, 0.9378, 0.0000, 0.0015, 0.0000],
        [-0.0025, 0.0000, 0.0000, 0.1925, 0.0000, 0.0000],
        [0.0000, 0.0024, 0.0015, 0.0000, 0.1713, 0.0000],
        [-0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.1941],
    ]
    np.testing.assert_array_almost_equal(evaluate(f["mass_matrix"], QN, p), Ir, decimal=4)


def test_coriolis(puma):
    p, f = puma
    Cr = [
        [-0.1735, -2.0494, -0.1178, -0.0002, -0.0045, 0.0001],
        [0.6274, 1.1572, 1.9287, -0.0015, -0.0003, -0.0000],
        [-0.3608, -0.7734, -0.0018, -0.0009, -0.0064, -0.0000],
        [0.0011, 0.0005, -0.0001, 0.0002, 0.0002, -0.0001],
        [-0.0002, 0.0028, 0.0046, -0.0002, -0.0000, -0.0000],
        [0.0001, 0.0000, 0.0000, 0.0000, 0.0000, 0],
    ]
    np.testing.assert_array_almost_equal(evaluate(f["coriolis_matrix"], QN, [1, 2, 3, 1, 2, 3], p), Cr, decimal=4)


def test_itorque(puma):
    p, f = puma
    np.testing.assert_array_almost_equal(evaluate(f["mass_matrix"], QN, p) @ [1, 2, 3, 1, 2, 3],
                                         [3.1500, 9.4805, 3.6189, 0.1901, 0.3519, 0.5823], decimal=4)


def test_accel(puma):
    p, f = puma
    qd = [0.1, 0.2, 0.8, 0.2, 0.5, 1.0]
    torque = [1.0, 3.2, 1.8, 0.1, 0.7, 4.6]
    np.testing.assert_array_almost_equal(evaluate(f["forward_dynamics"], QN, qd, torque, p),
                                         [-7.4102, -9.8432, -10.9694, -4.4314, -0.9881, 21.0228], decimal=4)
