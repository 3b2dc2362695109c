"""Figures (`rrr_sym.plots`) and the result's file round trip, checked against what they must show.

The references are independent of the drawing code: the units come from the
robot's joint types (a table written here), the values on the axes from
NumPy's ``degrees`` of the result's arrays, planarity from points built in a
known plane, equal 3D scales from the axis limits, and the round trip from
the arrays and metrics of the result written.
"""
from __future__ import annotations

import json
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from rrr_sym import plots  # noqa: E402
from rrr_sym.simulate import SimulationResult, simulate  # noqa: E402
from rrr_sym.trajectory import Quintic  # noqa: E402
from rrr_sym.model.units import JointUnits  # noqa: E402

#: What each joint type is shown in, with angles in degrees: position, velocity, effort.
SHOWN = {"revolute": ("deg", "deg/s", "N m"), "prismatic": ("m", "m/s", "N")}

#: A short move per robot, (start, end) in rad or m.
MOVES = {
    "rrr": ([0.0, 0.35, -0.7], [0.9, 1.0, -0.5]),
    "planar2r": ([0.0, 0.5], [1.0, -0.35]),
    "scara": ([0.0, 0.5, 0.05, 0.0], [1.0, -0.5, 0.15, 1.5]),
    "puma560": ([0.1, -0.5, 0.35, 0.2, 0.5, 0.1], [0.9, -0.2, 0.75, 0.5, -0.3, 0.8]),   # joint 3 up to 0.785
}


@pytest.fixture(scope="module")
def runs(rrr, planar2r, scara, puma560):
    """A short CTC run of every bundled robot (the Python loop at 200 Hz: no compiling)."""
    out = {}
    for model in (rrr, planar2r, scara, puma560):
        q0, qf = MOVES[model.name]
        out[model.name] = (model, simulate(model, Quintic(q0, qf, duration=0.5), "ctc", duration=0.6,
                                           control_rate=200.0, backend="python"))
    return out


@pytest.fixture(scope="module")
def saturated(rrr):
    """PD + G from an offset start with high gains: the demand exceeds the limits at first."""
    q0, qf = MOVES["rrr"]
    return simulate(rrr, Quintic(q0, qf, duration=0.5), "pdg", Kp=2000.0, Kd=60.0, duration=0.4,
                    control_rate=200.0, backend="python", q0=np.array(q0) + 0.3)


def legend_texts(ax) -> list:
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend else []


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


@pytest.mark.parametrize("robot", list(MOVES))
def test_every_figure_labels_each_joint_in_its_unit(runs, robot):
    model, result = runs[robot]
    types = [j["type"] for j in model.manifest["joints"]]
    figures = result.plot(model=model)
    assert sorted(figures) == sorted(plots.FIGURES)
    for name, k in (("position", 0), ("velocity", 1), ("torque", 2), ("error", 0)):
        axes = figures[name].axes
        assert [ax.get_ylabel() for ax in axes] == [f"joint {j + 1} ({SHOWN[t][k]})" for j, t in enumerate(types)]
    # the values drawn are the result's, in degrees for revolute joints and metres for prismatic ones
    scale = np.array([180.0 / np.pi if t == "revolute" else 1.0 for t in types])
    for j, ax in enumerate(figures["position"].axes):
        actual = ax.get_lines()[1].get_ydata()
        np.testing.assert_allclose(actual, result.q[:, j] * scale[j], rtol=1e-12)
        np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), result.q_des[:, j] * scale[j], rtol=1e-12)
    title = figures["torque"]._suptitle.get_text()
    assert title == ("Joint torque and force" if "prismatic" in types else "Joint torque") + " — ctc (computed torque)"


def test_radians_on_request_and_bad_units(runs):
    model, result = runs["scara"]
    fig = plots.figure("position", result, model, units="rad")
    assert [ax.get_ylabel() for ax in fig.axes] == ["joint 1 (rad)", "joint 2 (rad)", "joint 3 (m)", "joint 4 (rad)"]
    np.testing.assert_allclose(fig.axes[0].get_lines()[1].get_ydata(), result.q[:, 0])
    with pytest.raises(ValueError, match="units: expected one of deg, rad, got 'grad'"):
        plots.figure("position", result, model, units="grad")
    with pytest.raises(ValueError, match="units: expected JointUnits for the result's 4 joints, got one for 3"):
        plots.figure("position", result, model, units=JointUnits(("revolute",) * 3))
    with pytest.raises(ValueError, match="model: expected a model of the result's 4 joints"):
        plots.figure("position", result, runs["rrr"][0])


