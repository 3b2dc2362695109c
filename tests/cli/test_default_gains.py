"""Default gains come from the robot: they run and track on every bundled arm, or are refused with gains that do."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from rrr_sym.cli.simulate import main
from rrr_sym.control import CONTROLLERS, StabilityWarning
from rrr_sym.simulate import SimulationResult

#: A stability warning fails the test (a default that runs must be stable); `pytest.warns` still sees one.
pytestmark = pytest.mark.filterwarnings("error::rrr_sym.control.StabilityWarning")

#: The robot's default move (3 s), held for 0.5 s.
SHORT = ["--duration", "3.5", "--quiet"]

#: The largest final error (rad or m) of a run that tracks: the move's end is held for 0.5 s (the Panda's friction
#: leaves PD + gravity 0.02 rad off on joint 1).
TRACKS = 5e-2


def final_gap(out) -> np.ndarray:
    """|q at the end of the run - the reference's final point|, per joint (SI), from the written files."""
    q = SimulationResult.from_npz(out / "results.npz").q[-1]
    qf = np.asarray(json.loads((out / "summary.json").read_text())["trajectory"]["qf"], dtype=float)
    return np.abs(q - qf)


def suggested_flags(message: str) -> list:
    """The ``--kp ... --kd ... [--ki ...]`` a refusal gives, as argv."""
    found = re.search(r"give ((?:--k[pdi](?: [0-9][0-9.e+-]*)+ ?)+)", message)
    assert found, message
    return found.group(1).split()


def runs_stably(out) -> bool:
    """The written run never chattered (summary.json: chattering_onset null on every joint)."""
    metrics = json.loads((out / "summary.json").read_text())["metrics"]
    return metrics["chattering_checked"] and all(v is None for v in metrics["chattering_onset"])


def run(argv, tmp_path, capsys, name):
    out = tmp_path / name
    code = main(argv + ["--out", str(out)])
    return code, out, capsys.readouterr()


def test_scara_adaptive_defaults_track(tmp_path, capsys):
    # issue 24: the seed arm's 80/4 ran on the scara's light wrist, ended 9.24 rad off and exited 0
    code, out, printed = run(["--robot", "scara", "--controller", "adaptive"] + SHORT, tmp_path, capsys, "a")
    assert code == 0 and runs_stably(out)
    assert final_gap(out).max() < TRACKS


def test_unstable_defaults_are_refused_with_gains_that_run(tmp_path, capsys):
    # at 25 Hz the default design of PD + gravity (40 rad/s) is beyond the sampled loop's bound
    argv = ["--robot", "scara", "--controller", "pdg", "--control-rate", "25"] + SHORT
    code, out, printed = run(argv, tmp_path, capsys, "refused")
    assert code == 2 and not out.exists() and printed.out == ""
    lines = printed.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --kp (default) / --kd (default): the default gains of "
                                                   "pdg (PD + gravity) for scara"), lines
    assert "unstable" in lines[0]
    flags = suggested_flags(lines[0])
    code, out, printed = run(argv + flags, tmp_path, capsys, "suggested")
    # stable at 25 Hz means slow: no chattering, no warning, the error of the end shrinking over the hold
    assert code == 0 and runs_stably(out)
    longer = argv[:argv.index("--duration") + 1] + ["6"] + argv[argv.index("--duration") + 2:]
    code, held, _ = run(longer + flags, tmp_path, capsys, "held")
    assert code == 0 and runs_stably(held) and final_gap(held).max() < 0.5 * final_gap(out).max()


def test_unstable_gains_the_user_chose_still_run_with_a_warning(tmp_path, capsys):
    with pytest.warns(StabilityWarning, match="^joint 4: Kd = 8 at 1000 Hz is beyond"):
        code, _, _ = run(["--robot", "scara", "--controller", "pdg", "--kp", "100", "--kd", "8"] + SHORT,
                         tmp_path, capsys, "chosen")
    assert code == 0


