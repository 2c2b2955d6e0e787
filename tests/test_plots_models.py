"""Figures on real runs of every model: reduced, elastic, elastic + attitude layer ("full").

``tests/test_plots.py`` checks the figure code on a synthetic, duck-typed result; here the
figures are drawn from real :func:`twinlift.simulate` runs (short ones: rendering dominates):

* every figure function that applies to a run writes a non-empty PNG and a vector PDF
  (Figure 2, Figure 3 and the tension plot on all three models; cable stretch on the elastic
  ones; thrust and attitude errors with the attitude layer; the comparison page on all three);
* :func:`plots.model_figures` writes exactly the applicable set, and a figure that does not
  apply raises a ValueError naming what it needs (and writes nothing);
* the plotted data are the result's (stretch ``l_j − L_c`` in mm, static stretch ``T_j/k``,
  ``|u_j|`` and ``f_j``, attitude-error norms), with physical cross-checks where the models
  give one (``T = k (l − L_c) + c l̇`` for a taut elastic cable; ``f_j = |u_j| cos ∠``);
* event markers: a tension-only drop test (cables go slack and taut again) and a diverging
  attitude-layer drop (a fatal event) put dashed markers and labels on every new figure;
* every axis label carries a unit; figures are released and rcParams are left alone.
"""

from __future__ import annotations

import gc
import re
import sys
import warnings
import weakref

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.image as mpimg  # noqa: E402

import twinlift as tl  # noqa: E402
from twinlift.viz import plots  # noqa: E402

MODEL_NAMES = ("tensions", "cable_stretch", "thrust", "attitude_errors")
NEW_BUILDERS = ("_build_cable_stretch", "_build_thrust", "_build_attitude_errors",
                "_build_tension", "_build_figure2", "_build_figure3", "_build_compare")


