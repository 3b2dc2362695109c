"""A study's summary, figure specs and figures (`rrr_sym.sweep.report`, `rrr_sym._study_table`, `rrr_sym.plots.plot_study`).

The run table is built here from a closed form on a grid, so that every
expected number comes from NumPy on the formula, never from the code under
test: max_error_j = payload (1 + model_error) gain(controller) j + |offset| / 10
on a payload × model_error × controller grid with three random offsets per
grid point; a few runs diverged or were invalid.
"""
from __future__ import annotations

import io
import itertools

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import QuadMesh  # noqa: E402
from PIL import Image  # noqa: E402

from rrr_sym import plots  # noqa: E402
from rrr_sym._study_table import check_figures  # noqa: E402
from rrr_sym.sweep.report import summarize, summary_text  # noqa: E402

PAYLOAD = [0.0, 0.5, 1.0, 2.5]            # uneven: the cells' edges are half way between the values
MODEL_ERROR = [-0.1, 0.0, 0.2]
CONTROLLER = ["ctc", "pdg"]
GAIN = {"ctc": 1.0, "pdg": 3.0}
SAMPLES = 3
N = 3                                      # joints
TOLERANCE = 2.0                            # deg, on max_error
UNITS = {"rms_error": "deg", "max_error": "deg", "final_error": "deg", "peak_tau": "N m", "time_over_limit": "s",
         "settling_time": "s"}


def offsets():
    """The random axis' draws, shape (payload, model_error, controller, sample): seeded, general values."""
    return np.random.default_rng(7).normal(0.0, 1.0, (len(PAYLOAD), len(MODEL_ERROR), len(CONTROLLER), SAMPLES))


def formula():
    """max over the joints of max_error_j (joint 3 is the largest): the same 4-D layout as `offsets`."""
    p = np.asarray(PAYLOAD)[:, None, None, None]
    e = np.asarray(MODEL_ERROR)[None, :, None, None]
    g = np.asarray([GAIN[c] for c in CONTROLLER])[None, None, :, None]
    return p * (1 + e) * g * N + np.abs(offsets()) / 10


def failures():
    """status in the 4-D layout: payload 2.5 with pdg diverges at model errors 0 and 0.2; one run is invalid."""
    status = np.full(formula().shape, "ok", dtype=object)
    status[3, 1:, 1, :] = "diverged"
    status[0, 0, 0, 1] = "invalid"
    return status


def divergence_times():
    """A distinct time per diverged run, the earliest at the largest model error and last sample."""
    t = np.full(formula().shape, np.nan)
    t[3, 1:, 1, :] = 2.0 - np.arange(6).reshape(2, 3) * 0.1
    return t


def build_table():
    rows = []
    off = offsets()
    for i, j, k, s in itertools.product(*(range(d) for d in off.shape)):
        rows.append((PAYLOAD[i], MODEL_ERROR[j], CONTROLLER[k], off[i, j, k, s]))
    table = pd.DataFrame(rows, columns=["payload", "model_error", "controller", "offset"])
    table.insert(0, "run", np.arange(len(table), dtype=np.int64))
    status = failures().ravel()
    table["status"] = status
    table["diverged_time"] = divergence_times().ravel()
    table["diverged_joint"] = np.where(status == "diverged", 2.0, np.nan)
    p, e = table["payload"].to_numpy(), table["model_error"].to_numpy()
    g = table["controller"].map(GAIN).to_numpy()
    failed = status != "ok"
    for joint in range(1, N + 1):
        value = p * (1 + e) * g * joint + np.abs(table["offset"].to_numpy()) / 10
        for metric in UNITS:
            scale = {"max_error": 1.0, "rms_error": 0.4, "final_error": 0.01, "peak_tau": 20.0,
                     "time_over_limit": 0.05, "settling_time": 0.3}[metric]
            table[f"{metric}_{joint}"] = np.where(failed, np.nan, scale * value)
    table["energy"] = np.where(failed, np.nan, 10.0 + p * g)
    # one ok run whose joint 2 never settled: its settling time (max over joints) is missing
    table.loc[5, "settling_time_2"] = np.nan
    return table


