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
    result.events          list of objects with .time, .kind, .message
    result.scenario.name   str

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
from matplotlib.ticker import MaxNLocator

__all__ = [
    "BLUE",
    "RED",
    "GREEN",
    "GOLD",
    "ERROR_UNITS",
    "figure2_errors",
    "figure3_paths",
    "tension_plot",
    "paper_figures",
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


def _log_floor(ax: Any, arrays: Iterable[np.ndarray]) -> None:
    """Limit a log axis to ``_LOG_FLOOR_DECADES`` below the peak so round-off noise
    near zero does not flatten the convergence curve."""
    peaks, mins = [], []
    for a in arrays:
        a = a[np.isfinite(a) & (a > 0)]
        if a.size:
            peaks.append(a.max())
            mins.append(a.min())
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


def _draw_events(ax: Any, events: Sequence[Any], *, label: bool, t_span: float) -> None:
    """Vertical dashed lines at event times; short text labels on request.

    Lines carry ``gid="event"`` so they can be found programmatically; fatal events
    (``ev.fatal`` true, when present) are drawn darker. Labels that would collide with
    the previous one (closer than 4 % of the time span) are skipped; the line is still
    drawn. With more than :data:`MAX_EVENT_LINES` events only the first of each kind
    and the fatal ones are drawn, and a note says how many were left out.
    """
    shown, left_out = _select_events(events)
    last_labelled = -math.inf
    for ev in shown:
        et = float(ev.time)
        fatal = bool(getattr(ev, "fatal", False))
        line = ax.axvline(et, color="black" if fatal else EVENT_COLOR, linestyle=(0, (4, 2.5)),
                          linewidth=1.1 if fatal else 0.9, alpha=0.9, zorder=1.5)
        line.set_gid("event")
        line.set_label(f"_event:{ev.kind}")
        if label and (et - last_labelled) >= 0.04 * t_span:
            ax.text(et, 0.97, " " + _short(getattr(ev, "kind", "event")), rotation=90,
                    transform=ax.get_xaxis_transform(), ha="right", va="top", fontsize=6.5,
                    color="black" if fatal else EVENT_COLOR, gid="event_label", clip_on=False,
                    zorder=5,
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85, "pad": 0.6})
            last_labelled = et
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
    line, a red band below zero (a cable cannot push), event markers and the minimum
    tension annotated."""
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
        ax.legend(loc="upper right", ncol=2)
        if title is None:
            title = _titled("Cable tensions", result)
        if title:
            ax.set_title(title)
    return fig


def tension_plot(result: Any, path_stem: str | Path, *, title: str | None = None) -> list[Path]:
    """Write the cable-tension plot as PNG and PDF; returns the paths."""
    return _save(_build_tension(result, title=title), path_stem)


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

