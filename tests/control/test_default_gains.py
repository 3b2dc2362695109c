"""`default_gains`: the design's closed forms, and the library's refusal of unstable defaults with gains that run."""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from rrr_sym import simulate as sim
from rrr_sym.control import StabilityWarning, default_gains
from rrr_sym.trajectory import Quintic


@pytest.fixture(scope="module")
def scara_move():
    return Quintic([0.0, 0.5, 0.05, 0.0], [0.6, -0.5, 0.15, 1.5], duration=1.0)


def test_the_scara_quill_gets_the_design_of_its_carried_mass(scara, scara_move):
    # the quill (joint 3, prismatic, vertical) carries links 3 and 4, 1.0 + 0.3 kg, whatever the other joints do
    m3 = 1.3
    pdg = default_gains("pdg", scara, scara_move)
    assert pdg.Kp[2] == pytest.approx(40.0**2 * m3, rel=1e-9) and pdg.Kd[2] == pytest.approx(2 * 40.0 * m3, rel=1e-9)
    pid = default_gains("pid", scara, scara_move)
    assert pid.Ki[2] == pytest.approx(0.2 * 40.0**3 * m3, rel=1e-9)
    adaptive = default_gains("adaptive", scara, scara_move)
    assert adaptive.Kd[2] == pytest.approx(20.0 * m3, rel=1e-9) and adaptive.Kp[2] / adaptive.Kd[2] == \
        pytest.approx(20.0)
    ctc = default_gains("ctc", scara, scara_move)
    assert ctc.Kp.tolist() == [400.0] * 4 and ctc.Kd.tolist() == [40.0] * 4 and not ctc.Ki.any()


def test_the_library_refuses_unstable_defaults_with_gains_that_run(scara, scara_move):
    with pytest.raises(ValueError, match=r"^Kp, Kd: the default gains of pdg for scara \(Kp=\[.*make the sampled "
                                         r"loop unstable here: joint 1: .*; give Kp=\[") as info:
        sim.simulate(scara, scara_move, "pdg", control_rate=25.0, duration=1.5, dt=1e-3)
    found = re.search(r"give Kp=(\[[^]]*\]), Kd=(\[[^]]*\])", str(info.value))
    Kp, Kd = (np.array(eval(text)) for text in found.groups())  # noqa: S307 - the message's own lists
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        result = sim.simulate(scara, scara_move, "pdg", Kp=Kp, Kd=Kd, control_rate=25.0, duration=1.5, dt=1e-3)
    assert np.isnan(result.chattering_onset).all()


@pytest.mark.parametrize("controller", ["pdg", "pid", "smc", "adaptive"])
def test_the_library_defaults_of_every_controller_track_on_the_scara(scara, scara_move, controller):
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        result = sim.simulate(scara, scara_move, controller, duration=2.0)
    assert np.abs(result.q[-1] - scara_move.qf).max() < 5e-3 and np.isnan(result.chattering_onset).all()
