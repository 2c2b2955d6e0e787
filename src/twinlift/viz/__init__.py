"""Figures for twinlift results (matplotlib, Agg canvas, no pyplot state).

The functions work on any object with the attributes of a simulation result
(``t``, ``errors``, ``inputs``, ``tensions``, ``states``, ``quad_positions``,
``reference``, ``events``, ``scenario.name``); see :mod:`twinlift.viz.plots`.
"""

from .plots import compare_runs, figure2_errors, figure3_paths, paper_figures, tension_plot

__all__ = ["compare_runs", "figure2_errors", "figure3_paths", "paper_figures", "tension_plot"]