def test_a_default_gain_beside_a_chosen_one_is_checked_too(tmp_path, capsys):
    # the user's Kp (stable with a slower Kd), the robot's Kd: unstable at 25 Hz, refused naming the default and
    # giving only the Kd, which runs stably beside the user's Kp
    kp = ["--kp", "15.77", "1.705", "55.83", "0.01283"]
    argv = ["--robot", "scara", "--controller", "pdg", "--control-rate", "25"] + kp + SHORT
    code, _, printed = run(argv, tmp_path, capsys, "mixed")
    assert code == 2 and printed.err.startswith("error: --kd (default): the default gains of pdg (PD + gravity)")
    given = suggested_flags(printed.err)
    assert given[0] == "--kd" and "--kp" not in given, printed.err
    code, out, printed = run(argv + given, tmp_path, capsys, "suggested")
    assert code == 0 and runs_stably(out) and "warning" not in printed.err, printed.err


def test_a_chosen_gain_that_no_default_beside_it_makes_stable_warns(tmp_path, capsys):
    # Ki = 2000 breaks Ki < Kp Kd g in continuous time (the payload makes g small): no slower default Kp, Kd
    # beside it is stable, so the user's Ki is what makes the loop unstable, and the run warns as for chosen gains
    with pytest.warns(StabilityWarning, match="^joint 3: Ki = 2000 at 1000 Hz makes the loop unstable"):
        code, _, printed = run(["--payload", "3", "--ki", "2000", "--duration", "2", "--quiet"], tmp_path, capsys,
                               "integral")
    assert code == 0, printed.err


@pytest.mark.slow
@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("robot", ["rrr", "planar2r", "scara", "puma560", "panda"])
def test_every_robot_and_controller_runs_and_tracks_with_its_defaults(tmp_path, capsys, robot, controller):
    if (robot, controller) == ("puma560", "smc"):
        # joints 1, 2 and 5 chatter from 0.1 s, as with the seed arm's 80/4: the default boundary layer, not the
        # gains (the sampled-loop check passes)
        pytest.xfail("smc on the Puma chatters with its default boundary layer (open)")
    code, out, printed = run(["--robot", robot, "--controller", controller] + SHORT, tmp_path, capsys, "run")
    if code == 2:  # refused: the gains it gives run stably
        code, out, printed = run(["--robot", robot, "--controller", controller] + SHORT
                                 + suggested_flags(printed.err), tmp_path, capsys, "suggested")
        assert code == 0 and runs_stably(out), printed.err
        return
    assert code == 0 and runs_stably(out), printed.err
    assert final_gap(out).max() < TRACKS


def test_adaptive_defaults_whose_error_and_rate_loop_is_unstable_sampled_are_refused(tmp_path, capsys):
    # at 25 Hz on the scara's 1 s move each bound holds alone (Ts eig(M^-1 Kd) < 2, Lambda Ts < 2), but the loop of
    # the error and its rate, both held over Ts, is not: refused, and the gains given run without chattering
    argv = ["--robot", "scara", "--controller", "adaptive", "--move-time", "1", "--control-rate", "25",
            "--duration", "2", "--quiet"]
    code, _, printed = run(argv, tmp_path, capsys, "refused")
    assert code == 2 and "the sampled loop of the error and its rate" in printed.err, printed.err
    code, out, printed = run(argv + suggested_flags(printed.err), tmp_path, capsys, "suggested")
    assert code == 0 and runs_stably(out), printed.err


def test_chosen_adaptive_gains_beyond_the_sampled_error_and_rate_loop_warn_and_do_not_track(tmp_path, capsys):
    # the defaults' gains, given by the user: the run warns, and it does not track (the warning is not spurious)
    flags = ["--kp", "125.9", "13.3", "520", "0.1194", "--kd", "6.294", "0.6649", "26", "0.005971"]
    argv = ["--robot", "scara", "--controller", "adaptive", "--move-time", "1", "--control-rate", "25",
            "--duration", "2", "--quiet"] + flags
    with pytest.warns(StabilityWarning, match="the sampled loop of the error and its rate"):
        code, out, printed = run(argv, tmp_path, capsys, "chosen")
    assert code != 0 or not runs_stably(out) or final_gap(out).max() > TRACKS, printed.err
