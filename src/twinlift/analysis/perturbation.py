"""The elastic → reduced study: how the elastic closed loop approaches the reduced one as ε → 0.

``docs/equations.md`` §2.2 writes the cables as ``k = k̄/ε²``, ``c = c̄/ε``; Proposition 4.3 of the
paper
claims ``x(t, ε) − x(t) = O(ε)`` for the closed loop, and erratum E27 reports that the rod position
was measured to deviate by O(ε²). This module measures it.

For each ε the **elastic** closed loop (§2, attitude layer off: the study compares cable models)
and the **reduced** closed loop (§3) run with the same controller, gains, reference and initial
data (the reduced initial state; the elastic cables start at their static stretch
``l_j = L_c + T_j/k`` or unstretched, ``l̇_j = 0``). The maximum over the common time grid of

* ``|x_r^ε − x_r|`` (m), the rod position,
* the angle between ``q_r^ε`` and ``q_r`` (rad), the rod attitude,
* the larger of the two angles between ``q_j^ε`` and ``q_j`` (rad), the cable directions,
* ``|v_r^ε − v_r|`` (m/s), the rod velocity,

is recorded, and slopes are fitted to ``log(deviation)`` against ``log ε`` by least squares.

**Step per ε.** The fast cable modes solve ``s² + c̄ a s + k̄ a = 0`` in the boundary-layer time
``τ = t/ε``, with ``a`` an eigenvalue of the SPD matrix ``A`` of §3; so in ``t`` they are
``λ = s/ε``. ``A = I/m_Q + GᵀG/m_r + (L_r²/J_r) HᵀH`` with ``G = [q_1 q_2]`` and
``H = Π_r [−q_1, q_2]``, whose Gram matrices have eigenvalues at most 2, so at every state

    a ≤ a_max := 1/m_Q + 2/m_r + 2 L_r²/J_r,     |λ| ≤ s_max/ε,
    s_max := max |roots of s² + c̄ a_max s + k̄ a_max|.

Classical RK4 is stable for ``h|λ| ≤ 2.78`` on the negative real axis (the overdamped modes of
the default ``c̄ = 2√(k̄ m_Q)``) and for ``h|λ| ≤ 2.6`` at every angle of the left half-plane; the
study takes ``dt ≤ κ ε / s_max`` with ``κ = dt_rule`` (0.5 by default: accurate, not merely
stable), rounded down to ``dt_reference/m`` with an integer ``m`` so that every m-th elastic
sample falls on a reduced sample. With ``check_dt`` each ε is run again at twice the step and the
largest difference between the two runs, relative to the measured deviation, is reported (the
convergence check in dt: RK4's error at the step used is about 1/15 of that difference).

Entry points: :func:`run_perturbation_study` (returns a JSON-ready dict),
:func:`perturbation_figure` (log–log figure with the fitted slopes, PNG and PDF),
:func:`write_perturbation` (both files); the command line ``twinlift perturbation`` is
:mod:`twinlift.cli.perturbation`.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from twinlift.errors import InitialStateProjectedWarning, ScenarioError
from twinlift.layout import P_J_R, P_L_R, P_M_Q, P_M_R, Q_1, Q_2, Q_R, V_R, X_R

#: the default ε values: halving from 0.1 (the default study takes ~15 s on 2 cores)
DEFAULT_EPS: tuple[float, ...] = (0.1, 0.05, 0.025, 0.0125, 0.00625)
DEFAULT_KBAR = 4.0
DEFAULT_DURATION = 20.0
#: κ of ``dt ≤ κ ε / s_max`` (``h|λ_max| ≤ κ``; RK4's stability limit is 2.6–2.78)
DEFAULT_KAPPA = 0.5
#: step of the reduced run (s); every elastic step is this divided by an integer
DEFAULT_DT_REFERENCE = 1e-3
#: RK4's stability interval on the negative real axis, and the smallest radius of its stability
#: region in the closed left half-plane (at ~120°), both as ``h|λ|``
RK4_REAL_AXIS_LIMIT = 2.785
RK4_LEFT_HALF_PLANE_LIMIT = 2.62

#: deviation name -> (label, unit) — the order of the JSON fields, the table and the figure
QUANTITIES: dict[str, tuple[str, str]] = {
    "position": ("rod position |x_r^ε − x_r|", "m"),
    "attitude": ("rod attitude ∠(q_r^ε, q_r)", "rad"),
    "cables": ("cable directions max_j ∠(q_j^ε, q_j)", "rad"),
    "velocity": ("rod velocity |v_r^ε − v_r|", "m/s"),
}


# ==============================================================================================
# the fast time scale
# ==============================================================================================


def a_max_bound(params: np.ndarray) -> float:
    """``1/m_Q + 2/m_r + 2 L_r²/J_r`` (1/kg): an upper bound of the eigenvalues of the §3
    matrix ``A`` at every state. ``params``: (6,) in the ``P_*`` layout."""
    return (1.0 / params[P_M_Q] + 2.0 / params[P_M_R]
            + 2.0 * params[P_L_R] ** 2 / params[P_J_R])


def boundary_layer_roots(kbar: float, cbar: float, a: float) -> np.ndarray:
    """The two roots ``s`` of ``s² + c̄ a s + k̄ a = 0`` (complex array, in units of 1/τ)."""
    return np.roots([1.0, cbar * a, kbar * a]).astype(complex)


def fast_rate_bound(kbar: float, cbar: float, params: np.ndarray) -> float:
    """``s_max``: the largest ``|s|`` over all states (at ``a = a_max``; |s| grows with a)."""
    return float(np.abs(boundary_layer_roots(kbar, cbar, a_max_bound(params))).max())


def stable_step(eps: float, kbar: float, cbar: float, params: np.ndarray,
                kappa: float = DEFAULT_KAPPA) -> float:
    """``κ ε / s_max`` (s): RK4 stays stable for ``κ < 2.6`` and is accurate for ``κ ≲ 0.5``."""
    return kappa * eps / fast_rate_bound(kbar, cbar, params)


def boundary_layer_modes(x_reduced: np.ndarray, u_1, u_2, params: np.ndarray, kbar: float,
                         cbar: float, eps: float) -> dict[str, Any]:
    """The eigenvalues ``a_i`` of ``A`` at a reduced state, the roots ``s`` and ``λ = s/ε``."""
    from twinlift.models.reduced import tension_system

    A11, A12, A22, _, _ = tension_system(np.ascontiguousarray(x_reduced, dtype=float),
                                         tuple(map(float, u_1)), tuple(map(float, u_2)), params)
    a = np.linalg.eigvalsh(np.array([[A11, A12], [A12, A22]]))
    roots = np.concatenate([boundary_layer_roots(kbar, cbar, ai) for ai in a])
    return {"a": [float(v) for v in a],
            "s": [[float(r.real), float(r.imag)] for r in roots],
            "lambda_max": float(np.abs(roots).max() / eps)}


# ==============================================================================================
# deviations and slopes
# ==============================================================================================


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (rad) between rows of two (n, 3) arrays of unit vectors (accurate near 0)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))


def deviations(elastic_state: np.ndarray, reduced_state: np.ndarray,
               stride: int = 1) -> dict[str, float]:
    """Max deviations between the measured reduced states of an elastic run (every ``stride``-th
    sample) and a reduced run, over their common samples (``QUANTITIES`` keys)."""
    el = np.asarray(elastic_state)[::stride]
    red = np.asarray(reduced_state)
    n = min(len(el), len(red))
    if n == 0:
        return {key: math.nan for key in QUANTITIES}
    el, red = el[:n], red[:n]

    def v(a, i):
        return a[:, i:i + 3]

    return {
        "position": float(np.linalg.norm(v(el, X_R) - v(red, X_R), axis=1).max()),
        "attitude": float(_angles(v(el, Q_R), v(red, Q_R)).max()),
        "cables": float(max(_angles(v(el, Q_1), v(red, Q_1)).max(),
                            _angles(v(el, Q_2), v(red, Q_2)).max())),
        "velocity": float(np.linalg.norm(v(el, V_R) - v(red, V_R), axis=1).max()),
    }


def differences(fine_state: np.ndarray, coarse_state: np.ndarray,
                stride: int = 2) -> dict[str, float]:
    """Max differences (``QUANTITIES`` keys) between a run at step ``dt`` (every ``stride``-th
    sample) and the same run at ``stride·dt``: the convergence check in dt. For RK4 and
    ``stride = 2`` the error at ``dt`` is about 1/15 of this."""
    fine = np.asarray(fine_state)[::stride]
    coarse = np.asarray(coarse_state)
    n = min(len(fine), len(coarse))
    if n == 0:
        return {key: math.nan for key in QUANTITIES}
    return deviations(fine[:n], coarse[:n])


def fit_slope(eps: Sequence[float], values: Sequence[float]) -> float | None:
    """Least-squares slope of ``log(values)`` against ``log(eps)``; None with < 2 usable points."""
    e = np.asarray(eps, dtype=float)
    y = np.asarray(values, dtype=float)
    ok = np.isfinite(y) & (y > 0) & np.isfinite(e) & (e > 0)
    if ok.sum() < 2:
        return None
    return float(np.polyfit(np.log(e[ok]), np.log(y[ok]), 1)[0])


def local_slopes(eps: Sequence[float], values: Sequence[float]) -> list[float | None]:
    """Slopes between consecutive ε values (how the asymptotic order is approached)."""
    out: list[float | None] = []
    for i in range(len(eps) - 1):
        out.append(fit_slope(eps[i:i + 2], values[i:i + 2]))
    return out


# ==============================================================================================
# the study
# ==============================================================================================


def _quiet_simulate(scenario, **overrides):
    from twinlift.simulate import simulate

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InitialStateProjectedWarning)
        result = simulate(scenario, progress=False, **overrides)
    notes = [str(w.message) for w in caught if issubclass(w.category, InitialStateProjectedWarning)]
    return result, notes


def default_base_scenario():
    """The paper's trajectory and initial data with the uniform-rod inertia (``paper-physical``),
    the plant and attitude options of the study are set by :func:`run_perturbation_study`."""
    from twinlift.scenario import Scenario

    return Scenario.preset("paper-physical")


def run_perturbation_study(eps_list: Sequence[float] = DEFAULT_EPS, kbar: float = DEFAULT_KBAR,
                           cbar: float | None = None, start: str = "static", base_scenario=None,
                           duration: float = DEFAULT_DURATION, integrator: str = "rk4",
                           dt_rule: float | Callable[[float, float, float], float] = DEFAULT_KAPPA,
                           dt_reference: float = DEFAULT_DT_REFERENCE, check_dt: bool = True,
                           progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the elastic closed loop for each ε and the reduced one; measure and fit.

    Parameters
    ----------
    eps_list : sequence of float
        The ε values (> 0), any order; reported in decreasing order.
    kbar, cbar : float
        ``k = k̄/ε²`` (N/m), ``c = c̄/ε`` (N s/m); ``cbar=None`` is ``2√(k̄ m_Q)``.
    start : {"static", "unstretched"}
        Initial cable length: ``L_c + T_j/k`` (on the slow manifold) or ``L_c`` (a boundary layer).
    base_scenario : Scenario, optional
        Controller, gains, reference, initial data and parameters (default
        :func:`default_base_scenario`). Its model, cable, attitude and solver fields are replaced:
        elastic vs reduced, attitude layer off.
    duration : float
        Horizon (s).
    integrator : {"rk4", "rk4-zoh", "euler", "radau", "lsoda"}
        For both models with the fixed-step methods (Euler is O(dt) and needs far smaller
        steps; ``rk4`` is the default). With the adaptive SciPy methods only the elastic runs use
        them (recorded every ``dt_reference``, tolerances of the base scenario's solver) and the
        reduced run uses ``rk4``; ``dt_rule`` is then unused and the dt check becomes a re-run
        with the tolerances divided by 100.
    dt_rule : float or callable
        κ of ``dt ≤ κ ε/s_max`` (see the module docstring), or ``f(eps, k, c) -> dt_max`` (s).
    dt_reference : float
        Step of the reduced run (s); elastic steps are ``dt_reference/m``, m a positive integer.
    check_dt : bool
        Re-run each ε (and the reduced model) at twice the step and report the largest
        difference relative to the measured deviation (RK4: the error at the step used is
        ~1/15 of that difference).
    progress : callable, optional
        Called with a one-line message after each run.

    Returns
    -------
    dict
        JSON-ready: the settings, ``eps`` and per-quantity lists ``max_position`` (m),
        ``max_attitude`` (rad), ``max_cables`` (rad), ``max_velocity`` (m/s), the fitted
        ``slope_position``, ``slope_attitude``, ``slope_cables``, ``slope_velocity``, their
        ``local_slopes``, the per-ε ``runs`` (k, c, dt, status, deviations, dt check, timing) and
        the ``reduced`` run's record. A slope is None when fewer than two runs completed.
    """
    if start not in ("static", "unstretched"):
        raise ScenarioError(f"start = {start!r}: allowed: static, unstretched", field="start")
    eps_values = sorted({float(e) for e in eps_list}, reverse=True)
    if not eps_values or not all(math.isfinite(e) and e > 0 for e in eps_values):
        raise ScenarioError(f"eps = {list(eps_list)!r}: give one or more finite values > 0",
                            field="eps")
    if not (math.isfinite(dt_reference) and dt_reference > 0):
        raise ScenarioError(f"dt_reference = {dt_reference!r}: must be > 0", field="dt_reference")
    say = progress or (lambda message: None)
    started = time.perf_counter()

    base = base_scenario if base_scenario is not None else default_base_scenario()
    adaptive = integrator in ("radau", "lsoda")
    common = {"attitude.enabled": False, "solver.duration": float(duration),
              "solver.dt": min(dt_reference, float(duration))}
    reduced_sc = base.replace({**common, "model": "reduced",
                               "solver.integrator": "rk4" if adaptive else integrator})
    cable = {"kbar": float(kbar), "start": start, "tension_only": False}
    if cbar is not None:
        cable["cbar"] = float(cbar)
    elastic_base = base.replace({**common, "model": "elastic", "cable": cable,
                                 "solver.integrator": integrator})
    params = elastic_base.params.to_array()
    m_Q = elastic_base.params.m_Q
    cbar_used = float(cbar) if cbar is not None else 2.0 * math.sqrt(kbar * m_Q)
    dt_ref = reduced_sc.solver.dt

    # ---- the reduced run (and its own convergence check in dt)
    t0 = time.perf_counter()
    reduced, notes = _quiet_simulate(reduced_sc)
    reduced_wall = time.perf_counter() - t0
    reduced_record: dict[str, Any] = {
        "dt": dt_ref, "status": reduced.status, "n_steps": int(reduced.t.size - 1),
        "wall_time_s": reduced_wall, "failure": reduced.failure_message() or None,
        "min_tension": float(reduced.tensions.min()) if reduced.t.size else None,
    }
    if check_dt and 2.0 * dt_ref <= duration:
        coarse, _ = _quiet_simulate(reduced_sc, dt=2.0 * dt_ref)
        reduced_record["dt_check"] = {"dt": 2.0 * dt_ref, "status": coarse.status,
                                      "difference": differences(reduced.state, coarse.state)}
        del coarse
    say(f"reduced: dt = {dt_ref:.3g} s, {reduced.status}, {reduced_wall:.2f} s")

    # ---- the boundary layer at the initial state, and the step rule
    s_max = fast_rate_bound(kbar, cbar_used, params)
    layer = (boundary_layer_modes(reduced.state[0], reduced.inputs[0, 0], reduced.inputs[0, 1],
                                  params, kbar, cbar_used, 1.0) if reduced.t.size else None)

    runs: list[dict[str, Any]] = []
    for eps in eps_values:
        sc = elastic_base.replace({"cable.eps": eps})
        k, c = sc.cable.stiffness_and_damping(m_Q)
        if adaptive:
            dt_max = dt_ref  # the recording interval; the step is adaptive
        elif callable(dt_rule):
            dt_max = float(dt_rule(eps, k, c))
        else:
            dt_max = float(dt_rule) * eps / s_max
        if not (math.isfinite(dt_max) and dt_max > 0):
            raise ScenarioError(f"dt_rule gave dt = {dt_max!r} for eps = {eps}", field="dt_rule")
        m = max(1, math.ceil(dt_ref / dt_max * (1.0 - 1e-12)))
        dt = dt_ref / m
        t0 = time.perf_counter()
        elastic, _ = _quiet_simulate(sc, dt=dt)
        wall = time.perf_counter() - t0
        dev = deviations(elastic.state, reduced.state, m)
        record: dict[str, Any] = {
            "eps": eps, "k": k, "c": c, "dt": dt, "steps_per_reduced_step": m,
            "n_steps": int(elastic.t.size - 1), "status": elastic.status,
            "failure": elastic.failure_message() or None, "wall_time_s": wall,
            "h_lambda_max_bound": None if adaptive else dt * s_max / eps,
            "lambda_max_initial": None if layer is None else layer["lambda_max"] / eps,
            "min_tension": float(elastic.tensions.min()) if elastic.t.size else None,
            "negative_tension_events": sum(e.kind == "tension_negative" for e in elastic.events),
            **{f"max_{key}": value for key, value in dev.items()},
        }
        if check_dt and (adaptive or 2.0 * dt <= duration):
            t0 = time.perf_counter()
            if adaptive:
                tight = sc.replace({"solver.rtol": sc.solver.rtol / 100.0,
                                    "solver.atol": sc.solver.atol / 100.0})
                other, _ = _quiet_simulate(tight)
                diff = differences(other.state, elastic.state, 1)
                check: dict[str, Any] = {"rtol": tight.solver.rtol, "atol": tight.solver.atol}
            else:
                other, _ = _quiet_simulate(sc, dt=2.0 * dt)
                diff = differences(elastic.state, other.state)
                check = {"dt": 2.0 * dt}
            record["wall_time_s"] += time.perf_counter() - t0
            ratios = [diff[key] / dev[key] for key in QUANTITIES if dev[key] > 0]
            record["dt_check"] = {
                **check, "status": other.status, "difference": diff,
                "relative_to_deviation": float(max(ratios)) if ratios else None,
            }
            del other
        del elastic
        runs.append(record)
        say(f"eps = {eps:<8.4g} dt = {dt:.3g} s  {record['status']}  |dx_r| = "
            f"{record['max_position']:.3e} m  ({record['wall_time_s']:.2f} s)")

    completed = [r for r in runs if r["status"] == "completed"]
    eps_ok = [r["eps"] for r in completed]
    study: dict[str, Any] = {
        "study": "perturbation",
        "description": "max over t of the deviation of the elastic closed loop (k = kbar/eps^2, "
                       "c = cbar/eps) from the reduced one; slopes of log(deviation) vs log(eps)",
        "scenario": base.name,
        "kbar": float(kbar), "cbar": cbar_used, "start": start, "duration": float(duration),
        "integrator": integrator,
        "adaptive": adaptive,
        "dt_rule": {"kappa": None if callable(dt_rule) else float(dt_rule),
                    "a_max_bound": a_max_bound(params), "s_max": s_max,
                    "rule": "dt <= kappa eps / s_max, rounded down to dt_reference / integer",
                    "rk4_real_axis_limit": RK4_REAL_AXIS_LIMIT,
                    "rk4_left_half_plane_limit": RK4_LEFT_HALF_PLANE_LIMIT},
        "dt_reference": dt_ref,
        "boundary_layer_initial": None if layer is None else {
            "a": layer["a"], "s": layer["s"],
            "note": "eigenvalues a_i of A and roots s of s^2 + cbar a s + kbar a at the initial "
                    "state and command (tau = t/eps); lambda = s/eps"},
        "units": {key: unit for key, (_, unit) in QUANTITIES.items()},
        "eps": [r["eps"] for r in runs],
        **{f"max_{key}": [r[f"max_{key}"] for r in runs] for key in QUANTITIES},
        **{f"slope_{key}": fit_slope(eps_ok, [r[f"max_{key}"] for r in completed])
           for key in QUANTITIES},
        "local_slopes": {key: local_slopes(eps_ok, [r[f"max_{key}"] for r in completed])
                         for key in QUANTITIES},
        "all_completed": len(completed) == len(runs) and reduced.status == "completed",
        "reduced": reduced_record,
        "runs": runs,
        "notes": notes,
        "claim": "Proposition 4.3: x(t, eps) - x(t) = O(eps); docs/equations.md E27: rod position "
                 "measured O(eps^2)",
        "wall_time_s": time.perf_counter() - started,
    }
    return study