def _simulate(scenario, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return tl.simulate(scenario, **kw)


def _drop_scenario(**changes):
    """As ``tests/test_full_loop.py``: hanging in hover at the origin with unstretched
    tension-only cables, then a setpoint 5 m below. Slack at t = 0, taut at 0.302 s, slack
    at 0.361 s, taut at 0.615 s."""
    return tl.Scenario.preset("paper-physical").replace({
        "model": "elastic",
        "initial": {"x_r": (0.0, 0.0, 0.0), "q_r": (0.0, 1.0, 0.0), "q_1": (0.0, 0.0, -1.0),
                    "q_2": (0.0, 0.0, -1.0)},
        "reference.position": {"kind": "setpoint", "position": (0.0, 0.0, -5.0)},
        "reference.attitude": {"kind": "constant", "direction": (0.0, 1.0, 0.0)},
        "cable.tension_only": True, "cable.start": "unstretched", "solver.integrator": "rk4",
        "solver.dt": 5e-4, **changes})


@pytest.fixture(scope="module")
def runs() -> dict:
    """Three models on the paper's scenario, the slack drop test, and a diverging drop."""
    got = {
        "reduced": _simulate(tl.Scenario.preset("paper"), duration=2),
        "elastic": _simulate(tl.Scenario.preset("paper-full").replace(
            {"attitude.enabled": False}), duration=1),
        "full": _simulate(tl.Scenario.preset("paper-full"), duration=1),
        "drop": _simulate(_drop_scenario(), duration=1.0),
        # with the attitude layer the drop diverges at 0.569 s (fatal "diverged" event)
        "diverging": _simulate(_drop_scenario(**{"attitude.enabled": True}), duration=1.0),
    }
    assert got["reduced"].scenario.model == "reduced" and got["reduced"].cables is None
    assert got["elastic"].cables is not None and got["elastic"].applied_forces is None
    assert got["full"].cables is not None and got["full"].attitude_errors is not None
    kinds = {e.kind for e in got["drop"].events}
    assert {"cable_slack", "cable_taut"} <= kinds and got["drop"].ok
    assert any(e.fatal for e in got["diverging"].events) and not got["diverging"].ok
    return got


#: which figures apply to which run (the expected model_figures set)
APPLICABLE = {
    "reduced": {"tensions"},
    "elastic": {"tensions", "cable_stretch"},
    "full": {"tensions", "cable_stretch", "thrust", "attitude_errors"},
    "drop": {"tensions", "cable_stretch"},
}


def _spy(builder, refs):
    def wrapper(*args, **kwargs):
        fig = builder(*args, **kwargs)
        refs.append(weakref.ref(fig))
        return fig

    return wrapper


@pytest.fixture(scope="module")
def written(runs, tmp_path_factory) -> dict:
    """Every writer on every run it applies to, rendered once (PNG + PDF)."""
    out = tmp_path_factory.mktemp("model_figures")
    rc_before = dict(matplotlib.rcParams)
    refs: list[weakref.ref] = []
    got: dict = {"out": out, "model": {}, "paper": {}}
    with pytest.MonkeyPatch.context() as mp:
        for name in NEW_BUILDERS:
            # patch the builder where it is defined: the writers look it up there
            mp.setattr(sys.modules[getattr(plots, name).__module__], name,
                       _spy(getattr(plots, name), refs))
        for name in ("reduced", "elastic", "full", "drop"):
            got["model"][name] = plots.model_figures(runs[name], out / name)
        for name in ("reduced", "elastic", "full"):
            got["paper"][name] = plots.paper_figures(runs[name], out / name)
        got["compare"] = plots.compare_runs(
            [runs[n] for n in ("reduced", "elastic", "full")], ["reduced", "elastic", "full"],
            out / "compare", title="paper scenario on the three models")
    gc.collect()
    got["n_built"] = len(refs)
    got["n_alive"] = sum(r() is not None for r in refs)
    got["rc_changed"] = {k for k, v in matplotlib.rcParams.items() if rc_before.get(k) != v}
    return got


# ----------------------------------------------------------------------------- checks


def assert_png_ok(path):
    assert path.suffix == ".png" and path.exists() and path.stat().st_size > 10_000
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
    rgb = img[..., :3]
    assert float(rgb.std()) > 0.05, f"{path.name} looks blank"
    assert np.any(rgb < 0.95, axis=-1).mean() > 0.02, f"{path.name}: hardly any ink"
    colourful = np.ptp(rgb, axis=-1) > 0.25  # the curves are coloured, the frame is grey
    assert colourful.mean() > 0.002, f"{path.name}: no coloured curves"


def assert_pdf_vector(path):
    data = path.read_bytes()
    assert path.suffix == ".pdf" and data.startswith(b"%PDF")
    assert 5_000 < len(data) < 5_000_000
    assert b"/Subtype /Image" not in data  # no embedded raster: a vector figure
    assert b"/FontFile2" in data or b"/Type /Font" in data  # real text


def event_lines(ax) -> list:
    return [ln for ln in ax.get_lines() if ln.get_gid() == "event"]


def event_labels(fig) -> list[str]:
    return [tx.get_text().strip() for ax in fig.axes for tx in ax.texts
            if tx.get_gid() == "event_label"]


def lines(ax) -> dict:
    return {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid()}


UNIT = re.compile(r"\[[^\]]+\]")


# ----------------------------------------------------------------------------- files


FILES = ([(run, name) for run, names in APPLICABLE.items() for name in sorted(names)]
         + [(run, fig) for run in ("reduced", "elastic", "full")
            for fig in ("figure2_errors", "figure2_errors_log", "figure3_paths")])


@pytest.mark.parametrize(("run", "figure"), FILES, ids=[f"{r}-{f}" for r, f in FILES])
def test_every_figure_writes_png_and_vector_pdf(written, run, figure):
    paths = (written["paper"] if figure.startswith("figure") else written["model"])[run][figure]
    out = written["out"] / run
    assert paths == [out / f"{figure}.png", out / f"{figure}.pdf"]
    assert_png_ok(paths[0])
    assert_pdf_vector(paths[1])


def test_compare_runs_three_models(written, runs):
    png, pdf = written["compare"]
    assert_png_ok(png)
    assert_pdf_vector(pdf)
    names = ("reduced", "elastic", "full")
    fig = plots._build_compare([runs[n] for n in names], list(names))
    for ax in fig.axes:
        assert [ln.get_gid().split(":")[1] for ln in ax.get_lines()] == list(names)
        assert UNIT.search(ax.get_ylabel())
    (e_x_full,) = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "e_x:full"]
    np.testing.assert_allclose(e_x_full.get_ydata(), runs["full"].errors["e_x"])
    plots._close(fig)


