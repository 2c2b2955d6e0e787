"""Tests for twinlift.viz.plots on a fake, duck-typed Result with synthetic data."""

from __future__ import annotations

import gc
import sys
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
import matplotlib.image as mpimg  # noqa: E402

from twinlift.viz import plots  # noqa: E402

ERROR_KEYS = ("e_x", "e_v", "e_qr", "e_wr", "e_q1", "e_w1", "e_q2", "e_w2")


@dataclass
class FakeEvent:
    time: float
    kind: str
    message: str = ""


@dataclass
class FakeResult:
    t: np.ndarray
    errors: dict
    inputs: np.ndarray
    tensions: np.ndarray
    states: dict
    quad_positions: np.ndarray
    reference: dict
    events: list = field(default_factory=list)
    scenario: SimpleNamespace = field(default_factory=lambda: SimpleNamespace(name="paper"))


def make_result(T: float = 20.0, h: float = 0.01, rate: float = 0.6, events=(),
                name: str = "paper", slack: bool = False, L_r: float = 1.0) -> FakeResult:
    """Synthetic run shaped like the paper's: Lissajous reference, decaying errors."""
    t = np.arange(0.0, T + h / 2, h)
    n = t.size
    decay = np.exp(-rate * t)
    errors = {}
    for i, key in enumerate(ERROR_KEYS):
        amp = 1.0 + 0.3 * i
        errors[key] = amp * decay * (1.0 + 0.3 * np.cos((1 + i) * t)) + 1e-14
    x_d = np.stack([1.2 * np.sin(0.4 * np.pi * t), 4.2 * np.cos(0.2 * np.pi * t),
                    -0.5 * np.ones(n)], axis=1)
    offset = np.array([1.0 - 1.2 * 0.0, 4.9 - 4.2, -1.0 + 0.5])
    x_r = x_d + decay[:, None] * offset
    # the rod turns about e3 (so its attitude changes visibly); half length L_r
    q_r = np.stack([np.cos(0.1 * t), np.sin(0.1 * t), np.zeros(n)], axis=1)
    quads = np.empty((n, 2, 3))
    quads[:, 0] = x_r - L_r * q_r + np.array([0.0, 0.0, 1.0]) + 0.3 * decay[:, None]
    quads[:, 1] = x_r + L_r * q_r + np.array([0.0, 0.0, 1.0]) - 0.3 * decay[:, None]
    u = np.zeros((n, 2, 3))
    u[:, :, 2] = 9.86 + 4.0 * decay[:, None] * np.cos(t)[:, None]
    u[:, 0, 0] = 0.5 * np.sin(t)
    tens = np.stack([2.45 + 1.5 * decay * np.sin(2 * t), 2.45 - 1.2 * decay * np.cos(3 * t)], 1)
    if slack:
        tens[:, 0] -= 3.0 * np.exp(-((t - 2.0) ** 2))
    return FakeResult(t=t, errors=errors, inputs=u, tensions=tens,
                      states={"x_r": x_r, "q_r": q_r}, quad_positions=quads,
                      reference={"x_d": x_d}, events=[FakeEvent(*e) for e in events],
                      scenario=SimpleNamespace(name=name, params=SimpleNamespace(L_r=L_r)))


@pytest.fixture(scope="module")
def result() -> FakeResult:
    return make_result(events=[(5.0, "gain_switch", "gains changed at t=5 s")],
                       name="paper-physical")


@pytest.fixture(scope="module")
def written(result, tmp_path_factory) -> dict:
    """Every public writer called once (rendering dominates the test time)."""
    out = tmp_path_factory.mktemp("figures")
    rc_before = dict(matplotlib.rcParams)
    slack = make_result(slack=True, events=[(2.0, "slack", "cable 1 went slack")])
    runs = [make_result(rate=r, T=10.0) for r in (0.3, 0.6, 1.2)]
    refs: list[weakref.ref] = []
    titles: list[tuple[str, str]] = []
    with pytest.MonkeyPatch.context() as mp:
        for builder in BUILDERS:
            mp.setattr(_home(builder), builder, _spy(getattr(plots, builder), refs, titles))
        got = {
            "out": out,
            "slack": slack,
            "paper": plots.paper_figures(result, out / "new" / "dir"),
            "fig2log": plots.figure2_errors(result, out / "sub" / "fig2log", log=True),
            "tension": plots.tension_plot(slack, out / "tension"),
            "compare": plots.compare_runs(runs, ["slow", "nominal", "fast"], out / "cmp"),
        }
    gc.collect()
    got["titles"] = titles
    got["n_built"] = len(refs)
    got["n_alive"] = sum(r() is not None for r in refs)
    got["rc_changed"] = {k for k, v in matplotlib.rcParams.items() if rc_before.get(k) != v}
    return got


