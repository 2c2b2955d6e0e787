"""Theorems 4.1 and 6.1 evaluated: conditions 1–3, levels, rates, transient and ultimate bounds."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twinlift.analysis.lyapunov.constants import Constants
from twinlift.analysis.lyapunov.inputs import (
    EV,
    EW1,
    EW2,
    EWR,
    EX,
    Z_NAMES,
    Domain,
    FreeConstants,
    gains_dict,
)
from twinlift.analysis.lyapunov.matrices import P_lower, P_upper, W_matrix, lambda_min, paper_W
from twinlift.layout import P_J_R, P_L_C, P_L_R, P_M_Q, P_M_R

# ==============================================================================================
# certificate: conditions 1–3, rates, transient bound
# ==============================================================================================


@dataclass(frozen=True)
class Condition:
    """One check of the certificate: ``value`` must exceed ``threshold`` (``margin = value −
    threshold``); ``required`` says whether ``certified`` needs it."""

    name: str
    holds: bool
    value: float
    threshold: float
    required: bool
    message: str

    @property
    def margin(self) -> float:
        return self.value - self.threshold

    def as_dict(self) -> dict[str, Any]:
        def num(v):
            return None if not math.isfinite(v) else float(v)

        return {"name": self.name, "holds": bool(self.holds), "value": num(self.value),
                "threshold": num(self.threshold), "margin": num(self.margin),
                "required": bool(self.required), "message": self.message}


#: components of z that a Domain bounds explicitly (besides the ψ's)
_BOXED = (("e_x", EX), ("e_v", EV), ("e_wr", EWR), ("e_w1", EW1), ("e_w2", EW2))


@dataclass(frozen=True)
class Certificate:
    """Theorem 4.1 evaluated for gains, free constants, a domain and its constants.

    * ``lambda_W = λ_min(W)``, ``lambda_P_lower_min = λ_min(P_lower)``,
      ``lambda_P_upper_max = λ_max(P_upper)``;
    * ``rate_V = 2λ_W/λ_max(P_upper)`` (``V(t) ≤ V(0) e^{−rate_V t}``), ``rate_z = rate_V/2``
      and ``transient_gain = √(λ_max(P_upper)/λ_min(P_lower))`` in
      ``|z(t)| ≤ transient_gain |z(0)| e^{−rate_z t}`` (meaningful only when certified);
    * ``invariance_levels[i] = (k_qi − c_qi²) ψ_i`` (condition 3 needs ``V(0)`` below each);
      ``box_levels[name] = ē²/(2 (P_lower⁻¹)_ii)``: the largest level whose sublevel set
      ``½ zᵀ P_lower z ≤ level`` keeps that component inside its bound;
      ``level`` = the smallest of the required ones: every state with ``V < level`` is certified;
    * ``conditions``: each check with its margin; ``certified`` = all required ones hold.
    """

    gains: dict[str, float]
    free: FreeConstants
    domain: Domain
    constants: Constants
    W: np.ndarray = field(repr=False)
    P_lower: np.ndarray = field(repr=False)
    P_upper: np.ndarray = field(repr=False)
    lambda_W: float
    lambda_P_lower_min: float
    lambda_P_upper_max: float
    invariance_levels: tuple[float, float, float]
    box_levels: dict[str, float]
    level: float
    V0: float | None
    conditions: tuple[Condition, ...]
    mode: str = "domain"
    matrix: str = "W"

    @property
    def certified(self) -> bool:
        return all(c.holds for c in self.conditions if c.required)

    @property
    def decays(self) -> bool:
        """Conditions 1 and 2: ``V̇ ≤ −rate_V V`` wherever the constants hold."""
        return self.lambda_P_lower_min > 0.0 and self.lambda_W > 0.0

    @property
    def rate_V(self) -> float:
        return 2.0 * self.lambda_W / self.lambda_P_upper_max

    @property
    def rate_z(self) -> float:
        return self.lambda_W / self.lambda_P_upper_max

    @property
    def transient_gain(self) -> float:
        lo = self.lambda_P_lower_min
        return math.sqrt(self.lambda_P_upper_max / lo) if lo > 0 else math.inf

    def failing(self) -> list[Condition]:
        return [c for c in self.conditions if c.required and not c.holds]

    def transient_bound(self, z0: float, t: np.ndarray) -> np.ndarray:
        """``√(λ_max(P_upper)/λ_min(P_lower)) |z(0)| exp(−λ_W t/λ_max(P_upper))``."""
        return self.transient_gain * z0 * np.exp(-self.rate_z * np.asarray(t, dtype=float))

    def as_dict(self) -> dict[str, Any]:
        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)

        return {
            "certified": self.certified,
            "decays": self.decays,
            "mode": self.mode,
            "matrix": self.matrix,
            "lambda_W": num(self.lambda_W),
            "lambda_P_lower_min": num(self.lambda_P_lower_min),
            "lambda_P_upper_max": num(self.lambda_P_upper_max),
            "rate": num(self.rate_V) if self.decays else None,
            "rate_z": num(self.rate_z) if self.decays else None,
            "transient_gain": num(self.transient_gain),
            "level": num(self.level),
            "V0": num(self.V0),
            "invariance_levels": [num(v) for v in self.invariance_levels],
            "box_levels": {k: num(v) for k, v in self.box_levels.items()},
            "domain": self.domain.as_dict(),
            "gains": dict(self.gains),
            "free_constants": self.free.as_dict(),
            "constants": self.constants.as_dict(),
            "reasons": [c.as_dict() for c in self.conditions if not c.holds],
            "conditions": [c.as_dict() for c in self.conditions],
        }


def certified_levels(gains: Any, free: FreeConstants,
                     domain: Domain) -> tuple[tuple[float, float, float], dict[str, float]]:
    """The levels of conditions 3 and 3b (``docs/equations.md`` §7):

    * ``(k_qi − c_qi²) ψ_i`` for i = r, 1, 2: below it, ``V_qi ≥ (k_qi − c_qi²)Ψ_i`` keeps
      ``Ψ_i < ψ_i``;
    * for each bounded component c of ``e_x, e_v, e_ωr, e_ω1, e_ω2``: ``ē_c²/(2 (P_lower⁻¹)_cc)``,
      the largest level whose ellipsoid ``½ zᵀ P_lower z ≤ level`` (which contains
      ``{V ≤ level}``) stays inside ``z_c ≤ ē_c`` (``max z_c = √(2 level (P_lower⁻¹)_cc)``).
    """
    g = gains_dict(gains)
    inv = ((g["k_qr"] - free.c_qr**2) * domain.psi_r, (g["k_q1"] - free.c_q1**2) * domain.psi_1,
           (g["k_q2"] - free.c_q2**2) * domain.psi_2)
    Pl = P_lower(g, free)
    box: dict[str, float] = {}
    if np.linalg.eigvalsh(Pl)[0] > 0.0:
        Pl_inv = np.linalg.inv(Pl)
        for name, i in _BOXED:
            bound = getattr(domain, name)
            box[name] = math.inf if math.isinf(bound) else bound**2 / (2.0 * Pl_inv[i, i])
    else:
        box = {name: 0.0 for name, _ in _BOXED}
    return inv, box


def evaluate_certificate(gains: Any, free: FreeConstants, domain: Domain, const: Constants,
                         V0: float | None = None, mode: str = "domain",
                         matrix: str = "W") -> Certificate:
    """Conditions 1–3 of Theorem 4.1 (``docs/equations.md`` §7) for one choice of everything.

    1. ``P_lower ≻ 0`` (iff ``c_x < √k_x``, ``c_qi < √k_qi``).
    2. ``λ_W = λ_min(W) > 0`` (``W`` from :func:`W_matrix`, or :func:`paper_W` with
       ``matrix="paper"``).
    3. Forward invariance: ``V(0) < (k_qi − c_qi²) ψ_i``, i = r, 1, 2
       (``V_qi ≥ (k_qi − c_qi²)Ψ_i``).
    3b. The sublevel set ``{V ≤ V(0)} ⊂ {½ zᵀ P_lower z ≤ V(0)}`` stays inside the domain's
       bounds on ``|e_x|, |e_v|, |e_ω|``: ``V(0) < ē_c²/(2 (P_lower⁻¹)_cc)`` (the largest
       ``z_c`` on that ellipsoid is ``√(2V(0)(P_lower⁻¹)_cc)``).

    ``mode="domain"`` (a priori): the constants bound the whole domain; 1, 2, 3 and 3b are
    required (with ``V0 = None``, 3 and 3b become "the certified level is positive"); then every
    state with ``V < level`` stays in the domain and ``V`` decays at ``rate_V``.

    ``mode="trajectory"`` (a posteriori): the domain is the one a simulated trajectory visits and
    the constants were measured along it, so the trajectory satisfies every bound the chain
    ``V̇ ≤ −zᵀWz`` uses by construction; 1 and 2 are required and then prove
    ``V(t) ≤ V(0) e^{−rate_V t}`` along that trajectory. 3 and 3b are reported, not required:
    on a visited domain whose largest ``Ψ_i`` is reached at ``t = 0`` condition 3 cannot hold
    (``V(0) ≥ V_qi(0) ≥ (k_qi − c_qi²)Ψ_i(0)``), which only says that the visited domain is not a
    sublevel-set certificate by itself.
    """
    g = gains_dict(gains)
    Pl = P_lower(g, free)
    Pu = P_upper(g, free, domain)
    W = paper_W(g, free, const) if matrix == "paper" else W_matrix(g, free, const)
    lam_W = lambda_min(W)
    lam_Pl = float(np.linalg.eigvalsh(Pl)[0])
    lam_Pu = float(np.linalg.eigvalsh(Pu)[-1])

    conditions = []
    worst_c = min(math.sqrt(g["k_x"]) - free.c_x, math.sqrt(g["k_qr"]) - free.c_qr,
                  math.sqrt(g["k_q1"]) - free.c_q1, math.sqrt(g["k_q2"]) - free.c_q2)
    conditions.append(Condition(
        "1: P_lower > 0", lam_Pl > 0.0, lam_Pl, 0.0, True,
        f"lambda_min(P_lower) = {lam_Pl:.4g} (smallest sqrt(k) - c = {worst_c:.4g})"))
    msg = f"lambda_min(W) = {lam_W:.4g}"
    if not math.isfinite(const.Omega_1) or not math.isfinite(const.Omega_2):
        msg += " (sup|omega_tilde_j| is unbounded on the domain: the desired cable force " \
               "|mu_tilde_j| may vanish there)"
    elif lam_W <= 0.0:
        evals, evecs = np.linalg.eigh(W)
        v = evecs[:, 0]
        top = np.argsort(-np.abs(v))[:3]
        msg += "; weakest direction mostly " + ", ".join(
            f"{Z_NAMES[i]} ({v[i]:+.2f})" for i in top)
    conditions.append(Condition("2: lambda_min(W) > 0", lam_W > 0.0, lam_W, 0.0, True, msg))

    inv, box = certified_levels(g, free, domain)
    inv_level = min(inv)
    box_level = min(box.values())
    in_domain_mode = mode == "domain"
    level = min(inv_level, box_level) if in_domain_mode else inv_level
    names = ("r", "1", "2")
    if V0 is None:
        conditions.append(Condition(
            "3: invariance level > 0", inv_level > 0.0, inv_level, 0.0, in_domain_mode,
            "min_i (k_qi - c_qi^2) psi_i = " + f"{inv_level:.4g} (no initial state given)"))
        conditions.append(Condition(
            "3b: sublevel set inside the domain box", box_level > 0.0, box_level, 0.0,
            in_domain_mode, f"largest level inside the |e_x|,|e_v|,|e_w| bounds = {box_level:.4g}"))
    else:
        i_min = int(np.argmin(inv))
        conditions.append(Condition(
            "3: V(0) < (k_qi - c_qi^2) psi_i", V0 < inv_level, inv_level, V0, in_domain_mode,
            f"V(0) = {V0:.4g} vs min_i (k_qi - c_qi^2) psi_i = {inv_level:.4g} "
            f"(i = {names[i_min]}; levels r, 1, 2 = " + ", ".join(f"{v:.4g}" for v in inv) + ")"))
        c_min = min(box, key=box.get)
        conditions.append(Condition(
            "3b: sublevel set inside the domain box", V0 < box_level, box_level, V0,
            in_domain_mode,
            f"V(0) = {V0:.4g} vs largest level inside the bound on |{c_min}| = {box_level:.4g}"))
    return Certificate(gains=g, free=free, domain=domain, constants=const, W=W, P_lower=Pl,
                       P_upper=Pu, lambda_W=lam_W, lambda_P_lower_min=lam_Pl,
                       lambda_P_upper_max=lam_Pu, invariance_levels=inv, box_levels=box,
                       level=level, V0=V0, conditions=tuple(conditions), mode=mode,
                       matrix=matrix)


# ==============================================================================================
# Theorem 6.1: ultimate bound under disturbances
# ==============================================================================================


@dataclass(frozen=True)
class UltimateBound:
    """Theorem 6.1 (``docs/equations.md`` §7, E26) for disturbance bounds ``δx_r, δq_r, δq_1,
    δq_2``.

    * ``E = (c_x δx_r/m_r, δx_r/m_r, c_qr δq_r/j_r, δq_r/j_r, c_qj δq_j/(m_Q L_c),
      δq_j/(m_Q L_c))`` (j = 1, 2) and ``V̇ ≤ −zᵀWz + Eᵀz ≤ −(λ_W − ε_Y)|z|² + |E|²/(4ε_Y)``;
    * ``d_1 = λ_max(P_upper)|E|²/(8 ε_Y (λ_W − ε_Y))`` (``V ≤ d_1`` ultimately; smallest at
      ``ε_Y = λ_W/2``: ``d_1 = λ_max(P_upper)|E|²/(2λ_W²)``);
    * ``z_limsup = √(2 d_1/λ_min(P_lower))`` (= ``(|E|/λ_W)√(λ_max(P_upper)/λ_min(P_lower))``
      at the optimal ``ε_Y``).
    """

    E: np.ndarray
    epsilon_Y: float
    d_1: float
    z_limsup: float
    paper_d_1: float

    def as_dict(self) -> dict[str, Any]:
        return {"E": [float(v) for v in self.E], "E_norm": float(np.linalg.norm(self.E)),
                "epsilon_Y": float(self.epsilon_Y), "d_1": float(self.d_1),
                "z_limsup": float(self.z_limsup), "paper_d_1": float(self.paper_d_1)}


def disturbance_vector(free: FreeConstants, params: np.ndarray, delta_x_r: float,
                       delta_q_r: float, delta_q_1: float, delta_q_2: float) -> np.ndarray:
    """The 8-vector ``E`` of Theorem 6.1 (E26)."""
    m_r = float(params[P_M_R])
    j_r = float(params[P_J_R] / params[P_L_R])
    mL = float(params[P_M_Q] * params[P_L_C])
    return np.array([free.c_x * delta_x_r / m_r, delta_x_r / m_r,
                     free.c_qr * delta_q_r / j_r, delta_q_r / j_r,
                     free.c_q1 * delta_q_1 / mL, delta_q_1 / mL,
                     free.c_q2 * delta_q_2 / mL, delta_q_2 / mL])


def ultimate_bound(cert: Certificate, params: np.ndarray, delta_x_r: float = 0.0,
                   delta_q_r: float = 0.0, delta_q_1: float = 0.0, delta_q_2: float = 0.0,
                   epsilon_Y: float | None = None) -> UltimateBound:
    """Theorem 6.1 for a certificate with ``λ_W > 0``; ``ε_Y ∈ (0, λ_W)``, default ``λ_W/2``.

    ``paper_d_1 = λ_max(P_upper)|E|²/(4 ε_Y (λ_W − ε_Y))`` is the paper's printed level
    (``λ_min(W̄*) = λ_W − ε_Y``; it drops the ½ of ``V ≤ ½zᵀP_upper z``: valid, 2× conservative).
    """
    lam = cert.lambda_W
    if not lam > 0.0:
        raise ValueError(f"Theorem 6.1 needs lambda_W > 0 (got {lam:.4g})")
    eps = 0.5 * lam if epsilon_Y is None else float(epsilon_Y)
    if not 0.0 < eps < lam:
        raise ValueError(f"epsilon_Y = {eps}: must lie in (0, lambda_W = {lam:.4g})")
    E = disturbance_vector(cert.free, params, delta_x_r, delta_q_r, delta_q_1, delta_q_2)
    e2 = float(E @ E)
    d_1 = cert.lambda_P_upper_max * e2 / (8.0 * eps * (lam - eps))
    z_limsup = math.sqrt(2.0 * d_1 / cert.lambda_P_lower_min)
    paper = cert.lambda_P_upper_max * e2 / (4.0 * eps * (lam - eps))
    return UltimateBound(E, eps, d_1, z_limsup, paper)
