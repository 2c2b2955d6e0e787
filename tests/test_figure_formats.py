"""Figure formats (PNG by default on the command line, PDF with --pdf; both from Python), the
drawing economies of ``viz.style._save`` (they must not change a pixel they do not mean to) and
the fork decision of ``twinlift reproduce``'s parallel writer (issue 10, item 5)."""

from __future__ import annotations

import io
import subprocess
import sys
import threading
import warnings

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
import matplotlib.image as mpimg  # noqa: E402
from matplotlib.layout_engine import ConstrainedLayoutEngine  # noqa: E402
from matplotlib.ticker import LogLocator, NullLocator  # noqa: E402

import twinlift as tl  # noqa: E402
import twinlift.cli.run as cli_run  # noqa: E402
from test_plots import make_result  # noqa: E402
from twinlift.cli import main  # noqa: E402
from twinlift.viz import plots, style  # noqa: E402


@pytest.fixture(scope="module")
def fake():
    return make_result(T=6.0, h=0.02, events=[(2.0, "gain_switch", "gains changed")])


def _files(folder):
    return sorted(p.name for p in folder.rglob("*") if p.is_file())


# ----------------------------------------------------------------------------- formats


WRITERS = {
    "figure2_errors": lambda r, stem, **kw: plots.figure2_errors(r, stem, **kw),
    "figure3_paths": lambda r, stem, **kw: plots.figure3_paths(r, stem, **kw),
    "tension_plot": lambda r, stem, **kw: plots.tension_plot(r, stem, **kw),
    "compare_runs": lambda r, stem, **kw: plots.compare_runs([r, r], ["a", "b"], stem, **kw),
}


@pytest.mark.parametrize("writer", sorted(WRITERS))
@pytest.mark.parametrize("formats", [("png",), ("pdf",), ("pdf", "png")])
def test_each_writer_writes_exactly_the_formats_asked_in_their_order(fake, tmp_path, writer,
                                                                     formats):
    paths = WRITERS[writer](fake, tmp_path / "fig", formats=formats)
    assert paths == [tmp_path / f"fig.{f}" for f in formats]
    assert _files(tmp_path) == sorted(f"fig.{f}" for f in formats)
    heads = {"png": b"\x89PNG", "pdf": b"%PDF"}
    assert all(p.read_bytes().startswith(heads[f]) for p, f in zip(paths, formats, strict=True))


def test_default_is_png_and_pdf_from_python(fake, tmp_path):
    assert plots.tension_plot(fake, tmp_path / "t") == [tmp_path / "t.png", tmp_path / "t.pdf"]
    assert style.DEFAULT_FORMATS == ("png", "pdf")


def test_bundles_pass_formats_on(fake, tmp_path):
    paper = plots.paper_figures(fake, tmp_path / "p", formats=("png",))
    model = plots.model_figures(fake, tmp_path / "m", formats=["pdf"])
    assert paper == {name: [tmp_path / "p" / f"{name}.png"]
                     for name in ("figure2_errors", "figure2_errors_log", "figure3_paths")}
    assert model == {"tensions": [tmp_path / "m" / "tensions.pdf"]}
    assert _files(tmp_path) == ["figure2_errors.png", "figure2_errors_log.png",
                                "figure3_paths.png", "tensions.pdf"]


def test_a_bare_string_is_one_format(fake, tmp_path):
    assert plots.tension_plot(fake, tmp_path / "t", formats="pdf") == [tmp_path / "t.pdf"]