def test_torque_axes_fit_the_data_and_say_where_the_limits_are(runs, saturated):
    model, result = runs["rrr"]
    fig = plots.figure("torque", result, model)
    for j, ax in enumerate(fig.axes):
        lo, hi = ax.get_ylim()
        data = result.tau[:, j]
        assert lo <= data.min() and data.max() <= hi
        peak = np.abs(data).max()
        if result.tau_max[j] > plots.LIMIT_REACH * peak:  # far: noted, not drawn, and the axis stays on the data
            assert hi - lo < 10 * max(np.ptp(data), 0.1 * peak)
            assert hi - lo < result.tau_max[j]
            assert f"limit ±{result.tau_max[j]:.3g} N m, off scale" in legend_texts(ax)
    # the seed arm's joint 1 barely moves under CTC: its limit is far off
    assert "limit ±10 N m, off scale" in legend_texts(fig.axes[0])
    fig = plots.figure("torque", saturated, model)
    assert fig._suptitle.get_text() == "Joint torque — pdg (PD + gravity compensation)"
    for j, ax in enumerate(fig.axes):
        over = np.abs(saturated.tau_demand[:, j]) > saturated.tau_max[j]
        texts = legend_texts(ax)
        assert ("demanded" in texts) == bool(over.any())
        if over.any():  # saturated: the limits are within reach and drawn, inside the axis
            assert "limit" in texts
            lo, hi = ax.get_ylim()
            assert lo < -saturated.tau_max[j] and saturated.tau_max[j] < hi
    assert any("demanded" in legend_texts(ax) for ax in fig.axes)


@pytest.mark.parametrize("robot", ["rrr", "scara", "puma560"])
def test_path_figure_has_equal_3d_scales_and_two_views(runs, robot):
    model, result = runs[robot]
    fig = plots.figure("path3d", result, model)
    three = [ax for ax in fig.axes if ax.name == "3d"]
    assert len(three) == 1
    ax = three[0]
    spans = [np.ptp(lim) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    np.testing.assert_allclose(spans, spans[0], rtol=1e-9)
    tool = model.tool_pose(result.q)[:, :3, 3]
    for k, lim in enumerate((ax.get_xlim(), ax.get_ylim(), ax.get_zlim())):
        assert lim[0] <= tool[:, k].min() and tool[:, k].max() <= lim[1]
    flat = [a for a in fig.axes if a.name != "3d"]
    assert [(a.get_xlabel(), a.get_ylabel()) for a in flat] == [("x (m)", "y (m)"), ("x (m)", "z (m)")]


def test_a_planar_arm_is_drawn_in_its_plane(runs):
    model, result = runs["planar2r"]
    fig = plots.figure("path3d", result, model)
    assert [ax.name for ax in fig.axes] == ["rectilinear"]
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "y (m)")
    tool = model.tool_pose(result.q)[:, :3, 3]
    np.testing.assert_allclose(ax.get_lines()[1].get_xydata(), tool[:, :2], atol=1e-12)


def test_motion_plane_against_points_in_known_planes():
    rng = np.random.default_rng(7)
    uv = rng.uniform(-1, 1, (40, 2))
    # a plane of constant z, away from the origin: the base frame's x and y
    pts = np.column_stack([uv, np.full(40, 0.3)])
    origin, u, v, names = plots.motion_plane(pts)
    assert names == ("x", "y")
    np.testing.assert_allclose(np.column_stack([pts @ u, pts @ v]), uv)
    # a tilted plane: in-plane coordinates that keep every distance
    a, b = np.array([1.0, 2.0, 2.0]) / 3, np.array([2.0, -2.0, 1.0]) / 3
    tilted = np.array([0.1, 0.2, 0.4]) + uv[:, :1] * a + uv[:, 1:] * b
    origin, u, v, names = plots.motion_plane(tilted)
    assert names == ("u", "v")
    flat = np.column_stack([(tilted - origin) @ u, (tilted - origin) @ v])
    i, j = np.triu_indices(40, 1)
    np.testing.assert_allclose(np.linalg.norm(flat[i] - flat[j], axis=1),
                               np.linalg.norm(tilted[i] - tilted[j], axis=1), rtol=1e-9)
    # the same plane, 1 mm off it at one point over a 1 m motion: not planar
    bent = tilted.copy()
    bent[5] += 1e-3 * np.cross(a, b)
    assert plots.motion_plane(bent) is None
    assert plots.motion_plane(rng.uniform(-1, 1, (30, 3))) is None


