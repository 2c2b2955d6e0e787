"""Figures for twinlift results (matplotlib, Agg canvas, no pyplot state).

The functions work on any object with the attributes of a simulation result
(``t``, ``errors``, ``inputs``, ``tensions``, ``states``, ``quad_positions``,
``reference``, ``events``, ``scenario.name``); see :mod:`twinlift.viz.plots`.
The model figures need the optional series of elastic and attitude-layer runs.
"""

from .plots import (
    attitude_error_plot,
    cable_stretch_plot,
    compare_runs,
    figure2_errors,
    figure3_paths,
    model_figures,
    paper_figures,
    tension_plot,
    thrust_plot,
)

__all__ = ["attitude_error_plot", "cable_stretch_plot", "compare_runs", "figure2_errors",
           "figure3_paths", "model_figures", "paper_figures", "tension_plot", "thrust_plot"]