AXES = [{"name": "payload", "kind": "grid", "unit": "kg", "values": PAYLOAD},
        {"name": "model_error", "kind": "grid", "unit": "", "values": MODEL_ERROR},
        {"name": "controller", "kind": "values", "unit": "", "values": CONTROLLER},
        {"name": "offset", "kind": "random", "unit": "deg", "distribution": "normal",
         "parameters": {"mean": 0.0, "std": 1.0}}]
METRICS = [{"column": f"{m}_{j}", "metric": m, "joint": j, "unit": u} for m, u in UNITS.items()
           for j in range(1, N + 1)] + [{"column": "energy", "metric": "energy", "joint": None, "unit": "J"}]
COLUMNS = [m["column"] for m in METRICS]


def make_meta(figures=None):
    tolerance = {"metric": "max_error", "value": TOLERANCE, "unit": "deg"}
    return {"format": 1, "robot": "rrr", "n": N, "runs": int(np.prod(formula().shape)), "units": "deg",
            "axes": AXES, "samples": SAMPLES, "metrics": METRICS, "tolerance": tolerance,
            "figures": check_figures(figures, AXES, METRICS, N, tolerance=tolerance)}


@pytest.fixture(scope="module")
def table():
    return build_table()


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


# -- summary --------------------------------------------------------------------------------------------


def test_summary_counts_spreads_and_shares_match_the_formula(table):
    summary = summarize(table, make_meta())
    value, status = formula(), failures()
    ok = status == "ok"
    assert summary["runs"] == value.size
    assert summary["status"] == {"ok": int(ok.sum()), "diverged": int((status == "diverged").sum()),
                                 "invalid": int((status == "invalid").sum())}
    stats = summary["metrics"]["max_error"]
    assert stats["unit"] == "deg" and stats["count"] == ok.sum() and stats["missing"] == 0
    for key, q in (("min", 0), ("median", 50), ("p95", 95), ("max", 100)):
        assert stats[key] == pytest.approx(np.percentile(value[ok], q), rel=1e-12)
    assert summary["metrics"]["peak_tau"]["median"] == pytest.approx(20 * np.median(value[ok]), rel=1e-12)
    assert summary["metrics"]["peak_tau"]["unit"] == "N m"
    # energy is one column: 10 + payload gain
    energy = 10 + np.asarray(PAYLOAD)[:, None, None, None] * np.asarray([1.0, 3.0])[None, None, :, None] \
        + 0 * value
    assert summary["metrics"]["energy"]["max"] == pytest.approx(energy[ok].max())
    # the run whose joint 2 never settled is missing from the settling time's spread
    assert summary["metrics"]["settling_time"]["missing"] == 1
    assert summary["metrics"]["settling_time"]["count"] == ok.sum() - 1

    inside = ok & (value <= TOLERANCE)
    tol = summary["tolerance"]
    assert (tol["within"], tol["runs"]) == (inside.sum(), value.size)
    assert tol["share"] == pytest.approx(inside.sum() / value.size)
    for k, name in enumerate(CONTROLLER):
        entry = tol["by_axis"]["controller"][k]
        assert entry["value"] == name
        assert (entry["within"], entry["runs"]) == (inside[:, :, k].sum(), inside[:, :, k].size)
    for i, p in enumerate(PAYLOAD):
        entry = tol["by_axis"]["payload"][i]
        assert entry["value"] == p and entry["share"] == pytest.approx(inside[i].mean())
    assert "offset" not in tol["by_axis"]          # a random axis has no values to count by


