"""``twinlift certify``: Theorem 4.1 evaluated for a scenario's gains (``docs/equations.md`` §7).

:func:`certify` simulates the scenario, recomputes the error vectors along the run
(:func:`twinlift.analysis.lyapunov.trajectory_terms`) and evaluates the certificate

* **a posteriori, on the visited domain**: ``ψ_i = max_t Ψ_i(t)``, ``ē = max_t |e|`` and
  ``Ω̄_j = max_t |ω̃_j(t)|`` measured along the run, ``Ω̄_r``, ``Ω̄̇_r``, ``Ā`` from the reference
  on the time grid; the free constants maximise ``λ_min(W)``. Certified (conditions 1, 2) means
  that the inequality chain of Theorem 4.1 proves ``V(t) ≤ V(0) e^{−rate t}`` along this run;
* **a priori, on the largest certifiable scaling of that domain** (``region``): the largest
  ``s`` for which ``s × visited domain`` is certified with ``Ω̄_j`` bounded over the whole domain
  (:func:`~twinlift.analysis.lyapunov.cable_rate_bound`), and its certified level: every state
  with ``V < level`` converges exponentially;
* on a **user-given domain** (a priori, with the scenario's ``V(0)`` for condition 3);
* with ``search=True``, for **searched gains**: the largest certifiable scale of the template
  (the user domain, else the visited one) over gains and constants, the certificate of the best
  gains, and two simulations with them: from the scenario's own initial state, and from its
  initial errors shrunk until ``V(0)`` is below the certified level (where the certificate
  applies: the run must stay in the certified domain and decay at the certified rate).

The report is a frozen :class:`CertificateReport`; ``.as_dict()`` is its JSON.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from twinlift.analysis.lyapunov import (
    Certificate,
    Domain,
    FreeConstants,
    ScaleSearch,
    TrajectoryTerms,
    domain_constants,
    evaluate_certificate,
    gains_array,
    gains_dict,
    largest_certifiable_scale,
    lyapunov_function,
    optimise_free_constants,
    trajectory_terms,
    trajectory_terms_from_states,
)
from twinlift.control.geometric import control_terms
from twinlift.engine.compile import project_initial_state
from twinlift.errors import InitialStateProjectedWarning, ScenarioError
from twinlift.layout import FF_EXACT, Q_1, Q_2, Q_R, STATE_FIELDS, V_R, W_1, W_2, W_R, X_R
from twinlift.reference import sample_reference
from twinlift.scenario import Scenario

# ==============================================================================================
# helpers
# ==============================================================================================


def simulate_noting_projection(scenario: Scenario, **overrides):
    """``(simulate(scenario, **overrides), notes)``: the projection warnings become notes."""
    from twinlift.simulate import simulate

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InitialStateProjectedWarning)
        result = simulate(scenario, **overrides)
    notes = [str(w.message) for w in caught if issubclass(w.category, InitialStateProjectedWarning)]
    return result, notes


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _tangent(q, v):
    return v - (v @ q) * q


def _rotate_toward(base, target_old, base_old, sigma):
    """A unit vector at ``σ`` times the angle between ``base_old`` and ``target_old`` from
    ``base``, turned about the axis ``base_old × target_old`` (made perpendicular to ``base``)."""
    cross = np.cross(base_old, target_old)
    s = np.linalg.norm(cross)
    angle = math.atan2(s, float(base_old @ target_old))
    if s < 1e-15:
        return base.copy()
    axis = _tangent(base, cross / s)
    n = np.linalg.norm(axis)
    if n < 1e-15:
        return base.copy()
    axis /= n
    phi = sigma * angle
    return math.cos(phi) * base + math.sin(phi) * np.cross(axis, base)


def _initial_terms(scenario: Scenario, x0: np.ndarray, gains=None):
    xd, qd = sample_reference(scenario.reference, np.array([0.0]))
    g = scenario.gains.to_array() if gains is None else gains_array(gains)
    return control_terms(np.ascontiguousarray(x0), xd[0], qd[0], scenario.params.to_array(), g,
                         FF_EXACT), xd[0], qd[0]


def shrink_initial_errors(scenario: Scenario, sigma: float) -> Scenario:
    """The scenario with its initial tracking errors scaled by ``σ ∈ [0, 1]``.

    ``e_x(0), e_v(0)`` are scaled exactly; ``q_r(0)`` and ``q_j(0)`` are turned toward ``q̃_r(0)``
    and ``q̃_j(0)`` (the latter recomputed at the new rod state) so that their angles scale by
    ``σ``; ``ω_i(0) = Π_{q_i} ω̃_i + σ Π_{q_i} e_ωi(0)``. ``σ = 1`` gives back the (projected)
    initial state, ``σ = 0`` the state on the reference (all errors zero).
    """
    if not 0.0 <= sigma <= 1.0:
        raise ScenarioError(f"sigma = {sigma!r}: must lie in [0, 1]", field="sigma")
    x0, _ = project_initial_state(scenario.initial.to_array(), warn=False)
    old, xd, qd = _initial_terms(scenario, x0)
    x = x0.copy()
    x[X_R:X_R + 3] = xd[0] + sigma * (x0[X_R:X_R + 3] - xd[0])
    x[V_R:V_R + 3] = xd[1] + sigma * (x0[V_R:V_R + 3] - xd[1])
    q_d = _unit(qd[0])
    q_r = _unit(_rotate_toward(q_d, x0[Q_R:Q_R + 3], q_d, sigma))
    w_tilde = np.cross(qd[0], qd[1])
    x[Q_R:Q_R + 3] = q_r
    x[W_R:W_R + 3] = _tangent(q_r, w_tilde + sigma * np.array(old.L0.e_wr))
    mid, _, _ = _initial_terms(scenario, x)  # q̃_j depends on the rod state only
    for iq, new_c, old_c in ((Q_1, mid.C1, old.C1), (Q_2, mid.C2, old.C2)):
        q_j = _unit(_rotate_toward(_unit(new_c.q_tilde), x0[iq:iq + 3], _unit(old_c.q_tilde),
                                   sigma))
        x[iq:iq + 3] = q_j
    new, _, _ = _initial_terms(scenario, x)  # ω̃_j depends on q_j, not on ω_j
    for (iq, iw), new_c, old_c in (((Q_1, W_1), new.C1, old.C1), ((Q_2, W_2), new.C2, old.C2)):
        q_j = x[iq:iq + 3]
        x[iw:iw + 3] = _tangent(q_j, np.array(new_c.omega_tilde) + sigma * np.array(old_c.e_w))
    changes = {f"initial.{name}": [float(v) for v in x[i:i + 3]]
               for name, i in STATE_FIELDS.items()}
    return scenario.replace(changes, name=f"{scenario.name}-shrunk-{sigma:.3g}")


def initial_lyapunov(scenario: Scenario, gains: Any, free: FreeConstants) -> float:
    """``V(0)`` of a scenario's (projected) initial state for given gains and constants."""
    x0, _ = project_initial_state(scenario.initial.to_array(), warn=False)
    xd, qd = sample_reference(scenario.reference, np.array([0.0]))
    terms = trajectory_terms_from_states(x0[None], xd, qd, scenario.params.to_array(), gains)
    return float(lyapunov_function(terms, gains, free)["V"][0])


