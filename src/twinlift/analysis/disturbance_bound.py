"""Theorem 6.1 against simulation: the ultimate error under bounded disturbances and its bound
(``twinlift disturb``; ``docs/equations.md`` §6, ``docs/certificates.md``).

:func:`disturbance_study` runs the scenario at a list of disturbance levels and compares the
measured ultimate error of each run with the bound of Theorem 6.1 evaluated on the tail of that
run; :func:`write_disturbance_study` writes the table as JSON and a log–log figure.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from twinlift.analysis.certify import json_number, simulate_noting_projection
from twinlift.analysis.lyapunov import (
    Z_NAMES,
    TrajectoryTerms,
    certified_levels,
    evaluate_certificate,
    gains_dict,
    lyapunov_function,
    optimise_free_constants,
    trajectory_terms,
    ultimate_bound,
)
from twinlift.errors import ScenarioError
from twinlift.scenario import Scenario

#: channel groups of the study (names of twinlift.disturbances.CHANNELS)
STUDY_CHANNELS = {
    "cables": ("cable_1", "cable_2"),
    "rod_force": ("rod_force",),
    "rod_torque": ("rod_torque",),
    "all": ("rod_force", "rod_torque", "cable_1", "cable_2"),
}


def _disturbed(scenario: Scenario, channels: tuple[str, ...], level: float) -> Scenario:
    """The scenario with the given channels at bound ``level`` (N). A channel the scenario already
    configures keeps its kind and shape; otherwise it is random piecewise-constant (hold 0.5 s,
    one seed per channel)."""
    changes: dict[str, Any] = {}
    for i, name in enumerate(channels):
        current = getattr(scenario.disturbance, name)
        if current.kind == "none":
            changes[f"disturbance.{name}"] = {"kind": "random", "bound": float(level),
                                              "hold": 0.5, "seed": 11 + i}
        else:
            changes[f"disturbance.{name}.bound"] = float(level)
    return scenario.replace(changes, name=f"{scenario.name}-disturbed-{level:g}")


def _tail(terms: TrajectoryTerms, mask: np.ndarray) -> TrajectoryTerms:
    return TrajectoryTerms(t=terms.t[mask], vectors=terms.vectors[mask], psi=terms.psi[mask],
                           dots=terms.dots[mask], cable_force=terms.cable_force[mask],
                           cable_rate=terms.cable_rate[mask], reference=terms.reference)


def disturbance_study(scenario: Scenario, levels, channels: str = "cables", *,
                      tail: float = 0.25, integrator: str = "rk4") -> dict[str, Any]:
    """Ultimate error under bounded disturbances against the bound of Theorem 6.1.

    For each level δ (N) the chosen channels get ``|Δ| ≤ δ`` (:func:`_disturbed`), the scenario
    is simulated (``integrator``, default ``rk4``: continuous control, so that the Euler O(h)
    error floor does not mix with the disturbance), and over the last ``tail`` fraction of the
    run:

    * the measured ultimate error ``max |z|``;
    * the a-posteriori certificate of that part of the run (visited domain, constants measured
      on it, free constants maximising λ_W) and, where ``λ_W > 0``, Theorem 6.1 with the applied
      bounds: ``E`` (:func:`~twinlift.analysis.lyapunov.disturbance_vector`), ``d_1`` and
      ``limsup |z| ≤ (|E|/λ_W)√(λ_max(P_upper)/λ_min(P_lower))``; ``V`` decreases wherever
      ``V > d_1``, so on the tail ``V ≤ max(V(t_0), d_1)`` (reported as ``V_tail_start/d_1``);
    * ``conservativeness = bound / measured``, and the log–log slope of measured error vs level
      (1 for a linear response);
    * ``inside_domain``: whether ``{V ≤ d_1}`` fits in the tail's domain (below its certified
      level, :func:`~twinlift.analysis.lyapunov.certified_levels`), which Theorem 6.1 needs to be
      self-consistent; a bound far above the measured error is still an upper bound, but a
      bound outside the domain certifies nothing by itself.

    The §6 model adds ``Δq_j/(m_Q L_c)`` to ``ė_ωj`` only; on the reduced plant a cable
    disturbance does exactly that (it is perpendicular to the cable and does not change the
    tensions), so for ``channels="cables"`` the comparison is exact. A rod force or torque on
    the reduced plant also changes the cable tensions and the rod accelerations the cable loop
    predicts, so the effective disturbances of the error equations differ from the applied ones
    (see ``docs/certificates.md``); the bound is then reported with the applied bounds as ``E``.
    """
    if channels not in STUDY_CHANNELS:
        raise ScenarioError(f"channels = {channels!r}: allowed: {', '.join(STUDY_CHANNELS)}",
                            field="channels")
    levels = [float(v) for v in levels]
    if not levels or any(not (v >= 0.0 and math.isfinite(v)) for v in levels):
        raise ScenarioError(f"levels = {levels!r}: need one or more finite numbers >= 0 (N)",
                            field="levels")
    if not 0.0 < tail < 1.0:
        raise ScenarioError(f"tail = {tail!r}: must lie in (0, 1)", field="tail")
    names = STUDY_CHANNELS[channels]
    params = scenario.params.to_array()
    gains = gains_dict(scenario.gains)
    rows = []
    for level in levels:
        sc = _disturbed(scenario, names, level)
        result, _ = simulate_noting_projection(sc, integrator=integrator)
        row: dict[str, Any] = {"level": level, "status": result.status,
                               "failure": result.failure_message() or None}
        if result.t.size < 4:
            rows.append(row)
            continue
        terms = trajectory_terms(result)
        t0 = (1.0 - tail) * result.t[-1]
        sub = _tail(terms, result.t >= t0)
        z = np.linalg.norm(sub.z, axis=1)
        row.update(tail_start=json_number(sub.t[0]), ultimate_z=json_number(z.max()),
                   ultimate={k: json_number(v) for k, v in zip(Z_NAMES, sub.z.max(axis=0),
                                                          strict=True)})
        const = sub.measured_constants(params)
        fc = optimise_free_constants(gains, const, restarts=2)
        cert = evaluate_certificate(gains, fc.free, sub.visited_domain(), const,
                                    mode="trajectory")
        row.update(lambda_W=json_number(cert.lambda_W), tail_domain=cert.domain.as_dict())
        bounds = sc.disturbance.bounds
        if cert.decays:
            lv = certified_levels(gains, fc.free, cert.domain)
            ub = ultimate_bound(cert, params, bounds["rod_force"], bounds["rod_torque"],
                                bounds["cable_1"], bounds["cable_2"])
            V = lyapunov_function(sub, gains, fc.free)["V"]
            row.update(bound_z=json_number(ub.z_limsup), d_1=json_number(ub.d_1),
                       E=ub.as_dict()["E"],
                       V_tail_start_over_d_1=json_number(V[0] / ub.d_1) if ub.d_1 > 0 else None,
                       V_tail_max_over_d_1=json_number(V.max() / ub.d_1) if ub.d_1 > 0 else None,
                       holds=bool(z.max() <= ub.z_limsup),
                       # Theorem 6.1 proper needs the ultimate set {V <= d_1} inside the domain
                       # whose constants were used: below the domain's certified level
                       inside_domain=bool(ub.d_1 < min(min(lv[0]), min(lv[1].values()))),
                       conservativeness=json_number(ub.z_limsup / z.max()) if z.max() > 0 else None)
        else:
            row.update(bound_z=None, holds=None,
                       note="lambda_W <= 0 on the tail: Theorem 6.1 gives no bound here")
        rows.append(row)
    measured = [(r["level"], r.get("ultimate_z")) for r in rows
                if r.get("ultimate_z") and r["level"] > 0]
    slope = None
    if len(measured) >= 2:
        x, y = np.log([m[0] for m in measured]), np.log([m[1] for m in measured])
        slope = float(np.polyfit(x, y, 1)[0])
    return {"scenario": scenario.name, "channels": list(names), "integrator": integrator,
            "tail": tail, "levels": rows, "slope": slope,
            "exact_model": channels == "cables",
            "all_hold": all(r.get("holds") is not False for r in rows)}


def write_disturbance_study(study: dict[str, Any], out: str | Path) -> dict[str, Path]:
    """``disturbance_study.json`` and ``disturbance_study.{png,pdf}`` (log–log: measured
    ultimate |z| and the Theorem 6.1 bound against the level) into ``out``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "disturbance_study.json"}
    paths["json"].write_text(json.dumps(study, indent=2, allow_nan=False) + "\n")
    rows = [r for r in study["levels"] if r.get("ultimate_z") and r["level"] > 0]
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    if rows:
        lv = [r["level"] for r in rows]
        ax.loglog(lv, [r["ultimate_z"] for r in rows], "o-", label="measured max |z| (tail)")
        b = [(r["level"], r["bound_z"]) for r in rows if r.get("bound_z")]
        if b:
            ax.loglog(*zip(*b, strict=True), "s--", label="Theorem 6.1 bound")
    ax.set_xlabel("disturbance bound (N) on " + ", ".join(study["channels"]))
    ax.set_ylabel("ultimate error |z| over the tail\n(z = all eight errors, mixed units)")
    slope = study.get("slope")
    ax.set_title(f"{study['scenario']}: ultimate error vs disturbance"
                 + (f" (slope {slope:.2f})" if slope is not None else ""))
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_lines():
        ax.legend()
    for ext in ("png", "pdf"):
        paths[ext] = out / f"disturbance_study.{ext}"
        fig.savefig(paths[ext], dpi=130, bbox_inches="tight")
    return paths


__all__ = ["STUDY_CHANNELS", "disturbance_study", "write_disturbance_study"]