@pytest.mark.parametrize(("formats", "needle"), [
    (("svg",), "unknown figure format 'svg'"),
    (("png", "PDF"), "unknown figure format 'PDF'"),
    ((), "name at least one format"),
    (("png", "png"), "each format at most once"),
    (3, "not a sequence of format names"),
])
def test_bad_formats_name_the_field_value_and_allowed_and_write_nothing(fake, tmp_path,
                                                                        formats, needle):
    calls = [lambda: plots.figure2_errors(fake, tmp_path / "f2", formats=formats),
             lambda: plots.paper_figures(fake, tmp_path / "paper", formats=formats),
             lambda: plots.model_figures(fake, tmp_path / "model", formats=formats),
             lambda: style._save(style._new_figure(), tmp_path / "x", formats)]
    for call in calls:
        with pytest.raises(ValueError) as info:
            call()
        message = str(info.value)
        assert message.startswith(f"formats = {formats!r}: ") and needle in message
        assert message.endswith("allowed: 'png', 'pdf'") and "\n" not in message
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("formats", [("png", "pdf"), ("pdf",), ("pdf", "png")])
def test_the_layout_is_solved_once_per_figure_whatever_the_formats(fake, tmp_path, monkeypatch,
                                                                   formats):
    solved = []
    execute = ConstrainedLayoutEngine.execute
    monkeypatch.setattr(ConstrainedLayoutEngine, "execute",
                        lambda self, fig: solved.append(fig) or execute(self, fig))
    plots.figure2_errors(fake, tmp_path / "f", formats=formats)
    assert len(solved) == 1


# ----------------------------------------------------------------------------- economies


def _pixels(fig, economise: bool) -> np.ndarray:
    """The PNG ``_save`` would write, with or without the title pinning (minor ticks pruned in
    both, so that only the pinning differs)."""
    with style._style():
        for ax in fig.axes:
            if ax.name == "rectilinear":
                for axis in (ax.xaxis, ax.yaxis):
                    if style._log_decades(axis) > style.MINOR_TICK_MAX_DECADES:
                        axis.set_minor_locator(NullLocator())
                if economise:
                    style._pin_title(ax)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=style.PNG_DPI)
    style._close(fig)
    buf.seek(0)
    return mpimg.imread(buf)


def _pinned(fig) -> list[bool]:
    with style._style():
        for ax in fig.axes:
            style._pin_title(ax)
    return [getattr(ax, "_autotitlepos", None) is False for ax in fig.axes]


@pytest.mark.parametrize("build", ["fig2", "fig2log", "tension", "compare"])
def test_pinned_titles_give_the_same_pixels(fake, build):
    builders = {
        "fig2": lambda: plots._build_figure2(fake),
        "fig2log": lambda: plots._build_figure2(fake, log=True),
        "tension": lambda: plots._build_tension(fake),
        "compare": lambda: plots._build_compare([fake, fake], ["a", "b"]),
    }
    assert all(_pinned(builders[build]()))  # the economy applies to every panel here
    np.testing.assert_array_equal(_pixels(builders[build](), True),
                                  _pixels(builders[build](), False))


@pytest.mark.parametrize(("ylim", "pinned"), [
    ((0.0, 2.5), True),            # plain tick labels
    ((0.0, 3e-7), False),          # a "1e-7" multiplier above the axis
    ((1e6, 1e6 + 1.0), False),     # an additive offset
    ((-2e5, 3e5), False),          # too close to the sci-notation limit to be sure
])
def test_titles_stay_automatic_where_an_offset_text_may_push_them(ylim, pinned):
    with style._style():
        fig = style._new_figure(layout="constrained")
        ax = fig.subplots()
        ax.plot([0.0, 1.0], ylim)
        ax.set_ylim(*ylim)
        ax.set_title("a title as wide as the axes, or nearly so, as in Figure 2")
    assert _pinned(fig) == [pinned]


def test_titles_stay_automatic_over_an_x_axis_on_top():
    with style._style():
        fig = style._new_figure()
        ax = fig.subplots()
        ax.set_title("t")
        ax.xaxis.tick_top()
    assert _pinned(fig) == [False]


def test_titles_stay_automatic_on_twinned_axes():
    with style._style():
        fig = style._new_figure()
        ax = fig.subplots()
        ax.set_title("t")
        ax.twinx().plot([0.0, 1.0], [0.0, 3e-7])
    assert _pinned(fig) == [False, False]


@pytest.mark.parametrize(("span", "minor"), [(2.0, True), (3.0, True), (6.0, False)])
def test_minor_ticks_only_on_log_axes_of_a_few_decades(tmp_path, span, minor):
    with style._style():
        fig = style._new_figure()
        ax = fig.subplots()
        ax.semilogy([0.0, 1.0], [1.0, 10.0**span])
        ax.set_ylim(1.0, 10.0**span)
        locator = ax.yaxis.get_minor_locator()
    style._economise(fig)
    assert isinstance(ax.yaxis.get_minor_locator(), LogLocator if minor else NullLocator)
    assert (ax.yaxis.get_minor_locator() is locator) is minor
    assert (len(ax.yaxis.get_minorticklocs()) > 0) is minor
    style._close(fig)