def _initial_lyapunov_fn(scenario: Scenario, gains: Any):
    """``free -> V(0)``: the error vectors at t = 0 are computed once for these gains."""
    x0, _ = project_initial_state(scenario.initial.to_array(), warn=False)
    xd, qd = sample_reference(scenario.reference, np.array([0.0]))
    terms = trajectory_terms_from_states(x0[None], xd, qd, scenario.params.to_array(), gains)
    return lambda free: float(lyapunov_function(terms, gains, free)["V"][0])


def json_number(v):
    """``float(v)`` for a JSON report, or None when it is absent or not finite."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _trajectory_measurements(terms: TrajectoryTerms, V: np.ndarray, cert: Certificate,
                             domain: Domain | None = None) -> dict[str, Any]:
    """Measured decay of V and |z| along a run, against the certificate's rate and domain."""
    t = terms.t
    z = np.linalg.norm(terms.z, axis=1)
    out = {"V0": json_number(V[0]), "V_final": json_number(V[-1]), "z0": json_number(z[0]),
           "z_final": json_number(z[-1]), "t_final": json_number(t[-1])}
    if t[-1] > 0 and V[0] > 0 and V[-1] > 0:
        out["rate_measured"] = json_number(math.log(V[0] / V[-1]) / t[-1])
    else:
        out["rate_measured"] = None
    if cert.decays:
        # worst ratio of V(t) to the certified envelope V(0) exp(-rate t) (≤ 1 if it holds)
        out["V_over_envelope_max"] = json_number(np.max(V / (V[0] * np.exp(-cert.rate_V * t))))
        out["z_over_transient_bound_max"] = json_number(np.max(z / cert.transient_bound(z[0], t)))
    if domain is not None:
        inside = domain.contains(terms.z, terms.psi, rtol=1e-9)
        out["fraction_in_domain"] = json_number(inside.mean())
    return out