def test_the_gif_of_a_planar_arm(tmp_path, runs):
    from PIL import Image

    model, result = runs["planar2r"]
    path = plots.animate(result, model, tmp_path / "arm.gif", fps=20)
    with Image.open(path) as gif:
        frames = gif.n_frames
        first = np.asarray(gif.convert("RGB")).copy()
        gif.seek(frames - 1)
        last = np.asarray(gif.convert("RGB")).copy()
    # 0.6 s at 200 Hz thinned to 20 frames per second: every 10th sample, and the last
    assert frames == len(range(0, len(result.t), 10)) + (0 if (len(result.t) - 1) % 10 == 0 else 1)
    assert (first != last).any()


def same_result(a: SimulationResult, b: SimulationResult) -> None:
    for key in SimulationResult.NPZ_KEYS + ("tau_max", "tau_feedforward"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    assert a.settling_tolerance == b.settling_tolerance
    assert a.run_info() == json.loads(json.dumps(b.run_info()))
    assert a.metrics() == b.metrics()


def test_from_npz_rebuilds_the_result(tmp_path, runs, rrr):
    model, result = runs["scara"]
    back = SimulationResult.from_npz(result.to_npz(tmp_path / "a.npz"))
    same_result(back, result)
    assert back.accumulated.keys() == result.accumulated.keys()
    # rows thinned: the metrics come from the accumulated sums, which must survive the trip
    q0, qf = MOVES["rrr"]
    thinned = simulate(rrr, Quintic(q0, qf, duration=0.5), "pdg", Kp=300.0, Kd=30.0, duration=0.6,
                       control_rate=200.0, backend="python", record_every=7)
    back = SimulationResult.from_npz(thinned.to_npz(tmp_path / "b.npz"))
    same_result(back, thinned)
    assert back.rms_error.tolist() == thinned.rms_error.tolist()
    # a result built by hand, without feedforward or accumulated metrics
    bare = SimulationResult(*(getattr(result, k) for k in ("t", "q", "qd", "qdd", "tau", "tau_demand", "q_des",
                                                             "qd_des", "qdd_des", "tau_max")))
    back = SimulationResult.from_npz(bare.to_npz(tmp_path / "c.npz"))
    assert back.tau_feedforward is None and back.accumulated is None and back.run_info() == {}
    assert back.metrics() == bare.metrics()


def test_from_npz_refuses_what_it_did_not_write(tmp_path, runs):
    _, result = runs["rrr"]
    with pytest.raises(ValueError, match=r"nothing\.npz: no such file"):
        SimulationResult.from_npz(tmp_path / "nothing.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(ValueError, match=r"text\.npz: not a NumPy \.npz file"):
        SimulationResult.from_npz(tmp_path / "text.npz")
    np.savez(tmp_path / "old.npz", t=result.t, q=result.q)  # the arrays alone, as earlier versions wrote
    with pytest.raises(ValueError, match=r"old\.npz: not a simulation result written by SimulationResult\.to_npz"):
        SimulationResult.from_npz(tmp_path / "old.npz")
    path = result.to_npz(tmp_path / "cut.npz")
    with np.load(path) as data:
        kept = {k: data[k] for k in data.files if k not in ("qd", "tau_max")}
    np.savez(path, **kept)
    with pytest.raises(ValueError, match=r"cut\.npz: the result is incomplete: no qd, tau_max"):
        SimulationResult.from_npz(path)


def test_compare_overlays_runs_of_one_robot(runs, saturated):
    model, result = runs["rrr"]
    figures = plots.compare([result, saturated], ["ctc", "pdg"], model=model)
    assert sorted(figures) == sorted(plots.COMPARISONS)
    for key, fig in figures.items():
        assert len(fig.axes) == 3
        for ax in fig.axes:
            assert {"ctc", "pdg"} <= set(legend_texts(ax))
    for j, ax in enumerate(figures["error"].axes):
        ctc, pdg = (line for line in ax.get_lines() if line.get_label() in ("ctc", "pdg"))
        np.testing.assert_allclose(ctc.get_ydata(), np.degrees(result.error[:, j]))
        np.testing.assert_allclose(pdg.get_ydata(), np.degrees(saturated.error[:, j]))
        lo, hi = ax.get_ylim()
        both = np.degrees(np.concatenate([result.error[:, j], saturated.error[:, j]]))
        assert lo <= both.min() and both.max() <= hi
    with pytest.raises(ValueError, match=r"results\[1\] \(planar\): expected a run of the same robot as rrr"):
        plots.compare([result, runs["planar2r"][1]], ["rrr", "planar"])
    with pytest.raises(ValueError, match="labels: expected 2 labels"):
        plots.compare([result, saturated], ["one"])


def test_compare_table_against_the_metrics_by_hand(runs, saturated):
    _, result = runs["rrr"]
    table = plots.compare_table([result, saturated], ["ctc", "pdg"])
    lines = table.splitlines()
    assert lines[0].split() == ["ctc", "pdg"]
    row = next(line for line in lines if line.startswith("max error, joint 3 (deg)"))
    by_hand = [np.degrees(np.abs(r.q_des - r.q)[:, 2].max()) for r in (result, saturated)]
    np.testing.assert_allclose([float(x) for x in row.split()[-2:]], by_hand, rtol=1e-3)
    row = next(line for line in lines if line.startswith("peak |tau|, joint 2 (N m)"))
    np.testing.assert_allclose([float(x) for x in row.split()[-2:]],
                               [np.abs(r.tau[:, 1]).max() for r in (result, saturated)], rtol=1e-3)
    data = plots.compare_metrics([result, saturated], ["ctc", "pdg"], units="rad")
    assert data["units"]["max_error"] == ["rad"] * 3
    np.testing.assert_allclose(data["runs"][1]["max_error"], np.abs(saturated.error).max(axis=0))


def test_tune_figures_overlay_before_and_after(tmp_path, runs, saturated):
    _, result = runs["rrr"]
    tuned = SimpleNamespace(scenarios=[SimpleNamespace(name="nominal"), SimpleNamespace(name="payload 0.5 kg")],
                            before=[saturated, saturated], after=[result, result], cost_history=[1.0, 0.3, 0.1])
    figures = []
    original = plt.Figure.savefig

    def keep(fig, *args, **kw):
        figures.append(fig)
        return original(fig, *args, **kw)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plt.Figure, "savefig", keep)
        names = plots.tune_figures(tuned, tmp_path)
    assert names == ["tune_error.png", "tune_torque.png", "tune_cost.png"]
    assert all((tmp_path / name).stat().st_size > 0 for name in names)
    error, torque, _ = figures
    for fig in (error, torque):
        axes = np.array(fig.axes).reshape(2, 3)
        for j in range(3):  # every column shares one y-scale, so the scenarios compare at a glance
            assert axes[0, j].get_ylim() == axes[1, j].get_ylim()
            styles = {line.get_label(): line.get_linestyle() for line in axes[0, j].get_lines()}
            assert styles["initial"] == "--" and styles["tuned"] == "-"
    axes = np.array(torque.axes).reshape(2, 3)
    # the saturated initial run reaches the limits: they are drawn, with a legend entry
    assert "limit" in legend_texts(axes[0, 2])
    assert [ax.get_ylabel() for ax in axes[:, 0]] == ["nominal\n(N m)", "payload 0.5 kg\n(N m)"]


def test_the_velocity_figure_draws_qd_max_or_says_where_it_is(runs):
    for name in ("rrr", "scara"):
        model, result = runs[name]
        fig = plots.figure("velocity", result, model)
        units = JointUnits(model)
        for j, ax in enumerate(fig.axes):
            limit = model.qd_max[j] * units.scale("velocity")[j]
            peak = max(np.abs(units.show("velocity", result.qd)[:, j]).max(),
                       np.abs(units.show("velocity", result.qd_des)[:, j]).max())
            flat = sorted(float(line.get_ydata()[0]) for line in ax.get_lines()[2:] if len(line.get_ydata()))
            if limit <= plots.LIMIT_REACH * peak:
                assert flat == pytest.approx([-limit, limit], rel=1e-12) and "limit" in legend_texts(ax)
                lo, hi = ax.get_ylim()
                assert lo < -limit and limit < hi
            else:
                assert flat == [] and f"limit ±{limit:.3g} {units.label('velocity', j)}, off scale" in legend_texts(ax)
    # without the model there is no limit to draw
    fig = plots.figure("velocity", runs["rrr"][1])
    assert all(len(ax.get_lines()) == 2 and not legend_texts(ax)[2:] for ax in fig.axes)
