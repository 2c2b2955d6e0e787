"""The paper's figures: Figure 2 (errors and thrust), Figure 3 (3-D paths), paper_figures."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from .access import (
    _arr,
    _error,
    _events,
    _thrust_norms,
    _time,
    _titled,
    _xlim,
)
from .axes import (
    _at_floor,
    _draw_events,
    _floor_note,
    _floor_of,
    _log_floor,
    _norm_tex,
    _positive,
    _unit,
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

# (position/attitude key, velocity key, panel title) for the four error panels
_FIG2_PAIRS: tuple[tuple[str, str, str], ...] = (
    ("e_x", "e_v", "Rod position and velocity"),
    ("e_qr", "e_wr", "Rod attitude and angular velocity"),
    ("e_q1", "e_w1", "Cable 1 direction and angular velocity"),
    ("e_q2", "e_w2", "Cable 2 direction and angular velocity"),
)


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
            series = [(key, color, y) for key, color in ((kp, BLUE), (kv, RED))
                      if (y := _error(result, key, n)) is not None]
            floor = _floor_of([y for _k, _c, y in series]) if log else None
            clipped = False
            for key, color, y in series:
                yy = y
                if log:
                    yy, low = _at_floor(y, floor)
                    clipped |= low
                ax.plot(t[: yy.size], yy, color=color, label=f"{_norm_tex(key)} [{_unit(key)}]",
                        gid=key)
            if not series:
                ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center",
                        color="0.5")
            ax.set_title(ptitle)
            ax.set_ylabel(f"{_norm_tex(kp)} [{_unit(kp)}], {_norm_tex(kv)} [{_unit(kv)}]")
            if log:
                ax.set_yscale("log")
                _log_floor(ax, [_positive(y) for _k, _c, y in series])
                if clipped:
                    _floor_note(ax, floor)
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
                   title: str | None = None, t_max: float | None = None,
                   formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write the paper's Figure 2 to ``<path_stem>.png`` and ``<path_stem>.pdf`` (or only the
    ``formats`` asked for: ``"png"``, ``"pdf"``).

    See :func:`_build_figure2` for the layout. Returns the paths in the order of ``formats``
    (``[png_path, pdf_path]`` by default); ValueError for an unknown format.
    """
    formats = _check_formats(formats)
    return _save(_build_figure2(result, log=log, title=title, t_max=t_max), path_stem, formats)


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


#: fractions of the run at which Figure 3 draws the rod and the cables (start, two
#: intermediate instants, final); snapped to the nearest recorded sample
ROD_SNAPSHOT_FRACTIONS: tuple[float, ...] = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)
ROD_COLOR = "0.12"
CABLE_COLOR = "0.45"
#: the rod's endpoints p_j = x_r + s_j L_r q_r (docs/equations.md §1)
ROD_SIGNS: tuple[float, float] = (-1.0, 1.0)


def snapshot_indices(t: np.ndarray,
                     fractions: Sequence[float] = ROD_SNAPSHOT_FRACTIONS) -> list[int]:
    """Sample indices (sorted, distinct) nearest to ``t_0 + f (t_end − t_0)`` for each ``f``."""
    t = np.asarray(t, dtype=float).reshape(-1)
    ok = np.flatnonzero(np.isfinite(t))
    if ok.size == 0:
        return []
    t0, t1 = float(t[ok[0]]), float(t[ok[-1]])
    out = {int(ok[np.argmin(np.abs(t[ok] - (t0 + f * (t1 - t0))))]) for f in fractions}
    return sorted(out)


def rod_endpoints(result: Any) -> np.ndarray | None:
    """Rod endpoints ``p_j = x_r + s_j L_r q_r`` (s_1 = −1, s_2 = +1): (n, 2, 3) m, or None
    when the result has no ``states["q_r"]`` or no ``scenario.params.L_r`` (half length, m)."""
    states = getattr(result, "states", None) or {}
    L_r = getattr(getattr(getattr(result, "scenario", None), "params", None), "L_r", None)
    if "q_r" not in states or L_r is None:
        return None
    x_r = _arr(states["x_r"]).reshape(-1, 3)
    q_r = _arr(states["q_r"]).reshape(-1, 3)
    n = min(x_r.shape[0], q_r.shape[0])
    return np.stack([x_r[:n] + s * float(L_r) * q_r[:n] for s in ROD_SIGNS], axis=1)


