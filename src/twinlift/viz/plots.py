"""Publication figures for twinlift simulation results.

Every public function takes a *duck-typed* result object (nothing from
``twinlift`` is imported here), builds a :class:`matplotlib.figure.Figure`
directly (no ``pyplot``, so no global figure registry and no backend
switching), writes a 150-dpi PNG and a vector PDF, and releases the figure.

The attributes read from a result are::

    result.t               (n,)       time [s]
    result.errors          mapping    e_x, e_v, e_qr, e_wr, e_q1, e_w1, e_q2, e_w2 -> (n,)
    result.inputs          (n, 2, 3)  thrust forces u_1, u_2 [N]
    result.tensions        (n, 2)     cable tensions T_1, T_2 [N]
    result.states          mapping    at least "x_r" (n, 3) [m]
    result.quad_positions  (n, 2, 3)  quadrotor positions [m]
    result.reference       mapping    "x_d" (n, 3) [m]
    result.events          list of objects with .time, .kind, .message (.fatal optional)
    result.scenario.name   str

Model-specific figures read optional series (``None`` when the model does not record them;
the figure then raises :class:`ValueError`)::

    result.cables           (n, 2, 2)  elastic: cable lengths l_j [m] and rates dl_j/dt [m/s]
    result.scenario.params.L_c           rest length [m]
    result.scenario.cable.stiffness_and_damping(m_Q) -> (k [N/m], c [N s/m])
    result.applied_forces   (n, 2, 3)  attitude layer: applied forces f_j R_j e3 [N]
    result.attitude_errors  (n, 2, 2)  attitude layer: |e_Rj| [-] and |e_Omega_j| [rad/s]

Each figure has a ``_build_*`` function returning the Figure (for tests and
interactive use) and a public function that saves it and returns the paths.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, MaxNLocator

__all__ = [
    "BLUE",
    "RED",
    "GREEN",
    "GOLD",
    "ERROR_UNITS",
    "figure2_errors",
    "figure3_paths",
    "tension_plot",
    "cable_stretch_plot",
    "thrust_plot",
    "attitude_error_plot",
    "paper_figures",
    "model_figures",
    "applicable_figures",
    "compare_runs",
]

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

_ERROR_TITLES: dict[str, str] = {
    "e_x": "Rod position",
    "e_qr": "Rod attitude",
    "e_q1": "Cable 1 direction",
    "e_q2": "Cable 2 direction",
    "e_v": "Rod velocity",
    "e_wr": "Rod angular velocity",
    "e_w1": "Cable 1 angular velocity",
    "e_w2": "Cable 2 angular velocity",
}

# (position/attitude key, velocity key, panel title) for the four error panels
_FIG2_PAIRS: tuple[tuple[str, str, str], ...] = (
    ("e_x", "e_v", "Rod position and velocity"),
    ("e_qr", "e_wr", "Rod attitude and angular velocity"),
    ("e_q1", "e_w1", "Cable 1 direction and angular velocity"),
    ("e_q2", "e_w2", "Cable 2 direction and angular velocity"),
)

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


# --------------------------------------------------------------------------- data access


def _arr(x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a)):
        a = np.where(np.isfinite(a), a, np.nan)
    return a


def _time(result: Any) -> np.ndarray:
    return _arr(result.t).reshape(-1)


def _scenario_name(result: Any) -> str:
    sc = getattr(result, "scenario", None)
    name = getattr(sc, "name", None) if sc is not None else None
    if name is None and isinstance(sc, str):
        name = sc
    return str(name) if name else "unnamed"


def _xlim(t: np.ndarray, t_max: float | None) -> tuple[float, float]:
    lo, hi = float(np.nanmin(t)), float(np.nanmax(t))
    if t_max is not None and lo < t_max < hi:
        hi = float(t_max)
    return lo, hi


def _titled(text: str, result: Any) -> str:
    return f"{text} \u2014 scenario \u201c{_scenario_name(result)}\u201d"


def _error(result: Any, key: str, n: int) -> np.ndarray | None:
    errors = getattr(result, "errors", None) or {}
    if key not in errors:
        return None
    e = _arr(errors[key])
    if e.ndim > 1:  # tolerate vector errors: plot their norm
        e = np.linalg.norm(e.reshape(e.shape[0], -1), axis=1)
    return e[:n]


def _thrust_norms(result: Any) -> np.ndarray:
    u = _arr(result.inputs)
    return np.linalg.norm(u, axis=-1)  # (n, 2)


def _events(result: Any, t: np.ndarray) -> list[Any]:
    evs = list(getattr(result, "events", None) or [])
    if t.size == 0:
        return []
    lo, hi = float(np.nanmin(t)), float(np.nanmax(t))
    out = []
    for ev in evs:
        try:
            et = float(ev.time)
        except (AttributeError, TypeError, ValueError):
            continue
        if math.isfinite(et) and lo <= et <= hi:
            out.append(ev)
    return sorted(out, key=lambda e: float(e.time))


def _short(kind: Any, width: int = 16) -> str:
    s = str(kind if kind is not None else "event").replace("_", " ").strip() or "event"
    return s if len(s) <= width else s[: width - 1] + "\u2026"


# --------------------------------------------------------------------------- helpers


def _positive(y: np.ndarray) -> np.ndarray:
    """Values for a log axis: non-positive entries become NaN (gaps, not -inf)."""
    y = np.array(y, dtype=float)
    y[~(y > 0)] = np.nan
    return y


def _log_floor(ax: Any, arrays: Iterable[np.ndarray], quantile: float = 0.0) -> None:
    """Limit a log axis to ``_LOG_FLOOR_DECADES`` below the peak so round-off noise
    near zero does not flatten the convergence curve. ``quantile > 0`` takes the lower
    end from that quantile of each curve instead of its minimum (a few round-off samples,
    e.g. an exactly aligned start, then do not stretch the axis)."""
    peaks, mins = [], []
    for a in arrays:
        a = a[np.isfinite(a) & (a > 0)]
        if a.size:
            peaks.append(a.max())
            mins.append(np.quantile(a, quantile) if quantile > 0 else a.min())
    if not peaks:
        return
    peak, lo = max(peaks), min(mins)
    bottom = max(lo / 2.0, peak * 10.0 ** (-_LOG_FLOOR_DECADES))
    ax.set_ylim(bottom=bottom, top=peak * 2.0)


#: beyond this many events, only the first of each kind and every fatal one get a line
MAX_EVENT_LINES = 40


def _select_events(events: Sequence[Any]) -> tuple[list[Any], int]:
    """Events to draw and how many were left out (long runs may record hundreds of
    tension sign changes; a line for each would bury the curves)."""
    if len(events) <= MAX_EVENT_LINES:
        return list(events), 0
    seen: set[str] = set()
    keep = []
    for ev in events:
        kind = str(getattr(ev, "kind", ""))
        if kind not in seen or bool(getattr(ev, "fatal", False)):
            seen.add(kind)
            keep.append(ev)
    keep = keep[:MAX_EVENT_LINES]
    return keep, len(events) - len(keep)


#: event kinds that mean a cable stopped pulling (drawn in :data:`SLACK_EVENT_COLOR`)
SLACK_EVENT_KINDS = frozenset({"cable_slack", "tension_negative"})
SLACK_EVENT_COLOR = "#b5413a"
#: room a rotated event label takes, as a fraction of the time span
_EVENT_LABEL_WIDTH = 0.022


def _merge_simultaneous(events: Sequence[Any]) -> list[Any]:
    """One entry per (kind, time): both cables going slack at the same sample is one marker."""
    out: list[Any] = []
    seen: set[tuple[str, float]] = set()
    for ev in events:
        key = (str(getattr(ev, "kind", "")), float(ev.time))
        if key in seen and not bool(getattr(ev, "fatal", False)):
            continue
        seen.add(key)
        out.append(ev)
    return out


def _event_color(ev: Any) -> str:
    if bool(getattr(ev, "fatal", False)):
        return "black"
    if str(getattr(ev, "kind", "")) in SLACK_EVENT_KINDS:
        return SLACK_EVENT_COLOR
    return EVENT_COLOR


def _draw_events(ax: Any, events: Sequence[Any], *, label: bool, t_span: float) -> None:
    """Vertical dashed lines at event times; short text labels on request.

    Lines carry ``gid="event"`` so they can be found programmatically; fatal events
    (``ev.fatal`` true, when present) are drawn in black and thicker, events where a cable
    stops pulling (:data:`SLACK_EVENT_KINDS`) in a muted red, all others in grey. Events
    of the same kind at the same time (e.g. both cables) share one line. A label sits left
    of its line (right of it at the left edge); when that side is taken by an earlier label
    it goes to the other side, or is left out when both are (the line is still drawn). With
    more than :data:`MAX_EVENT_LINES` events only the first of each kind and the fatal ones
    are drawn, and a note says how many were left out.
    """
    shown, left_out = _select_events(_merge_simultaneous(events))
    # data range of the curves already on the axes: labels at the left edge go right of their line
    x_lo = float(ax.dataLim.x0) if np.isfinite(ax.dataLim.x0) else -math.inf
    width = _EVENT_LABEL_WIDTH * t_span
    taken: list[tuple[float, float]] = []  # time intervals occupied by labels so far
    for ev in shown:
        et = float(ev.time)
        fatal = bool(getattr(ev, "fatal", False))
        color = _event_color(ev)
        line = ax.axvline(et, color=color, linestyle=(0, (4, 2.5)),
                          linewidth=1.1 if fatal else 0.9, alpha=0.9, zorder=1.5)
        line.set_gid("event")
        line.set_label(f"_event:{ev.kind}")
        if not label:
            continue
        sides = ("left", "right") if (et - x_lo) < width else ("right", "left")
        for ha in sides:
            box = (et, et + width) if ha == "left" else (et - width, et)
            if all(box[1] <= a or box[0] >= b for a, b in taken):
                break
        else:
            continue
        taken.append(box)
        ax.text(et, 0.97, " " + _short(getattr(ev, "kind", "event")) + " ", rotation=90,
                transform=ax.get_xaxis_transform(), ha=ha, va="top", fontsize=6.5,
                color=color, gid="event_label", clip_on=False, zorder=5,
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85, "pad": 0.6})
    if label and left_out:
        ax.text(0.01, 0.01, f"+{left_out} more events not marked", transform=ax.transAxes,
                ha="left", va="bottom", fontsize=6.5, color=EVENT_COLOR, gid="event_note")


def _unit(key: str) -> str:
    return ERROR_UNITS.get(key, "-")


def _norm_tex(key: str) -> str:
    return r"$\Vert " + _ERROR_TEX.get(key, key.replace("_", r"\_")) + r"\Vert$"


# --------------------------------------------------------------------------- Figure 2


def _build_figure2(result: Any, *, log: bool = False, title: str | None = None,
                   t_max: float | None = None) -> Figure:
    """The paper's Figure 2: error norms and thrust magnitudes against time (3x2 grid).

    Panels (row-major): rod position/velocity, rod attitude/angular velocity,
    cable 1, cable 2 (blue: position/attitude error, red: velocity error), then
    ``|u_1|`` and ``|u_2|``. ``log=True`` uses log y-axes for the error panels
    (the thrust panels stay linear: they converge to a non-zero steady state).
    ``title=None`` names the scenario; ``title=""`` omits the suptitle. ``t_max``
    limits the time axis (e.g. to the transient); the y-range still follows all data.
    """
    t = _time(result)
    n = t.size
    unorm = _thrust_norms(result)[:n]
    events = _events(result, t)
    if n and t_max is not None:
        events = [ev for ev in events if float(ev.time) <= t_max]
    t_span = (_xlim(t, t_max)[1] - _xlim(t, t_max)[0]) if n else 1.0

    with _style():
        fig = _new_figure(figsize=(7.2, 7.6), layout="constrained")
        axes = fig.subplots(3, 2, sharex=True)
        for k, (kp, kv, ptitle) in enumerate(_FIG2_PAIRS):
            ax = axes[k // 2, k % 2]
            plotted = []
            for key, color in ((kp, BLUE), (kv, RED)):
                y = _error(result, key, n)
                if y is None:
                    continue
                yy = _positive(y) if log else y
                ax.plot(t[: yy.size], yy, color=color, label=f"{_norm_tex(key)} [{_unit(key)}]",
                        gid=key)
                plotted.append(yy)
            if not plotted:
                ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center",
                        color="0.5")
            ax.set_title(ptitle)
            ax.set_ylabel(f"{_norm_tex(kp)} [{_unit(kp)}], {_norm_tex(kv)} [{_unit(kv)}]")
            if log:
                ax.set_yscale("log")
                _log_floor(ax, plotted)
            else:
                ax.set_ylim(bottom=0.0)
            ax.legend(loc="upper right")
        for j, color in enumerate((GREEN, GOLD)):
            ax = axes[2, j]
            ax.plot(t, unorm[:, j], color=color, label=rf"$\Vert u_{j + 1}\Vert$", gid=f"u_{j + 1}")
            ax.set_title(f"Thrust magnitude, quadrotor {j + 1}")
            ax.set_ylabel(rf"$\Vert u_{j + 1}\Vert$ [N]")
            lo, hi = np.nanmin(unorm[:, j], initial=np.inf), np.nanmax(unorm[:, j], initial=0.0)
            if np.isfinite(lo) and lo >= 0 and hi > 0:
                ax.set_ylim(bottom=0.0, top=hi * 1.08)
            ax.legend(loc="upper right")
        for r in range(3):
            for c in range(2):
                ax = axes[r, c]
                _draw_events(ax, events, label=(r == 0), t_span=t_span)
                if n:
                    ax.set_xlim(*_xlim(t, t_max))
        for ax in axes[2]:
            ax.set_xlabel("time $t$ [s]")
        if title is None:
            title = _titled("Configuration errors and control magnitude", result)
        if title:
            fig.suptitle(title, fontsize=10.5)
    return fig


def figure2_errors(result: Any, path_stem: str | Path, *, log: bool = False,
                   title: str | None = None, t_max: float | None = None) -> list[Path]:
    """Write the paper's Figure 2 to ``<path_stem>.png`` and ``<path_stem>.pdf``.

    See :func:`_build_figure2` for the layout. Returns ``[png_path, pdf_path]``.
    """
    return _save(_build_figure2(result, log=log, title=title, t_max=t_max), path_stem)


# --------------------------------------------------------------------------- Figure 3

#: (elevation, azimuth) of the 3-D views; the paper shows two views side by side
DEFAULT_VIEWS: tuple[tuple[float, float], ...] = ((24.0, -58.0), (16.0, -128.0))


def _box(points: Sequence[np.ndarray], floor_frac: float = 0.2,
         pad_frac: float = 0.06) -> tuple[np.ndarray, np.ndarray]:
    """Axis limits and box aspect from the data: ranges below ``floor_frac`` of the
    largest range are widened so a flat path does not collapse the box."""
    allp = np.concatenate([p.reshape(-1, 3) for p in points if p.size], axis=0)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    if allp.size == 0:
        return np.array([[-1.0, 1.0]] * 3), np.ones(3)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    rng = hi - lo
    big = max(float(rng.max()), 1e-3)
    rng = np.maximum(rng, floor_frac * big)
    mid = 0.5 * (lo + hi)
    half = 0.5 * rng * (1.0 + 2.0 * pad_frac)
    lims = np.stack([mid - half, mid + half], axis=1)
    return lims, 2.0 * half


def _build_figure3(result: Any, *, title: str | None = None,
                   views: Sequence[tuple[float, float]] = DEFAULT_VIEWS) -> Figure:
    """The paper's Figure 3: 3-D paths of the rod centre (blue), the desired rod
    path (red, dashed), quadrotor 1 (green) and quadrotor 2 (gold). Open circles
    mark the start, filled markers the final positions (large filled markers for
    the quadrotors, as in the paper). One 3-D panel per entry of ``views``.
    """
    x_r = _arr(result.states["x_r"]).reshape(-1, 3)
    ref = getattr(result, "reference", None) or {}
    x_d = _arr(ref["x_d"]).reshape(-1, 3) if "x_d" in ref else np.empty((0, 3))
    qp = _arr(result.quad_positions).reshape(-1, 2, 3)
    q1, q2 = qp[:, 0, :], qp[:, 1, :]
    lims, aspect = _box([x_r, x_d, q1, q2])

    curves = (
        ("rod centre $x_r$", x_r, BLUE, "-", 1.6, "x_r"),
        ("desired $\\tilde{x}$", x_d, RED, (0, (5, 2.5)), 1.3, "x_d"),
        ("quadrotor 1", q1, GREEN, "-", 1.3, "quad1"),
        ("quadrotor 2", q2, GOLD, "-", 1.3, "quad2"),
    )

    nv = max(1, len(views))
    with _style():
        fig = _new_figure(figsize=(5.0 * nv + 0.4, 3.9))
        axes = []
        for i, (elev, azim) in enumerate(views or DEFAULT_VIEWS[:1]):
            ax = fig.add_subplot(1, nv, i + 1, projection="3d")
            axes.append(ax)
            for label, p, color, ls, lw, gid in curves:
                if p.shape[0] == 0:
                    continue
                ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color, linestyle=ls, linewidth=lw,
                        label=label, gid=gid)
                ok = np.all(np.isfinite(p), axis=1)
                if not ok.any():
                    continue
                first, last = p[np.argmax(ok)], p[len(ok) - 1 - np.argmax(ok[::-1])]
                if gid == "x_d":  # the reference: a small cross at its final point only
                    ax.scatter(*last, s=34, color=color, marker="x", linewidths=1.4,
                               depthshade=False, zorder=7, gid=f"{gid}_final")
                    continue
                ax.scatter(*first, s=22, facecolors="white", edgecolors=color, linewidths=1.2,
                           depthshade=False, zorder=5, gid=f"{gid}_start")
                big = gid.startswith("quad")
                ax.scatter(*last, s=70 if big else 30, color=color,
                           edgecolors="black" if big else color, linewidths=0.8,
                           marker="o", depthshade=False, zorder=6, gid=f"{gid}_final")
            ax.set_xlim(*lims[0])
            ax.set_ylim(*lims[1])
            ax.set_zlim(*lims[2])
            ax.set_box_aspect(tuple(aspect / aspect.max()), zoom=1.12)
            ax.set_xlabel("$x$ [m]", labelpad=2)
            ax.set_ylabel("$y$ [m]", labelpad=2)
            ax.zaxis.set_rotate_label(False)
            ax.set_zlabel("$z$ [m]", labelpad=4, rotation=90)
            ax.view_init(elev=elev, azim=azim)
            ax.tick_params(pad=0.5)
            for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
                axis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
            for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
                axis.pane.set_facecolor((0.97, 0.97, 0.97, 1.0))
                axis.pane.set_edgecolor("0.75")
        handles = [Line2D([], [], color=c, linestyle=ls, linewidth=lw, label=lab)
                   for lab, _p, c, ls, lw, _g in curves]
        handles += [
            Line2D([], [], linestyle="none", marker="o", markerfacecolor="white",
                   markeredgecolor="0.2", markersize=5, label="start"),
            Line2D([], [], linestyle="none", marker="o", markerfacecolor="0.3",
                   markeredgecolor="black", markersize=7, label="final position"),
        ]
        fig.legend(handles=handles, loc="lower center", ncol=6, frameon=False,
                   bbox_to_anchor=(0.5, 0.0))
        if title is None:
            title = _titled("Load and quadrotor paths", result)
        top = 0.98
        if title:
            fig.suptitle(title, fontsize=10.5, y=0.985)
            top = 0.93
        fig.subplots_adjust(left=0.0, right=0.98, bottom=0.08, top=top, wspace=0.04)
    return fig


def figure3_paths(result: Any, path_stem: str | Path, *, title: str | None = None,
                  views: Sequence[tuple[float, float]] = DEFAULT_VIEWS) -> list[Path]:
    """Write the paper's Figure 3 (3-D paths) as PNG and PDF; returns the paths."""
    return _save(_build_figure3(result, title=title, views=views), path_stem)


