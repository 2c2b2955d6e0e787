"""Figure style: colours, error units and labels, rc settings, creating and saving figures."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import matplotlib as mpl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import (
    Formatter,
    FuncFormatter,
    LogFormatter,
    NullLocator,
    ScalarFormatter,
)

# --------------------------------------------------------------------------- style

#: position / attitude errors and the rod-centre path (as in the paper)
BLUE = "#1f5fbf"
#: velocity / angular-velocity errors and the desired path (as in the paper)
RED = "#d62728"
#: quadrotor 1 (path, thrust, tension)
GREEN = "#2ca02c"
#: quadrotor 2 (path, thrust, tension); a dark gold that stays readable on white
GOLD = "#e0a800"
EVENT_COLOR = "0.35"

#: units of the error norms
ERROR_UNITS: dict[str, str] = {
    "e_x": "m",
    "e_v": "m/s",
    "e_qr": "-",
    "e_wr": "rad/s",
    "e_q1": "-",
    "e_w1": "rad/s",
    "e_q2": "-",
    "e_w2": "rad/s",
}

_ERROR_TEX: dict[str, str] = {
    "e_x": r"e_{x}",
    "e_v": r"e_{v}",
    "e_qr": r"e_{q_r}",
    "e_wr": r"e_{\omega_r}",
    "e_q1": r"e_{q_1}",
    "e_w1": r"e_{\omega_1}",
    "e_q2": r"e_{q_2}",
    "e_w2": r"e_{\omega_2}",
}

_RC: dict[str, Any] = {
    "font.size": 9.0,
    "axes.titlesize": 9.5,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.linewidth": 0.8,
    "lines.linewidth": 1.4,
    "axes.grid": True,
    "grid.color": "0.88",
    "grid.linewidth": 0.6,
    "axes.axisbelow": True,
    "legend.framealpha": 0.9,
    "legend.edgecolor": "0.8",
    "mathtext.fontset": "dejavusans",
    # TrueType (Type 42) fonts: editable text, no Type-3 bitmaps in the PDF
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "savefig.facecolor": "white",
    "figure.facecolor": "white",
}

PNG_DPI = 150
_LOG_FLOOR_DECADES = 10.0  # on log axes, show at most this many decades below the peak


@contextlib.contextmanager
def _style() -> Iterator[None]:
    """Local rc settings; restored on exit, so nothing leaks to the caller."""
    with mpl.rc_context(_RC):
        yield


def _new_figure(**kwargs: Any) -> Figure:
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)  # explicit Agg canvas: no pyplot, no backend switch
    return fig


def _stem(path_stem: str | Path) -> Path:
    p = Path(path_stem)
    if p.suffix.lower() in {".png", ".pdf"}:
        p = p.with_suffix("")
    return p


#: the figure file formats: ``"png"`` (raster, :data:`PNG_DPI`) and ``"pdf"`` (vector)
FORMATS: tuple[str, ...] = ("png", "pdf")
#: what the Python API writes unless told otherwise (the CLI writes PNG only without --pdf)
DEFAULT_FORMATS: tuple[str, ...] = ("png", "pdf")


def _check_formats(formats: Sequence[str] | str) -> tuple[str, ...]:
    """``formats`` as a tuple of distinct names from :data:`FORMATS` (a bare string is one
    name); raises ValueError naming ``formats``, the value and the allowed names otherwise."""
    allowed = "allowed: " + ", ".join(repr(f) for f in FORMATS)
    names = (formats,) if isinstance(formats, str) else formats
    try:
        names = tuple(names)
    except TypeError:
        raise ValueError(f"formats = {formats!r}: not a sequence of format names; "
                         f"{allowed}") from None
    for name in names:
        if name not in FORMATS:
            raise ValueError(f"formats = {formats!r}: unknown figure format {name!r}; {allowed}")
    if not names:
        raise ValueError(f"formats = {formats!r}: name at least one format; {allowed}")
    if len(set(names)) != len(names):
        raise ValueError(f"formats = {formats!r}: each format at most once; {allowed}")
    return names


def _save(fig: Figure, path_stem: str | Path,
          formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write ``<stem>.<format>`` for each of ``formats`` (``"png"``: 150 dpi, ``"pdf"``:
    vector) and release the figure (also on error). Returns the paths written, in the order
    of ``formats``; raises ValueError for an unknown format before writing anything."""
    try:
        names = _check_formats(formats)
        stem = _stem(path_stem)
        stem.parent.mkdir(parents=True, exist_ok=True)
        paths = []
        with _style():
            _economise(fig)
            for name in names:
                path = stem.parent / f"{stem.name}.{name}"
                _write(fig, path, name)
                paths.append(path)
                # the layout found for the first file is in figure fractions: reuse it for the
                # next instead of re-solving it (text extents barely depend on the dpi)
                if fig.get_layout_engine() is not None:
                    fig.set_layout_engine("none")
    finally:
        _close(fig)
    return paths