def test_worst_runs_list_diverged_first_then_the_largest_and_invalid_runs_apart(table):
    summary = summarize(table, make_meta(), worst=9)
    value, status, times = formula().ravel(), failures().ravel(), divergence_times().ravel()
    diverged = np.flatnonzero(status == "diverged")
    diverged = diverged[np.argsort(times[diverged], kind="stable")]       # earliest divergence first
    invalid = np.flatnonzero(status == "invalid")
    ok = np.flatnonzero(status == "ok")
    largest = ok[np.argsort(-value[ok], kind="stable")]
    expected = np.concatenate([diverged, largest])[:9]          # an invalid run never started: not ranked
    listed = summary["worst"]["runs"]
    assert [r["run"] for r in listed] == expected.tolist()
    assert summary["worst"]["metric"] == "max_error" and summary["worst"]["unit"] == "deg"
    first = listed[0]
    assert first["status"] == "diverged" and first["value"] is None
    assert first["diverged_time"] == pytest.approx(times[expected[0]]) and first["diverged_joint"] == 2.0
    assert first["axes"] == {"payload": 2.5, "model_error": 0.2, "controller": "pdg",
                             "offset": pytest.approx(offsets().ravel()[expected[0]])}
    assert listed[6]["status"] == "ok" and listed[6]["value"] == pytest.approx(value[expected[6]])
    assert summary["invalid"]["count"] == invalid.size
    assert [r["run"] for r in summary["invalid"]["runs"]] == invalid.tolist()
    text = summary_text(summary, make_meta())
    assert "diverged at 1.5 s, joint 2" in text
    assert "payload (kg)" in text and "max error (deg)" in text
    assert f"{inside_share():.1f} %" in text
    assert "per controller: ctc:" in text


def inside_share():
    return 100 * np.mean((failures() == "ok") & (formula() <= TOLERANCE))


def test_summary_without_tolerance_ranks_by_max_error_and_has_no_share(table):
    meta = make_meta()
    meta["tolerance"] = None
    summary = summarize(table, meta, worst=2)
    assert summary["tolerance"] is None and summary["worst"]["metric"] == "max_error"
    assert "within tolerance" not in summary_text(summary, meta)


# -- figure specs ---------------------------------------------------------------------------------------


def test_default_figures_heatmap_over_two_grid_axes_and_distributions_for_random_axes():
    specs = check_figures(None, AXES, COLUMNS, N, tolerance={"metric": "max_error_3", "value": 1.0})
    assert [(s["kind"], s["x"], s["y"], s["metric"], s["facet"]) for s in specs] == [
        ("heatmap", "payload", "model_error", "max_error_3", "controller"),
        ("histogram", None, None, "max_error_3", "controller"),
        ("ecdf", None, None, "max_error_3", "controller")]
    one = check_figures([], AXES[:1], COLUMNS, N)
    assert [(s["kind"], s["x"], s["metric"], s["aggregate"]) for s in one] == [("line", "payload", "max_error", "max")]
    assert check_figures(specs, AXES, COLUMNS, N) == specs          # checking again changes nothing


def test_a_figure_spec_is_normalised():
    [spec] = check_figures([{"kind": "heatmap", "metric": "energy", "x": "payload", "y": "controller",
                             "at": {"model_error": 0.2 * (1 + 1e-12)}}], AXES, METRICS, N)
    assert spec == {"kind": "heatmap", "metric": "energy", "x": "payload", "y": "controller", "aggregate": "max",
                    "at": {"model_error": 0.2}, "facet": None, "bins": None}
    [spec] = check_figures([{"kind": "line", "metric": "max_error", "x": "offset", "bins": 5, "facet": False}],
                           AXES, METRICS, N)
    assert spec["bins"] == 5 and spec["facet"] is None


