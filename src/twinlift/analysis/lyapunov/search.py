"""Searches (SciPy optimisers) for free constants, gains and the largest certifiable domain."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize

from twinlift.analysis.lyapunov.certificate import (
    Certificate,
    certified_levels,
    evaluate_certificate,
)
from twinlift.analysis.lyapunov.constants import (
    Constants,
    cable_rate_bound,
    domain_constants,
    make_constants,
)
from twinlift.analysis.lyapunov.inputs import (
    Domain,
    FreeConstants,
    ReferenceBounds,
    gains_array,
    gains_dict,
)
from twinlift.analysis.lyapunov.matrices import (
    W_matrix,
    const_vector,
    lambda_min,
    lambda_min_theta,
    paper_W,
)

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
    cv = const_vector(const)
    paper = matrix == "paper"
    work = np.empty((8, 8))

    def lam(theta):
        count[0] += 1
        value = lambda_min_theta(np.asarray(theta, dtype=float), g8, sqrt_k, cv, paper, work)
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
    return FreeConstantSearch(free, lambda_min(build(g, free, const)), count[0])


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
        cv = const_vector(make_constants(params, domain, ref, omega, omega))
        lam = lambda_min_theta(x[6:], g8, sqrt_k, cv, paper, work)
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