@pytest.mark.parametrize("run", list(APPLICABLE))
def test_model_figures_writes_exactly_the_applicable_set(written, run):
    got = written["model"][run]
    assert set(got) == APPLICABLE[run]
    assert set(plots.MODEL_FIGURES) == set(MODEL_NAMES)
    # the dict order follows MODEL_FIGURES
    assert list(got) == [n for n in MODEL_NAMES if n in APPLICABLE[run]]
    files = sorted(p.name for p in (written["out"] / run).iterdir()
                   if not p.name.startswith("figure"))
    assert files == sorted(f"{n}.{ext}" for n in APPLICABLE[run] for ext in ("png", "pdf"))


def test_applicable_figures_follow_the_recorded_series(runs):
    for run, names in APPLICABLE.items():
        assert set(plots.applicable_figures(runs[run])) == names
    assert set(plots.applicable_figures(runs["diverging"])) == set(MODEL_NAMES)


@pytest.mark.parametrize(("func", "run", "needs"), [
    ("cable_stretch_plot", "reduced", "elastic"),
    ("thrust_plot", "reduced", "attitude layer"),
    ("thrust_plot", "elastic", "attitude layer"),
    ("attitude_error_plot", "reduced", "attitude layer"),
    ("attitude_error_plot", "elastic", "attitude layer"),
])
def test_figures_that_do_not_apply_raise(runs, tmp_path, func, run, needs):
    with pytest.raises(ValueError, match=needs) as info:
        getattr(plots, func)(runs[run], tmp_path / "x")
    msg = str(info.value)
    assert func in msg and runs[run].scenario.name in msg
    assert f"model {runs[run].scenario.model!r}" in msg
    assert list(tmp_path.iterdir()) == []  # nothing written


# ----------------------------------------------------------------------------- data


def test_cable_stretch_data_elastic(runs):
    res = runs["elastic"]
    sc = res.scenario
    k, c = sc.cable.stiffness_and_damping(sc.params.m_Q)
    fig = plots._build_cable_stretch(res)
    ax, axr = fig.axes
    got = lines(ax)
    for j in range(2):
        stretch = 1e3 * (res.cables[:, j, 0] - sc.params.L_c)
        np.testing.assert_allclose(got[f"stretch_{j + 1}"].get_ydata(), stretch)
        np.testing.assert_allclose(got[f"stretch_{j + 1}"].get_xdata(), res.t)
        # taut elastic cable: T = k (l - L_c) + c dl/dt, so T/k - stretch = (c/k) dl/dt
        static = got[f"static_{j + 1}"].get_ydata()
        np.testing.assert_allclose(static, 1e3 * res.tensions[:, j] / k)
        np.testing.assert_allclose(static - stretch, 1e3 * c / k * res.cables[:, j, 1],
                                   rtol=0, atol=1e-9)
        assert got[f"static_{j + 1}"].get_linestyle() == "--"
    # about a millimetre of stretch (m_r g / 2k = 0.52 mm at rest): a linear axis in mm
    assert ax.get_yscale() == "linear" and 0.3 < np.max(stretch) < 3.0
    assert "[mm]" in ax.get_ylabel() and "l_j - L_c" in ax.get_ylabel()
    # rates below 0.1 m/s are shown in mm/s
    rate = lines(axr)["rate_1"].get_ydata()
    assert "[mm/s]" in axr.get_ylabel()
    np.testing.assert_allclose(rate, 1e3 * res.cables[:, 0, 1])
    assert "[s]" in axr.get_xlabel()
    assert f"{k:.4g} N/m" in ax.get_title()
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "cable 1" in legend and "T_1/k" in legend and "slack" not in legend
    assert not [p for p in ax.patches if p.get_gid() == "slack_span"]  # never slack
    plots._close(fig)