# --------------------------------------------------------------------------- tensions


def _build_tension(result: Any, *, title: str | None = None) -> Figure:
    """Cable tensions ``T_1`` (green) and ``T_2`` (gold) against time, with the zero
    line, a red band below zero (a cable cannot push), light red time bands where some
    cable does not pull (``T_j <= 0``: slack, or a taut-cable model predicting a push),
    event markers and the minimum tension annotated."""
    t = _time(result)
    n = t.size
    T = _arr(result.tensions).reshape(-1, 2)[:n]
    events = _events(result, t)
    t_span = float(np.nanmax(t) - np.nanmin(t)) if n else 1.0
    with _style():
        fig = _new_figure(figsize=(7.0, 3.4), layout="constrained")
        ax = fig.add_subplot(1, 1, 1)
        # T_2 dashed: with a symmetric load the two curves coincide and T_1 must stay visible
        for j, (color, ls) in enumerate(((GREEN, "-"), (GOLD, (0, (5, 2.5))))):
            ax.plot(t, T[:, j], color=color, linestyle=ls, label=f"$T_{j + 1}$", gid=f"T_{j + 1}")
        ax.axhline(0.0, color="black", linewidth=0.9, zorder=2, gid="zero")
        slack = _shade_slack(ax, t, T, legend=True)
        if n:
            ax.set_xlim(float(np.nanmin(t)), float(np.nanmax(t)))
        _draw_events(ax, events, label=True, t_span=t_span)
        ax.set_xlabel("time $t$ [s]")
        ax.set_ylabel("cable tension [N]")
        if np.isfinite(T).any():
            flat = np.where(np.isfinite(T), T, np.inf)
            i, j = np.unravel_index(int(np.argmin(flat)), flat.shape)
            tmin, vmin = float(t[i]), float(T[i, j])
            ax.plot([tmin], [vmin], marker="o", markersize=5, color="black", zorder=4,
                    linestyle="none", gid="min_tension")
            right_half = (tmin - float(np.nanmin(t))) > 0.5 * t_span
            ax.annotate(f"min $T_{j + 1}$ = {vmin:.3g} N at t = {tmin:.3g} s",
                        xy=(tmin, vmin), xytext=(-20 if right_half else 20, 18),
                        textcoords="offset points", ha="right" if right_half else "left",
                        va="bottom", fontsize=8,
                        arrowprops={"arrowstyle": "-|>", "color": "0.2", "linewidth": 0.8},
                        bbox={"boxstyle": "round,pad=0.25", "facecolor": "white",
                              "edgecolor": "0.7"},
                        gid="min_tension_label")
        lo, hi = ax.get_ylim()
        span = hi - lo
        if lo > -0.05 * span:
            lo = -0.05 * span
        hi = hi + 0.12 * span  # room for the annotation / event labels
        ax.axhspan(lo, 0.0, color=RED, alpha=0.07, linewidth=0, zorder=0, gid="slack_band")
        ax.set_ylim(lo, hi)
        ax.legend(loc="upper right", ncol=3 if slack else 2)
        if title is None:
            title = _titled("Cable tensions", result)
        if title:
            ax.set_title(title)
    return fig


