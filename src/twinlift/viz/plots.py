"""Publication figures for twinlift simulation results.

Every public function takes a *duck-typed* result object (nothing from
``twinlift`` is imported here), builds a :class:`matplotlib.figure.Figure`
directly (no ``pyplot``, so no global figure registry and no backend
switching), writes a 150-dpi PNG and a vector PDF (``formats=("png",)`` or ``("pdf",)`` for
one of them), and releases the figure.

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

This module is the facade of :mod:`twinlift.viz`: the figures live in
:mod:`~twinlift.viz.paper` (Figures 2 and 3), :mod:`~twinlift.viz.models` (tensions and the
model figures) and :mod:`~twinlift.viz.compare`, on the shared :mod:`~twinlift.viz.style`,
:mod:`~twinlift.viz.access` and :mod:`~twinlift.viz.axes`; every name is re-exported here.
"""

# a facade: every import is a re-export (``plots.<name>``, private helpers included)
# ruff: noqa: F401

from __future__ import annotations

from matplotlib.figure import Figure  # tests patch Figure.savefig through this module

from .access import (
    _titled,
)
from .axes import (
    MAX_EVENT_LINES,
    SLACK_EVENT_COLOR,
    SLACK_EVENT_KINDS,
)
from .compare import (
    _build_compare,
    compare_runs,
)
from .models import (
    AUTO_LOG_RATIO,
    GOLD_DARK,
    GREEN_DARK,
    MODEL_FIGURES,
    SYMLOG_RATIO,
    _build_attitude_errors,
    _build_cable_stretch,
    _build_tension,
    _build_thrust,
    _spans,
    applicable_figures,
    attitude_error_plot,
    cable_stretch_plot,
    model_figures,
    tension_plot,
    thrust_plot,
)
from .paper import (
    CABLE_COLOR,
    DEFAULT_VIEWS,
    ROD_COLOR,
    ROD_SIGNS,
    ROD_SNAPSHOT_FRACTIONS,
    _box,
    _build_figure2,
    _build_figure3,
    figure2_errors,
    figure3_paths,
    paper_figures,
    rod_endpoints,
    snapshot_indices,
)
from .style import (
    _LOG_FLOOR_DECADES,
    BLUE,
    DEFAULT_FORMATS,
    ERROR_UNITS,
    EVENT_COLOR,
    FORMATS,
    GOLD,
    GREEN,
    MINOR_TICK_MAX_DECADES,
    PNG_DPI,
    RED,
    _close,
)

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
