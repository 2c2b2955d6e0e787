"""The matrices of the certificate: P bounds, W, the paper's block W, closed-form eigenvalues."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from twinlift.analysis.lyapunov.constants import Constants
from twinlift.analysis.lyapunov.inputs import Domain, FreeConstants, gains_array, gains_dict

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
def lambda_min_theta(theta, g, sqrt_k, cv, paper, w):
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


def const_vector(const: Constants) -> np.ndarray:
    return np.array([const.alpha, const.beta, const.Omega_r, const.C_qr, const.C, const.C_q1,
                     const.C_q2, const.m_r, const.j_r, const.e_x_bar, const.alpha_r])


def _free_vector(free: FreeConstants) -> np.ndarray:
    return np.array([free.c_x, free.c_qr, free.c_q1, free.c_q2], dtype=float)


def W_matrix(gains: Any, free: FreeConstants, const: Constants) -> np.ndarray:
    """The symmetric 8×8 ``W`` of ``docs/equations.md`` §7 with ``V̇ ≤ −zᵀ W z``, assembled once
    (E19).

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
    _assemble_W(gains_array(gains), _free_vector(free), const_vector(const), False, w)
    return w


def paper_W(gains: Any, free: FreeConstants, const: Constants) -> np.ndarray:
    """PAPER'S BLOCK FORM of ``W`` (Goodman & Colombo, proof of Thm 4.1), with the corrected
    constants of ``docs/equations.md`` §7 (C with gravity, ``k_ωr + Ω̄_r`` for ``C_qr² + k_ωr``,
    ``αβ``,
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
    _assemble_W(gains_array(gains), _free_vector(free), const_vector(const), True, w)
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


def lambda_min(m: np.ndarray) -> float:
    if not np.all(np.isfinite(m)):
        return -math.inf
    return float(np.linalg.eigvalsh(m)[0])