@pytest.mark.parametrize("spec, message", [
    ({"kind": "contour", "metric": "max_error", "x": "payload"}, "figure 1: kind: expected one of heatmap"),
    ({"kind": "heatmap", "x": "payload", "y": "model_error"}, "figure 1: metric: missing"),
    ({"kind": "heatmap", "metric": "max_err", "x": "payload", "y": "model_error"}, "metric: expected one of"),
    ({"kind": "line", "metric": "max_error_4", "x": "payload"}, "expected a joint 1..3"),
    ({"kind": "line", "metric": "max_error", "x": "speed"}, "x: expected an axis of the study (payload, "
                                                            "model_error, controller, offset), got 'speed'"),
    ({"kind": "heatmap", "metric": "max_error", "x": "payload"}, "y: missing, a heatmap needs"),
    ({"kind": "heatmap", "metric": "max_error", "x": "payload", "y": "payload"}, "y: expected an axis other than x"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "y": "model_error"}, "y: only a heatmap"),
    ({"kind": "line", "metric": "max_error"}, "x: missing, a line needs"),
    ({"kind": "histogram", "metric": "max_error", "x": "payload"}, "x: a histogram shows the metric"),
    ({"kind": "heatmap", "metric": "max_error", "x": "payload", "y": "model_error", "aggregate": "sum"},
     "aggregate: expected one of max, mean, min, median, got 'sum'"),
    ({"kind": "ecdf", "metric": "max_error", "aggregate": "max"}, "aggregate: a ecdf shows every run"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "at": {"payload": 0.5}},
     "at: payload is shown on the figure's x axis"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "at": {"speed": 1}}, "at: expected an axis of the study"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "at": {"model_error": 0.3}},
     "at: model_error: expected one of the values of axis model_error (-0.1, 0, 0.2), got 0.3"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "at": {"model_error": "0.2"}},
     "at: model_error: expected one of the values"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "at": {"controller": "pid"}},
     "at: controller: expected one of the values of axis controller (ctc, pdg), got 'pid'"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "at": {"offset": 0.0}}, "at: offset is a random axis"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "at": 3}, "at: expected a table of axis = value"),
    ({"kind": "line", "metric": "max_error", "x": "model_error", "facet": "payload", "at": {"payload": 0.5}},
     "facet: payload is already fixed by at"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "facet": "offset"}, "facet: offset is a random axis"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "facet": "payload"}, "facet: payload is already shown"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "facet": 3}, "facet: expected an axis of the study"),
    ({"kind": "heatmap", "metric": "max_error", "x": "offset", "y": "payload"},
     "x: offset is a random axis (no grid values): show it in a histogram or ecdf, or set bins = K"),
    ({"kind": "heatmap", "metric": "max_error", "x": "payload", "y": "offset"}, "y: offset is a random axis"),
    ({"kind": "line", "metric": "max_error", "x": "offset", "bins": 1}, "bins: expected an integer 2..100, got 1"),
    ({"kind": "line", "metric": "max_error", "x": "offset", "bins": 2.5}, "bins: expected an integer"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "bins": 4}, "bins: only for a random axis"),
    ({"kind": "line", "metric": "max_error", "x": "payload", "colour": "red"}, "figure 1: unknown key 'colour'"),
    ("heatmap", "figure 1: expected a table of figure keys"),
])
def test_every_bad_figure_spec_names_the_figure_and_the_key(spec, message):
    with pytest.raises(ValueError) as caught:
        check_figures([spec], AXES, COLUMNS, N)
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_the_message_names_the_right_figure_and_refuses_more_than_twelve_facets():
    axes = AXES + [{"name": "kp", "kind": "grid", "unit": "", "values": list(range(13))}]
    good = {"kind": "line", "metric": "max_error", "x": "payload"}
    with pytest.raises(ValueError, match=r"^figure 2: facet: expected an axis of at most 12 values, got kp with 13$"):
        check_figures([good, {**good, "facet": "kp"}], axes, COLUMNS, N)
    with pytest.raises(ValueError, match="figure 1: metric: expected a metric the study keeps"):
        check_figures([{"kind": "line", "metric": "energy", "x": "payload"}], AXES, COLUMNS[:-1], N)
    with pytest.raises(ValueError, match="figure 1: metric: expected a metric the study keeps"):
        check_figures([{"kind": "line", "metric": "peak_tau_2", "x": "payload"}], AXES,
                      [c for c in COLUMNS if not c.startswith("peak_tau")], N)


# -- figures --------------------------------------------------------------------------------------------


def meshes(ax):
    return [c for c in ax.collections if isinstance(c, QuadMesh)]


def panels_of(fig):
    """The heat map's panels: axes with a mesh that are not a colour bar."""
    return [ax for ax in fig.axes if meshes(ax) and not hasattr(ax, "_colorbar")]