def test_cable_stretch_drop_test_slack_bands_symlog_and_markers(runs):
    res = runs["drop"]
    fig = plots._build_cable_stretch(res)
    ax, axr = fig.axes
    # the cables go ~1 m slack against < 1 mm of stretch: symmetric-log axis
    assert ax.get_yscale() == "symlog"
    assert "symlog" in ax.get_ylabel() and "[mm]" in ax.get_ylabel()
    lo, hi = ax.get_ylim()
    stretch = 1e3 * (res.cables[:, :, 0] - res.scenario.params.L_c)
    assert lo <= stretch.min() < -500.0 and hi >= stretch.max()
    assert "[m/s]" in axr.get_ylabel()  # metres per second of slackening
    # red bands exactly where a cable does not pull
    spans = [p for p in ax.patches if p.get_gid() == "slack_span"]
    slack = (res.tensions <= 0).any(axis=1)
    assert len(spans) == len(plots._spans(res.t, slack)) == 2
    for (t0, t1), patch in zip(plots._spans(res.t, slack), spans, strict=True):
        x0, x1 = patch.get_x(), patch.get_x() + patch.get_width()
        assert (x0, x1) == pytest.approx((t0, t1))
        inside = (res.t > t0) & (res.t < t1)
        assert (res.tensions[inside] == 0.0).any(axis=1).all()
    # one marker per (kind, time): both cables go slack at the same sample
    kinds_times = sorted({(e.kind, e.time) for e in res.events})
    for a in (ax, axr):
        xs = sorted(ln.get_xdata()[0] for ln in event_lines(a))
        assert xs == pytest.approx(sorted(t for _k, t in kinds_times))
    colours = {round(ln.get_xdata()[0], 6): ln.get_color() for ln in event_lines(ax)}
    for kind, time in kinds_times:
        expected = plots.SLACK_EVENT_COLOR if kind == "cable_slack" else plots.EVENT_COLOR
        assert mcolors.same_color(colours[round(time, 6)], expected)
    assert sorted(event_labels(fig)) == sorted(k.replace("_", " ") for k, _t in kinds_times)
    assert any("slack" in t.get_text() for t in fig.legends[0].get_texts())
    plots._close(fig)


def test_tension_plot_marks_slack_on_the_drop_test(runs):
    res = runs["drop"]
    fig = plots._build_tension(res)
    ax = fig.axes[0]
    assert len(event_lines(ax)) == len({(e.kind, e.time) for e in res.events})
    assert "cable slack" in event_labels(fig) and "cable taut" in event_labels(fig)
    assert [p for p in ax.patches if p.get_gid() == "slack_span"]
    np.testing.assert_allclose(lines(ax)["T_1"].get_ydata(), res.tensions[:, 0])
    assert lines(ax)["min_tension"].get_ydata()[0] == 0.0  # tension-only: never below 0
    plots._close(fig)


def test_thrust_data_full(runs):
    res = runs["full"]
    fig = plots._build_thrust(res)
    top, bottom = fig.axes[:2], fig.axes[2:]
    for j in range(2):
        got = lines(top[j])
        unorm = np.linalg.norm(res.inputs[:, j], axis=-1)
        fnorm = np.linalg.norm(res.applied_forces[:, j], axis=-1)
        np.testing.assert_allclose(got[f"u_{j + 1}"].get_ydata(), unorm)
        np.testing.assert_allclose(got[f"f_{j + 1}"].get_ydata(), fnorm)
        angle = lines(bottom[j])[f"angle_{j + 1}"].get_ydata()
        # f_j = u_j . R_j e3 is the projection of u_j on the thrust axis
        np.testing.assert_allclose(fnorm, unorm * np.cos(np.radians(angle)), rtol=1e-9)
        assert 0.5 < np.nanmax(angle) < 5.0  # the thrust axis lags by a few degrees
        assert mcolors.same_color(got[f"u_{j + 1}"].get_color(), (plots.GREEN, plots.GOLD)[j])
    assert top[0].get_yscale() == "linear" and top[0].get_ylim()[0] == 0.0
    assert "[N]" in top[0].get_ylabel() and "[deg]" in bottom[0].get_ylabel()
    assert all("[s]" in ax.get_xlabel() for ax in bottom)
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "commanded" in legend and "applied" in legend
    plots._close(fig)


