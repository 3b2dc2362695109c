"""The position figure draws the joint position limits the data comes near, and leaves out the far ones."""
from __future__ import annotations

import warnings

import matplotlib
import numpy as np
import pytest

import rrr_sym
from rrr_sym.simulate import PositionLimitWarning, simulate
from rrr_sym.trajectory import Quintic

matplotlib.use("Agg")
DEG = np.pi / 180


def limit_lines(ax) -> list:
    """The horizontal dashed lines of an axis: their (constant) y values."""
    out = []
    for line in ax.lines:
        y = np.unique(np.asarray(line.get_ydata(), dtype=float))
        if line.get_linestyle() == "--" and y.size == 1:
            out.append(float(y[0]))
    return out


@pytest.fixture(scope="module")
def issue_result():
    model = rrr_sym.load("scara")
    move = Quintic([0.0, 30 * DEG, 0.15, 0.0], [60 * DEG, -30 * DEG, 0.2, 90 * DEG], duration=3.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PositionLimitWarning)
        return model, simulate(model, move, duration=4.0, plant=model.with_params(payload=2.0))


def test_the_limit_the_joint_crosses_is_drawn_and_the_far_ones_are_not(issue_result):
    import matplotlib.pyplot as plt

    model, result = issue_result
    fig = result.plot("position", model=model)
    axes = fig.axes[:4]
    # joint 3 (m): 0.15 -> 0.238 m crosses its upper limit 0.2 m; its lower one (0 m) is 1.7 spans away
    assert limit_lines(axes[2]) == [0.2]
    low, high = axes[2].get_ylim()
    assert low < 0.2 < high and low > 0.1   # the axis is not stretched to the far limit
    # joints 1, 2 (0..60 deg, 30..-30 deg) are far from +-143 deg; joint 4's +-180 deg too
    for j in (0, 1, 3):
        assert limit_lines(axes[j]) == []
    plt.close(fig)


def test_limits_in_the_shown_units_of_a_revolute_joint_near_its_limit():
    import matplotlib.pyplot as plt

    model = rrr_sym.load("scara")
    move = Quintic([2.0, 0.0, 0.1, 0.0], [2.45, 0.0, 0.1, 0.0], duration=1.0)   # joint 1 limits +-2.5 rad
    result = simulate(model, move, duration=1.2)
    fig = result.plot("position", model=model, units="deg")
    assert limit_lines(fig.axes[0]) == [pytest.approx(2.5 / DEG)]
    fig = result.plot("position", model=model, units="rad")
    assert limit_lines(fig.axes[0]) == [pytest.approx(2.5)]
    plt.close("all")
