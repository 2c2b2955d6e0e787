"""Figure style: colours, error units and labels, rc settings, creating and saving figures."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import matplotlib as mpl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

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


def _save(fig: Figure, path_stem: str | Path) -> list[Path]:
    """Write ``<stem>.png`` (150 dpi) and ``<stem>.pdf`` (vector) and release the figure."""
    stem = _stem(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    png = stem.parent / (stem.name + ".png")
    pdf = stem.parent / (stem.name + ".pdf")
    try:
        with _style():
            fig.savefig(png, dpi=PNG_DPI, format="png")
            # the layout found for the PNG is in figure fractions: reuse it for the PDF
            # instead of re-solving it (text extents barely depend on the dpi)
            if fig.get_layout_engine() is not None:
                fig.set_layout_engine("none")
            # no creation date: the PDF bytes depend on the data only
            fig.savefig(pdf, format="pdf", metadata={"Creator": "twinlift", "CreationDate": None})
    finally:
        _close(fig)
    return [png, pdf]


def _close(fig: Figure) -> None:
    """Release a figure's artists (Figure objects are not in pyplot's registry)."""
    fig.clear()
    fig.canvas = None  # type: ignore[assignment]  # break the figure <-> canvas cycle