#: what each condition of Theorem 4.1 (docs/equations.md §7) means, by its number
CONDITION_MEANINGS: dict[str, str] = {
    "1": "V is positive definite: P_lower > 0, i.e. c_x < sqrt(k_x) and c_qi < sqrt(k_qi)",
    "2": "V decreases: lambda_min(W) > 0, so dV/dt <= -z'Wz < 0 wherever the domain's "
         "constants hold",
    "3": "the rod and cable direction errors stay in the domain: V(0) < (k_qi - c_qi^2) psi_i "
         "keeps every Psi_i below its bound psi_i",
    "3b": "the position, velocity and angular-velocity errors stay in the domain: the set "
          "{V <= V(0)} lies inside the bounds on |e_x|, |e_v|, |e_w|",
}


#: the same, short: in the line that says a condition fails
CONDITION_SHORT: dict[str, str] = {
    "1": "V positive definite, P_lower > 0",
    "2": "V decreases, lambda_min(W) > 0",
    "3": "rod and cable direction errors stay in the domain",
    "3b": "position, velocity and angular-velocity errors stay in the domain",
}


def _condition_number(name: str) -> str:
    """``"2: lambda_min(W) > 0"`` -> ``"2"``."""
    return name.split(":", 1)[0].strip()


def _failure_text(c) -> str:
    """``condition 2 (V decreases, lambda_min(W) > 0) fails: <message>``."""
    number = _condition_number(c.name)
    meaning = CONDITION_SHORT.get(number, c.name)
    return f"condition {number} ({meaning}) fails: {c.message}"


def _legend_lines() -> list[str]:
    """The head of the report: Theorem 4.1's conditions in words, and what V(0) is."""
    lines = ["Theorem 4.1 (docs/equations.md §7) proves that the tracking errors z converge "
             "exponentially from a domain of errors when"]
    lines += [f"  condition {k:<2}  {m}" for k, m in CONDITION_MEANINGS.items()]
    lines.append("  V is the Lyapunov function; it depends on the free constants c_x, c_qr, c_qj "
                 "that each certificate chooses, so V(0) (V at the scenario's initial state) is "
                 "always given with the constants of the certificate it is compared with.")
    return lines


