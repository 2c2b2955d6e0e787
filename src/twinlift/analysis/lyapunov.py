"""The Lyapunov certificate of Theorems 4.1 and 6.1 as computable matrices (``docs/equations.md`` §7).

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
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numba import njit
from scipy import optimize

from twinlift.control.geometric import control_terms
from twinlift.errors import ScenarioError
from twinlift.geometry import dot, norm
from twinlift.layout import (
    ERROR_NAMES,
    FF_EXACT,
    P_G,
    P_J_R,
    P_L_C,
    P_L_R,
    P_M_Q,
    P_M_R,
    Q_1,
    Q_2,
    Q_R,
)
from twinlift.reference import sample_reference

#: the order of the 8-vector z (and of every row/column of P_lower, P_upper, W)
Z_NAMES: tuple[str, ...] = ERROR_NAMES
EX, EV, EQR, EWR, EQ1, EW1, EQ2, EW2 = range(8)
GAIN_NAMES = ("k_x", "k_v", "k_qr", "k_wr", "k_q1", "k_q2", "k_w1", "k_w2")
FREE_NAMES = ("c_x", "c_qr", "c_q1", "c_q2")

#: β of ``|μ̃_j| ≤ β(|S| + |D|)``, from ``μ̃_j = (S ∓ D)/2`` (the paper effectively uses 1)
BETA = 0.5


# ==============================================================================================
# inputs: gains, free constants, domain, reference bounds
# ==============================================================================================


def gains_dict(gains: Any) -> dict[str, float]:
    """``{k_x, k_v, k_qr, k_wr, k_q1, k_q2, k_w1, k_w2}`` from a :class:`twinlift.params.Gains`,
    a mapping with those keys, or an (8,) array in the kernel layout."""
    if hasattr(gains, "model_dump"):
        gains = gains.model_dump()
    if isinstance(gains, dict):
        return {k: float(gains[k]) for k in GAIN_NAMES}
    arr = np.asarray(gains, dtype=float)
    if arr.shape != (8,):
        raise ScenarioError(f"gains: expected 8 values {GAIN_NAMES}, got shape {arr.shape}",
                            field="gains")
    return dict(zip(GAIN_NAMES, map(float, arr), strict=True))


@dataclass(frozen=True)
class FreeConstants:
    """The free constants of ``V``: ``c_x`` (1/s) and ``c_qr, c_q1, c_q2`` (1/s).

    ``P_lower ≻ 0`` and ``P_upper ≻ 0`` iff ``0 < c_x < √k_x`` and ``0 < c_qi < √k_qi``.
    """

    c_x: float
    c_qr: float
    c_q1: float
    c_q2: float

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def fraction_of_sqrt_k(cls, gains: Any, fraction: float = 0.5) -> FreeConstants:
        """``c = fraction · √k`` for each pair (a safe admissible start)."""
        g = gains_dict(gains)
        return cls(fraction * math.sqrt(g["k_x"]), fraction * math.sqrt(g["k_qr"]),
                   fraction * math.sqrt(g["k_q1"]), fraction * math.sqrt(g["k_q2"]))


def alpha_of_psi(psi: float) -> float:
    """``α = √(ψ(2 − ψ))``: the largest ``|e_q| = |q̃ × q|`` with ``Ψ = 1 − q̃·q ≤ ψ ≤ 1``."""
    psi = float(psi)
    return math.sqrt(max(0.0, psi * (2.0 - psi)))


def psi_of_alpha(alpha: float) -> float:
    """Inverse of :func:`alpha_of_psi` on ``[0, 1]``: ``ψ = 1 − √(1 − α²)``."""
    return 1.0 - math.sqrt(max(0.0, 1.0 - alpha * alpha))


@dataclass(frozen=True)
class Domain:
    """The domain D of Theorem 4.1 (E23): ``Ψ_i ≤ ψ_i`` and ``|e_x| ≤ e_x``, ``|e_v| ≤ e_v``,
    ``|e_ωr| ≤ e_wr``, ``|e_ωj| ≤ e_wj``.

    ``ψ_i ∈ [0, 1)`` (dimensionless), ``e_x`` m, ``e_v`` m/s, ``e_w*`` rad/s (``inf`` allowed:
    an unbounded component). ``|e_qi| ≤ α_i = √(ψ_i(2 − ψ_i))`` follows.
    """

    psi_r: float
    psi_1: float
    psi_2: float
    e_x: float
    e_v: float
    e_wr: float
    e_w1: float = math.inf
    e_w2: float = math.inf

    def __post_init__(self):
        for name in ("psi_r", "psi_1", "psi_2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v < 1.0):
                raise ScenarioError(f"domain.{name} = {v!r}: must be a number in [0, 1)",
                                    field=f"domain.{name}")
        for name in ("e_x", "e_v", "e_wr", "e_w1", "e_w2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0.0 and v == v):
                raise ScenarioError(f"domain.{name} = {v!r}: must be a number >= 0",
                                    field=f"domain.{name}")
        for name in asdict(self):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def alpha_r(self) -> float:
        return alpha_of_psi(self.psi_r)

    @property
    def alpha_1(self) -> float:
        return alpha_of_psi(self.psi_1)

    @property
    def alpha_2(self) -> float:
        return alpha_of_psi(self.psi_2)

    @classmethod
    def parse(cls, text: str) -> Domain:
        """``"psi_r,psi_q,e_x,e_v,e_w"`` (one ψ for both cables, one bound for every ``|e_ω|``)
        or all eight values ``"psi_r,psi_1,psi_2,e_x,e_v,e_wr,e_w1,e_w2"``."""
        parts = [p.strip() for p in str(text).split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ScenarioError(f"domain = {text!r}: expected comma-separated numbers "
                                "psi_r,psi_q,e_x,e_v,e_w", field="domain") from None
        if len(values) == 5:
            psi_r, psi_q, e_x, e_v, e_w = values
            return cls(psi_r, psi_q, psi_q, e_x, e_v, e_w, e_w, e_w)
        if len(values) == 8:
            return cls(*values)
        raise ScenarioError(f"domain = {text!r}: expected 5 values psi_r,psi_q,e_x,e_v,e_w "
                            f"(or 8), got {len(values)}", field="domain")

    def scaled(self, s: float) -> Domain:
        """The template scaled by ``s``: every error bound times ``s``, and ``α_i → s α_i``
        (``ψ_i = 1 − √(1 − s²α_i²)``); requires ``s α_i < 1``."""
        alphas = [s * self.alpha_r, s * self.alpha_1, s * self.alpha_2]
        if max(alphas) >= 1.0:
            raise ValueError(f"scale {s}: s·α = {max(alphas):.4g} must stay below 1")
        return Domain(psi_of_alpha(alphas[0]), psi_of_alpha(alphas[1]), psi_of_alpha(alphas[2]),
                      s * self.e_x, s * self.e_v, s * self.e_wr, s * self.e_w1, s * self.e_w2)

    def max_scale(self) -> float:
        """The supremum of admissible scales ``s`` (``s α_i < 1``)."""
        a = max(self.alpha_r, self.alpha_1, self.alpha_2)
        return math.inf if a == 0.0 else 1.0 / a

    def contains(self, z: np.ndarray, psi: np.ndarray, rtol: float = 0.0) -> np.ndarray:
        """Whether samples lie in D: ``z`` (n, 8) norms, ``psi`` (n, 3) → (n,) bool."""
        z = np.atleast_2d(z)
        psi = np.atleast_2d(psi)
        f = 1.0 + rtol
        ok = (psi[:, 0] <= self.psi_r * f) & (psi[:, 1] <= self.psi_1 * f)
        ok &= psi[:, 2] <= self.psi_2 * f
        for i, bound in ((EX, self.e_x), (EV, self.e_v), (EWR, self.e_wr), (EW1, self.e_w1),
                         (EW2, self.e_w2)):
            ok &= z[:, i] <= bound * f
        return ok

    def as_dict(self) -> dict[str, float | None]:
        """Plain dict (``None`` for an unbounded component, so that it is valid JSON)."""
        out: dict[str, float | None] = {}
        for k, v in asdict(self).items():
            out[k] = None if math.isinf(v) else float(v)
        out.update(alpha_r=self.alpha_r, alpha_1=self.alpha_1, alpha_2=self.alpha_2)
        return out


@dataclass(frozen=True)
class ReferenceBounds:
    """Sup/inf of the reference-derived quantities on a time grid (``docs/equations.md`` §7).

    * ``A_bar = sup|x_d'' + g e3|``, ``A_min = inf|x_d'' + g e3|`` (m/s²);
    * ``jerk_bar = sup|x_d'''|`` (m/s³);
    * ``Omega_r = sup|ω̃_r|`` with ``ω̃_r = q̃_r × q̃_r'`` (rad/s), ``Omega_r_dot = sup|ω̃_r'|``
      with ``ω̃_r' = q̃_r × q̃_r''``, ``Omega_r_ddot = sup|ω̃_r''|`` with
      ``ω̃_r'' = q̃_r' × q̃_r'' + q̃_r × q̃_r'''`` (``docs/equations.md`` §4, D0).

    The sup over the grid is the sup of the sampled reference (exact for the grid the simulation
    uses; for a smooth reference it approaches the continuous sup as the grid is refined).
    """

    A_bar: float
    A_min: float
    jerk_bar: float
    Omega_r: float
    Omega_r_dot: float
    Omega_r_ddot: float

    @classmethod
    def from_reference(cls, reference, t: np.ndarray, g: float) -> ReferenceBounds:
        xd, qd = sample_reference(reference, np.asarray(t, dtype=float))
        return cls.from_samples(xd, qd, g)

    @classmethod
    def from_samples(cls, xd: np.ndarray, qd: np.ndarray, g: float) -> ReferenceBounds:
        """From sampled ``xd, qd`` (n, 5, 3) (``sample_reference``)."""
        acc = xd[:, 2] + np.array([0.0, 0.0, g])
        a = np.linalg.norm(acc, axis=1)
        w = np.cross(qd[:, 0], qd[:, 1])
        w1 = np.cross(qd[:, 0], qd[:, 2])
        w2 = np.cross(qd[:, 1], qd[:, 2]) + np.cross(qd[:, 0], qd[:, 3])
        return cls(A_bar=float(a.max()), A_min=float(a.min()),
                   jerk_bar=float(np.linalg.norm(xd[:, 3], axis=1).max()),
                   Omega_r=float(np.linalg.norm(w, axis=1).max()),
                   Omega_r_dot=float(np.linalg.norm(w1, axis=1).max()),
                   Omega_r_ddot=float(np.linalg.norm(w2, axis=1).max()))

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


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


# ==============================================================================================
# P bounds, W, closed-form 2×2 eigenvalues
# ==============================================================================================


def P_lower(gains: Any, free: FreeConstants) -> np.ndarray:
    """``P_lower = blkdiag([k_x, −c_x; −c_x, 1], [k_qi, −c_qi; −c_qi, 1] for i = r, 1, 2)`` (8×8).

    ``½ zᵀ P_lower z ≤ V`` everywhere (``Ψ ≥ ½|e_q|²`` since ``|e_q|² = Ψ(2 − Ψ)``).
    """
    g = gains_dict(gains)
    out = np.zeros((8, 8))
    for i, (k, c) in enumerate(((g["k_x"], free.c_x), (g["k_qr"], free.c_qr),
                                (g["k_q1"], free.c_q1), (g["k_q2"], free.c_q2))):
        out[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[k, -c], [-c, 1.0]]
    return out


def P_upper(gains: Any, free: FreeConstants, domain: Domain) -> np.ndarray:
    """``P_upper = blkdiag([k_x, c_x; c_x, 1], [2k_qi/(2 − ψ_i), c_qi; c_qi, 1])`` (8×8).

    ``V ≤ ½ zᵀ P_upper z`` on ``Ψ_i ≤ ψ_i`` (``Ψ = |e_q|²/(2 − Ψ) ≤ |e_q|²/(2 − ψ)``).
    """
    g = gains_dict(gains)
    out = np.zeros((8, 8))
    blocks = ((g["k_x"], free.c_x), (2.0 * g["k_qr"] / (2.0 - domain.psi_r), free.c_qr),
              (2.0 * g["k_q1"] / (2.0 - domain.psi_1), free.c_q1),
              (2.0 * g["k_q2"] / (2.0 - domain.psi_2), free.c_q2))
    for i, (k, c) in enumerate(blocks):
        out[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[k, c], [c, 1.0]]
    return out


@njit(cache=True)
def _assemble_W(g, f, cv, paper, w):
    """Fill ``w`` (8, 8) with W (``paper = False``) or the paper's block form (``True``).

    ``g``: the 8 gains (kernel layout ``k_x, k_v, k_qr, k_wr, k_q1, k_q2, k_w1, k_w2``); ``f``:
    ``c_x, c_qr, c_q1, c_q2``; ``cv``: ``α, β, Ω̄_r, C_qr, C, C_q1, C_q2, m_r, j_r, ē_x, α_r``.
    """
    k_x, k_v, k_qr, k_wr = g[0], g[1], g[2], g[3]
    c_x, c_qr = f[0], f[1]
    alpha, b, Om, C_qr, C = cv[0], cv[1], cv[2], cv[3], cv[4]
    m_r, j_r, e_x_bar, alpha_r = cv[7], cv[8], cv[9], cv[10]
    ab = alpha * b
    jm = j_r / m_r
    mj = m_r / j_r
    w[:, :] = 0.0
    w[0, 0] = c_x * k_x * (1.0 - ab)
    w[1, 1] = k_v - c_x - ab * k_v
    w[2, 2] = c_qr * k_qr * (1.0 - ab)
    w[3, 3] = k_wr - c_qr - ab * (k_wr + Om)
    if paper:
        w[0, 1] = -0.5 * (c_x * k_v + ab * c_x * k_v)
        w[2, 3] = -0.5 * (c_qr * (k_wr + C_qr) + ab * c_qr * (k_wr + Om))
    else:
        w[0, 1] = -0.5 * (c_x * k_v + ab * (k_x + c_x * k_v))
        w[2, 3] = -0.5 * (c_qr * (k_wr + C_qr) + ab * (k_qr + c_qr * (k_wr + Om)))
    w[0, 2] = -0.5 * ab * (jm * c_x * k_qr + mj * c_qr * k_x)
    w[0, 3] = -0.5 * ab * (jm * c_x * (k_wr + Om) + mj * k_x)
    w[1, 2] = -0.5 * ab * (jm * k_qr + mj * c_qr * k_v)
    w[1, 3] = -0.5 * ab * (jm * (k_wr + Om) + mj * k_v)
    for j in range(2):
        eq = 4 + 2 * j
        ew = eq + 1
        k_q = g[4 + j]
        k_w = g[6 + j]
        c_q = f[2 + j]
        C_q = cv[5 + j]
        w[eq, eq] = c_q * k_q
        w[ew, ew] = k_w - c_q
        w[eq, ew] = -0.5 * c_q * (k_w + C_q)
        w[0, eq] = -0.5 * b * C * c_x / m_r
        w[2, eq] = -0.5 * b * C * c_qr / j_r
        if paper:
            w[1, eq] = -0.5 * b * (C + m_r * k_x * e_x_bar) / m_r
            w[3, eq] = -0.5 * b * (C + j_r * k_qr * alpha_r) / j_r
        else:
            w[1, eq] = -0.5 * b * C / m_r
            w[3, eq] = -0.5 * b * C / j_r
    for i in range(8):
        for k in range(i + 1, 8):
            w[k, i] = w[i, k]


@njit(cache=True)
def _lambda_min_theta(theta, g, sqrt_k, cv, paper, w):
    """``λ_min(W)`` at ``c = √k σ(θ)`` (the objective of the free-constant search)."""
    f = np.empty(4)
    for i in range(4):
        f[i] = sqrt_k[i] * 0.5 * (1.0 + np.tanh(0.5 * theta[i]))
    _assemble_W(g, f, cv, paper, w)
    for i in range(8):
        for k in range(8):
            if not np.isfinite(w[i, k]):
                return -np.inf
    return np.linalg.eigvalsh(w)[0]


def _const_vector(const: Constants) -> np.ndarray:
    return np.array([const.alpha, const.beta, const.Omega_r, const.C_qr, const.C, const.C_q1,
                     const.C_q2, const.m_r, const.j_r, const.e_x_bar, const.alpha_r])


def _free_vector(free: FreeConstants) -> np.ndarray:
    return np.array([free.c_x, free.c_qr, free.c_q1, free.c_q2], dtype=float)


def W_matrix(gains: Any, free: FreeConstants, const: Constants) -> np.ndarray:
    """The symmetric 8×8 ``W`` of ``docs/equations.md`` §7 with ``V̇ ≤ −zᵀ W z``, assembled once (E19).

    With ``ab := αβ``::

        W[ex,ex]   = c_x k_x (1 − ab)
        W[ev,ev]   = k_v − c_x − ab k_v
        W[ex,ev]   = −½ (c_x k_v + ab (k_x + c_x k_v))                               (E18)
        W[eqr,eqr] = c_qr k_qr (1 − ab)
        W[ewr,ewr] = k_ωr − c_qr − ab (k_ωr + Ω̄_r)
        W[eqr,ewr] = −½ (c_qr (k_ωr + C_qr) + ab (k_qr + c_qr (k_ωr + Ω̄_r)))
        [ex, ev] × [eqr, ewr] = −½ ab ·
            [ (j_r/m_r) c_x k_qr + (m_r/j_r) c_qr k_x ,  (j_r/m_r) c_x (k_ωr+Ω̄_r) + (m_r/j_r) k_x ;
              (j_r/m_r) k_qr     + (m_r/j_r) c_qr k_v ,  (j_r/m_r) (k_ωr+Ω̄_r)     + (m_r/j_r) k_v ]
        cable j:  W[eqj,eqj] = c_qj k_qj,  W[ewj,ewj] = k_ωj − c_qj,
                  W[eqj,ewj] = −½ c_qj (k_ωj + C_qj)
                  W[ex,eqj] = −½ β C c_x/m_r,  W[ev,eqj] = −½ β C/m_r,
                  W[eqr,eqj] = −½ β C c_qr/j_r,  W[ewr,eqj] = −½ β C/j_r   (no e_ωj column, no
                  cable–cable coupling)
    """
    w = np.empty((8, 8))
    _assemble_W(gains_array(gains), _free_vector(free), _const_vector(const), False, w)
    return w


def paper_W(gains: Any, free: FreeConstants, const: Constants) -> np.ndarray:
    """PAPER'S BLOCK FORM of ``W`` (Goodman & Colombo, proof of Thm 4.1), with the corrected
    constants of ``docs/equations.md`` §7 (C with gravity, ``k_ωr + Ω̄_r`` for ``C_qr² + k_ωr``, ``αβ``,
    one 8×8 matrix, E17–E19).

    The paper moves the ``ab k_x |e_x||e_v|`` and ``ab k_qr |e_qr||e_ωr|`` cross terms into the
    linear coupling with ``|e_qj|``, using ``|e_x| ≤ ē_x`` and ``|e_qr| ≤ α_r``. Relative to
    :func:`W_matrix` exactly four kinds of entries change::

        W[ex,ev]   = −½ (c_x k_v + ab c_x k_v)                 (paper: −½(1+α) c_x k_v)
        W[eqr,ewr] = −½ (c_qr (k_ωr + C_qr) + ab c_qr (k_ωr + Ω̄_r))
        W[ev,eqj]  = −½ β (C + m_r k_x ē_x)/m_r                 (paper: W_{x_r,q_j})
        W[ewr,eqj] = −½ β (C + j_r k_qr α_r)/j_r                (paper: W_{q_r,q_j})

    Equally valid (``V̇ ≤ −zᵀ W z`` on D); better when ``ē_x`` and ``α_r`` are small.
    """
    w = np.empty((8, 8))
    _assemble_W(gains_array(gains), _free_vector(free), _const_vector(const), True, w)
    return w


def symmetric_2x2_eigenvalues(a: float, b: float, d: float) -> tuple[float, float]:
    """Closed form of the eigenvalues of ``[a, b; b, d]``:
    ``λ± = ½(a + d ± √((a − d)² + 4b²))``; returns ``(λ_min, λ_max)``."""
    r = math.sqrt((a - d) ** 2 + 4.0 * b * b)
    return 0.5 * (a + d - r), 0.5 * (a + d + r)


def cable_block_lambda_min(k_q: float, k_w: float, c_q: float, C_q: float) -> float:
    """``λ_min(W_qj)`` of the cable block ``[c k_q, −½c(k_ω + C); ·, k_ω − c]`` (E20 corrected):

    ``2λ_min = (k_ω − c + c k_q) − √((k_ω − c − c k_q)² + c²(k_ω + C)²)``.
    """
    return 0.5 * ((k_w - c_q + c_q * k_q)
                  - math.sqrt((k_w - c_q - c_q * k_q) ** 2 + c_q**2 * (k_w + C_q) ** 2))


def paper_cable_block_lambda_min(k_q: float, k_w: float, c_q: float, C_q: float) -> float:
    """The paper's PRINTED formula (E20, missing square):
    ``2λ_min = (k_ω − c + c k_q) − √((k_ω − c − c k_q) + c²(k_ω + C)²)``. Kept to show the
    erratum; NaN when the radicand is negative."""
    rad = (k_w - c_q - c_q * k_q) + c_q**2 * (k_w + C_q) ** 2
    return 0.5 * ((k_w - c_q + c_q * k_q) - math.sqrt(rad)) if rad >= 0 else math.nan


def rod_attitude_block_lambda_min(gains: Any, c_qr: float, const: Constants) -> float:
    """``λ_min`` of the rod-attitude block ``W[eqr:ewr+1, eqr:ewr+1]`` of :func:`W_matrix` in
    closed form (:func:`symmetric_2x2_eigenvalues` of its entries)."""
    g = gains_dict(gains)
    ab = const.alpha * const.beta
    a = c_qr * g["k_qr"] * (1.0 - ab)
    d = g["k_wr"] - c_qr - ab * (g["k_wr"] + const.Omega_r)
    b = -0.5 * (c_qr * (g["k_wr"] + const.C_qr) + ab * (g["k_qr"] + c_qr * (g["k_wr"]
                                                                              + const.Omega_r)))
    return symmetric_2x2_eigenvalues(a, b, d)[0]


def rod_position_block_lambda_min(gains: Any, c_x: float, const: Constants) -> float:
    """``λ_min`` of the rod-position block ``W[ex:ev+1, ex:ev+1]`` in closed form."""
    g = gains_dict(gains)
    ab = const.alpha * const.beta
    a = c_x * g["k_x"] * (1.0 - ab)
    d = g["k_v"] - c_x - ab * g["k_v"]
    b = -0.5 * (c_x * g["k_v"] + ab * (g["k_x"] + c_x * g["k_v"]))
    return symmetric_2x2_eigenvalues(a, b, d)[0]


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


def _lambda_min(m: np.ndarray) -> float:
    if not np.all(np.isfinite(m)):
        return -math.inf
    return float(np.linalg.eigvalsh(m)[0])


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
    lam_W = _lambda_min(W)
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
    """Theorem 6.1 (``docs/equations.md`` §7, E26) for disturbance bounds ``δx_r, δq_r, δq_1, δq_2``.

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


