"""Comparing runs: several runs' error norms, one log-y panel per error."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure

from .access import (
    _error,
    _time,
)
from .axes import (
    _at_floor,
    _floor_note,
    _floor_of,
    _log_floor,
    _norm_tex,
    _positive,
    _unit,
)
from .style import (
    DEFAULT_FORMATS,
    _check_formats,
    _new_figure,
    _save,
    _style,
)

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
            runs = []
            for r, (res, lab) in enumerate(zip(results, labels, strict=True)):
                t = _time(res)
                y = _error(res, key, t.size)
                if y is not None and t.size:
                    runs.append((r, lab, t, y))
            floor = _floor_of([y for *_rest, y in runs])
            plotted, clipped = [], False
            for r, lab, t, y in runs:
                yy, low = _at_floor(y, floor)
                clipped |= low
                ax.plot(t[: yy.size], yy, color=colors[r % len(colors)], label=lab,
                        gid=f"{key}:{lab}", linewidth=1.3)
                plotted.append(_positive(y))
                tmin, tmax = min(tmin, float(np.nanmin(t))), max(tmax, float(np.nanmax(t)))
            ax.set_yscale("log")
            _log_floor(ax, plotted)
            if clipped:
                _floor_note(ax, floor)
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
                 title: str | None = None,
                 formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write a comparison of several runs' error norms (log y, one panel per key) as PNG and
    PDF (or the ``formats`` asked for); returns the paths in the order of ``formats``."""
    formats = _check_formats(formats)
    return _save(_build_compare(results, labels, keys, title=title), path_stem, formats)