def _domain_text(d: Domain) -> str:
    """A domain in words with units (bounds that are infinite are left out)."""
    parts = [f"Psi_r <= {d.psi_r:.3g}", f"Psi_1 <= {d.psi_1:.3g}", f"Psi_2 <= {d.psi_2:.3g}"]
    for name, unit in (("e_x", "m"), ("e_v", "m/s"), ("e_wr", "rad/s"), ("e_w1", "rad/s"),
                       ("e_w2", "rad/s")):
        value = getattr(d, name)
        if math.isfinite(value):
            parts.append(f"|{name}| <= {value:.3g} {unit}")
    return ", ".join(parts)


# ==============================================================================================
# the report
# ==============================================================================================


@dataclass(frozen=True)
class SearchReport:
    """The ``--search`` part of a report (see :func:`certify`)."""

    template: Domain
    scale: ScaleSearch
    certificate: Certificate | None
    own_start: dict[str, Any]
    certified_start: dict[str, Any]
    sigma: float | None

    def as_dict(self) -> dict[str, Any]:
        cert = self.certificate
        return {
            "template": self.template.as_dict(),
            "scale": json_number(self.scale.scale),
            "bracket": [json_number(v) for v in self.scale.bracket],
            "evaluations": int(self.scale.evaluations),
            "gains": dict(self.scale.gains),
            "certificate": None if cert is None else cert.as_dict(),
            "sigma": json_number(self.sigma),
            "own_start": self.own_start,
            "certified_start": self.certified_start,
        }


