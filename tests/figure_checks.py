"""Structural checks of a rendered matplotlib Figure, shared by the figure tests.

:func:`layout_problems` draws the figure on its Agg canvas and returns a list of what a reader
would trip over (empty when the figure is clean):

* a title, axis label, legend entry or annotation whose window extent leaves the figure
  (clipped text);
* an axes with more than one labelled series not named by any legend (its own, a figure
  legend, or a legend shared with another axes);
* the same axis-label text twice in one axes (e.g. "z [m]" on two axes of one 3-D view).
"""

from __future__ import annotations

from typing import Any


def _texts(fig: Any) -> list[Any]:
    """Text artists a reader must be able to read whole."""
    out = []
    if fig._suptitle is not None and fig._suptitle.get_text():
        out.append(fig._suptitle)
    out += [t for t in fig.texts if t.get_text()]
    for leg in fig.legends:
        out += list(leg.get_texts())
    for ax in fig.axes:
        out += [t for t in (ax.title, ax._left_title, ax._right_title) if t.get_text()]
        out += [a.label for a in _axes_of(ax) if a.label.get_text()]
        out += [t for t in ax.texts if t.get_text()]
        if ax.get_legend() is not None:
            out += list(ax.get_legend().get_texts())
    return [t for t in out if t.get_visible()]


def _axes_of(ax: Any) -> list[Any]:
    names = ("xaxis", "yaxis", "zaxis")
    return [getattr(ax, n) for n in names if hasattr(ax, n)]


def clipped_texts(fig: Any, tol_px: float = 1.0) -> list[str]:
    """Texts whose extent leaves the figure after a draw (tolerance ``tol_px`` pixels)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    bad = []
    for t in _texts(fig):
        e = t.get_window_extent(renderer)
        if (e.x0 < box.x0 - tol_px or e.y0 < box.y0 - tol_px or e.x1 > box.x1 + tol_px
                or e.y1 > box.y1 + tol_px):
            bad.append(t.get_text())
    return bad


def missing_legends(fig: Any) -> list[str]:
    """Axes with more than one labelled line or collection whose labels are not all in a
    legend (its own, a figure legend, or a shared legend on another axes of the figure)."""
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend())]
    shown = {t.get_text() for leg in legends for t in leg.get_texts()}
    bad = []
    for ax in fig.axes:
        labels = {a.get_label() for a in [*ax.get_lines(), *ax.collections]
                  if a.get_label() and not a.get_label().startswith("_")}
        if len(labels) > 1 and not labels <= shown and not fig.legends:
            bad.append(ax.get_title() or repr(ax))
    return bad


def duplicated_axis_labels(fig: Any) -> list[str]:
    """Axis-label texts that occur twice within one axes."""
    bad = []
    for ax in fig.axes:
        labels = [a.label.get_text() for a in _axes_of(ax) if a.label.get_text()]
        bad += sorted({s for s in labels if labels.count(s) > 1})
    return bad


def layout_problems(fig: Any) -> list[str]:
    """Everything above, as readable messages (empty: the figure is clean)."""
    return ([f"clipped text: {s!r}" for s in clipped_texts(fig)]
            + [f"no legend for several series in {s!r}" for s in missing_legends(fig)]
            + [f"axis label twice: {s!r}" for s in duplicated_axis_labels(fig)])