def test_heatmap_cells_are_the_formula_maximised_over_the_draws(table):
    meta = make_meta()
    fig = plots.study_figure(table, meta, meta["figures"][0])
    expected = formula().max(axis=3)                      # (payload, model_error, controller)
    failed = (failures() != "ok").any(axis=3)
    panels = panels_of(fig)
    assert [ax.get_title() for ax in panels] == ["controller = ctc", "controller = pdg"]
    for k, ax in enumerate(panels):
        drawn = meshes(ax)[0]
        z = np.ma.masked_invalid(drawn.get_array()).reshape(len(MODEL_ERROR), len(PAYLOAD))
        np.testing.assert_array_equal(np.ma.getmaskarray(z), failed[:, :, k].T)
        np.testing.assert_allclose(z.filled(0), np.where(failed[:, :, k], 0, expected[:, :, k]).T, rtol=1e-12)
        edges = drawn.get_coordinates()[0, :, 0]
        np.testing.assert_allclose(edges, [-0.25, 0.25, 0.75, 1.75, 3.25])     # centred on uneven payloads
        assert ax.get_xlabel() == "payload (kg)"
    # the colour scale is shared by the panels, over every drawn cell
    limits = {(m.norm.vmin, m.norm.vmax) for ax in panels for m in meshes(ax)[:1]}
    assert limits == {(expected[~failed].min(), expected[~failed].max())}
    lo, hi = expected[~failed].min(), expected[~failed].max()
    scale = ", log scale" if hi > 100 * lo else ""                     # the draws put |offset| / 10 near 0
    assert [ax.get_ylabel() for ax in fig.axes if hasattr(ax, "_colorbar")] == [f"max error (deg){scale}"]
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "diverged" in legend and "invalid" in legend and "tolerance 2 deg" in legend
    assert "max over 3 random draws of offset" in fig._suptitle.get_text()


def test_heatmap_at_a_value_with_the_mean_and_a_text_axis(table):
    meta = make_meta([{"kind": "heatmap", "metric": "max_error", "x": "payload", "y": "controller",
                       "aggregate": "mean", "at": {"model_error": -0.1}}])
    fig = plots.study_figure(table, meta, meta["figures"][0])
    [ax] = panels_of(fig)
    z = np.ma.masked_invalid(meshes(ax)[0].get_array()).reshape(len(CONTROLLER), len(PAYLOAD))
    expected = formula()[:, 0].mean(axis=2).T
    failed = (failures()[:, 0] != "ok").any(axis=2).T
    np.testing.assert_array_equal(np.ma.getmaskarray(z), failed)
    np.testing.assert_allclose(z.compressed(), expected[~failed], rtol=1e-12)
    assert [t.get_text() for t in ax.get_yticklabels()] == CONTROLLER
    assert "at model_error = -0.1" in fig._suptitle.get_text()


def test_line_points_and_the_ecdf_height_at_the_tolerance(table):
    meta = make_meta([{"kind": "line", "metric": "max_error_2", "x": "model_error", "at": {"payload": 1.0},
                       "aggregate": "min"}, {"kind": "ecdf", "metric": "max_error"}])
    fig = plots.study_figure(table, meta, meta["figures"][0])
    lines = [line for line in fig.axes[0].get_lines() if line.get_label().startswith("controller")]
    value2 = formula() - np.abs(offsets()) / 10
    value2 = value2 * 2 / 3 + np.abs(offsets()) / 10                  # joint 2 of the closed form
    for k, line in enumerate(lines):
        np.testing.assert_allclose(line.get_xdata(), MODEL_ERROR)
        np.testing.assert_allclose(line.get_ydata(), value2[2, :, k].min(axis=1), rtol=1e-12)
    fig = plots.study_figure(table, meta, meta["figures"][1])
    value, ok = formula(), failures() == "ok"
    for k, line in enumerate(line for line in fig.axes[0].get_lines() if line.get_label().startswith("controller")):
        x, y = line.get_xdata(), line.get_ydata()
        inside = ok[:, :, k] & (value[:, :, k] <= TOLERANCE)
        assert y[np.searchsorted(x, TOLERANCE, side="right") - 1] == pytest.approx(inside.sum() / inside.size)
        assert y[-1] == pytest.approx(ok[:, :, k].mean())                 # failed runs never count
        assert f"{100 * inside.mean():.1f} % within" in line.get_label()
    assert f"{(failures() == 'diverged').sum()} diverged, 1 invalid" in fig.axes[0].get_title()


@pytest.mark.slow
def test_plot_study_writes_every_figure_under_its_name(table, tmp_path):
    meta = make_meta()
    meta["figures"] += check_figures([{"kind": "line", "metric": "max_error", "x": "payload", "facet": False},
                                      {"kind": "line", "metric": "max_error", "x": "payload"},
                                      {"kind": "heatmap", "metric": "energy", "x": "offset", "y": "payload",
                                       "bins": 4}], AXES, METRICS, N)
    paths = plots.plot_study(table, meta, tmp_path)
    assert [p.name for p in paths] == ["heatmap-max_error-payload-model_error.png", "histogram-max_error.png",
                                       "ecdf-max_error.png", "line-max_error-payload.png",
                                       "line-max_error-payload-2.png", "heatmap-energy-offset-payload.png"]
    for path in paths:
        with Image.open(io.BytesIO(path.read_bytes())) as image:
            image.load()
            assert image.format == "PNG" and image.size[0] >= 600 and image.size[1] >= 400
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)   # nothing half-written