# ==============================================================================================
# V along a simulated trajectory
# ==============================================================================================


@njit(cache=True)
def _dist2(a, b):
    return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2


@njit(cache=True)
def _trajectory_kernel(states, xd, qd, params, gains, ff_mode, vectors, psi, dots, cable_force,
                       cable_rate):
    """For each sample k: the 8 error vectors (n, 8, 3) in the order of ``Z_NAMES``,
    ``Ψ_r, Ψ_1, Ψ_2`` (n, 3), the dot products ``e_x·e_v, e_qr·e_ωr, e_q1·e_ω1, e_q2·e_ω2``
    (n, 4), ``n_j = |μ̃_j|`` (n, 2) and ``|ω̃_j|`` (n, 2), from :func:`control_terms`."""
    for k in range(states.shape[0]):
        x = states[k]
        t = control_terms(x, xd[k], qd[k], params, gains, ff_mode)
        vs = (t.L0.e_x, t.L0.e_v, t.L0.e_qr, t.L0.e_wr, t.C1.e_q, t.C1.e_w, t.C2.e_q, t.C2.e_w)
        for i in range(8):
            for c in range(3):
                vectors[k, i, c] = vs[i][c]
        q_r = (x[Q_R], x[Q_R + 1], x[Q_R + 2])
        q_1 = (x[Q_1], x[Q_1 + 1], x[Q_1 + 2])
        q_2 = (x[Q_2], x[Q_2 + 1], x[Q_2 + 2])
        qd0 = (qd[k, 0, 0], qd[k, 0, 1], qd[k, 0, 2])
        # Ψ = 1 − q̃·q = ½|q̃ − q|² for unit vectors (no cancellation for small Ψ)
        psi[k, 0] = 0.5 * _dist2(qd0, q_r)
        psi[k, 1] = 0.5 * _dist2(t.C1.q_tilde, q_1)
        psi[k, 2] = 0.5 * _dist2(t.C2.q_tilde, q_2)
        dots[k, 0] = dot(t.L0.e_x, t.L0.e_v)
        dots[k, 1] = dot(t.L0.e_qr, t.L0.e_wr)
        dots[k, 2] = dot(t.C1.e_q, t.C1.e_w)
        dots[k, 3] = dot(t.C2.e_q, t.C2.e_w)
        cable_force[k, 0] = t.C1.n
        cable_force[k, 1] = t.C2.n
        cable_rate[k, 0] = norm(t.C1.omega_tilde)
        cable_rate[k, 1] = norm(t.C2.omega_tilde)