BUILDERS = ("_build_figure2", "_build_figure3", "_build_tension", "_build_compare")


def _home(name):
    """The module that defines ``plots.<name>`` (its writers look the builder up there)."""
    return sys.modules[getattr(plots, name).__module__]


def _spy(builder, refs, titles=None):
    def wrapper(*args, **kwargs):
        fig = builder(*args, **kwargs)
        refs.append(weakref.ref(fig))
        if titles is not None:
            titles.append((builder.__name__, fig.get_suptitle()))
        return fig

    return wrapper


# ----------------------------------------------------------------------------- checks


def assert_png_ok(path: Path, min_std: float = 0.05, min_ink: float = 0.03) -> None:
    assert path.exists() and path.stat().st_size > 10_000
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
    rgb = img[..., :3]
    assert float(rgb.std()) > min_std, "PNG looks blank (low pixel variance)"
    non_white = np.any(rgb < 0.95, axis=-1).mean()
    assert non_white > min_ink, f"only {non_white:.3%} non-white pixels"


def assert_pdf_vector(path: Path) -> None:
    data = path.read_bytes()
    assert data.startswith(b"%PDF")
    assert 5_000 < len(data) < 5_000_000
    # vector figure: no raster image XObject anywhere (object dictionaries are not
    # compressed, so an embedded image would show up as "/Subtype /Image")
    assert b"/Subtype /Image" not in data
    assert b"/FontFile2" in data or b"/Type /Font" in data  # text is real text


def event_lines(ax) -> list:
    return [ln for ln in ax.get_lines() if ln.get_gid() == "event"]


# ----------------------------------------------------------------------------- Figure 2


def test_figure2_files(written):
    paths = written["paper"]["figure2_errors"]
    assert_png_ok(paths[0])
    assert_pdf_vector(paths[1])


def test_figure2_log_files(written):
    paths = written["fig2log"]
    assert paths == [written["out"] / "sub" / "fig2log.png", written["out"] / "sub" / "fig2log.pdf"]
    assert_png_ok(paths[0])
    assert_pdf_vector(paths[1])


def test_figure2_layout_colours_and_data(result):
    fig = plots._build_figure2(result)
    axes = fig.axes
    assert len(axes) == 6
    pairs = [("e_x", "e_v"), ("e_qr", "e_wr"), ("e_q1", "e_w1"), ("e_q2", "e_w2")]
    for ax, (kp, kv) in zip(axes[:4], pairs, strict=True):
        lines = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid() in (kp, kv)}
        assert set(lines) == {kp, kv}
        assert matplotlib.colors.same_color(lines[kp].get_color(), plots.BLUE)
        assert matplotlib.colors.same_color(lines[kv].get_color(), plots.RED)
        np.testing.assert_allclose(lines[kp].get_ydata(), result.errors[kp])
        np.testing.assert_allclose(lines[kp].get_xdata(), result.t)
        assert ax.get_legend() is not None
        assert "[m" in ax.get_ylabel() or "[-]" in ax.get_ylabel()
    unorm = np.linalg.norm(result.inputs, axis=-1)
    for j, ax in enumerate(axes[4:]):
        (ln,) = [ln for ln in ax.get_lines() if ln.get_gid() == f"u_{j + 1}"]
        np.testing.assert_allclose(ln.get_ydata(), unorm[:, j])
        assert "[N]" in ax.get_ylabel()
        assert "[s]" in ax.get_xlabel()
    assert result.scenario.name in fig.get_suptitle()
    plots._close(fig)


def test_figure2_event_marker(result):
    fig = plots._build_figure2(result)
    for ax in fig.axes:
        (ln,) = event_lines(ax)
        np.testing.assert_allclose(ln.get_xdata(), [5.0, 5.0])
        assert ln.get_linestyle() == "--"
    labels = [tx.get_text() for ax in fig.axes for tx in ax.texts if tx.get_gid() == "event_label"]
    assert labels and all("gain switch" in s for s in labels)
    plots._close(fig)