def tension_plot(result: Any, path_stem: str | Path, *, title: str | None = None) -> list[Path]:
    """Write the cable-tension plot as PNG and PDF; returns the paths."""
    return _save(_build_tension(result, title=title), path_stem)


# --------------------------------------------------------------------------- model-specific

#: darker shades of the quadrotor colours, for reference / applied curves drawn over them
GREEN_DARK = "#145a14"
GOLD_DARK = "#7a5c00"
_QUAD_COLORS = ((GREEN, GREEN_DARK), (GOLD, GOLD_DARK))


def _optional(result: Any, name: str, func: str, needs: str) -> np.ndarray:
    """An optional series, or a ValueError saying which kind of run the figure needs."""
    value = getattr(result, name, None)
    if value is None:
        sc = getattr(result, "scenario", None)
        model = getattr(sc, "model", None)
        att = getattr(getattr(sc, "attitude", None), "enabled", None)
        what = f"scenario \u201c{_scenario_name(result)}\u201d"
        if model is not None:
            what += f", model {model!r}"
        if att is not None:
            what += f", attitude layer {'on' if att else 'off'}"
        raise ValueError(f"{func} needs {needs}; this run has no result.{name} ({what})")
    return _arr(value)


def _spans(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Time intervals where ``mask`` holds (sample-based; a run ending in the last sample
    extends to it, a one-sample run to the next sample)."""
    out: list[tuple[float, float]] = []
    m = np.asarray(mask, dtype=bool)
    if t.size == 0 or not m.any():
        return out
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m.view(np.int8), [0]])))
    for i0, i1 in zip(edges[::2], edges[1::2], strict=True):
        t0 = float(t[i0])
        t1 = float(t[min(i1, t.size - 1)])
        out.append((t0, t1))
    return out


def _shade_slack(ax: Any, t: np.ndarray, tensions: np.ndarray, *, legend: bool) -> bool:
    """Light red bands where some cable does not pull (T_j <= 0); True if any was drawn."""
    slack = np.any(~(tensions > 0.0), axis=1) & np.all(np.isfinite(tensions), axis=1)
    spans = _spans(t, slack)
    for i, (t0, t1) in enumerate(spans):
        ax.axvspan(t0, t1, color=RED, alpha=0.08, linewidth=0, zorder=0, gid="slack_span",
                   label=r"slack ($T_j \leq 0$)" if (legend and i == 0) else None)
    return bool(spans)


def _time_axes(axes: Iterable[Any], t: np.ndarray, events: Sequence[Any], t_span: float,
               label_row: Sequence[Any]) -> None:
    """Events on every panel (labelled on ``label_row``) and the time range of the run."""
    for ax in axes:
        _draw_events(ax, events, label=any(ax is a for a in label_row), t_span=t_span)
        if t.size:
            ax.set_xlim(float(np.nanmin(t)), float(np.nanmax(t)))


def _t_span(t: np.ndarray) -> float:
    if t.size < 2:
        return 1.0
    span = float(np.nanmax(t) - np.nanmin(t))
    return span if span > 0 else 1.0


def _nice_ceil(x: float) -> float:
    """The smallest of 1, 2, 5 x 10^k not below ``x`` (x > 0)."""
    e = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10.0**e >= x * (1 - 1e-12):
            return m * 10.0**e
    return 10.0 ** (e + 1)


def _cable_constants(result: Any, stiffness: float | None) -> tuple[float, float | None]:
    """``(L_c [m], k [N/m] or None)`` from the scenario (``stiffness`` overrides ``k``)."""
    sc = getattr(result, "scenario", None)
    params = getattr(sc, "params", None)
    L_c = getattr(params, "L_c", None)
    if L_c is None:
        raise ValueError("cable_stretch_plot needs the rest length result.scenario.params.L_c")
    k = stiffness
    if k is None:
        cable = getattr(sc, "cable", None)
        m_Q = getattr(params, "m_Q", None)
        if cable is not None and hasattr(cable, "stiffness_and_damping") and m_Q is not None:
            k = float(cable.stiffness_and_damping(m_Q)[0])
    return float(L_c), (None if k is None else float(k))


#: a stretch axis switches to symlog when the cables go slacker than this many times the
#: largest stretch (a drop test: metres of slack against a millimetre of stretch)
SYMLOG_RATIO = 8.0


def _build_cable_stretch(result: Any, *, title: str | None = None,
                         stiffness: float | None = None) -> Figure:
    """Elastic cables: stretch ``l_j - L_c`` in mm (solid) with the static stretch ``T_j/k``
    (dark dashed: the stretch a spring without damping would need for the same tension), and
    the stretch rate ``dl_j/dt`` below (mm/s or m/s, whichever reads better). Red bands mark
    where a cable does not pull (T_j <= 0); event markers as everywhere. When the cables go
    much slacker than they ever stretch (see :data:`SYMLOG_RATIO`) the stretch axis is
    symmetric-log, linear within the stretch range. ``stiffness`` (N/m) overrides the
    scenario's ``k``; without either the ``T_j/k`` curves are left out.

    Raises ValueError for runs without cable lengths (the reduced model).
    """
    cables = _optional(result, "cables", "cable_stretch_plot",
                       "an elastic run (model = \"elastic\")").reshape(-1, 2, 2)
    L_c, k = _cable_constants(result, stiffness)
    t = _time(result)
    n = min(t.size, cables.shape[0])
    t, cables = t[:n], cables[:n]
    T = _arr(result.tensions).reshape(-1, 2)[:n]
    stretch = 1e3 * (cables[:, :, 0] - L_c)  # mm
    static = 1e3 * T / k if k else None
    rate = cables[:, :, 1]
    rmax = float(np.nanmax(np.abs(rate), initial=0.0)) if np.isfinite(rate).any() else 0.0
    rate_scale, rate_unit = (1e3, "mm/s") if rmax < 0.1 else (1.0, "m/s")
    events = _events(result, t)
    t_span = _t_span(t)

    with _style():
        fig = _new_figure(figsize=(7.0, 5.4), layout="constrained")
        ax, axr = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
        ax.axhline(0.0, color="black", linewidth=0.8, zorder=2, gid="rest_length")
        axr.axhline(0.0, color="black", linewidth=0.8, zorder=2, gid="zero_rate")
        slack = _shade_slack(ax, t, T, legend=False)
        _shade_slack(axr, t, T, legend=False)
        handles: list[Any] = []
        # cable 1 wide underneath, cable 2 narrow on top: both visible when they coincide
        for j, ((color, _dark), lw) in enumerate(zip(_QUAD_COLORS, (2.2, 1.2), strict=True)):
            (h,) = ax.plot(t, stretch[:, j], color=color, linewidth=lw,
                           label=f"cable {j + 1}: $l_{j + 1} - L_c$, " + rf"$\dot l_{j + 1}$",
                           gid=f"stretch_{j + 1}", zorder=3 + j)
            handles.append(h)
            axr.plot(t, rate_scale * rate[:, j], color=color, linewidth=lw,
                     label=rf"$\dot l_{j + 1}$", gid=f"rate_{j + 1}", zorder=3 + j)
        if static is not None:
            for j, (_color, dark) in enumerate(_QUAD_COLORS):
                (h,) = ax.plot(t, static[:, j], color=dark, linewidth=0.9,
                               linestyle=(0, (4, 2)), label=f"static stretch $T_{j + 1}/k$",
                               gid=f"static_{j + 1}", zorder=5 + j)
                handles.append(h)
        if slack:
            handles.append(Patch(color=RED, alpha=0.15,
                                             label=r"cable slack ($T_j \leq 0$)"))

        finite = stretch[np.isfinite(stretch)]
        pos = float(finite.max(initial=0.0))
        top = pos
        if static is not None and np.isfinite(static).any():
            top = max(top, float(np.nanmax(static)))
        neg = float(-finite.min(initial=0.0))
        if top > 0 and neg > SYMLOG_RATIO * top:
            lin = _nice_ceil(pos if pos > 0 else top)
            ax.set_yscale("symlog", linthresh=lin, linscale=1.0)
            ax.set_ylim(-_nice_ceil(1.1 * neg), max(2.0 * lin, _nice_ceil(1.3 * top)))
            ax.yaxis.set_major_formatter(FuncFormatter(
                lambda v, _pos: f"{v:g}".replace("-", "\u2212")))
            ax.set_ylabel("cable stretch $l_j - L_c$ [mm]\n"
                          f"(symlog: linear within \u00b1{lin:g} mm)")
        else:
            lo, hi = ax.get_ylim()
            lo = min(lo, 0.0)
            ax.set_ylim(lo, hi + 0.06 * (hi - lo))
            ax.set_ylabel("cable stretch $l_j - L_c$ [mm]")
        axr.set_ylabel(rf"stretch rate $\dot l_j$ [{rate_unit}]")
        axr.set_xlabel("time $t$ [s]")
        _time_axes((ax, axr), t, events, t_span, label_row=(ax,))
        consts = f"$L_c$ = {L_c:g} m" + (f", $k$ = {k:.4g} N/m" if k else "")
        ax.set_title(f"Cable stretch ({consts})")
        axr.set_title("Stretch rate")
        fig.legend(handles=handles, loc="outside lower center", ncol=3 if slack else 2,
                   frameon=False)
        if title is None:
            title = _titled("Elastic cables", result)
        if title:
            fig.suptitle(title, fontsize=10.5)
    return fig


def cable_stretch_plot(result: Any, path_stem: str | Path, *, title: str | None = None,
                       stiffness: float | None = None) -> list[Path]:
    """Write the cable-stretch plot (elastic runs) as PNG and PDF; returns the paths.

    See :func:`_build_cable_stretch`; raises ValueError for a run without ``result.cables``.
    """
    return _save(_build_cable_stretch(result, title=title, stiffness=stiffness), path_stem)


def _thrust_angle_deg(u: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Angle between commanded and applied forces, degrees (atan2: accurate near 0)."""
    cross = np.linalg.norm(np.cross(u, f), axis=-1)
    dot = np.einsum("...c,...c->...", u, f)
    ang = np.degrees(np.arctan2(cross, dot))
    zero = (np.linalg.norm(u, axis=-1) == 0) | (np.linalg.norm(f, axis=-1) == 0)
    return np.where(zero, np.nan, ang)


#: the thrust axis turns logarithmic when the peak exceeds the median by this factor
#: (a diverging run: the blow-up would flatten everything before it)
AUTO_LOG_RATIO = 100.0


def _build_thrust(result: Any, *, title: str | None = None, log: bool | None = None) -> Figure:
    """Attitude layer: commanded ``|u_j|`` (solid) against the applied thrust
    ``f_j = |f_j R_j e3|`` (dark dashed) for each quadrotor, and below the angle between
    ``u_j`` and the applied force (the thrust axis lags the commanded direction). The
    thrust axis is logarithmic with ``log=True``, and by default (``log=None``) when the
    peak exceeds the median by :data:`AUTO_LOG_RATIO` (a diverging run).

    Raises ValueError for runs without ``result.applied_forces`` (no attitude layer).
    """
    applied = _optional(result, "applied_forces", "thrust_plot",
                        "a run with the attitude layer (attitude.enabled = true)")
    t = _time(result)
    applied = applied.reshape(-1, 2, 3)
    n = min(t.size, applied.shape[0])
    t, applied = t[:n], applied[:n]
    u = _arr(result.inputs).reshape(-1, 2, 3)[:n]
    unorm = np.linalg.norm(u, axis=-1)
    fnorm = np.linalg.norm(applied, axis=-1)
    angle = _thrust_angle_deg(u, applied)
    events = _events(result, t)
    t_span = _t_span(t)
    both = np.concatenate([unorm.ravel(), fnorm.ravel()])
    both = both[np.isfinite(both)]
    hi = float(both.max(initial=0.0))
    if log is None:
        med = float(np.median(both)) if both.size else 0.0
        log = bool(med > 0 and hi > AUTO_LOG_RATIO * med)

    with _style():
        fig = _new_figure(figsize=(7.2, 5.2), layout="constrained")
        fig.get_layout_engine().set(wspace=0.07)  # keep the two panels' tick labels apart
        axes = fig.subplots(2, 2, sharex=True, sharey="row",
                            gridspec_kw={"height_ratios": [3, 2]})
        handles: list[Any] = []
        for j, (color, dark) in enumerate(_QUAD_COLORS):
            ax, axa = axes[0, j], axes[1, j]
            handles += ax.plot(t, _positive(unorm[:, j]) if log else unorm[:, j], color=color,
                               linewidth=2.0, label=rf"commanded $\Vert u_{j + 1}\Vert$",
                               gid=f"u_{j + 1}")
            handles += ax.plot(t, _positive(fnorm[:, j]) if log else fnorm[:, j], color=dark,
                               linewidth=1.0, linestyle=(0, (4, 2)),
                               label=f"applied $f_{j + 1}$", gid=f"f_{j + 1}")
            axa.plot(t, angle[:, j], color=color, linewidth=1.4,
                     label=rf"$\angle(u_{j + 1}, f_{j + 1} R_{j + 1} e_3)$",
                     gid=f"angle_{j + 1}")
            ax.set_title(f"Quadrotor {j + 1} thrust")
            axa.set_title(rf"Angle between $u_{j + 1}$ and $f_{j + 1} R_{j + 1} e_3$")
            axa.set_xlabel("time $t$ [s]")
        if log:
            axes[0, 0].set_yscale("log")
            _log_floor(axes[0, 0], [unorm.ravel(), fnorm.ravel()])
        elif hi > 0:
            axes[0, 0].set_ylim(0.0, 1.1 * hi)
        ahi = float(np.nanmax(angle)) if np.isfinite(angle).any() else 0.0
        axes[1, 0].set_ylim(0.0, 1.1 * ahi if ahi > 0 else 1.0)
        axes[0, 0].set_ylabel("thrust [N]")
        axes[1, 0].set_ylabel("angle [deg]")
        _time_axes(axes.ravel(), t, events, t_span, label_row=tuple(axes[0]))
        fig.legend(handles=handles, loc="outside lower center", ncol=4, frameon=False)
        if title is None:
            title = _titled("Commanded and applied thrust", result)
        if title:
            fig.suptitle(title, fontsize=10.5)
    return fig


def thrust_plot(result: Any, path_stem: str | Path, *, title: str | None = None,
                log: bool | None = None) -> list[Path]:
    """Write the commanded-vs-applied thrust plot (attitude layer) as PNG and PDF.

    See :func:`_build_thrust`; raises ValueError for a run without ``result.applied_forces``.
    """
    return _save(_build_thrust(result, title=title, log=log), path_stem)


def _build_attitude_errors(result: Any, *, title: str | None = None,
                           log: bool = True) -> Figure:
    """Attitude layer: ``|e_Rj|`` (blue) and ``|e_Omega_j|`` (red) for each quadrotor,
    log y by default (limited to :data:`_LOG_FLOOR_DECADES` below the peak).

    Raises ValueError for runs without ``result.attitude_errors`` (no attitude layer).
    """
    att = _optional(result, "attitude_errors", "attitude_error_plot",
                    "a run with the attitude layer (attitude.enabled = true)")
    t = _time(result)
    att = att.reshape(-1, 2, 2)
    n = min(t.size, att.shape[0])
    t, att = t[:n], att[:n]
    events = _events(result, t)
    t_span = _t_span(t)

    with _style():
        fig = _new_figure(figsize=(7.2, 3.6), layout="constrained")
        fig.get_layout_engine().set(wspace=0.07)  # keep the two panels' tick labels apart
        axes = fig.subplots(1, 2, sharex=True, sharey=True)
        plotted = []
        for j, ax in enumerate(axes):
            eR = rf"$\Vert e_{{R_{j + 1}}}\Vert$"
            eW = rf"$\Vert e_{{\Omega_{j + 1}}}\Vert$"
            for i, (color, lab, unit, gid) in enumerate(
                    ((BLUE, eR, "-", f"e_R{j + 1}"), (RED, eW, "rad/s", f"e_W{j + 1}"))):
                y = _positive(att[:, j, i]) if log else att[:, j, i]
                ax.plot(t, y, color=color, label=f"{lab} [{unit}]", gid=gid)
                plotted.append(y)
            ax.set_title(f"Quadrotor {j + 1}: {eR}, {eW}")
            ax.set_xlabel("time $t$ [s]")
        handles = [Line2D([], [], color=BLUE, label=r"attitude error $\Vert e_{R_j}\Vert$ [-]"),
                   Line2D([], [], color=RED,
                          label=r"angular-velocity error $\Vert e_{\Omega_j}\Vert$ [rad/s]")]
        fig.legend(handles=handles, loc="outside lower center", ncol=2, frameon=False)
        if log:
            axes[0].set_yscale("log")
            _log_floor(axes[0], plotted, quantile=0.01)
        else:
            axes[0].set_ylim(bottom=0.0)
        axes[0].set_ylabel(r"$\Vert e_{R_j}\Vert$ [-], $\Vert e_{\Omega_j}\Vert$ [rad/s]")
        axes[1].set_ylabel("")
        _time_axes(axes, t, events, t_span, label_row=tuple(axes))
        if title is None:
            title = _titled("Attitude errors", result)
        if title:
            fig.suptitle(title, fontsize=10.5)
    return fig


def attitude_error_plot(result: Any, path_stem: str | Path, *, title: str | None = None,
                        log: bool = True) -> list[Path]:
    """Write the attitude-error plot (attitude layer) as PNG and PDF; returns the paths.

    See :func:`_build_attitude_errors`; raises ValueError for a run without
    ``result.attitude_errors``.
    """
    return _save(_build_attitude_errors(result, title=title, log=log), path_stem)


# --------------------------------------------------------------------------- bundles


def paper_figures(result: Any, out_dir: str | Path, *, log: bool = False) -> dict[str, list[Path]]:
    """Write ``figure2_errors.{png,pdf}`` and ``figure3_paths.{png,pdf}`` into
    ``out_dir`` (created if missing). Returns ``{"figure2_errors": [...],
    "figure3_paths": [...]}``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return {
        "figure2_errors": figure2_errors(
            result, out / "figure2_errors", log=log,
            title=_titled("Figure 2: configuration errors and control magnitude", result)),
        "figure3_paths": figure3_paths(
            result, out / "figure3_paths",
            title=_titled("Figure 3: load and quadrotor positions", result)),
    }


#: model_figures: file stem -> (writer, optional series the figure needs, or None for all runs)
MODEL_FIGURES: dict[str, tuple[Any, str | None]] = {
    "tensions": (tension_plot, None),
    "cable_stretch": (cable_stretch_plot, "cables"),
    "thrust": (thrust_plot, "applied_forces"),
    "attitude_errors": (attitude_error_plot, "attitude_errors"),
}


def applicable_figures(result: Any) -> list[str]:
    """The :data:`MODEL_FIGURES` that apply to ``result``: ``tensions`` always,
    ``cable_stretch`` for elastic runs, ``thrust`` and ``attitude_errors`` with the
    attitude layer (decided by which optional series the result holds)."""
    return [name for name, (_f, needs) in MODEL_FIGURES.items()
            if needs is None or getattr(result, needs, None) is not None]


def model_figures(result: Any, out_dir: str | Path) -> dict[str, list[Path]]:
    """Write every model figure that applies to the run (see :func:`applicable_figures`)
    into ``out_dir`` (created if missing) as ``tensions.{png,pdf}``,
    ``cable_stretch.{png,pdf}``, ``thrust.{png,pdf}`` and ``attitude_errors.{png,pdf}``.
    Returns ``{name: [png_path, pdf_path]}`` for the figures written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return {name: MODEL_FIGURES[name][0](result, out / name)
            for name in applicable_figures(result)}


def _build_compare(results: Sequence[Any], labels: Sequence[str],
                   keys: Sequence[str] = ("e_x", "e_qr", "e_q1"), *,
                   title: str | None = None) -> Figure:
    """Several runs' error norms, one log-y panel per key, one line per run."""
    results = list(results)
    labels = [str(s) for s in labels]
    if len(results) != len(labels):
        raise ValueError(f"{len(results)} results but {len(labels)} labels")
    if not keys:
        raise ValueError("keys must name at least one error")
    keys = list(keys)
    with _style():
        fig = _new_figure(figsize=(7.0, 1.1 + 2.1 * len(keys)), layout="constrained")
        axes = np.atleast_1d(fig.subplots(len(keys), 1, sharex=True, squeeze=False)[:, 0])
        colors = mpl.colormaps["tab10"].colors if len(results) <= 10 else \
            [mpl.colormaps["viridis"](x) for x in np.linspace(0, 0.95, len(results))]
        tmax = -math.inf
        tmin = math.inf
        for ax, key in zip(axes, keys, strict=True):
            plotted = []
            for r, (res, lab) in enumerate(zip(results, labels, strict=True)):
                t = _time(res)
                y = _error(res, key, t.size)
                if y is None or t.size == 0:
                    continue
                yy = _positive(y)
                ax.plot(t[: yy.size], yy, color=colors[r % len(colors)], label=lab,
                        gid=f"{key}:{lab}", linewidth=1.3)
                plotted.append(yy)
                tmin, tmax = min(tmin, float(np.nanmin(t))), max(tmax, float(np.nanmax(t)))
            ax.set_yscale("log")
            _log_floor(ax, plotted)
            ax.set_ylabel(f"{_norm_tex(key)} [{_unit(key)}]")
            ax.set_title(_ERROR_TITLES.get(key, key) + " error")
            if not plotted:
                ax.text(0.5, 0.5, f"no '{key}' data", transform=ax.transAxes, ha="center",
                        va="center", color="0.5")
        if math.isfinite(tmin) and tmax > tmin:
            axes[-1].set_xlim(tmin, tmax)
        axes[-1].set_xlabel("time $t$ [s]")
        axes[0].legend(loc="upper right", ncol=min(len(labels), 3))
        if title:
            fig.suptitle(title, fontsize=10.5)
    return fig


def compare_runs(results: Sequence[Any], labels: Sequence[str], path_stem: str | Path,
                 keys: Sequence[str] = ("e_x", "e_qr", "e_q1"), *,
                 title: str | None = None) -> list[Path]:
    """Write a comparison of several runs' error norms (log y, one panel per key)."""
    return _save(_build_compare(results, labels, keys, title=title), path_stem)