@dataclass(frozen=True)
class CertificateReport:
    """What :func:`certify` found. ``certified`` is the a-posteriori certificate on the visited
    domain (``visited``); ``region``, ``user`` and ``search`` are the a-priori ones."""

    scenario: str
    status: str
    failure: str
    notes: tuple[str, ...]
    visited: Certificate | None
    visited_paper: Certificate | None
    measured: dict[str, Any]
    region: ScaleSearch | None
    region_V0: float | None
    user: Certificate | None
    search: SearchReport | None = None

    @property
    def certified(self) -> bool:
        return self.visited is not None and self.visited.certified

    def as_dict(self) -> dict[str, Any]:
        v = self.visited
        out: dict[str, Any] = {"scenario": self.scenario, "status": self.status,
                               "failure": self.failure or None, "notes": list(self.notes)}
        if v is not None:
            d = v.as_dict()
            out.update({k: d[k] for k in ("certified", "lambda_W", "lambda_P_lower_min",
                                          "lambda_P_upper_max", "rate", "domain", "gains",
                                          "reasons")})
            out["visited"] = d
        else:
            out.update(certified=False, lambda_W=None, lambda_P_lower_min=None,
                       lambda_P_upper_max=None, rate=None, domain=None, gains=None,
                       reasons=[{"name": "simulation", "message": self.failure}])
            out["visited"] = None
        out["visited_paper_W"] = None if self.visited_paper is None else {
            "lambda_W": json_number(self.visited_paper.lambda_W),
            "certified": self.visited_paper.certified,
            "free_constants": self.visited_paper.free.as_dict()}
        out["measured"] = self.measured
        if self.region is not None:
            r = self.region
            out["region"] = {
                "scale": json_number(r.scale), "bracket": [json_number(b) for b in r.bracket],
                "certificate": None if r.certificate is None or not r.scale
                else r.certificate.as_dict(),
                "V0": json_number(self.region_V0),
                "initial_state_certified": bool(
                    r.scale and self.region_V0 is not None and r.certificate is not None
                    and self.region_V0 < r.certificate.level),
            }
        else:
            out["region"] = None
        out["user_domain"] = None if self.user is None else self.user.as_dict()
        out["search"] = None if self.search is None else self.search.as_dict()
        return out

    def summary_text(self) -> str:
        """The human summary the CLI prints: what each condition of Theorem 4.1 means, then
        the a-posteriori certificate (visited domain), the a-priori ones (largest certified
        scaling of it, a given domain) and the gain search, each in words."""
        lines = [f"certify: scenario {self.scenario!r} (simulation {self.status})"]
        if self.failure:
            lines.append(f"  simulation: {self.failure}")
        lines += _legend_lines()
        v = self.visited
        if v is not None:
            lines.append("A posteriori, on the domain this run visits (constants measured along "
                         "the run; conditions 1 and 2 required):")
            lines.append(f"  domain: {_domain_text(v.domain)}; largest cable-direction rate "
                         f"sup|omega~_j| = {v.constants.Omega_1:.3g}, "
                         f"{v.constants.Omega_2:.3g} rad/s")
            verdict = "CERTIFIED" if v.certified else "NOT certified"
            lines.append(f"  the scenario's gains are {verdict} there: lambda_min(W) = "
                         f"{v.lambda_W:.4g} at the free constants c_x, c_qr, c_qj that maximise "
                         f"it (with the paper's block form of W: "
                         f"{self.visited_paper.lambda_W:.4g})")
            if v.certified:
                lines.append(f"  so V decays at >= {v.rate_V:.4g} 1/s along the run "
                             f"(measured {self.measured.get('rate_measured') or float('nan'):.4g}"
                             " 1/s)")
            lines += [f"  {_failure_text(c)}" for c in v.failing()]
        if self.region is not None:
            lines += self._region_lines()
        if self.user is not None:
            u = self.user
            verdict = "CERTIFIED" if u.certified else "NOT certified"
            lines.append("A priori, on the user domain given with --domain (constants bounded "
                         "over it; conditions 1, 2, 3, 3b required):")
            lines.append(f"  domain: {_domain_text(u.domain)}")
            lines.append(f"  the scenario's gains are {verdict} there: lambda_min(W) = "
                         f"{u.lambda_W:.4g}, certified level V < {u.level:.4g}; this run's "
                         f"V(0) = {u.V0:.4g} (with this certificate's free constants)")
            lines += [f"  {_failure_text(c)}" for c in u.failing()]
        if self.search is not None:
            lines += self._search_lines()
        return "\n".join(lines)

    def _region_lines(self) -> list[str]:
        r = self.region
        lines = ["A priori, on scaled copies of the visited domain (constants bounded over the "
                 "whole domain; conditions 1, 2, 3, 3b required):"]
        if not (r.scale and r.certificate is not None):
            lines.append("  no scaling of the visited domain down to "
                         f"{r.bracket[1]:.2g} × is certified for the scenario's gains")
            return lines
        c = r.certificate
        lines.append(f"  {r.scale:.3g} × the visited domain is certified for the scenario's "
                     f"gains: lambda_min(W) = {c.lambda_W:.3g}, and every state with "
                     f"V < {c.level:.3g} stays in it and V decays at >= {c.rate_V:.3g} 1/s")
        if self.region_V0 is not None:
            inside = self.region_V0 < c.level
            where = ("inside: the certificate covers this run" if inside else
                     f"{self.region_V0 / c.level:.2g} × that level: the certificate does not "
                     "cover this run's start")
            lines.append(f"  this run's initial state: V(0) = {self.region_V0:.4g} (with this "
                         f"certificate's free constants), {where}")
        return lines

    def _search_lines(self) -> list[str]:
        s = self.search
        lines = ["Gain search (gains and free constants maximising the certified scaling of "
                 "the template):"]
        where = (f"the domain the {self.scenario!r} run visits" if self.user is None
                 else "the user domain given with --domain")
        if s.certificate is None or not s.scale.scale:
            lines.append(f"  no gains found that certify any scaling of {where}")
            return lines
        c = s.certificate
        gains = ", ".join(f"{k}={val:.3g}" for k, val in s.scale.gains.items())
        own = (f" (the scenario's own gains: {self.region.scale:.3g} ×)"
               if self.user is None and self.region is not None and self.region.scale else "")
        lines.append(f"  the searched gains {gains} certify {s.scale.scale:.3g} × {where}{own}: "
                     f"every state with V < {c.level:.4g} stays in it and V decays at >= "
                     f"{c.rate_V:.4g} 1/s (lambda_min(W) = {c.lambda_W:.4g})")
        own_run = s.own_start
        v0_text = " (" + ("inside" if own_run.get("inside_certified_level") else "outside") \
            + " the certified level)"
        lines.append(f"  run with them from the scenario's initial state{v0_text}: "
                     f"{own_run.get('status')}, final |z| = "
                     f"{own_run.get('z_final') or float('nan'):.3g}")
        cs = s.certified_start
        if cs:
            frac = cs.get("fraction_in_domain")
            lines.append(
                f"  run with them from the initial errors scaled by {s.sigma:.3g} "
                f"(V(0) = {cs.get('V0_over_level') or float('nan'):.3g} × the certified level, "
                f"rk4): {cs.get('status')}, in the certified domain at "
                f"{100.0 * frac if frac is not None else float('nan'):.4g} % of the samples, "
                f"max V(t) / (V(0) exp(-rate t)) = "
                f"{cs.get('V_over_envelope_max') or float('nan'):.3g} (<= 1: the certified decay "
                f"holds), final |z| = {cs.get('z_final') or float('nan'):.3g}")
        return lines