def test_figure2_events_outside_range_and_empty():
    res = make_result(T=4.0, events=[(100.0, "late"), (-1.0, "early")])
    fig = plots._build_figure2(res)
    assert all(not event_lines(ax) for ax in fig.axes)
    plots._close(fig)
    res.events = []
    fig = plots._build_figure2(res)
    assert all(not event_lines(ax) for ax in fig.axes)
    plots._close(fig)


def test_figure2_log_scale_hides_roundoff(result):
    fig = plots._build_figure2(result, log=True)
    for ax in fig.axes[:4]:
        assert ax.get_yscale() == "log"
        lo, hi = ax.get_ylim()
        assert lo > 0 and hi / lo <= 10 ** (plots._LOG_FLOOR_DECADES + 1)
    assert all(ax.get_yscale() == "linear" for ax in fig.axes[4:])
    plots._close(fig)


def test_figure2_nonfinite_and_missing_errors():
    res = make_result(T=3.0)
    res.errors["e_x"][-10:] = np.inf
    res.errors["e_v"][5] = np.nan
    res.errors["e_qr"][:] = 0.0  # exact zeros on a log axis
    del res.errors["e_w2"]
    for log in (False, True):
        fig = plots._build_figure2(res, log=log)
        if log:
            fig.canvas.draw()  # renders without error
        gids = {ln.get_gid() for ax in fig.axes for ln in ax.get_lines()}
        assert "e_w2" not in gids and "e_q2" in gids
        (ex,) = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "e_x"]
        assert np.isnan(ex.get_ydata()[-1])
        plots._close(fig)


# ----------------------------------------------------------------------------- Figure 3


def test_figure3_files(written):
    paths = written["paper"]["figure3_paths"]
    assert [p.suffix for p in paths] == [".png", ".pdf"]
    assert_png_ok(paths[0])
    assert_pdf_vector(paths[1])


def test_figure3_axes_labels_and_curves(result):
    fig = plots._build_figure3(result)
    axes3d = [ax for ax in fig.axes if ax.name == "3d"]
    assert len(axes3d) == len(plots.DEFAULT_VIEWS)
    for ax in axes3d:
        for label in (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()):
            assert "m" in label and "[m]" in label
        gids = {ln.get_gid(): ln for ln in ax.get_lines()}
        assert {"x_r", "x_d", "quad1", "quad2"} <= set(gids)
        assert matplotlib.colors.same_color(gids["x_r"].get_color(), plots.BLUE)
        assert matplotlib.colors.same_color(gids["x_d"].get_color(), plots.RED)
        assert matplotlib.colors.same_color(gids["quad1"].get_color(), plots.GREEN)
        assert matplotlib.colors.same_color(gids["quad2"].get_color(), plots.GOLD)
        xs, ys, zs = gids["quad2"].get_data_3d()
        np.testing.assert_allclose(zs, result.quad_positions[:, 1, 2])
        markers = {c.get_gid(): c for c in ax.collections}
        for g in ("quad1", "quad2", "x_r"):
            assert f"{g}_start" in markers and f"{g}_final" in markers
        assert "x_d_final" in markers
        final = np.asarray(markers["quad1_final"]._offsets3d).ravel()
        np.testing.assert_allclose(final, result.quad_positions[-1, 0])
        aspect = ax.get_box_aspect()
        assert aspect is not None and np.all(np.asarray(aspect) > 0)
        # the box follows the data: the y range (8.4 m Lissajous) is the longest side
        assert np.argmax(aspect) == 1
    legend = fig.legends[0]
    texts = " ".join(tx.get_text() for tx in legend.get_texts())
    for word in ("rod", "desired", "quadrotor 1", "quadrotor 2", "start", "final"):
        assert word in texts
    plots._close(fig)


def test_box_aspect_floor():
    flat = np.column_stack([np.linspace(0, 10, 5), np.linspace(0, 1, 5), np.zeros(5)])
    lims, aspect = plots._box([flat])
    assert np.all(aspect > 0)
    assert aspect.min() >= 0.19 * aspect.max()  # flat z still gets a visible extent
    assert np.all(lims[:, 0] < lims[:, 1])


# ----------------------------------------------------------------------------- tensions