# ----------------------------------------------------------------------------- command line


def _preset_file(tmp_path, duration=0.5):
    scenario = tl.Scenario.preset("paper").replace({"solver.duration": duration}, name="short")
    return str(scenario.save(tmp_path / "short.toml"))


def test_run_writes_png_only_by_default_and_pdf_too_with_pdf(tmp_path, capsys):
    path = _preset_file(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        assert main(["run", path, "--out", str(tmp_path / "png")]) == 0
        png_said = capsys.readouterr().out.splitlines()[-1]
        assert main(["run", path, "--out", str(tmp_path / "both"), "--pdf"]) == 0
        both_said = capsys.readouterr().out.splitlines()[-1]
    stems = ["figure2_errors", "figure2_errors_log", "figure3_paths", "tensions"]
    data = ["run.h5", "summary.json"]
    assert _files(tmp_path / "png") == sorted([*data, *(f"{s}.png" for s in stems)])
    assert _files(tmp_path / "both") == sorted(
        [*data, *(f"{s}.{e}" for s in stems for e in ("png", "pdf"))])
    assert png_said == f"run.h5, summary.json and figures (PNG) in {tmp_path / 'png'}/"
    assert both_said == f"run.h5, summary.json and figures (PNG and PDF) in {tmp_path / 'both'}/"


def test_run_no_figures_says_so(tmp_path, capsys):
    out = tmp_path / "o"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        assert main(["run", _preset_file(tmp_path), "--out", str(out), "--no-figures"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == \
        f"run.h5 and summary.json (no figures) in {out}/"
    assert _files(out) == ["run.h5", "summary.json"]


def test_run_no_figures_with_pdf_is_bad_input(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "--preset", "paper", "--no-figures", "--pdf"])
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and len(err.splitlines()) == 1
    assert "--pdf" in err and "--no-figures" in err


@pytest.mark.parametrize(("argv", "formats", "said"), [
    ([], ("png",), "figures (PNG), run.h5 and summary.json in"),
    (["--pdf"], ("png", "pdf"), "figures (PNG and PDF), run.h5 and summary.json in"),
])
def test_reproduce_hands_the_formats_to_the_writers(tmp_path, capsys, monkeypatch, argv,
                                                    formats, said):
    """The files themselves: tests/test_io_cli.py (PNG only) and the ``run`` test above (PDF)."""
    jobs_seen = []
    monkeypatch.setattr(cli_run, "_write_runs", lambda jobs: jobs_seen.extend(jobs) or [
        cli_run._write_run(result, out, ()) for result, out, _ in jobs])
    assert main(["reproduce", "--out", str(tmp_path / "r"), *argv]) == 0
    assert [job[2] for job in jobs_seen] == [formats, formats]
    assert capsys.readouterr().out.splitlines()[-1] == f"{said} {tmp_path / 'r'}/<preset>/"


def test_help_says_what_pdf_does(capsys):
    for command in ("run", "reproduce"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "--pdf also write every figure as a vector PDF (default: PNG only" in text


# ----------------------------------------------------------------------------- fork or spawn


def test_fork_is_safe_in_a_fresh_process_with_openblas_threads():
    """NumPy's and SciPy's OpenBLAS threads alone do not stop the fork (they are fork-safe)."""
    code = ("import numpy, scipy.linalg, numba, os, twinlift.cli.run as c; "
            "print(len(os.listdir('/proc/self/task')) > 1, c._fork_is_safe())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[1] == "True"


def test_fork_is_not_safe_with_another_python_thread():
    release = threading.Event()
    worker = threading.Thread(target=release.wait)
    worker.start()
    try:
        assert not cli_run._fork_is_safe()
    finally:
        release.set()
        worker.join()


def test_fork_is_not_safe_after_a_numba_parallel_kernel(monkeypatch):
    numba = pytest.importorskip("numba")
    monkeypatch.setattr(numba, "threading_layer", lambda: "workqueue")
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    assert not cli_run._fork_is_safe()