# ==============================================================================================
# output: table, figure, files
# ==============================================================================================


def summary_table(study: dict[str, Any]) -> str:
    """The per-ε deviations and the fitted slopes as a text table."""
    head = (f"{'eps':>9} {'dt (s)':>10} {'status':>10} {'|dx_r| (m)':>12} {'q_r (rad)':>12} "
            f"{'q_j (rad)':>12} {'|dv_r| (m/s)':>13} {'dt chk':>8} {'wall (s)':>9}")
    lines = [f"elastic -> reduced, kbar = {study['kbar']:g}, cbar = {study['cbar']:.4g}, "
             f"start = {study['start']}, T = {study['duration']:g} s, {study['integrator']}",
             head]
    for r in study["runs"]:
        chk = r.get("dt_check", {}).get("relative_to_deviation")
        lines.append(f"{r['eps']:>9.4g} {r['dt']:>10.3e} {r['status']:>10} "
                     f"{r['max_position']:>12.3e} {r['max_attitude']:>12.3e} "
                     f"{r['max_cables']:>12.3e} {r['max_velocity']:>13.3e} "
                     f"{'-' if chk is None else format(chk, '.1e'):>8} {r['wall_time_s']:>9.2f}")

    def fmt(v):
        return "n/a" if v is None else f"{v:.3f}"

    lines.append("fitted slopes: " + ", ".join(
        f"{key} {fmt(study[f'slope_{key}'])}" for key in QUANTITIES))
    lines.append(f"total wall time {study['wall_time_s']:.1f} s")
    return "\n".join(lines)