def test_a_heatmap_over_decades_has_a_log_colour_scale_and_one_without_finished_runs_says_so(table):
    from matplotlib.colors import LogNorm

    spread = table.copy()
    spread["energy"] = np.where(spread["status"] == "ok", 10.0 ** (1.6 * spread["payload"]), np.nan)
    meta = make_meta([{"kind": "heatmap", "metric": "energy", "x": "payload", "y": "model_error", "facet": False}])
    fig = plots.study_figure(spread, meta, meta["figures"][0])
    [ax] = panels_of(fig)
    norm = meshes(ax)[0].norm
    assert isinstance(norm, LogNorm) and norm.vmax == pytest.approx(10.0 ** (1.6 * 2.5))
    assert [a.get_ylabel() for a in fig.axes if hasattr(a, "_colorbar")] == ["energy (J), log scale"]
    # every cell of payload 2.5 holds a diverged pdg run: max over controllers and draws is drawn as diverged
    z = np.ma.masked_invalid(meshes(ax)[0].get_array()).reshape(len(MODEL_ERROR), len(PAYLOAD))
    np.testing.assert_array_equal(np.ma.getmaskarray(z)[:, 3], [False, True, True])
    np.testing.assert_allclose(z[0, :3], 10.0 ** (1.6 * np.asarray(PAYLOAD[:3])), rtol=1e-12)
    assert "max over controller (2 values) and 3 random draws of offset" in fig._suptitle.get_text()

    failed = table.copy()
    failed["status"] = "diverged"
    fig = plots.study_figure(failed, meta, meta["figures"][0])
    assert not [a for a in fig.axes if hasattr(a, "_colorbar")]
    assert "no finished run to show" in fig.axes[0].texts[0].get_text()


def test_the_summary_is_json_and_bad_tables_and_formats_are_refused(table, tmp_path):
    import json

    meta = make_meta()
    json.dumps(summarize(table, meta), allow_nan=False)
    with pytest.raises(ValueError, match="^table: expected a column 'controller'"):
        summarize(table.drop(columns=["controller"]), meta)
    with pytest.raises(ValueError, match="^table: expected a column 'status'"):
        plots.plot_study(table.drop(columns=["status"]), meta, tmp_path)
    with pytest.raises(ValueError, match="^fmt: expected one of .*png.*, got 'bmpx'"):
        plots.plot_study(table, meta, tmp_path, fmt="bmpx")
    with pytest.raises(ValueError, match="^worst: expected an integer >= 0"):
        summarize(table, meta, worst=-1)
    meta["tolerance"] = {"metric": "peak_tau", "value": 1.0, "unit": "N m"}
    with pytest.raises(ValueError, match="metric peak_tau: the run table has no column peak_tau_1"):
        summarize(table.drop(columns=[f"peak_tau_{j}" for j in range(1, N + 1)]), meta)
    assert list(tmp_path.iterdir()) == []                     # refused before anything was written