@dataclass(frozen=True)
class TrajectoryTerms:
    """Everything ``V`` and the visited domain need, per recorded sample.

    ``t`` (n,) s; ``vectors`` (n, 8, 3): the error vectors ``e_x, e_v, e_qr, e_ωr, e_q1, e_ω1,
    e_q2, e_ω2``; ``psi`` (n, 3): ``Ψ_r = 1 − q̃_r·q_r``, ``Ψ_j = 1 − q̃_j·q_j``; ``dots`` (n, 4):
    ``e_x·e_v, e_qi·e_ωi``; ``cable_force`` (n, 2): ``n_j = |μ̃_j|`` (N); ``cable_rate`` (n, 2):
    ``|ω̃_j|`` (rad/s); ``reference``: the sup/inf of the reference over the same samples.
    """

    t: np.ndarray
    vectors: np.ndarray
    psi: np.ndarray
    dots: np.ndarray
    cable_force: np.ndarray
    cable_rate: np.ndarray
    reference: ReferenceBounds

    @property
    def z(self) -> np.ndarray:
        """(n, 8) error norms (the 8-vector z of §7 at each sample)."""
        return np.linalg.norm(self.vectors, axis=2)

    def visited_domain(self) -> Domain:
        """The smallest :class:`Domain` containing every sample (sup of each bound)."""
        z = self.z
        p = self.psi.max(axis=0)
        return Domain(float(min(p[0], np.nextafter(1.0, 0.0))),
                      float(min(p[1], np.nextafter(1.0, 0.0))),
                      float(min(p[2], np.nextafter(1.0, 0.0))),
                      float(z[:, EX].max()), float(z[:, EV].max()), float(z[:, EWR].max()),
                      float(z[:, EW1].max()), float(z[:, EW2].max()))

    def measured_constants(self, params: np.ndarray, beta: float = BETA) -> Constants:
        """:class:`Constants` of the visited domain with ``Ω̄_j = max_t |ω̃_j(t)|``."""
        omega = self.cable_rate.max(axis=0)
        return make_constants(params, self.visited_domain(), self.reference, omega[0],
                              omega[1], beta, source="measured")