def build_perturbation_figure(study: dict[str, Any]):
    """A log–log :class:`matplotlib.figure.Figure` of the deviations against ε, with the fitted
    lines, their slopes in the legend and O(ε), O(ε²) guides (no pyplot)."""
    import matplotlib as mpl
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    colors = {"position": "#1f5fbf", "attitude": "#d62728", "cables": "#2ca02c",
              "velocity": "#e0a800"}
    markers = {"position": "o", "attitude": "s", "cables": "^", "velocity": "D"}
    with mpl.rc_context({"font.size": 9.0, "legend.fontsize": 7.5, "axes.grid": True,
                         "grid.color": "0.88", "pdf.fonttype": 42}):
        fig = Figure(figsize=(6.4, 5.4), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        runs = [r for r in study["runs"] if r["status"] == "completed"]
        eps = np.array([r["eps"] for r in runs], dtype=float)
        for key, (label, unit) in QUANTITIES.items():
            y = np.array([r[f"max_{key}"] for r in runs], dtype=float)
            slope = study.get(f"slope_{key}")
            ok = np.isfinite(y) & (y > 0)
            if not ok.any():
                continue
            text = f"{label} ({unit})" + ("" if slope is None else f", slope {slope:.2f}")
            ax.loglog(eps[ok], y[ok], markers[key], color=colors[key], label=text, ms=5)
            if slope is not None and ok.sum() >= 2:
                intercept = np.mean(np.log(y[ok]) - slope * np.log(eps[ok]))
                grid = np.geomspace(eps[ok].min(), eps[ok].max(), 20)
                ax.loglog(grid, np.exp(intercept) * grid ** slope, "-", color=colors[key],
                          lw=1.0)
        if eps.size >= 2:
            y0 = [r["max_position"] for r in runs]
            if np.isfinite(y0[0]) and y0[0] > 0:
                grid = np.geomspace(eps.min(), eps.max(), 20)
                for order, style in ((1, ":"), (2, "--")):
                    ax.loglog(grid, 0.5 * y0[0] * (grid / eps.max()) ** order, style,
                              color="0.45", lw=0.9, label=f"O(ε{'²' if order == 2 else ''}) guide")
        ax.set_xlabel("cable parameter ε   (k = k̄/ε², c = c̄/ε)")
        ax.set_ylabel("max over t of the deviation from the reduced model")
        ax.set_title(f"elastic → reduced closed loop: k̄ = {study['kbar']:g}, "
                     f"c̄ = {study['cbar']:.3g}, start = {study['start']}, "
                     f"T = {study['duration']:g} s")
        if ax.get_legend_handles_labels()[0]:
            fig.legend(loc="outside lower center", ncols=2)
        else:
            ax.text(0.5, 0.5, "no completed elastic run", transform=ax.transAxes,
                    ha="center", va="center")
    return fig


def perturbation_figure(study: dict[str, Any], path_stem: str | Path) -> list[Path]:
    """Write ``<stem>.png`` (150 dpi) and ``<stem>.pdf``; returns the two paths."""
    stem = Path(path_stem)
    if stem.suffix.lower() in (".png", ".pdf"):
        stem = stem.with_suffix("")
    stem.parent.mkdir(parents=True, exist_ok=True)
    fig = build_perturbation_figure(study)
    paths = [stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".pdf")]
    try:
        fig.savefig(paths[0], dpi=150)
        fig.savefig(paths[1], metadata={"Creator": "twinlift", "CreationDate": None})
    finally:
        fig.clear()
    return paths


def _json_ready(value):
    """NaN/inf -> None (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    return value


def write_perturbation(study: dict[str, Any], out_dir: str | Path) -> dict[str, Path]:
    """``perturbation.json`` and ``perturbation.{png,pdf}`` into ``out_dir`` (created)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "perturbation.json"
    path.write_text(json.dumps(_json_ready(study), indent=2, allow_nan=False) + "\n")
    png, pdf = perturbation_figure(study, out / "perturbation")
    return {"json": path, "png": png, "pdf": pdf}


__all__ = [
    "DEFAULT_EPS",
    "QUANTITIES",
    "a_max_bound",
    "boundary_layer_modes",
    "boundary_layer_roots",
    "build_perturbation_figure",
    "deviations",
    "fast_rate_bound",
    "fit_slope",
    "local_slopes",
    "perturbation_figure",
    "run_perturbation_study",
    "stable_step",
    "summary_table",
    "write_perturbation",
]
