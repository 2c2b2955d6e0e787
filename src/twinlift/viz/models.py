"""Model figures: tensions, elastic stretch, attitude-layer thrust and errors, model_figures."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter

from .access import (
    _arr,
    _events,
    _scenario_name,
    _time,
    _titled,
)
from .axes import (
    _draw_events,
    _log_floor,
    _positive,
)
from .style import (
    BLUE,
    DEFAULT_FORMATS,
    GOLD,
    GREEN,
    RED,
    _check_formats,
    _new_figure,
    _save,
    _style,
)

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


def tension_plot(result: Any, path_stem: str | Path, *, title: str | None = None,
                 formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write the cable-tension plot as PNG and PDF (or the ``formats`` asked for); returns the
    paths in the order of ``formats``."""
    formats = _check_formats(formats)
    return _save(_build_tension(result, title=title), path_stem, formats)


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
                       stiffness: float | None = None,
                       formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write the cable-stretch plot (elastic runs) as PNG and PDF (or the ``formats`` asked
    for); returns the paths in the order of ``formats``.

    See :func:`_build_cable_stretch`; raises ValueError for a run without ``result.cables``.
    """
    formats = _check_formats(formats)
    return _save(_build_cable_stretch(result, title=title, stiffness=stiffness), path_stem,
                 formats)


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
                log: bool | None = None,
                formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write the commanded-vs-applied thrust plot (attitude layer) as PNG and PDF (or the
    ``formats`` asked for); returns the paths in the order of ``formats``.

    See :func:`_build_thrust`; raises ValueError for a run without ``result.applied_forces``.
    """
    formats = _check_formats(formats)
    return _save(_build_thrust(result, title=title, log=log), path_stem, formats)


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
                        log: bool = True,
                        formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write the attitude-error plot (attitude layer) as PNG and PDF (or the ``formats``
    asked for); returns the paths in the order of ``formats``.

    See :func:`_build_attitude_errors`; raises ValueError for a run without
    ``result.attitude_errors``.
    """
    formats = _check_formats(formats)
    return _save(_build_attitude_errors(result, title=title, log=log), path_stem, formats)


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


def model_figures(result: Any, out_dir: str | Path, *,
                  formats: Sequence[str] = DEFAULT_FORMATS) -> dict[str, list[Path]]:
    """Write every model figure that applies to the run (see :func:`applicable_figures`)
    into ``out_dir`` (created if missing) as ``tensions.{png,pdf}``,
    ``cable_stretch.{png,pdf}``, ``thrust.{png,pdf}`` and ``attitude_errors.{png,pdf}``, each
    in the ``formats`` asked for (default both). Returns ``{name: [paths in the order of
    formats]}`` for the figures written; ValueError for an unknown format (nothing written)."""
    formats = _check_formats(formats)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return {name: MODEL_FIGURES[name][0](result, out / name, formats=formats)
            for name in applicable_figures(result)}