def test_tension_plot(written):
    res = written["slack"]
    paths = written["tension"]
    assert_png_ok(paths[0], min_ink=0.02)
    assert_pdf_vector(paths[1])
    fig = plots._build_tension(res)
    ax = fig.axes[0]
    lines = {ln.get_gid(): ln for ln in ax.get_lines()}
    assert {"T_1", "T_2", "zero", "min_tension"} <= set(lines)
    np.testing.assert_allclose(lines["zero"].get_ydata(), [0.0, 0.0])
    i, j = np.unravel_index(np.argmin(res.tensions), res.tensions.shape)
    assert lines["min_tension"].get_ydata()[0] == pytest.approx(res.tensions[i, j])
    (ann,) = [tx for tx in ax.texts if tx.get_gid() == "min_tension_label"]
    assert "min" in ann.get_text() and "N" in ann.get_text()
    assert f"{res.tensions[i, j]:.3g}" in ann.get_text()
    assert event_lines(ax)
    assert "[N]" in ax.get_ylabel() and "[s]" in ax.get_xlabel()
    assert ax.get_ylim()[0] < 0 < ax.get_ylim()[1]
    plots._close(fig)


# ----------------------------------------------------------------------------- bundles


def test_paper_figures(written, result):
    res = result
    out = written["out"] / "new" / "dir"
    got = written["paper"]
    assert set(got) == {"figure2_errors", "figure2_errors_log", "figure3_paths"}
    assert sorted(p.name for p in out.iterdir()) == [
        "figure2_errors.pdf", "figure2_errors.png", "figure2_errors_log.pdf",
        "figure2_errors_log.png", "figure3_paths.pdf", "figure3_paths.png"]
    for paths in got.values():
        assert_png_ok(paths[0])
        assert_pdf_vector(paths[1])
    # the first three figures built are paper_figures' Figure 2 (linear, log) and Figure 3
    (b2, t2), (b2l, t2l), (b3, t3) = written["titles"][:3]
    assert (b2, b2l, b3) == ("_build_figure2", "_build_figure2", "_build_figure3")
    assert res.scenario.name in t2 and "Figure 2" in t2 and "log" not in t2
    assert "Figure 2" in t2l and "log scale" in t2l
    assert res.scenario.name in t3 and "Figure 3" in t3


def test_compare_runs(written, tmp_path):
    runs = [make_result(rate=r, T=10.0) for r in (0.3, 0.6, 1.2)]
    labels = ["slow", "nominal", "fast"]
    paths = written["compare"]
    assert_png_ok(paths[0])
    assert_pdf_vector(paths[1])
    fig = plots._build_compare(runs, labels, keys=("e_x", "e_w2"))
    assert len(fig.axes) == 2
    for ax, key in zip(fig.axes, ("e_x", "e_w2"), strict=True):
        assert ax.get_yscale() == "log"
        gids = [ln.get_gid() for ln in ax.get_lines()]
        assert gids == [f"{key}:{lab}" for lab in labels]
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == labels
    plots._close(fig)
    with pytest.raises(ValueError):
        plots.compare_runs(runs, labels[:2], tmp_path / "bad")


def _fake_savefig(self, fname, **kwargs):
    Path(fname).write_bytes(b"stub")


def test_stem_with_suffix(result, tmp_path, monkeypatch):
    monkeypatch.setattr(plots.Figure, "savefig", _fake_savefig)
    paths = plots.tension_plot(result, tmp_path / "x.png")
    assert paths == [tmp_path / "x.png", tmp_path / "x.pdf"]
    assert all(p.exists() for p in paths)


# ----------------------------------------------------------------------------- hygiene


def test_rendered_figures_are_released(written):
    """After real PNG + PDF rendering nothing keeps the figures alive."""
    assert written["n_built"] == 6
    assert written["n_alive"] == 0
    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


@pytest.mark.parametrize("name", ["figure2", "figure3", "tension", "compare"])
def test_repeated_calls_do_not_accumulate(result, tmp_path, monkeypatch, name):
    """Many calls: every figure is released (saving stubbed out; rendering is covered by
    test_rendered_figures_are_released)."""
    refs: list[weakref.ref] = []
    for builder in BUILDERS:
        monkeypatch.setattr(_home(builder), builder, _spy(getattr(plots, builder), refs))
    monkeypatch.setattr(plots.Figure, "savefig", _fake_savefig)
    call = {
        "figure2": lambda i: plots.figure2_errors(result, tmp_path / f"a{i}"),
        "figure3": lambda i: plots.figure3_paths(result, tmp_path / f"b{i}"),
        "tension": lambda i: plots.tension_plot(result, tmp_path / f"c{i}"),
        "compare": lambda i: plots.compare_runs([result], ["r"], tmp_path / f"d{i}"),
    }[name]
    for i in range(5):
        call(i)
    gc.collect()
    assert len(refs) == 5
    assert all(r() is None for r in refs), "a figure outlived its function call"