def _draw_rod_snapshots(ax: Any, t: np.ndarray, ends: np.ndarray, quads: np.ndarray,
                        indices: Sequence[int]) -> None:
    """The rod (thick, ``gid="rod"``) and both cables (thin, ``gid="cable"``: rod endpoint
    ``p_j`` to quadrotor ``x_Qj``) at the sample ``indices``, each rod labelled with its time."""
    for i in indices:
        if i >= ends.shape[0] or not np.all(np.isfinite(ends[i])):
            continue
        for j in range(2):
            if i < quads.shape[0] and np.all(np.isfinite(quads[i, j])):
                seg = np.stack([ends[i, j], quads[i, j]])
                ax.plot(*seg.T, color=CABLE_COLOR, linewidth=0.8, zorder=8, gid="cable",
                        label=f"_cable {j + 1} at t = {t[i]:.3g} s")
        ax.plot(*ends[i].T, color=ROD_COLOR, linewidth=3.0, solid_capstyle="round", zorder=9,
                gid="rod", label=f"_rod at t = {t[i]:.3g} s")
        ax.scatter(*ends[i].T, s=9, color=ROD_COLOR, depthshade=False, zorder=9,
                   gid="rod_ends")


def _build_figure3(result: Any, *, title: str | None = None,
                   views: Sequence[tuple[float, float]] = DEFAULT_VIEWS,
                   rod_fractions: Sequence[float] = ROD_SNAPSHOT_FRACTIONS) -> Figure:
    """The paper's Figure 3: 3-D paths of the rod centre (blue), the desired rod
    path (red, dashed), quadrotor 1 (green) and quadrotor 2 (gold). Open circles
    mark the start, filled markers the final positions (large filled markers for
    the quadrotors, as in the paper). One 3-D panel per entry of ``views``.

    The rod (black segment between ``p_1, p_2``, length ``2 L_r``) and both cables (grey,
    ``p_j`` to the quadrotor) are drawn at the samples nearest to ``rod_fractions`` of the run
    (default: start, 1/3, 2/3, final), so the rod's length and attitude are visible; the
    quadrotor positions are the result's (``p_j − L_c q_j`` on the reduced model, the measured
    ones on the elastic model). Needs ``states["q_r"]`` and ``scenario.params.L_r``; without
    them only the paths are drawn. Equal scale on the three axes (true lengths).
    """
    t = _time(result)
    x_r = _arr(result.states["x_r"]).reshape(-1, 3)
    ref = getattr(result, "reference", None) or {}
    x_d = _arr(ref["x_d"]).reshape(-1, 3) if "x_d" in ref else np.empty((0, 3))
    qp = _arr(result.quad_positions).reshape(-1, 2, 3)
    q1, q2 = qp[:, 0, :], qp[:, 1, :]
    ends = rod_endpoints(result)
    snaps = snapshot_indices(t[: x_r.shape[0]], rod_fractions) if ends is not None else []
    extra = [ends[snaps].reshape(-1, 3)] if snaps else []
    lims, aspect = _box([x_r, x_d, q1, q2, *extra])

    curves = (
        ("rod centre $x_r$", x_r, BLUE, "-", 1.6, "x_r"),
        ("desired $\\tilde{x}$", x_d, RED, (0, (5, 2.5)), 1.3, "x_d"),
        ("quadrotor 1", q1, GREEN, "-", 1.3, "quad1"),
        ("quadrotor 2", q2, GOLD, "-", 1.3, "quad2"),
    )

    nv = max(1, len(views))
    with _style():
        fig = _new_figure(figsize=(5.0 * nv + 0.4, 4.3))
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
            if snaps:
                _draw_rod_snapshots(ax, t, ends, qp, snaps)
            ax.set_xlim(*lims[0])
            ax.set_ylim(*lims[1])
            ax.set_zlim(*lims[2])
            # a tall box (a vertical drop) fills the height: shrink it so the x, y labels fit
            tall = aspect[2] >= aspect[:2].max()
            ax.set_box_aspect(tuple(aspect / aspect.max()), zoom=0.7 if tall else 1.05)
            # 3-D labels sit at the middle tick: pad them clear of its label
            ax.set_xlabel("$x$ [m]", labelpad=8)
            ax.set_ylabel("$y$ [m]", labelpad=11)
            ax.zaxis.set_rotate_label(False)
            ax.set_zlabel("$z$ [m]", labelpad=6, rotation=90)
            ax.view_init(elev=elev, azim=azim)
            ax.tick_params(pad=0.5)
            for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
                axis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
            for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
                axis.pane.set_facecolor((0.97, 0.97, 0.97, 1.0))
                axis.pane.set_edgecolor("0.75")
        handles = [Line2D([], [], color=c, linestyle=ls, linewidth=lw, label=lab)
                   for lab, _p, c, ls, lw, _g in curves]
        if snaps:
            times = ", ".join(f"{t[i]:.3g}" for i in snaps)
            handles += [
                Line2D([], [], color=ROD_COLOR, linewidth=3.0, solid_capstyle="round",
                       label=f"rod (length $2L_r$) at t = {times} s"),
                Line2D([], [], color=CABLE_COLOR, linewidth=0.8, label="cables at those times"),
            ]
        handles += [
            Line2D([], [], linestyle="none", marker="o", markerfacecolor="white",
                   markeredgecolor="0.2", markersize=5, label="start"),
            Line2D([], [], linestyle="none", marker="o", markerfacecolor="0.3",
                   markeredgecolor="black", markersize=7, label="final position"),
        ]
        fig.legend(handles=handles, loc="lower center", ncol=4, frameon=False,
                   bbox_to_anchor=(0.5, 0.0))
        if title is None:
            title = _titled("Load and quadrotor paths", result)
        top = 0.98
        if title:
            fig.suptitle(title, fontsize=10.5, y=0.985)
            top = 0.94
        fig.subplots_adjust(left=0.02, right=0.96, bottom=0.13, top=top, wspace=0.12)
    return fig