# ==============================================================================================
# certify
# ==============================================================================================


def _as_domain(domain) -> Domain | None:
    if domain is None or isinstance(domain, Domain):
        return domain
    if isinstance(domain, str):
        return Domain.parse(domain)
    if isinstance(domain, dict):
        try:
            return Domain(**domain)
        except TypeError as exc:
            raise ScenarioError(f"domain: {exc}", field="domain") from None
    raise ScenarioError(f"domain: expected a Domain, a mapping or 'psi_r,psi_q,e_x,e_v,e_w', "
                        f"got {type(domain).__name__}", field="domain")


def _run_summary(result, terms: TrajectoryTerms | None = None, V=None, cert=None,
                 domain=None) -> dict[str, Any]:
    out: dict[str, Any] = {"status": result.status, "integrator": result.scenario.solver.integrator,
                           "failure": result.failure_message() or None}
    if terms is not None and V is not None and cert is not None:
        out.update(_trajectory_measurements(terms, V, cert, domain))
    else:
        z = np.linalg.norm(result.error_array, axis=1)
        out.update(z0=json_number(z[0]) if z.size else None,
                   z_final=json_number(z[-1]) if z.size else None)
    if result.t.size:
        z = np.linalg.norm(result.error_array, axis=1)
        out["converged"] = bool(result.ok and z[-1] < 1e-2 * max(z[0], 1e-12))
    return out


