"""The Lyapunov certificate of Theorems 4.1 and 6.1 as computable matrices (``docs/equations.md``
§7).

Notation (``docs/equations.md`` §7). The error 8-vector of norms is

    z = (|e_x|, |e_v|, |e_qr|, |e_ωr|, |e_q1|, |e_ω1|, |e_q2|, |e_ω2|),

and the Lyapunov function, with free constants ``c_x, c_qr, c_q1, c_q2`` (the
:class:`FreeConstants`), is

    V = ½|e_v|² + ½k_x|e_x|² + c_x e_x·e_v + Σ_{i∈{r,1,2}} [ ½|e_ωi|² + k_qi Ψ_i + c_qi e_qi·e_ωi ].

On a :class:`Domain` ``Ψ_i ≤ ψ_i < 1`` (and bounds on ``|e_x|, |e_v|, |e_ω|``):

* ``½ zᵀ P_lower z ≤ V ≤ ½ zᵀ P_upper z`` (:func:`P_lower`, :func:`P_upper`);
* ``V̇ ≤ −zᵀ W z`` with the symmetric 8×8 ``W`` of §7 assembled once (:func:`W_matrix`; the
  paper's own block form is :func:`paper_W`), whose entries use the constants α_j, β = ½,
  Ω̄_r, Ω̄̇_r, Ω̄_j, Ā, C, C_qr, C_qj (:class:`Constants`);
* conditions 1–3 of Theorem 4.1 (:func:`evaluate_certificate`): ``P_lower ≻ 0``,
  ``λ_W := λ_min(W) > 0``, forward invariance ``V(0) < (k_qi − c_qi²) ψ_i``; then
  ``V̇ ≤ −(2λ_W/λ_max(P_upper)) V`` and
  ``|z(t)| ≤ √(λ_max(P_upper)/λ_min(P_lower)) |z(0)| exp(−λ_W t/λ_max(P_upper))``;
* Theorem 6.1 (:func:`ultimate_bound`): the 8-vector ``E`` of disturbance bounds, the level
  ``d_1 = λ_max(P_upper)|E|²/(8 ε_Y(λ_W − ε_Y))`` (smallest at ``ε_Y = λ_W/2``) and
  ``limsup |z| ≤ (|E|/λ_W) √(λ_max(P_upper)/λ_min(P_lower))``.

Along a simulated :class:`twinlift.Result`, :func:`trajectory_terms` recomputes every error
vector from the recorded states with the controller itself (one compiled loop over the samples),
and :func:`lyapunov_function` gives ``V(t)`` and its terms.

The searches (SciPy optimisers) are :func:`optimise_free_constants` (maximise ``λ_W`` over
``0 < c < √k``), :func:`search_gains` (gains and constants that certify a requested domain,
best certified rate) and :func:`largest_certifiable_scale` (largest scale ``s`` of a domain
template that given gains, or searched gains, certify).

Every matrix index follows ``Z_NAMES``: ``e_x, e_v, e_qr, e_wr, e_q1, e_w1, e_q2, e_w2``.

Layout: :mod:`.inputs` (z's layout, gains, free constants, :class:`Domain`,
:class:`ReferenceBounds`), :mod:`.constants` (:func:`cable_rate_bound`, :class:`Constants`),
:mod:`.matrices` (``P_lower``, ``P_upper``, ``W``, ``paper_W``, closed-form eigenvalues),
:mod:`.certificate` (conditions 1–3, levels, rates, Theorem 6.1), :mod:`.trajectory`
(quantities along a run) and :mod:`.search` (the optimisers); this module re-exports them.
"""

from __future__ import annotations

from twinlift.analysis.lyapunov.certificate import (
    Certificate,
    Condition,
    UltimateBound,
    certified_levels,
    disturbance_vector,
    evaluate_certificate,
    ultimate_bound,
)
from twinlift.analysis.lyapunov.constants import (
    CableForceBounds,
    Constants,
    cable_rate_bound,
    domain_constants,
    make_constants,
)
from twinlift.analysis.lyapunov.inputs import (
    BETA,
    EQ1,
    EQ2,
    EQR,
    EV,
    EW1,
    EW2,
    EWR,
    EX,
    FREE_NAMES,
    GAIN_NAMES,
    Z_NAMES,
    Domain,
    FreeConstants,
    ReferenceBounds,
    alpha_of_psi,
    gains_array,
    gains_dict,
    psi_of_alpha,
)
from twinlift.analysis.lyapunov.matrices import (
    P_lower,
    P_upper,
    W_matrix,
    cable_block_lambda_min,
    paper_cable_block_lambda_min,
    paper_W,
    rod_attitude_block_lambda_min,
    rod_position_block_lambda_min,
    symmetric_2x2_eigenvalues,
)
from twinlift.analysis.lyapunov.search import (
    SEARCH_GAINS,
    FreeConstantSearch,
    GainSearch,
    ScaleSearch,
    largest_certifiable_scale,
    optimise_free_constants,
    search_gains,
)
from twinlift.analysis.lyapunov.trajectory import (
    TrajectoryTerms,
    lyapunov_function,
    quadratic_form,
    trajectory_terms,
    trajectory_terms_from_states,
)

__all__ = [
    "BETA",
    "EQ1",
    "EQ2",
    "EQR",
    "EV",
    "EW1",
    "EW2",
    "EWR",
    "EX",
    "FREE_NAMES",
    "GAIN_NAMES",
    "SEARCH_GAINS",
    "CableForceBounds",
    "Certificate",
    "Condition",
    "Constants",
    "Domain",
    "FreeConstantSearch",
    "FreeConstants",
    "GainSearch",
    "ReferenceBounds",
    "ScaleSearch",
    "TrajectoryTerms",
    "UltimateBound",
    "W_matrix",
    "Z_NAMES",
    "P_lower",
    "P_upper",
    "alpha_of_psi",
    "certified_levels",
    "cable_block_lambda_min",
    "cable_rate_bound",
    "disturbance_vector",
    "domain_constants",
    "evaluate_certificate",
    "gains_array",
    "gains_dict",
    "largest_certifiable_scale",
    "lyapunov_function",
    "make_constants",
    "optimise_free_constants",
    "paper_W",
    "paper_cable_block_lambda_min",
    "psi_of_alpha",
    "quadratic_form",
    "rod_attitude_block_lambda_min",
    "rod_position_block_lambda_min",
    "search_gains",
    "symmetric_2x2_eigenvalues",
    "trajectory_terms",
    "trajectory_terms_from_states",
    "ultimate_bound",
]