def test_attitude_errors_data_full(runs):
    res = runs["full"]
    fig = plots._build_attitude_errors(res)
    for j, ax in enumerate(fig.axes):
        got = lines(ax)
        for i, key in enumerate((f"e_R{j + 1}", f"e_W{j + 1}")):
            y = res.attitude_errors[:, j, i]
            plotted = got[key].get_ydata()
            pos = y > 0
            np.testing.assert_allclose(plotted[pos], y[pos])
            assert np.isnan(plotted[~pos]).all()  # exact zeros are gaps on the log axis
        assert mcolors.same_color(got[f"e_R{j + 1}"].get_color(), plots.BLUE)
        assert mcolors.same_color(got[f"e_W{j + 1}"].get_color(), plots.RED)
        assert ax.get_yscale() == "log"
        assert "[s]" in ax.get_xlabel()
    ylabel = fig.axes[0].get_ylabel()
    assert "[-]" in ylabel and "[rad/s]" in ylabel
    lo, hi = fig.axes[0].get_ylim()
    # the start is exactly aligned (|e_R| ~ 1e-16): the axis is not stretched down to it
    assert hi / lo < 1e6
    plots._close(fig)


def test_paper_figures_on_elastic_and_full_runs_use_the_plant(runs):
    """Figure 3's quadrotors come from the elastic plant's own state (not from x_r and q_j
    with rigid cables), Figure 2's thrust panels are the commanded |u_j|."""
    for name in ("elastic", "full"):
        res = runs[name]
        fig3 = plots._build_figure3(res)
        xs, ys, zs = lines(fig3.axes[0])["quad1"].get_data_3d()
        np.testing.assert_allclose(np.column_stack([xs, ys, zs]), res.quad_positions[:, 0])
        plots._close(fig3)
        fig2 = plots._build_figure2(res)
        np.testing.assert_allclose(lines(fig2.axes[5])["u_2"].get_ydata(), res.thrust_norms[:, 1])
        plots._close(fig2)


# ----------------------------------------------------------------------------- events


def test_fatal_event_marked_on_every_figure(runs):
    res = runs["diverging"]
    (fatal,) = [e for e in res.events if e.fatal]
    for builder in (plots._build_cable_stretch, plots._build_thrust,
                    plots._build_attitude_errors, plots._build_tension, plots._build_figure2):
        fig = builder(res)
        for ax in fig.axes:
            marks = event_lines(ax)
            assert marks, f"{builder.__name__}: no event markers on {ax.get_title()!r}"
            (line,) = [ln for ln in marks if ln.get_xdata()[0] == pytest.approx(fatal.time)]
            assert mcolors.same_color(line.get_color(), "black")
            assert line.get_linewidth() > max(ln.get_linewidth() for ln in marks if ln is not line)
        assert fatal.kind in event_labels(fig)
        assert "cable slack" in event_labels(fig)
        plots._close(fig)


def test_thrust_axis_turns_logarithmic_for_a_diverging_run(runs):
    fig = plots._build_thrust(runs["diverging"])
    assert fig.axes[0].get_yscale() == "log"
    plots._close(fig)
    fig = plots._build_thrust(runs["diverging"], log=False)
    assert fig.axes[0].get_yscale() == "linear"
    plots._close(fig)


def test_event_labels_do_not_overlap():
    """Labels go to the free side of their line, or are left out (the line stays)."""
    from types import SimpleNamespace as NS

    t = np.linspace(0.0, 10.0, 101)
    res = NS(t=t, tensions=np.ones((101, 2)), events=[
        NS(time=0.0, kind="cable_slack"), NS(time=0.0, kind="cable_slack"),  # merged
        NS(time=3.0, kind="a"), NS(time=3.1, kind="b"), NS(time=3.2, kind="c"),
        NS(time=9.99, kind="d")], scenario=NS(name="x"))
    fig = plots._build_tension(res)
    ax = fig.axes[0]
    assert len(event_lines(ax)) == 5
    texts = {tx.get_text().strip(): tx for tx in ax.texts if tx.get_gid() == "event_label"}
    assert set(texts) == {"cable slack", "a", "b", "d"}  # "c" has no room left
    assert texts["cable slack"].get_ha() == "left"  # at the left edge: right of its line
    assert texts["a"].get_ha() == "right" and texts["b"].get_ha() == "left"
    assert texts["d"].get_ha() == "right"
    plots._close(fig)


# ----------------------------------------------------------------------------- labels