def trajectory_terms(result, ff_mode: int = FF_EXACT) -> TrajectoryTerms:
    """Recompute the error vectors and ``Ψ_i`` of a :class:`twinlift.Result` from its states.

    The reference (with derivatives) is re-sampled at ``result.t`` from the scenario; the
    controller's own :func:`control_terms` gives every quantity, so nothing is re-derived.
    """
    sc = result.scenario
    t = np.asarray(result.t, dtype=float)
    xd, qd = sample_reference(sc.reference, t)
    return trajectory_terms_from_states(np.asarray(result.state, dtype=float), xd, qd,
                                        sc.params.to_array(), sc.gains.to_array(), t, ff_mode)


def trajectory_terms_from_states(states, xd, qd, params, gains, t=None,
                                 ff_mode: int = FF_EXACT) -> TrajectoryTerms:
    """:func:`trajectory_terms` for raw arrays: states (n, 24), ``xd, qd`` (n, 5, 3)."""
    # writable C-contiguous copies: one compiled signature (Numba types read-only arrays apart)
    states = np.array(np.atleast_2d(states), dtype=float, order="C")
    xd = np.array(xd, dtype=float, order="C")
    qd = np.array(qd, dtype=float, order="C")
    n = states.shape[0]
    vectors = np.empty((n, 8, 3))
    psi = np.empty((n, 3))
    dots = np.empty((n, 4))
    force = np.empty((n, 2))
    rate = np.empty((n, 2))
    _trajectory_kernel(states, xd, qd, np.array(params, dtype=float),
                       gains_array(gains), int(ff_mode), vectors, psi, dots, force, rate)
    g = float(params[P_G])
    return TrajectoryTerms(t=np.arange(n, dtype=float) if t is None else np.asarray(t, float),
                           vectors=vectors, psi=psi, dots=dots, cable_force=force,
                           cable_rate=rate, reference=ReferenceBounds.from_samples(xd, qd, g))


