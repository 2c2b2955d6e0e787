"""The constants of W over a domain: the bound on the cable rates and the Constants record."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from twinlift.analysis.lyapunov.inputs import BETA, Domain, ReferenceBounds, gains_dict
from twinlift.layout import P_J_R, P_L_R, P_M_R


@dataclass(frozen=True)
class CableForceBounds:
    """Bounds over a domain used for ``Ω̄_j = sup|ω̃_j|`` (:func:`cable_rate_bound`): N, N/s."""

    S_max: float
    S_min: float
    D_max: float
    n_max: float
    n_min: float
    mu_tilde_dot_max: float
    omega_bar_j: float

    def as_dict(self) -> dict[str, float | None]:
        return {k: (None if not math.isfinite(v) else float(v)) for k, v in asdict(self).items()}


def cable_rate_bound(params: np.ndarray, gains: Any, domain: Domain,
                     ref: ReferenceBounds) -> CableForceBounds:
    """A rigorous bound of ``Ω̄_j = sup_D |ω̃_j|`` (= ``C_qj``, E13/E23) over a domain.

    ``ω̃_j = −q̃_j × μ̃̇_j / n_j`` with ``n_j = |μ̃_j|`` (§4, C), so ``|ω̃_j| ≤ |μ̃̇_j|/n_j``.
    With ``W_max := ē_ωr + Ω̄_r ≥ |ω_r|`` and ``α := α_1 + α_2`` the chain is (§4, L0–L1):

    * ``|S| ≤ S_max = m_r(Ā + k_v ē_v + k_x ē_x)``,
      ``|S| ≥ S_min = m_r(A_min − k_v ē_v − k_x ē_x)``;
    * ``|D| ≤ D_max = j_r(Ω̄̇_r + Ω̄_r W_max + k_ωr ē_ωr + k_qr α_r)``;
    * ``n_max = ½(S_max + D_max)``, ``n_min = ½(S_min − D_max)`` (from ``μ̃_j = (S ∓ D)/2``);
    * ``|Y| ≤ Y_max = n_max α`` with ``Y = Σ_j (μ_j − μ̃_j) = Σ_j n_j q_j × e_qj``;
    * ``|ė_v| ≤ k_v ē_v + k_x ē_x + Y_max/m_r`` and ``|Ṡ| ≤ m_r(sup|x_d'''| + k_v|ė_v| + k_x ē_v)``;
    * ``|ω̇_r| ≤ (D_max + Y_max)/j_r``; ``|ė_ωr| ≤ Ω̄_r W_max + k_ωr ē_ωr + k_qr α_r + Y_max/j_r``
      (the closed-loop error dynamics of §4); ``|ė_qr| ≤ Ω̄_r + W_max``;
      ``|σ_1| ≤ W_max Ω̄_r + Ω̄̇_r``;
    * ``|Ḋ| ≤ j_r[W_max Ω̄̇_r + Ω̄̈_r + |σ_1| W_max + Ω̄_r|ω̇_r| + k_ωr(W_max ē_ωr + |ė_ωr|)
      + k_qr(W_max α_r + |ė_qr|)]``;
    * ``Ω̄_j ≤ ½(|Ṡ| + |Ḋ|)/n_min`` (``inf`` when ``n_min ≤ 0``: the desired cable force may
      vanish in D and ``q̃_j`` is undefined there).

    ``ω̃_j`` does not depend on ``ω_j``, so the bound needs no ``ē_ωj``.
    """
    g = gains_dict(gains)
    m_r = float(params[P_M_R])
    j_r = float(params[P_J_R] / params[P_L_R])
    a_r = domain.alpha_r
    alpha = domain.alpha_1 + domain.alpha_2
    Om, Om1, Om2 = ref.Omega_r, ref.Omega_r_dot, ref.Omega_r_ddot
    W_max = domain.e_wr + Om
    S_max = m_r * (ref.A_bar + g["k_v"] * domain.e_v + g["k_x"] * domain.e_x)
    S_min = m_r * (ref.A_min - g["k_v"] * domain.e_v - g["k_x"] * domain.e_x)
    D_max = j_r * (Om1 + Om * W_max + g["k_wr"] * domain.e_wr + g["k_qr"] * a_r)
    n_max = 0.5 * (S_max + D_max)
    n_min = 0.5 * (S_min - D_max)
    Y_max = n_max * alpha
    e_v_dot = g["k_v"] * domain.e_v + g["k_x"] * domain.e_x + Y_max / m_r
    S_dot = m_r * (ref.jerk_bar + g["k_v"] * e_v_dot + g["k_x"] * domain.e_v)
    w_r_dot = (D_max + Y_max) / j_r
    e_wr_dot = Om * W_max + g["k_wr"] * domain.e_wr + g["k_qr"] * a_r + Y_max / j_r
    e_qr_dot = Om + W_max
    sigma_1 = W_max * Om + Om1
    D_dot = j_r * (W_max * Om1 + Om2 + sigma_1 * W_max + Om * w_r_dot
                   + g["k_wr"] * (W_max * domain.e_wr + e_wr_dot)
                   + g["k_qr"] * (W_max * a_r + e_qr_dot))
    mtd = 0.5 * (S_dot + D_dot)
    omega_bar = mtd / n_min if n_min > 0.0 else math.inf
    if not math.isfinite(domain.e_wr):
        omega_bar = math.inf
    return CableForceBounds(S_max, S_min, D_max, n_max, n_min, mtd, omega_bar)


@dataclass(frozen=True)
class Constants:
    """The constants of ``W`` (``docs/equations.md`` §7), all bounded on the domain.

    * ``alpha_j = √(ψ_j(2 − ψ_j))`` bounds ``|e_qj|``; ``alpha = α_1 + α_2``; ``alpha_r`` bounds
      ``|e_qr|`` (used by :func:`paper_W` only);
    * ``beta = ½`` (``|μ̃_j| ≤ (|S| + |D|)/2``);
    * ``Omega_r = sup|ω̃_r|``, ``Omega_r_dot = sup|ω̃_r'|``, ``Omega_1, Omega_2 = sup|ω̃_j|``,
      ``A_bar = sup|x_d'' + g e3|``;
    * ``C = m_r Ā + j_r(Ω̄̇_r + Ω̄_r²)`` (includes gravity, E17);
    * ``C_qr = Ω̄_r`` and ``C_qj = Ω̄_j`` (E13/E15: ``ė_q·e_ω = (q̃·q)|e_ω|² + (ω̃ × e_q)·e_ω``);
    * ``e_x_bar`` (the domain's ``ē_x``, used by :func:`paper_W` only); ``m_r`` (kg),
      ``j_r = J_r/L_r`` (kg m).

    ``source`` says where ``Ω̄_j`` came from: ``"bound"`` (:func:`cable_rate_bound` over the
    domain), ``"measured"`` (the sup along a trajectory) or ``"given"``.
    """

    alpha_r: float
    alpha_1: float
    alpha_2: float
    beta: float
    Omega_r: float
    Omega_r_dot: float
    Omega_1: float
    Omega_2: float
    A_bar: float
    C: float
    e_x_bar: float
    m_r: float
    j_r: float
    source: str = "given"

    @property
    def alpha(self) -> float:
        return self.alpha_1 + self.alpha_2

    @property
    def C_qr(self) -> float:
        return self.Omega_r

    @property
    def C_q1(self) -> float:
        return self.Omega_1

    @property
    def C_q2(self) -> float:
        return self.Omega_2

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in asdict(self).items():
            out[k] = v if isinstance(v, str) else (None if not math.isfinite(v) else float(v))
        out.update(alpha=self.alpha, C_qr=self.C_qr, C_q1=self.C_q1, C_q2=self.C_q2)
        return out


def make_constants(params: np.ndarray, domain: Domain, ref: ReferenceBounds, omega_1: float,
                   omega_2: float, beta: float = BETA, source: str = "given") -> Constants:
    """:class:`Constants` from a domain, the reference bounds and given ``Ω̄_1, Ω̄_2``.

    ``C = m_r Ā + j_r(Ω̄̇_r + Ω̄_r²)``; ``α_j`` from ``ψ_j``.
    """
    m_r = float(params[P_M_R])
    j_r = float(params[P_J_R] / params[P_L_R])
    C = m_r * ref.A_bar + j_r * (ref.Omega_r_dot + ref.Omega_r**2)
    return Constants(alpha_r=domain.alpha_r, alpha_1=domain.alpha_1, alpha_2=domain.alpha_2,
                     beta=beta, Omega_r=ref.Omega_r, Omega_r_dot=ref.Omega_r_dot,
                     Omega_1=float(omega_1), Omega_2=float(omega_2), A_bar=ref.A_bar, C=C,
                     e_x_bar=domain.e_x, m_r=m_r, j_r=j_r, source=source)


def domain_constants(params: np.ndarray, gains: Any, domain: Domain, ref: ReferenceBounds,
                     beta: float = BETA) -> Constants:
    """:class:`Constants` over a whole domain, ``Ω̄_j`` from :func:`cable_rate_bound`."""
    bound = cable_rate_bound(params, gains, domain, ref)
    return make_constants(params, domain, ref, bound.omega_bar_j, bound.omega_bar_j, beta,
                          source="bound")