def certify(scenario: Scenario, domain: Domain | str | dict | None = None, search: bool = False,
            *, region: bool = True, tol: float = 0.02,
            gain_bounds: tuple[float, float] = (0.25, 4.0)) -> CertificateReport:
    """Evaluate Theorem 4.1 for a scenario (see the module docstring for what is computed).

    Parameters
    ----------
    scenario : Scenario
    domain : Domain, str or dict, optional
        A user domain (``"psi_r,psi_q,e_x,e_v,e_w"``): certified a priori with the scenario's
        ``V(0)``; with ``search``, also the template of the gain search.
    search : bool
        Search gains (in ``gain_bounds`` × the scenario's gains) and constants that certify the
        largest scaling of the template, and simulate them.
    region : bool
        Compute the largest a-priori certifiable scaling of the visited domain for the
        scenario's own gains (a bisection; a few seconds).
    tol : float
        Relative tolerance of the bisections on the scale.
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError("scenario: expected a twinlift.Scenario, got "
                            f"{type(scenario).__name__}")
    user_domain = _as_domain(domain)
    params = scenario.params.to_array()
    gains = gains_dict(scenario.gains)

    result, notes = simulate_noting_projection(scenario)
    if result.t.size < 2:
        return CertificateReport(scenario.name, result.status, result.failure_message()
                                 or "no samples recorded", tuple(notes), None, None, {}, None,
                                 None, None)
    terms = trajectory_terms(result)
    ref = terms.reference
    visited = terms.visited_domain()
    const_v = terms.measured_constants(params)

    fc = optimise_free_constants(gains, const_v)
    V = lyapunov_function(terms, gains, fc.free)["V"]
    cert_v = evaluate_certificate(gains, fc.free, visited, const_v, V0=float(V[0]),
                                  mode="trajectory")
    fc_p = optimise_free_constants(gains, const_v, matrix="paper")
    V_p = lyapunov_function(terms, gains, fc_p.free)["V"]
    cert_vp = evaluate_certificate(gains, fc_p.free, visited, const_v, V0=float(V_p[0]),
                                   mode="trajectory", matrix="paper")
    measured = _trajectory_measurements(terms, V, cert_v)

    region_result = None
    region_V0 = None
    if region:
        region_result = largest_certifiable_scale(params, visited, ref, gains, tol=tol)
        if region_result.scale and region_result.certificate is not None:
            region_V0 = initial_lyapunov(scenario, gains, region_result.certificate.free)

    cert_u = None
    if user_domain is not None:
        const_u = domain_constants(params, gains, user_domain, ref)
        V0_fn = _initial_lyapunov_fn(scenario, gains)
        fc_u = optimise_free_constants(gains, const_u, domain=user_domain, V0_fn=V0_fn)
        cert_u = evaluate_certificate(gains, fc_u.free, user_domain, const_u,
                                      V0=V0_fn(fc_u.free), mode="domain")

    search_report = None
    if search:
        search_report = _search(scenario, user_domain or visited, ref,
                                None if region_result is None or user_domain is not None
                                else region_result.scale, tol, gain_bounds)

    return CertificateReport(scenario.name, result.status, result.failure_message(),
                             tuple(notes), cert_v, cert_vp, measured, region_result, region_V0,
                             cert_u, search_report)


def _search(scenario: Scenario, template: Domain, ref, s_known, tol,
            gain_bounds) -> SearchReport:
    params = scenario.params.to_array()
    found = largest_certifiable_scale(params, template, ref, scenario.gains, search=True,
                                      tol=tol, s_known=s_known or None, bounds=gain_bounds)
    cert = found.certificate if found.scale else None
    if cert is None:
        return SearchReport(template, found, None, {}, {}, None)
    g = found.gains
    searched = scenario.replace({"gains": g}, name=f"{scenario.name}-searched")

    # 1. the searched gains from the scenario's own initial state (not necessarily certified)
    res_own, _ = simulate_noting_projection(searched)
    own = _run_summary(res_own)
    V0_own = initial_lyapunov(searched, g, cert.free)
    own.update(V0=json_number(V0_own), inside_certified_level=bool(V0_own < cert.level))

    # 2. initial errors shrunk until V(0) < level/2, simulated with continuous control (rk4): the
    #    certificate applies, so the run must stay in the certified domain and decay at its rate
    sigma, start = 1.0, searched
    V0 = V0_own
    for _ in range(60):
        if V0 < 0.5 * cert.level:
            break
        sigma *= max(0.05, min(0.9, 0.9 * math.sqrt(0.5 * cert.level / V0)))
        start = shrink_initial_errors(searched, sigma)
        V0 = initial_lyapunov(start, g, cert.free)
    certified_start: dict[str, Any] = {}
    if V0 < 0.5 * cert.level:
        res, _ = simulate_noting_projection(start, integrator="rk4")
        terms = trajectory_terms(res)
        V = lyapunov_function(terms, g, cert.free)["V"]
        certified_start = _run_summary(res, terms, V, cert, cert.domain)
        certified_start["V0_over_level"] = json_number(V0 / cert.level)
    else:
        sigma = None
    return SearchReport(template, found, cert, own, certified_start, sigma)


__all__ = ["CertificateReport", "SearchReport", "certify", "initial_lyapunov",
           "shrink_initial_errors"]