def gains_array(gains: Any) -> np.ndarray:
    """(8,) kernel-layout gains from anything :func:`gains_dict` accepts."""
    g = gains_dict(gains)
    return np.array([g[k] for k in GAIN_NAMES])


def lyapunov_function(terms: TrajectoryTerms, gains: Any,
                      free: FreeConstants) -> dict[str, np.ndarray]:
    """``V`` and its terms along a trajectory (``docs/equations.md`` §7), each (n,):

    * ``V_x = ½|e_v|² + ½k_x|e_x|² + c_x e_x·e_v``;
    * ``V_qi = ½|e_ωi|² + k_qi Ψ_i + c_qi e_qi·e_ωi`` for i = r, 1, 2;
    * ``V = V_x + V_qr + V_q1 + V_q2``.
    """
    g = gains_dict(gains)
    z = terms.z
    out = {"V_x": 0.5 * z[:, EV] ** 2 + 0.5 * g["k_x"] * z[:, EX] ** 2
           + free.c_x * terms.dots[:, 0]}
    for i, (name, k_q, c_q, ew) in enumerate((("V_qr", g["k_qr"], free.c_qr, EWR),
                                              ("V_q1", g["k_q1"], free.c_q1, EW1),
                                              ("V_q2", g["k_q2"], free.c_q2, EW2))):
        out[name] = 0.5 * z[:, ew] ** 2 + k_q * terms.psi[:, i] + c_q * terms.dots[:, i + 1]
    out["V"] = out["V_x"] + out["V_qr"] + out["V_q1"] + out["V_q2"]
    return out