def test_a_log_spaced_grid_is_drawn_on_a_log_axis_with_geometric_cells():
    kp = [10.0, 31.6227766016838, 100.0, 316.227766016838, 1000.0]
    payload = [0.0, 1.0]
    grid = pd.DataFrame(list(itertools.product(kp, payload)), columns=["kp", "payload"])
    grid.insert(0, "run", np.arange(len(grid)))
    grid["status"] = "ok"
    grid["max_error_1"] = 50.0 / grid["kp"] * (1 + grid["payload"])
    axes = [{"name": "kp", "kind": "grid", "unit": "", "values": kp},
            {"name": "payload", "kind": "grid", "unit": "kg", "values": payload}]
    meta = {"n": 1, "axes": axes, "samples": 1, "tolerance": None,
            "metrics": [{"column": "max_error_1", "metric": "max_error", "joint": 1, "unit": "deg"}]}
    [spec] = check_figures(None, axes, meta["metrics"], 1)
    fig = plots.study_figure(grid, meta, spec)
    [ax] = panels_of(fig)
    assert ax.get_xscale() == "log" and ax.get_yscale() == "linear"
    edges = meshes(ax)[0].get_coordinates()[0, :, 0]
    np.testing.assert_allclose(edges[1:-1], np.sqrt(np.multiply(kp[1:], kp[:-1])))
    np.testing.assert_allclose(edges[[0, -1]], [10.0 / np.sqrt(10 ** 0.5), 1000.0 * np.sqrt(10 ** 0.5)])
    z = np.asarray(meshes(ax)[0].get_array()).reshape(2, 5)
    np.testing.assert_allclose(z, 50.0 / np.asarray(kp)[None, :] * (1 + np.asarray(payload)[:, None]))


# -- units, invalid runs and figures without data ----------------------------------------------------------

SCARA_UNITS = ["deg", "deg", "m", "deg"]           # joint 3 prismatic


def scara_table_and_meta():
    """A 4-joint robot whose joint 3 is prismatic (m, N): its metres are larger numbers than its degrees."""
    rng = np.random.default_rng(3)
    runs = 12
    table = pd.DataFrame({"run": np.arange(runs, dtype=np.int64),
                          "payload": np.repeat([0.0, 0.5, 1.0], 4), "offset_m": np.tile([0.0, 0.01, 0.02, 0.03], 3),
                          "status": ["ok"] * runs})
    metrics = []
    for m in ("max_error", "peak_tau", "settling_time"):
        for j in range(1, 5):
            unit = {"max_error": SCARA_UNITS[j - 1], "peak_tau": "N" if j == 3 else "N m", "settling_time": "s"}[m]
            scale = 50.0 if j == 3 else 0.1        # joint 3's values are the largest: a mix would pick them
            table[f"{m}_{j}"] = scale * rng.uniform(0.5, 1.5, runs)
            metrics.append({"column": f"{m}_{j}", "metric": m, "joint": j, "unit": unit})
    axes = [{"name": "payload", "kind": "values", "unit": "kg", "values": [0.0, 0.5, 1.0]},
            {"name": "offset_m", "kind": "values", "unit": "m", "values": [0.0, 0.01, 0.02, 0.03]}]
    meta = {"robot": "scara", "n": 4, "axes": axes, "samples": 1, "metrics": metrics, "tolerance": None}
    meta["figures"] = check_figures(None, axes, metrics, 4)
    return table, meta


def test_no_aggregate_over_joints_mixes_units():
    table, meta = scara_table_and_meta()
    summary = summarize(table, meta)
    revolute = table[["max_error_1", "max_error_2", "max_error_4"]].to_numpy().max(axis=1)
    assert "max_error" not in summary["metrics"] and "peak_tau" not in summary["metrics"]
    assert summary["metrics"]["max_error_revolute"]["unit"] == "deg"
    assert summary["metrics"]["max_error_revolute"]["max"] == pytest.approx(revolute.max(), rel=1e-12)
    assert summary["metrics"]["max_error_prismatic"]["unit"] == "m"
    assert summary["metrics"]["max_error_prismatic"]["median"] == pytest.approx(np.median(table["max_error_3"]))
    assert summary["metrics"]["peak_tau_prismatic"]["unit"] == "N"
    # seconds on every joint: one metric over all of them
    settle = table[[f"settling_time_{j}" for j in range(1, 5)]].to_numpy().max(axis=1)
    assert summary["metrics"]["settling_time"]["max"] == pytest.approx(settle.max())
    # the worst runs and the default figure by the revolute joints' degrees
    assert summary["worst"]["metric"] == "max_error_revolute" and summary["worst"]["unit"] == "deg"
    assert [r["run"] for r in summary["worst"]["runs"]] == np.argsort(-revolute, kind="stable")[:5].tolist()
    assert meta["figures"][0]["metric"] == "max_error_revolute"
    text = summary_text(summary, meta)
    assert "max error, max over revolute joints (deg)" in text and "max error, prismatic joint 3 (m)" in text
    assert "max over joints (deg)" not in text
    fig = plots.study_figure(table, meta, meta["figures"][0])
    assert (meta["figures"][0]["x"], meta["figures"][0]["y"]) == ("payload", "offset_m")
    # rows of the table: payload slowest, offset_m fastest; the heat map's cells: (offset_m, payload)
    np.testing.assert_allclose(fig.study_arrays[None].filled(np.nan), revolute.reshape(3, 4).T, rtol=1e-12)
    with pytest.raises(ValueError, match=r"figure 1: metric: peak_tau would mix units .*peak_tau_revolute \(N m\), "
                                         r"peak_tau_prismatic \(N\) or one joint's column such as peak_tau_3"):
        check_figures([{"kind": "heatmap", "metric": "peak_tau", "x": "payload", "y": "offset_m"}],
                      meta["axes"], meta["metrics"], 4)
    with pytest.raises(ValueError, match="no prismatic joint"):
        check_figures([{"kind": "line", "metric": "max_error_prismatic", "x": "payload"}],
                      meta["axes"], [m for m in meta["metrics"] if m["column"] != "max_error_3"], 4)


