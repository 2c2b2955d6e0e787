"""Analysis of the closed loop: the Lyapunov certificates of Theorems 4.1 and 6.1.

* :mod:`twinlift.analysis.lyapunov` — ``P_lower``, ``P_upper``, the 8×8 ``W`` of
  ``docs/equations.md`` §7 (and the paper's block form), the constants, conditions 1–3, rates,
  the ultimate bound of Theorem 6.1, ``V`` along a run, and the SciPy searches;
* :mod:`twinlift.analysis.certify` — :func:`certify` (``twinlift certify``);
* :mod:`twinlift.analysis.robustness` — :func:`robustness_study` and :func:`robustness_map`
  (``twinlift robustness``: the vehicle knobs one at a time or two at once, success
  probabilities, thresholds at a level, non-monotone regions);
* :mod:`twinlift.analysis.disturbance_bound` — :func:`disturbance_study` (``twinlift
  disturb``: Theorem 6.1 against simulation).
"""

from __future__ import annotations

from twinlift.analysis.certify import (
    CertificateReport,
    SearchReport,
    certify,
    initial_lyapunov,
    shrink_initial_errors,
)
from twinlift.analysis.disturbance_bound import disturbance_study, write_disturbance_study
from twinlift.analysis.lyapunov import (
    BETA,
    Z_NAMES,
    Certificate,
    Condition,
    Constants,
    Domain,
    FreeConstants,
    GainSearch,
    P_lower,
    P_upper,
    ReferenceBounds,
    ScaleSearch,
    TrajectoryTerms,
    UltimateBound,
    W_matrix,
    cable_block_lambda_min,
    cable_rate_bound,
    certified_levels,
    domain_constants,
    evaluate_certificate,
    largest_certifiable_scale,
    lyapunov_function,
    make_constants,
    optimise_free_constants,
    paper_W,
    search_gains,
    trajectory_terms,
    ultimate_bound,
)
from twinlift.analysis.robustness import robustness_map, robustness_study, write_robustness

__all__ = [
    "BETA",
    "Certificate",
    "CertificateReport",
    "Condition",
    "Constants",
    "Domain",
    "FreeConstants",
    "GainSearch",
    "P_lower",
    "P_upper",
    "ReferenceBounds",
    "ScaleSearch",
    "SearchReport",
    "TrajectoryTerms",
    "UltimateBound",
    "W_matrix",
    "Z_NAMES",
    "cable_block_lambda_min",
    "cable_rate_bound",
    "certified_levels",
    "certify",
    "disturbance_study",
    "domain_constants",
    "evaluate_certificate",
    "initial_lyapunov",
    "largest_certifiable_scale",
    "lyapunov_function",
    "make_constants",
    "optimise_free_constants",
    "paper_W",
    "robustness_map",
    "robustness_study",
    "search_gains",
    "shrink_initial_errors",
    "trajectory_terms",
    "ultimate_bound",
    "write_disturbance_study",
    "write_robustness",
]