def test_rcparams_not_leaked(written):
    assert written["rc_changed"] == set()


def test_viz_module_imports_nothing_from_twinlift():
    src = Path(plots.__file__).read_text()
    assert "import twinlift" not in src and "from twinlift" not in src
    assert "import matplotlib.pyplot" not in src and "from matplotlib import pyplot" not in src


def test_many_events_are_thinned():
    evs = [(0.1 + 0.05 * i, "tension_negative" if i % 2 == 0 else "tension_restored")
           for i in range(200)]
    res = make_result(T=12.0, events=evs)
    res.events.append(SimpleNamespace(time=11.0, kind="diverged", message="", fatal=True))
    fig = plots._build_figure2(res)
    lines = event_lines(fig.axes[0])
    assert 3 <= len(lines) <= plots.MAX_EVENT_LINES
    assert any(ln.get_xdata()[0] == pytest.approx(11.0) for ln in lines)  # fatal one kept
    notes = [tx.get_text() for tx in fig.axes[0].texts if tx.get_gid() == "event_note"]
    assert notes and "more events" in notes[0]
    plots._close(fig)


def test_figure2_t_max_zooms_time_axis(result):
    fig = plots._build_figure2(result, t_max=4.0)
    for ax in fig.axes:
        assert ax.get_xlim() == pytest.approx((0.0, 4.0))
        assert not event_lines(ax)  # the t = 5 s event is outside the window
    plots._close(fig)


# ----------------------------------------------------------------------------- rod in Figure 3


def rod_lines(ax) -> list:
    return [ln for ln in ax.get_lines() if ln.get_gid() == "rod"]