def quadratic_form(m: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``zᵀ M z`` per row of ``z`` (n, 8) → (n,)."""
    z = np.atleast_2d(z)
    return np.einsum("ni,ij,nj->n", z, m, z)


# ==============================================================================================
# searches
# ==============================================================================================


def _sigmoid(x):
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(x, dtype=float)))


def _logit(p):
    p = np.clip(np.asarray(p, dtype=float), 1e-12, 1 - 1e-12)
    return np.log(p / (1.0 - p))


def _free_from_theta(g: dict[str, float], theta) -> FreeConstants:
    s = _sigmoid(theta)
    return FreeConstants(s[0] * math.sqrt(g["k_x"]), s[1] * math.sqrt(g["k_qr"]),
                         s[2] * math.sqrt(g["k_q1"]), s[3] * math.sqrt(g["k_q2"]))


def _theta_from_free(g: dict[str, float], free: FreeConstants) -> np.ndarray:
    return _logit([free.c_x / math.sqrt(g["k_x"]), free.c_qr / math.sqrt(g["k_qr"]),
                   free.c_q1 / math.sqrt(g["k_q1"]), free.c_q2 / math.sqrt(g["k_q2"])])


@dataclass(frozen=True)
class FreeConstantSearch:
    """Result of :func:`optimise_free_constants`: the best constants, ``λ_W`` there, and the
    number of objective evaluations."""

    free: FreeConstants
    lambda_W: float
    evaluations: int


def optimise_free_constants(gains: Any, const: Constants, start: FreeConstants | None = None,
                            matrix: str = "W", restarts: int = 6, seed: int = 0,
                            domain: Domain | None = None, V0_fn=None,
                            objective: str = "lambda_W") -> FreeConstantSearch:
    """Choose the free constants ``0 < c_x < √k_x``, ``0 < c_qi < √k_qi`` of ``V``.

    ``objective="lambda_W"``: maximise ``λ_min(W)`` (W of :func:`W_matrix`, or :func:`paper_W`).
    ``objective="level"`` (needs ``domain``): after that, maximise
    ``min(λ_W/λ_W*, level/level*)`` — keep ``λ_W > 0`` while enlarging the certified level of
    :func:`certified_levels` (``*``: the values at the λ_W optimum).
    With ``V0_fn(free) -> V(0)`` (needs ``domain``): maximise ``min(λ_W/λ_W*, 1 − V0/level)``,
    which is positive iff conditions 2, 3 and 3b hold together.

    ``c = √k · σ(θ)`` (logistic ``σ``) makes the box open and unconstrained; Nelder–Mead from a
    coarse scan, the given ``start`` and ``restarts`` seeded random starts (``λ_min`` has kinks
    where eigenvalues cross; the restarts guard against them).
    """
    g = gains_dict(gains)
    build = paper_W if matrix == "paper" else W_matrix
    count = [0]
    g8 = gains_array(g)
    sqrt_k = np.sqrt([g["k_x"], g["k_qr"], g["k_q1"], g["k_q2"]])
    cv = _const_vector(const)
    paper = matrix == "paper"
    work = np.empty((8, 8))

    def lam(theta):
        count[0] += 1
        value = _lambda_min_theta(np.asarray(theta, dtype=float), g8, sqrt_k, cv, paper, work)
        return value if math.isfinite(value) else -1e6

    def run(fun, starts):
        best = None
        for x0 in starts:
            res = optimize.minimize(fun, x0, method="Nelder-Mead",
                                    options={"xatol": 1e-6, "fatol": 1e-10, "maxiter": 1500})
            if best is None or res.fun < best.fun:
                best = res
        return best

    rng = np.random.default_rng(seed)
    starts = [np.full(4, _logit(0.2)[()]), np.full(4, _logit(0.05)[()])]
    if start is not None:
        starts.insert(0, _theta_from_free(g, start))
    fractions = np.geomspace(1e-3, 0.9, 12)  # coarse scan of c/√k shared by the four constants
    scan = [(-lam(np.full(4, _logit(f)[()])), f) for f in fractions]
    starts.append(np.full(4, _logit(min(scan)[1])[()]))
    starts += [rng.normal(scale=2.5, size=4) - 1.0 for _ in range(restarts)]
    best = run(lambda th: -lam(th), starts)
    lam_star = -float(best.fun)
    if (objective == "lambda_W" and V0_fn is None) or domain is None or not lam_star > 0.0:
        return FreeConstantSearch(_free_from_theta(g, best.x), lam_star, count[0])

    def level_of(free):
        inv, box = certified_levels(g, free, domain)
        return min(min(inv), min(box.values()))

    if V0_fn is not None:
        def margin(theta):
            free = _free_from_theta(g, theta)
            lev = level_of(free)
            frac = 1.0 - V0_fn(free) / lev if lev > 0 else -1.0
            return -min(lam(theta) / lam_star, frac)
    else:
        level_star = level_of(_free_from_theta(g, best.x))

        def margin(theta):
            return -min(lam(theta) / lam_star, level_of(_free_from_theta(g, theta)) / level_star)

    second = run(margin, [best.x] + [best.x + rng.normal(scale=1.0, size=4) for _ in range(2)])
    if V0_fn is not None and second.fun >= 0.0:
        # conditions 2, 3, 3b cannot hold together: keep the λ_W optimum (the report then names
        # the invariance condition that fails, with λ_W as good as it gets)
        return FreeConstantSearch(_free_from_theta(g, best.x), lam_star, count[0])
    free = _free_from_theta(g, second.x)
    return FreeConstantSearch(free, _lambda_min(build(g, free, const)), count[0])


#: gains searched independently (the two cables share k_q, k_ω: the problem is symmetric)
SEARCH_GAINS = ("k_x", "k_v", "k_qr", "k_wr", "k_q", "k_w")


def _expand_gains(values) -> dict[str, float]:
    k_x, k_v, k_qr, k_wr, k_q, k_w = (float(v) for v in values)
    return {"k_x": k_x, "k_v": k_v, "k_qr": k_qr, "k_wr": k_wr, "k_q1": k_q, "k_q2": k_q,
            "k_w1": k_w, "k_w2": k_w}


@dataclass(frozen=True)
class GainSearch:
    """Result of :func:`search_gains`: best gains, constants, their certificate, the objective
    (certified exponential rate ``λ_W/λ_max(P_upper)`` of ``|z|``) and the evaluation count."""

    gains: dict[str, float]
    free: FreeConstants
    certificate: Certificate
    objective: float
    evaluations: int


def search_gains(params: np.ndarray, domain: Domain, ref: ReferenceBounds, start: Any,
                 V0_fn=None, bounds: tuple[float, float] = (0.25, 4.0), matrix: str = "W",
                 maxiter: int = 3000, seed: int = 0, bounds_reference: Any = None,
                 starts: int = 4) -> GainSearch:
    """Gains (and free constants) that certify a requested domain, with the best certified rate.

    Objective: maximise ``r = λ_W/λ_max(P_upper)`` (the certified rate of ``|z|``), with
    ``Ω̄_j`` from :func:`cable_rate_bound` (it depends on the gains) over ``domain``, gains in
    ``[bounds[0], bounds[1]] × bounds_reference`` (default: ``start``; log-parametrised), the
    two cables sharing ``k_q, k_ω``,
    and ``c = √k σ(θ)``. If ``V0_fn(gains, free)`` is given (the initial ``V``), the objective
    is ``min(r, r_ref (1 − V0/level))``: certification then also needs forward invariance.
    Nelder–Mead from the start and from seeded perturbations; returns the best point and its
    :func:`evaluate_certificate` (which decides — the optimiser only proposes).
    """
    def six(gd):
        return np.log([gd["k_x"], gd["k_v"], gd["k_qr"], gd["k_wr"],
                       math.sqrt(gd["k_q1"] * gd["k_q2"]), math.sqrt(gd["k_w1"] * gd["k_w2"])])

    g0 = gains_dict(start)
    base = six(gains_dict(start if bounds_reference is None else bounds_reference))
    lo, hi = math.log(bounds[0]), math.log(bounds[1])
    u0 = np.clip(six(g0) - base, lo, hi)
    count = [0]

    def unpack(x):
        u = np.clip(x[:6], lo, hi)
        g = _expand_gains(np.exp(base + u))
        return g, _free_from_theta(g, x[6:])

    paper = matrix == "paper"
    work = np.empty((8, 8))
    psis = np.array([domain.psi_r, domain.psi_1, domain.psi_2])

    def objective(x):
        count[0] += 1
        u = np.clip(x[:6], lo, hi)
        g = _expand_gains(np.exp(base + u))
        g8 = gains_array(g)
        sqrt_k = np.sqrt(g8[[0, 2, 4, 5]])
        omega = cable_rate_bound(params, g, domain, ref).omega_bar_j
        if not math.isfinite(omega):
            return 1e6
        cv = _const_vector(make_constants(params, domain, ref, omega, omega))
        lam = _lambda_min_theta(x[6:], g8, sqrt_k, cv, paper, work)
        if not math.isfinite(lam):
            return 1e6
        c = sqrt_k * _sigmoid(x[6:])
        # λ_max(P_upper): the largest of the four 2×2 blocks [a, c; c, 1], in closed form
        a = np.array([g8[0], 2 * g8[2] / (2 - psis[0]), 2 * g8[4] / (2 - psis[1]),
                      2 * g8[5] / (2 - psis[2])])
        lam_pu = float(np.max(0.5 * (a + 1.0 + np.sqrt((a - 1.0) ** 2 + 4.0 * c**2))))
        r = lam / lam_pu
        penalty = float(np.sum(np.maximum(0.0, x[:6] - hi) + np.maximum(0.0, lo - x[:6])))
        if V0_fn is not None:
            free = FreeConstants(*c)
            V0 = V0_fn(g, free)
            level = float(np.min((g8[[2, 4, 5]] - c[1:] ** 2) * psis))
            r = min(r, 0.1 * (1.0 - V0 / level)) if level > 0 else -1.0
        return -r + penalty

    rng = np.random.default_rng(seed)
    free0 = optimise_free_constants(g0, domain_constants(params, g0, domain, ref),
                                    matrix=matrix, restarts=2, seed=seed).free
    x0 = np.concatenate([u0, _theta_from_free(g0, free0)])
    points = [x0] + [x0 + np.concatenate([rng.normal(scale=0.7, size=6),
                                          rng.normal(scale=1.0, size=4)])
                     for _ in range(max(0, starts - 1))]
    best = None
    for s in points:
        res = optimize.minimize(objective, s, method="Nelder-Mead",
                                options={"maxiter": maxiter, "maxfev": maxiter,
                                         "xatol": 1e-5, "fatol": 1e-9, "adaptive": True})
        if best is None or res.fun < best.fun:
            best = res
    g, free = unpack(best.x)
    # refine the free constants for the gains found (pure λ_W maximisation can only help 1–2)
    const = domain_constants(params, g, domain, ref)
    V0 = None if V0_fn is None else V0_fn(g, free)
    cert = evaluate_certificate(g, free, domain, const, V0=V0, matrix=matrix)
    return GainSearch(g, free, cert, -float(best.fun), count[0])


@dataclass(frozen=True)
class ScaleSearch:
    """Result of :func:`largest_certifiable_scale`: the largest scale ``s`` of the template whose
    domain is certified (``decays`` and a positive level), its certificate and gains."""

    scale: float
    domain: Domain | None
    certificate: Certificate | None
    gains: dict[str, float]
    bracket: tuple[float, float]
    evaluations: int


def largest_certifiable_scale(params: np.ndarray, template: Domain, ref: ReferenceBounds,
                              gains: Any, search: bool = False, matrix: str = "W",
                              tol: float = 0.02, s_min: float = 1e-4,
                              s_known: float | None = None,
                              bounds: tuple[float, float] = (0.25, 4.0),
                              maxiter: int = 1000, starts: int = 2) -> ScaleSearch:
    """The largest ``s ≤ 1`` such that ``template.scaled(s)`` is certified a priori (conditions 1,
    2 and a positive level, ``Ω̄_j`` from :func:`cable_rate_bound`), by bisection on ``log s``.

    For each trial ``s`` the free constants are optimised (:func:`optimise_free_constants`); with
    ``search=True`` the gains too (:func:`search_gains`, warm-started from the last certified
    gains; ``maxiter`` and ``starts`` per trial). ``s_known``: a scale already known to be
    certified (skips the lower end of the bracket). Assumes feasibility is monotone in ``s``
    (a smaller domain has smaller constants).
    At the scale found, the free constants are re-chosen to enlarge the certified level
    (``objective="level"``). Returns ``scale = 0`` if even ``s_min`` fails.
    """
    g_start = gains_dict(gains)
    count = [0]

    def trial(s, g):
        dom = template.scaled(s)
        if search:
            found = search_gains(params, dom, ref, g, bounds=bounds, matrix=matrix,
                                 maxiter=maxiter, bounds_reference=g_start, starts=starts)
            count[0] += found.evaluations
            return found.certificate, found.gains
        const = domain_constants(params, g, dom, ref)
        fc = optimise_free_constants(g, const, matrix=matrix, restarts=2)
        count[0] += fc.evaluations
        return evaluate_certificate(g, fc.free, dom, const, matrix=matrix), g

    def finish(s, cert, g, bracket):
        const = cert.constants
        fc = optimise_free_constants(g, const, start=cert.free, matrix=matrix, restarts=2,
                                     domain=cert.domain, objective="level")
        count[0] += fc.evaluations
        better = evaluate_certificate(g, fc.free, cert.domain, const, matrix=matrix)
        if not (better.certified and better.level >= cert.level):
            better = cert
        return ScaleSearch(s, better.domain, better, g, bracket, count[0])

    s_hi = min(1.0, 0.999 * template.max_scale())
    cert, g = trial(s_hi, g_start)
    if cert.certified:
        return finish(s_hi, cert, g, (s_hi, s_hi))
    lo = s_min if s_known is None else min(s_known, s_hi)
    cert_lo, g_lo = trial(lo, g_start)
    if not cert_lo.certified and s_known is not None and lo > s_min:
        lo = s_min
        cert_lo, g_lo = trial(lo, g_start)
    if not cert_lo.certified:
        return ScaleSearch(0.0, None, cert_lo, g_start, (0.0, lo), count[0])
    good = (cert_lo, g_lo)
    hi = s_hi
    while hi / lo > 1.0 + tol:
        mid = math.sqrt(lo * hi)
        cert_mid, g_mid = trial(mid, good[1])
        if cert_mid.certified:
            lo, good = mid, (cert_mid, g_mid)
        else:
            hi = mid
    return finish(lo, good[0], good[1], (lo, hi))


__all__ = [
    "BETA",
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