def figure3_paths(result: Any, path_stem: str | Path, *, title: str | None = None,
                  views: Sequence[tuple[float, float]] = DEFAULT_VIEWS,
                  rod_fractions: Sequence[float] = ROD_SNAPSHOT_FRACTIONS,
                  formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write the paper's Figure 3 (3-D paths, rod and cables at ``rod_fractions`` of the run)
    as PNG and PDF (or the ``formats`` asked for); returns the paths in the order of
    ``formats``. See :func:`_build_figure3`."""
    formats = _check_formats(formats)
    return _save(_build_figure3(result, title=title, views=views, rod_fractions=rod_fractions),
                 path_stem, formats)


# --------------------------------------------------------------------------- bundles


def paper_figures(result: Any, out_dir: str | Path, *, log: bool = False,
                  formats: Sequence[str] = DEFAULT_FORMATS) -> dict[str, list[Path]]:
    """Write ``figure2_errors.{png,pdf}`` (the paper's linear axes, or log with ``log=True``),
    its log-scale companion ``figure2_errors_log.{png,pdf}`` (the error norms on semilogy
    axes, where the convergence to 1e-3 … 1e-11 is visible) and ``figure3_paths.{png,pdf}``
    into ``out_dir`` (created if missing), each in the ``formats`` asked for (default both).
    Returns ``{"figure2_errors": [...], "figure2_errors_log": [...], "figure3_paths": [...]}``,
    each list in the order of ``formats``; ValueError for an unknown format (nothing written)."""
    formats = _check_formats(formats)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return {
        "figure2_errors": figure2_errors(
            result, out / "figure2_errors", log=log,
            title=_titled("Figure 2: configuration errors and control magnitude", result),
            formats=formats),
        "figure2_errors_log": figure2_errors(
            result, out / "figure2_errors_log", log=True,
            title=_titled("Figure 2, log scale: configuration errors and control magnitude",
                          result), formats=formats),
        "figure3_paths": figure3_paths(
            result, out / "figure3_paths",
            title=_titled("Figure 3: load and quadrotor positions", result), formats=formats),
    }