def _write(fig: Figure, path: Path, name: str) -> None:
    if name == "png":
        fig.savefig(path, dpi=PNG_DPI, format="png")
    else:  # no creation date: the PDF bytes depend on the data only
        fig.savefig(path, format="pdf", metadata={"Creator": "twinlift", "CreationDate": None})


# --------------------------------------------------------------------------- drawing economy
# Each draw lays out every tick label several times (constrained layout, title placement);
# these skip work whose result is known in advance. Both run on the finished figure, when the
# view limits are final.

#: a log axis spanning more decades than this gets no minor ticks (2..9 x 10^k): dozens of
#: unlabelled marks per panel that cost a full tick layout each draw and read as clutter
MINOR_TICK_MAX_DECADES = 3.0


def _economise(fig: Figure) -> None:
    """Prune minor ticks of wide log axes and fix titles that cannot move (see below)."""
    for ax in fig.axes:
        if ax.name != "rectilinear":  # 3-D axes place their labels themselves
            continue
        for axis in (ax.xaxis, ax.yaxis):
            if _log_decades(axis) > MINOR_TICK_MAX_DECADES:
                axis.set_minor_locator(NullLocator())
        _pin_title(ax)


def _log_decades(axis: Any) -> float:
    """Decades spanned by a log axis' view interval (0 for other scales)."""
    if axis.get_scale() != "log":
        return 0.0
    lo, hi = sorted(axis.get_view_interval())
    return math.log10(hi / lo) if lo > 0 and math.isfinite(hi / lo) else 0.0


def _pin_title(ax: Any) -> None:
    """Skip matplotlib's per-draw title placement where it would keep the title at ``y = 1``.

    Every draw (three per saved figure with constrained layout) lays out the y tick labels
    again only to see whether an offset text (``1e-7``, ``+1.5``) at the top of the y axis or
    an x axis drawn on top push the title up. Without either the title stays where it is, so
    the placement is switched off: the same pixels (tests/test_figure_formats.py), a quarter to
    a third less drawing time for Figure 2. Axes with children or twins are left alone.
    """
    # None/True: automatic; False: fixed already; missing: a matplotlib without it, leave alone
    if ax.child_axes or getattr(ax, "_autotitlepos", False) is False:
        return
    twins = getattr(ax, "_twinned_axes", None)
    if twins is None or len(twins.get_siblings(ax)) > 1:
        return
    if _x_axis_on_top(ax) or _offset_text_possible(ax.yaxis):
        return
    ax._autotitlepos = False


def _x_axis_on_top(ax: Any) -> bool:
    """Whether the x axis draws anything above the axes: ticks, tick labels or its label."""
    if ax.xaxis.get_label_position() == "top":
        return True
    # matplotlib decides the same way from the first major and minor tick
    firsts = (ax.xaxis.majorTicks[0], ax.xaxis.minorTicks[0])
    return any(t.tick2line.get_visible() or t.label2.get_visible() for t in firsts)


def _offset_text_possible(axis: Any) -> bool:
    """Whether the axis' major formatter may show an offset text at the current view limits.

    Log formatters and formatters without an offset never do; a :class:`ScalarFormatter`
    does not when the view contains 0 (no additive offset) and its largest magnitude lies
    well inside the sci-notation limits (``axes.formatter.limits``, default 10^-5, 10^6):
    in [1e-3, 1e5), so that the largest tick (at least a tenth of it) is in [1e-4, 1e5).
    """
    fmt = axis.get_major_formatter()
    if isinstance(fmt, LogFormatter):
        return False
    if isinstance(fmt, FuncFormatter):  # a fixed offset string, '' unless set
        return bool(fmt.get_offset())
    if not isinstance(fmt, ScalarFormatter):
        return type(fmt).get_offset is not Formatter.get_offset
    lo, hi = sorted(axis.get_view_interval())
    if not lo <= 0.0 <= hi:
        return True
    low_exp, high_exp = mpl.rcParams["axes.formatter.limits"]
    biggest = max(abs(lo), abs(hi))
    return not (10.0 ** (low_exp + 2) <= biggest < 10.0 ** (high_exp - 1))


def _close(fig: Figure) -> None:
    """Release a figure's artists (Figure objects are not in pyplot's registry)."""
    fig.clear()
    fig.canvas = None  # type: ignore[assignment]  # break the figure <-> canvas cycle