def test_figure3_draws_the_rod_and_cables_at_the_chosen_times(result):
    fig = plots._build_figure3(result)
    idx = plots.snapshot_indices(result.t)
    assert idx[0] == 0 and idx[-1] == result.t.size - 1 and len(idx) == 4  # start, 2 inner, final
    x_r, q_r = result.states["x_r"], result.states["q_r"]
    L_r = result.scenario.params.L_r
    for ax in (a for a in fig.axes if a.name == "3d"):
        rods = rod_lines(ax)
        assert len(rods) == len(idx)
        for ln, i in zip(rods, idx, strict=True):
            ends = np.array(ln.get_data_3d()).T  # (2, 3): p_1, p_2
            np.testing.assert_allclose(np.linalg.norm(ends[1] - ends[0]), 2 * L_r, rtol=1e-12)
            np.testing.assert_allclose(ends, [x_r[i] - L_r * q_r[i], x_r[i] + L_r * q_r[i]])
        cables = [ln for ln in ax.get_lines() if ln.get_gid() == "cable"]
        assert len(cables) == 2 * len(idx)
        for k, ln in enumerate(cables):  # rod endpoint p_j -> quadrotor j, in drawing order
            i, j = idx[k // 2], k % 2
            seg = np.array(ln.get_data_3d()).T
            np.testing.assert_allclose(seg[1], result.quad_positions[i, j])
            np.testing.assert_allclose(seg[0], x_r[i] + (2 * j - 1) * L_r * q_r[i])
    legend = " ".join(tx.get_text() for tx in fig.legends[0].get_texts())
    assert "rod (length $2L_r$) at t = 0, 6.67, 13.3, 20 s" in legend and "cables" in legend
    plots._close(fig)


def test_figure3_rod_length_follows_L_r():
    lengths = {}
    for L_r in (0.5, 1.5):
        fig = plots._build_figure3(make_result(T=6.0, L_r=L_r))
        ax = fig.axes[0]
        lengths[L_r] = {round(float(np.linalg.norm(np.diff(np.array(ln.get_data_3d()).T,
                                                                axis=0))), 9)
                        for ln in rod_lines(ax)}
        plots._close(fig)
    assert lengths == {0.5: {1.0}, 1.5: {3.0}}


def test_figure3_rod_times_are_configurable_and_optional():
    res = make_result(T=6.0)
    fig = plots._build_figure3(res, rod_fractions=(0.5,))
    (ln,) = rod_lines(fig.axes[0])
    i = plots.snapshot_indices(res.t, (0.5,))[0]
    assert res.t[i] == pytest.approx(3.0)
    plots._close(fig)
    res.states = {"x_r": res.states["x_r"]}  # no attitude recorded: the paths only
    fig = plots._build_figure3(res)
    assert not rod_lines(fig.axes[0])
    assert "rod (" not in " ".join(tx.get_text() for tx in fig.legends[0].get_texts())
    plots._close(fig)


def test_figure3_has_equal_scale_on_all_axes(result):
    fig = plots._build_figure3(result)
    for ax in (a for a in fig.axes if a.name == "3d"):
        spans = np.array([np.diff(ax.get_xlim3d()), np.diff(ax.get_ylim3d()),
                          np.diff(ax.get_zlim3d())]).ravel()
        aspect = np.asarray(ax.get_box_aspect())  # includes the zoom: compare the ratios
        np.testing.assert_allclose(aspect / aspect.max(), spans / spans.max(), rtol=1e-9)
    plots._close(fig)


# ----------------------------------------------------------------------------- log error views


def test_figure2_log_draws_zeros_at_the_floor_with_a_note():
    res = make_result(T=3.0)
    res.errors["e_qr"][:] = 0.0
    res.errors["e_wr"][100:] = 0.0  # converged exactly
    fig = plots._build_figure2(res, log=True)
    ax = fig.axes[1]
    lines = {ln.get_gid(): ln for ln in ax.get_lines()}
    floor = res.errors["e_wr"].max() * 10.0 ** (-plots._LOG_FLOOR_DECADES)
    np.testing.assert_allclose(lines["e_qr"].get_ydata(), floor)
    np.testing.assert_allclose(lines["e_wr"].get_ydata()[100:], floor)
    assert ax.get_ylim()[0] < floor  # the floored stretch is visible, not on the spine
    (note,) = [tx for tx in ax.texts if tx.get_gid() == "log_floor_note"]
    assert "drawn at" in note.get_text() and f"{floor:.0e}" in note.get_text()
    assert not [tx for tx in fig.axes[0].texts if tx.get_gid() == "log_floor_note"]
    plots._close(fig)


def test_every_error_figure_has_log_axes(written):
    fig = plots._build_figure2(written["slack"], log=True)
    assert [ax.get_yscale() for ax in fig.axes[:4]] == ["log"] * 4
    plots._close(fig)
    fig = plots._build_compare([written["slack"]], ["r"])
    assert all(ax.get_yscale() == "log" for ax in fig.axes)
    plots._close(fig)
    assert written["paper"]["figure2_errors_log"][0].exists()


# ----------------------------------------------------------------------------- structure

from figure_checks import layout_problems  # noqa: E402


@pytest.mark.parametrize("name", ["figure2", "figure2_log", "figure3", "tension", "compare"])
def test_figures_have_no_clipped_text_missing_legend_or_twice_labels(result, name):
    runs = [make_result(rate=r, T=10.0) for r in (0.3, 0.6, 1.2)]
    slack = make_result(slack=True, events=[(2.0, "slack", "cable 1 went slack")])
    fig = {
        "figure2": lambda: plots._build_figure2(result),
        "figure2_log": lambda: plots._build_figure2(
            result, log=True, title=plots._titled("Figure 2, log scale: configuration errors "
                                                  "and control magnitude", result)),
        "figure3": lambda: plots._build_figure3(
            result, title=plots._titled("Figure 3: load and quadrotor positions", result)),
        "tension": lambda: plots._build_tension(slack),
        "compare": lambda: plots._build_compare(runs, ["slow", "nominal", "fast"],
                                                title="three decay rates"),
    }[name]()
    assert layout_problems(fig) == []
    plots._close(fig)


def test_layout_checks_catch_what_they_claim():
    """The checks can fail: a title wider than the figure, two series without a legend, and
    "z [m]" on two axes of one 3-D view are each reported."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2.0, 2.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot([0, 1], label="a")
    ax.plot([1, 0], label="b")
    fig.suptitle("a title that is much wider than this small figure can hold")
    problems = layout_problems(fig)
    assert any(p.startswith("clipped text") for p in problems)
    assert any(p.startswith("no legend") for p in problems)
    fig3 = Figure()
    FigureCanvasAgg(fig3)
    ax3 = fig3.add_subplot(1, 1, 1, projection="3d")
    ax3.set_ylabel("z [m]")
    ax3.set_zlabel("z [m]")
    assert layout_problems(fig3) == ["axis label twice: 'z [m]'"]
