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
                name: str = "paper", slack: bool = False) -> FakeResult:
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
    quads = np.empty((n, 2, 3))
    quads[:, 0] = x_r + np.array([-1.0, 0.0, 1.0]) + 0.3 * decay[:, None]
    quads[:, 1] = x_r + np.array([1.0, 0.0, 1.0]) - 0.3 * decay[:, None]
    u = np.zeros((n, 2, 3))
    u[:, :, 2] = 9.86 + 4.0 * decay[:, None] * np.cos(t)[:, None]
    u[:, 0, 0] = 0.5 * np.sin(t)
    tens = np.stack([2.45 + 1.5 * decay * np.sin(2 * t), 2.45 - 1.2 * decay * np.cos(3 * t)], 1)
    if slack:
        tens[:, 0] -= 3.0 * np.exp(-((t - 2.0) ** 2))
    return FakeResult(t=t, errors=errors, inputs=u, tensions=tens, states={"x_r": x_r},
                      quad_positions=quads, reference={"x_d": x_d},
                      events=[FakeEvent(*e) for e in events],
                      scenario=SimpleNamespace(name=name))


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
            mp.setattr(plots, builder, _spy(getattr(plots, builder), refs, titles))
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
    assert set(got) == {"figure2_errors", "figure3_paths"}
    assert sorted(p.name for p in out.iterdir()) == [
        "figure2_errors.pdf", "figure2_errors.png", "figure3_paths.pdf", "figure3_paths.png"]
    for paths in got.values():
        assert_png_ok(paths[0])
        assert_pdf_vector(paths[1])
    # the first two figures built are paper_figures' Figure 2 and Figure 3
    (b2, t2), (b3, t3) = written["titles"][:2]
    assert (b2, b3) == ("_build_figure2", "_build_figure3")
    assert res.scenario.name in t2 and "Figure 2" in t2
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
    assert written["n_built"] == 5
    assert written["n_alive"] == 0
    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


@pytest.mark.parametrize("name", ["figure2", "figure3", "tension", "compare"])
def test_repeated_calls_do_not_accumulate(result, tmp_path, monkeypatch, name):
    """Many calls: every figure is released (saving stubbed out; rendering is covered by
    test_rendered_figures_are_released)."""
    refs: list[weakref.ref] = []
    for builder in BUILDERS:
        monkeypatch.setattr(plots, builder, _spy(getattr(plots, builder), refs))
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