@pytest.mark.parametrize("run", ["reduced", "elastic", "full", "drop"])
def test_every_axis_label_carries_a_unit(runs, run):
    res = runs[run]
    builders = [plots._build_figure2, plots._build_tension]
    builders += [{"cable_stretch": plots._build_cable_stretch, "thrust": plots._build_thrust,
                  "attitude_errors": plots._build_attitude_errors}[n]
                 for n in plots.applicable_figures(res) if n != "tensions"]
    for builder in builders:
        fig = builder(res)
        for ax in fig.axes:
            if ax.get_ylabel():
                assert UNIT.search(ax.get_ylabel()), (builder.__name__, ax.get_ylabel())
            if ax.get_xlabel():
                assert "[s]" in ax.get_xlabel()
        bottom = [ax for ax in fig.axes if ax.get_subplotspec().is_last_row()]
        assert all("[s]" in ax.get_xlabel() for ax in bottom), builder.__name__
        assert any(UNIT.search(ax.get_ylabel()) for ax in fig.axes if ax.get_subplotspec()
                   .is_first_col()), builder.__name__
        assert res.scenario.name in fig.get_suptitle() + " ".join(ax.get_title()
                                                                 for ax in fig.axes)
        plots._close(fig)
    fig = plots._build_figure3(res)
    for ax in fig.axes:
        assert all("[m]" in lab for lab in (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()))
    plots._close(fig)


# ----------------------------------------------------------------------------- hygiene


def test_spans():
    t = np.arange(6.0)
    assert plots._spans(t, np.zeros(6, bool)) == []
    assert plots._spans(t, np.array([1, 1, 0, 0, 1, 1], bool)) == [(0.0, 2.0), (4.0, 5.0)]
    assert plots._spans(t, np.array([0, 0, 1, 0, 0, 0], bool)) == [(2.0, 3.0)]


def test_rendered_figures_are_released(written):
    # 4 model_figures calls (1 + 2 + 4 + 2 figures), 3 x paper_figures (3 each), compare
    assert written["n_built"] == 9 + 9 + 1
    assert written["n_alive"] == 0
    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


def test_rcparams_not_leaked(written):
    assert written["rc_changed"] == set()


# ----------------------------------------------------------------------------- structure

from figure_checks import layout_problems  # noqa: E402


@pytest.mark.parametrize("run", ["reduced", "elastic", "full", "drop", "diverging"])
def test_figures_have_no_clipped_text_missing_legend_or_twice_labels(runs, run):
    """Every figure a run gets, drawn: no text outside the figure, a legend wherever several
    series are drawn, no axis label twice in one axes; error figures have log axes."""
    res = runs[run]
    builders = {"figure2": plots._build_figure2,
                "figure2_log": lambda r: plots._build_figure2(r, log=True),
                "figure3": plots._build_figure3, "tensions": plots._build_tension,
                "cable_stretch": plots._build_cable_stretch, "thrust": plots._build_thrust,
                "attitude_errors": plots._build_attitude_errors}
    names = ["figure2", "figure2_log", "figure3", *plots.applicable_figures(res)]
    for name in names:
        fig = builders[name](res)
        assert layout_problems(fig) == [], (run, name)
        if name in ("figure2_log", "attitude_errors"):
            assert fig.axes[0].get_yscale() == "log", (run, name)
        plots._close(fig)


def test_figure3_rod_on_the_elastic_plant(runs):
    """The rod is 2 L_r long at every snapshot; the cables end at the elastic plant's measured
    quadrotor positions."""
    res = runs["full"]
    fig = plots._build_figure3(res)
    ax = fig.axes[0]
    idx = plots.snapshot_indices(res.t)
    rods = [ln for ln in ax.get_lines() if ln.get_gid() == "rod"]
    cables = [ln for ln in ax.get_lines() if ln.get_gid() == "cable"]
    assert len(rods) == len(idx) and len(cables) == 2 * len(idx)
    for ln in rods:
        ends = np.array(ln.get_data_3d()).T
        assert np.linalg.norm(ends[1] - ends[0]) == pytest.approx(2 * res.scenario.params.L_r)
    for k, ln in enumerate(cables):
        np.testing.assert_allclose(np.array(ln.get_data_3d()).T[1],
                                   res.quad_positions[idx[k // 2], k % 2])
    plots._close(fig)