def test_invalid_runs_are_listed_apart_and_the_worst_are_finished_runs():
    table, meta = scara_table_and_meta()
    invalid = np.array([0, 2, 3, 5, 7, 8, 11])        # more invalid runs than the list is long
    table.loc[invalid, "status"] = "invalid"
    table["reason"] = np.where(table["status"] == "invalid", "m3 = -0.2: expected a mass >= 0", None)
    table.loc[invalid, [c for c in table.columns if c.startswith(("max_", "peak_", "settling_"))]] = np.nan
    summary = summarize(table, meta, worst=5)
    revolute = table[["max_error_1", "max_error_2", "max_error_4"]].to_numpy().max(axis=1)
    ok = np.flatnonzero(table["status"].to_numpy() == "ok")
    assert [r["run"] for r in summary["worst"]["runs"]] == ok[np.argsort(-revolute[ok], kind="stable")].tolist()
    assert summary["invalid"]["count"] == invalid.size
    assert [r["run"] for r in summary["invalid"]["runs"]] == invalid[:5].tolist()
    text = summary_text(summary, meta)
    assert "7 invalid runs (never started" in text and "run 3: m3 = -0.2" in text and "and 2 more" in text


def test_figures_without_data_are_written_and_say_why(tmp_path):
    table, meta = scara_table_and_meta()
    meta["axes"].append({"name": "plant.m3", "kind": "random", "unit": "kg", "distribution": "uniform",
                         "parameters": {"low": -2, "high": -1}})
    table["plant.m3"] = np.linspace(-2, -1, len(table))
    meta["figures"] = check_figures([{"kind": "line", "metric": "max_error_revolute", "x": "payload"},
                                     {"kind": "histogram", "metric": "max_error_1"},
                                     {"kind": "ecdf", "metric": "settling_time"}], meta["axes"], meta["metrics"], 4)
    never = table.copy()
    never[[f"settling_time_{j}" for j in range(1, 5)]] = np.nan      # finished, never settled
    fig = plots.study_figure(never, meta, meta["figures"][2])
    assert "the 12 ok runs never settled" in [t.get_text() for t in fig.axes[0].texts][0]
    assert "12 ok (12 never settled)" in fig.axes[0].get_title()
    invalid = table.copy()
    invalid["status"] = "invalid"
    for spec in meta["figures"]:
        fig = plots.study_figure(invalid, meta, spec)
        ax = fig.axes[0]
        assert "no finished run to show" in " ".join(t.get_text() for t in ax.texts)
        assert len(ax.get_yticks()) == 0                  # no scale that the failure marks could be read on
    paths = plots.plot_study(invalid, meta, tmp_path)
    assert [p.name for p in paths] == ["line-max_error_revolute-payload.png", "histogram-max_error_1.png",
                                       "ecdf-settling_time.png"] and all(p.stat().st_size > 0 for p in paths)
    # one value for every run (no time over the limit): its tick only, none negative
    zero = table.copy()
    zero["settling_time_1"] = zero["settling_time_2"] = zero["settling_time_3"] = zero["settling_time_4"] = 0.0
    fig = plots.study_figure(zero, meta, meta["figures"][2])
    assert list(fig.axes[0].get_xticks()) == [0.0]
